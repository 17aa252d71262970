//! The detector response: the scale-normalised determinant of the Hessian
//! (`DeterminantHessianResponse`, `kaze/AKAZEFeatures.cpp:591-645`;
//! `compute_derivative_kernels`, `kaze/nldiffusion_functions.cpp`).
//!
//! Each level's derivatives are taken from `L_σ` (its 5×5, σ = 1 blur, or
//! for level 0 the 9×9, σ = 1.6 blur) with Scharr-type kernels stretched to
//! the level's integer scale `s = sigma_size` (size `2s + 1`):
//!
//! - difference `[−1, 0, …, 0, 1]` (taps only at the ends, no `1/2s` factor);
//! - smoothing `[n, 0, …, 0, w·n, 0, …, 0, n]` with `w = 10/3` and
//!   `n = 1/(2s(w + 2))`, so that the taps sum to `1/(2s)`, which makes the
//!   stretched difference a derivative (its ends are `2s` apart);
//! - for `s = 1` OpenCV's normalised Scharr kernels `[−1, 0, 1]` and
//!   `[3, 10, 3]/32` (`getDerivKernels(…, 0, true)`).
//!
//! `Lx`, `Ly` are kept for the orientation and the descriptor; `Lxx`,
//! `Lxy`, `Lyy` are the same kernels applied again (to `Lx`, `Lx`, `Ly`), and
//! the response is `Ldet = (Lxx·Lyy − Lxy²)·s⁴` (the `s⁴` normalises the
//! two second derivatives for scale). All filters use `BORDER_REFLECT_101`,
//! through [`sep_filter_sparse`](crate::image::sep_filter_sparse)
//! (OpenCV's `sepFilter2D` bits, zero taps skipped); the second
//! derivatives are consumed row by row.

use super::evolution::BufferPool;
use crate::image::border::BorderMode;
use crate::image::float::FloatImage;
use crate::image::sep_filter_sparse::{for_row_bands, SparseRows};

/// The Scharr centre weight `w = 10/3` of `compute_derivative_kernels`.
const SCHARR_CENTRE: f32 = 10.0 / 3.0;

/// `compute_derivative_kernels(kx, ky, dx, dy, scale)`: the `(kx, ky)` pair
/// for the first derivative along x (`dx = true`) or y.
pub(crate) fn derivative_kernels(dx: bool, scale: usize) -> (Vec<f32>, Vec<f32>) {
    let (diff, smooth) = if scale == 1 {
        (
            vec![-1.0f32, 0.0, 1.0],
            vec![3.0f32 / 32.0, 10.0 / 32.0, 3.0 / 32.0],
        )
    } else {
        let ksize = 3 + 2 * (scale - 1);
        let norm = 1.0f32 / (2.0f32 * scale as f32 * (SCHARR_CENTRE + 2.0f32));
        let mut smooth = vec![0.0f32; ksize];
        smooth[0] = norm;
        smooth[ksize / 2] = SCHARR_CENTRE * norm;
        smooth[ksize - 1] = norm;
        let mut diff = vec![0.0f32; ksize];
        diff[0] = -1.0;
        diff[ksize - 1] = 1.0;
        (diff, smooth)
    };
    if dx {
        (diff, smooth)
    } else {
        (smooth, diff)
    }
}

/// `Lx`, `Ly` and `Ldet` of one level from its smoothed image, the
/// row-major `(data, w, h)` image `lsmooth`.
///
/// Two passes, each in bands over the pool: `Lx` and `Ly` side by side
/// (kept for the orientation and the descriptor), then `Lxx`, `Lxy` and
/// `Lyy` row by row and the determinant of each row while those rows are in
/// the cache, so the second derivatives are never stored whole. Every
/// sample is the sum `sepFilter2D` computes, so neither the fusion nor the
/// bands change a bit.
pub(crate) fn hessian_response(
    lsmooth: (&[f32], usize, usize),
    sigma_size: usize,
    pool: &BufferPool,
) -> (FloatImage, FloatImage, FloatImage) {
    let (w, h) = (lsmooth.1, lsmooth.2);
    let (dxx, dxy) = derivative_kernels(true, sigma_size);
    let (dyx, dyy) = derivative_kernels(false, sigma_size);
    fn filter<'a>(
        src: (&'a [f32], usize, usize),
        kx: &[f32],
        ky: &[f32],
        y0: usize,
    ) -> SparseRows<'a> {
        SparseRows::new(src, kx, ky, BorderMode::Reflect101, y0)
            .expect("a non-empty level and kernels")
    }
    let (mut lx, mut ly) = (pool.take(w * h), pool.take(w * h));
    for_row_bands(w, h, sigma_size, [&mut lx, &mut ly], |rows, [bx, by]| {
        let mut fx = filter(lsmooth, &dxx, &dxy, rows.start);
        let mut fy = filter(lsmooth, &dyx, &dyy, rows.start);
        for (rx, ry) in bx.chunks_exact_mut(w).zip(by.chunks_exact_mut(w)) {
            fx.next_row(rx);
            fy.next_row(ry);
        }
    });
    let s2 = sigma_size * sigma_size;
    let quat = (s2 * s2) as f32;
    let mut det = pool.take(w * h);
    for_row_bands(w, h, sigma_size, [&mut det], |rows, [band]| {
        let mut fxx = filter((&lx, w, h), &dxx, &dxy, rows.start);
        let mut fxy = filter((&lx, w, h), &dyx, &dyy, rows.start);
        let mut fyy = filter((&ly, w, h), &dyx, &dyy, rows.start);
        let mut rows3 = vec![0.0f32; 3 * w];
        for out in band.chunks_exact_mut(w) {
            let (xx, rest) = rows3.split_at_mut(w);
            let (xy, yy) = rest.split_at_mut(w);
            fxx.next_row(xx);
            fxy.next_row(xy);
            fyy.next_row(yy);
            determinant_row(xx, yy, xy, quat, out);
        }
    });
    let image = |d: Vec<f32>| FloatImage::from_vec(w, h, d).expect("w·h pixels");
    (image(lx), image(ly), image(det))
}

