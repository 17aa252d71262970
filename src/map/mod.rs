//! The map: a visual dictionary, the VLADs of the reference images and an
//! exact search over them — built, saved, loaded and queried.
//!
//! # Overview
//! A map is built once from the images the drone saw on its reference pass
//! and stored in a file; in flight each camera frame is a query ranked
//! against it.
//!
//! 1. **Dictionary** ([`train_vocabulary`]): features are extracted from a
//!    training image set unrelated to the map, their descriptors stacked in
//!    image order and clustered ([`crate::vocab`]).
//! 2. **Reference VLADs** ([`Map::build`]): each reference image is
//!    extracted and VLAD-encoded ([`crate::vlad`]).
//! 3. **Index**: an exact k-NN search ([`crate::index::Search`]) over the
//!    reference VLADs of the images that have descriptors (see *Empty
//!    images*): the block-sparse scan when most word blocks of the VLADs
//!    are zero ([`Search::auto_sparse`](crate::index::Search::auto_sparse):
//!    full `f32` maps whose descriptor width is a multiple of 8, the VLADs
//!    collected block-sparse while they are encoded, so the dense rows are
//!    never all held), else the ball tree, or the flat scan where that is
//!    faster, as [`Search::auto`](crate::index::Search::auto) rules from
//!    the VLADs. All return the same neighbours in the same order with the
//!    same distances, so the choice changes the time and memory only; it is
//!    stored in the map file. The search holds the map's one copy of the
//!    reference vectors ([`Map::vlad`] reads them back from it).
//! 4. **Query** ([`Map::query`]): extract → VLAD → k-NN search; the result
//!    lists reference images nearest first with their VLAD distances, and
//!    the time spent in each stage.
//!
//! Feature extraction for the training and reference sets runs in parallel,
//! one image per rayon task, results collected in image order, so a map is
//! the same on any thread count. A query runs on the calling thread.
//!
//! # Example
//! ```
//! use vpr::dataset::synthetic::TrainingSource;
//! use vpr::source::{ImageSource, MemorySource};
//! use vpr::map::{train_vocabulary, Map, MapParams};
//!
//! let detector = vpr::features::detector("orb:nfeatures=200")?;
//! let params = MapParams { words: 16, ..MapParams::for_detector(&detector.spec())? };
//! let photos = TrainingSource; // the embedded photographs
//! let vocab = train_vocabulary(&params, detector.as_ref(), &photos)?;
//! let refs = MemorySource {
//!     images: (0..4).map(|i| Ok((photos.name(i), photos.load(i)?))).collect::<vpr::Result<_>>()?,
//! };
//! let map = Map::build(&params, vocab, detector.as_ref(), &refs)?;
//! // A reference image finds itself first.
//! let loc = map.query(detector.as_ref(), &refs.images[2].1, 3)?;
//! assert_eq!(loc.ranked[0].index, 2);
//! # Ok::<(), vpr::Error>(())
//! ```
//!
//! # Empty images
//! An image without descriptors has an all-zero VLAD, at distance exactly 1
//! from every other (unit-norm) VLAD — nearer than most true matches, since
//! unrelated VLADs are at distances above 1. Such reference images are kept
//! in the map (names, indices and flags stay aligned with the source) but
//! left out of the search, so they are never returned. A query without
//! descriptors is flagged [`Localisation::empty`]; its ranking (every
//! reference at distance 1 up to the rounding of its norm) carries no
//! information.
//!
//! # Timing
//! [`StageTimes::extract_ms`] covers `detect_and_compute` only (decoding the
//! image file is excluded); [`StageTimes::vlad_ms`] the descriptor
//! conversion and VLAD encoding; [`StageTimes::search_ms`] the k-NN
//! search and building the ranked list.
//!
//! # Files
//! Maps (`.vprmap`) and vocabularies share one binary container (magic,
//! version, payload, CRC-32; see the `file` submodule), written atomically.
//! A map file holds, in order: the [`MapParams`] as JSON, the vocabulary,
//! the reference names, the compact part, the reference VLADs (dense, or
//! block-sparse from format 5), their empty flags, the kind of search and,
//! for a ball tree, the tree. On loading, the tree is rebuilt from the
//! VLADs and must equal the stored one, so a map can never answer from an
//! inconsistent index; files of formats 1 and 2 hold a tree, and files of
//! formats 1–4 load as they did. The
//! pipeline lives here; the payloads are encoded and decoded by the `codec`
//! submodule.

