//! Probes: the deck's measures bound to a running engine. A probe knows its schedule, takes
//! its samples from the engine state (through the pure measures of this module's siblings)
//! and reduces them to the values `summary.json` reports.

use super::{Particles, Stat, bed_height, drum, repose, retained};
use crate::engine::Engine;
use crate::math::{Real, Vec3};
use crate::output::summary::MeasureSummary;
use crate::scene::motion::pose;
use crate::scene::{Measure, MeasureKind, Scene, WallShape};

/// Sampling interval of the built-in measures, s.
pub const BUILTIN_EVERY: Real = 1e-3;

/// A periodic schedule in simulated time.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Schedule {
    every: Real,
    next: Real,
}

impl Schedule {
    pub fn new(every: Real, from: Real) -> Self {
        Schedule { every, next: from }
    }
    /// Due at time `t` (within half a step)? Then advance past `t`.
    pub fn due(&mut self, t: Real, dt: Real) -> bool {
        if !self.due_at(t, dt) {
            return false;
        }
        while self.next <= t + 0.5 * dt {
            self.next += self.every;
        }
        true
    }

    /// Whether it would be due at time `t`, without advancing.
    pub fn due_at(&self, t: Real, dt: Real) -> bool {
        t + 0.5 * dt >= self.next
    }
}

/// Watches particle 0 for its first wall impact: normal velocity after / before.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
struct Rebound {
    before: Option<Vec3>,
    in_contact: bool,
}

/// One measure during a run; saved whole in checkpoints (its samples and watch state).
#[derive(Clone, serde::Serialize, serde::Deserialize)]
pub struct Probe {
    kind: MeasureKind,
    schedule: Option<Schedule>,
    /// One series per reported quantity (`bed` reports two).
    series: Vec<(String, MeasureSummary)>,
    rebound: Rebound,
    /// Mass present at the first `retained` sample, kg.
    base_mass: Option<Real>,
    /// Largest value over every step (overlap: the peak of an impact lasts a few steps).
    peak: Real,
}

impl Probe {
    /// The measures every run reports.
    pub fn builtins() -> Vec<Probe> {
        [
            ("kinetic_energy", MeasureKind::Kinetic),
            ("max_overlap_ratio", MeasureKind::MaxOverlap),
            ("contacts", MeasureKind::Contacts),
        ]
        .into_iter()
        .map(|(name, kind)| Probe::with(name, kind, Some(Schedule::new(BUILTIN_EVERY, 0.0))))
        .collect()
    }

    pub fn new(m: &Measure) -> Probe {
        let schedule = match m.kind {
            MeasureKind::Rebound => None,
            _ => m.every.map(|e| Schedule::new(e, m.from)),
        };
        Probe::with(&m.name, m.kind.clone(), schedule)
    }

    fn with(name: &str, kind: MeasureKind, schedule: Option<Schedule>) -> Probe {
        let unit = match kind {
            MeasureKind::Kinetic => "J",
            MeasureKind::Repose { .. } | MeasureKind::Drum { .. } => "deg",
            MeasureKind::Bed { .. } => "m",
            MeasureKind::MaxOverlap
            | MeasureKind::Contacts
            | MeasureKind::Rebound
            | MeasureKind::Retained { .. } => "",
        };
        let series = match kind {
            MeasureKind::Bed { .. } => vec![
                (format!("{name}_top"), MeasureSummary::new(unit)),
                (format!("{name}_bottom"), MeasureSummary::new(unit)),
            ],
            _ => vec![(name.to_string(), MeasureSummary::new(unit))],
        };
        Probe {
            kind,
            schedule,
            series,
            rebound: Rebound::default(),
            base_mass: None,
            peak: 0.0,
        }
    }

    /// Whether [`Probe::observe`] reads the particles at time `t`: when a sample is due, and
    /// at every step for the rebound watch.
    pub fn reads_at(&self, t: Real, dt: Real) -> bool {
        self.kind == MeasureKind::Rebound || self.schedule.as_ref().is_some_and(|s| s.due_at(t, dt))
    }

    /// Called after every step (and once before the first): samples when due.
    pub fn observe(&mut self, eng: &Engine, scene: &Scene) {
        if self.kind == MeasureKind::Rebound {
            self.watch_rebound(eng, eng.gravity());
            return;
        }
        if self.kind == MeasureKind::MaxOverlap {
            self.peak = self.peak.max(eng.max_overlap_ratio());
        }
        let (t, dt) = (eng.time(), scene.timestep);
        if self.schedule.as_mut().is_some_and(|s| s.due(t, dt)) {
            self.sample(eng, scene);
        }
    }

