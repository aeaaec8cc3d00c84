//! Static angle of repose of a heap around a vertical axis (slump test).
//!
//! Method, for a heap standing on a base plane through `axis_point` with normal `up`:
//! 1. Each particle has a height `h = (x - axis_point) . up` above the base, a radial distance
//!    `rho` from the axis and an azimuth `phi`. Its *top* is `t = h + r`.
//! 2. The plane is split into `sectors` equal angular sectors. `phi = 0` is the projection of
//!    the world axis least aligned with `up` (x for a vertical z), sectors run counter-clockwise
//!    seen from above; sector k covers `[k, k + 1) * 360 / sectors` degrees.
//! 3. In each sector, radius is binned into rings of width `bin_width` (default: the mean
//!    particle diameter d). The *surface particle* of a ring is the one with the highest top;
//!    its surface point is `(rho, t)` of that particle (its own radius, not the ring's centre,
//!    so the ring width adds no bias).
//! 4. The sector's *pile radius* R is the largest `rho` of any particle in the sector whose top
//!    lies more than `min_height` (default 1.5 d) above the base: a single resting layer has its
//!    tops at 1 d, any particle on a second layer reaches at least ~1.7 d, so the run-out
//!    monolayer around a heap does not count as heap.
//! 5. A least-squares line `t = slope * rho + c` is fitted to the sector's surface points with
//!    `r_min_frac * R <= rho <= r_max_frac * R` (defaults 0.2 and 0.8: away from the rounded
//!    apex and the foot). The sector angle is `atan(-slope)` in degrees.
//! 6. The result is the mean and sample standard deviation over sectors, each sector's fit,
//!    the mean pile radius over sectors, and the pile height (the highest top above the base).

use super::{MeasureError, Particles, Stat, fit_line, positive, unit_up};
use crate::math::Vec3;

/// Tuning of [`static_angle`]; `None` lengths scale with the mean particle diameter.
#[derive(Clone, Debug)]
pub struct ReposeOptions {
    pub sectors: usize,
    /// Width of the radial rings, m (default: mean diameter).
    pub bin_width: Option<f64>,
    /// A particle belongs to the heap when its top is higher than this above the base, m
    /// (default: 1.5 mean diameters).
    pub min_height: Option<f64>,
    /// Fit range as fractions of the sector's pile radius.
    pub r_min_frac: f64,
    pub r_max_frac: f64,
}

impl Default for ReposeOptions {
    fn default() -> Self {
        ReposeOptions {
            sectors: 8,
            bin_width: None,
            min_height: None,
            r_min_frac: 0.2,
            r_max_frac: 0.8,
        }
    }
}

/// The line fit of one sector.
#[derive(Clone, Debug)]
pub struct SectorFit {
    /// Angle of repose, degrees.
    pub angle: f64,
    /// Fitted top height above the base = `slope * rho + intercept`.
    pub slope: f64,
    pub intercept: f64,
    /// This sector's pile radius, m.
    pub pile_radius: f64,
    /// The fitted surface points `(rho, top height)`, m.
    pub points: Vec<(f64, f64)>,
}

#[derive(Clone, Debug)]
pub struct ReposeResult {
    /// Over sectors, degrees.
    pub angle: Stat,
    pub sectors: Vec<SectorFit>,
    /// Mean of the sector pile radii, m.
    pub pile_radius: f64,
    /// Highest particle top above the base, m.
    pub pile_height: f64,
}

