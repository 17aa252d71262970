//! Export of a map's vectors to the formats vector engines load (FAISS,
//! Milvus, Qdrant): NumPy `.npy` and `.fvecs`.
//!
//! # What is written
//! [`export_map`] writes, into a folder:
//! 1. `vectors.npy` or `vectors.fvecs`: one row per reference, in the
//!    map's order, exactly as the map's search compares queries with it
//!    ([`Map::searched_vector_into`]: the VLAD, its PCA projection, or the
//!    f16/int8 code decoded), so an exact L2 search over the rows ranks as
//!    `vpr query` does. A reference without descriptors has a zero row,
//!    which vpr never returns: `meta.json` lists them (`empty`) so a loader
//!    leaves them out.
//! 2. `names.txt`: the reference names, one a line, in the same order.
//! 3. `meta.json`: the detector spec, the dimension, the metric, the VLAD
//!    normalisation, the compact setting and the empty references.
//!
//! [`write_vectors`] writes query vectors (`vpr vlad`) in the same formats.
//!
//! # Formats
//! - `.npy` (NumPy format 1.0): the magic `\x93NUMPY`, version 1.0, a
//!   little-endian `u16` header length, the header
//!   `{'descr': '<f4', 'fortran_order': False, 'shape': (n, d), }` padded
//!   with spaces to a 64-byte boundary and ended by `\n`, then the `n × d`
//!   little-endian `f32` values, row-major.
//! - `.fvecs` (the TEXMEX format of the ANN benchmarks): per row, the
//!   dimension as a little-endian `i32`, then its `d` little-endian `f32`.
//!
//! # Engines' dimension caps
//! Milvus caps a vector field at 32,768 dimensions and Qdrant at 65,535;
//! a full SIFT VLAD has 262,144 (2048 words × 128). [`Engine::check`]
//! refuses an export an engine cannot take, with the reason and the remedy:
//! `--compact flight` (PCA to 256 dimensions).

use crate::error::{Error, Result};
use crate::map::Map;
use serde_json::json;
use std::path::{Path, PathBuf};

/// A vector file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// NumPy `.npy`, format 1.0, `<f4`, shape `(n, d)`.
    Npy,
    /// `.fvecs`: per row an `i32` dimension and `d` `f32`.
    Fvecs,
}

impl Format {
    /// Parses `npy` or `fvecs`.
    pub fn parse(s: &str) -> Result<Format> {
        match s {
            "npy" => Ok(Format::Npy),
            "fvecs" => Ok(Format::Fvecs),
            _ => Err(Error::invalid(format!(
                "vector format `{s}`: expected npy or fvecs"
            ))),
        }
    }

    /// The file extension, `npy` or `fvecs`.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Npy => "npy",
            Format::Fvecs => "fvecs",
        }
    }
}

/// A vector engine whose dimension cap an export is checked against.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Engine {
    /// FAISS: no cap.
    Faiss,
    /// Milvus (and Milvus Lite): at most 32,768 dimensions.
    Milvus,
    /// Qdrant: at most 65,535 dimensions.
    Qdrant,
}

#[doc(hidden)]
/// Dimensions a Milvus vector field takes at most.
pub const MILVUS_MAX_DIM: usize = 32_768;
#[doc(hidden)]
/// Dimensions a Qdrant vector takes at most.
pub const QDRANT_MAX_DIM: usize = 65_535;

impl Engine {
    /// Parses `faiss`, `milvus` or `qdrant`.
    pub fn parse(s: &str) -> Result<Engine> {
        match s {
            "faiss" => Ok(Engine::Faiss),
            "milvus" => Ok(Engine::Milvus),
            "qdrant" => Ok(Engine::Qdrant),
            _ => Err(Error::invalid(format!(
                "engine `{s}`: expected faiss, milvus or qdrant"
            ))),
        }
    }

