//! Rigid-body dynamics of clumps: free rotation (energy, angular momentum, intermediate-axis
//! instability), impacts on a plane (no spin when flat, the impulse's spin when tilted),
//! an elastic clump gas, rest without creep, determinism across thread counts.

#[path = "common/clumps.rs"]
mod clumps;
#[path = "common/scratch.rs"]
mod scratch;

use clumps::{GRAVEL10, materials, scene_of};
use demdeck::engine::Engine;
use demdeck::math::{Quat, Real, Vec3, vec3};
use nalgebra::Unit;

/// An asymmetric clump (four overlapping spheres of different radii), no walls, no gravity.
fn top_deck(dt: &str) -> String {
    format!(
        "domain -1 1 -1 1 -1 1\ngravity 0 0 0\n{}\
         template top clump spheres 0 0 0 1 mm  2 mm 0 0 0.8 mm  0 1.5 mm 0 0.7 mm  0 0 1 mm 0.6 mm material gravel\n\
         timestep {dt}\n",
        materials(0.8, 0.5, 0.4, 0.5)
    )
}

fn body_frame_omega(e: &Engine) -> Vec3 {
    e.bodies.q[0].inverse_transform_vector(&e.bodies.w[0])
}

#[test]
fn torque_free_asymmetric_top_conserves_energy_and_angular_momentum() {
    let (scene, plan) = scene_of("top", &top_deck("2 us"), &[]);
    let mut e = Engine::new(&scene, &plan);
    let q = Quat::from_euler_angles(0.3, -0.7, 1.1);
    e.add_body(
        0,
        Vec3::zeros(),
        q,
        Vec3::zeros(),
        vec3(120.0, -80.0, 200.0),
    );
    let (e0, l0) = (e.kinetic_energy(), e.bodies.angular_momentum(0));
    let (mut de, mut dl): (Real, Real) = (0.0, 0.0);
    for k in 0..100_000 {
        e.step().unwrap();
        if k % 100 == 99 {
            de = de.max((e.kinetic_energy() - e0).abs() / e0);
            dl = dl.max((e.bodies.angular_momentum(0) - l0).norm() / l0.norm());
        }
    }
    let turns = e.bodies.w[0].norm() * e.time() / std::f64::consts::TAU;
    println!(
        "1e5 steps of 2 us ({turns:.1} turns): max energy error {de:.2e} rel (expected < 1e-6), max |L - L0|/|L0| {dl:.2e} (expected < 1e-6), |w| {:.1} rad/s",
        e.bodies.w[0].norm()
    );
    assert!(de < 1e-6 && dl < 1e-6);
    // The body really tumbles (the body-frame angular velocity changes).
    let wb = body_frame_omega(&e);
    let wb0 = q.inverse_transform_vector(&vec3(120.0, -80.0, 200.0));
    assert!(
        (wb - wb0).norm() > 0.1 * wb0.norm(),
        "no tumbling: {wb:?} vs {wb0:?}"
    );
}

#[test]
fn spin_about_the_intermediate_axis_flips() {
    let (scene, plan) = scene_of("flip", &top_deck("5 us"), &[]);
    let mut e = Engine::new(&scene, &plan);
    let w0 = 100.0;
    // Principal frame = world (identity), spin about y (intermediate) with a 1e-4 tilt.
    e.add_body(
        0,
        Vec3::zeros(),
        Quat::identity(),
        Vec3::zeros(),
        vec3(1e-4 * w0, w0, 1e-4 * w0),
    );
    let m = e.bodies.moments(0);
    let (i1, i2, i3) = (m[0], m[1], m[2]);
    let lambda = w0 * ((i2 - i1) * (i3 - i2) / (i1 * i3)).sqrt();
    let e0 = e.kinetic_energy();
    let mut min_wy = Real::INFINITY;
    let mut t_flip = None;
    while e.time() < 25.0 / lambda {
        e.step().unwrap();
        let wy = body_frame_omega(&e).y;
        min_wy = min_wy.min(wy);
        if wy < 0.0 && t_flip.is_none() {
            t_flip = Some(e.time());
        }
    }
    let de = (e.kinetic_energy() - e0).abs() / e0;
    println!(
        "moments {i1:.3e} {i2:.3e} {i3:.3e} kg m2, growth rate {lambda:.1} 1/s: w_y(body) first negative at {:?} s (linear theory ~ ln(1e4)/lambda = {:.3} s), min w_y {min_wy:.1} rad/s (expected about -{w0}), energy error {de:.1e}",
        t_flip,
        (1e4 as Real).ln() / lambda
    );
    assert!(t_flip.is_some(), "no flip");
    assert!(min_wy < -0.9 * w0, "flip incomplete");
    assert!(de < 1e-6);
}

