//! Multi-sphere clump templates: mass properties of a union of overlapping spheres, shape
//! descriptors, and the template-file parser.
//!
//! # Method
//! Moments of the union (volume, first and second moments) are integrated over slabs
//! `z0 <= z <= z1`. Inside a slab every sphere's cross-section is a disc whose radius lies
//! between its values at the slab's ends (or its equator), so the true cross-section is
//! sandwiched between two unions of discs, `U_lo ⊆ U(z) ⊆ U_hi`. The 2-D moments of a union
//! of discs are exact in closed form (Green's theorem along the exposed circular arcs). A slab
//! is then integrated in whichever of two forms has the thinner sandwich:
//! - direct: the indicator of the union lies between those of `U_lo` and `U_hi`;
//! - excess: union = sum of the spheres (exact per slab) minus the excess cover
//!   `(n - 1)+` (n = number of discs over a point), which grows with every radius, so it
//!   too is sandwiched. This makes slabs without overlaps exact.
//!
//! The estimate takes the mid indicator; the slabs with the widest sandwich are halved
//! until the bounds meet `tol`.
//!
//! # Guarantee
//! Per slab, `|error of ∫F| <= ½ ∫|F| (hi - lo)`, evaluated with Cauchy-Schwarz from the
//! computed moments of `hi - lo >= 0`; summed over slabs this brackets every moment, and
//! interval arithmetic carries the brackets through the centre of mass and the shift of the
//! inertia tensor. Hence (up to floating-point rounding, ~1e-13 relative) the true volume is
//! within `volume_err_bound`, the true centre of mass within `com_err_bound` per coordinate,
//! and `inertia_err_bound` bounds the Frobenius norm of the inertia tensor's error, so by
//! Weyl's inequality each principal moment is within `inertia_rel_err_bound` relative to the
//! smallest. Unions of disjoint (at most touching) spheres are exact in closed form, bounds 0.
//!
//! The surface area (for the sphericity) is `Σ r_i ∫ θ_i(z) dz` (a sphere's zone area is
//! `r dz dφ`), with `θ_i` the exposed angle of sphere i's circle in the slice, integrated by
//! the midpoint rule on the final slabs (at least [`SURFACE_SAMPLES`] points). It carries no
//! bound; it is accurate to ~1e-5 relative in the tests.

pub use crate::math::{Mat3, Quat};
use crate::math::{Real, Vec3};
use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::f64::consts::PI;

/// One sphere of a clump, in the body frame, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Member {
    pub pos: Vec3,
    pub radius: Real,
}

/// Mass properties and shape descriptors of a clump (SI units).
#[derive(Clone, Debug)]
pub struct MassProps {
    /// Volume of the union, m3.
    pub volume: Real,
    /// The true volume lies within `volume ± volume_err_bound`, m3.
    pub volume_err_bound: Real,
    /// kg
    pub mass: Real,
    /// Centre of mass in the body frame, m.
    pub com: Vec3,
    /// Each coordinate of the true centre of mass lies within this of `com`, m.
    pub com_err_bound: Real,
    /// Inertia tensor about the centre of mass, body axes, kg m2.
    pub inertia: Mat3,
    /// Bound on the Frobenius norm of the inertia tensor's error (so on every entry), kg m2.
    pub inertia_err_bound: Real,
    /// `inertia_err_bound / smallest principal moment`: bounds each principal moment's
    /// relative error.
    pub inertia_rel_err_bound: Real,
    /// Principal moments, ascending, kg m2.
    pub principal_moments: [Real; 3],
    /// Columns: the principal axes (body frame), in the order of `principal_moments`,
    /// right-handed. Maps principal-frame coordinates to body-frame directions.
    pub principal_axes: Mat3,
    /// `principal_axes` as a quaternion (principal frame -> body frame).
    pub orientation: Quat,
    /// Extent of the union along each principal axis (order of `principal_moments`), m.
    pub extents: [Real; 3],
    /// Minor, intermediate, major axis lengths (the extents sorted ascending), m.
    pub axis_lengths: [Real; 3],
    /// Major / minor axis length.
    pub aspect_ratio: Real,
    /// Volume-equivalent diameter (6V/pi)^(1/3), m.
    pub d_eq: Real,
    /// Surface area of the union, m2 (no bound; see the module doc).
    pub surface_area: Real,
    /// Wadell sphericity: area of the volume-equivalent sphere / area of the union.
    pub sphericity: Real,
    /// Number of slabs integrated (0 for the closed form).
    pub slabs: usize,
}

impl MassProps {
    /// The properties of the union scaled by `s` about the body origin: lengths times s,
    /// areas s^2, volume and mass s^3, inertia s^5; frame, ratios and relative bounds
    /// unchanged. Exact but for rounding (~1e-16 relative), far inside the bounds, and a
    /// fraction of the cost of integrating the scaled union again.
    pub fn scaled(&self, s: Real) -> MassProps {
        let (s2, s3) = (s * s, s * s * s);
        let s5 = s3 * s2;
        MassProps {
            volume: self.volume * s3,
            volume_err_bound: self.volume_err_bound * s3,
            mass: self.mass * s3,
            com: self.com * s,
            com_err_bound: self.com_err_bound * s,
            inertia: self.inertia * s5,
            inertia_err_bound: self.inertia_err_bound * s5,
            principal_moments: self.principal_moments.map(|m| m * s5),
            extents: self.extents.map(|e| e * s),
            axis_lengths: self.axis_lengths.map(|e| e * s),
            d_eq: self.d_eq * s,
            surface_area: self.surface_area * s2,
            ..self.clone()
        }
    }

    /// `members` re-expressed in the principal frame, centre of mass at the origin.
    pub fn to_principal(&self, members: &[Member]) -> Vec<Member> {
        members
            .iter()
            .map(|m| Member {
                pos: self.principal_axes.transpose() * (m.pos - self.com),
                radius: m.radius,
            })
            .collect()
    }
}

/// Minimum number of midpoint samples of the exposed angles for the surface area.
pub const SURFACE_SAMPLES: usize = 4096;
/// Refinement stops at this many slabs even if `tol` is not met (the bounds stay valid).
pub const MAX_SLABS: usize = 1 << 17;

/// 3-D moments about the reference point: [1, x, y, z, xx, yy, zz, xy, xz, yz].
type M3 = [Real; 10];
const V: usize = 0;
const X: usize = 1;
const XX: usize = 4;
const XY: usize = 7;
/// 2-D moments of a plane region: [1, x, y, xx, yy, xy].
type M2 = [Real; 6];

/// Mass properties of the union of `members` (non-empty, radii > 0) with the given
/// density, refined until the relative volume and inertia bounds are below `tol`.
pub fn mass_properties(members: &[Member], density: Real, tol: Real) -> MassProps {
    assert!(!members.is_empty(), "a clump needs at least one sphere");
    assert!(members.iter().all(|m| m.radius > 0.0));
    // Moments about a point near the centre of mass keep the shift to the COM well-conditioned.
    let w: Real = members.iter().map(|m| m.radius.powi(3)).sum();
    let origin = members
        .iter()
        .fold(Vec3::zeros(), |a, m| a + m.pos * m.radius.powi(3))
        / w;
    let balls = visible_balls(members, origin);
    // Touching within rounding counts as disjoint: the overlap it might hide is a lens of
    // depth ~1e-12 r, volume ~1e-24 r^3.
    let disjoint = balls.iter().enumerate().all(|(i, a)| {
        balls[i + 1..]
            .iter()
            .all(|b| (a.pos - b.pos).norm() >= (a.radius + b.radius) * (1.0 - 1e-12))
    });
    let (est, err, surface, slabs) = if disjoint {
        let mut est = [0.0; 10];
        for b in &balls {
            add(&mut est, &ball_moments(b));
        }
        let area = balls.iter().map(|b| 4.0 * PI * b.radius * b.radius).sum();
        (est, [0.0; 10], area, 0)
    } else {
        integrate(&balls, tol)
    };
    finish(members, origin, &est, &err, surface, density, slabs)
}

