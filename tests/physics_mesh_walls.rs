//! Mesh walls against their primitive twins: impacts and rolling on a two-triangle square
//! (also over its shared diagonal), a wire screen that holds or passes spheres, and a
//! rotating faceted drum that drags a sphere like the primitive cylinder.

mod common;
use common::*;
use demdeck::engine::Engine;
use demdeck::math::{Real, Vec3, vec3};
use demdeck::scene::motion::{Motion, MotionKind};
use demdeck::scene::plan::Plan;
use demdeck::scene::stl::{self, Mesh};
use demdeck::scene::{Scene, Side, WallShape};
use std::f64::consts::PI;
use std::sync::Arc;

const G: Real = 9.81;
const KN: Real = 1e5;

fn mesh(m: Mesh) -> WallShape {
    WallShape::Mesh {
        mesh: Arc::new(m),
        file: "test".into(),
    }
}

/// A 20 mm square at z = 0 as two triangles; their shared diagonal runs along x = y.
fn square() -> WallShape {
    mesh(stl::rectangle(
        vec3(-0.01, -0.01, 0.0),
        vec3(0.02, 0.0, 0.0),
        vec3(0.0, 0.02, 0.0),
    ))
}

fn scene_with(shape: WallShape, r: Real, en: Real, mu: Real, g: Real) -> (Scene, Plan) {
    let mut b = SceneBuilder::new();
    let pom = b.material("pom", POM_DENSITY);
    let steel = b.material("steel", 7850.0);
    b.contact(pom, steel, law(KN, en, mu, 0.0));
    b.sphere("s", r, pom);
    b.wall("wall", shape, steel);
    b.gravity(vec3(0.0, 0.0, -g));
    b.build(1.0 / 50.0)
}

/// Rebound ratio of a sphere hitting the wall at 0.5 m/s at (x, y), and the most contacts
/// seen at once during the impact.
fn rebound(shape: WallShape, x: Real, y: Real) -> (Real, usize) {
    let r = 2.5e-3;
    let (scene, plan) = scene_with(shape, r, 0.8, 0.3, 0.0);
    let mut e = Engine::new(&scene, &plan);
    let v0 = 0.5;
    e.add_particle(0, vec3(x, y, r + 1e-5), vec3(0.0, 0.0, -v0), Vec3::zeros());
    let (mut touched, mut most) = (false, 0);
    while !touched || e.touches_wall(0) {
        e.step().unwrap();
        touched |= e.touches_wall(0);
        most = most.max(e.contact_count());
        assert!(e.time() < 0.01, "no rebound");
    }
    (e.state.v[0].z / v0, most)
}

#[test]
fn sphere_bounces_on_a_two_triangle_square_as_on_a_plane_also_over_the_diagonal() {
    let (plane, _) = rebound(floor(), 0.003, -0.002);
    for (x, y, what) in [
        (0.003, -0.002, "inside a triangle"),
        (0.001, 0.001, "on the diagonal"),
    ] {
        let (e, most) = rebound(square(), x, y);
        println!(
            "{what}: rebound ratio {e:.6} (plane {plane:.6}, {:.2e} relative), at most {most} \
             contact(s) at once",
            rel(e, plane)
        );
        assert!(rel(e, plane) < 5e-3);
        assert_eq!(
            most, 1,
            "{what}: the diagonal must not add a second contact"
        );
    }
}

