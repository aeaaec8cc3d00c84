//! Bulk-test measures: pure functions from one snapshot of particle data to the numbers the
//! calibration compares with experiments (angles of repose, bed height, mass retained).
//!
//! All inputs are SI; angles in results are degrees. Heights are measured along a caller-given
//! `up` direction (any length, normalised here), so the measures do not assume gravity along z.
//! Averaging over time samples is the caller's job: collect one number per sample and use
//! [`Stat::from_samples`].

pub mod bed_height;
pub mod drum;
pub mod probe;
pub mod repose;
pub mod retained;

use crate::math::Vec3;

/// One snapshot of the particles; the three slices are indexed by particle row.
#[derive(Clone, Copy, Debug)]
pub struct Particles<'a> {
    /// Centres, m.
    pub x: &'a [Vec3],
    /// Radii, m.
    pub r: &'a [f64],
    /// Masses, kg.
    pub mass: &'a [f64],
}

impl Particles<'_> {
    /// Number of particles once the slices are known to agree.
    fn checked_len(&self) -> Result<usize, MeasureError> {
        let n = self.x.len();
        if self.r.len() != n || self.mass.len() != n {
            return Err(MeasureError::LengthMismatch {
                x: n,
                r: self.r.len(),
                mass: self.mass.len(),
            });
        }
        if n == 0 {
            return Err(MeasureError::NoParticles);
        }
        Ok(n)
    }

    /// Mean diameter: the natural length scale for bins and margins.
    fn mean_diameter(&self) -> f64 {
        2.0 * self.r.iter().sum::<f64>() / self.r.len() as f64
    }
}

/// Mean and spread of a set of values (sectors of one pile, or samples in time).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stat {
    pub mean: f64,
    /// Sample standard deviation (divisor n - 1); 0 for a single value.
    pub std: f64,
    pub n: usize,
}

impl Stat {
    /// Mean and sample standard deviation; an empty slice gives NaN mean and std with n = 0.
    pub fn from_samples(values: &[f64]) -> Stat {
        let n = values.len();
        let mean = values.iter().sum::<f64>() / n as f64;
        let std = if n > 1 {
            (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else if n == 1 {
            0.0
        } else {
            f64::NAN
        };
        Stat { mean, std, n }
    }
}

#[derive(thiserror::Error, Debug, Clone, PartialEq)]
pub enum MeasureError {
    #[error("no particles to measure")]
    NoParticles,
    #[error("particle data disagree in length: {x} centres, {r} radii, {mass} masses")]
    LengthMismatch { x: usize, r: usize, mass: usize },
    #[error("the `up` direction is zero or not finite")]
    BadUp,
    #[error("the `up` direction lies along the drum axis: the cross-section has no vertical")]
    UpAlongAxis,
    #[error("drum axis index {0} is not 0, 1 or 2")]
    BadAxis(usize),
    #[error("invalid option `{name}`: {reason}")]
    BadOption { name: &'static str, reason: String },
    #[error(
        "no surface particles found in sector {sector}: the pile is flatter than one layer \
         (no particle top is more than {min_height:.4} m above the base)"
    )]
    FlatPile { sector: usize, min_height: f64 },
    #[error(
        "only {found} surface points in {place} for the line fit (need at least 3): \
         use narrower bins or a wider fit range"
    )]
    TooFewSurfacePoints { place: String, found: usize },
}

/// Unit vector of `up`, refusing a zero or non-finite direction.
fn unit_up(up: Vec3) -> Result<Vec3, MeasureError> {
    let n = up.norm();
    if n.is_finite() && n > 0.0 {
        Ok(up / n)
    } else {
        Err(MeasureError::BadUp)
    }
}

/// A finite, strictly positive option value (or a `BadOption` naming it).
fn positive(name: &'static str, v: f64) -> Result<f64, MeasureError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(MeasureError::BadOption {
            name,
            reason: format!("must be a positive length, got {v}"),
        })
    }
}

/// Least-squares line y = slope * x + intercept; `None` when fewer than 3 points or all x equal.
fn fit_line(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    if points.len() < 3 {
        return None;
    }
    let n = points.len() as f64;
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    Some((slope, my - slope * mx))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stat_of_samples() {
        let s = Stat::from_samples(&[1.0, 2.0, 3.0, 4.0]);
        println!("stat {s:?}, expected mean 2.5 std 1.2910");
        assert!((s.mean - 2.5).abs() < 1e-12);
        assert!((s.std - (5.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(s.n, 4);
        assert_eq!(Stat::from_samples(&[7.0]).std, 0.0);
        assert!(Stat::from_samples(&[]).mean.is_nan());
    }

    #[test]
    fn line_fit_is_exact_on_a_line() {
        let pts: Vec<_> = (0..5).map(|i| (i as f64, 2.0 - 0.5 * i as f64)).collect();
        let (m, c) = fit_line(&pts).unwrap();
        assert!(
            (m + 0.5).abs() < 1e-12 && (c - 2.0).abs() < 1e-12,
            "{m} {c}"
        );
        assert!(fit_line(&pts[..2]).is_none());
        assert!(fit_line(&[(1.0, 0.0), (1.0, 1.0), (1.0, 2.0)]).is_none());
    }

    #[test]
    fn mismatched_lengths_are_refused() {
        let x = [Vec3::zeros(); 2];
        let p = Particles {
            x: &x,
            r: &[1.0],
            mass: &[1.0, 1.0],
        };
        assert_eq!(
            p.checked_len(),
            Err(MeasureError::LengthMismatch {
                x: 2,
                r: 1,
                mass: 2
            })
        );
    }
}
