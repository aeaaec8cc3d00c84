//! Wall geometry (plane, finite cylinder, closed box) as facets with a signed distance and
//! a normal towards the particle side, triangle meshes through their [`MeshGrid`], all
//! moved by the wall's motion laws; the particle-wall contact; mesh contact history.

use super::contact::law;
use super::lanes::F4;
use super::mesh::{MeshContact, MeshGrid};
use crate::math::{Lane, Real, Vec3};
use crate::scene::clump::Mat3;
use crate::scene::motion::Pose;
use crate::scene::plan::Plan;
use crate::scene::{PairParams, TemplateId, WallShape};
use std::cell::RefCell;
use std::sync::Arc;

/// Mesh contacts per particle whose tangential history is kept (a sphere on a screen
/// crossing touches about four wire faces; further contacts start from zero each step).
pub const MESH_SLOTS: usize = 8;
/// A contact whose feature key changed inherits the history of a vanished contact of the
/// same mesh whose normal is within this angle (cos 30 deg): rolling across a facet edge
/// of a faceted drum keeps its tangential spring.
const HANDOVER_COS: Real = 0.866;

/// Tangential history of one sphere-mesh contact: (wall, feature key) identify it.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MeshSlot {
    pub wall: u32,
    pub key: u64,
    pub normal: Vec3,
    pub xi: Vec3,
}

impl MeshSlot {
    pub const EMPTY: MeshSlot = MeshSlot {
        wall: u32::MAX,
        key: 0,
        normal: Vec3::new(0.0, 0.0, 0.0),
        xi: Vec3::new(0.0, 0.0, 0.0),
    };
}

/// Query buffers of the mesh pass: one mesh's contacts, all contacts with their wall.
#[derive(Default)]
struct Scratch {
    one: Vec<MeshContact>,
    all: Vec<(u32, MeshContact)>,
}

thread_local! {
    /// Per thread, so the pass allocates nothing once the buffers have grown.
    static SCRATCH: RefCell<Scratch> = RefCell::default();
}

/// A wall prepared for the engine: unit normals, its current pose, and the first slot of
/// its facets in the per-particle wall-history row.
#[derive(Clone, Debug)]
pub struct WallGeom {
    /// Geometry at the current pose.
    shape: Geom,
    /// Geometry as the deck placed it (the pose's reference).
    base: Geom,
    /// Has motion laws: its pose is re-evaluated every step. Static walls skip all of it.
    pub moving: bool,
    pose: Pose,
    /// Mesh walls: the triangles binned once in the deck pose, queried through the
    /// inverse of the current pose `x = rot x_deck + trans`.
    mesh: Option<Arc<MeshGrid>>,
    rot: Mat3,
    trans: Vec3,
    pub facet0: usize,
    /// Removed by a `remove` stage: no longer touched.
    pub removed: bool,
}

/// Facet `k` of wall `wall`, at wall-history slot `slot` of a particle's row; a plane's
/// point and normal (a box's facets are planes), or a cylinder's centre, unit axis and
/// radius, at the wall's current pose.
#[derive(Clone, Copy, Debug)]
pub struct FacetRef {
    pub wall: usize,
    pub k: usize,
    pub slot: usize,
    pub plane: Option<(Vec3, Vec3)>,
    pub cyl: Option<(Vec3, Vec3, Real)>,
}

/// The facets as blocks of particles are tested against them, four particles at a time,
/// when every live facet is a plane or a cylinder: the facet loop then runs only for
/// particles near a wall or touching one the step before (whose histories may need
/// clearing). A plane's distances are `facet_of`'s, operation for operation (for planes
/// along an axis, to the bit for a finite position: see `axis`). A cylinder's test is
/// looser: a particle is far from it only where its distance from the axis is outside
/// R -+ r by a relative [`CYL_MARGIN`] of the squares, far more than the rounding of either
/// computation, so a skipped facet is always one the loop finds untouched (beyond the
/// extent the rim is no nearer than R -+ r). `demdeck check` states the same rule
/// (scene/build.rs).
#[derive(Clone, Default)]
pub struct WallLanes {
    all_lanes: bool,
    /// The CPU has AVX2 (checked at `fill`).
    avx2: bool,
    /// Point and unit normal of each plane, by axis, each value in all four lanes.
    planes: Vec<[F4; 6]>,
    /// Centre and unit axis, by axis, and radius of each cylinder, in all four lanes.
    cyls: Vec<[F4; 7]>,
    /// The planes whose normal is an axis, +e_a or -e_a (the box walls of most decks), as
    /// bounds along a in all four lanes (`None` for an axis without such planes): the
    /// greatest point of the +e_a planes (-infinity if none) and the least of the -e_a
    /// planes (+infinity if none). Such a plane's distance (x - p) . n is +-(x_a - p_a) to
    /// the bit for a finite x (the other two terms are exact zeros), and rounding is
    /// monotone, so the nearest of planes along one normal is the one bound's: one
    /// subtraction per side instead of eight operations per plane.
    axis: [Option<[F4; 2]>; 3],
}

