//! The force evaluation of a step, fused per particle: pair contacts over the half lists,
//! walls, gravity and, for spheres, the closing half kick of velocity Verlet.
//!
//! Serial (below `ZONED_FROM` particles): one pass in index order. Row i's pairs
//! (partners j > i) add to i's own sum and scatter into f[j]. When row i is reached every
//! row below it is done, so f[i] already holds all terms where i is the j side, and i is
//! finished at once: walls, gravity, kick. Kicking in place is safe because only rows up
//! to i read i's state.
//! Zoned (from `ZONED_FROM` particles, which are then in cell order): the particles form
//! a fixed number of zones of consecutive indices. Pass 1 runs the zones in parallel as
//! above, except that the j-side terms of pairs reaching into a later zone go to a cross
//! buffer; pass 2 per particle adds its cross terms (in slot order) and finishes it. The
//! zones depend on the particle count only, so any thread count gives the same bits.

use super::contact::{self, PairForce, Side};
use super::integrate;
use super::neighbor::NeighborList;
use super::periodic::Periodic;
use super::state::State;
use super::walls::{self, MeshSlot, WallGeom};
use crate::math::{Real, Vec3};
use crate::scene::plan::Plan;
use rayon::prelude::*;

/// Particles per parallel task of pass 2.
const PARTICLES: usize = 512;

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
    /// Cross buffer of the zoned passes (resized there).
    pub cross: &'a mut Vec<SlotForce>,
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

/// One zone of the parallel pass 1: particles `z0..z1` with their slices of the forces,
/// torques, slot history and cross buffer.
struct ZoneTask<'a> {
    z0: usize,
    z1: usize,
    f: &'a mut [Vec3],
    t: &'a mut [Vec3],
    hist: &'a mut [Vec3],
    cross: &'a mut [SlotForce],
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

/// The state as the pass reads it, and the arrays it writes: velocities, angular
/// velocities, forces and torques (the last two cleared).
fn split(st: &mut State) -> (Consts<'_>, [&mut [Vec3]; 4]) {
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
    } = st;
    f.fill(Vec3::zeros());
    torque.fill(Vec3::zeros());
    let k = Consts {
        x,
        radius,
        template,
        mass,
        inv_mass,
        inv_inertia,
    };
    (k, [v, w, f, torque])
}

/// Evaluate all forces into `state.f`/`state.torque` (and kick, with `pass.kick`).
pub fn run<const T: bool, const R: bool, const P: bool>(c: &Pass, a: Arrays) -> Outcome {
    if a.nl.zones.len() > 2 && rayon::current_num_threads() > 1 {
        parallel::<T, R, P>(c, a)
    } else {
        sequential::<T, R, P>(c, a)
    }
}

/// Slots `pj`/`hist` of row i of the half lists: the pairs (i, j > i) that touch. Adds
/// i's own terms to `own` (force, torque sums, continued in slot order across calls);
/// `jside(slot within pj, j, force)` takes each touching pair's force.
///
/// In chunks of [`SCREEN`] slots, two phases: a screen on positions, branch-free, keeps the
/// touching slots and clears the others' history (a settled bed's list has about as many
/// touching as non-touching slots, in no predictable pattern, so a branch per slot
/// mispredicts often); then the law runs over the kept slots in slot order, the sums those
/// of one loop over the slots.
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
    own: &mut (Vec3, Vec3),
    kept: &mut Kept,
    mut jside: impl FnMut(usize, usize, &PairForce),
) {
    let (xi, ti) = (k.x[i], k.template[i]);
    let a = Side {
        v: v[i],
        w: w[i],
        r: k.radius[i],
        inv_inertia: k.inv_inertia[i],
    };
    // Chunks by hand: `chunks().zip().enumerate()` costs more to set up than a short row's
    // whole screen.
    let mut c0 = 0;
    while c0 < pj.len() {
        let c1 = pj.len().min(c0 + SCREEN);
        let (pj, hist) = (&pj[c0..c1], &mut hist[c0..c1]);
        let mut n = 0;
        for (s, (&j, h)) in pj.iter().zip(hist.iter_mut()).enumerate() {
            let j = j as usize;
            let d = separation::<P>(c, xi, k.x[j]);
            let dist2 = d.norm_squared();
            let rs = a.r + k.radius[j];
            let touch = touch_mask(dist2, rs * rs);
            // n <= s < SCREEN: the mask only tells the compiler so (no bounds check).
            kept[n & (SCREEN - 1)] = (s as u8, d, dist2);
            n += (touch & 1) as usize;
            if T {
                *h = h.map(|a| Real::from_bits(a.to_bits() & touch));
            }
        }
        for &(s, d, dist2) in &kept[..n] {
            let s = s as usize;
            let j = pj[s] as usize;
            // Lists hold only pairs with a law, so the lookup does not fail in practice.
            let Some(p) = c.plan.pair(ti, k.template[j]) else {
                continue;
            };
            let b = Side {
                v: v[j],
                w: w[j],
                r: k.radius[j],
                inv_inertia: k.inv_inertia[j],
            };
            let (delta, pf) = contact::pair_force::<T, R>(
                p,
                d,
                dist2,
                &a,
                &b,
                &mut hist[s],
                c.hist_dt,
                c.plan.dt,
            );
            own.0 += pf.f;
            own.1 += pf.ti;
            jside(c0 + s, j, &pf);
            // Radii are finite: a plain compare, not `min`'s NaN handling.
            worst.add(delta, 2.0 * if a.r < b.r { a.r } else { b.r }, i);
        }
        c0 = c1;
    }
}

