//! HDF5 dump layout, crash safety and the XDMF sidecar.

#[path = "common/scratch.rs"]
mod scratch;

use scratch::scratch;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::{Mutex, MutexGuard};
use std::time::Duration;

use demdeck::math::{Vec3, vec3};
use demdeck::output::h5::{Frame, H5Dump, LAYOUT, OutputError, RunInfo, probe_writable};
use demdeck::scene::DumpField;
use hdf5::types::VarLenUnicode;

/// Env var that turns `killed_run_writer` into the child process of `killed_run_keeps_frames`.
const WRITER_ENV: &str = "DEMDECK_TEST_KILLED_WRITER";

/// HDF5 opens files without close-on-exec, so the writer child spawned by
/// `killed_run_keeps_frames` would inherit (and keep locked) files other tests have open.
/// Tests touching HDF5 files therefore run one at a time.
fn serial() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

fn all_fields() -> Vec<DumpField> {
    DumpField::ALL.iter().map(|(f, _)| *f).collect()
}

/// Particle data for frame `k` with `n` particles; every value depends on (k, i).
struct Particles {
    id: Vec<u64>,
    position: Vec<Vec3>,
    velocity: Vec<Vec3>,
    omega: Vec<Vec3>,
    radius: Vec<f64>,
    template: Vec<u16>,
    force: Vec<Vec3>,
}

impl Particles {
    fn new(k: usize, n: usize) -> Particles {
        let f = |i: usize, c: f64| (k * 1000 + i) as f64 * 0.001 + c;
        let v = |i: usize, c: f64| vec3(f(i, c), f(i, c + 0.1), f(i, c + 0.2));
        Particles {
            id: (0..n).map(|i| 100 + i as u64).collect(),
            position: (0..n).map(|i| v(i, 0.0)).collect(),
            velocity: (0..n).map(|i| v(i, 1.0)).collect(),
            omega: (0..n).map(|i| v(i, 2.0)).collect(),
            radius: (0..n).map(|i| f(i, 3.0)).collect(),
            template: (0..n).map(|i| (i % 2) as u16).collect(),
            force: (0..n).map(|i| v(i, -4.0)).collect(),
        }
    }

    fn frame(&self, k: usize) -> Frame<'_> {
        Frame {
            step: 10 * k as u64,
            time: 0.5 * k as f64,
            id: &self.id,
            position: &self.position,
            velocity: &self.velocity,
            omega: &self.omega,
            radius: &self.radius,
            template: &self.template,
            force: &self.force,
            bodies: None,
        }
    }
}

fn templates() -> Vec<String> {
    vec!["sand".into(), "gravel".into()]
}

fn run_info<'a>(names: &'a [String]) -> RunInfo<'a> {
    RunInfo {
        title: "pile test",
        deck_path: "decks/pile.dem",
        deck_text: "title \"pile test\"\nseed 7\n",
        seed: 7,
        template_names: names,
        timestep: 1e-5,
    }
}

fn str_attr(loc: &hdf5::Location, name: &str) -> String {
    loc.attr(name)
        .unwrap()
        .read_scalar::<VarLenUnicode>()
        .unwrap()
        .to_string()
}

fn flat(v: &[Vec3]) -> Vec<f64> {
    v.iter().flat_map(|p| [p.x, p.y, p.z]).collect()
}

