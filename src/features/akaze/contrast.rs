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

use super::evolution::scharr_rows;
use crate::image::sep_filter_sparse::for_row_bands;

/// `kcontrast_percentile`: the percentile of gradient magnitudes taken as `k`.
pub(crate) const KCONTRAST_PERCENTILE: f32 = 0.7;
/// `kcontrast_nbins`: histogram bins over `[0, h_max]`.
pub(crate) const KCONTRAST_NBINS: usize = 300;
/// The value `compute_kcontrast` returns for a flat image or when no bin
/// reaches the percentile.
const KCONTRAST_FALLBACK: f32 = 0.03;

/// `compute_kcontrast(Scharr_x(ls), Scharr_y(ls), perc, nbins)` of the
/// row-major `(data, w, h)` image `ls`, with `modg` (`w·h` values) as
/// scratch for the magnitudes.
///
/// The derivatives are taken row by row and only their magnitudes stored
/// (in bands over the pool; the maximum of the bands' maxima is the
/// maximum in any order), so the result is that of the whole Scharr images.
pub(crate) fn compute_kcontrast_smoothed(
    ls: (&[f32], usize, usize),
    perc: f32,
    nbins: usize,
    modg: &mut [f32],
) -> f32 {
    let (w, h) = (ls.1, ls.2);
    if w < 3 || h < 3 {
        return KCONTRAST_FALLBACK;
    }
    let maxima = for_row_bands(w, h, 1, [&mut modg[..w * h]], |rows, [band]| {
        let (mut sx, mut sy) = scharr_rows(ls, rows.start);
        let (mut gx, mut gy) = (vec![0.0f32; w], vec![0.0f32; w]);
        let mut hmax = 0.0f32;
        for (y, out) in rows.zip(band.chunks_exact_mut(w)) {
            sx.next_row(&mut gx);
            sy.next_row(&mut gy);
            if y == 0 || y == h - 1 {
                continue;
            }
            let (gx, gy) = (&gx[1..w - 1], &gy[1..w - 1]);
            for ((m, &x), &y) in out[1..w - 1].iter_mut().zip(gx).zip(gy) {
                let dist = (x * x + y * y).sqrt();
                *m = dist;
                hmax = hmax.max(dist);
            }
        }
        hmax
    });
    let hmax = maxima.into_iter().fold(0.0f32, f32::max);
    percentile(&modg[..w * h], w, h, hmax, perc, nbins)
}

/// Steps 2–4 on the interior magnitudes of the `w × h` array `modg`
/// (`w, h ≥ 3`), whose maximum is `hmax`.
fn percentile(modg: &[f32], w: usize, h: usize, hmax: f32, perc: f32, nbins: usize) -> f32 {
    if hmax == 0.0 {
        return KCONTRAST_FALLBACK;
    }
    // `modgs *= (nbins - 1) / hmax`: an int over a float, then convertTo's
    // float multiply (plus a zero offset).
    let scale = (nbins - 1) as f32 / hmax;
    let mut hist = vec![0i32; nbins];
    for row in modg.chunks_exact(w).skip(1).take(h - 2) {
        for &m in &row[1..w - 1] {
            let bin = (m * scale + 0.0) as usize;
            hist[bin.min(nbins - 1)] += 1;
        }
    }
    let total = ((w - 2) * (h - 2)) as i32;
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
    use crate::image::border::BorderMode;
    use crate::image::float::FloatImage;
    use crate::image::sep_filter::sep_filter2d;
    use proptest::prelude::*;

    /// Naive twin: `compute_kcontrast(Lx, Ly, perc, nbins)` on whole
    /// gradient images, as OpenCV writes it.
    fn compute_kcontrast(lx: &FloatImage, ly: &FloatImage, perc: f32, nbins: usize) -> f32 {
        let (w, h) = (lx.width(), lx.height());
        if w < 3 || h < 3 {
            return KCONTRAST_FALLBACK;
        }
        let mut modg = vec![0.0f32; w * h];
        let mut hmax = 0.0f32;
        for y in 1..h - 1 {
            for x in 1..w - 1 {
                let (gx, gy) = (lx.row(y)[x], ly.row(y)[x]);
                let dist = (gx * gx + gy * gy).sqrt();
                modg[y * w + x] = dist;
                hmax = hmax.max(dist);
            }
        }
        percentile(&modg, w, h, hmax, perc, nbins)
    }

    proptest! {
        /// The fused, banded factor equals the one of whole Scharr images.
        #[test]
        fn fused_matches_whole_images(w in 1usize..90, h in 1usize..70, seed in any::<u64>()) {
            let mut s = seed;
            let data: Vec<f32> = (0..w * h).map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (s >> 40) as f32 / (1u64 << 24) as f32
            }).collect();
            let ls = FloatImage::from_vec(w, h, data).unwrap();
            let b = BorderMode::Reflect101;
            let gx = sep_filter2d(&ls, &[-1.0, 0.0, 1.0], &[3.0, 10.0, 3.0], 0.0, b).unwrap();
            let gy = sep_filter2d(&ls, &[3.0, 10.0, 3.0], &[-1.0, 0.0, 1.0], 0.0, b).unwrap();
            let want = compute_kcontrast(&gx, &gy, KCONTRAST_PERCENTILE, KCONTRAST_NBINS);
            for threads in [1, 2] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let mut modg = vec![0.0f32; w * h];
                let got = pool.install(|| compute_kcontrast_smoothed((ls.data(), w, h),
                    KCONTRAST_PERCENTILE, KCONTRAST_NBINS, &mut modg));
                prop_assert_eq!(got.to_bits(), want.to_bits());
            }
        }
    }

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
