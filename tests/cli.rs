//! The command line as a user meets it: shipped decks run, bad decks exit with code 2 and a
//! located message, results do not depend on the thread count.

#[path = "common/scratch.rs"]
mod scratch;

use scratch::scratch as tmp;
use std::path::{Path, PathBuf};
use std::process::Command;

fn demdeck() -> Command {
    Command::new(env!("CARGO_BIN_EXE_demdeck"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn drop_deck_rebound_ratio_equals_restitution() {
    let out = tmp("drop");
    let st = demdeck()
        .args(["run", "decks/drop.deck", "--quiet", "--out"])
        .arg(&out)
        .current_dir(root())
        .status()
        .unwrap();
    assert!(st.success());
    let s = summary(&out);
    for key in [
        "deck",
        "seed",
        "particles",
        "steps",
        "sim_time_s",
        "wall_time_s",
        "timestep_s",
        "measures",
    ] {
        assert!(s.get(key).is_some(), "summary.json lacks `{key}`");
    }
    let e = s["measures"]["rebound"]["value"]
        .as_f64()
        .expect("a rebound ratio");
    assert!(
        (e - 0.80).abs() / 0.80 < 0.005,
        "rebound/impact velocity ratio {e:.5}, expected e_n = 0.80 within 0.5 %"
    );
    assert_eq!(s["particles"], 1);
    assert!(out.join("drop.h5").exists() && out.join("drop.xdmf").exists());
    // The study's own impact peaks at 0.545 % of the diameter: no overlap warning.
    let peak = s["measures"]["max_overlap_ratio"]["max"].as_f64().unwrap();
    assert!(peak > 0.005 && peak < 0.006, "peak overlap {peak}");
    assert_eq!(s["warnings"], serde_json::json!([]), "{}", s["warnings"]);
    // The lists are rebuilt each time the sphere has moved half the 0.5 mm skin: along the
    // 50 mm fall and the rise after the bounce (at e, for the 0.15 s less the fall time).
    let (g, h, half_skin): (f64, f64, f64) = (9.81, 0.05, 0.25e-3);
    let v0 = (2.0 * g * h).sqrt();
    let after = 0.15 - v0 / g;
    let rise = e * v0 * after - 0.5 * g * after * after;
    let expected = 1.0 + (h + rise) / half_skin;
    let builds = s["neighbor_builds"].as_f64().expect("neighbour builds");
    assert!(
        (builds - expected).abs() <= 3.0,
        "{builds} neighbour builds, expected {expected:.1} (one per 0.25 mm travelled)"
    );
}

#[test]
fn settle_deck_dumps_are_bit_identical_with_one_and_two_threads() {
    let mut bytes = Vec::new();
    for threads in ["1", "2"] {
        let out = tmp(&format!("det{threads}"));
        let st = demdeck()
            .args([
                "run",
                "decks/settle.deck",
                "--quiet",
                "--set",
                "tmax=0.03",
                "--threads",
                threads,
                "--out",
            ])
            .arg(&out)
            .current_dir(root())
            .status()
            .unwrap();
        assert!(st.success());
        bytes.push(std::fs::read(out.join("bed.h5")).unwrap());
        assert!(summary(&out)["particles"].as_u64().unwrap() > 2000);
    }
    assert!(
        bytes[0] == bytes[1],
        "bed.h5 differs between 1 and 2 threads"
    );
}

#[test]
fn too_large_time_step_is_refused_by_check_with_the_safe_value() {
    let dir = tmp("dt");
    let out = demdeck()
        .args(["check", "decks/drop.deck", "--set", "en=0.8"])
        .arg("--out")
        .arg(dir.as_os_str())
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let deck = dir.join("drop.deck");
    let text = std::fs::read_to_string(root().join("decks/drop.deck")).unwrap();
    assert!(
        text.contains("timestep auto fraction ${dtfrac}"),
        "drop.deck's time step line moved"
    );
    std::fs::write(
        &deck,
        text.replace("timestep auto fraction ${dtfrac}", "timestep 5e-5 s"),
    )
    .unwrap();
    let out = demdeck()
        .arg("check")
        .arg(&deck)
        .current_dir(root())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("above the stability limit")
            && err.contains("largest safe step is t_n/10 = 9.6353e-6 s"),
        "{err}"
    );
    assert!(
        err.contains(&format!("{}:", deck.display())),
        "message names the file: {err}"
    );
}

#[test]
fn misspelt_command_gets_a_suggestion_and_exit_code_2() {
    let dir = tmp("typo");
    let deck = dir.join("typo.deck");
    std::fs::write(
        &deck,
        "domain 0 1 0 1 0 1\nmaterail pom density 1000 youngs 1e9 poisson 0.3\n",
    )
    .unwrap();
    let out = demdeck().arg("check").arg(&deck).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        err.contains(":2:1: error: unknown command `materail`")
            && err.contains("did you mean `material`?"),
        "{err}"
    );
}

#[test]
fn help_prints_syntax_example_and_defaults_for_every_command() {
    for c in demdeck::scene::registry::COMMANDS {
        let out = demdeck().args(["help", c.name]).output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success());
        for part in ["Syntax:", "Example:", "Defaults:"] {
            assert!(
                text.contains(part),
                "`demdeck help {}` lacks {part}",
                c.name
            );
        }
    }
    let out = demdeck().args(["help", "contactt"]).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("did you mean `contact`?"));
}

