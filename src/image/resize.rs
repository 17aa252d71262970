//! OpenCV's bit-exact resizes of 8-bit images: `INTER_LINEAR_EXACT` and the
//! exact 2× `INTER_AREA` reduction it switches to.
//!
//! # Algorithm (`INTER_LINEAR_EXACT`, `imgproc/src/resize.cpp`, `resize_bitExact`)
//! For each destination column `dx` (rows alike), with `s = 1 / (dst/src)`
//! computed in double (`softdouble`, which is IEEE double arithmetic):
//! 1. `f = s·(dx + 0.5) − 0.5`, `i = ⌊f⌋`;
//! 2. if `0 ≤ i < src − 1`: weights `w₁ = cvRound((f − i)·256)`, `w₀ = 256 − w₁`
//!    on pixels `i` and `i + 1` (8.8 fixed point, `ufixedpoint16`);
//!    if `i < 0` the edge pixel `0` is copied, if `i ≥ src − 1` pixel `src − 1`;
//! 3. horizontal pass: `h = w₀·p[i] + w₁·p[i+1]` (8 fractional bits, or
//!    `p << 8` for copied edge pixels);
//! 4. vertical pass: `v = w₀·h[i] + w₁·h[i+1]` (16 fractional bits) and the
//!    output is `(v + 2¹⁵) >> 16`; rows above/below the source take the edge
//!    row's `h` rounded as `(h + 2⁷) >> 8` (identical to the 16.16 formula
//!    with weights (256, 0)).
//!
//! When the source is exactly twice the destination on both axes, OpenCV
//! runs `INTER_AREA` instead (`hal::resize`): every output pixel is the
//! rounded mean of a 2×2 block, `(a + b + c + d + 2) >> 2`
//! (`resizeAreaFast_<uchar, int>`). Equal sizes are a plain copy (`cv::resize`).
//!
//! All arithmetic is integer once the weights are computed, so the result
//! is the same on every platform and SIMD width. The two passes are exact
//! (no rounding before the final shift), so the vertical pass may run first
//! over whole source rows; on x86_64 with AVX2 the horizontal pass gathers 8
//! pixel pairs at a time and combines them with a signed multiply-add, the
//! trick OpenCV's own SIMD code uses.

use super::fastmath::{cv_floor, cv_round_f64};
use super::GrayImage;

pub use super::resize_area::resize_area;

/// Fractional bits of the 8-bit linear-exact weights (`ufixedpoint16::fixedShift`).
const INTER_BITS: u32 = 8;
/// `1 << INTER_BITS`: the sum of the two weights.
const INTER_ONE: u32 = 1 << INTER_BITS;

/// One axis of the linear-exact interpolation: per destination index the
/// left source index and the weights of it and its right neighbour.
///
/// A copied edge pixel is expressed as a weight of 256 on that pixel
/// (`(0, 256, 0)` on the left, `(src − 2, 0, 256)` on the right), which
/// gives the same fixed-point value as OpenCV's copy and keeps the inner
/// loops free of branches. A 1-pixel source uses `(0, 256, 0)` throughout
/// and is read with the neighbour clamped.
struct Axis {
    /// Left source index.
    ofs: Vec<usize>,
    /// Weight of `ofs` (×256).
    w0: Vec<u16>,
    /// Weight of `ofs + 1` (×256).
    w1: Vec<u16>,
}

impl Axis {
    /// `interpolationLinear::getCoeffs` for every destination index.
    fn new(src: usize, dst: usize) -> Axis {
        let inv_scale = dst as f64 / src as f64;
        let scale = 1.0 / inv_scale;
        let mut ofs = Vec::with_capacity(dst);
        let mut w0 = Vec::with_capacity(dst);
        let mut w1 = Vec::with_capacity(dst);
        for d in 0..dst {
            let f = scale * (d as f64 + 0.5) - 0.5;
            let i = cv_floor(f);
            let (o, a, b) = if src == 1 || i < 0 {
                (0, INTER_ONE, 0)
            } else if (i as usize) < src - 1 {
                let b = cv_round_f64((f - i as f64) * INTER_ONE as f64) as u32;
                (i as usize, INTER_ONE - b, b)
            } else {
                (src - 2, 0, INTER_ONE)
            };
            ofs.push(o);
            w0.push(a as u16);
            w1.push(b as u16);
        }
        Axis { ofs, w0, w1 }
    }
}

/// `cv::resize(src, dst, Size(width, height), 0, 0, INTER_LINEAR_EXACT)`
/// for an 8-bit image (including the 2× `INTER_AREA` switch).
///
/// # Panics
/// If `src` or the requested size is empty.
pub fn resize_linear_exact(src: &GrayImage, width: usize, height: usize) -> GrayImage {
    assert!(width > 0 && height > 0, "resize to an empty size");
    let (sw, sh) = (src.width(), src.height());
    if (sw, sh) == (width, height) {
        return src.clone();
    }
    if sw == 2 * width && sh == 2 * height {
        return resize_area_half(src);
    }
    #[cfg(target_arch = "x86_64")]
    if super::simd::avx2() {
        #[target_feature(enable = "avx2")]
        fn avx2(src: &GrayImage, width: usize, height: usize) -> GrayImage {
            linear_exact_impl::<true>(src, width, height)
        }
        // SAFETY: AVX2 is available (checked just above); integer
        // arithmetic gives the same result at any vector width.
        return unsafe { avx2(src, width, height) };
    }
    linear_exact_impl::<false>(src, width, height)
}

