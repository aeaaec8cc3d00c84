//! Bed height on a vibrating plate: "Top" and "Bottom" of the bed at one instant.
//!
//! With heights `h = x . up` (unit `up`) and `plate_height` the plate surface's height at the
//! same instant (it moves with the vibration):
//! - Top = mean of the `count` highest particle tops `h + r`, minus `plate_height`;
//! - Bottom = mean of the `count` lowest particle bottoms `h - r`, minus `plate_height`, clamped
//!   at 0 (resting particles overlap the plate slightly in a soft-contact model).
//!
//! `count` (default 5, capped at the number of particles) makes both robust against a single
//! outlier while staying close to the "maximum bed height" and "lowest particles" of the study.
//! The study's values are time averages: sample after the transient and use
//! [`super::Stat::from_samples`].

use super::{MeasureError, Particles, unit_up};
use crate::math::Vec3;

#[derive(Clone, Debug)]
pub struct BedOptions {
    /// Number of highest / lowest particles averaged.
    pub count: usize,
}

impl Default for BedOptions {
    fn default() -> Self {
        BedOptions { count: 5 }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BedHeight {
    /// Height of the bed's top above the plate, m.
    pub top: f64,
    /// Gap between the lowest particles and the plate, m (>= 0).
    pub bottom: f64,
}

/// Top and Bottom of the bed above a plate at `plate_height` along `up`; see the module docs.
pub fn top_bottom(
    p: &Particles,
    plate_height: f64,
    up: Vec3,
    opts: &BedOptions,
) -> Result<BedHeight, MeasureError> {
    let n = p.checked_len()?;
    let up = unit_up(up)?;
    if opts.count == 0 {
        return Err(MeasureError::BadOption {
            name: "count",
            reason: "must be at least 1".into(),
        });
    }
    let k = opts.count.min(n);
    let mut tops: Vec<f64> = p.x.iter().zip(p.r).map(|(x, r)| x.dot(&up) + r).collect();
    let mut bottoms: Vec<f64> = p.x.iter().zip(p.r).map(|(x, r)| x.dot(&up) - r).collect();
    // Partial selection: only the k extremes need ordering, not the whole bed.
    tops.select_nth_unstable_by(k - 1, |a, b| b.total_cmp(a));
    bottoms.select_nth_unstable_by(k - 1, |a, b| a.total_cmp(b));
    let mean = |v: &[f64]| v.iter().sum::<f64>() / k as f64;
    Ok(BedHeight {
        top: mean(&tops[..k]) - plate_height,
        bottom: (mean(&bottoms[..k]) - plate_height).max(0.0),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vec3;

    const R: f64 = 0.0025;

    /// A square layer of 5 mm spheres whose bottoms are `lift` above a plate at `plate`.
    fn layer(plate: f64, lift: f64) -> Vec<Vec3> {
        let mut x = Vec::new();
        for i in 0..9 {
            for j in 0..9 {
                x.push(vec3(
                    i as f64 * 2.0 * R,
                    j as f64 * 2.0 * R,
                    plate + lift + R,
                ));
            }
        }
        x
    }

    fn measure(x: &[Vec3], plate: f64, up: Vec3) -> BedHeight {
        let r = vec![R; x.len()];
        let mass = vec![1.0; x.len()];
        let p = Particles {
            x,
            r: &r,
            mass: &mass,
        };
        top_bottom(&p, plate, up, &BedOptions::default()).unwrap()
    }

    fn check(name: &str, got: BedHeight, top: f64, bottom: f64) {
        println!(
            "{name}: top {:.4} mm (expected {:.4}), bottom {:.4} mm (expected {:.4})",
            got.top * 1e3,
            top * 1e3,
            got.bottom * 1e3,
            bottom * 1e3
        );
        assert!((got.top - top).abs() < 1e-12 && (got.bottom - bottom).abs() < 1e-12);
    }

    #[test]
    fn resting_layer() {
        check(
            "resting layer",
            measure(&layer(0.01, 0.0), 0.01, Vec3::z()),
            0.005,
            0.0,
        );
    }

    #[test]
    fn lifted_layer() {
        check(
            "lifted layer",
            measure(&layer(0.01, 0.002), 0.01, Vec3::z()),
            0.007,
            0.002,
        );
    }

    #[test]
    fn overlapping_plate_clamps_bottom_and_outliers_are_averaged() {
        let mut x = layer(0.0, -0.0001);
        // Two layers: the second at 5 mm, and one particle thrown 20 mm up.
        let second: Vec<Vec3> = x.iter().map(|p| p + vec3(0.0, 0.0, 2.0 * R)).collect();
        x.extend(second);
        x.push(vec3(0.0, 0.0, 0.02));
        // Top: (1 * (20 + 2.5) + 4 * (10 - 0.1)) / 5 mm.
        let top = (0.0225 + 4.0 * 0.0099) / 5.0;
        check(
            "two layers + outlier",
            measure(&x, 0.0, Vec3::z()),
            top,
            0.0,
        );
    }

    #[test]
    fn up_along_y() {
        let x: Vec<Vec3> = layer(0.0, 0.002)
            .iter()
            .map(|p| vec3(p.x, p.z, p.y))
            .collect();
        check(
            "lifted layer, y up",
            measure(&x, 0.0, Vec3::y() * 2.0),
            0.007,
            0.002,
        );
    }
}
