//! The pipeline runner: dictionary → map → queries, the one loop that
//! `vpr eval`, `vpr study` and `vpr bench-map` run.
//!
//! # Steps
//! 1. **Check** the dataset ([`check_dataset`]): every query sequence has
//!    one ground-truth entry per image, and names only references the map
//!    will hold. Nothing is extracted before this passes.
//! 2. **Train** the dictionary on the training set
//!    ([`crate::map::train_vocabulary`]) and **build** the map on the
//!    reference sequence ([`Map::build`]). Both extract their images in
//!    parallel on every core, one image per task, results in image order,
//!    so the map is the same on any thread count.
//! 3. **Query**: every query image is answered alone on a one-thread pool
//!    ([`QueryThread`]). A detector's intra-image parallelism is then off,
//!    and the times recorded are those of one query on one core, as on a
//!    drone that localises one frame at a time. [`run`] keeps one such
//!    pool per thread of the calling pool (`--threads`) and hands the
//!    images of all query sequences to them in sequence order, each taking
//!    the next when it is done: on two cores two queries run at once, each
//!    on its own core (sharing the memory bus and last-level cache), where
//!    one query thread left a core idle for half the run. A record depends
//!    on its image alone, so the records are the same on any thread count;
//!    on one thread the queries run one after another, as before. Loading
//!    (or rendering) a query image is not timed.
//!
//! [`run`] is the whole of it for one detector on one dataset (`vpr eval`).
//! [`QueryThread::localise_steps`] is step 3 for the streaming localiser's
//! settings ([`Step`]: single-image, + verification, + sequence, both),
//! one extraction per frame feeding every setting (`vpr eval --verify K
//! --sequence L`).
//! `vpr study` and `vpr bench-map` call the steps themselves, because they
//! share extracted features across several maps (the study) or time a
//! sample of a long flight (bench-map), but through the same three calls.
//!
//! # Example
//! ```
//! use vpr::dataset::synthetic::{self, SyntheticParams};
//! use vpr::map::MapParams;
//!
//! let small = SyntheticParams {
//!     frames: 6,
//!     query_angles_deg: vec![15.0],
//!     half_size: true,
//!     supersample: 1,
//!     ..SyntheticParams::default()
//! };
//! let data = synthetic::dataset("tiny", &small)?;
//! let detector = vpr::features::detector("orb:nfeatures=200")?;
//! let params = MapParams { words: 16, ..MapParams::for_detector(&detector.spec())? };
//! let runs = vpr::pipeline::run(&data, &params, detector.as_ref())?;
//! assert_eq!(runs.len(), data.queries.len());
//! assert_eq!(runs[0].records.len(), data.queries[0].images.len());
//! # Ok::<(), vpr::Error>(())
//! ```

#[doc(hidden)]
pub mod flight;
mod steps;

pub use steps::Step;
#[doc(hidden)]
pub use steps::StepRun;

use crate::dataset::{Dataset, GroundTruth};
use crate::error::{Error, Result};
use crate::eval::QueryRecord;
use crate::features::{self, Detector};
use crate::map::{self, Map, MapParams};
use crate::source::ImageSource;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// References ranked per query (enough for Recall@10).
#[doc(hidden)]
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

/// Step 1: fails, naming the dataset and the sequence, if a query
/// sequence's ground truth does not have one entry per query image, or names
/// a reference index outside the reference sequence.
#[doc(hidden)]
pub fn check_dataset(dataset: &Dataset) -> Result<()> {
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
    Ok(())
}

/// Step 3's thread: a one-thread rayon pool on which queries are answered
/// one after another (see the module docs).
#[doc(hidden)]
pub struct QueryThread {
    pool: rayon::ThreadPool,
}

impl QueryThread {
    /// Starts the thread.
    pub fn new() -> Result<QueryThread> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .map_err(|e| Error::caused("cannot start the query thread", e))?;
        Ok(QueryThread { pool })
    }

    /// `f(0)`, …, `f(n − 1)`, in order, on the query thread, with a
    /// progress bar labelled `what`; stops at the first error.
    pub fn run<T: Send>(
        &self,
        n: usize,
        what: &str,
        mut f: impl FnMut(usize) -> Result<T> + Send,
    ) -> Result<Vec<T>> {
        let bar = crate::util::progress(n as u64, what);
        let out = self.pool.install(|| {
            (0..n)
                .map(|i| {
                    let r = f(i);
                    bar.inc(1);
                    r
                })
                .collect()
        });
        bar.finish_and_clear();
        out
    }

    /// Localises the images `picks` of `images` against `map`, in that
    /// order ([`Map::query`], keeping the [`TOP`] best references), and
    /// records each answer with its ground truth `truth.matches[i]`.
    pub fn localise(
        &self,
        map: &Map,
        detector: &dyn Detector,
        images: &dyn ImageSource,
        picks: &[usize],
        truth: &GroundTruth,
        what: &str,
    ) -> Result<Vec<QueryRecord>> {
        self.run(picks.len(), what, |j| {
            let i = picks[j];
            let image = images.load(i)?;
            let loc = map
                .query(detector, &image, TOP)
                .map_err(|e| e.context(images.name(i)))?;
            let matches = truth.matches.get(i).cloned().unwrap_or_default();
            Ok(QueryRecord::new(images.name(i), matches, &loc))
        })
    }
}

