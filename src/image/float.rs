//! A single-channel `f32` image, the working type of the floating-point
//! detectors (SIFT's scale space, DoG layers).
//!
//! # Conventions
//! Row-major, `data[y * width + x]`, x to the right, y down, like
//! [`GrayImage`]. Values keep the 0..255 scale of the
//! 8-bit source: OpenCV's SIFT converts with `convertTo(…, CV_32F, 1, 0)`
//! (`SIFT_FIXPT_SCALE = 1`), not to 0..1.

use super::GrayImage;

/// A single-channel `f32` image.
#[derive(Clone, PartialEq)]
pub struct FloatImage {
    width: usize,
    height: usize,
    data: Vec<f32>,
}

impl std::fmt::Debug for FloatImage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "FloatImage({}x{})", self.width, self.height)
    }
}

impl FloatImage {
    /// An image of the given size filled with `value`.
    pub fn filled(width: usize, height: usize, value: f32) -> Self {
        FloatImage {
            width,
            height,
            data: vec![value; width * height],
        }
    }

    /// Wraps row-major pixels, or `None` if `data.len() != width * height`.
    pub fn from_vec(width: usize, height: usize, data: Vec<f32>) -> Option<Self> {
        (data.len() == width * height).then_some(FloatImage {
            width,
            height,
            data,
        })
    }

    /// `img.convertTo(dst, CV_32F)`: every gray level as an exact `f32`.
    pub fn from_gray(img: &GrayImage) -> Self {
        FloatImage {
            width: img.width(),
            height: img.height(),
            data: img.data().iter().map(|&v| f32::from(v)).collect(),
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Row-major pixels.
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// Mutable row-major pixels.
    pub fn data_mut(&mut self) -> &mut [f32] {
        &mut self.data
    }

    /// The row-major pixels, taken out of the image (to reuse the buffer).
    pub fn into_vec(self) -> Vec<f32> {
        self.data
    }

    /// Row `y`.
    ///
    /// # Panics
    /// If `y >= height`.
    #[inline]
    pub fn row(&self, y: usize) -> &[f32] {
        &self.data[y * self.width..(y + 1) * self.width]
    }

    /// Mutable row `y`.
    ///
    /// # Panics
    /// If `y >= height`.
    #[inline]
    pub fn row_mut(&mut self, y: usize) -> &mut [f32] {
        &mut self.data[y * self.width..(y + 1) * self.width]
    }

    /// Pixel at (x, y).
    ///
    /// # Panics
    /// If (x, y) is outside the image.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// `cv::subtract(a, b, dst, noArray(), CV_32F)`: `a − b` pixel by pixel
    /// (exact IEEE subtraction, so any evaluation order gives the same bits).
    ///
    /// # Panics
    /// If the sizes differ.
    pub fn sub(a: &FloatImage, b: &FloatImage) -> FloatImage {
        assert_eq!((a.width, a.height), (b.width, b.height), "size mismatch");
        FloatImage {
            width: a.width,
            height: a.height,
            data: a.data.iter().zip(&b.data).map(|(x, y)| x - y).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gray_conversion_and_access() {
        let g = GrayImage::from_vec(3, 2, vec![0, 1, 2, 253, 254, 255]).unwrap();
        let f = FloatImage::from_gray(&g);
        assert_eq!((f.width(), f.height()), (3, 2));
        assert_eq!(f.row(1), &[253.0, 254.0, 255.0]);
        assert_eq!(f.get(1, 0), 1.0);
        let d = FloatImage::sub(&f, &FloatImage::filled(3, 2, 1.0));
        assert_eq!(d.row(0), &[-1.0, 0.0, 1.0]);
        assert!(FloatImage::from_vec(2, 2, vec![0.0; 3]).is_none());
    }
}
