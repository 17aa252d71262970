//! The rBRIEF descriptor: OpenCV's blurred pyramid and rotated binary tests
//! (`computeOrbDescriptors`, `initializeOrbPattern`, `makeRandomPattern`
//! in `orb.cpp`).
//!
//! # Algorithm
//! 1. Every level is blurred with a 7×7 Gaussian, σ = 2, `BORDER_REFLECT_101`.
//!    The level is a region of the padded buffer, so OpenCV runs the float
//!    separable path (not the fixed-point one) and reads the real padding
//!    around the level; the padding itself stays unblurred
//!    (see [`crate::image::filter`]).
//! 2. For a keypoint at level `l` the centre is
//!    `(cvRound(x·(1/scale)), cvRound(y·(1/scale)))` in `f32`, the angle
//!    `θ = angle·(float)(π/180)`, `a = (float)cos θ`, `b = (float)sin θ`.
//! 3. A pattern point `(x, y)` is sampled at
//!    `(cvRound(x·a − y·b), cvRound(x·b + y·a))` from the centre.
//! 4. `WTA_K = 2`: bit `i` of byte `j` is `I(p₂ₖ) < I(p₂ₖ₊₁)` with
//!    `k = 8j + i`, least significant bit first. `WTA_K = 3, 4`: each 2-bit
//!    field is the index of the brightest of 3 or 4 points (OpenCV's
//!    comparison order and tie rules).
//!
//! The pattern is OpenCV's learned table for `patchSize = 31`
//! ([`super::pattern`]); other patch sizes use OpenCV's random pattern
//! (`cv::RNG(0x34985739)`), and `WTA_K > 2` OpenCV's tuples drawn with
//! `cv::RNG(0x12345678)` from those 512 points.

use super::pattern::BIT_PATTERN_31;
use super::pyramid::Level;
use crate::features::KeyPoint;
use crate::image::fastmath::{cv_round, round_small_to_i32};
use crate::image::filter::sep_filter_symm_u8_runs_in_place;
use crate::image::kernel::gaussian_kernel_f32;
use crate::image::GrayImage;
use crate::image::Rect;
use rayon::prelude::*;

/// Bytes of an ORB descriptor (`kBytes`).
pub(crate) const DESCRIPTOR_BYTES: usize = 32;
/// Points in the base pattern (`npoints`).
const PATTERN_POINTS: usize = 512;
/// Side of the blur kernel (`Size(7, 7)` in `detectAndCompute`).
const BLUR_KSIZE: usize = 7;
/// σ of the blur (`GaussianBlur(…, 2, 2, …)`).
const BLUR_SIGMA: f64 = 2.0;
/// `cv::RNG` multiplier (`CV_RNG_COEFF`).
const CV_RNG_COEFF: u64 = 4_164_903_690;
/// Seed of `makeRandomPattern`.
const RANDOM_PATTERN_SEED: u64 = 0x3498_5739;
/// Seed of `initializeOrbPattern`.
const TUPLE_PATTERN_SEED: u64 = 0x1234_5678;

/// OpenCV's `cv::RNG` (multiply-with-carry), as far as ORB uses it.
struct CvRng(u64);

impl CvRng {
    fn new(seed: u64) -> CvRng {
        CvRng(if seed == 0 { 0xffff_ffff } else { seed })
    }

    /// `RNG::next()`.
    fn next(&mut self) -> u32 {
        self.0 = (self.0 as u32 as u64) * CV_RNG_COEFF + (self.0 >> 32);
        self.0 as u32
    }

    /// `RNG::uniform(int a, int b)`: `a + next() % (b − a)` in unsigned arithmetic.
    fn uniform(&mut self, a: i32, b: i32) -> i32 {
        if a == b {
            return a;
        }
        (self.next() % (b.wrapping_sub(a) as u32)).wrapping_add(a as u32) as i32
    }
}