    /// The engine's name.
    pub fn name(self) -> &'static str {
        match self {
            Engine::Faiss => "FAISS",
            Engine::Milvus => "Milvus",
            Engine::Qdrant => "Qdrant",
        }
    }

    /// The most dimensions the engine takes, `None` without a cap.
    pub fn max_dim(self) -> Option<usize> {
        match self {
            Engine::Faiss => None,
            Engine::Milvus => Some(MILVUS_MAX_DIM),
            Engine::Qdrant => Some(QDRANT_MAX_DIM),
        }
    }

    /// Fails, with the reason and the remedy, if vectors of `dim`
    /// dimensions exceed the engine's cap.
    pub fn check(self, dim: usize) -> Result<()> {
        match self.max_dim() {
            Some(max) if dim > max => Err(Error::invalid(format!(
                "{} takes vectors of at most {max} dimensions; this map's have {dim}. \
                 Build a compact map (`vpr map … --compact flight`: PCA to 256 dimensions) \
                 and export that",
                self.name()
            ))),
            _ => Ok(()),
        }
    }
}

#[doc(hidden)]
/// The engines whose cap vectors of `dim` dimensions exceed, and the note
/// `vpr export` prints about them (empty when none does).
pub fn cap_note(dim: usize) -> String {
    let over: Vec<String> = [Engine::Milvus, Engine::Qdrant]
        .into_iter()
        .filter_map(|e| {
            e.max_dim()
                .filter(|&m| dim > m)
                .map(|m| format!("{} (≤ {m})", e.name()))
        })
        .collect();
    if over.is_empty() {
        return String::new();
    }
    format!(
        "note: {dim} dimensions exceed the cap of {}; FAISS takes them. For those \
         engines build a compact map (`vpr map … --compact flight`, 256 dimensions)",
        over.join(" and ")
    )
}

#[doc(hidden)]
/// The bytes of `rows` (`n × dim` values, row-major) in `format`.
pub fn encode_vectors(rows: &[f32], dim: usize, format: Format) -> Result<Vec<u8>> {
    if dim == 0 || !rows.len().is_multiple_of(dim) {
        return Err(Error::invalid(format!(
            "{} values are not rows of {dim}",
            rows.len()
        )));
    }
    let n = rows.len() / dim;
    // Checked: on 32 bits four bytes per value can exceed the address space.
    let bytes = rows
        .len()
        .checked_add(n)
        .and_then(|v| v.checked_mul(4))
        .ok_or_else(|| {
            Error::invalid(format!(
                "{n} rows of {dim} values do not fit in memory here"
            ))
        })?;
    let mut out = match format {
        Format::Npy => npy_header(n, dim),
        Format::Fvecs => Vec::new(),
    };
    out.reserve(bytes);
    let d = i32::try_from(dim)
        .map_err(|_| Error::invalid(format!("{dim} dimensions do not fit fvecs' i32")))?;
    for row in rows.chunks_exact(dim) {
        if format == Format::Fvecs {
            out.extend_from_slice(&d.to_le_bytes());
        }
        for v in row {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    Ok(out)
}

#[doc(hidden)]
/// Writes `rows` (`n × dim` values) to `path` in `format`, atomically.
pub fn write_vectors(path: &Path, rows: &[f32], dim: usize, format: Format) -> Result<()> {
    crate::util::write_atomic(path, &encode_vectors(rows, dim, format)?)
}

/// NumPy format 1.0's preamble and header for an `n × d` `<f4` array.
fn npy_header(n: usize, d: usize) -> Vec<u8> {
    let dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({n}, {d}), }}");
    // Magic (6) + version (2) + length (2) + header, a multiple of 64.
    let unpadded = 10 + dict.len() + 1;
    let pad = (64 - unpadded % 64) % 64;
    let len = (dict.len() + pad + 1) as u16;
    let mut out = Vec::with_capacity(unpadded + pad);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&len.to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.extend(std::iter::repeat_n(b' ', pad));
    out.push(b'\n');
    out
}

