//! The force evaluation of a step, fused per particle: pair contacts over the half lists,
//! walls, gravity and, for spheres, the closing half kick of velocity Verlet.
//!
//! Serial (one thread, or too few particles to split): one pass in index order. Row i's
//! pairs (partners j > i) add to i's own sum and scatter into f[j]. When row i is reached
//! every row below it is done, so f[i] already holds all terms where i is the j side, and
//! i is finished at once: walls, gravity, kick. Kicking in place is safe because only rows
//! up to i read i's state.
//! Parallel: pass 1 over blocks of rows writes each slot's j-side force to a buffer and the
//! row's own sum to f[i]; pass 2 per particle adds its j-side slots in slot order and
//! finishes it. Both compute f[i] = (j-side terms in slot order) + (own terms in slot
//! order) with the same operations, so any thread count gives the same bits.

use super::contact::{self, PairForce, Side};
use super::integrate;
use super::neighbor::NeighborList;
use super::periodic::Periodic;
use super::state::State;
use super::walls::{self, MeshSlot, WallGeom};
use crate::math::{Real, Vec3};
use crate::scene::plan::Plan;
use rayon::prelude::*;

/// Rows per parallel task of pass 1.
const ROWS: usize = 256;
/// Particles per parallel task of pass 2.
const PARTICLES: usize = 512;
/// Below this many particles the serial pass wins even with several threads.
pub const SERIAL_BELOW: usize = 1500;

/// Contacts counted and the most overlapping one (`at`: the particle, for a pair the
/// lower index).
#[derive(Clone, Copy, Debug)]
pub struct Worst {
    pub count: usize,
    pub ratio: Real,
    pub at: usize,
}

impl Worst {
    pub const NONE: Worst = Worst {
        count: 0,
        ratio: 0.0,
        at: usize::MAX,
    };

    /// Count one contact of overlap `delta` between spheres of smaller diameter `diam`;
    /// the first of equal ratios stays (visits go in index order). Divides only near the
    /// running maximum: a ratio above it has delta > 0.999 ratio diam whatever the rounding.
    #[inline(always)]
    fn add(&mut self, delta: Real, diam: Real, at: usize) {
        self.count += 1;
        if delta > 0.999 * self.ratio * diam {
            let ratio = delta / diam;
            if ratio > self.ratio {
                self.ratio = ratio;
                self.at = at;
            }
        }
    }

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

/// The j-side share of one pair slot: force and torque on the partner j.
#[derive(Clone, Copy, Debug, Default)]
pub struct SlotForce {
    f: Vec3,
    t: Vec3,
}

/// What a force pass reads besides the particles.
pub struct Pass<'a> {
    pub plan: &'a Plan,
    pub per: &'a Periodic,
    pub walls: &'a [WallGeom],
    pub gravity: Vec3,
    /// Wall-history slots per particle, mesh-history slots per particle.
    pub n_facets: usize,
    pub mesh_slots: usize,
    pub has_mesh: bool,
    /// History advance (0 re-evaluates forces at setup without advancing it).
    pub hist_dt: Real,
    /// Kick the velocities after the forces (spheres; rigid bodies kick themselves).
    pub kick: bool,
}

/// The engine's arrays a force pass writes.
pub struct Arrays<'a> {
    pub state: &'a mut State,
    pub nl: &'a mut NeighborList,
    pub wall_hist: &'a mut [Vec3],
    pub mesh_hist: &'a mut [MeshSlot],
    pub wall_touch: &'a mut [bool],
    /// j-side buffer of the parallel passes (resized there).
    pub slots: &'a mut Vec<SlotForce>,
}

/// What a pass found: pair and wall contacts, and the first particle whose kicked state is
/// not finite or too fast.
pub struct Outcome {
    pub pairs: Worst,
    pub walls: Worst,
    pub bad: Option<usize>,
    /// Whether the work was split across threads.
    pub parallel: bool,
}

/// Read-only per-particle arrays.
#[derive(Clone, Copy)]
struct Consts<'a> {
    x: &'a [Vec3],
    radius: &'a [Real],
    template: &'a [u16],
    mass: &'a [Real],
    inv_mass: &'a [Real],
    inv_inertia: &'a [Real],
}

/// Evaluate all forces into `state.f`/`state.torque` (and kick, with `pass.kick`).
pub fn run<const T: bool, const R: bool, const P: bool>(c: &Pass, a: Arrays) -> Outcome {
    let n = a.state.len();
    if n >= SERIAL_BELOW && rayon::current_num_threads() > 1 {
        parallel::<T, R, P>(c, a)
    } else {
        serial::<T, R, P>(c, a)
    }
}