fn write_dump(path: &Path, fields: &[DumpField], counts: &[usize]) {
    let names = templates();
    let mut dump = H5Dump::create(path, fields, &run_info(&names)).unwrap();
    for (k, &n) in counts.iter().enumerate() {
        dump.write_frame(&Particles::new(k, n).frame(k)).unwrap();
        assert_eq!(dump.frames(), k + 1);
    }
    assert_eq!(dump.path(), path);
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
fn frames_with_growing_count_read_back_exactly() {
    let _one = one_at_a_time();
    let _serial = serial();
    let dir = scratch("values");
    let path = dir.join("pile.h5");
    let counts = [5, 7, 7];
    write_dump(&path, &all_fields(), &counts);

    let file = hdf5::File::open(&path).unwrap();
    assert_eq!(str_attr(&file, "title"), "pile test");
    assert_eq!(str_attr(&file, "deck_path"), "decks/pile.dem");
    assert_eq!(str_attr(&file, "deck"), "title \"pile test\"\nseed 7\n");
    assert_eq!(str_attr(&file, "layout"), LAYOUT);
    assert_eq!(
        str_attr(&file, "creator"),
        format!("demdeck {}", env!("CARGO_PKG_VERSION"))
    );
    assert_eq!(file.attr("seed").unwrap().read_scalar::<u64>().unwrap(), 7);
    let dt = file
        .attr("timestep_s")
        .unwrap()
        .read_scalar::<f64>()
        .unwrap();
    assert_eq!(dt, 1e-5);
    let names: Vec<String> = file
        .attr("templates")
        .unwrap()
        .read_raw::<VarLenUnicode>()
        .unwrap()
        .iter()
        .map(|s| s.to_string())
        .collect();
    assert_eq!(names, templates());

    let frames = file.group("frames").unwrap();
    assert_eq!(
        frames.member_names().unwrap(),
        ["000000", "000001", "000002"]
    );
    for (k, &n) in counts.iter().enumerate() {
        let want = Particles::new(k, n);
        let g = frames.group(&format!("{k:06}")).unwrap();
        assert_eq!(
            g.attr("time").unwrap().read_scalar::<f64>().unwrap(),
            0.5 * k as f64
        );
        assert_eq!(
            g.attr("step").unwrap().read_scalar::<u64>().unwrap(),
            10 * k as u64
        );
        assert_eq!(
            g.attr("count").unwrap().read_scalar::<u64>().unwrap(),
            n as u64
        );
        let unit = |name: &str| str_attr(&g.dataset(name).unwrap(), "unit");
        let shape = |name: &str| g.dataset(name).unwrap().shape();
        let f64s = |name: &str| g.dataset(name).unwrap().read_raw::<f64>().unwrap();

        assert_eq!(g.dataset("id").unwrap().read_raw::<u64>().unwrap(), want.id);
        assert_eq!(
            g.dataset("template").unwrap().read_raw::<u16>().unwrap(),
            want.template
        );
        assert_eq!(f64s("radius"), want.radius);
        for (name, data) in [
            ("position", &want.position),
            ("velocity", &want.velocity),
            ("omega", &want.omega),
            ("force", &want.force),
        ] {
            assert_eq!(shape(name), [n, 3], "{name}");
            assert_eq!(f64s(name), flat(data), "{name}");
        }
        for name in ["id", "radius", "template"] {
            assert_eq!(shape(name), [n], "{name}");
        }
        for (name, u) in [
            ("id", ""),
            ("position", "m"),
            ("velocity", "m/s"),
            ("omega", "rad/s"),
            ("radius", "m"),
            ("template", ""),
            ("force", "N"),
        ] {
            assert_eq!(unit(name), u, "unit of {name}");
        }
    }
}

#[test]
fn only_requested_fields_are_written() {
    let _one = one_at_a_time();
    let _serial = serial();
    let dir = scratch("subset");
    let path = dir.join("few.h5");
    write_dump(&path, &[DumpField::Id, DumpField::Position], &[4]);
    let file = hdf5::File::open(&path).unwrap();
    let mut names = file.group("frames/000000").unwrap().member_names().unwrap();
    names.sort();
    assert_eq!(names, ["id", "position"]);
    let xdmf = std::fs::read_to_string(dir.join("few.xdmf")).unwrap();
    assert!(!xdmf.contains("velocity"));
}

#[test]
fn mismatched_rows_are_rejected() {
    let _one = one_at_a_time();
    let _serial = serial();
    let dir = scratch("mismatch");
    let path = dir.join("bad.h5");
    let names = templates();
    let mut dump = H5Dump::create(&path, &all_fields(), &run_info(&names)).unwrap();
    let mut p = Particles::new(0, 3);
    p.radius.pop();
    let err = dump.write_frame(&p.frame(0)).unwrap_err();
    assert!(
        matches!(
            err,
            OutputError::RowMismatch {
                field: "radius",
                len: 2,
                ..
            }
        ),
        "{err}"
    );
    assert_eq!(dump.frames(), 0);
}

/// Child half of `killed_run_keeps_frames`: writes frames until killed, announcing each
/// flushed frame on stdout. Does nothing unless run by the parent.
#[test]
#[ignore = "helper process for killed_run_keeps_frames"]
fn killed_run_writer() {
    let _one = one_at_a_time();
    let Ok(path) = std::env::var(WRITER_ENV) else {
        return;
    };
    let names = templates();
    let mut dump = H5Dump::create(Path::new(&path), &all_fields(), &run_info(&names)).unwrap();
    // Bounded so a parent that fails to kill us does not leave a process running forever.
    for k in 0..400 {
        dump.write_frame(&Particles::new(k, 50 + k).frame(k))
            .unwrap();
        println!("frame-written {k}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn killed_run_keeps_frames() {
    let _one = one_at_a_time();
    let _serial = serial();
    let dir = scratch("killed");
    let path = dir.join("killed.h5");
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "killed_run_writer", "--ignored", "--nocapture"])
        .env(WRITER_ENV, &path)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let mut announced = 0;
    for line in lines {
        if line.unwrap().starts_with("frame-written") {
            announced += 1;
            if announced == 4 {
                break;
            }
        }
    }
    // Kill mid-loop: SIGKILL on Unix, so no destructor or HDF5 close runs.
    child.kill().unwrap();
    child.wait().unwrap();
    assert_eq!(announced, 4, "writer died before writing 4 frames");

    let file = hdf5::File::open(&path).unwrap();
    let frames = file.group("frames").unwrap();
    let names = frames.member_names().unwrap();
    assert!(
        names.len() >= announced,
        "only {} frames survived",
        names.len()
    );
    for (k, name) in names.iter().enumerate() {
        assert_eq!(name, &format!("{k:06}"));
        let n = 50 + k;
        let g = frames.group(name).unwrap();
        let want = Particles::new(k, n);
        assert_eq!(
            g.attr("count").unwrap().read_scalar::<u64>().unwrap(),
            n as u64
        );
        assert_eq!(g.dataset("id").unwrap().read_raw::<u64>().unwrap(), want.id);
        let force = g.dataset("force").unwrap().read_raw::<f64>().unwrap();
        assert_eq!(force, flat(&want.force), "frame {name}");
        assert_eq!(
            g.member_names().unwrap().len(),
            DumpField::ALL.len(),
            "frame {name}"
        );
    }
}

/// Checks that every tag is closed in order; enough to catch a truncated or mangled sidecar.
fn assert_balanced(xml: &str) {
    let mut open: Vec<&str> = Vec::new();
    for tag in xml.split('<').skip(1) {
        let tag = &tag[..tag.find('>').expect("unterminated tag")];
        if tag.starts_with('?') || tag.starts_with('!') {
            continue;
        }
        if let Some(closing) = tag.strip_prefix('/') {
            assert_eq!(open.pop(), Some(closing), "mismatched </{closing}>");
        } else if !tag.ends_with('/') {
            open.push(tag.split_whitespace().next().unwrap());
        }
    }
    assert!(open.is_empty(), "unclosed tags {open:?}");
}

#[test]
fn xdmf_sidecar_lists_every_frame() {
    let _one = one_at_a_time();
    let _serial = serial();
    let dir = scratch("xdmf");
    let path = dir.join("pile.h5");
    let counts = [5, 7, 7];
    write_dump(&path, &all_fields(), &counts);
    let xdmf = std::fs::read_to_string(dir.join("pile.xdmf")).unwrap();
    assert_balanced(&xdmf);
    assert_eq!(xdmf.matches("GridType=\"Uniform\"").count(), counts.len());
    assert_eq!(xdmf.matches("CollectionType=\"Temporal\"").count(), 1);
    assert!(!dir.join("pile.xdmf.tmp").exists());

    let file = hdf5::File::open(&path).unwrap();
    let mut references = 0;
    for item in xdmf.split("<DataItem ").skip(1) {
        let dims: Vec<usize> = item
            .split("Dimensions=\"")
            .nth(1)
            .and_then(|s| s.split('"').next())
            .unwrap()
            .split(' ')
            .map(|d| d.parse().unwrap())
            .collect();
        let text = &item[item.find('>').unwrap() + 1..item.find("</DataItem>").unwrap()];
        let dataset = text.strip_prefix("pile.h5:").expect("relative .h5 name");
        assert_eq!(file.dataset(dataset).unwrap().shape(), dims, "{dataset}");
        references += 1;
    }
    // Geometry plus six attributes per frame.
    assert_eq!(references, counts.len() * 7);
    for (k, n) in counts.iter().enumerate() {
        let time = format!("<Time Value=\"{:?}\"/>", 0.5 * k as f64);
        assert!(xdmf.contains(&time), "missing {time}");
        assert!(xdmf.contains(&format!("NumberOfElements=\"{n}\"")));
    }
}

#[test]
fn probe_writable_reports_unwritable_and_leaves_nothing() {
    let _one = one_at_a_time();
    let err = probe_writable(Path::new("/proc/demdeck/x.h5")).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.starts_with("cannot create dump `/proc/demdeck/x.h5`: "),
        "{msg}"
    );
    assert!(msg.contains("/proc/demdeck"), "{msg}");

    let dir = scratch("probe");
    let nested = dir.join("a/b/pile.h5");
    probe_writable(&nested).unwrap();
    probe_writable(&dir.join("pile.h5")).unwrap();
    let left: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
    assert!(left.is_empty(), "probe left {left:?}");

    // An existing dump is probed without being truncated.
    std::fs::write(dir.join("old.h5"), b"keep").unwrap();
    probe_writable(&dir.join("old.h5")).unwrap();
    assert_eq!(std::fs::read(dir.join("old.h5")).unwrap(), b"keep");
}

/// Runs or checks of one deck started together probe the same files: a file another probe
/// has just created is an existing one, not an error (`demdeck check` once failed so with
/// "file exists" when two tests checked one deck at the same time).
#[test]
fn concurrent_probes_of_one_file_all_pass_and_leave_nothing() {
    let dir = scratch("probe-race");
    // In a folder that exists, and in folders the probes create and remove.
    for path in [dir.join("settled.ckpt"), dir.join("out/bed/settled.ckpt")] {
        let failures: Vec<String> = std::thread::scope(|s| {
            let probes: Vec<_> = (0..4)
                .map(|_| {
                    s.spawn(|| {
                        (0..2000)
                            .filter_map(|_| probe_writable(&path).err().map(|e| e.to_string()))
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            probes.into_iter().flat_map(|p| p.join().unwrap()).collect()
        });
        assert!(
            failures.is_empty(),
            "{}: {} failed, first: {}",
            path.display(),
            failures.len(),
            failures[0]
        );
        assert!(!path.exists(), "a probe left {}", path.display());
    }
}
