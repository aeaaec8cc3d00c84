//! What each validation case compares, computed the same way from both codes' frames, and
//! the curves plotted for it. The bulk cases use the measures of [`crate::measure`] (the
//! ones a demdeck run reports), applied to dumped frames.

use crate::liggghts::Frame;
use crate::math::{Real, Vec3};
use crate::measure::{Particles, Stat, bed_height, drum, repose};
use crate::scene::motion::pose;
use crate::scene::{Scene, WallShape};

/// Both codes' frames of one case.
pub struct Runs {
    pub demdeck: Vec<Frame>,
    pub liggghts: Vec<Frame>,
}

/// One compared quantity: both codes' values and, where known, the closed-form one.
pub struct Measured {
    pub name: &'static str,
    pub demdeck: Real,
    pub liggghts: Real,
    pub analytic: Option<Real>,
}

fn m(name: &'static str, demdeck: Real, liggghts: Real, analytic: Option<Real>) -> Measured {
    Measured {
        name,
        demdeck,
        liggghts,
        analytic,
    }
}

/// A curve of both codes over time, for one PNG.
pub struct Curve {
    /// File stem inside the case's folder.
    pub file: &'static str,
    pub title: String,
    pub y_label: &'static str,
    pub demdeck: Vec<(Real, Real)>,
    pub liggghts: Vec<(Real, Real)>,
}

/// What a case compares and plots.
pub type Measurement = (Vec<Measured>, Vec<Curve>);

/// The quantities and curves of case `name` (an error for a case this module does not know).
pub fn measure(name: &str, scene: &Scene, r: &Runs) -> Result<Measurement, String> {
    let mut curves = vec![curve(
        "energy",
        "kinetic energy (translation + rotation)",
        "energy [J]",
        r,
        |f| Some(kinetic_energy(scene, f)),
    )];
    let measured = match name {
        "impact" => {
            curves.push(curve(
                "velocity",
                "impact: v_z of the sphere",
                "v_z [m/s]",
                r,
                |f| Some(f.v[0].z),
            ));
            impact(r)
        }
        "oblique" => {
            curves.push(curve(
                "velocity",
                "oblique impact: v_z",
                "v_z [m/s]",
                r,
                |f| Some(f.v[0].z),
            ));
            curves.push(curve(
                "spin",
                "oblique impact: spin",
                "omega_y [rad/s]",
                r,
                |f| Some(f.omega[0].y),
            ));
            oblique(r)
        }
        "headon" => {
            curves.push(curve(
                "velocity",
                "head-on: v_x of the 5 mm sphere",
                "v_x [m/s]",
                r,
                |f| Some(f.v[0].x),
            ));
            headon(r)
        }
        "rolling" => {
            curves.push(curve("velocity", "rolling: v_x", "v_x [m/s]", r, |f| {
                Some(f.v[0].x)
            }));
            rolling(r)
        }
        "incline" => {
            curves.push(curve("velocity", "incline: v_x", "v_x [m/s]", r, |f| {
                Some(f.v[0].x)
            }));
            incline(r)
        }
        "bed" => bed(r),
        "slump" => {
            curves.push(curve(
                "angle",
                "slump: static angle of repose",
                "angle [deg]",
                r,
                |f| slump_angle(scene, f).ok().map(|s| s.mean),
            ));
            slump(scene, r)
        }
        "drum" => {
            curves.push(curve(
                "angle",
                "drum: dynamic angle of repose",
                "angle [deg]",
                r,
                |f| drum_angle(scene, f).ok(),
            ));
            drum_case(scene, r)
        }
        "vibrating_plate" => {
            curves.push(curve("top", "vibrating plate: Top", "Top [mm]", r, |f| {
                plate_bed(scene, f).ok().map(|h| 1e3 * h.top)
            }));
            vibrating_plate(scene, r)
        }
        _ => return Err(format!("no measurement is defined for case `{name}`")),
    };
    Ok((measured?, curves))
}

fn curve(
    file: &'static str,
    title: &str,
    y_label: &'static str,
    r: &Runs,
    y: impl Fn(&Frame) -> Option<Real>,
) -> Curve {
    let pts = |fr: &[Frame]| {
        (fr.iter())
            .filter_map(|f| y(f).map(|v| (f.time, v)))
            .collect()
    };
    Curve {
        file,
        title: title.to_string(),
        y_label,
        demdeck: pts(&r.demdeck),
        liggghts: pts(&r.liggghts),
    }
}

