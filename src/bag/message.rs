//! Image messages: `sensor_msgs/Image` and `sensor_msgs/CompressedImage`
//! in ROS1 serialization, turned into 8-bit gray.
//!
//! ROS1 serialization is little-endian and unpadded: integers as their
//! bytes, `string` and `uint8[]` as a `u32` length then the bytes, `time` as
//! `sec: u32, nsec: u32`. Both messages open with a `std_msgs/Header`:
//!
//! ```text
//! Header            seq: u32, stamp: time, frame_id: string
//! Image             Header, height: u32, width: u32, encoding: string,
//!                   is_bigendian: u8, step: u32 (bytes per row), data: uint8[]
//! CompressedImage   Header, format: string, data: uint8[] (a JPEG or PNG file)
//! ```
//!
//! # Gray conversion
//! | encoding | bytes/pixel | gray value |
//! |---|---|---|
//! | `mono8` | 1 | as is |
//! | `mono16` | 2 | `round(v · 255 / 65535)` = `(v + 128) / 257` |
//! | `rgb8`, `bgr8` | 3 | OpenCV `BGR2GRAY`: `(3735·B + 19235·G + 9798·R + 2¹⁴) >> 15` |
//! | `rgba8`, `bgra8` | 4 | as `rgb8`/`bgr8`, alpha ignored |
//!
//! Rows are `step` bytes apart (`step ≥ width · bytes/pixel`; the padding is
//! skipped). `is_bigendian` is the byte order of `mono16` samples.
//!
//! `mono16` follows `cv_bridge::toCvCopy(msg, "mono8")`: its
//! `SAME_FORMAT` branch (cv_bridge.cpp) calls
//! `convertTo(CV_8U, 255.0 / 65535.0)`, OpenCV's saturating scale with
//! rounding to nearest. `v · 255 / 65535 = v / 257` is never a tie, and its
//! float error is far below the 1/514 distance to one, so the integer
//! expression is the same for every `v`. (`imread` of a 16-bit PNG takes
//! `v >> 8` instead; [`crate::image::decode_gray`] does that for
//! CompressedImage PNGs, as `cv_bridge` hands those to `imdecode`.)

use super::record::{le_u32, time_ns};
use crate::image::{rgb_to_gray, GrayImage, Loader};
use std::path::Path;

/// The image message types the reader decodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageType {
    /// `sensor_msgs/Image`: raw pixels.
    Raw,
    /// `sensor_msgs/CompressedImage`: a JPEG or PNG file.
    Compressed,
}

impl ImageType {
    /// The type of a connection's message type name, if it is an image.
    pub fn of(msg_type: &str) -> Option<ImageType> {
        match msg_type {
            "sensor_msgs/Image" => Some(ImageType::Raw),
            "sensor_msgs/CompressedImage" => Some(ImageType::Compressed),
            _ => None,
        }
    }
}

/// The raw encodings decoded, as named in `sensor_msgs/image_encodings.h`.
pub const ENCODINGS: [&str; 6] = ["mono8", "mono16", "rgb8", "bgr8", "rgba8", "bgra8"];

/// A read cursor over a message; every read is bounds-checked.
struct Cursor<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    fn bytes(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.buf.len())
            .ok_or_else(|| format!("message ends inside its '{what}' field"))?;
        let b = &self.buf[self.pos..end];
        self.pos = end;
        Ok(b)
    }

    fn u32(&mut self, what: &str) -> Result<u32, String> {
        Ok(le_u32(self.bytes(4, what)?).unwrap_or(0))
    }

    fn array(&mut self, what: &str) -> Result<&'a [u8], String> {
        let n = self.u32(what)? as usize;
        self.bytes(n, what)
    }

    fn string(&mut self, what: &str) -> Result<&'a str, String> {
        std::str::from_utf8(self.array(what)?).map_err(|_| format!("'{what}' is not UTF-8"))
    }

    /// Skips `seq` and `frame_id`, returns `stamp` in nanoseconds.
    fn header(&mut self) -> Result<u64, String> {
        self.u32("header.seq")?;
        let stamp = time_ns(self.bytes(8, "header.stamp")?);
        self.array("header.frame_id")?;
        Ok(stamp)
    }
}

/// Decodes one serialized image message into gray; returns its
/// `header.stamp` (ns) and the image. `Err` says what is wrong.
pub(crate) fn decode(
    kind: ImageType,
    msg: &[u8],
    loader: &Loader,
) -> Result<(u64, GrayImage), String> {
    let mut c = Cursor { buf: msg, pos: 0 };
    let stamp = c.header()?;
    let image = match kind {
        ImageType::Raw => decode_raw(&mut c)?,
        ImageType::Compressed => {
            let format = c.string("format")?.to_string();
            let data = c.array("data")?;
            let known = data.starts_with(b"\x89PNG\r\n\x1a\n") || data.starts_with(&[0xff, 0xd8]);
            if !known {
                return Err(format!(
                    "CompressedImage format '{format}' is not supported (JPEG or PNG)"
                ));
            }
            loader
                .decode(data, Path::new(&format))
                .map_err(|e| e.to_string())?
        }
    };
    Ok((stamp, image))
}

