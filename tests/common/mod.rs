//! Scenes built in code for the physics tests: materials, contact laws, templates, walls,
//! inserts, domain and time step, with the Plan derived as `demdeck run` would.
#![allow(dead_code)] // each test binary uses a different subset
#![allow(clippy::result_large_err)] // Diagnostic is the project's error type (src/lib.rs)

pub mod scratch;

use demdeck::deck::{Diagnostic, Span};
use demdeck::engine::Engine;
use demdeck::math::{Real, Vec3, vec3};
use demdeck::scene::plan::Plan;
use demdeck::scene::{
    Aabb, Amount, ContactTable, Insert, Material, MaterialId, PairLaw, Region, Scene, Template,
    TemplateId, TimestepSpec, Wall, WallShape,
};
use indexmap::IndexMap;
use std::f64::consts::PI;

/// Density giving the paper's 5 mm POM sphere mass 9.3593e-5 kg.
pub const POM_DENSITY: Real = 9.3593e-5 / (4.0 / 3.0 * PI * 2.5e-3 * 2.5e-3 * 2.5e-3);

pub fn law(kn: Real, en: Real, mu: Real, muroll: Real) -> PairLaw {
    PairLaw::new(kn, en, mu, muroll, Span::default())
}

pub struct SceneBuilder {
    scene: Scene,
    laws: Vec<(MaterialId, MaterialId, PairLaw)>,
}

impl SceneBuilder {
    pub fn new() -> Self {
        SceneBuilder {
            scene: Scene {
                title: "test".into(),
                seed: 1,
                domain: Aabb {
                    lo: vec3(-1.0, -1.0, -1.0),
                    hi: vec3(1.0, 1.0, 1.0),
                },
                gravity: Vec3::zeros(),
                materials: IndexMap::new(),
                contacts: ContactTable::new(0),
                templates: IndexMap::new(),
                walls: IndexMap::new(),
                inserts: Vec::new(),
                dumps: Vec::new(),
                measures: Vec::new(),
                stages: Vec::new(),
                restart: None,
                timestep_spec: TimestepSpec::Fixed(1e-6),
                timestep: 1e-6,
                timestep_span: None,
                periodic: [false; 3],
                skin: 1e-3,
                variables: IndexMap::new(),
                deck_path: String::new(),
                deck_text: String::new(),
            },
            laws: Vec::new(),
        }
    }

    /// A material with the POM elastic constants of Table 1 and the given density.
    pub fn material(&mut self, name: &str, density: Real) -> MaterialId {
        let m = Material {
            name: name.into(),
            density,
            youngs: 2.84e9,
            poisson: 0.35,
            span: Span::default(),
        };
        self.scene.materials.insert(name.into(), m);
        (self.scene.materials.len() - 1) as MaterialId
    }

    pub fn contact(&mut self, a: MaterialId, b: MaterialId, law: PairLaw) -> &mut Self {
        self.laws.push((a, b, law));
        self
    }

    pub fn sphere(&mut self, name: &str, radius: Real, material: MaterialId) -> TemplateId {
        let rho = self.scene.materials[material as usize].density;
        let mass = rho * 4.0 / 3.0 * PI * radius.powi(3);
        let t = Template {
            name: name.into(),
            radius,
            material,
            mass,
            inertia: 0.4 * mass * radius * radius,
            clump: None,
            span: Span::default(),
        };
        self.scene.templates.insert(name.into(), t);
        (self.scene.templates.len() - 1) as TemplateId
    }

    pub fn wall(&mut self, name: &str, shape: WallShape, material: MaterialId) -> &mut Self {
        let w = Wall {
            name: name.into(),
            shape,
            material,
            motions: Vec::new(),
            span: Span::default(),
        };
        self.scene.walls.insert(name.into(), w);
        self
    }

    pub fn insert(
        &mut self,
        region: Region,
        mix: Vec<(TemplateId, Real)>,
        amount: Amount,
        velocity: Vec3,
    ) -> usize {
        self.scene.inserts.push(Insert {
            name: format!("insert{}", self.scene.inserts.len()),
            region,
            mix,
            amount,
            velocity,
            span: Span::default(),
        });
        self.scene.inserts.len() - 1
    }

    pub fn gravity(&mut self, g: Vec3) -> &mut Self {
        self.scene.gravity = g;
        self
    }
    pub fn domain(&mut self, lo: Vec3, hi: Vec3) -> &mut Self {
        self.scene.domain = Aabb { lo, hi };
        self
    }
    pub fn skin(&mut self, skin: Real) -> &mut Self {
        self.scene.skin = skin;
        self
    }
    pub fn seed(&mut self, seed: u64) -> &mut Self {
        self.scene.seed = seed;
        self
    }

