//! The force evaluation of a step, fused per particle: pair contacts over the half lists,
//! walls, gravity and, for spheres, the closing half kick of velocity Verlet.
//!
//! Pairs go in batches: the slots are screened on positions as one stream across rows,
//! the touching ones gathered into a [`Batch`], the law run over it four contacts at a time
//! (lanes.rs), and the results applied in list order: each pair of row i (partner j > i)
//! adds into f[i] and f[j] straight away (a running sum per row, added at the row's end,
//! ran the 20,000 bed's force pass about 6 % slower).
//! Serial (below `ZONED_FROM` particles): one pass in index order. When row i has been
//! applied every row below it has been too, so f[i] holds all terms where i is the j side,
//! and i is finished once the batch's rows are applied: walls, gravity, kick (particles
//! near a wall after the others, see [`finish_range`]). Kicking in place is safe because
//! only rows up to i read i's state, and they were gathered before.
//! Zoned (from `ZONED_FROM` particles, which are then in cell order): the particles form
//! a fixed number of zones of consecutive indices. Pass 1 runs the zones in parallel as
//! above, except that the j-side terms of pairs reaching into a later zone go to a cross
//! buffer; pass 2 per particle adds its cross terms (in slot order) and finishes it. The
//! zones depend on the particle count and the lists only, so any thread count gives the
//! same bits.

use super::lanes::{self, Batch};
use super::neighbor::NeighborList;
use super::periodic::Periodic;
use super::screen;
use super::state::State;
use super::walls::{self, FacetRef, MeshSlot, NEAR_BLOCK, Reach, WallGeom, WallLanes};
use super::{guard, integrate};
use crate::math::{Real, Vec3};
use crate::scene::Aabb;
use crate::scene::plan::{OneSize, Plan};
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

    /// Count one contact of overlap `delta` between spheres of smaller diameter `diam`.
    #[inline(always)]
    fn add(&mut self, delta: Real, diam: Real, at: usize) {
        self.count += 1;
        self.compare(delta, diam, at);
    }

    /// Keep the contact if it overlaps most so far; the first of equal ratios stays (visits
    /// go in index order). Divides only near the running maximum: a ratio above it has
    /// delta > 0.999 ratio diam whatever the rounding.
    #[inline(always)]
    fn compare(&mut self, delta: Real, diam: Real, at: usize) {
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
    /// The live walls' facets in wall order ([`WallGeom::facets`]).
    pub facets: &'a [FacetRef],
    /// The same facets when all are planes or cylinders, for the blocks' wall test.
    pub wall_lanes: &'a WallLanes,
    pub gravity: Vec3,
    /// Wall-history slots per particle, mesh-history slots per particle.
    pub n_facets: usize,
    pub mesh_slots: usize,
    pub has_mesh: bool,
    /// History advance (0 re-evaluates forces at setup without advancing it).
    pub hist_dt: Real,
    /// Kick the velocities after the forces (spheres; rigid bodies kick themselves).
    pub kick: bool,
    /// With `kick`: drift ahead, i.e. also make the next step's first half kick and drift
    /// (`integrate::drift`, the removal box given) of each chunk the zoned pass finishes in
    /// parallel, while it is in cache; see [`Outcome::drifted`]. The sequential pass does
    /// not drift (its separate sweep is cheaper than drifting behind its finish).
    pub ahead: Option<&'a Aabb>,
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
    /// One batch per zone, kept between passes (23 KB each: zeroing them per pass was a
    /// third of a small scene's memset).
    pub batches: &'a mut Vec<Batch>,
    /// Positions at the last neighbour build, which the drift shifts with a wrap.
    pub x_build: &'a mut [Vec3],
}

/// What a pass found: pair and wall contacts, and the first particle whose kicked state is
/// not finite or too fast.
pub struct Outcome {
    pub pairs: Worst,
    pub walls: Worst,
    pub bad: Option<usize>,
    /// Whether the work was split across threads.
    pub parallel: bool,
    /// When the pass drifted ahead ([`Pass::ahead`]): the drift's largest squared
    /// displacement and particles outside, as `integrate::initial` returns them. A pair
    /// overlap past the guard stops all drifting, a chunk with a wall overlap past it or a
    /// kicked state not finite or too fast is not drifted: the guard's diagnostic reads its
    /// culprit as it is (the step fails then; a partner in another chunk may read half a
    /// step on).
    pub drifted: Option<(Real, usize)>,
}

