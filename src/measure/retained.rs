//! Screening: fraction of the initial mass still retained on the screen.
//!
//! A particle counts as retained when its centre lies strictly above the screen plane, i.e.
//! `x . up > screen_height` with unit `up`. Particles that already left the domain are simply
//! absent, so the fraction is relative to the caller's `initial_mass`, not to the mass present.

use super::{MeasureError, Particles, unit_up};
use crate::math::Vec3;

/// Mass above the screen plane divided by `initial_mass` (kg, > 0).
pub fn fraction(
    p: &Particles,
    screen_height: f64,
    up: Vec3,
    initial_mass: f64,
) -> Result<f64, MeasureError> {
    if !(initial_mass.is_finite() && initial_mass > 0.0) {
        return Err(MeasureError::BadOption {
            name: "initial_mass",
            reason: format!("must be a positive mass, got {initial_mass}"),
        });
    }
    let up = unit_up(up)?;
    // An empty screen is a valid answer here (everything passed), unlike for the shape measures.
    if p.x.is_empty() && p.r.is_empty() && p.mass.is_empty() {
        return Ok(0.0);
    }
    p.checked_len()?;
    let above: f64 =
        p.x.iter()
            .zip(p.mass)
            .filter(|(x, _)| x.dot(&up) > screen_height)
            .map(|(_, m)| m)
            .sum();
    Ok(above / initial_mass)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vec3;

    #[test]
    fn known_masses_above_and_below() {
        let x = [
            vec3(0.0, 0.0, 0.10), // above
            vec3(0.1, 0.0, 0.06), // above
            vec3(0.0, 0.2, 0.04), // below
            vec3(0.0, 0.0, 0.05), // on the plane: not above
        ];
        let r = [0.0025; 4];
        let mass = [0.2, 0.3, 0.4, 0.1];
        let p = Particles {
            x: &x,
            r: &r,
            mass: &mass,
        };
        let f = fraction(&p, 0.05, Vec3::z() * 3.0, 1.0).unwrap();
        println!("retained {f} (expected 0.5)");
        assert!((f - 0.5).abs() < 1e-12);
        // Relative to the initial mass, not the mass still present.
        let f = fraction(&p, 0.05, Vec3::z(), 2.0).unwrap();
        assert!((f - 0.25).abs() < 1e-12, "{f}");
        // Heights along -z: the screen is "above" when lower in z.
        let f = fraction(&p, -0.05, -Vec3::z(), 1.0).unwrap();
        println!("retained with up = -z: {f} (expected 0.4)");
        assert!((f - 0.4).abs() < 1e-12);
    }

    #[test]
    fn empty_screen_and_bad_mass() {
        let p = Particles {
            x: &[],
            r: &[],
            mass: &[],
        };
        assert_eq!(fraction(&p, 0.0, Vec3::z(), 1.0), Ok(0.0));
        assert!(matches!(
            fraction(&p, 0.0, Vec3::z(), 0.0),
            Err(MeasureError::BadOption { .. })
        ));
    }
}