#[test]
fn sphere_rolls_across_the_diagonal_as_on_a_plane() {
    // Rolling without slip at 0.1 m/s, crossing the diagonal at x = y = 2 mm after 70 ms.
    let r = 2.5e-3;
    let run = |shape: WallShape| {
        let (scene, plan) = scene_with(shape, r, 0.5, 0.4, G);
        let m = scene.templates[0].mass;
        let d = r - m * G / KN;
        let mut e = Engine::new(&scene, &plan);
        let v = 0.1;
        e.add_particle(
            0,
            vec3(-0.005, 0.002, d),
            vec3(v, 0.0, 0.0),
            vec3(0.0, v / d, 0.0),
        );
        let mut out = Vec::new();
        while e.time() < 0.1 {
            e.step().unwrap();
            out.push((e.state.x[0], e.state.v[0], e.state.w[0]));
        }
        out
    };
    let (plane, tri) = (run(floor()), run(square()));
    let crossed = tri
        .iter()
        .position(|(x, _, _)| x.x > x.y)
        .expect("never crossed");
    let dev = plane
        .iter()
        .zip(&tri)
        .map(|(p, t)| (p.1 - t.1).norm() / p.1.norm())
        .fold(0.0, Real::max);
    let jump = tri
        .windows(2)
        .map(|w| (w[1].1 - w[0].1).norm() / w[0].1.norm())
        .fold(0.0, Real::max);
    println!(
        "crossed the diagonal at step {crossed}; largest velocity deviation from the plane \
         {dev:.2e} relative, largest step-to-step change {jump:.2e} relative, final x {:.6} \
         (plane {:.6})",
        tri.last().unwrap().0.x,
        plane.last().unwrap().0.x
    );
    assert!(crossed > 100);
    assert!(dev < 1e-6, "velocity deviates from the plane by {dev:.2e}");
    assert!(jump < 1e-6, "velocity jumps by {jump:.2e}");
}

/// The study's POM screen: 8 mm apertures, 1.5 mm wires (square section), mid-plane z = 0;
/// wires at x, y = +-4.75 mm around the centre aperture.
fn screen() -> (WallShape, Real, Real) {
    let (a, w) = (8e-3, 1.5e-3);
    let m = stl::screen(a, w, w, (-0.02, 0.02), (-0.02, 0.02), 0.0);
    (mesh(m), a + w, 0.5 * w)
}

/// Drop a sphere of radius `r` from rest at (x, y, z) onto the screen; after 0.15 s its
/// centre and speed, and the most contacts seen at once after the first 50 ms.
fn on_screen(r: Real, x: Real, y: Real, z: Real) -> (Vec3, Real, usize) {
    let (shape, _, _) = screen();
    let (scene, plan) = scene_with(shape, r, 0.5, 0.3, G);
    let mut e = Engine::new(&scene, &plan);
    e.add_particle(0, vec3(x, y, z), Vec3::zeros(), Vec3::zeros());
    let mut most = 0;
    while e.time() < 0.15 {
        e.step().unwrap();
        if e.time() > 0.05 {
            most = most.max(e.contact_count());
        }
    }
    (e.state.x[0], e.state.v[0].norm(), most)
}

#[test]
fn screen_holds_spheres_on_crossings_and_over_apertures_and_passes_small_ones() {
    let (_, pitch, top) = screen();
    // A 5 mm sphere on a wire crossing: one flat contact on the merged top faces.
    let r = 2.5e-3;
    let (x, speed, most) = on_screen(r, 0.5 * pitch, 0.5 * pitch, top + r + 1e-5);
    println!(
        "5 mm sphere on a crossing: centre z {:.6e} m (top + r = {:.6e} m), speed {speed:.2e} m/s, \
         {most} contact(s)",
        x.z,
        top + r
    );
    assert!((x.z - (top + r)).abs() < 1e-6 && speed < 1e-4 && most == 1);
    // A 10 mm sphere over an 8 mm aperture rests on its four inner top edges, 3 mm above.
    let r = 5e-3;
    let (x, speed, most) = on_screen(r, 0.0, 0.0, top + 3e-3 + 1e-4);
    println!(
        "10 mm sphere over an aperture: centre z {:.6e} m (expected top + 3 mm = {:.6e} m), \
         speed {speed:.2e} m/s, {most} contacts",
        x.z,
        top + 3e-3
    );
    assert!((x.z - (top + 3e-3)).abs() < 1e-5 && speed < 1e-4 && most == 4);
    // A 5 mm sphere over the aperture falls through.
    let (x, _, most) = on_screen(2.5e-3, 0.0, 0.0, top + 3e-3);
    println!(
        "5 mm sphere over an aperture: centre z {:.4e} m after 0.15 s",
        x.z
    );
    assert!(x.z < -0.05 && most == 0);
}

