//! ORB keypoint detection on the pyramid: FAST, the per-level budget, the
//! Harris re-ranking and the intensity-centroid orientation
//! (`computeKeyPoints`, `HarrisResponses`, `ICAngles` in `orb.cpp`).
//!
//! # Algorithm
//! 1. **Budget** per level: with `f = (float)(1/scaleFactor)`,
//!    `q = n·(1 − f)/(1 − (float)fⁿˡᵉᵛᵉˡˢ)` in `f32`; levels `0..L−1` get
//!    `cvRound(q·fˡ)` (the product accumulated in `f32`), the last level the
//!    rest, clamped at 0. For the defaults: [109, 90, 75, 63, 52, 44, 36, 31].
//! 2. **FAST-9/16** with `fastThreshold` and non-maximum suppression on every
//!    level, minus the keypoints within `edgeThreshold` of the level edge
//!    (`runByImageBorder`), then `retainBest(2·budget)` on the FAST score
//!    (`retainBest(budget)` when ranking by FAST score).
//! 3. **Harris** (`HarrisResponses`, block 7, k = 0.04) on the unblurred
//!    level: over the 7×7 block around the keypoint, integer 3×3 Sobel
//!    `Ix, Iy`, integer sums `a = ΣIx²`, `b = ΣIy²`, `c = ΣIxIy`, then in `f32`
//!    `R = (a·b − c·c − k·(a + b)²)·s⁴` with `s = 1/(4·7·255)`;
//!    `retainBest(budget)` per level on `R`.
//! 4. **Orientation** (`ICAngles`): integer moments `m₁₀ = Σ u·I`,
//!    `m₀₁ = Σ v·I` over the disc of radius `patchSize/2` (rows bounded by the
//!    symmetric `umax` table), angle = `fastAtan2(m₀₁, m₁₀)` in degrees.
//! 5. Level coordinates are multiplied by the level scale (`f32`); size is
//!    `patchSize·scale`, octave the level, class_id −1.

use super::params::{OrbParams, ScoreType};
use super::pyramid::Level;
use crate::features::fast::detect_corners;
use crate::features::keypoint_filter::{retain_best, run_by_image_border, run_by_pixels_mask};
use crate::features::KeyPoint;
use crate::image::deriv::sobel_3x3;
use crate::image::fastmath::{cv_ceil, cv_floor, cv_round, cv_round_f64, fast_atan2};
use crate::image::{GrayImage, View};
use rayon::prelude::*;
#[cfg(feature = "profile")]
use std::sync::atomic::{AtomicU64, Ordering};
#[cfg(feature = "profile")]
use std::time::Instant;

/// `HARRIS_K`.
const HARRIS_K: f32 = 0.04;
/// The block size `computeKeyPoints` passes to `HarrisResponses`: a literal
/// 7 in `orb.cpp`. (OpenCV's constant `HARRIS_BLOCK_SIZE` is 9 and only
/// sizes the pyramid border, see `orb::HARRIS_BLOCK_SIZE`.)
const HARRIS_RESPONSE_BLOCK: usize = 7;

/// `nfeaturesPerLevel` of `computeKeyPoints`.
pub(crate) fn features_per_level(
    nfeatures: usize,
    scale_factor: f64,
    nlevels: usize,
) -> Vec<usize> {
    let factor = (1.0 / scale_factor) as f32;
    let mut per_scale =
        nfeatures as f32 * (1.0 - factor) / (1.0 - libm::pow(factor as f64, nlevels as f64) as f32);
    let mut out = Vec::with_capacity(nlevels);
    let mut sum = 0i64;
    for _ in 0..nlevels.saturating_sub(1) {
        let q = cv_round(per_scale).max(0) as i64;
        out.push(q as usize);
        sum += q;
        per_scale *= factor;
    }
    if nlevels > 0 {
        out.push((nfeatures as i64 - sum).max(0) as usize);
    }
    out
}

/// `umax`: for each row `v` of the orientation disc, the largest `|u|`.
pub(crate) fn umax_table(half_patch: usize) -> Vec<usize> {
    let hp = half_patch as f64;
    let mut umax = vec![0usize; half_patch + 2];
    let hpf = half_patch as f32;
    let vmax = cv_floor((hpf * 2f32.sqrt() / 2.0 + 1.0) as f64) as usize;
    let vmin = cv_ceil((hpf * 2f32.sqrt() / 2.0) as f64) as usize;
    for (v, u) in umax.iter_mut().enumerate().take(vmax + 1) {
        *u = cv_round_f64((hp * hp - (v * v) as f64).sqrt()) as usize;
    }
    // Make the table symmetric under swapping u and v.
    let mut v0 = 0;
    let mut v = half_patch;
    while v >= vmin && v > 0 {
        while umax[v0] == umax[v0 + 1] {
            v0 += 1;
        }
        umax[v] = v0;
        v0 += 1;
        v -= 1;
    }
    umax
}

