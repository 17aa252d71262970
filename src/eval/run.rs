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
//! Steps 1 and 2 extract features in parallel (one image per task). In
//! step 3 each query runs alone inside a one-thread pool, so a detector's
//! intra-image parallelism is off and its times are those of one query on
//! one core, as on a drone that localises one image at a time. As many
//! queries run at once as the calling pool has threads (`--threads`), one
//! per core: the results do not depend on it (each query's answer is
//! computed by itself and stored at its place in the sequence), only the
//! wall time does. Concurrent queries share the memory bus and the last
//! cache level, so on a loaded host their times can read a little above
//! those of a lone query.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use crate::dataset::{Dataset, QuerySequence};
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
    let records = query_all(&dataset.queries, &map, detector)?;
    Ok(dataset
        .queries
        .iter()
        .zip(records)
        .map(|(seq, records)| SequenceRun {
            detector: features::registry::short(&params.detector),
            query: seq.name.clone(),
            words: params.words,
            references: map.len(),
            records,
        })
        .collect())
}

/// Localises every image of every sequence, [`rayon::current_num_threads`]
/// queries at a time, each in its own one-thread pool (see the module
/// docs). Returns the records per sequence, in sequence order; on failure,
/// the error of the first failing query in that order.
fn query_all(
    sequences: &[QuerySequence],
    map: &Map,
    detector: &dyn Detector,
) -> Result<Vec<Vec<QueryRecord>>> {
    let jobs: Vec<(usize, usize)> = sequences
        .iter()
        .enumerate()
        .flat_map(|(s, seq)| (0..seq.images.len()).map(move |i| (s, i)))
        .collect();
    let bar = crate::util::progress(jobs.len() as u64, "queries");
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let one = |job: usize| -> Result<QueryRecord> {
        let (s, i) = jobs[job];
        let seq = &sequences[s];
        let image = seq.images.load(i)?;
        let loc = map.query(detector, &image, TOP)?;
        bar.inc(1);
        Ok(QueryRecord::new(
            seq.images.name(i),
            seq.ground_truth.matches[i].clone(),
            &loc,
        ))
    };
    let worker = || -> Result<Vec<(usize, Result<QueryRecord>)>> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .map_err(|e| Error::invalid(format!("cannot start a query thread: {e}")))?;
        let mut done = Vec::new();
        while !failed.load(Ordering::Relaxed) {
            let job = next.fetch_add(1, Ordering::Relaxed);
            if job >= jobs.len() {
                break;
            }
            let record = pool.install(|| one(job));
            failed.fetch_or(record.is_err(), Ordering::Relaxed);
            done.push((job, record));
        }
        Ok(done)
    };
    let workers = rayon::current_num_threads().clamp(1, jobs.len().max(1));
    let mut results: Vec<(usize, Result<QueryRecord>)> = Vec::with_capacity(jobs.len());
    std::thread::scope(|scope| -> Result<()> {
        let handles: Vec<_> = (0..workers).map(|_| scope.spawn(worker)).collect();
        for h in handles {
            let done = h
                .join()
                .map_err(|_| Error::invalid("a query thread panicked"))??;
            results.extend(done);
        }
        Ok(())
    })?;
    bar.finish_and_clear();
    results.sort_by_key(|r| r.0);
    let mut per_seq: Vec<Vec<QueryRecord>> = sequences
        .iter()
        .map(|seq| Vec::with_capacity(seq.images.len()))
        .collect();
    for (job, record) in results {
        per_seq[jobs[job].0].push(record?);
    }
    Ok(per_seq)
}
