//! The stress cases, shared by `tests/stress.rs` (short runs, asserted) and
//! `benches/stress.rs` (long runs, tabulated). Each returns what it measured beside what
//! theory predicts. Scenes are built in code, so time steps above the deck's t_n/10 cap
//! (`MAX_STEP_FRACTION`) can be tried.
#![allow(dead_code)] // the tests and the long runs report different fields
#![allow(clippy::result_large_err)] // Diagnostic is the project's error type (src/lib.rs)

use crate::common::*;
use demdeck::deck::Diagnostic;
use demdeck::engine::Engine;
use demdeck::math::{Real, Vec3, vec3};
use demdeck::scene::plan::Plan;
use demdeck::scene::{Aabb, Amount, PairLaw, Region, Scene, WallShape};
use std::f64::consts::PI;

/// Tolerances shared by the tests and the long runs (reasons at the tests' assertions).
/// Found vs predicted stability limit of one contact, relative.
pub const TOL_LIMIT: Real = 0.01;
/// Band above the limit where a strongly damped contact may chatter without a stop, relative.
pub const CHATTER_BAND: Real = 0.05;
/// Rebound ratio and peak overlap at dt = t_n/50 vs closed form, relative.
pub const TOL_IMPACT: Real = 0.01;
/// Floor force vs weight under the lid, relative.
pub const TOL_FORCE: Real = 5e-3;
/// The study's largest overlap, fraction of the diameter.
pub const STUDY_OVERLAP: Real = 0.005;
/// Drift of a settled bed's heights, m.
pub const TOL_CREEP: Real = 1e-7;

/// Radius of the study's 5 mm sphere, m.
pub const R5: Real = 2.5e-3;
/// Mass of a 5 mm POM sphere (the paper's 9.3593e-5 kg), kg.
pub fn pom5_mass() -> Real {
    POM_DENSITY * 4.0 / 3.0 * PI * R5.powi(3)
}

/// POM-POM and POM-acrylic laws of `decks/settle.deck` (the calibrated study values).
pub fn study_pom() -> (PairLaw, PairLaw) {
    (
        law(1e5, 0.8676, 0.2395, 3.83e-5),
        law(1e5, 0.8145, 0.6649, 4.30e-5),
    )
}

/// Largest stable step / t_n of a linear spring-dashpot under velocity Verlet whose dashpot
/// sees the half-step velocity (the engine's order). With s = omega_n dt the one-step map
/// of (x_n, v_{n-1/2}) has trace 2 - s^2 - 2 zeta s and determinant 1 - 2 zeta s; its
/// eigenvalues stay inside the unit circle while s^2 + 4 zeta s < 4, i.e.
/// s < 2 (sqrt(1 + zeta^2) - zeta); and t_n = pi / (omega_n sqrt(1 - zeta^2)). Undamped:
/// 2/pi = 0.6366.
pub fn verlet_limit(en: Real) -> Real {
    let z = damping_ratio(en);
    2.0 / PI * (1.0 - z * z).sqrt() * ((1.0 + z * z).sqrt() - z)
}

/// Kinetic energy of `e`'s particles all moving at 1 mm/s: below it a bed is at rest.
pub fn rest_level(e: &Engine) -> Real {
    0.5 * e.state.mass.iter().sum::<Real>() * 1e-6
}

/// How a run at a given time step ended.
#[derive(Clone, Debug)]
pub enum Outcome {
    /// It stayed at rest (what that means is the caller's test, checked every step).
    Rest,
    /// No guard stopped it, but it did not stay at rest: the largest kinetic energy, J.
    Moving(Real),
    /// A stability guard stopped it: its message and help.
    Stopped(String),
}

impl Outcome {
    pub fn is_rest(&self) -> bool {
        matches!(self, Outcome::Rest)
    }
}

impl std::fmt::Display for Outcome {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self {
            Outcome::Rest => write!(f, "at rest"),
            Outcome::Moving(k) => write!(f, "not at rest, no stop (KE up to {k:.2e} J)"),
            Outcome::Stopped(_) => write!(f, "stopped by the guard"),
        }
    }
}

