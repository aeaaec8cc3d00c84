//! One time step in LIGGGHTS's order, and the force passes it runs.

use super::contact::{self, PairForce};
use super::state::State;
use super::{Engine, PAR_PAIRS, PAR_PARTICLES, guard, integrate, min_len, walls};
use crate::deck::Diagnostic;
use crate::math::{Real, Vec3};
use crate::scene::motion;
use rayon::prelude::*;
use std::time::Instant;

/// Contacts counted in a pass and the most overlapping one (`at`: pair slot or particle).
#[derive(Clone, Copy)]
struct Worst {
    count: usize,
    ratio: Real,
    at: usize,
}

impl Worst {
    const NONE: Worst = Worst {
        count: 0,
        ratio: 0.0,
        at: usize::MAX,
    };
    /// Associative and commutative (ties go to the lower index), so the result does not
    /// depend on how rayon splits the work.
    fn merge(a: Worst, b: Worst) -> Worst {
        let pick = if b.ratio > a.ratio || (b.ratio == a.ratio && b.at < a.at) {
            b
        } else {
            a
        };
        Worst {
            count: a.count + b.count,
            ..pick
        }
    }
}

impl Engine<'_> {
    /// Advance one time step.
    // The error type is the project's `Diagnostic` by contract; it is built only on failure.
    pub fn step(&mut self) -> Result<(), Diagnostic> {
        // LIGGGHTS's order (Verlet::run with nve/sphere, pair gran, wall/gran, gravity):
        // initial_integrate -> neighbour check/rebuild -> force clear -> pair -> walls ->
        // gravity -> final_integrate. Like LIGGGHTS's setup(), forces are first evaluated
        // (without advancing contact history) when particles were added.
        if !self.forces_valid {
            self.forces(0.0, true, self.time(), self.time())?;
            self.forces_valid = true;
        }
        let dt = self.plan.dt;
        let t = Instant::now();
        let (ml, par) = min_len(self.state.len(), PAR_PARTICLES);
        self.counters.parallel_passes += par as u64;
        let (disp2, out) = if self.plan.clumps {
            (self.bodies).initial(&mut self.state, &self.x_build, &self.removal, &self.per, dt)
        } else {
            integrate::initial(
                &mut self.state,
                &mut self.x_build,
                &self.removal,
                &self.per,
                dt,
                ml,
            )
        };
        self.counters.integrate += t.elapsed();
        let half_skin = 0.5 * self.scene.skin;
        if out > 0 {
            self.remove_outside();
        } else if self.need_rebuild || disp2 > half_skin * half_skin {
            self.rebuild(None);
        }
        self.forces(dt, false, self.time() + dt, self.time() + 0.5 * dt)?;
        let t = Instant::now();
        let (ml, par) = min_len(self.state.len(), PAR_PARTICLES);
        self.counters.parallel_passes += par as u64;
        let bad = if self.plan.clumps {
            (self.bodies).final_(&mut self.state, dt, guard::MAX_SPEED)
        } else {
            integrate::final_(&mut self.state, dt, guard::MAX_SPEED, ml)
        };
        self.counters.integrate += t.elapsed();
        self.steps += 1;
        match bad {
            Some(i) => Err(guard::blowup(
                &self.culprit(i, self.time()),
                dt,
                self.plan.tn_min,
            )),
            None => Ok(()),
        }
    }

    /// Delete the particles outside the domain (as LIGGGHTS deletes lost atoms) and
    /// rebuild the lists, carrying the survivors' history.
    fn remove_outside(&mut self) {
        let d = self.removal;
        // A body leaves as a whole, when its centre of mass does.
        let keep: Vec<bool> = if self.plan.clumps {
            self.bodies.keep_mask(&d)
        } else {
            (self.state.x.iter())
                .map(|x| (0..3).all(|a| x[a] >= d.lo[a] && x[a] <= d.hi[a]))
                .collect()
        };
        let map = self.state.retain(&keep);
        let bodies_before = self.bodies.len();
        if self.plan.clumps {
            self.bodies.retain(&keep);
        }
        let (nf, ms) = (self.n_facets, self.mesh_slots);
        let mut n = 0;
        for (i, &k) in keep.iter().enumerate() {
            if k {
                self.wall_hist.copy_within(i * nf..(i + 1) * nf, n * nf);
                self.mesh_hist.copy_within(i * ms..(i + 1) * ms, n * ms);
                self.wall_touch[n] = self.wall_touch[i];
                n += 1;
            }
        }
        self.wall_hist.truncate(n * nf);
        self.mesh_hist.truncate(n * ms);
        self.wall_touch.truncate(n);
        self.x_build.truncate(n);
        self.lost += if self.plan.clumps {
            (bodies_before - self.bodies.len()) as u64
        } else {
            (keep.len() - n) as u64
        };
        self.rebuild(Some(&map));
    }

    fn rebuild(&mut self, remap: Option<&[u32]>) {
        let t = Instant::now();
        let s = &self.state;
        self.nl.rebuild(
            &s.x,
            &s.radius,
            &s.template,
            self.plan,
            self.scene.skin,
            remap,
            &self.per,
            self.plan.clumps.then_some(&self.bodies.body_of[..]),
        );
        self.x_build.copy_from_slice(&s.x);
        self.need_rebuild = false;
        self.counters.builds += 1;
        self.counters.neighbor += t.elapsed();
    }

    /// Move the walls with motion laws to their place at `time`, with the velocities at
    /// `v_time`.
    fn move_walls(&mut self, time: Real, v_time: Real) {
        for (g, w) in self.walls.iter_mut().zip(self.scene.walls.values()) {
            if g.moving && !g.removed {
                let mut pose = motion::pose(&w.motions, time);
                if v_time != time {
                    let at_v = motion::pose(&w.motions, v_time);
                    pose.velocity = at_v.velocity;
                    pose.omega = at_v.omega;
                }
                g.set_pose(pose);
            }
        }
    }

    /// Clear and evaluate all forces: pairs, walls, gravity; then the overlap guard.
    /// `hist_dt` is the history advance (0 at setup), `time` the time of the positions
    /// (the walls' place) and for diagnostics, `v_time` the time of the velocities. In
    /// velocity Verlet the forces at t + dt see the half-step velocities v(t + dt/2), so
    /// the walls' velocities are taken at t + dt/2 too: with v_wall(t + dt) a particle
    /// riding a decelerating plate would feel a spurious damping force gamma_n a dt/2.
    fn forces(
        &mut self,
        hist_dt: Real,
        at_setup: bool,
        time: Real,
        v_time: Real,
    ) -> Result<(), Diagnostic> {
        if self.need_rebuild {
            self.rebuild(None);
        }
        let t = Instant::now();
        let pw = match (self.plan.tangential, self.plan.rolling, self.per.any) {
            (false, false, false) => self.pairs::<false, false, false>(hist_dt),
            (true, false, false) => self.pairs::<true, false, false>(hist_dt),
            (false, true, false) => self.pairs::<false, true, false>(hist_dt),
            (true, true, false) => self.pairs::<true, true, false>(hist_dt),
            (false, false, true) => self.pairs::<false, false, true>(hist_dt),
            (true, false, true) => self.pairs::<true, false, true>(hist_dt),
            (false, true, true) => self.pairs::<false, true, true>(hist_dt),
            (true, true, true) => self.pairs::<true, true, true>(hist_dt),
        };
        self.accumulate();
        self.counters.pair += t.elapsed();
        let t = Instant::now();
        if self.any_moving {
            self.move_walls(time, v_time);
        }
        let ww = match (self.plan.tangential, self.plan.rolling) {
            (false, false) => self.wall_pass::<false, false>(hist_dt),
            (true, false) => self.wall_pass::<true, false>(hist_dt),
            (false, true) => self.wall_pass::<false, true>(hist_dt),
            (true, true) => self.wall_pass::<true, true>(hist_dt),
        };
        self.counters.walls += t.elapsed();
        if self.plan.clumps {
            let t = Instant::now();
            self.bodies.reduce(&self.state, self.scene.gravity);
            self.counters.integrate += t.elapsed();
        }
        self.contacts = pw.count + ww.count;
        self.max_overlap = pw.ratio.max(ww.ratio);
        if self.max_overlap > guard::MAX_OVERLAP {
            let i = if pw.ratio >= ww.ratio {
                self.nl.pi[pw.at] as usize
            } else {
                ww.at
            };
            return Err(guard::overlap(
                &self.culprit(i, time),
                self.plan.dt,
                at_setup,
            ));
        }
        Ok(())
    }

    /// The pair kernel over all list slots, into the per-slot force buffer.
    fn pairs<const T: bool, const R: bool, const P: bool>(&mut self, hist_dt: Real) -> Worst {
        let n = self.nl.n_pairs();
        self.pair_out.resize(n, PairForce::default());
        let (ml, par) = min_len(n, PAR_PAIRS);
        self.counters.parallel_passes += par as u64;
        let (s, plan, per) = (&self.state, self.plan, &self.per);
        let dt = plan.dt;
        let (pi, pj) = (&self.nl.pi, &self.nl.pj);
        (self.nl.hist.par_iter_mut(), self.pair_out.par_iter_mut())
            .into_par_iter()
            .enumerate()
            .with_min_len(ml)
            .map(|(k, (h, o))| {
                let (i, j) = (pi[k] as usize, pj[k] as usize);
                let c = contact::pair::<T, R, P>(plan, s, (i, j), h, hist_dt, dt, per);
                match c {
                    None => {
                        *o = PairForce::default();
                        Worst::NONE
                    }
                    Some((delta, pf)) => {
                        *o = pf;
                        let ratio = delta / (2.0 * s.radius[i].min(s.radius[j]));
                        Worst {
                            count: 1,
                            ratio,
                            at: k,
                        }
                    }
                }
            })
            .reduce(|| Worst::NONE, Worst::merge)
    }

    /// Per particle: its own half-list slots, then the slots where it is the j side, in
    /// slot order. This fixed order (no atomics) keeps sums bit-identical across threads.
    fn accumulate(&mut self) {
        let (ml, par) = min_len(self.state.len(), PAR_PARTICLES);
        self.counters.parallel_passes += par as u64;
        let (out, nl) = (&self.pair_out, &self.nl);
        let State { f, torque, .. } = &mut self.state;
        (f.par_iter_mut(), torque.par_iter_mut())
            .into_par_iter()
            .enumerate()
            .with_min_len(ml)
            .for_each(|(i, (f, t))| {
                let (mut fs, mut ts) = (Vec3::zeros(), Vec3::zeros());
                for o in &out[nl.start[i] as usize..nl.start[i + 1] as usize] {
                    fs += o.f;
                    ts += o.ti;
                }
                for &k in &nl.tpair[nl.tstart[i] as usize..nl.tstart[i + 1] as usize] {
                    let o = &out[k as usize];
                    fs -= o.f;
                    ts += o.tj;
                }
                *f = fs;
                *t = ts;
            });
    }

    /// Wall contacts of every particle against every wall facet (O(N walls)) and mesh
    /// (through its grid), then gravity.
    fn wall_pass<const T: bool, const R: bool>(&mut self, hist_dt: Real) -> Worst {
        let (ml, par) = min_len(self.state.len(), PAR_PARTICLES);
        self.counters.parallel_passes += par as u64;
        let (plan, g, nf) = (self.plan, self.scene.gravity, self.n_facets);
        let (has_mesh, ms) = (self.has_mesh, self.mesh_slots);
        let dt = plan.dt;
        let wall_geoms = &self.walls;
        let State {
            x,
            v,
            w,
            f,
            torque,
            radius,
            template,
            mass,
            inv_inertia,
            ..
        } = &mut self.state;
        let (x, v, w, radius, template, mass, inv_inertia) =
            (&*x, &*v, &*w, &*radius, &*template, &*mass, &*inv_inertia);
        (
            f.par_iter_mut(),
            torque.par_iter_mut(),
            self.wall_hist.par_chunks_mut(nf),
            self.mesh_hist.par_chunks_mut(ms),
            self.wall_touch.par_iter_mut(),
        )
            .into_par_iter()
            .enumerate()
            .with_min_len(ml)
            .map(|(i, (f, t, row, mesh_row, touch))| {
                let mut worst = Worst::NONE;
                let r = radius[i];
                for (wi, wall) in wall_geoms.iter().enumerate() {
                    let Some(p) = plan.wall(template[i], wi).filter(|_| !wall.removed) else {
                        continue;
                    };
                    for k in 0..wall.n_facets() {
                        let h = &mut row[wall.facet0 + k];
                        let (d, n) = wall.facet(k, x[i]);
                        if d >= r {
                            *h = Vec3::zeros();
                            continue;
                        }
                        let body = (x[i], v[i], w[i], r, inv_inertia[i]);
                        let (fw, tw) =
                            walls::wall_contact::<T, R>(p, wall, (d, n), body, h, hist_dt, dt);
                        *f += fw;
                        *t += tw;
                        worst = Worst::merge(
                            worst,
                            Worst {
                                count: 1,
                                ratio: (r - d) / (2.0 * r),
                                at: i,
                            },
                        );
                    }
                }
                if has_mesh {
                    let body = (x[i], v[i], w[i], r, inv_inertia[i]);
                    walls::mesh_pass(
                        wall_geoms,
                        plan,
                        template[i],
                        x[i],
                        r,
                        mesh_row,
                        |_, p, wall, c, h| {
                            let (fw, tw) = walls::wall_contact::<T, R>(
                                p,
                                wall,
                                (r - c.overlap, c.normal),
                                body,
                                h,
                                hist_dt,
                                dt,
                            );
                            *f += fw;
                            *t += tw;
                            worst = Worst::merge(
                                worst,
                                Worst {
                                    count: 1,
                                    ratio: c.overlap / (2.0 * r),
                                    at: i,
                                },
                            );
                        },
                    );
                }
                *touch = worst.count > 0;
                *f += mass[i] * g;
                worst
            })
            .reduce(|| Worst::NONE, Worst::merge)
    }
}
