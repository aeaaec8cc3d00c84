//! Arbitrary bytes (as UTF-8, lossily) through everything `demdeck check` does with a deck
//! short of writing files: parse, build and validate, render the diagnostics, plan, and
//! trial insertion. None of it may panic, and every diagnostic must point into its file.
#![no_main]

use demdeck::deck::{self, Diagnostics, SourceMap};
use demdeck::scene::plan::Plan;
use demdeck::scene::{Amount, Scene, build, check};
use libfuzzer_sys::fuzz_target;

/// Trial insertion beyond this many particles only makes the fuzzer slow.
const MAX_TRIAL_PARTICLES: f64 = 10_000.0;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    // `include` reads the real file system: keep the fuzzer out of /proc (e.g. /proc/kcore).
    if text.contains("proc") {
        return;
    }
    let mut sources = SourceMap::default();
    let deck = match deck::load_str("fuzz.deck", &text, &mut sources) {
        Ok(d) => d,
        Err(e) => return verify(&e, &sources),
    };
    let built = match build::from_deck(&deck, &sources, "fuzz.deck", Vec::new()) {
        Ok(b) => b,
        Err(e) => return verify(&e, &sources),
    };
    verify(&built.warnings, &sources);
    let _ = Plan::from_scene(&built.scene);
    if requested(&built.scene) <= MAX_TRIAL_PARTICLES {
        let (_, diags) = check::trial_inserts(&built.scene);
        verify(&diags, &sources);
    }
});

/// Particles all inserts ask for (as the engine counts them).
fn requested(scene: &Scene) -> f64 {
    scene
        .inserts
        .iter()
        .map(|i| match i.amount {
            Amount::Count(n) => n as f64,
            Amount::Mass(m) => {
                let mass = |t: u16| scene.templates[t as usize].mass;
                i.mix.iter().map(|&(t, f)| (f * m / mass(t)).round()).sum()
            }
        })
        .sum()
}

/// Every diagnostic has a message and spans on char boundaries of its file, and renders.
fn verify(diags: &Diagnostics, sources: &SourceMap) {
    for d in &diags.0 {
        assert!(!d.message.is_empty(), "empty message");
        let spans = d.primary.iter().chain(&d.secondary).map(|(s, _)| s);
        for s in spans {
            let text = &sources.get(s.file).text;
            assert!(
                s.start <= s.end && text.get(s.start..s.end).is_some(),
                "span {s:?} outside its file of {} bytes: {}",
                text.len(),
                d.message
            );
        }
        let _ = d.render(sources, false);
    }
}