/// The members relative to `origin`, without spheres that lie inside another (they change
/// nothing; of identical spheres the first is kept).
fn visible_balls(members: &[Member], origin: Vec3) -> Vec<Member> {
    let inside = |i: usize, j: usize| {
        let (a, b) = (&members[i], &members[j]);
        (a.pos - b.pos).norm() + a.radius <= b.radius && (a.radius < b.radius || j < i)
    };
    (0..members.len())
        .filter(|&i| !(0..members.len()).any(|j| j != i && inside(i, j)))
        .map(|i| Member {
            pos: members[i].pos - origin,
            radius: members[i].radius,
        })
        .collect()
}

/// Exact moments of a solid sphere.
fn ball_moments(b: &Member) -> M3 {
    let v = 4.0 / 3.0 * PI * b.radius.powi(3);
    let c = b.pos;
    let s = b.radius * b.radius / 5.0;
    [
        v,
        v * c.x,
        v * c.y,
        v * c.z,
        v * (c.x * c.x + s),
        v * (c.y * c.y + s),
        v * (c.z * c.z + s),
        v * c.x * c.y,
        v * c.x * c.z,
        v * c.y * c.z,
    ]
}

fn add<const N: usize>(acc: &mut [Real; N], m: &[Real; N]) {
    acc.iter_mut().zip(m).for_each(|(a, b)| *a += b);
}

fn sub<const N: usize>(a: &[Real; N], b: &[Real; N]) -> [Real; N] {
    std::array::from_fn(|k| a[k] - b[k])
}

fn mid<const N: usize>(a: &[Real; N], b: &[Real; N]) -> [Real; N] {
    std::array::from_fn(|k| 0.5 * (a[k] + b[k]))
}

/// A disc in a slice: centre (x, y), radius r.
#[derive(Clone, Copy, Debug)]
struct Disc {
    x: Real,
    y: Real,
    r: Real,
}

fn disc_moments(d: &Disc) -> M2 {
    let a = PI * d.r * d.r;
    let q = d.r * d.r / 4.0;
    [
        a,
        a * d.x,
        a * d.y,
        a * (d.x * d.x + q),
        a * (d.y * d.y + q),
        a * d.x * d.y,
    ]
}

/// Exact 2-D moments of the union of `discs` (radius 0 = absent). If `exposed` is given,
/// the exposed angle of each disc's circle is added to it.
fn union_moments(discs: &[Disc], mut exposed: Option<&mut [Real]>) -> M2 {
    let n = discs.len();
    // Not `hypot`: its care against overflow is a fifth of a clump load at these scales.
    let dist = |i: usize, j: usize| {
        let (dx, dy) = (discs[i].x - discs[j].x, discs[i].y - discs[j].y);
        (dx * dx + dy * dy).sqrt()
    };
    // A disc inside another contributes no boundary; of identical discs the first is kept.
    let live: Vec<bool> = (0..n)
        .map(|i| {
            let ri = discs[i].r;
            ri > 0.0
                && !(0..n).any(|j| {
                    let rj = discs[j].r;
                    j != i && dist(i, j) + ri <= rj && (ri < rj || j < i)
                })
        })
        .collect();
    let mut out = [0.0; 6];
    let mut cuts = Vec::with_capacity(2 * n);
    let mut trig = Vec::with_capacity(2 * n + 1);
    for i in (0..n).filter(|&i| live[i]) {
        let Disc { x: a, y: b, r } = discs[i];
        cuts.clear();
        for j in (0..n).filter(|&j| j != i && live[j]) {
            let d = dist(i, j);
            let rj = discs[j].r;
            if d >= r + rj || d <= r - rj {
                continue; // apart, or j inside i: the circles do not cross
            }
            let phi = (discs[j].y - b).atan2(discs[j].x - a);
            let half = ((d * d + r * r - rj * rj) / (2.0 * d * r))
                .clamp(-1.0, 1.0)
                .acos();
            cuts.push((phi - half).rem_euclid(2.0 * PI));
            cuts.push((phi + half).rem_euclid(2.0 * PI));
        }
        if cuts.is_empty() {
            cuts.push(0.0);
        }
        cuts.sort_by(Real::total_cmp);
        cuts.push(cuts[0] + 2.0 * PI);
        // Each cut ends one arc and starts the next: its sine and cosine are taken once.
        trig.clear();
        trig.extend(cuts.iter().map(|t| t.sin_cos()));
        for k in 0..cuts.len() - 1 {
            let (t0, t1) = (cuts[k], cuts[k + 1]);
            let (sm, cm) = (0.5 * (t0 + t1)).sin_cos();
            let (mx, my) = (a + r * cm, b + r * sm);
            let buried = (0..n).any(|j| {
                j != i && live[j] && {
                    let (dx, dy) = (mx - discs[j].x, my - discs[j].y);
                    dx * dx + dy * dy < discs[j].r * discs[j].r
                }
            });
            if !buried {
                add(
                    &mut out,
                    &arc_moments(&discs[i], (t0, trig[k]), (t1, trig[k + 1])),
                );
                if let Some(e) = exposed.as_deref_mut() {
                    e[i] += t1 - t0;
                }
            }
        }
    }
    out
}

/// Green's-theorem line integrals along the arc t0..t1 (counter-clockwise) of a circle:
/// area = ∮x dy, ∫x = ∮x²/2 dy, ∫y = -∮y²/2 dx, ∫x² = ∮x³/3 dy, ∫y² = -∮y³/3 dx,
/// ∫xy = ∮x²y/2 dy, with x = a + r cos t, y = b + r sin t. Each end comes with its
/// `(sin, cos)`.
fn arc_moments(
    d: &Disc,
    (t0, (s0, c0)): (Real, (Real, Real)),
    (t1, (s1, c1)): (Real, (Real, Real)),
) -> M2 {
    let Disc { x: a, y: b, r } = *d;
    let dt = t1 - t0;
    let sin2 = |s: Real, c: Real| 2.0 * s * c;
    let sin4 = |s: Real, c: Real| 2.0 * sin2(s, c) * (c * c - s * s);
    let ds2 = sin2(s1, c1) - sin2(s0, c0);
    let ds4 = sin4(s1, c1) - sin4(s0, c0);
    // ∫cos^k, ∫sin^k and ∫cos^k sin over the arc, from their antiderivatives F: F(t1) - F(t0).
    let diff = |f: fn(Real) -> Real, u0: Real, u1: Real| f(u1) - f(u0);
    let k1 = s1 - s0;
    let k2 = dt / 2.0 + ds2 / 4.0;
    let k3 = diff(|s| s - s * s * s / 3.0, s0, s1);
    let k4 = 3.0 * dt / 8.0 + ds2 / 4.0 + ds4 / 32.0;
    let q1 = c0 - c1;
    let q2 = dt / 2.0 - ds2 / 4.0;
    let q3 = diff(|c| c * c * c / 3.0 - c, c0, c1);
    let q4 = 3.0 * dt / 8.0 - ds2 / 4.0 + ds4 / 32.0;
    let cs1 = -diff(|c| c * c / 2.0, c0, c1);
    let cs2 = -diff(|c| c * c * c / 3.0, c0, c1);
    let cs3 = -diff(|c| c.powi(4) / 4.0, c0, c1);
    let x2c = a * a * k1 + 2.0 * a * r * k2 + r * r * k3; // ∫(a + r cos)² cos
    [
        r * (a * k1 + r * k2),
        0.5 * r * x2c,
        0.5 * r * (b * b * q1 + 2.0 * b * r * q2 + r * r * q3),
        r / 3.0 * (a.powi(3) * k1 + 3.0 * a * a * r * k2 + 3.0 * a * r * r * k3 + r.powi(3) * k4),
        r / 3.0 * (b.powi(3) * q1 + 3.0 * b * b * r * q2 + 3.0 * b * r * r * q3 + r.powi(3) * q4),
        0.5 * r * (b * x2c + r * (a * a * cs1 + 2.0 * a * r * cs2 + r * r * cs3)),
    ]
}