/// One zone's rows: particles `z0..z1` with their slices of the forces and torques (from
/// particle `z0`), the slot history (from slot `s0`) and the cross buffer (from entry `e0`).
struct ZoneTask<'a> {
    z0: usize,
    z1: usize,
    s0: usize,
    e0: usize,
    f: &'a mut [Vec3],
    t: &'a mut [Vec3],
    hist: &'a mut [Vec3],
    cross: &'a mut [SlotForce],
}

/// Per-particle arrays the pass only reads (the positions are apart: a pass that drifts
/// ahead writes them behind its finish).
#[derive(Clone, Copy)]
struct Consts<'a> {
    radius: &'a [Real],
    template: &'a [u16],
    mass: &'a [Real],
    inv_mass: &'a [Real],
    inv_inertia: &'a [Real],
}

/// The positions, what else of the state the pass reads, and the arrays it writes:
/// velocities, angular velocities, forces and torques (the last two to be cleared by the
/// pass).
fn split(st: &mut State) -> (&mut [Vec3], Consts<'_>, [&mut [Vec3]; 4]) {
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
    let k = Consts {
        radius,
        template,
        mass,
        inv_mass,
        inv_inertia,
    };
    (x, k, [v, w, f, torque])
}

/// Evaluate all forces into `state.f`/`state.torque` (and kick, with `pass.kick`).
pub fn run<const T: bool, const R: bool, const P: bool>(c: &Pass, a: Arrays) -> Outcome {
    if a.nl.zones.len() > 2 && rayon::current_num_threads() > 1 {
        parallel::<T, R, P>(c, a)
    } else {
        sequential::<T, R, P>(c, a)
    }
}

/// Set in [`Batch::dst`] when a lane's j-side goes to the cross buffer.
const BEYOND: u32 = 1 << 31;

/// The half lists as a pass reads them.
#[derive(Clone, Copy)]
struct Lists<'a> {
    start: &'a [u32],
    pi: &'a [u32],
    split: &'a [u32],
    pj: &'a [u32],
    cross0: &'a [u32],
}

/// Where a zone's rows stand: slots below `slot` are screened, rows below `next` wholly,
/// rows below `done` are complete (their pairs applied).
struct Cursor {
    slot: usize,
    next: usize,
    done: usize,
}

impl Cursor {
    /// At the zone's first row and slot.
    fn new(z: &ZoneTask) -> Cursor {
        Cursor {
            slot: z.s0,
            next: z.z0,
            done: z.z0,
        }
    }

