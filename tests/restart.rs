//! Restart: a run killed (SIGKILL) or interrupted (Ctrl-C) after a checkpoint and continued
//! with `demdeck run DECK --restart FILE` ends with the uninterrupted run's dump files, byte
//! for byte, and its summary.json measures; a deck that differs only after the checkpoint's
//! stage continues it to that deck's own numbers; a checkpoint of another deck, of other
//! `--set` values, or a damaged one is refused with exit code 2 before any output is touched.

#[path = "common/scratch.rs"]
mod scratch;

use demdeck::engine::Engine;
use demdeck::run::{self, Progress, RunOptions};
use scratch::scratch as tmp;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

/// Friction and rolling friction, a vibrating floor, a rotating cup, a mesh screen, two
/// insertions with runs between them, a run until rest, measures and a dump.
const SPHERES: &str = r#"title "restart: spheres"
seed 3
variable mu 0.24
domain -0.03 0.03 -0.03 0.03 -0.01 0.1
material pom   density 1430 kg/m3 youngs 2.84 GPa poisson 0.35
material steel density 7850 kg/m3 youngs 208 GPa poisson 0.30
contact pom pom   kn 1e5 N/m en 0.87 mu ${mu} muroll 3.83e-5 m
contact pom steel kn 1e5 N/m en 0.80 mu 0.41 muroll 6.99e-5 m
template p5 sphere diameter 5 mm material pom
template p4 sphere diameter 4 mm material pom
wall floor plane point 0 0 0 normal 0 0 1 material steel
wall cup cylinder axis z center 0 0 radius 20 mm extent 0 60 mm material steel
wall sieve screen aperture 4.6 mm wire 1 mm region -20 20 -20 20 mm height 30 mm material steel
motion shake floor wiggle direction 0 0 1 amplitude 0.5 mm frequency 30 Hz start 0.05 s
motion spin cup rotate axis 0 0 1 point 0 0 0 omega 60 rpm
insert low pack region cylinder axis z center 0 0 radius 19 mm extent 2 mm 27 mm template p5 count 100
timestep auto
dump bed hdf5 every 10 ms fields id position velocity omega radius template force
measure ke kinetic every 5 ms
measure h bed plate floor from 0.05 s every 5 ms
measure through retained screen sieve every 5 ms
restart every 20 ms file ck.bin
run 0.05 s
insert high pack region cylinder axis z center 0 0 radius 19 mm extent 33 mm 55 mm template p4 fraction 0.6 template p5 fraction 0.4 count 100
run 0.04 s
run until rest hold 0.01 s max 0.05 s
"#;

/// Clumps (three overlapping spheres) mixed with spheres in a spinning cup that is then
/// removed, so the heap slumps and bodies leave the (narrow) domain and are lost.
const CLUMPS: &str = r#"title "restart: clumps"
seed 5
domain -0.021 0.021 -0.021 0.021 -0.01 0.1
material gravel density 2600 kg/m3 youngs 5 GPa poisson 0.25
material steel  density 7850 kg/m3 youngs 208 GPa poisson 0.30
contact gravel gravel kn 1e5 N/m en 0.6 mu 0.5 muroll 1e-5 m
contact gravel steel  kn 1e5 N/m en 0.6 mu 0.4 muroll 1e-5 m
template trio clump spheres 0 0 0 2 mm  2.5 mm 0 0 1.6 mm  -1 mm 1.5 mm 0 1.4 mm material gravel
template ball sphere diameter 4 mm material gravel
wall floor plane point 0 0 0 normal 0 0 1 material steel
wall cup cylinder axis z center 0 0 radius 20 mm extent 0 60 mm material steel
motion spin cup rotate axis 0 0 1 point 0 0 0 omega 300 rpm
insert a pack region cylinder axis z center 0 0 radius 19 mm extent 2 mm 50 mm template trio fraction 0.7 template ball fraction 0.3 count 120
timestep auto
dump bed hdf5 every 10 ms
measure ke kinetic every 5 ms
restart every 15 ms
run 0.05 s
remove wall cup
run 0.06 s
"#;

