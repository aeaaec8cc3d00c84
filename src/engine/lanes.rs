//! The pair law of [`contact::pair_force`](super::contact::pair_force) over a batch of
//! contacts, four at a time. Each lane performs the scalar law's operations in the same
//! order (selects where the scalar law branches), so its bits are the scalar law's. The
//! four-lane type is plain arrays that the compiler turns into vector instructions: AVX2
//! when the CPU has it (checked at run time), SSE2 otherwise.
//!
//! The force pass gathers the touching pairs of several rows into a [`Batch`] (inputs in
//! columns of lanes), runs [`law`] over it, and applies the results in lane order.

use crate::math::Real;
use crate::scene::PairParams;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// Lanes per batch: room for two screened chunks of a row at least.
pub const CAP: usize = 64;
const CHUNKS: usize = CAP / 4;

/// Four lanes.
#[derive(Clone, Copy, Default)]
#[repr(C, align(32))]
pub struct F4([Real; 4]);

/// A per-lane condition: all bits of a lane set or none.
#[derive(Clone, Copy)]
struct M4([u64; 4]);

macro_rules! lanewise {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, b: F4) -> F4 {
                let a = self.0;
                let b = b.0;
                F4([a[0] $op b[0], a[1] $op b[1], a[2] $op b[2], a[3] $op b[3]])
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);
lanewise!(Div, div, /);

impl Neg for F4 {
    type Output = F4;
    #[inline(always)]
    fn neg(self) -> F4 {
        self.map(|a| -a)
    }
}

impl F4 {
    #[inline(always)]
    fn splat(a: Real) -> F4 {
        F4([a; 4])
    }
    #[inline(always)]
    fn map(self, f: impl Fn(Real) -> Real) -> F4 {
        let a = self.0;
        F4([f(a[0]), f(a[1]), f(a[2]), f(a[3])])
    }
    #[inline(always)]
    fn sqrt(self) -> F4 {
        self.map(Real::sqrt)
    }
    #[inline(always)]
    fn abs(self) -> F4 {
        self.map(Real::abs)
    }
    #[inline(always)]
    fn cmp(self, b: F4, f: impl Fn(Real, Real) -> bool) -> M4 {
        let (a, b) = (self.0, b.0);
        let m = |x, y| if f(x, y) { u64::MAX } else { 0 };
        M4([m(a[0], b[0]), m(a[1], b[1]), m(a[2], b[2]), m(a[3], b[3])])
    }
    #[inline(always)]
    fn lt(self, b: F4) -> M4 {
        self.cmp(b, |x, y| x < y)
    }
    #[inline(always)]
    fn gt(self, b: F4) -> M4 {
        self.cmp(b, |x, y| x > y)
    }
    #[inline(always)]
    fn le(self, b: F4) -> M4 {
        self.cmp(b, |x, y| x <= y)
    }
}

impl M4 {
    /// The lanes whose flag word has `bit` set.
    #[inline(always)]
    fn flag(flags: [u64; 4], bit: u64) -> M4 {
        let m = |f: u64| if f & bit != 0 { u64::MAX } else { 0 };
        M4([m(flags[0]), m(flags[1]), m(flags[2]), m(flags[3])])
    }
    #[inline(always)]
    fn and(self, b: M4) -> M4 {
        let (a, b) = (self.0, b.0);
        M4([a[0] & b[0], a[1] & b[1], a[2] & b[2], a[3] & b[3]])
    }
    #[inline(always)]
    fn and_not(self, b: M4) -> M4 {
        let (a, b) = (self.0, b.0);
        M4([a[0] & !b[0], a[1] & !b[1], a[2] & !b[2], a[3] & !b[3]])
    }
    /// `a` where set, else `b`, by bits (no branch).
    #[inline(always)]
    fn pick(self, a: F4, b: F4) -> F4 {
        let m = self.0;
        let s = |k: usize| Real::from_bits((a.0[k].to_bits() & m[k]) | (b.0[k].to_bits() & !m[k]));
        F4([s(0), s(1), s(2), s(3)])
    }
    #[inline(always)]
    fn pick3(self, a: V4, b: V4) -> V4 {
        V4 {
            x: self.pick(a.x, b.x),
            y: self.pick(a.y, b.y),
            z: self.pick(a.z, b.z),
        }
    }
}

/// Four 3-vectors, by component. Products and sums in nalgebra's order.
#[derive(Clone, Copy)]
struct V4 {
    x: F4,
    y: F4,
    z: F4,
}

