//! Drives a scene through its stages: insertion, integration, measures, dumps, progress and
//! the summary. The engine knows nothing of files or schedules; this module owns them.

use crate::deck::diagnostic::{Diagnostic, Diagnostics};
use crate::engine::Engine;
use crate::engine::checkpoint::EngineState;
use crate::math::Real;
use crate::measure::probe::{Probe, Schedule};
use crate::output::h5::{Frame, H5Dump, OutputError, RunInfo};
use crate::output::summary::{MeasureSummary, StageSummary, Summary};
use crate::scene::plan::Plan;
use crate::scene::{Scene, Stage};
use indexmap::IndexMap;
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// How progress is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Progress {
    /// A progress bar (on a terminal).
    Bar,
    /// Plain log lines on stderr (not a terminal).
    Log,
    Quiet,
}

/// Options of one run.
#[derive(Clone, Debug)]
pub struct RunOptions {
    pub out_dir: PathBuf,
    pub threads: usize,
    pub progress: Progress,
    /// Set (e.g. by Ctrl-C) to stop after the current step: the run then writes a
    /// checkpoint (if the deck has `restart`), a last frame of every dump and a summary
    /// marked `interrupted`.
    pub interrupt: Option<&'static AtomicBool>,
    /// Continue from this checkpoint (written into the same `out_dir` by this deck, or one
    /// that differs only after the checkpoint's stage).
    pub resume: Option<PathBuf>,
}

/// Why a run stopped early.
#[derive(Debug)]
pub enum RunError {
    /// The deck asks for something impossible (exit code 2).
    Deck(Diagnostics),
    /// The simulation became unstable (exit code 3).
    Unstable(Diagnostic),
    /// A file could not be written (exit code 1).
    Output(OutputError),
    /// The checkpoint to continue from is missing, damaged or of another deck (exit code 2).
    Restart(Diagnostic),
}

impl From<OutputError> for RunError {
    fn from(e: OutputError) -> Self {
        RunError::Output(e)
    }
}

/// The study keeps overlaps in its beds below 0.5 % of the diameter (paper-notes.md).
const STUDY_MAX_OVERLAP: Real = 0.005;
/// A peak above this during a run warns: impacts overlap more than a bed at rest (the
/// study's own 0.99 m/s drop peaks at 0.545 %, with k_n 1e5 N/m), so the bed's 0.5 % would
/// warn on the study's settings.
const PEAK_OVERLAP: Real = 0.01;

/// What the overlaps of a run tell the user: at its end (`last`, a bed at rest or in
/// steady flow) against the study's 0.5 %, at any step (`peak`) against 1 %.
fn overlap_warnings(last: Option<Real>, peak: Option<Real>) -> Vec<String> {
    let mut w = Vec::new();
    if let Some(last) = last.filter(|&l| l > STUDY_MAX_OVERLAP) {
        w.push(format!(
            "the run ends with overlaps of {:.3} % of the particle diameter, above the study's \
             0.5 % for a bed: raise kn or check the loads (a heavy bed, a lid)",
            100.0 * last
        ));
    }
    if let Some(peak) = peak.filter(|&p| p > PEAK_OVERLAP) {
        w.push(format!(
            "an overlap reached {:.3} % of the particle diameter during the run, above 1 % \
             (impacts at the study's settings stay near 0.5 %): raise kn or lower the impact \
             speeds",
            100.0 * peak
        ));
    }
    w
}

/// Speed below which particles count as at rest for `run until rest` without `kinetic`, m/s.
const REST_SPEED: Real = 1e-3;

/// Check, before anything runs, that every dump file can be created.
pub fn probe_outputs(scene: &Scene, out_dir: &Path) -> Diagnostics {
    let mut d = Diagnostics::default();
    for dump in &scene.dumps {
        let path = out_dir.join(&dump.file);
        if let Err(e) = crate::output::h5::probe_writable(&path) {
            d.push(
                Diagnostic::error(format!("dump `{}` cannot be written: {e}", dump.name))
                    .at(dump.span, "this dump")
                    .help("choose another `--out` folder or `file` name"),
            );
        }
    }
    if let Some(r) = &scene.restart
        && let Err(e) = crate::output::h5::probe_writable(&out_dir.join(&r.file))
    {
        d.push(
            Diagnostic::error(format!("the checkpoint cannot be written: {e}"))
                .at(r.span, "this restart")
                .help("choose another `--out` folder or `file` name"),
        );
    }
    d
}

