//! Neighbour search: a uniform cell grid over the particles' bounding box (over exactly
//! the period along periodic axes, wrapping there), Verlet half lists (each pair once,
//! j > i, sorted by j) with a skin, the zones of the force pass with the index of their
//! cross-zone slots, the grid-cell order large scenes are kept in, and tangential history
//! carried across builds and reorderings.

use super::lanes::F4;
use super::periodic::Periodic;
use crate::math::{Lane, Real, Vec3};
use crate::scene::TemplateId;
use crate::scene::plan::Plan;
use rayon::prelude::*;
use std::ops::Range;

/// Particles per parallel block of the list build.
const BLOCK: usize = 256;
/// From this many particles the force pass runs zoned (see `forces.rs`), in at most
/// [`zone_count`] zones: a number fixed by the particle count and the lists, never by the
/// thread count, so that the sums do not depend on it. Below it nothing is split across
/// threads (see `engine::min_len`).
pub const ZONED_FROM: usize = 1024;
pub const ZONES: usize = 4;
/// [`ZONES`] zones only while at most this share of the slots crosses them, else two. A
/// cross slot costs more than one inside a zone (its j-side goes through a buffer): a 4,400
/// bed, 16 cells across, ran 3-8 % faster at one thread in two zones (6 % of its slots
/// crossing) than in four (12 %); a 20,000 bed's four zones (5.5 %) ran level with two.
pub const CROSS_SHARE: f64 = 0.1;
/// The neighbour grid's cells are sized by the smallest particle's reach (r_min + r_max +
/// skin) where that is at most this share of the largest pair's cutoff (2 r_max + skin),
/// else by that cutoff. The finer cells pay where the sizes differ widely: on a settled bed
/// of 2.5/7/10 mm (0.65 of the cutoff) the lists took 26 % less time to build; on one of
/// 5/7/10 mm (0.77), whose large particles then visit up to 64 mostly needless cells, 10 %
/// more.
const FINE_CELLS: Real = 0.7;

/// The size of the finer cells of [`FINE_CELLS`] where particles of radii `rmin..=rmax`
/// get them: the smallest reach, kept wider than half the largest cutoff (so that no reach
/// spans two widths).
pub fn fine_cells(rmin: Real, rmax: Real, skin: Real) -> Option<Real> {
    let (reach, pair_max) = (rmin + rmax + skin, 2.0 * rmax + skin);
    (reach <= FINE_CELLS * pair_max).then(|| reach.max(0.5 * pair_max * (1.0 + 1e-6)))
}
/// A slot's share of the force pass's work, in units of a particle's own (see
/// `split_zones`).
const SLOT_WORK: u64 = 6;
/// A touching slot's further share (the law runs per touching pair; a slot in contact holds
/// tangential history). By slots alone, the settled 5/7/10 mm 2,000 bed's lower zone, with
/// more contacts per slot, took 0.44 s of pass 1 against the upper one's 0.32 s (either
/// thread); with this, 0.40 against 0.38 s.
const CONTACT_WORK: u64 = 12;

/// The most zones of a scene of `n` particles: none below [`ZONED_FROM`], two below four
/// times that (enough for two threads, with half the cross-zone terms of four), then
/// [`ZONES`] if few enough slots cross them ([`CROSS_SHARE`]).
pub fn zone_count(n: usize) -> usize {
    match n {
        n if n < ZONED_FROM => 1,
        n if n < 4 * ZONED_FROM => 2,
        _ => ZONES,
    }
}

/// Half neighbour lists in compressed rows, one slot per pair. Checkpoints save the lists
/// and history, not the binning scratch (rebuilt by every build).
#[derive(Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct NeighborList {
    /// Pairs of particle i are slots `start[i]..start[i + 1]`.
    pub start: Vec<u32>,
    pub pi: Vec<u32>,
    pub pj: Vec<u32>,
    /// Tangential displacement xi of each pair slot.
    pub hist: Vec<Vec3>,
    /// Zones of the zoned force pass (`forces.rs`): particles `zones[z]..zones[z + 1]`;
    /// one zone below [`ZONED_FROM`] particles.
    pub zones: Vec<u32>,
    /// Row i's slots `start[i]..split[i]` pair it with particles of its own zone, the
    /// rest (`split[i]..start[i + 1]`, last since rows are sorted) with later zones.
    pub split: Vec<u32>,
    /// Row i's cross-zone slots are entries `cross0[i]..cross0[i + 1]` of the force pass's
    /// cross buffer, in slot order.
    pub cross0: Vec<u32>,
    /// Cross-buffer entries aimed at particle j, ascending: `cin[cin0[j]..cin0[j + 1]]`.
    pub cin0: Vec<u32>,
    pub cin: Vec<u32>,
    #[serde(skip)]
    cell_start: Vec<u32>,
    #[serde(skip)]
    in_cell: Vec<u32>,
    #[serde(skip)]
    cell_of: Vec<u32>,
}