    /// The scene and its plan, with the time step `fraction` * t_n (shortest contact).
    pub fn build(mut self, fraction: Real) -> (Scene, Plan) {
        let mut table = ContactTable::new(self.scene.materials.len());
        for (a, b, l) in self.laws.drain(..) {
            table.set(a, b, l);
        }
        self.scene.contacts = table;
        let tn = Plan::from_scene(&self.scene).tn_min;
        self.scene.timestep_spec = TimestepSpec::Auto { fraction };
        self.scene.timestep = fraction * tn;
        let plan = Plan::from_scene(&self.scene);
        (self.scene, plan)
    }
}

pub fn floor() -> WallShape {
    WallShape::Plane {
        point: Vec3::zeros(),
        normal: vec3(0.0, 0.0, 1.0),
    }
}

pub struct Impact {
    pub ratio: Real,
    pub duration: Real,
    pub max_overlap: Real,
    pub tn: Real,
}

/// A sphere of radius `r` hits the plane z = 0 at `v0` without gravity; crossing times of
/// z = r are interpolated linearly between steps. `Err`: a stability guard stopped it.
pub fn impact(en: Real, kn: Real, r: Real, v0: Real, fraction: Real) -> Result<Impact, Diagnostic> {
    let mut b = SceneBuilder::new();
    let pom = b.material("pom", POM_DENSITY);
    let steel = b.material("steel", 7850.0);
    b.contact(pom, steel, law(kn, en, 0.0, 0.0));
    let t = b.sphere("s", r, pom);
    b.wall("floor", floor(), steel);
    let (scene, plan) = b.build(fraction);
    let tn = plan.wall(t, 0).unwrap().tn;
    let dt = plan.dt;
    let mut e = Engine::new(&scene, &plan);
    e.add_particle(
        t,
        vec3(0.0, 0.0, r + 3.3 * v0 * dt),
        vec3(0.0, 0.0, -v0),
        vec3(0.0, 0.0, 0.0),
    );
    let (mut t_in, mut t_out, mut max_overlap) = (None, None, 0.0f64);
    let mut z_prev = e.state.x[0].z;
    while t_out.is_none() {
        e.step()?;
        let z = e.state.x[0].z;
        max_overlap = max_overlap.max(r - z);
        let cross = || e.time() - dt + dt * (z_prev - r) / (z_prev - z);
        if t_in.is_none() && z < r {
            t_in = Some(cross());
        } else if t_in.is_some() && z >= r {
            t_out = Some(cross());
        }
        z_prev = z;
        assert!(e.time() < 100.0 * tn, "no rebound after 100 t_n");
    }
    e.step()?;
    Ok(Impact {
        ratio: e.state.v[0].z / v0,
        duration: t_out.unwrap() - t_in.unwrap(),
        max_overlap,
        tn,
    })
}

/// Peak overlap of a linear spring-dashpot impact at `v0` (x'' = -w^2 x - 2 zeta w x',
/// x(0) = 0, x'(0) = v0): x_max = v0 / w exp(-zeta arccos(zeta) / sqrt(1 - zeta^2)),
/// w = sqrt(k_n/m_eff), zeta = -ln e_n / sqrt(pi^2 + ln^2 e_n).
pub fn peak_overlap(v0: Real, meff: Real, kn: Real, en: Real) -> Real {
    let zeta = damping_ratio(en);
    v0 * (meff / kn).sqrt() * (-zeta * zeta.acos() / (1.0 - zeta * zeta).sqrt()).exp()
}

/// Damping ratio of the restitution-exact dashpot.
pub fn damping_ratio(en: Real) -> Real {
    -en.ln() / (PI * PI + en.ln().powi(2)).sqrt()
}

/// Relative deviation, for printing and asserting.
pub fn rel(measured: Real, expected: Real) -> Real {
    (measured - expected).abs() / expected.abs()
}

/// What the 1-vs-2-thread determinism tests compare: positions, velocities, spins, and the
/// number of passes split across threads (to prove the parallel path ran).
pub type Trajectory = (Vec<Vec3>, Vec<Vec3>, Vec<Vec3>, u64);

pub fn trajectory(e: &demdeck::engine::Engine) -> Trajectory {
    let s = &e.state;
    (
        s.x.clone(),
        s.v.clone(),
        s.w.clone(),
        e.counters().parallel_passes,
    )
}

/// Run `f` on a rayon pool of `threads` threads.
pub fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}
