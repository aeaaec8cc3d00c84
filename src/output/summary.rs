//! summary.json: the machine-readable result of a run (what scripts and `optimize` read).

use indexmap::IndexMap;
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::path::Path;

/// One measure: its final value, unit and time series. (`Cow`: checkpoints read it back.)
#[derive(Clone, Debug, Serialize, Deserialize, Default)]
pub struct MeasureSummary {
    pub value: Option<f64>,
    pub unit: Cow<'static, str>,
    /// Spread: standard deviation over samples (or over sectors for a single repose sample).
    pub std: Option<f64>,
    /// Largest sampled value (for overlap: the study keeps it below 0.5 %).
    pub max: Option<f64>,
    /// Why the last failed sample failed (e.g. no free surface found), if one did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    pub time_s: Vec<f64>,
    pub series: Vec<f64>,
}

impl MeasureSummary {
    pub fn new(unit: &'static str) -> Self {
        MeasureSummary {
            unit: Cow::Borrowed(unit),
            ..Default::default()
        }
    }
    pub fn sample(&mut self, t: f64, v: f64) {
        self.time_s.push(t);
        self.series.push(v);
        self.value = Some(v);
        self.max = Some(self.max.map_or(v, |m| m.max(v)));
    }
}

/// How a stage ended. (`Cow`: checkpoints read it back.)
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StageSummary {
    pub kind: Cow<'static, str>,
    pub start_s: f64,
    pub end_s: f64,
    pub steps: u64,
    /// Wall-clock seconds the stage took (benchmarks time a settled stretch this way).
    pub wall_s: f64,
    /// For `run until rest`: whether rest was reached before `max`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rest_reached: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub placed: Option<usize>,
}

/// The whole summary.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub deck: String,
    pub title: String,
    pub seed: u64,
    pub particles: usize,
    pub lost: usize,
    pub steps: u64,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    pub timestep_s: f64,
    pub threads: usize,
    pub variables: IndexMap<String, f64>,
    pub stages: Vec<StageSummary>,
    pub measures: IndexMap<String, MeasureSummary>,
    /// Wall-clock seconds per engine stage.
    pub timings_s: IndexMap<String, f64>,
    /// Neighbour-list builds (LIGGGHTS's "Neighbor list builds"), with `timings_s` counted
    /// from this process's start (a restarted run counts its own).
    pub neighbor_builds: u64,
    /// Stopped early by an interrupt (Ctrl-C): every dump got a last frame at `sim_time_s`.
    pub interrupted: bool,
    /// Things the user should know about the result (e.g. overlaps above the study's 0.5 %).
    pub warnings: Vec<String>,
    pub dumps: Vec<String>,
}

impl Summary {
    /// Write atomically (temp file + rename), so a reader never sees half a file.
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let tmp = path.with_extension("json.tmp");
        let text = serde_json::to_string_pretty(self).map_err(std::io::Error::other)?;
        std::fs::write(&tmp, text + "\n")?;
        std::fs::rename(&tmp, path)
    }
}