/// The checkpoint at `path`, if a stage of `scene` matches the deck that wrote it up to the
/// stage it was taken in (`restart::deck_hash`).
fn read_checkpoint(path: &Path, scene: &Scene) -> Result<Checkpoint, RunError> {
    let hashes: Vec<u64> = (0..scene.stages.len())
        .map(|k| crate::restart::deck_hash(scene, k))
        .collect();
    let (ck, stage) =
        crate::restart::read::<Checkpoint>(path, &hashes).map_err(RunError::Restart)?;
    // Equal hashes make these equal; checked so that a mismatch cannot panic.
    if ck.at.stage != stage {
        return Err(RunError::Restart(Diagnostic::error(format!(
            "checkpoint `{}` was taken in stage {} but matches the deck through stage {}",
            path.display(),
            ck.at.stage + 1,
            stage + 1
        ))));
    }
    Ok(ck)
}

/// Run a validated scene to the end; writes dumps and `summary.json` into `opts.out_dir`.
pub fn execute(scene: &Scene, opts: &RunOptions) -> Result<Summary, RunError> {
    std::fs::create_dir_all(&opts.out_dir).map_err(|e| {
        RunError::Output(OutputError::Folder {
            path: opts.out_dir.clone(),
            reason: e.to_string(),
        })
    })?;
    // Read before any output is touched: a refused checkpoint leaves the dumps as they are.
    let resume = match &opts.resume {
        Some(path) => Some(read_checkpoint(path, scene)?),
        None => None,
    };
    let probe = probe_outputs(scene, &opts.out_dir);
    if probe.has_errors() {
        return Err(RunError::Deck(probe));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads)
        .build()
        .expect("a thread pool of the requested size");
    let plan = Plan::from_scene(scene);
    pool.install(|| Driver::new(scene, &plan, opts, resume)?.run())
}

/// Where the run is in its stages (saved in checkpoints).
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Cursor {
    /// The stage being run (index into `scene.stages`).
    stage: usize,
    /// Simulated time and step count when it began.
    start: Real,
    steps0: u64,
    /// Its time loop has begun (the stage's first outputs are written): a resumed run
    /// re-enters the loop.
    stepping: bool,
    /// `run until rest`: the kinetic energy threshold (J, from the mass at the stage's
    /// start) and since when the energy has stayed below it.
    threshold: Real,
    below_since: Option<Real>,
}

impl Cursor {
    fn at(stage: usize) -> Cursor {
        Cursor {
            stage,
            start: 0.0,
            steps0: 0,
            stepping: false,
            threshold: 0.0,
            below_since: None,
        }
    }
}

/// Everything a checkpoint holds: with the scene, all that the rest of the run depends on.
#[derive(Serialize, Deserialize)]
struct Checkpoint {
    engine: EngineState,
    at: Cursor,
    probes: Vec<Probe>,
    /// Per dump: frames written and its schedule.
    dumps: Vec<(usize, Schedule)>,
    /// The schedule of checkpoints.
    next_checkpoint: Schedule,
    stages: Vec<StageSummary>,
    done_before: Real,
}

struct Driver<'a> {
    scene: &'a Scene,
    eng: Engine<'a>,
    opts: &'a RunOptions,
    dumps: Vec<(H5Dump, Schedule)>,
    probes: Vec<Probe>,
    stages: Vec<StageSummary>,
    started: Instant,
    bar: Option<indicatif::ProgressBar>,
    planned: Real,
    done_before: Real,
    last_log: Instant,
    interrupted: bool,
    at: Cursor,
    restart: Option<Checkpoints>,
}

