//! SIFT step 3: scale-space extrema of the DoG pyramid, each refined
//! ([`refine`](super::refine)) and given its orientations
//! ([`orientation`](super::orientation)).
//!
//! # Algorithm (`findScaleSpaceExtrema`, `sift.dispatch.cpp` / `sift.simd.hpp`)
//! 1. threshold `cvFloor(0.5·contrast_threshold/s·255)` (⌊1.7⌋ = 1 for the defaults);
//! 2. for DoG layers 1..s of every octave, rows and columns `[5, n − 5)`:
//!    a sample `v` with `|v| > threshold` that is ≥ (if positive) or ≤ (if
//!    negative) all 26 neighbours in its own and the two adjacent layers —
//!    non-strict comparisons, as in OpenCV — is a candidate;
//! 3. a candidate that survives refinement gets one keypoint per orientation
//!    peak, found on Gaussian image `G[o][layer]` at the refined sample with
//!    `scl = size/2/2ᵒ`, radius `cvRound(4.5·scl)`, `σ = 1.5·scl`.
//!
//! Keypoints come out in OpenCV's single-thread order: octave, layer, row,
//! column, peak. Bands of rows are scanned in parallel and concatenated in
//! that order, so the order does not depend on the thread count.
//!
//! The DoG images (`buildDoGPyramid`) are not built: a band computes its
//! DoG rows from the Gaussian rows into a three-row ring per layer as the
//! scan reaches them, which saves writing and re-reading five images per
//! octave; every DoG value is the same single subtraction.

use super::orientation::{
    orientation_histogram, peak_angles, OriScratch, SIFT_ORI_HIST_BINS, SIFT_ORI_RADIUS,
    SIFT_ORI_SIG_FCTR,
};
use super::refine::{adjust_local_extremum, RefineParams, Refined, Rejection, SIFT_IMG_BORDER};
use crate::features::KeyPoint;
use crate::image::fastmath::{cv_floor, cv_round};
use crate::image::float::FloatImage;
use rayon::prelude::*;

/// Nanoseconds spent in `orientation_histogram` and `peak_angles` by the
/// scan since the last reset, read by `profile` (feature `profile` only;
/// kept here, in the stage it times, which does not import `profile`).
#[cfg(feature = "profile")]
pub(crate) static ORIENTATION_NS: std::sync::atomic::AtomicU64 =
    std::sync::atomic::AtomicU64::new(0);

/// `cvFloor(0.5·contrast_threshold/n_layers·255·SIFT_FIXPT_SCALE)`.
pub(crate) fn dog_threshold(contrast_threshold: f64, n_layers: usize) -> f32 {
    cv_floor(0.5 * contrast_threshold / n_layers as f64 * 255.0) as f32
}

/// Is `v` at column `c` of the middle row of (`prev`, `cur`, `next`) rows
/// an extremum of its 3×3×3 neighbourhood (OpenCV's order of tests)?
#[inline]
fn is_extremum(v: f32, c: usize, cur: [&[f32]; 3], prev: [&[f32]; 3], next: [&[f32]; 3]) -> bool {
    let ring = |rows: [&[f32]; 3], f: fn(f32, f32) -> f32| -> f32 {
        f(
            f(
                f(rows[0][c - 1], rows[0][c]),
                f(rows[0][c + 1], rows[1][c - 1]),
            ),
            f(
                f(rows[1][c + 1], rows[2][c - 1]),
                f(rows[2][c], rows[2][c + 1]),
            ),
        )
    };
    if v > 0.0 {
        v >= ring(cur, f32::max)
            && v >= ring(prev, f32::max)
            && v >= ring(next, f32::max)
            && v >= prev[1][c].max(next[1][c])
    } else {
        v <= ring(cur, f32::min)
            && v <= ring(prev, f32::min)
            && v <= ring(next, f32::min)
            && v <= prev[1][c].min(next[1][c])
    }
}

