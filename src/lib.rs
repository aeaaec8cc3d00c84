//! demdeck: a declarative Discrete Element Method simulator for granular materials.
//!
//! Data flows one way: deck text -> [`deck`] (syntax tree with spans) -> [`scene`] (typed,
//! validated simulation graph) -> [`scene::plan`] (what this scene needs) -> [`engine`]
//! (state over time) -> [`output`] (HDF5 dumps, summary.json).

// `Diagnostic` is the error type users see (message, spans, help); it is large by design
// and returned only on failure paths, so boxing it would buy nothing.
#![allow(clippy::result_large_err)]

pub mod console;
pub mod deck;
pub mod engine;
pub mod liggghts;
pub mod math;
pub mod measure;
pub mod output;
pub mod restart;
pub mod run;
pub mod scene;
pub mod validate;
