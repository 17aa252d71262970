//! The feature cache: one file per (detector configuration, image), so that
//! an interrupted study resumes and a repeated one skips extraction.
//!
//! # Key
//! `cache/<S>/<H>.feat` under the study's output folder, where `S` is the
//! FNV-1a 64 hash of the canonical detector spec (every parameter, so
//! `orb` and `orb:nfeatures=1000` never share entries) and `H` the FNV-1a 64
//! hash of the image content (width, height, then the pixels). The entry
//! repeats the full spec, the image hash and size, so a hash collision or a
//! renamed file is detected rather than trusted.
//!
//! # Entry layout (little endian)
//! `MAGIC` (8 bytes), `VERSION` (u32), spec (u32 length + UTF-8), image hash
//! (u64), width, height (u32), keypoint count `n` (u32), `n` keypoints (x, y,
//! size, angle, response as f32 bits, octave, class_id as i32), descriptor
//! kind (u8: 0 binary, 1 float), columns (u32), data length (u32) and data
//! (bytes, or f32 bits), then the CRC-32 of everything before it.
//!
//! An entry that is truncated, fails its checksum, has another version, or
//! names another spec, image or size is recomputed and rewritten (atomically,
//! [`write_atomic`]); it is never used.
//!
//! # Example
//! ```
//! use vpr::study::cache::CachedDetector;
//! use vpr::dataset::{synthetic::TrainingSource, ImageSource};
//!
//! let dir = tempfile::tempdir()?;
//! let orb = vpr::features::detector("orb:nfeatures=100")?;
//! let image = TrainingSource.load(0)?;
//! let first = CachedDetector::new(orb.as_ref(), dir.path()).features(&image)?;
//! // A new process (a new wrapper) reads the entry instead of extracting.
//! let cache = CachedDetector::new(orb.as_ref(), dir.path());
//! assert_eq!(*cache.features(&image)?, *first);
//! assert_eq!(cache.stats().hits, 1);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::error::{Error, Result};
use crate::features::{Descriptors, Detector, Features, KeyPoint};
use crate::image::GrayImage;
use crate::util::write_atomic;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// First bytes of a cache entry.
pub const MAGIC: [u8; 8] = *b"VPRFEAT\0";
/// Version of the entry layout; entries of another version are recomputed.
pub const VERSION: u32 = 1;

/// FNV-1a, 64 bits: offset basis and prime of the specification.
const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
/// The FNV-1a 64 prime.
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

fn fnv1a(chunks: &[&[u8]]) -> u64 {
    let mut h = FNV_OFFSET;
    for chunk in chunks {
        for &b in *chunk {
            h ^= u64::from(b);
            h = h.wrapping_mul(FNV_PRIME);
        }
    }
    h
}

/// The content hash of an image: FNV-1a 64 of its width, height and pixels.
pub fn image_hash(image: &GrayImage) -> u64 {
    fn dim(v: usize) -> [u8; 8] {
        (v as u64).to_le_bytes()
    }
    fnv1a(&[&dim(image.width()), &dim(image.height()), image.data()])
}

/// The folder under `root` of the entries of the canonical detector spec `spec`.
pub fn config_dir(root: &Path, spec: &str) -> PathBuf {
    root.join(format!("{:016x}", fnv1a(&[spec.as_bytes()])))
}

/// How the cache answered, counted over its life.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CacheStats {
    /// Entries read from disk and used.
    pub hits: usize,
    /// Images extracted because no entry existed.
    pub misses: usize,
    /// Entries found but refused (damaged or of another configuration), then recomputed.
    pub rejected: usize,
}

/// A detector whose `detect_and_compute` answers from the cache when it can.
///
/// It reports the wrapped detector's name and spec, so maps built through
/// it accept queries from the plain detector. Entries used in this process
/// are also kept in memory, so building several maps from one image set
/// reads each file once.
pub struct CachedDetector<'a> {
    inner: &'a dyn Detector,
    spec: String,
    dir: PathBuf,
    memory: Mutex<HashMap<u64, Arc<Features>>>,
    hits: AtomicUsize,
    misses: AtomicUsize,
    rejected: AtomicUsize,
}