/// Particles per [`WallLanes::near_block`]: one bit each.
pub const NEAR_BLOCK: usize = 64;

/// The radii of a block of particles: one for all, or one each.
#[derive(Clone, Copy)]
pub enum Reach<'a> {
    One(Real),
    Each(&'a [Real]),
}

impl Reach<'_> {
    fn at(&self, k: usize) -> Real {
        match self {
            Reach::One(r) => *r,
            Reach::Each(r) => r[k],
        }
    }
}

/// The relative margin of the squared bounds of a cylinder's lane test ([`WallLanes`]).
const CYL_MARGIN: Real = 1e-9;

/// Whether a particle at `rel` from a cylinder's centre, of radius `rp`, may be within
/// reach of it (unit axis `a`, radius `big`): in the lanes' operation order, so that the
/// plain and AVX2 tests agree to the bit.
#[inline(always)]
fn cyl_near(rel: [Real; 3], a: [Real; 3], big: Real, rp: Real) -> bool {
    let s = (rel[0] * a[0] + rel[1] * a[1]) + rel[2] * a[2];
    let rho = [0, 1, 2].map(|k| rel[k] - s * a[k]);
    let d2 = (rho[0] * rho[0] + rho[1] * rho[1]) + rho[2] * rho[2];
    let (hi, lo) = (big + rp, big - rp);
    // Comparisons with a NaN are false: near.
    let far =
        d2 >= (hi * hi) * (1.0 + CYL_MARGIN) || (lo > 0.0 && d2 <= (lo * lo) * (1.0 - CYL_MARGIN));
    !far
}

impl WallLanes {
    /// The planes and cylinders of `facets` (none unless all are one or the other).
    pub fn fill(&mut self, facets: &[FacetRef]) {
        self.planes.clear();
        self.cyls.clear();
        self.axis = [None; 3];
        #[cfg(target_arch = "x86_64")]
        {
            self.avx2 = std::arch::is_x86_feature_detected!("avx2");
        }
        // Without facets (no walls, or meshes only) no particle is near one.
        self.all_lanes = (facets.iter()).all(|f| f.plane.is_some() || f.cyl.is_some());
        if !self.all_lanes {
            return;
        }
        let s = F4::splat;
        for (c, a, r) in facets.iter().filter_map(|f| f.cyl) {
            (self.cyls).push([s(c[0]), s(c[1]), s(c[2]), s(a[0]), s(a[1]), s(a[2]), s(r)]);
        }
        for (p, n) in facets.iter().filter_map(|f| f.plane) {
            match (0..3).find(|&a| n[a].abs() == 1.0) {
                Some(a) if n.iter().filter(|&&c| c == 0.0).count() == 2 => {
                    let b = self.axis[a].get_or_insert([s(Real::NEG_INFINITY), s(Real::INFINITY)]);
                    if n[a] > 0.0 {
                        b[0] = s(p[a].max(b[0].0[0]));
                    } else {
                        b[1] = s(p[a].min(b[1].0[0]));
                    }
                }
                _ => (self.planes).push([s(p[0]), s(p[1]), s(p[2]), s(n[0]), s(n[1]), s(n[2])]),
            }
        }
    }