    /// Screen the zone's slots from `slot` on into the batch, as many as it can take, in
    /// the order of the lists (rows ascending, partners ascending), across rows: first the
    /// screen on positions (screen.rs) keeps the touching slots and clears the others'
    /// history; then the kept slots' inputs go into the batch.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn fill<const T: bool, const P: bool>(
        &mut self,
        c: &Pass,
        k: &Consts,
        (x, v, w): (&[Vec3], &[Vec3], &[Vec3]),
        l: &Lists,
        z: &mut ZoneTask,
        b: &mut Batch,
    ) {
        let q0 = b.n;
        let reads = screen::Reads {
            per: c.per,
            x,
            radius: k.radius,
            rs: c.plan.uniform_sphere.map(|s| s.radius + s.radius),
            pi: l.pi,
            pj: l.pj,
        };
        let span = (self.slot, l.start[z.z1] as usize);
        let s1 = screen::run::<T, P>(&reads, span, (&mut *z.hist, z.s0), b);
        // Sizes and laws per lane only where the batch does not hold them for all (a loop
        // of its own: tested per lane, the flags cost more than the work of one size).
        if !b.sized || b.uniform.is_none() {
            for q in q0..b.n {
                let (i, j) = (b.row[q] as usize, b.part[q] as usize);
                if !b.sized {
                    lanes::set(&mut b.ri, q, k.radius[i]);
                    lanes::set(&mut b.rj, q, k.radius[j]);
                    lanes::set(&mut b.inv_i, q, k.inv_inertia[i] + k.inv_inertia[j]);
                }
                if b.uniform.is_none() {
                    b.set_pair(q, k.template[i], k.template[j]);
                }
            }
        }
        for q in q0..b.n {
            let (s, i, j) = (b.slot[q] as usize, b.row[q] as usize, b.part[q] as usize);
            let sp = l.split[i] as usize;
            b.slot[q] = (s - z.s0) as u32;
            b.dst[q] = if s < sp {
                // The j-side terms are added after the law: their lines are asked for now
                // (the 20,000 bed 3.7-5 % faster, the 2,000 bed 1.7 %).
                prefetch(z.f.as_ptr().wrapping_add(j - z.z0));
                prefetch(z.t.as_ptr().wrapping_add(j - z.z0));
                (j - z.z0) as u32
            } else {
                (l.cross0[i] as usize - z.e0 + s - sp) as u32 | BEYOND
            };
        }
        lanes::motion(b, q0, (v, w), z.hist);
        self.slot = s1;
        while self.next < z.z1 && l.start[self.next + 1] as usize <= s1 {
            self.next += 1;
        }
    }

    /// Run the law over the batch and apply it in lane order (rows ascending, slots
    /// ascending within a row): i's terms and the j-side terms into the zone's forces (the
    /// j side of a partner in a later zone into the cross buffer), the history. Returns
    /// the rows completed.
    #[inline(always)]
    fn apply<const T: bool, const R: bool>(
        &mut self,
        c: &Pass,
        z: &mut ZoneTask,
        b: &mut Batch,
        worst: &mut Worst,
    ) -> std::ops::Range<usize> {
        lanes::law::<T, R>(b, c.hist_dt, c.plan.dt);
        let first = self.done;
        let lane3 = |col: &lanes::Col3, q| {
            Vec3::new(
                lanes::get(&col[0], q),
                lanes::get(&col[1], q),
                lanes::get(&col[2], q),
            )
        };
        let n = b.n.min(lanes::CAP);
        worst.count += n;
        for q in 0..n {
            let i = b.row[q] as usize;
            let (f, ti, tj) = (lane3(&b.f, q), lane3(&b.ti, q), lane3(&b.tj, q));
            z.f[i - z.z0] += f;
            z.t[i - z.z0] += ti;
            let dst = b.dst[q];
            if dst & BEYOND == 0 {
                z.f[dst as usize] -= f;
                z.t[dst as usize] += tj;
            } else {
                z.cross[(dst & !BEYOND) as usize] = SlotForce { f, t: tj };
            }
            if T {
                z.hist[b.slot[q] as usize] = lane3(&b.hist, q);
            }
            worst.compare(lanes::get(&b.delta, q), lanes::get(&b.diam, q), i);
        }
        b.n = 0;
        self.done = self.next;
        first..self.done
    }
}

/// Ask for the cache line at `p` ahead of its use (x86-64; elsewhere nothing). A pointer,
/// not a reference: no bounds check for a hint.
#[inline(always)]
fn prefetch<T>(p: *const T) {
    // SAFETY: SSE, which the prefetch needs, is part of x86-64; a prefetch reads nothing
    // and faults on no address.
    #[cfg(target_arch = "x86_64")]
    unsafe {
        std::arch::x86_64::_mm_prefetch(p.cast::<i8>(), std::arch::x86_64::_MM_HINT_T0);
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// All zones in order as one, each particle finished once its row is: when row i is
/// complete, the rows below it have scattered into f[i] and written its cross terms, so
/// f[i] is complete. The sums are those of [`parallel`].
fn sequential<const T: bool, const R: bool, const P: bool>(c: &Pass, a: Arrays) -> Outcome {
    let nl = &mut *a.nl;
    a.cross.resize(nl.cin.len(), SlotForce::default());
    let (x, k, [v, w, f, torque]) = split(a.state);
    f.fill(Vec3::zeros());
    torque.fill(Vec3::zeros());
    let lists = Lists {
        start: &nl.start,
        pi: &nl.pi,
        split: &nl.split,
        pj: &nl.pj,
        cross0: &nl.cross0,
    };
    let n = x.len();
    let mut z = ZoneTask {
        z0: 0,
        z1: n,
        s0: 0,
        e0: 0,
        f,
        t: torque,
        hist: &mut nl.hist,
        cross: a.cross,
    };
    let mut pairs = Worst::NONE;
    let mut fin = Finish::NEW;
    let batch = &mut batches(c, a.batches, 1)[0];
    // Non-touching slots of later zones give nothing.
    z.cross.fill(SlotForce::default());
    let mut cur = Cursor::new(&z);
    // One zone has no cross entries.
    let zoned = !nl.cin.is_empty();
    while cur.done < n {
        cur.fill::<T, P>(c, &k, (x, v, w), &lists, &mut z, batch);
        let done = cur.apply::<T, R>(c, &mut z, batch, &mut pairs);
        let cross = zoned.then_some((&*z.cross, &nl.cin0[..], &nl.cin[..]));
        let mut rows = Rows {
            i0: 0,
            x,
            v,
            w,
            f: z.f,
            t: z.t,
            wall_hist: a.wall_hist,
            mesh_hist: a.mesh_hist,
            touch: a.wall_touch,
        };
        finish_range::<T, R>(c, &k, cross, done, &mut rows, &mut fin);
    }
    Outcome {
        pairs,
        walls: fin.walls,
        bad: fin.bad,
        parallel: false,
        drifted: None,
    }
}

/// The first `n` kept batches, empty, made for this plan's constants where missing (lanes
/// left from a previous pass are overwritten before they are read).
fn batches<'b>(c: &Pass, kept: &'b mut Vec<Batch>, n: usize) -> &'b mut [Batch] {
    while kept.len() < n {
        let (one, plan) = (c.plan.uniform_sphere, c.plan);
        let batch = Batch::new(plan.uniform_pair).shared(plan.shared_pair);
        kept.push(batch.sized(one).laws(&plan.pair, plan.n_types));
    }
    let kept = &mut kept[..n];
    kept.iter_mut().for_each(|b| b.n = 0);
    kept
}