/// The deck's `restart`: where checkpoints go and when the next is due.
struct Checkpoints {
    path: PathBuf,
    next: Schedule,
}

impl<'a> Driver<'a> {
    fn new(
        scene: &'a Scene,
        plan: &'a Plan,
        opts: &'a RunOptions,
        resume: Option<Checkpoint>,
    ) -> Result<Self, RunError> {
        let names: Vec<String> = scene.templates.keys().cloned().collect();
        let info = RunInfo {
            title: &scene.title,
            deck_path: &scene.deck_path,
            deck_text: &scene.deck_text,
            seed: scene.seed,
            template_names: &names,
            timestep: scene.timestep,
        };
        let mut eng = Engine::new(scene, plan);
        let mut restart = scene.restart.as_ref().map(|r| Checkpoints {
            path: opts.out_dir.join(&r.file),
            next: Schedule::new(r.every, r.every),
        });
        let mut dumps = Vec::new();
        let mut probes = Probe::builtins();
        probes.extend(scene.measures.iter().map(Probe::new));
        let (mut at, mut stages, mut done_before) = (Cursor::at(0), Vec::new(), 0.0);
        match resume {
            None => {
                for d in &scene.dumps {
                    let h5 = H5Dump::create(&opts.out_dir.join(&d.file), &d.fields, &info)?;
                    dumps.push((h5, Schedule::new(d.every, 0.0)));
                }
            }
            Some(ck) => {
                // The deck hash makes these equal; checked so that a mismatch cannot panic.
                if ck.dumps.len() != scene.dumps.len() || ck.probes.len() != probes.len() {
                    return Err(RunError::Restart(Diagnostic::error(
                        "the checkpoint's dumps and measures do not match the deck",
                    )));
                }
                // Before the restore, which takes back whether the forces are valid.
                eng.set_gravity(scene.gravity_at(ck.at.stage));
                eng.restore(ck.engine).map_err(|why| {
                    RunError::Restart(Diagnostic::error(format!(
                        "the checkpoint does not fit the deck: {why}"
                    )))
                })?;
                for (d, (frames, sched)) in scene.dumps.iter().zip(ck.dumps) {
                    let path = opts.out_dir.join(&d.file);
                    dumps.push((H5Dump::resume(&path, &d.fields, &info, frames)?, sched));
                }
                if let Some(r) = &mut restart {
                    r.next = ck.next_checkpoint;
                }
                if opts.progress != Progress::Quiet {
                    crate::errln!(
                        "continuing from the checkpoint at t = {:.6} s (step {})",
                        eng.time(),
                        eng.steps()
                    );
                }
                (probes, at, stages, done_before) = (ck.probes, ck.at, ck.stages, ck.done_before);
            }
        }
        let planned = scene
            .stages
            .iter()
            .map(|s| match s {
                Stage::Run { duration, .. } => *duration,
                Stage::RunUntilRest { max, .. } => *max,
                Stage::Insert(_) | Stage::RemoveWall(_) | Stage::Gravity(_) => 0.0,
            })
            .sum();
        let bar = (opts.progress == Progress::Bar).then(|| {
            let b = indicatif::ProgressBar::new(1000);
            b.set_style(
                indicatif::ProgressStyle::with_template("{bar:40} {msg} eta {eta}")
                    .expect("a valid progress template"),
            );
            b
        });
        Ok(Driver {
            scene,
            eng,
            opts,
            dumps,
            probes,
            stages,
            started: Instant::now(),
            bar,
            planned,
            done_before,
            last_log: Instant::now(),
            interrupted: false,
            at,
            restart,
        })
    }

