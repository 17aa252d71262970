//! The payloads of map and vocabulary files: what is stored, in which
//! order, and the checks on reading it back. The container around a
//! payload (magic, version, length, checksum) is the `file` submodule's.
//!
//! # Payloads
//! Fields in order, each written by the container's `Writer`:
//!
//! - **vocabulary file**: the [`MapParams`] as JSON, then the vocabulary
//!   (its dimensions and its centres, row-major);
//! - **map file**: the [`MapParams`] as JSON, the vocabulary, the number of
//!   reference images and their names, the compact part (format 4 on), the
//!   reference VLADs, their empty flags, the search kind (format 3 on: `u64`
//!   0 = ball tree, 1 = flat scan, 2 = block-sparse scan from format 5;
//!   formats 1 and 2 always hold a tree, without the field) and, for a ball
//!   tree, the tree (leaf size, point permutation, nodes as start, end,
//!   left, right and radius, then the node centres), then (format 6 on) the
//!   verification part (the `verify_part` submodule). A flat scan stores
//!   nothing more in place of the tree: it is the VLADs. The VLADs are every reference's row,
//!   row-major (zeros for an empty one), up to format 4; from format 5 they
//!   open with a layout tag: 0 = those dense rows, 1 = block-sparse (only
//!   with the sparse scan): the block size, the number of non-zero blocks
//!   of every reference (0 for an empty one), their block indices
//!   (increasing within a reference) and their values, reference by
//!   reference.
//!
//! # Checks on reading
//! The parameters' detector spec is canonicalised through the registry
//! (format 1 stored a bare name, meaning OpenCV's defaults) and the
//! parameters checked; the vocabulary's size must match the parameters';
//! the counts of names, VLAD values and flags must agree; the search kind
//! must be known; a ball tree is rebuilt from the VLADs and must equal
//! the stored one byte for byte; block-sparse rows must have the
//! vocabulary's descriptor width as block size, one count per reference
//! and none for an empty one, counts that do not overflow, block indices
//! strictly increasing and in range, as many values as blocks, all finite,
//! no block all zero, and go with the sparse scan only (never with a
//! compact map).
//! Any failure is an [`Error::Format`] naming the file.

use super::file::{self, Reader, Writer, MAP_MAGIC, VOCAB_MAGIC};
use super::{Map, MapParams};
use crate::error::{Error, Result};
use crate::features;
use crate::index::{BallTree, Search, SearchKind, SparseScan};
use crate::vocab::Vocabulary;
use std::path::Path;

/// Writes `map` to `path` atomically ([`Map::save`]).
pub(super) fn save_map(path: &Path, map: &Map) -> Result<()> {
    let mut w = Writer::default();
    write_params(&mut w, &map.params)?;
    write_vocab(&mut w, &map.vocab);
    w.usize(map.names.len());
    for n in &map.names {
        w.str(n);
    }
    super::compact_part::write(&mut w, map.projection.as_ref(), map.codes.as_ref());
    match &map.search {
        Search::Sparse(s) => write_sparse(&mut w, map, s),
        _ => {
            w.u64(ROWS_DENSE);
            w.f32s(&dense_rows(map));
        }
    }
    w.bools(&map.empty);
    match &map.search {
        Search::Tree(tree) => {
            w.u64(SEARCH_TREE);
            write_tree(&mut w, tree);
        }
        Search::Flat(_) => w.u64(SEARCH_FLAT),
        Search::Sparse(_) => w.u64(SEARCH_SPARSE),
    }
    super::verify_part::write(&mut w, map.verification.as_ref());
    file::write(path, MAP_MAGIC, &w.bytes)
}

/// Every reference's stored `f32` row, row-major (zeros for an empty
/// reference; nothing for a map of codes): the dense layout of the file.
pub(super) fn dense_rows(map: &Map) -> Vec<f32> {
    if map.codes.is_some() {
        return Vec::new();
    }
    (0..map.len())
        .flat_map(|i| map.vlad(i).into_owned())
        .collect()
}

/// The block-sparse layout: block size, blocks per reference (every
/// reference, 0 for an empty one), block indices, values.
fn write_sparse(w: &mut Writer, map: &Map, s: &SparseScan) {
    w.u64(ROWS_SPARSE);
    w.usize(s.block());
    let (offsets, blocks, values) = s.parts();
    let mut counts = vec![0usize; map.len()];
    for (t, &i) in map.searchable.iter().enumerate() {
        counts[i] = offsets[t + 1] - offsets[t];
    }
    w.usizes(&counts);
    w.usizes(&blocks.iter().map(|&b| b as usize).collect::<Vec<_>>());
    w.f32s(&values);
}