    /// Bit k: whether a facet may be within `r.at(k)` of `x[k]` (at most [`NEAR_BLOCK`]
    /// particles): every bit when the lanes are not in use, else whether some plane's
    /// distance is below the radius (or not a number), as the loop tests it, or a cylinder
    /// may be within reach ([`cyl_near`]).
    pub fn near_block(&self, x: &[Vec3], r: Reach) -> u64 {
        debug_assert!(x.len() <= NEAR_BLOCK);
        if !self.all_lanes {
            return u64::MAX;
        }
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU has AVX2.
            return unsafe { self.near_block_avx2(x, r) };
        }
        self.near_from(x, r, 0)
    }

    /// The bits of particles `k0..` one at a time.
    fn near_from(&self, x: &[Vec3], r: Reach, k0: usize) -> u64 {
        // Near unless the distance is at least r (one that is not a number is near).
        let within = |d: Real, k: usize| d < r.at(k) || d.is_nan();
        (k0..x.len()).fold(0, |bits, k| {
            let near = self.planes.iter().any(|g| {
                let rel = |a: usize| (x[k][a] - g[a].0[0]) * g[3 + a].0[0];
                within((rel(0) + rel(1)) + rel(2), k)
            }) || (0..3).any(|a| {
                (self.axis[a]).is_some_and(|[lo, hi]| {
                    within(x[k][a] - lo.0[0], k) || within(hi.0[0] - x[k][a], k)
                })
            }) || self.cyls.iter().any(|g| {
                let rel = [0, 1, 2].map(|a| x[k][a] - g[a].0[0]);
                cyl_near(rel, [3, 4, 5].map(|a| g[a].0[0]), g[6].0[0], r.at(k))
            });
            bits | (near as u64) << k
        })
    }

    /// Four particles per register, their coordinates by axis, against each plane in turn.
    /// (One particle against four planes at a time waited on each particle's chain of
    /// operations and its branch: a fifth of the plate's time.)
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn near_block_avx2(&self, x: &[Vec3], r: Reach) -> u64 {
        use std::arch::x86_64::*;
        // SAFETY: four doubles.
        let load = |f: &F4| unsafe { _mm256_loadu_pd(f.0.as_ptr()) };
        let mut bits = 0;
        let mut k = 0;
        while k + 4 <= x.len() {
            // SAFETY: particles k..k + 4 are twelve consecutive doubles (Vec3 is [f64; 3]).
            let (a, b, c) = unsafe {
                let p = x[k..k + 4].as_ptr() as *const Real;
                let l = |o: usize| _mm256_loadu_pd(p.add(o));
                (l(0), l(4), l(8))
            };
            // a = x0 y0 z0 x1, b = y1 z1 x2 y2, c = z2 x3 y3 z3 into columns by axis.
            let lo = _mm256_blend_pd::<0b1100>(a, b); // x0 y0 x2 y2
            let hi = _mm256_blend_pd::<0b1100>(b, c); // y1 z1 y3 z3
            let mid = _mm256_permute2f128_pd::<0x21>(a, c); // z0 x1 z2 x3
            let xs = [
                _mm256_shuffle_pd::<0b1010>(lo, mid),
                _mm256_shuffle_pd::<0b0101>(lo, hi),
                _mm256_shuffle_pd::<0b1010>(mid, hi),
            ];
            let rb = match r {
                Reach::One(r) => _mm256_set1_pd(r),
                // SAFETY: radii k..k + 4 exist with the particles.
                Reach::Each(r) => unsafe { _mm256_loadu_pd(r[k..k + 4].as_ptr()) },
            };
            let mut near = _mm256_setzero_pd();
            for g in &self.planes {
                let rel =
                    |a: usize| _mm256_mul_pd(_mm256_sub_pd(xs[a], load(&g[a])), load(&g[3 + a]));
                let d = _mm256_add_pd(_mm256_add_pd(rel(0), rel(1)), rel(2));
                near = _mm256_or_pd(near, _mm256_cmp_pd::<_CMP_NGE_UQ>(d, rb));
            }
            for (a, b) in self.axis.iter().enumerate() {
                if let Some([lo, hi]) = b {
                    for d in [
                        _mm256_sub_pd(xs[a], load(lo)),
                        _mm256_sub_pd(load(hi), xs[a]),
                    ] {
                        near = _mm256_or_pd(near, _mm256_cmp_pd::<_CMP_NGE_UQ>(d, rb));
                    }
                }
            }
            // `cyl_near`, operation for operation.
            let (mul, add, sub) = (_mm256_mul_pd, _mm256_add_pd, _mm256_sub_pd);
            for g in &self.cyls {
                let rel = [0, 1, 2].map(|a| sub(xs[a], load(&g[a])));
                let ax = [3, 4, 5].map(|a| load(&g[a]));
                let s = add(
                    add(mul(rel[0], ax[0]), mul(rel[1], ax[1])),
                    mul(rel[2], ax[2]),
                );
                let rho = [0, 1, 2].map(|a| sub(rel[a], mul(s, ax[a])));
                let d2 = add(
                    add(mul(rho[0], rho[0]), mul(rho[1], rho[1])),
                    mul(rho[2], rho[2]),
                );
                let big = load(&g[6]);
                let (hi, lo) = (add(big, rb), sub(big, rb));
                let hi2 = mul(mul(hi, hi), _mm256_set1_pd(1.0 + CYL_MARGIN));
                let lo2 = mul(mul(lo, lo), _mm256_set1_pd(1.0 - CYL_MARGIN));
                let far = _mm256_or_pd(
                    _mm256_cmp_pd::<_CMP_GE_OQ>(d2, hi2),
                    _mm256_and_pd(
                        _mm256_cmp_pd::<_CMP_GT_OQ>(lo, _mm256_setzero_pd()),
                        _mm256_cmp_pd::<_CMP_LE_OQ>(d2, lo2),
                    ),
                );
                near = _mm256_or_pd(
                    near,
                    _mm256_andnot_pd(far, _mm256_castsi256_pd(_mm256_set1_epi64x(-1))),
                );
            }
            bits |= (_mm256_movemask_pd(near) as u64) << k;
            k += 4;
        }
        bits | self.near_from(x, r, k)
    }
}