/// Static angle of repose of the heap around the axis through `axis_point` (a point on the
/// base plane) along `up`; see the module documentation for the method.
pub fn static_angle(
    p: &Particles,
    axis_point: Vec3,
    up: Vec3,
    opts: &ReposeOptions,
) -> Result<ReposeResult, MeasureError> {
    p.checked_len()?;
    let up = unit_up(up)?;
    let d = p.mean_diameter();
    let bin_width = positive("bin_width", opts.bin_width.unwrap_or(d))?;
    let min_height = positive("min_height", opts.min_height.unwrap_or(1.5 * d))?;
    if opts.sectors == 0 {
        return Err(MeasureError::BadOption {
            name: "sectors",
            reason: "must be at least 1".into(),
        });
    }
    if !(0.0 <= opts.r_min_frac && opts.r_min_frac < opts.r_max_frac && opts.r_max_frac <= 1.0) {
        return Err(MeasureError::BadOption {
            name: "r_min_frac/r_max_frac",
            reason: format!(
                "need 0 <= r_min_frac < r_max_frac <= 1, got {} and {}",
                opts.r_min_frac, opts.r_max_frac
            ),
        });
    }

    let e1 = azimuth_origin(up);
    let e2 = up.cross(&e1);
    let sector_width = std::f64::consts::TAU / opts.sectors as f64;

    // Per sector: the highest (rho, top) per ring, and the outermost heap particle.
    let mut rings: Vec<Vec<Option<(f64, f64)>>> = vec![Vec::new(); opts.sectors];
    let mut radius = vec![f64::NEG_INFINITY; opts.sectors];
    let mut pile_height = f64::NEG_INFINITY;
    for (x, &r) in p.x.iter().zip(p.r) {
        let rel = x - axis_point;
        let top = rel.dot(&up) + r;
        let (a, b) = (rel.dot(&e1), rel.dot(&e2));
        let rho = a.hypot(b);
        let phi = b.atan2(a).rem_euclid(std::f64::consts::TAU);
        let k = ((phi / sector_width) as usize).min(opts.sectors - 1);
        let j = (rho / bin_width) as usize;
        let sector = &mut rings[k];
        if sector.len() <= j {
            sector.resize(j + 1, None);
        }
        if sector[j].is_none_or(|(_, t)| top > t) {
            sector[j] = Some((rho, top));
        }
        if top > min_height {
            radius[k] = radius[k].max(rho);
        }
        pile_height = pile_height.max(top);
    }

    let mut fits = Vec::with_capacity(opts.sectors);
    for (k, (sector, &pile_radius)) in rings.iter().zip(&radius).enumerate() {
        if pile_radius == f64::NEG_INFINITY {
            return Err(MeasureError::FlatPile {
                sector: k,
                min_height,
            });
        }
        let (lo, hi) = (opts.r_min_frac * pile_radius, opts.r_max_frac * pile_radius);
        let points: Vec<(f64, f64)> = sector
            .iter()
            .flatten()
            .copied()
            .filter(|&(rho, _)| lo <= rho && rho <= hi)
            .collect();
        let (slope, intercept) =
            fit_line(&points).ok_or_else(|| MeasureError::TooFewSurfacePoints {
                place: format!("sector {k} (pile radius {pile_radius:.4} m)"),
                found: points.len(),
            })?;
        fits.push(SectorFit {
            angle: (-slope).atan().to_degrees(),
            slope,
            intercept,
            pile_radius,
            points,
        });
    }
    let angles: Vec<f64> = fits.iter().map(|f| f.angle).collect();
    Ok(ReposeResult {
        angle: Stat::from_samples(&angles),
        pile_radius: radius.iter().sum::<f64>() / radius.len() as f64,
        pile_height,
        sectors: fits,
    })
}