/// Tag of a ball tree in the payload (format 3 on).
const SEARCH_TREE: u64 = 0;
/// Tag of a flat scan in the payload.
const SEARCH_FLAT: u64 = 1;
/// Tag of a block-sparse scan in the payload (format 5 on).
const SEARCH_SPARSE: u64 = 2;
/// First format version whose map payload names the search kind.
const SEARCH_TAG_VERSION: u32 = 3;
/// First format version whose rows carry a layout tag.
const ROWS_TAG_VERSION: u32 = 5;
/// Layout tag of dense rows (format 5 on).
const ROWS_DENSE: u64 = 0;
/// Layout tag of block-sparse rows.
const ROWS_SPARSE: u64 = 1;

/// The rows of a map file as read: dense (every reference's), or the
/// parts of a block-sparse store (blocks per reference, indices, values).
enum StoredRows {
    Dense(Vec<f32>),
    Sparse {
        block: usize,
        counts: Vec<usize>,
        blocks: Vec<usize>,
        values: Vec<f32>,
    },
}

fn read_rows(r: &mut Reader) -> Result<StoredRows> {
    if r.version() < ROWS_TAG_VERSION {
        return Ok(StoredRows::Dense(r.f32s("reference VLADs")?));
    }
    match r.u64("rows layout")? {
        ROWS_DENSE => Ok(StoredRows::Dense(r.f32s("reference VLADs")?)),
        ROWS_SPARSE => Ok(StoredRows::Sparse {
            block: r.usize("sparse block size")?,
            counts: r.usizes("sparse blocks per reference")?,
            blocks: r.usizes("sparse block indices")?,
            values: r.f32s("sparse values")?,
        }),
        other => Err(r.error(format!("unknown rows layout {other}"))),
    }
}

/// The sparse scan of a file's sparse rows, checked against the map: one
/// count per reference, none for an empty one, block size the vocabulary's
/// descriptor width, and the store's own checks
/// ([`SparseScan::from_parts`]).
fn sparse_search(
    r: &Reader,
    parts: StoredRows,
    empty: &[bool],
    dim: usize,
    word_dim: usize,
) -> Result<Search> {
    let StoredRows::Sparse {
        block,
        counts,
        blocks,
        values,
    } = parts
    else {
        return Err(r.error("dense rows with a sparse search"));
    };
    if block != word_dim || counts.len() != empty.len() {
        return Err(r.error(format!(
            "sparse rows of block {block} for {} references; the map has {} references \
             of {word_dim}-value words",
            counts.len(),
            empty.len()
        )));
    }
    let mut offsets = vec![0usize];
    for (&c, &e) in counts.iter().zip(empty) {
        if e && c != 0 {
            return Err(r.error("an empty reference holds sparse blocks"));
        }
        if !e {
            let next = offsets[offsets.len() - 1]
                .checked_add(c)
                .ok_or_else(|| r.error("sparse block counts overflow"))?;
            offsets.push(next);
        }
    }
    let blocks = blocks
        .into_iter()
        .map(u32::try_from)
        .collect::<std::result::Result<Vec<u32>, _>>()
        .map_err(|_| r.error("a sparse block index is out of range"))?;
    SparseScan::from_parts(dim, block, offsets, blocks, values)
        .map(Search::Sparse)
        .map_err(|m| r.error(m))
}