/// A dumbbell (two touching 1 mm spheres along its principal x) at height `z` with
/// orientation `q`, moving down at `v0` onto a frictionless steel plane. Returns the engine
/// after the first contact has ended, and the velocity before it.
fn dumbbell_drop(name: &str, q: Quat, z: Real, v0: Real) -> (Real, Real, Vec3, Real, Real) {
    let deck = format!(
        "domain -1 1 -1 1 -1 1\ngravity 0 0 0\n{}\
         template db clump spheres -1 mm 0 0 1 mm  1 mm 0 0 1 mm material gravel\n\
         wall floor plane point 0 0 0 normal 0 0 1 material steel\n\
         timestep 2 us\n",
        materials(0.8, 0.5, 0.5, 0.0)
    );
    let (scene, plan) = scene_of(name, &deck, &[]);
    let mut e = Engine::new(&scene, &plan);
    e.add_body(0, vec3(0.0, 0.0, z), q, vec3(0.0, 0.0, -v0), Vec3::zeros());
    let mut touched = false;
    let mut contacts_seen = 0;
    loop {
        e.step().unwrap();
        let c = e.contact_count();
        contacts_seen = contacts_seen.max(c);
        if c > 0 {
            touched = true;
        } else if touched {
            break;
        }
        assert!(e.time() < 0.1, "no impact");
    }
    let m = e.bodies.mass(0);
    let i_perp = e.bodies.moments(0)[1];
    assert!(contacts_seen <= 2);
    (m, i_perp, e.bodies.w[0], e.bodies.v[0].z, e.bodies.v[0].x)
}

#[test]
fn dumbbell_dropped_flat_lands_without_spin() {
    let z = 1e-3 + 1e-4;
    let (_, _, w, vz, vx) = dumbbell_drop("flat", Quat::identity(), z, 0.5);
    // (An explicit time step: without an `insert` the automatic one sees no contacts.)
    // Two parallel contacts, each with k_n and the damping gamma_n(m_eff = M) of the body:
    // the damping ratio of the body on both is sqrt(2) that of one contact, so the rebound
    // is e' = exp(-pi z' / sqrt(1 - z'^2)), z' = sqrt(2) z, z = -ln e / sqrt(pi^2 + ln^2 e).
    let ln_e: Real = 0.5f64.ln();
    let z1 = -ln_e / (std::f64::consts::PI.powi(2) + ln_e * ln_e).sqrt();
    let z2 = std::f64::consts::SQRT_2 * z1;
    let e2 = (-std::f64::consts::PI * z2 / (1.0 - z2 * z2).sqrt()).exp();
    println!(
        "flat dumbbell after impact: |w| = {:.2e} rad/s (expected 0), v_z = {vz:.4} m/s (expected 0.5 e' = {:.4} for two parallel contacts, e_n = 0.5), v_x = {vx:.1e}",
        w.norm(),
        0.5 * e2
    );
    assert!(w.norm() < 1e-9 && vx.abs() < 1e-12);
    assert!(
        (vz - 0.5 * e2).abs() < 0.01 * 0.5 * e2,
        "restitution of the body: {vz}"
    );
}