/// The cross buffer and the entries aimed at each particle, `cin[cin0[i]..cin0[i + 1]]`.
type Cross<'a> = (&'a [SlotForce], &'a [u32], &'a [u32]);

/// Add the j-side force and torque of particle i's cross entries, summed in entry order, to
/// its sums. Most particles have none: those are skipped before the entries are sliced.
#[inline(always)]
fn add_cross((cross, cin0, cin): Cross, i: usize, (f, t): (&mut Vec3, &mut Vec3)) {
    let (e0, e1) = (cin0[i] as usize, cin0[i + 1] as usize);
    if e0 == e1 {
        return;
    }
    let (mut fs, mut ts) = (Vec3::zeros(), Vec3::zeros());
    for &e in &cin[e0..e1] {
        let o = &cross[e as usize];
        fs -= o.f;
        ts += o.t;
    }
    *f = fs + *f;
    *t = ts + *t;
}

/// Pass 1 over the zones in parallel, pass 2 over chunks of particles in parallel.
fn parallel<const T: bool, const R: bool, const P: bool>(c: &Pass, a: Arrays) -> Outcome {
    let nl = &mut *a.nl;
    a.cross.resize(nl.cin.len(), SlotForce::default());
    let (x, k, [v, w, f, torque]) = split(a.state);
    // The zones clear the forces, so they must cover every particle (the lists are rebuilt
    // before a pass whenever particles were added or removed).
    debug_assert_eq!(nl.zones.last().map(|&z| z as usize), Some(f.len()));
    // Pass 1: each zone with its own slices of the forces, the history and the buffer.
    let lists = Lists {
        start: &nl.start,
        pi: &nl.pi,
        split: &nl.split,
        pj: &nl.pj,
        cross0: &nl.cross0,
    };
    let mut tasks = Vec::with_capacity(nl.zones.len() - 1);
    let mut kept = batches(c, a.batches, nl.zones.len() - 1).iter_mut();
    let (mut fr, mut tr, mut hr, mut cr) = (
        &mut f[..],
        &mut torque[..],
        &mut nl.hist[..],
        &mut a.cross[..],
    );
    for z in nl.zones.windows(2) {
        let (z0, z1) = (z[0] as usize, z[1] as usize);
        let (s0, e0) = (lists.start[z0] as usize, lists.cross0[z0] as usize);
        let (fz, rest) = std::mem::take(&mut fr).split_at_mut(z1 - z0);
        fr = rest;
        let (tz, rest) = std::mem::take(&mut tr).split_at_mut(z1 - z0);
        tr = rest;
        let (hz, rest) = std::mem::take(&mut hr).split_at_mut(lists.start[z1] as usize - s0);
        hr = rest;
        let (cz, rest) = std::mem::take(&mut cr).split_at_mut(lists.cross0[z1] as usize - e0);
        cr = rest;
        let zone = ZoneTask {
            z0,
            z1,
            s0,
            e0,
            f: fz,
            t: tz,
            hist: hz,
            cross: cz,
        };
        tasks.push((zone, kept.next().expect("a batch per zone")));
    }
    let (xr, vr, wr) = (&*x, &*v, &*w);
    let zone = |(mut z, batch): (ZoneTask, &mut Batch)| {
        let mut worst = Worst::NONE;
        // Each zone clears its own rows (the zones cover all particles): in parallel, and
        // into the cache just before the pass writes them.
        z.f.fill(Vec3::zeros());
        z.t.fill(Vec3::zeros());
        z.cross.fill(SlotForce::default());
        let mut cur = Cursor::new(&z);
        while cur.done < z.z1 {
            cur.fill::<T, P>(c, &k, (xr, vr, wr), &lists, &mut z, batch);
            cur.apply::<T, R>(c, &mut z, batch, &mut worst);
        }
        worst
    };
    let pairs = tasks
        .into_par_iter()
        .map(zone)
        .reduce(|| Worst::NONE, Worst::merge);
    // Pass 2: per particle, its cross terms in slot order, then walls, gravity, kick; in
    // chunks, each a plain loop (a zip of eight per-item producers costs more than the work).
    // Drifting ahead, each chunk then drifts: pass 1 has read every position it needs.
    let (cross, cin0, cin) = (&*a.cross, &nl.cin0, &nl.cin);
    let (nf, ms) = (c.n_facets, c.mesh_slots);
    let chunk = PARTICLES;
    let ahead = c.ahead.filter(|_| pairs.ratio <= guard::MAX_OVERLAP);
    let (walls, bad, drifted) = (
        (x.par_chunks_mut(chunk), a.x_build.par_chunks_mut(chunk)),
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
        .map(|(b, ((x, xb), f, t, v, w, wall_hist, mesh_hist, touch))| {
            let i0 = b * chunk;
            let n = f.len();
            let mut rows = Rows {
                i0,
                x,
                v,
                w,
                f,
                t,
                wall_hist,
                mesh_hist,
                touch,
            };
            let mut fin = Finish::NEW;
            let cross = Some((&cross[..], &cin0[..], &cin[..]));
            finish_range::<T, R>(c, &k, cross, i0..i0 + n, &mut rows, &mut fin);
            let drifted = ahead
                .filter(|_| fin.bad.is_none() && fin.walls.ratio <= guard::MAX_OVERLAP)
                .map(|removal| {
                    let masses = (k.mass, k.inv_mass, k.inv_inertia);
                    let inv = integrate::Masses::of(c.plan.uniform_sphere, masses, i0..i0 + n);
                    let moving = (rows.x, rows.v, rows.w, xb);
                    let bounds = (removal, c.per);
                    integrate::drift(moving, (rows.f, rows.t, inv), bounds, c.plan.dt)
                });
            (fin.walls, fin.bad, drifted)
        })
        .reduce(
            || (Worst::NONE, None, Some((0.0, 0))),
            |(wa, ba, da), (wb, bb, db)| {
                let bad = match (ba, bb) {
                    (Some(x), Some(y)) => Some(x.min(y)),
                    (x, y) => x.or(y),
                };
                let drifted = da.zip(db).map(|(a, b)| integrate::join(a, b));
                (Worst::merge(wa, wb), bad, drifted)
            },
        );
    Outcome {
        pairs,
        walls,
        bad,
        parallel: true,
        drifted: if ahead.is_some() { drifted } else { None },
    }
}

/// The wall test's bits of the block of [`NEAR_BLOCK`] particles holding the last one
/// asked for (blocks start at multiples of it, so the passes' chunks share them).
struct Near {
    block: usize,
    bits: u64,
}

impl Near {
    const NONE: Near = Near {
        block: usize::MAX,
        bits: 0,
    };

    /// Whether particle i may be within reach of a facet (always when the lanes are not in
    /// use).
    #[inline(always)]
    fn of(&mut self, c: &Pass, k: &Consts, (x, i0): (&[Vec3], usize), i: usize) -> bool {
        let b = i / NEAR_BLOCK;
        if b != self.block {
            let s = b * NEAR_BLOCK;
            let e = (s + NEAR_BLOCK).min(i0 + x.len());
            let r = match c.plan.uniform_sphere {
                Some(o) => Reach::One(o.radius),
                None => Reach::Each(&k.radius[s..e]),
            };
            let x = &x[s - i0..e - i0];
            (self.block, self.bits) = (b, c.wall_lanes.near_block(x, r));
        }
        self.bits >> (i % NEAR_BLOCK) & 1 != 0
    }

    /// Whether none of particles i..i + 4 may be (false where they straddle two blocks).
    #[inline(always)]
    fn none_of_four(&mut self, c: &Pass, k: &Consts, x: (&[Vec3], usize), i: usize) -> bool {
        if i / NEAR_BLOCK != (i + 3) / NEAR_BLOCK {
            return false;
        }
        self.of(c, k, x, i);
        self.bits >> (i % NEAR_BLOCK) & 0b1111 == 0
    }
}

/// The arrays the finish of a run of particles reads or writes, from particle `i0` on:
/// positions, velocities, angular velocities, forces, torques, wall and mesh history rows,
/// wall touches.
struct Rows<'a> {
    i0: usize,
    x: &'a mut [Vec3],
    v: &'a mut [Vec3],
    w: &'a mut [Vec3],
    f: &'a mut [Vec3],
    t: &'a mut [Vec3],
    wall_hist: &'a mut [Vec3],
    mesh_hist: &'a mut [MeshSlot],
    touch: &'a mut [bool],
}