struct Grid {
    /// r_max + skin: a particle's reach is its radius plus this (see [`Grid::reach`]).
    reach0: Real,
    lo: Vec3,
    /// Inverse cell size per axis, and the size.
    inv: Vec3,
    width: Vec3,
    dims: [usize; 3],
    periodic: [bool; 3],
    /// The axes from the one with the most cells (varying slowest in a cell's index) to the
    /// one with the fewest.
    axes: [usize; 3],
    /// A cell's index is the sum of its coordinates times these.
    stride: [usize; 3],
}

impl Grid {
    /// How far a particle of radius `r` meets partners: r + r_max + skin, a little more
    /// (1e-9 of it) so that rounding in the cells' gaps never skips one.
    fn reach(&self, r: Real) -> Real {
        (r + self.reach0) * (1.0 + 1e-9)
    }
    fn coords(&self, x: Vec3) -> [usize; 3] {
        let mut c = [0; 3];
        for a in 0..3 {
            // `as usize` saturates (negative, NaN -> 0), so this never panics.
            c[a] = (((x[a] - self.lo[a]) * self.inv[a]) as usize).min(self.dims[a] - 1);
        }
        c
    }
    fn index(&self, c: [usize; 3]) -> usize {
        c[0] * self.stride[0] + c[1] * self.stride[1] + c[2] * self.stride[2]
    }
    /// A cell index's coordinates (the fastest axis has stride 1).
    fn coords_of(&self, cell: usize) -> [usize; 3] {
        let ([a0, a1, a2], d) = (self.axes, self.dims);
        let mut c = [0; 3];
        c[a2] = cell % d[a2];
        c[a1] = (cell / d[a2]) % d[a1];
        c[a0] = cell / (d[a2] * d[a1]);
        c
    }
    /// The cells along axis `a` holding points within `reach` of the coordinate `xa` (in
    /// cell `c`), each with the square of its gap to `xa` (0 for `c` itself): at most five,
    /// as no reach spans two cell widths (see `bin`). On a periodic axis with fewer distinct
    /// cells than the span, each of them once with no gap (the wrap would visit one twice).
    fn span(&self, a: usize, c: usize, xa: Real, reach: Real) -> ([(usize, Real); 5], usize) {
        let (d, inv, width) = (self.dims[a] as isize, self.inv[a], self.width[a]);
        // Where xa sits in its cell, in cell widths: [0, 1), up to 2 in the last cell of an
        // open axis (it absorbs the remainder). The floors as truncations of the numbers
        // made positive (`floor` is a library call without SSE4.1; u - r > -3 as r < 2);
        // `as` saturates (NaN -> 0), and the clamps keep a position that is not finite to
        // its own cell and neighbours.
        let u = (xa - self.lo[a]) * inv - c as Real;
        let r = reach * inv;
        let lo = (((u - r) + 3.0) as isize - 3).clamp(-2, 0);
        let hi = ((u + r) as isize).clamp(0, 2);
        let mut out = [(0, 0.0); 5];
        let mut n = 0;
        if self.periodic[a] && hi - lo + 1 > d {
            for (cell, o) in out.iter_mut().enumerate().take(d as usize) {
                *o = (cell, 0.0);
            }
            return (out, d as usize);
        }
        for o in lo..=hi {
            // |o| <= 2 < d on a period (above): one wrap at most.
            let cell = c as isize + o;
            let cell = match self.periodic[a] {
                true if cell < 0 => cell + d,
                true if cell >= d => cell - d,
                false if cell < 0 || cell >= d => continue,
                _ => cell,
            };
            // Cells between c and c + o are whole widths (only the last may be wider).
            let gap = match o {
                0 => 0.0,
                o if o > 0 => (o as Real - u) * width,
                o => (u - (o + 1) as Real) * width,
            };
            out[n] = (cell as usize, gap * gap);
            n += 1;
        }
        (out, n)
    }

    /// The positions in cell order after `k` in its own cell `c`, then those of the later
    /// cells within `reach` of `x` (the particle at `k`), as ranges (cells adjacent in index
    /// joined into one), to `f`. A cell whose nearest point is `reach` or farther from `x`
    /// is skipped.
    #[inline(always)]
    fn later(
        &self,
        cell_start: &[u32],
        (c, k): (usize, usize),
        (x, reach): (Vec3, Real),
        mut f: impl FnMut(Range<usize>),
    ) {
        let at = self.coords_of(c);
        // The cells in index order, the fastest axis innermost (stride 1).
        let [a0, a1, a2] = self.axes;
        let (s0, n0) = self.span(a0, at[a0], x[a0], reach);
        let (s1, n1) = self.span(a1, at[a1], x[a1], reach);
        let (s2, n2) = self.span(a2, at[a2], x[a2], reach);
        let reach2 = reach * reach;
        let mut run = 0..0;
        for &(u, gu) in &s0[..n0] {
            for &(v, gv) in &s1[..n1] {
                for &(w, gw) in &s2[..n2] {
                    if gu + gv + gw >= reach2 {
                        continue;
                    }
                    let cell = u * self.stride[a0] + v * self.stride[a1] + w;
                    let from = match cell.cmp(&c) {
                        std::cmp::Ordering::Less => continue,
                        std::cmp::Ordering::Equal => k + 1,
                        std::cmp::Ordering::Greater => cell_start[cell] as usize,
                    };
                    let end = cell_start[cell + 1] as usize;
                    if from == run.end {
                        run.end = end;
                    } else {
                        f(run);
                        run = from..end;
                    }
                }
            }
        }
        f(run);
    }
}

