//! The sphere DEM engine: state, neighbour search, contact laws, walls, integration.
//!
//! ```ignore
//! let mut eng = Engine::new(&scene, &plan);
//! eng.insert(0)?;                 // perform scene.inserts[0]; Err(InsertShort) if not all fit
//! while eng.time() < t_end { eng.step()?; }   // Err(Diagnostic) from the stability guards
//! eng.state.x / .v / .w / .radius / .id / .template  // SoA arrays
//! eng.kinetic_energy(); eng.max_overlap_ratio(); eng.contact_count(); eng.counters()
//! ```
//!
//! Walls with motion laws are moved to their pose at the time the forces are evaluated;
//! `scene.periodic` axes wrap (see `periodic::check` for the period the grid needs).
//! Results are bit-identical for any number of rayon threads: every pass computes each
//! item independently and sums in an order fixed by the particle count alone (the force
//! pass's zones, see `forces.rs`).

pub mod bodies;
pub mod checkpoint;
pub mod contact;
pub mod counters;
mod forces;
mod guard;
pub mod insert;
mod integrate;
pub mod lanes;
pub mod mesh;
pub mod neighbor;
pub mod periodic;
mod screen;
pub mod state;
mod step;
pub mod walls;

pub use bodies::Bodies;
pub use counters::Counters;
pub use insert::{InsertShort, place};
pub use periodic::Periodic;
pub use state::State;
pub use step::REORDER_FROM;

use crate::deck::Diagnostic;
use crate::math::{Real, Vec3};
use crate::scene::plan::Plan;
use crate::scene::{Aabb, Scene, TemplateId};
use forces::SlotForce;
use neighbor::NeighborList;
use walls::{FacetRef, MESH_SLOTS, MeshSlot, WallGeom, WallLanes};

/// Smallest number of particles per rayon task.
const PAR_PARTICLES: usize = 512;

/// A running simulation of one scene.
#[derive(Clone)]
pub struct Engine<'a> {
    pub state: State,
    /// Rigid bodies when `plan.clumps` (then every particle is a member sphere); empty
    /// otherwise.
    pub bodies: Bodies,
    scene: &'a Scene,
    plan: &'a Plan,
    walls: Vec<WallGeom>,
    /// The live walls' facets at their current pose, made at each force pass.
    facets: Vec<FacetRef>,
    /// Their lane test, when all facets are planes or cylinders, for the force pass's wall test.
    wall_lanes: WallLanes,
    /// Some wall has motion laws (otherwise no pose is evaluated at all).
    any_moving: bool,
    per: Periodic,
    /// Gravity now: the deck's, until a `gravity` stage changes it (not saved: the run
    /// driver sets it from the stages done, `Scene::gravity_at`).
    gravity: Vec3,
    /// Particles outside this box are removed: the domain, unbounded along periodic axes.
    removal: Aabb,
    /// Wall-history slots per particle (all facets of all walls; at least 1).
    n_facets: usize,
    nl: NeighborList,
    /// j-side share of each cross-zone pair slot, for the zoned force pass.
    cross_forces: Vec<SlotForce>,
    /// The force pass's batches, one per zone.
    batches: Vec<lanes::Batch>,
    /// Tangential history per particle and wall facet: row i is `i * n_facets ..`.
    wall_hist: Vec<Vec3>,
    /// Some wall is a mesh: `mesh_hist` then holds [`MESH_SLOTS`] slots per particle
    /// (else one unused slot, so that the passes need no special case).
    has_mesh: bool,
    mesh_slots: usize,
    mesh_hist: Vec<MeshSlot>,
    wall_touch: Vec<bool>,
    /// Positions at the last neighbour build.
    x_build: Vec<Vec3>,
    need_rebuild: bool,
    /// Forces in `state.f` belong to the current positions (false after an insertion).
    forces_valid: bool,
    /// After a step that drifted ahead ([`Engine::step_ahead`]): what the next step's drift
    /// found (largest squared displacement since the build, particles outside).
    drifted: Option<(Real, usize)>,
    steps: u64,
    next_id: u64,
    lost: u64,
    /// Id of the next body.
    next_body: u64,
    contacts: usize,
    max_overlap: Real,
    counters: Counters,
}

