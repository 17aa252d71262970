//! Integral images (summed-area tables) of 8-bit images, as `cv::integral`.
//!
//! # Algorithm
//! For a `W × H` image `I`, the integral image is `(W + 1) × (H + 1)`, with
//! a zero first row and column and
//!
//! ```text
//! S(x, y) = Σ_{x' < x, y' < y} I(x', y')        (0 ≤ x ≤ W, 0 ≤ y ≤ H)
//! Q(x, y) = Σ_{x' < x, y' < y} I(x', y')²
//! ```
//!
//! built row by row: `s` runs along the row (`s += I(x − 1, y − 1)`) and
//! `S(x, y) = S(x, y − 1) + s`. The sum of any axis-aligned box then costs
//! four reads: `Σ_{x0 ≤ x' < x1, y0 ≤ y' < y1} I = S(x1, y1) − S(x0, y1) −
//! S(x1, y0) + S(x0, y0)` ([`Integral::box_sum`]), which is why BRISK
//! (smoothed sampling) and SURF (box-filter Hessian and Haar wavelets) use it.
//!
//! # OpenCV parity
//! `cv::integral(src, sum, sqsum, CV_32S, CV_64F)`
//! (`imgproc/src/sumpixels.dispatch.cpp`, `hal::integral` → `integral_<uchar,
//! int, double>`), OpenCV 4.10. Every value is an exact integer (the squared
//! sums too, below 2⁵³ for any image of fewer than 2³⁷ pixels), so the SIMD
//! variants and this code agree bit for bit whatever the order of the sums;
//! `tests/primitives.rs` checks both tables against cv2 on odd sizes.
//!
//! The `i32` sums wrap like OpenCV's `int` once an image holds more than
//! 2³¹/255 ≈ 8.4 million pixels of white; [`Integral::box_sum`] uses
//! wrapping arithmetic too, so a box of fewer than 8.4 million pixels still
//! gets its exact sum (as in OpenCV, where the same wrap-around cancels).
//!
//! # Example
//! ```
//! use vpr::image::{integral::Integral, GrayImage};
//!
//! let img = GrayImage::from_vec(3, 2, vec![1, 2, 3, 4, 5, 6])?;
//! let ii = Integral::with_squares(&img);
//! assert_eq!((ii.width(), ii.height()), (4, 3));
//! assert_eq!(ii.sum(3, 2), 21);
//! assert_eq!(ii.box_sum(1, 0, 2, 2), 2 + 3 + 5 + 6);
//! assert_eq!(ii.sq_sum(3, 2), Some(91.0));
//! # Ok::<(), vpr::error::Error>(())
//! ```

use super::GrayImage;

/// The integral image of a [`GrayImage`]: `i32` sums and, optionally, `f64`
/// squared sums (`cv::integral` with `sdepth = CV_32S`, `sqdepth = CV_64F`).
#[derive(Clone, Debug, PartialEq)]
pub struct Integral {
    /// `W + 1`.
    width: usize,
    /// `H + 1`.
    height: usize,
    /// `S`, row-major, `width × height`.
    sum: Vec<i32>,
    /// `Q`, row-major, `width × height`, when requested.
    sq_sum: Option<Vec<f64>>,
}

impl Integral {
    /// `cv::integral(img, sum, CV_32S)`: the sums only.
    pub fn new(img: &GrayImage) -> Integral {
        Self::build(img, false)
    }

    /// `cv::integral(img, sum, sqsum, CV_32S, CV_64F)`: sums and squared sums.
    pub fn with_squares(img: &GrayImage) -> Integral {
        Self::build(img, true)
    }

    fn build(img: &GrayImage, squares: bool) -> Integral {
        let (w, h) = (img.width() + 1, img.height() + 1);
        let mut sum = vec![0i32; w * h];
        let mut sq = if squares {
            vec![0f64; w * h]
        } else {
            Vec::new()
        };
        for y in 1..h {
            let src = img.row(y - 1);
            let (above, row) = sum[(y - 1) * w..(y + 1) * w].split_at_mut(w);
            let mut s = 0i32;
            for ((d, &a), &p) in row[1..].iter_mut().zip(&above[1..]).zip(src) {
                s = s.wrapping_add(p as i32);
                *d = a.wrapping_add(s);
            }
            if squares {
                let (above, row) = sq[(y - 1) * w..(y + 1) * w].split_at_mut(w);
                let mut q = 0f64;
                for ((d, &a), &p) in row[1..].iter_mut().zip(&above[1..]).zip(src) {
                    q += (p as u32 * p as u32) as f64;
                    *d = a + q;
                }
            }
        }
        Integral {
            width: w,
            height: h,
            sum,
            sq_sum: squares.then_some(sq),
        }
    }

