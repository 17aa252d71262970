//! Pictures of features and matches, drawn with imageproc, as PNG.
//!
//! - [`keypoints`]: OpenCV's `drawKeypoints` with `DRAW_RICH_KEYPOINTS`: for
//!   each keypoint a circle of radius `size/2` about its centre and, when it
//!   has an orientation (`angle ≥ 0`), a tick from the centre to the circle
//!   at `angle` degrees (clockwise from +x, as image rows grow downwards).
//! - [`match_pair`]: a query beside the reference it retrieved, framed in
//!   green with a tick when the match is correct, in red with a cross when
//!   it is wrong (shapes, not text, so no font is needed).
//!
//! Images are converted from gray to RGB; [`png`] encodes with the `image`
//! crate's pure-Rust PNG encoder.
//!
//! # Example
//! ```
//! use vpr::eval::draw;
//! use vpr::dataset::{synthetic::TrainingSource, ImageSource};
//!
//! let image = TrainingSource.load(0)?;
//! let f = vpr::features::detector("orb:nfeatures=50")?.detect_and_compute(&image)?;
//! let picture = draw::keypoints(&image, &f.keypoints, [0, 114, 178]);
//! assert_eq!(picture.width() as usize, image.width());
//! assert!(draw::png(&picture)?.starts_with(b"\x89PNG"));
//! # Ok::<(), vpr::Error>(())
//! ```

use crate::error::{Error, Result};
use crate::features::KeyPoint;
use crate::image::GrayImage;
use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_hollow_circle_mut, draw_line_segment_mut};
use imageproc::rect::Rect;

/// Frame and mark colour of a correct match.
pub const CORRECT: [u8; 3] = [0, 158, 115];
/// Frame and mark colour of a wrong match.
pub const WRONG: [u8; 3] = [213, 94, 0];
/// Width of the frame around a match pair, px.
const FRAME: u32 = 8;

/// `#rrggbb` as RGB bytes; anything else is mid gray.
pub fn hex_colour(hex: &str) -> [u8; 3] {
    let h = hex.trim_start_matches('#');
    let byte = |i: usize| h.get(i..i + 2).and_then(|s| u8::from_str_radix(s, 16).ok());
    match (h.len(), byte(0), byte(2), byte(4)) {
        (6, Some(r), Some(g), Some(b)) => [r, g, b],
        _ => [128, 128, 128],
    }
}

/// `image` as RGB.
pub fn to_rgb(image: &GrayImage) -> RgbImage {
    let (w, h) = (image.width() as u32, image.height() as u32);
    RgbImage::from_fn(w, h, |x, y| {
        let v = image.data()[y as usize * image.width() + x as usize];
        Rgb([v, v, v])
    })
}

/// `image` with every keypoint drawn in `colour`: a circle of the
/// keypoint's size and a tick for its orientation.
pub fn keypoints(image: &GrayImage, keypoints: &[KeyPoint], colour: [u8; 3]) -> RgbImage {
    let mut out = to_rgb(image);
    let c = Rgb(colour);
    for k in keypoints {
        let r = (k.size / 2.0).max(1.0);
        let centre = (libm::roundf(k.x) as i32, libm::roundf(k.y) as i32);
        draw_hollow_circle_mut(&mut out, centre, libm::roundf(r) as i32, c);
        if k.angle >= 0.0 {
            let a = k.angle.to_radians();
            let end = (k.x + r * libm::cosf(a), k.y + r * libm::sinf(a));
            draw_line_segment_mut(&mut out, (k.x, k.y), end, c);
        }
    }
    out
}

/// Halves an image by 2×2 box averaging (odd last rows and columns dropped).
pub fn half(image: &RgbImage) -> RgbImage {
    let (w, h) = ((image.width() / 2).max(1), (image.height() / 2).max(1));
    RgbImage::from_fn(w, h, |x, y| {
        let mut sum = [0u32; 3];
        for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            let px = (2 * x + dx).min(image.width() - 1);
            let py = (2 * y + dy).min(image.height() - 1);
            let p = image.get_pixel(px, py).0;
            for c in 0..3 {
                sum[c] += u32::from(p[c]);
            }
        }
        Rgb(sum.map(|s| ((s + 2) / 4) as u8))
    })
}

fn fill(img: &mut RgbImage, r: Rect, colour: [u8; 3]) {
    imageproc::drawing::draw_filled_rect_mut(img, r, Rgb(colour));
}