mod codec;
mod compact_part;
mod feature_set;
mod file;
mod grow;
mod verify_part;

pub use codec::{load_vocabulary, save_vocabulary};
pub use feature_set::FeatureSet;
#[doc(hidden)]
pub use file::FORMAT_VERSION;
#[doc(hidden)]
pub use file::{FEATURES_MAGIC, FEATURES_VERSION, MAP_MAGIC, VOCAB_MAGIC};
#[doc(hidden)]
pub use verify_part::VerificationData;
#[doc(hidden)]
pub use verify_part::DEFAULT_VERIFY_KEYPOINTS;

use crate::compact::{self, Codes, CompactParams, Projection, Storage};
use crate::error::{Error, Result};
use crate::features::{self, Descriptors, Detector, Features};
use crate::image::GrayImage;
use crate::index::{Search, SearchKind, SparseRows, LEAF_SIZE};
use crate::source::ImageSource;
use crate::vlad::{self, Vlad, VladParams};
use crate::vocab::{self, BinaryMode, KMeansParams, Vocabulary};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::path::Path;
use std::time::Instant;

/// Default cap on the training descriptors clustered: a seeded subsample of
/// this many rows keeps dictionary training to seconds (k-means costs
/// rows × words × dims per iteration) while leaving hundreds of rows per
/// word for 256 words.
#[doc(hidden)]
pub const DEFAULT_MAX_TRAINING: usize = 100_000;

/// Default k-means seed.
#[doc(hidden)]
pub const DEFAULT_SEED: u64 = 0;

/// Parameters of a map: the detector, the dictionary and the encoding.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapParams {
    /// Canonical detector spec ([`crate::features::registry`]): the name and
    /// every parameter, so a map refuses queries from another configuration.
    pub detector: String,
    /// Vocabulary size `k` (≥ 1). Default: the registry's
    /// [`DetectorInfo::default_words`](crate::features::registry::DetectorInfo::default_words),
    /// the study's 2048 for SIFT and SURF, 1024 for BRISK and AKAZE, 256 for ORB.
    pub words: usize,
    /// Seed of k-means (subsampling and k-means++). Default [`DEFAULT_SEED`].
    pub seed: u64,
    /// How binary descriptors become vectors. Default [`BinaryMode::Bytes`].
    pub binary_mode: BinaryMode,
    /// Intra-normalise VLAD word blocks. Default `false`.
    pub intra_normalize: bool,
    /// Maximum k-means assignment steps (≥ 1). Default 300.
    pub max_iter: usize,
    /// k-means relative inertia tolerance (≥ 0). Default 1e-4.
    pub tol: f64,
    /// Cap on the training descriptors (seeded subsample); `None` uses all.
    /// Default `Some(`[`DEFAULT_MAX_TRAINING`]`)`.
    pub max_training: Option<usize>,
    /// Ball-tree leaf size (≥ 1). Default [`LEAF_SIZE`] = 40.
    pub leaf_size: usize,
    /// Compact-map options ([`crate::compact`]): PCA (optionally whitened)
    /// and f16/int8 storage. Default none (full `f32` VLADs); absent in
    /// files of format ≤ 2.
    #[serde(default)]
    pub compact: CompactParams,
    /// Not a setting but a record: the images left out as unreadable when
    /// the file was built with `--skip-bad` (a vocabulary file's training
    /// images; a map's reference images), by file name. Absent from the
    /// JSON when empty, so files built without skipping are unchanged.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub skipped: Vec<String>,
}

impl MapParams {
    /// The study's defaults for the detector spec `detector` (stored in
    /// canonical form). Fails if the spec is invalid, names a detector not
    /// implemented in this build, or one without descriptors.
    pub fn for_detector(detector: &str) -> Result<MapParams> {
        let spec = features::DetectorSpec::parse(detector)?;
        let words = spec.info().default_words.ok_or_else(|| {
            Error::invalid(format!(
                "detector `{}` has no descriptors, so it cannot build a dictionary",
                spec.name()
            ))
        })?;
        Ok(MapParams::defaults_for(&spec.canonical()?, words))
    }

    /// The defaults for a `detector` spec and vocabulary size without
    /// consulting the registry (for detectors defined outside it, such as
    /// test doubles).
    pub fn defaults_for(detector: &str, words: usize) -> MapParams {
        let k = KMeansParams::default();
        MapParams {
            detector: detector.to_string(),
            words,
            seed: DEFAULT_SEED,
            binary_mode: BinaryMode::default(),
            intra_normalize: false,
            max_iter: k.max_iter,
            tol: k.tol,
            max_training: Some(DEFAULT_MAX_TRAINING),
            leaf_size: LEAF_SIZE,
            compact: CompactParams::default(),
            skipped: Vec::new(),
        }
    }

