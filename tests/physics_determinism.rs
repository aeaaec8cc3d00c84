//! Determinism: the same scene gives bit-identical trajectories with 1 and 2 threads.

mod common;
use common::*;
use demdeck::engine::Engine;
use demdeck::math::{Vec3, vec3};
use demdeck::scene::{Amount, Region, Side, WallShape};
use rand::{RngExt, SeedableRng};

/// Pour `count` spheres of two sizes into a cylinder with friction and rolling friction
/// for `steps` steps; with `ahead` every step but the last is [`Engine::step_ahead`]. Also
/// returns how many steps drifted ahead.
fn pour(
    threads: usize,
    count: usize,
    steps: usize,
    ahead: bool,
) -> (Vec<Vec3>, Vec<Vec3>, Vec<Vec3>, u64, usize, usize, usize) {
    let mut b = SceneBuilder::new();
    let pom = b.material("pom", POM_DENSITY);
    let steel = b.material("steel", 7850.0);
    b.contact(pom, pom, law(1e5, 0.8, 0.3, 4e-5));
    b.contact(pom, steel, law(1e5, 0.7, 0.4, 6e-5));
    let d5 = b.sphere("d5", 2.5e-3, pom);
    let d7 = b.sphere("d7", 3.5e-3, pom);
    let cyl = |radius, side: Side| WallShape::Cylinder {
        axis: 2,
        center: Vec3::zeros(),
        radius,
        lo: 0.0,
        hi: 0.2,
        side,
    };
    b.wall("floor", floor(), steel);
    b.wall("tube", cyl(0.05, Side::Inside), steel);
    b.gravity(vec3(0.0, 0.0, -9.81));
    b.domain(vec3(-0.06, -0.06, -0.01), vec3(0.06, 0.06, 0.3));
    let region = Region::Cylinder {
        axis: 2,
        center: Vec3::zeros(),
        radius: 0.05,
        lo: 0.0,
        hi: 0.25,
    };
    b.insert(
        region,
        vec![(d5, 0.5), (d7, 0.5)],
        Amount::Count(count),
        vec3(0.3, 0.0, -1.0),
    );
    let (scene, plan) = b.build(1.0 / 20.0);
    in_pool(threads, || {
        let mut e = Engine::new(&scene, &plan);
        e.insert(0).unwrap();
        // Random velocities, so that the pour collides everywhere from the start.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for v in &mut e.state.v {
            *v += vec3(
                rng.random::<f64>() - 0.5,
                rng.random::<f64>() - 0.5,
                rng.random::<f64>() - 0.5,
            );
        }
        let (mut contacts, mut drifted) = (0, 0);
        for k in 0..steps {
            if ahead && k + 1 < steps {
                e.step_ahead().unwrap();
            } else {
                e.step().unwrap();
            }
            contacts += e.contact_count();
            drifted += e.is_ahead() as usize;
        }
        let (x, v, w, passes) = trajectory(&e);
        (x, v, w, passes, contacts, e.force_zones(), drifted)
    })
}

/// 1 and 2 threads, bit for bit; the 2-thread run must split `passes` passes per step
/// across threads (from `ZONED_FROM` particles the first half-kick and the two zoned force
/// passes; none below, exactly). So must both stepping ahead, which the zoned pass run in
/// parallel does at every step but the last (a split pass less per step: the drift is in
/// the force pass), the sequential pass never.
fn same_with_one_and_two_threads(count: usize, steps: usize, passes: u64, zones: usize) {
    let (x1, v1, w1, p1, c1, z1, d1) = pour(1, count, steps, false);
    let (x2, v2, w2, p2, c2, z2, d2) = pour(2, count, steps, false);
    assert_eq!((z1, z2), (zones, zones), "zones of the force pass");
    println!(
        "{} particles, {c1} contact-steps; parallel passes: {p1} (1 thread), {p2} (2 threads)",
        x1.len()
    );
    assert_eq!(x1.len(), count);
    assert_eq!(p1, 0);
    assert!(
        p2 >= passes * steps as u64,
        "the 2-thread run split only {p2} passes"
    );
    if passes == 0 {
        assert_eq!(p2, 0, "a scene below ZONED_FROM split a pass");
    }
    // At least one contact per 400 particle-steps.
    assert!(c1 > count * steps / 400, "the pour must collide");
    assert_eq!(c1, c2);
    assert_eq!((d1, d2), (0, 0), "stepped ahead unasked");
    let bits = |a: &[Vec3]| {
        a.iter()
            .flat_map(|v| v.iter().map(|c| c.to_bits()))
            .collect::<Vec<u64>>()
    };
    assert!(bits(&x1) == bits(&x2), "positions differ");
    assert!(bits(&v1) == bits(&v2), "velocities differ");
    assert!(bits(&w1) == bits(&w2), "angular velocities differ");
    for threads in [1, 2] {
        let (xa, va, wa, pa, ca, _, da) = pour(threads, count, steps, true);
        let ahead = if threads > 1 && passes > 0 {
            steps - 1
        } else {
            0
        };
        assert_eq!(da, ahead, "steps that drifted ahead ({threads} threads)");
        let split = if threads == 1 { 0 } else { p2 - ahead as u64 };
        assert_eq!(pa, split, "split passes stepping ahead ({threads} threads)");
        assert_eq!(c1, ca);
        assert!(
            bits(&x1) == bits(&xa),
            "positions differ stepping ahead ({threads} threads)"
        );
        assert!(
            bits(&v1) == bits(&va),
            "velocities differ stepping ahead ({threads} threads)"
        );
        assert!(
            bits(&w1) == bits(&wa),
            "angular velocities differ stepping ahead ({threads} threads)"
        );
    }
}

/// Below `ZONED_FROM` particles nothing is split (an idle worker only slows the main one).
#[test]
fn small_scenes_run_on_one_thread_whatever_the_thread_count() {
    same_with_one_and_two_threads(demdeck::engine::neighbor::ZONED_FROM - 100, 4000, 0, 1);
}

/// From `ZONED_FROM` particles the rows are re-sorted at every neighbour build and the
/// force pass runs zoned, in parallel at 2 threads: with two zones, and with four.
#[test]
fn reordered_zoned_scenes_are_bit_identical_with_one_and_two_threads() {
    use demdeck::engine::neighbor::{ZONED_FROM, ZONES, zone_count};
    assert_eq!(demdeck::engine::REORDER_FROM, ZONED_FROM);
    assert_eq!(zone_count(2000), 2);
    same_with_one_and_two_threads(2000, 3000, 3, 2);
    assert_eq!(zone_count(4 * ZONED_FROM + 500), ZONES);
    same_with_one_and_two_threads(4 * ZONED_FROM + 500, 600, 3, ZONES);
}
