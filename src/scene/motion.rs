//! Prescribed wall motion: linear, rotation about an axis, sinusoidal vibration, each with a
//! start and stop time, superposed on one wall. Pure functions of time, shared by the
//! engine (contact velocities) and the measures (where is the plate now?).

use crate::math::{Real, Vec3};
use nalgebra::{Rotation3, Unit};

/// Phase convention of a vibration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WigglePhase {
    /// x = A sin(w t): LIGGGHTS `move/mesh wiggle`; starts at the rest position with full speed.
    Sin,
    /// x = A (1 - cos(w t)): starts at rest (LAMMPS `wall/gran wiggle`, `cwiggle`).
    OneMinusCos,
}

/// One motion law.
#[derive(Clone, Debug, PartialEq)]
pub enum MotionKind {
    /// Constant velocity, m/s.
    Linear { velocity: Vec3 },
    /// Rotation about the line through `point` along the unit `axis`, `omega` rad/s.
    Rotate {
        axis: Vec3,
        point: Vec3,
        omega: Real,
    },
    /// Vibration along the unit `direction` with `amplitude` (m) and `frequency` (Hz).
    Wiggle {
        direction: Vec3,
        amplitude: Real,
        frequency: Real,
        phase: WigglePhase,
    },
}

/// A motion law active between `start` and `stop` (s); before it the wall rests, after it
/// the wall stays where the motion left it.
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    pub name: String,
    pub kind: MotionKind,
    pub start: Real,
    pub stop: Real,
}

/// Where a wall is at one time, relative to its deck pose: a material point at deck position
/// `x0` is at `rotation * (x0 - center) + center + shift`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Pose {
    pub rotation: Rotation3<Real>,
    pub center: Vec3,
    pub shift: Vec3,
    /// Angular velocity, rad/s.
    pub omega: Vec3,
    /// Velocity of the translation, m/s.
    pub velocity: Vec3,
}

impl Pose {
    pub const REST: Pose = Pose {
        rotation: Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
            1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0,
        )),
        center: Vec3::new(0.0, 0.0, 0.0),
        shift: Vec3::new(0.0, 0.0, 0.0),
        omega: Vec3::new(0.0, 0.0, 0.0),
        velocity: Vec3::new(0.0, 0.0, 0.0),
    };

    /// Current position of the material point that the deck placed at `x0`.
    pub fn apply(&self, x0: Vec3) -> Vec3 {
        self.rotation * (x0 - self.center) + self.center + self.shift
    }
    /// Current direction of a deck direction (normals, axes).
    pub fn rotate(&self, d: Vec3) -> Vec3 {
        self.rotation * d
    }
    /// Velocity of the wall's material point now at `p` (current position).
    pub fn velocity_at(&self, p: Vec3) -> Vec3 {
        self.omega.cross(&(p - self.center - self.shift)) + self.velocity
    }
    pub fn is_rest(&self) -> bool {
        *self == Pose::REST
    }
}

impl Motion {
    /// Local time since the start, clamped to the active window.
    fn tau(&self, t: Real) -> Option<(Real, bool)> {
        (t >= self.start).then(|| {
            let active = t < self.stop;
            ((t.min(self.stop) - self.start), active)
        })
    }
}

/// Whether two lists of laws move a wall alike (names aside): then their poses are equal at
/// every time.
pub fn same_laws(a: &[Motion], b: &[Motion]) -> bool {
    let alike =
        |(m, n): (&Motion, &Motion)| m.kind == n.kind && m.start == n.start && m.stop == n.stop;
    a.len() == b.len() && a.iter().zip(b).all(alike)
}

