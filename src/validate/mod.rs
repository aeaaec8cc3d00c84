//! Cross-validation against LIGGGHTS 3.8 (validation/README.md), shared by the test suite
//! (`tests/validation.rs`) and `demdeck validate`.
//!
//! A case is a folder `validation/cases/<case>/` with `case.deck`, its committed export and
//! `case.toml`. [`run_case`] exports the deck again into `target/validation/<case>/liggghts/`
//! (failing when the committed export is stale), runs LIGGGHTS there and demdeck into
//! `target/validation/<case>/demdeck/`, timing both, reads both dumps, measures the case's
//! quantities the same way from both ([`measures`]), compares them within the tolerances
//! of `case.toml`, and writes `report.md` and PNG plots of both codes' curves there.

pub mod case;
pub mod measures;

use crate::liggghts;
use crate::math::Real;
use case::CaseToml;
use measures::{Curve, Measured, Runs};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// What to tell a user without LIGGGHTS.
pub const INSTALL_HINT: &str = "LIGGGHTS is not installed (no `liggghts` on PATH); the \
    validation runs it. Install it with `bash tools/setup.sh` or `apt-get install -y liggghts` \
    (Debian/Ubuntu package, LIGGGHTS 3.8.0).";

/// Where the cases are, where their runs go, and what runs demdeck.
pub struct Options {
    /// The case folders (`validation/cases/`).
    pub cases: PathBuf,
    /// Where each case's runs, report and plots go (`target/validation/`).
    pub work: PathBuf,
    /// The demdeck executable.
    pub demdeck: PathBuf,
}

impl Options {
    /// The repository's layout under `root`.
    pub fn in_repository(root: &Path, demdeck: PathBuf) -> Options {
        Options {
            cases: root.join("validation/cases"),
            work: root.join("target/validation"),
            demdeck,
        }
    }
}

/// One compared quantity with its verdict.
pub struct Row {
    pub m: Measured,
    pub difference: Real,
    pub tolerance: Real,
    pub absolute: bool,
    pub reason: String,
    pub ok: bool,
}

/// The outcome of one case.
pub struct CaseResult {
    pub name: String,
    pub rows: Vec<Row>,
    /// Wall time of each code's run, s.
    pub wall_demdeck: Real,
    pub wall_liggghts: Real,
    /// The case's section of the report (markdown).
    pub markdown: String,
}

impl CaseResult {
    pub fn passed(&self) -> bool {
        self.rows.iter().all(|r| r.ok)
    }
    /// One line per quantity out of tolerance.
    pub fn failures(&self) -> Vec<String> {
        (self.rows.iter())
            .filter(|r| !r.ok)
            .map(|r| {
                format!(
                    "{}: demdeck {:e}, LIGGGHTS {:e}, difference {:e} > {:e}",
                    r.m.name, r.m.demdeck, r.m.liggghts, r.difference, r.tolerance
                )
            })
            .collect()
    }
}

/// Is `liggghts` on PATH? (Looked up, not run: LIGGGHTS writes `log.liggghts` wherever it
/// starts.)
pub fn liggghts_available() -> bool {
    std::env::var_os("PATH").is_some_and(|path| {
        std::env::split_paths(&path).any(|dir| {
            std::fs::metadata(dir.join("liggghts")).is_ok_and(|m| {
                m.is_file()
                    && std::os::unix::fs::PermissionsExt::mode(&m.permissions()) & 0o111 != 0
            })
        })
    })
}