/// What the finish carries from run to run: the wall test's block, the wall contacts
/// (count and worst), the lowest particle the kick left not finite or too fast.
struct Finish {
    near: Near,
    walls: Worst,
    bad: Option<usize>,
}

impl Finish {
    const NEW: Finish = Finish {
        near: Near::NONE,
        walls: Worst::NONE,
        bad: None,
    };
}

/// Particles finished, then those near a wall, per round: at most this many wait.
const WALLED: usize = 64;
/// Set in a waiting particle's entry when its facets are to be tested.
const FACETS: u32 = 1 << 31;

/// Finish particles `range`, whose pair sums are complete: add their cross terms (`cross`:
/// the buffer and the entries aimed at each particle, `cin0`, `cin`), then walls, gravity
/// and (with `c.kick`) the closing half kick. A particle away from every wall, and away
/// the step before (its histories are zero), is finished at once; the others wait for the
/// round's end and are finished in order in a loop of their own. Inlined into one loop,
/// the wall code's registers were spilled and reloaded around every particle; out of line,
/// the call cost as much where every particle has walls to test (the drum). The order does
/// not matter: each particle's terms are its own, summed in the same order either way.
#[inline(always)]
fn finish_range<const T: bool, const R: bool>(
    c: &Pass,
    k: &Consts,
    cross: Option<Cross>,
    range: std::ops::Range<usize>,
    o: &mut Rows,
    s: &mut Finish,
) {
    let (nf, ms) = (c.n_facets, c.mesh_slots);
    let cl = Closing {
        one: c.plan.uniform_sphere,
        gravity: c.gravity,
        dt: c.plan.dt,
        kick: c.kick,
    };
    let mut i = range.start;
    while i < range.end {
        let mut walled = [0u32; WALLED];
        let mut n = 0;
        while i < range.end && n < WALLED {
            let r = i - o.i0;
            // Four at once where none is near a wall.
            if i + 4 <= range.end
                && !c.has_mesh
                && !o.touch[r..r + 4].contains(&true)
                && s.near.none_of_four(c, k, (o.x, o.i0), i)
            {
                if let Some(cross) = cross {
                    for q in 0..4 {
                        add_cross(cross, i + q, (&mut o.f[r + q], &mut o.t[r + q]));
                    }
                }
                let body = (
                    &mut o.v[r..r + 4],
                    &mut o.w[r..r + 4],
                    &mut o.f[r..r + 4],
                    &o.t[r..r + 4],
                );
                let masses =
                    integrate::Masses::of(cl.one, (k.mass, k.inv_mass, k.inv_inertia), i..i + 4);
                let bad = integrate::close_four(body, masses, cl.gravity, cl.dt, cl.kick);
                if bad != 0 {
                    flag(&mut s.bad, i + bad.trailing_zeros() as usize);
                }
                i += 4;
                continue;
            }
            if let Some(cross) = cross {
                add_cross(cross, i, (&mut o.f[r], &mut o.t[r]));
            }
            let facets = o.touch[r] || s.near.of(c, k, (o.x, o.i0), i);
            if facets || c.has_mesh {
                walled[n] = i as u32 | if facets { FACETS } else { 0 };
                n += 1;
            } else {
                let body = (&mut o.v[r], &mut o.w[r], &mut o.f[r], &mut o.t[r]);
                close(&cl, k, i, body, &mut s.bad);
            }
            i += 1;
        }
        for &e in &walled[..n] {
            let (i, facets) = ((e & !FACETS) as usize, e & FACETS != 0);
            let r = i - o.i0;
            let rows = (
                &mut o.wall_hist[r * nf..(r + 1) * nf],
                &mut o.mesh_hist[r * ms..(r + 1) * ms],
            );
            let body = (o.x[r], &o.v[r], &o.w[r]);
            let before = s.walls.count;
            let sums = (&mut o.f[r], &mut o.t[r]);
            wall_terms::<T, R>(c, k, i, body, sums, rows, facets, &mut s.walls);
            o.touch[r] = s.walls.count > before;
            let body = (&mut o.v[r], &mut o.w[r], &mut o.f[r], &mut o.t[r]);
            close(&cl, k, i, body, &mut s.bad);
        }
    }
}

