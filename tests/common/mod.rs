//! Scenes built in code for the physics tests: materials, contact laws, templates, walls,
//! inserts, domain and time step, with the Plan derived as `demdeck run` would.
#![allow(dead_code)] // each test binary uses a different subset

use demdeck::deck::Span;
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