    /// Width of the table: the image width + 1.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height of the table: the image height + 1.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The sums, row-major with a stride of [`Self::width`] (OpenCV's `sum` Mat).
    pub fn sums(&self) -> &[i32] {
        &self.sum
    }

    /// The squared sums, row-major with a stride of [`Self::width`], if built
    /// with [`Self::with_squares`].
    pub fn sq_sums(&self) -> Option<&[f64]> {
        self.sq_sum.as_deref()
    }

    /// `S(x, y)`: the sum of the pixels left of column `x` and above row `y`.
    ///
    /// # Panics
    /// If `x ≥ width()` or `y ≥ height()`.
    #[inline]
    pub fn sum(&self, x: usize, y: usize) -> i32 {
        assert!(x < self.width, "integral column out of range");
        self.sum[y * self.width + x]
    }

    /// `Q(x, y)`, if built with [`Self::with_squares`].
    ///
    /// # Panics
    /// If `x ≥ width()` or `y ≥ height()`.
    #[inline]
    pub fn sq_sum(&self, x: usize, y: usize) -> Option<f64> {
        assert!(x < self.width, "integral column out of range");
        self.sq_sum.as_ref().map(|q| q[y * self.width + x])
    }

    /// The sum of the `w × h` box of image pixels whose top-left pixel is
    /// `(x, y)`: `S(x+w, y+h) − S(x, y+h) − S(x+w, y) + S(x, y)`, in `i32`
    /// with wrap-around (exact for boxes of fewer than 2³¹/255 pixels).
    ///
    /// # Panics
    /// If the box is not inside the image.
    #[inline]
    pub fn box_sum(&self, x: usize, y: usize, w: usize, h: usize) -> i32 {
        let (x1, y1) = (x + w, y + h);
        assert!(
            x1 < self.width && y1 < self.height,
            "box outside the integral image"
        );
        let s = |x: usize, y: usize| self.sum[y * self.width + x];
        s(x1, y1)
            .wrapping_sub(s(x, y1))
            .wrapping_sub(s(x1, y))
            .wrapping_add(s(x, y))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Naive twin: every entry summed from scratch.
    fn naive(img: &GrayImage) -> (Vec<i32>, Vec<f64>) {
        let (w, h) = (img.width() + 1, img.height() + 1);
        let mut s = vec![0i32; w * h];
        let mut q = vec![0f64; w * h];
        for y in 0..h {
            for x in 0..w {
                for yy in 0..y {
                    for xx in 0..x {
                        let p = img.get(xx, yy) as i32;
                        s[y * w + x] += p;
                        q[y * w + x] += (p * p) as f64;
                    }
                }
            }
        }
        (s, q)
    }

    proptest! {
        #[test]
        fn matches_naive(w in 0usize..12, h in 0usize..12, seed in any::<u64>()) {
            let mut st = seed;
            let data = (0..w * h).map(|_| {
                st = st.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (st >> 56) as u8
            }).collect();
            let img = GrayImage::from_vec(w, h, data).unwrap();
            let ii = Integral::with_squares(&img);
            let (s, q) = naive(&img);
            prop_assert_eq!(ii.sums(), &s[..]);
            prop_assert_eq!(ii.sq_sums().unwrap(), &q[..]);
            let plain = Integral::new(&img);
            prop_assert_eq!(plain.sums(), &s[..]);
            if w > 1 && h > 1 {
                let direct: i32 = (1..h).flat_map(|y| (1..w).map(move |x| (x, y)))
                    .map(|(x, y)| img.get(x, y) as i32).sum();
                prop_assert_eq!(ii.box_sum(1, 1, w - 1, h - 1), direct);
            }
        }
    }

    #[test]
    fn squares_are_optional() {
        let img = GrayImage::filled(2, 2, 3);
        let ii = Integral::new(&img);
        assert_eq!(ii.sq_sum(1, 1), None);
        assert_eq!(ii.sum(2, 2), 12);
    }
}
