//! The sphere DEM engine: state, neighbour search, contact laws, walls, integration.
//!
//! PUBLIC API CONTRACT (used by `run.rs`, `scene::build` and tests; keep these signatures):
//!
//! ```ignore
//! let mut eng = Engine::new(&scene, &plan);
//! eng.insert(0)?;                 // perform scene.inserts[0]; Err(InsertShort) if not all fit
//! while eng.time() < t_end { eng.step()?; }   // Err(Diagnostic) from the stability guards
//! eng.state.x / .v / .w / .radius / .id / .template  // SoA arrays
//! eng.kinetic_energy(); eng.max_overlap_ratio(); eng.contact_count(); eng.counters()
//! ```

// modules are created by the engine work: state, insert, neighbor, contact, walls, integrate, step, guard, counters