    /// The k-means parameters these map parameters imply.
    pub fn kmeans(&self) -> KMeansParams {
        KMeansParams {
            words: self.words,
            max_iter: self.max_iter,
            tol: self.tol,
            seed: self.seed,
            max_training: self.max_training,
        }
    }

    /// The VLAD parameters these map parameters imply.
    pub fn vlad(&self) -> VladParams {
        VladParams {
            binary_mode: self.binary_mode,
            intra_normalize: self.intra_normalize,
        }
    }

    fn check(&self) -> Result<()> {
        if self.words == 0 || self.max_iter == 0 || self.leaf_size == 0 {
            return Err(Error::invalid(format!(
                "map parameters need words, max_iter and leaf_size ≥ 1 (got {}, {}, {})",
                self.words, self.max_iter, self.leaf_size
            )));
        }
        if self.tol.is_nan() || self.tol < 0.0 {
            return Err(Error::invalid(format!(
                "tol must be ≥ 0 (got {})",
                self.tol
            )));
        }
        self.compact.check()
    }
}

/// Where a dictionary or a map gets the features of its images: extracted
/// from an image source by a detector ([`Extracting`]), or read from feature
/// files ([`FeatureSet`]). Both give the same features for the same images,
/// so what is built from them is the same.
pub(crate) trait FeatureSource: Sync {
    /// Number of images.
    fn len(&self) -> usize;
    /// The name of image `i`.
    fn name(&self, i: usize) -> String;
    /// The features of image `i` (errors name it).
    fn features(&self, i: usize) -> Result<Cow<'_, Features>>;
}

/// The images of a source, extracted by a detector as they are asked for.
struct Extracting<'a> {
    detector: &'a dyn Detector,
    images: &'a dyn ImageSource,
}

impl FeatureSource for Extracting<'_> {
    fn len(&self) -> usize {
        self.images.len()
    }

    fn name(&self, i: usize) -> String {
        self.images.name(i)
    }

    fn features(&self, i: usize) -> Result<Cow<'_, Features>> {
        let image = self.images.load(i)?;
        self.detector
            .detect_and_compute(&image)
            .map(Cow::Owned)
            .map_err(|e| e.context(self.images.name(i)))
    }
}

/// Extracts the features of every image of `source`, in parallel (one
/// image per task), returned in image order. `what` labels the progress bar.
/// On failure the error of the lowest-numbered failing image is returned.
fn extract_all(
    detector: &dyn Detector,
    images: &dyn ImageSource,
    what: &str,
) -> Result<Vec<Features>> {
    let source = Extracting { detector, images };
    crate::util::par_indexed(images.len(), what, |i| {
        source.features(i).map(Cow::into_owned)
    })
}

/// Trains the dictionary of `params` on the features of `training`.
///
/// The descriptors of all images are stacked in image order (converted by
/// `params.binary_mode`) and clustered with [`MapParams::kmeans`]. Fails if
/// `training` is empty, the images yield fewer descriptors than words (the
/// message gives both counts), or two images' descriptors differ in width.
pub fn train_vocabulary(
    params: &MapParams,
    detector: &dyn Detector,
    training: &dyn ImageSource,
) -> Result<Vocabulary> {
    train(
        params,
        &Extracting {
            detector,
            images: training,
        },
    )
}

/// [`train_vocabulary`] on features already extracted ([`FeatureSet`]):
/// the same dictionary as from the images they were extracted from. Fails
/// also if they were extracted by another detector configuration than
/// `params.detector`.
pub fn train_vocabulary_from_features(
    params: &MapParams,
    training: &FeatureSet,
) -> Result<Vocabulary> {
    same_detector(params, training)?;
    train(params, training)
}

/// Fails unless `features` were extracted by `params.detector`.
fn same_detector(params: &MapParams, features: &FeatureSet) -> Result<()> {
    if features.detector() != params.detector {
        return Err(Error::invalid(format!(
            "the features were extracted with `{}`; the map parameters name `{}`",
            features.detector(),
            params.detector
        )));
    }
    Ok(())
}