/// Unit vector in the base plane where azimuth 0 points: the world axis least aligned with `up`,
/// projected onto the plane (deterministic, and x for the usual vertical z).
fn azimuth_origin(up: Vec3) -> Vec3 {
    let i = (0..3)
        .min_by(|&a, &b| up[a].abs().total_cmp(&up[b].abs()))
        .unwrap_or(0);
    let axis = Vec3::ith(i, 1.0);
    (axis - up * up.dot(&axis)).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vec3;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const R: f64 = 0.0025; // 5 mm spheres
    const RING: f64 = 0.0625; // retaining ring radius of the POM slump test

    /// A heap of 5 mm spheres on a hexagonal column grid (jittered): the surface sphere of each
    /// column has its top on `z = height - rho * tan(angle(phi))`, the column filled below it,
    /// and a resting monolayer wherever the cone is lower than one layer, out to the ring.
    fn heap(angle: impl Fn(f64) -> f64, height: f64, seed: u64) -> (Vec<Vec3>, Vec<f64>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let d = 2.0 * R;
        let mut x = Vec::new();
        let n = (RING / d) as i32 + 1;
        for i in -n..=n {
            for j in -n..=n {
                let cx = (i as f64 + 0.5 * j as f64) * d + rng.random_range(-0.2..0.2) * R;
                let cy = j as f64 * d * 0.75f64.sqrt() + rng.random_range(-0.2..0.2) * R;
                let rho = cx.hypot(cy);
                if rho > RING - R {
                    continue;
                }
                let slope = angle(cy.atan2(cx)).to_radians().tan();
                let surface = height - rho * slope - R + rng.random_range(-0.05..0.05) * R;
                if surface < R {
                    x.push(vec3(cx, cy, R));
                    continue;
                }
                let mut z = surface;
                while z >= R {
                    x.push(vec3(cx, cy, z));
                    z -= d;
                }
            }
        }
        let r = vec![R; x.len()];
        (x, r)
    }

    fn measure(x: &[Vec3], r: &[f64], origin: Vec3, up: Vec3) -> ReposeResult {
        let mass = vec![1.0; x.len()];
        let p = Particles { x, r, mass: &mass };
        static_angle(&p, origin, up, &ReposeOptions::default()).unwrap()
    }

    fn print(name: &str, res: &ReposeResult, expected: f64) {
        let sectors: Vec<String> = res
            .sectors
            .iter()
            .map(|s| format!("{:.2}", s.angle))
            .collect();
        println!(
            "{name}: measured {:.3} +- {:.3} deg (expected {expected}), sectors [{}], \
             pile radius {:.1} mm, height {:.1} mm, {} points in sector 0",
            res.angle.mean,
            res.angle.std,
            sectors.join(", "),
            res.pile_radius * 1e3,
            res.pile_height * 1e3,
            res.sectors[0].points.len()
        );
    }

    #[test]
    fn cone_at_30_degrees() {
        let (x, r) = heap(|_| 30.0, 0.055 * 30f64.to_radians().tan(), 1);
        let res = measure(&x, &r, Vec3::zeros(), Vec3::z());
        print("30 deg cone", &res, 30.0);
        println!("{} particles", x.len());
        assert!((res.angle.mean - 30.0).abs() < 0.5);
        assert!(res.angle.std < 0.5);
        assert_eq!(res.angle.n, 8);
        // The debug view of the fit: sector 0's surface points and line, in mm.
        let fit = &res.sectors[0];
        let mm: Vec<(f64, f64)> = fit
            .points
            .iter()
            .map(|&(a, b)| (a * 1e3, b * 1e3))
            .collect();
        let line: Vec<(f64, f64)> = [0.0, fit.pile_radius]
            .iter()
            .map(|&rho| (rho * 1e3, (fit.slope * rho + fit.intercept) * 1e3))
            .collect();
        let path = std::env::temp_dir().join("demdeck_repose_fit.png");
        crate::output::plot::scatter_with_line_png(
            &path,
            &format!("30 deg cone, sector 0: {:.2} deg", fit.angle),
            "distance from axis [mm]",
            "surface top above plate [mm]",
            &mm,
            &line,
        )
        .unwrap();
    }

    #[test]
    fn cone_at_40_degrees_off_origin_with_unnormalised_up() {
        let (x, r) = heap(|_| 40.0, 0.050 * 40f64.to_radians().tan(), 2);
        let shift = vec3(0.3, -0.1, 0.02);
        let moved: Vec<Vec3> = x.iter().map(|p| p + shift).collect();
        let res = measure(&moved, &r, shift, vec3(0.0, 0.0, 9.81));
        print("40 deg cone", &res, 40.0);
        assert!((res.angle.mean - 40.0).abs() < 0.5);
        assert!(res.angle.std < 0.5);
    }

    #[test]
    fn lopsided_heap_spreads_over_sectors() {
        let (x, r) = heap(|phi| 35.0 + 8.0 * phi.cos(), 0.030, 3);
        let res = measure(&x, &r, Vec3::zeros(), Vec3::z());
        print("35 + 8 cos(phi) deg heap (spread > 3)", &res, 35.0);
        assert!(res.angle.std > 3.0, "spread {}", res.angle.std);
        let (steep, shallow) = (res.sectors[0].angle, res.sectors[4].angle);
        assert!(steep > 39.0 && shallow < 31.0, "{steep} {shallow}");
    }

    #[test]
    fn monolayer_is_not_a_heap() {
        let (x, r) = heap(|_| 30.0, 0.0, 4);
        let mass = vec![1.0; x.len()];
        let p = Particles {
            x: &x,
            r: &r,
            mass: &mass,
        };
        let err = static_angle(&p, Vec3::zeros(), Vec3::z(), &ReposeOptions::default());
        let Err(e @ MeasureError::FlatPile { .. }) = err else {
            panic!("expected FlatPile, got {err:?}");
        };
        println!("{e}");
    }
}
