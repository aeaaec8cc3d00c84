//! Throughput: a settled bed of 5 mm POM spheres in a box (paper contact parameters), timed
//! over N steps with 1 and 2 threads. The particle count is the first numeric argument
//! (`cargo bench --bench throughput -- 20000`) or `BENCH_N` (default 2000); `BENCH_STEPS`
//! (default 4000) sets the timed steps.

use demdeck::deck::Span;
use demdeck::engine::Engine;
use demdeck::math::{Real, vec3};
use demdeck::scene::plan::Plan;
use demdeck::scene::{
    Aabb, Amount, ContactTable, Insert, Material, PairLaw, Region, Scene, Template, TimestepSpec,
    Wall, WallShape,
};
use indexmap::IndexMap;
use std::f64::consts::PI;
use std::time::Instant;

fn env(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn law(en: Real, mu: Real, muroll: Real) -> PairLaw {
    PairLaw::new(1e5, en, mu, muroll, Span::default())
}

fn bed(n: usize) -> Scene {
    let mat = |name: &str, density| Material {
        name: name.into(),
        density,
        youngs: 2.84e9,
        poisson: 0.35,
        span: Span::default(),
    };
    let mut materials = IndexMap::new();
    materials.insert("pom".into(), mat("pom", 1430.0));
    materials.insert("acrylic".into(), mat("acrylic", 1200.0));
    let mut contacts = ContactTable::new(2);
    contacts.set(0, 0, law(0.8676, 0.2395, 3.83e-5));
    contacts.set(0, 1, law(0.8145, 0.6649, 4.30e-5));
    let r: Real = 2.5e-3;
    let mass = 1430.0 * 4.0 / 3.0 * PI * r.powi(3);
    let mut templates = IndexMap::new();
    let t = Template {
        name: "d5".into(),
        radius: r,
        material: 0,
        mass,
        inertia: 0.4 * mass * r * r,
        clump: None,
        span: Span::default(),
    };
    templates.insert("d5".into(), t);
    // Footprint for a settled bed about 20 diameters deep; pour from a column 2.5x as high.
    let side = (n as Real * 4.0 / 3.0 * PI * r.powi(3) / 0.6 / 0.1)
        .sqrt()
        .max(0.03);
    let height = 2.5 * n as Real * 4.0 / 3.0 * PI * r.powi(3) / 0.6 / (side * side);
    let bx = Aabb {
        lo: vec3(0.0, 0.0, 0.0),
        hi: vec3(side, side, height + 0.01),
    };
    let mut walls = IndexMap::new();
    walls.insert(
        "box".into(),
        Wall {
            name: "box".into(),
            shape: WallShape::Box(bx),
            material: 1,
            motions: Vec::new(),
            span: Span::default(),
        },
    );
    let insert = Insert {
        name: "fill".into(),
        region: Region::Box(bx),
        mix: vec![(0, 1.0)],
        amount: Amount::Count(n),
        velocity: vec3(0.0, 0.0, -0.5),
        span: Span::default(),
    };
    let mut scene = Scene {
        title: "throughput".into(),
        seed: 42,
        domain: Aabb {
            lo: vec3(-0.01, -0.01, -0.01),
            hi: bx.hi + vec3(0.01, 0.01, 0.01),
        },
        gravity: vec3(0.0, 0.0, -9.81),
        materials,
        contacts,
        templates,
        walls,
        inserts: vec![insert],
        dumps: Vec::new(),
        measures: Vec::new(),
        stages: Vec::new(),
        restart: None,
        timestep_spec: TimestepSpec::Auto { fraction: 0.05 },
        timestep: 0.0,
        timestep_span: None,
        periodic: [false; 3],
        skin: 0.5e-3,
        variables: IndexMap::new(),
        deck_path: String::new(),
        deck_text: String::new(),
    };
    scene.timestep = 0.05 * Plan::from_scene(&scene).tn_min;
    scene
}

fn main() {
    // cargo passes `--bench` to harness-less benches: take the first numeric argument.
    let arg = std::env::args().skip(1).find_map(|a| a.parse().ok());
    let n = arg.unwrap_or_else(|| env("BENCH_N", 2000));
    let steps = env("BENCH_STEPS", 4000);
    let scene = bed(n);
    let plan = Plan::from_scene(&scene);
    let pool = |k| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(k)
            .build()
            .unwrap()
    };
    let t = Instant::now();
    let settled = pool(2).install(|| {
        let mut e = Engine::new(&scene, &plan);
        e.insert(0).expect("the pour column holds the particles");
        // Settle: until nearly at rest (mean speed below 5 mm/s) or 0.6 s simulated.
        let ke_rest = 0.5 * scene.templates[0].mass * 0.005f64.powi(2) * n as Real;
        while e.time() < 0.6 && (e.time() < 0.1 || e.kinetic_energy() > ke_rest) {
            e.step().expect("settling is stable");
        }
        e
    });
    println!(
        "bed: {n} spheres of 5 mm POM, dt {:.3e} s, settled in {:.2} s simulated ({:.1} s wall), \
         {} contacts, max overlap {:.3} %",
        plan.dt,
        settled.time(),
        t.elapsed().as_secs_f64(),
        settled.contact_count(),
        100.0 * settled.max_overlap_ratio()
    );
    for threads in [1, 2] {
        let mut e = settled.clone();
        let before = e.counters().clone();
        let t = Instant::now();
        pool(threads).install(|| {
            for _ in 0..steps {
                e.step().expect("stable");
            }
        });
        let wall = t.elapsed().as_secs_f64();
        let c = e.counters();
        let ms = |a: std::time::Duration, b: std::time::Duration| (a - b).as_secs_f64() * 1e3;
        println!(
            "{threads} thread(s), {steps} steps: {:.3e} particle-steps/s ({:.2} s); neighbour {:.0} ms \
             ({} builds), forces (pairs, walls, gravity, kick) {:.0} ms, integrate {:.0} ms",
            (n * steps) as f64 / wall,
            wall,
            ms(c.neighbor, before.neighbor),
            c.builds - before.builds,
            ms(c.forces, before.forces),
            ms(c.integrate, before.integrate)
        );
    }
}