/// Nanoseconds in FAST (with `runByImageBorder` and the first `retainBest`).
/// This and the next two counters are read by `profile` (feature `profile`
/// only); they live in the stage they time, which does not import `profile`.
#[cfg(feature = "profile")]
pub(crate) static FAST_NS: AtomicU64 = AtomicU64::new(0);
/// Nanoseconds in the Harris responses and the second `retainBest`.
#[cfg(feature = "profile")]
pub(crate) static HARRIS_NS: AtomicU64 = AtomicU64::new(0);
/// Nanoseconds in the intensity-centroid orientation.
#[cfg(feature = "profile")]
pub(crate) static ANGLE_NS: AtomicU64 = AtomicU64::new(0);

/// Adds the time since `t` to `counter`; returns now.
#[cfg(feature = "profile")]
fn lap(counter: &AtomicU64, t: Instant) -> Instant {
    let now = Instant::now();
    counter.fetch_add((now - t).as_nanos() as u64, Ordering::Relaxed);
    now
}

/// Keypoints of every level, in level order, with level coordinates
/// already scaled to the input image. With `masks` (one per level,
/// [`super::pyramid::build_masks`]), FAST's corners are filtered by their
/// level's mask (`FastFeatureDetector::detect(img, kps, mask)`: after its
/// non-maximum suppression, before the border filter and `retainBest`).
pub(crate) fn compute_keypoints(
    levels: &[Level],
    masks: Option<&[GrayImage]>,
    border: usize,
    p: &OrbParams,
) -> Vec<KeyPoint> {
    compute_keypoints_tapped::<false>(levels, masks, border, p).0
}

/// Each level's corners at two cuts, in level coordinates (feature
/// `stages`): FAST's after the border cut and the first `retainBest`
/// (FAST scores), and those the Harris `retainBest` keeps (Harris
/// responses).
pub(crate) type LevelCuts = Vec<Cuts>;

/// One level's two cuts (see [`LevelCuts`]).
pub(crate) type Cuts = (Vec<KeyPoint>, Vec<KeyPoint>);

/// [`compute_keypoints`], and with `TAP` each level's [`LevelCuts`]. The tap
/// is a compile-time constant: without it the copies are compiled out and
/// the cuts are an empty vector (no allocation).
pub(crate) fn compute_keypoints_tapped<const TAP: bool>(
    levels: &[Level],
    masks: Option<&[GrayImage]>,
    border: usize,
    p: &OrbParams,
) -> (Vec<KeyPoint>, LevelCuts) {
    let budget = features_per_level(p.nfeatures, p.scale_factor as f64, p.nlevels);
    let edge = p.edge_threshold.max(0) as usize;
    let harris = p.score_type == ScoreType::Harris;
    let half_patch = p.patch_size / 2;
    let umax = umax_table(half_patch);
    let disc = DiscWeights::new(&umax, half_patch);
    // Levels are independent: detected in parallel, concatenated in level
    // order, so the output does not depend on the thread count.
    let per_level: Vec<(Vec<KeyPoint>, Cuts)> = levels
        .par_iter()
        .enumerate()
        .map(|(l, level)| {
            let (w, h) = (level.width, level.height);
            let stride = level.padded.width();
            let data = level.padded.data();
            #[cfg(feature = "profile")]
            let t = Instant::now();
            let mut kps = fast_on_level(level, border, edge, p.fast_threshold);
            if let Some(m) = masks {
                run_by_pixels_mask(&mut kps, &m[l]);
            }
            run_by_image_border(&mut kps, w, h, edge);
            retain_best(&mut kps, if harris { 2 * budget[l] } else { budget[l] });
            #[cfg(feature = "profile")]
            let t = lap(&FAST_NS, t);
            let fast = if TAP { kps.clone() } else { Vec::new() };
            let size = p.patch_size as f32 * level.scale;
            for k in &mut kps {
                k.octave = l as i32;
                k.size = size;
            }
            if harris {
                harris_responses(&mut kps, data, border, stride);
                retain_best(&mut kps, budget[l]);
            }
            #[cfg(feature = "profile")]
            let t = lap(&HARRIS_NS, t);
            let kept = if TAP { kps.clone() } else { Vec::new() };
            orientations(
                &mut kps,
                data,
                border,
                stride,
                &umax,
                half_patch,
                disc.as_ref(),
            );
            for k in &mut kps {
                k.x *= level.scale;
                k.y *= level.scale;
            }
            #[cfg(feature = "profile")]
            lap(&ANGLE_NS, t);
            (kps, (fast, kept))
        })
        .collect();
    if TAP {
        let (kps, cuts): (Vec<_>, Vec<_>) = per_level.into_iter().unzip();
        (kps.into_iter().flatten().collect(), cuts)
    } else {
        let kps = per_level.into_iter().flat_map(|(k, _)| k).collect();
        (kps, Vec::new())
    }
}

