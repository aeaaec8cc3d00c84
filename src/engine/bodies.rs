//! Rigid multi-sphere bodies (clumps): body state, member kinematics, the reduction of
//! member forces onto bodies, and the rotational integrator.
//!
//! In a clump scene every particle of [`State`] is a member sphere of a body (a sphere
//! template is a one-member body); members of a body are consecutive particles. The sphere
//! kernels compute member contacts unchanged: each member carries the velocity of its
//! centre, v + w x (x_m - x_com), and the body's w, so the kernels' contact-point velocity
//! is the body's, v + w x (contact point - x_com).
//!
//! Translation is velocity Verlet. Rotation is the symplectic splitting of Dullweber,
//! Leimkuhler and McLachlan, "Symplectic splitting methods for rigid body molecular
//! dynamics", J. Chem. Phys. 107, 5840 (1997) (the free-rotor part of NO_SQUISH, Miller et
//! al., J. Chem. Phys. 116, 8649 (2002)): half kicks of the angular momentum by the
//! torque around a free rotation that is split into exact rotations about the principal
//! axes, x(dt/2) y(dt/2) z(dt) y(dt/2) x(dt/2). It is time-reversible and symplectic, keeps
//! |L| exactly and the energy of a torque-free asymmetric top without drift, and reproduces
//! the intermediate-axis instability.

use super::periodic::Periodic;
use super::state::{State, compact};
use crate::math::{Quat, Real, Vec3};
use crate::scene::{Aabb, Scene, TemplateId};
use rayon::prelude::*;

/// Bodies per rayon task.
const PAR_BODIES: usize = 256;

/// A template as a rigid body.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
struct Shape {
    /// Member centres in the principal frame, radii and mass shares.
    pos: Vec<Vec3>,
    radius: Vec<Real>,
    mass: Vec<Real>,
    body_mass: Real,
    moments: Vec3,
    inv_moments: Vec3,
}

/// Body state (structure of arrays, indexed by body) and the member bookkeeping. Saved whole
/// in checkpoints.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Bodies {
    shapes: Vec<Shape>,
    pub id: Vec<u64>,
    pub template: Vec<TemplateId>,
    /// Centre of mass, m.
    pub x: Vec<Vec3>,
    pub v: Vec<Vec3>,
    /// Orientation: principal frame -> world.
    pub q: Vec<Quat>,
    /// Angular momentum about the centre of mass, world frame, kg m2/s.
    pub l: Vec<Vec3>,
    /// Angular velocity, world frame, rad/s (derived from `l` and `q`).
    pub w: Vec<Vec3>,
    /// Total force (contacts and gravity) and torque about the centre of mass.
    pub f: Vec<Vec3>,
    pub torque: Vec<Vec3>,
    /// Members of body b are the particles `first[b]..first[b + 1]`.
    pub first: Vec<u32>,
    /// Per particle: its body.
    pub body_of: Vec<u32>,
    /// Per particle: its index among the template's members.
    member: Vec<u16>,
    /// Per particle: x_m - x_com in the world frame (the lever arm of its forces).
    offset: Vec<Vec3>,
}

fn min_len(n: usize) -> usize {
    super::min_len(n, PAR_BODIES).0
}

/// w = R I^-1 R^T L.
#[inline]
fn omega(q: &Quat, inv_i: &Vec3, l: &Vec3) -> Vec3 {
    q * inv_i.component_mul(&q.inverse_transform_vector(l))
}

/// sin and cos; by their Taylor series for the small angles of a DEM step (|x| < 0.1: the
/// first omitted terms are below 3e-15 relative), which makes the rotations several times
/// cheaper than libm.
#[inline]
fn sin_cos(x: Real) -> (Real, Real) {
    if x.abs() >= 0.1 {
        return x.sin_cos();
    }
    // Horner with constant reciprocals: a chain of divisions would cost more than libm.
    let x2 = x * x;
    let s = x
        * (1.0
            - x2 * (1.0 / 6.0)
                * (1.0
                    - x2 * (1.0 / 20.0) * (1.0 - x2 * (1.0 / 42.0) * (1.0 - x2 * (1.0 / 72.0)))));
    let c = 1.0
        - x2 * 0.5
            * (1.0 - x2 * (1.0 / 12.0) * (1.0 - x2 * (1.0 / 30.0) * (1.0 - x2 * (1.0 / 56.0))));
    (s, c)
}

