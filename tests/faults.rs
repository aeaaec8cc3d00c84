//! Faults: an interrupted or killed run keeps what it computed, and an output folder that
//! cannot be written is reported before the simulation starts.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn demdeck() -> Command {
    Command::new(env!("CARGO_BIN_EXE_demdeck"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("demdeck-faults-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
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
