//! SURF step 6a: sampling the descriptor window around a keypoint.
//!
//! # Algorithm (`surf.cpp`, `SURFInvoker::operator()`, the `#else` branch after `:715`)
//! **Rotated** (the default): with `sin = −sinf(θ·(float)(π/180))`
//! (glibc's `sinf`/`cosf`, as OpenCV calls them: see below),
//! `cos = cosf(θ·(float)(π/180))` and `o = −(float)(win − 1)/2`, row `i`
//! of the `win × win` window starts at `(sx, sy)`, which begins at
//! `(cx + o·cos + o·sin, cy − o·sin + o·cos)` and moves by `(sin, cos)`
//! per row in `f32`. Along a row the position starts at `(sx, sy)` in
//! `f64` and moves by `(cos, −sin)` (each step an `f64` addition of the
//! `f32` value, as OpenCV declares `pixel_x` double). At position
//! `(px, py)`, `(ix, iy) = (⌊px⌋, ⌊py⌋)`:
//! - if `0 ≤ ix < W − 1` and `0 ≤ iy < H − 1`, with `a = (float)(px − ix)`,
//!   `b = (float)(py − iy)`, the value is `cvRound(p₀₀·(1−a)·(1−b) +
//!   p₀₁·a·(1−b) + p₁₀·(1−a)·b + p₁₁·a·b)`, every operation in `f32`, left
//!   to right;
//! - otherwise the pixel at `(cvRound(px), cvRound(py))` clamped to the image.
//!
//! **Upright**: `x₀ = cvRound(cx + o)`, `y₀ = cvRound(cy − o)`; window
//! entry `(i, j)` is the pixel `(x₀ + i, y₀ − j)` clamped to the image —
//! the rotated grid at θ = 270°, read without interpolation.
//!
//! # Platform maths
//! `sinf` and `cosf` are glibc's, reimplemented in [`crate::image::sincosf`]
//! (so every platform gets the same bits): with the libm crate's (musl's)
//! 0.02–0.2% of the descriptors of an image differ from OpenCV's by a window
//! pixel; with glibc's none does.
//!
//! # Performance
//! The rows of the rotated window are independent, so on x86_64 with AVX2
//! eight rows advance together, one `f64` lane each: every lane performs
//! exactly the scalar sequence of additions, so positions are bit-identical,
//! and the bilinear arithmetic is the same `f32` operations lane by lane
//! (no FMA). Pixels are fetched with two gathers per eight samples; the few
//! samples outside the interpolation range take the scalar path. A property
//! test compares the two paths.

use crate::image::fastmath::{cv_floor, cv_round, cv_round_f64};
use crate::image::sincosf;
use crate::image::GrayImage;

/// The row starts `(sx, sy)` and the in-row step `(cos, −sin)` of the
/// rotated window.
struct Grid {
    cos_dir: f32,
    sin_dir: f32,
    starts: Vec<(f32, f32)>,
}

impl Grid {
    fn new((cx, cy): (f32, f32), win: usize, angle: f32) -> Grid {
        let rad = angle * (std::f64::consts::PI / 180.0) as f32;
        // glibc's sinf/cosf (image::sincosf), not the libm crate's: OpenCV
        // calls glibc's, and musl's differ in the last bit often enough to
        // move a window pixel (0.02–0.2% of an image's descriptors).
        let sin_dir = -sincosf::sinf(rad);
        let cos_dir = sincosf::cosf(rad);
        let offset = -((win - 1) as f32) / 2.0;
        let mut start_x = cx + offset * cos_dir + offset * sin_dir;
        let mut start_y = cy - offset * sin_dir + offset * cos_dir;
        let mut starts = Vec::with_capacity(win);
        for _ in 0..win {
            starts.push((start_x, start_y));
            start_x += sin_dir;
            start_y += cos_dir;
        }
        Grid {
            cos_dir,
            sin_dir,
            starts,
        }
    }
}

