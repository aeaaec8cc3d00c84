//! Moving walls against rigid-body solutions: a plane sliding under a sphere, a vibrating
//! plate throwing one, a rotating drum dragging one, normal damping with the wall's
//! velocity, and determinism with a moving wall.

mod common;
use common::*;
use demdeck::engine::Engine;
use demdeck::math::{Real, Vec3, vec3};
use demdeck::scene::motion::{Motion, MotionKind, WigglePhase};
use demdeck::scene::plan::Plan;
use demdeck::scene::{Amount, Region, Scene, Side, WallShape};
use std::f64::consts::{PI, TAU};

const G: Real = 9.81;
const R: Real = 2.5e-3;
const KN: Real = 1e5;

fn moving(kind: MotionKind) -> Motion {
    Motion {
        name: "m".into(),
        kind,
        start: 0.0,
        stop: Real::INFINITY,
    }
}

/// One POM sphere and one steel wall moved by `motion`, with gravity along -z.
fn one_wall(shape: WallShape, motion: MotionKind, en: Real, mu: Real) -> (Scene, Plan) {
    let mut b = SceneBuilder::new();
    let pom = b.material("pom", POM_DENSITY);
    let steel = b.material("steel", 7850.0);
    b.contact(pom, steel, law(KN, en, mu, 0.0));
    b.sphere("s", R, pom);
    b.wall("wall", shape, steel);
    b.gravity(vec3(0.0, 0.0, -G));
    let (mut scene, plan) = b.build(1.0 / 50.0);
    scene.walls[0].motions.push(moving(motion));
    (scene, plan)
}

/// Height of a sphere centre resting on a plane: the static overlap m g / k_n.
fn resting(scene: &Scene) -> Real {
    R - scene.templates[0].mass * G / KN
}

#[test]
fn sphere_on_a_plane_that_starts_moving_rolls_at_two_sevenths_of_its_speed() {
    // Wall at U from t = 0: friction accelerates the sphere at mu g and spins it up until
    // its contact point moves with the wall, v = 2U/7 at t = 2U/(7 mu g).
    let (u, mu) = (0.5, 0.5);
    let (scene, plan) = one_wall(
        floor(),
        MotionKind::Linear {
            velocity: vec3(u, 0.0, 0.0),
        },
        0.5,
        mu,
    );
    let mut e = Engine::new(&scene, &plan);
    e.add_particle(
        0,
        vec3(0.0, 0.0, resting(&scene)),
        Vec3::zeros(),
        Vec3::zeros(),
    );
    let slip = |e: &Engine| e.state.v[0].x - e.state.x[0].z * e.state.w[0].y - u;
    let t_expected = 2.0 * u / (7.0 * mu * G);
    let mut t_stick = None;
    while e.time() < 1.5 * t_expected {
        e.step().unwrap();
        if t_stick.is_none() && slip(&e).abs() < 1e-3 * u {
            t_stick = Some(e.time());
        }
    }
    let t_stick = t_stick.expect("the sphere never caught up with the wall");
    let v = e.state.v[0].x;
    println!(
        "rolls with the wall from {t_stick:.5e} s (expected 2U/(7 mu g) = {t_expected:.5e} s, \
         {:.3} %), speed {v:.5} m/s (expected 2U/7 = {:.5} m/s, {:.3} %), slip then {:.2e} m/s",
        100.0 * rel(t_stick, t_expected),
        2.0 * u / 7.0,
        100.0 * rel(v, 2.0 * u / 7.0),
        slip(&e)
    );
    assert!(rel(t_stick, t_expected) < 1e-2);
    assert!(rel(v, 2.0 * u / 7.0) < 1e-2);
    assert!(
        slip(&e).abs() < 1e-3 * u,
        "slipping again: {} m/s",
        slip(&e)
    );
}

