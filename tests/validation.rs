//! Cross-validation against LIGGGHTS 3.8 (validation/README.md), through
//! [`demdeck::validate`], the code `demdeck validate` runs: each case runs in demdeck and in
//! LIGGGHTS (from the export of the same deck, checked against the committed one), the
//! quantities of its `case.toml` are measured from both codes' dumps and compared within
//! the stated tolerances. Each case writes `target/validation/<case>/report.md` (and plots);
//! `target/validation/report.md` collects them.
//!
//! LIGGGHTS must be on PATH (`apt-get install -y liggghts`); without it the tests fail.
//! The quick cases run here; the bulk ones (slump, drum, vibrating plate: minutes per code)
//! are ignored, run them with `demdeck validate slump drum vibrating_plate` or
//! `cargo test --release --test validation -- --ignored`.

use std::path::{Path, PathBuf};

fn case(name: &str) {
    let opts = demdeck::validate::Options::in_repository(
        Path::new(env!("CARGO_MANIFEST_DIR")),
        PathBuf::from(env!("CARGO_BIN_EXE_demdeck")),
    );
    let r = demdeck::validate::run_case(name, &opts).unwrap_or_else(|e| panic!("case {name}: {e}"));
    println!("{}", r.markdown);
    let _ = demdeck::validate::write_report(&opts, "cargo test --release --test validation");
    assert!(r.passed(), "case {name}:\n{}", r.failures().join("\n"));
}

#[test]
fn impact() {
    case("impact");
}

#[test]
fn oblique() {
    case("oblique");
}

#[test]
fn headon() {
    case("headon");
}

#[test]
fn rolling() {
    case("rolling");
}

#[test]
fn incline() {
    case("incline");
}

/// Three seeds (case.toml), so that an offset between the codes shows apart from one
/// realization's chaos: about 2 min per seed on one core (LIGGGHTS ~70 s, demdeck ~50 s),
/// two seeds at a time.
#[test]
fn bed() {
    case("bed");
}

#[test]
#[ignore = "bulk case, minutes per code: `demdeck validate slump`"]
fn slump() {
    case("slump");
}

#[test]
#[ignore = "bulk case, minutes per code: `demdeck validate drum`"]
fn drum() {
    case("drum");
}

#[test]
#[ignore = "bulk case, minutes per code: `demdeck validate vibrating_plate`"]
fn vibrating_plate() {
    case("vibrating_plate");
}

/// The committed LIGGGHTS input of every case, the bulk ones included, is what the deck
/// exports now (no LIGGGHTS run: this guards the export of moving and finite walls in CI).
#[test]
fn committed_exports_are_current() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    // Exports go to a scratch folder: the case tests use target/validation/ concurrently.
    let opts = demdeck::validate::Options {
        work: std::env::temp_dir().join(format!("demdeck-exports-{}", std::process::id())),
        ..demdeck::validate::Options::in_repository(&root, PathBuf::new())
    };
    let names = demdeck::validate::case_names(&opts.cases);
    assert!(names.len() >= 8, "cases: {names:?}");
    for name in &names {
        let ex = demdeck::validate::export_case(name, &opts).unwrap_or_else(|e| panic!("{e}"));
        // Each seed of a chaotic case reaches the deck's `seed` through `--set seed=N`.
        for seed in ex
            .toml
            .seeds()
            .unwrap_or_else(|e| panic!("case {name}: {e}"))
        {
            let (_, built) = demdeck::scene::load(&ex.deck, &[format!("seed={seed}")]);
            let scene = built.unwrap_or_else(|_| panic!("case {name}: no build with seed {seed}"));
            assert_eq!(
                scene.scene.seed, seed,
                "case {name}: `seed ${{seed}}` in its deck"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&opts.work);
}
