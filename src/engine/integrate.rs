//! Velocity Verlet for spheres (LIGGGHTS `nve/sphere`): half kick, drift, half kick of the
//! angular velocity; the second half kick after the forces. Guards and the periodic wrap
//! are folded in.

use super::guard;
use super::periodic::Periodic;
use super::state::State;
use crate::math::{Real, Vec3};
use crate::scene::Aabb;
use rayon::prelude::*;

/// First half: v += dt/2 f/m; x += dt v; w += dt/2 T/I; wrap along periodic axes,
/// shifting `x_build` with the particle so that `x - x_build` stays the unwrapped
/// displacement. Returns the largest squared displacement since the last neighbour build
/// and the number of particles now outside `removal` (the domain, unbounded along
/// periodic axes).
pub fn initial(
    st: &mut State,
    x_build: &mut [Vec3],
    removal: &Aabb,
    per: &Periodic,
    dt: Real,
    chunk: usize,
) -> (Real, usize) {
    let h = 0.5 * dt;
    let State {
        x,
        v,
        w,
        f,
        torque,
        inv_mass,
        inv_inertia,
        ..
    } = st;
    let (f, torque, inv_mass, inv_inertia) = (&*f, &*torque, &*inv_mass, &*inv_inertia);
    // Chunks of `chunk`, each a plain loop: cheaper than a zip of per-item producers.
    (
        x.par_chunks_mut(chunk),
        v.par_chunks_mut(chunk),
        w.par_chunks_mut(chunk),
        x_build.par_chunks_mut(chunk),
    )
        .into_par_iter()
        .enumerate()
        .map(|(b, (x, v, w, xb))| {
            let r = b * chunk..b * chunk + x.len();
            let own = (
                &f[r.clone()],
                &torque[r.clone()],
                &inv_mass[r.clone()],
                &inv_inertia[r],
            );
            let (mut disp2, mut out) = (0.0, 0);
            let kicks = own.0.iter().zip(own.1).zip(own.2.iter().zip(own.3));
            for (((x, v), (w, xb)), ((f, t), (im, ii))) in
                x.iter_mut().zip(v).zip(w.iter_mut().zip(xb)).zip(kicks)
            {
                // Worked on in registers and stored once (reloading what was just stored
                // costs a store-to-load forward per particle).
                let nv = *v + f * (h * im);
                let mut p = *x + nv * dt;
                *w += t * (h * ii);
                if per.any {
                    per.wrap_with(&mut p, xb);
                }
                (*v, *x) = (nv, p);
                // `|`, not `||`: a branch per axis would cost more than the compares.
                let outside = (0..3).fold(false, |o, a| {
                    o | (p[a] < removal.lo[a]) | (p[a] > removal.hi[a])
                });
                out += outside as usize;
                disp2 = Real::max(disp2, (p - *xb).norm_squared());
            }
            (disp2, out)
        })
        .reduce(|| (0.0, 0), |a, b| (a.0.max(b.0), a.1 + b.1))
}

/// Second half kick of one sphere: v += dt/2 f/m; w += dt/2 T/I. Returns whether its
/// position or velocity is not finite or its speed exceeds [`guard::MAX_SPEED`].
#[inline(always)]
pub fn kick(
    x: &Vec3,
    (v, w): (&mut Vec3, &mut Vec3),
    (f, t): (&Vec3, &Vec3),
    (inv_mass, inv_inertia): (Real, Real),
    dt: Real,
) -> bool {
    let h = 0.5 * dt;
    // The guard reads the kicked values from registers: reloaded from the stores just made,
    // they cost a store-forwarding stall per particle (a 16-byte load over two stores).
    let (nv, nw) = (*v + *f * (h * inv_mass), *w + *t * (h * inv_inertia));
    (*v, *w) = (nv, nw);
    // `<=` is false for NaN, so a NaN velocity fails too. c * 0 is 0 for a finite c and NaN
    // otherwise; `&`, not `&&`: every particle takes this test, and branches cost more.
    const LIMIT2: Real = guard::MAX_SPEED * guard::MAX_SPEED;
    let finite = x[0] * 0.0 + x[1] * 0.0 + x[2] * 0.0 == 0.0;
    !(finite & (nv.norm_squared() <= LIMIT2) & nw.norm_squared().is_finite())
}