/// The padded-buffer index of a keypoint given in level coordinates.
#[inline]
fn centre(k: &KeyPoint, border: usize, stride: usize) -> usize {
    let x = (cv_round(k.x) + border as i32) as usize;
    let y = (cv_round(k.y) + border as i32) as usize;
    y * stride + x
}

/// FAST corners of a level as keypoints in level coordinates, skipping the
/// work in the `edge` margin that `runByImageBorder` would discard anyway.
fn fast_on_level(level: &Level, border: usize, edge: usize, threshold: i32) -> Vec<KeyPoint> {
    let (w, h) = (level.width, level.height);
    if edge > 0 && (w <= 2 * edge || h <= 2 * edge) {
        return Vec::new();
    }
    let stride = level.padded.width();
    let view = View {
        data: level.padded.data(),
        origin: border * stride + border,
        stride,
        width: w,
        height: h,
    };
    let keep = if edge > 0 {
        (edge, w - edge, edge, h - edge)
    } else {
        (0, w, 0, h)
    };
    detect_corners(view, threshold, true, keep)
        .into_iter()
        .map(|c| KeyPoint {
            x: c.x as f32,
            y: c.y as f32,
            size: 7.0,
            angle: -1.0,
            response: c.score as f32,
            octave: 0,
            class_id: -1,
        })
        .collect()
}

/// `HarrisResponses` at buffer index `c` (block 7, `HARRIS_K`).
///
/// `Ix`, `Iy` are the unbordered integer 3×3 Sobel of [`sobel_3x3`] (OpenCV
/// computes them inline here, not with `cv::Sobel`, and every pixel read
/// lies inside the padded level, so no border mode is involved).
/// The Sobel sums are exact integers, so they are accumulated row by row
/// over fixed-width slices (no per-pixel index arithmetic); only the final
/// expression is in `f32`, in OpenCV's order.
pub(crate) fn harris_response(data: &[u8], c: usize, stride: usize) -> f32 {
    const B: usize = HARRIS_RESPONSE_BLOCK;
    let r = B / 2;
    let (mut a, mut b, mut cc) = (0i32, 0i32, 0i32);
    // Rows −r−1 ..= r+1 around the centre, columns −r−1 ..= r+1.
    let row = |dy: isize| -> [i32; B + 2] {
        let start = (c as isize + dy * stride as isize) as usize - r - 1;
        let mut out = [0i32; B + 2];
        for (o, &p) in out.iter_mut().zip(&data[start..start + B + 2]) {
            *o = p as i32;
        }
        out
    };
    let mut up = row(-(r as isize) - 1);
    let mut mid = row(-(r as isize));
    for dy in -(r as isize)..=r as isize {
        let dn = row(dy + 1);
        for j in 1..=B {
            let (ix, iy) = sobel_3x3(&up, &mid, &dn, j);
            a += ix * ix;
            b += iy * iy;
            cc += ix * iy;
        }
        up = mid;
        mid = dn;
    }
    harris_from_sums(a, b, cc)
}

