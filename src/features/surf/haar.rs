//! SURF's box filters: Haar-like patterns evaluated on the integral image.
//!
//! # Algorithm (`surf.cpp`, `resizeHaarPattern` and `calcHaarPattern`)
//! A pattern is a list of boxes `(x₁, y₁, x₂, y₂, w)` laid out for a base
//! size (9 for the Hessian, 4 for the orientation wavelets). Scaled to size
//! `n` with `ratio = (float)n / base`:
//! 1. every corner is `cvRound(ratio·c)` (`f32` product, ties to even): this
//!    is the rounding that keeps the scaled pattern symmetric about its
//!    centre, which Ian Mahon's revision of `surf.cpp` introduced;
//! 2. the weight is divided by the rounded box's area, in `f32`:
//!    `w / ((float)(x₂ − x₁)·(y₂ − y₁))`, so each box contributes its mean;
//! 3. a box sum is the four-corner integral lookup `S(p₀) + S(p₃) − S(p₁) −
//!    S(p₂)` in 32-bit integers, multiplied by the weight in `f32`, and the
//!    products are summed in `f64` before one cast to `f32`.
//!
//! The box corners are stored as offsets from the pattern's top-left corner
//! in the integral image ([`Integral`]), whose rows have `W + 1` entries.

use crate::image::GrayImage;

/// The integral image as SURF reads it: `(H + 1) × (W + 1)` sums, row-major.
pub(crate) struct Integral {
    sums: crate::image::integral::Integral,
    /// `H + 1`.
    pub(crate) rows: usize,
    /// `W + 1`, the row stride.
    pub(crate) cols: usize,
}

impl Integral {
    /// `integral(img, sum, CV_32S)`.
    pub(crate) fn new(img: &GrayImage) -> Integral {
        Integral {
            sums: crate::image::integral::Integral::new(img),
            rows: img.height() + 1,
            cols: img.width() + 1,
        }
    }

    /// The sums, row-major.
    pub(crate) fn data(&self) -> &[i32] {
        self.sums.sums()
    }
}

/// One box of a scaled pattern (`SurfHF`): integral-image offsets of its
/// corners (top-left, bottom-left, top-right, bottom-right) and its weight.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct HaarBox {
    pub(crate) p0: usize,
    pub(crate) p1: usize,
    pub(crate) p2: usize,
    pub(crate) p3: usize,
    pub(crate) w: f32,
}

/// `resizeHaarPattern(src, dst, N, old_size, new_size, width_step)`.
///
/// Corners are non-negative for non-negative sizes, so offsets are unsigned.
pub(crate) fn resize_haar_pattern<const N: usize>(
    src: &[[i32; 5]; N],
    old_size: i32,
    new_size: i32,
    width_step: usize,
) -> [HaarBox; N] {
    let ratio = new_size as f32 / old_size as f32;
    let round = |c: i32| crate::image::fastmath::cv_round(ratio * c as f32);
    let mut dst = [HaarBox::default(); N];
    for (d, s) in dst.iter_mut().zip(src) {
        let (dx1, dy1, dx2, dy2) = (round(s[0]), round(s[1]), round(s[2]), round(s[3]));
        let at = |x: i32, y: i32| y.max(0) as usize * width_step + x.max(0) as usize;
        d.p0 = at(dx1, dy1);
        d.p1 = at(dx1, dy2);
        d.p2 = at(dx2, dy1);
        d.p3 = at(dx2, dy2);
        d.w = s[4] as f32 / ((dx2 - dx1) as f32 * (dy2 - dy1) as f32);
    }
    dst
}

/// `calcHaarPattern(origin, f, N)`: the weighted box sums of a pattern whose
/// top-left corner is at `origin` in the integral image `sum`.
///
/// Integer sums wrap as OpenCV's do (only an image of more than 2³¹/255
/// pixels can get there, and the four-term difference is still right).
///
/// # Panics
/// If a corner lies outside `sum` (callers keep patterns inside the image).
#[inline(always)]
pub(crate) fn haar_sum(sum: &[i32], origin: usize, f: &[HaarBox]) -> f32 {
    let mut d = 0.0f64;
    for b in f {
        let s = sum[origin + b.p0]
            .wrapping_add(sum[origin + b.p3])
            .wrapping_sub(sum[origin + b.p1])
            .wrapping_sub(sum[origin + b.p2]);
        d += (s as f32 * b.w) as f64;
    }
    d as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Hessian's `Dxx` pattern at sizes 9, 15 and 27: corners scale
    /// with `cvRound` (15/9·7 = 11.67 → 12) and weights are 1/area.
    #[test]
    fn hessian_pattern_scales_symmetrically() {
        let dx_s = [[0, 2, 3, 7, 1], [3, 2, 6, 7, -2], [6, 2, 9, 7, 1]];
        let p = resize_haar_pattern(&dx_s, 9, 9, 100);
        assert_eq!((p[0].p0, p[0].p3), (200, 703));
        assert_eq!(p[1].w, -2.0 / 15.0);
        let p = resize_haar_pattern(&dx_s, 9, 15, 100);
        // ratio 15/9: 2 → 3.33 → 3, 3 → 5, 6 → 10, 7 → 11.67 → 12, 9 → 15.
        assert_eq!((p[0].p0, p[0].p3), (300, 1205));
        assert_eq!((p[1].p0, p[1].p3), (305, 1210));
        assert_eq!((p[2].p0, p[2].p3), (310, 1215));
        assert_eq!(p[0].w, 1.0 / 45.0);
    }

    #[test]
    fn box_sum_of_a_constant_integral_is_the_weighted_mean() {
        // Integral image of a 4×4 image of ones (5×5).
        let sum: Vec<i32> = (0..25).map(|i| (i / 5) * (i % 5)).collect();
        let f = resize_haar_pattern(&[[0, 0, 2, 4, -1], [2, 0, 4, 4, 1]], 4, 4, 5);
        assert_eq!(haar_sum(&sum, 0, &f), 0.0);
        let one = resize_haar_pattern(&[[0, 0, 4, 4, 1]], 4, 4, 5);
        assert_eq!(haar_sum(&sum, 0, &one), 1.0);
    }
}