/// Step `e` `steps` times, classifying the run: at rest if `at_rest` held after every step.
fn watch(e: &mut Engine, steps: usize, at_rest: impl Fn(&Engine) -> bool) -> Outcome {
    let (mut ke, mut rest): (Real, bool) = (0.0, true);
    for _ in 0..steps {
        if let Err(d) = e.step() {
            return Outcome::Stopped(format!("{} / {}", d.message, d.help.unwrap_or_default()));
        }
        ke = ke.max(e.kinetic_energy());
        rest &= at_rest(e);
    }
    if rest {
        Outcome::Rest
    } else {
        Outcome::Moving(ke)
    }
}

/// A 5 mm POM sphere resting on the floor of a closed 20 mm steel box under gravity
/// (k_n 1e5 N/m, frictionless), `steps` steps at dt = `fraction` t_n. At rest: it never
/// leaves the floor (linear theory holds while the contact stays closed). Above the limit
/// it bounces ever higher until a guard stops it; the box keeps it in the domain.
pub fn resting_sphere(en: Real, fraction: Real, steps: usize) -> Outcome {
    let mut b = SceneBuilder::new();
    let pom = b.material("pom", POM_DENSITY);
    let steel = b.material("steel", 7850.0);
    b.contact(pom, steel, law(1e5, en, 0.0, 0.0));
    let t = b.sphere("s", R5, pom);
    let bx = Aabb {
        lo: vec3(-0.01, -0.01, 0.0),
        hi: vec3(0.01, 0.01, 0.02),
    };
    b.wall("box", WallShape::Box(bx), steel);
    b.gravity(vec3(0.0, 0.0, -9.81));
    let (scene, plan) = b.build(fraction);
    let mut e = Engine::new(&scene, &plan);
    // 1e-8 m deep: near the static overlap m g / k_n = 9.2e-9 m.
    e.add_particle(t, vec3(0.0, 0.0, R5 - 1e-8), Vec3::zeros(), Vec3::zeros());
    watch(&mut e, steps, |e| e.touches_wall(0))
}

/// A bisection for the largest step (as a fraction of t_n) at which [`resting_sphere`] stays
/// at rest, to `resolution`, and every run made on the way.
pub struct Limit {
    pub predicted: Real,
    pub found: Real,
    pub runs: Vec<(Real, Outcome)>,
}

impl Limit {
    /// The found limit lies within [`TOL_LIMIT`] of the prediction (the bisection's
    /// resolution plus the slow growth just above the limit), and every run that did not
    /// stay at rest was stopped by a guard naming the time step, but for chatter within
    /// [`CHATTER_BAND`] above the limit.
    pub fn check(&self) -> Result<(), String> {
        if rel(self.found, self.predicted) >= TOL_LIMIT {
            return Err(format!(
                "found {} t_n vs predicted {} t_n",
                self.found, self.predicted
            ));
        }
        for (f, o) in &self.runs {
            match o {
                Outcome::Rest if *f > self.found => return Err(format!("{f} t_n at rest")),
                Outcome::Stopped(text) if !names_the_time_step(text) => return Err(text.clone()),
                Outcome::Moving(_) if *f >= (1.0 + CHATTER_BAND) * self.predicted => {
                    return Err(format!("{f} t_n: unstable but not stopped"));
                }
                _ => {}
            }
        }
        Ok(())
    }
}

/// The guard's text for a run stopped at a coarse step names the step and the remedy.
pub fn names_the_time_step(text: &str) -> bool {
    text.contains("time step") && text.contains("t_n") && text.contains("timestep auto")
}

pub fn resting_limit(en: Real, steps: usize, resolution: Real) -> Limit {
    let (mut lo, mut hi) = (0.3, 1.0);
    let mut runs = vec![
        (lo, resting_sphere(en, lo, steps)),
        (hi, resting_sphere(en, hi, steps)),
    ];
    while hi - lo > resolution {
        let mid = 0.5 * (lo + hi);
        let o = resting_sphere(en, mid, steps);
        if o.is_rest() {
            lo = mid;
        } else {
            hi = mid;
        }
        runs.push((mid, o));
    }
    Limit {
        predicted: verlet_limit(en),
        found: lo,
        runs,
    }
}