/// Row i of the half lists: the pairs (i, j > i) that touch. Returns i's own force and
/// torque sums; `jside(slot within the row, j, force)` takes each touching pair's force.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn row<const T: bool, const R: bool, const P: bool>(
    c: &Pass,
    k: &Consts,
    (v, w): (&[Vec3], &[Vec3]),
    i: usize,
    pj: &[u32],
    hist: &mut [Vec3],
    worst: &mut Worst,
    mut jside: impl FnMut(usize, usize, &PairForce),
) -> (Vec3, Vec3) {
    let (xi, ti) = (k.x[i], k.template[i]);
    let a = Side {
        v: v[i],
        w: w[i],
        r: k.radius[i],
        inv_inertia: k.inv_inertia[i],
    };
    let (mut fs, mut ts) = (Vec3::zeros(), Vec3::zeros());
    for (s, (&j, h)) in pj.iter().zip(hist.iter_mut()).enumerate() {
        let j = j as usize;
        let mut d = xi - k.x[j];
        if P {
            d = c.per.image(d);
        }
        let dist2 = d.norm_squared();
        let rs = a.r + k.radius[j];
        // Lists hold only pairs with a law, so the lookup does not fail in practice.
        let p = match c.plan.pair(ti, k.template[j]) {
            Some(p) if dist2 < rs * rs => p,
            _ => {
                if T {
                    *h = Vec3::zeros();
                }
                continue;
            }
        };
        let b = Side {
            v: v[j],
            w: w[j],
            r: k.radius[j],
            inv_inertia: k.inv_inertia[j],
        };
        let (delta, pf) = contact::pair_force::<T, R>(p, d, dist2, &a, &b, h, c.hist_dt, c.plan.dt);
        fs += pf.f;
        ts += pf.ti;
        jside(s, j, &pf);
        worst.add(delta, 2.0 * a.r.min(b.r), i);
    }
    (fs, ts)
}

fn serial<const T: bool, const R: bool, const P: bool>(c: &Pass, a: Arrays) -> Outcome {
    let State {
        x,
        v,
        w,
        f,
        torque,
        radius,
        template,
        mass,
        inv_mass,
        inv_inertia,
        ..
    } = a.state;
    let k = Consts {
        x,
        radius,
        template,
        mass,
        inv_mass,
        inv_inertia,
    };
    let nl = &mut *a.nl;
    f.fill(Vec3::zeros());
    torque.fill(Vec3::zeros());
    let (mut pairs, mut walls, mut bad) = (Worst::NONE, Worst::NONE, None);
    for i in 0..x.len() {
        let slots = nl.start[i] as usize..nl.start[i + 1] as usize;
        let (fs, ts) = row::<T, R, P>(
            c,
            &k,
            (v, w),
            i,
            &nl.pj[slots.clone()],
            &mut nl.hist[slots],
            &mut pairs,
            |_, j, pf| {
                f[j] -= pf.f;
                torque[j] += pf.tj;
            },
        );
        f[i] += fs;
        torque[i] += ts;
        let rows = (
            &mut a.wall_hist[i * c.n_facets..(i + 1) * c.n_facets],
            &mut a.mesh_hist[i * c.mesh_slots..(i + 1) * c.mesh_slots],
        );
        let body = (&mut v[i], &mut w[i], &mut f[i], &mut torque[i]);
        if finish::<T, R>(c, &k, i, body, rows, &mut a.wall_touch[i], &mut walls) && bad.is_none() {
            bad = Some(i);
        }
    }
    Outcome {
        pairs,
        walls,
        bad,
        parallel: false,
    }
}