/// One sample of the rotated window at `(px, py)` (see the module docs).
#[inline(always)]
fn sample_at(data: &[u8], w: usize, h: usize, px: f64, py: f64) -> u8 {
    let (ncols1, nrows1) = (w as i64 - 1, h as i64 - 1);
    let (ix, iy) = (cv_floor(px) as i64, cv_floor(py) as i64);
    if ix >= 0 && ix < ncols1 && iy >= 0 && iy < nrows1 {
        let a = (px - ix as f64) as f32;
        let b = (py - iy as f64) as f32;
        let o = iy as usize * w + ix as usize;
        let (p00, p01) = (data[o] as f32, data[o + 1] as f32);
        let (p10, p11) = (data[o + w] as f32, data[o + w + 1] as f32);
        cv_round(
            p00 * (1.0 - a) * (1.0 - b) + p01 * a * (1.0 - b) + p10 * (1.0 - a) * b + p11 * a * b,
        ) as u8
    } else {
        let x = (cv_round_f64(px) as i64).clamp(0, ncols1.max(0));
        let y = (cv_round_f64(py) as i64).clamp(0, nrows1.max(0));
        data[y as usize * w + x as usize]
    }
}

/// Rows `rows` of the rotated window, one sample at a time.
fn sample_rows_scalar(
    img: &GrayImage,
    g: &Grid,
    win: usize,
    rows: std::ops::Range<usize>,
    dst: &mut [u8],
) {
    let (w, h, data) = (img.width(), img.height(), img.data());
    for i in rows {
        let (mut px, mut py) = (g.starts[i].0 as f64, g.starts[i].1 as f64);
        for d in &mut dst[i * win..(i + 1) * win] {
            *d = sample_at(data, w, h, px, py);
            px += g.cos_dir as f64;
            py -= g.sin_dir as f64;
        }
    }
}

/// The rotated window of side `win` ≥ 1 around `(cx, cy)` at `angle`
/// degrees, into `dst` (`win²` bytes, row-major).
pub(crate) fn sample_rotated(
    img: &GrayImage,
    centre: (f32, f32),
    win: usize,
    angle: f32,
    dst: &mut [u8],
) {
    let g = Grid::new(centre, win, angle);
    #[cfg(target_arch = "x86_64")]
    if img.width() >= 2 && img.height() >= 2 && crate::image::simd::avx2() {
        // SAFETY: `simd::avx2()` checked that the CPU supports AVX2.
        let done = unsafe { avx2::sample_rows(img, &g, win, dst) };
        sample_rows_scalar(img, &g, win, done..win, dst);
        return;
    }
    sample_rows_scalar(img, &g, win, 0..win, dst);
}