/// Upper corner of the [`box_bed`] box (the lower one is the origin), m.
const BED_BOX: [Real; 3] = [0.03, 0.03, 0.08];

/// `n` 5 mm POM spheres poured into a 30 x 30 mm acrylic box under gravity, contact laws
/// `pp` (sphere-sphere) and `pw` (sphere-wall), dt = `fraction` t_n.
pub fn box_bed(n: usize, pp: PairLaw, pw: PairLaw, fraction: Real) -> (Scene, Plan) {
    let mut b = SceneBuilder::new();
    let pom = b.material("pom", POM_DENSITY);
    let acrylic = b.material("acrylic", 1200.0);
    b.contact(pom, pom, pp);
    b.contact(pom, acrylic, pw);
    let t = b.sphere("d5", R5, pom);
    let bx = Aabb {
        lo: vec3(0.0, 0.0, 0.0),
        hi: Vec3::from(BED_BOX),
    };
    b.wall("box", WallShape::Box(bx), acrylic);
    b.gravity(vec3(0.0, 0.0, -9.81));
    b.insert(
        Region::Box(bx),
        vec![(t, 1.0)],
        Amount::Count(n),
        Vec3::zeros(),
    );
    b.build(fraction)
}

/// Step until the kinetic energy has stayed below [`rest_level`] for `hold` seconds, or
/// the time is `max`; whether it came to rest. `each` sees the engine after every step.
pub fn settle(
    e: &mut Engine,
    hold: Real,
    max: Real,
    mut each: impl FnMut(&Engine),
) -> Result<bool, Diagnostic> {
    let rest = rest_level(e);
    let mut since = e.time();
    while e.time() < max {
        e.step()?;
        each(e);
        if e.kinetic_energy() > rest {
            since = e.time();
        } else if e.time() - since > hold {
            return Ok(true);
        }
    }
    Ok(false)
}

/// Positions of `n` frictionless spheres settled in [`box_bed`] (e_n 0.3 to settle fast).
pub fn frictionless_bed(n: usize) -> Vec<Vec3> {
    let l = law(1e5, 0.3, 0.0, 0.0);
    let (scene, plan) = box_bed(n, l.clone(), l, 1.0 / 20.0);
    let mut e = Engine::new(&scene, &plan);
    e.insert(0).unwrap();
    assert!(
        settle(&mut e, 0.05, 2.0, |_| {}).unwrap(),
        "the bed did not settle"
    );
    e.state.x.clone()
}

/// The frictionless bed at `x` restarted at rest with undamped contacts (e_n 1), `steps`
/// steps at dt = `fraction` t_n (sphere-sphere t_n, the shortest). At rest: the kinetic
/// energy stays below [`rest_level`] (contacts open and close in a bed, so linear theory
/// is only an upper bound of the step).
pub fn bed_run(x: &[Vec3], fraction: Real, steps: usize) -> Outcome {
    let l = law(1e5, 1.0, 0.0, 0.0);
    let (scene, plan) = box_bed(x.len(), l.clone(), l, fraction);
    let mut e = Engine::new(&scene, &plan);
    for &xi in x {
        e.add_particle(0, xi, Vec3::zeros(), Vec3::zeros());
    }
    let rest = rest_level(&e);
    watch(&mut e, steps, |e| e.kinetic_energy() < rest)
}

/// [`bed_run`] at each step of `fractions` (ascending) on a bed of `n` spheres.
pub struct BedSweep {
    pub n: usize,
    /// [`network_limit`] of the bed and [`verlet_limit`] of one undamped contact, dt/t_n.
    pub network: Real,
    pub pair: Real,
    pub runs: Vec<(Real, Outcome)>,
}

pub fn bed_sweep(n: usize, fractions: &[Real], steps: usize) -> BedSweep {
    let x = frictionless_bed(n);
    BedSweep {
        n,
        network: network_limit(&x),
        pair: verlet_limit(1.0),
        runs: fractions
            .iter()
            .map(|&f| (f, bed_run(&x, f, steps)))
            .collect(),
    }
}

