//! Image derivatives: `cv::Sobel` and `cv::Scharr`, for 8-bit images
//! (16-bit output) and `f32` images.
//!
//! # Algorithm (`imgproc/src/deriv.cpp`, OpenCV 4.10)
//! A derivative of order `dx` in x and `dy` in y is a separable filter
//! (`getDerivKernels`, not normalised):
//! - **Sobel**, aperture `ksize` (odd, 1..=31; `ksize = 1` means 3 along an
//!   axis that is differentiated and 1 along the other): a smoothing kernel
//!   of order 0 is the binomial row `C(ksize − 1, i)`, e.g. `(1, 2, 1)`,
//!   `(1, 4, 6, 4, 1)`; each derivative order replaces one binomial
//!   convolution by the difference `(−1, 1)`, e.g. `(−1, 0, 1)`,
//!   `(1, −2, 1)`, `(−1, −2, 0, 2, 1)` (`getSobelKernels`' two loops);
//! - **Scharr** (3×3, first order only, `ksize = FILTER_SCHARR = −1`):
//!   `(3, 10, 3)` to smooth and `(−1, 0, 1)` to differentiate.
//!
//! `scale ≠ 1` multiplies the smoothing kernel (the x kernel when `dx = 0`,
//! otherwise the y kernel) as OpenCV's `kx *= scale` does (`f32` product),
//! and the image is filtered with `sepFilter2D(…, delta, border)` —
//! [`super::sep_filter`], whose module docs give the summation order that
//! makes the `f32` result bit-exact.
//!
//! For 8-bit images with integer kernels (any `scale` that keeps them
//! integral) OpenCV filters in exact 32-bit integers and saturates to
//! `i16`; [`sobel_u8`] and [`scharr_u8`] reproduce that path and refuse the
//! others (a non-integral scale or delta), which OpenCV computes in float.
//!
//! # OpenCV parity
//! `tests/primitives.rs` compares `cv2.Sobel` / `cv2.Scharr` bit for bit on
//! odd sizes, every border mode, `ksize` 1, 3, 5, 7 and Scharr, first and
//! second orders, with and without `scale` and `delta`.
//!
//! # Example
//! ```
//! use vpr::image::border::BorderMode;
//! use vpr::image::deriv::sobel_u8;
//! use vpr::image::GrayImage;
//!
//! let ramp = GrayImage::from_vec(4, 3, (0..12).map(|i| (i % 4) as u8 * 10).collect())?;
//! let gx = sobel_u8(&ramp, 1, 0, 3, 1.0, 0.0, BorderMode::Reflect101)?;
//! // Interior: (−1, 0, 1) across, (1, 2, 1) down: 4·(20 − 0) = 80.
//! assert_eq!(gx.get(1, 1), 80);
//! # Ok::<(), vpr::error::Error>(())
//! ```

use super::border::BorderMode;
use super::float::FloatImage;
pub use super::sep_filter::ImageI16;
use super::sep_filter::{sep_filter2d, sep_filter2d_u8_i16};
use super::GrayImage;
use crate::error::{Error, Result};

/// `FILTER_SCHARR`: the `ksize` that selects the Scharr kernels.
pub const FILTER_SCHARR: i32 = -1;
/// Largest Sobel aperture OpenCV accepts.
const SOBEL_MAX_KSIZE: i32 = 31;