/// The upright window of side `win` around `(cx, cy)`, into `dst`.
pub(crate) fn sample_upright(img: &GrayImage, (cx, cy): (f32, f32), win: usize, dst: &mut [u8]) {
    let offset = -((win - 1) as f32) / 2.0;
    let start_x = cv_round(cx + offset) as i64;
    let start_y = cv_round(cy - offset) as i64;
    let (w, h) = (img.width() as i64, img.height() as i64);
    let data = img.data();
    for (i, row) in dst.chunks_exact_mut(win).enumerate() {
        let x = (start_x + i as i64).clamp(0, w - 1);
        for (j, d) in row.iter_mut().enumerate() {
            let y = (start_y - j as i64).clamp(0, h - 1);
            *d = data[(y * w + x) as usize];
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{sample_at, Grid};
    use crate::image::GrayImage;
    use std::arch::x86_64::*;

    /// Every row of the rotated window, eight rows at a time (a last,
    /// partial group repeats its last row in the unused lanes and does not
    /// store them); returns the number of rows done. The image is at least 2×2.
    #[target_feature(enable = "avx2")]
    pub(super) fn sample_rows(img: &GrayImage, g: &Grid, win: usize, dst: &mut [u8]) -> usize {
        let (w, h, data) = (img.width(), img.height(), img.data());
        let blocks = win.div_ceil(8);
        let cos_v = _mm256_set1_pd(g.cos_dir as f64);
        let sin_v = _mm256_set1_pd(g.sin_dir as f64);
        let ncols1 = _mm256_set1_epi32(w as i32 - 1);
        let nrows1 = _mm256_set1_epi32(h as i32 - 1);
        let minus1 = _mm256_set1_epi32(-1);
        let width = _mm256_set1_epi32(w as i32);
        let bottom_shift = _mm256_set1_epi32(w as i32 - 2);
        let byte = _mm256_set1_epi32(0xff);
        let one = _mm256_set1_ps(1.0);
        let base = data.as_ptr() as *const i32;
        let mut out = [0i32; 8];
        let mut pxs = [0.0f64; 8];
        let mut pys = [0.0f64; 8];
        for blk in 0..blocks {
            let i0 = blk * 8;
            let lanes = (win - i0).min(8);
            let sx: [f64; 8] = std::array::from_fn(|l| g.starts[i0 + l.min(lanes - 1)].0 as f64);
            let sy: [f64; 8] = std::array::from_fn(|l| g.starts[i0 + l.min(lanes - 1)].1 as f64);
            // SAFETY: the arrays hold 8 doubles; loads are unaligned.
            let (mut px_lo, mut px_hi, mut py_lo, mut py_hi) = unsafe {
                (
                    _mm256_loadu_pd(sx.as_ptr()),
                    _mm256_loadu_pd(sx.as_ptr().add(4)),
                    _mm256_loadu_pd(sy.as_ptr()),
                    _mm256_loadu_pd(sy.as_ptr().add(4)),
                )
            };
            for j in 0..win {
                let fx_lo = _mm256_floor_pd(px_lo);
                let fx_hi = _mm256_floor_pd(px_hi);
                let fy_lo = _mm256_floor_pd(py_lo);
                let fy_hi = _mm256_floor_pd(py_hi);
                // Out-of-range floors convert to i32::MIN, which fails the
                // range test like OpenCV's saturated cvFloor.
                let ix = _mm256_set_m128i(_mm256_cvttpd_epi32(fx_hi), _mm256_cvttpd_epi32(fx_lo));
                let iy = _mm256_set_m128i(_mm256_cvttpd_epi32(fy_hi), _mm256_cvttpd_epi32(fy_lo));
                let a = _mm256_set_m128(
                    _mm256_cvtpd_ps(_mm256_sub_pd(px_hi, fx_hi)),
                    _mm256_cvtpd_ps(_mm256_sub_pd(px_lo, fx_lo)),
                );
                let b = _mm256_set_m128(
                    _mm256_cvtpd_ps(_mm256_sub_pd(py_hi, fy_hi)),
                    _mm256_cvtpd_ps(_mm256_sub_pd(py_lo, fy_lo)),
                );
                let inside = _mm256_and_si256(
                    _mm256_and_si256(
                        _mm256_cmpgt_epi32(ix, minus1),
                        _mm256_cmpgt_epi32(ncols1, ix),
                    ),
                    _mm256_and_si256(
                        _mm256_cmpgt_epi32(iy, minus1),
                        _mm256_cmpgt_epi32(nrows1, iy),
                    ),
                );
                let o = _mm256_add_epi32(_mm256_mullo_epi32(iy, width), ix);
                // SAFETY: only lanes inside the interpolation range load; for
                // them o + 3 ≤ (H−1)·W + 1 and o + W − 2 ≥ 0, o + W + 1 ≤ H·W − 1,
                // so both 4-byte reads lie inside the image (W, H ≥ 2).
                let (top, bot) = unsafe {
                    (
                        _mm256_mask_i32gather_epi32::<1>(_mm256_setzero_si256(), base, o, inside),
                        _mm256_mask_i32gather_epi32::<1>(
                            _mm256_setzero_si256(),
                            base,
                            _mm256_add_epi32(o, bottom_shift),
                            inside,
                        ),
                    )
                };
                let p00 = _mm256_cvtepi32_ps(_mm256_and_si256(top, byte));
                let p01 = _mm256_cvtepi32_ps(_mm256_and_si256(_mm256_srli_epi32::<8>(top), byte));
                let p10 = _mm256_cvtepi32_ps(_mm256_and_si256(_mm256_srli_epi32::<16>(bot), byte));
                let p11 = _mm256_cvtepi32_ps(_mm256_srli_epi32::<24>(bot));
                let ia = _mm256_sub_ps(one, a);
                let ib = _mm256_sub_ps(one, b);
                let v = _mm256_add_ps(
                    _mm256_add_ps(
                        _mm256_add_ps(
                            _mm256_mul_ps(_mm256_mul_ps(p00, ia), ib),
                            _mm256_mul_ps(_mm256_mul_ps(p01, a), ib),
                        ),
                        _mm256_mul_ps(_mm256_mul_ps(p10, ia), b),
                    ),
                    _mm256_mul_ps(_mm256_mul_ps(p11, a), b),
                );
                // SAFETY: `out` holds 8 i32.
                unsafe {
                    _mm256_storeu_si256(out.as_mut_ptr() as *mut __m256i, _mm256_cvtps_epi32(v))
                };
                let mask = _mm256_movemask_ps(_mm256_castsi256_ps(inside));
                if mask != 0xff {
                    // SAFETY: the arrays hold 8 doubles.
                    unsafe {
                        _mm256_storeu_pd(pxs.as_mut_ptr(), px_lo);
                        _mm256_storeu_pd(pxs.as_mut_ptr().add(4), px_hi);
                        _mm256_storeu_pd(pys.as_mut_ptr(), py_lo);
                        _mm256_storeu_pd(pys.as_mut_ptr().add(4), py_hi);
                    }
                    for l in 0..lanes {
                        if mask & (1 << l) == 0 {
                            out[l] = sample_at(data, w, h, pxs[l], pys[l]) as i32;
                        }
                    }
                }
                for (l, &v) in out[..lanes].iter().enumerate() {
                    dst[(i0 + l) * win + j] = v as u8;
                }
                px_lo = _mm256_add_pd(px_lo, cos_v);
                px_hi = _mm256_add_pd(px_hi, cos_v);
                py_lo = _mm256_sub_pd(py_lo, sin_v);
                py_hi = _mm256_sub_pd(py_hi, sin_v);
            }
        }
        win
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn textured(w: usize, h: usize, seed: u64) -> GrayImage {
        crate::image::test_noise(w, h, seed)
    }

    /// At 270° the rotated sampler walks the same grid as the upright one
    /// (sin = 1, cos ≈ −4·10⁻⁸), so on integer centres both windows agree.
    #[test]
    fn upright_window_is_the_rotated_window_at_270_degrees() {
        let img = textured(64, 64, 7);
        let (mut a, mut b) = (vec![0u8; 25 * 25], vec![0u8; 25 * 25]);
        sample_rotated(&img, (30.0, 31.0), 25, 270.0, &mut a);
        sample_upright(&img, (30.0, 31.0), 25, &mut b);
        assert_eq!(a, b);
    }

    proptest! {
        /// The vector path (eight rows at a time) against the scalar path,
        /// including windows that leave the image on any side.
        #[test]
        fn vector_rows_match_scalar(
            w in 2usize..70, h in 2usize..70, cx in -20f32..90.0, cy in -20f32..90.0,
            win in 1usize..60, angle in 0f32..360.0, seed in any::<u64>()
        ) {
            let img = textured(w, h, seed);
            let mut fast = vec![0u8; win * win];
            sample_rotated(&img, (cx, cy), win, angle, &mut fast);
            let g = Grid::new((cx, cy), win, angle);
            let mut slow = vec![0u8; win * win];
            sample_rows_scalar(&img, &g, win, 0..win, &mut slow);
            prop_assert_eq!(fast, slow);
        }
    }
}