/// `max` as `std::max` and SSE `maxps` compute it for non-NaN values
/// (cheaper than `f32::max`, whose NaN rule costs extra instructions).
#[inline(always)]
fn mx(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

/// `min` counterpart of [`mx`].
#[inline(always)]
fn mn(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}

/// Branch-free first stage of the extremum test for columns `c0..c0 + n`
/// (flag 1 or 0):
/// `|v| > threshold` and `v` ≥ (or ≤) its 8 neighbours in its own layer,
/// the first condition OpenCV's loop checks. Only flagged columns go on to
/// the full 26-neighbour test, so the outcome is that of [`is_extremum`].
#[inline(always)]
fn prefilter(cur: [&[f32]; 3], threshold: f32, c0: usize, flags: &mut [u8]) {
    let n = flags.len();
    let (a, b, c) = (
        &cur[0][c0 - 1..c0 + n + 1],
        &cur[1][c0 - 1..c0 + n + 1],
        &cur[2][c0 - 1..c0 + n + 1],
    );
    for (k, f) in flags.iter_mut().enumerate() {
        let v = b[k + 1];
        let hi = mx(
            mx(mx(a[k], a[k + 1]), mx(a[k + 2], b[k])),
            mx(mx(b[k + 2], c[k]), mx(c[k + 1], c[k + 2])),
        );
        let lo = mn(
            mn(mn(a[k], a[k + 1]), mn(a[k + 2], b[k])),
            mn(mn(b[k + 2], c[k]), mn(c[k + 1], c[k + 2])),
        );
        *f = u8::from((v > threshold && v >= hi) | (v < -threshold && v <= lo));
    }
}

/// The columns of `[SIFT_IMG_BORDER, end)` of the middle row of `cur` that
/// pass [`prefilter`], appended to `candidates` in column order. The whole
/// row is pre-tested in one loop (long enough to vectorise with a short
/// tail), then runs of eight columns without a candidate are skipped with
/// one test. `flags` is scratch space.
#[inline(always)]
fn row_candidates_body(
    cur: [&[f32]; 3],
    threshold: f32,
    end: usize,
    flags: &mut Vec<u8>,
    candidates: &mut Vec<usize>,
) {
    row_candidates_with(prefilter, cur, threshold, end, flags, candidates)
}

/// The signature of [`prefilter`] and of its NEON build.
type Prefilter = fn([&[f32]; 3], f32, usize, &mut [u8]);

/// [`row_candidates_body`] with the first stage `pre` (one of the builds
/// of [`prefilter`], which all give the same flags).
#[inline(always)]
fn row_candidates_with(
    pre: Prefilter,
    cur: [&[f32]; 3],
    threshold: f32,
    end: usize,
    flags: &mut Vec<u8>,
    candidates: &mut Vec<usize>,
) {
    let n = end - SIFT_IMG_BORDER;
    flags.resize(n, 0);
    pre(cur, threshold, SIFT_IMG_BORDER, &mut flags[..n]);
    for (q, word) in flags[..n].chunks(8).enumerate() {
        if let Ok(bytes) = <[u8; 8]>::try_from(word) {
            if u64::from_ne_bytes(bytes) == 0 {
                continue;
            }
        }
        let base = SIFT_IMG_BORDER + q * 8;
        candidates.extend((0..word.len()).filter(|&k| word[k] != 0).map(|k| base + k));
    }
}

/// [`row_candidates_body`] compiled for AVX2 (8 lanes).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn row_candidates_avx2(
    cur: [&[f32]; 3],
    threshold: f32,
    end: usize,
    flags: &mut Vec<u8>,
    candidates: &mut Vec<usize>,
) {
    row_candidates_body(cur, threshold, end, flags, candidates)
}

/// [`row_candidates_body`] compiled for AVX-512 (16 lanes).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn row_candidates_avx512(
    cur: [&[f32]; 3],
    threshold: f32,
    end: usize,
    flags: &mut Vec<u8>,
    candidates: &mut Vec<usize>,
) {
    row_candidates_body(cur, threshold, end, flags, candidates)
}

