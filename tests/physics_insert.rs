//! Insertion: random sequential placement without overlap, reported short when the region
//! is too small, deterministic, with template counts by mass fraction.

mod common;
use common::*;
use demdeck::engine::{Engine, InsertShort, place};
use demdeck::math::{Real, Vec3, vec3};
use demdeck::scene::{Aabb, Amount, Region, Scene};

fn scene(region: Region, amount: Amount) -> Scene {
    let mut b = SceneBuilder::new();
    let pom = b.material("pom", POM_DENSITY);
    b.contact(pom, pom, law(1e5, 0.8, 0.0, 0.0));
    let d5 = b.sphere("d5", 2.5e-3, pom);
    let d10 = b.sphere("d10", 5e-3, pom);
    b.insert(region, vec![(d5, 0.5), (d10, 0.5)], amount, Vec3::zeros());
    b.build(0.05).0
}

fn check_no_overlap(scene: &Scene, placed: &[(u16, Vec3)]) {
    let r = |t: u16| scene.templates[t as usize].radius;
    for (a, &(ta, xa)) in placed.iter().enumerate() {
        for &(tb, xb) in &placed[a + 1..] {
            let gap = (xa - xb).norm() - r(ta) - r(tb);
            assert!(gap >= 0.0, "overlap {gap} m");
        }
    }
}

#[test]
fn too_small_a_region_is_reported_short_and_never_overlaps() {
    let region = Region::Box(Aabb {
        lo: Vec3::zeros(),
        hi: vec3(0.02, 0.02, 0.02),
    });
    let s = scene(region, Amount::Count(200));
    let err = place(&s, 0, &[], &[]).unwrap_err();
    println!("placed {} of {} in a 2 cm cube", err.placed, err.requested);
    assert_eq!(err.requested, 200);
    assert!(err.placed > 0 && err.placed < 200);
    // The engine keeps what fit and says so.
    let plan = demdeck::scene::plan::Plan::from_scene(&s);
    let mut e = Engine::new(&s, &plan);
    assert_eq!(
        e.insert(0),
        Err(InsertShort {
            placed: err.placed,
            requested: 200
        })
    );
    let placed: Vec<(u16, Vec3)> = e
        .state
        .template
        .iter()
        .copied()
        .zip(e.state.x.iter().copied())
        .collect();
    check_no_overlap(&s, &placed);
    for &(t, x) in &placed {
        let r = s.templates[t as usize].radius;
        assert!(
            (0..3).all(|a| x[a] >= r && x[a] <= 0.02 - r),
            "sphere sticks out of the region: {x:?}"
        );
    }
}

#[test]
fn placement_is_deterministic_mixed_by_mass_and_avoids_existing_particles() {
    let region = Region::Cylinder {
        axis: 2,
        center: Vec3::zeros(),
        radius: 0.05,
        lo: 0.0,
        hi: 0.1,
    };
    let s = scene(region, Amount::Mass(0.05));
    let existing_x = vec![vec3(0.0, 0.0, 0.05), vec3(0.02, 0.0, 0.03)];
    let existing_r = vec![0.01, 0.01];
    let a = place(&s, 0, &existing_x, &existing_r).unwrap();
    let b = place(&s, 0, &existing_x, &existing_r).unwrap();
    assert_eq!(a, b, "placement must be reproducible");
    let mass = |t: u16| s.templates[t as usize].mass;
    let m5: Real = a.iter().filter(|p| p.0 == 0).map(|p| mass(p.0)).sum();
    let m10: Real = a.iter().filter(|p| p.0 == 1).map(|p| mass(p.0)).sum();
    println!("5 mm: {m5:.5} kg, 10 mm: {m10:.5} kg (expected 0.025 kg each, to one particle)");
    assert!((m5 - 0.025).abs() <= 0.5 * mass(0) && (m10 - 0.025).abs() <= 0.5 * mass(1));
    // Sizes interleaved, not in blocks.
    assert!(a[..a.len() / 2].iter().any(|p| p.0 == 1) && a[a.len() / 2..].iter().any(|p| p.0 == 0));
    check_no_overlap(&s, &a);
    for &(t, x) in &a {
        let r = s.templates[t as usize].radius;
        for (y, ry) in existing_x.iter().zip(&existing_r) {
            assert!((x - y).norm() >= r + ry, "overlaps an existing particle");
        }
    }
    // Count split by number fraction f_i / m_i, summing exactly.
    let c = scene(
        Region::Box(Aabb {
            lo: Vec3::zeros(),
            hi: vec3(0.2, 0.2, 0.2),
        }),
        Amount::Count(90),
    );
    let p = place(&c, 0, &[], &[]).unwrap();
    let n5 = p.iter().filter(|p| p.0 == 0).count();
    println!(
        "count 90 by equal mass: {n5} x 5 mm, {} x 10 mm (expected 80 and 10)",
        p.len() - n5
    );
    assert_eq!((n5, p.len()), (80, 90));
}