/// Exact free rotation about principal axis `k` for time `t`: the body turns by
/// phi = t L_k / I_k about its own axis k, so the body-frame momentum turns by -phi.
/// `K` is the axis and `A`, `B` the next two (compile-time, so no index arithmetic).
#[inline(always)]
fn rotate<const K: usize, const A: usize, const B: usize>(
    q: &mut Quat,
    lb: &mut Vec3,
    inv_i: &Vec3,
    t: Real,
) {
    let (k, a, b) = (K, A, B);
    let phi = t * lb[k] * inv_i[k];
    let (hs, hc) = sin_cos(0.5 * phi);
    let (s, c) = (2.0 * hs * hc, 1.0 - 2.0 * hs * hs);
    let (la, lbb) = (lb[a], lb[b]);
    lb[a] = c * la + s * lbb;
    lb[b] = -s * la + c * lbb;
    let mut r = nalgebra::Vector4::new(0.0, 0.0, 0.0, hc);
    r[k] = hs;
    *q = Quat::new_unchecked(q.into_inner() * nalgebra::Quaternion::from(r));
}

/// Free rotation of one body for `dt` (the splitting of the module doc); `l` is unchanged
/// in the world frame.
pub fn free_rotation(q: &mut Quat, l: &Vec3, inv_i: &Vec3, dt: Real) {
    let mut lb = q.inverse_transform_vector(l);
    let h = 0.5 * dt;
    rotate::<0, 1, 2>(q, &mut lb, inv_i, h);
    rotate::<1, 2, 0>(q, &mut lb, inv_i, h);
    rotate::<2, 0, 1>(q, &mut lb, inv_i, dt);
    rotate::<1, 2, 0>(q, &mut lb, inv_i, h);
    rotate::<0, 1, 2>(q, &mut lb, inv_i, h);
    // Each factor is unit to rounding; renormalising keeps |q| = 1 over millions of steps.
    *q = Quat::new_normalize(q.into_inner());
}

impl Bodies {
    pub fn new(scene: &Scene) -> Self {
        let shapes = (scene.templates.values())
            .map(|t| match &t.clump {
                None => Shape {
                    pos: vec![Vec3::zeros()],
                    radius: vec![t.radius],
                    mass: vec![t.mass],
                    body_mass: t.mass,
                    moments: Vec3::repeat(t.inertia),
                    inv_moments: Vec3::repeat(1.0 / t.inertia),
                },
                Some(c) => {
                    let m = Vec3::from(c.moments);
                    Shape {
                        pos: c.members.iter().map(|m| m.pos).collect(),
                        radius: c.members.iter().map(|m| m.radius).collect(),
                        mass: c.member_mass.clone(),
                        body_mass: t.mass,
                        moments: m,
                        inv_moments: m.map(|v| 1.0 / v),
                    }
                }
            })
            .collect();
        Bodies {
            shapes,
            first: vec![0],
            ..Default::default()
        }
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
    /// Number of member spheres of template `t`.
    pub fn members_of(&self, t: TemplateId) -> usize {
        self.shapes[t as usize].pos.len()
    }

    /// Append body `id` of template `t` at centre of mass `x` with orientation `q`,
    /// velocity `v` and angular velocity `w` (world), and its members to `state` with
    /// particle ids from `next_id` on. Returns the number of members.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn push(
        &mut self,
        state: &mut State,
        id: u64,
        next_id: u64,
        t: TemplateId,
        (x, q): (Vec3, Quat),
        v: Vec3,
        w: Vec3,
    ) -> usize {
        let s = &self.shapes[t as usize];
        let l = q * s.moments.component_mul(&q.inverse_transform_vector(&w));
        let w = omega(&q, &s.inv_moments, &l);
        let b = self.len() as u32;
        for (k, p) in s.pos.iter().enumerate() {
            let off = q * p;
            state.push_member(
                next_id + k as u64,
                t,
                (s.radius[k], s.mass[k], s.moments.min()),
                x + off,
                v + w.cross(&off),
                w,
            );
            self.body_of.push(b);
            self.member.push(k as u16);
            self.offset.push(off);
        }
        self.id.push(id);
        self.template.push(t);
        self.x.push(x);
        self.v.push(v);
        self.q.push(q);
        self.l.push(l);
        self.w.push(w);
        self.f.push(Vec3::zeros());
        self.torque.push(Vec3::zeros());
        self.first.push(state.len() as u32);
        s.pos.len()
    }

