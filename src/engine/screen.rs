//! The pair screen: which neighbour-list slots touch, from positions only. The force pass
//! screens a stretch of slots into a [`Batch`] before the law runs over it: the touching
//! slots are appended with their separation and its square; the others' tangential history
//! is cleared (a pair that parts forgets its spring).
//!
//! Four slots at a time and branch-free: a settled bed's list has about as many touching as
//! non-touching slots, in no predictable pattern, so a branch per slot would mispredict
//! often. With AVX2 (checked at run time) the four are loaded, tested and compacted in
//! vector registers; otherwise lane by lane. Both compute the separation as
//! [`Periodic::image`] and `norm_squared` do, operation for operation, so they keep the same
//! slots with the same bits (the test below checks); they differ only for a separation that
//! is not a number, which the guard never lets through.

use super::lanes::{self, Batch, CAP, F4};
use super::periodic::Periodic;
use crate::math::{Real, Vec3};

/// What the screen reads: the particles' positions and radii, the lists' two index columns.
#[derive(Clone, Copy)]
pub struct Reads<'a> {
    pub per: &'a Periodic,
    pub x: &'a [Vec3],
    pub radius: &'a [Real],
    /// The radius sum of every pair, when all particles have one size.
    pub rs: Option<Real>,
    pub pi: &'a [u32],
    pub pj: &'a [u32],
}

/// Screen slots from `s` on, up to `end`, while the batch has room for four more lanes:
/// append the touching ones to lanes `b.n..` (slot in [`Batch::slot`], its particles in
/// [`Batch::row`] and [`Batch::part`], separation, squared distance) and, with `T`, clear
/// the others' history `hist[slot - h0]`. Returns the first slot not screened.
#[inline(always)]
pub fn run<const T: bool, const P: bool>(
    r: &Reads,
    (s, end): (usize, usize),
    (hist, h0): (&mut [Vec3], usize),
    b: &mut Batch,
) -> usize {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked above.
        let s = unsafe { avx2::run::<T, P>(r, (s, end), (hist, h0), b) };
        // The last group of a zone (fewer than four slots) goes lane by lane.
        return plain::<T, P>(r, (s, end), (hist, h0), b);
    }
    plain::<T, P>(r, (s, end), (hist, h0), b)
}

/// Lane by lane. Past `end` a group repeats its last slot, never kept.
#[inline(always)]
fn plain<const T: bool, const P: bool>(
    r: &Reads,
    (s, end): (usize, usize),
    (hist, h0): (&mut [Vec3], usize),
    b: &mut Batch,
) -> usize {
    let mut g = s;
    let mut n = b.n;
    while g < end && n + 4 <= CAP {
        let at: [usize; 4] = std::array::from_fn(|m| (g + m).min(end - 1));
        let (i, j) = (at.map(|s| r.pi[s] as usize), at.map(|s| r.pj[s] as usize));
        let (d, dist2) = separation4::<P>(r.per, i.map(|i| r.x[i]), j.map(|j| r.x[j]));
        for m in 0..4 {
            let rs = (r.rs).unwrap_or_else(|| r.radius[i[m]] + r.radius[j[m]]);
            let live = if g + m < end { u64::MAX } else { 0 };
            let touch = touch_mask(dist2.0[m], rs * rs) & live;
            // n + m < CAP: masking changes nothing but drops the bounds checks.
            let q = n & (CAP - 1);
            for (col, da) in b.d.iter_mut().zip(&d) {
                lanes::set(col, q, da.0[m]);
            }
            lanes::set(&mut b.dist2, q, dist2.0[m]);
            b.slot[q] = at[m] as u32;
            (b.row[q], b.part[q]) = (i[m] as u32, j[m] as u32);
            n += (touch & 1) as usize;
            if T && live != 0 {
                let h = &mut hist[g + m - h0];
                *h = h.map(|a| Real::from_bits(a.to_bits() & touch));
            }
        }
        g = (g + 4).min(end);
    }
    b.n = n;
    g
}