/// Slots screened at a time in [`row`] (a row of a settled bed holds about four).
const SCREEN: usize = 32;

/// The touching slots of a screened chunk: the slot in the chunk, the separation x_i - x_j
/// and its square. One buffer per pass, reused by every row (a fresh one per row would be
/// cleared per row).
type Kept = [(u8, Vec3, Real); SCREEN];

fn kept_buffer() -> Kept {
    [(0, Vec3::zeros(), 0.0); SCREEN]
}

/// All bits set if `dist2 < rs2`, else none, from the sign of the difference (exact: it
/// is zero only for equal operands; a NaN separation may count as touching, but the guard
/// stops a run whose positions are not finite the step before). Integer arithmetic, so
/// that the compiler does not turn its uses back into branches, as it does with a bool.
#[inline(always)]
fn touch_mask(dist2: Real, rs2: Real) -> u64 {
    (((dist2 - rs2).to_bits() as i64) >> 63) as u64
}

/// x_i - x_j, the minimum image with periodic axes (`P`).
#[inline(always)]
fn separation<const P: bool>(c: &Pass, xi: Vec3, xj: Vec3) -> Vec3 {
    let d = xi - xj;
    if P { c.per.image(d) } else { d }
}

/// Row i's pairs: the j-side terms of partners in its zone scatter into `f`/`t` (slices
/// starting at particle `base`), those of partners in later zones go to `out` (row i's
/// cross entries); i's own sums are added last, to f[i].
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pairs_of<const T: bool, const R: bool, const P: bool>(
    c: &Pass,
    k: &Consts,
    vw: (&[Vec3], &[Vec3]),
    i: usize,
    base: usize,
    (inside, beyond): (&[u32], &[u32]),
    hist: &mut [Vec3],
    (f, t): (&mut [Vec3], &mut [Vec3]),
    out: &mut [SlotForce],
    worst: &mut Worst,
    kept: &mut Kept,
) {
    let mut own = (Vec3::zeros(), Vec3::zeros());
    let (hi, hb) = hist.split_at_mut(inside.len());
    row::<T, R, P>(
        c,
        k,
        vw,
        i,
        inside,
        hi,
        worst,
        &mut own,
        kept,
        |_, j, pf| {
            f[j - base] -= pf.f;
            t[j - base] += pf.tj;
        },
    );
    // Most rows reach no later zone.
    if !beyond.is_empty() {
        out.fill(SlotForce::default());
        row::<T, R, P>(
            c,
            k,
            vw,
            i,
            beyond,
            hb,
            worst,
            &mut own,
            kept,
            |s, _, pf| {
                out[s] = SlotForce { f: pf.f, t: pf.tj };
            },
        );
    }
    f[i - base] += own.0;
    t[i - base] += own.1;
}

