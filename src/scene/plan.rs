//! The plan: what this scene needs, decided once from the scene, printed by `demdeck check`.

use super::{PairParams, Scene};
use crate::math::Real;

/// Kernels and constants chosen for one scene.
#[derive(Clone, Debug)]
pub struct Plan {
    /// Some pair has mu_roll > 0: the rolling-torque kernel runs.
    pub rolling: bool,
    /// Some pair has mu > 0: the tangential spring with history runs.
    pub tangential: bool,
    /// Some template is a clump: every particle is a member sphere of a rigid body (a
    /// sphere template is a one-member body) and the body integrator runs. Off: the
    /// sphere-only kernel, no body indirection.
    pub clumps: bool,
    /// Number of template types; `pair[i * n_types + j]` are the constants for templates i, j.
    pub n_types: usize,
    /// Per template pair constants; `None` where the material pair has no law (then the
    /// scene guarantees the pair never touches... or validation refused the deck).
    pub pair: Vec<Option<PairParams>>,
    /// Every template pair has a law and all have the same constants: the pair kernel
    /// broadcasts them instead of loading them per contact.
    pub uniform_pair: Option<PairParams>,
    /// Without `uniform_pair`: every template pair has a law and they differ only in the
    /// constants that follow m_eff (one material pair in a mixture of sizes): the pair
    /// kernel broadcasts these constants but gamma_n and k_t, which it loads per contact.
    pub shared_pair: Option<PairParams>,
    /// The scene has one template, a sphere: every particle has its radius, mass and
    /// inertia, and the passes broadcast them instead of loading them per contact or
    /// particle.
    pub uniform_sphere: Option<OneSize>,
    /// Per (template, wall) constants: `wall[t * n_walls + w]`.
    pub n_walls: usize,
    pub wall: Vec<Option<PairParams>>,
    /// Smallest contact duration over all pairs that can touch, s.
    pub tn_min: Real,
    /// The time step, s.
    pub dt: Real,
    /// Human-readable decisions, one line each ("rolling friction: off, no pair sets muroll").
    pub notes: Vec<String>,
}

/// The one sphere template's radius, mass and inertia, as the state holds them
/// (`State::push`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OneSize {
    pub radius: Real,
    pub mass: Real,
    pub inv_mass: Real,
    pub inv_inertia: Real,
}

impl Plan {
    pub fn pair(&self, ti: u16, tj: u16) -> Option<&PairParams> {
        self.pair[ti as usize * self.n_types + tj as usize].as_ref()
    }
    pub fn wall(&self, t: u16, w: usize) -> Option<&PairParams> {
        self.wall[t as usize * self.n_walls + w].as_ref()
    }
    /// Every template pair has a law (the neighbour build then skips the lookup).
    pub fn every_pair_has_law(&self) -> bool {
        self.pair.iter().all(Option::is_some)
    }
}

impl Plan {
    /// Derive the plan of a validated scene.
    pub fn from_scene(scene: &Scene) -> Plan {
        super::build::plan_of(scene)
    }
}