/// Reads the map file at `path` ([`Map::load`]), rebuilding a ball tree
/// from the VLADs and refusing the file unless it equals the stored one.
pub(super) fn load_map(path: &Path) -> Result<Map> {
    let mut r = file::read(path, MAP_MAGIC)?;
    let params = read_params(&mut r)?;
    let vocab = read_vocab(&mut r, &params)?;
    let n = r.usize("reference count")?;
    let names = (0..n)
        .map(|_| r.str("reference name"))
        .collect::<Result<Vec<_>>>()?;
    let (projection, codes) = if r.version() >= super::compact_part::FIRST_FILE_VERSION {
        super::compact_part::read(&mut r)?
    } else {
        (None, None)
    };
    let rows = read_rows(&mut r)?;
    let empty = r.bools("empty flags")?;
    let vlad_dim = vocab.words() * vocab.dim();
    let dim = projection.as_ref().map_or(vlad_dim, |p| p.out_dim());
    let c = &params.compact;
    if projection.as_ref().is_some_and(|p| p.in_dim() != vlad_dim)
        || projection.is_some() != c.pca_dims.is_some()
        || super::compact_part::storage(codes.as_ref()) != c.storage
    {
        return Err(r.error(format!(
            "the compact part does not match the parameters' compact option `{}`",
            c.spec()
        )));
    }
    if let Some(codes) = &codes {
        if codes.dim() != dim {
            return Err(r.error("the codes' dimensions differ from the map's"));
        }
        codes.check(n).map_err(|m| r.error(m))?;
    }
    if n == 0 || empty.len() != n {
        return Err(r.error(format!(
            "{n} reference names and {} empty flags disagree",
            empty.len()
        )));
    }
    if let StoredRows::Dense(vlads) = &rows {
        let stored_values = if codes.is_some() {
            Some(0)
        } else {
            n.checked_mul(dim)
        };
        if stored_values != Some(vlads.len()) {
            return Err(r.error(format!(
                "{n} reference names and {} VLAD values ({dim} per image) disagree",
                vlads.len()
            )));
        }
    }
    let kind = if r.version() < SEARCH_TAG_VERSION {
        SearchKind::Tree
    } else {
        match r.u64("search kind")? {
            SEARCH_TREE => SearchKind::Tree,
            SEARCH_FLAT => SearchKind::Flat,
            SEARCH_SPARSE if r.version() >= ROWS_TAG_VERSION => SearchKind::Sparse,
            other => return Err(r.error(format!("unknown search kind {other}"))),
        }
    };
    let (search, searchable) = match (rows, kind) {
        (rows, SearchKind::Sparse) => {
            if projection.is_some() || codes.is_some() {
                return Err(r.error("a compact map with sparse rows"));
            }
            let search = sparse_search(&r, rows, &empty, dim, vocab.dim())?;
            (search, (0..n).filter(|&i| !empty[i]).collect())
        }
        (StoredRows::Dense(vlads), kind) => {
            super::index_of(&vlads, &empty, dim, params.leaf_size, kind)
                .map_err(|e| r.caused("index", e))?
        }
        (StoredRows::Sparse { .. }, _) => {
            return Err(r.error("sparse rows with a dense search"));
        }
    };
    if let Search::Tree(tree) = &search {
        let mut stored = Writer::default();
        write_tree(&mut stored, tree);
        let mut on_disk = Writer::default();
        read_tree_bytes(&mut r, &mut on_disk)?;
        if stored.bytes != on_disk.bytes {
            return Err(r.error("the stored ball tree does not match the reference VLADs"));
        }
    }
    let verification = if r.version() >= super::verify_part::FIRST_FILE_VERSION {
        super::verify_part::read(&mut r, n)?
    } else {
        None
    };
    r.finish()?;
    Ok(Map {
        params,
        vocab,
        names,
        empty,
        search,
        searchable,
        projection,
        codes,
        verification,
    })
}

/// Writes a standalone vocabulary file: the parameters it was trained with
/// and the centres.
pub fn save_vocabulary(
    path: impl AsRef<Path>,
    params: &MapParams,
    vocab: &Vocabulary,
) -> Result<()> {
    if vocab.words() != params.words {
        return Err(Error::invalid(format!(
            "the vocabulary has {} words, its parameters say {}",
            vocab.words(),
            params.words
        )));
    }
    let mut w = Writer::default();
    write_params(&mut w, params)?;
    write_vocab(&mut w, vocab);
    file::write(path.as_ref(), VOCAB_MAGIC, &w.bytes)
}

/// Loads a vocabulary file written by [`save_vocabulary`]: the parameters
/// it was trained with and the vocabulary.
pub fn load_vocabulary(path: impl AsRef<Path>) -> Result<(MapParams, Vocabulary)> {
    let mut r = file::read(path.as_ref(), VOCAB_MAGIC)?;
    let params = read_params(&mut r)?;
    let vocab = read_vocab(&mut r, &params)?;
    r.finish()?;
    Ok((params, vocab))
}

