//! ASCII STL for the walls LIGGGHTS has no primitive for: planes clipped to a box (tilted
//! or moving planes) and open tubes (finite or moving cylinders).
//!
//! LIGGGHTS drops (or refuses) mesh elements outside the simulation box, so every mesh is
//! kept strictly inside the box the caller gives: the domain shrunk by how far the wall's
//! motions carry it.

use crate::math::{Real, Vec3};
use std::fmt::Write as _;

/// Largest radial error allowed for a faceted cylinder, m: far below the 1e-4 relative
/// overlaps of the contacts (5 mm spheres at k_n 1e5 N/m overlap ~2e-5 m).
const TUBE_TOLERANCE: Real = 1e-5;

/// The plane through `point` with unit normal `n` clipped to the box `lo..hi`: the convex
/// polygon where the plane cuts the box, pulled 1e-6 towards its centre so no vertex lies
/// on the boundary, as a triangle fan.
pub fn plane_stl(lo: Vec3, hi: Vec3, point: Vec3, n: Vec3) -> String {
    let corner = |k: usize| Vec3::from_fn(|a, _| if k >> a & 1 == 1 { hi[a] } else { lo[a] });
    let mut pts: Vec<Vec3> = Vec::new();
    for k in 0..8 {
        for a in 0..3 {
            if k >> a & 1 == 0 {
                let (p, q) = (corner(k), corner(k | 1 << a));
                let (sp, sq) = ((p - point).dot(&n), (q - point).dot(&n));
                if (sp <= 0.0) != (sq <= 0.0) {
                    pts.push(p + (q - p) * (sp / (sp - sq)));
                }
            }
        }
    }
    let c = pts.iter().sum::<Vec3>() / pts.len().max(1) as Real;
    let helper = if n.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let u = n.cross(&helper).normalize();
    let v = n.cross(&u);
    let angle = |p: &Vec3| (p - c).dot(&v).atan2((p - c).dot(&u));
    pts.sort_by(|a, b| angle(a).total_cmp(&angle(b)));
    let pts: Vec<Vec3> = pts.iter().map(|&p| c + (p - c) * (1.0 - 1e-6)).collect();
    let tris: Vec<[Vec3; 3]> = (1..pts.len().saturating_sub(1))
        .map(|k| [pts[0], pts[k], pts[k + 1]])
        .collect();
    stl("plane", &tris)
}

/// An open tube (no caps) around the line through `center` along coordinate `axis`,
/// radius `radius`, from `lo` to `hi` along the axis. The polygon's vertices sit slightly
/// outside and its faces' midpoints slightly inside the circle, so the radius is right on
/// average and off by at most [`TUBE_TOLERANCE`]; rows along the axis keep the triangles'
/// aspect ratio below about 4.
pub fn tube_stl(axis: usize, center: Vec3, radius: Real, lo: Real, hi: Real) -> String {
    let pi = std::f64::consts::PI;
    // Radial error of a regular N-gon split evenly inside and outside: r (pi/N)^2 / 4.
    let n = ((pi * (radius / (4.0 * TUBE_TOLERANCE)).sqrt()).ceil() as usize).max(24);
    let rv = radius * 2.0 / (1.0 + (pi / n as Real).cos());
    let width = 2.0 * pi * rv / n as Real;
    let rows = ((hi - lo) / (4.0 * width)).ceil().max(1.0) as usize;
    let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
    let vertex = |i: usize, j: usize| {
        let phi = 2.0 * pi * (i % n) as Real / n as Real;
        let mut p = center;
        p[a] += rv * phi.cos();
        p[b] += rv * phi.sin();
        p[axis] = lo + (hi - lo) * j as Real / rows as Real;
        p
    };
    let mut tris = Vec::with_capacity(2 * n * rows);
    for j in 0..rows {
        for i in 0..n {
            let (p, q, r, s) = (
                vertex(i, j),
                vertex(i + 1, j),
                vertex(i + 1, j + 1),
                vertex(i, j + 1),
            );
            tris.push([p, q, r]);
            tris.push([p, r, s]);
        }
    }
    stl("tube", &tris)
}

fn stl(name: &str, tris: &[[Vec3; 3]]) -> String {
    let mut s = format!("solid {name}\n");
    for t in tris {
        let n = (t[1] - t[0]).cross(&(t[2] - t[0])).normalize();
        let _ = writeln!(
            s,
            "  facet normal {:e} {:e} {:e}\n    outer loop",
            n.x, n.y, n.z
        );
        for p in t {
            let _ = writeln!(s, "      vertex {:e} {:e} {:e}", p.x, p.y, p.z);
        }
        s.push_str("    endloop\n  endfacet\n");
    }
    let _ = writeln!(s, "endsolid {name}");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vec3;

    fn vertices(stl: &str) -> Vec<Vec3> {
        (stl.lines())
            .filter_map(|l| l.trim().strip_prefix("vertex "))
            .map(|v| {
                let c: Vec<Real> = v.split_whitespace().map(|x| x.parse().unwrap()).collect();
                vec3(c[0], c[1], c[2])
            })
            .collect()
    }

    #[test]
    fn tube_radius_within_tolerance_and_inside_its_extent() {
        let s = tube_stl(2, vec3(0.01, -0.02, 5.0), 0.0625, 0.0, 0.01);
        let v = vertices(&s);
        let rho = |p: &Vec3| (p.x - 0.01).hypot(p.y + 0.02);
        let worst = v
            .iter()
            .map(|p| (rho(p) - 0.0625).abs())
            .fold(0.0, Real::max);
        println!(
            "{} triangles, vertex radius error {worst:.2e} m",
            v.len() / 3
        );
        assert!(worst <= TUBE_TOLERANCE * 1.01);
        assert!(v.iter().all(|p| (0.0..=0.01).contains(&p.z)));
    }

    #[test]
    fn plane_stays_inside_the_box() {
        let s = plane_stl(
            vec3(-1.0, -1.0, -1.0),
            vec3(1.0, 1.0, 1.0),
            Vec3::zeros(),
            Vec3::z(),
        );
        let v = vertices(&s);
        assert_eq!(v.len(), 6, "a square as two triangles");
        assert!(
            v.iter()
                .all(|p| p.x.abs() < 1.0 && p.y.abs() < 1.0 && p.z == 0.0)
        );
    }
}