impl<'a> CachedDetector<'a> {
    /// Wraps `inner`, keeping entries under `root/<spec hash>/`.
    pub fn new(inner: &'a dyn Detector, root: &Path) -> CachedDetector<'a> {
        let spec = inner.spec();
        let dir = config_dir(root, &spec);
        CachedDetector {
            inner,
            spec,
            dir,
            memory: Mutex::new(HashMap::new()),
            hits: AtomicUsize::new(0),
            misses: AtomicUsize::new(0),
            rejected: AtomicUsize::new(0),
        }
    }

    /// The folder of this configuration's entries.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The entry file of an image hash.
    pub fn entry_path(&self, hash: u64) -> PathBuf {
        self.dir.join(format!("{hash:016x}.feat"))
    }

    /// Hits, misses and rejected entries so far.
    pub fn stats(&self) -> CacheStats {
        CacheStats {
            hits: self.hits.load(Ordering::Relaxed),
            misses: self.misses.load(Ordering::Relaxed),
            rejected: self.rejected.load(Ordering::Relaxed),
        }
    }

    /// The features of `image`: from memory, else from a valid entry, else
    /// extracted and stored.
    pub fn features(&self, image: &GrayImage) -> Result<Arc<Features>> {
        let hash = image_hash(image);
        if let Some(f) = self.lock().get(&hash) {
            return Ok(Arc::clone(f));
        }
        let path = self.entry_path(hash);
        let mut refused = false;
        let cached = match std::fs::read(&path) {
            Ok(bytes) => {
                let f = decode(&bytes, &self.spec, hash, image);
                refused = f.is_none();
                f
            }
            Err(_) => None,
        };
        let features = match cached {
            Some(f) => {
                self.hits.fetch_add(1, Ordering::Relaxed);
                f
            }
            None => {
                let f = self.inner.detect_and_compute(image)?;
                std::fs::create_dir_all(&self.dir).map_err(|e| Error::io(&self.dir, e))?;
                write_atomic(&path, &encode(&f, &self.spec, hash, image))?;
                let counter = if refused {
                    &self.rejected
                } else {
                    &self.misses
                };
                counter.fetch_add(1, Ordering::Relaxed);
                f
            }
        };
        let features = Arc::new(features);
        self.lock().insert(hash, Arc::clone(&features));
        Ok(features)
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<u64, Arc<Features>>> {
        self.memory.lock().unwrap_or_else(|p| p.into_inner())
    }
}

impl Detector for CachedDetector<'_> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    fn spec(&self) -> String {
        self.spec.clone()
    }

    fn descriptor(&self) -> Option<crate::features::DescriptorKind> {
        self.inner.descriptor()
    }

    fn detect(&self, image: &GrayImage) -> Result<Vec<KeyPoint>> {
        Ok(self.features(image)?.keypoints.clone())
    }

    fn detect_and_compute(&self, image: &GrayImage) -> Result<Features> {
        Ok(self.features(image)?.as_ref().clone())
    }

    fn compute(&self, image: &GrayImage, keypoints: &[KeyPoint]) -> Result<Features> {
        self.inner.compute(image, keypoints)
    }
}

fn put_u32(out: &mut Vec<u8>, v: usize) {
    out.extend_from_slice(&(v as u32).to_le_bytes());
}

/// The bytes of a cache entry.
fn encode(f: &Features, spec: &str, hash: u64, image: &GrayImage) -> Vec<u8> {
    let mut out = Vec::new();
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    put_u32(&mut out, spec.len());
    out.extend_from_slice(spec.as_bytes());
    out.extend_from_slice(&hash.to_le_bytes());
    put_u32(&mut out, image.width());
    put_u32(&mut out, image.height());
    put_u32(&mut out, f.keypoints.len());
    for k in &f.keypoints {
        for v in [k.x, k.y, k.size, k.angle, k.response] {
            out.extend_from_slice(&v.to_bits().to_le_bytes());
        }
        out.extend_from_slice(&k.octave.to_le_bytes());
        out.extend_from_slice(&k.class_id.to_le_bytes());
    }
    match &f.descriptors {
        Descriptors::Binary { cols, data } => {
            out.push(0);
            put_u32(&mut out, *cols);
            put_u32(&mut out, data.len());
            out.extend_from_slice(data);
        }
        Descriptors::Float { cols, data } => {
            out.push(1);
            put_u32(&mut out, *cols);
            put_u32(&mut out, data.len());
            for v in data {
                out.extend_from_slice(&v.to_bits().to_le_bytes());
            }
        }
    }
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// A bounds-checked reader over an entry.
struct Cursor<'b> {
    bytes: &'b [u8],
}