#[test]
fn help_into_a_closed_pipe_ends_without_a_panic() {
    // The reader is gone before demdeck writes (it takes milliseconds to start).
    let mut child = demdeck()
        .arg("help")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "stderr: {err}");
}

/// A run whose stdout and stderr readers are gone still finishes: its files are written, its
/// exit status is success and nothing panics (`demdeck run deck 2>&1 | head` must not cost
/// the run).
#[test]
fn a_run_into_closed_pipes_still_writes_its_outputs() {
    let out = tmp("closed-pipes");
    let mut child = demdeck()
        .args(["run", "decks/drop.deck", "--out"])
        .arg(&out)
        .current_dir(root())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    drop(child.stderr.take());
    let status = child.wait().unwrap();
    assert!(status.success(), "exit status {status}");
    let s = summary(&out);
    assert!(s["steps"].as_u64().unwrap() > 0);
    assert!(out.join("drop.h5").exists());
}

/// The first line of `demdeck check DECK` (run from the repository) that contains `key`,
/// trimmed. Each call has its own output folder: `check` probes that the outputs can be
/// created, and tests run in parallel.
fn check_line(deck: &str, key: &str) -> Option<String> {
    check_line_set(deck, &[], key)
}

/// [`check_line`] with more arguments (`--set NAME=VALUE`).
fn check_line_set(deck: &str, args: &[&str], key: &str) -> Option<String> {
    let dir = tmp("check");
    let out = demdeck()
        .args(["check", deck])
        .args(args)
        .arg("--out")
        .arg(dir.as_os_str())
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{deck}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let line = text.lines().find(|l| l.contains(key));
    line.map(|l| l.trim().to_string())
}

/// `check` names the lane wall test when the engine uses it: every deck whose walls are
/// planes and cylinders (the plate's five planes, the beds' single floor, the settling
/// deck's floor and cylinder, the drum's cylinder).
#[test]
fn check_names_the_lane_wall_test_for_planes_and_cylinders() {
    let note = |deck: &str| check_line(deck, "wall test:");
    let lanes = |n: &str| {
        Some(format!(
            "wall test: particles four at a time against {n} (planes, boxes, cylinders); a particle away from all of them skips the wall loop"
        ))
    };
    assert_eq!(note("decks/vibrating_plate.deck"), lanes("5 walls"));
    assert_eq!(note("decks/bench/bed.deck"), lanes("1 wall"));
    assert_eq!(note("decks/settle.deck"), lanes("2 walls"));
    assert_eq!(note("decks/drum.deck"), lanes("1 wall"));
}