/// `ICAngles` at buffer index `c`: the intensity-centroid angle in degrees.
pub(crate) fn ic_angle(data: &[u8], c: usize, stride: usize, umax: &[usize], half_k: usize) -> f32 {
    let hk = half_k as i32;
    let mut m10 = 0i32;
    let mut m01 = 0i32;
    // Exclusive ranges: `RangeInclusive` iterators do not vectorise.
    for (u, &p) in (-hk..hk + 1).zip(&data[c - half_k..c + half_k + 1]) {
        m10 += u * p as i32;
    }
    for v in 1..=half_k {
        let d = umax[v];
        let plus = &data[c + v * stride - d..c + v * stride + d + 1];
        let minus = &data[c - v * stride - d..c - v * stride + d + 1];
        let mut v_sum = 0i32;
        for ((u, &pp), &pm) in (-(d as i32)..d as i32 + 1).zip(plus).zip(minus) {
            let (pp, pm) = (pp as i32, pm as i32);
            v_sum += pp - pm;
            m10 += u * (pp + pm);
        }
        m01 += v as i32 * v_sum;
    }
    fast_atan2(m01 as f32, m10 as f32)
}

/// Harris responses of `kps` (level coordinates) on the padded level `data`:
/// [`harris_rows`], or [`harris_avx2`] on x86_64 with AVX2, where the
/// window fits, else [`harris_response`].
fn harris_responses(kps: &mut [KeyPoint], data: &[u8], border: usize, stride: usize) {
    #[cfg(target_arch = "x86_64")]
    if crate::image::simd::avx2() {
        #[target_feature(enable = "avx2")]
        fn avx2(kps: &mut [KeyPoint], data: &[u8], border: usize, stride: usize) {
            for k in kps {
                let c = centre(k, border, stride);
                k.response = harris_avx2(data, c, stride)
                    .unwrap_or_else(|| harris_response(data, c, stride));
            }
        }
        // SAFETY: `avx2()` checked that the CPU supports AVX2; the body is
        // integer arithmetic then the same scalar `f32` expression.
        return unsafe { avx2(kps, data, border, stride) };
    }
    harris_responses_body(kps, data, border, stride)
}

#[inline(always)]
fn harris_responses_body(kps: &mut [KeyPoint], data: &[u8], border: usize, stride: usize) {
    for k in kps {
        let c = centre(k, border, stride);
        k.response =
            harris_rows(data, c, stride).unwrap_or_else(|| harris_response(data, c, stride));
    }
}

/// Columns of [`harris_rows`]' window: the block's 7 Sobel columns and one
/// more lane (zeroed), so that a row is one 8-lane vector.
const HARRIS_LANES: usize = 8;

/// [`harris_response`] with each block row's 7 Sobel values computed side
/// by side in 8 lanes (the eighth zeroed) and summed per lane; the integer
/// sums are exact, so their order does not matter. `None` when the 10-pixel
/// rows it reads (one more pixel than the block needs) leave `data`.
#[inline(always)]
fn harris_rows(data: &[u8], c: usize, stride: usize) -> Option<f32> {
    const B: usize = HARRIS_RESPONSE_BLOCK;
    const W: usize = HARRIS_LANES + 2;
    let r = B / 2;
    let first = c.checked_sub((r + 1) * stride + r + 1)?;
    if first + (B + 1) * stride + W > data.len() {
        return None;
    }
    let row = |i: usize| -> [i32; W] {
        let s = &data[first + i * stride..first + i * stride + W];
        let mut out = [0i32; W];
        for (o, &p) in out.iter_mut().zip(s) {
            *o = p as i32;
        }
        out
    };
    let (mut a, mut b, mut cc) = (
        [0i32; HARRIS_LANES],
        [0i32; HARRIS_LANES],
        [0i32; HARRIS_LANES],
    );
    let mut up = row(0);
    let mut mid = row(1);
    for i in 2..B + 2 {
        let dn = row(i);
        for j in 0..HARRIS_LANES {
            let (ix, iy) = sobel_3x3(&up, &mid, &dn, j + 1);
            let live = i32::from(j < B);
            let (ix, iy) = (ix * live, iy * live);
            a[j] += ix * ix;
            b[j] += iy * iy;
            cc[j] += ix * iy;
        }
        up = mid;
        mid = dn;
    }
    let sum = |v: [i32; HARRIS_LANES]| v.iter().sum::<i32>();
    Some(harris_from_sums(sum(a), sum(b), sum(cc)))
}