impl NeighborList {
    pub fn n_pairs(&self) -> usize {
        self.pj.len()
    }

    /// Rebuild from positions. Particles with the same `group` (the members of one rigid
    /// body) are never paired. The old lists' history is carried over: `remap` maps old
    /// particle indices to new ones (`u32::MAX` = removed) when particles were removed;
    /// `None` means old indices are unchanged (particles may have been appended). Along
    /// periodic axes positions must lie in `[lo, hi)` and distances are minimum images.
    #[allow(clippy::too_many_arguments)]
    pub fn rebuild(
        &mut self,
        x: &[Vec3],
        r: &[Real],
        t: &[TemplateId],
        plan: &Plan,
        skin: Real,
        remap: Option<&[u32]>,
        per: &Periodic,
        group: Option<&[u32]>,
    ) {
        let n = x.len();
        let grid = self.bin(x, r, skin, per);
        let grid = &grid;
        let (cell_start, in_cell, cell_of) = (&self.cell_start, &self.in_cell, &self.cell_of);
        // Each particle, taken in cell order, meets its own cell's later particles and the
        // later cells within its reach, whose particles are ranges of positions in that
        // order: each pair once, from the particle earlier in that order, whose reach covers
        // every partner. In a scene kept in cell order (large sphere scenes, reordered before
        // each build) positions are indices, and the pairs come in rows; else they are sorted
        // into rows after.
        let in_order = cell_of.windows(2).all(|w| w[0] <= w[1]);
        let all_paired = plan.every_pair_has_law();
        // Ranges of candidates four at a time where every candidate only needs the distance.
        let by_four = in_order && all_paired && group.is_none();
        let p = Probe {
            x,
            r,
            skin,
            per,
            laws: (!all_paired).then_some((plan, t)),
            group,
        };
        // Per block of positions, each particle's partners (in order: its row, sorted by j).
        let block = |b: usize| {
            let mut counts = Vec::with_capacity(BLOCK);
            let mut js = Vec::new();
            for k in b * BLOCK..((b + 1) * BLOCK).min(n) {
                let i = in_cell[k] as usize;
                let s = js.len();
                let near = (x[i], grid.reach(r[i]));
                grid.later(cell_start, (cell_of[i] as usize, k), near, |run| {
                    match (in_order, by_four) {
                        (true, true) => near_range(&p, i, run, &mut js),
                        (true, false) => run.for_each(|j| p.test(i, j, &mut js)),
                        // The lower index first, as the rows take the pair.
                        (false, _) => (in_cell[run].iter()).for_each(|&j| {
                            if p.near(i.min(j as usize), i.max(j as usize)) {
                                js.push(j);
                            }
                        }),
                    }
                });
                if in_order {
                    js[s..].sort_unstable();
                }
                counts.push((js.len() - s) as u32);
            }
            (counts, js)
        };
        let nblocks = n.div_ceil(BLOCK);
        let blocks: Vec<(Vec<u32>, Vec<u32>)> = if super::min_len(n, BLOCK).1 {
            (0..nblocks).into_par_iter().map(block).collect()
        } else {
            (0..nblocks).map(block).collect()
        };
        let (start, pj) = if in_order {
            rows_in_order(n, &blocks)
        } else {
            rows_of_pairs(n, in_cell, &blocks)
        };
        let total = pj.len();
        let mut pi = Vec::with_capacity(total);
        for i in 0..n {
            pi.extend(std::iter::repeat_n(
                i as u32,
                (start[i + 1] - start[i]) as usize,
            ));
        }
        let mut hist = vec![Vec3::zeros(); total];
        self.carry_history(&start, &pj, &mut hist, remap);
        self.start = start;
        self.pi = pi;
        self.pj = pj;
        self.hist = hist;
        self.zone(n);
    }