    fn run(mut self) -> Result<Summary, RunError> {
        let scene = self.scene;
        while !self.interrupted && self.at.stage < scene.stages.len() {
            let wall0 = Instant::now();
            if !self.at.stepping {
                (self.at.start, self.at.steps0) = (self.eng.time(), self.eng.steps());
            }
            let start = self.at.start;
            let (kind, rest_reached, placed) = match &scene.stages[self.at.stage] {
                Stage::Insert(i) => {
                    let ins = &scene.inserts[*i];
                    let placed = self.eng.insert(*i).map_err(|s| {
                        RunError::Deck(
                            Diagnostic::error(format!(
                                "insert `{}` placed only {} of {} particles: the region holds about {} without overlap",
                                ins.name, s.placed, s.requested, s.placed
                            ))
                            .at(ins.span, "this insertion")
                            .help("enlarge the region (random packing fills about 30 % of its volume) or ask for fewer particles")
                            .into(),
                        )
                    })?;
                    ("insert", None, Some(placed))
                }
                Stage::RemoveWall(w) => {
                    self.eng.remove_wall(*w);
                    ("remove_wall", None, None)
                }
                Stage::Gravity(g) => {
                    self.eng.set_gravity(*g);
                    ("gravity", None, None)
                }
                Stage::Run { duration, .. } => {
                    self.integrate(start + duration, None)?;
                    ("run", None, None)
                }
                Stage::RunUntilRest {
                    kinetic, hold, max, ..
                } => {
                    if !self.at.stepping {
                        let by_speed = 0.5 * self.total_mass() * REST_SPEED * REST_SPEED;
                        self.at.threshold = kinetic.unwrap_or(by_speed);
                    }
                    let rest = self.integrate(start + max, Some(*hold))?;
                    ("run_until_rest", Some(rest), None)
                }
            };
            self.stages.push(StageSummary {
                kind: Cow::Borrowed(kind),
                start_s: start,
                end_s: self.eng.time(),
                steps: self.eng.steps() - self.at.steps0,
                wall_s: wall0.elapsed().as_secs_f64(),
                rest_reached,
                placed,
            });
            self.at = Cursor::at(self.at.stage + 1);
        }
        if self.interrupted {
            self.write_outputs(true)?;
        }
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
        Ok(self.summary())
    }

    /// The particles' mass (a clump's members carry shares that sum to the body mass).
    fn total_mass(&self) -> Real {
        self.eng.state.mass.iter().sum()
    }

    /// Step until `t_end`, or until at rest (kinetic energy below `self.at.threshold`) for
    /// `hold` seconds when `hold` is given. Returns whether rest was reached.
    fn integrate(&mut self, t_end: Real, hold: Option<Real>) -> Result<bool, RunError> {
        let dt = self.scene.timestep;
        let stage_start = self.at.start;
        // The rest test costs a pass over the particles: do it about 20 times per hold time.
        let check_every = hold
            .map(|hold| ((hold / 20.0 / dt) as u64).max(1))
            .unwrap_or(u64::MAX);
        if !self.at.stepping {
            self.at.stepping = true;
            self.outputs()?;
        }
        // A checkpoint is taken between iterations, so a resumed run enters here.
        while self.eng.time() < t_end - 0.5 * dt {
            // Half a step ahead, the step that completes it comes first.
            if self.interrupt_asked() && !self.eng.is_ahead() {
                self.interrupted = true;
                self.checkpoint()?;
                return Ok(false);
            }
            if self.unread_after_step(t_end, check_every) {
                self.eng.step_ahead()
            } else {
                self.eng.step()
            }
            .map_err(RunError::Unstable)?;
            self.outputs()?;
            if let Some(hold) = hold
                && self.eng.steps().is_multiple_of(check_every)
            {
                let t = self.eng.time();
                if self.eng.kinetic_energy() < self.at.threshold {
                    let since = *self.at.below_since.get_or_insert(t);
                    if t - since >= hold {
                        self.progress(stage_start);
                        self.done_before += t - stage_start;
                        return Ok(true);
                    }
                } else {
                    self.at.below_since = None;
                }
            }
            if self.eng.steps().is_multiple_of(500) {
                self.progress(stage_start);
            }
            let t = self.eng.time();
            if self.restart.as_mut().is_some_and(|r| r.next.due(t, dt)) {
                self.checkpoint()?;
            }
        }
        self.done_before += t_end - stage_start;
        Ok(false)
    }

    fn interrupt_asked(&self) -> bool {
        (self.opts.interrupt).is_some_and(|f| f.load(Ordering::Relaxed))
    }

