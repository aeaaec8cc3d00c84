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
use super::state::{State, compact, permute};
use crate::math::{Quat, Real, Vec3};
use crate::scene::{Aabb, Scene, TemplateId};
use rayon::prelude::*;

/// Members per rayon task of the body passes (rounded to whole bodies).
const PAR_MEMBERS: usize = 512;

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

/// `s`, a per-particle array, cut into the members of each task of `per` bodies
/// (`first` as in [`Bodies`]).
fn pieces<'a, T>(mut s: &'a mut [T], first: &[u32], per: usize) -> Vec<&'a mut [T]> {
    let nb = first.len() - 1;
    let mut out = Vec::with_capacity(nb.div_ceil(per));
    for b in (0..nb).step_by(per) {
        let len = (first[(b + per).min(nb)] - first[b]) as usize;
        let (head, rest) = std::mem::take(&mut s).split_at_mut(len);
        out.push(head);
        s = rest;
    }
    out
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

    /// Bodies per task of the body passes: all of them unless the scene is worth splitting,
    /// judged by its member count (which sets the work), in tasks of whole bodies.
    fn per_task(&self) -> usize {
        let (nb, nm) = (self.len(), self.body_of.len());
        match super::min_len(nm, PAR_MEMBERS) {
            (_, true) => (PAR_MEMBERS * nb / nm).max(1),
            _ => nb.max(1),
        }
    }

    /// First half step: v += dt/2 F/M, x += dt v, L += dt/2 T, free rotation for dt; then
    /// the members follow, each body's right after it. Returns the largest squared member
    /// displacement since the last neighbour build (minimum image: members are placed
    /// afresh, not moved) and the number of bodies whose centre left `removal`.
    pub(crate) fn initial(
        &mut self,
        st: &mut State,
        x_build: &[Vec3],
        removal: &Aabb,
        per: &Periodic,
        dt: Real,
    ) -> (Real, usize) {
        let h = 0.5 * dt;
        let n = self.per_task();
        let Bodies {
            shapes,
            template,
            x,
            v,
            q,
            l,
            w,
            f,
            torque,
            first,
            member,
            offset,
            ..
        } = self;
        let (first, member) = (&*first, &*member);
        let State {
            x: mx,
            v: mv,
            w: mw,
            ..
        } = st;
        (
            (
                x.par_chunks_mut(n),
                v.par_chunks_mut(n),
                q.par_chunks_mut(n),
            ),
            (l.par_chunks_mut(n), w.par_chunks_mut(n)),
            (pieces(mx, first, n), pieces(mv, first, n)),
            (pieces(mw, first, n), pieces(offset, first, n)),
        )
            .into_par_iter()
            .enumerate()
            .map(|(k, ((x, v, q), (l, w), (mx, mv), (mw, off)))| {
                let (b0, m0) = (k * n, first[k * n] as usize);
                let (mut disp2, mut out): (Real, usize) = (0.0, 0);
                for j in 0..x.len() {
                    let b = b0 + j;
                    let s = &shapes[template[b] as usize];
                    v[j] += f[b] * (h / s.body_mass);
                    x[j] += v[j] * dt;
                    l[j] += torque[b] * h;
                    free_rotation(&mut q[j], &l[j], &s.inv_moments, dt);
                    w[j] = omega(&q[j], &s.inv_moments, &l[j]);
                    if per.any {
                        per.wrap(&mut x[j]);
                    }
                    let c = x[j];
                    out += (0..3).any(|a| c[a] < removal.lo[a] || c[a] > removal.hi[a]) as usize;
                    for i in first[b] as usize..first[b + 1] as usize {
                        let r = i - m0;
                        off[r] = q[j] * s.pos[member[i] as usize];
                        mx[r] = x[j] + off[r];
                        mv[r] = v[j] + w[j].cross(&off[r]);
                        mw[r] = w[j];
                        let d = if per.any {
                            per.wrap(&mut mx[r]);
                            per.image(mx[r] - x_build[i])
                        } else {
                            mx[r] - x_build[i]
                        };
                        disp2 = disp2.max(d.norm_squared());
                    }
                }
                (disp2, out)
            })
            .reduce(|| (0.0, 0), |a, b| (a.0.max(b.0), a.1 + b.1))
    }

    /// Sum the member forces and torques onto the bodies, members in order (deterministic,
    /// no atomics). Member forces include their share of gravity, m_m g; its lever arm is
    /// removed because the body's weight acts at the centre of mass, which the
    /// volume-weighted member centres need not share.
    pub(crate) fn reduce(&mut self, st: &State, g: Vec3) {
        let n = self.per_task();
        let (first, off) = (&self.first, &self.offset);
        (self.f.par_chunks_mut(n), self.torque.par_chunks_mut(n))
            .into_par_iter()
            .enumerate()
            .for_each(|(k, (fb, tb))| {
                for j in 0..fb.len() {
                    let b = k * n + j;
                    let (mut fs, mut ts) = (Vec3::zeros(), Vec3::zeros());
                    let m = first[b] as usize..first[b + 1] as usize;
                    let (f_m, t_m) = (&st.f[m.clone()], &st.torque[m.clone()]);
                    for ((f, t), (o, mass)) in
                        (f_m.iter().zip(t_m)).zip(off[m.clone()].iter().zip(&st.mass[m]))
                    {
                        fs += f;
                        ts += o.cross(&(f - *mass * g)) + t;
                    }
                    fb[j] = fs;
                    tb[j] = ts;
                }
            });
    }

    /// Second half step: v += dt/2 F/M, L += dt/2 T; members follow. Returns the first
    /// member whose position or velocity is not finite or whose speed exceeds `max_speed`.
    pub(crate) fn final_(&mut self, st: &mut State, dt: Real, max_speed: Real) -> Option<usize> {
        let h = 0.5 * dt;
        let limit2 = max_speed * max_speed;
        let n = self.per_task();
        let Bodies {
            shapes,
            template,
            v,
            q,
            l,
            w,
            f,
            torque,
            first,
            offset,
            ..
        } = self;
        let (first, q) = (&*first, &*q);
        let State {
            x: mx,
            v: mv,
            w: mw,
            ..
        } = st;
        let mx = &*mx;
        (
            (
                v.par_chunks_mut(n),
                l.par_chunks_mut(n),
                w.par_chunks_mut(n),
            ),
            (pieces(mv, first, n), pieces(mw, first, n)),
        )
            .into_par_iter()
            .enumerate()
            .map(|(k, ((v, l, w), (mv, mw)))| {
                let (b0, m0) = (k * n, first[k * n] as usize);
                let mut bad = None;
                for j in 0..v.len() {
                    let b = b0 + j;
                    let s = &shapes[template[b] as usize];
                    v[j] += f[b] * (h / s.body_mass);
                    l[j] += torque[b] * h;
                    w[j] = omega(&q[b], &s.inv_moments, &l[j]);
                    for i in first[b] as usize..first[b + 1] as usize {
                        let r = i - m0;
                        mv[r] = v[j] + w[j].cross(&offset[i]);
                        mw[r] = w[j];
                        // `<=` is false for NaN, so a NaN velocity fails too.
                        let ok = mx[i].iter().all(|c| c.is_finite())
                            && mv[r].norm_squared() <= limit2
                            && mw[r].norm_squared().is_finite();
                        if !ok && bad.is_none() {
                            bad = Some(i);
                        }
                    }
                }
                bad
            })
            .reduce(|| None, |a, b| a.into_iter().chain(b).min())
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

    /// Put the bodies into `order` (`order[new]` = old body); returns the particle order
    /// that goes with it (each body's members consecutive, in member order) for the
    /// per-particle arrays.
    pub(crate) fn permute(&mut self, order: &[u32]) -> Vec<u32> {
        let members: Vec<u32> = (order.iter())
            .flat_map(|&b| self.first[b as usize]..self.first[b as usize + 1])
            .collect();
        permute(&mut self.id, order, 1);
        permute(&mut self.template, order, 1);
        permute(&mut self.x, order, 1);
        permute(&mut self.v, order, 1);
        permute(&mut self.q, order, 1);
        permute(&mut self.l, order, 1);
        permute(&mut self.w, order, 1);
        permute(&mut self.f, order, 1);
        permute(&mut self.torque, order, 1);
        permute(&mut self.member, &members, 1);
        permute(&mut self.offset, &members, 1);
        self.index_members();
        members
    }

    /// `body_of` and `first` from the bodies' templates (members consecutive, in body
    /// order).
    fn index_members(&mut self) {
        self.body_of.clear();
        self.first.truncate(1);
        for b in 0..self.len() {
            let n = self.members_of(self.template[b]);
            self.body_of.extend(std::iter::repeat_n(b as u32, n));
            self.first.push(self.body_of.len() as u32);
        }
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
        self.index_members();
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