/// [`harris_rows`] with SSE4.1/AVX2 integer vectors: each window row is read
/// at column offsets 0, 1 and 2 as 8 `i16` lanes, `Ix`, `Iy` (at most
/// 4·255 in magnitude) are formed lane-wise with the eighth lane zeroed, and
/// `pmaddwd` adds the products of lane pairs into `i32` (at most 2·1020²):
/// the same exact integer sums.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn harris_avx2(data: &[u8], c: usize, stride: usize) -> Option<f32> {
    use std::arch::x86_64::*;
    const B: usize = HARRIS_RESPONSE_BLOCK;
    let r = B / 2;
    let first = c.checked_sub((r + 1) * stride + r + 1)?;
    if first + (B + 1) * stride + HARRIS_LANES + 2 > data.len() {
        return None;
    }
    let p = data.as_ptr();
    // Row `i` of the window at column offsets 0, 1, 2, widened to i16.
    macro_rules! row {
        ($i:expr) => {{
            let at = first + $i * stride;
            // SAFETY: the last byte read, at + 2 + 7, is below
            // first + (B + 1)·stride + 10 ≤ data.len() (checked above).
            unsafe {
                [
                    _mm_cvtepu8_epi16(_mm_loadl_epi64(p.add(at) as *const __m128i)),
                    _mm_cvtepu8_epi16(_mm_loadl_epi64(p.add(at + 1) as *const __m128i)),
                    _mm_cvtepu8_epi16(_mm_loadl_epi64(p.add(at + 2) as *const __m128i)),
                ]
            }
        }};
    }
    let live = _mm_setr_epi16(-1, -1, -1, -1, -1, -1, -1, 0);
    let (mut a, mut b, mut cc) = (
        _mm_setzero_si128(),
        _mm_setzero_si128(),
        _mm_setzero_si128(),
    );
    let mut up = row!(0);
    let mut mid = row!(1);
    for i in 2..B + 2 {
        let dn = row!(i);
        // sobel_3x3 at column j + 1 of each lane j.
        let ix = _mm_add_epi16(
            _mm_add_epi16(
                _mm_slli_epi16::<1>(_mm_sub_epi16(mid[2], mid[0])),
                _mm_sub_epi16(up[2], up[0]),
            ),
            _mm_sub_epi16(dn[2], dn[0]),
        );
        let iy = _mm_add_epi16(
            _mm_add_epi16(
                _mm_slli_epi16::<1>(_mm_sub_epi16(dn[1], up[1])),
                _mm_sub_epi16(dn[0], up[0]),
            ),
            _mm_sub_epi16(dn[2], up[2]),
        );
        let (ix, iy) = (_mm_and_si128(ix, live), _mm_and_si128(iy, live));
        a = _mm_add_epi32(a, _mm_madd_epi16(ix, ix));
        b = _mm_add_epi32(b, _mm_madd_epi16(iy, iy));
        cc = _mm_add_epi32(cc, _mm_madd_epi16(ix, iy));
        up = mid;
        mid = dn;
    }
    let sum = |v: __m128i| {
        let mut lanes = [0i32; 4];
        // SAFETY: `lanes` is 16 bytes.
        unsafe { _mm_storeu_si128(lanes.as_mut_ptr() as *mut __m128i, v) };
        lanes.iter().sum::<i32>()
    };
    Some(harris_from_sums(sum(a), sum(b), sum(cc)))
}

/// The `f32` tail of `HarrisResponses` from the integer sums, in OpenCV's order.
#[inline(always)]
fn harris_from_sums(a: i32, b: i32, cc: i32) -> f32 {
    const B: usize = HARRIS_RESPONSE_BLOCK;
    let scale = 1.0f32 / ((1 << 2) as f32 * B as f32 * 255.0);
    let scale_sq_sq = scale * scale * scale * scale;
    let (fa, fb, fc) = (a as f32, b as f32, cc as f32);
    (fa * fb - fc * fc - HARRIS_K * (fa + fb) * (fa + fb)) * scale_sq_sq
}

/// Pixels of a disc row in [`DiscWeights`]: `2·half_patch + 1 ≤ 31` padded to 32.
const DISC_LANES: usize = 32;

/// The orientation disc as per-row weight vectors over a fixed window of
/// [`DISC_LANES`] pixels starting at `u = −half_patch`: `u` and `v` inside
/// the disc row (`|u| ≤ umax[v]`; the whole row for `v = 0`), 0 outside.
pub(crate) struct DiscWeights {
    half_k: usize,
    /// Weight of each window pixel in `m₁₀`, per row `v = 0..=half_k`.
    u: Vec<[i32; DISC_LANES]>,
    /// Weight of each window pixel in `m₀₁` (`v`, the row index), per row.
    v: Vec<[i32; DISC_LANES]>,
    /// `u` as bytes (|u| ≤ 15), for [`ic_angle_avx2`].
    #[cfg(target_arch = "x86_64")]
    u8s: Vec<[i8; DISC_LANES]>,
    /// `v` as bytes, for [`ic_angle_avx2`].
    #[cfg(target_arch = "x86_64")]
    v8s: Vec<[i8; DISC_LANES]>,
}