#[doc(hidden)]
/// What [`export_map`] wrote.
#[derive(Clone, Debug)]
pub struct Exported {
    /// The vector file.
    pub vectors: PathBuf,
    /// Rows written (every reference).
    pub rows: usize,
    /// Their dimension.
    pub dim: usize,
    /// References without descriptors (zero rows), by index.
    pub empty: Vec<usize>,
}

/// Writes `map`'s vectors, names and description into folder `dir`
/// (created if missing; see the module docs), each file atomically.
pub fn export_map(map: &Map, dir: &Path, format: Format) -> Result<Exported> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let dim = map.index_dim();
    let mut rows = vec![0.0f32; map.len() * dim];
    for (i, row) in rows.chunks_exact_mut(dim).enumerate() {
        map.searched_vector_into(i, row);
    }
    let vectors = dir.join(format!("vectors.{}", format.extension()));
    write_vectors(&vectors, &rows, dim, format)?;
    let mut names = map.names().join("\n");
    names.push('\n');
    crate::util::write_atomic(&dir.join("names.txt"), names.as_bytes())?;
    let p = map.params();
    let empty: Vec<usize> = (0..map.len()).filter(|&i| map.empty_flags()[i]).collect();
    let meta = json!({
        "vectors": vectors.file_name().map(|n| n.to_string_lossy().into_owned()),
        "format": format.extension(),
        "rows": map.len(),
        "dim": dim,
        "vlad_dim": map.vlad_dim(),
        "metric": "L2",
        "detector": p.detector,
        "words": p.words,
        "binary_mode": p.binary_mode,
        "normalisation": {
            "power": "signed square root",
            "intra_normalize": p.intra_normalize,
            "l2": true,
        },
        "compact": p.compact.spec(),
        "storage": p.compact.storage.name(),
        "pca_dims": map.projection().map(|q| q.out_dim()),
        "whiten": p.compact.whiten,
        "empty": empty,
        "engines_max_dim": {
            "milvus": MILVUS_MAX_DIM,
            "qdrant": QDRANT_MAX_DIM,
        },
    });
    let text = serde_json::to_string_pretty(&meta).map_err(|e| Error::caused("meta.json", e))?;
    crate::util::write_atomic(&dir.join("meta.json"), format!("{text}\n").as_bytes())?;
    Ok(Exported {
        vectors,
        rows: map.len(),
        dim,
        empty,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_header_is_aligned_and_fvecs_rows_carry_their_dimension() {
        for (n, d) in [(0, 1), (3, 256), (6711, 262_144)] {
            let h = npy_header(n, d);
            assert_eq!(h.len() % 64, 0);
            assert_eq!(*h.last().unwrap(), b'\n');
            assert_eq!(usize::from(u16::from_le_bytes([h[8], h[9]])) + 10, h.len());
        }
        let b = encode_vectors(&[1.0, -2.0, 0.5, 4.0], 2, Format::Fvecs).unwrap();
        assert_eq!(b.len(), 2 * (4 + 8));
        assert_eq!(&b[..4], &2i32.to_le_bytes());
        assert_eq!(&b[12..16], &2i32.to_le_bytes());
        assert_eq!(&b[16..20], &0.5f32.to_le_bytes());
        assert!(encode_vectors(&[1.0; 3], 2, Format::Npy).is_err());
    }

    #[test]
    fn engines_refuse_what_they_cannot_take_with_the_remedy() {
        assert!(Engine::Milvus.check(32_768).is_ok());
        let e = Engine::Milvus.check(262_144).unwrap_err().to_string();
        assert!(
            e.contains("at most 32768") && e.contains("--compact flight"),
            "{e}"
        );
        assert!(Engine::Qdrant.check(65_535).is_ok());
        assert!(Engine::Qdrant.check(65_536).is_err());
        assert!(Engine::Faiss.check(262_144).is_ok());
        assert!(cap_note(256).is_empty());
        let note = cap_note(40_000);
        assert!(
            note.contains("Milvus") && !note.contains("Qdrant"),
            "{note}"
        );
    }
}