    /// Counting sort of the particles into cells of the largest pair's cutoff, 2 r_max +
    /// skin, or in a wide mixture ([`FINE_CELLS`]) of the smallest particle's reach, r_min +
    /// r_max + skin, so that the small particles, most of its particles, meet the 27 cells
    /// around their own and test far fewer candidates; the large ones then reach up to two
    /// cells out (the cells are kept wider than half the largest cutoff). Along periodic axes
    /// the grid spans the period in a whole number (>= 3, see `periodic::check`) of cells.
    fn bin(&mut self, x: &[Vec3], r: &[Real], skin: Real, per: &Periodic) -> Grid {
        let n = x.len();
        let (mut lo, mut hi) = (
            Vec3::repeat(Real::INFINITY),
            Vec3::repeat(Real::NEG_INFINITY),
        );
        for p in x {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        if n == 0 {
            lo = Vec3::zeros();
            hi = Vec3::zeros();
        }
        let (rmin, rmax) = (r.iter()).fold((Real::INFINITY, 0.0), |(lo, hi), &r| {
            (Real::min(lo, r), Real::max(hi, r))
        });
        let rmin = if n == 0 { 0.0 } else { rmin };
        let pair_max = 2.0 * rmax + skin;
        let fine = fine_cells(rmin, rmax, skin);
        let cell0 = fine.unwrap_or(pair_max).max(Real::MIN_POSITIVE);
        for a in 0..3 {
            if per.axes[a] {
                lo[a] = per.lo[a];
                hi[a] = per.hi[a];
                assert!(
                    per.len[a] >= super::periodic::MIN_CELLS as Real * pair_max,
                    "periodic period {} m along axis {a} is shorter than {} cells of {pair_max} m \
                     (periodic::check should have refused the scene)",
                    per.len[a],
                    super::periodic::MIN_CELLS
                );
            }
        }
        let ext = hi - lo;
        let mut cell = cell0;
        // Sparse scenes (a few particles spread wide) would need huge grids: grow the cells
        // until there are at most a few per particle (never below 3 along a period, which
        // ends the loop: 27 cells always fit). Finer cells ([`FINE_CELLS`]) at most one per
        // particle: where they stay mostly empty, the large particles' wider spans visit more
        // cells than they save candidates (a landing 5/7/10 mm bed in finer cells built its
        // lists in 6.8 ms with up to four cells per particle, 5.6 ms with one).
        let per_particle = if fine.is_some() { 1 } else { 4 };
        let dims = loop {
            let d = [0, 1, 2].map(|a| {
                let k = ((ext[a] / cell) as usize).clamp(1, 1 << 20);
                if per.axes[a] {
                    k.max(super::periodic::MIN_CELLS)
                } else {
                    k
                }
            });
            if d[0] * d[1] * d[2] <= per_particle * n + 64 {
                break d;
            }
            cell *= 1.5;
        };
        // Cells at least `cell` wide: the last cell absorbs the remainder; along a period
        // the cells divide it exactly, so the wrap-around neighbour is a whole cell.
        let inv = Vec3::from_fn(|a, _| {
            if per.axes[a] {
                dims[a] as Real / ext[a]
            } else {
                1.0 / cell
            }
        });
        let mut axes = [0, 1, 2];
        axes.sort_by_key(|&a| std::cmp::Reverse(dims[a]));
        let [a0, a1, a2] = axes;
        let mut stride = [1; 3];
        stride[a1] = dims[a2];
        stride[a0] = dims[a2] * dims[a1];
        let grid = Grid {
            reach0: rmax + skin,
            lo,
            inv,
            width: inv.map(|v| 1.0 / v),
            dims,
            periodic: per.axes,
            axes,
            stride,
        };
        let ncell = dims[0] * dims[1] * dims[2];
        self.cell_of.clear();
        self.cell_of
            .extend(x.iter().map(|&p| grid.index(grid.coords(p)) as u32));
        counting_sort(
            &self.cell_of,
            ncell,
            &mut self.cell_start,
            &mut self.in_cell,
        );
        grid
    }

    /// The points `x` in the order of the grid's cells (`order[k]` = index into `x`; `r`
    /// sizes the cells, see `bin`), the axis with the most cells
    /// varying slowest: zones of consecutive indices are then slabs across the longest
    /// extent, the thickest for a given particle count, so the fewest pairs cross between
    /// zones.
    pub fn cell_order(&mut self, x: &[Vec3], r: &[Real], skin: Real, per: &Periodic) -> Vec<u32> {
        self.bin(x, r, skin, per);
        self.in_cell.clone()
    }

    /// Copy each surviving pair's history from the old lists into the new ones (rows sorted
    /// by j, so a binary search finds the slot). A pair whose order flipped under `remap`
    /// takes the negated displacement: xi is i's slip relative to j.
    fn carry_history(&self, start: &[u32], pj: &[u32], hist: &mut [Vec3], remap: Option<&[u32]>) {
        let old_n = self.start.len().saturating_sub(1);
        let map = |i: u32| remap.map_or(i, |m| m[i as usize]);
        for io in 0..old_n {
            let a = map(io as u32);
            if a == u32::MAX {
                continue;
            }
            for ko in self.start[io] as usize..self.start[io + 1] as usize {
                let (h, b) = (self.hist[ko], map(self.pj[ko]));
                if b == u32::MAX || h == Vec3::zeros() {
                    continue;
                }
                let (lo, hi, h) = if a < b { (a, b, h) } else { (b, a, -h) };
                let row = start[lo as usize] as usize..start[lo as usize + 1] as usize;
                if let Ok(k) = pj[row.clone()].binary_search(&hi) {
                    hist[row.start + k] = h;
                }
            }
        }
    }

    /// Split the particles into zones, two if too many slots would cross [`ZONES`], and
    /// index the slots that cross them.
    fn zone(&mut self, n: usize) {
        let nz = zone_count(n);
        let work = self.work(n);
        self.split_zones(n, nz, &work);
        if nz > 2 && self.cross0[n] as f64 > CROSS_SHARE * self.pj.len() as f64 {
            self.split_zones(n, 2, &work);
        }
        // The cross entries in order, keyed by their target particle.
        let targets: Vec<u32> = (0..n)
            .flat_map(|i| &self.pj[self.split[i] as usize..self.start[i + 1] as usize])
            .copied()
            .collect();
        counting_sort(&targets, n, &mut self.cin0, &mut self.cin);
    }

    /// The work before each particle (`n + 1` sums): its slots, its touching slots again,
    /// plus a little per particle (in pass 1 of the 20,000 bed 18 ns per slot and 3 ns per
    /// particle).
    fn work(&self, n: usize) -> Vec<u64> {
        let mut work = Vec::with_capacity(n + 1);
        let mut sum = 0;
        work.push(0);
        for i in 0..n {
            let row = &self.hist[self.start[i] as usize..self.start[i + 1] as usize];
            let touching = row.iter().filter(|h| **h != Vec3::zeros()).count() as u64;
            sum += SLOT_WORK * row.len() as u64 + CONTACT_WORK * touching + 1;
            work.push(sum);
        }
        work
    }

    /// `nz` zones of consecutive particles and equal work, each row split at its first cross
    /// slot. Equal particle counts were uneven: a 20,000 bed's floor quarter holds 12 % more
    /// slots than its top quarter and took 12 % longer, the other thread waiting.
    fn split_zones(&mut self, n: usize, nz: usize, work: &[u64]) {
        let total = work[n];
        self.zones.clear();
        let mut i = 0;
        for z in 0..=nz as u64 {
            while i < n && work[i] < total * z / nz as u64 {
                i += 1;
            }
            self.zones.push(i as u32);
        }
        self.split.clear();
        self.cross0.clear();
        self.cross0.push(0);
        for z in 0..nz {
            let end = self.zones[z + 1];
            for i in self.zones[z] as usize..end as usize {
                let row = self.start[i] as usize..self.start[i + 1] as usize;
                let inside = self.pj[row.clone()].partition_point(|&j| j < end);
                self.split.push((row.start + inside) as u32);
                let cross = (row.len() - inside) as u32;
                self.cross0.push(self.cross0[i] + cross);
            }
        }
    }
}

/// What the test of a candidate pair reads: the plan and templates where some pairs have
/// no law, the bodies' groups.
struct Probe<'a> {
    x: &'a [Vec3],
    r: &'a [Real],
    skin: Real,
    per: &'a Periodic,
    laws: Option<(&'a Plan, &'a [TemplateId])>,
    group: Option<&'a [u32]>,
}