/// [`row_candidates_body`] on the widest vector unit available (only
/// comparisons and max/min of the same values: every build gives the same
/// candidates).
fn row_candidates(
    cur: [&[f32]; 3],
    threshold: f32,
    end: usize,
    flags: &mut Vec<u8>,
    candidates: &mut Vec<usize>,
) {
    #[cfg(target_arch = "x86_64")]
    if crate::image::simd::avx512() {
        // SAFETY: `avx512()` checked that the CPU supports AVX-512F.
        return unsafe { row_candidates_avx512(cur, threshold, end, flags, candidates) };
    }
    #[cfg(target_arch = "x86_64")]
    if crate::image::simd::avx2() {
        // SAFETY: `avx2()` checked that the CPU supports AVX2.
        return unsafe { row_candidates_avx2(cur, threshold, end, flags, candidates) };
    }
    #[cfg(target_arch = "aarch64")]
    if crate::image::simd::neon() {
        return row_candidates_with(neon::prefilter, cur, threshold, end, flags, candidates);
    }
    row_candidates_body(cur, threshold, end, flags, candidates)
}

/// NEON (`std::arch::aarch64`) build of [`prefilter`], the first stage of
/// the extremum scan.
///
/// # Why
/// `tools/arm_insn_count.py --profile --detectors sift` (docs/arm.md):
/// for aarch64 LLVM compiles the portable [`mx`]/[`mn`] selects as a
/// compare and a bit select each, 101 instructions per 8 columns, 9.7 % of
/// SIFT's count. Here `max` and `min` are single `fmax`/`fmin`, and each
/// column's 3×3 maximum is built from column maxima shared by neighbours:
/// the maximum over the three rows of each column, then over three
/// neighbouring columns (`ext` of consecutive vectors).
///
/// # Same flags
/// The centre `v` is included in the 3×3 maximum and minimum: for values
/// that are not NaN, `v ≥ max(v, m)` exactly when `v ≥ m`, and likewise for
/// the minimum, so the flags are those of [`prefilter`] (comparisons only:
/// no rounding; `±0` compare equal, whichever `fmax` returns). DoG values
/// are differences of finite Gaussian values, never NaN. The property test
/// `neon_prefilter_gives_the_portable_flags` compares the two;
/// `VPR_FORCE_SCALAR=1` runs the portable loop.
#[cfg(target_arch = "aarch64")]
mod neon {
    use std::arch::aarch64::*;

    /// Column-wise maximum and minimum over the three rows at `x..x + 4`.
    ///
    /// # Safety
    /// `x + 4` must not exceed the length of any of the three rows.
    #[inline(always)]
    unsafe fn columns(rows: [&[f32]; 3], x: usize) -> (float32x4_t, float32x4_t) {
        // SAFETY: the caller's contract covers the three loads.
        unsafe {
            let [a, b, c] = rows.map(|r| vld1q_f32(r.as_ptr().add(x)));
            (vmaxq_f32(vmaxq_f32(a, b), c), vminq_f32(vminq_f32(a, b), c))
        }
    }

    /// The flags of four columns whose column maxima and minima are `cur`,
    /// with `prev` (lane 3) and `next` (lane 0) the neighbouring blocks',
    /// for centre values `v`, as 0 or 1 per 32-bit lane.
    #[inline(always)]
    fn block(
        v: float32x4_t,
        (prev_hi, prev_lo): (float32x4_t, float32x4_t),
        (cur_hi, cur_lo): (float32x4_t, float32x4_t),
        (next_hi, next_lo): (float32x4_t, float32x4_t),
        thr: float32x4_t,
        neg_thr: float32x4_t,
    ) -> uint32x4_t {
        // SAFETY: NEON is in the aarch64 base architecture; no memory is
        // accessed.
        unsafe {
            let hi = vmaxq_f32(
                vmaxq_f32(vextq_f32::<3>(prev_hi, cur_hi), cur_hi),
                vextq_f32::<1>(cur_hi, next_hi),
            );
            let lo = vminq_f32(
                vminq_f32(vextq_f32::<3>(prev_lo, cur_lo), cur_lo),
                vextq_f32::<1>(cur_lo, next_lo),
            );
            let max = vandq_u32(vcgtq_f32(v, thr), vcgeq_f32(v, hi));
            let min = vandq_u32(vcltq_f32(v, neg_thr), vcleq_f32(v, lo));
            vandq_u32(vorrq_u32(max, min), vdupq_n_u32(1))
        }
    }