impl V4 {
    const ZERO: V4 = V4 {
        x: F4([0.0; 4]),
        y: F4([0.0; 4]),
        z: F4([0.0; 4]),
    };
    #[inline(always)]
    fn dot(self, b: V4) -> F4 {
        self.x * b.x + self.y * b.y + self.z * b.z
    }
    #[inline(always)]
    fn cross(self, b: V4) -> V4 {
        V4 {
            x: self.y * b.z - self.z * b.y,
            y: self.z * b.x - self.x * b.z,
            z: self.x * b.y - self.y * b.x,
        }
    }
    #[inline(always)]
    fn scale(self, s: F4) -> V4 {
        V4 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
    #[inline(always)]
    fn add(self, b: V4) -> V4 {
        V4 {
            x: self.x + b.x,
            y: self.y + b.y,
            z: self.z + b.z,
        }
    }
    #[inline(always)]
    fn sub(self, b: V4) -> V4 {
        V4 {
            x: self.x - b.x,
            y: self.y - b.y,
            z: self.z - b.z,
        }
    }
}

/// A column: one quantity of every lane, aligned for whole-chunk loads.
#[derive(Clone, Copy)]
#[repr(C, align(32))]
pub struct Col([Real; CAP]);
/// A column of 3-vectors.
pub type Col3 = [Col; 3];

impl Col {
    /// Lanes `4c..4c + 4` (c < CHUNKS).
    #[inline(always)]
    fn chunk(&self, c: usize) -> F4 {
        let a = &self.0;
        F4([a[4 * c], a[4 * c + 1], a[4 * c + 2], a[4 * c + 3]])
    }
    #[inline(always)]
    fn put(&mut self, c: usize, v: F4) {
        self.0[4 * c..4 * c + 4].copy_from_slice(&v.0);
    }
}

/// Flag bits of [`Batch::flags`], from the pair's parameters.
pub const LIMIT_FORCE: u64 = 1;
pub const ROLLING_ELASTIC: u64 = 2;
pub const ROLLING_CAP: u64 = 4;
pub const ROLLING_TORSION: u64 = 8;

/// Touching pairs of the rows being evaluated, by lane.
pub struct Batch {
    pub n: usize,
    /// Separation x_i - x_j, its square, v_i - v_j, the angular velocities, the radii,
    /// 1/I_i + 1/I_j, the tangential history (advanced in place by [`law`]).
    pub d: Col3,
    pub dist2: Col,
    pub dv: Col3,
    pub wi: Col3,
    pub wj: Col3,
    pub ri: Col,
    pub rj: Col,
    pub inv_i: Col,
    pub hist: Col3,
    /// The pair's parameters: `uniform` for every lane when all pairs share them, else
    /// per lane in the columns.
    pub uniform: Option<PairParams>,
    pub kn: Col,
    pub gamma_n: Col,
    pub kt: Col,
    pub mu: Col,
    pub muroll: Col,
    pub flags: [u64; CAP],
    /// Results: force on i, torques on i and j, overlap, smaller diameter.
    pub f: Col3,
    pub ti: Col3,
    pub tj: Col3,
    pub delta: Col,
    pub diam: Col,
    /// Where a lane came from: row (particle i), slot, and where its j-side goes.
    pub row: [u32; CAP],
    pub slot: [u32; CAP],
    pub dst: [u32; CAP],
}

/// Put `v` in lane `l` of a column.
#[inline(always)]
pub fn set(c: &mut Col, l: usize, v: Real) {
    c.0[l] = v;
}

/// Lane `l` of a column.
#[inline(always)]
pub fn get(c: &Col, l: usize) -> Real {
    c.0[l]
}

/// The flag bits of a pair's parameters.
#[inline(always)]
pub fn flags_of(p: &PairParams) -> u64 {
    (p.limit_force as u64) * LIMIT_FORCE
        | (p.rolling_elastic as u64) * ROLLING_ELASTIC
        | (p.rolling_cap as u64) * ROLLING_CAP
        | (p.rolling_torsion as u64) * ROLLING_TORSION
}

impl Batch {
    /// Lane `q`'s pair constants (batches without `uniform` ones).
    #[inline(always)]
    pub fn set_pair(&mut self, q: usize, p: &PairParams) {
        set(&mut self.kn, q, p.kn);
        set(&mut self.gamma_n, q, p.gamma_n);
        set(&mut self.kt, q, p.kt);
        set(&mut self.mu, q, p.mu);
        set(&mut self.muroll, q, p.muroll);
        self.flags[q] = flags_of(p);
    }

    pub fn new(uniform: Option<PairParams>) -> Batch {
        let z = Col([0.0; CAP]);
        Batch {
            n: 0,
            d: [z; 3],
            dist2: z,
            dv: [z; 3],
            wi: [z; 3],
            wj: [z; 3],
            ri: z,
            rj: z,
            inv_i: z,
            hist: [z; 3],
            uniform,
            kn: z,
            gamma_n: z,
            kt: z,
            mu: z,
            muroll: z,
            flags: [0; CAP],
            f: [z; 3],
            ti: [z; 3],
            tj: [z; 3],
            delta: z,
            diam: z,
            row: [0; CAP],
            slot: [0; CAP],
            dst: [0; CAP],
        }
    }
}

/// Evaluate the law for lanes `0..b.n` (the rest of the last chunk computes on stale
/// inputs and is never read).
pub fn law<const TANG: bool, const ROLL: bool>(b: &mut Batch, hist_dt: Real, dt: Real) {
    let chunks = b.n.div_ceil(4).min(CHUNKS);
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        for c in 0..chunks {
            // SAFETY: the CPU has AVX2, checked above.
            unsafe { chunk_avx2::<TANG, ROLL>(b, c, hist_dt, dt) };
        }
        return;
    }
    for c in 0..chunks {
        chunk_plain::<TANG, ROLL>(b, c, hist_dt, dt);
    }
}