/// All zones in order, each particle finished right after its row: when row i is reached,
/// the rows of its zone below it have scattered into f[i] and the earlier zones have
/// written its cross terms, so f[i] is complete. The sums are those of [`parallel`].
fn sequential<const T: bool, const R: bool, const P: bool>(c: &Pass, a: Arrays) -> Outcome {
    let nl = &mut *a.nl;
    a.cross.resize(nl.cin.len(), SlotForce::default());
    let (k, [v, w, f, torque]) = split(a.state);
    let (nf, ms) = (c.n_facets, c.mesh_slots);
    let (mut pairs, mut walls, mut bad) = (Worst::NONE, Worst::NONE, None);
    let mut kept = kept_buffer();
    for i in 0..k.x.len() {
        let (inside, beyond) = (
            nl.start[i] as usize..nl.split[i] as usize,
            nl.split[i] as usize..nl.start[i + 1] as usize,
        );
        let e = nl.cross0[i] as usize;
        pairs_of::<T, R, P>(
            c,
            &k,
            (v, w),
            i,
            0,
            (&nl.pj[inside.clone()], &nl.pj[beyond.clone()]),
            &mut nl.hist[inside.start..beyond.end],
            (f, torque),
            &mut a.cross[e..e + beyond.len()],
            &mut pairs,
            &mut kept,
        );
        let (fx, tx) = cross_terms(
            a.cross,
            &nl.cin[nl.cin0[i] as usize..nl.cin0[i + 1] as usize],
        );
        f[i] = fx + f[i];
        torque[i] = tx + torque[i];
        let rows = (
            &mut a.wall_hist[i * nf..(i + 1) * nf],
            &mut a.mesh_hist[i * ms..(i + 1) * ms],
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

/// The j-side force and torque of a particle's cross entries, summed in entry order.
#[inline(always)]
fn cross_terms(cross: &[SlotForce], entries: &[u32]) -> (Vec3, Vec3) {
    let (mut fs, mut ts) = (Vec3::zeros(), Vec3::zeros());
    for &e in entries {
        let o = &cross[e as usize];
        fs -= o.f;
        ts += o.t;
    }
    (fs, ts)
}

/// Pass 1 over the zones in parallel, pass 2 over chunks of particles in parallel.
fn parallel<const T: bool, const R: bool, const P: bool>(c: &Pass, a: Arrays) -> Outcome {
    let nl = &mut *a.nl;
    a.cross.resize(nl.cin.len(), SlotForce::default());
    let (k, [v, w, f, torque]) = split(a.state);
    // Pass 1: each zone with its own slices of the forces, the history and the buffer.
    let (start, split, pj, cross0) = (&nl.start, &nl.split, &nl.pj, &nl.cross0);
    let mut tasks = Vec::with_capacity(nl.zones.len() - 1);
    let (mut fr, mut tr, mut hr, mut cr) = (
        &mut f[..],
        &mut torque[..],
        &mut nl.hist[..],
        &mut a.cross[..],
    );
    for z in nl.zones.windows(2) {
        let (z0, z1) = (z[0] as usize, z[1] as usize);
        let (fz, rest) = std::mem::take(&mut fr).split_at_mut(z1 - z0);
        fr = rest;
        let (tz, rest) = std::mem::take(&mut tr).split_at_mut(z1 - z0);
        tr = rest;
        let (hz, rest) = std::mem::take(&mut hr).split_at_mut((start[z1] - start[z0]) as usize);
        hr = rest;
        let (cz, rest) = std::mem::take(&mut cr).split_at_mut((cross0[z1] - cross0[z0]) as usize);
        cr = rest;
        tasks.push(ZoneTask {
            z0,
            z1,
            f: fz,
            t: tz,
            hist: hz,
            cross: cz,
        });
    }
    let (vr, wr) = (&*v, &*w);
    let zone = |z: ZoneTask| {
        let (mut worst, mut kept) = (Worst::NONE, kept_buffer());
        let (s0, e0) = (start[z.z0] as usize, cross0[z.z0] as usize);
        for i in z.z0..z.z1 {
            let (inside, beyond) = (
                start[i] as usize..split[i] as usize,
                split[i] as usize..start[i + 1] as usize,
            );
            let e = cross0[i] as usize - e0;
            pairs_of::<T, R, P>(
                c,
                &k,
                (vr, wr),
                i,
                z.z0,
                (&pj[inside.clone()], &pj[beyond.clone()]),
                &mut z.hist[inside.start - s0..beyond.end - s0],
                (&mut *z.f, &mut *z.t),
                &mut z.cross[e..e + beyond.len()],
                &mut worst,
                &mut kept,
            );
        }
        worst
    };
    let pairs = tasks
        .into_par_iter()
        .map(zone)
        .reduce(|| Worst::NONE, Worst::merge);
    // Pass 2: per particle, its cross terms in slot order, then walls, gravity, kick; in
    // chunks, each a plain loop (a zip of seven per-item producers costs more than the work).
    let (cross, cin0, cin) = (&*a.cross, &nl.cin0, &nl.cin);
    let (nf, ms) = (c.n_facets, c.mesh_slots);
    let chunk = PARTICLES;
    let (walls, bad) = (
        f.par_chunks_mut(chunk),
        torque.par_chunks_mut(chunk),
        v.par_chunks_mut(chunk),
        w.par_chunks_mut(chunk),
        a.wall_hist.par_chunks_mut(chunk * nf),
        a.mesh_hist.par_chunks_mut(chunk * ms),
        a.wall_touch.par_chunks_mut(chunk),
    )
        .into_par_iter()
        .enumerate()
        .map(|(b, (f, t, v, w, wh, mh, touch))| {
            let (mut worst, mut bad) = (Worst::NONE, None);
            for r in 0..f.len() {
                let i = b * chunk + r;
                let (fx, tx) = cross_terms(cross, &cin[cin0[i] as usize..cin0[i + 1] as usize]);
                f[r] = fx + f[r];
                t[r] = tx + t[r];
                let body = (&mut v[r], &mut w[r], &mut f[r], &mut t[r]);
                let rows = (&mut wh[r * nf..(r + 1) * nf], &mut mh[r * ms..(r + 1) * ms]);
                if finish::<T, R>(c, &k, i, body, rows, &mut touch[r], &mut worst) && bad.is_none()
                {
                    bad = Some(i);
                }
            }
            (worst, bad)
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