/// The pass's constants of the closing step, read once per run (read through [`Pass`] in
/// the loop, they were loaded again for every particle).
struct Closing {
    one: Option<OneSize>,
    gravity: Vec3,
    dt: Real,
    kick: bool,
}

/// Particle i's radius, template and 1/I (`one`: the plan's one size), for its walls.
#[inline(always)]
fn shape(one: Option<OneSize>, k: &Consts, i: usize) -> (Real, u16, Real) {
    match one {
        Some(s) => (s.radius, 0, s.inv_inertia),
        None => (k.radius[i], k.template[i], k.inv_inertia[i]),
    }
}

/// Particle i's 1/I, mass and 1/m, for its kick (each array read is bounds-checked, so
/// the kick reads only these).
#[inline(always)]
fn masses(one: Option<OneSize>, k: &Consts, i: usize) -> (Real, Real, Real) {
    match one {
        Some(s) => (s.inv_inertia, s.mass, s.inv_mass),
        None => (k.inv_inertia[i], k.mass[i], k.inv_mass[i]),
    }
}

/// Gravity onto particle i's complete sums, then (with `kick`) the closing half kick;
/// `bad` becomes i if lower and the kicked state is not finite or too fast.
#[inline(always)]
fn close(
    cl: &Closing,
    k: &Consts,
    i: usize,
    (v, w, f, t): (&mut Vec3, &mut Vec3, &mut Vec3, &mut Vec3),
    bad: &mut Option<usize>,
) {
    let (inv_i, m, inv_m) = masses(cl.one, k, i);
    *f += m * cl.gravity;
    if cl.kick && integrate::kick((v, w), (f, t), (inv_m, inv_i), cl.dt) {
        flag(bad, i);
    }
}

