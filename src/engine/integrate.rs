//! Velocity Verlet for spheres (LIGGGHTS `nve/sphere`): half kick, drift, half kick of the
//! angular velocity; the second half kick after the forces. Guards and the periodic wrap
//! are folded in.

use super::guard;
use super::periodic::Periodic;
use super::state::State;
use crate::math::{Real, Vec3};
use crate::scene::Aabb;
use crate::scene::plan::OneSize;
use rayon::prelude::*;

/// First half: v += dt/2 f/m; x += dt v; w += dt/2 T/I; wrap along periodic axes,
/// shifting `x_build` with the particle so that `x - x_build` stays the unwrapped
/// displacement. Returns the largest squared displacement since the last neighbour build
/// and the number of particles now outside `removal` (the domain, unbounded along
/// periodic axes).
pub fn initial(
    st: &mut State,
    x_build: &mut [Vec3],
    removal: &Aabb,
    per: &Periodic,
    dt: Real,
    chunk: usize,
    one: Option<OneSize>,
) -> (Real, usize) {
    let State {
        x,
        v,
        w,
        f,
        torque,
        mass,
        inv_mass,
        inv_inertia,
        ..
    } = st;
    let (f, torque) = (&*f, &*torque);
    let masses = (&mass[..], &inv_mass[..], &inv_inertia[..]);
    // Chunks of `chunk`, each a plain loop: cheaper than a zip of per-item producers.
    (
        x.par_chunks_mut(chunk),
        v.par_chunks_mut(chunk),
        w.par_chunks_mut(chunk),
        x_build.par_chunks_mut(chunk),
    )
        .into_par_iter()
        .enumerate()
        .map(|(b, (x, v, w, xb))| {
            let r = b * chunk..b * chunk + x.len();
            let inv = Masses::of(one, masses, r.clone());
            drift(
                (x, v, w, xb),
                (&f[r.clone()], &torque[r], inv),
                (removal, per),
                dt,
            )
        })
        .reduce(|| (0.0, 0), join)
}

/// Two chunks' drift results as one: the larger displacement (`max` ignores a NaN, as
/// the drift's own reduction does), the particles outside summed.
pub fn join(a: (Real, usize), b: (Real, usize)) -> (Real, usize) {
    (a.0.max(b.0), a.1 + b.1)
}

/// Positions, velocities, angular velocities and build positions of a chunk.
pub type Moving<'a> = (
    &'a mut [Vec3],
    &'a mut [Vec3],
    &'a mut [Vec3],
    &'a mut [Vec3],
);
/// Forces, torques and masses of the same chunk.
pub type Pushes<'a> = (&'a [Vec3], &'a [Vec3], Masses<'a>);

/// Masses, inverse masses and inverse inertias: per particle, or one for all (one sphere
/// size).
#[derive(Clone, Copy)]
pub enum Masses<'a> {
    Each(&'a [Real], &'a [Real], &'a [Real]),
    One(Real, Real, Real),
}

impl<'a> Masses<'a> {
    /// The plan's one size, or the particles' `r` of these arrays.
    pub fn of(
        one: Option<OneSize>,
        (m, inv_m, inv_i): (&'a [Real], &'a [Real], &'a [Real]),
        r: std::ops::Range<usize>,
    ) -> Self {
        match one {
            Some(s) => Masses::One(s.mass, s.inv_mass, s.inv_inertia),
            None => Masses::Each(&m[r.clone()], &inv_m[r.clone()], &inv_i[r]),
        }
    }

    /// Particle k's (m, 1/m, 1/I).
    #[inline(always)]
    fn at(&self, k: usize) -> (Real, Real, Real) {
        match *self {
            Masses::Each(m, im, ii) => (m[k], im[k], ii[k]),
            Masses::One(m, im, ii) => (m, im, ii),
        }
    }

    /// Whether it holds `n` particles' values.
    fn holds(&self, n: usize) -> bool {
        match self {
            Masses::Each(m, im, ii) => m.len() == n && im.len() == n && ii.len() == n,
            Masses::One(..) => true,
        }
    }

    /// From particle `k` on.
    #[inline(always)]
    fn from(self, k: usize) -> Self {
        match self {
            Masses::Each(m, im, ii) => Masses::Each(&m[k..], &im[k..], &ii[k..]),
            one => one,
        }
    }
}

/// [`initial`] over one chunk: (largest squared displacement, particles outside). The
/// zoned force pass also runs it on its chunks when it drifts ahead (`forces.rs`).
#[inline(always)]
pub fn drift(m: Moving, k: Pushes, bounds: (&Aabb, &Periodic), dt: Real) -> (Real, usize) {
    let steps = (0.5 * dt, dt);
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked above.
        return unsafe { avx2::drift(m, k, bounds, steps) };
    }
    drift_plain(m, k, bounds, steps)
}

