//! Normal contact law: restitution, contact duration and peak overlap of single impacts
//! against the closed-form linear spring-dashpot solution (paper-notes.md).

mod common;
use common::*;
use demdeck::engine::Engine;
use demdeck::math::{Real, vec3};

#[test]
fn restitution_and_duration_of_a_wall_impact_match_e_n_and_t_n() {
    for en in [0.3, 0.6, 0.9] {
        let m = impact(en, 1e5, 2.5e-3, 1.0, 1.0 / 200.0).unwrap();
        println!(
            "e_n {en}: rebound/impact {:.5} (expected {en}, {:.3} %), duration {:.5e} s (t_n {:.5e} s, {:.3} %)",
            m.ratio,
            100.0 * rel(m.ratio, en),
            m.duration,
            m.tn,
            100.0 * rel(m.duration, m.tn)
        );
        assert!(rel(m.ratio, en) < 5e-3, "e_n {en}: measured {}", m.ratio);
        assert!(
            rel(m.duration, m.tn) < 2e-2,
            "e_n {en}: duration {} s vs t_n {} s",
            m.duration,
            m.tn
        );
    }
}

#[test]
fn paper_reference_impact_of_a_5_mm_pom_sphere() {
    let m = impact(0.8, 1e5, 2.5e-3, 0.99045, 1.0 / 200.0).unwrap();
    println!(
        "5 mm POM, e_n 0.80, k_n 1e5 N/m, 0.99045 m/s: t_n {:.5e} s (paper 9.6353e-5 s), measured \
         duration {:.5e} s, max overlap {:.5e} m (paper 2.7239e-5 m), rebound ratio {:.5}",
        m.tn, m.duration, m.max_overlap, m.ratio
    );
    assert!(
        rel(m.duration, 9.6353e-5) < 1e-2,
        "duration {} s",
        m.duration
    );
    assert!(
        rel(m.max_overlap, 2.7239e-5) < 1e-2,
        "max overlap {} m",
        m.max_overlap
    );
    assert!(rel(m.ratio, 0.8) < 5e-3, "rebound ratio {}", m.ratio);
}

#[test]
fn head_on_collision_of_unequal_spheres_conserves_momentum_and_reproduces_e_n() {
    let en = 0.6;
    let mut b = SceneBuilder::new();
    let pom = b.material("pom", POM_DENSITY);
    b.contact(pom, pom, law(1e5, en, 0.0, 0.0));
    let small = b.sphere("d5", 2.5e-3, pom);
    let big = b.sphere("d10", 5e-3, pom);
    let (scene, plan) = b.build(1.0 / 200.0);
    let mut e = Engine::new(&scene, &plan);
    let (va, vb) = (1.0, -0.4);
    e.add_particle(
        small,
        vec3(-2.6e-3, 0.0, 0.0),
        vec3(va, 0.0, 0.0),
        vec3(0.0, 0.0, 0.0),
    );
    e.add_particle(
        big,
        vec3(5.1e-3, 0.0, 0.0),
        vec3(vb, 0.0, 0.0),
        vec3(0.0, 0.0, 0.0),
    );
    let momentum = |e: &Engine| e.state.mass[0] * e.state.v[0].x + e.state.mass[1] * e.state.v[1].x;
    let p0 = momentum(&e);
    let mut worst: Real = 0.0;
    let mut touched = false;
    loop {
        e.step().unwrap();
        worst = worst.max(rel(momentum(&e), p0));
        touched |= e.contact_count() > 0;
        if touched && e.contact_count() == 0 {
            break;
        }
        assert!(e.steps() < 100_000);
    }
    let ratio = -(e.state.v[1].x - e.state.v[0].x) / (vb - va);
    println!(
        "momentum drift {worst:.3e} (limit 1e-12), restitution {ratio:.5} (expected {en}, {:.3} %)",
        100.0 * rel(ratio, en)
    );
    assert!(worst < 1e-12);
    assert!(rel(ratio, en) < 5e-3);
}