/// Translational plus rotational kinetic energy of a frame of spheres (template masses).
pub fn kinetic_energy(scene: &Scene, f: &Frame) -> Real {
    (0..f.id.len())
        .map(|k| {
            let t = &scene.templates[f.kind[k] as usize];
            0.5 * t.mass * f.v[k].norm_squared() + 0.5 * t.inertia * f.omega[k].norm_squared()
        })
        .sum()
}

/// Frame pairs at the same step.
fn paired(r: &Runs) -> Result<Vec<(&Frame, &Frame)>, String> {
    let pairs: Vec<_> = (r.demdeck.iter())
        .filter_map(|d| r.liggghts.iter().find(|l| l.step == d.step).map(|l| (d, l)))
        .collect();
    if pairs.len() < r.demdeck.len().min(r.liggghts.len()) {
        return Err("dump frames at different steps".into());
    }
    Ok(pairs)
}

/// Largest position difference over all common frames and particles, relative to the
/// particle radius; and the largest velocity difference relative to the largest speed.
fn trajectory(r: &Runs) -> Result<(Real, Real), String> {
    let (mut dx, mut dv, mut vmax): (Real, Real, Real) = (0.0, 0.0, 0.0);
    for (d, l) in paired(r)? {
        if d.id != l.id {
            return Err(format!(
                "different particles in the codes at step {}",
                d.step
            ));
        }
        for k in 0..d.id.len() {
            dx = dx.max((d.x[k] - l.x[k]).norm() / l.radius[k]);
            dv = dv.max((d.v[k] - l.v[k]).norm());
            vmax = vmax.max(l.v[k].norm());
        }
    }
    Ok((dx, dv / vmax))
}

/// Contact of particle 0 with the plane z = 0 in per-step frames: times in and out and
/// the state at both (linear interpolation at delta = 0), and the peak overlap (parabola
/// through the three largest samples).
struct WallContact {
    t_in: Real,
    t_out: Real,
    v_in: Vec3,
    v_out: Vec3,
    w_out: Vec3,
    max_overlap: Real,
}

fn wall_contact(frames: &[Frame]) -> Result<WallContact, String> {
    let delta = |f: &Frame| f.radius[0] - f.x[0].z;
    let lerp = |a: &Frame, b: &Frame| {
        let (da, db) = (delta(a), delta(b));
        let s = da / (da - db);
        (
            a.time + s * (b.time - a.time),
            a.v[0] + s * (b.v[0] - a.v[0]),
            a.omega[0] + s * (b.omega[0] - a.omega[0]),
        )
    };
    let k_in = (1..frames.len())
        .find(|&k| delta(&frames[k]) > 0.0)
        .ok_or("the sphere never reaches the plate")?;
    let k_out = (k_in..frames.len())
        .find(|&k| delta(&frames[k]) <= 0.0)
        .ok_or("the sphere never leaves the plate")?;
    let (t_in, v_in, _) = lerp(&frames[k_in - 1], &frames[k_in]);
    let (t_out, v_out, w_out) = lerp(&frames[k_out - 1], &frames[k_out]);
    let k = (k_in..k_out)
        .max_by(|&a, &b| delta(&frames[a]).total_cmp(&delta(&frames[b])))
        .unwrap_or(k_in);
    let (a, b, c) = (
        delta(&frames[k - 1]),
        delta(&frames[k]),
        delta(&frames[k + 1]),
    );
    let max_overlap = b + (a - c).powi(2) / (8.0 * (2.0 * b - a - c));
    Ok(WallContact {
        t_in,
        t_out,
        v_in,
        v_out,
        w_out,
        max_overlap,
    })
}

/// Closed-form t_n and peak overlap of a linear spring-dashpot with exact restitution.
fn spring_dashpot(kn: Real, en: Real, meff: Real, v0: Real) -> (Real, Real) {
    let pi = std::f64::consts::PI;
    let ln = en.ln();
    let gamma = 2.0 * (meff * kn).sqrt() * (-ln) / (pi * pi + ln * ln).sqrt();
    let beta = gamma / (2.0 * meff);
    let omega = (kn / meff - beta * beta).sqrt();
    // Peak where the velocity vanishes: tan(omega t) = omega / beta.
    let t_max = (omega / beta).atan() / omega;
    (
        pi / omega,
        v0 / omega * (-beta * t_max).exp() * (omega * t_max).sin(),
    )
}