fn decode_raw(c: &mut Cursor<'_>) -> Result<GrayImage, String> {
    let height = c.u32("height")? as usize;
    let width = c.u32("width")? as usize;
    let encoding = c.string("encoding")?.to_string();
    let big_endian = c.bytes(1, "is_bigendian")?[0] != 0;
    let step = c.u32("step")? as usize;
    let data = c.array("data")?;
    let bpp = match encoding.as_str() {
        "mono8" => 1,
        "mono16" => 2,
        "rgb8" | "bgr8" => 3,
        "rgba8" | "bgra8" => 4,
        other => {
            return Err(format!(
                "image encoding '{other}' is not supported ({})",
                ENCODINGS.join(", ")
            ))
        }
    };
    if width == 0 || height == 0 {
        return Err(format!("image is {width}x{height}: no pixels"));
    }
    let row = width
        .checked_mul(bpp)
        .filter(|&r| r <= step)
        .ok_or_else(|| format!("step {step} is shorter than a row of {width} {encoding} pixels"))?;
    let need = (height - 1)
        .checked_mul(step)
        .and_then(|n| n.checked_add(row))
        .filter(|&n| n <= data.len())
        .ok_or_else(|| {
            format!(
                "{} data bytes, too few for {height} rows of step {step}",
                data.len()
            )
        })?;
    debug_assert!(need <= data.len());
    let mut gray = Vec::with_capacity(width * height);
    for y in 0..height {
        let r = &data[y * step..y * step + row];
        match encoding.as_str() {
            "mono8" => gray.extend_from_slice(r),
            "mono16" => gray.extend(r.chunks_exact(2).map(|p| {
                let v = if big_endian {
                    u16::from_be_bytes([p[0], p[1]])
                } else {
                    u16::from_le_bytes([p[0], p[1]])
                };
                mono16_to_8(v)
            })),
            "rgb8" | "rgba8" => {
                gray.extend(r.chunks_exact(bpp).map(|p| rgb_to_gray(p[0], p[1], p[2])))
            }
            _ => gray.extend(r.chunks_exact(bpp).map(|p| rgb_to_gray(p[2], p[1], p[0]))),
        }
    }
    GrayImage::from_vec(width, height, gray).map_err(|e| e.to_string())
}

/// `cv_bridge`'s 16→8-bit rule, `round(v · 255 / 65535)`, in integers
/// (see the module docs).
#[inline]
fn mono16_to_8(v: u16) -> u8 {
    ((v as u32 + 128) / 257) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    /// OpenCV's `convertTo` as it computes it: single-precision
    /// `v · (float)(255/65535)`, rounded to nearest even, saturated.
    fn mono16_to_8_naive(v: u16) -> u8 {
        let x = v as f32 * (255.0f64 / 65535.0) as f32;
        x.round_ties_even().clamp(0.0, 255.0) as u8
    }

    #[test]
    fn mono16_rule_equals_opencv_scale_for_every_value() {
        for v in 0..=u16::MAX {
            assert_eq!(mono16_to_8(v), mono16_to_8_naive(v), "v = {v}");
        }
    }

    fn image_msg(encoding: &str, w: u32, h: u32, step: u32, big: bool, data: &[u8]) -> Vec<u8> {
        let mut m = Vec::new();
        m.extend(7u32.to_le_bytes());
        m.extend([1, 0, 0, 0, 2, 0, 0, 0]);
        m.extend(4u32.to_le_bytes());
        m.extend(b"cam0");
        m.extend(h.to_le_bytes());
        m.extend(w.to_le_bytes());
        m.extend((encoding.len() as u32).to_le_bytes());
        m.extend(encoding.as_bytes());
        m.push(big as u8);
        m.extend(step.to_le_bytes());
        m.extend((data.len() as u32).to_le_bytes());
        m.extend(data);
        m
    }

    fn raw(msg: &[u8]) -> Result<(u64, GrayImage), String> {
        decode(ImageType::Raw, msg, &Loader::default())
    }

    #[test]
    fn padded_rows_and_byte_order() {
        let msg = image_msg("mono8", 2, 2, 3, false, &[1, 2, 99, 3, 4, 99]);
        let (stamp, img) = raw(&msg).unwrap();
        assert_eq!(stamp, 1_000_000_002);
        assert_eq!(img.data(), &[1, 2, 3, 4]);
        let le = image_msg("mono16", 1, 1, 2, false, &[0x00, 0xff]);
        let be = image_msg("mono16", 1, 1, 2, true, &[0xff, 0x00]);
        assert_eq!(raw(&le).unwrap().1.data(), &[254]);
        assert_eq!(raw(&be).unwrap().1.data(), &[254]);
    }

    #[test]
    fn colour_orders() {
        let rgb = image_msg("rgb8", 1, 1, 3, false, &[255, 0, 0]);
        let bgra = image_msg("bgra8", 1, 1, 4, false, &[255, 0, 0, 7]);
        assert_eq!(raw(&rgb).unwrap().1.data(), &[76]);
        assert_eq!(raw(&bgra).unwrap().1.data(), &[29]);
    }

    #[test]
    fn bad_messages_are_errors() {
        let e = raw(&image_msg("yuv422", 1, 1, 2, false, &[0, 0])).unwrap_err();
        assert!(e.contains("'yuv422'"), "{e}");
        let e = raw(&image_msg("mono8", 4, 2, 3, false, &[0; 8])).unwrap_err();
        assert!(e.contains("step 3"), "{e}");
        let e = raw(&image_msg("mono8", 4, 2, 4, false, &[0; 7])).unwrap_err();
        assert!(e.contains("too few"), "{e}");
        let e = raw(&image_msg("mono8", u32::MAX, 2, u32::MAX, false, &[])).unwrap_err();
        assert!(e.contains("too few"), "{e}");
        let e = raw(&image_msg("mono8", 0, 0, 0, false, &[])).unwrap_err();
        assert!(e.contains("no pixels"), "{e}");
        let e = raw(&[1, 2, 3]).unwrap_err();
        assert!(e.contains("ends inside"), "{e}");
    }
}
