//! Stability guards: turn a NaN, a runaway speed or an excessive overlap into a diagnostic
//! that names the time, the particle, its partner and the likely cause with a remedy.

use crate::deck::Diagnostic;
use crate::math::{Real, Vec3};

/// Largest overlap, relative to the smaller diameter, a run tolerates.
pub const MAX_OVERLAP: Real = 0.10;
/// Speed beyond which a particle is considered to run away, m/s.
pub const MAX_SPEED: Real = 100.0;
/// Above this fraction of t_n the time step, not the physics, is the likely culprit.
const DT_SUSPECT: Real = 0.2;

/// The particle a guard stopped at.
pub struct Culprit {
    pub time: Real,
    pub id: u64,
    pub x: Vec3,
    pub v: Vec3,
    /// Its most overlapping partner: name ("particle 12" or "wall floor"), overlap ratio,
    /// and the contact duration t_n of that contact type.
    pub partner: Option<(String, Real, Real)>,
}

fn head(c: &Culprit) -> String {
    let p = match &c.partner {
        Some((name, ratio, _)) => format!(
            ", touching {name} (overlap {:.1} % of the diameter)",
            100.0 * ratio
        ),
        None => ", touching nothing".to_string(),
    };
    format!(
        "at t = {:.6e} s, particle {} at ({:.4e}, {:.4e}, {:.4e}) m, velocity ({:.3e}, {:.3e}, {:.3e}) m/s{p}",
        c.time, c.id, c.x.x, c.x.y, c.x.z, c.v.x, c.v.y, c.v.z
    )
}

fn dt_help(dt: Real, tn: Real) -> Option<String> {
    (dt > DT_SUSPECT * tn).then(|| {
        format!(
            "time step {dt:.3e} s is {:.2} t_n (t_n = {tn:.3e} s for this contact): reduce it, \
             e.g. `timestep auto`",
            dt / tn
        )
    })
}

/// Overlap beyond [`MAX_OVERLAP`]. `at_setup` means the forces were evaluated right after
/// an insertion, before any step.
pub fn overlap(c: &Culprit, dt: Real, at_setup: bool) -> Diagnostic {
    let (ratio, tn) = c
        .partner
        .as_ref()
        .map_or((0.0, Real::INFINITY), |p| (p.1, p.2));
    let help = if at_setup {
        "particles inserted overlapping: check the insert region and the particles already there"
            .to_string()
    } else {
        dt_help(dt, tn).unwrap_or_else(|| {
            "stiffness too low for the load: raise k_n of this contact (the paper uses 1e5 N/m), \
             or reduce the load"
                .to_string()
        })
    };
    Diagnostic::error(format!(
        "overlap {:.1} % of the smaller diameter exceeds {:.0} %: {}",
        100.0 * ratio,
        100.0 * MAX_OVERLAP,
        head(c)
    ))
    .help(help)
}

/// NaN/infinite state or a speed above [`MAX_SPEED`]; `tn_min` is the scene's shortest
/// contact duration, used when the particle touches nothing.
pub fn blowup(c: &Culprit, dt: Real, tn_min: Real) -> Diagnostic {
    let finite = c.x.iter().chain(c.v.iter()).all(|v| v.is_finite());
    let what = if finite {
        format!("speed {:.3e} m/s exceeds {MAX_SPEED} m/s", c.v.norm())
    } else {
        "position or velocity is not a number".to_string()
    };
    let tn = c.partner.as_ref().map_or(tn_min, |p| p.2);
    let help = dt_help(dt, tn).unwrap_or_else(|| {
        "the contact forces are not resolved or a particle was launched too fast: check initial \
         velocities, and reduce the time step (e.g. `timestep auto`) or raise k_n"
            .to_string()
    });
    Diagnostic::error(format!("{what}: {}", head(c))).help(help)
}
