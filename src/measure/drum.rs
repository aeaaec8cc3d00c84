//! Dynamic angle of repose: the slope of the free surface in a rotating drum's cross-section.
//!
//! Method, for a drum along world axis `axis` (0 = x, 1 = y, 2 = z) through `center` with inner
//! radius `radius`:
//! 1. All particles are projected onto the cross-section (the axial coordinate is ignored, so
//!    every slice along the drum contributes). In-plane coordinates are `v` along `up` with its
//!    axial part removed, and `u = v x a` where `a` is the unit drum axis; `(u, v, a)` is
//!    right-handed, e.g. `u = x, v = y` for a drum along z with `up = y`.
//! 2. `u` is binned with width `bin_width` (default: the mean particle radius; narrow bins are
//!    fine because the projection of a long drum is densely filled). A bin's *surface particle*
//!    is its particle with the highest top `v + r`, and its surface point is `(u, v + r)` of that
//!    particle.
//! 3. A bin is dropped when it holds fewer than `min_count` particles (default 3: the sparse
//!    ends of the chord), or when its surface particle is closer than `wall_margin` to the drum
//!    wall (gap `radius - |(u, v)| - r`; default 0: the study's drum is only about seven
//!    particle diameters wide, and dropping the bins within one diameter of the wall, where
//!    the wall drags the surface, leaves too few points and biases the angle low — set a margin
//!    for wide drums).
//! 4. A least-squares line `v = slope * u + c` is fitted to the remaining surface points.
//!    `signed_angle = atan(slope)` in degrees is positive when the surface rises towards +u,
//!    which is the rising side of a drum turning positively (right-hand rule) about +axis;
//!    `angle` is its magnitude.
//!
//! Particles flung above the bed (cataracting) are not filtered out: at high speeds raise
//! `min_count` or measure in the caller over a region that excludes them.

use super::{MeasureError, Particles, fit_line, positive, unit_up};
use crate::math::Vec3;

/// Tuning of [`dynamic_angle`]; `None` lengths scale with the mean particle size.
#[derive(Clone, Debug)]
pub struct DrumOptions {
    /// Width of the bins along u, m (default: mean radius).
    pub bin_width: Option<f64>,
    /// Minimum gap between a surface particle and the wall, m (default: 0).
    pub wall_margin: Option<f64>,
    /// Minimum number of particles in a bin.
    pub min_count: usize,
}

impl Default for DrumOptions {
    fn default() -> Self {
        DrumOptions {
            bin_width: None,
            wall_margin: None,
            min_count: 3,
        }
    }
}

#[derive(Clone, Debug)]
pub struct DrumResult {
    /// |signed_angle|, degrees.
    pub angle: f64,
    /// Positive when the surface rises towards +u (see the module documentation), degrees.
    pub signed_angle: f64,
    /// Fitted surface `v = slope * u + intercept` relative to the drum centre, m.
    pub slope: f64,
    pub intercept: f64,
    /// The fitted surface points `(u, v + r)`, m.
    pub points: Vec<(f64, f64)>,
}