    /// [`super::prefilter`]: flags for columns `c0..c0 + flags.len()` of the
    /// middle row, which with the rows above and below must hold columns
    /// `c0 − 1..c0 + flags.len() + 1`.
    ///
    /// # Panics
    /// If `c0` is 0 or a row is shorter than `c0 + flags.len() + 1`.
    pub(super) fn prefilter(cur: [&[f32]; 3], threshold: f32, c0: usize, flags: &mut [u8]) {
        let n = flags.len();
        assert!(c0 >= 1 && cur.iter().all(|r| r.len() >= c0 + n + 1));
        let mut k = 0;
        // Blocks of 8 columns read the column maxima of 12 columns from
        // c0 + k on, and the one at c0 + k − 1: k + 12 ≤ n + 1.
        if n >= 11 {
            // SAFETY: NEON is in the aarch64 base architecture; every load
            // reads four values at x ≥ c0 − 1 ≥ 0 with x + 4 ≤ c0 + k + 12
            // ≤ c0 + n + 1, inside every row (asserted above); the stores
            // write 8 bytes at k with k + 8 ≤ n.
            unsafe {
                let (thr, neg_thr) = (vdupq_n_f32(threshold), vdupq_n_f32(-threshold));
                let (left_hi, left_lo) = columns(cur, c0 - 1);
                // Only lane 3 of the block before is read: column c0 − 1.
                let mut prev = (vdupq_laneq_f32::<0>(left_hi), vdupq_laneq_f32::<0>(left_lo));
                let mut now = columns(cur, c0);
                while k + 11 <= n {
                    let x = c0 + k;
                    let mid = columns(cur, x + 4);
                    let next = columns(cur, x + 8);
                    let v = [x, x + 4].map(|x| vld1q_f32(cur[1].as_ptr().add(x)));
                    let f0 = block(v[0], prev, now, mid, thr, neg_thr);
                    let f1 = block(v[1], now, mid, next, thr, neg_thr);
                    let bytes = vmovn_u16(vcombine_u16(vmovn_u32(f0), vmovn_u32(f1)));
                    vst1_u8(flags.as_mut_ptr().add(k), bytes);
                    (prev, now) = (mid, next);
                    k += 8;
                }
            }
        }
        super::prefilter(cur, threshold, c0 + k, &mut flags[k..]);
    }
}

/// Rows of one octave scanned by one parallel task.
const SCAN_BAND: usize = 32;

/// DoG row `y` of every layer, `gauss[l + 1] − gauss[l]` (`buildDoGPyramid`'s
/// `subtract`), into ring slot `y mod 3` of `ring` (`3 · layers · w` values,
/// slot-major then layer-major).
#[inline(always)]
fn fill_dog_row_body(gauss: &[FloatImage], y: usize, ring: &mut [f32]) {
    let (layers, w) = (gauss.len() - 1, gauss[0].width());
    let slot = &mut ring[(y % 3) * layers * w..(y % 3 + 1) * layers * w];
    for (l, dst) in slot.chunks_exact_mut(w).enumerate() {
        for ((d, &a), &b) in dst.iter_mut().zip(gauss[l + 1].row(y)).zip(gauss[l].row(y)) {
            *d = a - b;
        }
    }
}

/// [`fill_dog_row_body`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn fill_dog_row_avx2(gauss: &[FloatImage], y: usize, ring: &mut [f32]) {
    fill_dog_row_body(gauss, y, ring)
}

/// [`fill_dog_row_body`] compiled for AVX-512.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn fill_dog_row_avx512(gauss: &[FloatImage], y: usize, ring: &mut [f32]) {
    fill_dog_row_body(gauss, y, ring)
}

