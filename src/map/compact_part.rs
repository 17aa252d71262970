//! The compact part of a map file (format ≥ 3): the trained PCA projection
//! and the f16/int8 codes of a compact map ([`crate::compact`]).
//!
//! Written after the reference names as: its version `u64`
//! ([`COMPACT_PART_VERSION`]), its length in bytes `u64`, the part, and the
//! CRC-32 of the part `u64`, so the part is checked on its own besides the
//! whole file's checksum. The part holds a flag (`bools`, one value) for
//! the projection, then if set: its input dimensions, mean, components,
//! scales and its re-normalisation flag; then the storage tag (0 `f32`,
//! 1 `f16`, 2 `int8`) and, for the codes: their dimensions, then the
//! binary16 bits as `u16` pairs, or the codes as bytes and the scales.
//! Format 1 and 2 files have no compact part and load as full maps.

use super::file::{Reader, Writer};
use crate::compact::{CodeData, Codes, Projection, Storage};
use crate::error::Result;

/// Version of the compact part written by this build.
pub const COMPACT_PART_VERSION: u64 = 1;

/// Writes the compact part.
pub(super) fn write(w: &mut Writer, projection: Option<&Projection>, codes: Option<&Codes>) {
    let mut p = Writer::default();
    p.bools(&[projection.is_some()]);
    if let Some(pr) = projection {
        p.usize(pr.in_dim);
        p.f32s(&pr.mean);
        p.f32s(&pr.components);
        p.f32s(&pr.scale);
        p.bools(&[pr.renormalize]);
    }
    match codes.map(|c| (c.dim, &c.data)) {
        None => p.usize(0),
        Some((dim, CodeData::F16(bits))) => {
            p.usize(1);
            p.usize(dim);
            p.u8s(&bits.iter().flat_map(|b| b.to_le_bytes()).collect::<Vec<_>>());
        }
        Some((dim, CodeData::Int8 { codes, scales })) => {
            p.usize(2);
            p.usize(dim);
            p.u8s(&codes.iter().map(|&c| c as u8).collect::<Vec<_>>());
            p.f32s(scales);
        }
    }
    w.u64(COMPACT_PART_VERSION);
    w.usize(p.bytes.len());
    w.raw(&p.bytes);
    w.u64(u64::from(crc32fast::hash(&p.bytes)));
}

/// Reads the compact part: the projection and the codes, checked for
/// finiteness and shape (the caller checks them against the map).
pub(super) fn read(r: &mut Reader) -> Result<(Option<Projection>, Option<Codes>)> {
    let version = r.u64("compact part version")?;
    if version != COMPACT_PART_VERSION {
        return Err(r.error(format!(
            "compact part version {version}; this build reads version {COMPACT_PART_VERSION}"
        )));
    }
    let len = r.usize("compact part length")?;
    let bytes = r.raw(len, "compact part")?;
    let crc = r.u64("compact part checksum")?;
    if u64::from(crc32fast::hash(&bytes)) != crc {
        return Err(r.error("the compact part is corrupt (checksum mismatch)"));
    }
    let mut p = r.sub(bytes);
    let flag = p.bools("projection flag")?;
    let projection = match flag.as_slice() {
        [false] => None,
        [true] => {
            let in_dim = p.usize("PCA input dimensions")?;
            let mean = p.f32s("PCA mean")?;
            let components = p.f32s("PCA components")?;
            let scale = p.f32s("PCA scales")?;
            let renormalize = match p.bools("PCA re-normalisation")?.as_slice() {
                [b] => *b,
                _ => return Err(p.error("the PCA re-normalisation flag is not one value")),
            };
            let pr = Projection {
                in_dim,
                mean,
                components,
                scale,
                renormalize,
            };
            pr.check().map_err(|m| p.error(m))?;
            Some(pr)
        }
        _ => return Err(p.error("the projection flag is not one value")),
    };
    let codes = match p.usize("storage tag")? {
        0 => None,
        1 => {
            let dim = p.usize("f16 dimensions")?;
            let raw = p.u8s("f16 codes")?;
            if raw.len() % 2 != 0 {
                return Err(p.error("f16 codes of an odd number of bytes"));
            }
            let bits = raw
                .chunks_exact(2)
                .map(|c| u16::from_le_bytes([c[0], c[1]]))
                .collect();
            Some(Codes {
                dim,
                data: CodeData::F16(bits),
            })
        }
        2 => {
            let dim = p.usize("int8 dimensions")?;
            let codes = p.u8s("int8 codes")?.into_iter().map(|c| c as i8).collect();
            let scales = p.f32s("int8 scales")?;
            Some(Codes {
                dim,
                data: CodeData::Int8 { codes, scales },
            })
        }
        t => return Err(p.error(format!("unknown storage tag {t}"))),
    };
    if codes.as_ref().is_some_and(|c| c.dim() == 0) {
        return Err(p.error("codes of zero dimensions"));
    }
    p.finish()?;
    Ok((projection, codes))
}

/// The storage of the codes read, for comparison with the parameters.
pub(super) fn storage(codes: Option<&Codes>) -> Storage {
    codes.map_or(Storage::F32, Codes::storage)
}