impl<'b> Cursor<'b> {
    fn take(&mut self, n: usize) -> Option<&'b [u8]> {
        if n > self.bytes.len() {
            return None;
        }
        let (head, tail) = self.bytes.split_at(n);
        self.bytes = tail;
        Some(head)
    }

    fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes(self.take(4)?.try_into().ok()?))
    }

    fn len(&mut self, item: usize) -> Option<usize> {
        let n = self.u32()? as usize;
        (n.checked_mul(item)? <= self.bytes.len()).then_some(n)
    }

    fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }

    fn f32(&mut self) -> Option<f32> {
        self.u32().map(f32::from_bits)
    }

    fn i32(&mut self) -> Option<i32> {
        self.u32().map(|v| v as i32)
    }
}

/// The features of a valid entry for (`spec`, `hash`, `image`'s size);
/// `None` for anything else.
fn decode(bytes: &[u8], spec: &str, hash: u64, image: &GrayImage) -> Option<Features> {
    let body_len = bytes.len().checked_sub(4)?;
    let (body, crc) = bytes.split_at(body_len);
    if crc32fast::hash(body) != u32::from_le_bytes(crc.try_into().ok()?) {
        return None;
    }
    let mut c = Cursor { bytes: body };
    if c.take(8)? != MAGIC || c.u32()? != VERSION {
        return None;
    }
    let n = c.len(1)?;
    if c.take(n)? != spec.as_bytes() || c.u64()? != hash {
        return None;
    }
    if c.u32()? as usize != image.width() || c.u32()? as usize != image.height() {
        return None;
    }
    let n = c.len(28)?;
    let mut keypoints = Vec::with_capacity(n);
    for _ in 0..n {
        keypoints.push(KeyPoint {
            x: c.f32()?,
            y: c.f32()?,
            size: c.f32()?,
            angle: c.f32()?,
            response: c.f32()?,
            octave: c.i32()?,
            class_id: c.i32()?,
        });
    }
    let kind = c.take(1)?[0];
    let cols = c.u32()? as usize;
    let descriptors = match kind {
        0 => {
            let len = c.len(1)?;
            Descriptors::Binary {
                cols,
                data: c.take(len)?.to_vec(),
            }
        }
        1 => {
            let len = c.len(4)?;
            let data = (0..len).map(|_| c.f32()).collect::<Option<Vec<f32>>>()?;
            Descriptors::Float { cols, data }
        }
        _ => return None,
    };
    let rows_ok = if cols == 0 {
        keypoints.is_empty() && descriptors.rows() == 0
    } else {
        descriptors.rows() * cols == descriptor_len(&descriptors) && descriptors.rows() == n
    };
    (rows_ok && c.bytes.is_empty()).then_some(Features {
        keypoints,
        descriptors,
    })
}

fn descriptor_len(d: &Descriptors) -> usize {
    match d {
        Descriptors::Binary { data, .. } => data.len(),
        Descriptors::Float { data, .. } => data.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image() -> GrayImage {
        let data = (0..64 * 48)
            .map(|i| ((i * 37 + (i / 64) * 11) % 251) as u8)
            .collect();
        GrayImage::from_vec(64, 48, data).unwrap()
    }

    #[test]
    fn entries_round_trip_and_refuse_other_keys() {
        let img = image();
        let f = Features {
            keypoints: vec![KeyPoint {
                x: 1.5,
                y: 2.25,
                size: 7.0,
                angle: 90.0,
                response: 0.01,
                octave: -1,
                class_id: 3,
            }],
            descriptors: Descriptors::Float {
                cols: 2,
                data: vec![0.5, -1.0],
            },
        };
        let hash = image_hash(&img);
        let bytes = encode(&f, "sift:a=1", hash, &img);
        assert_eq!(decode(&bytes, "sift:a=1", hash, &img), Some(f));
        assert_eq!(decode(&bytes, "sift:a=2", hash, &img), None);
        assert_eq!(decode(&bytes, "sift:a=1", hash ^ 1, &img), None);
        for cut in [0, 1, 8, bytes.len() / 2, bytes.len() - 1] {
            assert_eq!(decode(&bytes[..cut], "sift:a=1", hash, &img), None, "{cut}");
        }
        let mut flipped = bytes.clone();
        flipped[bytes.len() / 2] ^= 0x10;
        assert_eq!(decode(&flipped, "sift:a=1", hash, &img), None);
    }

    #[test]
    fn image_hash_sees_size_and_pixels() {
        let img = image();
        let mut other = img.data().to_vec();
        other[100] ^= 1;
        let changed = GrayImage::from_vec(64, 48, other).unwrap();
        assert_ne!(image_hash(&img), image_hash(&changed));
        let reshaped = GrayImage::from_vec(48, 64, img.data().to_vec()).unwrap();
        assert_ne!(image_hash(&img), image_hash(&reshaped));
    }
}