/// The whole pipeline for one detector on one dataset: checks the dataset,
/// trains the dictionary on `dataset.training`, builds the map from
/// `dataset.reference` and localises every image of every query sequence on
/// the [`QueryThread`]. `detector`'s spec must be `params.detector`.
pub fn run(
    dataset: &Dataset,
    params: &MapParams,
    detector: &dyn Detector,
) -> Result<Vec<SequenceRun>> {
    run_steps(dataset, params, detector, &[], 0)
}

/// [`run`] for the streaming localiser's `steps` ([`Step`]; empty: the
/// single-image query of [`run`]): the map keeps `verify_keypoints` per
/// reference for verification, and each query sequence gives one run per
/// step, in step order, its detector labelled `SPEC STEP` (e.g.
/// `orb +verify`), so that the report shows the steps side by side.
pub fn run_steps(
    dataset: &Dataset,
    params: &MapParams,
    detector: &dyn Detector,
    steps: &[Step],
    verify_keypoints: usize,
) -> Result<Vec<SequenceRun>> {
    check_dataset(dataset)?;
    let vocab = map::train_vocabulary(params, detector, dataset.training.as_ref())?;
    let map = Map::build_verified(
        params,
        vocab,
        detector,
        dataset.reference.as_ref(),
        verify_keypoints,
    )?;
    let short = features::registry::short(&params.detector);
    if steps.is_empty() {
        let mut records = localise_all(&map, detector, dataset)?.into_iter();
        return Ok(dataset
            .queries
            .iter()
            .map(|seq| SequenceRun {
                detector: short.clone(),
                query: seq.name.clone(),
                words: params.words,
                references: map.len(),
                records: records.by_ref().take(seq.images.len()).collect(),
            })
            .collect());
    }
    let thread = QueryThread::new()?;
    let mut out = Vec::new();
    for seq in &dataset.queries {
        let run = |detector: String, records| SequenceRun {
            detector,
            query: seq.name.clone(),
            words: params.words,
            references: map.len(),
            records,
        };
        let runs = thread.localise_steps(
            &map,
            detector,
            seq.images.as_ref(),
            &[&seq.ground_truth],
            steps,
            &seq.name,
        )?;
        for mut r in runs {
            out.push(run(format!("{short} {}", r.step), r.records.remove(0)));
        }
    }
    Ok(out)
}

/// Step 3 of [`run`]: every image of every query sequence of `dataset`,
/// sequences in order, localised against `map` ([`Map::query`], the [`TOP`]
/// best references) by one [`QueryThread`] per thread of the calling pool,
/// each taking the next image when it is done (see the module docs); the
/// records in that order. On a failure the others finish the image they
/// hold and take no other, and the failing image that comes first in
/// sequence order is named: every image before it was taken, so answered.
fn localise_all(map: &Map, detector: &dyn Detector, dataset: &Dataset) -> Result<Vec<QueryRecord>> {
    let jobs: Vec<(usize, usize)> = dataset
        .queries
        .iter()
        .enumerate()
        .flat_map(|(s, seq)| (0..seq.images.len()).map(move |i| (s, i)))
        .collect();
    let workers = rayon::current_num_threads().clamp(1, jobs.len().max(1));
    let threads = (0..workers)
        .map(|_| QueryThread::new())
        .collect::<Result<Vec<_>>>()?;
    let (next, stop) = (AtomicUsize::new(0), AtomicBool::new(false));
    let bar = crate::util::progress(jobs.len() as u64, "queries");
    let answer = |(s, i): (usize, usize)| {
        let seq = &dataset.queries[s];
        let image = seq.images.load(i)?;
        let loc = map
            .query(detector, &image, TOP)
            .map_err(|e| e.context(seq.images.name(i)))?;
        let matches = seq.ground_truth.matches.get(i).cloned().unwrap_or_default();
        Ok(QueryRecord::new(seq.images.name(i), matches, &loc))
    };
    let work = || {
        let mut done = Vec::new();
        while !stop.load(Ordering::Relaxed) {
            let j = next.fetch_add(1, Ordering::Relaxed);
            let Some(&job) = jobs.get(j) else { break };
            let r: Result<QueryRecord> = answer(job);
            stop.fetch_or(r.is_err(), Ordering::Relaxed);
            bar.inc(1);
            done.push((j, r));
        }
        done
    };
    let mut done: Vec<(usize, Result<QueryRecord>)> = std::thread::scope(|scope| {
        let handles: Vec<_> = threads
            .iter()
            .map(|t| scope.spawn(|| t.pool.install(work)))
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            .collect()
    });
    bar.finish_and_clear();
    done.sort_by_key(|&(j, _)| j);
    done.into_iter().map(|(_, r)| r).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn queries_run_in_order_on_one_thread_whatever_the_calling_pool() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let thread = QueryThread::new().unwrap();
        let seen = pool
            .install(|| thread.run(5, "t", |i| Ok((i, rayon::current_num_threads()))))
            .unwrap();
        assert_eq!(seen, (0..5).map(|i| (i, 1)).collect::<Vec<_>>());
        let mut calls = 0;
        let e = thread
            .run(5, "t", |i| {
                calls += 1;
                if i == 2 {
                    Err(Error::invalid("bad"))
                } else {
                    Ok(i)
                }
            })
            .unwrap_err();
        assert_eq!((e.to_string().as_str(), calls), ("bad", 3));
    }
}
