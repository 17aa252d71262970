//! SIFT step 2: the Gaussian and difference-of-Gaussian pyramids.
//!
//! # Algorithm (`buildGaussianPyramid`, `buildDoGPyramid`, `sift.dispatch.cpp`)
//! With `s` layers per octave (`nOctaveLayers`, default 3) and `k = 2^(1/s)`:
//! 1. octave count `cvRound(log(min(W, H)) / log 2 − 2) − first_octave`,
//!    `W × H` being the base image (so the doubled image for detection);
//! 2. each octave holds `s + 3` images. Image 0 of octave 0 is the base;
//!    image 0 of octave `o > 0` is image `s` of octave `o − 1` halved with
//!    `INTER_NEAREST` (which has twice the base σ);
//! 3. image `i > 0` is image `i − 1` blurred incrementally with
//!    `σᵢ = sqrt((kⁱ·σ)² − (kⁱ⁻¹·σ)²)`, in double (σ₁…σ₅ = 1.2263, 1.5450,
//!    1.9466, 2.4525, 3.0900 for σ = 1.6; kernel lengths 11, 13, 17, 21, 27);
//! 4. DoG image `i` of octave `o` is `G[o][i + 1] − G[o][i]`, `s + 2` per
//!    octave: computed row by row inside the extrema scan
//!    ([`extrema`](super::extrema)), never stored whole.
//!
//! `kⁱ` is `std::pow(k, i)` as OpenCV writes it (libm `pow`, which is exact
//! to well under a float ulp of the resulting kernel taps).

use crate::error::{Error, Result};
use crate::image::fastmath::cv_round_f64;
use crate::image::filter_f32::gaussian_blur_f32;
use crate::image::float::FloatImage;
use crate::image::resize_f32::resize_nearest_f32;

/// The incremental blur of each image of an octave (`sig[]`); entry 0 is σ.
pub(crate) fn layer_sigmas(n_layers: usize, sigma: f64) -> Vec<f64> {
    let k = libm::pow(2.0, 1.0 / n_layers as f64);
    let mut sig = vec![sigma; n_layers + 3];
    for (i, s) in sig.iter_mut().enumerate().skip(1) {
        let sig_prev = libm::pow(k, (i - 1) as f64) * sigma;
        let sig_total = sig_prev * k;
        *s = (sig_total * sig_total - sig_prev * sig_prev).sqrt();
    }
    sig
}

/// `cvRound(log(min(w, h)) / log 2 − 2) − first_octave`, at least 0.
pub(crate) fn octave_count(width: usize, height: usize, first_octave: i32) -> usize {
    let m = width.min(height) as f64;
    (cv_round_f64(libm::log(m) / libm::log(2.0) - 2.0) - first_octave).max(0) as usize
}

/// The Gaussian pyramid: `n_octaves · (n_layers + 3)` images, octave-major.
///
/// Fails if an octave would be empty (only reachable through `compute` with
/// keypoints of an absurd octave; OpenCV asserts there).
pub(crate) fn gaussian_pyramid(
    base: FloatImage,
    n_octaves: usize,
    n_layers: usize,
    sigma: f64,
) -> Result<Vec<FloatImage>> {
    let sig = layer_sigmas(n_layers, sigma);
    let per = n_layers + 3;
    let mut pyr: Vec<FloatImage> = Vec::with_capacity(n_octaves * per);
    let mut base = Some(base);
    for o in 0..n_octaves {
        for (i, &s) in sig.iter().enumerate() {
            let img = if o == 0 && i == 0 {
                base.take().expect("the base is used once")
            } else if i == 0 {
                let src = &pyr[(o - 1) * per + n_layers];
                let (w, h) = (src.width() / 2, src.height() / 2);
                if w == 0 || h == 0 {
                    return Err(Error::invalid(format!(
                        "SIFT octave {o} would be empty ({}x{} halved)",
                        src.width(),
                        src.height()
                    )));
                }
                resize_nearest_f32(src, w, h)
            } else {
                gaussian_blur_f32(&pyr[o * per + i - 1], s)
            };
            pyr.push(img);
        }
    }
    Ok(pyr)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::kernel::gaussian_ksize;

    #[test]
    fn sigma_schedule_and_kernel_sizes_match_opencv() {
        let sig = layer_sigmas(3, 1.6);
        let expect = [1.6, 1.2263, 1.5450, 1.9466, 2.4525, 3.0900];
        for (s, e) in sig.iter().zip(expect) {
            assert!((s - e).abs() < 1e-4, "{s} vs {e}");
        }
        let sizes: Vec<usize> = sig[1..].iter().map(|&s| gaussian_ksize(s, false)).collect();
        assert_eq!(sizes, vec![11, 13, 17, 21, 27]);
    }

    #[test]
    fn octave_counts() {
        // 640x480 doubled: log2(960) − 2 = 7.9 → 8, plus one for octave −1.
        assert_eq!(octave_count(1280, 960, -1), 9);
        assert_eq!(octave_count(48, 48, -1), 5);
        assert_eq!(octave_count(2, 2, -1), 0);
    }

    #[test]
    fn pyramid_shapes() {
        let base = FloatImage::filled(40, 30, 1.0);
        let pyr = gaussian_pyramid(base, 3, 3, 1.6).unwrap();
        assert_eq!(pyr.len(), 18);
        assert_eq!((pyr[6].width(), pyr[6].height()), (20, 15));
        assert_eq!((pyr[12].width(), pyr[12].height()), (10, 7));
        assert!(pyr.windows(2).all(|g| g[0].width() != g[1].width()
            || g[0]
                .data()
                .iter()
                .zip(g[1].data())
                .all(|(a, b)| (a - b).abs() < 1e-4)));
    }
}
