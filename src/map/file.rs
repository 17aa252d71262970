//! The binary container of map and vocabulary files, and its codec.
//!
//! # Layout
//! All integers are little-endian.
//!
//! | offset | size | content |
//! |---|---|---|
//! | 0 | 8 | magic: [`MAP_MAGIC`], [`VOCAB_MAGIC`] or [`FEATURES_MAGIC`] |
//! | 8 | 4 | format version, `u32` ([`FORMAT_VERSION`]; feature files [`FEATURES_VERSION`]) |
//! | 12 | 8 | payload length `L`, `u64` |
//! | 20 | `L` | payload |
//! | 20 + `L` | 4 | CRC-32 (IEEE, `crc32fast`) of bytes `0 … 20 + L` |
//!
//! The payload is a sequence of fields written by [`Writer`]: `u64`
//! integers, `f32` values as their IEEE bits, length-prefixed UTF-8 strings
//! and length-prefixed arrays. Its first field is always the parameters as
//! JSON, so a file can be inspected with `strings`.
//!
//! # Checks on loading
//! In order: the file is at least a header long; the magic is right (a
//! vocabulary file given as a map, or the reverse, is named as such); the
//! version is one this build reads; the length matches the file size
//! (shorter = truncated, longer = trailing bytes); the checksum matches.
//! Every read of the payload is bounds-checked and every count validated
//! before anything is allocated from it, so a damaged file gives an
//! [`Error::Format`](crate::Error::Format) naming it, never a panic.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// Magic of a map file.
pub const MAP_MAGIC: [u8; 8] = *b"VPRMAP\r\n";
/// Magic of a vocabulary file.
pub const VOCAB_MAGIC: [u8; 8] = *b"VPRVOC\r\n";
/// Magic of a feature file (`vpr features --out`; the `feature_set` submodule).
pub const FEATURES_MAGIC: [u8; 8] = *b"VPRFEA\r\n";
/// Format version of feature files written by this build (1: the first).
pub const FEATURES_VERSION: u32 = 1;
/// Format version of maps and vocabularies written by this build.
///
/// - 6: a map ends with the verification part (each reference's strongest
///   keypoints and descriptors, or a tag saying there are none; the
///   `verify_part` submodule).
/// - 5: a map's reference rows carry a layout tag (`u64` 0 dense, 1
///   block-sparse: block size, blocks per reference, block indices,
///   values) and its search kind may be 2, the block-sparse scan.
/// - 4: a compact part (PCA projection, f16/int8 codes) follows the
///   reference names (`compact_part` submodule); the parameters' JSON has
///   a `compact` field (absent in older files: a full map).
/// - 3: a map names its search (ball tree or flat scan) before the tree;
///   vocabulary files are as in 2.
/// - 2: the parameters' `detector` is the canonical detector spec, every
///   parameter given (`orb:nfeatures=500,…`).
/// - 1: `detector` is a bare registry name, meaning OpenCV's defaults; read
///   as the canonical spec of those defaults.
pub const FORMAT_VERSION: u32 = 6;
/// Oldest format version this build reads.
pub const OLDEST_VERSION: u32 = 1;

/// Bytes before the payload: magic, version, payload length.
const HEADER_LEN: usize = 20;
/// Bytes of the trailing checksum.
const CRC_LEN: usize = 4;

fn kind(magic: &[u8]) -> &'static str {
    if magic == MAP_MAGIC {
        "map"
    } else if magic == VOCAB_MAGIC {
        "vocabulary"
    } else if magic == FEATURES_MAGIC {
        "feature"
    } else {
        "unknown"
    }
}

/// The oldest and the newest format version of a kind of file that this
/// build reads; it writes the newest.
fn versions(magic: [u8; 8]) -> (u32, u32) {
    if magic == FEATURES_MAGIC {
        (FEATURES_VERSION, FEATURES_VERSION)
    } else {
        (OLDEST_VERSION, FORMAT_VERSION)
    }
}

