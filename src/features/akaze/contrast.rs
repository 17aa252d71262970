//! The contrast factor `k` of the diffusivity (`compute_kcontrast`,
//! `kaze/AKAZEFeatures.cpp:302`).
//!
//! `k` separates "edges" (gradients well above `k`, where diffusion stops)
//! from "noise" (gradients below it, smoothed away). AKAZE takes it from
//! the image itself: the 70th percentile of the gradient magnitude of a
//! lightly smoothed copy.
//!
//! 1. `|∇L|` at every interior pixel (the one-pixel frame is skipped) from
//!    Scharr derivatives of the 5×5, σ = 1 blur; `h_max` its maximum (a flat
//!    image has `h_max = 0` and gets `k = 0.03`);
//! 2. each magnitude scaled by `(nbins − 1)/h_max` (`f32`) and truncated to
//!    a bin of a 300-bin histogram;
//! 3. bin 0 is "background": the threshold is `⌊(N − hist₀)·0.7⌋` elements
//!    (`f32` product, truncated);
//! 4. `k = h_max·b/nbins` for the first bin `b ≥ 1` at which the running
//!    count of bins `1..b−1` reaches the threshold, 0.03 if none does.

use crate::image::float::FloatImage;

/// `kcontrast_percentile`: the percentile of gradient magnitudes taken as `k`.
pub(crate) const KCONTRAST_PERCENTILE: f32 = 0.7;
/// `kcontrast_nbins`: histogram bins over `[0, h_max]`.
pub(crate) const KCONTRAST_NBINS: usize = 300;
/// The value `compute_kcontrast` returns for a flat image or when no bin
/// reaches the percentile.
const KCONTRAST_FALLBACK: f32 = 0.03;

/// `compute_kcontrast(Lx, Ly, perc, nbins)`.
pub(crate) fn compute_kcontrast(lx: &FloatImage, ly: &FloatImage, perc: f32, nbins: usize) -> f32 {
    let (w, h) = (lx.width(), lx.height());
    if w < 3 || h < 3 {
        return KCONTRAST_FALLBACK;
    }
    let mut modg = Vec::with_capacity((w - 2) * (h - 2));
    let mut hmax = 0.0f32;
    for y in 1..h - 1 {
        let (rx, ry) = (&lx.row(y)[1..w - 1], &ly.row(y)[1..w - 1]);
        for (&gx, &gy) in rx.iter().zip(ry) {
            let dist = (gx * gx + gy * gy).sqrt();
            modg.push(dist);
            hmax = hmax.max(dist);
        }
    }
    if hmax == 0.0 {
        return KCONTRAST_FALLBACK;
    }
    // `modgs *= (nbins - 1) / hmax`: an int over a float, then convertTo's
    // float multiply (plus a zero offset).
    let scale = (nbins - 1) as f32 / hmax;
    let mut hist = vec![0i32; nbins];
    for &m in &modg {
        let bin = (m * scale + 0.0) as usize;
        hist[bin.min(nbins - 1)] += 1;
    }
    let total = modg.len() as i32;
    let nthreshold = ((total - hist[0]) as f32 * perc) as i32;
    let mut nelements = 0;
    for (k, &count) in hist.iter().enumerate().skip(1) {
        if nelements >= nthreshold {
            return hmax * k as f32 / nbins as f32;
        }
        nelements += count;
    }
    KCONTRAST_FALLBACK
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_image_gives_the_fallback() {
        let z = FloatImage::filled(10, 10, 0.0);
        assert_eq!(compute_kcontrast(&z, &z, 0.7, 300), 0.03);
    }

    #[test]
    fn percentile_in_the_last_bin_gives_the_fallback() {
        // Every interior magnitude is 1, so all land in the last bin; OpenCV
        // only returns when a later bin is visited, so it falls back to 0.03.
        let gx = FloatImage::filled(8, 8, 1.0);
        let gy = FloatImage::filled(8, 8, 0.0);
        assert_eq!(compute_kcontrast(&gx, &gy, 0.7, 300), 0.03);
    }

    #[test]
    fn two_level_gradient() {
        // 36 interior pixels: 30 of magnitude 0.5 (bin ⌊149.5⌋ = 149) and 6
        // of 1. The threshold ⌊36·0.7⌋ = 25 is reached once bin 149 is
        // counted, so the answer is the next bin: k = 1·150/300.
        let mut gx = FloatImage::filled(8, 8, 1.0);
        for (i, v) in gx.data_mut().iter_mut().enumerate() {
            let (x, y) = (i % 8, i / 8);
            if (1..7).contains(&x) && (1..6).contains(&y) {
                *v = 0.5;
            }
        }
        let gy = FloatImage::filled(8, 8, 0.0);
        assert_eq!(compute_kcontrast(&gx, &gy, 0.7, 300), 150.0 / 300.0);
    }
}
