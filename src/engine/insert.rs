//! Insertion: random sequential placement of a template mix in a region, without overlap
//! with each other or with existing particles (hashed grid, no O(N^2)), across periodic
//! boundaries too. Clumps are placed by their member spheres, each wholly inside the
//! region, with a uniformly random orientation.

use super::periodic::Periodic;
use crate::math::{Quat, Real, Vec3};
use crate::scene::{Amount, Region, Scene, TemplateId};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;

/// Consecutive failed attempts after which a particle is given up.
const ATTEMPTS: usize = 1000;

/// Not all requested particles fit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InsertShort {
    pub placed: usize,
    pub requested: usize,
}

/// Place the particles of `scene.inserts[index]` against existing particles (centres and
/// radii). All or `InsertShort`.
pub fn place(
    scene: &Scene,
    index: usize,
    existing_x: &[Vec3],
    existing_r: &[Real],
) -> Result<Vec<(TemplateId, Vec3)>, InsertShort> {
    let (placed, requested) = place_partial(scene, index, existing_x, existing_r);
    if placed.len() < requested {
        Err(InsertShort {
            placed: placed.len(),
            requested,
        })
    } else {
        Ok(placed)
    }
}

/// Number of particles per mix entry: by mass share, or a count split by number fraction
/// f_i / m_i with largest remainders (ties to the earlier entry).
pub(crate) fn counts(scene: &Scene, index: usize) -> Vec<usize> {
    let ins = &scene.inserts[index];
    let mass = |t: TemplateId| scene.templates[t as usize].mass;
    match ins.amount {
        Amount::Mass(m) => ins
            .mix
            .iter()
            .map(|&(t, f)| (f * m / mass(t)).round() as usize)
            .collect(),
        Amount::Count(n) => {
            let w: Vec<Real> = ins.mix.iter().map(|&(t, f)| f / mass(t)).collect();
            let sum: Real = w.iter().sum();
            let exact: Vec<Real> = w.iter().map(|w| n as Real * w / sum).collect();
            let mut c: Vec<usize> = exact.iter().map(|e| e.floor() as usize).collect();
            let mut order: Vec<usize> = (0..c.len()).collect();
            order.sort_by(|&a, &b| (exact[b] - c[b] as Real).total_cmp(&(exact[a] - c[a] as Real)));
            let short = n - c.iter().sum::<usize>();
            for &k in order.iter().cycle().take(short) {
                c[k] += 1;
            }
            c
        }
    }
}

/// Uniform random centre for a sphere of radius `r` wholly inside the region, if it fits.
fn sample(region: &Region, r: Real, rng: &mut ChaCha8Rng) -> Option<Vec3> {
    let mut uni = |lo: Real, hi: Real| (lo <= hi).then(|| lo + (hi - lo) * rng.random::<Real>());
    match *region {
        Region::Box(b) => Some(Vec3::new(
            uni(b.lo.x + r, b.hi.x - r)?,
            uni(b.lo.y + r, b.hi.y - r)?,
            uni(b.lo.z + r, b.hi.z - r)?,
        )),
        Region::Cylinder {
            axis,
            center,
            radius,
            lo,
            hi,
        } => {
            let s = uni(lo + r, hi - r)?;
            let rr = radius - r;
            if rr < 0.0 {
                return None;
            }
            let rho = rr * uni(0.0, 1.0)?.sqrt();
            let phi = uni(0.0, std::f64::consts::TAU)?;
            let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
            let mut x = center;
            x[axis] = s;
            x[a] += rho * phi.cos();
            x[b] += rho * phi.sin();
            Some(x)
        }
        Region::Point(p) => Some(p),
    }
}

/// Whether a sphere of radius `r` centred at `x` lies wholly inside the region.
fn inside(region: &Region, x: Vec3, r: Real) -> bool {
    match *region {
        Region::Box(b) => (0..3).all(|a| x[a] - r >= b.lo[a] && x[a] + r <= b.hi[a]),
        Region::Cylinder {
            axis,
            center,
            radius,
            lo,
            hi,
        } => {
            let mut rho = x - center;
            rho[axis] = 0.0;
            x[axis] - r >= lo && x[axis] + r <= hi && rho.norm() + r <= radius
        }
        Region::Point(_) => true,
    }
}

/// Uniformly random rotation on SO(3): Shoemake, "Uniform random rotations", Graphics
/// Gems III (1992), from three uniform numbers.
fn random_rotation(rng: &mut ChaCha8Rng) -> Quat {
    use std::f64::consts::TAU;
    let (u1, u2, u3): (Real, Real, Real) = (rng.random(), rng.random(), rng.random());
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    let q = nalgebra::Quaternion::new(
        b * (TAU * u3).cos(),
        a * (TAU * u2).sin(),
        a * (TAU * u2).cos(),
        b * (TAU * u3).sin(),
    );
    Quat::new_normalize(q)
}

/// The spheres of template `t` with its centre (of mass) at `x`, orientation `q`: member
/// positions and radii (one sphere for a sphere template).
pub fn spheres_of(scene: &Scene, t: TemplateId, x: Vec3, q: &Quat) -> Vec<(Vec3, Real)> {
    let tpl = &scene.templates[t as usize];
    match &tpl.clump {
        None => vec![(x, tpl.radius)],
        Some(c) => c
            .members
            .iter()
            .map(|m| (x + q * m.pos, m.radius))
            .collect(),
    }
}

