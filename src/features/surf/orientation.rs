//! SURF step 5: the dominant orientation from Haar wavelet responses.
//!
//! # Algorithm (`surf.cpp`, `SURFInvoker`; Bay et al. 2008 §4.1)
//! With the keypoint's scale `s = size·1.2f/9.0f` (the σ of the Gaussian
//! that a 9×9 filter approximates is 1.2):
//! 1. the Haar wavelets `dx = [−1 | +1]` and `dy = [+1 / −1]` of side
//!    `grad_wav_size = 2·cvRound(2s)` (even, so they are centred), patterns
//!    `{0,0,2,4,−1},{2,0,4,4,+1}` and `{0,0,4,2,+1},{0,2,4,4,−1}` scaled
//!    from 4 as the Hessian's are ([`super::haar`]);
//! 2. are evaluated at the 113 grid points `(i, j)`, `i² + j² ≤ 6²`
//!    (`ORI_RADIUS = 6`), at pixel `cvRound(c + (i, j)·s − (gws − 1)/2)`,
//!    skipping a point whose wavelet leaves the image;
//! 3. each response is weighted by `G(i)·G(j)`, `G =
//!    getGaussianKernel(13, SURF_ORI_SIGMA = 2.5, CV_32F)`, and its angle
//!    taken with `cv::phase` in degrees (`fastAtan2`, ~0.3° accurate);
//! 4. a window of `ORI_WIN = 60°` slides in steps of `SURF_ORI_SEARCH_INC =
//!    5°`: window `k` sums the weighted responses whose rounded angle `a`
//!    has `|a − k| < 30` or `|a − k| > 330`; the longest sum `(bx, by)`
//!    (first one on ties) gives the orientation `fastAtan2(−by, bx)`.
//!
//! A keypoint with no sample inside the image is dropped, and so is one
//! whose wavelet is larger than the image.
//!
//! # Conventions
//! The `dy` wavelet is top minus bottom (a derivative with y up); the `−by`
//! turns it back into image coordinates, so the angle is the direction of
//! the summed gradient measured from the x axis towards y (down), in
//! [0, 360), as OpenCV reports it.

use super::haar::Integral;
use super::haar::{haar_sum, resize_haar_pattern};
use crate::image::fastmath::{cv_round, fast_atan2};
use crate::image::fastmath_hal::fast_atan2_slice;
use crate::image::kernel::gaussian_kernel_f32;

/// `ORI_RADIUS`: radius of the sample disc, in units of `s`.
const ORI_RADIUS: i32 = 6;
/// `ORI_WIN`: width of the sliding window, degrees.
const ORI_WIN: i32 = 60;
/// `SURF_ORI_SEARCH_INC`: step of the sliding window, degrees.
const SURF_ORI_SEARCH_INC: usize = 5;
/// `SURF_ORI_SIGMA = 2.5f`: σ of the sample weights, in units of `s` (a
/// `float` in OpenCV; 2.5 is exact in both precisions).
const SURF_ORI_SIGMA: f32 = 2.5;
/// `nOriSampleBound = (2·ORI_RADIUS + 1)²`.
const N_ORI_SAMPLE_BOUND: usize = ((2 * ORI_RADIUS + 1) * (2 * ORI_RADIUS + 1)) as usize;

/// `dx_s` of `SURFInvoker`: the 4×4 `x` wavelet.
const DX_S: [[i32; 5]; 2] = [[0, 0, 2, 4, -1], [2, 0, 4, 4, 1]];
/// `dy_s`: the 4×4 `y` wavelet.
const DY_S: [[i32; 5]; 2] = [[0, 0, 4, 2, 1], [0, 2, 4, 4, -1]];

/// The orientation samples `apt` and weights `aptw`, built once.
#[derive(Clone, Debug)]
pub(crate) struct OriSamples {
    points: Vec<(i32, i32)>,
    weights: Vec<f32>,
}

