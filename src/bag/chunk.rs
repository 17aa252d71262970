//! Chunk decompression: `none`, `bz2` and `lz4`.
//!
//! A chunk record's header names its `compression` and the uncompressed
//! `size`; its data is the compressed block of connection and message
//! records.
//!
//! - `none`: the data is the records.
//! - `bz2`: one bzip2 stream (`rosbag` writes it with `BZ2_bzBuffToBuffCompress`,
//!   block size 9), decoded by the `bzip2` crate's pure-Rust backend.
//! - `lz4`: one LZ4 frame (the LZ4 frame format, v1.6.x). ROS's own
//!   `roslz4` writes independent blocks (`B.Indep = 1`), 4 MiB maximum
//!   block size, a content checksum and no content size; `rosbags` (python
//!   `lz4.frame`) writes linked blocks with the content size. Both are read
//!   by the frame decoder of `src/bag/lz4frame.rs` (blocks by `lz4_flex`), which checks
//!   the checksums that are present.
//!
//! The output never grows past the declared `size` (+1 byte to detect an
//! overrun), and its up-front reservation is capped, so a corrupt `size` or
//! a decompression bomb cannot take more memory than the chunk's true
//! content or [`MAX_CHUNK_SIZE`](super::MAX_CHUNK_SIZE).

use std::io::Read;

/// The compression of a chunk.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Compression {
    /// Stored as is.
    None,
    /// bzip2.
    Bz2,
    /// An LZ4 frame.
    Lz4,
}

impl Compression {
    /// The name used in the chunk header.
    pub fn name(self) -> &'static str {
        match self {
            Compression::None => "none",
            Compression::Bz2 => "bz2",
            Compression::Lz4 => "lz4",
        }
    }

    pub(crate) fn from_name(name: &str) -> Result<Compression, String> {
        match name {
            "none" => Ok(Compression::None),
            "bz2" => Ok(Compression::Bz2),
            "lz4" => Ok(Compression::Lz4),
            other => Err(format!(
                "unsupported chunk compression '{other}' (none, bz2, lz4)"
            )),
        }
    }
}

/// LZ4's largest expansion: a match token can stand for at most 255 more
/// bytes per input byte.
const LZ4_MAX_RATIO: usize = 256;

/// Up-front reservation cap for a decompressed chunk (bytes); beyond it the
/// buffer grows only as real output arrives.
const RESERVE_CAP: usize = 64 << 20;

/// Up-front reservation for a bz2 chunk per compressed byte: a generous
/// ratio for camera frames, so a small chunk whose header claims hundreds
/// of megabytes reserves little (found by `examples/fuzz`: 5 KB bags
/// reserved 64 MiB); a chunk that really expands more grows its buffer as
/// the output arrives.
const BZ2_RESERVE_RATIO: usize = 16;

/// Decompresses `data` into `out` (replacing its contents), which must come
/// to exactly `size` bytes. `Err` says what went wrong (the caller adds the
/// chunk's offset).
pub(crate) fn decompress(
    compression: Compression,
    data: &[u8],
    size: u32,
    out: &mut Vec<u8>,
) -> Result<(), String> {
    let size = size as usize;
    if compression == Compression::Lz4 {
        // LZ4 expands at most 255:1, so a larger `size` is corrupt; this
        // bounds the up-front buffer by the real input.
        if size
            > data
                .len()
                .saturating_mul(LZ4_MAX_RATIO)
                .saturating_add(1 << 16)
        {
            return Err(format!(
                "lz4 chunk of {} bytes cannot decompress to {size}",
                data.len()
            ));
        }
        // Resized in place: a reused buffer is not zeroed first.
        if out.len() < size {
            out.resize(size, 0);
        }
        out.truncate(size);
        return super::lz4frame::decode_into(data, out)
            .map_err(|m| format!("corrupt lz4 chunk: {m}"));
    }
    out.clear();
    let result = match compression {
        Compression::Bz2 => {
            out.reserve(
                size.min(RESERVE_CAP)
                    .min(data.len().saturating_mul(BZ2_RESERVE_RATIO)),
            );
            bzip2::read::BzDecoder::new(data)
                .take(size as u64 + 1)
                .read_to_end(out)
                .map(drop)
        }
        _ => {
            out.extend_from_slice(data);
            Ok(())
        }
    };
    result.map_err(|e| format!("corrupt {} chunk: {e}", compression.name()))?;
    if out.len() != size {
        return Err(format!(
            "{} chunk decompresses to {}{} bytes, its header says {size}",
            compression.name(),
            if out.len() > size { "more than " } else { "" },
            out.len().min(size)
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for c in [Compression::None, Compression::Bz2, Compression::Lz4] {
            assert_eq!(Compression::from_name(c.name()), Ok(c));
        }
        assert!(Compression::from_name("zstd").unwrap_err().contains("zstd"));
    }

    #[test]
    fn wrong_size_and_garbage_are_errors() {
        let mut out = Vec::new();
        let e = decompress(Compression::None, b"abc", 4, &mut out).unwrap_err();
        assert!(e.contains("header says 4"), "{e}");
        let e = decompress(Compression::Bz2, b"not bzip2", 10, &mut out).unwrap_err();
        assert!(e.contains("corrupt bz2"), "{e}");
        let e = decompress(Compression::Lz4, b"not lz4!", 10, &mut out).unwrap_err();
        assert!(e.contains("corrupt lz4"), "{e}");
    }

    /// Regression (issue 17's fuzz driver): a bz2 chunk of a few bytes
    /// whose header claims 400 MB reserved 64 MiB before failing.
    #[test]
    fn a_small_bz2_chunk_claiming_a_huge_size_reserves_little() {
        let mut enc = bzip2::write::BzEncoder::new(Vec::new(), bzip2::Compression::best());
        std::io::Write::write_all(&mut enc, &[7u8; 3000]).unwrap();
        let data = enc.finish().unwrap();
        let mut out = Vec::new();
        let e = decompress(Compression::Bz2, &data, 419_921_280, &mut out).unwrap_err();
        assert!(e.contains("decompresses to 3000 bytes"), "{e}");
        assert!(
            out.capacity() < 64 << 10,
            "reserved {} bytes",
            out.capacity()
        );
        decompress(Compression::Bz2, &data, 3000, &mut out).unwrap();
        assert_eq!(out, [7u8; 3000]);
    }
}