impl Probe<'_> {
    /// Whether the pair has a law, is not in one body, and is within the cutoff.
    #[inline(always)]
    fn near(&self, i: usize, j: usize) -> bool {
        if self.laws.is_some_and(|(p, t)| p.pair(t[i], t[j]).is_none())
            || self.group.is_some_and(|g| g[i] == g[j])
        {
            return false;
        }
        let cut = self.r[i] + self.r[j] + self.skin;
        let mut d = self.x[i] - self.x[j];
        if self.per.any {
            d = self.per.image(d);
        }
        d.norm_squared() < cut * cut
    }

    /// Append j if near i.
    #[inline(always)]
    fn test(&self, i: usize, j: usize, js: &mut Vec<u32>) {
        if self.near(i, j) {
            js.push(j as u32);
        }
    }
}

/// Append the particles of `range` within the cutoff of `i` to `js`, in order, four at a
/// time: AVX2 where the CPU has it (checked at run time).
fn near_range(p: &Probe, i: usize, range: Range<usize>, js: &mut Vec<u32>) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked above.
        return unsafe { near_range_avx2(p, i, range, js) };
    }
    near_range_by_four(p, i, range, js)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn near_range_avx2(p: &Probe, i: usize, range: Range<usize>, js: &mut Vec<u32>) {
    near_range_by_four(p, i, range, js)
}

/// Each lane does the scalar test's operations ([`Periodic::image`], `norm_squared`, the
/// cutoff r_i + r_j + skin), so the same pairs pass.
#[inline(always)]
fn near_range_by_four(p: &Probe, i: usize, range: Range<usize>, js: &mut Vec<u32>) {
    let (xi, ri) = (p.x[i], p.r[i]);
    let mut j = range.start;
    while j + 4 <= range.end {
        let (xs, rs) = (&p.x[j..j + 4], &p.r[j..j + 4]);
        let d: [F4; 3] = std::array::from_fn(|a| {
            let d = F4::splat(xi[a]) - F4(std::array::from_fn(|m| xs[m][a]));
            if p.per.any { p.per.image_axis(a, d) } else { d }
        });
        let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let cut = F4::splat(ri) + F4(std::array::from_fn(|m| rs[m])) + F4::splat(p.skin);
        let cut2 = cut * cut;
        for m in 0..4 {
            if d2.0[m] < cut2.0[m] {
                js.push((j + m) as u32);
            }
        }
        j += 4;
    }
    for j in j..range.end {
        p.test(i, j, js);
    }
}

/// Row starts and partners from blocks of rows in index order (a scene in cell order).
fn rows_in_order(n: usize, blocks: &[(Vec<u32>, Vec<u32>)]) -> (Vec<u32>, Vec<u32>) {
    let total: usize = blocks.iter().map(|b| b.1.len()).sum();
    let mut start = Vec::with_capacity(n + 1);
    let mut pj = Vec::with_capacity(total);
    start.push(0u32);
    for (counts, js) in blocks {
        for &c in counts {
            start.push(start.last().unwrap() + c);
        }
        pj.extend_from_slice(js);
    }
    (start, pj)
}