const POM_5MM_MASS: Real = 1430.0 * std::f64::consts::PI / 6.0 * 0.005 * 0.005 * 0.005;

type Measures = Result<Vec<Measured>, String>;

fn impact(r: &Runs) -> Measures {
    let (d, l) = (wall_contact(&r.demdeck)?, wall_contact(&r.liggghts)?);
    let e = |c: &WallContact| -c.v_out.z / c.v_in.z;
    let (tn, dmax) = spring_dashpot(1e5, 0.8, POM_5MM_MASS, 0.99045);
    let (dx, dv) = trajectory(r)?;
    Ok(vec![
        m("restitution", e(&d), e(&l), Some(0.8)),
        m(
            "contact_duration",
            d.t_out - d.t_in,
            l.t_out - l.t_in,
            Some(tn),
        ),
        m("max_overlap", d.max_overlap, l.max_overlap, Some(dmax)),
        m("trajectory_position", dx, 0.0, None),
        m("trajectory_velocity", dv, 0.0, None),
    ])
}

fn oblique(r: &Runs) -> Measures {
    let (d, l) = (wall_contact(&r.demdeck)?, wall_contact(&r.liggghts)?);
    let angle = |c: &WallContact| c.v_out.x.atan2(c.v_out.z).to_degrees();
    let (dx, dv) = trajectory(r)?;
    Ok(vec![
        m("rebound_angle", angle(&d), angle(&l), None),
        m("tangential_velocity", d.v_out.x, l.v_out.x, None),
        m("spin", d.w_out.y, l.w_out.y, None),
        m(
            "restitution",
            -d.v_out.z / d.v_in.z,
            -l.v_out.z / l.v_in.z,
            Some(0.8),
        ),
        m("trajectory_position", dx, 0.0, None),
        m("trajectory_velocity", dv, 0.0, None),
    ])
}

fn headon(r: &Runs) -> Measures {
    let mass =
        |f: &Frame, k: usize| 1430.0 * 4.0 / 3.0 * std::f64::consts::PI * f.radius[k].powi(3);
    let stats = |fr: &[Frame]| -> Result<(Real, Real), String> {
        let (a, b) = (fr.first().ok_or("no frames")?, &fr[fr.len() - 1]);
        let rel = |f: &Frame| f.v[0].x - f.v[1].x;
        let p = |f: &Frame| mass(f, 0) * f.v[0] + mass(f, 1) * f.v[1];
        let scale = mass(a, 0) * a.v[0].norm() + mass(a, 1) * a.v[1].norm();
        Ok((-rel(b) / rel(a), (p(b) - p(a)).norm() / scale))
    };
    let ((ed, pd), (el, pl)) = (stats(&r.demdeck)?, stats(&r.liggghts)?);
    let (dx, dv) = trajectory(r)?;
    Ok(vec![
        m("restitution", ed, el, Some(0.85)),
        m("momentum_change", pd, pl, Some(0.0)),
        m("trajectory_position", dx, 0.0, None),
        m("trajectory_velocity", dv, 0.0, None),
    ])
}

/// Least-squares slope of the sphere's v_x over the frames at `t0..=t1` s.
fn slope_vx(fr: &[Frame], (t0, t1): (Real, Real)) -> Real {
    let pts: Vec<(Real, Real)> = (fr.iter())
        .filter(|f| f.time >= t0 && f.time <= t1)
        .map(|f| (f.time, f.v[0].x))
        .collect();
    let n = pts.len() as Real;
    let (st, sv) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (mt, mv) = (st / n, sv / n);
    let (num, den) = pts.iter().fold((0.0, 0.0), |a, p| {
        (a.0 + (p.0 - mt) * (p.1 - mv), a.1 + (p.0 - mt).powi(2))
    });
    num / den
}

fn rolling(r: &Runs) -> Measures {
    // The rolling phase (the slip phase ends near 35 ms).
    let analytic = 5.0 / 7.0 * 7.22e-5 * 9.81 / 2.5e-3;
    with_trajectory(
        r,
        "deceleration",
        |fr| -slope_vx(fr, (0.05, 0.25)),
        analytic,
    )
}