fn train(params: &MapParams, training: &dyn FeatureSource) -> Result<Vocabulary> {
    params.check()?;
    if training.len() == 0 {
        return Err(Error::invalid("the training set holds no image"));
    }
    let features = crate::util::par_indexed(training.len(), "training", |i| training.features(i))?;
    let mut stacked = Vec::new();
    let mut dim = None;
    for (i, f) in features.iter().enumerate() {
        if f.descriptors.rows() == 0 {
            continue;
        }
        let (m, d) = vocab::descriptor_matrix(&f.descriptors, params.binary_mode);
        if *dim.get_or_insert(d) != d {
            return Err(Error::invalid(format!(
                "{}: descriptors of {d} dimensions, earlier training images had {}",
                training.name(i),
                dim.unwrap_or(d)
            )));
        }
        stacked.extend_from_slice(&m);
    }
    let Some(dim) = dim else {
        return Err(Error::invalid(format!(
            "the {} training images yield no descriptor",
            training.len()
        )));
    };
    let rows = stacked.len() / dim;
    if rows < params.words {
        return Err(Error::invalid(format!(
            "the {} training images yield {rows} descriptors, fewer than the {} words asked for",
            training.len(),
            params.words
        )));
    }
    Vocabulary::train(&stacked, dim, &params.kmeans())
}

/// Time spent in each stage of one query, in milliseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageTimes {
    /// Feature extraction (`detect_and_compute`; decoding excluded).
    pub extract_ms: f64,
    /// Descriptor conversion and VLAD encoding (and the PCA projection of
    /// a compact map).
    pub vlad_ms: f64,
    /// k-NN search and ranking.
    pub search_ms: f64,
}

impl StageTimes {
    /// The sum of the three stages.
    pub fn total_ms(&self) -> f64 {
        self.extract_ms + self.vlad_ms + self.search_ms
    }
}

/// One ranked reference image.
#[derive(Clone, Debug, PartialEq)]
pub struct Ranked {
    /// Index of the reference image in the map.
    pub index: usize,
    /// Its name.
    pub name: String,
    /// Euclidean distance between the query's VLAD and its VLAD.
    pub distance: f32,
}

/// The answer of a map to one query image.
#[derive(Clone, Debug, PartialEq)]
pub struct Localisation {
    /// The nearest reference images, nearest first (ties: lower index).
    pub ranked: Vec<Ranked>,
    /// `true` when the query had no descriptor (all-zero VLAD).
    pub empty: bool,
    /// Keypoints extracted from the query.
    pub keypoints: usize,
    /// Time per stage.
    pub timing: StageTimes,
}

/// A built map (immutable; `Send + Sync`).
#[derive(Clone, Debug, PartialEq)]
pub struct Map {
    params: MapParams,
    vocab: Vocabulary,
    names: Vec<String>,
    empty: Vec<bool>,
    /// Search over the rows of the non-empty references, in index order:
    /// the one copy of the reference vectors ([`Map::vlad`] reads them
    /// back from it).
    search: Search,
    /// `searchable[t]` = reference index of search point `t`.
    searchable: Vec<usize>,
    /// The PCA of a compact map: the search and `codes` hold projected rows.
    projection: Option<Projection>,
    /// The f16/int8 rows of a compact map, every reference's (then the
    /// search has no point).
    codes: Option<Codes>,
    /// Each reference's strongest keypoints, for geometric verification.
    verification: Option<VerificationData>,
}

/// The searched rows of a map while it is built: block-sparse where the
/// rows can be (full `f32` VLADs whose word blocks align with the distance's
/// lanes), dense otherwise.
enum Rows {
    Dense(Vec<f32>),
    Sparse(SparseRows),
}

impl Rows {
    /// Rows of `dim` values; sparse in blocks of `block` when given and
    /// valid for [`SparseRows::new`].
    fn new(dim: usize, block: Option<usize>) -> Rows {
        match block.and_then(|b| SparseRows::new(dim, b).ok()) {
            Some(s) => Rows::Sparse(s),
            None => Rows::Dense(Vec::new()),
        }
    }

    fn push(&mut self, row: &[f32]) {
        match self {
            Rows::Dense(v) => v.extend_from_slice(row),
            Rows::Sparse(s) => s.push(row),
        }
    }

    /// The search over the rows: [`Search::auto_sparse`] or
    /// [`Search::auto`].
    fn into_search(self, dim: usize, leaf_size: usize) -> Result<Search> {
        match self {
            Rows::Dense(v) => Search::auto(v, dim, leaf_size),
            Rows::Sparse(s) => Search::auto_sparse(s.finish(), leaf_size),
        }
    }
}