/// A sphere at rest at the bottom of a drum of radius 0.1 m turning about y at 0.377 rad/s
/// (surface speed 37.7 mm/s); the time it starts rolling with the drum and its speed then.
fn dragged(shape: WallShape, r_bottom: Real) -> (Real, Real) {
    let (omega, mu, r) = (0.377, 0.4, 2.5e-3);
    let (mut scene, plan) = scene_with(shape, r, 0.5, mu, G);
    scene.walls[0].motions.push(Motion {
        name: "spin".into(),
        kind: MotionKind::Rotate {
            axis: vec3(0.0, 1.0, 0.0),
            point: Vec3::zeros(),
            omega,
        },
        start: 0.0,
        stop: Real::INFINITY,
    });
    let m = scene.templates[0].mass;
    let mut e = Engine::new(&scene, &plan);
    let z = -(r_bottom - r + m * G / KN);
    e.add_particle(0, vec3(0.0, 0.0, z), Vec3::zeros(), Vec3::zeros());
    let u = omega * r_bottom;
    loop {
        e.step().unwrap();
        let (x, v, w) = (e.state.x[0], e.state.v[0], e.state.w[0]);
        let down = vec3(x.x, 0.0, x.z).normalize();
        let p = x + r * down;
        let s = v + w.cross(&(p - x)) - vec3(0.0, omega, 0.0).cross(&p);
        if (s - s.dot(&down) * down).norm() < 1e-3 * u {
            return (e.time(), v.norm());
        }
        assert!(e.time() < 0.05, "never rolled with the drum");
    }
}

#[test]
fn rotating_mesh_drum_drags_a_sphere_like_the_primitive_cylinder() {
    let rd = 0.1;
    let cyl = WallShape::Cylinder {
        axis: 1,
        center: Vec3::zeros(),
        radius: rd,
        lo: -0.01,
        hi: 0.01,
        side: Side::Inside,
    };
    // 90 facets: the bottom (-z) is the middle of a facet, at rd cos(pi/90) from the axis.
    let shell = stl::cylinder_shell(vec3(0.0, -0.01, 0.0), vec3(0.0, 1.0, 0.0), rd, 0.02, 90);
    let (t_cyl, v_cyl) = dragged(cyl, rd);
    let (t_mesh, v_mesh) = dragged(mesh(shell), rd * (PI / 90.0).cos());
    println!(
        "rolls with the drum after {t_mesh:.5e} s at {v_mesh:.5e} m/s (mesh) vs {t_cyl:.5e} s at \
         {v_cyl:.5e} m/s (cylinder): {:.3} %, {:.3} %",
        100.0 * rel(t_mesh, t_cyl),
        100.0 * rel(v_mesh, v_cyl)
    );
    assert!(rel(t_mesh, t_cyl) < 1e-2);
    assert!(rel(v_mesh, v_cyl) < 1e-2);
}

/// A deck with the base scene plus `walls`, in a fresh folder holding `meshes/plate.stl`
/// (an open two-triangle square); the folder goes when the test ends.
fn deck_with(tag: &str, walls: &str) -> (scratch::Scratch, std::path::PathBuf) {
    let dir = scratch::scratch(&format!("mesh-{tag}"));
    std::fs::create_dir_all(dir.join("meshes")).unwrap();
    let plate = stl::rectangle(
        vec3(-0.04, -0.04, 0.0),
        vec3(0.08, 0.0, 0.0),
        vec3(0.0, 0.08, 0.0),
    );
    std::fs::write(
        dir.join("meshes/plate.stl"),
        stl::write_stl_ascii(&plate, "plate"),
    )
    .unwrap();
    let base = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/decks/base.deck"
    ))
    .unwrap()
    .replace(
        "wall floor plane point 0 0 0 normal 0 0 1 material steel\n",
        "",
    );
    let path = dir.join("mesh.deck");
    std::fs::write(
        &path,
        format!("{base}{walls}\ninsert bed at 0 0 0.05 template p5\nrun 1 ms\n"),
    )
    .unwrap();
    (dir, path)
}