impl BedSweep {
    /// Largest step of the sweep up to which every run stayed at rest.
    pub fn rest_up_to(&self) -> Option<Real> {
        self.runs
            .iter()
            .take_while(|r| r.1.is_rest())
            .last()
            .map(|r| r.0)
    }

    /// The largest step a deck may ask for keeps the bed at rest; no rest above the
    /// network's linear limit (2 % for the power iteration); above one contact's limit the
    /// guard stops every run, naming the time step.
    pub fn check(&self) -> Result<(), String> {
        for (f, o) in &self.runs {
            let fail = |why: &str| Err(format!("dt {f} t_n: {why} ({o})"));
            if *f <= demdeck::scene::build::MAX_STEP_FRACTION && !o.is_rest() {
                return fail("the largest step a deck may use does not keep the bed at rest");
            }
            if *f > 1.02 * self.network && o.is_rest() {
                return fail("at rest above the network's limit");
            }
            match o {
                Outcome::Stopped(text) if !names_the_time_step(text) => return Err(text.clone()),
                Outcome::Rest | Outcome::Moving(_) if *f > self.pair => {
                    return fail("above one contact's limit and not stopped");
                }
                _ => {}
            }
        }
        Ok(())
    }
}

/// Linear stability limit of the bed at `x`, dt / t_n: 2 / omega_max, omega_max^2 the
/// largest eigenvalue of M^-1 K of its contact network (normal springs k_n = 1e5 N/m between
/// overlapping spheres and with the box faces; the preload's geometric stiffness, F/d of
/// about 1 N/m, is negligible), by power iteration; t_n = pi sqrt(m / 2 k_n).
pub fn network_limit(x: &[Vec3]) -> Real {
    let (kn, m) = (1e5, pom5_mass());
    let n = x.len();
    let mut springs: Vec<(usize, Option<usize>, Vec3)> = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            let d = x[i] - x[j];
            if d.norm() < 2.0 * R5 {
                springs.push((i, Some(j), d.normalize()));
            }
        }
        for a in 0..3 {
            if x[i][a] < R5 || BED_BOX[a] - x[i][a] < R5 {
                springs.push((i, None, Vec3::ith(a, 1.0)));
            }
        }
    }
    let mut v: Vec<Vec3> = (0..n)
        .map(|i| {
            let s = i as Real;
            vec3((0.37 * s).sin(), (1.1 * s).cos(), (2.3 * s).sin())
        })
        .collect();
    let mut lambda = 0.0;
    for _ in 0..3000 {
        let mut f = vec![Vec3::zeros(); n];
        for &(i, j, u) in &springs {
            let dv = v[i] - j.map_or(Vec3::zeros(), |j| v[j]);
            let fi = kn / m * u.dot(&dv) * u;
            f[i] += fi;
            if let Some(j) = j {
                f[j] -= fi;
            }
        }
        let norm2 = |w: &[Vec3]| w.iter().map(|a| a.norm_squared()).sum::<Real>();
        lambda = v.iter().zip(&f).map(|(a, b)| a.dot(b)).sum::<Real>() / norm2(&v);
        let norm = norm2(&f).sqrt();
        v = f.iter().map(|a| a / norm).collect();
    }
    let tn = PI * (0.5 * m / kn).sqrt();
    2.0 / (lambda.sqrt() * tn)
}

/// A settled bed with the study's contact laws, watched over `steps` further steps.
pub struct Creep {
    pub n: usize,
    pub steps: usize,
    pub rest: Real,
    /// Kinetic energy at the start of the watch, its maximum and its last value, J.
    pub ke: (Real, Real, Real),
    /// Drift of the mean sphere height and of the bed top (highest sphere top), m.
    pub mean_drift: Real,
    pub top_drift: Real,
    /// Largest overlap ratio at the start of the watch, during it, at the end.
    pub overlap: (Real, Real, Real),
}

