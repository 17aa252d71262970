//! An image topic of a bag as an indexed [`ImageSource`], for datasets.
//!
//! Opening walks the topic once (through the index, or by scan) and keeps
//! only where each selected frame is: chunk position and offset, 24 bytes a
//! frame. `load(i)` reads and decompresses frame `i`'s chunk and decodes the
//! frame; the last chunk is kept, so frames loaded in order decompress each
//! chunk once. Memory stays at one chunk (per concurrent loader) plus the
//! frame list.

use super::frames::{decode_at, Location};
use super::record::Op;
use super::{Bag, BagFile, FrameOptions};
use crate::error::{Error, Result};
use crate::image::GrayImage;
use crate::source::ImageSource;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// The frames of one image topic of a bag, loadable by index.
#[derive(Debug)]
pub struct BagSource {
    path: PathBuf,
    frames: Vec<Location>,
    last_chunk: Mutex<Option<(u64, Arc<Vec<u8>>)>>,
    warnings: Vec<String>,
    truncated: bool,
}

impl BagSource {
    /// Lists the frames of `topic` in `path`, keeping every `every`-th
    /// (≥ 1). An unknown or non-image topic, or a topic without frames, is
    /// an error.
    pub fn open(path: impl AsRef<Path>, topic: &str, every: usize) -> Result<BagSource> {
        let bag = Bag::open(path.as_ref())?;
        let options = FrameOptions {
            every,
            ..FrameOptions::default()
        };
        let mut stream = bag.frames(topic, &options)?;
        let mut frames = Vec::new();
        while let Some(loc) = stream.next_location()? {
            frames.push(loc);
        }
        if frames.is_empty() {
            return Err(Error::format(
                &bag.path,
                format!("topic {topic} has no frames"),
            ));
        }
        let mut warnings = bag.warnings().to_vec();
        warnings.extend_from_slice(stream.warnings());
        Ok(BagSource {
            path: bag.path,
            frames,
            last_chunk: Mutex::new(None),
            warnings,
            truncated: stream.truncated(),
        })
    }

    /// What opening the bag recovered from (see [`Bag::warnings`]).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Whether the bag is truncated: the frames listed are those of its
    /// intact chunks (see [`BagSource::warnings`]).
    pub fn truncated(&self) -> bool {
        self.truncated
    }

    /// The receipt time (ns) of frame `i`.
    pub fn time_ns(&self, i: usize) -> u64 {
        self.frames[i].time_ns
    }

    fn chunk(&self, pos: u64) -> Result<Arc<Vec<u8>>> {
        if let Ok(guard) = self.last_chunk.lock() {
            if let Some((p, buf)) = guard.as_ref() {
                if *p == pos {
                    return Ok(Arc::clone(buf));
                }
            }
        }
        let mut f = BagFile::open(&self.path)?;
        let rec = f.expect(pos, Op::Chunk).map_err(|e| f.err(e.message()))?;
        let (mut scratch, mut buf) = (Vec::new(), Vec::new());
        f.chunk(&rec, &mut scratch, &mut buf)
            .map_err(|e| f.err(e.message()))?;
        let buf = Arc::new(buf);
        if let Ok(mut guard) = self.last_chunk.lock() {
            *guard = Some((pos, Arc::clone(&buf)));
        }
        Ok(buf)
    }
}

impl ImageSource for BagSource {
    fn len(&self) -> usize {
        self.frames.len()
    }

    fn name(&self, i: usize) -> String {
        format!("frame_{i:06}")
    }

    fn load(&self, i: usize) -> Result<GrayImage> {
        let loc = *self
            .frames
            .get(i)
            .ok_or_else(|| Error::invalid(format!("frame {i} out of range")))?;
        let buf = self.chunk(loc.chunk_pos)?;
        decode_at(&buf, loc)
            .map(|(_, img)| img)
            .map_err(|m| Error::format(&self.path, m))
    }
}