    /// First half step: v += dt/2 F/M, x += dt v, L += dt/2 T, free rotation for dt; then
    /// the members follow. Returns the largest squared member displacement since the last
    /// neighbour build and the number of bodies whose centre left `removal`.
    pub(crate) fn initial(
        &mut self,
        st: &mut State,
        x_build: &[Vec3],
        removal: &Aabb,
        per: &Periodic,
        dt: Real,
    ) -> (Real, usize) {
        let h = 0.5 * dt;
        let shapes = &self.shapes;
        let (template, f, torque) = (&self.template, &self.f, &self.torque);
        let out = (
            self.x.par_iter_mut(),
            self.v.par_iter_mut(),
            self.q.par_iter_mut(),
            self.l.par_iter_mut(),
            self.w.par_iter_mut(),
        )
            .into_par_iter()
            .enumerate()
            .with_min_len(min_len(template.len()))
            .map(|(b, (x, v, q, l, w))| {
                let s = &shapes[template[b] as usize];
                *v += f[b] * (h / s.body_mass);
                *x += *v * dt;
                *l += torque[b] * h;
                free_rotation(q, l, &s.inv_moments, dt);
                *w = omega(q, &s.inv_moments, l);
                if per.any {
                    per.wrap(x);
                }
                (0..3).any(|a| x[a] < removal.lo[a] || x[a] > removal.hi[a]) as usize
            })
            .sum();
        let disp2 = self.follow(st, x_build, per);
        (disp2, out)
    }

    /// Member positions and velocities from their bodies; the largest squared displacement
    /// since `x_build` (minimum image: members are placed afresh, not moved).
    fn follow(&mut self, st: &mut State, x_build: &[Vec3], per: &Periodic) -> Real {
        let (shapes, template) = (&self.shapes, &self.template);
        let (body_of, member) = (&self.body_of, &self.member);
        let (bx, bv, bq, bw) = (&self.x, &self.v, &self.q, &self.w);
        let State { x, v, w, .. } = st;
        (
            x.par_iter_mut(),
            v.par_iter_mut(),
            w.par_iter_mut(),
            self.offset.par_iter_mut(),
        )
            .into_par_iter()
            .enumerate()
            .with_min_len(min_len(body_of.len()))
            .map(|(i, (x, v, w, off))| {
                let b = body_of[i] as usize;
                *off = bq[b] * shapes[template[b] as usize].pos[member[i] as usize];
                *x = bx[b] + *off;
                *v = bv[b] + bw[b].cross(off);
                *w = bw[b];
                let d = if per.any {
                    per.wrap(x);
                    per.image(*x - x_build[i])
                } else {
                    *x - x_build[i]
                };
                d.norm_squared()
            })
            .reduce(|| 0.0, Real::max)
    }

    /// Sum the member forces and torques onto the bodies, members in order (deterministic,
    /// no atomics). Member forces include their share of gravity, m_m g; its lever arm is
    /// removed because the body's weight acts at the centre of mass, which the
    /// volume-weighted member centres need not share.
    pub(crate) fn reduce(&mut self, st: &State, g: Vec3) {
        let (first, off) = (&self.first, &self.offset);
        (self.f.par_iter_mut(), self.torque.par_iter_mut())
            .into_par_iter()
            .enumerate()
            .with_min_len(min_len(first.len() - 1))
            .for_each(|(b, (f, t))| {
                let (mut fs, mut ts) = (Vec3::zeros(), Vec3::zeros());
                let members = first[b] as usize..first[b + 1] as usize;
                let (f_m, t_m) = (&st.f[members.clone()], &st.torque[members.clone()]);
                for ((f, t), (o, m)) in f_m
                    .iter()
                    .zip(t_m)
                    .zip(off[members.clone()].iter().zip(&st.mass[members]))
                {
                    fs += f;
                    ts += o.cross(&(f - *m * g)) + t;
                }
                *f = fs;
                *t = ts;
            });
    }

