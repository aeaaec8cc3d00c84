//! Particle pair contacts over a batch, four at a time: the pair's kinematics and
//! [`contact::law`](super::contact::law). Each lane performs the scalar law's operations in
//! the same order (selects where the scalar law branches), so its bits are the scalar
//! law's (the tests below check). The four-lane type is plain arrays that the compiler
//! turns into vector instructions: AVX2 when the CPU has it (checked at run time), SSE2
//! otherwise.
//!
//! The force pass gathers the touching pairs of several rows into a [`Batch`] (inputs in
//! columns of lanes), runs [`law`] over it, and applies the results in lane order.

use crate::math::{Lane, Real, Vec3};
use crate::scene::PairParams;
use crate::scene::plan::OneSize;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// Lanes per batch: enough to keep the law's chunks streaming, few enough that the batch
/// (about 23 KB) stays in L1.
pub const CAP: usize = 64;
const CHUNKS: usize = CAP / 4;

/// Four lanes.
#[derive(Clone, Copy)]
#[repr(C, align(32))]
pub struct F4(pub [Real; 4]);

impl Lane for F4 {
    #[inline(always)]
    fn splat(a: Real) -> F4 {
        F4([a; 4])
    }
}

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
    /// Some lane is set.
    #[inline(always)]
    fn any(self) -> bool {
        self.0.iter().fold(0, |a, &m| a | m) != 0
    }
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

/// Four 3-vectors, by component. Products and sums in nalgebra's order (less the `0 +` that
/// starts its dot products, which can change only the sign of a zero).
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
    /// Lanes `q..q + 4`, to store four at once.
    #[inline(always)]
    pub fn lanes4(&mut self, q: usize) -> &mut [Real] {
        &mut self.0[q..q + 4]
    }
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
#[derive(Clone)]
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
    /// `ri`, `rj` and `inv_i` hold every lane's values (one sphere size, [`Batch::sized`]).
    pub sized: bool,
    pub hist: Col3,
    /// The pair's parameters: `uniform` for every lane when all pairs share them, else
    /// per lane in the columns.
    pub uniform: Option<PairParams>,
    /// Without `uniform`, where pairs differ only in gamma_n and k_t: the other constants,
    /// for every lane ([`Batch::shared`]); those two per lane in the columns.
    shared: Option<PairParams>,
    /// Without `uniform`: each template pair's lane constants (see [`Batch::laws`]).
    laws: Vec<LaneLaw>,
    n_types: usize,
    pub kn: Col,
    pub gamma_n: Col,
    pub kt: Col,
    pub mu: Col,
    pub muroll: Col,
    pub flags: [u64; CAP],
    /// Between the law's two sweeps: unit normal, lever arms, normal force, Coulomb cap,
    /// squared spring force.
    pub nrm: Col3,
    pub ci: Col,
    pub cj: Col,
    pub fn_s: Col,
    pub cap: Col,
    pub ft2: Col,
    /// Results: force on i, torques on i and j, overlap, smaller diameter.
    pub f: Col3,
    pub ti: Col3,
    pub tj: Col3,
    pub delta: Col,
    pub diam: Col,
    /// Where a lane came from: row (particle i), partner (j), slot, and where its j-side
    /// goes.
    pub row: [u32; CAP],
    pub part: [u32; CAP],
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
    [
        (p.limit_force, LIMIT_FORCE),
        (p.rolling_elastic, ROLLING_ELASTIC),
        (p.rolling_cap, ROLLING_CAP),
        (p.rolling_torsion, ROLLING_TORSION),
    ]
    .iter()
    .fold(0, |f, &(on, bit)| if on { f | bit } else { f })
}

/// A pair's constants as a lane takes them, with their flag bits worked out.
#[derive(Clone, Copy, Default)]
struct LaneLaw {
    kn: Real,
    gamma_n: Real,
    kt: Real,
    mu: Real,
    muroll: Real,
    flags: u64,
}

impl LaneLaw {
    fn of(p: &PairParams) -> LaneLaw {
        LaneLaw {
            kn: p.kn,
            gamma_n: p.gamma_n,
            kt: p.kt,
            mu: p.mu,
            muroll: p.muroll,
            flags: flags_of(p),
        }
    }
}