    /// At the end of the run: the final sample of instantaneous quantities and of
    /// end-of-run measures, then the reported values.
    pub fn finish(mut self, eng: &Engine, scene: &Scene) -> Vec<(String, MeasureSummary)> {
        let t = eng.time();
        let instantaneous = matches!(
            self.kind,
            MeasureKind::Kinetic | MeasureKind::MaxOverlap | MeasureKind::Contacts
        );
        let last = self.series[0].1.time_s.last().copied();
        if (instantaneous || self.schedule.is_none())
            && self.kind != MeasureKind::Rebound
            && last != Some(t)
        {
            self.sample(eng, scene);
        }
        if self.kind == MeasureKind::MaxOverlap {
            let s = &mut self.series[0].1;
            s.max = Some(s.max.unwrap_or(0.0).max(self.peak));
        }
        // The bulk-test measures report the mean over their samples (the study's averages);
        // the others, `retained` included (a curve over time), their last sample.
        let averaged = matches!(
            self.kind,
            MeasureKind::Repose { .. } | MeasureKind::Drum { .. } | MeasureKind::Bed { .. }
        );
        for (_, s) in &mut self.series {
            if averaged && s.series.len() > 1 {
                let st = Stat::from_samples(&s.series);
                s.value = Some(st.mean);
                s.std = Some(st.std);
            }
        }
        self.series
    }

    fn record(&mut self, k: usize, t: Real, v: Result<Real, String>) {
        let s = &mut self.series[k].1;
        match v {
            Ok(v) => s.sample(t, v),
            Err(e) => s.error = Some(format!("at t = {t:.4} s: {e}")),
        }
    }

    fn sample(&mut self, eng: &Engine, scene: &Scene) {
        let t = eng.time();
        let st = &eng.state;
        let p = Particles {
            x: &st.x,
            r: &st.radius,
            mass: &st.mass,
        };
        let up = -eng.gravity();
        let up = if up.norm() > 0.0 {
            up.normalize()
        } else {
            Vec3::z()
        };
        // Height along `up` of a plane wall's point (a mesh's vertex centroid), now.
        let plane_height = |w: usize| {
            let point = match &scene.walls[w].shape {
                WallShape::Plane { point, .. } => *point,
                WallShape::Mesh { mesh, .. } => {
                    mesh.vertices.iter().sum::<Vec3>() / mesh.vertices.len().max(1) as Real
                }
                _ => unreachable!("the scene builder only admits plane and mesh walls here"),
            };
            pose(&scene.walls[w].motions, t).apply(point).dot(&up)
        };
        match self.kind.clone() {
            MeasureKind::Kinetic => self.record(0, t, Ok(eng.kinetic_energy())),
            MeasureKind::MaxOverlap => self.record(0, t, Ok(eng.max_overlap_ratio())),
            MeasureKind::Contacts => self.record(0, t, Ok(eng.contact_count() as Real)),
            MeasureKind::Rebound => {}
            MeasureKind::Repose {
                center,
                sectors,
                fit,
            } => {
                let opts = repose::ReposeOptions {
                    sectors,
                    r_min_frac: fit.0,
                    r_max_frac: fit.1,
                    ..Default::default()
                };
                match repose::static_angle(&p, center, up, &opts) {
                    Ok(r) => {
                        self.record(0, t, Ok(r.angle.mean));
                        // One sample: its spread is the spread over sectors.
                        if self.series[0].1.series.len() == 1 {
                            self.series[0].1.std = Some(r.angle.std);
                        }
                    }
                    Err(e) => self.record(0, t, Err(e.to_string())),
                }
            }
            MeasureKind::Drum { wall, margin } => {
                let WallShape::Cylinder {
                    axis,
                    center,
                    radius,
                    ..
                } = scene.walls[wall].shape
                else {
                    unreachable!("the scene builder only admits cylinder walls here")
                };
                let r = drum::dynamic_angle(
                    &p,
                    axis,
                    center,
                    radius,
                    up,
                    &drum::DrumOptions {
                        wall_margin: Some(margin),
                        ..Default::default()
                    },
                );
                self.record(0, t, r.map(|r| r.angle).map_err(|e| e.to_string()));
            }
            MeasureKind::Bed { plate, count } => {
                match bed_height::top_bottom(
                    &p,
                    plane_height(plate),
                    up,
                    &bed_height::BedOptions { count },
                ) {
                    Ok(h) => {
                        self.record(0, t, Ok(h.top));
                        self.record(1, t, Ok(h.bottom));
                    }
                    Err(e) => self.record(0, t, Err(e.to_string())),
                }
            }
            MeasureKind::Retained { screen } => {
                let base = *self.base_mass.get_or_insert_with(|| st.mass.iter().sum());
                let r = if base > 0.0 {
                    retained::fraction(&p, plane_height(screen), up, base)
                        .map_err(|e| e.to_string())
                } else {
                    Err("no particles at the first sample".to_string())
                };
                self.record(0, t, r);
            }
        }
    }

    fn watch_rebound(&mut self, eng: &Engine, gravity: Vec3) {
        let s = &mut self.series[0].1;
        if s.value.is_some() || eng.state.v.is_empty() {
            return;
        }
        let v = eng.state.v[0];
        let r = &mut self.rebound;
        match (r.in_contact, eng.touches_wall(0)) {
            (false, false) => r.before = Some(v),
            (false, true) => r.in_contact = true,
            (true, false) => {
                let v_in = r.before.unwrap_or(v);
                let n = if gravity.norm() > 0.0 {
                    gravity.normalize()
                } else {
                    v_in.normalize()
                };
                let (a, b) = (v_in.dot(&n).abs(), v.dot(&n).abs());
                if a > 0.0 {
                    s.sample(eng.time(), b / a);
                }
            }
            (true, true) => {}
        }
    }
}