/// The sampling points in OpenCV's order for `patch_size` and `wta_k`.
pub(crate) fn pattern(patch_size: usize, wta_k: usize) -> Vec<(i32, i32)> {
    let base: Vec<(i32, i32)> = if patch_size == 31 {
        BIT_PATTERN_31
            .iter()
            .map(|p| (p[0] as i32, p[1] as i32))
            .collect()
    } else {
        let mut rng = CvRng::new(RANDOM_PATTERN_SEED);
        let h = (patch_size / 2) as i32;
        (0..PATTERN_POINTS)
            .map(|_| {
                let x = rng.uniform(-h, h + 1);
                let y = rng.uniform(-h, h + 1);
                (x, y)
            })
            .collect()
    };
    if wta_k == 2 {
        return base;
    }
    let ntuples = DESCRIPTOR_BYTES * 4;
    let mut rng = CvRng::new(TUPLE_PATTERN_SEED);
    let mut out = Vec::with_capacity(ntuples * wta_k);
    for _ in 0..ntuples {
        let start = out.len();
        for _ in 0..wta_k {
            loop {
                let idx = rng.uniform(0, PATTERN_POINTS as i32) as usize;
                let pt = base[idx];
                if !out[start..].contains(&pt) {
                    out.push(pt);
                    break;
                }
            }
        }
    }
    out
}

/// Side of the square tiles in which levels are blurred only where a
/// descriptor will read.
const BLUR_TILE: usize = 32;

/// Blurs, in place, the parts of every level interior that the descriptors
/// of `keypoints` read, leaving the padding unblurred, as OpenCV's in-place
/// `GaussianBlur` of the level ROI leaves it.
///
/// OpenCV blurs whole levels; blurring is a pointwise function of the
/// unblurred pixels, so blurring only the tiles (of [`BLUR_TILE`] pixels)
/// within `reach` of a keypoint centre gives the same bytes wherever a
/// descriptor samples. Each run of adjacent tiles in a tile row is blurred
/// as that region of the padded level, read with its real surroundings,
/// in one in-place pass per level
/// ([`sep_filter_symm_u8_runs_in_place`]: every source row filtered once,
/// no per-region buffers or copies).
pub(crate) fn blur_levels(
    levels: &mut [Level],
    border: usize,
    keypoints: &[KeyPoint],
    reach: usize,
) {
    let k = gaussian_kernel_f32(BLUR_KSIZE, BLUR_SIGMA).expect("σ > 0 kernel always exists");
    // Levels are blurred in parallel; each level's bytes depend on that
    // level alone.
    levels.par_iter_mut().enumerate().for_each(|(l, lv)| {
        let (tw, th) = (lv.width.div_ceil(BLUR_TILE), lv.height.div_ceil(BLUR_TILE));
        let mut marked = vec![false; tw * th];
        let inv = 1.0f32 / lv.scale;
        for kp in keypoints.iter().filter(|k| k.octave as usize == l) {
            let cx = cv_round(kp.x * inv) as isize;
            let cy = cv_round(kp.y * inv) as isize;
            let r = reach as isize;
            let clip = |v: isize, n: usize| v.clamp(0, n as isize - 1) as usize / BLUR_TILE;
            for ty in clip(cy - r, lv.height)..=clip(cy + r, lv.height) {
                for tx in clip(cx - r, lv.width)..=clip(cx + r, lv.width) {
                    marked[ty * tw + tx] = true;
                }
            }
        }
        // Each tile row is a band; its runs of adjacent marked tiles are
        // blurred from the unblurred level in one in-place pass.
        let runs: Vec<Vec<std::ops::Range<usize>>> = (0..th)
            .map(|ty| {
                let row = &marked[ty * tw..(ty + 1) * tw];
                let mut rs = Vec::new();
                let mut tx = 0;
                while tx < tw {
                    if !row[tx] {
                        tx += 1;
                        continue;
                    }
                    let start = tx;
                    while tx < tw && row[tx] {
                        tx += 1;
                    }
                    rs.push(start * BLUR_TILE..(tx * BLUR_TILE).min(lv.width));
                }
                rs
            })
            .collect();
        let roi = Rect {
            x: border,
            y: border,
            width: lv.width,
            height: lv.height,
        };
        sep_filter_symm_u8_runs_in_place(&mut lv.padded, roi, BLUR_TILE, &runs, &k);
    });
}

/// The largest distance, in whole pixels along either axis, at which
/// [`describe`] samples from the keypoint centre: every rotated point
/// `(x·a − y·b, x·b + y·a)` has coordinates of magnitude at most `|(x, y)|`,
/// rounded up, plus one for `cvRound`.
pub(crate) fn pattern_reach(points: &[(i32, i32)]) -> usize {
    points
        .iter()
        .map(|&(x, y)| ((x * x + y * y) as f64).sqrt().ceil() as usize + 1)
        .max()
        .unwrap_or(0)
}