// A scene has a handful of walls: size per wall does not matter, one indirection less does.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
enum Geom {
    Plane {
        p: Vec3,
        n: Vec3,
    },
    /// Axis through `c` along the unit `a` (any direction: a rotation about another axis
    /// turns it); `lo..hi` is the extent along `a` measured from `c`.
    /// Finite cylindrical shell: centre, unit axis, radius, extent along the axis.
    Cyl {
        c: Vec3,
        a: Vec3,
        r: Real,
        lo: Real,
        hi: Real,
    },
    /// Six inward planes (point, normal); a dot product each avoids per-axis indexing.
    Box([(Vec3, Vec3); 6]),
    /// A triangle mesh: no facets, its contacts come from [`WallGeom::mesh_contacts`].
    Mesh,
}

impl Geom {
    /// This geometry carried by `pose` (points moved, directions rotated).
    fn moved(&self, pose: &Pose) -> Geom {
        match *self {
            Geom::Plane { p, n } => Geom::Plane {
                p: pose.apply(p),
                n: pose.rotate(n),
            },
            Geom::Cyl { c, a, r, lo, hi } => Geom::Cyl {
                c: pose.apply(c),
                a: pose.rotate(a),
                r,
                lo,
                hi,
            },
            Geom::Box(ref planes) => {
                Geom::Box(planes.map(|(p, n)| (pose.apply(p), pose.rotate(n))))
            }
            Geom::Mesh => Geom::Mesh,
        }
    }
}

impl WallGeom {
    /// `cell`: the mesh grid's cell size (at least the largest diameter plus the skin).
    pub fn new(shape: &WallShape, moving: bool, facet0: usize, cell: Real) -> Self {
        let mut mesh = None;
        let base = match *shape {
            WallShape::Plane { point, normal } => Geom::Plane {
                p: point,
                n: normal.normalize(),
            },
            WallShape::Cylinder {
                axis,
                center,
                radius,
                lo,
                hi,
                ..
            } => {
                let mut c = center;
                c[axis] = 0.0;
                let mut a = Vec3::zeros();
                a[axis] = 1.0;
                Geom::Cyl {
                    c,
                    a,
                    r: radius,
                    lo,
                    hi,
                }
            }
            WallShape::Box(b) => Geom::Box(std::array::from_fn(|k| {
                let mut n = Vec3::zeros();
                n[k / 2] = if k % 2 == 0 { 1.0 } else { -1.0 };
                (if k % 2 == 0 { b.lo } else { b.hi }, n)
            })),
            WallShape::Mesh { mesh: ref m, .. } => {
                mesh = Some(Arc::new(MeshGrid::new(m, cell)));
                Geom::Mesh
            }
        };
        WallGeom {
            shape: base.clone(),
            base,
            moving,
            pose: Pose::REST,
            mesh,
            rot: Mat3::identity(),
            trans: Vec3::zeros(),
            facet0,
            removed: false,
        }
    }

    /// The pose of the last [`WallGeom::set_pose`] (saved in checkpoints).
    pub fn pose(&self) -> Pose {
        self.pose
    }

    /// Move the wall to `pose` (its pose at the time the forces are evaluated).
    pub fn set_pose(&mut self, pose: Pose) {
        self.shape = self.base.moved(&pose);
        self.rot = *pose.rotation.matrix();
        self.trans = pose.apply(Vec3::zeros());
        self.pose = pose;
    }

    /// The facets of the live walls in wall order, into `out`: what a force pass visits
    /// for every particle. A plane carries its geometry, so that the per-particle loop reads
    /// one small record instead of the wall and its shape.
    pub fn facets(walls: &[WallGeom], out: &mut Vec<FacetRef>) {
        out.clear();
        for (w, wall) in walls.iter().enumerate().filter(|(_, w)| !w.removed) {
            out.extend((0..wall.n_facets()).map(|k| {
                let (plane, cyl) = match wall.shape {
                    Geom::Plane { p, n } => (Some((p, n)), None),
                    Geom::Box(ref planes) => (Some(planes[k]), None),
                    Geom::Cyl { c, a, r, .. } => (None, Some((c, a, r))),
                    Geom::Mesh => (None, None),
                };
                FacetRef {
                    wall: w,
                    k,
                    slot: wall.facet0 + k,
                    plane,
                    cyl,
                }
            }));
        }
    }

    /// Signed distance and normal of `f`'s facet (see [`WallGeom::facet`]).
    #[inline(always)]
    pub fn facet_of(&self, f: &FacetRef, x: Vec3) -> (Real, Vec3) {
        match f.plane {
            // The same arithmetic as `facet` (a plane's, a box facet's).
            Some((p, n)) => ((x - p).dot(&n), n),
            None => self.facet(f.k, x),
        }
    }

    pub fn n_facets(&self) -> usize {
        match self.shape {
            Geom::Box { .. } => 6,
            Geom::Mesh => 0,
            _ => 1,
        }
    }