/// A thick line segment: the segment drawn at offsets of up to `w/2` px.
fn thick_line(img: &mut RgbImage, a: (f32, f32), b: (f32, f32), w: i32, colour: [u8; 3]) {
    for dx in -w / 2..=w / 2 {
        for dy in -w / 2..=w / 2 {
            let (ox, oy) = (dx as f32, dy as f32);
            draw_line_segment_mut(img, (a.0 + ox, a.1 + oy), (b.0 + ox, b.1 + oy), Rgb(colour));
        }
    }
}

/// `query` (left) beside `reference` (right), framed and marked as a
/// correct (green, tick) or wrong (red, cross) match.
pub fn match_pair(query: &RgbImage, reference: &RgbImage, correct: bool) -> RgbImage {
    let colour = if correct { CORRECT } else { WRONG };
    let gap = FRAME;
    let w = FRAME * 2 + query.width() + gap + reference.width();
    let h = FRAME * 2 + query.height().max(reference.height());
    let mut out = RgbImage::from_pixel(w, h, Rgb(colour));
    fill(
        &mut out,
        Rect::at((FRAME + query.width()) as i32, FRAME as i32).of_size(gap, h - 2 * FRAME),
        [255, 255, 255],
    );
    image::imageops::replace(&mut out, query, i64::from(FRAME), i64::from(FRAME));
    image::imageops::replace(
        &mut out,
        reference,
        i64::from(FRAME + query.width() + gap),
        i64::from(FRAME),
    );
    // The mark: a 44 px white badge in the query's top-left corner.
    let (bx, by, side) = (FRAME as i32 + 6, FRAME as i32 + 6, 44u32);
    fill(
        &mut out,
        Rect::at(bx, by).of_size(side, side),
        [255, 255, 255],
    );
    let (x0, y0) = (bx as f32, by as f32);
    if correct {
        thick_line(
            &mut out,
            (x0 + 8.0, y0 + 24.0),
            (x0 + 18.0, y0 + 34.0),
            5,
            colour,
        );
        thick_line(
            &mut out,
            (x0 + 18.0, y0 + 34.0),
            (x0 + 36.0, y0 + 10.0),
            5,
            colour,
        );
    } else {
        thick_line(
            &mut out,
            (x0 + 10.0, y0 + 10.0),
            (x0 + 34.0, y0 + 34.0),
            5,
            colour,
        );
        thick_line(
            &mut out,
            (x0 + 34.0, y0 + 10.0),
            (x0 + 10.0, y0 + 34.0),
            5,
            colour,
        );
    }
    out
}

/// The PNG bytes of `image`.
pub fn png(image: &RgbImage) -> Result<Vec<u8>> {
    let mut bytes = std::io::Cursor::new(Vec::new());
    image
        .write_to(&mut bytes, image::ImageFormat::Png)
        .map_err(|e| Error::caused("cannot encode PNG", e))?;
    Ok(bytes.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keypoints_draw_circle_and_tick() {
        let img = GrayImage::filled(40, 40, 0);
        let kp = KeyPoint {
            x: 20.0,
            y: 20.0,
            size: 20.0,
            angle: 0.0,
            response: 1.0,
            octave: 0,
            class_id: -1,
        };
        let out = keypoints(&img, &[kp], [255, 0, 0]);
        // The circle passes through (20, 10) and (10, 20); the tick runs
        // from the centre to (30, 20).
        for (x, y) in [(20, 10), (10, 20), (20, 20), (25, 20), (30, 20)] {
            assert_eq!(out.get_pixel(x, y).0, [255, 0, 0], "({x}, {y})");
        }
        assert_eq!(out.get_pixel(20, 25).0, [0, 0, 0]);
    }

    #[test]
    fn pairs_are_framed_by_outcome() {
        let q = to_rgb(&GrayImage::filled(60, 50, 100));
        let good = match_pair(&q, &q, true);
        assert_eq!(good.dimensions(), (60 * 2 + FRAME * 3, 50 + FRAME * 2));
        assert_eq!(good.get_pixel(0, 0).0, CORRECT);
        assert_eq!(match_pair(&q, &q, false).get_pixel(0, 0).0, WRONG);
        assert_eq!(good.get_pixel(FRAME + 59, FRAME + 49).0, [100, 100, 100]);
        let bytes = png(&good).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        assert_eq!(hex_colour("#0072B2"), [0, 0x72, 0xB2]);
        assert_eq!(half(&q).dimensions(), (30, 25));
    }
}