pub(super) fn write_params(w: &mut Writer, params: &MapParams) -> Result<()> {
    let json = serde_json::to_string(params)
        .map_err(|e| Error::caused("cannot serialise map parameters", e))?;
    w.str(&json);
    Ok(())
}

fn read_params(r: &mut Reader) -> Result<MapParams> {
    let json = r.str("parameters")?;
    let mut params: MapParams =
        serde_json::from_str(&json).map_err(|e| r.caused("bad parameters", e))?;
    // Format 1 stored a bare name, meaning OpenCV's defaults; both formats
    // come out as the canonical spec. A detector this build does not know
    // (one defined outside the registry) keeps its text, and only querying
    // with a detector of another spec fails.
    if let Ok(canonical) = features::registry::canonical(&params.detector) {
        params.detector = canonical;
    }
    params.check().map_err(|e| r.caused("parameters", e))?;
    Ok(params)
}

pub(super) fn write_vocab(w: &mut Writer, vocab: &Vocabulary) {
    w.usize(vocab.dim());
    w.f32s(vocab.centroids());
}

fn read_vocab(r: &mut Reader, params: &MapParams) -> Result<Vocabulary> {
    let dim = r.usize("vocabulary dimensions")?;
    let centroids = r.f32s("vocabulary")?;
    let vocab =
        Vocabulary::from_centroids(centroids, dim).map_err(|e| r.caused("vocabulary", e))?;
    if vocab.words() != params.words {
        return Err(r.error(format!(
            "the vocabulary has {} words, the parameters say {}",
            vocab.words(),
            params.words
        )));
    }
    Ok(vocab)
}

pub(super) fn write_tree(w: &mut Writer, tree: &BallTree) {
    w.usize(tree.leaf_size());
    w.usizes(tree.ids());
    let nodes = tree.nodes();
    w.usize(nodes.len());
    for n in nodes {
        w.usize(n.start);
        w.usize(n.end);
        w.usize(n.left);
        w.usize(n.right);
        w.f32s(&[n.radius]);
    }
    w.f32s(tree.centres());
}

