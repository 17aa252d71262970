//! The compact part of a map file (format ≥ 4): the trained PCA projection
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
//! Files of formats 1 to 3 have no compact part and load as full maps.

use super::file::{Reader, Writer};
use crate::compact::{CodeData, Codes, Projection, Storage};
use crate::error::Result;

/// First map format version with a compact part.
pub(super) const FIRST_FILE_VERSION: u32 = 4;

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
            p.u8s(
                &bits
                    .iter()
                    .flat_map(|b| b.to_le_bytes())
                    .collect::<Vec<_>>(),
            );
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
            let pr = Projection::new(in_dim, mean, components, scale, renormalize);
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

#[cfg(test)]
pub(super) mod tests {
    use super::super::{codec, file, index_of, Map, MapParams};
    use super::*;
    use crate::vocab::Vocabulary;
    use std::path::Path;

    /// A 3-reference map of 2 words × 2 dims, without going through images.
    fn tiny(compact: &str) -> Map {
        let mut params = MapParams::defaults_for("test", 2);
        params.compact = crate::compact::CompactParams::parse(compact).unwrap();
        let vocab = Vocabulary::from_centroids(vec![0.0, 0.0, 1.0, 1.0], 2).unwrap();
        let raw = vec![0.5, 0.5, 0.5, 0.5, 1.0, 0.0, 0.0, 0.0, 0.0, 0.6, 0.8, 0.0];
        let empty = vec![false; 3];
        let projection = params
            .compact
            .pca_dims
            .map(|d| Projection::train(&raw, 4, d, params.compact.whiten).unwrap());
        let rows: Vec<f32> = match &projection {
            Some(p) => raw.chunks_exact(4).flat_map(|r| p.apply(r)).collect(),
            None => raw,
        };
        let dim = rows.len() / 3;
        let codes = (params.compact.storage != Storage::F32).then(|| {
            let mut c = Codes::new(params.compact.storage, dim);
            rows.chunks_exact(dim).for_each(|r| c.push(r));
            c
        });
        let vlads = if codes.is_some() { Vec::new() } else { rows };
        let (search, searchable) =
            index_of(&vlads, &empty, dim, 40, crate::index::SearchKind::Tree).unwrap();
        Map {
            params,
            vocab,
            names: vec!["a".into(), "b".into(), "c".into()],
            empty,
            search,
            searchable,
            projection,
            codes,
            verification: None,
        }
    }

    /// Writes a container of format `version` around `payload`.
    pub(in crate::map) fn container(path: &Path, version: u32, payload: &[u8]) {
        let mut b = file::MAP_MAGIC.to_vec();
        b.extend_from_slice(&version.to_le_bytes());
        b.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        b.extend_from_slice(payload);
        let crc = crc32fast::hash(&b);
        b.extend_from_slice(&crc.to_le_bytes());
        std::fs::write(path, b).unwrap();
    }

    #[test]
    fn format_2_files_load_as_full_maps() {
        let map = tiny("none");
        let mut json = serde_json::to_value(&map.params).unwrap();
        json.as_object_mut().unwrap().remove("compact");
        let mut w = Writer::default();
        w.str(&json.to_string());
        codec::write_vocab(&mut w, &map.vocab);
        w.usize(3);
        map.names.iter().for_each(|n| w.str(n));
        w.f32s(&codec::dense_rows(&map));
        w.bools(&map.empty);
        match &map.search {
            crate::index::Search::Tree(t) => codec::write_tree(&mut w, t),
            _ => panic!("format 2 holds a ball tree"),
        }
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("v2.vprmap");
        container(&p, 2, &w.bytes);
        assert_eq!(Map::load(&p).unwrap(), map);
    }

    #[test]
    fn every_option_round_trips_and_a_damaged_part_is_named() {
        let dir = tempfile::tempdir().unwrap();
        for spec in [
            "none",
            "f16",
            "int8",
            "flight",
            "whiten",
            "pca:dims=1,store=int8",
        ] {
            let map = tiny(spec);
            let p = dir.path().join("m.vprmap");
            map.save(&p).unwrap();
            assert_eq!(Map::load(&p).unwrap(), map, "{spec}");
            // Damage one byte of the compact part (after its version and
            // length), then re-seal the file so only the part's own
            // checksum can notice.
            let bytes = std::fs::read(&p).unwrap();
            let payload = &bytes[20..bytes.len() - 4];
            let mut head = Writer::default();
            codec::write_params(&mut head, &map.params).unwrap();
            codec::write_vocab(&mut head, &map.vocab);
            head.usize(3);
            map.names.iter().for_each(|n| head.str(n));
            let mut bad = payload.to_vec();
            bad[head.bytes.len() + 16] ^= 0x01;
            container(&p, file::FORMAT_VERSION, &bad);
            let e = Map::load(&p).unwrap_err().to_string();
            assert!(
                e.contains("compact part is corrupt") && e.contains("m.vprmap"),
                "{spec}: {e}"
            );
        }
    }

    #[test]
    fn a_part_that_disagrees_with_the_parameters_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.vprmap");
        let mut map = tiny("f16");
        map.params.compact = crate::compact::CompactParams::parse("int8").unwrap();
        map.save(&p).unwrap();
        let e = Map::load(&p).unwrap_err().to_string();
        assert!(e.contains("does not match"), "{e}");
    }
}
