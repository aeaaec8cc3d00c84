//! Energy conservation: an elastic (e_n = 1), frictionless gas of spheres in a box under
//! gravity keeps kinetic + gravitational + elastic energy constant (velocity Verlet).

mod common;
use common::*;
use demdeck::engine::Engine;
use demdeck::math::{Real, vec3};
use demdeck::scene::{Aabb, Amount, Region, WallShape};
use rand::{RngExt, SeedableRng};

#[test]
fn elastic_frictionless_gas_in_a_box_conserves_total_energy() {
    let mut b = SceneBuilder::new();
    let pom = b.material("pom", POM_DENSITY);
    let acrylic = b.material("acrylic", 1200.0);
    b.contact(pom, pom, law(1e5, 1.0, 0.0, 0.0));
    b.contact(pom, acrylic, law(1e5, 1.0, 0.0, 0.0));
    let t = b.sphere("d5", 2.5e-3, pom);
    let bx = Aabb {
        lo: vec3(0.0, 0.0, 0.0),
        hi: vec3(0.05, 0.05, 0.05),
    };
    b.wall("box", WallShape::Box(bx), acrylic);
    b.gravity(vec3(0.0, 0.0, -9.81));
    b.insert(
        Region::Box(bx),
        vec![(t, 1.0)],
        Amount::Count(500),
        vec3(0.0, 0.0, 0.0),
    );
    let (scene, plan) = b.build(1.0 / 50.0);
    let mut e = Engine::new(&scene, &plan);
    assert_eq!(e.insert(0).unwrap(), 500);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for v in &mut e.state.v {
        *v = vec3(
            rng.random::<Real>() - 0.5,
            rng.random::<Real>() - 0.5,
            rng.random::<Real>() - 0.5,
        );
    }
    let total = |e: &Engine| e.kinetic_energy() + e.potential_energy();
    e.step().unwrap();
    let e0 = total(&e);
    let (mut worst, mut contacts) = (0.0f64, 0usize);
    for s in 0..100_000 {
        e.step().unwrap();
        contacts += e.contact_count();
        if s % 100 == 0 {
            worst = worst.max(rel(total(&e), e0));
        }
    }
    let drift = rel(total(&e), e0);
    println!(
        "500 spheres, 1e5 steps of t_n/50: total energy {e0:.6e} J -> {:.6e} J, drift {drift:.3e}, \
         largest deviation {worst:.3e} (limit 1e-3); {:.1} contacts per step on average; {}",
        total(&e),
        contacts as Real / 1e5,
        e.counters()
    );
    assert!(contacts > 100_000, "the gas must collide");
    assert!(worst < 1e-3);
}
