//! The long flight: a strip made of transformed copies of the strip photos,
//! so that a map of thousands of frames sees new scenery all along, at the
//! default flight's spacing (bench-map, `vpr bench-map`).
//!
//! Variant `v` of the strip (`v = 0 … MAX_STRIP_VARIANTS − 1`) is the five
//! strip photos, each transformed the same way, side by side:
//!
//! 1. **zoom and crop** `v / 4` indexes [`ZOOM_CROPS`]: the photo is resized
//!    to `round(zoom · height)` rows (aspect kept, the same bilinear resize as
//!    the default strip) and `height` rows are kept from the top, the middle
//!    or the bottom;
//! 2. **flip** `v mod 4`: none, left–right, top–bottom, both. SIFT, ORB and
//!    the other detectors are not mirror-invariant, so a flipped photo gives
//!    other descriptors, hence another place.
//!
//! Variant 0 is the default strip itself. The copies are distinct scenery
//! but made of the same photographs, which makes the long flight harder than
//! a real one of the same length (perceptual aliasing between copies), not
//! easier.

use super::render::resize_to_height;
use crate::image::GrayImage;

/// `(zoom, crop)` of each group of four variants; crop 0 = top, 1 = middle,
/// 2 = bottom rows of the zoomed photo.
pub const ZOOM_CROPS: [(f64, u8); 10] = [
    (1.0, 1),
    (1.3, 0),
    (1.3, 1),
    (1.3, 2),
    (1.6, 0),
    (1.6, 1),
    (1.6, 2),
    (2.0, 0),
    (2.0, 1),
    (2.0, 2),
];

/// Number of strip variants: four flips of every zoom and crop.
pub const MAX_STRIP_VARIANTS: usize = 4 * ZOOM_CROPS.len();

/// Photo `img` transformed as variant `v` at `height` rows.
pub(super) fn variant(img: &GrayImage, height: usize, v: usize) -> GrayImage {
    let (zoom, crop) = ZOOM_CROPS[v / 4];
    let zoomed = resize_to_height(img, ((zoom * height as f64).round() as usize).max(height));
    let spare = zoomed.height() - height;
    let top = match crop {
        0 => 0,
        1 => spare / 2,
        _ => spare,
    };
    let (flip_x, flip_y) = (v % 4 == 1 || v % 4 == 3, v % 4 >= 2);
    let w = zoomed.width();
    let mut data = Vec::with_capacity(w * height);
    for y in 0..height {
        let sy = top + if flip_y { height - 1 - y } else { y };
        let row = zoomed.row(sy);
        if flip_x {
            data.extend(row.iter().rev());
        } else {
            data.extend_from_slice(row);
        }
    }
    GrayImage::from_vec(w, height, data).expect("buffer sized width × height")
}

/// Width of each strip variant at `height` rows (sum over the photos),
/// computed from the photos' sizes without resizing them.
pub(super) fn variant_widths(height: usize) -> crate::Result<Vec<usize>> {
    let photos = super::strip_photos()?;
    Ok((0..MAX_STRIP_VARIANTS)
        .map(|v| {
            let zoom = ZOOM_CROPS[v / 4].0;
            let rows = ((zoom * height as f64).round() as usize).max(height);
            photos
                .iter()
                .map(|p| {
                    let scale = p.height() as f64 / rows as f64;
                    ((p.width() as f64 / scale).round() as usize).max(1)
                })
                .sum()
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flips_and_crops_move_pixels_where_they_should() {
        let img = GrayImage::from_vec(3, 2, vec![1, 2, 3, 4, 5, 6]).unwrap();
        assert_eq!(variant(&img, 2, 0).data(), &[1, 2, 3, 4, 5, 6]);
        assert_eq!(variant(&img, 2, 1).data(), &[3, 2, 1, 6, 5, 4]);
        assert_eq!(variant(&img, 2, 2).data(), &[4, 5, 6, 1, 2, 3]);
        assert_eq!(variant(&img, 2, 3).data(), &[6, 5, 4, 3, 2, 1]);
        for v in 4..MAX_STRIP_VARIANTS {
            let out = variant(&img, 2, v);
            assert_eq!(out.height(), 2);
            assert!(out.width() >= 3, "variant {v}");
        }
    }
}
