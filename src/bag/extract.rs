//! `vpr bag extract`: an image topic to numbered gray PNGs and `frames.csv`.
//!
//! Frames are written as `frame_000000.png`, `frame_000001.png`, … in
//! delivery order, each atomically (a temporary file renamed into place), and
//! `frames.csv` (`index,stamp_ns,file`, the header stamp) last, also
//! atomically: a folder with a `frames.csv` is complete. A dry run decodes
//! every frame and writes nothing, which is how reading speed is measured.

use super::{Bag, FrameOptions};
use crate::error::{Error, Result};
use crate::util::write_atomic;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// What an extraction did.
#[derive(Clone, Debug, PartialEq)]
pub struct ExtractSummary {
    /// Frames delivered (and written, unless a dry run).
    pub frames: usize,
    /// Gray pixels delivered, in bytes.
    pub pixel_bytes: u64,
    /// Size of the last frame (width, height); `None` without frames.
    pub frame_size: Option<(usize, usize)>,
    /// Wall time of reading, decoding and writing, in seconds.
    pub elapsed_s: f64,
    /// What was recovered from (see [`Bag::warnings`]).
    pub warnings: Vec<String>,
}

/// The file name of frame `index`.
#[doc(hidden)]
pub fn frame_file_name(index: usize) -> String {
    format!("frame_{index:06}.png")
}

/// Extracts `topic` of `bag` into `out` (created if missing), or only decodes
/// it when `out` is `None`. `progress` is called after each frame with the
/// number delivered so far.
pub fn extract(
    bag: &Bag,
    topic: &str,
    options: &FrameOptions,
    out: Option<&Path>,
    progress: &dyn Fn(usize),
) -> Result<ExtractSummary> {
    let start = Instant::now();
    if let Some(dir) = out {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let mut frames = bag.frames(topic, options)?;
    let mut csv = String::from("index,stamp_ns,file\n");
    let mut summary = ExtractSummary {
        frames: 0,
        pixel_bytes: 0,
        frame_size: None,
        elapsed_s: 0.0,
        warnings: bag.warnings().to_vec(),
    };
    let mut png = Vec::new();
    for frame in frames.by_ref() {
        let frame = frame?;
        let img = &frame.image;
        if let Some(dir) = out {
            let name = frame_file_name(frame.index);
            let path = dir.join(&name);
            png.clear();
            encode_png(img, &mut png).map_err(|e| Error::Image {
                path: path.clone(),
                message: format!("cannot encode PNG: {e}"),
                source: Some(e),
            })?;
            write_atomic(&path, &png)?;
            let _ = writeln!(csv, "{},{},{}", frame.index, frame.stamp_ns, name);
        }
        summary.frames += 1;
        summary.pixel_bytes += img.data().len() as u64;
        summary.frame_size = Some((img.width(), img.height()));
        progress(summary.frames);
    }
    summary.warnings.extend_from_slice(frames.warnings());
    if let Some(dir) = out {
        write_atomic(&dir.join("frames.csv"), csv.as_bytes())?;
    }
    summary.elapsed_s = start.elapsed().as_secs_f64();
    Ok(summary)
}

fn encode_png(img: &crate::image::GrayImage, out: &mut Vec<u8>) -> image::ImageResult<()> {
    use image::ImageEncoder;
    image::codecs::png::PngEncoder::new(out).write_image(
        img.data(),
        img.width() as u32,
        img.height() as u32,
        image::ExtendedColorType::L8,
    )
}