impl Batch {
    /// Lane `q`'s pair constants (batches without `uniform` ones).
    #[inline(always)]
    fn set_law(&mut self, q: usize, p: &LaneLaw) {
        set(&mut self.kn, q, p.kn);
        set(&mut self.gamma_n, q, p.gamma_n);
        set(&mut self.kt, q, p.kt);
        set(&mut self.mu, q, p.mu);
        set(&mut self.muroll, q, p.muroll);
        self.flags[q] = p.flags;
    }

    /// Lane `q`'s pair constants from its templates' entry in [`Batch::laws`] (with
    /// `shared` constants, its gamma_n and k_t).
    #[inline(always)]
    pub fn set_pair(&mut self, q: usize, ti: u16, tj: u16) {
        let p = self.laws[ti as usize * self.n_types + tj as usize];
        if self.shared.is_some() {
            set(&mut self.gamma_n, q, p.gamma_n);
            set(&mut self.kt, q, p.kt);
        } else {
            self.set_law(q, &p);
        }
    }

    /// Constants every lane shares but gamma_n and k_t (the plan's `shared_pair`).
    pub fn shared(mut self, p: Option<PairParams>) -> Batch {
        self.shared = p;
        self
    }

    /// Without `uniform` constants, the lane constants of every template pair
    /// (`pair[ti * n_types + tj]`, as the plan's; zeros where a pair has no law: lists hold
    /// only pairs with one, and zero constants give no force).
    pub fn laws(mut self, pair: &[Option<PairParams>], n_types: usize) -> Batch {
        if self.uniform.is_none() {
            self.laws = (pair.iter())
                .map(|p| p.as_ref().map(LaneLaw::of).unwrap_or_default())
                .collect();
            self.n_types = n_types;
        }
        self
    }

    /// With one sphere size for all particles, its columns filled once.
    pub fn sized(mut self, one: Option<OneSize>) -> Batch {
        if let Some(s) = one {
            let (r, inv_i) = (
                Col([s.radius; CAP]),
                Col([s.inv_inertia + s.inv_inertia; CAP]),
            );
            (self.ri, self.rj, self.inv_i) = (r, r, inv_i);
            self.sized = true;
        }
        self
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
            sized: false,
            hist: [z; 3],
            uniform,
            shared: None,
            laws: Vec::new(),
            n_types: 0,
            kn: z,
            gamma_n: z,
            kt: z,
            mu: z,
            muroll: z,
            flags: [0; CAP],
            nrm: [z; 3],
            ci: z,
            cj: z,
            fn_s: z,
            cap: z,
            ft2: z,
            f: [z; 3],
            ti: [z; 3],
            tj: [z; 3],
            delta: z,
            diam: z,
            row: [0; CAP],
            part: [0; CAP],
            slot: [0; CAP],
            dst: [0; CAP],
        }
    }
}

/// Lanes `q0..b.n`'s motion inputs from their particles `b.row` (i) and `b.part` (j) and
/// slot `b.slot` (into `hist`): v_i - v_j, w_i, w_j and the tangential history.
#[inline(always)]
pub fn motion(b: &mut Batch, q0: usize, (v, w): (&[Vec3], &[Vec3]), hist: &[Vec3]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked above.
        let q = unsafe { avx2::motion(b, q0, (v, w), hist) };
        return motion_plain(b, q, (v, w), hist);
    }
    motion_plain(b, q0, (v, w), hist)
}

#[inline(always)]
fn motion_plain(b: &mut Batch, q0: usize, (v, w): (&[Vec3], &[Vec3]), hist: &[Vec3]) {
    for q in q0..b.n {
        let (i, j) = (b.row[q] as usize, b.part[q] as usize);
        let h = hist[b.slot[q] as usize];
        for a in 0..3 {
            set(&mut b.dv[a], q, v[i][a] - v[j][a]);
            set(&mut b.wi[a], q, w[i][a]);
            set(&mut b.wj[a], q, w[j][a]);
            set(&mut b.hist[a], q, h[a]);
        }
    }
}