/// Reads the stored tree field by field and re-encodes it into `w`, so it
/// can be compared byte for byte with the tree rebuilt from the VLADs.
fn read_tree_bytes(r: &mut Reader, w: &mut Writer) -> Result<()> {
    w.usize(r.usize("tree leaf size")?);
    w.usizes(&r.usizes("tree permutation")?);
    let nodes = r.usize("tree node count")?;
    w.usize(nodes);
    for _ in 0..nodes {
        for what in ["node start", "node end", "node left", "node right"] {
            w.usize(r.usize(what)?);
        }
        let radius = r.f32s("node radius")?;
        if radius.len() != 1 {
            return Err(r.error("a tree node has no single radius"));
        }
        w.f32s(&radius);
    }
    w.f32s(&r.f32s("tree centres")?);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::MapParams;

    /// A map of six 2-word, 2-dimension references (one empty) searched by
    /// `kind`.
    fn map(kind: SearchKind) -> Map {
        let vocab = Vocabulary::from_centroids(vec![0.0, 0.0, 1.0, 1.0], 2).unwrap();
        let vlads: Vec<f32> = (0..6 * 4).map(|i| ((i * 7) % 5) as f32 * 0.1).collect();
        let empty = vec![false, true, false, false, false, false];
        let (search, searchable) = super::super::index_of(&vlads, &empty, 4, 2, kind).unwrap();
        Map {
            params: MapParams {
                leaf_size: 2,
                words: 2,
                ..MapParams::for_detector("orb").unwrap()
            },
            vocab,
            names: (0..6).map(|i| format!("r{i}")).collect(),
            empty,
            search,
            searchable,
            projection: None,
            codes: None,
            verification: None,
        }
    }

    /// The container of [`file::write`] with another version number.
    fn container(version: u32, payload: &[u8]) -> Vec<u8> {
        let mut b = MAP_MAGIC.to_vec();
        b.extend_from_slice(&version.to_le_bytes());
        b.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        b.extend_from_slice(payload);
        let crc = crc32fast::hash(&b);
        b.extend_from_slice(&crc.to_le_bytes());
        b
    }

    #[test]
    fn both_search_kinds_round_trip_and_format_2_reads_as_a_tree() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.vprmap");
        for kind in [SearchKind::Tree, SearchKind::Flat] {
            let m = map(kind);
            m.save(&p).unwrap();
            let back = Map::load(&p).unwrap();
            assert_eq!(back.search().kind(), kind);
            assert_eq!(back, m);
        }
        // Format 2: the same fields without the search tag, always a tree.
        let m = map(SearchKind::Tree);
        let mut w = Writer::default();
        write_params(&mut w, &m.params).unwrap();
        write_vocab(&mut w, &m.vocab);
        w.usize(m.names.len());
        m.names.iter().for_each(|n| w.str(n));
        w.f32s(&dense_rows(&m));
        w.bools(&m.empty);
        let Search::Tree(tree) = &m.search else {
            unreachable!()
        };
        write_tree(&mut w, tree);
        std::fs::write(&p, container(2, &w.bytes)).unwrap();
        assert_eq!(Map::load(&p).unwrap(), m);
        // An unknown tag is refused.
        let mut w = Writer::default();
        write_params(&mut w, &m.params).unwrap();
        write_vocab(&mut w, &m.vocab);
        w.usize(m.names.len());
        m.names.iter().for_each(|n| w.str(n));
        w.f32s(&dense_rows(&m));
        w.bools(&m.empty);
        w.u64(7);
        std::fs::write(&p, container(3, &w.bytes)).unwrap();
        let e = Map::load(&p).unwrap_err().to_string();
        assert!(e.contains("unknown search kind 7"), "{e}");
    }

    /// A map of five references (one empty) of 4 words × 8 dimensions,
    /// most blocks zero: searched by the sparse scan.
    fn sparse_map() -> Map {
        let vocab = Vocabulary::from_centroids((0..32).map(|i| i as f32).collect(), 8).unwrap();
        let mut rows = vec![0.0f32; 5 * 32];
        for (i, r) in rows.chunks_exact_mut(32).enumerate() {
            if i != 1 {
                r[(i % 4) * 8..(i % 4) * 8 + 8]
                    .iter_mut()
                    .enumerate()
                    .for_each(|(j, v)| *v = 0.1 * (i + j) as f32);
            }
        }
        let empty = vec![false, true, false, false, false];
        let mut store = crate::index::SparseRows::new(32, 8).unwrap();
        rows.chunks_exact(32)
            .zip(&empty)
            .filter(|(_, &e)| !e)
            .for_each(|(r, _)| store.push(r));
        let search = Search::auto_sparse(store.finish(), 2).unwrap();
        assert_eq!(search.kind(), SearchKind::Sparse);
        Map {
            params: MapParams {
                leaf_size: 2,
                words: 4,
                ..MapParams::for_detector("orb").unwrap()
            },
            vocab,
            names: (0..5).map(|i| format!("r{i}")).collect(),
            empty,
            search,
            searchable: vec![0, 2, 3, 4],
            projection: None,
            codes: None,
            verification: None,
        }
    }

    /// The payload of `m` with its sparse rows replaced by the given parts.
    fn sparse_payload(
        m: &Map,
        block: u64,
        counts: &[u64],
        blocks: &[u64],
        values: &[f32],
    ) -> Vec<u8> {
        let mut w = Writer::default();
        write_params(&mut w, &m.params).unwrap();
        write_vocab(&mut w, &m.vocab);
        w.usize(m.names.len());
        m.names.iter().for_each(|n| w.str(n));
        super::super::compact_part::write(&mut w, None, None);
        w.u64(ROWS_SPARSE);
        w.u64(block);
        w.usize(counts.len());
        counts.iter().for_each(|&c| w.u64(c));
        w.usize(blocks.len());
        blocks.iter().for_each(|&b| w.u64(b));
        w.f32s(values);
        w.bools(&m.empty);
        w.u64(SEARCH_SPARSE);
        w.bytes
    }

    #[test]
    fn a_sparse_map_round_trips_and_hostile_sparse_rows_are_format_errors() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.vprmap");
        let m = sparse_map();
        m.save(&p).unwrap();
        let back = Map::load(&p).unwrap();
        assert_eq!(back.search().kind(), SearchKind::Sparse);
        assert_eq!(back, m);
        assert!(back.vlad(1).iter().all(|&v| v == 0.0));
        assert_eq!(back.vlad(3)[24..32], m.vlad(3)[24..32]);
        // The valid parts, then one fault at a time.
        let v = |n: usize| (0..n).map(|i| 0.5 + i as f32).collect::<Vec<f32>>();
        let good = sparse_payload(&m, 8, &[1, 0, 1, 1, 1], &[0, 2, 3, 0], &v(32));
        std::fs::write(&p, container(5, &good)).unwrap();
        Map::load(&p).unwrap();
        let n = u64::MAX;
        for (what, payload) in [
            (
                "block index beyond",
                sparse_payload(&m, 8, &[1, 0, 1, 1, 1], &[0, 2, 4, 0], &v(32)),
            ),
            (
                "huge block index",
                sparse_payload(&m, 8, &[1, 0, 1, 1, 1], &[0, 2, n, 0], &v(32)),
            ),
            (
                "unsorted",
                sparse_payload(&m, 8, &[2, 0, 1, 1, 0], &[2, 0, 3, 0], &v(32)),
            ),
            (
                "duplicate",
                sparse_payload(&m, 8, &[2, 0, 1, 1, 0], &[2, 2, 3, 0], &v(32)),
            ),
            (
                "empty with blocks",
                sparse_payload(&m, 8, &[1, 1, 1, 1, 0], &[0, 2, 3, 0], &v(32)),
            ),
            (
                "count overflow",
                sparse_payload(&m, 8, &[n, 0, n, 1, 1], &[0, 2, 3, 0], &v(32)),
            ),
            (
                "counts short",
                sparse_payload(&m, 8, &[1, 0, 1, 1], &[0, 2, 3, 0], &v(32)),
            ),
            (
                "counts disagree",
                sparse_payload(&m, 8, &[1, 0, 1, 1, 2], &[0, 2, 3, 0], &v(32)),
            ),
            (
                "values short",
                sparse_payload(&m, 8, &[1, 0, 1, 1, 1], &[0, 2, 3, 0], &v(31)),
            ),
            (
                "block size",
                sparse_payload(&m, 16, &[1, 0, 1, 1, 1], &[0, 1, 1, 0], &v(64)),
            ),
            (
                "block size 0",
                sparse_payload(&m, 0, &[0, 0, 0, 0, 0], &[], &[]),
            ),
            (
                "zero block",
                sparse_payload(
                    &m,
                    8,
                    &[1, 0, 1, 1, 1],
                    &[0, 2, 3, 0],
                    &[v(24), vec![0.0; 8]].concat(),
                ),
            ),
            (
                "NaN",
                sparse_payload(
                    &m,
                    8,
                    &[1, 0, 1, 1, 1],
                    &[0, 2, 3, 0],
                    &[v(24), vec![f32::NAN; 8]].concat(),
                ),
            ),
        ] {
            std::fs::write(&p, container(5, &payload)).unwrap();
            let e = Map::load(&p).expect_err(what);
            assert!(
                matches!(e, Error::Format { .. }) && e.to_string().contains("s.vprmap"),
                "{what}: {e}"
            );
        }
        // Sparse rows with a dense search tag, and an unknown layout.
        let mut bad = good.clone();
        let at = bad.len() - 8;
        bad[at..].copy_from_slice(&SEARCH_FLAT.to_le_bytes());
        std::fs::write(&p, container(5, &bad)).unwrap();
        assert!(Map::load(&p)
            .unwrap_err()
            .to_string()
            .contains("sparse rows with a dense search"));
        // A format-4 file cannot name the sparse search.
        let mut w = Writer::default();
        write_params(&mut w, &m.params).unwrap();
        write_vocab(&mut w, &m.vocab);
        w.usize(m.names.len());
        m.names.iter().for_each(|n| w.str(n));
        super::super::compact_part::write(&mut w, None, None);
        w.f32s(&dense_rows(&m));
        w.bools(&m.empty);
        w.u64(SEARCH_SPARSE);
        std::fs::write(&p, container(4, &w.bytes)).unwrap();
        assert!(Map::load(&p)
            .unwrap_err()
            .to_string()
            .contains("unknown search kind 2"));
        // The same file with a flat scan loads, the rows equal.
        let at = w.bytes.len() - 8;
        w.bytes[at..].copy_from_slice(&SEARCH_FLAT.to_le_bytes());
        std::fs::write(&p, container(4, &w.bytes)).unwrap();
        let flat = Map::load(&p).unwrap();
        assert_eq!(flat.search().kind(), SearchKind::Flat);
        for i in 0..5 {
            assert_eq!(flat.vlad(i), m.vlad(i));
        }
    }
}