impl DiscWeights {
    /// The weights for `umax` ([`umax_table`]); `None` when a row is wider
    /// than the window (`patchSize > 31`).
    pub(crate) fn new(umax: &[usize], half_k: usize) -> Option<DiscWeights> {
        if 2 * half_k + 1 > DISC_LANES {
            return None;
        }
        let (mut u, mut v) = (Vec::new(), Vec::new());
        for (row, &reach) in umax.iter().enumerate().take(half_k + 1) {
            let d = if row == 0 { half_k } else { reach };
            let inside = |i: usize| i.abs_diff(half_k) <= d && i < 2 * half_k + 1;
            u.push(std::array::from_fn(|i| {
                if inside(i) {
                    i as i32 - half_k as i32
                } else {
                    0
                }
            }));
            v.push(std::array::from_fn(
                |i| if inside(i) { row as i32 } else { 0 },
            ));
        }
        #[cfg(target_arch = "x86_64")]
        let bytes = |w: &[[i32; DISC_LANES]]| -> Vec<[i8; DISC_LANES]> {
            w.iter().map(|r| r.map(|x| x as i8)).collect()
        };
        Some(DiscWeights {
            half_k,
            #[cfg(target_arch = "x86_64")]
            u8s: bytes(&u),
            #[cfg(target_arch = "x86_64")]
            v8s: bytes(&v),
            u,
            v,
        })
    }
}

/// [`ic_angle`] as weighted sums over fixed windows: per lane
/// `m₁₀ += u·(I₊ + I₋)` and `m₀₁ += v·(I₊ − I₋)` for the rows `±v`, then
/// the lanes are summed. The moments are exact integers, so the order of
/// the sums does not matter. `None` when a window leaves `data`.
#[inline(always)]
fn ic_angle_disc(data: &[u8], c: usize, stride: usize, w: &DiscWeights) -> Option<f32> {
    let hk = w.half_k;
    let top = c.checked_sub(hk * stride + hk)?;
    if c - hk + hk * stride + DISC_LANES > data.len() {
        return None;
    }
    let window = |at: usize| -> [i32; DISC_LANES] {
        let s = &data[at..at + DISC_LANES];
        let mut out = [0i32; DISC_LANES];
        for (o, &p) in out.iter_mut().zip(s) {
            *o = p as i32;
        }
        out
    };
    let mut m10 = [0i32; DISC_LANES];
    let mut m01 = [0i32; DISC_LANES];
    let mid = window(c - hk);
    for i in 0..DISC_LANES {
        m10[i] = w.u[0][i] * mid[i];
    }
    for v in 1..=hk {
        let plus = window(c - hk + v * stride);
        let minus = window(top + (hk - v) * stride);
        let (wu, wv) = (&w.u[v], &w.v[v]);
        for i in 0..DISC_LANES {
            m10[i] += wu[i] * (plus[i] + minus[i]);
            m01[i] += wv[i] * (plus[i] - minus[i]);
        }
    }
    let sum = |v: [i32; DISC_LANES]| v.iter().sum::<i32>();
    Some(fast_atan2(sum(m01) as f32, sum(m10) as f32))
}