/// The pose at time `t` of a wall moved by `motions` (at most one rotation, see
/// `scene::build`; translations add up).
pub fn pose(motions: &[Motion], t: Real) -> Pose {
    let mut p = Pose::REST;
    for m in motions {
        let Some((tau, active)) = m.tau(t) else {
            continue;
        };
        let on = if active { 1.0 } else { 0.0 };
        match m.kind {
            MotionKind::Linear { velocity } => {
                p.shift += velocity * tau;
                p.velocity += velocity * on;
            }
            MotionKind::Wiggle {
                direction,
                amplitude,
                frequency,
                phase,
            } => {
                let w = std::f64::consts::TAU * frequency;
                let (x, v) = match phase {
                    WigglePhase::Sin => ((w * tau).sin(), w * (w * tau).cos()),
                    WigglePhase::OneMinusCos => (1.0 - (w * tau).cos(), w * (w * tau).sin()),
                };
                p.shift += direction * (amplitude * x);
                p.velocity += direction * (amplitude * v * on);
            }
            MotionKind::Rotate { axis, point, omega } => {
                p.rotation = Rotation3::from_axis_angle(&Unit::new_normalize(axis), omega * tau);
                p.center = point;
                p.omega = axis * (omega * on);
            }
        }
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vec3;

    fn m(kind: MotionKind) -> Motion {
        Motion {
            name: "m".into(),
            kind,
            start: 0.0,
            stop: Real::INFINITY,
        }
    }

    #[test]
    fn wiggle_sin_matches_liggghts_move_mesh_wiggle() {
        // LIGGGHTS: x = A sin(2 pi t / P) from the rest position.
        let w = m(MotionKind::Wiggle {
            direction: vec3(0.0, 0.0, 1.0),
            amplitude: 1.2e-3,
            frequency: 54.0,
            phase: WigglePhase::Sin,
        });
        for t in [0.0, 1e-3, 4.6e-3, 0.0123] {
            let p = pose(std::slice::from_ref(&w), t);
            let om = std::f64::consts::TAU * 54.0;
            assert!(
                (p.shift.z - 1.2e-3 * (om * t).sin()).abs() < 1e-15,
                "x({t}) = {} m",
                p.shift.z
            );
            assert!((p.velocity.z - 1.2e-3 * om * (om * t).cos()).abs() < 1e-12);
        }
    }

    /// Laws alike but for their names share a pose (the engine evaluates it once); a law
    /// differing in frequency, stop time or count does not.
    #[test]
    fn same_laws_ignore_names_only() {
        let shake = |f: Real| {
            m(MotionKind::Wiggle {
                direction: vec3(0.0, 0.0, 1.0),
                amplitude: 1.2e-3,
                frequency: f,
                phase: WigglePhase::Sin,
            })
        };
        let (a, mut b) = (shake(54.0), shake(54.0));
        b.name = "other".into();
        let one = std::slice::from_ref;
        assert!(same_laws(one(&a), one(&b)));
        assert_eq!(pose(one(&a), 0.01), pose(one(&b), 0.01));
        assert!(!same_laws(one(&a), &[shake(55.0)]));
        assert!(!same_laws(one(&a), &[a.clone(), a.clone()]));
        b.stop = 1.0;
        assert!(!same_laws(one(&a), one(&b)));
    }

    #[test]
    fn wiggle_one_minus_cos_starts_at_rest() {
        let w = m(MotionKind::Wiggle {
            direction: vec3(1.0, 0.0, 0.0),
            amplitude: 1e-3,
            frequency: 10.0,
            phase: WigglePhase::OneMinusCos,
        });
        let p = pose(&[w], 1e-9);
        assert!(
            p.shift.norm() < 1e-15 && p.velocity.norm() < 1e-6,
            "v(0+) = {} m/s",
            p.velocity.norm()
        );
    }

    #[test]
    fn rotation_moves_points_on_a_circle_with_tangential_velocity() {
        let r = m(MotionKind::Rotate {
            axis: vec3(0.0, 1.0, 0.0),
            point: vec3(0.0, 0.0, 0.0),
            omega: 10.0 * std::f64::consts::PI / 30.0,
        });
        let t = 0.75; // quarter turn at 10 rpm? 10 rpm = 1/6 rev/s -> 90 deg at 1.5 s; here 45 deg
        let p = pose(&[r], t);
        let x = p.apply(vec3(0.018, 0.0, 0.0));
        assert!((x.norm() - 0.018).abs() < 1e-15);
        let ang = (-x.z).atan2(x.x).to_degrees();
        assert!(
            (ang - 45.0).abs() < 1e-9,
            "rotated by {ang} deg, expected 45"
        );
        let v = p.velocity_at(x);
        assert!((v.norm() - 0.018 * 10.0 * std::f64::consts::PI / 30.0).abs() < 1e-15);
        assert!(v.dot(&x).abs() < 1e-15);
    }

    #[test]
    fn motions_superpose_and_respect_start_and_stop() {
        let lin = Motion {
            name: "lift".into(),
            kind: MotionKind::Linear {
                velocity: vec3(0.0, 0.0, 0.011),
            },
            start: 0.5,
            stop: 1.5,
        };
        let wig = m(MotionKind::Wiggle {
            direction: vec3(0.0, 0.0, 1.0),
            amplitude: 1e-3,
            frequency: 1.0,
            phase: WigglePhase::Sin,
        });
        let both = [lin, wig];
        assert_eq!(pose(&both[..1], 0.4).shift.z, 0.0);
        let p = pose(&both, 1.0);
        assert!((p.shift.z - (0.011 * 0.5 + 1e-3 * (std::f64::consts::TAU).sin())).abs() < 1e-15);
        let after = pose(&both[..1], 3.0);
        assert!((after.shift.z - 0.011).abs() < 1e-15 && after.velocity.z == 0.0);
    }
}