/// 3-point Gauss-Legendre nodes and weights on [z0, z1] (exact up to degree 5).
fn gauss3(z0: Real, z1: Real) -> [(Real, Real); 3] {
    let (m, h) = (0.5 * (z0 + z1), 0.5 * (z1 - z0));
    let o = h * (0.6 as Real).sqrt();
    [
        (m - o, h * 5.0 / 9.0),
        (m, h * 8.0 / 9.0),
        (m + o, h * 5.0 / 9.0),
    ]
}

/// ∫ over [z0, z1] of the slice moments `m2(z)` (a polynomial of degree <= 4 in z, or
/// constant), lifted to 3-D moments.
fn lift(z0: Real, z1: Real, m2: impl Fn(Real) -> M2) -> M3 {
    let mut out = [0.0; 10];
    for (z, w) in gauss3(z0, z1) {
        let [a, mx, my, mxx, myy, mxy] = m2(z).map(|v| v * w);
        add(
            &mut out,
            &[a, mx, my, z * a, mxx, myy, z * z * a, mxy, z * mx, z * my],
        );
    }
    out
}

/// Radius of a ball's cross-section at height z (0 outside).
fn slice_radius(b: &Member, z: Real) -> Real {
    (b.radius * b.radius - (z - b.pos.z).powi(2))
        .max(0.0)
        .sqrt()
}

fn discs_at(balls: &[&Member], radius: impl Fn(&Member) -> Real) -> Vec<Disc> {
    balls
        .iter()
        .map(|b| Disc {
            x: b.pos.x,
            y: b.pos.y,
            r: radius(b),
        })
        .collect()
}

#[derive(Clone, Debug)]
struct Slab {
    z0: Real,
    z1: Real,
    est: M3,
    err: M3,
    /// Weighted relative error, the refinement priority.
    rank: Real,
}

