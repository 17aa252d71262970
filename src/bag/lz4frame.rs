//! LZ4 frames (the LZ4 frame format, v1.6.x) decoded straight into the
//! chunk buffer.
//!
//! A general streaming decoder (`lz4_flex::frame::FrameDecoder`, the naive
//! twin of the tests) decodes each block into a window of its own and copies
//! it out; a chunk's uncompressed size is known from its header, so here
//! every block is decoded in place at its final offset and a linked block
//! reads its predecessors' last 64 KiB where they already are. `perf` put
//! that copy and the zeroing of the window at a quarter of lz4 chunk time.
//!
//! ```text
//! frame   magic 0x184D2204 (LE) · FLG · BD · [content size u64] · [dict id u32] · HC
//!         blocks… · end mark (u32 0) · [content checksum u32]
//! FLG     bits 7-6 version = 01 · 5 block independence · 4 block checksums ·
//!         3 content size present · 2 content checksum · 0 dict id present
//! BD      bits 6-4 maximum block size: 4 = 64 KiB, 5 = 256 KiB, 6 = 1 MiB, 7 = 4 MiB
//! HC      (xxh32(FLG … dict id, seed 0) >> 8) & 0xFF
//! block   size u32 (bit 31 set: stored uncompressed) · data · [xxh32 of data]
//! ```
//!
//! `roslz4` writes independent blocks of up to 4 MiB, a content checksum and
//! no content size; python's `lz4.frame` (rosbags) writes linked 64 KiB
//! blocks with the content size. Concatenated frames are decoded in turn,
//! skippable frames (magic 0x184D2A50–5F) skipped. Checksums that are
//! present are verified.

use twox_hash::XxHash32;

const MAGIC: u32 = 0x184D_2204;
/// A linked block may refer this far back (LZ4's window).
const WINDOW: usize = 64 << 10;