/// Angle of the free surface in the drum's cross-section; see the module documentation.
pub fn dynamic_angle(
    p: &Particles,
    axis: usize,
    center: Vec3,
    radius: f64,
    up: Vec3,
    opts: &DrumOptions,
) -> Result<DrumResult, MeasureError> {
    p.checked_len()?;
    if axis > 2 {
        return Err(MeasureError::BadAxis(axis));
    }
    let radius = positive("radius", radius)?;
    let a = Vec3::ith(axis, 1.0);
    let up = unit_up(up)?;
    let v_dir = up - a * up.dot(&a);
    // A vertical tilted by more than ~84 deg towards the axis leaves no usable cross-section.
    if v_dir.norm() < 0.1 {
        return Err(MeasureError::UpAlongAxis);
    }
    let v_dir = v_dir.normalize();
    let u_dir = v_dir.cross(&a);
    let d = p.mean_diameter();
    let bin_width = positive("bin_width", opts.bin_width.unwrap_or(0.5 * d))?;
    let wall_margin = opts.wall_margin.unwrap_or(0.0);
    if !(wall_margin.is_finite() && wall_margin >= 0.0) {
        return Err(MeasureError::BadOption {
            name: "wall_margin",
            reason: format!("must be a length >= 0, got {wall_margin}"),
        });
    }

    let bins = (2.0 * radius / bin_width).ceil() as usize;
    // Per bin: particle count and the highest particle as (u, top, gap to the wall).
    let mut count = vec![0usize; bins];
    let mut highest: Vec<Option<(f64, f64, f64)>> = vec![None; bins];
    for (x, &r) in p.x.iter().zip(p.r) {
        let rel = x - center;
        let (u, v) = (rel.dot(&u_dir), rel.dot(&v_dir));
        let b = ((u + radius) / bin_width).floor();
        if b < 0.0 || b >= bins as f64 {
            continue;
        }
        let b = b as usize;
        count[b] += 1;
        let top = v + r;
        if highest[b].is_none_or(|(_, t, _)| top > t) {
            highest[b] = Some((u, top, radius - u.hypot(v) - r));
        }
    }
    let points: Vec<(f64, f64)> = highest
        .iter()
        .zip(&count)
        .filter_map(|(h, &c)| h.filter(|_| c >= opts.min_count))
        .filter(|&(_, _, gap)| gap >= wall_margin)
        .map(|(u, top, _)| (u, top))
        .collect();
    let (slope, intercept) =
        fit_line(&points).ok_or_else(|| MeasureError::TooFewSurfacePoints {
            place: format!(
                "the drum cross-section (bins of {bin_width:.4} m, wall margin {wall_margin:.4} m, \
                 at least {} particles per bin)",
                opts.min_count
            ),
            found: points.len(),
        })?;
    let signed_angle = slope.atan().to_degrees();
    Ok(DrumResult {
        angle: signed_angle.abs(),
        signed_angle,
        slope,
        intercept,
        points,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vec3;
    use crate::measure::Stat;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const DRUM_R: f64 = 0.018; // the study's 36 mm drum
    const LENGTH: f64 = 0.25;

    /// Drum along z, centre at the origin: `n` random spheres of radius `r` whose centres lie
    /// inside the drum and below the line `y = tan(angle) * x + level`.
    fn bed(angle: f64, level: f64, r: f64, n: usize, seed: u64) -> (Vec<Vec3>, Vec<f64>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let slope = angle.to_radians().tan();
        let mut x = Vec::with_capacity(n);
        while x.len() < n {
            let (u, v) = (
                rng.random_range(-DRUM_R..DRUM_R),
                rng.random_range(-DRUM_R..DRUM_R),
            );
            if u.hypot(v) <= DRUM_R - r && v <= slope * u + level {
                x.push(vec3(u, v, rng.random_range(0.0..LENGTH)));
            }
        }
        (x, vec![r; n])
    }

    fn measure(x: &[Vec3], r: &[f64], axis: usize, up: Vec3) -> DrumResult {
        let mass = vec![1.0; x.len()];
        let p = Particles { x, r, mass: &mass };
        dynamic_angle(&p, axis, Vec3::zeros(), DRUM_R, up, &DrumOptions::default()).unwrap()
    }

    #[test]
    fn tilted_surface_at_25_degrees() {
        let (x, r) = bed(25.0, -0.006, 0.0025, 4000, 1);
        let res = measure(&x, &r, 2, Vec3::y());
        println!(
            "25 deg surface, 4000 5 mm spheres: measured {:.3} deg (signed {:.3}), expected 25, \
             {} points",
            res.angle,
            res.signed_angle,
            res.points.len()
        );
        assert!((res.angle - 25.0).abs() < 0.5);
        assert!(res.signed_angle > 0.0);
    }

    #[test]
    fn study_sized_bed_averaged_over_ten_samples() {
        // 700 spheres are the 0.065 kg of 5 mm POM of the study: one snapshot leaves only ~6
        // surface bins, so single angles scatter; the study's 10 samples average that out.
        let angles: Vec<f64> = (0..10)
            .map(|seed| {
                let (x, r) = bed(25.0, -0.006, 0.0025, 700, 10 + seed);
                measure(&x, &r, 2, Vec3::y()).angle
            })
            .collect();
        let s = Stat::from_samples(&angles);
        println!(
            "25 deg surface, 700 5 mm spheres, 10 samples: measured {:.3} +- {:.3} deg, \
             expected 25",
            s.mean, s.std
        );
        assert!((s.mean - 25.0).abs() < 0.5);
    }

    #[test]
    fn mirrored_surface_has_negative_sign() {
        let (x, r) = bed(-25.0, -0.006, 0.0025, 4000, 2);
        let res = measure(&x, &r, 2, Vec3::y());
        println!(
            "-25 deg surface: measured signed {:.3} deg, expected -25",
            res.signed_angle
        );
        assert!((res.signed_angle + 25.0).abs() < 0.5);
    }

    #[test]
    fn horizontal_bed_is_level() {
        let (x, r) = bed(0.0, -0.006, 0.0025, 4000, 3);
        let res = measure(&x, &r, 2, Vec3::y());
        println!(
            "horizontal bed: measured {:.3} deg, expected 0",
            res.signed_angle
        );
        assert!(res.angle < 0.5);
    }

    #[test]
    fn drum_along_x_with_z_up() {
        // Map (u, v, axial) = (x, y, z) of a drum along z onto a drum along x with z up:
        // u = v_dir x a = z x x = y, so (u, v, axial) -> (y, z, x).
        let (x, r) = bed(30.0, -0.004, 0.001, 20000, 4);
        let x: Vec<Vec3> = x.iter().map(|p| vec3(p.z, p.x, p.y)).collect();
        let res = measure(&x, &r, 0, Vec3::z() * 9.81);
        println!(
            "30 deg surface, 2 mm spheres, drum along x: measured signed {:.3} deg, expected 30",
            res.signed_angle
        );
        assert!((res.signed_angle - 30.0).abs() < 0.5);
    }

    #[test]
    fn up_along_the_axis_is_refused() {
        let (x, r) = bed(0.0, 0.0, 0.0025, 100, 5);
        let mass = vec![1.0; x.len()];
        let p = Particles {
            x: &x,
            r: &r,
            mass: &mass,
        };
        let err = dynamic_angle(
            &p,
            2,
            Vec3::zeros(),
            DRUM_R,
            Vec3::z(),
            &DrumOptions::default(),
        );
        assert_eq!(err.unwrap_err(), MeasureError::UpAlongAxis);
    }
}