/// [`ic_angle_disc`] with AVX2 byte multiply-adds: `pmaddubsw` multiplies
/// the 32 unsigned pixels of a row by its signed byte weights and adds lane
/// pairs into `i16` (at most 2·255·15, no saturation), `pmaddwd` by ones
/// widens them to `i32`: the same exact integer moments.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn ic_angle_avx2(data: &[u8], c: usize, stride: usize, w: &DiscWeights) -> Option<f32> {
    use std::arch::x86_64::*;
    let hk = w.half_k;
    let top = c.checked_sub(hk * stride + hk)?;
    if c - hk + hk * stride + DISC_LANES > data.len() {
        return None;
    }
    let p = data.as_ptr();
    // SAFETY (every load below): a window starts at `c − hk + v·stride` for
    // |v| ≤ hk, at least `top` ≥ 0, and ends by `c − hk + hk·stride + 32`,
    // within `data` (checked above); each weight row holds 32 bytes.
    let load = |at: usize| unsafe { _mm256_loadu_si256(p.add(at) as *const __m256i) };
    let weights =
        |r: &[i8; DISC_LANES]| unsafe { _mm256_loadu_si256(r.as_ptr() as *const __m256i) };
    let ones = _mm256_set1_epi16(1);
    let mid = load(c - hk);
    let mut m10 = _mm256_madd_epi16(_mm256_maddubs_epi16(mid, weights(&w.u8s[0])), ones);
    let mut m01 = _mm256_setzero_si256();
    for v in 1..=hk {
        let (plus, minus) = (load(c - hk + v * stride), load(top + (hk - v) * stride));
        let (wu, wv) = (weights(&w.u8s[v]), weights(&w.v8s[v]));
        let s = _mm256_add_epi16(
            _mm256_maddubs_epi16(plus, wu),
            _mm256_maddubs_epi16(minus, wu),
        );
        let d = _mm256_sub_epi16(
            _mm256_maddubs_epi16(plus, wv),
            _mm256_maddubs_epi16(minus, wv),
        );
        m10 = _mm256_add_epi32(m10, _mm256_madd_epi16(s, ones));
        m01 = _mm256_add_epi32(m01, _mm256_madd_epi16(d, ones));
    }
    let sum = |v: __m256i| {
        let mut lanes = [0i32; 8];
        // SAFETY: `lanes` is 32 bytes.
        unsafe { _mm256_storeu_si256(lanes.as_mut_ptr() as *mut __m256i, v) };
        lanes.iter().sum::<i32>()
    };
    Some(fast_atan2(sum(m01) as f32, sum(m10) as f32))
}

/// Sets the intensity-centroid angle of `kps` (level coordinates) on the
/// padded level `data`, with [`ic_angle_disc`] ([`ic_angle_avx2`] on x86_64
/// with AVX2) where `disc` exists and the window fits, else [`ic_angle`].
fn orientations(
    kps: &mut [KeyPoint],
    data: &[u8],
    border: usize,
    stride: usize,
    umax: &[usize],
    half_k: usize,
    disc: Option<&DiscWeights>,
) {
    #[cfg(target_arch = "x86_64")]
    if crate::image::simd::avx2() {
        #[target_feature(enable = "avx2")]
        fn avx2(
            kps: &mut [KeyPoint],
            data: &[u8],
            border: usize,
            stride: usize,
            umax: &[usize],
            half_k: usize,
            disc: Option<&DiscWeights>,
        ) {
            for k in kps {
                let c = centre(k, border, stride);
                k.angle = disc
                    .and_then(|d| ic_angle_avx2(data, c, stride, d))
                    .unwrap_or_else(|| ic_angle(data, c, stride, umax, half_k));
            }
        }
        // SAFETY: `avx2()` checked that the CPU supports AVX2; the body is
        // integer arithmetic then the same scalar `fast_atan2`.
        return unsafe { avx2(kps, data, border, stride, umax, half_k, disc) };
    }
    orientations_body(kps, data, border, stride, umax, half_k, disc)
}

#[inline(always)]
fn orientations_body(
    kps: &mut [KeyPoint],
    data: &[u8],
    border: usize,
    stride: usize,
    umax: &[usize],
    half_k: usize,
    disc: Option<&DiscWeights>,
) {
    for k in kps {
        let c = centre(k, border, stride);
        k.angle = disc
            .and_then(|d| ic_angle_disc(data, c, stride, d))
            .unwrap_or_else(|| ic_angle(data, c, stride, umax, half_k));
    }
}

/// Naive twins of the two measures above, index by index as OpenCV writes them.
#[cfg(test)]
mod naive {
    pub(super) fn harris(data: &[u8], c: usize, stride: usize) -> f32 {
        let s = stride as isize;
        let (mut a, mut b, mut cc) = (0i32, 0i32, 0i32);
        let base = c as isize - 3 * s - 3;
        for i in 0..7 {
            for j in 0..7 {
                let o = base + i * s + j;
                let p = |d: isize| data[(o + d) as usize] as i32;
                let ix = (p(1) - p(-1)) * 2 + (p(-s + 1) - p(-s - 1)) + (p(s + 1) - p(s - 1));
                let iy = (p(s) - p(-s)) * 2 + (p(s - 1) - p(-s - 1)) + (p(s + 1) - p(-s + 1));
                a += ix * ix;
                b += iy * iy;
                cc += ix * iy;
            }
        }
        let scale = 1.0f32 / (4.0 * 7.0 * 255.0);
        let (fa, fb, fc) = (a as f32, b as f32, cc as f32);
        (fa * fb - fc * fc - 0.04 * (fa + fb) * (fa + fb)) * (scale * scale * scale * scale)
    }

