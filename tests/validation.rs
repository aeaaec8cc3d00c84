//! Cross-validation against LIGGGHTS 3.8 (validation/README.md): every case in
//! `validation/cases/<case>/` runs in demdeck and in LIGGGHTS (from the export of the same
//! deck, checked against the committed one), the quantities of its `case.toml` are
//! measured from both codes' dumps and compared within the stated tolerances. Each case
//! writes `target/validation/<case>/report.md`; `target/validation-report.md` collects them.
//!
//! LIGGGHTS must be on PATH (`apt-get install -y liggghts`); without it the tests fail.
//! The settled bed takes about 100 s of the total; `-- --skip bed` leaves it out.

use demdeck::liggghts::{self, Frame};
use demdeck::math::{Real, Vec3};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A value of the small TOML subset `case.toml` uses.
#[derive(Clone, Debug)]
enum Value {
    Str(String),
    Num(Real),
}

/// `case.toml`: top-level keys and `[quantity.NAME]` tables, in file order.
struct CaseToml {
    top: BTreeMap<String, Value>,
    quantities: Vec<(String, BTreeMap<String, Value>)>,
}

impl CaseToml {
    fn read(path: &Path) -> CaseToml {
        let text = std::fs::read_to_string(path)
            .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
        let mut top = BTreeMap::new();
        let mut quantities: Vec<(String, BTreeMap<String, Value>)> = Vec::new();
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            if let Some(name) = line.strip_prefix("[quantity.") {
                quantities.push((name.trim_end_matches(']').to_string(), BTreeMap::new()));
                continue;
            }
            let (k, v) = line
                .split_once('=')
                .unwrap_or_else(|| panic!("{}:{}: expected key = value", path.display(), n + 1));
            let v = v.trim();
            let value = match v.strip_prefix('"') {
                Some(s) => Value::Str(s.trim_end_matches('"').to_string()),
                None => Value::Num(v.parse().unwrap_or_else(|_| {
                    panic!("{}:{}: `{v}` is not a number", path.display(), n + 1)
                })),
            };
            match quantities.last_mut() {
                Some((_, q)) => q.insert(k.trim().to_string(), value),
                None => top.insert(k.trim().to_string(), value),
            };
        }
        CaseToml { top, quantities }
    }
    fn str(&self, key: &str) -> &str {
        match self.top.get(key) {
            Some(Value::Str(s)) => s,
            _ => panic!("case.toml: `{key}` must be a string"),
        }
    }
}

fn num(q: &BTreeMap<String, Value>, key: &str) -> Option<Real> {
    match q.get(key) {
        Some(Value::Num(x)) => Some(*x),
        _ => None,
    }
}