/// The sampling points as separate `f32` coordinate arrays, the form the
/// rotation loop of [`describe`] vectorises on.
#[derive(Clone, Debug)]
pub(crate) struct PatternF32 {
    xs: Vec<f32>,
    ys: Vec<f32>,
    /// [`pattern_reach`] of the points (the AVX2 gathers' bound).
    #[cfg(target_arch = "x86_64")]
    reach: usize,
    /// For the AVX2 build with `WTA_K = 2` (512 points): per descriptor
    /// byte, the x of its 8 first points of the pairs, then of its 8
    /// second points (`2k`, then `2k + 1`, for `k = 8j..8j + 8`); empty
    /// for other patterns.
    #[cfg(target_arch = "x86_64")]
    pair_xs: Vec<f32>,
    /// The y of the same points, in the same order as `pair_xs`.
    #[cfg(target_arch = "x86_64")]
    pair_ys: Vec<f32>,
}

impl PatternF32 {
    /// Converts integer pattern points (at most [`PATTERN_POINTS`]).
    pub(crate) fn new(points: &[(i32, i32)]) -> PatternF32 {
        assert!(points.len() <= PATTERN_POINTS);
        #[cfg(target_arch = "x86_64")]
        let (pair_xs, pair_ys) = if points.len() == PATTERN_POINTS {
            let order: Vec<usize> = (0..DESCRIPTOR_BYTES)
                .flat_map(|j| {
                    (0..2).flat_map(move |second| (0..8).map(move |i| 16 * j + 2 * i + second))
                })
                .collect();
            (
                order.iter().map(|&i| points[i].0 as f32).collect(),
                order.iter().map(|&i| points[i].1 as f32).collect(),
            )
        } else {
            (Vec::new(), Vec::new())
        };
        PatternF32 {
            xs: points.iter().map(|p| p.0 as f32).collect(),
            ys: points.iter().map(|p| p.1 as f32).collect(),
            #[cfg(target_arch = "x86_64")]
            reach: pattern_reach(points),
            #[cfg(target_arch = "x86_64")]
            pair_xs,
            #[cfg(target_arch = "x86_64")]
            pair_ys,
        }
    }
}

/// `(a, b) = ((float)cos θ, (float)sin θ)` of a keypoint angle in degrees.
#[inline]
pub(crate) fn rotation(angle_degrees: f32) -> (f32, f32) {
    let angle = angle_degrees * (std::f64::consts::PI / 180.0) as f32;
    (
        libm::cos(angle as f64) as f32,
        libm::sin(angle as f64) as f32,
    )
}

/// The offset, in level pixels, at which pattern point (`x`, `y`) is read
/// under rotation (`a`, `b`): `(cvRound(x·a − y·b), cvRound(x·b + y·a))`.
#[inline(always)]
pub(crate) fn rotate(x: f32, y: f32, a: f32, b: f32) -> (i32, i32) {
    (
        round_small_to_i32(x * a - y * b),
        round_small_to_i32(x * b + y * a),
    )
}

/// `computeOrbDescriptors` for one keypoint: writes `DESCRIPTOR_BYTES` bytes.
///
/// First every pattern point is rotated and rounded (`cvRound(x·a − y·b)`,
/// `cvRound(x·b + y·a)`, the products and the difference in `f32`, as the
/// `GET_VALUE` macro) into a buffer offset, in one vectorisable loop; then
/// the intensities are gathered and compared. On x86_64 with AVX2 the same
/// body is compiled for 8 lanes (`f32` products and differences without
/// FMA, integer offsets: the same bits).
pub(crate) fn describe(
    img: &GrayImage,
    border: usize,
    scale: f32,
    kp: &KeyPoint,
    pattern: &PatternF32,
    wta_k: usize,
    out: &mut [u8],
) {
    #[cfg(target_arch = "x86_64")]
    if crate::image::simd::avx2() {
        // SAFETY: `avx2()` checked that the CPU supports AVX2.
        return unsafe { describe_avx2(img, border, scale, kp, pattern, wta_k, out) };
    }
    describe_body(img, border, scale, kp, pattern, wta_k, out)
}

