//! Periodic boundaries: along a periodic axis the domain's extent is the period, positions
//! wrap into `[lo, hi)` and particle pairs interact through the minimum image.

use crate::deck::Diagnostic;
use crate::math::{Lane, Real, Vec3};
use crate::scene::{Aabb, Scene};

/// How many cutoffs of the largest pair (2 r_max + skin) a period must hold: then a pair
/// within its cutoff has one nearest image, and the neighbour grid's cells within any
/// particle's reach are distinct along the period, so no pair is found twice through the
/// wrap.
pub const MIN_CELLS: usize = 3;

/// The periodic axes of a scene, as the kernels use them.
#[derive(Clone, Copy, Debug)]
pub struct Periodic {
    /// Some axis is periodic.
    pub any: bool,
    pub axes: [bool; 3],
    pub lo: Vec3,
    pub hi: Vec3,
    /// Period per axis (0 on non-periodic axes, so the image shift vanishes there).
    pub len: Vec3,
    /// 1 / period (0 on non-periodic axes).
    pub inv: Vec3,
}

/// 1.5 * 2^52: (x + ROUND) - ROUND is x rounded to the nearest integer for |x| < 2^51, in
/// two exact steps.
pub const ROUND: Real = 6755399441055744.0;

impl Periodic {
    pub fn new(scene: &Scene) -> Self {
        Periodic::from_domain(scene.domain, scene.periodic)
    }

    /// Periodic along `axes` of domain `d`.
    pub fn from_domain(d: Aabb, axes: [bool; 3]) -> Self {
        let len = Vec3::from_fn(|a, _| if axes[a] { d.hi[a] - d.lo[a] } else { 0.0 });
        let inv = len.map(|l| if l > 0.0 { 1.0 / l } else { 0.0 });
        Periodic {
            any: axes.iter().any(|&p| p),
            axes,
            lo: d.lo,
            hi: d.hi,
            len,
            inv,
        }
    }

    /// Minimum image of a separation vector: d - L round(d/L) per axis (at exactly half a
    /// period either image). Rounds by adding and subtracting [`ROUND`] (`round` is a libm
    /// call on baseline x86-64) and without branches (a comparison would become one): in a
    /// box a dozen diameters wide a sixth of the pairs cross the boundary along each
    /// periodic axis, in no predictable order. On non-periodic axes L = 1/L = 0.
    #[inline(always)]
    pub fn image(&self, mut d: Vec3) -> Vec3 {
        for a in 0..3 {
            d[a] = self.image_axis(a, d[a]);
        }
        d
    }

    /// [`image`](Self::image) along axis `a`, for a scalar or lanes.
    #[inline(always)]
    pub fn image_axis<T: Lane>(&self, a: usize, d: T) -> T {
        let k = (d * T::splat(self.inv[a]) + T::splat(ROUND)) - T::splat(ROUND);
        d - k * T::splat(self.len[a])
    }

    /// Wrap `x` into `[lo, hi)` along the periodic axes.
    #[inline(always)]
    pub fn wrap(&self, x: &mut Vec3) {
        self.wrap_with(x, &mut Vec3::zeros());
    }

    /// Wrap `x` as [`Periodic::wrap`] and shift `with` by what `x` moved (only along the
    /// axes that wrapped: the drift calls this for every particle, and most stay put).
    #[inline(always)]
    pub fn wrap_with(&self, x: &mut Vec3, with: &mut Vec3) {
        for a in 0..3 {
            if self.axes[a] && (x[a] < self.lo[a] || x[a] >= self.hi[a]) {
                let old = x[a];
                x[a] -= self.len[a] * ((x[a] - self.lo[a]) * self.inv[a]).floor();
                // Rounding can land exactly on hi (e.g. x = lo - 1e-20).
                if x[a] >= self.hi[a] {
                    x[a] = self.lo[a];
                }
                with[a] += x[a] - old;
            }
        }
    }

    /// The box a particle may not leave: the domain, unbounded along periodic axes.
    pub fn removal_box(&self) -> Aabb {
        let mut b = Aabb {
            lo: self.lo,
            hi: self.hi,
        };
        for a in 0..3 {
            if self.axes[a] {
                b.lo[a] = Real::NEG_INFINITY;
                b.hi[a] = Real::INFINITY;
            }
        }
        b
    }
}

/// The condition the neighbour grid needs: along each periodic axis the period is at least
/// [`MIN_CELLS`] cells of `2 r_max + skin` (r_max the largest template radius). `None` when
/// it holds; otherwise the error, for the scene validator and [`super::Engine::try_new`].
pub fn check(scene: &Scene) -> Option<Diagnostic> {
    let cell = 2.0 * scene.max_radius() + scene.skin;
    let bad: Vec<String> = (0..3)
        .filter(|&a| scene.periodic[a])
        .filter(|&a| scene.domain.hi[a] - scene.domain.lo[a] < MIN_CELLS as Real * cell)
        .map(|a| {
            format!(
                "{} (period {:.4e} m)",
                ["x", "y", "z"][a],
                scene.domain.hi[a] - scene.domain.lo[a]
            )
        })
        .collect();
    (!bad.is_empty()).then(|| {
        Diagnostic::error(format!(
            "periodic axis {} is shorter than {MIN_CELLS} neighbour cells of 2 r_max + skin = {cell:.4e} m",
            bad.join(", ")
        ))
        .help(format!(
            "make the domain along a periodic axis at least {:.4e} m long, or use smaller particles or a smaller skin",
            MIN_CELLS as Real * cell
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The image is the shortest of d + k L along periodic axes (within rounding of one
    /// subtraction), whatever the number of periods; other axes are left unchanged.
    #[test]
    fn image_is_the_nearest_copy() {
        let lo = Vec3::new(0.0, -0.3, 0.0);
        let hi = Vec3::new(0.06, 0.3, 1.0);
        let p = Periodic::from_domain(Aabb { lo, hi }, [true, true, false]);
        for k in -400..=400 {
            let d = Vec3::new(k as Real * 4.1e-4, k as Real * -3.7e-3, k as Real * 0.01);
            let m = p.image(d);
            for (a, l) in [(0, 0.06), (1, 0.6)] {
                assert!(
                    m[a].abs() <= 0.5 * l * (1.0 + 1e-12),
                    "axis {a}: {} -> {}",
                    d[a],
                    m[a]
                );
                let periods = (d[a] - m[a]) / l;
                assert!(
                    (periods - periods.round()).abs() < 1e-9,
                    "axis {a}: {periods}"
                );
            }
            assert_eq!(m.z, d.z);
        }
    }
}