/// [`fill_dog_row_body`] on the widest vector unit available (one exact
/// subtraction per value: every build gives the same bits).
fn fill_dog_row(gauss: &[FloatImage], y: usize, ring: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if crate::image::simd::avx512() {
        // SAFETY: `avx512()` checked that the CPU supports AVX-512F.
        return unsafe { fill_dog_row_avx512(gauss, y, ring) };
    }
    #[cfg(target_arch = "x86_64")]
    if crate::image::simd::avx2() {
        // SAFETY: `avx2()` checked that the CPU supports AVX2.
        return unsafe { fill_dog_row_avx2(gauss, y, ring) };
    }
    fill_dog_row_body(gauss, y, ring)
}

/// All keypoints of the pyramid, unsorted, in OpenCV's single-thread order.
///
/// `gpyr` has `n_layers + 3` images per octave. The DoG layers are never
/// stored whole: each task scans a band of rows of one octave with a ring
/// of three DoG rows per layer, computed from the Gaussian rows as the scan
/// reaches them (the same subtraction, so the same values), and refinement
/// reads DoG samples as differences of Gaussian samples.
pub(crate) fn find_scale_space_extrema(
    gpyr: &[FloatImage],
    p: &RefineParams,
    contrast_threshold: f64,
) -> Vec<KeyPoint> {
    find_scale_space_extrema_tapped::<false>(gpyr, p, contrast_threshold).0
}

/// A 26-neighbour extremum and what became of it (feature `stages`).
#[cfg_attr(not(feature = "stages"), allow(dead_code))]
#[derive(Clone, Debug)]
pub(crate) struct Extremum {
    /// Octave index in the pyramid (0 is the doubled image).
    pub octave: usize,
    /// DoG layer, 1..=s.
    pub layer: usize,
    /// Row in the octave.
    pub r: usize,
    /// Column in the octave.
    pub c: usize,
    /// The refined extremum and its smoothed orientation histogram, or why
    /// refinement rejected it.
    pub outcome: Result<(Refined, [f32; SIFT_ORI_HIST_BINS]), Rejection>,
}

/// [`find_scale_space_extrema`], and with `TAP` every 26-neighbour
/// extremum in scan order. The tap is a compile-time constant: without it
/// nothing is recorded and the list is an empty vector (no allocation).
pub(crate) fn find_scale_space_extrema_tapped<const TAP: bool>(
    gpyr: &[FloatImage],
    p: &RefineParams,
    contrast_threshold: f64,
) -> (Vec<KeyPoint>, Vec<Extremum>) {
    let n = p.n_layers;
    let per = n + 3;
    let threshold = dog_threshold(contrast_threshold, n);
    let b = SIFT_IMG_BORDER;
    let mut tasks = Vec::new();
    for (o, gauss) in gpyr.chunks_exact(per).enumerate() {
        let (w, h) = (gauss[0].width(), gauss[0].height());
        if w > 2 * b && h > 2 * b {
            let end = h - b;
            tasks.extend(
                (b..end)
                    .step_by(SCAN_BAND)
                    .map(|r0| (o, r0, (r0 + SCAN_BAND).min(end))),
            );
        }
    }
    let found: Vec<(Vec<Vec<KeyPoint>>, Vec<Extremum>)> = tasks
        .par_iter()
        .map_init(
            || (OriScratch::default(), Vec::new()),
            |(scratch, ring), &(o, r0, r1)| {
                let gauss = &gpyr[o * per..(o + 1) * per];
                let mut tap = Vec::new();
                let kps = scan_band::<TAP>(gauss, o, r0..r1, threshold, p, ring, scratch, &mut tap);
                (kps, tap)
            },
        )
        .collect();
    // Octave, then layer, then row: bands of an octave are consecutive.
    let mut out = Vec::new();
    let mut t = 0;
    while t < tasks.len() {
        let end = t + tasks[t..].iter().take_while(|x| x.0 == tasks[t].0).count();
        for layer in 0..n {
            for f in &found[t..end] {
                out.extend_from_slice(&f.0[layer]);
            }
        }
        t = end;
    }
    let mut extrema = Vec::new();
    if TAP {
        for (_, tap) in found {
            extrema.extend(tap);
        }
    }
    (out, extrema)
}