#[test]
fn dumbbell_dropped_tilted_acquires_the_spin_of_the_impulse() {
    // Tilted by theta about y: the +x sphere is lower. A frictionless plane gives a vertical
    // impulse J = M dv_z at the lower sphere's contact point, whose horizontal distance from
    // the centre of mass is a cos(theta) (a = 1 mm): dw_y = -J a cos(theta) / I_perp.
    let theta: Real = 30f64.to_radians();
    let q = Quat::from_axis_angle(&Unit::new_normalize(vec3(0.0, 1.0, 0.0)), theta);
    let a = 1e-3;
    let z = a * theta.sin() + 1e-3 + 1e-4;
    let v0 = 0.3;
    let (m, i_perp, w, vz, vx) = dumbbell_drop("tilted", q, z, v0);
    let j = m * (vz + v0);
    let expected = -j * a * theta.cos() / i_perp;
    let err = (w.y - expected).abs() / expected.abs();
    println!(
        "tilted dumbbell: impulse {j:.4e} N s, w_y = {:.3} rad/s, impulse predicts {expected:.3} rad/s ({:.2} % off; the lever turns during the contact), w_x, w_z = {:.1e}, {:.1e}, v_x = {vx:.1e}",
        w.y,
        100.0 * err,
        w.x,
        w.z
    );
    assert!(err < 0.02);
    assert!(w.x.abs() < 1e-9 && w.z.abs() < 1e-9 && vx.abs() < 1e-12);
}

/// Clumps with random velocities and spins at the nodes of a grid in a box.
fn gas(
    name: &str,
    en: Real,
    mu: Real,
    n_side: usize,
) -> (demdeck::scene::Scene, demdeck::scene::plan::Plan) {
    let h = 0.006 * n_side as Real / 2.0 + 0.004;
    let deck = format!(
        "domain -0.1 0.1 -0.1 0.1 -0.1 0.1\ngravity 0 0 0\n{}\
         template g clump file g.txt minor 3 mm material gravel\n\
         wall box box -{h} {h} -{h} {h} -{h} {h} material steel\n\
         timestep 2 us\n",
        materials(en, mu, en, mu)
    );
    scene_of(name, &deck, &[("g.txt", GRAVEL10)])
}

fn fill(e: &mut Engine, n_side: usize, seed: u64) {
    let mut s = seed;
    let mut rnd = move || {
        // xorshift64*: a reproducible stream without a dependency.
        s ^= s >> 12;
        s ^= s << 25;
        s ^= s >> 27;
        (s.wrapping_mul(0x2545F4914F6CDD1D) >> 11) as Real / (1u64 << 53) as Real - 0.5
    };
    let off = 0.006 * (n_side as Real - 1.0) / 2.0;
    for i in 0..n_side {
        for j in 0..n_side {
            for k in 0..n_side {
                let x = vec3(i as Real, j as Real, k as Real) * 0.006 - Vec3::repeat(off);
                let q = Quat::from_euler_angles(6.0 * rnd(), 6.0 * rnd(), 6.0 * rnd());
                let v = vec3(rnd(), rnd(), rnd()) * 0.8;
                let w = vec3(rnd(), rnd(), rnd()) * 400.0;
                e.add_body(0, x, q, v, w);
            }
        }
    }
}

#[test]
fn elastic_frictionless_clump_gas_conserves_energy() {
    let (scene, plan) = gas("gas", 1.0, 0.0, 4);
    let mut e = Engine::new(&scene, &plan);
    fill(&mut e, 4, 7);
    e.step().unwrap();
    let e0 = e.kinetic_energy() + e.potential_energy();
    let mut collisions = 0;
    let mut worst: Real = 0.0;
    while e.time() < 0.05 {
        e.step().unwrap();
        collisions = collisions.max(e.contact_count());
        if e.steps() % 200 == 0 {
            let en = e.kinetic_energy() + e.potential_energy();
            worst = worst.max((en - e0).abs() / e0);
        }
    }
    let e1 = e.kinetic_energy() + e.potential_energy();
    let drift = (e1 - e0).abs() / e0;
    println!(
        "64 clumps, e_n = 1, mu = 0, 0.05 s ({} steps): energy {e0:.6e} -> {e1:.6e} J, drift {drift:.2e} (expected < 1e-3), worst sampled {worst:.2e}, momentum {:.2e}",
        e.steps(),
        e.bodies.momentum().norm()
    );
    assert!(collisions > 0);
    assert!(worst < 1e-3);
}