/// AVX2 pieces of the pass and the integration: vectors are read from and written to memory
/// four lanes at a time, a `Vec3` as the first three lanes of a masked load, or four
/// consecutive `Vec3`s as three whole registers.
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2 {
    use super::{Batch, CAP, Col3};
    use crate::math::{Real, Vec3};
    use std::arch::x86_64::*;

    /// A `Vec3` as (x, y, z, 0).
    #[target_feature(enable = "avx2")]
    #[inline]
    pub fn load3(a: &Vec3) -> __m256d {
        // SAFETY: the three doubles of `a`; the masked fourth lane is not accessed.
        unsafe { _mm256_maskload_pd(a.as_ptr(), _mm256_setr_epi64x(-1, -1, -1, 0)) }
    }

    /// Four consecutive particles' `Vec3`s in three registers.
    pub type Four = [__m256d; 3];

    #[target_feature(enable = "avx2")]
    #[inline]
    pub fn load4(a: &[Vec3]) -> Four {
        let p = a[..4].as_ptr() as *const Real;
        // SAFETY: the 12 contiguous doubles of four `Vec3`s (three `f64`s each, no padding).
        unsafe { [0, 4, 8].map(|o| _mm256_loadu_pd(p.add(o))) }
    }

    #[target_feature(enable = "avx2")]
    #[inline]
    pub fn store4(a: &mut [Vec3], r: Four) {
        let p = a[..4].as_mut_ptr() as *mut Real;
        // SAFETY: as in `load4`.
        unsafe { (0..3).for_each(|k| _mm256_storeu_pd(p.add(4 * k), r[k])) }
    }

    /// Four per-particle values (factors, masks) over the particles' components in
    /// [`Four`]'s layout: [c0 c0 c0 c1] [c1 c1 c2 c2] [c2 c3 c3 c3].
    #[target_feature(enable = "avx2")]
    #[inline]
    pub fn spread(c: __m256d) -> Four {
        [
            _mm256_permute4x64_pd::<0x40>(c),
            _mm256_permute4x64_pd::<0xA5>(c),
            _mm256_permute4x64_pd::<0xFE>(c),
        ]
    }

    /// Four (x, y, z, _) rows as three columns: x0..x3, y0..y3, z0..z3.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub fn columns(e: [__m256d; 4]) -> [__m256d; 3] {
        let (lo01, hi01) = (
            _mm256_unpacklo_pd(e[0], e[1]),
            _mm256_unpackhi_pd(e[0], e[1]),
        );
        let (lo23, hi23) = (
            _mm256_unpacklo_pd(e[2], e[3]),
            _mm256_unpackhi_pd(e[2], e[3]),
        );
        [
            _mm256_permute2f128_pd::<0x20>(lo01, lo23),
            _mm256_permute2f128_pd::<0x20>(hi01, hi23),
            _mm256_permute2f128_pd::<0x31>(lo01, lo23),
        ]
    }

    /// Lanes `q..q + 4` of three columns from four rows.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn put(col: &mut Col3, q: usize, rows: [__m256d; 4]) {
        for (c, v) in col.iter_mut().zip(columns(rows)) {
            // SAFETY: four lanes of a bounds-checked slice.
            unsafe { _mm256_storeu_pd(c.lanes4(q).as_mut_ptr(), v) };
        }
    }

    /// [`super::motion`] for whole groups of four lanes from `q0` (the last group's spare
    /// lanes repeat its last lane); returns the first lane not written.
    #[target_feature(enable = "avx2")]
    pub fn motion(b: &mut Batch, q0: usize, (v, w): (&[Vec3], &[Vec3]), hist: &[Vec3]) -> usize {
        let mut q = q0;
        while q < b.n && q + 4 <= CAP {
            let z = _mm256_setzero_pd();
            let (mut dv, mut wi, mut wj, mut h) = ([z; 4], [z; 4], [z; 4], [z; 4]);
            for m in 0..4 {
                let l = (q + m).min(b.n - 1);
                let (i, j) = (b.row[l] as usize, b.part[l] as usize);
                dv[m] = _mm256_sub_pd(load3(&v[i]), load3(&v[j]));
                wi[m] = load3(&w[i]);
                wj[m] = load3(&w[j]);
                h[m] = load3(&hist[b.slot[l] as usize]);
            }
            put(&mut b.dv, q, dv);
            put(&mut b.wi, q, wi);
            put(&mut b.wj, q, wj);
            put(&mut b.hist, q, h);
            q += 4;
        }
        q
    }

    // Real is the f64 the loads assume.
    const _: () = assert!(std::mem::size_of::<Real>() == 8);
}

