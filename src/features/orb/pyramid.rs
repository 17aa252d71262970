//! ORB's scale pyramid: level sizes, bit-exact resizing and the bordered
//! level layout (`ORB_Impl::detectAndCompute`, `orb.cpp`).
//!
//! # Algorithm
//! For level `l` (of `nlevels`, the input image being level `first_level`):
//! 1. `scale = (float)pow(scaleFactor, l − first_level)` (double `pow`,
//!    rounded to `f32`), `inv = 1.0f / scale`;
//! 2. size `(cvRound(cols·inv), cvRound(rows·inv))`, products in `f32`;
//! 3. pixels: level `first_level` is the input; a level above it is the
//!    `INTER_LINEAR_EXACT` resize of the level below; a level below it
//!    (upsampled) is resized from the input directly, because OpenCV only
//!    advances its "previous image" above `first_level`;
//! 4. each level is padded by `border` pixels with `BORDER_REFLECT_101`
//!    (`copyMakeBorder`). OpenCV packs all padded levels into one buffer;
//!    nothing reads across a padded level, so separate images are equivalent.
//!
//! A detection mask gets its own pyramid ([`build_masks`]): the same
//! resizes from the same predecessors, and above `first_level` each resized
//! mask is thresholded to zero below 255 (`threshold(…, 254, 0,
//! THRESH_TOZERO)`), so a level keeps only what is fully inside the mask
//! below it. Level `first_level` is the mask itself, where any nonzero
//! value counts. (OpenCV pads the masks with zeros; nothing reads the pad.)

use crate::image::border::{copy_make_border, BorderMode};
use crate::image::fastmath::cv_round;
use crate::image::resize::resize_linear_exact;
use crate::image::GrayImage;

/// One pyramid level: the image padded on every side by the pyramid border.
pub(crate) struct Level {
    /// Padded pixels, `(width + 2·border) × (height + 2·border)`.
    pub padded: GrayImage,
    /// `layerScale[l]`: level-to-input coordinate factor.
    pub scale: f32,
    /// Level width in pixels (unpadded).
    pub width: usize,
    /// Level height in pixels (unpadded).
    pub height: usize,
}

/// `getScale(level, firstLevel, scaleFactor)`.
pub(crate) fn level_scale(level: usize, first_level: usize, scale_factor: f64) -> f32 {
    libm::pow(scale_factor, level as f64 - first_level as f64) as f32
}

/// The size of `level` for an input of `cols × rows`.
pub(crate) fn level_size(cols: usize, rows: usize, scale: f32) -> (usize, usize) {
    let inv = 1.0f32 / scale;
    let w = cv_round(cols as f32 * inv).max(0) as usize;
    let h = cv_round(rows as f32 * inv).max(0) as usize;
    (w, h)
}

/// Builds `nlevels` levels padded by `border`. Stops early (returning fewer
/// levels) at the first level whose size rounds to zero; OpenCV would
/// throw there, and no keypoint can exist on such a level.
pub(crate) fn build(
    image: &GrayImage,
    nlevels: usize,
    first_level: usize,
    scale_factor: f64,
    border: usize,
) -> Vec<Level> {
    let mut levels: Vec<Level> = Vec::with_capacity(nlevels);
    // The image the next level above `first_level` is resized from
    // (`None`: the input itself).
    let mut prev: Option<GrayImage> = None;
    for l in 0..nlevels {
        let scale = level_scale(l, first_level, scale_factor);
        let (w, h) = level_size(image.width(), image.height(), scale);
        if w == 0 || h == 0 {
            break;
        }
        let mode = BorderMode::Reflect101;
        let padded = if l == first_level {
            copy_make_border(image, border, border, border, border, mode)
        } else {
            let plain = resize_linear_exact(prev.as_ref().unwrap_or(image), w, h);
            let padded = copy_make_border(&plain, border, border, border, border, mode);
            if l > first_level {
                prev = Some(plain);
            }
            padded
        };
        levels.push(Level {
            padded,
            scale,
            width: w,
            height: h,
        });
    }
    levels
}

/// The mask of every level of a pyramid whose levels have the unpadded
/// sizes `sizes` (as [`build`] returned them), `mask` being the input's.
pub(crate) fn build_masks(
    mask: &GrayImage,
    sizes: &[(usize, usize)],
    first_level: usize,
) -> Vec<GrayImage> {
    let mut masks = Vec::with_capacity(sizes.len());
    let mut prev: Option<GrayImage> = None;
    for (l, &(w, h)) in sizes.iter().enumerate() {
        if l == first_level {
            masks.push(mask.clone());
            continue;
        }
        let mut m = resize_linear_exact(prev.as_ref().unwrap_or(mask), w, h);
        if l > first_level {
            for v in m.data_mut() {
                if *v <= 254 {
                    *v = 0;
                }
            }
            prev = Some(m.clone());
        }
        masks.push(m);
    }
    masks
}