/// [`describe_body`] compiled for AVX2 (no FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn describe_avx2(
    img: &GrayImage,
    border: usize,
    scale: f32,
    kp: &KeyPoint,
    pattern: &PatternF32,
    wta_k: usize,
    out: &mut [u8],
) {
    if wta_k != 2 || pattern.pair_xs.is_empty() || !pairs_avx2(img, border, scale, kp, pattern, out)
    {
        describe_body(img, border, scale, kp, pattern, wta_k, out)
    }
}

/// `WTA_K = 2` with AVX2 gathers: per descriptor byte, the 8 first and the
/// 8 second points of its pairs are rotated and rounded in two 8-lane
/// vectors (the same `f32` products, difference or sum, and magic-number
/// rounding as [`rotate`], no FMA), their pixels gathered, and bit `i` is
/// lane `i` of `first < second`. Returns `false`, writing nothing, when a
/// 4-byte gather could leave the image (then [`describe_body`] runs).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn pairs_avx2(
    img: &GrayImage,
    border: usize,
    scale: f32,
    kp: &KeyPoint,
    pattern: &PatternF32,
    out: &mut [u8],
) -> bool {
    use std::arch::x86_64::*;
    let inv = 1.0f32 / scale;
    let (a, b) = rotation(kp.angle);
    let stride = img.width() as i64;
    let cx = cv_round(kp.x * inv) as i64 + border as i64;
    let cy = cv_round(kp.y * inv) as i64 + border as i64;
    let centre = cy * stride + cx;
    // Every rotated point lies within `reach` of the centre on both axes,
    // and a gather reads 4 bytes from its offset.
    let span = pattern.reach as i64 * (stride + 1);
    let data = img.data();
    if centre - span < 0 || centre + span + 4 > data.len() as i64 || centre > i32::MAX as i64 {
        return false;
    }
    let (va, vb) = (_mm256_set1_ps(a), _mm256_set1_ps(b));
    let magic = _mm256_set1_ps(12_582_912.0);
    let low = _mm256_set1_epi32(0x007F_FFFF);
    let bias = _mm256_set1_epi32(0x0040_0000);
    let vstride = _mm256_set1_epi32(stride as i32);
    let vcentre = _mm256_set1_epi32(centre as i32);
    let byte = _mm256_set1_epi32(0xff);
    for (j, o) in out.iter_mut().enumerate().take(DESCRIPTOR_BYTES) {
        let mut px = [_mm256_setzero_si256(); 2];
        for (half, p) in px.iter_mut().enumerate() {
            let at = 16 * j + 8 * half;
            let (xs, ys) = (&pattern.pair_xs[at..at + 8], &pattern.pair_ys[at..at + 8]);
            // SAFETY: `xs` and `ys` hold 8 `f32` each.
            let (x, y) = unsafe { (_mm256_loadu_ps(xs.as_ptr()), _mm256_loadu_ps(ys.as_ptr())) };
            let dx = _mm256_sub_ps(_mm256_mul_ps(x, va), _mm256_mul_ps(y, vb));
            let dy = _mm256_add_ps(_mm256_mul_ps(x, vb), _mm256_mul_ps(y, va));
            // `round_small_to_i32` per lane.
            let ix = _mm256_sub_epi32(
                _mm256_and_si256(_mm256_castps_si256(_mm256_add_ps(dx, magic)), low),
                bias,
            );
            let iy = _mm256_sub_epi32(
                _mm256_and_si256(_mm256_castps_si256(_mm256_add_ps(dy, magic)), low),
                bias,
            );
            let ofs = _mm256_add_epi32(
                vcentre,
                _mm256_add_epi32(_mm256_mullo_epi32(iy, vstride), ix),
            );
            // SAFETY: every offset lies in [centre − span, centre + span] and
            // its 4 bytes inside `data` (checked above).
            let g = unsafe { _mm256_i32gather_epi32::<1>(data.as_ptr() as *const i32, ofs) };
            *p = _mm256_and_si256(g, byte);
        }
        let less = _mm256_cmpgt_epi32(px[1], px[0]);
        *o = _mm256_movemask_ps(_mm256_castsi256_ps(less)) as u8;
    }
    true
}

