//! Wall geometry (plane, finite cylinder, closed box) as facets with a signed distance and
//! a normal towards the particle side, moved by the wall's motion laws, and the
//! particle-wall contact.

use super::contact::law;
use crate::math::{Real, Vec3};
use crate::scene::motion::Pose;
use crate::scene::{PairParams, Side, WallShape};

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
    pub facet0: usize,
    /// Removed by a `remove` stage: no longer touched.
    pub removed: bool,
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
    Cyl {
        c: Vec3,
        a: Vec3,
        r: Real,
        lo: Real,
        hi: Real,
        inside: bool,
    },
    /// Six inward planes (point, normal); a dot product each avoids per-axis indexing.
    Box([(Vec3, Vec3); 6]),
}

impl Geom {
    /// This geometry carried by `pose` (points moved, directions rotated).
    fn moved(&self, pose: &Pose) -> Geom {
        match *self {
            Geom::Plane { p, n } => Geom::Plane {
                p: pose.apply(p),
                n: pose.rotate(n),
            },
            Geom::Cyl {
                c,
                a,
                r,
                lo,
                hi,
                inside,
            } => Geom::Cyl {
                c: pose.apply(c),
                a: pose.rotate(a),
                r,
                lo,
                hi,
                inside,
            },
            Geom::Box(ref planes) => {
                Geom::Box(planes.map(|(p, n)| (pose.apply(p), pose.rotate(n))))
            }
        }
    }
}

impl WallGeom {
    pub fn new(shape: &WallShape, moving: bool, facet0: usize) -> Self {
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
                side,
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
                    inside: side == Side::Inside,
                }
            }
            WallShape::Box(b) => Geom::Box(std::array::from_fn(|k| {
                let mut n = Vec3::zeros();
                n[k / 2] = if k % 2 == 0 { 1.0 } else { -1.0 };
                (if k % 2 == 0 { b.lo } else { b.hi }, n)
            })),
        };
        WallGeom {
            shape: base.clone(),
            base,
            moving,
            pose: Pose::REST,
            facet0,
            removed: false,
        }
    }

    /// Move the wall to `pose` (its pose at the time the forces are evaluated).
    pub fn set_pose(&mut self, pose: Pose) {
        self.shape = self.base.moved(&pose);
        self.pose = pose;
    }

    pub fn n_facets(&self) -> usize {
        match self.shape {
            Geom::Box { .. } => 6,
            _ => 1,
        }
    }

    /// Signed distance from the centre `x` to facet `k` and the unit normal pointing from
    /// the wall to the particle side; `INFINITY` where the facet cannot be touched.
    #[inline(always)]
    pub fn facet(&self, k: usize, x: Vec3) -> (Real, Vec3) {
        match self.shape {
            Geom::Plane { p, n } => ((x - p).dot(&n), n),
            Geom::Cyl {
                c,
                a,
                r,
                lo,
                hi,
                inside,
            } => {
                let rel = x - c;
                let s = rel.dot(&a);
                if s < lo || s > hi {
                    return (Real::INFINITY, Vec3::zeros());
                }
                let rho = rel - s * a;
                let d = rho.norm();
                if d == 0.0 {
                    // On the axis: no defined normal; only an absurdly large sphere inside
                    // a thinner cylinder could touch here.
                    return (Real::INFINITY, Vec3::zeros());
                }
                let u = rho / d;
                if inside { (r - d, -u) } else { (d - r, u) }
            }
            Geom::Box(ref planes) => {
                let (p, n) = planes[k];
                ((x - p).dot(&n), n)
            }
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
    let v_rel = v - d * w.cross(&n) - wall.velocity_at(point);
    let w_rel = if ROLL { w - wall.omega() } else { w };
    let o = law::<TANG, ROLL>(p, delta, n, v_rel, w_rel, 1.0 / inv_i, hist, hist_dt, dt);
    (o.f, -d * n.cross(&o.ft) + o.m_roll)
}