/// Row starts and partners from the partners found per position in cell order
/// (`in_cell`): each pair goes to the row of its lower index, each row sorted.
fn rows_of_pairs(
    n: usize,
    in_cell: &[u32],
    blocks: &[(Vec<u32>, Vec<u32>)],
) -> (Vec<u32>, Vec<u32>) {
    // Every pair as (lower, higher), in the order found.
    let pairs = |f: &mut dyn FnMut(u32, u32)| {
        for (b, (counts, js)) in blocks.iter().enumerate() {
            let mut s = 0;
            for (k, &c) in counts.iter().enumerate() {
                let i = in_cell[b * BLOCK + k];
                for &j in &js[s..s + c as usize] {
                    f(i.min(j), i.max(j));
                }
                s += c as usize;
            }
        }
    };
    let mut start = vec![0u32; n + 1];
    pairs(&mut |a, _| start[a as usize + 1] += 1);
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut fill = start[..n].to_vec();
    let mut pj = vec![0u32; start[n] as usize];
    pairs(&mut |a, b| {
        pj[fill[a as usize] as usize] = b;
        fill[a as usize] += 1;
    });
    for i in 0..n {
        pj[start[i] as usize..start[i + 1] as usize].sort_unstable();
    }
    (start, pj)
}

/// Counting sort of items 0.. by `keys` (each below `nkeys`): `first` gets the nkeys + 1
/// offsets, `order` the items grouped by key, in item order within a key.
fn counting_sort(keys: &[u32], nkeys: usize, first: &mut Vec<u32>, order: &mut Vec<u32>) {
    first.clear();
    first.resize(nkeys + 1, 0);
    for &k in keys {
        first[k as usize + 1] += 1;
    }
    for k in 0..nkeys {
        first[k + 1] += first[k];
    }
    order.clear();
    order.resize(keys.len(), 0);
    let mut fill: Vec<u32> = first[..nkeys].to_vec();
    for (i, &k) in keys.iter().enumerate() {
        order[fill[k as usize] as usize] = i as u32;
        fill[k as usize] += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::PairParams;
    use rand::{RngExt, SeedableRng};

    fn plan() -> Plan {
        Plan {
            rolling: false,
            tangential: true,
            clumps: false,
            n_types: 1,
            pair: vec![Some(PairParams::default())],
            uniform_pair: Some(PairParams::default()),
            shared_pair: None,
            uniform_sphere: None,
            n_walls: 0,
            wall: Vec::new(),
            tn_min: 1.0,
            dt: 1.0,
            notes: Vec::new(),
        }
    }

    fn open() -> Periodic {
        Periodic::from_domain(
            crate::scene::Aabb {
                lo: Vec3::zeros(),
                hi: Vec3::repeat(1.0),
            },
            [false; 3],
        )
    }

    /// Periodic mixtures against all pairs: sizes 4-14 mm (the largest particles reach two
    /// cells), and 1-6 mm in a period of four cells along x (the large particles' span holds
    /// all four, each visited once); a quarter of each at either end of the range.
    #[test]
    fn periodic_lists_match_brute_force_minimum_images() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let n = 2000;
        let cases = [
            (
                Vec3::new(-0.2, 0.0, 0.0),
                Vec3::new(0.3, 0.4, 0.05),
                0.004,
                0.014,
                0.002,
            ),
            (
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(0.0395, 0.12, 0.1),
                0.001,
                0.006,
                0.001,
            ),
        ];
        for (lo, hi, r0, r1, skin) in cases {
            let per = Periodic::from_domain(crate::scene::Aabb { lo, hi }, [true, true, false]);
            let ext = hi - lo;
            let x: Vec<Vec3> = (0..n)
                .map(|_| lo + Vec3::from_fn(|a, _| ext[a] * rng.random::<Real>()))
                .collect();
            // Half at the extremes: many pairs of the largest at their cutoff.
            let r: Vec<Real> = (0..n)
                .map(|i| match i % 4 {
                    0 => r0,
                    1 => r1,
                    _ => r0 + (r1 - r0) * rng.random::<Real>(),
                })
                .collect();
            let mut nl = NeighborList::default();
            // In random order (the pairs sorted into rows after), then in cell order (rows as
            // found).
            let order = nl.cell_order(&x, &r, skin, &per);
            let sorted = (order.iter().map(|&k| x[k as usize]).collect::<Vec<_>>())
                .into_iter()
                .zip(order.iter().map(|&k| r[k as usize]))
                .unzip();
            for (in_order, (x, r)) in [(false, (x, r)), (true, sorted)] {
                nl.rebuild(&x, &r, &vec![0; n], &plan(), skin, None, &per, None);
                assert_eq!(nl.cell_of.is_sorted(), in_order);
                let mut expected = Vec::new();
                for i in 0..n {
                    for j in i + 1..n {
                        if per.image(x[i] - x[j]).norm() < r[i] + r[j] + skin {
                            expected.push((i as u32, j as u32));
                        }
                    }
                }
                let got: Vec<(u32, u32)> =
                    nl.pi.iter().copied().zip(nl.pj.iter().copied()).collect();
                let across = expected
                    .iter()
                    .filter(|&&(i, j)| (x[i as usize] - x[j as usize]).norm() > 0.5 * ext.x)
                    .count();
                assert!(across > 10, "only {across} pairs across the boundary");
                assert_eq!(got, expected, "in cell order: {in_order}, sizes {r0}-{r1}");
            }
        }
    }

    /// A span wider than a short period (a reach a hair over a width, from a cell's edge)
    /// visits each of its cells once; on an open axis it stops at the grid's ends, and the
    /// gaps are the distances to the cells' near faces.
    #[test]
    fn spans_visit_each_cell_once_with_its_gap() {
        let bin = |per: &Periodic| {
            let x = [Vec3::zeros(), Vec3::new(0.03, 0.03, 0.03)];
            NeighborList::default().bin(&x, &[0.005; 2], 0.003, per)
        };
        let per = Periodic::from_domain(
            crate::scene::Aabb {
                lo: Vec3::zeros(),
                hi: Vec3::repeat(0.0391),
            },
            [true; 3],
        );
        let grid = bin(&per);
        assert_eq!(grid.dims, [3; 3]);
        let (cells, n) = grid.span(0, 0, 0.0, 0.0131);
        assert_eq!(&cells[..n], &[(0, 0.0), (1, 0.0), (2, 0.0)]);
        let grid = bin(&open());
        assert_eq!(grid.dims, [2; 3]);
        // Cells 13 mm wide; 4 mm into cell 1 with a reach of 10 mm: cell 0 at 4 mm, no
        // cell 2.
        let (cells, n) = grid.span(0, 1, 0.017, 0.01);
        assert_eq!(n, 2);
        assert_eq!(cells[1], (1, 0.0));
        assert_eq!(cells[0].0, 0);
        assert!((cells[0].1 - 0.004 * 0.004).abs() < 1e-15, "{cells:?}");
    }

    #[test]
    fn history_follows_a_permutation_and_flips_sign_with_the_pair_order() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let n = 1500;
        let x: Vec<Vec3> = (0..n)
            .map(|_| Vec3::new(rng.random(), rng.random(), 0.05 * rng.random::<Real>()))
            .collect();
        let r = vec![0.01; n];
        let t = vec![0; n];
        let skin = 0.002;
        let mut nl = NeighborList::default();
        nl.rebuild(&x, &r, &t, &plan(), skin, None, &open(), None);
        // xi of pair (i, j) tagged as (id_i - id_j, 1, 0): antisymmetric in the pair.
        for k in 0..nl.n_pairs() {
            nl.hist[k] = Vec3::new(nl.pi[k] as Real - nl.pj[k] as Real, 1.0, 0.0);
        }
        let order = nl.cell_order(&x, &r, skin, &open());
        let mut new_of = vec![0u32; n];
        for (new, &old) in order.iter().enumerate() {
            new_of[old as usize] = new as u32;
        }
        let x2: Vec<Vec3> = order.iter().map(|&o| x[o as usize]).collect();
        nl.rebuild(&x2, &r, &t, &plan(), skin, Some(&new_of), &open(), None);
        let mut flipped = 0;
        for k in 0..nl.n_pairs() {
            let (a, b) = (order[nl.pi[k] as usize], order[nl.pj[k] as usize]);
            let (lo, hi) = (a.min(b) as Real, a.max(b) as Real);
            let sign = if a < b { 1.0 } else { -1.0 };
            flipped += (a > b) as usize;
            assert_eq!(nl.hist[k], sign * Vec3::new(lo - hi, 1.0, 0.0));
        }
        assert!(flipped > 100, "only {flipped} pairs changed order");
    }

    /// Four zones where few slots cross them, two where a share above [`CROSS_SHARE`] would.
    #[test]
    fn zones_are_four_only_while_few_slots_cross_them() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let n = 5000;
        let (r, t, skin) = (vec![0.004; n], vec![0; n], 0.001);
        // Slabs along x of width w: the cross share of four zones grows as w shrinks.
        for (width, zones) in [(1.0, 4), (0.06, 2)] {
            let mut x: Vec<Vec3> = (0..n)
                .map(|_| {
                    Vec3::new(
                        width * rng.random::<Real>(),
                        rng.random(),
                        0.02 * rng.random::<Real>(),
                    )
                })
                .collect();
            x.sort_by(|a, b| a.x.total_cmp(&b.x));
            let mut nl = NeighborList::default();
            nl.rebuild(&x, &r, &t, &plan(), skin, None, &open(), None);
            let quarter = |i: u32| 4 * i as usize / n;
            let crossing = (nl.pi.iter().zip(&nl.pj))
                .filter(|&(&i, &j)| quarter(i) != quarter(j))
                .count();
            let share = crossing as f64 / nl.n_pairs() as f64;
            assert_eq!(
                nl.zones.len() - 1,
                zones,
                "width {width}: four zones' cross share {share}"
            );
            assert_eq!(
                zones == 4,
                share <= CROSS_SHARE,
                "width {width}: share {share}"
            );
        }
    }

    /// Zones hold equal work, not equal particle counts: in a slab whose density falls
    /// along x, the dense zone holds fewer particles.
    #[test]
    fn zones_split_the_work_not_the_particles() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let n = 8000;
        let (r, t, skin) = (vec![0.004; n], vec![0; n], 0.001);
        let mut x: Vec<Vec3> = (0..n)
            .map(|_| {
                let u: Real = rng.random();
                Vec3::new(
                    4.0 * u * u,
                    0.25 * rng.random::<Real>(),
                    0.02 * rng.random::<Real>(),
                )
            })
            .collect();
        x.sort_by(|a, b| a.x.total_cmp(&b.x));
        let mut nl = NeighborList::default();
        nl.rebuild(&x, &r, &t, &plan(), skin, None, &open(), None);
        assert_eq!(nl.zones.len(), 5);
        let work = nl.work(n);
        let zone_work: Vec<u64> = (nl.zones.windows(2))
            .map(|z| work[z[1] as usize] - work[z[0] as usize])
            .collect();
        let (lo, hi) = (
            zone_work.iter().min().unwrap(),
            zone_work.iter().max().unwrap(),
        );
        assert!(*hi as f64 <= 1.01 * *lo as f64, "zone work {zone_work:?}");
        let first = nl.zones[1] - nl.zones[0];
        let last = nl.zones[4] - nl.zones[3];
        assert!(2 * first < last, "zones {:?}", nl.zones);
        // Touching slots weigh more: where the dense half's pairs all touch (hold
        // history), its zones hold fewer particles still.
        let slots_only = nl.zones.clone();
        let half = nl.start[n / 2] as usize;
        nl.hist[..half].fill(Vec3::new(1e-6, 0.0, 0.0));
        nl.split_zones(n, 4, &nl.work(n));
        assert!(
            nl.zones[1] < slots_only[1] && nl.zones[2] < slots_only[2],
            "{:?}",
            nl.zones
        );
    }

    #[test]
    fn lists_match_brute_force_and_carry_history_through_removal() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let n = 5000;
        let x: Vec<Vec3> = (0..n)
            .map(|_| Vec3::new(rng.random(), rng.random(), 0.05 * rng.random::<Real>()))
            .collect();
        let r: Vec<Real> = (0..n)
            .map(|_| 0.005 + 0.01 * rng.random::<Real>())
            .collect();
        let t = vec![0; n];
        let skin = 0.002;
        let mut nl = NeighborList::default();
        nl.rebuild(&x, &r, &t, &plan(), skin, None, &open(), None);
        let mut expected = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                if (x[i] - x[j]).norm() < r[i] + r[j] + skin {
                    expected.push((i as u32, j as u32));
                }
            }
        }
        let got: Vec<(u32, u32)> = nl.pi.iter().copied().zip(nl.pj.iter().copied()).collect();
        assert_eq!(
            got, expected,
            "half lists must hold exactly the pairs within the cutoff"
        );
        // In random order most slots would cross four zones: two.
        assert_eq!(nl.zones.len(), 3);
        let mut crossing = 0;
        for i in 0..n {
            let zone = |p: usize| nl.zones.partition_point(|&z| z as usize <= p);
            for k in nl.start[i] as usize..nl.start[i + 1] as usize {
                let j = nl.pj[k] as usize;
                let cross = k >= nl.split[i] as usize;
                assert_eq!(cross, zone(j) != zone(i), "slot {k} ({i}, {j})");
                if cross {
                    let e = nl.cross0[i] as usize + k - nl.split[i] as usize;
                    let aimed = &nl.cin[nl.cin0[j] as usize..nl.cin0[j + 1] as usize];
                    assert!(aimed.contains(&(e as u32)));
                    crossing += 1;
                }
            }
        }
        assert_eq!(crossing, nl.cin.len());
        for j in 0..n {
            let aimed = &nl.cin[nl.cin0[j] as usize..nl.cin0[j + 1] as usize];
            assert!(aimed.is_sorted(), "entries aimed at {j} out of order");
        }
        // Tag every pair's history with its ids, remove every third particle, rebuild.
        for k in 0..nl.n_pairs() {
            nl.hist[k] = Vec3::new(nl.pi[k] as Real, nl.pj[k] as Real, 1.0);
        }
        let keep: Vec<bool> = (0..n).map(|i| i % 3 != 0).collect();
        let old: Vec<usize> = (0..n).filter(|&i| keep[i]).collect();
        let mut map = vec![u32::MAX; n];
        for (new, &o) in old.iter().enumerate() {
            map[o] = new as u32;
        }
        let x2: Vec<Vec3> = old.iter().map(|&i| x[i]).collect();
        let r2: Vec<Real> = old.iter().map(|&i| r[i]).collect();
        nl.rebuild(
            &x2,
            &r2,
            &t[..old.len()],
            &plan(),
            skin,
            Some(&map),
            &open(),
            None,
        );
        assert!(nl.n_pairs() > 1000);
        for k in 0..nl.n_pairs() {
            let (i, j) = (old[nl.pi[k] as usize], old[nl.pj[k] as usize]);
            assert_eq!(nl.hist[k], Vec3::new(i as Real, j as Real, 1.0));
        }
    }
}