    pub fn is_mesh(&self) -> bool {
        self.mesh.is_some()
    }

    /// Contacts of the sphere (`x`, `r`) with a mesh wall at its current pose, one per
    /// touching region (see `mesh`), into `out`. Nothing for other walls.
    pub fn mesh_contacts(&self, x: Vec3, r: Real, out: &mut Vec<MeshContact>) {
        out.clear();
        match &self.mesh {
            Some(g) if self.moving => g.contacts_posed(&self.rot, self.trans, x, r, out),
            Some(g) => g.contacts(x, r, out),
            None => {}
        }
    }

    /// Signed distance from the centre `x` to facet `k` and the unit normal pointing from
    /// the wall to the particle side; `INFINITY` where the facet cannot be touched.
    #[inline(always)]
    pub fn facet(&self, k: usize, x: Vec3) -> (Real, Vec3) {
        match self.shape {
            Geom::Plane { p, n } => ((x - p).dot(&n), n),
            Geom::Cyl { c, a, r, lo, hi } => {
                let rel = x - c;
                let s = rel.dot(&a);
                let rho = rel - s * a;
                let d = rho.norm();
                if d == 0.0 {
                    // On the axis: no defined normal; only an absurdly large sphere inside
                    // a thinner cylinder could touch here.
                    return (Real::INFINITY, Vec3::zeros());
                }
                let u = rho / d;
                if s < lo || s > hi {
                    // Beyond the extent the nearest wall point is on the rim circle: an edge,
                    // touched from any direction (a particle passing over the rim of a ring
                    // meets it smoothly instead of finding itself deep inside the shell).
                    let rim = c + s.clamp(lo, hi) * a + r * u;
                    let g = x - rim;
                    let dist = g.norm();
                    return if dist > 0.0 {
                        (dist, g / dist)
                    } else {
                        (Real::INFINITY, Vec3::zeros())
                    };
                }
                // The shell is two-sided, like a mesh: a particle that got over the rim to
                // the other side touches that side.
                let gap = d - r;
                if gap >= 0.0 { (gap, u) } else { (-gap, -u) }
            }
            Geom::Box(ref planes) => {
                let (p, n) = planes[k];
                ((x - p).dot(&n), n)
            }
            Geom::Mesh => (Real::INFINITY, Vec3::zeros()),
        }
    }

    /// Velocity of the wall's material point at `point` (zero for a static wall).
    #[inline(always)]
    pub fn velocity_at(&self, point: Vec3) -> Vec3 {
        if self.moving {
            self.pose.velocity_at(point)
        } else {
            Vec3::zeros()
        }
    }

    /// Angular velocity of the wall, rad/s.
    #[inline(always)]
    pub fn omega(&self) -> Vec3 {
        self.pose.omega
    }
}

/// One particle against one wall facet at signed distance `d < r` with normal `n`.
/// Returns the force and torque on the particle. The lever arm runs from the centre to the
/// wall surface point (length r - delta), where the wall's own velocity is taken.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn wall_contact<const TANG: bool, const ROLL: bool>(
    p: &PairParams,
    wall: &WallGeom,
    (d, n): (Real, Vec3),
    (x, v, w, r, inv_i): (Vec3, Vec3, Vec3, Real, Real),
    hist: &mut Vec3,
    hist_dt: Real,
    dt: Real,
) -> (Vec3, Vec3) {
    let delta = r - d;
    let point = x - d * n;
    // Lever arm to the middle of the overlap, r - delta/2, as for a pair (the pair formula
    // as one sphere grows into a wall) and as LIGGGHTS does: oblique impacts and rolling
    // then match LIGGGHTS to round-off (validation/cases/oblique, rolling).
    let arm = r - 0.5 * delta;
    let v_rel = v - arm * w.cross(&n) - wall.velocity_at(point);
    let w_rel = if ROLL && !p.rolling_wall_own {
        w - wall.omega()
    } else {
        w
    };
    let o = law::<TANG, ROLL>(p, delta, n, v_rel, w_rel, inv_i, hist, hist_dt, dt);
    (o.f, -arm * n.cross(&o.ft) + o.m_roll)
}