/// `check` names the neighbour build's visit: in cell order, the later cells four candidates
/// at a time, for the large sphere beds; the later cells with the pairs sorted into rows
/// after for the small plate and for clumps; cells of the largest pair's cutoff, but of the
/// smallest particle's reach for a wide mixture.
#[test]
fn check_names_the_neighbour_build() {
    let note = |deck: &str| check_line(deck, "neighbour build:").unwrap_or_default();
    let ordered = |cells: &str| {
        format!(
            "neighbour build: cell order: a particle's own cell from itself on; {cells}; as ranges of indices; four candidates at a time"
        )
    };
    let largest =
        |mm: &str| format!("cells of 2 r_max + skin = {mm} mm, and the later of its 27 cells");
    let whole = |cells: &str| {
        format!(
            "neighbour build: the particles visited in cell order, each its own cell's later particles; {cells}; the pairs sorted into rows after"
        )
    };
    // 5 mm spheres, skin 0.7 mm; 5/7/10 mm.
    assert_eq!(note("decks/bench/bed.deck"), ordered(&largest("5.700")));
    assert_eq!(note("decks/bench/mix.deck"), ordered(&largest("10.700")));
    // 2.5/7/10 mm: 1.25 + 5 + 0.7 mm.
    let wide = ["--set", "D1=2.5 mm", "--set", "dt=1.5e-6 s"];
    assert_eq!(
        check_line_set("decks/bench/mix.deck", &wide, "neighbour build:").unwrap_or_default(),
        ordered(
            "cells of the smallest reach r_min + r_max + skin = 6.950 mm (a wide mixture), and of them the later ones within a particle's own reach"
        )
    );
    assert_eq!(
        note("decks/vibrating_plate.deck"),
        format!(
            "{} (below 1024 particles, kept in insertion order)",
            whole(&largest("5.500"))
        )
    );
    assert_eq!(
        note("decks/bench/clumps.deck"),
        format!(
            "{} (a body's members are not in cell order)",
            whole(&largest("4.362"))
        )
    );
}

/// `check` names the one-size kernels for a scene of one sphere template only: the bed of
/// 5 mm spheres, not the mix of three sizes, nor the clumps.
#[test]
fn check_names_the_one_size_kernels_only_for_one_sphere_template() {
    let note = |deck: &str| check_line(deck, "sphere size:").unwrap_or_default();
    let one = "sphere size: one template, one size (radius, mass and inertia broadcast, not loaded per particle)";
    let per = "sphere size: per particle (loaded per contact and particle)";
    assert_eq!(note("decks/bench/bed.deck"), one);
    assert_eq!(note("decks/bench/mix.deck"), per);
    assert_eq!(note("decks/bench/clumps.deck"), per);
}

/// `check` names where the pair kernel takes its constants: sizes of one material share
/// one law but gamma_n and k_t; a second material with another friction has them per
/// template pair.
#[test]
fn check_names_the_pair_constants_a_mixture_shares() {
    let dir = tmp("pair_constants");
    let deck = "domain 0 0.05 0 0.05 0 0.1
material pom   density 1430 kg/m3 youngs 2.84 GPa poisson 0.35
material steel density 7850 kg/m3 youngs 200 GPa poisson 0.3
contact pom pom     kn 1e5 N/m en 0.87 mu 0.24
contact pom steel   kn 1e5 N/m en 0.87 mu 0.3
contact steel steel kn 1e5 N/m en 0.87 mu 0.24
template a sphere diameter 5 mm material pom
template b sphere diameter 7 mm material MATERIAL
insert bed pack region box 0 0.05 0 0.05 0 0.1 template a fraction 0.5 template b fraction 0.5 count 100
timestep 1e-6 s
run 1e-5 s
";
    for (material, note) in [
        (
            "pom",
            "pair constants: one law for every template pair but gamma_n and k_t",
        ),
        ("steel", "pair constants: per template pair"),
    ] {
        let path = dir.join(format!("{material}.deck"));
        std::fs::write(&path, deck.replace("MATERIAL", material)).unwrap();
        let out = demdeck().arg("check").arg(&path).output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(text.contains(note), "{material}: {text}");
    }
}
