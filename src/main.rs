//! The `demdeck` command line: run, check, liggghts, validate, help.

use clap::{Parser, Subcommand};
use demdeck::deck::{Diagnostics, SourceMap};
use demdeck::run::{self, Progress, RunError, RunOptions};
use demdeck::scene::{self, check, plan::Plan, registry};
use demdeck::{err, errln, out, outln};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

/// Exit code for a deck the user has to fix.
const EXIT_BAD_DECK: u8 = 2;
/// Exit code for a simulation stopped by a stability guard.
const EXIT_UNSTABLE: u8 = 3;
/// Exit code for a run stopped by Ctrl-C (SIGINT) after writing its outputs (128 + 2).
const EXIT_INTERRUPTED: u8 = 130;

/// Set by the Ctrl-C handler; the run loop polls it.
static INTERRUPT: AtomicBool = AtomicBool::new(false);

#[derive(Parser)]
#[command(
    name = "demdeck",
    version,
    about = "Discrete Element Method simulations of granular materials, driven by .deck files",
    disable_help_subcommand = true
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a deck: writes dumps and summary.json into the output folder.
    Run {
        deck: PathBuf,
        /// Output folder [default: out/<deck name>/].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (results are identical for any count).
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Override a deck variable: --set NAME=VALUE (VALUE may carry a unit: --set d="7 mm").
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
        /// Continue from a checkpoint written by the deck's `restart` (same deck and --set up
        /// to the checkpoint's stage, same --out): the results are bit-identical to an
        /// uninterrupted run of this deck.
        #[arg(long, value_name = "FILE")]
        restart: Option<PathBuf>,
    },
    /// Check a deck without running it: print every problem, or the resolved scene and plan.
    Check {
        deck: PathBuf,
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// Output folder whose writability is checked [default: out/<deck name>/].
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Export a deck as a LIGGGHTS 3.8 input (in.liggghts + particles.data) for cross-checks.
    Liggghts {
        deck: PathBuf,
        /// Output folder [default: out/<deck name>/liggghts/].
        #[arg(short = 'o', long)]
        out: Option<PathBuf>,
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
    },
    /// Run demdeck and LIGGGHTS on the validation cases (all, or those named), compare,
    /// and write target/validation/report.md with plots of both codes' curves.
    Validate {
        /// Cases (folders of validation/cases/) [default: all].
        cases: Vec<String>,
        /// The repository root holding validation/cases/.
        #[arg(long, default_value = ".")]
        root: PathBuf,
        /// Measure the runs already in target/validation/ (after a change to the measures or
        /// tolerances) instead of running both codes again.
        #[arg(long)]
        reuse: bool,
    },
    /// Help on a deck command (`demdeck help contact`), or list them all.
    Help { topic: Option<String> },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Help { topic } => help(topic.as_deref()),
        Command::Validate { cases, root, reuse } => validate(cases, root, reuse),
        Command::Check { deck, set, out } => {
            let out = out.unwrap_or_else(|| default_out(&deck));
            let (sources, result) = check::diagnose(&deck, &set, &out);
            let (built, counts) = match result {
                Ok(r) => r,
                Err(d) => return bad_deck(&d, &sources),
            };
            let all = built.warnings;
            print_diags(&all, &sources);
            let plan = Plan::from_scene(&built.scene);
            out!("{}", check::report(&built.scene, &plan, &counts));
            ExitCode::SUCCESS
        }
        Command::Liggghts { deck, out, set } => {
            let out = out.unwrap_or_else(|| default_out(&deck).join("liggghts"));
            let (sources, built) = scene::load(&deck, &set);
            let built = match built {
                Ok(b) => b,
                Err(d) => return bad_deck(&d, &sources),
            };
            print_diags(&built.warnings, &sources);
            match demdeck::liggghts::export(&built.scene, &out) {
                Ok(r) => {
                    for w in &r.warnings {
                        errln!("warning: {w}");
                    }
                    outln!(
                        "{}: {} particles, {} steps -> {} (run there: liggghts -in {})",
                        deck.display(),
                        r.particles,
                        r.steps,
                        out.display(),
                        demdeck::liggghts::export::SCRIPT
                    );
                    ExitCode::SUCCESS
                }
                Err(e @ demdeck::liggghts::ExportError::Insert { .. }) => {
                    errln!("error: {e}");
                    ExitCode::from(EXIT_BAD_DECK)
                }
                Err(e) => {
                    errln!("error: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Command::Run {
            deck,
            out,
            threads,
            set,
            quiet,
            restart,
        } => {
            let out = out.unwrap_or_else(|| default_out(&deck));
            let (sources, built) = scene::load(&deck, &set);
            let built = match built {
                Ok(b) => b,
                Err(d) => return bad_deck(&d, &sources),
            };
            print_diags(&built.warnings, &sources);
            let progress = if quiet {
                Progress::Quiet
            } else if std::io::stderr().is_terminal() {
                Progress::Bar
            } else {
                Progress::Log
            };
            // A second Ctrl-C while the outputs are written kills as usual.
            let _ = ctrlc::set_handler(|| {
                if INTERRUPT.swap(true, Ordering::Relaxed) {
                    std::process::exit(i32::from(EXIT_INTERRUPTED));
                }
            });
            let opts = RunOptions {
                out_dir: out.clone(),
                threads: threads.max(1),
                progress,
                interrupt: Some(&INTERRUPT),
                resume: restart,
            };
            match run::execute(&built.scene, &opts) {
                Ok(summary) => {
                    let path = out.join("summary.json");
                    if let Err(e) = summary.write(&path) {
                        errln!("error: cannot write {}: {e}", path.display());
                        return ExitCode::FAILURE;
                    }
                    outln!(
                        "{}: {} particles, {} steps, {:.4} s simulated in {:.2} s wall time",
                        deck.display(),
                        summary.particles,
                        summary.steps,
                        summary.sim_time_s,
                        summary.wall_time_s
                    );
                    for (name, m) in &summary.measures {
                        if let Some(v) = m.value {
                            outln!("  {name:<18} {v:.6e} {}", m.unit);
                        }
                    }
                    outln!("  summary: {}", path.display());
                    for w in &summary.warnings {
                        errln!("warning: {w}");
                    }
                    if summary.interrupted {
                        errln!(
                            "interrupted at t = {:.6} s: outputs written, summary marked `interrupted`",
                            summary.sim_time_s
                        );
                        if let Some(r) = &built.scene.restart {
                            let sets: String = (set.iter())
                                .map(|s| match s.contains(' ') {
                                    true => format!(" --set \"{s}\""),
                                    false => format!(" --set {s}"),
                                })
                                .collect();
                            errln!(
                                "checkpoint written; continue with: demdeck run {}{sets} --out {} --restart {}",
                                deck.display(),
                                out.display(),
                                out.join(&r.file).display()
                            );
                        }
                        return ExitCode::from(EXIT_INTERRUPTED);
                    }
                    ExitCode::SUCCESS
                }
                Err(RunError::Deck(d)) => bad_deck(&d, &sources),
                Err(RunError::Unstable(d)) => {
                    err!("{}", d.render(&sources, std::io::stderr().is_terminal()));
                    ExitCode::from(EXIT_UNSTABLE)
                }
                Err(RunError::Restart(d)) => {
                    err!("{}", d.render(&sources, std::io::stderr().is_terminal()));
                    ExitCode::from(EXIT_BAD_DECK)
                }
                Err(RunError::Output(e)) => {
                    errln!("error: {e}");
                    ExitCode::FAILURE
                }
            }
        }
    }
}

/// `demdeck validate`: every chosen case in turn, a line per case, then the report.
fn validate(cases: Vec<String>, root: PathBuf, reuse: bool) -> ExitCode {
    use demdeck::validate;
    if !validate::liggghts_available() {
        errln!("error: {}", validate::INSTALL_HINT);
        return ExitCode::FAILURE;
    }
    let demdeck = match std::env::current_exe() {
        Ok(p) => p,
        Err(e) => {
            errln!("error: cannot locate the demdeck executable: {e}");
            return ExitCode::FAILURE;
        }
    };
    let opts = validate::Options {
        reuse,
        ..validate::Options::in_repository(&root, demdeck)
    };
    let all = validate::case_names(&opts.cases);
    if all.is_empty() {
        errln!(
            "error: no validation cases in {}; run from the repository root or give --root",
            opts.cases.display()
        );
        return ExitCode::FAILURE;
    }
    let cases = if cases.is_empty() { all.clone() } else { cases };
    if let Some(bad) = cases.iter().find(|c| !all.contains(c)) {
        errln!("error: no case `{bad}`; the cases are: {}", all.join(", "));
        return ExitCode::from(EXIT_BAD_DECK);
    }
    let mut failed = false;
    for name in &cases {
        errln!(
            "{name}: {}",
            if reuse {
                "measuring the existing runs (running those missing) ..."
            } else {
                "running LIGGGHTS, then demdeck ..."
            }
        );
        match validate::run_case(name, &opts) {
            Ok(r) => {
                outln!(
                    "{name}: {} (demdeck {:.1} s, LIGGGHTS {:.1} s)",
                    if r.passed() { "pass" } else { "FAIL" },
                    r.wall_demdeck,
                    r.wall_liggghts
                );
                for f in r.failures() {
                    outln!("  {f}");
                }
                failed |= !r.passed();
            }
            Err(e) => {
                outln!("{name}: ERROR {e}");
                failed = true;
            }
        }
    }
    let command = format!("demdeck validate {}", cases.join(" "));
    match validate::write_report(&opts, command.trim()) {
        Ok(p) => outln!("report: {}", p.display()),
        Err(e) => {
            errln!("error: cannot write the report: {e}");
            return ExitCode::FAILURE;
        }
    }
    if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}

fn default_out(deck: &Path) -> PathBuf {
    let stem = deck
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "deck".into());
    Path::new("out").join(stem)
}

fn print_diags(d: &Diagnostics, sources: &SourceMap) {
    if !d.0.is_empty() {
        err!("{}", d.render(sources, std::io::stderr().is_terminal()));
    }
}

fn bad_deck(d: &Diagnostics, sources: &SourceMap) -> ExitCode {
    print_diags(d, sources);
    let n = d.errors().count();
    errln!("{n} error{} in the deck", if n == 1 { "" } else { "s" });
    ExitCode::from(EXIT_BAD_DECK)
}

fn help(topic: Option<&str>) -> ExitCode {
    match topic {
        None => {
            outln!("demdeck - DEM simulations driven by .deck files\n");
            outln!(
                "Usage: demdeck run DECK [--out DIR] [--threads N] [--set NAME=VALUE]... [--restart FILE]"
            );
            outln!("       demdeck check DECK [--set NAME=VALUE]...");
            outln!("       demdeck liggghts DECK [-o DIR] [--set NAME=VALUE]...");
            outln!("       demdeck validate [CASE]... [--root DIR] [--reuse]");
            outln!("       demdeck help COMMAND | units\n");
            outln!("Deck commands (one per line; `#` comments; `&` continues a line):");
            for c in registry::COMMANDS {
                outln!("  {:<10} {}", c.name, c.summary);
            }
            ExitCode::SUCCESS
        }
        Some("units") => {
            outln!("Units (a bare number is SI; a unit applies to the number it follows):");
            for (u, f, d) in demdeck::deck::units::UNITS {
                outln!("  {u:<6} = {f:e} {}  ({})", d, d.describe());
            }
            ExitCode::SUCCESS
        }
        Some(name) => match registry::find(name) {
            Some(c) => {
                out!("{}", c.help());
                ExitCode::SUCCESS
            }
            None => {
                let names = registry::COMMANDS.iter().map(|c| c.name);
                match demdeck::deck::diagnostic::did_you_mean(name, names) {
                    Some(s) => errln!("error: no deck command `{name}`; did you mean `{s}`?"),
                    None => errln!("error: no deck command `{name}`; `demdeck help` lists them"),
                }
                ExitCode::from(EXIT_BAD_DECK)
            }
        },
    }
}