/// The mesh-wall contacts of one particle (template `t`, centre `x`, radius `r`), each
/// with its tangential history: `each(wall, params, contact, xi)` evaluates one. `row` is
/// the particle's [`MESH_SLOTS`] history slots (filled from the front). A contact takes
/// the history of the same (wall, feature key) from the last step; a new key takes over a
/// vanished contact of the same wall with a normal within 30 deg (the key changes where a
/// contact moves onto a non-coplanar neighbour), else starts from zero.
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn mesh_pass(
    walls: &[WallGeom],
    plan: &Plan,
    t: TemplateId,
    x: Vec3,
    r: Real,
    row: &mut [MeshSlot],
    mut each: impl FnMut(usize, &PairParams, &WallGeom, &MeshContact, &mut Vec3),
) {
    SCRATCH.with_borrow_mut(|Scratch { one, all }| {
        all.clear();
        for (wi, wall) in walls.iter().enumerate() {
            if !wall.is_mesh() || wall.removed || plan.wall(t, wi).is_none() {
                continue;
            }
            wall.mesh_contacts(x, r, one);
            all.extend(one.iter().map(|c| (wi as u32, *c)));
        }
        if all.is_empty() && row[0].wall == u32::MAX {
            return;
        }
        let old: [MeshSlot; MESH_SLOTS] = std::array::from_fn(|k| row[k]);
        let mut used = [false; MESH_SLOTS];
        let mut from = [usize::MAX; MESH_SLOTS];
        let n = all.len().min(MESH_SLOTS);
        for (ci, (w, c)) in all[..n].iter().enumerate() {
            if let Some(k) = (0..MESH_SLOTS).find(|&k| old[k].wall == *w && old[k].key == c.key) {
                from[ci] = k;
                used[k] = true;
            }
        }
        for (ci, (w, c)) in all[..n].iter().enumerate() {
            if from[ci] != usize::MAX {
                continue;
            }
            let best = (0..MESH_SLOTS)
                .filter(|&k| !used[k] && old[k].wall == *w)
                .map(|k| (k, old[k].normal.dot(&c.normal)))
                .filter(|&(_, cos)| cos > HANDOVER_COS)
                .max_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((k, _)) = best {
                from[ci] = k;
                used[k] = true;
            }
        }
        for (ci, (w, c)) in all.iter().enumerate() {
            let wi = *w as usize;
            let mut xi = match from.get(ci) {
                Some(&k) if k != usize::MAX => old[k].xi,
                _ => Vec3::zeros(),
            };
            // Looked up non-None when the contacts were gathered.
            if let Some(p) = plan.wall(t, wi) {
                each(wi, p, &walls[wi], c, &mut xi);
            }
            if ci < MESH_SLOTS {
                row[ci] = MeshSlot {
                    wall: *w,
                    key: c.key,
                    normal: c.normal,
                    xi,
                };
            }
        }
        for slot in &mut row[n..] {
            *slot = MeshSlot::EMPTY;
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vec3;
    use crate::scene::motion::{Motion, MotionKind, pose};

    /// The block test finds a particle near a wall exactly when the facet loop's own
    /// distances would: nine planes, four along axes, points on either side and close to
    /// the reach, blocks of four and with a tail, one radius for all or one each.
    #[test]
    fn plane_lanes_are_near_exactly_when_a_facet_distance_is_below_the_radius() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut r3 = |s: Real| Vec3::from_fn(|_, _| s * (rng.random::<Real>() - 0.5));
        // Five planes at random and four along axes (the lanes' bounds): +z, -x and twice -y.
        let axes = [
            vec3(0.0, 0.0, 1.0),
            vec3(-1.0, 0.0, 0.0),
            vec3(0.0, -1.0, 0.0),
        ];
        let walls: Vec<WallGeom> = (0..9)
            .map(|k| {
                let shape = WallShape::Plane {
                    point: r3(0.02),
                    normal: if k < 5 { r3(1.0) } else { axes[(k - 5).min(2)] },
                };
                WallGeom::new(&shape, false, k, 0.01)
            })
            .collect();
        let mut facets = vec![];
        WallGeom::facets(&walls, &mut facets);
        let mut lanes = WallLanes::default();
        lanes.fill(&facets);
        let axes = lanes.axis.iter().filter(|b| b.is_some()).count();
        assert_eq!((lanes.planes.len(), axes), (5, 3));
        let (w, fs) = (&walls, &facets);
        let dist = |x: Vec3| fs.iter().map(move |f| w[f.wall].facet_of(f, x).0);
        // The loop skips a facet at `d >= r`.
        let loop_near = |x: Vec3, r: Real| dist(x).any(|d| d < r || d.is_nan());
        let (mut near, mut tested) = (0, 0);
        for len in [NEAR_BLOCK, 7].repeat(200) {
            let x: Vec<Vec3> = (0..len).map(|_| r3(0.05)).collect();
            // Reach just at each particle's nearest distance: above, below and equal to it.
            let r: Vec<Real> = (x.iter().enumerate())
                .map(|(k, &x)| {
                    let dmin = dist(x).fold(Real::INFINITY, Real::min);
                    dmin * [1.0, 1.0 + 1e-15, 1.0 - 1e-15, 0.5][k % 4]
                })
                .collect();
            for reach in [Reach::One(0.004), Reach::Each(&r)] {
                let expected =
                    (0..len).fold(0, |b, k| b | (loop_near(x[k], reach.at(k)) as u64) << k);
                assert_eq!(lanes.near_block(&x, reach), expected, "x {x:?}");
                // The plain test, which machines without AVX2 run.
                assert_eq!(lanes.near_from(&x, reach, 0), expected, "plain: x {x:?}");
                near += expected.count_ones();
                tested += len as u32;
            }
        }
        assert!(
            near > tested / 10 && near < tested * 9 / 10,
            "{near} of {tested} near"
        );
        // A facet neither a plane nor a cylinder: every particle goes through the loop.
        facets[2].plane = None;
        lanes.fill(&facets);
        assert_eq!(
            lanes.near_block(&[Vec3::repeat(1e9)], Reach::One(0.001)),
            u64::MAX
        );
    }

    /// With cylinders, a block's bit is clear only where the facet loop finds every facet
    /// untouched, and clear wherever a particle is clearly away from all of them (its
    /// distance from each axis outside R -+ r by a millionth): cylinders along x, y, z and
    /// one turned, short ones (particles beyond the extent), a thin one (r > R), a floor,
    /// points on an axis and not a number; the plain and AVX2 tests agree to the bit.
    #[test]
    fn cylinder_lanes_skip_only_facets_the_loop_finds_untouched() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let cyl = |axis, center, radius, lo, hi| WallShape::Cylinder {
            axis,
            center,
            radius,
            lo,
            hi,
            side: crate::scene::Side::Inside,
        };
        let mut turned = WallGeom::new(
            &cyl(1, vec3(0.01, 0.0, 0.02), 0.03, -0.1, 0.1),
            true,
            3,
            0.01,
        );
        turned.set_pose(Pose {
            rotation: nalgebra::Rotation3::from_euler_angles(0.3, -0.5, 0.2),
            ..Pose::REST
        });
        let floor = WallShape::Plane {
            point: vec3(0.0, 0.0, -0.04),
            normal: vec3(0.0, 0.0, 1.0),
        };
        let walls = vec![
            WallGeom::new(&cyl(2, Vec3::zeros(), 0.04, -0.05, 0.05), false, 0, 0.01),
            WallGeom::new(
                &cyl(0, vec3(0.0, 0.01, -0.01), 0.025, -0.01, 0.02),
                false,
                1,
                0.01,
            ),
            WallGeom::new(
                &cyl(1, vec3(0.005, 0.0, 0.0), 0.002, -0.05, 0.05),
                false,
                2,
                0.01,
            ),
            turned,
            WallGeom::new(&floor, false, 4, 0.01),
        ];
        let mut facets = vec![];
        WallGeom::facets(&walls, &mut facets);
        let mut lanes = WallLanes::default();
        lanes.fill(&facets);
        assert_eq!(lanes.cyls.len(), 4);
        let (w, fs) = (&walls, &facets);
        let loop_far = |x: Vec3, r: Real| fs.iter().all(|f| w[f.wall].facet_of(f, x).0 >= r);
        // Clearly away: each plane at r or more, each axis outside R -+ r by a millionth.
        let clear = |x: Vec3, r: Real| {
            fs.iter().all(|f| match f.cyl {
                Some((c, a, big)) => {
                    let rel = x - c;
                    let rho = (rel - rel.dot(&a) * a).norm();
                    rho > (big + r) * (1.0 + 1e-6) || rho < (big - r) * (1.0 - 1e-6)
                }
                None => w[f.wall].facet_of(f, x).0 >= r,
            })
        };
        let (mut skipped, mut clear_count) = (0, 0);
        for round in 0..400 {
            let len = if round % 2 == 0 { NEAR_BLOCK } else { 7 };
            let mut x: Vec<Vec3> = (0..len)
                .map(|_| Vec3::from_fn(|_, _| 0.12 * (rng.random::<Real>() - 0.5)))
                .collect();
            let r: Vec<Real> = (0..len)
                .map(|_| 0.001 + 0.006 * rng.random::<Real>())
                .collect();
            if round % 5 == 0 {
                x[0] = vec3(0.0, 0.0, 0.01);
                x[1] = vec3(Real::NAN, 0.0, 0.0);
            }
            for reach in [Reach::One(0.003), Reach::Each(&r)] {
                let bits = lanes.near_block(&x, reach);
                assert_eq!(lanes.near_from(&x, reach, 0), bits, "plain: x {x:?}");
                for (k, &xk) in x.iter().enumerate() {
                    let near = bits >> k & 1 != 0;
                    let rk = reach.at(k);
                    if !near {
                        assert!(
                            loop_far(xk, rk),
                            "skipped a touching facet at {xk:?}, r {rk}"
                        );
                        skipped += 1;
                    }
                    if clear(xk, rk) {
                        assert!(!near, "near though clearly away at {xk:?}, r {rk}");
                        clear_count += 1;
                    }
                    if xk[0].is_nan() {
                        assert!(near, "not a number is near");
                    }
                }
            }
        }
        assert!(
            skipped > 5000 && clear_count > 5000,
            "{skipped} skipped, {clear_count} clear"
        );
    }

    #[test]
    fn cylinder_turned_about_another_axis_is_the_cylinder_along_the_turned_axis() {
        // A cylinder along y through (0.01, *, 0.02), turned 90 deg about x through the
        // origin (y -> z, z -> -y), lies along z through (0.01, -0.02, *), same extent.
        let cyl = |axis, center, lo, hi| WallShape::Cylinder {
            axis,
            center,
            radius: 0.03,
            lo,
            hi,
            side: crate::scene::Side::Inside,
        };
        let mut turned = WallGeom::new(&cyl(1, vec3(0.01, 0.0, 0.02), 0.1, 0.3), true, 0, 0.01);
        let quarter = Motion {
            name: "turn".into(),
            kind: MotionKind::Rotate {
                axis: vec3(1.0, 0.0, 0.0),
                point: Vec3::zeros(),
                omega: std::f64::consts::FRAC_PI_2,
            },
            start: 0.0,
            stop: 1.0,
        };
        turned.set_pose(pose(&[quarter], 1.0));
        let along_z = WallGeom::new(&cyl(2, vec3(0.01, -0.02, 0.0), 0.1, 0.3), false, 0, 0.01);
        for x in [
            vec3(0.0, 0.0, 0.2),
            vec3(0.03, -0.01, 0.15),
            vec3(-0.01, -0.04, 0.29),
            vec3(0.0, 0.0, -0.2),
        ] {
            let (a, b) = (turned.facet(0, x), along_z.facet(0, x));
            assert!(
                (a.0 - b.0).abs() < 1e-15 && (a.1 - b.1).norm() < 1e-15
                    || a.0 == b.0 && a.0.is_infinite(),
                "at {x:?}: turned {a:?}, along z {b:?}"
            );
        }
        // After the turn the wall rests: no surface velocity.
        assert_eq!(turned.velocity_at(vec3(0.0, 0.0, 0.2)), Vec3::zeros());
    }

    #[test]
    fn mesh_contact_takes_its_own_history_or_a_vanished_one_with_a_close_normal() {
        let square =
            crate::scene::stl::rectangle(Vec3::zeros(), vec3(1.0, 0.0, 0.0), vec3(0.0, 1.0, 0.0));
        let shape = WallShape::Mesh {
            mesh: Arc::new(square),
            file: "square".into(),
        };
        let walls = [WallGeom::new(&shape, false, 0, 0.1)];
        let plan = Plan {
            rolling: false,
            tangential: true,
            clumps: false,
            n_types: 1,
            pair: vec![None],
            uniform_pair: None,
            shared_pair: None,
            uniform_sphere: None,
            n_walls: 1,
            wall: vec![Some(PairParams::default())],
            tn_min: 1.0,
            dt: 1.0,
            notes: Vec::new(),
        };
        let x = vec3(0.3, 0.6, 0.05);
        let mut one = Vec::new();
        walls[0].mesh_contacts(x, 0.1, &mut one);
        assert_eq!(one.len(), 1);
        let key = one[0].key;
        let slot = |key, normal, xi| MeshSlot {
            wall: 0,
            key,
            normal,
            xi,
        };
        let seen = |row: &mut [MeshSlot]| {
            let mut got = Vec::new();
            mesh_pass(&walls, &plan, 0, x, 0.1, row, |_, _, _, _, xi| {
                got.push(*xi)
            });
            got
        };
        let (a, b) = (vec3(1e-6, 0.0, 0.0), vec3(0.0, 2e-6, 0.0));
        // Same key: its own history, even when another slot has a closer normal.
        let mut row = [MeshSlot::EMPTY; MESH_SLOTS];
        row[0] = slot(key + 1, vec3(0.0, 0.0, 1.0), a);
        row[1] = slot(key, vec3(0.0, 0.6, 0.8), b);
        assert_eq!(seen(&mut row), vec![b]);
        assert_eq!((row[0].key, row[0].xi, row[1]), (key, b, MeshSlot::EMPTY));
        // A new key inherits a vanished contact within 30 deg (here 25.8 deg)...
        row[0] = slot(key + 1, vec3(0.0, 0.436, 0.9), a);
        assert_eq!(seen(&mut row), vec![a]);
        // ... but not one beyond it (36.9 deg), nor one of another wall.
        row[0] = slot(key + 1, vec3(0.0, 0.6, 0.8), a);
        assert_eq!(seen(&mut row), vec![Vec3::zeros()]);
        row[0] = MeshSlot {
            wall: 1,
            ..slot(key + 1, vec3(0.0, 0.0, 1.0), a)
        };
        assert_eq!(seen(&mut row), vec![Vec3::zeros()]);
    }
}