/// References encoded per parallel batch while building: bounds the
/// full-size VLADs in memory when the map keeps compact ones.
const BUILD_BATCH: usize = 256;

fn millis(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

impl Map {
    /// Builds the map of `reference` with the dictionary `vocab`.
    ///
    /// `params.words` must equal `vocab.words()`. Images are extracted and
    /// encoded in parallel, one per task. Fails if `reference` is empty, an
    /// image cannot be loaded or its descriptors do not fit the vocabulary,
    /// or no image yields a descriptor (the map could never answer).
    pub fn build(
        params: &MapParams,
        vocab: Vocabulary,
        detector: &dyn Detector,
        reference: &dyn ImageSource,
    ) -> Result<Map> {
        Map::build_verified(params, vocab, detector, reference, 0)
    }

    /// [`Map::build`], keeping also the `verify_keypoints` strongest
    /// keypoints of each reference and their descriptors for geometric
    /// verification ([`Map::verification`]; none when 0).
    pub fn build_verified(
        params: &MapParams,
        vocab: Vocabulary,
        detector: &dyn Detector,
        reference: &dyn ImageSource,
        verify_keypoints: usize,
    ) -> Result<Map> {
        let source = Extracting {
            detector,
            images: reference,
        };
        Map::build_from(params, vocab, &source, verify_keypoints)
    }

    /// [`Map::build_verified`] from features already extracted
    /// ([`FeatureSet`], e.g. merged from the shards of a job array): the
    /// same map, byte for byte, as from the images they were extracted
    /// from. Fails also if they were extracted by another detector
    /// configuration than `params.detector`.
    pub fn build_from_features(
        params: &MapParams,
        vocab: Vocabulary,
        reference: &FeatureSet,
        verify_keypoints: usize,
    ) -> Result<Map> {
        same_detector(params, reference)?;
        Map::build_from(params, vocab, reference, verify_keypoints)
    }

    fn build_from(
        params: &MapParams,
        vocab: Vocabulary,
        reference: &dyn FeatureSource,
        verify_keypoints: usize,
    ) -> Result<Map> {
        params.check()?;
        if vocab.words() != params.words {
            return Err(Error::invalid(format!(
                "the vocabulary has {} words, the map parameters ask for {}",
                vocab.words(),
                params.words
            )));
        }
        if reference.len() == 0 {
            return Err(Error::invalid("the reference set holds no image"));
        }
        let vp = params.vlad();
        let n = reference.len();
        let encode_all = |indices: &[usize], what: &str| -> Result<Vec<Encoded>> {
            encode_references(reference, &vocab, &vp, indices, what, verify_keypoints)
        };
        let c = &params.compact;
        // The PCA sample is encoded first; when it is the whole map its
        // VLADs are kept rather than encoded twice.
        let mut kept = None;
        let projection = match c.pca_dims {
            None => None,
            Some(dims) => {
                let picks = compact::sample_positions(n, c.pca_sample);
                let sample = encode_all(&picks, "PCA sample")?;
                let rows: Vec<f32> = sample
                    .iter()
                    .filter(|(v, _)| !v.empty)
                    .flat_map(|(v, _)| v.values.iter().copied())
                    .collect();
                let p = Projection::train(&rows, vocab.words() * vocab.dim(), dims, c.whiten)?;
                if picks.len() == n {
                    kept = Some(sample);
                }
                Some(p)
            }
        };
        let out_dim = projection
            .as_ref()
            .map_or(vocab.words() * vocab.dim(), Projection::out_dim);
        let mut codes = (c.storage != Storage::F32).then(|| Codes::new(c.storage, out_dim));
        let sparse_block = (projection.is_none() && codes.is_none()).then(|| vocab.dim());
        let mut rows = Rows::new(out_dim, sparse_block);
        let mut empty = Vec::with_capacity(n);
        let mut verification = None;
        let mut keep = |(v, kept): Encoded| -> Result<()> {
            keep_row(
                projection.as_ref(),
                codes.as_mut(),
                &mut rows,
                &v.values,
                v.empty,
            );
            empty.push(v.empty);
            keep_verification(&mut verification, verify_keypoints, kept)
        };
        match kept {
            Some(sample) => sample.into_iter().try_for_each(&mut keep)?,
            None => {
                let all: Vec<usize> = (0..n).collect();
                for batch in all.chunks(BUILD_BATCH) {
                    encode_all(batch, "reference")?
                        .into_iter()
                        .try_for_each(&mut keep)?;
                }
            }
        }
        if empty.iter().all(|&e| e) {
            return Err(Error::invalid(format!(
                "none of the {} reference images yields a descriptor",
                reference.len()
            )));
        }
        let names = (0..reference.len()).map(|i| reference.name(i)).collect();
        let searchable = (0..n).filter(|&i| !empty[i]).collect();
        let search = rows.into_search(out_dim, params.leaf_size)?;
        Ok(Map {
            params: params.clone(),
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

    /// The compact map `compact` of this full map, from its stored VLADs:
    /// the same map as [`Map::build`] with `compact` would give (the PCA is
    /// trained on the same references), without extracting the images
    /// again. Fails if this map is already compact.
    pub fn compacted(&self, compact: &CompactParams) -> Result<Map> {
        if !self.params.compact.is_none() {
            return Err(Error::invalid(format!(
                "the map is already compact (`{}`)",
                self.params.compact.spec()
            )));
        }
        let mut params = self.params.clone();
        params.compact = compact.clone();
        params.check()?;
        let dim = self.vlad_dim();
        let projection = match compact.pca_dims {
            None => None,
            Some(dims) => {
                let rows: Vec<f32> = compact::sample_positions(self.len(), compact.pca_sample)
                    .into_iter()
                    .filter(|&i| !self.empty[i])
                    .flat_map(|i| self.vlad(i).into_owned())
                    .collect();
                Some(Projection::train(&rows, dim, dims, compact.whiten)?)
            }
        };
        let out_dim = projection.as_ref().map_or(dim, Projection::out_dim);
        let mut codes =
            (compact.storage != Storage::F32).then(|| Codes::new(compact.storage, out_dim));
        let mut rows = Rows::new(out_dim, None);
        for i in 0..self.len() {
            keep_row(
                projection.as_ref(),
                codes.as_mut(),
                &mut rows,
                &self.vlad(i),
                self.empty[i],
            );
        }
        let search = rows.into_search(out_dim, params.leaf_size)?;
        Ok(Map {
            params,
            vocab: self.vocab.clone(),
            names: self.names.clone(),
            empty: self.empty.clone(),
            search,
            searchable: self.searchable.clone(),
            projection,
            codes,
            verification: self.verification.clone(),
        })
    }

    /// The parameters the map was built with.
    pub fn params(&self) -> &MapParams {
        &self.params
    }

    /// The dictionary.
    pub fn vocabulary(&self) -> &Vocabulary {
        &self.vocab
    }

    /// Number of reference images.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// `true` when the map holds no reference image (never, once built).
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// Reference image names, in index order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Dimensions of a VLAD (`words × descriptor dims`).
    pub fn vlad_dim(&self) -> usize {
        self.vocab.words() * self.vocab.dim()
    }

    /// Dimensions of the searched vectors: [`Map::vlad_dim`], or the PCA's
    /// output of a compact map.
    pub fn index_dim(&self) -> usize {
        self.projection
            .as_ref()
            .map_or(self.vlad_dim(), Projection::out_dim)
    }

    /// The stored `f32` vector of reference image `i`: its VLAD, or its PCA
    /// projection in a compact map ([`Map::index_dim`] values), read from
    /// the search that holds it (borrowed from a dense search, made dense
    /// from a sparse one; zeros for an empty image); empty when the map
    /// keeps f16/int8 codes instead ([`Map::codes`]).
    ///
    /// # Panics
    /// If `i ≥ self.len()`.
    pub fn vlad(&self, i: usize) -> Cow<'_, [f32]> {
        if self.codes.is_some() {
            return Cow::Borrowed(&[]);
        }
        let Ok(t) = self.searchable.binary_search(&i) else {
            assert!(i < self.len(), "reference {i} of {}", self.len());
            return Cow::Owned(vec![0.0; self.index_dim()]);
        };
        match self.search.dense_row(t) {
            Some(row) => Cow::Borrowed(row),
            None => {
                let mut row = vec![0.0; self.index_dim()];
                self.search.row_into(t, &mut row);
                Cow::Owned(row)
            }
        }
    }

    /// Writes into `out` ([`Map::index_dim`] values) the vector of
    /// reference `i` exactly as the search compares queries with it: its
    /// VLAD, its PCA projection, or its f16/int8 code decoded; zeros for
    /// an empty image (never searched). What `vpr export` writes.
    ///
    /// # Panics
    /// If `i ≥ self.len()` or `out` has another length.
    pub fn searched_vector_into(&self, i: usize, out: &mut [f32]) {
        assert_eq!(out.len(), self.index_dim(), "vector length");
        match &self.codes {
            Some(codes) => codes.decode(i, out),
            None => out.copy_from_slice(&self.vlad(i)),
        }
    }

    /// The vector a query with `descriptors` is searched with
    /// ([`Map::index_dim`] values: its VLAD, PCA-projected in a compact
    /// map), and whether it is empty (no descriptor). What `vpr vlad`
    /// writes.
    pub fn query_vector(&self, descriptors: &Descriptors) -> Result<(Vec<f32>, bool)> {
        let v = vlad::encode(&self.vocab, descriptors, &self.params.vlad())?;
        let values = match &self.projection {
            Some(p) => p.apply(&v.values),
            None => v.values,
        };
        Ok((values, v.empty))
    }

    /// The PCA projection of a compact map.
    pub fn projection(&self) -> Option<&Projection> {
        self.projection.as_ref()
    }

    /// The f16/int8 vectors of a compact map.
    pub fn codes(&self) -> Option<&Codes> {
        self.codes.as_ref()
    }

    /// The keypoints kept for geometric verification, if the map was built
    /// with them ([`Map::build_verified`], `vpr map --verify-keypoints N`).
    pub fn verification(&self) -> Option<&VerificationData> {
        self.verification.as_ref()
    }

    /// Heap bytes of what the map keeps in memory to answer queries:
    /// vocabulary, the search (which holds the one copy of the reference
    /// vectors: dense in a ball tree or a flat scan, block-sparse in a
    /// sparse scan) or the codes, PCA projection, names and flags.
    pub fn heap_bytes(&self) -> usize {
        4 * self.vocab.centroids().len()
            + self.search.heap_bytes()
            + self.projection.as_ref().map_or(0, Projection::heap_bytes)
            + self.codes.as_ref().map_or(0, Codes::heap_bytes)
            + self.names.iter().map(String::len).sum::<usize>()
            + self
                .verification
                .as_ref()
                .map_or(0, VerificationData::heap_bytes)
            + 8 * self.searchable.len()
            + self.empty.len()
    }

    /// Whether each reference image had no descriptor (all-zero VLAD).
    pub fn empty_flags(&self) -> &[bool] {
        &self.empty
    }

    /// The search over the VLADs of the non-empty reference images (a ball
    /// tree or a flat scan); its point `t` is reference
    /// [`Map::searchable`]`()[t]`.
    pub fn search(&self) -> &Search {
        &self.search
    }

    /// Reference indices of the search's points (the non-empty references,
    /// increasing).
    pub fn searchable(&self) -> &[usize] {
        &self.searchable
    }

    /// The detector the map was built with, configured as it was.
    pub fn detector(&self) -> Result<Box<dyn Detector>> {
        features::detector(&self.params.detector)
    }

    /// Localises `image`: extract with `detector`, encode, and rank the
    /// `top` nearest reference images. Fails if `detector` is not the one
    /// the map was built with, parameters included.
    pub fn query(
        &self,
        detector: &dyn Detector,
        image: &GrayImage,
        top: usize,
    ) -> Result<Localisation> {
        if detector.spec() != self.params.detector {
            return Err(Error::invalid(format!(
                "the map was built with `{}`; the query detector is `{}`",
                self.params.detector,
                detector.spec()
            )));
        }
        let t = Instant::now();
        let features = detector.detect_and_compute(image)?;
        let extract_ms = millis(t);
        let mut loc = self.query_descriptors(&features.descriptors, top)?;
        loc.keypoints = features.keypoints.len();
        loc.timing.extract_ms = extract_ms;
        Ok(loc)
    }

    /// Ranks the `top` nearest reference images for already extracted
    /// descriptors (extraction time and keypoint count left at zero).
    pub fn query_descriptors(&self, descriptors: &Descriptors, top: usize) -> Result<Localisation> {
        let t = Instant::now();
        let (query, empty) = self.query_vector(descriptors)?;
        let vlad_ms = millis(t);
        let t = Instant::now();
        let neighbours = match &self.codes {
            Some(codes) => codes.knn(&self.searchable, &query, top),
            None => self.search.knn(&query, top),
        };
        let ranked = neighbours
            .into_iter()
            .map(|n| {
                let index = self.searchable[n.index];
                Ranked {
                    index,
                    name: self.names[index].clone(),
                    distance: n.distance,
                }
            })
            .collect();
        let search_ms = millis(t);
        Ok(Localisation {
            ranked,
            empty,
            keypoints: descriptors.rows(),
            timing: StageTimes {
                extract_ms: 0.0,
                vlad_ms,
                search_ms,
            },
        })
    }

    /// Writes the map to `path` atomically.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        codec::save_map(path.as_ref(), self)
    }

    /// Loads a map written by [`Map::save`]. A truncated, corrupt,
    /// wrong-version or inconsistent file is an [`Error::Format`] naming it.
    pub fn load(path: impl AsRef<Path>) -> Result<Map> {
        codec::load_map(path.as_ref())
    }
}

/// One encoded reference: its VLAD and, when verification data is kept,
/// its strongest keypoints ([`verify_part::strongest`]).
type Encoded = (Vlad, Option<(Vec<[f32; 2]>, Descriptors)>);

/// Extracts (or reads) and encodes the references `indices` of `source`
/// in parallel (one per task), in order; keeps the `verify_keypoints`
/// strongest keypoints of each when it is not 0. `what` labels the
/// progress bar.
fn encode_references(
    source: &dyn FeatureSource,
    vocab: &Vocabulary,
    vp: &VladParams,
    indices: &[usize],
    what: &str,
    verify_keypoints: usize,
) -> Result<Vec<Encoded>> {
    crate::util::par_indexed(indices.len(), what, |j| {
        let i = indices[j];
        let f = source.features(i)?;
        let v = vlad::encode(vocab, &f.descriptors, vp).map_err(|e| e.context(source.name(i)))?;
        let kept = (verify_keypoints > 0).then(|| verify_part::strongest(&f, verify_keypoints));
        Ok((v, kept))
    })
}

/// Appends one reference's kept keypoints to `data` (created on the first).
fn keep_verification(
    data: &mut Option<VerificationData>,
    cap: usize,
    kept: Option<(Vec<[f32; 2]>, Descriptors)>,
) -> Result<()> {
    let Some((points, descriptors)) = kept else {
        return Ok(());
    };
    data.get_or_insert_with(|| VerificationData::new(cap, &descriptors))
        .push(&points, &descriptors)
}

/// Appends the stored form of one reference VLAD: projected (zeros for an
/// empty reference), then coded (every reference) or kept in `f32` among
/// the searched rows (non-empty references only: an empty one is never
/// searched).
fn keep_row(
    projection: Option<&Projection>,
    codes: Option<&mut Codes>,
    rows: &mut Rows,
    values: &[f32],
    empty: bool,
) {
    let projected;
    let row = match projection {
        Some(p) if !empty => {
            projected = p.apply(values);
            &projected[..]
        }
        Some(p) => {
            projected = vec![0.0; p.out_dim()];
            &projected[..]
        }
        None => values,
    };
    match codes {
        Some(codes) => codes.push(row),
        None if !empty => rows.push(row),
        None => {}
    }
}

/// The dense search of `kind` over the non-empty rows of `vlads` (every
/// reference's row, as map files hold them), and their indices. Compacting
/// keeps index order, so the search's tie-break by lower point index is a
/// tie-break by lower reference index. Without `vlads` (a map of f16/int8
/// codes, searched by [`Codes::knn`]) the search has no point.
fn index_of(
    vlads: &[f32],
    empty: &[bool],
    dim: usize,
    leaf_size: usize,
    kind: SearchKind,
) -> Result<(Search, Vec<usize>)> {
    let searchable: Vec<usize> = (0..empty.len()).filter(|&i| !empty[i]).collect();
    if vlads.is_empty() {
        return Ok((
            Search::build(Vec::new(), dim, leaf_size, SearchKind::Tree, 0)?,
            searchable,
        ));
    }
    let rows: Vec<f32> = searchable
        .iter()
        .flat_map(|&i| vlads[i * dim..(i + 1) * dim].iter().copied())
        .collect();
    Ok((Search::build(rows, dim, leaf_size, kind, 0)?, searchable))
}

/// The user guide's Rust examples (`docs/guide.md`, "Using the library":
/// build, save, load and query a map), compiled and run by `cargo test --doc`
/// so the guide cannot drift from this API.
#[cfg(doctest)]
#[doc = include_str!("../../docs/guide.md")]
struct GuideExamples;