/// Everything that fit, and the number requested.
pub(crate) fn place_partial(
    scene: &Scene,
    index: usize,
    existing_x: &[Vec3],
    existing_r: &[Real],
) -> (Vec<(TemplateId, Vec3)>, usize) {
    let (p, n) = place_oriented(scene, index, existing_x, existing_r);
    (p.into_iter().map(|(t, x, _)| (t, x)).collect(), n)
}

/// Everything that fit (template, centre of mass, orientation), and the number requested.
/// Sphere templates get the identity orientation and draw no extra random numbers, so
/// sphere-only scenes place exactly as before clumps existed. A clump inserted `at` a
/// point keeps its principal axes along x, y, z (x: smallest moment).
pub fn place_oriented(
    scene: &Scene,
    index: usize,
    existing_x: &[Vec3],
    existing_r: &[Real],
) -> (Vec<(TemplateId, Vec3, Quat)>, usize) {
    let ins = &scene.inserts[index];
    let mut rng =
        ChaCha8Rng::seed_from_u64(scene.seed ^ (index as u64 + 1).wrapping_mul(0x9E3779B97F4A7C15));
    let mut order: Vec<TemplateId> = Vec::new();
    for (&(t, _), c) in ins.mix.iter().zip(counts(scene, index)) {
        order.extend(std::iter::repeat_n(t, c));
    }
    // Fisher-Yates, so that sizes are mixed through the region.
    for i in (1..order.len()).rev() {
        order.swap(i, rng.random_range(0..=i));
    }
    let requested = order.len();
    let tpl = |t: TemplateId| &scene.templates[t as usize];
    // Largest sphere that is placed (a member for clumps).
    let sphere_r = |t: TemplateId| match &tpl(t).clump {
        None => tpl(t).radius,
        Some(c) => c.members.iter().map(|m| m.radius).fold(0.0, Real::max),
    };
    let r_new = ins
        .mix
        .iter()
        .map(|&(t, _)| sphere_r(t))
        .fold(0.0, Real::max);
    let r_all = existing_r.iter().copied().fold(r_new, Real::max);
    // Any overlapping pair is closer than r_new + r_all: a 27-cell neighbourhood suffices.
    let cell = (r_new + r_all).max(Real::MIN_POSITIVE);
    let key = |x: Vec3| [0, 1, 2].map(|a| (x[a] / cell).floor() as i64);
    let mut grid: HashMap<[i64; 3], Vec<(Vec3, Real)>> = HashMap::new();
    for (&x, &r) in existing_x.iter().zip(existing_r) {
        grid.entry(key(x)).or_default().push((x, r));
    }
    // Along periodic axes centres are wrapped into the domain, and a candidate within
    // `cell` of a boundary is also checked as its image beyond the opposite one.
    let per = Periodic::new(scene);
    let images = |x: Vec3| {
        let mut out = [x; 8];
        let mut n = 1;
        for a in (0..3).filter(|&a| per.axes[a]) {
            let s = if x[a] < per.lo[a] + cell {
                per.len[a]
            } else if x[a] >= per.hi[a] - cell {
                -per.len[a]
            } else {
                continue;
            };
            for k in 0..n {
                out[n + k] = out[k];
                out[n + k][a] += s;
            }
            n *= 2;
        }
        (out, n)
    };
    // Whether a sphere (wrapped centre `x`) overlaps none in the grid, images included.
    let free = |grid: &HashMap<[i64; 3], Vec<(Vec3, Real)>>, x: Vec3, r: Real| {
        let (xs, nx) = images(x);
        for &x in &xs[..nx] {
            let k = key(x);
            for dz in -1..=1 {
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let Some(cell) = grid.get(&[k[0] + dx, k[1] + dy, k[2] + dz]) else {
                            continue;
                        };
                        if cell
                            .iter()
                            .any(|&(y, ry)| (x - y).norm_squared() < (r + ry) * (r + ry))
                        {
                            return false;
                        }
                    }
                }
            }
        }
        true
    };
    let mut placed = Vec::with_capacity(requested);
    let mut spheres = Vec::new();
    'particles: for &t in &order {
        let clump = tpl(t).clump.as_deref();
        // A clump's centre may come as close to the boundary as its smallest member.
        let r = clump.map_or(tpl(t).radius, |c| {
            c.members
                .iter()
                .map(|m| m.radius)
                .fold(Real::INFINITY, Real::min)
        });
        for _ in 0..ATTEMPTS {
            let Some(mut x) = sample(&ins.region, r, &mut rng) else {
                break 'particles;
            };
            let Some(c) = clump else {
                per.wrap(&mut x);
                if free(&grid, x, r) {
                    grid.entry(key(x)).or_default().push((x, r));
                    placed.push((t, x, Quat::identity()));
                    continue 'particles;
                }
                continue;
            };
            let q = match ins.region {
                Region::Point(_) => Quat::identity(),
                _ => random_rotation(&mut rng),
            };
            spheres.clear();
            spheres.extend(c.members.iter().map(|m| (x + q * m.pos, m.radius)));
            if !spheres.iter().all(|&(y, ry)| inside(&ins.region, y, ry)) {
                continue;
            }
            for s in spheres.iter_mut() {
                per.wrap(&mut s.0);
            }
            if spheres.iter().all(|&(y, ry)| free(&grid, y, ry)) {
                for &(y, ry) in &spheres {
                    grid.entry(key(y)).or_default().push((y, ry));
                }
                placed.push((t, x, q));
                continue 'particles;
            }
        }
        break;
    }
    (placed, requested)
}