/// The body of [`resize_linear_exact`], inlined into each target variant;
/// `GATHER` (only set in the AVX2 variant) does the horizontal pass with
/// [`hpass_avx2`].
///
/// OpenCV filters rows first and then columns; every intermediate is an
/// exact integer (no rounding before the final `>> 16`), so the sum
/// `Σ wy·Σ wx·p` does not depend on the order and this runs the vertical
/// pass first, over whole source rows (one vector loop), then gathers.
#[inline(always)]
fn linear_exact_impl<const GATHER: bool>(
    src: &GrayImage,
    width: usize,
    height: usize,
) -> GrayImage {
    let (sw, sh) = (src.width(), src.height());
    let ax = Axis::new(sw, width);
    let ay = Axis::new(sh, height);
    let mut out = GrayImage::filled(width, height, 0);
    // One extra entry so that `ofs + 1` exists for a 1-pixel-wide source
    // (whose second weight is 0).
    let mut vline = vec![0u16; sw + 1];
    // On aarch64, `pairs[x] = vline[x] | vline[x + 1] << 16`: one 32-bit load
    // per output pixel in NEON's pass. (The AVX2 gather reads the same word
    // straight from `vline`, the portable loop reads the two entries.)
    #[cfg(target_arch = "aarch64")]
    let mut pairs = vec![0u32; sw];
    let ofs32: Vec<u32> = ax.ofs.iter().map(|&o| o as u32).collect();
    // Both weights of a pixel in one word, for the multiply-add of the
    // AVX2 gather (and NEON's multiplies).
    #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
    let wpk: Vec<u32> = ax
        .w0
        .iter()
        .zip(&ax.w1)
        .map(|(&a, &b)| a as u32 | (b as u32) << 16)
        .collect();
    assert!(
        ofs32.iter().all(|&o| (o as usize) < sw),
        "resize offsets inside the row"
    );
    let dst = out.data_mut();
    for dy in 0..height {
        let r0 = ay.ofs[dy];
        let r1 = (r0 + 1).min(sh - 1);
        let (m0, m1) = (ay.w0[dy], ay.w1[dy]);
        let (row0, row1) = (src.row(r0), src.row(r1));
        for ((v, &a), &b) in vline[..sw].iter_mut().zip(row0).zip(row1) {
            // ≤ 256·255: fits in u16.
            *v = m0 * a as u16 + m1 * b as u16;
        }
        vline[sw] = vline[sw - 1];
        let drow = &mut dst[dy * width..(dy + 1) * width];
        #[cfg(target_arch = "x86_64")]
        let done = if GATHER {
            // SAFETY: only the AVX2 variant sets GATHER; every offset is
            // below `sw` (asserted above), so each 32-bit read of `vline`
            // at entry `ofs` ends by entry `sw`, its last.
            unsafe { hpass_avx2(&vline, &ofs32, &wpk, drow) }
        } else {
            0
        };
        #[cfg(target_arch = "aarch64")]
        let done = if super::simd::neon() {
            let (lo, hi) = (&vline[..sw], &vline[1..]);
            for ((p, &a), &b) in pairs.iter_mut().zip(lo).zip(hi) {
                *p = a as u32 | (b as u32) << 16;
            }
            // SAFETY: every offset indexes `pairs` (asserted above); `ofs32`
            // and `wpk` have one entry per output pixel.
            unsafe { super::neon::resize_hpass(&pairs, &ofs32, &wpk, drow) }
        } else {
            0
        };
        #[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
        let done = 0;
        for (((d, &i), &a), &b) in drow
            .iter_mut()
            .zip(&ofs32)
            .zip(&ax.w0)
            .zip(&ax.w1)
            .skip(done)
        {
            let i = i as usize;
            let v = a as u32 * vline[i] as u32 + b as u32 * vline[i + 1] as u32;
            *d = ((v + (1 << 15)) >> 16) as u8;
        }
    }
    out
}