    /// Whether nothing reads the particles after the coming step and another step follows
    /// it in this stage (`integrate`'s loop, with its rest test every `check_every` steps):
    /// then the engine may drift ahead into that step ([`Engine::step_ahead`]).
    fn unread_after_step(&self, t_end: Real, check_every: u64) -> bool {
        let (t1, dt) = (self.eng.time_after_step(), self.scene.timestep);
        t1 < t_end - 0.5 * dt
            && !(self.eng.steps() + 1).is_multiple_of(check_every)
            && !self.interrupt_asked()
            && !self.probes.iter().any(|p| p.reads_at(t1, dt))
            && !self.dumps.iter().any(|(_, s)| s.due_at(t1, dt))
            && !(self.restart.as_ref()).is_some_and(|r| r.next.due_at(t1, dt))
    }

    /// Write the checkpoint of `restart` (replacing the last one), if the deck has one.
    fn checkpoint(&self) -> Result<(), RunError> {
        let Some(r) = &self.restart else {
            return Ok(());
        };
        let ck = Checkpoint {
            engine: self.eng.snapshot(),
            at: self.at.clone(),
            probes: self.probes.clone(),
            dumps: (self.dumps.iter())
                .map(|(d, s)| (d.frames(), s.clone()))
                .collect(),
            next_checkpoint: r.next.clone(),
            stages: self.stages.clone(),
            done_before: self.done_before,
        };
        let deck = crate::restart::deck_hash(self.scene, self.at.stage);
        crate::restart::write(&r.path, deck, &ck).map_err(|e| {
            RunError::Output(OutputError::Checkpoint {
                path: r.path.clone(),
                reason: e.to_string(),
            })
        })
    }

    /// Dumps and measures that are due now (every dump when `force`).
    fn outputs(&mut self) -> Result<(), RunError> {
        self.write_outputs(false)
    }

    fn write_outputs(&mut self, force: bool) -> Result<(), RunError> {
        let (t, dt) = (self.eng.time(), self.scene.timestep);
        for p in &mut self.probes {
            p.observe(&self.eng, self.scene);
        }
        // Body columns are gathered at most once per output time, clump scenes only.
        let mut cols: Option<BodyColumns> = None;
        for (dump, sched) in &mut self.dumps {
            if sched.due(t, dt) || force {
                let st = &self.eng.state;
                let b = &self.eng.bodies;
                if !b.is_empty() && cols.is_none() {
                    let tpl: Vec<_> = self.scene.templates.values().collect();
                    cols = Some((
                        b.body_of.iter().map(|&k| b.id[k as usize]).collect(),
                        b.q.iter().map(|q| [q.w, q.i, q.j, q.k]).collect(),
                        (b.template.iter())
                            .map(|&t| tpl[t as usize].clump.as_ref().map_or(1.0, |c| c.scale))
                            .collect(),
                    ));
                }
                let bodies = cols.as_ref().map(|(member_body, quats, scales)| {
                    crate::output::h5::BodyFrame {
                        member_body,
                        id: &b.id,
                        position: &b.x,
                        quaternion: quats,
                        velocity: &b.v,
                        omega: &b.w,
                        template: &b.template,
                        scale: scales,
                    }
                });
                dump.write_frame(&Frame {
                    step: self.eng.steps(),
                    time: t,
                    id: &st.id,
                    position: &st.x,
                    velocity: &st.v,
                    omega: &st.w,
                    radius: &st.radius,
                    template: &st.template,
                    force: &st.f,
                    bodies,
                })?;
            }
        }
        Ok(())
    }