pub fn creep(n: usize, steps: usize) -> Result<Creep, Diagnostic> {
    let (pp, pw) = study_pom();
    let (scene, plan) = box_bed(n, pp, pw, 1.0 / 20.0);
    let mut e = Engine::new(&scene, &plan);
    e.insert(0).unwrap();
    assert!(settle(&mut e, 0.05, 2.0, |_| {})?, "the bed did not settle");
    let heights = |e: &Engine| {
        let z = e.state.x.iter().map(|x| x.z);
        (
            z.clone().sum::<Real>() / n as Real,
            z.fold(Real::MIN, Real::max) + R5,
        )
    };
    let (mean0, top0) = heights(&e);
    let ke0 = e.kinetic_energy();
    let o0 = e.max_overlap_ratio();
    let (mut ke_max, mut o_max) = (ke0, o0);
    for _ in 0..steps {
        e.step()?;
        ke_max = ke_max.max(e.kinetic_energy());
        o_max = o_max.max(e.max_overlap_ratio());
    }
    let (mean1, top1) = heights(&e);
    Ok(Creep {
        n,
        steps,
        rest: rest_level(&e),
        ke: (ke0, ke_max, e.kinetic_energy()),
        mean_drift: mean1 - mean0,
        top_drift: top1 - top0,
        overlap: (o0, o_max, e.max_overlap_ratio()),
    })
}

/// A bed loaded by a lid of heavy spheres, at rest, periodic in x and y (no side walls to
/// carry load), on a plane floor.
pub struct Lid {
    /// Total weight of bed and lid, N.
    pub weight: Real,
    pub lid_weight: Real,
    /// Sum of the floor's normal contact forces, averaged over `window` steps, N.
    pub floor_force: Real,
    pub window: usize,
    /// Largest overlap ratio over the window, and the estimate m_lid g / k_n / d of one
    /// lid sphere carried by a single contact.
    pub max_overlap: Real,
    pub single_contact: Real,
}

/// `n` 5 mm POM spheres in a 40 x 40 mm periodic cell, settled, then a lid of nine 10 mm
/// spheres of `lid_mass` kg each set down on them (0.2 mm above the top), settled again.
pub fn lid(n: usize, lid_mass: Real, window: usize) -> Result<Lid, Diagnostic> {
    let (pp, pw) = study_pom();
    let cell = 0.04;
    let r_lid: Real = 5e-3;
    let mut b = SceneBuilder::new();
    let pom = b.material("pom", POM_DENSITY);
    let heavy = b.material("heavy", lid_mass / (4.0 / 3.0 * PI * r_lid.powi(3)));
    let acrylic = b.material("acrylic", 1200.0);
    for (m, l) in [(pom, &pp), (heavy, &pp)] {
        b.contact(pom, m, l.clone());
        b.contact(m, acrylic, pw.clone());
    }
    b.contact(heavy, heavy, pp.clone());
    let t = b.sphere("d5", R5, pom);
    let t_lid = b.sphere("lid", r_lid, heavy);
    b.wall("floor", floor(), acrylic);
    b.gravity(vec3(0.0, 0.0, -9.81));
    b.domain(vec3(0.0, 0.0, -0.01), vec3(cell, cell, 0.2));
    let region = Aabb {
        lo: vec3(0.0, 0.0, 0.0),
        hi: vec3(cell, cell, 0.04),
    };
    b.insert(
        Region::Box(region),
        vec![(t, 1.0)],
        Amount::Count(n),
        Vec3::zeros(),
    );
    let (mut scene, plan) = b.build(1.0 / 20.0);
    scene.periodic = [true, true, false];
    let mut e = Engine::new(&scene, &plan);
    e.insert(0).unwrap();
    settle(&mut e, 0.05, 2.0, |_| {})?;
    let top = e.state.x.iter().map(|x| x.z).fold(Real::MIN, Real::max) + R5;
    for k in 0..9 {
        let (i, j) = ((k % 3) as Real, (k / 3) as Real);
        let at = vec3(
            (i + 0.5) * cell / 3.0,
            (j + 0.5) * cell / 3.0,
            top + r_lid + 2e-4,
        );
        e.add_particle(t_lid, at, Vec3::zeros(), Vec3::zeros());
    }
    let until = e.time() + 2.0;
    settle(&mut e, 0.05, until, |_| {})?;
    let (kn, g) = (1e5, 9.81);
    let (mut sum, mut max_overlap) = (0.0, 0.0f64);
    for _ in 0..window {
        e.step()?;
        let s = &e.state;
        sum += (0..s.len())
            .map(|i| kn * (s.radius[i] - s.x[i].z).max(0.0))
            .sum::<Real>();
        max_overlap = max_overlap.max(e.max_overlap_ratio());
    }
    Ok(Lid {
        weight: e.state.mass.iter().sum::<Real>() * g,
        lid_weight: 9.0 * lid_mass * g,
        floor_force: sum / window as Real,
        window,
        max_overlap,
        single_contact: lid_mass * g / kn / (2.0 * R5),
    })
}

