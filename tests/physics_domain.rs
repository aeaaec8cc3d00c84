//! Particles leaving the domain are deleted (as LIGGGHTS deletes lost atoms) without
//! disturbing the others: the tangential history of the survivors' contacts is remapped.

mod common;
use common::*;
use demdeck::engine::Engine;
use demdeck::math::{Vec3, vec3};

/// An oblique frictional collision of B and C (sticking spring loaded mid-contact); with
/// `with_leaver`, particle 0 crosses the domain boundary in the middle of that contact.
fn oblique(with_leaver: bool) -> (Vec<Vec3>, Vec<Vec3>, Vec<Vec3>, u64) {
    let mut b = SceneBuilder::new();
    let pom = b.material("pom", POM_DENSITY);
    b.contact(pom, pom, law(1e3, 0.9, 0.8, 0.0));
    let t = b.sphere("d5", 2.5e-3, pom);
    b.domain(vec3(-0.1, -0.1, -0.1), vec3(0.1, 0.1, 0.1));
    let (scene, plan) = b.build(1.0 / 100.0);
    let tn = plan.pair(t, t).unwrap().tn;
    let mut e = Engine::new(&scene, &plan);
    if with_leaver {
        // Crosses x = 0.1 after 0.6 t_n, i.e. half-way through the B-C contact.
        e.add_particle(
            t,
            vec3(0.09, 0.05, 0.0),
            vec3(0.01 / (0.6 * tn), 0.0, 0.0),
            Vec3::zeros(),
        );
    }
    e.add_particle(
        t,
        vec3(-2.5e-3, 0.0, 0.0),
        vec3(0.05, 0.02, 0.0),
        Vec3::zeros(),
    );
    e.add_particle(
        t,
        vec3(2.51e-3, 0.0, 0.0),
        vec3(-0.05, -0.02, 0.0),
        Vec3::zeros(),
    );
    while e.time() < 2.0 * tn {
        e.step().unwrap();
    }
    let s = &e.state;
    (s.x.clone(), s.v.clone(), s.w.clone(), e.lost())
}

#[test]
fn leaving_particle_is_removed_and_the_others_contact_history_survives() {
    let (x1, v1, w1, lost1) = oblique(true);
    let (x2, v2, w2, lost2) = oblique(false);
    println!(
        "lost {lost1} (expected 1), {} left; spin after the oblique collision {:.4e} rad/s",
        x1.len(),
        w2[0].z
    );
    assert_eq!((lost1, lost2, x1.len()), (1, 0, 2));
    assert!(w2[0].z.abs() > 1.0, "friction must spin the spheres");
    let bits = |a: &[Vec3]| {
        a.iter()
            .flat_map(|v| v.iter().map(|c| c.to_bits()))
            .collect::<Vec<u64>>()
    };
    assert!(bits(&x1) == bits(&x2) && bits(&v1) == bits(&v2) && bits(&w1) == bits(&w2));
}
