//! demdeck: a declarative Discrete Element Method simulator for granular materials.
//!
//! Data flows one way: deck text -> [`deck`] (syntax tree with spans) -> [`scene`] (typed,
//! validated simulation graph) -> [`scene::plan`] (what this scene needs) -> [`engine`]
//! (state over time) -> [`output`] (HDF5 dumps, summary.json).

pub mod deck;
pub mod engine;
pub mod liggghts;
pub mod math;
pub mod output;
pub mod run;
pub mod scene;