#[inline(always)]
fn drift_plain(
    (x, v, w, xb): Moving,
    (f, t, inv): Pushes,
    (removal, per): (&Aabb, &Periodic),
    (h, dt): (Real, Real),
) -> (Real, usize) {
    let (mut disp2, mut out) = (0.0, 0);
    let moving = x.iter_mut().zip(v).zip(w.iter_mut().zip(xb));
    for (k, (((x, v), (w, xb)), (f, t))) in moving.zip(f.iter().zip(t)).enumerate() {
        let (_, im, ii) = inv.at(k);
        // Worked on in registers and stored once (reloading what was just stored costs a
        // store-to-load forward per particle).
        let nv = *v + f * (h * im);
        let mut p = *x + nv * dt;
        *w += t * (h * ii);
        if per.any {
            per.wrap_with(&mut p, xb);
        }
        (*v, *x) = (nv, p);
        // `|`, not `||`: a branch per axis would cost more than the compares.
        let outside = (0..3).fold(false, |o, a| {
            o | (p[a] < removal.lo[a]) | (p[a] > removal.hi[a])
        });
        out += outside as usize;
        disp2 = Real::max(disp2, (p - *xb).norm_squared());
    }
    (disp2, out)
}

/// [`drift_plain`] four particles at a time: their 12 doubles of each array in three
/// registers, [x0 y0 z0 x1] [y1 z1 x2 y2] [z2 x3 y3 z3], so that every load and store is a
/// whole register (a `Vec3` per register took a masked load per array and two stores per
/// vector); the same operations per component, the rest of the chunk plain.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::*;
    use crate::engine::lanes::avx2::{Four, load4, spread, store4};
    use std::arch::x86_64::*;

    /// `a + b * c`, register by register.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn add_mul(a: Four, b: Four, c: Four) -> Four {
        std::array::from_fn(|k| _mm256_add_pd(a[k], _mm256_mul_pd(b[k], c[k])))
    }

    /// The first four particles' m, 1/m and 1/I over their components, each times its
    /// `scale` if given (`h * im` as the scalar path multiplies it).
    #[target_feature(enable = "avx2")]
    #[inline]
    fn factors(k: Masses, scale: [Option<__m256d>; 3]) -> [Four; 3] {
        let scaled = |a: Real, s: Option<__m256d>| {
            let a = _mm256_set1_pd(a);
            [s.map_or(a, |s| _mm256_mul_pd(s, a)); 3]
        };
        match k {
            Masses::One(m, im, ii) => [
                scaled(m, scale[0]),
                scaled(im, scale[1]),
                scaled(ii, scale[2]),
            ],
            Masses::Each(m, im, ii) => {
                let at = |a: &[Real], s: Option<__m256d>| {
                    // SAFETY: four doubles (the slice is checked).
                    let a = unsafe { _mm256_loadu_pd(a[..4].as_ptr()) };
                    spread(s.map_or(a, |s| _mm256_mul_pd(s, a)))
                };
                [at(m, scale[0]), at(im, scale[1]), at(ii, scale[2])]
            }
        }
    }

    /// One value per axis over the components: [b0 b1 b2 b0] [b1 b2 b0 b1] [b2 b0 b1 b2].
    #[target_feature(enable = "avx2")]
    #[inline]
    fn per_axis(b: [Real; 3]) -> Four {
        [
            _mm256_setr_pd(b[0], b[1], b[2], b[0]),
            _mm256_setr_pd(b[1], b[2], b[0], b[1]),
            _mm256_setr_pd(b[2], b[0], b[1], b[2]),
        ]
    }

    /// Of a comparison over the components, bit m set if any of particle m's three is.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn any_of_three(m: Four) -> u32 {
        let bits = |r: __m256d| _mm256_movemask_pd(r) as u32;
        let g = bits(m[0]) | bits(m[1]) << 4 | bits(m[2]) << 8;
        let g = g | g >> 1 | g >> 2;
        (g & 1) | (g >> 2 & 2) | (g >> 4 & 4) | (g >> 6 & 8)
    }

    /// Each particle's (x² + y²) + z², as `norm_squared` sums them, for particles 0, 3, 2,
    /// 1 in that lane order (the fewest shuffles; only their largest is wanted).
    #[target_feature(enable = "avx2")]
    #[inline]
    fn norm2(d: Four) -> __m256d {
        let s = d.map(|r| _mm256_mul_pd(r, r));
        // [x0 x3 x2 x1], [y1 y0 y3 y2] -> [y0 y3 y2 y1], [z2 z1 z0 z3] -> [z0 z3 z2 z1].
        let x = _mm256_blend_pd::<0b0010>(_mm256_blend_pd::<0b0100>(s[0], s[1]), s[2]);
        let y = _mm256_blend_pd::<0b0100>(_mm256_blend_pd::<0b1001>(s[0], s[1]), s[2]);
        let z = _mm256_blend_pd::<0b1001>(_mm256_blend_pd::<0b0010>(s[0], s[1]), s[2]);
        let (y, z) = (
            _mm256_permute4x64_pd::<0x39>(y),
            _mm256_permute4x64_pd::<0x4E>(z),
        );
        _mm256_add_pd(_mm256_add_pd(x, y), z)
    }

    #[target_feature(enable = "avx2")]
    pub fn close_four(
        (v, w, f, t): Closing,
        k: Masses,
        gravity: Vec3,
        dt: Real,
        kick: bool,
    ) -> u32 {
        let h = _mm256_set1_pd(0.5 * dt);
        let [m, cm, ci] = factors(k, [None, Some(h), Some(h)]);
        let nf = add_mul(load4(f), m, per_axis(gravity.into()));
        store4(f, nf);
        if !kick {
            return 0;
        }
        let nv = add_mul(load4(v), nf, cm);
        let nw = add_mul(load4(w), load4(t), ci);
        store4(v, nv);
        store4(w, nw);
        // `<=` and `<` are false for NaN, as in `kick`.
        let ok = _mm256_and_pd(
            _mm256_cmp_pd::<_CMP_LE_OQ>(norm2(nv), _mm256_set1_pd(LIMIT2)),
            _mm256_cmp_pd::<_CMP_LT_OQ>(norm2(nw), _mm256_set1_pd(Real::INFINITY)),
        );
        // Lanes 0, 1, 2, 3 hold particles 0, 3, 2, 1 (`norm2`).
        let lanes = !_mm256_movemask_pd(ok) as u32 & 0b1111;
        (lanes & 0b0101) | (lanes >> 2 & 0b0010) | (lanes << 2 & 0b1000)
    }

    #[target_feature(enable = "avx2")]
    pub fn drift(
        (x, v, w, xb): Moving,
        (f, t, inv): Pushes,
        (removal, per): (&Aabb, &Periodic),
        (h, dt): (Real, Real),
    ) -> (Real, usize) {
        let n = x.len();
        assert!(v.len() == n && w.len() == n && xb.len() == n);
        assert!(f.len() == n && t.len() == n && inv.holds(n));
        // Wrapped along periodic axes only: the others' bounds infinite.
        let wrap_at = |b: Vec3, far: Real| {
            per_axis(std::array::from_fn(
                |a| if per.axes[a] { b[a] } else { far },
            ))
        };
        let (wlo, whi) = (
            wrap_at(per.lo, Real::NEG_INFINITY),
            wrap_at(per.hi, Real::INFINITY),
        );
        let (lo, hi) = (per_axis(removal.lo.into()), per_axis(removal.hi.into()));
        let vdt = [_mm256_set1_pd(dt); 3];
        let vh = _mm256_set1_pd(h);
        let (mut far, mut out) = (_mm256_setzero_pd(), 0);
        let whole = n - n % 4;
        for k in (0..whole).step_by(4) {
            let [_, cm, ci] = factors(inv.from(k), [None, Some(vh), Some(vh)]);
            let nv = add_mul(load4(&v[k..]), load4(&f[k..]), cm);
            let mut p = add_mul(load4(&x[k..]), nv, vdt);
            let nw = add_mul(load4(&w[k..]), load4(&t[k..]), ci);
            store4(&mut w[k..], nw);
            store4(&mut v[k..], nv);
            store4(&mut x[k..], p);
            if per.any {
                let off = any_of_three(std::array::from_fn(|r| {
                    _mm256_or_pd(
                        _mm256_cmp_pd::<_CMP_LT_OQ>(p[r], wlo[r]),
                        _mm256_cmp_pd::<_CMP_GE_OQ>(p[r], whi[r]),
                    )
                }));
                // Rare: the scalar wrap, which also shifts the build positions.
                if off != 0 {
                    for m in (0..4).filter(|m| off >> m & 1 != 0) {
                        per.wrap_with(&mut x[k + m], &mut xb[k + m]);
                    }
                    p = load4(&x[k..]);
                }
            }
            let outside = any_of_three(std::array::from_fn(|r| {
                _mm256_or_pd(
                    _mm256_cmp_pd::<_CMP_LT_OQ>(p[r], lo[r]),
                    _mm256_cmp_pd::<_CMP_GT_OQ>(p[r], hi[r]),
                )
            }));
            out += outside.count_ones() as usize;
            let b = load4(&xb[k..]);
            let d = std::array::from_fn(|r| _mm256_sub_pd(p[r], b[r]));
            // `max_pd(a, b)` returns b where a is NaN, as `Real::max` ignores a NaN.
            far = _mm256_max_pd(norm2(d), far);
        }
        let mut lanes = [0.0; 4];
        // SAFETY: four doubles.
        unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), far) };
        let tail = inv.from(whole);
        let (disp2, rest) = drift_plain(
            (
                &mut x[whole..],
                &mut v[whole..],
                &mut w[whole..],
                &mut xb[whole..],
            ),
            (&f[whole..], &t[whole..], tail),
            (removal, per),
            (h, dt),
        );
        (lanes.into_iter().fold(disp2, Real::max), out + rest)
    }
}