/// The pair kernel this CPU runs, in words (`demdeck check`).
pub fn kernel() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        return "slots screened and contacts evaluated four at a time, AVX2 (batches of up to 64 contacts)";
    }
    "slots screened and contacts evaluated four at a time, without AVX2 on this CPU (batches of up to 64 contacts)"
}

/// Evaluate the law for lanes `0..b.n` (the rest of the last chunk computes on stale
/// inputs and is never read), in two sweeps over the chunks: each chunk's chain of square
/// roots and divisions is longer than the processor can look ahead, so halving it lets
/// the next chunk's start overlap.
pub fn law<const TANG: bool, const ROLL: bool>(b: &mut Batch, hist_dt: Real, dt: Real) {
    let chunks = b.n.div_ceil(4).min(CHUNKS);
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        for c in 0..chunks {
            // SAFETY: the CPU has AVX2, checked above.
            unsafe { normal_avx2::<TANG>(b, c, hist_dt) };
        }
        for c in 0..chunks {
            // SAFETY: as above.
            unsafe { rest_avx2::<TANG, ROLL>(b, c, dt) };
        }
        return;
    }
    for c in 0..chunks {
        normal_plain::<TANG>(b, c, hist_dt);
    }
    for c in 0..chunks {
        rest_plain::<TANG, ROLL>(b, c, dt);
    }
}

// One call per chunk: inlined into a loop, the chunks are vectorized across (each lane
// of a chunk treated as a strided scalar, with a transpose per column), much slower.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)]
fn normal_avx2<const TANG: bool>(b: &mut Batch, c: usize, hist_dt: Real) {
    normal::<TANG>(b, c, hist_dt);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)]
fn rest_avx2<const TANG: bool, const ROLL: bool>(b: &mut Batch, c: usize, dt: Real) {
    rest::<TANG, ROLL>(b, c, dt);
}

#[inline(never)]
fn normal_plain<const TANG: bool>(b: &mut Batch, c: usize, hist_dt: Real) {
    normal::<TANG>(b, c, hist_dt);
}

#[inline(never)]
fn rest_plain<const TANG: bool, const ROLL: bool>(b: &mut Batch, c: usize, dt: Real) {
    rest::<TANG, ROLL>(b, c, dt);
}