#[test]
fn too_large_a_time_step_stops_with_a_diagnostic_naming_it() {
    let mut b = SceneBuilder::new();
    let pom = b.material("pom", POM_DENSITY);
    let steel = b.material("steel", 7850.0);
    b.contact(pom, steel, law(1e5, 0.9, 0.0, 0.0));
    let t = b.sphere("s", 2.5e-3, pom);
    b.wall("floor", floor(), steel);
    let (scene, plan) = b.build(1.2);
    let mut e = Engine::new(&scene, &plan);
    // 5 m/s moves 0.55 mm (11 % of the diameter) per step: deep into the wall at once.
    e.add_particle(
        t,
        vec3(0.0, 0.0, 2.55e-3),
        vec3(0.0, 0.0, -5.0),
        vec3(0.0, 0.0, 0.0),
    );
    let err = (0..1000)
        .find_map(|_| e.step().err())
        .expect("the guard must stop this run");
    let text = format!("{} / {}", err.message, err.help.clone().unwrap_or_default());
    println!("{text}");
    assert!(
        text.contains("particle 0") && text.contains("wall floor"),
        "{text}"
    );
    assert!(
        text.contains("t_n") && text.contains("timestep auto"),
        "{text}"
    );
}

/// Rebound ratio of a sphere sent along +x at 1 m/s against `shape` (no gravity), or
/// `None` if it never touches within 20 ms.
fn bounce(
    shape: demdeck::scene::WallShape,
    x0: demdeck::math::Vec3,
    limit_force: bool,
) -> Option<Real> {
    let mut b = SceneBuilder::new();
    let pom = b.material("pom", POM_DENSITY);
    let steel = b.material("steel", 7850.0);
    let mut l = law(1e5, 0.5, 0.0, 0.0);
    l.limit_force = limit_force;
    b.contact(pom, steel, l);
    let t = b.sphere("s", 2.5e-3, pom);
    b.wall("w", shape, steel);
    let (scene, plan) = b.build(1.0 / 200.0);
    let mut e = Engine::new(&scene, &plan);
    e.add_particle(t, x0, vec3(1.0, 0.0, 0.0), vec3(0.0, 0.0, 0.0));
    let mut touched = false;
    while e.time() < 0.02 {
        e.step().unwrap();
        touched |= e.touches_wall(0);
        if touched && !e.touches_wall(0) {
            return Some(-e.state.v[0].x);
        }
    }
    None
}

#[test]
fn cylinder_walls_reflect_inside_and_outside_within_their_extent_and_limit_force_raises_e() {
    use demdeck::math::Vec3;
    use demdeck::scene::{Side, WallShape};
    let cyl = |side| WallShape::Cylinder {
        axis: 2,
        center: Vec3::zeros(),
        radius: 0.01,
        lo: -0.01,
        hi: 0.01,
        side,
    };
    let inside = bounce(cyl(Side::Inside), vec3(0.005, 0.0, 0.0), false).expect("inside wall");
    let outside = bounce(cyl(Side::Outside), vec3(-0.015, 0.0, 0.0), false).expect("outside wall");
    // 4 mm beyond the rim (more than the radius): no contact; 2 mm beyond: the rim edge.
    let beyond = bounce(cyl(Side::Inside), vec3(0.005, 0.0, 0.014), false);
    let rim = bounce(cyl(Side::Inside), vec3(0.005, 0.0, 0.012), false);
    let clamped = bounce(floor_x(), vec3(-0.005, 0.0, 0.0), true).expect("plane");
    let plain = bounce(floor_x(), vec3(-0.005, 0.0, 0.0), false).expect("plane");
    println!(
        "e_n 0.5: cylinder inside {inside:.4}, outside {outside:.4}, beyond the extent {beyond:?}; \
         plane with limit_force {clamped:.4} vs plain dashpot {plain:.4}"
    );
    assert!(rel(inside, 0.5) < 5e-3 && rel(outside, 0.5) < 5e-3 && rel(plain, 0.5) < 5e-3);
    assert!(
        beyond.is_none(),
        "a cylinder has no contact farther than r beyond lo..hi"
    );
    assert!(
        rim.is_some(),
        "a sphere passing within r of the rim touches the rim edge"
    );
    assert!(
        clamped > plain + 0.01,
        "clamping the attractive dashpot force raises the restitution"
    );
}

/// A plane at x = 0 facing -x (particles on the negative side).
fn floor_x() -> demdeck::scene::WallShape {
    demdeck::scene::WallShape::Plane {
        point: vec3(0.0, 0.0, 0.0),
        normal: vec3(-1.0, 0.0, 0.0),
    }
}
