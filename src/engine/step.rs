//! One time step in LIGGGHTS's order, and the force passes it runs.

use super::forces::{self, Arrays, Pass};
use super::state::permute;
use super::walls::WallGeom;
use super::{Engine, PAR_PARTICLES, guard, integrate, min_len};
use crate::deck::Diagnostic;
use crate::math::Real;
use crate::scene::motion;
use std::time::Instant;

/// From this many particles, scenes are kept in the grid's cell order (re-sorted at each
/// neighbour build), which the zones of the force pass need (consecutive indices must be
/// neighbours in space) and which keeps partners close in memory; clump scenes order whole
/// bodies by their centres. Smaller scenes keep the insertion order (rows = insertion
/// order).
pub const REORDER_FROM: usize = super::neighbor::ZONED_FROM;

impl Engine<'_> {
    /// Advance one time step.
    pub fn step(&mut self) -> Result<(), Diagnostic> {
        self.step_then(false)
    }

    /// Advance one time step that another step will follow before anything reads the state
    /// or changes the scene. The zoned force pass run in parallel (spheres) then also makes
    /// the next step's first half kick and drift of each chunk it finishes, while the chunk
    /// is in cache: one fork of the threads and one sweep over the particles less per step,
    /// the same bits. (The sequential pass does not: drifting behind its finish cost more
    /// than its separate sweep, benches/README.md.) After such a step the state is half a
    /// step ahead ([`Engine::is_ahead`]): positions at the next step, velocities at its
    /// middle.
    pub fn step_ahead(&mut self) -> Result<(), Diagnostic> {
        self.step_then(true)
    }

    /// Whether the last step drifted ahead ([`Engine::step_ahead`]).
    pub fn is_ahead(&self) -> bool {
        self.drifted.is_some()
    }

    // The error type is the project's `Diagnostic` by contract; it is built only on failure.
    fn step_then(&mut self, ahead: bool) -> Result<(), Diagnostic> {
        // LIGGGHTS's order (Verlet::run with nve/sphere, pair gran, wall/gran, gravity):
        // initial_integrate -> neighbour check/rebuild -> force clear -> pair -> walls ->
        // gravity -> final_integrate (here fused into the force pass for spheres). Like
        // LIGGGHTS's setup(), forces are first evaluated (without advancing contact history)
        // when particles were added.
        if !self.forces_valid {
            debug_assert!(!self.is_ahead(), "the scene changed after a step ahead");
            self.forces(0.0, false, true, self.time(), self.time(), false)?;
            self.forces_valid = true;
        }
        let dt = self.plan.dt;
        let t = Instant::now();
        let (ml, par) = min_len(self.state.len(), PAR_PARTICLES);
        let (disp2, out) = match self.drifted.take() {
            Some(drifted) => drifted,
            None => {
                self.counters.parallel_passes += par as u64;
                if self.plan.clumps {
                    let s = &mut self.state;
                    (self.bodies).initial(s, &self.x_build, &self.removal, &self.per, dt)
                } else {
                    integrate::initial(
                        &mut self.state,
                        &mut self.x_build,
                        &self.removal,
                        &self.per,
                        dt,
                        ml,
                        self.plan.uniform_sphere,
                    )
                }
            }
        };
        self.counters.integrate += t.elapsed();
        let half_skin = 0.5 * self.scene.skin;
        if out > 0 {
            self.remove_outside();
        } else if self.need_rebuild || disp2 > half_skin * half_skin {
            self.rebuild(None);
        }
        let kick = !self.plan.clumps;
        let (t1, v_time) = (self.time() + dt, self.time() + 0.5 * dt);
        let mut bad = self.forces(dt, kick, false, t1, v_time, ahead && kick)?;
        if self.plan.clumps {
            let t = Instant::now();
            bad = (self.bodies).final_(&mut self.state, dt, guard::MAX_SPEED);
            self.counters.integrate += t.elapsed();
        }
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

    /// Rebuild the neighbour lists. `remap` sends the indices of the last build to the
    /// current ones after a removal (`None`: unchanged, or particles appended). Large sphere
    /// scenes are first put into cell order (see [`REORDER_FROM`]).
    fn rebuild(&mut self, remap: Option<&[u32]>) {
        let t = Instant::now();
        let reordered;
        let mut remap = remap;
        if self.state.len() >= REORDER_FROM {
            reordered = self.reorder(remap);
            remap = Some(&reordered);
        }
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

    /// Put the particles into the order of the neighbour grid's cells, so that partners
    /// sit close in memory (clump scenes: the bodies by the cells of their centres, each
    /// body's members staying together); returns `remap` composed with the permutation.
    /// Deterministic (a counting sort), so thread counts still agree.
    fn reorder(&mut self, remap: Option<&[u32]>) -> Vec<u32> {
        let (s, skin) = (&self.state, self.scene.skin);
        let order = if self.plan.clumps {
            // The members' radii only size the cells, which need not fit a body to order
            // bodies.
            let bodies = self
                .nl
                .cell_order(&self.bodies.x, &s.radius, skin, &self.per);
            self.bodies.permute(&bodies)
        } else {
            self.nl.cell_order(&s.x, &s.radius, skin, &self.per)
        };
        self.state.permute(&order);
        permute(&mut self.x_build, &order, 1);
        permute(&mut self.wall_hist, &order, self.n_facets);
        permute(&mut self.mesh_hist, &order, self.mesh_slots);
        permute(&mut self.wall_touch, &order, 1);
        let mut new_of = vec![0u32; order.len()];
        for (new, &old) in order.iter().enumerate() {
            new_of[old as usize] = new as u32;
        }
        match remap {
            Some(m) => (m.iter())
                .map(|&k| if k == u32::MAX { k } else { new_of[k as usize] })
                .collect(),
            None => new_of,
        }
    }

    /// Move the walls with motion laws to their place at `time`, with the velocities at
    /// `v_time`.
    /// A pose depends on the laws and the time only, so walls driven alike (the plate deck's
    /// five planes, shaken as one box) share one evaluation: each costs sines and cosines,
    /// twice per step.
    fn move_walls(&mut self, time: Real, v_time: Real) {
        let mut last: Option<(&[motion::Motion], motion::Pose)> = None;
        for (g, w) in self.walls.iter_mut().zip(self.scene.walls.values()) {
            if g.moving && !g.removed {
                let pose = match last {
                    Some((laws, pose)) if motion::same_laws(laws, &w.motions) => pose,
                    _ => {
                        let mut pose = motion::pose(&w.motions, time);
                        if v_time != time {
                            let at_v = motion::pose(&w.motions, v_time);
                            pose.velocity = at_v.velocity;
                            pose.omega = at_v.omega;
                        }
                        pose
                    }
                };
                g.set_pose(pose);
                last = Some((&w.motions, pose));
            }
        }
    }

    /// Clear and evaluate all forces: pairs, walls, gravity, then (with `kick`, spheres) the
    /// second half kick; for clumps the reduction onto the bodies; then the overlap guard.
    /// `hist_dt` is the history advance (0 at setup), `time` the time of the positions
    /// (the walls' place) and for diagnostics, `v_time` the time of the velocities. In
    /// velocity Verlet the forces at t + dt see the half-step velocities v(t + dt/2), so
    /// the walls' velocities are taken at t + dt/2 too: with v_wall(t + dt) a particle
    /// riding a decelerating plate would feel a spurious damping force gamma_n a dt/2.
    /// Returns the first particle the kick left not finite or too fast.
    fn forces(
        &mut self,
        hist_dt: Real,
        kick: bool,
        at_setup: bool,
        time: Real,
        v_time: Real,
        ahead: bool,
    ) -> Result<Option<usize>, Diagnostic> {
        if self.need_rebuild {
            self.rebuild(None);
        }
        let t = Instant::now();
        if self.any_moving {
            self.move_walls(time, v_time);
        }
        WallGeom::facets(&self.walls, &mut self.facets);
        self.wall_lanes.fill(&self.facets);
        let pass = Pass {
            plan: self.plan,
            per: &self.per,
            walls: &self.walls,
            facets: &self.facets,
            wall_lanes: &self.wall_lanes,
            gravity: self.gravity,
            n_facets: self.n_facets,
            mesh_slots: self.mesh_slots,
            has_mesh: self.has_mesh,
            hist_dt,
            kick,
            ahead: ahead.then_some(&self.removal),
        };
        let arrays = Arrays {
            state: &mut self.state,
            nl: &mut self.nl,
            wall_hist: &mut self.wall_hist,
            mesh_hist: &mut self.mesh_hist,
            wall_touch: &mut self.wall_touch,
            cross: &mut self.cross_forces,
            batches: &mut self.batches,
            x_build: &mut self.x_build,
        };
        let o = match (self.plan.tangential, self.plan.rolling, self.per.any) {
            (false, false, false) => forces::run::<false, false, false>(&pass, arrays),
            (true, false, false) => forces::run::<true, false, false>(&pass, arrays),
            (false, true, false) => forces::run::<false, true, false>(&pass, arrays),
            (true, true, false) => forces::run::<true, true, false>(&pass, arrays),
            (false, false, true) => forces::run::<false, false, true>(&pass, arrays),
            (true, false, true) => forces::run::<true, false, true>(&pass, arrays),
            (false, true, true) => forces::run::<false, true, true>(&pass, arrays),
            (true, true, true) => forces::run::<true, true, true>(&pass, arrays),
        };
        self.counters.parallel_passes += 2 * o.parallel as u64;
        self.drifted = o.drifted;
        self.counters.forces += t.elapsed();
        if self.plan.clumps {
            let t = Instant::now();
            self.bodies.reduce(&self.state, self.gravity);
            self.counters.integrate += t.elapsed();
        }
        let (pw, ww) = (o.pairs, o.walls);
        self.contacts = pw.count + ww.count;
        self.max_overlap = pw.ratio.max(ww.ratio);
        if self.max_overlap > guard::MAX_OVERLAP {
            let i = if pw.ratio >= ww.ratio { pw.at } else { ww.at };
            return Err(guard::overlap(
                &self.culprit(i, time),
                self.plan.dt,
                at_setup,
            ));
        }
        Ok(o.bad)
    }
}