/// `bad` becomes i if lower: the first particle left not finite or too fast.
#[inline(always)]
fn flag(bad: &mut Option<usize>, i: usize) {
    *bad = Some(bad.map_or(i, |b| b.min(i)));
}

/// Add the wall terms of particle i (position `x`, velocities `v`, `w`) to its sums `f`,
/// `t`: its facets' when `facets` (else their histories are zero), its meshes'.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn wall_terms<const T: bool, const R: bool>(
    c: &Pass,
    k: &Consts,
    i: usize,
    (x, v, w): (Vec3, &Vec3, &Vec3),
    (f, t): (&mut Vec3, &mut Vec3),
    (row, mesh_row): (&mut [Vec3], &mut [MeshSlot]),
    facets: bool,
    worst: &mut Worst,
) {
    let dt = c.plan.dt;
    let (r, tpl, inv_i) = shape(c.plan.uniform_sphere, k, i);
    for fr in if facets { c.facets } else { &[] } {
        let h = &mut row[fr.slot];
        let wall = &c.walls[fr.wall];
        let (d, nrm) = wall.facet_of(fr, x);
        if d >= r {
            *h = Vec3::zeros();
            continue;
        }
        // Looked up only for a touching facet: most facets are far from most particles.
        // Without a law the wall is not there for this template (its history stays 0).
        let Some(p) = c.plan.wall(tpl, fr.wall) else {
            continue;
        };
        let body = (x, *v, *w, r, inv_i);
        let (fw, tw) = walls::wall_contact::<T, R>(p, wall, (d, nrm), body, h, c.hist_dt, dt);
        *f += fw;
        *t += tw;
        worst.add(r - d, 2.0 * r, i);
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
}
