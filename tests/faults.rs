//! Faults: an interrupted or killed run keeps what it computed, an output folder that
//! cannot be written is reported before the simulation starts, and a full disk is reported
//! at the failing write, keeping the frames written before it.

#[path = "common/scratch.rs"]
mod scratch;

use scratch::scratch as tmp;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn demdeck() -> Command {
    Command::new(env!("CARGO_BIN_EXE_demdeck"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Start the settle deck with dumps every 5 ms and wait until `frames` frames are written.
fn start_settle(out: &Path, frames: usize) -> std::process::Child {
    let mut child = demdeck()
        .args(["run", "decks/settle.deck", "--quiet", "--set", "tmax=5"])
        .arg("--out")
        .arg(out)
        .current_dir(root())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    // settle.deck dumps every 50 ms; frame k exists once the XDMF names it.
    while t0.elapsed() < Duration::from_secs(120) {
        let n = std::fs::read_to_string(out.join("bed.xdmf"))
            .map(|s| s.matches("GridType=\"Uniform\"").count())
            .unwrap_or(0);
        if n >= frames {
            return child;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = child.kill();
    let _ = child.wait();
    panic!("the run wrote fewer than {frames} frames in 120 s");
}

#[test]
fn sigint_finishes_the_frame_writes_an_interrupted_summary_and_exits_130() {
    let out = tmp("sigint");
    let mut child = start_settle(&out, 2);
    let st = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "exit status after SIGINT");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["interrupted"], true);
    let t = s["sim_time_s"].as_f64().unwrap();
    let frames = demdeck::liggghts::read_h5(&out.join("bed.h5")).unwrap();
    let last = frames.last().unwrap();
    assert!(
        (last.time - t).abs() < 1e-12,
        "last frame at {} s, interrupted at {t} s",
        last.time
    );
    assert!(frames.len() >= 3 && frames.iter().all(|f| f.id.len() == 2137));
}

#[test]
fn sigkill_leaves_a_readable_dump_with_every_completed_frame() {
    let out = tmp("sigkill");
    let mut child = start_settle(&out, 3);
    child.kill().unwrap();
    child.wait().unwrap();
    let frames =
        demdeck::liggghts::read_h5(&out.join("bed.h5")).expect("the dump of a killed run opens");
    assert!(frames.len() >= 3, "only {} frames readable", frames.len());
    for (k, f) in frames.iter().enumerate() {
        assert_eq!(f.id.len(), 2137, "frame {k} is incomplete");
        assert!(
            (f.time - 0.05 * k as f64).abs() < 1e-5,
            "frame {k} at {} s",
            f.time
        );
    }
}

#[test]
fn unwritable_output_folder_is_refused_before_the_run() {
    let out = Path::new("/proc/demdeck-no-such-folder");
    let o = demdeck()
        .args(["run", "decks/drop.deck", "--quiet", "--out"])
        .arg(out)
        .current_dir(root())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_ne!(o.status.code(), Some(0), "{err}");
    assert!(
        err.contains("/proc/demdeck-no-such-folder"),
        "the message names the folder: {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

/// Run drop.deck (30 frames of one sphere) into `out` through `sh -c PREFIX demdeck ...`;
/// returns the exit code and stderr.
fn drop_run(out: &Path, prefix: &str) -> (Option<i32>, String) {
    let o = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "{prefix} \"$0\" run decks/drop.deck --quiet --out \"$1\""
        ))
        .arg(env!("CARGO_BIN_EXE_demdeck"))
        .arg(out)
        .current_dir(root())
        .output()
        .unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn full_disk_at_the_dump_is_reported_before_the_run() {
    // /dev/full fails every write with ENOSPC, as a full disk does.
    let out = tmp("devfull");
    std::os::unix::fs::symlink("/dev/full", out.join("drop.h5")).unwrap();
    let (code, err) = drop_run(&out, "exec");
    println!("{err}");
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("drop.h5") && err.contains("no space left on device: the disk is full"),
        "{err}"
    );
    assert!(
        !err.contains("panicked") && !err.contains("buf = 0x"),
        "{err}"
    );
}

#[test]
fn dump_write_failing_mid_run_names_the_frame_and_keeps_the_frames_before() {
    // A file size limit (SIGXFSZ ignored, so write() fails with EFBIG) stops the dump after a
    // few frames, as a disk filling up does, without root.
    let out = tmp("fsize");
    let (code, err) = drop_run(&out, "trap '' XFSZ; exec prlimit --fsize=100000");
    println!("{err}");
    assert_eq!(code, Some(1), "{err}");
    assert!(
        !err.contains("panicked") && !err.contains("buf = 0x"),
        "{err}"
    );
    let kept: usize = err
        .split("(the ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("the message says how many frames are kept: {err}"));
    assert!(
        err.contains(&format!("frame {kept:06}")) && err.contains("file too large"),
        "{err}"
    );
    let frames = demdeck::liggghts::read_h5(&out.join("drop.h5")).expect("the dump opens");
    assert!(
        kept >= 2,
        "only {kept} frames before the failure: raise the limit"
    );
    assert_eq!(
        frames.len(),
        kept,
        "frames readable vs frames reported kept"
    );
    for (k, f) in frames.iter().enumerate() {
        assert_eq!(f.id.len(), 1, "frame {k} is incomplete");
        assert!(
            (f.time - 0.005 * k as f64).abs() < 1e-5,
            "frame {k} at {} s",
            f.time
        );
    }
}