/// The horizontal pass of [`linear_exact_impl`] on 8 pixels at a time with
/// AVX2 gathers, as OpenCV's `v_lut_pairs` + `v_dotprod`: each gathered
/// `u32`, read at entry `ofs[i]` of `vline` (little endian), holds the pair
/// `(v[i], v[i+1])`; both are shifted by −2¹⁵ so that the signed 16-bit
/// multiply-add applies (`madd = R − 2²³` since the weights sum to 256),
/// and `(madd + 2²³ + 2¹⁵) >> 16` is the exact result, at most 255, so the
/// saturating packs to bytes keep it. Returns how many leading pixels it wrote.
///
/// # Safety
/// The CPU must support AVX2 and every `ofs[i] + 1` must index `vline`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn hpass_avx2(vline: &[u16], ofs: &[u32], wpk: &[u32], out: &mut [u8]) -> usize {
    use std::arch::x86_64::*;
    let n = out.len() / 8 * 8;
    let bias = _mm256_set1_epi32((1 << 23) + (1 << 15));
    let flip = _mm256_set1_epi32(0x8000_8000u32 as i32);
    for x in (0..n).step_by(8) {
        let idx = _mm256_loadu_si256(ofs[x..x + 8].as_ptr() as *const __m256i);
        let w = _mm256_loadu_si256(wpk[x..x + 8].as_ptr() as *const __m256i);
        // SAFETY: each read covers entries ofs and ofs + 1 of `vline`
        // (scale 2: byte offset 2·ofs), inside it by the caller's contract.
        let p = unsafe { _mm256_i32gather_epi32::<2>(vline.as_ptr() as *const i32, idx) };
        let m = _mm256_madd_epi16(_mm256_xor_si256(p, flip), w);
        let r = _mm256_srli_epi32::<16>(_mm256_add_epi32(m, bias));
        // Bytes 0..4 of each 128-bit half hold its four results.
        let b = _mm256_packus_epi16(_mm256_packus_epi32(r, r), _mm256_setzero_si256());
        let v = _mm_unpacklo_epi32(_mm256_castsi256_si128(b), _mm256_extracti128_si256::<1>(b));
        // SAFETY: x + 8 ≤ n ≤ out.len(): the 8-byte store stays inside `out`.
        unsafe { _mm_storel_epi64(out.as_mut_ptr().add(x) as *mut __m128i, v) };
    }
    n
}

/// The exact 2× `INTER_AREA` reduction of an 8-bit image:
/// `dst(x, y) = (Σ of the 2×2 block + 2) >> 2` (`resizeAreaFast_<uchar, int>`).
///
/// The output is `⌊w/2⌋ × ⌊h/2⌋`; an odd last row or column is ignored, as
/// OpenCV only takes this path when the sizes are exactly halved.
pub fn resize_area_half(src: &GrayImage) -> GrayImage {
    let (w, h) = (src.width() / 2, src.height() / 2);
    let mut out = GrayImage::filled(w, h, 0);
    let dst = out.data_mut();
    for y in 0..h {
        let r0 = src.row(2 * y);
        let r1 = src.row(2 * y + 1);
        for (x, d) in dst[y * w..(y + 1) * w].iter_mut().enumerate() {
            let s =
                r0[2 * x] as u32 + r0[2 * x + 1] as u32 + r1[2 * x] as u32 + r1[2 * x + 1] as u32;
            *d = ((s + 2) >> 2) as u8;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Naive twin: OpenCV's description taken literally, pixel by pixel:
    /// edge pixels are copied (not weighted), each output computed on its own.
    fn naive(src: &GrayImage, width: usize, height: usize) -> GrayImage {
        let tap = |s: usize, d: usize, n: usize| -> (usize, usize, u32, u32) {
            let f = (1.0 / (n as f64 / s as f64)) * (d as f64 + 0.5) - 0.5;
            let i = f.floor() as i64;
            if i < 0 || s == 1 {
                (0, 0, 256, 0)
            } else if (i as usize) < s - 1 {
                let b = ((f - i as f64) * 256.0).round_ties_even() as u32;
                (i as usize, i as usize + 1, 256 - b, b)
            } else {
                (s - 1, s - 1, 256, 0)
            }
        };
        let mut out = GrayImage::filled(width, height, 0);
        for y in 0..height {
            let (y0, y1, b0, b1) = tap(src.height(), y, height);
            for x in 0..width {
                let (x0, x1, a0, a1) = tap(src.width(), x, width);
                let h = |r| a0 * src.get(x0, r) as u32 + a1 * src.get(x1, r) as u32;
                let v = h(y0) * b0 + h(y1) * b1;
                out.data_mut()[y * width + x] = ((v + (1 << 15)) >> 16) as u8;
            }
        }
        out
    }

    #[test]
    fn weights_of_a_known_ratio() {
        // 640 → 533: s = 640/533; dx = 0 gives f = 0.1004..., w1 = 26.
        let a = Axis::new(640, 533);
        assert_eq!((a.ofs[0], a.w0[0], a.w1[0]), (0, 230, 26));
        assert_eq!(a.ofs[532], 638);
    }

    #[test]
    fn constant_image_stays_constant() {
        let src = GrayImage::filled(37, 23, 201);
        let out = resize_linear_exact(&src, 31, 19);
        assert!(out.data().iter().all(|&v| v == 201));
    }

    proptest! {
        #[test]
        fn matches_naive(
            w in 1usize..40, h in 1usize..40, dw in 1usize..40, dh in 1usize..40,
            seed in any::<u64>()
        ) {
            prop_assume!(!(w == 2 * dw && h == 2 * dh) && (w, h) != (dw, dh));
            let mut s = seed;
            let data = (0..w * h).map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (s >> 56) as u8
            }).collect();
            let src = GrayImage::from_vec(w, h, data).unwrap();
            prop_assert_eq!(resize_linear_exact(&src, dw, dh), naive(&src, dw, dh));
        }
    }
}
