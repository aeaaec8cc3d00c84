//! Tangential (Coulomb-capped spring) and rolling (constant directional torque) friction
//! against the rigid-body solutions of a sphere on a plane under gravity.

mod common;
use common::*;
use demdeck::engine::Engine;
use demdeck::math::{Real, Vec3, vec3};
use demdeck::scene::plan::Plan;
use demdeck::scene::{PairLaw, Scene};

const G: Real = 9.81;
const R: Real = 2.5e-3;

fn sphere_on_floor(mu: Real, muroll: Real) -> (Scene, Plan) {
    sphere_on_floor_with(law(1e5, 0.5, mu, muroll))
}

/// The same with the contact law `l` (to set its options).
fn sphere_on_floor_with(l: PairLaw) -> (Scene, Plan) {
    let mut b = SceneBuilder::new();
    let pom = b.material("pom", POM_DENSITY);
    let steel = b.material("steel", 7850.0);
    b.contact(pom, steel, l);
    b.sphere("s", R, pom);
    b.wall("floor", floor(), steel);
    b.gravity(vec3(0.0, 0.0, -G));
    b.build(1.0 / 50.0)
}

/// Resting at the static overlap m g / k_n, so that the normal force starts at m g.
fn place(e: &mut Engine, scene: &Scene, v: Vec3, w: Vec3) {
    let m = scene.templates[0].mass;
    e.add_particle(0, vec3(0.0, 0.0, R - m * G / 1e5), v, w);
}

/// The sphere rolling at 1 mm/s, run to 15 ms: rolling friction stops it after about 7 ms.
fn stopped<'a>(scene: &'a Scene, plan: &'a Plan) -> Engine<'a> {
    let mut e = Engine::new(scene, plan);
    let d = R - scene.templates[0].mass * G / 1e5;
    place(
        &mut e,
        scene,
        vec3(1e-3, 0.0, 0.0),
        vec3(0.0, 1e-3 / d, 0.0),
    );
    while e.time() < 0.015 {
        e.step().unwrap();
    }
    e
}

/// Slip velocity of the contact point (x component).
fn slip(e: &Engine) -> Real {
    let d = e.state.x[0].z;
    e.state.v[0].x - d * e.state.w[0].y
}

#[test]
fn sliding_sphere_rolls_without_slipping_after_2v0_over_7_mu_g_at_five_sevenths_v0() {
    let (mu, v0) = (0.5, 0.5);
    let (scene, plan) = sphere_on_floor(mu, 0.0);
    let mut e = Engine::new(&scene, &plan);
    place(&mut e, &scene, vec3(v0, 0.0, 0.0), Vec3::zeros());
    let t_expected = 2.0 * v0 / (7.0 * mu * G);
    let mut t_stick = None;
    while e.time() < 1.5 * t_expected {
        e.step().unwrap();
        if t_stick.is_none() && slip(&e).abs() < 1e-3 * v0 {
            t_stick = Some(e.time());
        }
    }
    let t_stick = t_stick.expect("the sphere never stopped slipping");
    let v_end = e.state.v[0].x;
    println!(
        "rolling starts at {t_stick:.5e} s (expected 2 v0/(7 mu g) = {t_expected:.5e} s, {:.3} %), \
         speed then {v_end:.5} m/s (expected 5/7 v0 = {:.5} m/s, {:.3} %)",
        100.0 * rel(t_stick, t_expected),
        5.0 / 7.0 * v0,
        100.0 * rel(v_end, 5.0 / 7.0 * v0)
    );
    assert!(rel(t_stick, t_expected) < 1e-2);
    assert!(rel(v_end, 5.0 / 7.0 * v0) < 1e-2);
    assert!(
        slip(&e).abs() < 1e-3 * v0,
        "slipping again: {} m/s",
        slip(&e)
    );
}

#[test]
fn rolling_sphere_decelerates_at_five_sevenths_mu_roll_g_over_r() {
    let (muroll, v0) = (5e-5, 0.1);
    let (scene, plan) = sphere_on_floor(0.5, muroll);
    let mut e = Engine::new(&scene, &plan);
    let m = scene.templates[0].mass;
    let d = R - m * G / 1e5;
    place(&mut e, &scene, vec3(v0, 0.0, 0.0), vec3(0.0, v0 / d, 0.0));
    // Least-squares slope of v(t) over a stretch of rolling, after a short transient.
    let (mut n, mut st, mut sv, mut stt, mut stv) = (0.0, 0.0, 0.0, 0.0, 0.0);
    while e.time() < 0.05 {
        e.step().unwrap();
        if e.time() > 0.005 {
            let (t, v) = (e.time(), e.state.v[0].x);
            n += 1.0;
            st += t;
            sv += v;
            stt += t * t;
            stv += t * v;
        }
    }
    let a = -(n * stv - st * sv) / (n * stt - st * st);
    let expected = 5.0 / 7.0 * muroll * G / R;
    println!(
        "deceleration {a:.5e} m/s2 (expected 5/7 mu_roll g / R = {expected:.5e} m/s2, {:.3} %)",
        100.0 * rel(a, expected)
    );
    assert!(rel(a, expected) < 1e-2);
    assert!(
        slip(&e).abs() < 1e-4,
        "rolling must not slip: {} m/s",
        slip(&e)
    );
}