impl OriSamples {
    /// The 113 points of the disc, `i` (x offset) outer, `j` (y offset) inner.
    pub(crate) fn new() -> Self {
        let g = gaussian_kernel_f32((2 * ORI_RADIUS + 1) as usize, SURF_ORI_SIGMA as f64)
            .expect("a positive σ always gives a kernel");
        let mut points = Vec::with_capacity(N_ORI_SAMPLE_BOUND);
        let mut weights = Vec::with_capacity(N_ORI_SAMPLE_BOUND);
        for i in -ORI_RADIUS..=ORI_RADIUS {
            for j in -ORI_RADIUS..=ORI_RADIUS {
                if i * i + j * j <= ORI_RADIUS * ORI_RADIUS {
                    points.push((i, j));
                    weights.push(g[(i + ORI_RADIUS) as usize] * g[(j + ORI_RADIUS) as usize]);
                }
            }
        }
        OriSamples { points, weights }
    }
}

/// `2·cvRound(2s)`: the side of the orientation wavelets.
pub(crate) fn grad_wav_size(s: f32) -> i32 {
    2 * cv_round(2.0 * s)
}

/// Per-thread buffers of [`dominant_orientation`].
#[derive(Default)]
pub(crate) struct OriScratch {
    x: Vec<f32>,
    y: Vec<f32>,
    angle: Vec<f32>,
    rounded: Vec<i32>,
}

#[cfg(feature = "stages")]
impl OriScratch {
    /// The Gaussian-weighted Haar responses `(x, y)` of the last
    /// [`dominant_orientation`], one per sample inside the image.
    pub(crate) fn responses(&self) -> (&[f32], &[f32]) {
        (&self.x, &self.y)
    }
}

/// The orientation of the keypoint at `(cx, cy)` with scale `s` and
/// wavelet side `gws`, or `None` when no sample lies inside the image.
pub(crate) fn dominant_orientation(
    sum: &Integral,
    samples: &OriSamples,
    (cx, cy): (f32, f32),
    s: f32,
    gws: i32,
    scratch: &mut OriScratch,
) -> Option<f32> {
    let dx_t = resize_haar_pattern(&DX_S, 4, gws, sum.cols);
    let dy_t = resize_haar_pattern(&DY_S, 4, gws, sum.cols);
    let (rows, cols) = (sum.rows as i64, sum.cols as i64);
    let half = (gws - 1) as f32 / 2.0;
    scratch.x.clear();
    scratch.y.clear();
    for (&(i, j), &w) in samples.points.iter().zip(&samples.weights) {
        let x = cv_round(cx + i as f32 * s - half) as i64;
        let y = cv_round(cy + j as f32 * s - half) as i64;
        if y < 0 || y >= rows - gws as i64 || x < 0 || x >= cols - gws as i64 {
            continue;
        }
        let origin = y as usize * sum.cols + x as usize;
        let vx = haar_sum(sum.data(), origin, &dx_t);
        let vy = haar_sum(sum.data(), origin, &dy_t);
        scratch.x.push(vx * w);
        scratch.y.push(vy * w);
    }
    let n = scratch.x.len();
    if n == 0 {
        return None;
    }
    scratch.angle.resize(n, 0.0);
    fast_atan2_slice(&scratch.y, &scratch.x, &mut scratch.angle);
    scratch.rounded.clear();
    scratch
        .rounded
        .extend(scratch.angle.iter().map(|&a| cv_round(a)));
    let (sumx, sumy) = window_sums(&scratch.x, &scratch.y, &scratch.rounded);
    let (mut bestx, mut besty, mut best_mod) = (0.0f32, 0.0f32, 0.0f32);
    for (&sx, &sy) in sumx.iter().zip(&sumy) {
        let m = sx * sx + sy * sy;
        if m > best_mod {
            best_mod = m;
            bestx = sx;
            besty = sy;
        }
    }
    Some(fast_atan2(-besty, bestx))
}

/// Number of sliding windows, `360 / SURF_ORI_SEARCH_INC`.
const N_WINDOWS: usize = 360 / SURF_ORI_SEARCH_INC;
/// Windows summed side by side (one vector lane each).
const LANES: usize = 8;

