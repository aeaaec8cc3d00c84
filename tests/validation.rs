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

use std::path::PathBuf;

fn case(name: &str) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let opts = demdeck::validate::Options {
        root: root.clone(),
        demdeck: PathBuf::from(env!("CARGO_BIN_EXE_demdeck")),
    };
    let r = demdeck::validate::run_case(name, &opts).unwrap_or_else(|e| panic!("case {name}: {e}"));
    println!("{}", r.markdown);
    let _ = demdeck::validate::write_report(&root, &[], "cargo test --release --test validation");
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

/// About 100 s on 2 cores (LIGGGHTS ~45 s, demdeck ~55 s).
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