/// `compute_determinant`: `(Lxx·Lyy − Lxy²)·s⁴` on one row.
#[inline]
fn determinant_row(xx: &[f32], yy: &[f32], xy: &[f32], quat: f32, out: &mut [f32]) {
    for (o, ((&a, &b), &c)) in out.iter_mut().zip(xx.iter().zip(yy).zip(xy)) {
        *o = (a * b - c * c) * quat;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::sep_filter::sep_filter2d;
    use proptest::prelude::*;

    /// Naive twin: five whole `sepFilter2D` images, then the determinant.
    fn naive(ls: &FloatImage, s: usize) -> (FloatImage, FloatImage, FloatImage) {
        let (dxx, dxy) = derivative_kernels(true, s);
        let (dyx, dyy) = derivative_kernels(false, s);
        let f = |src: &FloatImage, kx: &[f32], ky: &[f32]| {
            sep_filter2d(src, kx, ky, 0.0, BorderMode::Reflect101).unwrap()
        };
        let lx = f(ls, &dxx, &dxy);
        let ly = f(ls, &dyx, &dyy);
        let (lxx, lxy, lyy) = (f(&lx, &dxx, &dxy), f(&lx, &dyx, &dyy), f(&ly, &dyx, &dyy));
        let quat = ((s * s) * (s * s)) as f32;
        let det: Vec<f32> = (0..lx.data().len())
            .map(|i| (lxx.data()[i] * lyy.data()[i] - lxy.data()[i] * lxy.data()[i]) * quat)
            .collect();
        let det = FloatImage::from_vec(ls.width(), ls.height(), det).unwrap();
        (lx, ly, det)
    }

    fn image(w: usize, h: usize, seed: u64) -> FloatImage {
        crate::image::test_float_image(w, h, seed, |s| (s >> 40) as f32 / (1u64 << 24) as f32)
    }

    proptest! {
        /// The fused, banded response equals the five whole filters' bits
        /// on one and two threads.
        #[test]
        fn fused_response_matches_whole_filters(w in 1usize..120, h in 1usize..90, s in 1usize..6,
                                                seed in any::<u64>()) {
            let ls = image(w, h, seed);
            let want = naive(&ls, s);
            let bits = |im: &FloatImage| im.data().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            for threads in [1, 2] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let got = pool.install(|| hessian_response((ls.data(), w, h), s, &BufferPool::default()));
                prop_assert_eq!(bits(&got.0), bits(&want.0));
                prop_assert_eq!(bits(&got.1), bits(&want.1));
                prop_assert_eq!(bits(&got.2), bits(&want.2));
            }
        }
    }

    #[test]
    fn kernels_of_scale_three() {
        let (kx, ky) = derivative_kernels(true, 3);
        assert_eq!(kx, [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        let n = 1.0f32 / (6.0 * (10.0f32 / 3.0 + 2.0));
        assert_eq!(ky, [n, 0.0, 0.0, 10.0f32 / 3.0 * n, 0.0, 0.0, n]);
        let (sx, sy) = derivative_kernels(false, 3);
        assert_eq!((sx, sy), (ky, kx));
    }

    #[test]
    fn smoothing_taps_sum_to_one_over_twice_the_scale() {
        for s in 2..6 {
            let (_, k) = derivative_kernels(true, s);
            let sum: f32 = k.iter().sum();
            assert!((sum - 0.5 / s as f32).abs() < 1e-6);
        }
    }
}
