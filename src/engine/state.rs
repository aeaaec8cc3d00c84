//! Particle state as structure of arrays, indexed by particle (not by id).

use crate::math::{Real, Vec3};
use crate::scene::{Template, TemplateId};

/// Per-particle arrays; all have the same length. Saved whole in checkpoints.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct State {
    pub id: Vec<u64>,
    pub template: Vec<TemplateId>,
    pub radius: Vec<Real>,
    pub x: Vec<Vec3>,
    pub v: Vec<Vec3>,
    pub w: Vec<Vec3>,
    pub f: Vec<Vec3>,
    pub torque: Vec<Vec3>,
    pub mass: Vec<Real>,
    pub inv_mass: Vec<Real>,
    pub inv_inertia: Vec<Real>,
}

impl State {
    pub fn len(&self) -> usize {
        self.x.len()
    }
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    pub(crate) fn push(
        &mut self,
        id: u64,
        t: TemplateId,
        tpl: &Template,
        x: Vec3,
        v: Vec3,
        w: Vec3,
    ) {
        self.id.push(id);
        self.template.push(t);
        self.radius.push(tpl.radius);
        self.x.push(x);
        self.v.push(v);
        self.w.push(w);
        self.f.push(Vec3::zeros());
        self.torque.push(Vec3::zeros());
        self.mass.push(tpl.mass);
        self.inv_mass.push(1.0 / tpl.mass);
        self.inv_inertia.push(1.0 / tpl.inertia);
    }

    /// A member sphere of a rigid body: `(radius, mass share, inertia for the rolling cap)`.
    pub(crate) fn push_member(
        &mut self,
        id: u64,
        t: TemplateId,
        (radius, mass, inertia): (Real, Real, Real),
        x: Vec3,
        v: Vec3,
        w: Vec3,
    ) {
        self.id.push(id);
        self.template.push(t);
        self.radius.push(radius);
        self.x.push(x);
        self.v.push(v);
        self.w.push(w);
        self.f.push(Vec3::zeros());
        self.torque.push(Vec3::zeros());
        self.mass.push(mass);
        self.inv_mass.push(1.0 / mass);
        self.inv_inertia.push(1.0 / inertia);
    }

    /// Reorder the particles: new index r is old index `order[r]`.
    pub(crate) fn permute(&mut self, order: &[u32]) {
        permute(&mut self.id, order, 1);
        permute(&mut self.template, order, 1);
        permute(&mut self.radius, order, 1);
        permute(&mut self.x, order, 1);
        permute(&mut self.v, order, 1);
        permute(&mut self.w, order, 1);
        permute(&mut self.f, order, 1);
        permute(&mut self.torque, order, 1);
        permute(&mut self.mass, order, 1);
        permute(&mut self.inv_mass, order, 1);
        permute(&mut self.inv_inertia, order, 1);
    }

    /// Keep the particles with `keep[i]`, preserving order (so sorted neighbour lists stay
    /// sorted after remapping). Returns the old -> new index map (`u32::MAX` = removed).
    pub(crate) fn retain(&mut self, keep: &[bool]) -> Vec<u32> {
        let mut map = vec![u32::MAX; keep.len()];
        let mut n = 0;
        for (i, &k) in keep.iter().enumerate() {
            if k {
                map[i] = n as u32;
                n += 1;
            }
        }
        compact(&mut self.id, keep);
        compact(&mut self.template, keep);
        compact(&mut self.radius, keep);
        compact(&mut self.x, keep);
        compact(&mut self.v, keep);
        compact(&mut self.w, keep);
        compact(&mut self.f, keep);
        compact(&mut self.torque, keep);
        compact(&mut self.mass, keep);
        compact(&mut self.inv_mass, keep);
        compact(&mut self.inv_inertia, keep);
        map
    }
}

/// Rows of `k` elements in the order `order` (new row r is old row `order[r]`).
pub(crate) fn permute<T: Copy>(a: &mut Vec<T>, order: &[u32], k: usize) {
    *a = (order.iter())
        .flat_map(|&o| a[o as usize * k..(o as usize + 1) * k].iter().copied())
        .collect();
}

/// Keep the elements `a[i]` with `keep[i]`, in order (`Vec::retain` visits each element
/// once, in order).
pub(crate) fn compact<T>(a: &mut Vec<T>, keep: &[bool]) {
    let mut k = keep.iter();
    a.retain(|_| *k.next().expect("one keep flag per element"));
}
