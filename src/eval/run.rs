//! Running a dataset through the pipeline: dictionary, map, then every query.
//!
//! # Steps
//! 1. Train the dictionary on `dataset.training` ([`crate::map::train_vocabulary`]).
//! 2. Build the map on `dataset.reference` ([`crate::map::Map::build`]).
//! 3. For each query sequence, for each image in order: load it (not timed),
//!    localise it ([`crate::map::Map::query`]) keeping the [`TOP`] best
//!    references, and record the ranking, the ground truth, the empty flag,
//!    the keypoint count and the time of each stage.
//!
//! Steps 1 and 2 extract features in parallel (one image per task). Queries
//! run one at a time on the calling thread, so their times are those of a
//! single query on an otherwise idle pipeline, as on the drone.

use crate::dataset::Dataset;
use crate::error::{Error, Result};
use crate::eval::QueryRecord;
use crate::features::{self, Detector};
use crate::map::{self, Map, MapParams};

/// References ranked per query (enough for Recall@10).
pub const TOP: usize = 10;

/// The per-query records of one query sequence against the dataset's map.
#[derive(Clone, Debug)]
pub struct SequenceRun {
    /// Detector spec, short form: the name and any non-default parameter
    /// ([`registry::short`](crate::features::registry::short)).
    pub detector: String,
    /// Query sequence name.
    pub query: String,
    /// Vocabulary size used.
    pub words: usize,
    /// Number of reference images in the map.
    pub references: usize,
    /// One record per query image, in sequence order.
    pub records: Vec<QueryRecord>,
}

/// Trains the dictionary on `dataset.training`, builds the map from
/// `dataset.reference` and localises every image of every query sequence,
/// with the registry detector `params.detector`.
pub fn run(dataset: &Dataset, params: &MapParams) -> Result<Vec<SequenceRun>> {
    let detector = features::detector(&params.detector)?;
    run_with(dataset, params, detector.as_ref())
}

/// As [`run`], with an explicit detector (whose name must be
/// `params.detector`).
///
/// Fails if a query sequence's ground truth does not have one entry per
/// query image, or names a reference index outside the map.
pub fn run_with(
    dataset: &Dataset,
    params: &MapParams,
    detector: &dyn Detector,
) -> Result<Vec<SequenceRun>> {
    let references = dataset.reference.len();
    for seq in &dataset.queries {
        let truth = &seq.ground_truth.matches;
        if truth.len() != seq.images.len() {
            return Err(Error::invalid(format!(
                "{}: query sequence `{}` has {} images but ground truth for {}",
                dataset.name,
                seq.name,
                seq.images.len(),
                truth.len()
            )));
        }
        if let Some(bad) = truth.iter().flatten().find(|&&r| r >= references) {
            return Err(Error::invalid(format!(
                "{}: ground truth of `{}` names reference {bad}, the map has {references}",
                dataset.name, seq.name
            )));
        }
    }
    let vocab = map::train_vocabulary(params, detector, dataset.training.as_ref())?;
    let map = Map::build(params, vocab, detector, dataset.reference.as_ref())?;
    let mut runs = Vec::with_capacity(dataset.queries.len());
    for seq in &dataset.queries {
        let bar = crate::util::progress(seq.images.len() as u64, &seq.name);
        let mut records = Vec::with_capacity(seq.images.len());
        for (i, truth) in seq.ground_truth.matches.iter().enumerate() {
            let image = seq.images.load(i)?;
            let loc = map.query(detector, &image, TOP)?;
            records.push(QueryRecord {
                query: seq.images.name(i),
                ranked: loc.ranked.iter().map(|r| (r.index, r.distance)).collect(),
                truth: truth.clone(),
                empty: loc.empty,
                keypoints: loc.keypoints,
                extract_ms: loc.timing.extract_ms,
                vlad_ms: loc.timing.vlad_ms,
                search_ms: loc.timing.search_ms,
            });
            bar.inc(1);
        }
        bar.finish_and_clear();
        runs.push(SequenceRun {
            detector: features::registry::short(&params.detector),
            query: seq.name.clone(),
            words: params.words,
            references: map.len(),
            records,
        });
    }
    Ok(runs)
}