/// Second half kick of one sphere: v += dt/2 f/m; w += dt/2 T/I. Returns whether its
/// velocity or angular velocity is not finite or its speed exceeds [`guard::MAX_SPEED`].
/// The position needs no test: the drift adds dt v(t + dt/2) to a finite position, so it
/// can turn non-finite only through a non-finite v(t + dt/2), and then the kicked velocity,
/// v(t + dt/2) plus a term, is not finite either and fails here in the same step.
#[inline(always)]
pub fn kick(
    (v, w): (&mut Vec3, &mut Vec3),
    (f, t): (&Vec3, &Vec3),
    (inv_mass, inv_inertia): (Real, Real),
    dt: Real,
) -> bool {
    let h = 0.5 * dt;
    // The guard reads the kicked values from registers: reloaded from the stores just made,
    // they cost a store-forwarding stall per particle (a 16-byte load over two stores).
    let (nv, nw) = (*v + *f * (h * inv_mass), *w + *t * (h * inv_inertia));
    (*v, *w) = (nv, nw);
    // `<=` is false for NaN, so a NaN velocity fails too; `&`, not `&&`: every particle
    // takes this test, and branches cost more.
    !((nv.norm_squared() <= LIMIT2) & nw.norm_squared().is_finite())
}

/// The kick's speed limit, squared.
const LIMIT2: Real = guard::MAX_SPEED * guard::MAX_SPEED;

