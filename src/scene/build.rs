//! Deck -> Scene: runs the commands in order through the registry, evaluates variables and
//! units, resolves names, and validates the whole scene. Also derives the Plan.

use super::Scene;
use super::contact::{PairParams, kappa};
use super::plan::Plan;

/// Derive per-pair constants and feature switches for a scene.
pub fn plan_of(scene: &Scene) -> Plan {
    let n_types = scene.templates.len();
    let n_walls = scene.walls.len();
    let mats: Vec<_> = scene.materials.values().collect();
    let mut pair = vec![None; n_types * n_types];
    let mut wall = vec![None; n_types * n_walls];
    let mut tn_min = f64::INFINITY;
    for (i, ti) in scene.templates.values().enumerate() {
        for (j, tj) in scene.templates.values().enumerate() {
            if let Some(law) = scene.contacts.get(ti.material, tj.material) {
                let meff = ti.mass * tj.mass / (ti.mass + tj.mass);
                let k = kappa(mats[ti.material as usize], mats[tj.material as usize]);
                let p = PairParams::derive(law, k, meff);
                tn_min = tn_min.min(p.tn);
                pair[i * n_types + j] = Some(p);
            }
        }
        for (w, wl) in scene.walls.values().enumerate() {
            if let Some(law) = scene.contacts.get(ti.material, wl.material) {
                let k = kappa(mats[ti.material as usize], mats[wl.material as usize]);
                let p = PairParams::derive(law, k, ti.mass);
                tn_min = tn_min.min(p.tn);
                wall[i * n_walls + w] = Some(p);
            }
        }
    }
    let all = || pair.iter().chain(wall.iter()).flatten();
    let rolling = all().any(|p| p.muroll > 0.0);
    let tangential = all().any(|p| p.mu > 0.0);
    let mut notes = Vec::new();
    notes.push(format!(
        "tangential spring with history: {}",
        if tangential {
            "on"
        } else {
            "off, no pair sets mu > 0"
        }
    ));
    notes.push(format!(
        "rolling friction (constant directional torque): {}",
        if rolling {
            "on"
        } else {
            "off, no pair sets muroll > 0"
        }
    ));
    Plan {
        rolling,
        tangential,
        n_types,
        pair,
        n_walls,
        wall,
        tn_min,
        dt: scene.timestep,
        notes,
    }
}
