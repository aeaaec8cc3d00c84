//! Periodic boundaries: a pair across the boundary acts as the same pair in the middle, a
//! sphere crosses and keeps its velocity, an elastic gas conserves energy, runs are
//! deterministic across threads, and a too short period is refused.

mod common;
use common::*;
use demdeck::engine::Engine;
use demdeck::math::{Real, Vec3, vec3};
use demdeck::scene::plan::Plan;
use demdeck::scene::{Amount, Region, Scene, WallShape};
use rand::{RngExt, SeedableRng};

const R: Real = 2.5e-3;
/// Period along x: 2^-5 m, so that the positions below are exact binary fractions.
const L: Real = 0.03125;
const U: Real = 1.0 / 262144.0;

/// POM spheres of radius `r` in a domain periodic along `axes`, x and y over [0, L).
fn periodic_scene(axes: [bool; 3], en: Real, mu: Real, r: Real) -> (Scene, Plan) {
    let mut b = SceneBuilder::new();
    let pom = b.material("pom", POM_DENSITY);
    b.contact(pom, pom, law(1e5, en, mu, 0.0));
    b.sphere("s", r, pom);
    b.domain(vec3(0.0, 0.0, 0.0), vec3(L, L, L));
    let (mut scene, plan) = b.build(1.0 / 50.0);
    scene.periodic = axes;
    (scene, plan)
}

/// Collide two spheres at centres `a`, `b` (`a` on the +x side, moving towards each other with a sliding
/// component); the per-step force on the first sphere and its final velocity.
fn collide(scene: &Scene, plan: &Plan, a: Vec3, b: Vec3) -> (Vec<(Vec3, Vec3)>, Vec3) {
    let mut e = Engine::new(scene, plan);
    e.add_particle(0, a, vec3(-0.2, 0.05, 0.0), Vec3::zeros());
    e.add_particle(0, b, vec3(0.2, -0.05, 0.01), Vec3::zeros());
    let mut f = Vec::new();
    for _ in 0..200 {
        e.step().unwrap();
        f.push((e.state.f[0], e.state.torque[0]));
    }
    (f, e.state.v[0])
}

#[test]
fn pair_across_the_boundary_acts_as_the_same_pair_in_the_middle() {
    let (scene, plan) = periodic_scene([true, false, false], 0.7, 0.3, R);
    // Centres 1307 U = 4.986 mm apart along x (overlap 14 um), exact in binary.
    let y = vec3(0.0, 0.01, 0.01);
    let across = collide(
        &scene,
        &plan,
        vec3(128.0 * U, 0.0, 0.0) + y,
        vec3(7013.0 * U, 0.0, 0.0) + y,
    );
    let middle = collide(
        &scene,
        &plan,
        vec3(4224.0 * U, 0.0, 0.0) + y,
        vec3(2917.0 * U, 0.0, 0.0) + y,
    );
    let first_same = across.0[0] == middle.0[0];
    let scale = middle.0.iter().map(|(f, _)| f.norm()).fold(0.0, Real::max);
    let tscale = middle.0.iter().map(|(_, t)| t.norm()).fold(0.0, Real::max);
    let dev = across
        .0
        .iter()
        .zip(&middle.0)
        .map(|((fa, ta), (fm, tm))| ((fa - fm).norm() / scale).max((ta - tm).norm() / tscale))
        .fold(0.0, Real::max);
    println!(
        "first step bit-identical: {first_same}; largest force/torque deviation over the \
         collision {dev:.2e} of the peak ({scale:.4e} N); rebound velocity across {:?}, middle {:?}",
        across.1, middle.1
    );
    assert!(scale > 0.5, "the spheres did not collide");
    assert!(middle.1.x > 0.0, "no rebound");
    assert!(first_same, "{:?} != {:?}", across.0[0], middle.0[0]);
    assert!(dev < 1e-12);
    assert!(((across.1 - middle.1).norm() / middle.1.norm()) < 1e-12);
}

