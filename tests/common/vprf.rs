//! Reader of the reference feature files, `.vprf.gz` (format 1).
//!
//! Each OpenCV reference under `fixtures/opencv/` is one gzip stream whose
//! content is, all little-endian (`fixtures/opencv/README.md` is the
//! specification; `tools/fixture_io.py` the writer and a numpy reader):
//!
//! | offset | type | field |
//! |---|---|---|
//! | 0 | 8 bytes | magic `VPRFEAT\0` |
//! | 8 | u32 | format version, 1 |
//! | 12 | u32 | CRC-32 (IEEE, as zlib's) of every byte from offset 16 to the end |
//! | 16 | u32 | image width |
//! | 20 | u32 | image height |
//! | 24 | u32 | `n`, the number of keypoints |
//! | 28 | u32 | descriptor type: 0 none (keypoint-only), 1 `u8`, 2 `f32` |
//! | 32 | u32 | descriptor width, values per row (0 for type 0) |
//! | 36 | u32 | length `L` of the detector name |
//! | 40 | `L` bytes | detector name, UTF-8 |
//!
//! then seven columns of `n` values, one column after another: `x`, `y`,
//! `size`, `angle`, `response` (`f32`), `octave`, `class_id` (`i32`); then
//! `n` descriptor rows, row-major (absent for type 0); nothing after.
//! Every value is OpenCV's own bits, never rounded through text; the
//! columns keep each field's bytes together, which gzip compresses better.
//!
//! The format is the test harness's, not the library's: the library's
//! feature JSON (`vpr features`, `vpr audit`) stays the exchange format for
//! users, and `tools/opencv_reference.py --json` writes that for an audit.

#![allow(dead_code)]

use flate2::read::GzDecoder;
use std::io::Read;
use std::path::Path;
use vpr::features::{Descriptors, KeyPoint};
use vpr::parity::FeatureRef;

/// The file signature.
pub const MAGIC: &[u8; 8] = b"VPRFEAT\0";
/// The format version this reader knows.
pub const VERSION: u32 = 1;
/// Bytes before the detector name.
pub const HEADER: usize = 40;

/// One reference: what OpenCV found on one image.
#[derive(Clone, Debug, PartialEq)]
pub struct Reference {
    /// The detector name (`orb`, …) or spec that wrote it.
    pub detector: String,
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// The keypoints, in OpenCV's output order.
    pub keypoints: Vec<KeyPoint>,
    /// One row per keypoint; `None` for a keypoint-only detector.
    pub descriptors: Option<Descriptors>,
}

impl<'a> From<&'a Reference> for FeatureRef<'a> {
    fn from(r: &'a Reference) -> Self {
        FeatureRef {
            keypoints: &r.keypoints,
            descriptors: r.descriptors.as_ref(),
        }
    }
}

/// Reads a `.vprf.gz` file; the error names the file and the fault.
pub fn read(path: &Path) -> Result<Reference, String> {
    let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut bytes = Vec::new();
    GzDecoder::new(file)
        .read_to_end(&mut bytes)
        .map_err(|e| format!("{}: not a gzip stream: {e}", path.display()))?;
    decode(&bytes).map_err(|e| format!("{}: {e}", path.display()))
}

/// Little-endian `u32` words from `bytes`, whose length is a multiple of 4.
fn words(bytes: &[u8]) -> impl Iterator<Item = u32> + '_ {
    bytes
        .chunks_exact(4)
        .map(|w| u32::from_le_bytes(w.try_into().expect("four bytes")))
}

/// Parses the decompressed content of a file.
pub fn decode(bytes: &[u8]) -> Result<Reference, String> {
    if bytes.len() < HEADER || &bytes[..8] != MAGIC {
        return Err("not a vpr reference feature file (no VPRFEAT header)".into());
    }
    let h: Vec<u32> = words(&bytes[8..HEADER]).collect();
    let [version, crc, width, height, n, kind, cols, name_len] = h[..] else {
        unreachable!("the header is eight words")
    };
    if version != VERSION {
        return Err(format!(
            "format version {version}, this reader knows {VERSION}"
        ));
    }
    if crc32fast::hash(&bytes[16..]) != crc {
        return Err("checksum mismatch: the file is damaged".into());
    }
    let value_size = match (kind, cols) {
        (0, 0) => 0,
        (1, c) if c > 0 => 1,
        (2, c) if c > 0 => 4,
        _ => return Err(format!("descriptor type {kind} with width {cols}")),
    };
    let (n, cols, name_len) = (n as usize, cols as usize, name_len as usize);
    let expected = n
        .checked_mul(28)
        .and_then(|k| n.checked_mul(cols)?.checked_mul(value_size)?.checked_add(k))
        .and_then(|body| body.checked_add(HEADER + name_len));
    if expected != Some(bytes.len()) {
        return Err(format!(
            "{} bytes, but {n} keypoints with {cols}-value descriptors need {}",
            bytes.len(),
            expected.map_or("more than memory holds".into(), |e| e.to_string())
        ));
    }
    let detector = std::str::from_utf8(&bytes[HEADER..HEADER + name_len])
        .map_err(|_| "the detector name is not UTF-8".to_string())?
        .to_string();
    let body = &bytes[HEADER + name_len..];
    let column = |i: usize| words(&body[4 * n * i..4 * n * (i + 1)]);
    let f = |i: usize| column(i).map(f32::from_bits);
    let keypoints = f(0)
        .zip(f(1))
        .zip(f(2))
        .zip(f(3))
        .zip(f(4))
        .zip(column(5).zip(column(6)))
        .map(
            |(((((x, y), size), angle), response), (octave, class_id))| KeyPoint {
                x,
                y,
                size,
                angle,
                response,
                octave: octave as i32,
                class_id: class_id as i32,
            },
        )
        .collect();
    let values = &body[28 * n..];
    let descriptors = match kind {
        0 => None,
        1 => Some(Descriptors::Binary {
            cols,
            data: values.to_vec(),
        }),
        _ => Some(Descriptors::Float {
            cols,
            data: words(values).map(f32::from_bits).collect(),
        }),
    };
    Ok(Reference {
        detector,
        width: width as usize,
        height: height as usize,
        keypoints,
        descriptors,
    })
}
