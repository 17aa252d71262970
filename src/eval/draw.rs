//! Pictures of features and matches, drawn with imageproc, as PNG.
//!
//! - [`keypoints`]: OpenCV's `drawKeypoints` with `DRAW_RICH_KEYPOINTS`: for
//!   each keypoint a circle of radius `size/2` about its centre and, when it
//!   has an orientation (`angle ≥ 0`), a tick from the centre to the circle
//!   at `angle` degrees (clockwise from +x, as image rows grow downwards).
//! - [`match_pair`]: a query beside the reference it retrieved, framed in
//!   green with a tick when the match is correct, in red with a cross when
//!   it is wrong, each side labelled above it (QUERY, REFERENCE).
//! - [`text`]: capital letters and digits from a 5×7 bitmap font, the
//!   classic character-cell font of terminals, so no font file or
//!   rasteriser is needed.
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
/// Pixels per font dot of the labels above a match pair.
const LABEL_SCALE: u32 = 2;
/// Height of the band above a match pair holding the labels, px: the
/// glyph height plus a margin of a frame width above and below.
const LABEL_BAND: u32 = GLYPH_H * LABEL_SCALE + 2 * FRAME;
/// Glyph height of the bitmap font, dots.
const GLYPH_H: u32 = 7;
/// Glyph width of the bitmap font, dots; one more dot separates glyphs.
const GLYPH_W: u32 = 5;

/// The 5×7 font: each glyph is seven rows, top first, of five dots, the
/// leftmost the highest bit.
const GLYPHS: [(char, [u8; GLYPH_H as usize]); 36] = [
    (
        'A',
        [
            0b01110, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001,
        ],
    ),
    (
        'B',
        [
            0b11110, 0b10001, 0b10001, 0b11110, 0b10001, 0b10001, 0b11110,
        ],
    ),
    (
        'C',
        [
            0b01110, 0b10001, 0b10000, 0b10000, 0b10000, 0b10001, 0b01110,
        ],
    ),
    (
        'D',
        [
            0b11110, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b11110,
        ],
    ),
    (
        'E',
        [
            0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b11111,
        ],
    ),
    (
        'F',
        [
            0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b10000,
        ],
    ),
    (
        'G',
        [
            0b01110, 0b10001, 0b10000, 0b10111, 0b10001, 0b10001, 0b01111,
        ],
    ),
    (
        'H',
        [
            0b10001, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001,
        ],
    ),
    (
        'I',
        [
            0b01110, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110,
        ],
    ),
    (
        'J',
        [
            0b00111, 0b00010, 0b00010, 0b00010, 0b00010, 0b10010, 0b01100,
        ],
    ),
    (
        'K',
        [
            0b10001, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010, 0b10001,
        ],
    ),
    (
        'L',
        [
            0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b11111,
        ],
    ),
    (
        'M',
        [
            0b10001, 0b11011, 0b10101, 0b10101, 0b10001, 0b10001, 0b10001,
        ],
    ),
    (
        'N',
        [
            0b10001, 0b10001, 0b11001, 0b10101, 0b10011, 0b10001, 0b10001,
        ],
    ),
    (
        'O',
        [
            0b01110, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110,
        ],
    ),
    (
        'P',
        [
            0b11110, 0b10001, 0b10001, 0b11110, 0b10000, 0b10000, 0b10000,
        ],
    ),
    (
        'Q',
        [
            0b01110, 0b10001, 0b10001, 0b10001, 0b10101, 0b10010, 0b01101,
        ],
    ),
    (
        'R',
        [
            0b11110, 0b10001, 0b10001, 0b11110, 0b10100, 0b10010, 0b10001,
        ],
    ),
    (
        'S',
        [
            0b01111, 0b10000, 0b10000, 0b01110, 0b00001, 0b00001, 0b11110,
        ],
    ),
    (
        'T',
        [
            0b11111, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100,
        ],
    ),
    (
        'U',
        [
            0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110,
        ],
    ),
    (
        'V',
        [
            0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100,
        ],
    ),
    (
        'W',
        [
            0b10001, 0b10001, 0b10001, 0b10101, 0b10101, 0b10101, 0b01010,
        ],
    ),
    (
        'X',
        [
            0b10001, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001, 0b10001,
        ],
    ),
    (
        'Y',
        [
            0b10001, 0b10001, 0b01010, 0b00100, 0b00100, 0b00100, 0b00100,
        ],
    ),
    (
        'Z',
        [
            0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b11111,
        ],
    ),
    (
        '0',
        [
            0b01110, 0b10001, 0b10011, 0b10101, 0b11001, 0b10001, 0b01110,
        ],
    ),
    (
        '1',
        [
            0b00100, 0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110,
        ],
    ),
    (
        '2',
        [
            0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b01000, 0b11111,
        ],
    ),
    (
        '3',
        [
            0b11110, 0b00001, 0b00001, 0b01110, 0b00001, 0b00001, 0b11110,
        ],
    ),
    (
        '4',
        [
            0b00010, 0b00110, 0b01010, 0b10010, 0b11111, 0b00010, 0b00010,
        ],
    ),
    (
        '5',
        [
            0b11111, 0b10000, 0b11110, 0b00001, 0b00001, 0b10001, 0b01110,
        ],
    ),
    (
        '6',
        [
            0b01110, 0b10000, 0b10000, 0b11110, 0b10001, 0b10001, 0b01110,
        ],
    ),
    (
        '7',
        [
            0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b01000, 0b01000,
        ],
    ),
    (
        '8',
        [
            0b01110, 0b10001, 0b10001, 0b01110, 0b10001, 0b10001, 0b01110,
        ],
    ),
    (
        '9',
        [
            0b01110, 0b10001, 0b10001, 0b01111, 0b00001, 0b00001, 0b01110,
        ],
    ),
];