#[test]
fn sphere_crosses_the_boundary_and_keeps_its_velocity() {
    let (scene, plan) = periodic_scene([true, true, false], 0.7, 0.3, R);
    let mut e = Engine::new(&scene, &plan);
    let (x0, v) = (vec3(L - 1e-4, 2e-4, 0.01), vec3(1.0, -0.3, 0.0));
    e.add_particle(0, x0, v, Vec3::zeros());
    let mut crossed = 0;
    let mut prev = x0;
    while e.time() < 5e-3 {
        e.step().unwrap();
        let x = e.state.x[0];
        crossed += ((x - prev).norm() > 0.5 * L) as usize;
        prev = x;
    }
    let expected = x0 + v * e.time() - vec3(L, -L, 0.0);
    let x = e.state.x[0];
    println!(
        "crossed {crossed} boundaries; at {x:?} (expected {expected:?}), velocity {:?}, lost {}",
        e.state.v[0],
        e.lost()
    );
    assert_eq!(crossed, 2, "x and y each wrap once");
    assert_eq!(e.lost(), 0);
    assert_eq!(e.state.v[0], v);
    assert!((x - expected).norm() < 1e-12);
    assert!((0..2).all(|a| x[a] >= 0.0 && x[a] < L));
}

#[test]
fn elastic_gas_periodic_in_x_and_y_conserves_energy() {
    // e_n = 1, mu = 0, gravity, between a floor and a lid, wrapping in x and y.
    let (mut scene, plan) = {
        let mut b = SceneBuilder::new();
        let pom = b.material("pom", POM_DENSITY);
        b.contact(pom, pom, law(1e5, 1.0, 0.0, 0.0));
        b.sphere("s", R, pom);
        b.wall("floor", floor(), pom);
        let lid = WallShape::Plane {
            point: vec3(0.0, 0.0, L),
            normal: vec3(0.0, 0.0, -1.0),
        };
        b.wall("lid", lid, pom);
        b.gravity(vec3(0.0, 0.0, -9.81));
        b.domain(vec3(0.0, 0.0, -0.01), vec3(L, L, L + 0.01));
        b.build(1.0 / 50.0)
    };
    scene.periodic = [true, true, false];
    let mut e = Engine::new(&scene, &plan);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let cell = L / 4.0;
    for k in 0..48 {
        let c = vec3((k % 4) as Real, ((k / 4) % 4) as Real, (k / 16) as Real);
        let x = (c + vec3(0.5, 0.5, 0.5)) * cell + vec3(0.0, 0.0, 0.002);
        let v = Vec3::from_fn(|_, _| rng.random::<Real>() - 0.5);
        e.add_particle(0, x, v, Vec3::zeros());
    }
    e.step().unwrap();
    let energy = |e: &Engine| e.kinetic_energy() + e.potential_energy();
    let e0 = energy(&e);
    let (mut dev, mut wraps, mut contacts) = (0.0, 0, 0);
    let mut prev = e.state.x.clone();
    for _ in 0..20_000 {
        e.step().unwrap();
        dev = Real::max(dev, (energy(&e) - e0).abs() / e0);
        contacts += e.contact_count();
        wraps += (e.state.x.iter().zip(&prev))
            .filter(|(a, b)| (*a - *b).norm() > 0.5 * L)
            .count();
        prev.copy_from_slice(&e.state.x);
    }
    println!(
        "energy {e0:.6e} J, largest relative deviation {dev:.2e} over 2e4 steps; {wraps} \
         boundary crossings, {contacts} contact-steps, {} particles lost",
        e.lost()
    );
    assert!(wraps > 10 && contacts > 1000, "the gas hardly moved");
    assert_eq!(e.lost(), 0);
    assert!(dev < 1e-3);
}

