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
//! through [`sep_filter2d_sparse`] (OpenCV's `sepFilter2D` bits, zero taps
//! skipped).

use crate::image::border::BorderMode;
use crate::image::float::FloatImage;
use crate::image::sep_filter_sparse::sep_filter2d_sparse;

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

/// `Lx`, `Ly` and `Ldet` of one level from its smoothed image.
pub(crate) fn hessian_response(
    lsmooth: &FloatImage,
    sigma_size: usize,
) -> (FloatImage, FloatImage, FloatImage) {
    let (dxx, dxy) = derivative_kernels(true, sigma_size);
    let (dyx, dyy) = derivative_kernels(false, sigma_size);
    let f = |src: &FloatImage, kx: &[f32], ky: &[f32]| {
        sep_filter2d_sparse(src, kx, ky, BorderMode::Reflect101)
            .expect("a non-empty level and kernels")
    };
    // Two independent chains (each filter is deterministic, so running
    // them on two threads changes nothing).
    let ((lx, lxx, lxy), (ly, lyy)) = rayon::join(
        || {
            let lx = f(lsmooth, &dxx, &dxy);
            let (lxx, lxy) = rayon::join(|| f(&lx, &dxx, &dxy), || f(&lx, &dyx, &dyy));
            (lx, lxx, lxy)
        },
        || {
            let ly = f(lsmooth, &dyx, &dyy);
            let lyy = f(&ly, &dyx, &dyy);
            (ly, lyy)
        },
    );
    let s2 = sigma_size * sigma_size;
    let quat = (s2 * s2) as f32;
    let det: Vec<f32> = lxx
        .data()
        .iter()
        .zip(lyy.data())
        .zip(lxy.data())
        .map(|((&xx, &yy), &xy)| (xx * yy - xy * xy) * quat)
        .collect();
    let ldet = FloatImage::from_vec(lx.width(), lx.height(), det).expect("same size");
    (lx, ly, ldet)
}

#[cfg(test)]
mod tests {
    use super::*;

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