#[test]
fn deck_mesh_and_screen_walls_build_and_warn_for_an_open_mesh() {
    let (_dir, path) = deck_with(
        "ok",
        "wall plate mesh file meshes/plate.stl scale 0.5 rotate axis z angle 90 deg translate 0 0 1 mm material steel\n\
         wall sieve screen aperture 8 mm wire 1.5 mm region -40 mm 40 mm -40 mm 40 mm height 20 mm material steel",
    );
    let (sources, built) = demdeck::scene::load(&path, &[]);
    let built = built.unwrap_or_else(|d| panic!("{}", d.render(&sources, false)));
    let warnings = built.warnings.render(&sources, false);
    println!("{warnings}");
    assert!(
        warnings.contains("mesh `plate` is open (4 boundary edges)"),
        "{warnings}"
    );
    assert!(
        warnings.contains("mesh.deck:9:22"),
        "warning not at the wall line: {warnings}"
    );
    let WallShape::Mesh { mesh, .. } = &built.scene.walls["plate"].shape else {
        panic!("not a mesh");
    };
    let b = mesh.aabb().unwrap();
    println!("plate bounds {b:?}");
    assert!(
        (b.hi - vec3(0.02, 0.02, 0.001)).norm() < 1e-12
            && (b.lo - vec3(-0.02, -0.02, 0.001)).norm() < 1e-12
    );
    let WallShape::Mesh { mesh, .. } = &built.scene.walls["sieve"].shape else {
        panic!("not a mesh");
    };
    let b = mesh.aabb().unwrap();
    assert!((b.hi.z - 0.02075).abs() < 1e-12 && (b.lo.z - 0.01925).abs() < 1e-12);
    let plan = Plan::from_scene(&built.scene);
    let mut e = Engine::new(&built.scene, &plan);
    e.insert(0).unwrap();
    for _ in 0..100 {
        e.step().unwrap();
    }
}

#[test]
fn deck_missing_stl_is_an_error_at_the_path() {
    let (_dir, path) = deck_with(
        "missing",
        "wall plate mesh file meshes/nope.stl material steel",
    );
    let (sources, built) = demdeck::scene::load(&path, &[]);
    let err = built.err().expect("a missing STL must be an error");
    let text = err.render(&sources, false);
    println!("{text}");
    assert!(text.contains("mesh.deck:9:22"), "{text}");
    assert!(text.contains("cannot read"), "{text}");
}

/// 1100 spheres poured onto a vibrating screen (mesh) in a box (at least `ZONED_FROM`, so
/// that 2 threads split the passes).
fn sieve(threads: usize) -> (Vec<Vec3>, Vec<Vec3>, Vec<Vec3>, u64, usize) {
    use demdeck::scene::{Aabb, Amount, Region};
    let mut b = SceneBuilder::new();
    let pom = b.material("pom", POM_DENSITY);
    let steel = b.material("steel", 7850.0);
    b.contact(pom, pom, law(KN, 0.8, 0.3, 4e-5));
    b.contact(pom, steel, law(KN, 0.7, 0.4, 6e-5));
    let small = b.sphere("d3", 1.5e-3, pom);
    let big = b.sphere("d6", 3e-3, pom);
    let (a, w) = (4e-3, 1.5e-3);
    b.wall(
        "screen",
        mesh(stl::screen(a, w, w, (-0.03, 0.03), (-0.03, 0.03), 0.0)),
        steel,
    );
    let bx = Aabb {
        lo: vec3(-0.03, -0.03, -0.05),
        hi: vec3(0.03, 0.03, 0.06),
    };
    b.wall("box", WallShape::Box(bx), steel);
    b.gravity(vec3(0.0, 0.0, -G));
    b.domain(bx.lo - Vec3::repeat(0.01), bx.hi + Vec3::repeat(0.01));
    let region = Region::Box(Aabb {
        lo: vec3(-0.03, -0.03, 0.002),
        hi: vec3(0.03, 0.03, 0.045),
    });
    b.insert(
        region,
        vec![(small, 0.7), (big, 0.3)],
        Amount::Count(1100),
        vec3(0.0, 0.0, -2.0),
    );
    let (mut scene, plan) = b.build(1.0 / 20.0);
    scene.walls[0].motions.push(Motion {
        name: "shake".into(),
        kind: MotionKind::Wiggle {
            direction: vec3(0.0, 0.0, 1.0),
            amplitude: 1.2e-3,
            frequency: 54.0,
            phase: demdeck::scene::motion::WigglePhase::Sin,
        },
        start: 0.0,
        stop: Real::INFINITY,
    });
    in_pool(threads, || {
        let mut e = Engine::new(&scene, &plan);
        assert_eq!(e.insert(0), Ok(1100));
        // Spheres that touched a wall (the screen or the box) at some step.
        let mut touched = vec![false; 1100];
        for _ in 0..6000 {
            e.step().unwrap();
            for (i, t) in touched.iter_mut().enumerate().take(e.state.len()) {
                *t |= e.touches_wall(i);
            }
        }
        let on_screen = touched.iter().filter(|&&t| t).count();
        let (x, v, w, passes) = trajectory(&e);
        (x, v, w, passes, on_screen)
    })
}

