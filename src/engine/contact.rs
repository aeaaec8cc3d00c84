//! The contact law of paper-notes.md: linear spring-dashpot normal force with the plain
//! (restitution-exact) dashpot, tangential spring with history and Coulomb cap, constant
//! directional torque rolling friction. Tangential and rolling parts are compile-time
//! branches (`TANG`, `ROLL`), chosen once per scene. Wall contacts call [`law`] one at a
//! time (walls.rs); particle pairs run it four at a time, operation for operation the same
//! (lanes.rs).

use crate::math::{Real, Vec3};
use crate::scene::PairParams;

/// The law at one contact point.
pub struct LawOut {
    /// Total force on i (normal + tangential).
    pub f: Vec3,
    /// Tangential part of `f` (for the lever-arm torque).
    pub ft: Vec3,
    /// Rolling torque on i (the partner gets the opposite).
    pub m_roll: Vec3,
}

/// Evaluate the law for overlap `delta > 0`, unit normal `n` (pointing towards i), relative
/// velocity `v_rel` of i's contact point against the partner's and relative angular
/// velocity `w_rel`. `hist` is the contact's tangential displacement xi; it advances by
/// `v_t * hist_dt` (`hist_dt = 0` re-evaluates forces without advancing it, as LIGGGHTS's
/// setup does). `inv_i_sum` is 1/I_i + 1/I_j (1/I against a wall), for the rolling-torque cap.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn law<const TANG: bool, const ROLL: bool>(
    p: &PairParams,
    delta: Real,
    n: Vec3,
    v_rel: Vec3,
    w_rel: Vec3,
    inv_i_sum: Real,
    hist: &mut Vec3,
    hist_dt: Real,
    dt: Real,
) -> LawOut {
    let vn = v_rel.dot(&n);
    // Plain dashpot: slightly attractive at the end of the contact, which is what makes
    // the restitution exactly e_n; `limit_force` clamps it as LIGGGHTS's `limitForce on`.
    let mut fn_s = p.kn * delta - p.gamma_n * vn;
    if p.limit_force {
        fn_s = fn_s.max(0.0);
    }
    let fn_abs = fn_s.abs();
    let mut ft = Vec3::zeros();
    if TANG {
        // Accumulate the tangential slip, then project the spring onto the current tangent
        // plane, as LIGGGHTS's `tangential history` does (validation/README.md).
        let mut xi = *hist + (v_rel - vn * n) * hist_dt;
        xi -= xi.dot(&n) * n;
        ft = -p.kt * xi;
        let cap = p.mu * fn_abs;
        let ft2 = ft.norm_squared();
        if ft2 > cap * cap {
            // Sliding: the spring stays stretched to exactly the Coulomb limit.
            let s = cap / ft2.sqrt();
            ft *= s;
            xi *= s;
        }
        *hist = xi;
    }
    let mut m_roll = Vec3::zeros();
    if ROLL {
        let w2 = w_rel.norm_squared();
        if w2 > 0.0 {
            let load = if p.rolling_elastic {
                p.kn * delta
            } else {
                fn_abs
            };
            // Constant directional torque M = mu_roll load w_rel/|w_rel|, capped so that one
            // step cannot reverse w_rel (|dw_rel| = |M| dt / I_red <= |w_rel|): without the
            // cap the torque flips sign every step once rolling has stopped and pumps energy
            // into spin chatter. As a factor on w_rel: min(mu_roll load / |w_rel|, I_red/dt),
            // decided by multiplying, so that either way one division remains. `rolling_cap
            // off` (LIGGGHTS cdt) keeps the chatter.
            let (m, wn) = (p.muroll * load, w2.sqrt());
            let factor = if !p.rolling_cap || m * dt * inv_i_sum <= wn {
                m / wn
            } else {
                1.0 / (dt * inv_i_sum)
            };
            // LIGGGHTS cdt keeps |w_rel| in the magnitude but removes the torque's part
            // along the normal (no resistance to twisting).
            let dir = if p.rolling_torsion {
                w_rel
            } else {
                w_rel - w_rel.dot(&n) * n
            };
            m_roll = dir * -factor;
        }
    }
    LawOut {
        f: fn_s * n + ft,
        ft,
        m_roll,
    }
}