#[test]
fn stopped_sphere_does_not_gain_spin_from_rolling_friction() {
    let (scene, plan) = sphere_on_floor(0.5, 5e-5);
    let mut e = stopped(&scene, &plan);
    let ke = e.kinetic_energy();
    let mut ke_max: Real = 0.0;
    while e.time() < 0.02 {
        e.step().unwrap();
        ke_max = ke_max.max(e.kinetic_energy());
    }
    println!(
        "kinetic energy at rest {ke:.3e} J, largest afterwards {ke_max:.3e} J, spin {:.3e} rad/s",
        e.state.w[0].norm()
    );
    assert!(
        ke_max <= ke.max(1e-24),
        "rolling friction injected energy: {ke} -> {ke_max} J"
    );
    assert!(
        e.state.w[0].norm() < 1e-8,
        "spin chatter {} rad/s",
        e.state.w[0].norm()
    );
}

/// A sphere at rest on the floor spinning about the vertical: `rolling_torsion on` (the
/// study's torque along w_rel) stops the twist at dw/dt = mu_roll m g / I; `off` (LIGGGHTS
/// cdt, the torque's normal part removed) leaves the spin untouched.
#[test]
fn twist_about_the_normal_decelerates_only_with_rolling_torsion_on() {
    let (muroll, w0) = (5e-5, 2.0);
    let spin_after = |torsion: bool, t_end: Real| {
        let mut l = law(1e5, 0.5, 0.5, muroll);
        l.rolling_torsion = torsion;
        let (scene, plan) = sphere_on_floor_with(l);
        let mut e = Engine::new(&scene, &plan);
        place(&mut e, &scene, Vec3::zeros(), vec3(0.0, 0.0, w0));
        while e.time() < t_end {
            e.step().unwrap();
        }
        (e.state.w[0], e.time())
    };
    let m_over_i = 1.0 / (0.4 * R * R);
    let alpha = muroll * G * m_over_i;
    let t_end = 0.5 * w0 / alpha;
    let (w_on, t) = spin_after(true, t_end);
    let expected = w0 - alpha * t;
    println!(
        "torsion on: spin {:.5} rad/s after {t:.4} s (expected w0 - mu_roll g t m/I = {expected:.5}); ",
        w_on.z
    );
    assert!(rel(w_on.z, expected) < 1e-2);
    let (w_off, _) = spin_after(false, t_end);
    println!("torsion off: spin {:.6e} rad/s (w0 = {w0})", w_off.z);
    assert!((w_off.z - w0).abs() < 1e-9 * w0 && w_off.x == 0.0 && w_off.y == 0.0);
}

/// `rolling_cap off` (LIGGGHTS cdt): once rolling has stopped the torque flips every step,
/// so the spin chatters at about mu_roll m g dt / I instead of settling to zero as with the
/// default cap; the chatter stays bounded (it does not grow).
#[test]
fn without_the_rolling_cap_a_stopped_sphere_chatters_at_one_step_of_torque() {
    let muroll = 5e-5;
    let mut l = law(1e5, 0.5, 0.5, muroll);
    l.rolling_cap = false;
    let (scene, plan) = sphere_on_floor_with(l);
    let mut e = stopped(&scene, &plan);
    let step = muroll * G * plan.dt / (0.4 * R * R);
    let (mut lo, mut hi): (Real, Real) = (Real::INFINITY, 0.0);
    while e.time() < 0.02 {
        e.step().unwrap();
        let w = e.state.w[0].norm();
        (lo, hi) = (lo.min(w), hi.max(w));
    }
    println!("spin chatter between {lo:.3e} and {hi:.3e} rad/s (one step of torque: {step:.3e})");
    assert!(hi > 0.2 * step, "no chatter: the cap is still on");
    assert!(hi < 3.0 * step, "the chatter grows");
}