// One call per chunk: inlined into a loop, the chunks are vectorized across (each lane
// of a chunk treated as a strided scalar, with a transpose per column), much slower.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)]
fn chunk_avx2<const TANG: bool, const ROLL: bool>(
    b: &mut Batch,
    c: usize,
    hist_dt: Real,
    dt: Real,
) {
    chunk::<TANG, ROLL>(b, c, hist_dt, dt);
}

#[inline(never)]
fn chunk_plain<const TANG: bool, const ROLL: bool>(
    b: &mut Batch,
    c: usize,
    hist_dt: Real,
    dt: Real,
) {
    chunk::<TANG, ROLL>(b, c, hist_dt, dt);
}

#[inline(always)]
fn v4(col: &Col3, c: usize) -> V4 {
    V4 {
        x: col[0].chunk(c),
        y: col[1].chunk(c),
        z: col[2].chunk(c),
    }
}

#[inline(always)]
fn put(col: &mut Col3, c: usize, v: V4) {
    col[0].put(c, v.x);
    col[1].put(c, v.y);
    col[2].put(c, v.z);
}

/// Lanes `4c..4c + 4`: `pair_force` and `law` of contact.rs, line by line.
#[inline(always)]
fn chunk<const TANG: bool, const ROLL: bool>(b: &mut Batch, c: usize, hist_dt: Real, dt: Real) {
    let (ri, rj) = (b.ri.chunk(c), b.rj.chunk(c));
    let (kn, gamma_n, kt, mu, muroll, flags) = match &b.uniform {
        Some(p) => (
            F4::splat(p.kn),
            F4::splat(p.gamma_n),
            F4::splat(p.kt),
            F4::splat(p.mu),
            F4::splat(p.muroll),
            [flags_of(p); 4],
        ),
        None => (
            b.kn.chunk(c),
            b.gamma_n.chunk(c),
            b.kt.chunk(c),
            b.mu.chunk(c),
            b.muroll.chunk(c),
            [
                b.flags[4 * c],
                b.flags[4 * c + 1],
                b.flags[4 * c + 2],
                b.flags[4 * c + 3],
            ],
        ),
    };
    let dist = b.dist2.chunk(c).sqrt();
    let n = v4(&b.d, c).scale(F4::splat(1.0) / dist);
    let delta = ri + rj - dist;
    let half = F4::splat(0.5) * delta;
    let (ci, cj) = (ri - half, rj - half);
    let (wi, wj) = (v4(&b.wi, c), v4(&b.wj, c));
    let v_rel = v4(&b.dv, c).sub(wi.scale(ci).add(wj.scale(cj)).cross(n));
    let w_rel = wi.sub(wj);
    let inv_i = b.inv_i.chunk(c);
    // law
    let vn = v_rel.dot(n);
    let fn0 = kn * delta - gamma_n * vn;
    let clamp = M4::flag(flags, LIMIT_FORCE).and(fn0.lt(F4::splat(0.0)));
    let fn_s = clamp.pick(F4::splat(0.0), fn0);
    let fn_abs = fn_s.abs();
    let mut ft = V4::ZERO;
    if TANG {
        let xi = v4(&b.hist, c).add(v_rel.sub(n.scale(vn)).scale(F4::splat(hist_dt)));
        let xi = xi.sub(n.scale(xi.dot(n)));
        let spring = xi.scale(-kt);
        let cap = mu * fn_abs;
        let ft2 = spring.dot(spring);
        let slide = ft2.gt(cap * cap);
        let s = cap / ft2.sqrt();
        ft = slide.pick3(spring.scale(s), spring);
        put(&mut b.hist, c, slide.pick3(xi.scale(s), xi));
    }
    let mut m_roll = V4::ZERO;
    if ROLL {
        let w2 = w_rel.dot(w_rel);
        let load = M4::flag(flags, ROLLING_ELASTIC).pick(kn * delta, fn_abs);
        let (m, wn) = (muroll * load, w2.sqrt());
        let dti = F4::splat(dt) * inv_i;
        let capped = M4::flag(flags, ROLLING_CAP).and_not((m * F4::splat(dt) * inv_i).le(wn));
        let factor = capped.pick(F4::splat(1.0) / dti, m / wn);
        let twist = w_rel.sub(n.scale(w_rel.dot(n)));
        let dir = M4::flag(flags, ROLLING_TORSION).pick3(w_rel, twist);
        m_roll = w2.gt(F4::splat(0.0)).pick3(dir.scale(-factor), V4::ZERO);
    }
    let nxft = n.cross(ft);
    put(&mut b.f, c, n.scale(fn_s).add(ft));
    put(&mut b.ti, c, nxft.scale(-ci).add(m_roll));
    put(&mut b.tj, c, nxft.scale(-cj).sub(m_roll));
    b.delta.put(c, delta);
    // Radii are finite: a plain compare, not `min`'s NaN handling.
    b.diam.put(c, F4::splat(2.0) * ri.lt(rj).pick(ri, rj));
}
