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
    /// Measure the runs already in `work` (after a change to the measures or tolerances)
    /// instead of running both codes again; a realization without them still runs.
    pub reuse: bool,
}

impl Options {
    /// The repository's layout under `root`.
    pub fn in_repository(root: &Path, demdeck: PathBuf) -> Options {
        Options {
            cases: root.join("validation/cases"),
            work: root.join("target/validation"),
            demdeck,
            reuse: false,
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
    if !opts.reuse {
        let _ = std::fs::remove_dir_all(&work);
    }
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

/// One run of both codes on a case's deck, as committed or with one of its seeds.
struct Realization {
    seed: Option<u64>,
    measured: Vec<Measured>,
    curves: Vec<Curve>,
    wall_demdeck: Real,
    wall_liggghts: Real,
}

/// Run LIGGGHTS and demdeck on case `name` (its deck with `--set seed=N` when `seed` is
/// given, exported afresh into `seed-N/`), read both dumps and measure them.
fn realize(
    name: &str,
    ex: &Exported,
    seed: Option<u64>,
    threads: Option<usize>,
    opts: &Options,
) -> Result<Realization, String> {
    let sets: Vec<String> = seed.iter().map(|s| format!("seed={s}")).collect();
    let (work, fresh);
    let (scene, report) = match seed {
        None => {
            work = ex.work.clone();
            (&ex.scene, &ex.report)
        }
        Some(s) => {
            work = ex.work.join(format!("seed-{s}"));
            let (_, built) = crate::scene::load(&ex.deck, &sets);
            let scene = built
                .map_err(|_| format!("case {name}: the deck does not build with seed {s}"))?
                .scene;
            let report =
                liggghts::export(&scene, &work.join("liggghts")).map_err(|e| e.to_string())?;
            fresh = (scene, report);
            (&fresh.0, &fresh.1)
        }
    };
    let lig_dir = work.join("liggghts");
    let dump = ex.toml.str("dump");
    let file = &(report.dumps.iter())
        .find(|d| d.name == dump)
        .ok_or_else(|| format!("case {name}: the deck has no dump `{dump}`"))?
        .file;
    let out = work.join("demdeck");
    let (h5, walls_file) = (out.join(format!("{dump}.h5")), work.join(WALL_TIMES));
    let reused = (opts.reuse && h5.exists() && lig_dir.join(file).exists())
        .then(|| std::fs::read_to_string(&walls_file).ok())
        .flatten()
        .and_then(|s| serde_json::from_str::<(Real, Real)>(&s).ok());
    let (wall_demdeck, wall_liggghts) = match reused {
        Some(walls) => walls,
        None => {
            let wall_liggghts = run(
                Command::new("liggghts")
                    // Not `-screen none`: LIGGGHTS 3.8 then crashes reading a mesh (it prints
                    // to screen).
                    .args(["-in", liggghts::export::SCRIPT, "-echo", "none"])
                    .current_dir(&lig_dir),
                &format!("liggghts for case {name}"),
            )?;
            let mut demdeck = Command::new(&opts.demdeck);
            demdeck
                .arg("run")
                .arg(&ex.deck)
                .arg("--out")
                .arg(&out)
                .arg("--quiet");
            for s in &sets {
                demdeck.args(["--set", s]);
            }
            if let Some(n) = threads {
                demdeck.args(["--threads", &n.to_string()]);
            }
            let wall_demdeck = run(&mut demdeck, &format!("demdeck for case {name}"))?;
            let walls = (wall_demdeck, wall_liggghts);
            let json = serde_json::to_string(&walls).map_err(|e| e.to_string())?;
            std::fs::write(&walls_file, json).map_err(|e| e.to_string())?;
            walls
        }
    };
    let runs = Runs {
        demdeck: liggghts::read_h5(&h5).map_err(|e| e.to_string())?,
        liggghts: liggghts::read_custom(&lig_dir.join(file), scene.timestep)
            .map_err(|e| e.to_string())?,
    };
    let (measured, curves) = measures::measure(name, scene, &runs)?;
    Ok(Realization {
        seed,
        measured,
        curves,
        wall_demdeck,
        wall_liggghts,
    })
}

/// Each quantity's mean over the realizations (the first one's closed form).
fn mean_over(runs: &[Realization]) -> Vec<Measured> {
    let n = runs.len() as Real;
    let mean = |name: &str, code: fn(&Measured) -> Real| {
        (runs.iter())
            .flat_map(|r| r.measured.iter().filter(|m| m.name == name).map(code))
            .sum::<Real>()
            / n
    };
    (runs[0].measured.iter())
        .map(|m| Measured {
            name: m.name,
            demdeck: mean(m.name, |m| m.demdeck),
            liggghts: mean(m.name, |m| m.liggghts),
            analytic: m.analytic,
        })
        .collect()
}

/// Export, run both codes (once, or once per seed of `seeds` in case.toml, as many at a
/// time as there are cores), measure, compare, write the case's report and plots.
pub fn run_case(name: &str, opts: &Options) -> Result<CaseResult, String> {
    let ex = export_case(name, opts)?;
    if !liggghts_available() {
        return Err(INSTALL_HINT.into());
    }
    let seeds = ex.toml.seeds()?;
    let runs: Vec<Realization> = if seeds.is_empty() {
        vec![realize(name, &ex, None, None, opts)?]
    } else {
        use rayon::prelude::*;
        // Seeds run side by side, so each demdeck run gets one thread (the results do not
        // depend on it).
        (seeds.par_iter())
            .map(|&s| realize(name, &ex, Some(s), Some(1), opts))
            .collect::<Result<_, _>>()?
    };
    let rows = compare(name, &ex.toml, mean_over(&runs))?;
    let plots = plot(&ex.work, &runs[0].curves);
    let wall_demdeck = runs.iter().map(|r| r.wall_demdeck).sum();
    let wall_liggghts = runs.iter().map(|r| r.wall_liggghts).sum();
    let mut markdown = section(name, &ex.toml, &rows, wall_demdeck, wall_liggghts, &plots);
    if !seeds.is_empty() {
        markdown.push_str(&seed_table(&rows, &runs));
    }
    std::fs::write(ex.work.join("report.md"), &markdown).map_err(|e| e.to_string())?;
    let summary = Summary {
        passed: rows.iter().all(|r| r.ok),
        wall_demdeck,
        wall_liggghts,
    };
    let json = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?;
    std::fs::write(ex.work.join(SUMMARY), json).map_err(|e| e.to_string())?;
    Ok(CaseResult {
        name: name.to_string(),
        rows,
        wall_demdeck,
        wall_liggghts,
        markdown,
    })
}

/// Every seed's values, and each quantity's difference per seed with its standard error:
/// what the compared means rest on.
fn seed_table(rows: &[Row], runs: &[Realization]) -> String {
    let mut md = String::from("Per seed (demdeck / LIGGGHTS):\n\n| seed |");
    for r in rows {
        md.push_str(&format!(" {} |", r.m.name));
    }
    md.push_str(&format!("\n|---|{}\n", "---|".repeat(rows.len())));
    fn value<'a>(run: &'a Realization, name: &str) -> Option<&'a Measured> {
        run.measured.iter().find(|m| m.name == name)
    }
    for run in runs {
        md.push_str(&format!("| {} |", run.seed.unwrap_or_default()));
        for r in rows {
            match value(run, r.m.name) {
                Some(m) => md.push_str(&format!(" {:.5e} / {:.5e} |", m.demdeck, m.liggghts)),
                None => md.push_str(" - |"),
            }
        }
        md.push('\n');
    }
    md.push_str(&format!(
        "\nMean difference (demdeck - LIGGGHTS) over the {} seeds, with the standard error of \
         that mean (sample standard deviation of the per-seed differences / sqrt(n)):\n\n",
        runs.len()
    ));
    for r in rows {
        let d: Vec<Real> = (runs.iter())
            .filter_map(|run| value(run, r.m.name).map(|m| m.demdeck - m.liggghts))
            .collect();
        let s = crate::measure::Stat::from_samples(&d);
        md.push_str(&format!(
            "- {}: {:+.4e} +- {:.2e}\n",
            r.m.name,
            s.mean,
            s.std / (d.len() as Real).sqrt()
        ));
    }
    md.push('\n');
    md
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
/// Both codes' wall times of a realization's runs, kept beside them for `reuse`.
const WALL_TIMES: &str = "wall_times.json";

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