/// Rolling without slip down the incline of the tilted gravity (10 deg from 20 ms on):
/// the slope of v_x from 30 ms (the contact's tangential spring settles within a few ms of
/// the tilt) to the end, against (5/7) g (sin - (mu_roll / R) cos).
fn incline(r: &Runs) -> Measures {
    let a = (10.0 as Real).to_radians();
    let analytic = 5.0 / 7.0 * 9.81 * (a.sin() - 7.22e-5 / 2.5e-3 * a.cos());
    with_trajectory(r, "acceleration", |fr| slope_vx(fr, (0.03, 0.12)), analytic)
}

/// Quantity `name` (`of` both codes' frames, against its closed form), then the two codes'
/// trajectory differences.
fn with_trajectory(
    r: &Runs,
    name: &'static str,
    of: impl Fn(&[Frame]) -> Real,
    analytic: Real,
) -> Measures {
    let (dx, dv) = trajectory(r)?;
    Ok(vec![
        m(name, of(&r.demdeck), of(&r.liggghts), Some(analytic)),
        m("trajectory_position", dx, 0.0, None),
        m("trajectory_velocity", dv, 0.0, None),
    ])
}

/// Statistics of a settled bed in the box |x|, |y| < 40 mm on z = 0: packing fraction of
/// the slab 2 d above the floor to 2 d below the bed top (each sphere's exact volume inside
/// the slab, which is far less noisy than counting whole spheres by their centres), mean
/// particle-particle contacts per particle, bed height (mean top z + r of the highest 5 %).
fn bed_stats(f: &Frame) -> (Real, Real, Real) {
    let n = f.id.len();
    let mut tops: Vec<Real> = (0..n).map(|k| f.x[k].z + f.radius[k]).collect();
    tops.sort_by(|a, b| b.total_cmp(a));
    let top = tops.len().div_ceil(20);
    let height = tops[..top].iter().sum::<Real>() / top as Real;
    let d = 2.0 * f.radius[0];
    let (lo, hi) = (2.0 * d, height - 2.0 * d);
    // Volume of a sphere of radius r below a plane at height h above its bottom.
    let below = |h: Real, r: Real| {
        let h = h.clamp(0.0, 2.0 * r);
        std::f64::consts::PI * h * h * (3.0 * r - h) / 3.0
    };
    let vol: Real = (0..n)
        .map(|k| {
            let (bottom, r) = (f.x[k].z - f.radius[k], f.radius[k]);
            below(hi - bottom, r) - below(lo - bottom, r)
        })
        .sum();
    let phi = vol / (0.08 * 0.08 * (hi - lo));
    let mut contacts = 0usize;
    for i in 0..n {
        for j in i + 1..n {
            if (f.x[i] - f.x[j]).norm() < f.radius[i] + f.radius[j] {
                contacts += 2;
            }
        }
    }
    (phi, contacts as Real / n as Real, height)
}

fn last(fr: &[Frame]) -> Result<&Frame, String> {
    fr.last().ok_or_else(|| "no frames".to_string())
}

fn bed(r: &Runs) -> Measures {
    let (d, l) = (bed_stats(last(&r.demdeck)?), bed_stats(last(&r.liggghts)?));
    Ok(vec![
        m("packing_fraction", d.0, l.0, None),
        m("coordination_number", d.1, l.1, None),
        m("bed_height", d.2, l.2, None),
    ])
}

/// Run a measure on a frame's spheres (template masses).
fn with_particles<T>(scene: &Scene, f: &Frame, g: impl FnOnce(&Particles) -> T) -> T {
    let mass: Vec<Real> = (f.kind.iter())
        .map(|&k| scene.templates[k as usize].mass)
        .collect();
    g(&Particles {
        x: &f.x,
        r: &f.radius,
        mass: &mass,
    })
}

/// Up, as the measures of a run take it: against gravity (at the end of the run, where
/// the frames measured are).
fn up(scene: &Scene) -> Vec3 {
    -scene.gravity_at(scene.stages.len())
}