/// Run a command, failing the test with its output when it fails.
fn run(cmd: &mut Command, what: &str) {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot start: {e}"));
    assert!(
        out.status.success(),
        "{what} failed ({}):\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Both codes' frames of one case.
struct Runs {
    demdeck: Vec<Frame>,
    liggghts: Vec<Frame>,
}

/// Export (and check the committed export is current), run both codes, read the dumps.
fn run_case(case: &str, toml: &CaseToml) -> Runs {
    let dir = root().join("validation/cases").join(case);
    let work = root().join("target/validation").join(case);
    let deck = dir.join("case.deck");
    let (_, built) = demdeck::scene::load(&deck, &[]);
    let scene = built
        .unwrap_or_else(|_| panic!("{} does not build", deck.display()))
        .scene;
    let lig_dir = work.join("liggghts");
    let _ = std::fs::remove_dir_all(&work);
    let report = liggghts::export(&scene, &lig_dir).expect("export");
    for file in [liggghts::export::SCRIPT, liggghts::export::DATA] {
        let fresh = std::fs::read_to_string(lig_dir.join(file)).unwrap();
        let committed = std::fs::read_to_string(dir.join(file)).unwrap_or_default();
        // The deck path is written as given; compare from the first line naming it on.
        let strip = |s: &str| s.replace(&deck.display().to_string(), "DECK");
        let committed = committed.replace(&format!("validation/cases/{case}/case.deck"), "DECK");
        assert_eq!(
            strip(&fresh),
            committed,
            "validation/cases/{case}/{file} is stale: regenerate with `{}`",
            toml.str("command")
        );
    }
    let dump = toml.str("dump");
    let which = (Command::new("liggghts").arg("-h"))
        .current_dir(&lig_dir)
        .output();
    assert!(
        which.is_ok(),
        "LIGGGHTS is not on PATH: the validation needs it (Debian/Ubuntu: \
         `apt-get install -y liggghts`, LIGGGHTS 3.8.0); it does not pass without it"
    );
    run(
        Command::new("liggghts")
            // Not `-screen none`: LIGGGHTS 3.8 then crashes reading a mesh (it prints to screen).
            .args(["-in", liggghts::export::SCRIPT, "-echo", "none"])
            .current_dir(&lig_dir),
        &format!("liggghts for case {case}"),
    );
    let out = work.join("demdeck");
    run(
        Command::new(env!("CARGO_BIN_EXE_demdeck"))
            .arg("run")
            .arg(&deck)
            .arg("--out")
            .arg(&out)
            .arg("--quiet"),
        &format!("demdeck for case {case}"),
    );
    let file = &report
        .dumps
        .iter()
        .find(|d| d.name == dump)
        .expect("the case's dump")
        .file;
    Runs {
        demdeck: liggghts::read_h5(&out.join(format!("{dump}.h5"))).expect("demdeck dump"),
        liggghts: liggghts::read_custom(&lig_dir.join(file), scene.timestep)
            .expect("LIGGGHTS dump"),
    }
}

/// One compared quantity: both codes' values and, where known, the closed-form one.
struct Measured {
    name: &'static str,
    demdeck: Real,
    liggghts: Real,
    analytic: Option<Real>,
}

fn m(name: &'static str, d: Real, l: Real, analytic: Option<Real>) -> Measured {
    Measured {
        name,
        demdeck: d,
        liggghts: l,
        analytic,
    }
}

/// Compare, write the case report, fail on any quantity out of tolerance.
fn check(case: &str, toml: &CaseToml, measured: &[Measured]) {
    let mut md = format!(
        "## {case}\n\n{}\n\nLIGGGHTS {}; export: `{}`\n\n\
         | quantity | demdeck | LIGGGHTS | closed form | difference | tolerance | reason |\n\
         |---|---|---|---|---|---|---|\n",
        toml.str("description"),
        toml.str("liggghts_version"),
        toml.str("command")
    );
    let mut failures = Vec::new();
    for (name, q) in &toml.quantities {
        let x = measured
            .iter()
            .find(|x| x.name == name)
            .unwrap_or_else(|| panic!("case {case}: no measurement for `{name}`"));
        let absolute = matches!(q.get("kind"), Some(Value::Str(s)) if s == "absolute");
        let tol = num(q, "tolerance").expect("a tolerance");
        let diff = if absolute {
            (x.demdeck - x.liggghts).abs()
        } else {
            (x.demdeck - x.liggghts).abs() / x.liggghts.abs().max(Real::MIN_POSITIVE)
        };
        let ok = diff <= tol && diff.is_finite();
        let unit = if absolute { "" } else { " (rel.)" };
        let reason = match q.get("reason") {
            Some(Value::Str(s)) => s.as_str(),
            _ => "",
        };
        md.push_str(&format!(
            "| {name} | {:.7e} | {:.7e} | {} | {diff:.2e}{unit} | {tol:.1e} | {reason} |\n",
            x.demdeck,
            x.liggghts,
            x.analytic.map_or("-".into(), |a| format!("{a:.7e}")),
        ));
        if !ok {
            failures.push(format!(
                "{name}: demdeck {:e}, LIGGGHTS {:e}, difference {diff:e} > {tol:e}",
                x.demdeck, x.liggghts
            ));
        }
    }
    md.push_str(&format!(
        "\nResult: {}\n\n",
        if failures.is_empty() { "pass" } else { "FAIL" }
    ));
    let work = root().join("target/validation").join(case);
    std::fs::write(work.join("report.md"), &md).unwrap();
    collect_reports();
    println!("{md}");
    assert!(failures.is_empty(), "case {case}:\n{}", failures.join("\n"));
}

/// `target/validation-report.md` from every case report present.
fn collect_reports() {
    let base = root().join("target/validation");
    let mut cases: Vec<_> = std::fs::read_dir(&base)
        .map(|d| d.flatten().map(|e| e.path().join("report.md")).collect())
        .unwrap_or_default();
    cases.retain(|p: &PathBuf| p.exists());
    cases.sort();
    let mut md = String::from(
        "# demdeck vs LIGGGHTS 3.8\n\nGenerated by `cargo test --release --test validation`; \
         difference = |demdeck - LIGGGHTS| (relative unless marked otherwise).\n\n",
    );
    for p in cases {
        md.push_str(&std::fs::read_to_string(p).unwrap_or_default());
    }
    let _ = std::fs::write(root().join("target/validation-report.md"), md);
}

/// Frame pairs at the same step.
fn paired(r: &Runs) -> Vec<(&Frame, &Frame)> {
    let pairs: Vec<_> = (r.demdeck.iter())
        .filter_map(|d| r.liggghts.iter().find(|l| l.step == d.step).map(|l| (d, l)))
        .collect();
    assert!(
        pairs.len() >= r.demdeck.len().min(r.liggghts.len()),
        "dump frames at different steps"
    );
    pairs
}

/// Largest position difference over all common frames and particles, relative to the
/// particle radius; and the largest velocity difference relative to the largest speed.
fn trajectory(r: &Runs) -> (Real, Real) {
    let (mut dx, mut dv, mut vmax): (Real, Real, Real) = (0.0, 0.0, 0.0);
    for (d, l) in paired(r) {
        assert_eq!(
            d.id, l.id,
            "same particles in both codes at step {}",
            d.step
        );
        for k in 0..d.id.len() {
            dx = dx.max((d.x[k] - l.x[k]).norm() / l.radius[k]);
            dv = dv.max((d.v[k] - l.v[k]).norm());
            vmax = vmax.max(l.v[k].norm());
        }
    }
    (dx, dv / vmax)
}

/// Contact of particle 0 with the plane z = 0 in per-step frames: times in and out and
/// the state at both (linear interpolation at delta = 0), and the peak overlap (parabola
/// through the three largest samples).
struct WallContact {
    t_in: Real,
    t_out: Real,
    v_in: Vec3,
    v_out: Vec3,
    w_out: Vec3,
    max_overlap: Real,
}

fn wall_contact(frames: &[Frame]) -> WallContact {
    let delta = |f: &Frame| f.radius[0] - f.x[0].z;
    let lerp = |a: &Frame, b: &Frame| {
        let (da, db) = (delta(a), delta(b));
        let s = da / (da - db);
        (
            a.time + s * (b.time - a.time),
            a.v[0] + s * (b.v[0] - a.v[0]),
            a.omega[0] + s * (b.omega[0] - a.omega[0]),
        )
    };
    let k_in = (1..frames.len())
        .find(|&k| delta(&frames[k]) > 0.0)
        .expect("the sphere reaches the plate");
    let k_out = (k_in..frames.len())
        .find(|&k| delta(&frames[k]) <= 0.0)
        .expect("the sphere leaves the plate");
    let (t_in, v_in, _) = lerp(&frames[k_in - 1], &frames[k_in]);
    let (t_out, v_out, w_out) = lerp(&frames[k_out - 1], &frames[k_out]);
    let k = (k_in..k_out)
        .max_by(|&a, &b| delta(&frames[a]).total_cmp(&delta(&frames[b])))
        .unwrap();
    let (a, b, c) = (
        delta(&frames[k - 1]),
        delta(&frames[k]),
        delta(&frames[k + 1]),
    );
    let max_overlap = b + (a - c).powi(2) / (8.0 * (2.0 * b - a - c));
    WallContact {
        t_in,
        t_out,
        v_in,
        v_out,
        w_out,
        max_overlap,
    }
}

/// Closed-form t_n and peak overlap of a linear spring-dashpot with exact restitution.
fn spring_dashpot(kn: Real, en: Real, meff: Real, v0: Real) -> (Real, Real) {
    let pi = std::f64::consts::PI;
    let ln = en.ln();
    let gamma = 2.0 * (meff * kn).sqrt() * (-ln) / (pi * pi + ln * ln).sqrt();
    let beta = gamma / (2.0 * meff);
    let omega = (kn / meff - beta * beta).sqrt();
    // Peak where the velocity vanishes: tan(omega t) = omega / beta.
    let t_max = (omega / beta).atan() / omega;
    (
        pi / omega,
        v0 / omega * (-beta * t_max).exp() * (omega * t_max).sin(),
    )
}

const POM_5MM_MASS: Real = 1430.0 * std::f64::consts::PI / 6.0 * 0.005 * 0.005 * 0.005;

#[test]
fn impact() {
    let toml = CaseToml::read(&root().join("validation/cases/impact/case.toml"));
    let r = run_case("impact", &toml);
    let (d, l) = (wall_contact(&r.demdeck), wall_contact(&r.liggghts));
    let e = |c: &WallContact| -c.v_out.z / c.v_in.z;
    let (tn, dmax) = spring_dashpot(1e5, 0.8, POM_5MM_MASS, 0.99045);
    let (dx, dv) = trajectory(&r);
    check(
        "impact",
        &toml,
        &[
            m("restitution", e(&d), e(&l), Some(0.8)),
            m(
                "contact_duration",
                d.t_out - d.t_in,
                l.t_out - l.t_in,
                Some(tn),
            ),
            m("max_overlap", d.max_overlap, l.max_overlap, Some(dmax)),
            m("trajectory_position", dx, 0.0, None),
            m("trajectory_velocity", dv, 0.0, None),
        ],
    );
}

#[test]
fn oblique() {
    let toml = CaseToml::read(&root().join("validation/cases/oblique/case.toml"));
    let r = run_case("oblique", &toml);
    let (d, l) = (wall_contact(&r.demdeck), wall_contact(&r.liggghts));
    let angle = |c: &WallContact| c.v_out.x.atan2(c.v_out.z).to_degrees();
    let (dx, dv) = trajectory(&r);
    check(
        "oblique",
        &toml,
        &[
            m("rebound_angle", angle(&d), angle(&l), None),
            m("tangential_velocity", d.v_out.x, l.v_out.x, None),
            m("spin", d.w_out.y, l.w_out.y, None),
            m(
                "restitution",
                -d.v_out.z / d.v_in.z,
                -l.v_out.z / l.v_in.z,
                Some(0.8),
            ),
            m("trajectory_position", dx, 0.0, None),
            m("trajectory_velocity", dv, 0.0, None),
        ],
    );
}

#[test]
fn headon() {
    let toml = CaseToml::read(&root().join("validation/cases/headon/case.toml"));
    let r = run_case("headon", &toml);
    let mass =
        |f: &Frame, k: usize| 1430.0 * 4.0 / 3.0 * std::f64::consts::PI * f.radius[k].powi(3);
    let stats = |fr: &[Frame]| {
        let (a, b) = (&fr[0], fr.last().unwrap());
        let rel = |f: &Frame| f.v[0].x - f.v[1].x;
        let p = |f: &Frame| mass(f, 0) * f.v[0] + mass(f, 1) * f.v[1];
        let scale = mass(a, 0) * a.v[0].norm() + mass(a, 1) * a.v[1].norm();
        (-rel(b) / rel(a), (p(b) - p(a)).norm() / scale)
    };
    let ((ed, pd), (el, pl)) = (stats(&r.demdeck), stats(&r.liggghts));
    let (dx, dv) = trajectory(&r);
    check(
        "headon",
        &toml,
        &[
            m("restitution", ed, el, Some(0.85)),
            m("momentum_change", pd, pl, Some(0.0)),
            m("trajectory_position", dx, 0.0, None),
            m("trajectory_velocity", dv, 0.0, None),
        ],
    );
}

#[test]
fn rolling() {
    let toml = CaseToml::read(&root().join("validation/cases/rolling/case.toml"));
    let r = run_case("rolling", &toml);
    // Least-squares slope of v_x over the rolling phase (the slip phase ends near 35 ms).
    let decel = |fr: &[Frame]| {
        let pts: Vec<(Real, Real)> = (fr.iter())
            .filter(|f| f.time >= 0.05 && f.time <= 0.25)
            .map(|f| (f.time, f.v[0].x))
            .collect();
        let n = pts.len() as Real;
        let (st, sv) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
        let (mt, mv) = (st / n, sv / n);
        let (num, den) = pts.iter().fold((0.0, 0.0), |a, p| {
            (a.0 + (p.0 - mt) * (p.1 - mv), a.1 + (p.0 - mt).powi(2))
        });
        -num / den
    };
    let analytic = 5.0 / 7.0 * 7.22e-5 * 9.81 / 2.5e-3;
    let (dx, dv) = trajectory(&r);
    check(
        "rolling",
        &toml,
        &[
            m(
                "deceleration",
                decel(&r.demdeck),
                decel(&r.liggghts),
                Some(analytic),
            ),
            m("trajectory_position", dx, 0.0, None),
            m("trajectory_velocity", dv, 0.0, None),
        ],
    );
}

/// Statistics of a settled bed in the box |x|, |y| < 40 mm on z = 0: packing fraction of
/// the slab 2 d above the floor to 2 d below the bed top (each sphere's exact volume inside
/// the slab, which is far less noisy than counting whole spheres by their centres), mean
/// particle-particle contacts per particle, bed height (mean top z + r of the highest 5 %).
fn bed_stats(f: &Frame) -> (Real, Real, Real) {
    let n = f.id.len();
    let mut tops: Vec<Real> = (0..n).map(|k| f.x[k].z + f.radius[k]).collect();
    tops.sort_by(|a, b| b.total_cmp(a));
    let top = tops.len().div_ceil(20);
    let height = tops[..top].iter().sum::<Real>() / top as Real;
    let d = 2.0 * f.radius[0];
    let (lo, hi) = (2.0 * d, height - 2.0 * d);
    // Volume of a sphere of radius r below a plane at height h above its bottom.
    let below = |h: Real, r: Real| {
        let h = h.clamp(0.0, 2.0 * r);
        std::f64::consts::PI * h * h * (3.0 * r - h) / 3.0
    };
    let vol: Real = (0..n)
        .map(|k| {
            let (bottom, r) = (f.x[k].z - f.radius[k], f.radius[k]);
            below(hi - bottom, r) - below(lo - bottom, r)
        })
        .sum();
    let phi = vol / (0.08 * 0.08 * (hi - lo));
    let mut contacts = 0usize;
    for i in 0..n {
        for j in i + 1..n {
            if (f.x[i] - f.x[j]).norm() < f.radius[i] + f.radius[j] {
                contacts += 2;
            }
        }
    }
    (phi, contacts as Real / n as Real, height)
}

/// About 100 s on 2 cores (LIGGGHTS ~45 s, demdeck ~55 s).
#[test]
fn bed() {
    let toml = CaseToml::read(&root().join("validation/cases/bed/case.toml"));
    let r = run_case("bed", &toml);
    let (d, l) = (
        bed_stats(r.demdeck.last().unwrap()),
        bed_stats(r.liggghts.last().unwrap()),
    );
    check(
        "bed",
        &toml,
        &[
            m("packing_fraction", d.0, l.0, None),
            m("coordination_number", d.1, l.1, None),
            m("bed_height", d.2, l.2, None),
        ],
    );
}
