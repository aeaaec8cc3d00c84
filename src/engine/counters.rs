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
    /// The fused force pass: pair contacts, walls, gravity and (spheres) the second half
    /// kick of velocity Verlet.
    pub forces: Duration,
    /// The first half of velocity Verlet (half kick, drift, wrap); for clumps also the
    /// body reduction and the second half.
    pub integrate: Duration,
    /// Passes that ran split across more than one rayon thread.
    pub parallel_passes: u64,
}

impl Counters {
    pub fn total(&self) -> Duration {
        self.neighbor + self.forces + self.integrate
    }
}

impl fmt::Display for Counters {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        write!(
            f,
            "neighbour {:.1} ms ({} builds), forces {:.1} ms, integrate {:.1} ms, \
             parallel passes {}",
            ms(self.neighbor),
            self.builds,
            ms(self.forces),
            ms(self.integrate),
            self.parallel_passes
        )
    }
}