#[test]
fn sphere_leaves_a_vibrating_plate_when_its_acceleration_reaches_minus_g() {
    // z = A sin(w t) with A w^2 = 1.5 g. The sphere starts moving with the plate (speed
    // A w, no acceleration) and is carried until the plate decelerates faster than
    // gravity: A w^2 sin(w t) = g. It leaves with the plate's speed A w cos(w t).
    let (f, ratio) = (10.0, 1.5);
    let w = TAU * f;
    let a = ratio * G / (w * w);
    let (scene, plan) = one_wall(
        floor(),
        MotionKind::Wiggle {
            direction: vec3(0.0, 0.0, 1.0),
            amplitude: a,
            frequency: f,
            phase: WigglePhase::Sin,
        },
        0.5,
        0.3,
    );
    let mut e = Engine::new(&scene, &plan);
    e.add_particle(
        0,
        vec3(0.0, 0.0, resting(&scene)),
        vec3(0.0, 0.0, a * w),
        Vec3::zeros(),
    );
    let t_expected = (1.0 / ratio).asin() / w;
    let (t_off, v_off) = loop {
        let v_before = e.state.v[0].z;
        e.step().unwrap();
        if !e.touches_wall(0) {
            break (e.time(), v_before);
        }
        assert!(e.time() < 0.1, "the sphere never left the plate");
    };
    let v_expected = a * w * (w * t_expected).cos();
    println!(
        "take-off at {t_off:.6e} s (expected asin(g/(A w^2))/w = {t_expected:.6e} s, {:.4} %), \
         speed {v_off:.6} m/s (expected A w cos(w t) = {v_expected:.6} m/s, {:.4} %)",
        100.0 * rel(t_off, t_expected),
        100.0 * rel(v_off, v_expected)
    );
    assert!(rel(t_off, t_expected) < 5e-3);
    assert!(rel(v_off, v_expected) < 1e-3);
}

#[test]
fn rotating_drum_drags_a_resting_sphere_to_its_surface_speed() {
    // Drum of radius 18 mm about y at 20 rpm; the sphere starts at rest at the bottom. Its
    // contact point slips against the surface speed U; friction mu m g closes the slip at
    // (7/2) mu g, so the sphere rolls with the drum after 2U/(7 mu g) at 2U/7. (Gravity
    // along the wall and the change of the normal force stay below 0.3 % here.)
    let (rd, omega, mu) = (0.018, 20.0 * PI / 30.0, 0.4);
    let drum = WallShape::Cylinder {
        axis: 1,
        center: Vec3::zeros(),
        radius: rd,
        lo: -0.01,
        hi: 0.01,
        side: Side::Inside,
    };
    let (scene, plan) = one_wall(
        drum,
        MotionKind::Rotate {
            axis: vec3(0.0, 1.0, 0.0),
            point: Vec3::zeros(),
            omega,
        },
        0.5,
        mu,
    );
    let mut e = Engine::new(&scene, &plan);
    let z = -(rd - resting(&scene));
    e.add_particle(0, vec3(0.0, 0.0, z), Vec3::zeros(), Vec3::zeros());
    let u = omega * rd;
    // Slip of the sphere's contact point against the drum surface there.
    let slip = |e: &Engine| {
        let (x, v, w) = (e.state.x[0], e.state.v[0], e.state.w[0]);
        let out = vec3(x.x, 0.0, x.z).normalize();
        let p = out * rd;
        let s = v + w.cross(&(p - x)) - vec3(0.0, omega, 0.0).cross(&p);
        (s - s.dot(&out) * out).norm()
    };
    let t_expected = 2.0 * u / (7.0 * mu * G);
    let (mut t_stick, mut fit) = (None, [0.0; 5]);
    while e.time() < 1.5 * t_expected {
        e.step().unwrap();
        let (t, s) = (e.time(), slip(&e));
        if t > 0.2 * t_expected && t < 0.8 * t_expected {
            for (k, q) in [1.0, t, s, t * t, t * s].into_iter().enumerate() {
                fit[k] += q;
            }
        }
        if t_stick.is_none() && s < 1e-3 * u {
            t_stick = Some(t);
        }
    }
    let [n, st, ss, stt, sts] = fit;
    let rate = -(n * sts - st * ss) / (n * stt - st * st);
    let rate_expected = 3.5 * mu * G;
    let t_stick = t_stick.expect("the sphere never rolled with the drum");
    let speed = e.state.v[0].norm();
    println!(
        "slip closes at {rate:.5} m/s2 (expected 7/2 mu g = {rate_expected:.5} m/s2, {:.3} %); \
         rolls with the drum from {t_stick:.5e} s (expected {t_expected:.5e} s, {:.3} %) at \
         {speed:.5e} m/s (expected 2U/7 = {:.5e} m/s, {:.3} %)",
        100.0 * rel(rate, rate_expected),
        100.0 * rel(t_stick, t_expected),
        2.0 * u / 7.0,
        100.0 * rel(speed, 2.0 * u / 7.0)
    );
    assert!(rel(rate, rate_expected) < 1e-2);
    assert!(rel(t_stick, t_expected) < 1e-2);
    assert!(rel(speed, 2.0 * u / 7.0) < 1e-2);
    // Dragged towards the side the bottom of the drum moves to (-x for +omega about y).
    assert!(e.state.x[0].x < 0.0);
}