/// Draws `s` with its top-left corner at (`x`, `y`), each font dot a
/// `scale`×`scale` square of `colour`. Letters are drawn as capitals; a
/// character outside the font (a space, say) leaves a blank cell. Returns
/// the width drawn, px.
pub fn text(img: &mut RgbImage, (x, y): (u32, u32), s: &str, scale: u32, colour: [u8; 3]) -> u32 {
    let advance = (GLYPH_W + 1) * scale;
    for (i, c) in s.chars().enumerate() {
        let c = c.to_ascii_uppercase();
        let Some((_, rows)) = GLYPHS.iter().find(|(g, _)| *g == c) else {
            continue;
        };
        let left = x + i as u32 * advance;
        for (r, bits) in rows.iter().enumerate() {
            for col in 0..GLYPH_W {
                if bits >> (GLYPH_W - 1 - col) & 1 == 1 {
                    fill(
                        img,
                        Rect::at((left + col * scale) as i32, (y + r as u32 * scale) as i32)
                            .of_size(scale, scale),
                        colour,
                    );
                }
            }
        }
    }
    (s.chars().count() as u32 * advance).saturating_sub(scale)
}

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
/// correct (green, tick) or wrong (red, cross) match, with "QUERY" and
/// "REFERENCE" written in white on the frame above each side.
pub fn match_pair(query: &RgbImage, reference: &RgbImage, correct: bool) -> RgbImage {
    let colour = if correct { CORRECT } else { WRONG };
    let gap = FRAME;
    let w = FRAME * 2 + query.width() + gap + reference.width();
    let h = LABEL_BAND + FRAME + query.height().max(reference.height());
    let mut out = RgbImage::from_pixel(w, h, Rgb(colour));
    fill(
        &mut out,
        Rect::at((FRAME + query.width()) as i32, LABEL_BAND as i32)
            .of_size(gap, h - LABEL_BAND - FRAME),
        [255, 255, 255],
    );
    let reference_x = FRAME + query.width() + gap;
    image::imageops::replace(&mut out, query, i64::from(FRAME), i64::from(LABEL_BAND));
    image::imageops::replace(
        &mut out,
        reference,
        i64::from(reference_x),
        i64::from(LABEL_BAND),
    );
    let white = [255, 255, 255];
    text(&mut out, (FRAME, FRAME), "query", LABEL_SCALE, white);
    text(
        &mut out,
        (reference_x, FRAME),
        "reference",
        LABEL_SCALE,
        white,
    );
    // The mark: a 44 px white badge in the query's top-left corner.
    let (bx, by, side) = (FRAME as i32 + 6, LABEL_BAND as i32 + 6, 44u32);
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
    fn text_draws_the_font_cells() {
        let mut img = RgbImage::new(40, 10);
        let width = text(&mut img, (1, 1), "l1", 1, [255, 0, 0]);
        assert_eq!(width, 11);
        // L: the left column set on every row, the bottom row full.
        for y in 1..8 {
            assert_eq!(img.get_pixel(1, y).0, [255, 0, 0], "L column, row {y}");
        }
        assert_eq!(img.get_pixel(5, 7).0, [255, 0, 0]);
        assert_eq!(img.get_pixel(5, 6).0, [0, 0, 0]);
        // 1: its top row is ..#.. in the second cell.
        assert_eq!(img.get_pixel(7 + 2, 1).0, [255, 0, 0]);
        assert_eq!(img.get_pixel(7 + 1, 1).0, [0, 0, 0]);
        // Every glyph is five dots wide and the table has no repeated character.
        assert!(GLYPHS.iter().all(|(_, rows)| rows.iter().all(|r| *r < 32)));
        let mut chars: Vec<char> = GLYPHS.iter().map(|(c, _)| *c).collect();
        chars.dedup();
        assert_eq!(chars.len(), GLYPHS.len());
    }

    #[test]
    fn pairs_are_framed_by_outcome() {
        let q = to_rgb(&GrayImage::filled(60, 50, 100));
        let good = match_pair(&q, &q, true);
        assert_eq!(
            good.dimensions(),
            (60 * 2 + FRAME * 3, 50 + FRAME + LABEL_BAND)
        );
        assert_eq!(good.get_pixel(0, 0).0, CORRECT);
        assert_eq!(match_pair(&q, &q, false).get_pixel(0, 0).0, WRONG);
        assert_eq!(
            good.get_pixel(FRAME + 59, LABEL_BAND + 49).0,
            [100, 100, 100]
        );
        // "QUERY" starts at the frame's inner corner: Q's top row is .###.
        let dot = |x: u32| good.get_pixel(FRAME + x * LABEL_SCALE, FRAME).0;
        assert_eq!(
            (0..5).map(dot).collect::<Vec<_>>(),
            [CORRECT, [255; 3], [255; 3], [255; 3], CORRECT]
        );
        let bytes = png(&good).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        assert_eq!(hex_colour("#0072B2"), [0, 0x72, 0xB2]);
        assert_eq!(half(&q).dimensions(), (30, 25));
    }
}