    fn progress(&mut self, stage_start: Real) {
        let t = self.eng.time();
        let done = self.done_before + (t - stage_start);
        let frac = if self.planned > 0.0 {
            (done / self.planned).min(1.0)
        } else {
            1.0
        };
        let wall = self.started.elapsed().as_secs_f64();
        let rate = self.eng.steps() as f64 / wall.max(1e-9);
        let msg = format!(
            "t = {t:.4} s, {} steps, {rate:.0} steps/s, {} particles",
            self.eng.steps(),
            self.eng.state.x.len()
        );
        match (&self.bar, self.opts.progress) {
            (Some(b), _) => {
                b.set_position((frac * 1000.0) as u64);
                b.set_message(msg);
            }
            (None, Progress::Log) if self.last_log.elapsed().as_secs_f64() > 10.0 => {
                self.last_log = Instant::now();
                crate::errln!("[{:5.1} %] {msg}", 100.0 * frac);
            }
            _ => {}
        }
    }

    fn summary(self) -> Summary {
        let mut measures = IndexMap::new();
        for p in self.probes {
            measures.extend(p.finish(&self.eng, self.scene));
        }
        plot_series(&measures, &self.opts.out_dir);
        let overlap = measures.get("max_overlap_ratio");
        let warnings = overlap_warnings(overlap.and_then(|m| m.value), overlap.and_then(|m| m.max));
        Summary {
            deck: self.scene.deck_path.clone(),
            title: self.scene.title.clone(),
            seed: self.scene.seed,
            particles: self.eng.state.x.len(),
            lost: self.eng.lost() as usize,
            steps: self.eng.steps(),
            sim_time_s: self.eng.time(),
            wall_time_s: self.started.elapsed().as_secs_f64(),
            timestep_s: self.scene.timestep,
            threads: self.opts.threads,
            variables: self.scene.variables.clone(),
            stages: self.stages,
            measures,
            timings_s: timings(self.eng.counters()),
            neighbor_builds: self.eng.counters().builds,
            interrupted: self.interrupted,
            warnings,
            dumps: self
                .dumps
                .iter()
                .map(|(d, _)| d.path().display().to_string())
                .collect(),
        }
    }
}

/// A PNG per measure with two or more samples. A plot that cannot be drawn is reported
/// on stderr and does not fail the run: the numbers are in summary.json.
fn plot_series(measures: &IndexMap<String, MeasureSummary>, dir: &Path) {
    for (name, m) in measures {
        if m.series.len() < 2 {
            continue;
        }
        let points: Vec<(f64, f64)> = m
            .time_s
            .iter()
            .copied()
            .zip(m.series.iter().copied())
            .collect();
        let label = if m.unit.is_empty() {
            name.clone()
        } else {
            format!("{name} ({})", m.unit)
        };
        let path = dir.join(format!("{name}.png"));
        if let Err(e) = crate::output::plot::series_png(&path, name, "time (s)", &label, &points) {
            crate::errln!("warning: {e}");
        }
    }
}

/// Per dump time: each member's body id, the quaternions (w, x, y, z), the scales.
type BodyColumns = (Vec<u64>, Vec<[f64; 4]>, Vec<f64>);

fn timings(c: &crate::engine::Counters) -> IndexMap<String, f64> {
    [
        ("neighbor", c.neighbor),
        ("forces", c.forces),
        ("integrate", c.integrate),
    ]
    .into_iter()
    .map(|(k, d)| (k.to_string(), d.as_secs_f64()))
    .collect()
}

#[cfg(test)]
mod tests {
    use super::overlap_warnings;

    #[test]
    fn overlaps_warn_at_rest_above_half_a_percent_and_in_impacts_above_one() {
        // The study's drop: 0.545 % at impact, nothing in contact at the end.
        assert!(overlap_warnings(Some(0.0), Some(0.00545)).is_empty());
        assert!(overlap_warnings(None, None).is_empty());
        let rest = overlap_warnings(Some(0.006), Some(0.006));
        assert_eq!(rest.len(), 1);
        assert!(
            rest[0].starts_with("the run ends with overlaps of 0.600 %"),
            "{rest:?}"
        );
        let impact = overlap_warnings(Some(0.0001), Some(0.055));
        assert_eq!(impact.len(), 1);
        assert!(
            impact[0].starts_with("an overlap reached 5.500 %"),
            "{impact:?}"
        );
        assert_eq!(overlap_warnings(Some(0.02), Some(0.03)).len(), 2);
    }
}