#[test]
fn vibrating_screen_gives_bit_identical_trajectories_with_one_and_two_threads() {
    let (x1, v1, w1, _, c1) = sieve(1);
    let (x2, v2, w2, p2, _) = sieve(2);
    let below = x1.iter().filter(|x| x.z < 0.0).count();
    let same = x1 == x2 && v1 == v2 && w1 == w2;
    println!(
        "{c1} spheres touched a wall, {below} below the screen; 2 threads: {p2} split passes; identical: {same}"
    );
    assert!(c1 > 50, "the pour never reached the screen");
    assert!(p2 > 0);
    assert!(same, "trajectories differ between 1 and 2 threads");
}

/// The same closed box as a primitive and as a 12-triangle STL mesh.
fn boxes() -> [WallShape; 2] {
    let (lo, hi) = (vec3(-0.02, -0.02, 0.0), vec3(0.02, 0.02, 0.06));
    [
        WallShape::Box(demdeck::scene::Aabb { lo, hi }),
        mesh(stl::cuboid(lo, hi)),
    ]
}

/// 300 spheres poured into the box and settled for 0.3 s: mean height of the centres and
/// contact count at the end.
fn settled_bed(shape: WallShape) -> (Real, usize) {
    use demdeck::scene::{Aabb, Amount, Region};
    let mut b = SceneBuilder::new();
    let pom = b.material("pom", POM_DENSITY);
    let steel = b.material("steel", 7850.0);
    b.contact(pom, pom, law(KN, 0.8, 0.3, 0.0));
    b.contact(pom, steel, law(KN, 0.8, 0.3, 0.0));
    let t = b.sphere("s", 2.5e-3, pom);
    b.wall("box", shape, steel);
    b.gravity(vec3(0.0, 0.0, -G));
    let region = Region::Box(Aabb {
        lo: vec3(-0.019, -0.019, 0.002),
        hi: vec3(0.019, 0.019, 0.058),
    });
    b.insert(region, vec![(t, 1.0)], Amount::Count(300), Vec3::zeros());
    let (scene, plan) = b.build(1.0 / 20.0);
    let mut e = Engine::new(&scene, &plan);
    e.insert(0).unwrap();
    while e.time() < 0.3 {
        e.step().unwrap();
    }
    let z = e.state.x.iter().map(|x| x.z).sum::<Real>() / e.state.x.len() as Real;
    (z, e.contact_count())
}

#[test]
fn stl_box_and_primitive_box_give_the_same_rebound_and_the_same_settled_bed() {
    let [prim, stl_box] = boxes();
    let (e_prim, _) = rebound(prim.clone(), 0.003, 0.007);
    let (e_mesh, most) = rebound(stl_box.clone(), 0.003, 0.007);
    println!("rebound on the floor: primitive box {e_prim:.6}, STL box {e_mesh:.6}");
    assert!(
        rel(e_mesh, e_prim) < 5e-3,
        "STL box rebound {e_mesh} vs primitive {e_prim}"
    );
    assert_eq!(most, 1, "one contact on the floor");
    let (z_prim, c_prim) = settled_bed(prim);
    let (z_mesh, c_mesh) = settled_bed(stl_box);
    println!(
        "settled bed: mean centre height {:.4} mm vs {:.4} mm, contacts {c_prim} vs {c_mesh}",
        z_prim * 1e3,
        z_mesh * 1e3
    );
    // The same initial particles and the same contact law: the beds agree until chaos
    // amplifies round-off; their statistics must agree closely.
    assert!(
        rel(z_mesh, z_prim) < 0.01,
        "mean height: STL {z_mesh} m vs primitive {z_prim} m"
    );
    assert!(
        rel(c_mesh as Real, c_prim as Real) < 0.05,
        "contacts: STL {c_mesh} vs primitive {c_prim}"
    );
}