/// Separations x_i - x_j of four pairs (the minimum image with periodic axes, `P`), by
/// axis, and their squares: the scalar `Periodic::image` and `norm_squared` per lane.
#[inline(always)]
fn separation4<const P: bool>(per: &Periodic, xi: [Vec3; 4], xj: [Vec3; 4]) -> ([F4; 3], F4) {
    let d: [F4; 3] = std::array::from_fn(|a| {
        let d = F4(std::array::from_fn(|l| xi[l][a])) - F4(std::array::from_fn(|l| xj[l][a]));
        if P { per.image_axis(a, d) } else { d }
    });
    (d, d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
}

/// All bits set if `dist2 < rs2`, else none, from the sign of the difference (exact: it
/// is zero only for equal operands; a NaN separation may count as touching, but the guard
/// stops a run whose positions are not finite the step before). Integer arithmetic, so
/// that the compiler does not turn its uses back into branches, as it does with a bool.
#[inline(always)]
fn touch_mask(dist2: Real, rs2: Real) -> u64 {
    (((dist2 - rs2).to_bits() as i64) >> 63) as u64
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::*;
    use crate::engine::lanes::avx2::{columns, load3, load4, spread, store4};
    use crate::engine::periodic::ROUND;
    use std::arch::x86_64::*;

    /// For each 4-bit keep mask, the kept lanes in order (the rest 0): compacts the slots.
    const KEPT: [[i32; 4]; 16] = {
        let mut t = [[0; 4]; 16];
        let mut m = 0;
        while m < 16 {
            let (mut k, mut l) = (0, 0);
            while l < 4 {
                if m & (1 << l) != 0 {
                    t[m][k] = l;
                    k += 1;
                }
                l += 1;
            }
            m += 1;
        }
        t
    };

    /// [`KEPT`] as 32-bit halves of doubles: compacts the columns.
    const KEPT_PD: [[i32; 8]; 16] = {
        let mut t = [[0; 8]; 16];
        let mut m = 0;
        while m < 16 {
            let mut k = 0;
            while k < 4 {
                t[m][2 * k] = 2 * KEPT[m][k];
                t[m][2 * k + 1] = 2 * KEPT[m][k] + 1;
                k += 1;
            }
            m += 1;
        }
        t
    };

    /// (d * inv + ROUND) - ROUND, then d - k * len: [`Periodic::image_axis`] on four lanes.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn image(d: __m256d, (inv, len): (__m256d, __m256d), round: __m256d) -> __m256d {
        let k = _mm256_sub_pd(_mm256_add_pd(_mm256_mul_pd(d, inv), round), round);
        _mm256_sub_pd(d, _mm256_mul_pd(k, len))
    }

    /// The lanes of `v` that `p` (a [`KEPT_PD`] row) keeps, first.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn pack(v: __m256d, p: __m256i) -> __m256d {
        _mm256_castps_pd(_mm256_permutevar8x32_ps(_mm256_castpd_ps(v), p))
    }

    /// Whole groups of four from `s` while they end by `end` and the batch has room.
    /// Returns the first slot not screened.
    #[target_feature(enable = "avx2")]
    pub fn run<const T: bool, const P: bool>(
        r: &Reads,
        (s, end): (usize, usize),
        (hist, h0): (&mut [Vec3], usize),
        b: &mut Batch,
    ) -> usize {
        let (pi, pj) = (&r.pi[..end], &r.pj[..end]);
        let mut per = [(_mm256_setzero_pd(), _mm256_setzero_pd()); 3];
        for (a, c) in per.iter_mut().enumerate() {
            *c = (_mm256_set1_pd(r.per.inv[a]), _mm256_set1_pd(r.per.len[a]));
        }
        let round = _mm256_set1_pd(ROUND);
        let rs_all = r.rs.map(|rs| _mm256_set1_pd(rs));
        let (mut g, mut n) = (s, b.n);
        while g + 4 <= end && n + 4 <= CAP {
            let (ig, jg) = (&pi[g..g + 4], &pj[g..g + 4]);
            // x_i - x_j of each slot as (x, y, z, 0), then one vector per axis.
            let mut e = [_mm256_setzero_pd(); 4];
            for (m, em) in e.iter_mut().enumerate() {
                *em = _mm256_sub_pd(load3(&r.x[ig[m] as usize]), load3(&r.x[jg[m] as usize]));
            }
            let mut d = columns(e);
            if P {
                for (da, pa) in d.iter_mut().zip(per) {
                    *da = image(*da, pa, round);
                }
            }
            let rs = match rs_all {
                Some(rs) => rs,
                None => {
                    let rs: [Real; 4] = std::array::from_fn(|m| {
                        r.radius[ig[m] as usize] + r.radius[jg[m] as usize]
                    });
                    _mm256_setr_pd(rs[0], rs[1], rs[2], rs[3])
                }
            };
            let dist2 = _mm256_add_pd(
                _mm256_add_pd(_mm256_mul_pd(d[0], d[0]), _mm256_mul_pd(d[1], d[1])),
                _mm256_mul_pd(d[2], d[2]),
            );
            let touch = _mm256_cmp_pd::<_CMP_LT_OQ>(dist2, _mm256_mul_pd(rs, rs));
            let m = _mm256_movemask_pd(touch) as usize;
            // SAFETY: the table rows are 32 and 16 bytes; the stores go to four lanes of
            // bounds-checked slices (n + 4 <= CAP).
            unsafe {
                let p = _mm256_loadu_si256(KEPT_PD[m].as_ptr().cast());
                for (col, da) in b.d.iter_mut().zip(d) {
                    _mm256_storeu_pd(col.lanes4(n).as_mut_ptr(), pack(da, p));
                }
                _mm256_storeu_pd(b.dist2.lanes4(n).as_mut_ptr(), pack(dist2, p));
                let kept = _mm_loadu_si128(KEPT[m].as_ptr().cast());
                let slots = _mm_add_epi32(kept, _mm_set1_epi32(g as i32));
                _mm_storeu_si128(b.slot[n..n + 4].as_mut_ptr().cast(), slots);
                // The slots' particles, compacted alike (as floats: the one 32-bit
                // permute by register), where some touch: where few do (a fluidized bed),
                // the compaction cost more than it saved.
                if m != 0 {
                    let compact = |from: &[u32]| {
                        let v = _mm_castsi128_ps(_mm_loadu_si128(from.as_ptr().cast()));
                        _mm_castps_si128(_mm_permutevar_ps(v, kept))
                    };
                    _mm_storeu_si128(b.row[n..n + 4].as_mut_ptr().cast(), compact(ig));
                    _mm_storeu_si128(b.part[n..n + 4].as_mut_ptr().cast(), compact(jg));
                }
            }
            n += m.count_ones() as usize;
            if T {
                // The four slots' histories are twelve doubles: each lane's mask spread
                // over its three.
                let h = &mut hist[g - h0..g - h0 + 4];
                let (kept, masks) = (load4(h), spread(touch));
                store4(h, std::array::from_fn(|k| _mm256_and_pd(kept[k], masks[k])));
            }
            g += 4;
        }
        b.n = n;
        g
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::periodic::Periodic;
    use crate::scene::Aabb;
    use rand::{RngExt, SeedableRng};

    /// Random spheres in a periodic box, every pair a slot: the AVX2 and the lane-by-lane
    /// screens keep the same slots (with their particles) with the same separations and
    /// clear the same histories, stopping where the batch is full; with one size, the
    /// broadcast radius sum keeps the same slots as the radii loaded per slot.
    #[test]
    fn both_screens_keep_the_same_slots_with_the_same_bits() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let n = 60;
        let lo = Vec3::zeros();
        let per = Periodic::from_domain(
            Aabb {
                lo,
                hi: Vec3::new(0.02, 0.02, 0.05),
            },
            [true, true, false],
        );
        let (mut pi, mut pj) = (vec![], vec![]);
        for i in 0..n as u32 {
            for j in i + 1..n as u32 {
                pi.push(i);
                pj.push(j);
            }
        }
        let hist0: Vec<Vec3> = (0..pi.len())
            .map(|s| Vec3::repeat(s as Real + 1.0))
            .collect();
        // Screen everything in batches, from an odd start and to an odd end, as the pass does.
        let screen_all = |r: &Reads, vector: bool| {
            let mut hist = hist0.clone();
            let (mut out, mut s, end) = (vec![], 3, pi.len() - 2);
            while s < end {
                let mut b = Batch::new(None);
                let s1 = if vector {
                    run::<true, true>(r, (s, end), (&mut hist, 0), &mut b)
                } else {
                    plain::<true, true>(r, (s, end), (&mut hist, 0), &mut b)
                };
                assert!(s1 > s);
                for q in 0..b.n {
                    let slot = b.slot[q] as usize;
                    assert_eq!((b.row[q], b.part[q]), (pi[slot], pj[slot]), "lane {q}");
                    let d: Vec<u64> = (0..3).map(|a| lanes::get(&b.d[a], q).to_bits()).collect();
                    out.push((b.slot[q], d, lanes::get(&b.dist2, q).to_bits()));
                }
                s = s1;
            }
            (out, hist)
        };
        for one_size in [false, true] {
            let x: Vec<Vec3> = (0..n)
                .map(|_| {
                    Vec3::new(
                        rng.random::<Real>() * 0.02,
                        rng.random::<Real>() * 0.02,
                        rng.random::<Real>() * 0.05,
                    )
                })
                .collect();
            let r0 = 0.0035;
            let radius: Vec<Real> = (0..n)
                .map(|_| match one_size {
                    true => r0,
                    false => 0.002 + 0.003 * rng.random::<Real>(),
                })
                .collect();
            let loaded = Reads {
                per: &per,
                x: &x,
                radius: &radius,
                rs: None,
                pi: &pi,
                pj: &pj,
            };
            let r = Reads {
                rs: one_size.then_some(r0 + r0),
                ..loaded
            };
            let (plain_out, plain_hist) = screen_all(&r, false);
            let (vec_out, vec_hist) = screen_all(&r, true);
            let kept = plain_out.len();
            assert!(
                kept > 50 && kept < pi.len() / 2,
                "{kept} of {} kept",
                pi.len()
            );
            assert_eq!(plain_out, vec_out);
            assert_eq!(plain_hist, vec_hist);
            if one_size {
                assert_eq!(
                    (plain_out.clone(), plain_hist.clone()),
                    screen_all(&loaded, true)
                );
            }
            // Kept slots keep their history, the others' is cleared, outside the range
            // untouched.
            let kept_slots: std::collections::HashSet<u32> =
                plain_out.iter().map(|k| k.0).collect();
            for (s, h) in plain_hist.iter().enumerate() {
                let stays = s < 3 || s >= pi.len() - 2 || kept_slots.contains(&(s as u32));
                assert_eq!(*h == hist0[s], stays, "slot {s}");
            }
        }
    }
}