/// The sums (`f`, `t`) and velocities of four consecutive particles.
pub type Closing<'a> = (&'a mut [Vec3], &'a mut [Vec3], &'a mut [Vec3], &'a [Vec3]);

/// Gravity onto the first four particles' forces, `f += m g`, then (with `kick`) their
/// closing half kicks as [`kick`], with the same bits: bit q is set if particle q's kicked
/// state is not finite or too fast.
#[inline(always)]
pub fn close_four(body: Closing, k: Masses, gravity: Vec3, dt: Real, kick: bool) -> u32 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked above.
        return unsafe { avx2::close_four(body, k, gravity, dt, kick) };
    }
    close_four_plain(body, k, gravity, dt, kick)
}

fn close_four_plain((v, w, f, t): Closing, k: Masses, gravity: Vec3, dt: Real, kick: bool) -> u32 {
    let mut bad = 0;
    for q in 0..4 {
        let (m, im, ii) = k.at(q);
        f[q] += m * gravity;
        if kick && self::kick((&mut v[q], &mut w[q]), (&f[q], &t[q]), (im, ii), dt) {
            bad |= 1 << q;
        }
    }
    bad
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// The AVX2 and the plain drift give the same bits: states, build positions shifted by
    /// the wrap, the largest displacement and the count outside, with particles that wrap
    /// and particles that leave.
    #[test]
    fn both_drifts_give_the_same_bits() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        // Not a multiple of four: the vector drift's last particles go the plain way.
        let n = 503;
        let domain = Aabb {
            lo: Vec3::new(0.0, -0.01, 0.0),
            hi: Vec3::new(0.02, 0.01, 0.05),
        };
        let per = Periodic::from_domain(domain, [true, true, false]);
        let mut r3 = |s: Real| Vec3::from_fn(|_, _| s * (rng.random::<Real>() - 0.5));
        let x: Vec<Vec3> = (0..n)
            .map(|_| r3(0.06) + Vec3::new(0.01, 0.0, 0.025))
            .collect();
        let (v, w): (Vec<Vec3>, Vec<Vec3>) = (
            (0..n).map(|_| r3(40.0)).collect(),
            (0..n).map(|_| r3(9.0)).collect(),
        );
        let (f, t): (Vec<Vec3>, Vec<Vec3>) = (
            (0..n).map(|_| r3(1.0)).collect(),
            (0..n).map(|_| r3(1e-3)).collect(),
        );
        let xb: Vec<Vec3> = x.iter().map(|p| p + r3(1e-3)).collect();
        let (im, ii): (Vec<Real>, Vec<Real>) = (
            (0..n).map(|_| 1e4 * rng.random::<Real>()).collect(),
            (0..n).map(|_| 1e9 * rng.random::<Real>()).collect(),
        );
        // The drift reads no mass.
        let m = vec![Real::NAN; n];
        let run = |plain: bool, inv: Masses| {
            let (mut x, mut v, mut w, mut xb) = (x.clone(), v.clone(), w.clone(), xb.clone());
            let m = (&mut x[..], &mut v[..], &mut w[..], &mut xb[..]);
            let k = (&f[..], &t[..], inv);
            let steps = (0.5e-4, 1e-4);
            let r = if plain {
                drift_plain(m, k, (&domain, &per), steps)
            } else {
                drift(m, k, (&domain, &per), 1e-4)
            };
            let bits = |a: &[Vec3]| {
                a.iter()
                    .flat_map(|p| p.iter().map(|c| c.to_bits()))
                    .collect::<Vec<u64>>()
            };
            (r.0.to_bits(), r.1, bits(&x), bits(&v), bits(&w), bits(&xb))
        };
        let each = Masses::Each(&m, &im, &ii);
        let (plain, vector) = (run(true, each), run(false, each));
        assert_eq!(plain, vector);
        // One mass and inertia for all, broadcast or loaded: the same bits.
        let (im1, ii1) = (vec![im[0]; n], vec![ii[0]; n]);
        let loaded = run(false, Masses::Each(&m, &im1, &ii1));
        let one = Masses::One(Real::NAN, im[0], ii[0]);
        assert_eq!(run(true, one), loaded);
        assert_eq!(run(false, one), loaded);
        // Some particles left along z, some wrapped (their build positions shifted).
        assert!(plain.1 > 10 && plain.1 < n / 2, "{} outside", plain.1);
        let shifted = xb
            .iter()
            .flat_map(|p| p.iter().map(|c| c.to_bits()))
            .zip(&plain.5)
            .filter(|(a, b)| a != *b)
            .count();
        assert!(shifted > 10, "{shifted} build coordinates shifted");
    }

    /// Every particle outside the box counts once, whichever of four it is and along
    /// whichever axis (the vector drift tests four particles' twelve coordinates at once),
    /// and the largest displacement is whichever particle's it is.
    #[test]
    fn each_particle_outside_counts_once() {
        let domain = Aabb {
            lo: Vec3::zeros(),
            hi: Vec3::repeat(1.0),
        };
        let per = Periodic::from_domain(domain, [false; 3]);
        let n = 8;
        let z = vec![Vec3::zeros(); n];
        for a in 0..3 {
            for m in 0..n {
                let mut x = vec![Vec3::repeat(0.5); n];
                let (mut v, mut w, mut xb) = (z.clone(), z.clone(), x.clone());
                x[m][a] = 1.5;
                x[(m + 3) % n][a] = -0.5;
                // Particle m moved the farthest: 1 along a (the other 0.5 back).
                xb[(m + 3) % n][a] = 0.0;
                let got = drift(
                    (&mut x, &mut v, &mut w, &mut xb),
                    (&z, &z, Masses::One(1.0, 1.0, 1.0)),
                    (&domain, &per),
                    1.0,
                );
                assert_eq!(
                    got,
                    (1.0, 2),
                    "particles {m} and {} along axis {a}",
                    (m + 3) % n
                );
            }
        }
    }

    /// The AVX2 and the plain close of four particles give the same bits, and flag each
    /// particle left too fast or not finite, whichever of the four it is.
    #[test]
    fn both_closes_give_the_same_bits_and_flags() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        let mut r3 = |s: Real| Vec3::from_fn(|_, _| s * (rng.random::<Real>() - 0.5));
        let n = 4;
        let (v, w, f, t): (Vec<Vec3>, Vec<Vec3>, Vec<Vec3>, Vec<Vec3>) = (
            (0..n).map(|_| r3(4.0)).collect(),
            (0..n).map(|_| r3(90.0)).collect(),
            (0..n).map(|_| r3(1e-3)).collect(),
            (0..n).map(|_| r3(1e-6)).collect(),
        );
        let mass: Vec<Real> = (0..n).map(|k| 1e-4 * (1.0 + k as Real)).collect();
        let im: Vec<Real> = mass.iter().map(|m| 1.0 / m).collect();
        let ii: Vec<Real> = mass.iter().map(|m| 4e5 / m).collect();
        let g = Vec3::new(0.1, -0.2, -9.81);
        let bits = |a: &[Vec3]| -> Vec<u64> {
            a.iter()
                .flat_map(|p| p.iter().map(|c| c.to_bits()))
                .collect()
        };
        type Moving = (Vec<Vec3>, Vec<Vec3>, Vec<Vec3>);
        let run = |plain: bool, k: Masses, (mut v, mut w, mut f): Moving, kick: bool| {
            let body = (&mut v[..], &mut w[..], &mut f[..], &t[..]);
            let bad = if plain {
                close_four_plain(body, k, g, 3e-6, kick)
            } else {
                close_four(body, k, g, 3e-6, kick)
            };
            (bad, bits(&v), bits(&w), bits(&f))
        };
        let both = |k: Masses, state: Moving, kick: bool| {
            let plain = run(true, k, state.clone(), kick);
            assert_eq!(plain, run(false, k, state, kick));
            plain.0
        };
        let each = Masses::Each(&mass, &im, &ii);
        let one = Masses::One(mass[0], im[0], ii[0]);
        let state = (v.clone(), w.clone(), f.clone());
        for k in [each, one] {
            assert_eq!(both(k, state.clone(), true), 0);
            assert_eq!(both(k, state.clone(), false), 0);
            for q in 0..4 {
                // Too fast, or a spin not finite: flagged, whichever particle it is.
                let (mut fast, mut spin) = (state.clone(), state.clone());
                fast.0[q] = Vec3::new(0.0, 2.0 * guard::MAX_SPEED, 0.0);
                spin.1[q][2] = Real::NAN;
                assert_eq!(both(k, fast, true), 1 << q, "too fast: particle {q}");
                assert_eq!(both(k, spin, true), 1 << q, "spin: particle {q}");
            }
        }
    }
}