#[test]
fn normal_damping_uses_the_wall_velocity() {
    // A plane rising at V carries a sphere moving with it: the relative normal velocity is
    // zero, so the spring alone holds the weight (k_n delta = m g); damping against the
    // absolute velocity would add gamma_n V (here 14x the weight).
    let v = 0.01;
    let (scene, plan) = one_wall(
        floor(),
        MotionKind::Linear {
            velocity: vec3(0.0, 0.0, v),
        },
        0.5,
        0.3,
    );
    let mut e = Engine::new(&scene, &plan);
    let m = scene.templates[0].mass;
    e.add_particle(
        0,
        vec3(0.0, 0.0, resting(&scene)),
        vec3(0.0, 0.0, v),
        Vec3::zeros(),
    );
    while e.time() < 0.01 {
        e.step().unwrap();
    }
    let delta = R - (e.state.x[0].z - v * e.time());
    let contact = e.state.f[0].z + m * G;
    println!(
        "spring force k_n delta = {:.9e} N, contact force {contact:.9e} N, weight {:.9e} N \
         ({:.2e}, {:.2e} relative); speed {:.9e} m/s (wall {v} m/s)",
        KN * delta,
        m * G,
        rel(KN * delta, m * G),
        rel(contact, m * G),
        e.state.v[0].z
    );
    assert!(rel(KN * delta, m * G) < 1e-6);
    assert!(rel(contact, m * G) < 1e-6);
    assert!(rel(e.state.v[0].z, v) < 1e-6);
}