fn demdeck() -> Command {
    Command::new(env!("CARGO_BIN_EXE_demdeck"))
}

/// A deck and its uninterrupted run (made once per test binary, in Cargo's folder for
/// integration tests' files, replaced by the next run). Every run of a deck uses the same
/// deck path: dumps store it, so another path would give other bytes.
struct Reference {
    deck: PathBuf,
    out: PathBuf,
}

fn reference(cell: &'static OnceLock<Reference>, name: &str, text: &str) -> &'static Reference {
    cell.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("restart-{name}"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let deck = dir.join(format!("{name}.deck"));
        std::fs::write(&deck, text).unwrap();
        let out = dir.join("reference");
        let (code, err) = run(&deck, &out, &[]);
        assert_eq!(code, Some(0), "reference run failed: {err}");
        Reference { deck, out }
    })
}

fn spheres() -> &'static Reference {
    static R: OnceLock<Reference> = OnceLock::new();
    reference(&R, "spheres", SPHERES)
}

/// `demdeck run DECK --quiet --out OUT ARGS...`; returns (exit code, stderr).
fn run(deck: &Path, out: &Path, args: &[&str]) -> (Option<i32>, String) {
    let o = demdeck()
        .arg("run")
        .arg(deck)
        .args(["--quiet", "--out"])
        .arg(out)
        .args(args)
        .output()
        .unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Start the deck and send `signal` once its first checkpoint `ckpt` exists (while the run
/// is still going); returns the exit code.
fn stop_after_checkpoint(deck: &Path, out: &Path, ckpt: &str, signal: &str) -> Option<i32> {
    let mut child = demdeck()
        .arg("run")
        .arg(deck)
        .args(["--quiet", "--out"])
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !out.join(ckpt).exists() {
        if t0.elapsed() > Duration::from_secs(120) || child.try_wait().unwrap().is_some() {
            let _ = child.kill();
            let _ = child.wait();
            panic!("no checkpoint while the run was going");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let st = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    child.wait().unwrap().code()
}

/// summary.json without what depends on the wall clock: from `"measures"` up to
/// `"timings_s"` (compared as text, so floats are compared exactly), and the counts.
fn results(out: &Path) -> (String, serde_json::Value) {
    let text = std::fs::read_to_string(out.join("summary.json")).unwrap();
    let (a, b) = (
        text.find("\"measures\"").unwrap(),
        text.find("\"timings_s\"").unwrap(),
    );
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let counts = serde_json::json!([
        v["particles"],
        v["lost"],
        v["steps"],
        v["interrupted"],
        v["stages"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| (
                s["kind"].clone(),
                s["steps"].clone(),
                s["placed"].clone(),
                s["rest_reached"].clone()
            ))
            .collect::<Vec<_>>()
    ]);
    (text[a..b].to_string(), counts)
}

fn assert_same_as(out: &Path, reference: &Path, dump: &str) {
    for file in [format!("{dump}.h5"), format!("{dump}.xdmf")] {
        let (a, b) = (
            std::fs::read(out.join(&file)).unwrap(),
            std::fs::read(reference.join(&file)).unwrap(),
        );
        assert!(a == b, "{file} differs from the uninterrupted run's");
    }
    let (m, c) = results(out);
    let (mr, cr) = results(reference);
    assert_eq!(c, cr, "particles, lost, steps, interrupted, stages");
    assert!(
        m == mr,
        "summary.json measures differ from the uninterrupted run's"
    );
}

/// `--restart FILE` as arguments.
fn restart_from(file: &Path) -> [&str; 2] {
    ["--restart", file.to_str().unwrap()]
}

/// The tests here run one at a time: a child process that one test spawns inherits the
/// HDF5 files another test has open in this process (HDF5 does not open them close-on-
/// exec), and with them their locks, until it exits; a test opening such a file again
/// then fails with "unable to lock file".
fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

#[test]
fn killed_run_continued_from_its_checkpoint_gives_identical_dumps_and_measures() {
    let _one = one_at_a_time();
    let r = spheres();
    let out = tmp("spheres-kill");
    stop_after_checkpoint(&r.deck, &out, "ck.bin", "-KILL");
    assert!(
        !out.join("summary.json").exists(),
        "the killed run finished"
    );
    let (code, err) = run(&r.deck, &out, &restart_from(&out.join("ck.bin")));
    assert_eq!(code, Some(0), "restart failed: {err}");
    assert_same_as(&out, &r.out, "bed");
}

#[test]
fn ctrl_c_writes_a_checkpoint_and_the_continued_run_is_identical() {
    let _one = one_at_a_time();
    let r = spheres();
    let out = tmp("spheres-int");
    let code = stop_after_checkpoint(&r.deck, &out, "ck.bin", "-INT");
    assert_eq!(code, Some(130), "exit code after Ctrl-C");
    let (_, counts) = results(&out);
    assert_eq!(counts[3], true, "summary.json marked interrupted");
    // The interrupted run added a last frame at the interrupt; the restart drops it again.
    let (code, err) = run(&r.deck, &out, &restart_from(&out.join("ck.bin")));
    assert_eq!(code, Some(0), "restart failed: {err}");
    assert_same_as(&out, &r.out, "bed");
}

#[test]
fn interrupted_right_after_an_insertion_the_continued_run_is_identical() {
    let _one = one_at_a_time();
    // Set before the run: it stops at the first step of the first `run` stage, just after
    // the insertion (lists not yet rebuilt, forces not yet evaluated).
    static STOP: AtomicBool = AtomicBool::new(true);
    let r = spheres();
    let out = tmp("spheres-at-insert");
    let scene = demdeck::scene::load(&r.deck, &[]).1.ok().unwrap().scene;
    let opts = RunOptions {
        out_dir: out.to_path_buf(),
        threads: 1,
        progress: Progress::Quiet,
        interrupt: Some(&STOP),
        resume: None,
    };
    let s = run::execute(&scene, &opts).unwrap();
    assert!(s.interrupted && s.steps == 0, "stopped at step {}", s.steps);
    let opts = RunOptions {
        interrupt: None,
        resume: Some(out.join("ck.bin")),
        ..opts
    };
    let s = run::execute(&scene, &opts).unwrap();
    s.write(&out.join("summary.json")).unwrap();
    assert_same_as(&out, &r.out, "bed");
}

#[test]
fn an_engine_restored_just_after_an_insertion_steps_bit_for_bit_as_the_original() {
    let _one = one_at_a_time();
    let r = spheres();
    let scene = demdeck::scene::load(&r.deck, &[]).1.ok().unwrap().scene;
    let plan = demdeck::scene::plan::Plan::from_scene(&scene);
    let mut a = Engine::new(&scene, &plan);
    a.insert(0).unwrap();
    for _ in 0..2000 {
        a.step().unwrap();
    }
    // The lists now lag behind the second insertion until the next step rebuilds them.
    a.insert(1).unwrap();
    let dir = tmp("engine");
    let file = dir.join("engine.ckpt");
    demdeck::restart::write(&file, 1, &a.snapshot()).unwrap();
    let mut b = Engine::new(&scene, &plan);
    b.restore(demdeck::restart::read(&file, &[1]).unwrap().0)
        .unwrap();
    for _ in 0..3000 {
        a.step().unwrap();
        b.step().unwrap();
    }
    let bits = |e: &Engine| {
        let s = &e.state;
        let v3 = |v: &[demdeck::math::Vec3]| {
            v.iter()
                .flat_map(|x| x.iter().map(|c| c.to_bits()))
                .collect::<Vec<_>>()
        };
        (
            s.id.clone(),
            v3(&s.x),
            v3(&s.v),
            v3(&s.w),
            v3(&s.f),
            e.steps(),
            e.contact_count(),
        )
    };
    assert!(bits(&a) == bits(&b), "the restored engine diverged");
}

#[test]
fn the_last_checkpoint_of_a_finished_run_in_run_until_rest_continues_to_the_same_end() {
    let _one = one_at_a_time();
    let r = spheres();
    let out = tmp("spheres-last");
    for f in ["bed.h5", "bed.xdmf", "ck.bin"] {
        std::fs::copy(r.out.join(f), out.join(f)).unwrap();
    }
    // Checkpoints every 20 ms: the last, at 0.14 s, is in the final `run until rest` stage.
    let (code, err) = run(&r.deck, &out, &restart_from(&out.join("ck.bin")));
    assert_eq!(code, Some(0), "restart failed: {err}");
    assert_same_as(&out, &r.out, "bed");
}

#[test]
fn clump_run_killed_and_continued_is_identical() {
    let _one = one_at_a_time();
    static R: OnceLock<Reference> = OnceLock::new();
    let r = reference(&R, "clumps", CLUMPS);
    let out = tmp("clumps-kill");
    stop_after_checkpoint(&r.deck, &out, "restart.ckpt", "-KILL");
    let (code, err) = run(&r.deck, &out, &restart_from(&out.join("restart.ckpt")));
    assert_eq!(code, Some(0), "restart failed: {err}");
    assert_same_as(&out, &r.out, "bed");
    let (_, counts) = results(&out);
    assert!(
        counts[1].as_u64().unwrap() > 0,
        "no body left the domain: {counts}"
    );
}

#[test]
fn a_checkpoint_of_another_deck_or_other_set_values_or_a_truncated_one_is_refused() {
    let _one = one_at_a_time();
    let r = spheres();
    let dir = tmp("spheres-refuse");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::copy(r.out.join("bed.h5"), out.join("bed.h5")).unwrap();
    let ckpt = dir.join("ck.bin");
    std::fs::copy(r.out.join("ck.bin"), &ckpt).unwrap();
    let refused = |deck: &Path, args: &[&str], message: &str| {
        let (code, err) = run(deck, &out, args);
        assert_eq!(code, Some(2), "exit code; stderr: {err}");
        assert!(err.starts_with(message), "expected `{message}`, got: {err}");
        assert!(!err.contains("panicked"), "{err}");
    };
    let other = dir.join("other.deck");
    std::fs::write(&other, SPHERES.replace("seed 3", "seed 4")).unwrap();
    let wrong = format!(
        "error: checkpoint `{}` was written by a different deck\n  help: a run continues with the deck and `--set` values that wrote its checkpoint; only the stages after the one it was taken in may differ",
        ckpt.display()
    );
    refused(&other, &restart_from(&ckpt), &wrong);
    let mut args = restart_from(&ckpt).to_vec();
    args.extend(["--set", "mu=0.3"]);
    refused(&r.deck, &args, &wrong);

    let data = std::fs::read(&ckpt).unwrap();
    let cut = dir.join("cut.bin");
    std::fs::write(&cut, &data[..data.len() / 2]).unwrap();
    let truncated = format!(
        "error: checkpoint `{}` is truncated: {} of {} bytes",
        cut.display(),
        data.len() / 2,
        data.len()
    );
    refused(&r.deck, &restart_from(&cut), &truncated);
    let not_one = format!("error: `{}` is not a demdeck checkpoint", r.deck.display());
    refused(&r.deck, &restart_from(&r.deck), &not_one);
    // Refused before any output was touched.
    let dump = |dir: &Path| std::fs::read(dir.join("bed.h5")).unwrap();
    assert!(
        dump(&out) == dump(&r.out),
        "the refused restart changed the dump"
    );
    assert!(!out.join("summary.json").exists());
}

/// Settles, then (the stages after the checkpoint, which the continuations change) runs on.
const SETTLE: &str = r#"title "restart: a settled state continued"
seed 9
domain -0.02 0.02 -0.02 0.02 -0.01 0.06
material pom   density 1430 kg/m3 youngs 2.84 GPa poisson 0.35
material steel density 7850 kg/m3 youngs 208 GPa poisson 0.30
contact pom pom   kn 1e5 N/m en 0.87 mu 0.24 muroll 3.83e-5 m
contact pom steel kn 1e5 N/m en 0.80 mu 0.41 muroll 6.99e-5 m
template p5 sphere diameter 5 mm material pom
wall floor plane point 0 0 0 normal 0 0 1 material steel
wall box cylinder axis z center 0 0 radius 18 mm extent 0 50 mm material steel
variable TSET 0.03 s
insert bed pack region cylinder axis z center 0 0 radius 16 mm extent 3 mm 40 mm template p5 count 80
timestep auto
dump bed hdf5 every 5 ms fields id position velocity
measure ke kinetic every 2 ms
restart every ${TSET} file ck.bin
run ${TSET}
run 0.01 s
"#;

#[test]
fn a_deck_changed_only_after_the_checkpoints_stage_continues_to_its_own_numbers() {
    let _one = one_at_a_time();
    let dir = tmp("settle-continued");
    // The checkpoint: taken at the end of the settling stage (its only one).
    let settle = dir.join("settle.deck");
    std::fs::write(&settle, SETTLE).unwrap();
    let settled = dir.join("settled");
    let (code, err) = run(&settle, &settled, &[]);
    assert_eq!(code, Some(0), "{err}");
    let ckpt = settled.join("ck.bin");
    // Other stages after it: the bed tilted and run longer, a variable only they use, a
    // comment line that moves every position in the text.
    let tilt = dir.join("tilt.deck");
    let later = SETTLE.replace(
        "run 0.01 s\n",
        "variable TILT 20 deg\ngravity ${9.81*sin(TILT)} 0 ${-9.81*cos(TILT)}\nrun 0.015 s\n",
    );
    std::fs::write(&tilt, format!("# tilted after settling\n{later}")).unwrap();
    let fresh = dir.join("fresh");
    let (code, err) = run(&tilt, &fresh, &["--set", "TILT=25 deg"]);
    assert_eq!(code, Some(0), "{err}");
    let continued = dir.join("continued");
    std::fs::create_dir_all(&continued).unwrap();
    std::fs::copy(settled.join("bed.h5"), continued.join("bed.h5")).unwrap();
    let mut args = restart_from(&ckpt).to_vec();
    args.extend(["--set", "TILT=25 deg"]);
    let (code, err) = run(&tilt, &continued, &args);
    assert_eq!(code, Some(0), "{err}");
    assert!(err.is_empty(), "{err}");
    // The tilted deck's own run, dumps byte for byte (they hold the deck text) and measures.
    assert_same_as(&continued, &fresh, "bed");
    let (m, _) = results(&continued);
    assert!(m != results(&settled).0, "the continuation changed nothing");

    // A change in the checkpoint's stage or before it is refused: the settling time (a
    // `--set` value it uses), or the friction.
    let refused = |deck: &Path, set: &[&str]| {
        let mut args = restart_from(&ckpt).to_vec();
        args.extend(set);
        let (code, err) = run(deck, &dir.join("refused"), &args);
        assert_eq!(code, Some(2), "{err}");
        assert!(err.contains("was written by a different deck"), "{err}");
    };
    refused(&tilt, &["--set", "TSET=0.02 s"]);
    let friction = dir.join("friction.deck");
    std::fs::write(&friction, later.replace("mu 0.24", "mu 0.3")).unwrap();
    refused(&friction, &[]);
}