#[test]
fn clump_resting_on_a_plane_does_not_creep() {
    let deck = format!(
        "domain -1 1 -1 1 -1 1\ngravity 0 0 -9.81\n{}\
         template g clump file g.txt material gravel\n\
         wall floor plane point 0 0 0 normal 0 0 1 material steel\n\
         timestep 2 us\n",
        materials(0.8676, 0.5381, 0.3966, 0.5461)
    );
    let (scene, plan) = scene_of("rest", &deck, &[("g.txt", GRAVEL10)]);
    let mut e = Engine::new(&scene, &plan);
    let q = Quat::from_euler_angles(0.4, 0.2, 0.0);
    e.add_body(0, vec3(0.0, 0.0, 0.0035), q, Vec3::zeros(), Vec3::zeros());
    while e.time() < 0.5 {
        e.step().unwrap();
    }
    let (x0, q0) = (e.bodies.x[0], e.bodies.q[0]);
    let t0 = e.time();
    while e.time() < t0 + 0.5 {
        e.step().unwrap();
    }
    let dx = (e.bodies.x[0] - x0).norm();
    let dq = e.bodies.q[0].angle_to(&q0);
    println!(
        "after settling 0.5 s: displacement over the next 0.5 s {dx:.2e} m (expected < 1e-9), rotation {dq:.2e} rad, speed {:.2e} m/s, {} wall contacts",
        e.bodies.v[0].norm(),
        e.contact_count()
    );
    assert!(
        e.contact_count() >= 3,
        "a clump at rest stands on three points or more"
    );
    assert!(dx < 1e-9);
}

fn pour(threads: usize) -> (Vec<Vec3>, Vec<Quat>) {
    let deck = format!(
        "domain -0.05 0.05 -0.05 0.05 -0.01 0.2\ngravity 0 0 -9.81\nseed 3\n{}\
         template g clump file g.txt minor 2.5 mm material gravel\n\
         template s sphere diameter 2 mm material gravel\n\
         wall floor plane point 0 0 0 normal 0 0 1 material steel\n\
         wall cup cylinder axis z center 0 0 radius 15 mm extent 0 0.2 side inside material steel\n\
         insert bed pack region cylinder axis z center 0 0 radius 14.5 mm extent 0 60 mm template g fraction 0.9 template s fraction 0.1 count 320 velocity 0 0 -1\n\
         timestep auto\n",
        materials(0.8676, 0.5381, 0.3966, 0.5461)
    );
    let (scene, plan) = scene_of(&format!("det{threads}"), &deck, &[("g.txt", GRAVEL10)]);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut e = Engine::new(&scene, &plan);
        e.insert(0).unwrap();
        let x0: std::collections::HashMap<u64, Vec3> =
            (e.state.id.iter().copied()).zip(e.state.x.iter().copied()).collect();
        let mut contact_steps = 0;
        for _ in 0..10000 {
            e.step().unwrap();
            contact_steps += e.contact_count();
        }
        // From 1,024 members the bodies are re-sorted into cell order at neighbour builds:
        // every body keeps its own members, consecutive and in order, at the distances
        // they had when inserted.
        let ids = &e.state.id;
        assert!(e.bodies.id.windows(2).any(|w| w[0] > w[1]), "bodies were not reordered");
        for b in 0..e.bodies.len() {
            let m = e.bodies.first[b] as usize..e.bodies.first[b + 1] as usize;
            for i in m.start..m.end - 1 {
                assert_eq!(ids[i + 1], ids[i] + 1, "members of body {b} out of order");
                let now = (e.state.x[i + 1] - e.state.x[i]).norm();
                let then = (x0[&ids[i + 1]] - x0[&ids[i]]).norm();
                assert!((now - then).abs() < 1e-12, "body {b}: {now} m apart, was {then}");
            }
        }
        println!(
            "{threads} thread(s): {} bodies, {} members, {contact_steps} contact-steps until t = {:.4} s",
            e.bodies.len(),
            e.state.len(),
            e.time()
        );
        // Enough members for the body passes to split into several tasks (512 members each).
        assert!(e.state.len() > 2 * 512 && contact_steps > 1000);
        (e.state.x.clone(), e.bodies.q.clone())
    })
}

#[test]
fn clumps_are_bit_identical_with_one_and_two_threads() {
    let (x1, q1) = pour(1);
    let (x2, q2) = pour(2);
    let same = x1.len() == x2.len()
        && x1.iter().zip(&x2).all(|(a, b)| {
            a.iter()
                .zip(b.iter())
                .all(|(p, q)| p.to_bits() == q.to_bits())
        });
    let same_q = q1 == q2;
    println!("member positions bit-identical: {same}, orientations identical: {same_q}");
    assert!(same && same_q);
}