/// The study's 5/7/10 mm POM mixture settled in an acrylic box.
pub struct Mixed {
    pub counts: [usize; 3],
    pub settled: bool,
    pub time: Real,
    pub rest: Real,
    pub ke: Real,
    /// Largest overlap ratio during the pour and at the end.
    pub peak_overlap: Real,
    pub final_overlap: Real,
}

/// `mass` kg of each size poured from a region 10 m/kg * `mass` high (random placement
/// needs about three times the packed volume) into a 40 x 40 mm acrylic box; contact laws
/// per size pair from the study's Tables 2-4 (e_n per size pair; mu and mu_roll of unlike
/// sizes: the mean of the like-size values, which the study does not give).
pub fn mixed(mass: Real) -> Result<Mixed, Diagnostic> {
    const D: [Real; 3] = [5e-3, 7e-3, 10e-3];
    const RHO: [Real; 3] = [1430.0, 1370.0, 1380.0];
    const EN: [[Real; 3]; 3] = [[0.84, 0.81, 0.85], [0.81, 0.82, 0.86], [0.85, 0.86, 0.87]];
    const MU: [Real; 3] = [0.23, 0.30, 0.28];
    const MUROLL: [Real; 3] = [5.94e-5, 8.63e-5, 7.76e-5];
    const WALL: [(Real, Real, Real); 3] = [
        (0.88, 0.16, 5.44e-5),
        (0.76, 0.19, 7.76e-5),
        (0.81, 0.21, 6.41e-5),
    ];
    let mut b = SceneBuilder::new();
    let mats: Vec<_> = (0..3)
        .map(|k| b.material(&format!("pom{}", k), RHO[k]))
        .collect();
    let acrylic = b.material("acrylic", 1200.0);
    for i in 0..3 {
        for j in i..3 {
            let mean = |v: [Real; 3]| 0.5 * (v[i] + v[j]);
            b.contact(mats[i], mats[j], law(1e5, EN[i][j], mean(MU), mean(MUROLL)));
        }
        let (en, mu, muroll) = WALL[i];
        b.contact(mats[i], acrylic, law(1e5, en, mu, muroll));
    }
    let ts: Vec<_> = (0..3)
        .map(|k| b.sphere(&format!("d{k}"), D[k] / 2.0, mats[k]))
        .collect();
    let bx = Aabb {
        lo: vec3(0.0, 0.0, 0.0),
        hi: vec3(0.04, 0.04, 10.0 * mass + 0.02),
    };
    b.wall("box", WallShape::Box(bx), acrylic);
    b.gravity(vec3(0.0, 0.0, -9.81));
    let region = Aabb {
        hi: vec3(0.04, 0.04, 10.0 * mass),
        ..bx
    };
    let mix = ts.iter().map(|&t| (t, 1.0 / 3.0)).collect();
    b.insert(
        Region::Box(region),
        mix,
        Amount::Mass(3.0 * mass),
        Vec3::zeros(),
    );
    let (scene, plan) = b.build(1.0 / 20.0);
    let mut e = Engine::new(&scene, &plan);
    e.insert(0).unwrap();
    let mut peak = 0.0f64;
    let settled = settle(&mut e, 0.05, 2.0, |e| {
        peak = peak.max(e.max_overlap_ratio())
    })?;
    let mut counts = [0; 3];
    for &t in &e.state.template {
        counts[t as usize] += 1;
    }
    Ok(Mixed {
        counts,
        settled,
        time: e.time(),
        rest: rest_level(&e),
        ke: e.kinetic_energy(),
        peak_overlap: peak,
        final_overlap: e.max_overlap_ratio(),
    })
}