/// `(Σx, Σy)` of every window `k·5°`: the responses whose rounded angle
/// `a` has `|a − 5k| < 30` or `> 330`, added in sample order.
///
/// Each window is one lane of a fixed-size array, and a response outside a
/// window adds `+0.0` to it, which leaves any sum unchanged (a sum that
/// starts at `+0.0` is never `−0.0`), so every lane performs OpenCV's
/// additions in OpenCV's order while the lanes vectorise. AVX2 when the
/// CPU has it (no FMA).
fn window_sums(x: &[f32], y: &[f32], rounded: &[i32]) -> ([f32; N_WINDOWS], [f32; N_WINDOWS]) {
    #[cfg(target_arch = "x86_64")]
    if crate::image::simd::avx2() {
        // SAFETY: `simd::avx2()` checked that the CPU supports AVX2.
        return unsafe { window_sums_avx2(x, y, rounded) };
    }
    window_sums_body(x, y, rounded)
}

/// [`window_sums_body`] with AVX2 intrinsics: lane `l` of group `g` is
/// window `8g + l`; a masked-out response contributes `+0.0`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn window_sums_avx2(x: &[f32], y: &[f32], rounded: &[i32]) -> ([f32; N_WINDOWS], [f32; N_WINDOWS]) {
    use std::arch::x86_64::*;
    const HALF: i32 = ORI_WIN / 2;
    let mut sumx = [0.0f32; N_WINDOWS];
    let mut sumy = [0.0f32; N_WINDOWS];
    let lo = _mm256_set1_epi32(HALF);
    let hi = _mm256_set1_epi32(360 - HALF);
    let step = SURF_ORI_SEARCH_INC as i32;
    for g in 0..N_WINDOWS / LANES {
        let c0 = (g * LANES) as i32 * step;
        let centre = _mm256_setr_epi32(
            c0,
            c0 + step,
            c0 + 2 * step,
            c0 + 3 * step,
            c0 + 4 * step,
            c0 + 5 * step,
            c0 + 6 * step,
            c0 + 7 * step,
        );
        let mut sx = _mm256_setzero_ps();
        let mut sy = _mm256_setzero_ps();
        for ((&vx, &vy), &r) in x.iter().zip(y).zip(rounded) {
            let d = _mm256_abs_epi32(_mm256_sub_epi32(_mm256_set1_epi32(r), centre));
            let inside = _mm256_castsi256_ps(_mm256_or_si256(
                _mm256_cmpgt_epi32(lo, d),
                _mm256_cmpgt_epi32(d, hi),
            ));
            sx = _mm256_add_ps(sx, _mm256_and_ps(inside, _mm256_set1_ps(vx)));
            sy = _mm256_add_ps(sy, _mm256_and_ps(inside, _mm256_set1_ps(vy)));
        }
        // SAFETY: each destination holds LANES floats from g·LANES.
        unsafe {
            _mm256_storeu_ps(sumx.as_mut_ptr().add(g * LANES), sx);
            _mm256_storeu_ps(sumy.as_mut_ptr().add(g * LANES), sy);
        }
    }
    (sumx, sumy)
}