/// The descriptor computation itself (see [`describe`]).
#[inline(always)]
fn describe_body(
    img: &GrayImage,
    border: usize,
    scale: f32,
    kp: &KeyPoint,
    pattern: &PatternF32,
    wta_k: usize,
    out: &mut [u8],
) {
    let inv = 1.0f32 / scale;
    let (a, b) = rotation(kp.angle);
    let stride = img.width() as i32;
    let cx = cv_round(kp.x * inv) + border as i32;
    let cy = cv_round(kp.y * inv) + border as i32;
    let centre = cy * stride + cx;
    let n = pattern.xs.len();
    let mut ofs = [0i32; PATTERN_POINTS];
    for ((o, &x), &y) in ofs[..n].iter_mut().zip(&pattern.xs).zip(&pattern.ys) {
        let (ix, iy) = rotate(x, y, a, b);
        *o = centre + iy * stride + ix;
    }
    let data = img.data();
    let mut v = [0u8; PATTERN_POINTS];
    for (val, &o) in v[..n].iter_mut().zip(&ofs[..n]) {
        *val = data[o as usize];
    }
    match wta_k {
        2 => {
            for (byte, t) in out.iter_mut().zip(v.chunks_exact(16)) {
                let mut bits = 0u8;
                for i in 0..8 {
                    bits |= u8::from(t[2 * i] < t[2 * i + 1]) << i;
                }
                *byte = bits;
            }
        }
        3 => {
            for (byte, t) in out.iter_mut().zip(v[..n].chunks_exact(12)) {
                let mut bits = 0u8;
                for i in 0..4 {
                    let (t0, t1, t2) = (t[3 * i], t[3 * i + 1], t[3 * i + 2]);
                    let k = if t2 > t1 {
                        if t2 > t0 {
                            2
                        } else {
                            0
                        }
                    } else {
                        u8::from(t1 > t0)
                    };
                    bits |= k << (2 * i);
                }
                *byte = bits;
            }
        }
        _ => {
            for (byte, t) in out.iter_mut().zip(v.chunks_exact(16)) {
                let mut bits = 0u8;
                for i in 0..4 {
                    let (mut t0, t1, mut t2, t3) =
                        (t[4 * i], t[4 * i + 1], t[4 * i + 2], t[4 * i + 3]);
                    let (mut u, mut w) = (0u8, 2u8);
                    if t1 > t0 {
                        t0 = t1;
                        u = 1;
                    }
                    if t3 > t2 {
                        t2 = t3;
                        w = 3;
                    }
                    bits |= (if t0 > t2 { u } else { w }) << (2 * i);
                }
                *byte = bits;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(target_arch = "x86_64")]
    proptest::proptest! {
        /// The AVX2 build gives the portable build's bytes, for every
        /// WTA_K, at any angle, scale and position.
        #[test]
        fn avx2_build_equals_portable_build(
            x in 0f32..40.0, y in 0f32..30.0, angle in 0f32..360.0,
            scale in 1f32..1.5, wta in 2usize..5, seed in 0u32..1000,
        ) {
            if !std::arch::is_x86_feature_detected!("avx2") {
                return Ok(());
            }
            let border = 32;
            let (w, h) = (40 + 2 * border, 30 + 2 * border);
            let data = (0..w * h)
                .map(|i| ((i as u32).wrapping_mul(2_654_435_761).wrapping_add(seed) >> 24) as u8)
                .collect();
            let img = GrayImage::from_vec(w, h, data).unwrap();
            let kp = KeyPoint { x: x * scale, y: y * scale, size: 31.0, angle, response: 0.0, octave: 0, class_id: -1 };
            let pat = PatternF32::new(&pattern(31, wta));
            let (mut a, mut b) = ([0u8; DESCRIPTOR_BYTES], [0u8; DESCRIPTOR_BYTES]);
            describe_body(&img, border, scale, &kp, &pat, wta, &mut a);
            // SAFETY: AVX2 was detected just above.
            unsafe { describe_avx2(&img, border, scale, &kp, &pat, wta, &mut b) };
            proptest::prop_assert_eq!(a, b);
        }
    }

    #[test]
    fn pattern_shapes() {
        assert_eq!(pattern(31, 2).len(), 512);
        assert_eq!(pattern(31, 3).len(), 384);
        assert_eq!(pattern(31, 4).len(), 512);
        let p = pattern(21, 2);
        assert!(p
            .iter()
            .all(|&(x, y)| (-10..=10).contains(&x) && (-10..=10).contains(&y)));
        for t in pattern(31, 4).chunks(4) {
            for i in 0..4 {
                for j in 0..i {
                    assert_ne!(t[i], t[j]);
                }
            }
        }
    }
}