/// Wraps `payload` in the container and writes it atomically to `path`.
pub(crate) fn write(path: &Path, magic: [u8; 8], payload: &[u8]) -> Result<()> {
    let mut bytes = Vec::with_capacity(HEADER_LEN + payload.len() + CRC_LEN);
    bytes.extend_from_slice(&magic);
    bytes.extend_from_slice(&versions(magic).1.to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(payload);
    let crc = crc32fast::hash(&bytes);
    bytes.extend_from_slice(&crc.to_le_bytes());
    crate::util::write_atomic(path, &bytes)
}

/// Reads `path`, checks the container (see the module docs) and returns a
/// reader over its payload.
pub(crate) fn read(path: &Path, magic: [u8; 8]) -> Result<Reader> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let bad = |m: String| Error::format(path, m);
    let want = kind(&magic);
    if bytes.len() < magic.len() {
        return Err(bad(format!(
            "not a vpr {want} file: {} bytes, shorter than the header (truncated?)",
            bytes.len()
        )));
    }
    if bytes[..8] != magic {
        return Err(bad(match kind(&bytes[..8]) {
            "unknown" => format!("not a vpr {want} file (wrong magic number)"),
            other => format!("is a vpr {other} file, not a {want} file"),
        }));
    }
    if bytes.len() < HEADER_LEN + CRC_LEN {
        return Err(bad(format!(
            "truncated {want} file: {} bytes, shorter than the header",
            bytes.len()
        )));
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
    let (oldest, newest) = versions(magic);
    if !(oldest..=newest).contains(&version) {
        return Err(bad(format!(
            "{want} file format version {version}; this build reads versions \
             {oldest} to {newest} (rebuild the file with this vpr: \
             `vpr vocab` / `vpr map` / `vpr features --out`)"
        )));
    }
    let len = u64::from_le_bytes(bytes[12..20].try_into().expect("8 bytes"));
    let expected = (HEADER_LEN as u64 + CRC_LEN as u64).saturating_add(len);
    let actual = bytes.len() as u64;
    if actual < expected {
        return Err(bad(format!(
            "truncated {want} file: {actual} bytes, the header announces {expected}"
        )));
    }
    if actual > expected {
        return Err(bad(format!(
            "{want} file has {} trailing bytes after its checksum",
            actual - expected
        )));
    }
    let end = bytes.len() - CRC_LEN;
    let stored = u32::from_le_bytes(bytes[end..].try_into().expect("4 bytes"));
    if crc32fast::hash(&bytes[..end]) != stored {
        return Err(bad(format!("{want} file is corrupt (checksum mismatch)")));
    }
    Ok(Reader {
        path: path.to_path_buf(),
        version,
        bytes,
        pos: HEADER_LEN,
        end,
    })
}

/// Serialises payload fields.
#[derive(Default)]
pub(crate) struct Writer {
    pub(crate) bytes: Vec<u8>,
}

impl Writer {
    pub(crate) fn u64(&mut self, v: u64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }

    pub(crate) fn usize(&mut self, v: usize) {
        self.u64(v as u64);
    }

    pub(crate) fn str(&mut self, s: &str) {
        self.usize(s.len());
        self.bytes.extend_from_slice(s.as_bytes());
    }

    pub(crate) fn f32s(&mut self, v: &[f32]) {
        self.usize(v.len());
        for x in v {
            self.bytes.extend_from_slice(&x.to_bits().to_le_bytes());
        }
    }

    pub(crate) fn usizes(&mut self, v: &[usize]) {
        self.usize(v.len());
        for &x in v {
            self.usize(x);
        }
    }

    pub(crate) fn bools(&mut self, v: &[bool]) {
        self.usize(v.len());
        self.bytes.extend(v.iter().map(|&b| u8::from(b)));
    }

    pub(crate) fn u8s(&mut self, v: &[u8]) {
        self.usize(v.len());
        self.bytes.extend_from_slice(v);
    }

    /// Bytes without a length prefix (the caller writes the length).
    pub(crate) fn raw(&mut self, v: &[u8]) {
        self.bytes.extend_from_slice(v);
    }
}

/// Bounds-checked reader of payload fields; errors name the file.
pub(crate) struct Reader {
    path: PathBuf,
    version: u32,
    bytes: Vec<u8>,
    pos: usize,
    end: usize,
}

impl Reader {
    /// The file's format version.
    pub(crate) fn version(&self) -> u32 {
        self.version
    }

    /// A reader over `bytes`, a part of this file (errors name the file).
    pub(crate) fn sub(&self, bytes: Vec<u8>) -> Reader {
        let end = bytes.len();
        Reader {
            path: self.path.clone(),
            bytes,
            pos: 0,
            end,
            version: self.version,
        }
    }

    /// An [`Error::Format`] about this file.
    pub(crate) fn error(&self, message: impl Into<String>) -> Error {
        Error::format(&self.path, message)
    }

    /// An [`Error::Format`] about this file, caused by `source`.
    pub(crate) fn caused(&self, what: &str, source: impl Into<crate::error::Cause>) -> Error {
        Error::format_caused(&self.path, what, source)
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&[u8]> {
        if self.end - self.pos < n {
            return Err(self.error(format!("payload ends inside {what}")));
        }
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    pub(crate) fn u64(&mut self, what: &str) -> Result<u64> {
        let b = self.take(8, what)?;
        Ok(u64::from_le_bytes(b.try_into().expect("8 bytes")))
    }

    pub(crate) fn usize(&mut self, what: &str) -> Result<usize> {
        let v = self.u64(what)?;
        usize::try_from(v).map_err(|_| self.error(format!("{what} = {v} is out of range")))
    }

    /// A count of items of `item_bytes` each, checked against what is left.
    /// Compared as u64, so that a count beyond a 32-bit usize gets the same
    /// message there as on 64 bits.
    pub(crate) fn count(&mut self, item_bytes: usize, what: &str) -> Result<usize> {
        let n = self.u64(what)?;
        if n.saturating_mul(item_bytes as u64) > (self.end - self.pos) as u64 {
            return Err(self.error(format!("{what}: {n} items do not fit in the payload")));
        }
        // At most the payload's length, which is a usize.
        Ok(n as usize)
    }

    pub(crate) fn str(&mut self, what: &str) -> Result<String> {
        let n = self.count(1, what)?;
        let b = self.take(n, what)?.to_vec();
        String::from_utf8(b).map_err(|_| self.error(format!("{what} is not UTF-8")))
    }

    pub(crate) fn f32s(&mut self, what: &str) -> Result<Vec<f32>> {
        let n = self.count(4, what)?;
        let b = self.take(4 * n, what)?;
        Ok(b.chunks_exact(4)
            .map(|c| f32::from_bits(u32::from_le_bytes(c.try_into().expect("4 bytes"))))
            .collect())
    }

    pub(crate) fn usizes(&mut self, what: &str) -> Result<Vec<usize>> {
        let n = self.count(8, what)?;
        (0..n).map(|_| self.usize(what)).collect()
    }

    pub(crate) fn u8s(&mut self, what: &str) -> Result<Vec<u8>> {
        let n = self.count(1, what)?;
        Ok(self.take(n, what)?.to_vec())
    }

    /// `n` bytes without a length prefix.
    pub(crate) fn raw(&mut self, n: usize, what: &str) -> Result<Vec<u8>> {
        Ok(self.take(n, what)?.to_vec())
    }

    pub(crate) fn bools(&mut self, what: &str) -> Result<Vec<bool>> {
        let n = self.count(1, what)?;
        let b = self.take(n, what)?;
        if b.iter().any(|&x| x > 1) {
            return Err(self.error(format!("{what} holds a value other than 0 and 1")));
        }
        Ok(b.iter().map(|&x| x == 1).collect())
    }

    /// Fails unless the whole payload was read.
    pub(crate) fn finish(&self) -> Result<()> {
        if self.pos != self.end {
            return Err(self.error(format!(
                "{} unread bytes at the end of the payload",
                self.end - self.pos
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(dir: &Path) -> PathBuf {
        let p = dir.join("x.bin");
        let mut w = Writer::default();
        w.str("héllo");
        w.f32s(&[1.5, -0.0, f32::MAX]);
        w.usizes(&[3, 0, 7]);
        w.bools(&[true, false]);
        write(&p, MAP_MAGIC, &w.bytes).unwrap();
        p
    }

    #[test]
    fn round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let mut r = read(&sample(dir.path()), MAP_MAGIC).unwrap();
        assert_eq!(r.str("s").unwrap(), "héllo");
        let f = r.f32s("f").unwrap();
        assert_eq!(
            f.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            [1.5f32, -0.0, f32::MAX].map(f32::to_bits)
        );
        assert_eq!(r.usizes("u").unwrap(), vec![3, 0, 7]);
        assert_eq!(r.bools("b").unwrap(), vec![true, false]);
        r.finish().unwrap();
        assert!(r.u64("past the end").is_err());
    }

    #[test]
    fn every_truncation_and_every_flipped_byte_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let p = sample(dir.path());
        let bytes = std::fs::read(&p).unwrap();
        for len in 0..bytes.len() {
            std::fs::write(&p, &bytes[..len]).unwrap();
            let e = read(&p, MAP_MAGIC).err().expect("truncated file accepted");
            assert!(e.to_string().contains("x.bin"), "{e}");
        }
        for i in 0..bytes.len() {
            let mut b = bytes.clone();
            b[i] ^= 0x10;
            std::fs::write(&p, &b).unwrap();
            assert!(read(&p, MAP_MAGIC).is_err(), "flipped byte {i} accepted");
        }
    }

    #[test]
    fn wrong_kind_and_oversized_counts_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let p = sample(dir.path());
        let e = read(&p, VOCAB_MAGIC).err().unwrap().to_string();
        assert!(
            e.contains("is a vpr map file, not a vocabulary file"),
            "{e}"
        );
        // Counts beyond a 32-bit usize get the same message on every target.
        for n in [u64::MAX, (1 << 32) + 1] {
            let q = dir.path().join("y.bin");
            let mut w = Writer::default();
            w.u64(n);
            write(&q, MAP_MAGIC, &w.bytes).unwrap();
            let mut r = read(&q, MAP_MAGIC).unwrap();
            let e = r.f32s("values").unwrap_err().to_string();
            assert!(
                e.contains(&format!("values: {n} items do not fit in the payload")),
                "{e}"
            );
        }
    }
}