/// Keypoints of DoG layers 1..=n in rows `rows` of one octave, one list
/// per layer, each in row and column order; with `TAP`, every extremum is
/// also pushed on `tap`.
#[allow(clippy::too_many_arguments)]
fn scan_band<const TAP: bool>(
    gauss: &[FloatImage],
    o: usize,
    rows: std::ops::Range<usize>,
    threshold: f32,
    p: &RefineParams,
    ring: &mut Vec<f32>,
    scratch: &mut OriScratch,
    tap: &mut Vec<Extremum>,
) -> Vec<Vec<KeyPoint>> {
    let n = p.n_layers;
    let (w, layers) = (gauss[0].width(), gauss.len() - 1);
    ring.resize(3 * layers * w, 0.0);
    fill_dog_row(gauss, rows.start - 1, ring);
    fill_dog_row(gauss, rows.start, ring);
    let mut out = vec![Vec::new(); n];
    let (mut flags, mut candidates) = (Vec::new(), Vec::new());
    let end = w - SIFT_IMG_BORDER;
    for r in rows {
        fill_dog_row(gauss, r + 1, ring);
        let ring: &[f32] = ring;
        let rows3 = |l: usize| {
            let row = |y: usize| &ring[((y % 3) * layers + l) * w..((y % 3) * layers + l + 1) * w];
            [row(r - 1), row(r), row(r + 1)]
        };
        for (i, out) in (1..=n).zip(out.iter_mut()) {
            let (cur, pv, nx) = (rows3(i), rows3(i - 1), rows3(i + 1));
            candidates.clear();
            row_candidates(cur, threshold, end, &mut flags, &mut candidates);
            for &c in &candidates {
                let v = cur[1][c];
                if !is_extremum(v, c, cur, pv, nx) {
                    continue;
                }
                let refined = match adjust_local_extremum(gauss, o, i, r, c, p) {
                    Ok(refined) => refined,
                    Err(why) => {
                        if TAP {
                            tap.push(Extremum {
                                octave: o,
                                layer: i,
                                r,
                                c,
                                outcome: Err(why),
                            });
                        }
                        continue;
                    }
                };
                let scl_octv = refined.kpt.size * 0.5 / (1u32 << o) as f32;
                #[cfg(feature = "profile")]
                let t = std::time::Instant::now();
                let (hist, omax) = orientation_histogram(
                    &gauss[refined.layer],
                    refined.c,
                    refined.r,
                    cv_round(SIFT_ORI_RADIUS * scl_octv),
                    SIFT_ORI_SIG_FCTR * scl_octv,
                    scratch,
                );
                let angles = peak_angles(&hist, omax);
                if TAP {
                    tap.push(Extremum {
                        octave: o,
                        layer: i,
                        r,
                        c,
                        outcome: Ok((refined, hist)),
                    });
                }
                #[cfg(feature = "profile")]
                ORIENTATION_NS.fetch_add(
                    t.elapsed().as_nanos() as u64,
                    std::sync::atomic::Ordering::Relaxed,
                );
                for angle in angles {
                    out.push(KeyPoint {
                        angle,
                        ..refined.kpt
                    });
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_threshold_is_one() {
        assert_eq!(dog_threshold(0.04, 3), 1.0);
    }

    /// Naive twin of the neighbourhood test: all 26 neighbours, non-strict.
    fn naive(v: f32, c: usize, cur: [&[f32]; 3], prev: [&[f32]; 3], next: [&[f32]; 3]) -> bool {
        let mut all = Vec::new();
        for rows in [cur, prev, next] {
            for row in rows {
                all.extend_from_slice(&row[c - 1..=c + 1]);
            }
        }
        // Drop the centre sample itself (cur[1][c], the 5th value).
        all.remove(4);
        if v > 0.0 {
            all.iter().all(|&u| v >= u)
        } else {
            all.iter().all(|&u| v <= u)
        }
    }

    proptest::proptest! {
        #[test]
        fn prefilter_keeps_every_extremum(vals in proptest::collection::vec(-3i32..4, 3 * 12)) {
            let f: Vec<f32> = vals.iter().map(|&v| v as f32).collect();
            let cur = [&f[0..12], &f[12..24], &f[24..36]];
            let mut flags = [0u8; 10];
            prefilter(cur, 1.0, 1, &mut flags);
            for (k, &flag) in flags.iter().enumerate() {
                let c = k + 1;
                let v = cur[1][c];
                let own = naive(v, c, cur, cur, cur) && v.abs() > 1.0;
                proptest::prop_assert_eq!(flag == 1, own);
            }
        }

        /// Every build of the row scan finds exactly the columns the
        /// per-column test accepts (rows long enough for full and partial
        /// blocks).
        #[test]
        fn row_candidates_builds_match_naive(w in 12usize..200, seed in 0u64..1000) {
            let mut st = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
            let f: Vec<f32> = (0..3 * w)
                .map(|_| {
                    st = st.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    ((st >> 33) % 9) as f32 - 4.0
                })
                .collect();
            let cur = [&f[..w], &f[w..2 * w], &f[2 * w..]];
            let end = w - SIFT_IMG_BORDER;
            let expect: Vec<usize> = (SIFT_IMG_BORDER..end)
                .filter(|&c| naive(cur[1][c], c, cur, cur, cur) && cur[1][c].abs() > 1.0)
                .collect();
            let mut got = Vec::new();
            row_candidates_body(cur, 1.0, end, &mut Vec::new(), &mut got);
            proptest::prop_assert_eq!(&got, &expect);
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx2") {
                    got.clear();
                    // SAFETY: AVX2 was detected just above.
                    unsafe { row_candidates_avx2(cur, 1.0, end, &mut Vec::new(), &mut got) };
                    proptest::prop_assert_eq!(&got, &expect);
                }
                if std::arch::is_x86_feature_detected!("avx512f") {
                    got.clear();
                    // SAFETY: AVX-512F was detected just above.
                    unsafe { row_candidates_avx512(cur, 1.0, end, &mut Vec::new(), &mut got) };
                    proptest::prop_assert_eq!(&got, &expect);
                }
            }
            #[cfg(target_arch = "aarch64")]
            {
                got.clear();
                row_candidates_with(super::neon::prefilter, cur, 1.0, end, &mut Vec::new(), &mut got);
                proptest::prop_assert_eq!(&got, &expect);
            }
        }

        /// The NEON build of the first stage gives the portable flags on
        /// rows of any length and offset, with ties, both signed zeros and
        /// values on either side of the threshold.
        #[cfg(target_arch = "aarch64")]
        #[test]
        fn neon_prefilter_gives_the_portable_flags(
            vals in proptest::collection::vec((0usize..6, -3f32..3.0), 3 * 64),
            n in 0usize..60,
            c0 in 1usize..4,
        ) {
            let pick = [0.0, -0.0, 1.0, -1.0, 2.0];
            let f: Vec<f32> = vals.iter().map(|&(k, x)| if k < 5 { pick[k] } else { x }).collect();
            let cur = [&f[..64], &f[64..128], &f[128..]];
            let (mut want, mut got) = (vec![7u8; n], vec![7u8; n]);
            prefilter(cur, 1.0, c0, &mut want);
            super::neon::prefilter(cur, 1.0, c0, &mut got);
            proptest::prop_assert_eq!(got, want);
        }

        #[test]
        fn extremum_test_matches_naive(vals in proptest::collection::vec(-3i32..4, 27)) {
            let f: Vec<f32> = vals.iter().map(|&v| v as f32).collect();
            let r = |k: usize| &f[k * 3..k * 3 + 3];
            let cur = [r(0), r(1), r(2)];
            let prev = [r(3), r(4), r(5)];
            let next = [r(6), r(7), r(8)];
            let v = cur[1][1];
            proptest::prop_assume!(v != 0.0);
            proptest::prop_assert_eq!(is_extremum(v, 1, cur, prev, next), naive(v, 1, cur, prev, next));
        }
    }
}