/// The case folders in `cases`, sorted.
pub fn case_names(cases: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(cases)
        .map(|d| {
            d.flatten()
                .filter(|e| e.path().join("case.toml").exists())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    names
}

/// Run a command, returning its wall time, or its output when it fails.
fn run(cmd: &mut Command, what: &str) -> Result<Real, String> {
    let t0 = Instant::now();
    let out = cmd
        .output()
        .map_err(|e| format!("{what}: cannot start: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "{what} failed ({}):\n{}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    Ok(t0.elapsed().as_secs_f64())
}

/// A case's scene and its fresh export into `target/validation/<case>/liggghts/`.
pub struct Exported {
    pub toml: CaseToml,
    pub scene: crate::scene::Scene,
    pub report: liggghts::ExportReport,
    pub work: PathBuf,
    pub deck: PathBuf,
}

/// Export case `name` afresh (clearing its work folder) and check that the committed
/// export in `validation/cases/<case>/` is the same: an error names the stale file.
pub fn export_case(name: &str, opts: &Options) -> Result<Exported, String> {
    let dir = opts.cases.join(name);
    let work = opts.work.join(name);
    let deck = dir.join("case.deck");
    let toml = CaseToml::read(&dir.join("case.toml"))?;
    let (_, built) = crate::scene::load(&deck, &[]);
    let scene = built
        .map_err(|_| format!("{} does not build", deck.display()))?
        .scene;
    let lig_dir = work.join("liggghts");
    let _ = std::fs::remove_dir_all(&work);
    let report = liggghts::export(&scene, &lig_dir).map_err(|e| e.to_string())?;
    stale_check(name, &deck, &dir, &lig_dir, &toml)?;
    Ok(Exported {
        toml,
        scene,
        report,
        work,
        deck,
    })
}

/// Export, run both codes, measure, compare, write the case's report and plots.
pub fn run_case(name: &str, opts: &Options) -> Result<CaseResult, String> {
    let Exported {
        toml,
        scene,
        report,
        work,
        deck,
    } = export_case(name, opts)?;
    let lig_dir = work.join("liggghts");
    let dump = toml.str("dump");
    let file = &(report.dumps.iter())
        .find(|d| d.name == dump)
        .ok_or_else(|| format!("case {name}: the deck has no dump `{dump}`"))?
        .file;
    if !liggghts_available() {
        return Err(INSTALL_HINT.into());
    }
    let wall_liggghts = run(
        Command::new("liggghts")
            // Not `-screen none`: LIGGGHTS 3.8 then crashes reading a mesh (it prints to screen).
            .args(["-in", liggghts::export::SCRIPT, "-echo", "none"])
            .current_dir(&lig_dir),
        &format!("liggghts for case {name}"),
    )?;
    let out = work.join("demdeck");
    let wall_demdeck = run(
        Command::new(&opts.demdeck)
            .arg("run")
            .arg(&deck)
            .arg("--out")
            .arg(&out)
            .arg("--quiet"),
        &format!("demdeck for case {name}"),
    )?;
    let runs = Runs {
        demdeck: liggghts::read_h5(&out.join(format!("{dump}.h5"))).map_err(|e| e.to_string())?,
        liggghts: liggghts::read_custom(&lig_dir.join(file), scene.timestep)
            .map_err(|e| e.to_string())?,
    };
    // `measure = "bed"` lets another folder (a second seed, say) reuse a case's measures.
    let kind = Some(toml.str("measure")).filter(|k| !k.is_empty());
    let (measured, curves) = measures::measure(kind.unwrap_or(name), &scene, &runs)?;
    let rows = compare(name, &toml, measured)?;
    let plots = plot(&work, &curves);
    let markdown = section(name, &toml, &rows, wall_demdeck, wall_liggghts, &plots);
    std::fs::write(work.join("report.md"), &markdown).map_err(|e| e.to_string())?;
    let summary = Summary {
        passed: rows.iter().all(|r| r.ok),
        wall_demdeck,
        wall_liggghts,
    };
    let json = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?;
    std::fs::write(work.join(SUMMARY), json).map_err(|e| e.to_string())?;
    Ok(CaseResult {
        name: name.to_string(),
        rows,
        wall_demdeck,
        wall_liggghts,
        markdown,
    })
}

/// The committed export must be what the deck exports now.
fn stale_check(
    name: &str,
    deck: &Path,
    dir: &Path,
    fresh_dir: &Path,
    toml: &CaseToml,
) -> Result<(), String> {
    let mut files = vec![
        liggghts::export::SCRIPT.to_string(),
        liggghts::export::DATA.to_string(),
    ];
    files.extend(
        (std::fs::read_dir(fresh_dir).into_iter().flatten().flatten())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|f| f.ends_with(".stl")),
    );
    for file in files {
        let fresh = std::fs::read_to_string(fresh_dir.join(&file)).unwrap_or_default();
        let committed = std::fs::read_to_string(dir.join(&file)).unwrap_or_default();
        // The deck path is written as given; compare with it replaced.
        let fresh = fresh.replace(&deck.display().to_string(), "DECK");
        let committed = committed.replace(&format!("validation/cases/{name}/case.deck"), "DECK");
        if fresh != committed {
            return Err(format!(
                "validation/cases/{name}/{file} is stale: regenerate with `{}`",
                toml.str("command")
            ));
        }
    }
    Ok(())
}

/// Each quantity of `case.toml` against its measurement.
fn compare(name: &str, toml: &CaseToml, measured: Vec<Measured>) -> Result<Vec<Row>, String> {
    let mut measured: Vec<Option<Measured>> = measured.into_iter().map(Some).collect();
    (toml.quantities.iter())
        .map(|q| {
            let m = (measured.iter_mut())
                .find(|m| m.as_ref().is_some_and(|m| m.name == q.name))
                .and_then(Option::take)
                .ok_or_else(|| format!("case {name}: no measurement for `{}`", q.name))?;
            let difference = if q.absolute {
                (m.demdeck - m.liggghts).abs()
            } else {
                (m.demdeck - m.liggghts).abs() / m.liggghts.abs().max(Real::MIN_POSITIVE)
            };
            Ok(Row {
                ok: difference <= q.tolerance && difference.is_finite(),
                m,
                difference,
                tolerance: q.tolerance,
                absolute: q.absolute,
                reason: q.reason.clone(),
            })
        })
        .collect()
}

/// PNG plots of both codes' curves; returns the files written (relative to the case).
fn plot(work: &Path, curves: &[Curve]) -> Vec<String> {
    let mut files = Vec::new();
    for c in curves {
        let file = format!("{}.png", c.file);
        let r = crate::output::plot::two_series_png(
            &work.join(&file),
            &c.title,
            "time [s]",
            c.y_label,
            ("demdeck", &c.demdeck),
            ("LIGGGHTS", &c.liggghts),
        );
        if r.is_ok() {
            files.push(file);
        }
    }
    files
}

/// The case's markdown section.
fn section(
    name: &str,
    toml: &CaseToml,
    rows: &[Row],
    wall_demdeck: Real,
    wall_liggghts: Real,
    plots: &[String],
) -> String {
    let mut md = format!(
        "## {name}\n\n{}\n\nLIGGGHTS {}; export: `{}`\n\n\
         Wall time on this machine, same run: demdeck {wall_demdeck:.1} s, LIGGGHTS \
         {wall_liggghts:.1} s.\n\n\
         | quantity | demdeck | LIGGGHTS | closed form | difference | tolerance | reason |\n\
         |---|---|---|---|---|---|---|\n",
        toml.str("description"),
        toml.str("liggghts_version"),
        toml.str("command")
    );
    for r in rows {
        md.push_str(&format!(
            "| {} | {:.7e} | {:.7e} | {} | {:.2e}{} | {:.1e} | {} |\n",
            r.m.name,
            r.m.demdeck,
            r.m.liggghts,
            r.m.analytic.map_or("-".into(), |a| format!("{a:.7e}")),
            r.difference,
            if r.absolute { "" } else { " (rel.)" },
            r.tolerance,
            r.reason
        ));
    }
    md.push('\n');
    for p in plots {
        md.push_str(&format!("![{p}]({name}/{p})\n"));
    }
    let verdict = if rows.iter().all(|r| r.ok) {
        "pass"
    } else {
        "FAIL"
    };
    md.push_str(&format!("\nResult: {verdict}\n\n"));
    md
}

/// A case's verdict and wall times, kept beside its report so the collected report can
/// list cases run at different times.
#[derive(serde::Serialize, serde::Deserialize)]
struct Summary {
    passed: bool,
    wall_demdeck: Real,
    wall_liggghts: Real,
}

const SUMMARY: &str = "summary.json";

/// `report.md` in `opts.work`: a table of every case run there (verdict, both wall times
/// of its run), then each case's report (plots linked relative to it).
pub fn write_report(opts: &Options, command: &str) -> std::io::Result<PathBuf> {
    let base = &opts.work;
    let mut md = format!(
        "# demdeck vs LIGGGHTS 3.8\n\nGenerated by `{command}` (each case as of its last \
         run); difference = |demdeck - LIGGGHTS| (relative unless marked otherwise).\n\n\
         | case | result | demdeck wall time [s] | LIGGGHTS wall time [s] |\n|---|---|---|---|\n"
    );
    let mut sections = String::new();
    for name in case_names(&opts.cases) {
        let dir = base.join(&name);
        let summary = std::fs::read_to_string(dir.join(SUMMARY))
            .ok()
            .and_then(|s| serde_json::from_str::<Summary>(&s).ok());
        if let (Some(s), Ok(section)) = (summary, std::fs::read_to_string(dir.join("report.md"))) {
            md.push_str(&format!(
                "| {name} | {} | {:.1} | {:.1} |\n",
                if s.passed { "pass" } else { "FAIL" },
                s.wall_demdeck,
                s.wall_liggghts
            ));
            sections.push_str(&section);
        }
    }
    md.push('\n');
    md.push_str(&sections);
    std::fs::create_dir_all(base)?;
    let path = base.join("report.md");
    std::fs::write(&path, md)?;
    Ok(path)
}
