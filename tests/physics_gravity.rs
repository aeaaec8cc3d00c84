//! `gravity` given again after a run: from that stage on the new vector applies (a settled
//! bed tilted, as LIGGGHTS's `unfix` and `fix gravity` between runs). A free sphere's speed
//! follows v = g1 T1 + g2 T2 exactly (velocity Verlet is exact under constant forces, and
//! the forces are evaluated again at the change); a run continued from a checkpoint written
//! after the change keeps the new gravity; `check` and the LIGGGHTS export carry the stage.

#[path = "common/scratch.rs"]
mod scratch;

use demdeck::run::{self, Progress, RunOptions};
use scratch::scratch as tmp;
use std::path::{Path, PathBuf};

/// One 5 mm POM sphere at rest, free (no walls): 1,000 steps under g1 = (0, 0, -9.81),
/// then g2 = (5, 0, 0) for 1,250 steps; checkpoints every 5 ms (the last at 0.02 s, after
/// the change).
const DECK: &str = r#"title "gravity stage"
domain -1 1 -1 1 -1 1
material pom density 1430 kg/m3 youngs 2.84 GPa poisson 0.35
contact pom pom kn 1e5 N/m en 0.87 mu 0.24
template p5 sphere diameter 5 mm material pom
insert one at 0 0 0 template p5
timestep 1e-5 s
measure ke kinetic every 2.5 ms
restart every 5 ms file ck.bin
run 0.01 s
gravity 5 0 0
run 0.0125 s
"#;

fn deck(dir: &Path) -> PathBuf {
    write_deck(dir, DECK)
}

fn write_deck(dir: &Path, text: &str) -> PathBuf {
    let path = dir.join("gravity.deck");
    std::fs::write(&path, text).unwrap();
    path
}

/// Runs the deck (continuing from `resume` if given); returns the kinetic energy samples
/// as (time, value).
fn run_deck(path: &Path, out: &Path, resume: Option<PathBuf>) -> Vec<(f64, f64)> {
    let scene = demdeck::scene::load(path, &[]).1.ok().unwrap().scene;
    let opts = RunOptions {
        out_dir: out.to_path_buf(),
        threads: 1,
        progress: Progress::Quiet,
        interrupt: None,
        resume,
    };
    let s = run::execute(&scene, &opts).unwrap();
    s.write(&out.join("summary.json")).unwrap();
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let ke = &v["measures"]["ke"];
    let f = |k: &str| -> Vec<f64> {
        (ke[k].as_array().unwrap().iter())
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    f("time_s").into_iter().zip(f("series")).collect()
}

/// 1/2 m |v|^2 at time t of a free body of mass m: v = g1 t up to 0.01 s, then
/// + g2 (t - 0.01).
fn closed_form(m: f64, t: f64) -> f64 {
    let (t1, t2) = (t.min(0.01), (t - 0.01).max(0.0));
    let (vx, vz) = (5.0 * t2, -9.81 * t1);
    0.5 * m * (vx * vx + vz * vz)
}

/// Runs `text` (the deck above, its template maybe changed) and compares every kinetic
/// energy sample with the closed form for the template's mass.
fn assert_free_flight(name: &str, text: &str) {
    let dir = tmp(name);
    let path = write_deck(&dir, text);
    let scene = demdeck::scene::load(&path, &[]).1.ok().unwrap().scene;
    let m = scene.templates["p5"].mass;
    let samples = run_deck(&path, &dir.join("out"), None);
    assert_eq!(samples.len(), 10, "samples every 2.5 ms from 0 to 22.5 ms");
    for &(t, ke) in &samples[1..] {
        let want = closed_form(m, t);
        assert!(
            ((ke - want) / want).abs() < 1e-10,
            "t = {t} s: kinetic energy {ke:e} J, closed form {want:e} J"
        );
    }
}

#[test]
fn a_gravity_change_after_a_run_applies_from_there_on_exactly() {
    assert_free_flight("closed-form", DECK);
}

/// A rigid body sums its members' gravity (`Bodies::reduce`, which takes the weight's lever
/// arm off: unequal spheres, whose volume-weighted centres are not the centre of mass): the
/// same flight, without spin.
#[test]
fn a_clump_follows_the_change_too() {
    let clump = DECK.replace(
        "template p5 sphere diameter 5 mm material pom",
        "template p5 clump spheres 0 0 0 2.5 mm  3 mm 0 0 1.6 mm material pom",
    );
    assert_ne!(clump, DECK);
    assert_free_flight("clump", &clump);
}

#[test]
fn a_run_continued_after_the_change_keeps_the_new_gravity() {
    let dir = tmp("restart");
    let path = deck(&dir);
    let (whole, cont) = (dir.join("whole"), dir.join("cont"));
    let reference = run_deck(&path, &whole, None);
    // The last checkpoint (0.02 s) is in the second run, after the change.
    std::fs::create_dir_all(&cont).unwrap();
    std::fs::copy(whole.join("ck.bin"), cont.join("ck.bin")).unwrap();
    let continued = run_deck(&path, &cont, Some(cont.join("ck.bin")));
    let last = |s: &[(f64, f64)]| s.last().copied().unwrap();
    assert_eq!(last(&continued).0, last(&reference).0);
    assert_eq!(
        last(&continued).1.to_bits(),
        last(&reference).1.to_bits(),
        "continued {:e} J, uninterrupted {:e} J",
        last(&continued).1,
        last(&reference).1
    );
}

#[test]
fn check_and_the_liggghts_export_carry_the_change() {
    let dir = tmp("export");
    let path = deck(&dir);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_demdeck"))
        .arg("check")
        .arg(&path)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("run 0.01 s (1000 steps)\n  gravity (5.0000, 0.0000, 0.0000) m/s2 from here on\n  run 0.0125 s"),
        "check's stages:\n{text}"
    );
    let scene = demdeck::scene::load(&path, &[]).1.ok().unwrap().scene;
    demdeck::liggghts::export(&scene, &dir.join("lig")).unwrap();
    let input = std::fs::read_to_string(dir.join("lig/in.liggghts")).unwrap();
    let from = input
        .find("fix gravity all gravity 9.81e0 vector 0e0 0e0 -1e0")
        .unwrap();
    assert!(
        input[from..].contains(
            "run 1000\nunfix gravity\nfix gravity all gravity 5e0 vector 1e0 0e0 0e0\nrun 1250\n"
        ),
        "the export's runs:\n{}",
        &input[from..]
    );
}
