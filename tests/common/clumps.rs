//! Clump scenes from deck text (the deck path users take): write a deck to a temp folder,
//! build the scene and plan.
#![allow(dead_code)] // each test binary uses a different subset

use crate::scratch::{Scratch, scratch};
use demdeck::scene::Scene;
use demdeck::scene::plan::Plan;
use std::path::PathBuf;

/// Write `deck` as `name.deck` in a fresh temp folder (gone with the returned guard), with
/// `extra` files beside it.
fn write_deck(name: &str, deck: &str, extra: &[(&str, &str)]) -> (Scratch, PathBuf) {
    let dir = scratch(&format!("clump-{name}"));
    for (f, text) in extra {
        std::fs::write(dir.join(f), text).unwrap();
    }
    let path: PathBuf = dir.join(format!("{name}.deck"));
    std::fs::write(&path, deck).unwrap();
    (dir, path)
}

/// Build the scene of `deck` (written as `name.deck` in a fresh temp folder, with
/// `extra` files beside it). Panics with the rendered diagnostics if the deck is bad.
pub fn scene_of(name: &str, deck: &str, extra: &[(&str, &str)]) -> (Scene, Plan) {
    let (_dir, path) = write_deck(name, deck, extra);
    let (sources, built) = demdeck::scene::load(&path, &[]);
    let built = built.unwrap_or_else(|d| panic!("{}", d.render(&sources, false)));
    let plan = Plan::from_scene(&built.scene);
    (built.scene, plan)
}

/// The diagnostics of a deck that must fail, rendered.
pub fn errors_of(name: &str, deck: &str, extra: &[(&str, &str)]) -> String {
    let (_dir, path) = write_deck(name, deck, extra);
    let (sources, built) = demdeck::scene::load(&path, &[]);
    match built {
        Ok(_) => panic!("deck {name} should fail"),
        Err(d) => d.render(&sources, false),
    }
}

/// Gravel and steel (Table 1) with Table 10's gravel-gravel and gravel-steel laws, or the
/// given overrides; no gravity unless the deck adds it.
pub fn materials(en_gg: f64, mu_gg: f64, en_gs: f64, mu_gs: f64) -> String {
    format!(
        "material gravel density 2760 kg/m3 youngs 60 GPa poisson 0.25\n\
         material steel density 7850 kg/m3 youngs 208 GPa poisson 0.30\n\
         contact gravel gravel kn 1e5 N/m en {en_gg} mu {mu_gg}\n\
         contact gravel steel kn 1e5 N/m en {en_gs} mu {mu_gs}\n"
    )
}

pub const GRAVEL10: &str = include_str!("../../decks/templates/gravel10.txt");