    /// Second half step: v += dt/2 F/M, L += dt/2 T; members follow. Returns the first
    /// member whose position or velocity is not finite or whose speed exceeds `max_speed`.
    pub(crate) fn final_(&mut self, st: &mut State, dt: Real, max_speed: Real) -> Option<usize> {
        let h = 0.5 * dt;
        let shapes = &self.shapes;
        let (template, f, torque, q) = (&self.template, &self.f, &self.torque, &self.q);
        (
            self.v.par_iter_mut(),
            self.l.par_iter_mut(),
            self.w.par_iter_mut(),
        )
            .into_par_iter()
            .enumerate()
            .with_min_len(min_len(template.len()))
            .for_each(|(b, (v, l, w))| {
                let s = &shapes[template[b] as usize];
                *v += f[b] * (h / s.body_mass);
                *l += torque[b] * h;
                *w = omega(&q[b], &s.inv_moments, l);
            });
        let (body_of, off, bv, bw) = (&self.body_of, &self.offset, &self.v, &self.w);
        let limit2 = max_speed * max_speed;
        let State { x, v, w, .. } = st;
        let x = &*x;
        (v.par_iter_mut(), w.par_iter_mut())
            .into_par_iter()
            .enumerate()
            .with_min_len(min_len(body_of.len()))
            .filter_map(|(i, (v, w))| {
                let b = body_of[i] as usize;
                *v = bv[b] + bw[b].cross(&off[i]);
                *w = bw[b];
                // `<=` is false for NaN, so a NaN velocity fails too.
                let ok = x[i].iter().all(|c| c.is_finite())
                    && v.norm_squared() <= limit2
                    && w.norm_squared().is_finite();
                (!ok).then_some(i)
            })
            .min()
    }

    /// Particle keep-mask that removes the whole body of every body whose centre of mass
    /// is outside `removal`.
    pub(crate) fn keep_mask(&self, removal: &Aabb) -> Vec<bool> {
        (self.body_of.iter())
            .map(|&b| {
                let x = self.x[b as usize];
                (0..3).all(|a| x[a] >= removal.lo[a] && x[a] <= removal.hi[a])
            })
            .collect()
    }

    /// Drop the bodies whose members `keep` (per particle, whole bodies) removes, after
    /// `State::retain` with the same mask.
    pub(crate) fn retain(&mut self, keep: &[bool]) {
        let nb = self.len();
        let keep_body: Vec<bool> = (0..nb).map(|b| keep[self.first[b] as usize]).collect();
        compact(&mut self.id, &keep_body);
        compact(&mut self.template, &keep_body);
        compact(&mut self.x, &keep_body);
        compact(&mut self.v, &keep_body);
        compact(&mut self.q, &keep_body);
        compact(&mut self.l, &keep_body);
        compact(&mut self.w, &keep_body);
        compact(&mut self.f, &keep_body);
        compact(&mut self.torque, &keep_body);
        compact(&mut self.member, keep);
        compact(&mut self.offset, keep);
        self.body_of.clear();
        self.first.truncate(1);
        for b in 0..self.len() {
            let n = self.members_of(self.template[b]);
            self.body_of.extend(std::iter::repeat_n(b as u32, n));
            self.first.push(self.body_of.len() as u32);
        }
    }

    /// Translational + rotational kinetic energy of the bodies, J.
    pub fn kinetic_energy(&self) -> Real {
        (0..self.len())
            .map(|b| {
                let m = self.shapes[self.template[b] as usize].body_mass;
                0.5 * (m * self.v[b].norm_squared() + self.l[b].dot(&self.w[b]))
            })
            .sum()
    }

    /// Gravitational energy of the bodies relative to the origin, -M g.x_com, J.
    pub fn gravity_energy(&self, g: Vec3) -> Real {
        (0..self.len())
            .map(|b| -self.shapes[self.template[b] as usize].body_mass * g.dot(&self.x[b]))
            .sum()
    }

    /// Total linear momentum, kg m/s.
    pub fn momentum(&self) -> Vec3 {
        (0..self.len())
            .map(|b| self.shapes[self.template[b] as usize].body_mass * self.v[b])
            .sum()
    }

    /// Angular momentum of body `b` about its centre of mass computed from its state
    /// (R I R^T w), kg m2/s.
    pub fn angular_momentum(&self, b: usize) -> Vec3 {
        let s = &self.shapes[self.template[b] as usize];
        let q = &self.q[b];
        q * s
            .moments
            .component_mul(&q.inverse_transform_vector(&self.w[b]))
    }

    /// Principal moments of template `t`'s body, kg m2.
    pub fn moments(&self, t: TemplateId) -> Vec3 {
        self.shapes[t as usize].moments
    }

    /// Body mass of template `t`, kg.
    pub fn mass(&self, t: TemplateId) -> Real {
        self.shapes[t as usize].body_mass
    }
}