impl PartialEq for Slab {
    fn eq(&self, o: &Self) -> bool {
        self.rank.total_cmp(&o.rank) == Ordering::Equal
    }
}
impl Eq for Slab {}
impl PartialOrd for Slab {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Slab {
    fn cmp(&self, o: &Self) -> Ordering {
        self.rank.total_cmp(&o.rank)
    }
}

/// Balls spanning the whole slab (slabs never straddle a ball's top or bottom).
fn present(balls: &[Member], z0: Real, z1: Real) -> Vec<&Member> {
    balls
        .iter()
        .filter(|b| b.pos.z - b.radius <= z0 && b.pos.z + b.radius >= z1)
        .collect()
}

/// Estimate and error bound of the moments of one slab (see the module doc).
fn slab(balls: &[Member], z0: Real, z1: Real, scale: &M3) -> Slab {
    let here = present(balls, z0, z1);
    let lo = discs_at(&here, |b| slice_radius(b, z0).min(slice_radius(b, z1)));
    let hi = discs_at(&here, |b| slice_radius(b, b.pos.z.clamp(z0, z1)));
    let (u_lo, u_hi) = (union_moments(&lo, None), union_moments(&hi, None));
    let sum = |ds: &[Disc]| {
        let mut s = [0.0; 6];
        ds.iter().for_each(|d| add(&mut s, &disc_moments(d)));
        s
    };
    let (e_lo, e_hi) = (sub(&sum(&lo), &u_lo), sub(&sum(&hi), &u_hi));
    let (direct, excess) = (sub(&u_hi, &u_lo), sub(&e_hi, &e_lo));
    let (est, width) = if excess[0] < direct[0] {
        let spheres = lift(z0, z1, |z| sum(&discs_at(&here, |b| slice_radius(b, z))));
        let e = lift(z0, z1, |_| mid(&e_lo, &e_hi));
        (sub(&spheres, &e), excess)
    } else {
        (lift(z0, z1, |_| mid(&u_lo, &u_hi)), direct)
    };
    let err = half_width(&width, z0, z1);
    let rank = err[V] / scale[V] + (err[XX] + err[XX + 1] + err[XX + 2]) / scale[XX];
    Slab {
        z0,
        z1,
        est,
        err,
        rank,
    }
}

/// `½ ∫|F| Δ` over the slab for each moment F, Δ >= 0 constant in z with 2-D moments `w`;
/// odd moments by Cauchy-Schwarz (∫|x|Δ <= sqrt(∫x²Δ ∫Δ), ∫|xy|Δ <= sqrt(∫x²Δ ∫y²Δ)).
fn half_width(w: &M2, z0: Real, z1: Real) -> M3 {
    let [d, _, _, dxx, dyy, _] = w.map(|v| v.max(0.0));
    let h = z1 - z0;
    let z_abs = if z0 >= 0.0 || z1 <= 0.0 {
        0.5 * (z1 * z1 - z0 * z0).abs()
    } else {
        0.5 * (z0 * z0 + z1 * z1)
    };
    let z_sq = (z1.powi(3) - z0.powi(3)) / 3.0;
    let (ax, ay) = ((dxx * d).sqrt(), (dyy * d).sqrt());
    [
        h * d,
        h * ax,
        h * ay,
        z_abs * d,
        h * dxx,
        h * dyy,
        z_sq * d,
        h * (dxx * dyy).sqrt(),
        z_abs * ax,
        z_abs * ay,
    ]
    .map(|v| 0.5 * v)
}

/// Adaptive slab integration: (estimate, error bound, surface area, slab count).
fn integrate(balls: &[Member], tol: Real) -> (M3, M3, Real, usize) {
    // Normalisers of the refinement priority: the spheres' summed volume and (in XX) the
    // trace of their second moments.
    let mut scale = [0.0; 10];
    balls.iter().for_each(|b| add(&mut scale, &ball_moments(b)));
    scale[XX] += scale[XX + 1] + scale[XX + 2];
    // Between consecutive tops, bottoms and equators every slice radius is monotone and the
    // set of balls present is fixed.
    let mut events: Vec<Real> = balls
        .iter()
        .flat_map(|b| [b.pos.z - b.radius, b.pos.z, b.pos.z + b.radius])
        .collect();
    events.sort_by(Real::total_cmp);
    events.dedup();
    let mut heap: BinaryHeap<Slab> = events
        .windows(2)
        .map(|w| slab(balls, w[0], w[1], &scale))
        .collect();
    let total = |heap: &BinaryHeap<Slab>| {
        let (mut est, mut err) = ([0.0; 10], [0.0; 10]);
        for s in heap {
            add(&mut est, &s.est);
            add(&mut err, &s.err);
        }
        (est, err)
    };
    // Halve the worst slab until the bounds meet `tol`; checking the bounds needs the totals,
    // so slabs are halved in batches of 1/8 of their number between checks.
    loop {
        let (est, err) = total(&heap);
        let b = bounds(&est, &err, 1.0);
        let met = b.volume_err <= tol * b.volume && b.inertia_rel_err <= tol;
        if met || heap.len() >= MAX_SLABS {
            break;
        }
        for _ in 0..(heap.len() / 8).max(1) {
            let s = heap.pop().expect("slabs");
            let m = 0.5 * (s.z0 + s.z1);
            heap.push(slab(balls, s.z0, m, &scale));
            heap.push(slab(balls, m, s.z1, &scale));
        }
    }
    let (est, err) = total(&heap);
    let slabs = heap.into_vec();
    let area = surface_area(balls, &slabs);
    (est, err, area, slabs.len())
}

/// Union surface area by the midpoint rule over the slabs (see the module doc).
fn surface_area(balls: &[Member], slabs: &[Slab]) -> Real {
    let per = SURFACE_SAMPLES.div_ceil(slabs.len());
    let mut area = 0.0;
    for s in slabs {
        let here = present(balls, s.z0, s.z1);
        let h = (s.z1 - s.z0) / per as Real;
        for k in 0..per {
            let z = s.z0 + (k as Real + 0.5) * h;
            let mut theta = vec![0.0; here.len()];
            union_moments(&discs_at(&here, |b| slice_radius(b, z)), Some(&mut theta));
            area += h * here
                .iter()
                .zip(&theta)
                .map(|(b, t)| b.radius * t)
                .sum::<Real>();
        }
    }
    area
}

/// A closed interval, for carrying the moment brackets through the COM shift.
#[derive(Clone, Copy, Debug)]
struct Iv(Real, Real);

impl Iv {
    fn around(x: Real, e: Real) -> Iv {
        Iv(x - e, x + e)
    }
    fn mul(self, o: Iv) -> Iv {
        let p = [self.0 * o.0, self.0 * o.1, self.1 * o.0, self.1 * o.1];
        Iv(
            p.iter().copied().fold(Real::INFINITY, Real::min),
            p.iter().copied().fold(Real::NEG_INFINITY, Real::max),
        )
    }
    /// Requires `o` > 0.
    fn div(self, o: Iv) -> Iv {
        self.mul(Iv(1.0 / o.1, 1.0 / o.0))
    }
    fn sub(self, o: Iv) -> Iv {
        Iv(self.0 - o.1, self.1 - o.0)
    }
    fn add(self, o: Iv) -> Iv {
        Iv(self.0 + o.0, self.1 + o.1)
    }
    fn scale(self, k: Real) -> Iv {
        Iv((self.0 * k).min(self.1 * k), (self.0 * k).max(self.1 * k))
    }
    /// Largest distance from `x` to a point of the interval.
    fn dev(self, x: Real) -> Real {
        (x - self.0).abs().max((self.1 - x).abs())
    }
}

/// Volume, centre of mass and inertia with their error bounds.
struct Bounded {
    volume: Real,
    volume_err: Real,
    /// Centre of mass relative to the reference point.
    com: Vec3,
    com_err: Real,
    /// About the centre of mass.
    inertia: Mat3,
    inertia_rel_err: Real,
}

/// Carries the moment brackets `est ± err` through the COM shift by interval arithmetic.
fn bounds(est: &M3, err: &M3, density: Real) -> Bounded {
    let iv = |k: usize| Iv::around(est[k], err[k]);
    let vol = iv(V);
    let c = Vec3::new(est[X], est[X + 1], est[X + 2]) / est[V];
    let com_err = (0..3)
        .map(|j| iv(X + j).div(vol).dev(c[j]))
        .fold(0.0, Real::max);
    // Central second moment C_jk = S_jk - S_j S_k / V, as estimate and interval.
    let idx = |j: usize, k: usize| match (j.min(k), j.max(k)) {
        (j, k) if j == k => XX + j,
        (0, 1) => XY,
        (0, 2) => XY + 1,
        _ => XY + 2,
    };
    let central = |j: usize, k: usize| {
        let e = est[idx(j, k)] - est[X + j] * est[X + k] / est[V];
        let i = iv(idx(j, k)).sub(iv(X + j).mul(iv(X + k)).div(vol));
        (e, i)
    };
    let mut inertia = Mat3::zeros();
    let mut frob = 0.0;
    for j in 0..3 {
        for k in 0..3 {
            let (e, i) = if j == k {
                let (a, ia) = central((j + 1) % 3, (j + 1) % 3);
                let (b, ib) = central((j + 2) % 3, (j + 2) % 3);
                (a + b, ia.add(ib))
            } else {
                let (e, i) = central(j, k);
                (-e, i.scale(-1.0))
            };
            inertia[(j, k)] = density * e;
            frob += (density * i.dev(e)).powi(2);
        }
    }
    let lmin = inertia.symmetric_eigenvalues().min();
    Bounded {
        volume: est[V],
        volume_err: err[V],
        com: c,
        com_err,
        inertia,
        inertia_rel_err: frob.sqrt() / lmin,
    }
}

fn finish(
    members: &[Member],
    origin: Vec3,
    est: &M3,
    err: &M3,
    surface_area: Real,
    density: Real,
    slabs: usize,
) -> MassProps {
    let b = bounds(est, err, density);
    let (volume, inertia) = (b.volume, b.inertia);
    let com = origin + b.com;
    let eig = inertia.symmetric_eigen();
    let mut order = [0, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let principal_moments = order.map(|k| eig.eigenvalues[k]);
    let mut principal_axes = Mat3::from_columns(&order.map(|k| eig.eigenvectors.column(k)));
    if principal_axes.determinant() < 0.0 {
        principal_axes.set_column(2, &-principal_axes.column(2));
    }
    let orientation =
        Quat::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(principal_axes));
    let extents = [0, 1, 2].map(|k| {
        let axis = principal_axes.column(k);
        let (lo, hi) = members.iter().fold((Real::MAX, Real::MIN), |(lo, hi), m| {
            let p = axis.dot(&(m.pos - com));
            (lo.min(p - m.radius), hi.max(p + m.radius))
        });
        hi - lo
    });
    let mut axis_lengths = extents;
    axis_lengths.sort_by(Real::total_cmp);
    let d_eq = (6.0 * volume / PI).cbrt();
    MassProps {
        volume,
        volume_err_bound: b.volume_err,
        mass: density * volume,
        com,
        com_err_bound: b.com_err,
        inertia,
        inertia_err_bound: b.inertia_rel_err * principal_moments[0],
        inertia_rel_err_bound: b.inertia_rel_err,
        principal_moments,
        principal_axes,
        orientation,
        extents,
        axis_lengths,
        aspect_ratio: axis_lengths[2] / axis_lengths[0],
        d_eq,
        surface_area,
        sphericity: PI * d_eq * d_eq / surface_area,
        slabs,
    }
}

/// A template file that cannot be read; line and column are 1-based (columns in characters).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{file}, line {line}, column {column}: {message}")]
pub struct TemplateFileError {
    pub file: String,
    pub line: usize,
    pub column: usize,
    pub message: String,
}

/// Length units a template file may declare, with their size in metres.
const UNITS: [(&str, Real); 4] = [("m", 1.0), ("cm", 1e-2), ("mm", 1e-3), ("um", 1e-6)];

/// Parse a clump template: a units header (`# units mm` or `units mm`; m, cm, mm, um) before
/// the spheres, then one sphere `x y z r` per line; `#` starts a comment. Returns metres.
pub fn parse_template_file(text: &str, file_name: &str) -> Result<Vec<Member>, TemplateFileError> {
    let fail = |line: usize, column: usize, message: String| TemplateFileError {
        file: file_name.to_string(),
        line,
        column,
        message,
    };
    let mut units: Option<(Real, usize)> = None;
    let mut members = Vec::new();
    for (n, raw) in text.lines().enumerate() {
        let line = n + 1;
        let hash = raw.find('#');
        let mut toks = words(&raw[..hash.unwrap_or(raw.len())], 1);
        if toks.is_empty() {
            // A comment whose first word is `units` is the header.
            let Some(h) = hash else { continue };
            toks = words(&raw[h + 1..], raw[..=h].chars().count() + 1);
            if toks.first().is_none_or(|w| w.1 != "units") {
                continue;
            }
        }
        if toks[0].1 == "units" {
            if let Some((_, first)) = units {
                return Err(fail(
                    line,
                    toks[0].0,
                    format!("units are already declared on line {first}"),
                ));
            }
            let names = "m, cm, mm, um";
            let Some(&(col, unit)) = toks.get(1) else {
                let end = toks[0].0 + "units".len() + 1;
                return Err(fail(
                    line,
                    end,
                    format!("expected a length unit after `units` ({names}), found end of line"),
                ));
            };
            let Some(&(_, size)) = UNITS.iter().find(|u| u.0 == unit) else {
                return Err(fail(
                    line,
                    col,
                    format!("expected a length unit ({names}), found `{unit}`"),
                ));
            };
            if let Some(&(col, extra)) = toks.get(2) {
                return Err(fail(
                    line,
                    col,
                    format!("expected end of line after the unit, found `{extra}`"),
                ));
            }
            units = Some((size, line));
            continue;
        }
        let Some((size, _)) = units else {
            return Err(fail(
                line,
                toks[0].0,
                "expected the units header before the first sphere: write `# units mm` \
                 (or m, cm, um) at the top of the file"
                    .into(),
            ));
        };
        let names = [
            "an x coordinate",
            "a y coordinate",
            "a z coordinate",
            "a radius > 0",
        ];
        let mut v = [0.0; 4];
        for (k, what) in names.iter().enumerate() {
            let Some(&(col, word)) = toks.get(k) else {
                let (c, w) = toks[toks.len() - 1];
                return Err(fail(
                    line,
                    c + w.chars().count() + 1,
                    format!(
                        "expected {what} (4 numbers `x y z r` per line), found end of line \
                         after {} numbers",
                        toks.len()
                    ),
                ));
            };
            let value = word.parse::<Real>().ok().filter(|x| x.is_finite());
            match value {
                Some(x) if k < 3 || x > 0.0 => v[k] = x,
                _ => return Err(fail(line, col, format!("expected {what}, found `{word}`"))),
            }
        }
        if let Some(&(col, extra)) = toks.get(4) {
            return Err(fail(
                line,
                col,
                format!(
                    "expected end of line after the radius (4 numbers `x y z r`), found `{extra}`"
                ),
            ));
        }
        members.push(Member {
            pos: Vec3::new(v[0], v[1], v[2]) * size,
            radius: v[3] * size,
        });
    }
    if members.is_empty() {
        let line = text.lines().count().max(1);
        return Err(fail(
            line,
            1,
            "expected at least one sphere `x y z r`, found none".into(),
        ));
    }
    Ok(members)
}

/// Whitespace-separated words of `s` with their 1-based character columns, `s` starting at
/// column `first`.
fn words(s: &str, first: usize) -> Vec<(usize, &str)> {
    let mut out = Vec::new();
    let mut start: Option<(usize, usize)> = None; // (byte, column)
    for (col, (byte, ch)) in s.char_indices().enumerate() {
        match (ch.is_whitespace(), start) {
            (true, Some((b, c))) => {
                out.push((c, &s[b..byte]));
                start = None;
            }
            (false, None) => start = Some((byte, first + col)),
            _ => {}
        }
    }
    if let Some((b, c)) = start {
        out.push((c, &s[b..]));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Unit};

    const RHO: Real = 2760.0;

    fn sphere(x: Real, y: Real, z: Real, r: Real) -> Member {
        Member {
            pos: Vec3::new(x, y, z),
            radius: r,
        }
    }

    fn rel(a: Real, b: Real) -> Real {
        (a - b).abs() / b.abs()
    }

    /// Union of equal spheres (radius r) centred at `cs` (ascending) on a line: the cross-
    /// section at s is the disc of the nearest centre, so each sphere is integrated over its
    /// Voronoi interval. Returns (volume, COM coordinate, axial and transverse inertia about
    /// the COM per unit density).
    fn collinear_reference(cs: &[Real], r: Real) -> (Real, Real, Real, Real) {
        let (mut v, mut s1, mut s2, mut ax) = (0.0, 0.0, 0.0, 0.0);
        for (k, &c) in cs.iter().enumerate() {
            let lo = if k == 0 {
                c - r
            } else {
                (0.5 * (cs[k - 1] + c)).max(c - r)
            };
            let hi = cs.get(k + 1).map_or(c + r, |&n| (0.5 * (c + n)).min(c + r));
            for (s, w) in gauss3(lo, hi) {
                let area = PI * (r * r - (s - c).powi(2));
                v += w * area;
                s1 += w * s * area;
                s2 += w * s * s * area;
                ax += w * area * area / (2.0 * PI);
            }
        }
        let com = s1 / v;
        (v, com, ax, s2 - v * com * com + ax / 2.0)
    }

    /// Spheres of radius r at `cs` along the unit direction `u` from `base`.
    fn on_line(cs: &[Real], r: Real, u: Vec3, base: Vec3) -> Vec<Member> {
        cs.iter()
            .map(|&s| Member {
                pos: base + u * s,
                radius: r,
            })
            .collect()
    }

    /// Checks a collinear clump against `collinear_reference`: relative error < `max_rel`
    /// and the true value within the reported bound.
    fn check_collinear(cs: &[Real], r: Real, u: Vec3, tol: Real, max_rel: Real) -> MassProps {
        let base = Vec3::new(1e-3, -2e-3, 0.5e-3);
        let p = mass_properties(&on_line(cs, r, u, base), RHO, tol);
        let (v, com, ax, perp) = collinear_reference(cs, r);
        let com = base + u * com;
        let (ax, perp) = (ax * RHO, perp * RHO);
        println!(
            "u = {:?}, {} slabs: V = {:.9e} m3 (ref {:.9e}, err {:.2e}, bound {:.2e}); \
             I = {:.6e}, {:.6e}, {:.6e} kg m2 (ref {ax:.6e}, {perp:.6e}; rel bound {:.2e}); \
             COM err {:.2e} m (bound {:.2e})",
            u.as_slice(),
            p.slabs,
            p.volume,
            v,
            (p.volume - v).abs(),
            p.volume_err_bound,
            p.principal_moments[0],
            p.principal_moments[1],
            p.principal_moments[2],
            p.inertia_rel_err_bound,
            (p.com - com).amax(),
            p.com_err_bound
        );
        assert!(rel(p.volume, v) < max_rel);
        assert!((p.volume - v).abs() <= p.volume_err_bound * (1.0 + 1e-9) + 1e-15 * v);
        assert!((p.com - com).amax() <= p.com_err_bound + 1e-12 * r);
        for (k, want) in [ax, perp, perp].into_iter().enumerate() {
            let got = p.principal_moments[k];
            assert!(rel(got, want) < max_rel, "moment {k}: {got:e} vs {want:e}");
            assert!(
                (got - want).abs() <= p.inertia_err_bound * (1.0 + 1e-9) + 1e-13 * want,
                "moment {k}: error {:e} outside the bound {:e}",
                (got - want).abs(),
                p.inertia_err_bound
            );
        }
        p
    }

    fn directions() -> [Vec3; 3] {
        [Vec3::x(), Vec3::z(), Vec3::new(1.0, 2.0, -0.7).normalize()]
    }

    #[test]
    fn clump_one_sphere_is_exact() {
        let r = 2e-3;
        let p = mass_properties(&[sphere(1e-3, 2e-3, 3e-3, r)], RHO, 1e-4);
        let v = 4.0 / 3.0 * PI * r.powi(3);
        let i = 0.4 * RHO * v * r * r;
        println!(
            "V = {:e} m3 (exact {v:e}), I = {:?} kg m2 (exact {i:e}), sphericity {}",
            p.volume, p.principal_moments, p.sphericity
        );
        assert!(rel(p.volume, v) < 1e-14);
        assert!(p.principal_moments.iter().all(|&m| rel(m, i) < 1e-12));
        assert_eq!(
            (p.volume_err_bound, p.inertia_rel_err_bound, p.slabs),
            (0.0, 0.0, 0)
        );
        assert!((p.com - Vec3::new(1e-3, 2e-3, 3e-3)).amax() < 1e-18);
        assert!(rel(p.d_eq, 2.0 * r) < 1e-14 && rel(p.aspect_ratio, 1.0) < 1e-12);
        assert!(rel(p.sphericity, 1.0) < 1e-12);
    }

    #[test]
    fn clump_two_touching_spheres_are_exact() {
        let r: Real = 1.5e-3;
        let m1 = RHO * 4.0 / 3.0 * PI * r.powi(3);
        let (ax, perp) = (
            2.0 * 0.4 * m1 * r * r,
            2.0 * (0.4 * m1 * r * r + m1 * r * r),
        );
        for u in directions() {
            let p = check_collinear(&[0.0, 2.0 * r], r, u, 1e-4, 1e-12);
            println!("  axial {ax:.6e}, transverse {perp:.6e} kg m2 (parallel axis)");
            assert!(rel(p.principal_moments[0], ax) < 1e-12);
            assert!(rel(p.principal_moments[2], perp) < 1e-12);
            assert_eq!(
                (p.volume_err_bound, p.inertia_rel_err_bound, p.slabs),
                (0.0, 0.0, 0)
            );
            let want = 2f64.powf(2.0 / 3.0) / 2.0;
            println!("  sphericity {} (exact {want})", p.sphericity);
            assert!(rel(p.sphericity, want) < 1e-12);
            assert!(rel(p.aspect_ratio, 2.0) < 1e-12);
        }
    }

    #[test]
    fn clump_two_overlapping_spheres_match_the_lens_formula() {
        let r = 2e-3;
        for d in [0.3 * r, 1.2 * r, 1.9 * r] {
            let lens = PI * (4.0 * r + d) * (2.0 * r - d).powi(2) / 12.0;
            let v = 2.0 * 4.0 / 3.0 * PI * r.powi(3) - lens;
            for u in directions() {
                let p = check_collinear(&[0.0, d], r, u, 1e-4, 1e-4);
                println!("  d = {d:e} m: lens formula V = {v:.9e} m3");
                assert!(rel(p.volume, v) < 1e-4);
                assert!((p.volume - v).abs() <= p.volume_err_bound * (1.0 + 1e-9));
                assert!(p.volume_err_bound > 0.0 && p.inertia_rel_err_bound <= 1e-4);
                // Union area: each sphere loses a cap of height h = r - d/2.
                let area = 2.0 * (4.0 * PI * r * r - 2.0 * PI * r * (r - d / 2.0));
                println!(
                    "  surface {:.9e} m2 (exact {area:.9e}, rel err {:.1e})",
                    p.surface_area,
                    rel(p.surface_area, area)
                );
                assert!(rel(p.surface_area, area) < 1e-4);
            }
        }
    }

    #[test]
    fn clump_three_collinear_spheres() {
        let r = 1e-3;
        for u in directions() {
            let p = check_collinear(&[0.0, 2.0 * r, 4.0 * r], r, u, 1e-4, 1e-12);
            assert_eq!(p.slabs, 0);
            // 1.5 r: neighbours overlap; 0.8 r: the outer two overlap as well.
            for d in [1.5 * r, 0.8 * r] {
                check_collinear(&[0.0, d, 2.0 * d], r, u, 1e-4, 1e-4);
            }
        }
    }

    fn asymmetric() -> Vec<Member> {
        vec![
            sphere(0.0, 0.0, 0.0, 1.0e-3),
            sphere(1.3e-3, 0.2e-3, 0.1e-3, 0.8e-3),
            sphere(0.4e-3, 1.1e-3, -0.3e-3, 0.7e-3),
            sphere(-0.6e-3, 0.5e-3, 0.9e-3, 0.6e-3),
        ]
    }

    #[test]
    fn clump_principal_frame_is_rotation_invariant() {
        let a = asymmetric();
        let p = mass_properties(&a, RHO, 1e-5);
        let rot = Rotation3::from_axis_angle(&Unit::new_normalize(Vec3::new(0.3, -1.0, 0.5)), 0.9);
        let shift = Vec3::new(3e-3, -1e-3, 2e-3);
        let b: Vec<Member> = a
            .iter()
            .map(|m| Member {
                pos: rot * m.pos + shift,
                radius: m.radius,
            })
            .collect();
        let q = mass_properties(&b, RHO, 1e-5);
        let bound = p.inertia_err_bound + q.inertia_err_bound;
        for k in 0..3 {
            let (x, y) = (p.principal_moments[k], q.principal_moments[k]);
            println!(
                "moment {k}: {x:.9e} vs rotated {y:.9e} kg m2 (|diff| {:.1e}, bound {bound:.1e})",
                (x - y).abs()
            );
            assert!((x - y).abs() <= bound && rel(x, y) < 1e-4);
        }
        assert!((rot * p.com + shift - q.com).amax() <= p.com_err_bound + q.com_err_bound);
        assert!(rel(p.volume, q.volume) < 1e-5);
        // The principal axes diagonalise the tensor and are right-handed.
        let d = p.principal_axes.transpose() * p.inertia * p.principal_axes;
        let off = (0..3)
            .flat_map(|j| (0..3).filter(move |&k| k != j).map(move |k| (j, k)))
            .map(|jk| d[jk].abs())
            .fold(0.0, Real::max);
        println!(
            "off-diagonal of axes^T I axes: {:.1e} of {:.3e}",
            off, p.principal_moments[2]
        );
        assert!(off < 1e-9 * p.principal_moments[2]);
        assert!((p.principal_axes.determinant() - 1.0).abs() < 1e-12);
        assert!((p.orientation.to_rotation_matrix().matrix() - p.principal_axes).amax() < 1e-12);
        // Re-integrated in the principal frame: COM at 0, diagonal inertia, within the bounds.
        let t = mass_properties(&p.to_principal(&a), RHO, 1e-5);
        let off_t = (0..3)
            .flat_map(|j| (0..3).filter(move |&k| k != j).map(move |k| (j, k)))
            .map(|jk| t.inertia[jk].abs())
            .fold(0.0, Real::max);
        println!(
            "principal frame: COM {:.1e} m (bound {:.1e}), off-diagonal {:.1e} kg m2 (bound {:.1e})",
            t.com.amax(),
            t.com_err_bound + p.com_err_bound,
            off_t,
            t.inertia_err_bound + p.inertia_err_bound
        );
        assert!(t.com.amax() <= t.com_err_bound + p.com_err_bound);
        assert!(off_t <= t.inertia_err_bound + p.inertia_err_bound);
        for k in 0..3 {
            assert!(rel(t.inertia[(k, k)], p.principal_moments[k]) < 1e-4);
        }
    }

    #[test]
    fn clump_scaled_props_match_the_scaled_union_integrated() {
        let a = asymmetric();
        let s = 1.7;
        let big: Vec<Member> = (a.iter())
            .map(|m| Member {
                pos: m.pos * s,
                radius: m.radius * s,
            })
            .collect();
        let (p, q) = (
            mass_properties(&a, RHO, 1e-5).scaled(s),
            mass_properties(&big, RHO, 1e-5),
        );
        println!(
            "V {:.9e} vs {:.9e}, I {:?} vs {:?}",
            p.volume, q.volume, p.principal_moments, q.principal_moments
        );
        assert!((p.volume - q.volume).abs() <= p.volume_err_bound + q.volume_err_bound);
        assert!((p.mass - RHO * q.volume).abs() <= RHO * (p.volume_err_bound + q.volume_err_bound));
        assert!((p.com - q.com).amax() <= p.com_err_bound + q.com_err_bound);
        assert!((p.inertia - q.inertia).norm() <= p.inertia_err_bound + q.inertia_err_bound);
        for k in 0..3 {
            let (x, y) = (p.principal_moments[k], q.principal_moments[k]);
            assert!((x - y).abs() <= p.inertia_err_bound + q.inertia_err_bound);
            assert!(rel(p.extents[k], q.extents[k]) < 1e-12);
            assert!(rel(p.axis_lengths[k], q.axis_lengths[k]) < 1e-12);
        }
        assert!((p.principal_axes - q.principal_axes).amax() < 1e-6);
        assert!(rel(p.d_eq, q.d_eq) < 1e-5 && rel(p.surface_area, q.surface_area) < 1e-5);
        assert!(rel(p.sphericity, q.sphericity) < 1e-5);
        assert!(rel(p.inertia_rel_err_bound, q.inertia_rel_err_bound) < 0.5);
    }

    #[test]
    fn clump_bounds_shrink_with_tol() {
        let a = asymmetric();
        let coarse = mass_properties(&a, RHO, 1e-3);
        let fine = mass_properties(&a, RHO, 1e-5);
        println!(
            "tol 1e-3: V {:.9e} ± {:.1e} ({} slabs); tol 1e-5: V {:.9e} ± {:.1e} ({} slabs)",
            coarse.volume,
            coarse.volume_err_bound,
            coarse.slabs,
            fine.volume,
            fine.volume_err_bound,
            fine.slabs
        );
        assert!(coarse.volume_err_bound <= 1e-3 * coarse.volume);
        assert!(coarse.inertia_rel_err_bound <= 1e-3);
        assert!(fine.volume_err_bound <= 1e-5 * fine.volume);
        assert!(
            (coarse.volume - fine.volume).abs() <= coarse.volume_err_bound + fine.volume_err_bound
        );
    }

    #[test]
    fn clump_contained_sphere_changes_nothing() {
        let outer = sphere(0.0, 0.0, 0.0, 2e-3);
        let p = mass_properties(&[outer, sphere(0.5e-3, 0.0, 0.0, 1e-3), outer], RHO, 1e-4);
        assert_eq!(p.slabs, 0);
        assert!(rel(p.volume, 4.0 / 3.0 * PI * 8e-9) < 1e-14);
    }

    const GOOD: &str = "# a test clump\n# units mm\n0 0 0 1\n  1.5 0 0 0.5 # tail\n\n";

    fn err(text: &str) -> TemplateFileError {
        parse_template_file(text, "t.txt").expect_err("must fail")
    }

    fn at(text: &str, line: usize, column: usize, says: &str) {
        let e = err(text);
        println!("{e}");
        assert_eq!((e.line, e.column), (line, column), "{e}");
        assert!(e.message.contains(says), "{e}");
    }

    #[test]
    fn clump_parse_good_file() {
        let m = parse_template_file(GOOD, "t.txt").unwrap();
        assert_eq!(m.len(), 2);
        assert_eq!(m[1], sphere(1.5e-3, 0.0, 0.0, 0.5e-3));
        let m = parse_template_file("units um\n1 2 3 4\n", "t.txt").unwrap();
        assert!((m[0].pos - Vec3::new(1e-6, 2e-6, 3e-6)).amax() < 1e-20);
        assert_eq!(m[0].radius, 4e-6);
        assert_eq!(
            parse_template_file("#units cm\n0 0 0 1", "t").unwrap()[0].radius,
            1e-2
        );
    }

    #[test]
    fn clump_parse_errors_have_line_and_column() {
        let e = err("# units mm\n0 0 0  -1\n");
        assert_eq!(
            e.to_string(),
            "t.txt, line 2, column 8: expected a radius > 0, found `-1`"
        );
        at("# units mm\n0 0 0 0\n", 2, 7, "radius > 0, found `0`");
        at(
            "# units mm\n0 nan 0 1\n",
            2,
            3,
            "expected a y coordinate, found `nan`",
        );
        at("# units mm\n0 0 0 NaN\n", 2, 7, "radius > 0, found `NaN`");
        at("# units mm\n0 0 inf 1\n", 2, 5, "z coordinate, found `inf`");
        at("# units mm\n1 2 x 1\n", 2, 5, "z coordinate, found `x`");
        at(
            "# units mm\n\n0 0 0\n",
            3,
            7,
            "expected a radius > 0 (4 numbers `x y z r` per line), found end of line after 3 numbers",
        );
        at(
            "# units mm\n0 0 0 1 7 # c\n",
            2,
            9,
            "expected end of line after the radius",
        );
        at("0 0 0 1\n", 1, 1, "write `# units mm`");
        at("# a clump\n  0 0 0 1\n# units mm\n", 2, 3, "units header");
        at(
            "# units inch\n0 0 0 1\n",
            1,
            9,
            "expected a length unit (m, cm, mm, um), found `inch`",
        );
        at("units\n", 1, 7, "found end of line");
        at(
            "units mm m\n",
            1,
            10,
            "expected end of line after the unit, found `m`",
        );
        at(
            "# units mm\n# units m\n",
            2,
            3,
            "already declared on line 1",
        );
        at("", 1, 1, "at least one sphere");
        at("# units mm\n# only comments\n", 2, 1, "at least one sphere");
    }

    const GRAVEL: &str = include_str!("../../decks/templates/gravel10.txt");

    #[test]
    fn clump_gravel10_template() {
        let members = parse_template_file(GRAVEL, "gravel10.txt").unwrap();
        assert_eq!(members.len(), 10);
        let t = std::time::Instant::now();
        let coarse = mass_properties(&members, RHO, 1e-3);
        let dt3 = t.elapsed();
        let p = mass_properties(&members, RHO, 1e-4);
        let dt = t.elapsed() - dt3;
        println!(
            "gravel10, tol 1e-3: {:.3} s, {} slabs, volume rel bound {:.1e}, inertia {:.1e}; \
             moved {:.1e} (V), {:.1e} (I) from tol 1e-4",
            dt3.as_secs_f64(),
            coarse.slabs,
            coarse.volume_err_bound / coarse.volume,
            coarse.inertia_rel_err_bound,
            rel(coarse.volume, p.volume),
            rel(coarse.principal_moments[0], p.principal_moments[0]),
        );
        println!(
            "gravel10, tol 1e-4: {:.3} s, {} slabs; V = {:.6e} m3 ± {:.1e} (rel {:.1e}), \
             inertia rel bound {:.1e}; mass {:.4e} kg; I = {:?} kg m2",
            dt.as_secs_f64(),
            p.slabs,
            p.volume,
            p.volume_err_bound,
            p.volume_err_bound / p.volume,
            p.inertia_rel_err_bound,
            p.mass,
            p.principal_moments
        );
        println!(
            "  d_eq {:.4} mm (want ~4.4), axes {:.4} {:.4} {:.4} mm, aspect ratio {:.4} (want \
             1.49), sphericity {:.4} (want 0.75)",
            p.d_eq * 1e3,
            p.axis_lengths[0] * 1e3,
            p.axis_lengths[1] * 1e3,
            p.axis_lengths[2] * 1e3,
            p.aspect_ratio,
            p.sphericity
        );
        assert!(p.volume_err_bound <= 1e-4 * p.volume && p.inertia_rel_err_bound <= 1e-4);
        assert!((p.d_eq - 4.4e-3).abs() < 0.05e-3);
        assert!((p.aspect_ratio - 1.49).abs() < 0.02);
        assert!((p.sphericity - 0.75).abs() < 0.01);
        // The mass lies inside Table 1's range for gravel, 0.0316 - 0.4440 g.
        assert!(p.mass > 0.0316e-3 && p.mass < 0.4440e-3);
    }

    /// The gravel grain before scaling: 10 spheres on Fibonacci points of a flattened,
    /// slightly bent ellipsoid (long axis x, half-length `elong`, flattened in z), radii
    /// tapering to the ends with a fixed deterministic variation, base radius `r0`.
    fn gravel_candidate(elong: Real, r0: Real) -> Vec<Member> {
        let golden = PI * (3.0 - (5.0 as Real).sqrt());
        (0..10)
            .map(|k| {
                let t = 1.0 - (2 * k + 1) as Real / 10.0;
                let ring = (1.0 - t * t).sqrt();
                let phi = k as Real * golden;
                let wobble = 1.0 + 0.2 * (2.4 * k as Real + 1.0).sin();
                sphere(
                    elong * t,
                    0.8 * ring * phi.cos() + 0.15 * (1.0 - t * t),
                    0.55 * ring * phi.sin(),
                    r0 * wobble * (1.0 - 0.3 * t * t),
                )
            })
            .collect()
    }

    /// Writes decks/templates/gravel10.txt: a deterministic search over (elong, r0) for
    /// aspect ratio 1.49 and sphericity 0.75 (Table 1 means), then scaled to d_eq = 4.4 mm.
    #[test]
    #[ignore = "generator: cargo test --release --lib clump_generate_gravel10 -- --ignored"]
    fn clump_generate_gravel10() {
        let score = |p: &[Real; 2]| {
            let m = mass_properties(&gravel_candidate(p[0], p[1]), 1.0, 1e-3);
            ((m.aspect_ratio - 1.49) / 1.49).powi(2) + ((m.sphericity - 0.75) / 0.75).powi(2)
        };
        let mut best = ([1.0, 0.5], Real::INFINITY);
        for i in 0..15 {
            for j in 0..15 {
                let p = [0.6 + 0.1 * i as Real, 0.3 + 0.06 * j as Real];
                let s = score(&p);
                if s < best.1 {
                    best = (p, s);
                }
            }
        }
        // Pattern search from the best grid point.
        let mut step = [0.05, 0.03];
        while step[0] > 1e-4 {
            let mut moved = false;
            for k in 0..2 {
                for sign in [-1.0, 1.0] {
                    let mut p = best.0;
                    p[k] += sign * step[k];
                    let s = score(&p);
                    if s < best.1 {
                        best = (p, s);
                        moved = true;
                    }
                }
            }
            if !moved {
                step = step.map(|s| s / 2.0);
            }
        }
        // Written in the principal frame (x = smallest moment), COM at the origin.
        let raw = gravel_candidate(best.0[0], best.0[1]);
        let p0 = mass_properties(&raw, 1.0, 1e-4);
        let scale = 4.4e-3 / p0.d_eq;
        let body: String = p0
            .to_principal(&raw)
            .iter()
            .map(|m| {
                let p = m.pos * scale * 1e3;
                format!(
                    "{:.4} {:.4} {:.4} {:.4}\n",
                    p.x,
                    p.y,
                    p.z,
                    m.radius * scale * 1e3
                )
            })
            .collect();
        let members = parse_template_file(&format!("units mm\n{body}"), "gravel10").unwrap();
        let p = mass_properties(&members, RHO, 1e-4);
        let text = format!(
            "# Quartz gravel grain, 10 spheres (Elskamp et al. 2017, Table 1: aspect ratio mean\n\
             # 1.49, sphericity mean 0.75, PSD 3.15-5.60 mm).\n\
             # Made by `cargo test --release --lib clump_generate_gravel10 -- --ignored`\n\
             # (src/scene/clump.rs): spheres on Fibonacci points of a flattened, slightly bent\n\
             # ellipsoid, radii tapering to the ends; a deterministic grid + pattern search over\n\
             # elongation {:.4} and base radius {:.4} for the two means; scaled to d_eq 4.4 mm;\n\
             # principal frame (x: smallest moment), centre of mass at the origin.\n\
             # Computed by demdeck::scene::clump::mass_properties (tol 1e-4):\n\
             #   d_eq {:.3} mm, axes {:.3} / {:.3} / {:.3} mm (minor/intermediate/major),\n\
             #   aspect ratio {:.3}, sphericity {:.3}, volume {:.3} mm3,\n\
             #   mass {:.4} mg at 2760 kg/m3.\n\
             # units mm\n\
             # x y z r\n{body}",
            best.0[0],
            best.0[1],
            p.d_eq * 1e3,
            p.axis_lengths[0] * 1e3,
            p.axis_lengths[1] * 1e3,
            p.axis_lengths[2] * 1e3,
            p.aspect_ratio,
            p.sphericity,
            p.volume * 1e9,
            p.mass * 1e6,
        );
        print!("{text}");
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/decks/templates/gravel10.txt");
        std::fs::write(path, text).unwrap();
    }
}
