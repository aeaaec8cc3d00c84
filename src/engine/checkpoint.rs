//! What of a running [`Engine`] a checkpoint saves, and putting it back. Everything not
//! listed in [`EngineState`] is derived from the scene and plan (wall geometry, periodic
//! box, history row sizes) or is scratch and timing (pair force buffer, counters), so a
//! restored engine steps bit for bit as the saved one would have.
//!
//! Insertion draws from an RNG seeded by (deck seed, insert index) at each insertion, so
//! no random state outlives a step and none is saved.

use super::neighbor::NeighborList;
use super::walls::MeshSlot;
use super::{Bodies, Engine, State};
use crate::math::{Real, Vec3};
use crate::scene::motion::Pose;
use serde::{Deserialize, Serialize};

/// The evolving state of an engine: the one list of what a checkpoint keeps of it.
#[derive(Clone, Serialize, Deserialize)]
pub struct EngineState {
    state: State,
    bodies: Bodies,
    /// Lists, pair slots and per-contact tangential history.
    nl: NeighborList,
    wall_hist: Vec<Vec3>,
    mesh_hist: Vec<MeshSlot>,
    wall_touch: Vec<bool>,
    /// Per wall: its pose at the last force evaluation, and whether it was removed.
    walls: Vec<(Pose, bool)>,
    x_build: Vec<Vec3>,
    need_rebuild: bool,
    forces_valid: bool,
    steps: u64,
    next_id: u64,
    lost: u64,
    next_body: u64,
    contacts: usize,
    max_overlap: Real,
}

impl Engine<'_> {
    /// A copy of everything that affects the future of the run.
    pub fn snapshot(&self) -> EngineState {
        // No `..`: a new engine field does not compile here until it is saved or marked as
        // derived (`_`).
        let Engine {
            state,
            bodies,
            scene: _,
            plan: _,
            walls,
            facets: _,
            wall_lanes: _,
            any_moving: _,
            per: _,
            gravity: _,
            removal: _,
            n_facets: _,
            nl,
            cross_forces: _,
            batches: _,
            wall_hist,
            has_mesh: _,
            mesh_slots: _,
            mesh_hist,
            wall_touch,
            x_build,
            need_rebuild,
            forces_valid,
            drifted,
            steps,
            next_id,
            lost,
            next_body,
            contacts,
            max_overlap,
            counters: _,
        } = self;
        // Half a step ahead the state is not one of the run's (`Engine::step_ahead`).
        assert!(drifted.is_none(), "a snapshot after a step ahead");
        EngineState {
            state: state.clone(),
            bodies: bodies.clone(),
            nl: nl.clone(),
            wall_hist: wall_hist.clone(),
            mesh_hist: mesh_hist.clone(),
            wall_touch: wall_touch.clone(),
            walls: walls.iter().map(|w| (w.pose(), w.removed)).collect(),
            x_build: x_build.clone(),
            need_rebuild: *need_rebuild,
            forces_valid: *forces_valid,
            steps: *steps,
            next_id: *next_id,
            lost: *lost,
            next_body: *next_body,
            contacts: *contacts,
            max_overlap: *max_overlap,
        }
    }

    /// Continue from `s`, a snapshot of an engine of the same scene. Refuses (with the reason)
    /// a snapshot whose array sizes do not fit this scene, so a bad one cannot panic later.
    pub fn restore(&mut self, s: EngineState) -> Result<(), String> {
        let n = s.state.len();
        // Lists lag behind an insertion until the next build (`need_rebuild`).
        let nl_ok = s.nl.start.len() == n + 1 || (s.need_rebuild && s.nl.start.len() <= n + 1);
        let fits = s.walls.len() == self.walls.len()
            && s.x_build.len() == n
            && s.wall_touch.len() == n
            && s.wall_hist.len() == n * self.n_facets
            && s.mesh_hist.len() == n * self.mesh_slots
            && s.bodies.body_of.len() == if self.plan.clumps { n } else { 0 }
            && nl_ok
            && s.nl.pi.iter().chain(&s.nl.pj).all(|&i| (i as usize) < n);
        if !fits {
            return Err(format!(
                "its engine state ({n} particles, {} walls) does not fit this scene",
                s.walls.len()
            ));
        }
        for (g, (pose, removed)) in self.walls.iter_mut().zip(s.walls) {
            // Static walls keep the deck geometry exactly (their pose is the rest pose).
            if g.moving {
                g.set_pose(pose);
            }
            g.removed = removed;
        }
        self.state = s.state;
        self.bodies = s.bodies;
        self.nl = s.nl;
        self.wall_hist = s.wall_hist;
        self.mesh_hist = s.mesh_hist;
        self.wall_touch = s.wall_touch;
        self.x_build = s.x_build;
        self.need_rebuild = s.need_rebuild;
        self.forces_valid = s.forces_valid;
        self.drifted = None;
        self.steps = s.steps;
        self.next_id = s.next_id;
        self.lost = s.lost;
        self.next_body = s.next_body;
        self.contacts = s.contacts;
        self.max_overlap = s.max_overlap;
        Ok(())
    }
}