fn u32_at(b: &[u8], at: usize) -> Result<u32, String> {
    b.get(at..at + 4)
        .map(|s| u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
        .ok_or_else(|| "LZ4 frame cut short".to_string())
}

/// Decodes the LZ4 frames of `input` into `out`, which must come to exactly
/// `out.len()` bytes. `Err` says what is wrong.
pub(crate) fn decode_into(input: &[u8], out: &mut [u8]) -> Result<(), String> {
    let (mut at, mut pos) = (0usize, 0usize);
    while at < input.len() {
        let magic = u32_at(input, at)?;
        if magic & 0xFFFF_FFF0 == 0x184D_2A50 {
            let len = u32_at(input, at + 4)? as usize;
            at = at
                .checked_add(8)
                .and_then(|a| a.checked_add(len))
                .filter(|&e| e <= input.len())
                .ok_or("skippable LZ4 frame cut short")?;
            continue;
        }
        if magic != MAGIC {
            return Err(format!("not an LZ4 frame (magic 0x{magic:08x})"));
        }
        let (next, written) = frame(input, at + 4, out, pos)?;
        at = next;
        pos += written;
    }
    if pos != out.len() {
        return Err(format!(
            "LZ4 frames hold {pos} bytes, the chunk header says {}",
            out.len()
        ));
    }
    Ok(())
}

/// One frame from its descriptor at `at`, written at `out[pos..]`; returns
/// the input offset after it and the bytes written.
fn frame(input: &[u8], at: usize, out: &mut [u8], pos: usize) -> Result<(usize, usize), String> {
    let desc = input.get(at..at + 2).ok_or("LZ4 frame header cut short")?;
    let (flg, bd) = (desc[0], desc[1]);
    if flg >> 6 != 1 {
        return Err(format!("LZ4 frame version {} (expected 1)", flg >> 6));
    }
    let independent = flg & 0x20 != 0;
    let block_checksums = flg & 0x10 != 0;
    let has_size = flg & 0x08 != 0;
    let content_checksum = flg & 0x04 != 0;
    let has_dict = flg & 0x01 != 0;
    let max_block = match (bd >> 4) & 7 {
        4 => 64 << 10,
        5 => 256 << 10,
        6 => 1 << 20,
        7 => 4 << 20,
        b => return Err(format!("LZ4 block size code {b} is invalid")),
    };
    let desc_len = 2 + if has_size { 8 } else { 0 } + if has_dict { 4 } else { 0 };
    let desc = input
        .get(at..at + desc_len + 1)
        .ok_or("LZ4 frame header cut short")?;
    let hc = ((XxHash32::oneshot(0, &desc[..desc_len]) >> 8) & 0xFF) as u8;
    if hc != desc[desc_len] {
        return Err("LZ4 frame header checksum mismatch".into());
    }
    if has_dict {
        return Err("LZ4 frame needs a dictionary".into());
    }
    let content_size =
        has_size.then(|| u64::from_le_bytes(desc[2..10].try_into().unwrap_or([0; 8])));
    let mut at = at + desc_len + 1;
    let start = pos;
    let mut pos = pos;
    loop {
        let word = u32_at(input, at)?;
        at += 4;
        if word == 0 {
            break;
        }
        let stored = word & 0x8000_0000 != 0;
        let len = (word & 0x7FFF_FFFF) as usize;
        if len > max_block {
            return Err(format!(
                "LZ4 block of {len} bytes exceeds the frame's {max_block}"
            ));
        }
        let block = input.get(at..at + len).ok_or("LZ4 block cut short")?;
        at += len;
        if block_checksums {
            if XxHash32::oneshot(0, block) != u32_at(input, at)? {
                return Err("LZ4 block checksum mismatch".into());
            }
            at += 4;
        }
        let n = if stored {
            let dst = out
                .get_mut(pos..pos + len)
                .ok_or("LZ4 frame decodes to more than the chunk header says")?;
            dst.copy_from_slice(block);
            len
        } else {
            let (done, rest) = out.split_at_mut(pos);
            let rest_len = rest.len().min(max_block);
            let dst = &mut rest[..rest_len];
            let result = if independent {
                lz4_flex::block::decompress_into(block, dst)
            } else {
                let dict = &done[pos.saturating_sub(WINDOW).max(start)..];
                lz4_flex::block::decompress_into_with_dict(block, dst, dict)
            };
            result.map_err(|e| format!("corrupt LZ4 block: {e}"))?
        };
        pos += n;
    }
    if let Some(size) = content_size {
        if size != (pos - start) as u64 {
            return Err(format!(
                "LZ4 frame holds {} bytes, its header says {size}",
                pos - start
            ));
        }
    }
    if content_checksum {
        if XxHash32::oneshot(0, &out[start..pos]) != u32_at(input, at)? {
            return Err("LZ4 content checksum mismatch".into());
        }
        at += 4;
    }
    Ok((at, pos - start))
}

#[cfg(test)]
mod tests {
    use super::*;
    use lz4_flex::frame::{BlockMode, BlockSize, FrameDecoder, FrameEncoder, FrameInfo};
    use proptest::prelude::*;
    use std::io::{Read, Write};

    /// The naive twin: lz4_flex's streaming frame decoder.
    fn naive(input: &[u8]) -> std::io::Result<Vec<u8>> {
        let mut out = Vec::new();
        FrameDecoder::new(input).read_to_end(&mut out)?;
        Ok(out)
    }

    fn encode(
        data: &[u8],
        linked: bool,
        block_sums: bool,
        content_sum: bool,
        size: bool,
    ) -> Vec<u8> {
        let mut info = FrameInfo::new()
            .block_size(BlockSize::Max64KB)
            .block_mode(if linked {
                BlockMode::Linked
            } else {
                BlockMode::Independent
            })
            .block_checksums(block_sums)
            .content_checksum(content_sum);
        if size {
            info = info.content_size(Some(data.len() as u64));
        }
        let mut enc = FrameEncoder::with_frame_info(info, Vec::new());
        enc.write_all(data).unwrap();
        enc.finish().unwrap()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn equals_the_streaming_decoder(
            seed in proptest::collection::vec(any::<u8>(), 1..64),
            len in 0usize..300_000,
            linked in any::<bool>(), block_sums in any::<bool>(),
            content_sum in any::<bool>(), size in any::<bool>(),
        ) {
            // Repetitive data with some noise: long matches across block edges.
            let data: Vec<u8> = (0..len).map(|i| seed[(i / 7) % seed.len()] ^ ((i % 251 == 0) as u8)).collect();
            let frame = encode(&data, linked, block_sums, content_sum, size);
            let mut out = vec![0u8; data.len()];
            decode_into(&frame, &mut out).unwrap();
            prop_assert_eq!(&out, &naive(&frame).unwrap());
            prop_assert_eq!(&out, &data);
        }
    }

    #[test]
    fn corruption_and_wrong_sizes_are_errors() {
        let data: Vec<u8> = (0..200_000u32).map(|i| (i % 97) as u8).collect();
        let frame = encode(&data, true, true, true, false);
        let mut out = vec![0u8; data.len()];
        let mut bad = frame.clone();
        let n = bad.len();
        bad[n / 2] ^= 0x40;
        assert!(decode_into(&bad, &mut out).is_err());
        let mut short = vec![0u8; data.len() - 1];
        assert!(decode_into(&frame, &mut short).is_err());
        let mut long = vec![0u8; data.len() + 1];
        assert!(decode_into(&frame, &mut long)
            .unwrap_err()
            .contains("header says"));
        assert!(decode_into(&frame[..n - 3], &mut out).is_err());
        assert!(decode_into(b"\x04\x22\x4d\x18", &mut out).is_err());
        // A skippable frame of 2³² − 1 bytes: `8 + len` wraps a 32-bit usize.
        let skip = [0x50, 0x2a, 0x4d, 0x18, 0xff, 0xff, 0xff, 0xff];
        assert_eq!(
            decode_into(&skip, &mut out).unwrap_err(),
            "skippable LZ4 frame cut short"
        );
    }
}
