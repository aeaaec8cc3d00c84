//! Per-stage wall-clock counters, for benches and `--verbose` runs.

use std::fmt;
use std::time::Duration;

/// Accumulated wall-clock time per stage of the step.
#[derive(Clone, Debug, Default)]
pub struct Counters {
    /// Neighbour-list builds (grid binning, half lists, history carry-over).
    pub neighbor: Duration,
    /// Number of neighbour-list builds.
    pub builds: u64,
    /// Pair contact kernel and per-particle accumulation.
    pub pair: Duration,
    /// Wall contacts and gravity.
    pub walls: Duration,
    /// Both halves of the velocity Verlet integration (with the guards folded in).
    pub integrate: Duration,
    /// Passes that ran split across more than one rayon thread.
    pub parallel_passes: u64,
}

impl Counters {
    pub fn total(&self) -> Duration {
        self.neighbor + self.pair + self.walls + self.integrate
    }
}

impl fmt::Display for Counters {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        write!(
            f,
            "neighbour {:.1} ms ({} builds), pairs {:.1} ms, walls {:.1} ms, integrate {:.1} ms, \
             parallel passes {}",
            ms(self.neighbor),
            self.builds,
            ms(self.pair),
            ms(self.walls),
            ms(self.integrate),
            self.parallel_passes
        )
    }
}