/// 1100 spheres (at least `ZONED_FROM`, so that 2 threads split the passes) tumbling in a
/// rotating drum (axis y) with a vibrating end plate.
fn tumble(threads: usize) -> (Vec<Vec3>, Vec<Vec3>, Vec<Vec3>, u64) {
    let mut b = SceneBuilder::new();
    let pom = b.material("pom", POM_DENSITY);
    let steel = b.material("steel", 7850.0);
    b.contact(pom, pom, law(KN, 0.8, 0.3, 4e-5));
    b.contact(pom, steel, law(KN, 0.7, 0.4, 6e-5));
    let s = b.sphere("d3", 1.5e-3, pom);
    let drum = WallShape::Cylinder {
        axis: 1,
        center: Vec3::zeros(),
        radius: 0.03,
        lo: -0.02,
        hi: 0.02,
        side: Side::Inside,
    };
    b.wall("drum", drum, steel);
    let cap = |y: Real, ny: Real| WallShape::Plane {
        point: vec3(0.0, y, 0.0),
        normal: vec3(0.0, ny, 0.0),
    };
    b.wall("back", cap(-0.02, 1.0), steel);
    b.wall("front", cap(0.02, -1.0), steel);
    b.gravity(vec3(0.0, 0.0, -G));
    b.domain(vec3(-0.05, -0.05, -0.05), vec3(0.05, 0.05, 0.05));
    let region = Region::Cylinder {
        axis: 1,
        center: Vec3::zeros(),
        radius: 0.029,
        lo: -0.02,
        hi: 0.02,
    };
    b.insert(
        region,
        vec![(s, 1.0)],
        Amount::Count(1100),
        vec3(0.0, 0.0, -0.5),
    );
    let (mut scene, plan) = b.build(1.0 / 20.0);
    scene.walls[0].motions.push(moving(MotionKind::Rotate {
        axis: vec3(0.0, 1.0, 0.0),
        point: Vec3::zeros(),
        omega: 30.0,
    }));
    scene.walls[1].motions.push(moving(MotionKind::Wiggle {
        direction: vec3(0.0, 1.0, 0.0),
        amplitude: 1e-3,
        frequency: 50.0,
        phase: WigglePhase::Sin,
    }));
    in_pool(threads, || {
        let mut e = Engine::new(&scene, &plan);
        assert_eq!(e.insert(0), Ok(1100));
        for _ in 0..3000 {
            e.step().unwrap();
        }
        trajectory(&e)
    })
}

#[test]
fn moving_walls_give_bit_identical_trajectories_with_one_and_two_threads() {
    let (x1, v1, w1, _) = tumble(1);
    let (x2, v2, w2, p2) = tumble(2);
    let same = x1 == x2 && v1 == v2 && w1 == w2;
    println!("2 threads: {p2} split passes; identical: {same}");
    assert!(p2 > 0, "the 2-thread run never split a pass");
    assert!(same, "trajectories differ between 1 and 2 threads");
}

/// A sphere at rest on the axis of a floor spinning about its normal at omega (the contact
/// point does not move, so no sliding friction acts): with the default `rolling_wall_spin
/// relative` the rolling torque opposes w - omega and spins the sphere up at mu_roll m g / I;
/// with `own` (LIGGGHTS cdt) it opposes the sphere's own spin, which is zero, so none acts.
#[test]
fn rolling_torque_at_a_spinning_floor_follows_the_rolling_wall_spin_option() {
    let (muroll, omega) = (5e-5, 20.0);
    let spin = |own: bool, t_end: Real| {
        let mut b = SceneBuilder::new();
        let pom = b.material("pom", POM_DENSITY);
        let steel = b.material("steel", 7850.0);
        let mut l = law(KN, 0.5, 0.5, muroll);
        l.rolling_wall_own = own;
        b.contact(pom, steel, l);
        b.sphere("s", R, pom);
        b.wall("wall", floor(), steel);
        b.gravity(vec3(0.0, 0.0, -G));
        let (mut scene, plan) = b.build(1.0 / 50.0);
        scene.walls[0].motions.push(moving(MotionKind::Rotate {
            axis: vec3(0.0, 0.0, 1.0),
            point: Vec3::zeros(),
            omega,
        }));
        let mut e = Engine::new(&scene, &plan);
        e.add_particle(
            0,
            vec3(0.0, 0.0, resting(&scene)),
            Vec3::zeros(),
            Vec3::zeros(),
        );
        while e.time() < t_end {
            e.step().unwrap();
        }
        (e.state.w[0], e.time())
    };
    let alpha = muroll * G / (0.4 * R * R);
    let (w, t) = spin(false, 0.5 * omega / alpha);
    println!(
        "relative: spin {:.5} rad/s after {t:.4} s (expected mu_roll g t m/I = {:.5})",
        w.z,
        alpha * t
    );
    assert!(rel(w.z, alpha * t) < 1e-2);
    let (w, _) = spin(true, 0.5 * omega / alpha);
    println!("own: spin {:.3e} rad/s", w.norm());
    assert!(w.norm() < 1e-9 * omega);
}