impl<'a> Engine<'a> {
    /// Empty state at time 0. Panics with [`periodic::check`]'s message when a periodic
    /// period is too short for the neighbour grid (the scene validator refuses such decks).
    pub fn new(scene: &'a Scene, plan: &'a Plan) -> Self {
        Self::try_new(scene, plan).unwrap_or_else(|d| panic!("{}", d.message))
    }

    /// Empty state at time 0, or the error of [`periodic::check`].
    pub fn try_new(scene: &'a Scene, plan: &'a Plan) -> Result<Self, Diagnostic> {
        if let Some(d) = periodic::check(scene) {
            return Err(d);
        }
        let mut facet0 = 0;
        let cell = (2.0 * scene.max_radius() + scene.skin).max(1e-6);
        let walls: Vec<WallGeom> = scene
            .walls
            .values()
            .map(|w| {
                let g = WallGeom::new(&w.shape, !w.motions.is_empty(), facet0, cell);
                facet0 += g.n_facets();
                g
            })
            .collect();
        let per = Periodic::new(scene);
        let has_mesh = walls.iter().any(|w| w.is_mesh());
        Ok(Engine {
            has_mesh,
            mesh_slots: if has_mesh { MESH_SLOTS } else { 1 },
            mesh_hist: Vec::new(),
            state: State::default(),
            bodies: if plan.clumps {
                Bodies::new(scene)
            } else {
                Bodies::default()
            },
            gravity: scene.gravity,
            scene,
            plan,
            any_moving: walls.iter().any(|w| w.moving),
            walls,
            facets: Vec::new(),
            wall_lanes: WallLanes::default(),
            per,
            removal: per.removal_box(),
            n_facets: facet0.max(1),
            nl: NeighborList::default(),
            cross_forces: Vec::new(),
            batches: Vec::new(),
            wall_hist: Vec::new(),
            wall_touch: Vec::new(),
            x_build: Vec::new(),
            need_rebuild: true,
            forces_valid: false,
            drifted: None,
            steps: 0,
            next_id: 0,
            lost: 0,
            next_body: 0,
            contacts: 0,
            max_overlap: 0.0,
            counters: Counters::default(),
        })
    }

    /// Perform `scene.inserts[index]` against the current particles. When not all fit, the
    /// ones that did are kept and `Err(InsertShort)` says how many.
    pub fn insert(&mut self, index: usize) -> Result<usize, InsertShort> {
        let v = self.scene.inserts[index].velocity;
        let requested;
        let placed = if self.plan.clumps {
            let p;
            (p, requested) =
                insert::place_oriented(self.scene, index, &self.state.x, &self.state.radius);
            for &(t, x, q) in &p {
                self.add_body(t, x, q, v, Vec3::zeros());
            }
            p.len()
        } else {
            let p;
            (p, requested) =
                insert::place_partial(self.scene, index, &self.state.x, &self.state.radius);
            for &(t, x) in &p {
                self.add_particle(t, x, v, Vec3::zeros());
            }
            p.len()
        };
        if placed < requested {
            Err(InsertShort { placed, requested })
        } else {
            Ok(placed)
        }
    }

    /// Add one particle; returns its id. Its position is wrapped along periodic axes.
    /// In a clump scene it is a body of template `template` with the identity orientation
    /// (and the id is the body's).
    pub fn add_particle(&mut self, template: TemplateId, mut x: Vec3, v: Vec3, w: Vec3) -> u64 {
        debug_assert!(!self.is_ahead(), "a particle added after a step ahead");
        if self.plan.clumps {
            return self.add_body(template, x, crate::math::Quat::identity(), v, w);
        }
        self.per.wrap(&mut x);
        let id = self.next_id;
        self.next_id += 1;
        let tpl = &self.scene.templates[template as usize];
        self.state.push(id, template, tpl, x, v, w);
        self.wall_hist
            .extend(std::iter::repeat_n(Vec3::zeros(), self.n_facets));
        self.mesh_hist
            .extend(std::iter::repeat_n(MeshSlot::EMPTY, self.mesh_slots));
        self.wall_touch.push(false);
        self.x_build.push(x);
        self.need_rebuild = true;
        self.forces_valid = false;
        id
    }