fn parallel<const T: bool, const R: bool, const P: bool>(c: &Pass, a: Arrays) -> Outcome {
    let nl = &mut *a.nl;
    let n = a.state.len();
    a.slots.resize(nl.n_pairs(), SlotForce::default());
    let State {
        x,
        v,
        w,
        f,
        torque,
        radius,
        template,
        mass,
        inv_mass,
        inv_inertia,
        ..
    } = a.state;
    let k = Consts {
        x,
        radius,
        template,
        mass,
        inv_mass,
        inv_inertia,
    };
    // Pass 1: blocks of rows, each with its own slices of the slot arrays.
    let (start, pj) = (&nl.start, &nl.pj);
    let mut tasks = Vec::with_capacity(n.div_ceil(ROWS));
    let (mut hist, mut out) = (&mut nl.hist[..], &mut a.slots[..]);
    for ((f, t), b) in f.chunks_mut(ROWS).zip(torque.chunks_mut(ROWS)).zip(0..) {
        let i0 = b * ROWS;
        let len = (start[i0 + f.len()] - start[i0]) as usize;
        let (h, hr) = std::mem::take(&mut hist).split_at_mut(len);
        let (o, or) = std::mem::take(&mut out).split_at_mut(len);
        (hist, out) = (hr, or);
        tasks.push((i0, f, t, h, o));
    }
    let (vr, wr) = (&*v, &*w);
    let pairs = tasks
        .into_par_iter()
        .map(|(i0, f, t, h, o)| {
            let mut worst = Worst::NONE;
            let s0 = start[i0] as usize;
            for (r, (f, t)) in f.iter_mut().zip(t.iter_mut()).enumerate() {
                let i = i0 + r;
                let slots = start[i] as usize - s0..start[i + 1] as usize - s0;
                let os = &mut o[slots.clone()];
                os.fill(SlotForce::default());
                let ps = &pj[s0 + slots.start..s0 + slots.end];
                (*f, *t) = row::<T, R, P>(
                    c,
                    &k,
                    (vr, wr),
                    i,
                    ps,
                    &mut h[slots],
                    &mut worst,
                    |s, _, pf| os[s] = SlotForce { f: pf.f, t: pf.tj },
                );
            }
            worst
        })
        .reduce(|| Worst::NONE, Worst::merge);
    // Pass 2: per particle, the j-side terms in slot order, then walls, gravity, kick.
    let (slots, tstart, tpair) = (&*a.slots, &nl.tstart, &nl.tpair);
    let (nf, ms) = (c.n_facets, c.mesh_slots);
    let (walls, bad) = (
        f.par_iter_mut(),
        torque.par_iter_mut(),
        v.par_iter_mut(),
        w.par_iter_mut(),
        a.wall_hist.par_chunks_mut(nf),
        a.mesh_hist.par_chunks_mut(ms),
        a.wall_touch.par_iter_mut(),
    )
        .into_par_iter()
        .enumerate()
        .with_min_len(PARTICLES)
        .map(|(i, (f, t, v, w, wrow, mrow, touch))| {
            let (mut fs, mut ts) = (Vec3::zeros(), Vec3::zeros());
            for &s in &tpair[tstart[i] as usize..tstart[i + 1] as usize] {
                let o = &slots[s as usize];
                fs -= o.f;
                ts += o.t;
            }
            *f = fs + *f;
            *t = ts + *t;
            let mut worst = Worst::NONE;
            let bad = finish::<T, R>(c, &k, i, (v, w, f, t), (wrow, mrow), touch, &mut worst);
            (worst, bad.then_some(i))
        })
        .reduce(
            || (Worst::NONE, None),
            |(wa, ba), (wb, bb)| {
                let bad = match (ba, bb) {
                    (Some(x), Some(y)) => Some(x.min(y)),
                    (x, y) => x.or(y),
                };
                (Worst::merge(wa, wb), bad)
            },
        );
    Outcome {
        pairs,
        walls,
        bad,
        parallel: true,
    }
}

/// Walls and gravity onto particle i's complete pair sums, then (with `c.kick`) the second
/// half kick. Returns whether the kicked state is not finite or too fast.
#[inline(always)]
fn finish<const T: bool, const R: bool>(
    c: &Pass,
    k: &Consts,
    i: usize,
    (v, w, f, t): (&mut Vec3, &mut Vec3, &mut Vec3, &mut Vec3),
    (row, mesh_row): (&mut [Vec3], &mut [MeshSlot]),
    touch: &mut bool,
    worst: &mut Worst,
) -> bool {
    let (x, r, tpl, inv_i) = (k.x[i], k.radius[i], k.template[i], k.inv_inertia[i]);
    let dt = c.plan.dt;
    let before = worst.count;
    for (wi, wall) in c.walls.iter().enumerate() {
        let Some(p) = c.plan.wall(tpl, wi).filter(|_| !wall.removed) else {
            continue;
        };
        for s in 0..wall.n_facets() {
            let h = &mut row[wall.facet0 + s];
            let (d, nrm) = wall.facet(s, x);
            if d >= r {
                *h = Vec3::zeros();
                continue;
            }
            let body = (x, *v, *w, r, inv_i);
            let (fw, tw) = walls::wall_contact::<T, R>(p, wall, (d, nrm), body, h, c.hist_dt, dt);
            *f += fw;
            *t += tw;
            worst.add(r - d, 2.0 * r, i);
        }
    }
    if c.has_mesh {
        let body = (x, *v, *w, r, inv_i);
        walls::mesh_pass(c.walls, c.plan, tpl, x, r, mesh_row, |_, p, wall, m, h| {
            let contact = (r - m.overlap, m.normal);
            let (fw, tw) = walls::wall_contact::<T, R>(p, wall, contact, body, h, c.hist_dt, dt);
            *f += fw;
            *t += tw;
            worst.add(m.overlap, 2.0 * r, i);
        });
    }
    *touch = worst.count > before;
    *f += k.mass[i] * c.gravity;
    c.kick && integrate::kick(&x, (v, w), (f, t), (k.inv_mass[i], inv_i), dt)
}