/// `getDerivKernels(kx, ky, dx, dy, ksize, false, CV_32S)` as integers.
///
/// Fails with OpenCV's conditions: `ksize` odd in 1..=31 or
/// [`FILTER_SCHARR`]; `dx + dy > 0`; each order below its kernel length;
/// Scharr only for `dx + dy = 1`.
pub fn deriv_kernels(dx: usize, dy: usize, ksize: i32) -> Result<(Vec<i32>, Vec<i32>)> {
    if ksize == FILTER_SCHARR {
        if dx + dy != 1 {
            return Err(Error::invalid("Scharr: dx + dy must be 1"));
        }
        let k = |order: usize| {
            if order == 0 {
                vec![3, 10, 3]
            } else {
                vec![-1, 0, 1]
            }
        };
        return Ok((k(dx), k(dy)));
    }
    if ksize % 2 == 0 || !(1..=SOBEL_MAX_KSIZE).contains(&ksize) {
        return Err(Error::invalid(format!(
            "Sobel: ksize must be odd in 1..=31 or -1 (Scharr), got {ksize}"
        )));
    }
    if dx + dy == 0 {
        return Err(Error::invalid("Sobel: dx + dy must be positive"));
    }
    let axis = |order: usize| -> Result<Vec<i32>> {
        let n = if ksize == 1 && order > 0 {
            3
        } else {
            ksize as usize
        };
        if n <= order {
            return Err(Error::invalid(format!(
                "Sobel: derivative order {order} needs ksize > {order}"
            )));
        }
        if n == 1 {
            return Ok(vec![1]);
        }
        // getSobelKernels: n − order − 1 binomial smoothings, then `order`
        // differences, each an in-place pass over n + 1 entries.
        let mut k = vec![0i32; n + 1];
        k[0] = 1;
        for _ in 0..n - order - 1 {
            let mut old = k[0];
            for j in 1..=n {
                let new = k[j] + k[j - 1];
                k[j - 1] = old;
                old = new;
            }
        }
        for _ in 0..order {
            let mut old = -k[0];
            for j in 1..=n {
                let new = k[j - 1] - k[j];
                k[j - 1] = old;
                old = new;
            }
        }
        k.truncate(n);
        Ok(k)
    };
    Ok((axis(dx)?, axis(dy)?))
}

/// The kernels as `f32`, with `scale` applied to the smoothing one as
/// OpenCV's `kx *= scale` (`convertTo` with a `float` factor: `k·s + 0`).
fn float_kernels(dx: usize, dy: usize, ksize: i32, scale: f64) -> Result<(Vec<f32>, Vec<f32>)> {
    let (kx, ky) = deriv_kernels(dx, dy, ksize)?;
    let mut fx: Vec<f32> = kx.iter().map(|&v| v as f32).collect();
    let mut fy: Vec<f32> = ky.iter().map(|&v| v as f32).collect();
    if scale != 1.0 {
        let s = scale as f32;
        let k = if dx == 0 { &mut fx } else { &mut fy };
        k.iter_mut().for_each(|v| *v = *v * s + 0.0);
    }
    Ok((fx, fy))
}

/// `cv::Sobel(src, dst, CV_32F, dx, dy, ksize, scale, delta, border)` on an
/// `f32` image (`ksize = FILTER_SCHARR` gives [`scharr_f32`]).
pub fn sobel_f32(
    src: &FloatImage,
    dx: usize,
    dy: usize,
    ksize: i32,
    scale: f64,
    delta: f64,
    border: BorderMode,
) -> Result<FloatImage> {
    let (kx, ky) = float_kernels(dx, dy, ksize, scale)?;
    sep_filter2d(src, &kx, &ky, delta, border)
}

/// `cv::Scharr(src, dst, CV_32F, dx, dy, scale, delta, border)` on an `f32` image.
pub fn scharr_f32(
    src: &FloatImage,
    dx: usize,
    dy: usize,
    scale: f64,
    delta: f64,
    border: BorderMode,
) -> Result<FloatImage> {
    sobel_f32(src, dx, dy, FILTER_SCHARR, scale, delta, border)
}

/// `cv::Sobel(src, dst, CV_16S, dx, dy, ksize, scale, delta, border)` on an
/// 8-bit image (`ksize = FILTER_SCHARR` gives [`scharr_u8`]).
///
/// Fails, besides the kernel conditions of [`deriv_kernels`], when `scale`
/// or `delta` is not an integer (OpenCV's float path, not reproduced).
pub fn sobel_u8(
    src: &GrayImage,
    dx: usize,
    dy: usize,
    ksize: i32,
    scale: f64,
    delta: f64,
    border: BorderMode,
) -> Result<ImageI16> {
    let (mut kx, mut ky) = deriv_kernels(dx, dy, ksize)?;
    if scale.fract() != 0.0 || !scale.is_finite() || scale.abs() > i16::MAX as f64 {
        return Err(Error::invalid(format!(
            "8-bit Sobel: scale {scale} is not an integer (OpenCV's float path is not reproduced)"
        )));
    }
    let s = scale as i32;
    let k = if dx == 0 { &mut kx } else { &mut ky };
    k.iter_mut().for_each(|v| *v *= s);
    sep_filter2d_u8_i16(src, &kx, &ky, delta, border)
}