    /// Add a rigid body (clump scenes only): template `template` with its centre of mass at
    /// `x`, orientation `q` (principal frame -> world), velocity `v`, angular velocity `w`
    /// (world). Its members become particles with consecutive ids. Returns the body id.
    pub fn add_body(
        &mut self,
        template: TemplateId,
        mut x: Vec3,
        q: crate::math::Quat,
        v: Vec3,
        w: Vec3,
    ) -> u64 {
        assert!(self.plan.clumps, "add_body needs a plan with clumps on");
        self.per.wrap(&mut x);
        let id = self.next_body;
        self.next_body += 1;
        let n0 = self.state.len();
        let n = self
            .bodies
            .push(&mut self.state, id, self.next_id, template, (x, q), v, w);
        self.next_id += n as u64;
        for i in n0..n0 + n {
            let mut xi = self.state.x[i];
            self.per.wrap(&mut xi);
            self.state.x[i] = xi;
            self.x_build.push(xi);
        }
        self.wall_hist
            .extend(std::iter::repeat_n(Vec3::zeros(), n * self.n_facets));
        self.mesh_hist
            .extend(std::iter::repeat_n(MeshSlot::EMPTY, n * self.mesh_slots));
        self.wall_touch.extend(std::iter::repeat_n(false, n));
        self.need_rebuild = true;
        self.forces_valid = false;
        id
    }

    /// Gravity from now on, m/s2. A new vector has the forces evaluated again before the
    /// next step (as LIGGGHTS's setup at a `run`), so that its first half kick has it; the
    /// same vector changes nothing.
    pub fn set_gravity(&mut self, g: Vec3) {
        debug_assert!(!self.is_ahead(), "the next step's kick has the old gravity");
        if g != self.gravity {
            self.gravity = g;
            self.forces_valid = false;
        }
    }

    /// Gravity now, m/s2.
    pub fn gravity(&self) -> Vec3 {
        self.gravity
    }

    pub fn time(&self) -> Real {
        self.steps as Real * self.plan.dt
    }
    /// [`Engine::time`] after the next step.
    pub fn time_after_step(&self) -> Real {
        (self.steps + 1) as Real * self.plan.dt
    }
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// Particles (in a clump scene: bodies) removed because they left the domain.
    pub fn lost(&self) -> u64 {
        self.lost
    }

    /// Translational + rotational kinetic energy, J.
    pub fn kinetic_energy(&self) -> Real {
        debug_assert!(!self.is_ahead(), "the state is read half a step ahead");
        if self.plan.clumps {
            return self.bodies.kinetic_energy();
        }
        let s = &self.state;
        (0..s.len())
            .map(|i| {
                0.5 * (s.mass[i] * s.v[i].norm_squared() + s.w[i].norm_squared() / s.inv_inertia[i])
            })
            .sum()
    }

    /// Gravitational energy relative to the origin (-m g.x) plus the elastic energy
    /// 1/2 k_n delta^2 of the current contacts, J.
    pub fn potential_energy(&self) -> Real {
        let s = &self.state;
        let g = self.gravity;
        let mut e: Real = if self.plan.clumps {
            self.bodies.gravity_energy(g)
        } else {
            (0..s.len()).map(|i| -s.mass[i] * g.dot(&s.x[i])).sum()
        };
        for k in 0..self.nl.n_pairs() {
            let (i, j) = (self.nl.pi[k] as usize, self.nl.pj[k] as usize);
            let delta = s.radius[i] + s.radius[j] - self.per.image(s.x[i] - s.x[j]).norm();
            if let (true, Some(p)) = (delta > 0.0, self.plan.pair(s.template[i], s.template[j])) {
                e += 0.5 * p.kn * delta * delta;
            }
        }
        for i in 0..s.len() {
            self.for_wall_contact(i, |_, p, delta| e += 0.5 * p.kn * delta * delta);
        }
        e
    }