    pub(super) fn ic_angle(data: &[u8], c: usize, stride: usize, umax: &[usize], hk: isize) -> f32 {
        let px = |o: isize| data[(c as isize + o) as usize] as i32;
        let (mut m10, mut m01) = (0i32, 0i32);
        for u in -hk..=hk {
            m10 += u as i32 * px(u);
        }
        let s = stride as isize;
        for v in 1..=hk {
            let d = umax[v as usize] as isize;
            let mut v_sum = 0;
            for u in -d..=d {
                let (plus, minus) = (px(u + v * s), px(u - v * s));
                v_sum += plus - minus;
                m10 += u as i32 * (plus + minus);
            }
            m01 += v as i32 * v_sum;
        }
        crate::image::fastmath::fast_atan2(m01 as f32, m10 as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_budget_matches_opencv() {
        assert_eq!(
            features_per_level(500, 1.2f32 as f64, 8),
            vec![109, 90, 75, 63, 52, 44, 36, 31]
        );
        assert_eq!(features_per_level(0, 1.2f32 as f64, 3), vec![0, 0, 0]);
    }

    proptest::proptest! {
        #[test]
        fn measures_match_naive(seed in proptest::prelude::any::<u64>(), levels in 2u32..256) {
            let (w, h) = (40usize, 40usize);
            let mut s = seed;
            let data: Vec<u8> = (0..w * h).map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((s >> 40) as u32 % levels) as u8
            }).collect();
            let c = 20 * w + 20;
            let harris = naive::harris(&data, c, w).to_bits();
            proptest::prop_assert_eq!(harris_response(&data, c, w).to_bits(), harris);
            proptest::prop_assert_eq!(harris_rows(&data, c, w).map(f32::to_bits), Some(harris));
            let umax = umax_table(15);
            let angle = naive::ic_angle(&data, c, w, &umax, 15).to_bits();
            proptest::prop_assert_eq!(ic_angle(&data, c, w, &umax, 15).to_bits(), angle);
            let disc = DiscWeights::new(&umax, 15).unwrap();
            proptest::prop_assert_eq!(ic_angle_disc(&data, c, w, &disc).map(f32::to_bits), Some(angle));
        }

        /// The batch measures (the AVX2 build where the CPU has it, the
        /// windowed fast paths where they fit, the row loops near the end of
        /// the buffer where they do not) equal the naive twins at every
        /// position and patch size the buffer allows.
        #[test]
        fn batch_measures_match_naive(
            seed in proptest::prelude::any::<u64>(), half_k in 1usize..18,
            xs in proptest::collection::vec((0usize..60, 0usize..60), 1..12),
        ) {
            let (w, h) = (80usize, 80usize);
            let mut s = seed;
            let data: Vec<u8> = (0..w * h).map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (s >> 56) as u8
            }).collect();
            // Level coordinates on a buffer padded by `border` = 20, clamped
            // so that every read of the naive twins stays inside it: centres
            // near the right and bottom edges leave no room for the windows'
            // extra pixels, which sends them to the row loops.
            let border = 20;
            let hk = half_k.min(border - 1);
            let far = w - 1 - border - hk.max(4);
            let mut kps: Vec<KeyPoint> = xs.iter().map(|&(x, y)| KeyPoint {
                x: x.min(far) as f32, y: y.min(far) as f32, size: 31.0, angle: -1.0, response: 0.0,
                octave: 0, class_id: -1,
            }).collect();
            harris_responses(&mut kps, &data, border, w);
            let umax = umax_table(hk);
            orientations(&mut kps, &data, border, w, &umax, hk, DiscWeights::new(&umax, hk).as_ref());
            for k in &kps {
                let c = centre(k, border, w);
                proptest::prop_assert_eq!(k.response.to_bits(), naive::harris(&data, c, w).to_bits());
                proptest::prop_assert_eq!(k.angle.to_bits(), naive::ic_angle(&data, c, w, &umax, hk as isize).to_bits());
            }
        }
    }

    #[test]
    fn umax_is_a_symmetric_disc() {
        let u = umax_table(15);
        assert_eq!(
            &u[..16],
            &[15, 15, 15, 15, 14, 14, 14, 13, 13, 12, 11, 10, 9, 8, 6, 3]
        );
    }
}