/// Lane constants of chunk `c`: kn, gamma_n, kt, mu, muroll, flags.
#[inline(always)]
fn constants(b: &Batch, c: usize) -> (F4, F4, F4, F4, F4, [u64; 4]) {
    match (&b.uniform, &b.shared) {
        (Some(p), _) => (
            F4::splat(p.kn),
            F4::splat(p.gamma_n),
            F4::splat(p.kt),
            F4::splat(p.mu),
            F4::splat(p.muroll),
            [flags_of(p); 4],
        ),
        (None, Some(p)) => (
            F4::splat(p.kn),
            b.gamma_n.chunk(c),
            b.kt.chunk(c),
            F4::splat(p.mu),
            F4::splat(p.muroll),
            [flags_of(p); 4],
        ),
        (None, None) => (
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
    }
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

/// Lanes `4c..4c + 4`, first sweep: the pair's kinematics, then `contact::law` line by
/// line up to the Coulomb test (normal, lever arms, normal force, the unscaled spring in
/// the history, its cap and squared force into the scratch columns).
#[inline(always)]
fn normal<const TANG: bool>(b: &mut Batch, c: usize, hist_dt: Real) {
    let (ri, rj) = (b.ri.chunk(c), b.rj.chunk(c));
    let (kn, gamma_n, kt, mu, _, flags) = constants(b, c);
    let dist = b.dist2.chunk(c).sqrt();
    let n = v4(&b.d, c).scale(F4::splat(1.0) / dist);
    let delta = ri + rj - dist;
    // Lever arms from each centre to the contact point, the middle of the overlap
    // (r - delta/2 along the normal), as LIGGGHTS does.
    let half = F4::splat(0.5) * delta;
    let (ci, cj) = (ri - half, rj - half);
    let (wi, wj) = (v4(&b.wi, c), v4(&b.wj, c));
    let v_rel = v4(&b.dv, c).sub(wi.scale(ci).add(wj.scale(cj)).cross(n));
    // law
    let vn = v_rel.dot(n);
    let fn0 = kn * delta - gamma_n * vn;
    let clamp = M4::flag(flags, LIMIT_FORCE).and(fn0.lt(F4::splat(0.0)));
    let fn_s = clamp.pick(F4::splat(0.0), fn0);
    if TANG {
        let xi = v4(&b.hist, c).add(v_rel.sub(n.scale(vn)).scale(F4::splat(hist_dt)));
        let xi = xi.sub(n.scale(xi.dot(n)));
        let spring = xi.scale(-kt);
        b.cap.put(c, mu * fn_s.abs());
        b.ft2.put(c, spring.dot(spring));
        put(&mut b.hist, c, xi);
    }
    put(&mut b.nrm, c, n);
    b.ci.put(c, ci);
    b.cj.put(c, cj);
    b.fn_s.put(c, fn_s);
    b.delta.put(c, delta);
}

/// Second sweep: the Coulomb cap, rolling torque, force and torques.
#[inline(always)]
fn rest<const TANG: bool, const ROLL: bool>(b: &mut Batch, c: usize, dt: Real) {
    let (kn, _, kt, _, muroll, flags) = constants(b, c);
    let n = v4(&b.nrm, c);
    let (fn_s, delta) = (b.fn_s.chunk(c), b.delta.chunk(c));
    let fn_abs = fn_s.abs();
    let mut ft = V4::ZERO;
    if TANG {
        let (xi, cap, ft2) = (v4(&b.hist, c), b.cap.chunk(c), b.ft2.chunk(c));
        let spring = xi.scale(-kt);
        let slide = ft2.gt(cap * cap);
        ft = spring;
        // Most chunks of a resting bed have no sliding contact: no square root and
        // division on their path then.
        if slide.any() {
            let s = cap / ft2.sqrt();
            ft = slide.pick3(spring.scale(s), spring);
            put(&mut b.hist, c, slide.pick3(xi.scale(s), xi));
        }
    }
    let mut m_roll = V4::ZERO;
    if ROLL {
        let w_rel = v4(&b.wi, c).sub(v4(&b.wj, c));
        let inv_i = b.inv_i.chunk(c);
        let w2 = w_rel.dot(w_rel);
        let load = M4::flag(flags, ROLLING_ELASTIC).pick(kn * delta, fn_abs);
        let (m, wn) = (muroll * load, w2.sqrt());
        let capped = M4::flag(flags, ROLLING_CAP).and_not((m * F4::splat(dt) * inv_i).le(wn));
        let mut factor = m / wn;
        if capped.any() {
            factor = capped.pick(F4::splat(1.0) / (F4::splat(dt) * inv_i), factor);
        }
        let twist = w_rel.sub(n.scale(w_rel.dot(n)));
        let dir = M4::flag(flags, ROLLING_TORSION).pick3(w_rel, twist);
        m_roll = w2.gt(F4::splat(0.0)).pick3(dir.scale(-factor), V4::ZERO);
    }
    let nxft = n.cross(ft);
    let (ci, cj) = (b.ci.chunk(c), b.cj.chunk(c));
    put(&mut b.f, c, n.scale(fn_s).add(ft));
    put(&mut b.ti, c, nxft.scale(-ci).add(m_roll));
    put(&mut b.tj, c, nxft.scale(-cj).sub(m_roll));
    let (ri, rj) = (b.ri.chunk(c), b.rj.chunk(c));
    // Radii are finite: a plain compare, not `min`'s NaN handling.
    b.diam.put(c, F4::splat(2.0) * ri.lt(rj).pick(ri, rj));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::contact;
    use rand::{Rng, RngExt, SeedableRng};

    /// The AVX2 and the plain gather of the motion inputs give the same columns, for a
    /// batch whose length is not a multiple of four and which starts at a lane above 0.
    #[test]
    fn both_motion_gathers_fill_the_same_columns() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut rv = |_| Vec3::from_fn(|_, _| rng.random::<Real>() - 0.5);
        let (v, w, hist): (Vec<Vec3>, Vec<Vec3>, Vec<Vec3>) = (
            (0..40).map(&mut rv).collect(),
            (0..40).map(&mut rv).collect(),
            (0..90).map(&mut rv).collect(),
        );
        let fill = |plain: bool| {
            let mut b = Batch::new(None);
            b.n = 37;
            for q in 0..b.n {
                (b.row[q], b.part[q], b.slot[q]) =
                    ((q % 40) as u32, ((7 * q) % 40) as u32, (2 * q) as u32);
            }
            if plain {
                motion_plain(&mut b, 5, (&v, &w), &hist);
            } else {
                motion(&mut b, 5, (&v, &w), &hist);
            }
            let cols = [b.dv, b.wi, b.wj, b.hist];
            (5..37)
                .flat_map(|q| {
                    cols.iter()
                        .flat_map(move |c| (0..3).map(move |a| get(&c[a], q).to_bits()))
                })
                .collect::<Vec<u64>>()
        };
        let (plain, vector) = (fill(true), fill(false));
        assert_eq!(plain, vector);
        // Lane 6: v_6 - v_2, w_6, w_2, hist_12.
        let dv0 = (v[6] - v[2]).map(|a| a.to_bits());
        assert_eq!(&plain[12..15], dv0.as_slice());
        assert_eq!(plain[12 + 9], hist[12][0].to_bits());
    }

    /// One pair, the scalar way: the kinematics of [`normal`] and `contact::law`.
    #[derive(Clone)]
    struct Pair {
        d: Vec3,
        dv: Vec3,
        wi: Vec3,
        wj: Vec3,
        ri: Real,
        rj: Real,
        inv_i: Real,
        hist: Vec3,
        p: PairParams,
    }

    /// Force on i, torques on i and j, history, overlap.
    fn scalar<const T: bool, const R: bool>(q: &Pair, hist_dt: Real, dt: Real) -> [Real; 13] {
        let dist = q.d.norm_squared().sqrt();
        let n = q.d * (1.0 / dist);
        let delta = q.ri + q.rj - dist;
        let (ci, cj) = (q.ri - 0.5 * delta, q.rj - 0.5 * delta);
        let v_rel = q.dv - (ci * q.wi + cj * q.wj).cross(&n);
        let mut hist = q.hist;
        let o = contact::law::<T, R>(
            &q.p,
            delta,
            n,
            v_rel,
            q.wi - q.wj,
            q.inv_i,
            &mut hist,
            hist_dt,
            dt,
        );
        let nxft = n.cross(&o.ft);
        let (ti, tj) = (-ci * nxft + o.m_roll, -cj * nxft - o.m_roll);
        let mut out = [0.0; 13];
        for a in 0..3 {
            (out[a], out[3 + a], out[6 + a], out[9 + a]) = (o.f[a], ti[a], tj[a], hist[a]);
        }
        out[12] = delta;
        out
    }

    /// Where the batch takes its constants from.
    #[derive(Clone, Copy, PartialEq)]
    enum Consts {
        /// The first pair's for all ([`Batch::uniform`]).
        Uniform,
        /// The first pair's but gamma_n and k_t ([`Batch::shared`]).
        Shared,
        /// Each lane its own.
        Each,
    }

    /// The batch path; `plain`: the chunks without AVX2 whatever the CPU has.
    fn lanes<const T: bool, const R: bool>(
        pairs: &[Pair],
        consts: Consts,
        plain: bool,
        hist_dt: Real,
        dt: Real,
    ) -> Vec<[Real; 13]> {
        let first = Some(pairs[0].p);
        let mut b = match consts {
            Consts::Uniform => Batch::new(first),
            Consts::Shared => Batch::new(None).shared(first),
            Consts::Each => Batch::new(None),
        };
        for (q, x) in pairs.iter().enumerate() {
            for a in 0..3 {
                set(&mut b.d[a], q, x.d[a]);
                set(&mut b.dv[a], q, x.dv[a]);
                set(&mut b.wi[a], q, x.wi[a]);
                set(&mut b.wj[a], q, x.wj[a]);
                set(&mut b.hist[a], q, x.hist[a]);
            }
            set(&mut b.dist2, q, x.d.norm_squared());
            set(&mut b.ri, q, x.ri);
            set(&mut b.rj, q, x.rj);
            set(&mut b.inv_i, q, x.inv_i);
            if consts == Consts::Shared {
                set(&mut b.gamma_n, q, x.p.gamma_n);
                set(&mut b.kt, q, x.p.kt);
            } else {
                b.set_law(q, &LaneLaw::of(&x.p));
            }
        }
        b.n = pairs.len();
        if plain {
            for c in 0..b.n.div_ceil(4) {
                normal_plain::<T>(&mut b, c, hist_dt);
            }
            for c in 0..b.n.div_ceil(4) {
                rest_plain::<T, R>(&mut b, c, dt);
            }
        } else {
            law::<T, R>(&mut b, hist_dt, dt);
        }
        (0..pairs.len())
            .map(|q| {
                let mut out = [0.0; 13];
                for a in 0..3 {
                    out[a] = get(&b.f[a], q);
                    out[3 + a] = get(&b.ti[a], q);
                    out[6 + a] = get(&b.tj[a], q);
                    out[9 + a] = if T {
                        get(&b.hist[a], q)
                    } else {
                        pairs[q].hist[a]
                    };
                }
                out[12] = get(&b.delta, q);
                let (ri, rj) = (pairs[q].ri, pairs[q].rj);
                assert_eq!(get(&b.diam, q), 2.0 * ri.min(rj));
                out
            })
            .collect()
    }

    /// Random touching pairs: overlaps up to 5 %, velocities that open and close the
    /// contact fast enough for a negative normal force, histories long enough to slide,
    /// some without spin; the flags of `p` per pair unless `same`.
    fn pairs(rng: &mut impl Rng, n: usize, same: Option<PairParams>) -> Vec<Pair> {
        let mut v3 = |s: Real| {
            Vec3::new(
                rng.random_range(-s..s),
                rng.random_range(-s..s),
                rng.random_range(-s..s),
            )
        };
        let dirs: Vec<Vec3> = (0..n).map(|_| v3(1.0)).collect();
        let vels: Vec<[Vec3; 4]> = (0..n)
            .map(|_| [v3(2.0), v3(300.0), v3(300.0), v3(1e-4)])
            .collect();
        dirs.into_iter()
            .zip(vels)
            .enumerate()
            .map(|(k, (dir, [dv, wi, wj, hist]))| {
                let (ri, rj) = (
                    0.0025 * (1.0 + (k % 3) as Real),
                    0.0025 * (1.0 + (k % 2) as Real),
                );
                let dist = (ri + rj) * (1.0 - 0.05 * ((k * 7919 % 101) as Real / 100.0));
                let p = same.unwrap_or(PairParams {
                    kn: 1e5,
                    kt: 8e4,
                    gamma_n: 0.1 * (1 + k % 4) as Real,
                    mu: 0.3,
                    muroll: 4e-5 * (k % 3) as Real,
                    limit_force: k % 2 == 0,
                    rolling_elastic: k % 3 == 0,
                    rolling_cap: k % 5 < 3,
                    rolling_torsion: k % 7 < 3,
                    ..PairParams::default()
                });
                let spin = k % 6 != 0;
                Pair {
                    d: dir.normalize() * dist,
                    dv,
                    wi: if spin { wi } else { Vec3::zeros() },
                    wj: if spin { wj } else { Vec3::zeros() },
                    ri,
                    rj,
                    inv_i: 1e6 * (1.0 + (k % 5) as Real),
                    hist: hist * (k % 4) as Real,
                    p,
                }
            })
            .collect()
    }

    fn same_bits<const T: bool, const R: bool>(pairs: &[Pair], consts: Consts) {
        let (hist_dt, dt) = (3e-6, 3e-6);
        for plain in [false, true] {
            let got = lanes::<T, R>(pairs, consts, plain, hist_dt, dt);
            for (k, (q, g)) in pairs.iter().zip(&got).enumerate() {
                let want = scalar::<T, R>(q, hist_dt, dt);
                // Bits, except the sign of a zero.
                let bits = |a: &[Real; 13]| a.map(|x| if x == 0.0 { 0 } else { x.to_bits() });
                assert_eq!(
                    bits(g),
                    bits(&want),
                    "pair {k} (tangential {T}, rolling {R}, plain {plain}): {g:?} != {want:?}"
                );
            }
        }
    }

    #[test]
    fn lanes_give_the_scalar_laws_bits_for_every_kernel_and_flag() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        // 61 pairs: a batch with a partial last chunk.
        let mixed = pairs(&mut rng, 61, None);
        same_bits::<true, true>(&mixed, Consts::Each);
        same_bits::<true, false>(&mixed, Consts::Each);
        same_bits::<false, true>(&mixed, Consts::Each);
        same_bits::<false, false>(&mixed, Consts::Each);
        let one = PairParams {
            limit_force: true,
            rolling_cap: true,
            ..mixed[0].p
        };
        let uniform = pairs(&mut rng, 40, Some(one));
        same_bits::<true, true>(&uniform, Consts::Uniform);
        same_bits::<true, true>(&uniform, Consts::Each);
        // One law, gamma_n and k_t per pair (a mixture of sizes).
        let mut mixture = uniform.clone();
        for (k, q) in mixture.iter_mut().enumerate() {
            q.p.gamma_n *= 1.0 + (k % 3) as Real;
            q.p.kt *= 1.0 + 0.1 * (k % 4) as Real;
        }
        same_bits::<true, true>(&mixture, Consts::Shared);
        same_bits::<true, false>(&mixture, Consts::Shared);
        same_bits::<false, true>(&mixture, Consts::Shared);
        // The cases the selects stand for all occur.
        let f: Vec<[Real; 13]> = mixed
            .iter()
            .map(|q| scalar::<true, true>(q, 3e-6, 3e-6))
            .collect();
        let clamped = mixed
            .iter()
            .zip(&f)
            .filter(|(q, o)| q.p.limit_force && o[..3] == [0.0; 3][..])
            .count();
        assert!(clamped > 0 && mixed.iter().any(|q| q.wi == Vec3::zeros()));
        let sliding = mixed.iter().zip(&f).filter(|(q, o)| {
            let h = Vec3::new(o[9], o[10], o[11]);
            h.norm() < (q.hist + q.dv * 3e-6).norm() * 0.999
        });
        assert!(sliding.count() > 0);
    }

    /// A lane takes the constants and flags of its templates' entry, `ti * n_types + tj` as
    /// the plan's table (here not symmetric, so that swapped templates would fail), and
    /// zeros for a pair without a law; with shared constants, only the two that differ.
    #[test]
    fn a_lane_takes_its_template_pairs_constants() {
        let law = |k: Real, rolling_cap| PairParams {
            kn: k,
            gamma_n: 2.0 * k,
            kt: 3.0 * k,
            mu: 4.0 * k,
            muroll: 5.0 * k,
            rolling_cap,
            ..PairParams::default()
        };
        let table = [
            Some(law(1.0, false)),
            Some(law(10.0, true)),
            None,
            Some(law(100.0, false)),
        ];
        let mut b = Batch::new(None).laws(&table, 2);
        for (q, (ti, tj)) in [(0, 1), (1, 0), (1, 1), (0, 0)].into_iter().enumerate() {
            b.set_pair(q, ti, tj);
        }
        let got = |q| {
            let c = [&b.kn, &b.gamma_n, &b.kt, &b.mu, &b.muroll].map(|c| get(c, q));
            (c, b.flags[q])
        };
        assert_eq!(got(0), ([10.0, 20.0, 30.0, 40.0, 50.0], ROLLING_CAP));
        assert_eq!(got(1), ([0.0; 5], 0));
        assert_eq!(got(2), ([100.0, 200.0, 300.0, 400.0, 500.0], 0));
        assert_eq!(got(3), ([1.0, 2.0, 3.0, 4.0, 5.0], 0));
        // With shared constants a lane takes only its pair's gamma_n and k_t.
        let mut b = Batch::new(None).shared(table[0]).laws(&table, 2);
        b.set_pair(0, 0, 1);
        let c = [&b.kn, &b.gamma_n, &b.kt, &b.mu, &b.muroll].map(|c| get(c, 0));
        assert_eq!((c, b.flags[0]), ([0.0, 20.0, 30.0, 0.0, 0.0], 0));
    }
}
