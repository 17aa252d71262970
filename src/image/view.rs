//! Borrowed windows into images: [`View`], an 8-bit image inside a larger
//! row-major buffer, and [`Rect`], a rectangle of pixels.
//!
//! ORB detects on each pyramid level as a window of one padded buffer (so
//! that its filters read real pixels around the level rather than a border
//! mode), and blurs a region of interest of it; these two types describe
//! such windows without copying.
//!
//! # Example
//! ```
//! use vpr::image::{GrayImage, Rect, View};
//!
//! let img = GrayImage::from_vec(4, 3, (0..12).collect())?;
//! let roi = Rect { x: 1, y: 1, width: 2, height: 2 };
//! let v = View::of_rect(&img, roi);
//! assert_eq!((v.get(0, 0), v.get(1, 1)), (5, 10));
//! # Ok::<(), vpr::error::Error>(())
//! ```

use super::GrayImage;

/// A rectangle of pixels: columns `x..x + width`, rows `y..y + height`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rect {
    /// Left column.
    pub x: usize,
    /// Top row.
    pub y: usize,
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
}

/// A `width × height` 8-bit image inside a larger row-major buffer:
/// pixel (x, y) is `data[origin + y·stride + x]`.
#[derive(Clone, Copy, Debug)]
pub struct View<'a> {
    /// The buffer.
    pub data: &'a [u8],
    /// Index of pixel (0, 0).
    pub origin: usize,
    /// Distance between rows.
    pub stride: usize,
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
}

impl<'a> View<'a> {
    /// The whole of `img`.
    pub fn of(img: &'a GrayImage) -> View<'a> {
        View {
            data: img.data(),
            origin: 0,
            stride: img.width(),
            width: img.width(),
            height: img.height(),
        }
    }

    /// The rectangle `r` of `img`.
    ///
    /// # Panics
    /// If `r` is not inside `img`.
    pub fn of_rect(img: &'a GrayImage, r: Rect) -> View<'a> {
        assert!(
            r.x + r.width <= img.width() && r.y + r.height <= img.height(),
            "rectangle outside the image"
        );
        View {
            data: img.data(),
            origin: r.y * img.width() + r.x,
            stride: img.width(),
            width: r.width,
            height: r.height,
        }
    }

    /// Pixel at (x, y) of the window.
    ///
    /// # Panics
    /// If the index falls outside the buffer.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> u8 {
        self.data[self.origin + y * self.stride + x]
    }
}
