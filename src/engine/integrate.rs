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
    let h = 0.5 * dt;
    let State {
        x,
        v,
        w,
        f,
        torque,
        inv_mass,
        inv_inertia,
        ..
    } = st;
    let (f, torque, inv_mass, inv_inertia) = (&*f, &*torque, &*inv_mass, &*inv_inertia);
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
            let inv = match one {
                Some(s) => Inverse::One(s.inv_mass, s.inv_inertia),
                None => Inverse::Each(&inv_mass[r.clone()], &inv_inertia[r.clone()]),
            };
            let own = (&f[r.clone()], &torque[r], inv);
            drift((x, v, w, xb), own, (removal, per), (h, dt))
        })
        .reduce(|| (0.0, 0), |a, b| (a.0.max(b.0), a.1 + b.1))
}

/// Positions, velocities, angular velocities and build positions of a chunk.
type Moving<'a> = (
    &'a mut [Vec3],
    &'a mut [Vec3],
    &'a mut [Vec3],
    &'a mut [Vec3],
);
/// Forces, torques, inverse masses and inertias of the same chunk.
type Pushes<'a> = (&'a [Vec3], &'a [Vec3], Inverse<'a>);

/// Inverse masses and inertias: per particle, or one pair for all (one sphere size).
#[derive(Clone, Copy)]
enum Inverse<'a> {
    Each(&'a [Real], &'a [Real]),
    One(Real, Real),
}

impl Inverse<'_> {
    /// Particle k's (1/m, 1/I).
    #[inline(always)]
    fn at(&self, k: usize) -> (Real, Real) {
        match *self {
            Inverse::Each(m, i) => (m[k], i[k]),
            Inverse::One(m, i) => (m, i),
        }
    }

    /// Whether it holds `n` particles' values.
    fn holds(&self, n: usize) -> bool {
        match self {
            Inverse::Each(m, i) => m.len() == n && i.len() == n,
            Inverse::One(..) => true,
        }
    }
}

/// [`initial`] over one chunk: (largest squared displacement, particles outside).
#[inline(always)]
fn drift(m: Moving, k: Pushes, bounds: (&Aabb, &Periodic), steps: (Real, Real)) -> (Real, usize) {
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
        let (im, ii) = inv.at(k);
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

/// [`drift_plain`] with each `Vec3` in one register: the same operations per component.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::*;
    use crate::engine::lanes::avx2::{load3, store3};
    use std::arch::x86_64::*;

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
            _mm256_setr_pd(
                if per.axes[0] { b[0] } else { far },
                if per.axes[1] { b[1] } else { far },
                if per.axes[2] { b[2] } else { far },
                0.0,
            )
        };
        let (wlo, whi) = (
            wrap_at(per.lo, Real::NEG_INFINITY),
            wrap_at(per.hi, Real::INFINITY),
        );
        let (lo, hi) = (load3(&removal.lo), load3(&removal.hi));
        let vdt = _mm256_set1_pd(dt);
        let (mut disp2, mut out) = (0.0, 0);
        for k in 0..n {
            let (im, ii) = inv.at(k);
            let nv = _mm256_add_pd(
                load3(&v[k]),
                _mm256_mul_pd(load3(&f[k]), _mm256_set1_pd(h * im)),
            );
            let mut p = _mm256_add_pd(load3(&x[k]), _mm256_mul_pd(nv, vdt));
            let nw = _mm256_add_pd(
                load3(&w[k]),
                _mm256_mul_pd(load3(&t[k]), _mm256_set1_pd(h * ii)),
            );
            store3(&mut w[k], nw);
            store3(&mut v[k], nv);
            if per.any {
                let off = _mm256_or_pd(
                    _mm256_cmp_pd::<_CMP_LT_OQ>(p, wlo),
                    _mm256_cmp_pd::<_CMP_GE_OQ>(p, whi),
                );
                // Rare: the scalar wrap, which also shifts the build position.
                if _mm256_movemask_pd(off) & 0b111 != 0 {
                    let mut q = Vec3::zeros();
                    store3(&mut q, p);
                    per.wrap_with(&mut q, &mut xb[k]);
                    p = load3(&q);
                }
            }
            store3(&mut x[k], p);
            let outside = _mm256_or_pd(
                _mm256_cmp_pd::<_CMP_LT_OQ>(p, lo),
                _mm256_cmp_pd::<_CMP_GT_OQ>(p, hi),
            );
            out += (_mm256_movemask_pd(outside) & 0b111 != 0) as usize;
            let d = _mm256_sub_pd(p, load3(&xb[k]));
            let d2 = _mm256_mul_pd(d, d);
            let (lo2, hi2) = (_mm256_castpd256_pd128(d2), _mm256_extractf128_pd::<1>(d2));
            let sum = _mm_add_sd(_mm_add_sd(lo2, _mm_unpackhi_pd(lo2, lo2)), hi2);
            disp2 = Real::max(disp2, _mm_cvtsd_f64(sum));
        }
        (disp2, out)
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
    const LIMIT2: Real = guard::MAX_SPEED * guard::MAX_SPEED;
    !((nv.norm_squared() <= LIMIT2) & nw.norm_squared().is_finite())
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
        let n = 500;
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
        let run = |plain: bool, inv: Inverse| {
            let (mut x, mut v, mut w, mut xb) = (x.clone(), v.clone(), w.clone(), xb.clone());
            let m = (&mut x[..], &mut v[..], &mut w[..], &mut xb[..]);
            let k = (&f[..], &t[..], inv);
            let steps = (0.5e-4, 1e-4);
            let r = if plain {
                drift_plain(m, k, (&domain, &per), steps)
            } else {
                drift(m, k, (&domain, &per), steps)
            };
            let bits = |a: &[Vec3]| {
                a.iter()
                    .flat_map(|p| p.iter().map(|c| c.to_bits()))
                    .collect::<Vec<u64>>()
            };
            (r.0.to_bits(), r.1, bits(&x), bits(&v), bits(&w), bits(&xb))
        };
        let each = Inverse::Each(&im, &ii);
        let (plain, vector) = (run(true, each), run(false, each));
        assert_eq!(plain, vector);
        // One mass and inertia for all, broadcast or loaded: the same bits.
        let (im1, ii1) = (vec![im[0]; n], vec![ii[0]; n]);
        let loaded = run(false, Inverse::Each(&im1, &ii1));
        let one = Inverse::One(im[0], ii[0]);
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
}