#[inline(always)]
fn window_sums_body(x: &[f32], y: &[f32], rounded: &[i32]) -> ([f32; N_WINDOWS], [f32; N_WINDOWS]) {
    const HALF: i32 = ORI_WIN / 2;
    let mut sumx = [0.0f32; N_WINDOWS];
    let mut sumy = [0.0f32; N_WINDOWS];
    for g in 0..N_WINDOWS / LANES {
        let centre: [i32; LANES] =
            std::array::from_fn(|l| ((g * LANES + l) * SURF_ORI_SEARCH_INC) as i32);
        let mut sx = [0.0f32; LANES];
        let mut sy = [0.0f32; LANES];
        for ((&vx, &vy), &r) in x.iter().zip(y).zip(rounded) {
            for l in 0..LANES {
                let d = (r.wrapping_sub(centre[l])).wrapping_abs();
                let inside = !(HALF..=360 - HALF).contains(&d);
                sx[l] += if inside { vx } else { 0.0 };
                sy[l] += if inside { vy } else { 0.0 };
            }
        }
        sumx[g * LANES..(g + 1) * LANES].copy_from_slice(&sx);
        sumy[g * LANES..(g + 1) * LANES].copy_from_slice(&sy);
    }
    (sumx, sumy)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::GrayImage;

    /// Naive twin of [`window_sums`]: OpenCV's loop, one window at a time,
    /// adding only the responses inside it.
    #[allow(clippy::manual_range_contains)] // OpenCV's expression, literally
    fn naive_window_sums(x: &[f32], y: &[f32], r: &[i32]) -> Vec<(f32, f32)> {
        (0..360)
            .step_by(SURF_ORI_SEARCH_INC)
            .map(|i| {
                let (mut sx, mut sy) = (0.0f32, 0.0f32);
                for k in 0..x.len() {
                    let d = (r[k] - i).abs();
                    if !(ORI_WIN / 2..=360 - ORI_WIN / 2).contains(&d) {
                        sx += x[k];
                        sy += y[k];
                    }
                }
                (sx, sy)
            })
            .collect()
    }

    proptest::proptest! {
        #[test]
        fn window_sums_match_naive(v in proptest::collection::vec((-1e3f32..1e3, -1e3f32..1e3, 0i32..=360), 0..113)) {
            let x: Vec<f32> = v.iter().map(|t| t.0).collect();
            let y: Vec<f32> = v.iter().map(|t| t.1).collect();
            let r: Vec<i32> = v.iter().map(|t| t.2).collect();
            let want: Vec<(u32, u32)> = naive_window_sums(&x, &y, &r).iter().map(|(a, b)| (a.to_bits(), b.to_bits())).collect();
            for (sx, sy) in [window_sums(&x, &y, &r), window_sums_body(&x, &y, &r)] {
                let got: Vec<(u32, u32)> = sx.iter().zip(&sy).map(|(a, b)| (a.to_bits(), b.to_bits())).collect();
                proptest::prop_assert_eq!(&got, &want);
            }
        }
    }

    #[test]
    fn the_disc_has_113_samples_with_gaussian_weights() {
        let s = OriSamples::new();
        assert_eq!(s.points.len(), 113);
        assert_eq!(s.points[0], (-6, 0));
        let centre = s.points.iter().position(|&p| p == (0, 0)).unwrap();
        let max = s.weights.iter().cloned().fold(0.0f32, f32::max);
        assert_eq!(s.weights[centre], max);
    }

    /// A horizontal ramp brightening to the right has its gradient along
    /// +x: angle 0 (or just below 360 from fastAtan2's rounding).
    #[test]
    fn a_ramp_points_along_its_gradient() {
        let (w, h) = (80usize, 80usize);
        let data = (0..w * h).map(|i| (i % w) as u8 * 3).collect();
        let img = GrayImage::from_vec(w, h, data).unwrap();
        let sum = Integral::new(&img);
        let mut scratch = OriScratch::default();
        let s = 20.0 * 1.2 / 9.0;
        let a = dominant_orientation(
            &sum,
            &OriSamples::new(),
            (40.0, 40.0),
            s,
            grad_wav_size(s),
            &mut scratch,
        )
        .unwrap();
        assert!(!(0.5..=359.5).contains(&a), "{a}");
        // The transposed ramp (brightening downwards) points along +y: 90°.
        let data = (0..w * h).map(|i| (i / w) as u8 * 3).collect();
        let sum = Integral::new(&GrayImage::from_vec(w, h, data).unwrap());
        let a = dominant_orientation(
            &sum,
            &OriSamples::new(),
            (40.0, 40.0),
            s,
            grad_wav_size(s),
            &mut scratch,
        )
        .unwrap();
        assert!((a - 90.0).abs() < 0.5, "{a}");
    }
}