    /// Largest overlap / smaller diameter at the last force evaluation.
    pub fn max_overlap_ratio(&self) -> Real {
        self.max_overlap
    }
    /// Touching particle-particle and particle-wall contacts at the last force evaluation.
    pub fn contact_count(&self) -> usize {
        self.contacts
    }
    /// Zones of the force pass at the last neighbour build (1: not zoned).
    pub fn force_zones(&self) -> usize {
        self.nl.zones.len().saturating_sub(1).max(1)
    }
    /// Whether particle `i` (an index) touched a wall at the last force evaluation.
    pub fn touches_wall(&self, i: usize) -> bool {
        self.wall_touch[i]
    }
    /// Take wall `w` (index into `scene.walls`) out of the simulation from now on.
    pub fn remove_wall(&mut self, w: usize) {
        self.walls[w].removed = true;
    }
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Calls `f(wall index, params, overlap)` for each wall facet or mesh contact particle
    /// `i` overlaps.
    fn for_wall_contact(
        &self,
        i: usize,
        mut f: impl FnMut(usize, &crate::scene::PairParams, Real),
    ) {
        let s = &self.state;
        let mut mesh = Vec::new();
        for (w, wall) in self.walls.iter().enumerate() {
            let Some(p) = self.plan.wall(s.template[i], w).filter(|_| !wall.removed) else {
                continue;
            };
            for k in 0..wall.n_facets() {
                let d = wall.facet(k, s.x[i]).0;
                if d < s.radius[i] {
                    f(w, p, s.radius[i] - d);
                }
            }
            wall.mesh_contacts(s.x[i], s.radius[i], &mut mesh);
            for c in &mesh {
                f(w, p, c.overlap);
            }
        }
    }

    /// Particle `i` with its most overlapping partner, for a guard's diagnostic.
    fn culprit(&self, i: usize, time: Real) -> guard::Culprit {
        let s = &self.state;
        let mut partner: Option<(String, Real, Real)> = None;
        let mut consider = |name: &dyn Fn() -> String, ratio: Real, tn: Real| {
            if partner.as_ref().is_none_or(|p| ratio > p.1) {
                partner = Some((name(), ratio, tn));
            }
        };
        // All slots holding i: a scan, but only a stopping run's diagnostic asks.
        let (pi, pj) = (&self.nl.pi, &self.nl.pj);
        let slots = (0..pj.len()).filter(|&k| pi[k] as usize == i || pj[k] as usize == i);
        for k in slots {
            let (a, b) = (self.nl.pi[k] as usize, self.nl.pj[k] as usize);
            let j = if a == i { b } else { a };
            let delta = s.radius[i] + s.radius[j] - self.per.image(s.x[i] - s.x[j]).norm();
            if let (true, Some(p)) = (delta > 0.0, self.plan.pair(s.template[i], s.template[j])) {
                let ratio = delta / (2.0 * s.radius[i].min(s.radius[j]));
                consider(&|| format!("particle {}", s.id[j]), ratio, p.tn);
            }
        }
        self.for_wall_contact(i, |w, p, delta| {
            let name = self
                .scene
                .walls
                .get_index(w)
                .map_or("?", |(n, _)| n.as_str());
            consider(
                &|| format!("wall {name}"),
                delta / (2.0 * s.radius[i]),
                p.tn,
            );
        });
        guard::Culprit {
            time,
            id: s.id[i],
            x: s.x[i],
            v: s.v[i],
            partner,
        }
    }
}

/// Minimum rayon task length for `n` items: split only when worth it and when there is
/// more than one thread (the second value says whether it splits). Scenes below
/// `ZONED_FROM` particles never split: their force pass is one sequential pass, and an
/// idle worker that wakes for a split of the cheap passes spins beside the main thread
/// (on a hyperthreaded core it halves the main thread's speed).
fn min_len(n: usize, par: usize) -> (usize, bool) {
    if n > par && n >= neighbor::ZONED_FROM && rayon::current_num_threads() > 1 {
        (par, true)
    } else {
        (n.max(1), false)
    }
}