fn periodic_bed(threads: usize) -> (Vec<Vec3>, Vec<Vec3>, Vec<Vec3>, u64) {
    let mut b = SceneBuilder::new();
    let pom = b.material("pom", POM_DENSITY);
    b.contact(pom, pom, law(1e5, 0.8, 0.3, 4e-5));
    let s = b.sphere("d4", 2e-3, pom);
    b.wall("floor", floor(), pom);
    b.gravity(vec3(0.0, 0.0, -9.81));
    b.domain(vec3(0.0, 0.0, -0.01), vec3(0.06, 0.06, 0.1));
    let region = Region::Box(demdeck::scene::Aabb {
        lo: vec3(0.0, 0.0, 0.0),
        hi: vec3(0.06, 0.06, 0.05),
    });
    b.insert(
        region,
        vec![(s, 1.0)],
        Amount::Count(1100),
        vec3(0.0, 0.0, -0.5),
    );
    let (mut scene, plan) = b.build(1.0 / 20.0);
    scene.periodic = [true, true, false];
    in_pool(threads, || {
        let mut e = Engine::new(&scene, &plan);
        assert_eq!(e.insert(0), Ok(1100));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for v in &mut e.state.v {
            *v += Vec3::from_fn(|_, _| rng.random::<Real>() - 0.5);
        }
        for _ in 0..3000 {
            e.step().unwrap();
        }
        trajectory(&e)
    })
}

#[test]
fn periodic_runs_are_bit_identical_with_one_and_two_threads() {
    let (x1, v1, w1, _) = periodic_bed(1);
    let (x2, v2, w2, p2) = periodic_bed(2);
    let same = x1 == x2 && v1 == v2 && w1 == w2;
    println!("2 threads: {p2} split passes; identical: {same}");
    assert!(p2 > 0);
    assert!(same, "trajectories differ between 1 and 2 threads");
}

#[test]
fn period_shorter_than_three_cells_is_refused() {
    // Cells of 2 r + skin = 6 mm: a period of 17 mm holds only two.
    let (mut scene, plan) = periodic_scene([false, true, false], 0.7, 0.3, R);
    scene.domain.hi.y = 0.017;
    let err = Engine::try_new(&scene, &plan).err().expect("accepted");
    println!("{}", err.message);
    assert!(err.message.contains("periodic axis y"), "{}", err.message);
    scene.domain.hi.y = 0.0181;
    assert!(
        Engine::try_new(&scene, &plan).is_ok(),
        "3 cells of 6 mm fit in 18.1 mm"
    );
}

#[test]
fn insertion_over_a_periodic_boundary_places_no_overlapping_images() {
    // The region sticks out of the period on both sides: centres wrap, and no pair may
    // overlap through the boundary.
    let (mut scene, plan) = periodic_scene([true, true, false], 0.7, 0.3, R);
    let region = Region::Box(demdeck::scene::Aabb {
        lo: vec3(-0.01, -0.01, 0.0),
        hi: vec3(L + 0.01, L + 0.01, L),
    });
    scene.inserts.push(demdeck::scene::Insert {
        name: "fill".into(),
        region,
        mix: vec![(0, 1.0)],
        amount: Amount::Count(60),
        velocity: Vec3::zeros(),
        span: Default::default(),
    });
    let mut e = Engine::new(&scene, &plan);
    assert_eq!(e.insert(0), Ok(60));
    let per = demdeck::engine::Periodic::new(&scene);
    let x = &e.state.x;
    let mut closest = Real::INFINITY;
    for i in 0..x.len() {
        assert!(x[i].x >= 0.0 && x[i].x < L && x[i].y >= 0.0 && x[i].y < L);
        for j in i + 1..x.len() {
            closest = closest.min(per.image(x[i] - x[j]).norm());
        }
    }
    println!(
        "closest pair (minimum image) {closest:.4e} m, diameter {:.4e} m",
        2.0 * R
    );
    assert!(closest >= 2.0 * R);
}