/// The static angle of repose (8 sectors about the z axis on z = 0), as `measure repose`.
fn slump_angle(scene: &Scene, f: &Frame) -> Result<Stat, String> {
    with_particles(scene, f, |p| {
        repose::static_angle(p, Vec3::zeros(), up(scene), &Default::default())
            .map(|r| r.angle)
            .map_err(|e| e.to_string())
    })
}

fn slump(scene: &Scene, r: &Runs) -> Measures {
    let (d, l) = (
        slump_angle(scene, last(&r.demdeck)?)?,
        slump_angle(scene, last(&r.liggghts)?)?,
    );
    let ke = |fr: &[Frame]| last(fr).map(|f| kinetic_energy(scene, f));
    // The mean height of the particle centres above the plate: the heap's shape in one
    // number (a steeper heap in the same ring stands higher), with less scatter between
    // realizations than the fitted angle.
    let up = up(scene).normalize();
    let height = |fr: &[Frame]| {
        last(fr).map(|f| f.x.iter().map(|x| x.dot(&up)).sum::<Real>() / f.x.len() as Real)
    };
    Ok(vec![
        m("angle", d.mean, l.mean, None),
        m("sector_spread", d.std, l.std, None),
        m(
            "mean_height",
            height(&r.demdeck)?,
            height(&r.liggghts)?,
            None,
        ),
        m(
            "final_kinetic_energy",
            ke(&r.demdeck)?,
            ke(&r.liggghts)?,
            None,
        ),
    ])
}

/// The dynamic angle in the scene's first cylinder wall, as `measure drum` (no margin).
fn drum_angle(scene: &Scene, f: &Frame) -> Result<Real, String> {
    let (axis, center, radius) = (scene.walls.values())
        .find_map(|w| match w.shape {
            WallShape::Cylinder {
                axis,
                center,
                radius,
                ..
            } => Some((axis, center, radius)),
            _ => None,
        })
        .ok_or("the drum case has no cylinder wall")?;
    with_particles(scene, f, |p| {
        drum::dynamic_angle(p, axis, center, radius, up(scene), &Default::default())
            .map(|r| r.angle)
            .map_err(|e| e.to_string())
    })
}

/// Samples after the study's 1 s transient.
const TRANSIENT: Real = 1.0;

/// Mean and spread of `y` over the frames after the transient.
fn after_transient(
    fr: &[Frame],
    y: impl Fn(&Frame) -> Result<Real, String>,
) -> Result<Stat, String> {
    let v: Vec<Real> = (fr.iter())
        .filter(|f| f.time >= TRANSIENT - 1e-9)
        .map(y)
        .collect::<Result<_, _>>()?;
    Ok(Stat::from_samples(&v))
}

fn drum_case(scene: &Scene, r: &Runs) -> Measures {
    let a = |fr: &[Frame]| after_transient(fr, |f| drum_angle(scene, f));
    let (d, l) = (a(&r.demdeck)?, a(&r.liggghts)?);
    Ok(vec![
        m("angle", d.mean, l.mean, None),
        m("angle_spread", d.std, l.std, None),
    ])
}

/// Top and Bottom over the plate wall `plate` at the frame's time, as `measure bed` (5
/// highest and lowest particles).
fn plate_bed(scene: &Scene, f: &Frame) -> Result<bed_height::BedHeight, String> {
    let wall = scene.walls.get("plate").ok_or("no wall `plate`")?;
    let WallShape::Plane { point, .. } = wall.shape else {
        return Err("wall `plate` is not a plane".into());
    };
    let u = up(scene).normalize();
    let h = pose(&wall.motions, f.time).apply(point).dot(&u);
    with_particles(scene, f, |p| {
        bed_height::top_bottom(p, h, u, &Default::default()).map_err(|e| e.to_string())
    })
}

fn vibrating_plate(scene: &Scene, r: &Runs) -> Measures {
    let s = |fr: &[Frame], top: bool| {
        after_transient(fr, |f| {
            plate_bed(scene, f).map(|h| if top { h.top } else { h.bottom })
        })
    };
    Ok(vec![
        m(
            "top",
            s(&r.demdeck, true)?.mean,
            s(&r.liggghts, true)?.mean,
            None,
        ),
        m(
            "bottom",
            s(&r.demdeck, false)?.mean,
            s(&r.liggghts, false)?.mean,
            None,
        ),
    ])
}