/// `cv::Scharr(src, dst, CV_16S, dx, dy, scale, delta, border)` on an 8-bit image.
pub fn scharr_u8(
    src: &GrayImage,
    dx: usize,
    dy: usize,
    scale: f64,
    delta: f64,
    border: BorderMode,
) -> Result<ImageI16> {
    sobel_u8(src, dx, dy, FILTER_SCHARR, scale, delta, border)
}

/// The 3×3 Sobel pair `(∂x, ∂y)` at column `j` of three consecutive rows,
/// without any border: `∂x` is `(−1, 0, 1)` across and `(1, 2, 1)` down,
/// `∂y` the transpose, in exact `i32`.
///
/// This is the same integer value `cv::Sobel(…, CV_16S, 1, 0, 3)` gives
/// inside an image, written for callers that need it at a few points of a
/// larger buffer rather than over an image: ORB's `HarrisResponses`
/// (`orb.cpp`) computes it inline on the 7×7 block around each keypoint
/// and never calls `cv::Sobel`, so there is no border to reproduce.
///
/// # Panics
/// If `j == 0` or `j + 1` is outside a row.
#[inline(always)]
pub(crate) fn sobel_3x3(up: &[i32], mid: &[i32], dn: &[i32], j: usize) -> (i32, i32) {
    let ix = (mid[j + 1] - mid[j - 1]) * 2 + (up[j + 1] - up[j - 1]) + (dn[j + 1] - dn[j - 1]);
    let iy = (dn[j] - up[j]) * 2 + (dn[j - 1] - up[j - 1]) + (dn[j + 1] - up[j + 1]);
    (ix, iy)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernels_match_get_deriv_kernels() {
        assert_eq!(
            deriv_kernels(1, 0, 3).unwrap(),
            (vec![-1, 0, 1], vec![1, 2, 1])
        );
        assert_eq!(deriv_kernels(1, 0, 1).unwrap(), (vec![-1, 0, 1], vec![1]));
        assert_eq!(deriv_kernels(0, 2, 5).unwrap().1, vec![1, 0, -2, 0, 1]);
        assert_eq!(deriv_kernels(1, 1, 5).unwrap().0, vec![-1, -2, 0, 2, 1]);
        assert_eq!(
            deriv_kernels(0, 1, 7).unwrap(),
            (vec![1, 6, 15, 20, 15, 6, 1], vec![-1, -4, -5, 0, 5, 4, 1])
        );
        assert_eq!(
            deriv_kernels(0, 1, FILTER_SCHARR).unwrap(),
            (vec![3, 10, 3], vec![-1, 0, 1])
        );
        assert!(deriv_kernels(2, 0, 1).is_ok());
        assert!(deriv_kernels(3, 0, 3).is_err());
        assert!(deriv_kernels(1, 1, FILTER_SCHARR).is_err());
        assert!(deriv_kernels(1, 0, 4).is_err());
        assert!(deriv_kernels(0, 0, 3).is_err());
    }

    #[test]
    fn point_sobel_is_the_interior_of_sobel_u8() {
        let img =
            GrayImage::from_vec(5, 4, (0..20).map(|i| (i * 37 % 251) as u8).collect()).unwrap();
        let gx = sobel_u8(&img, 1, 0, 3, 1.0, 0.0, BorderMode::Reflect101).unwrap();
        let gy = sobel_u8(&img, 0, 1, 3, 1.0, 0.0, BorderMode::Reflect101).unwrap();
        let row = |y: usize| img.row(y).iter().map(|&v| v as i32).collect::<Vec<_>>();
        for y in 1..3 {
            for x in 1..4 {
                let (ix, iy) = sobel_3x3(&row(y - 1), &row(y), &row(y + 1), x);
                assert_eq!((ix, iy), (gx.get(x, y) as i32, gy.get(x, y) as i32));
            }
        }
    }
}
