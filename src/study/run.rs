//! Running one dataset through the study: every detector, both dictionary
//! training sets and every seed.
//!
//! # Steps, per dataset
//! 1. Load (or render) every image once and keep it in memory: the training
//!    set, the reference sequence and the query sequences.
//! 2. Per detector:
//!    1. Extract the training and reference images through the feature
//!       cache ([`super::cache`]), in parallel on every core.
//!    2. Extract every query image once, timed, on a one-thread pool: the
//!       extraction time of a query does not depend on the map, so it is
//!       measured once and shared by every map of the detector. Query
//!       features are never cached, so each run measures them afresh.
//!    3. For each training set (the dataset's unrelated training set, then
//!       the reference sequence itself) and each seed: train the dictionary
//!       ([`crate::map::train_vocabulary`]), build the map
//!       ([`crate::map::Map::build`]), save it once to measure its size,
//!       then rank every query on the one-thread pool
//!       ([`crate::map::Map::query_descriptors`], VLAD and search timed)
//!       and evaluate the sequence ([`crate::eval::metrics::evaluate`]).
//!    4. With the first seed's unrelated dictionary, compute the
//!       correlation coefficients ([`super::correlation`]) and, when
//!       [`RunOptions::steps`] is set, run the localiser's steps
//!       ([`super::steps`]) on a map of the same dictionary that keeps
//!       keypoints for verification.
//!
//! `train_ms` is the dictionary's k-means time and `build_ms` the map's
//! VLAD encoding and search, both with features already extracted (from
//! the cache); extraction is measured per query instead.

use super::cache::{CacheStats, CachedDetector};
use super::correlation::{self, Correlation};
use super::steps::{self, StepRow, StepsOptions};
use crate::dataset::{Dataset, GroundTruth, ImageSource};
use crate::error::{Error, Result};
use crate::eval::metrics::{evaluate, Metrics};
use crate::eval::QueryRecord;
use crate::features::{self, Features};
use crate::image::GrayImage;
use crate::map::{self, Map, MapParams};
use crate::pipeline::{self, QueryThread, TOP};
use crate::util::par_indexed;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

/// Which images the dictionary was trained on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum TrainingSet {
    /// The dataset's training set, unrelated to the map (the study's VASE-JBL).
    Unrelated,
    /// The reference sequence itself (environment-related training).
    Reference,
}

impl TrainingSet {
    /// Both, in the order they are run and reported.
    pub const ALL: [TrainingSet; 2] = [TrainingSet::Unrelated, TrainingSet::Reference];

    /// The name used in files: `unrelated` or `reference`.
    pub fn name(self) -> &'static str {
        match self {
            TrainingSet::Unrelated => "unrelated",
            TrainingSet::Reference => "reference",
        }
    }
}

/// One (detector, query sequence, training set, seed) of a dataset.
#[derive(Clone, Debug)]
pub struct Cell {
    /// Detector spec, short form.
    pub detector: String,
    /// Query sequence name.
    pub query: String,
    /// Dictionary training set.
    pub training: TrainingSet,
    /// k-means seed.
    pub seed: u64,
    /// Vocabulary size.
    pub words: usize,
    /// Reference images in the map.
    pub references: usize,
    /// Accuracy and time per query.
    pub metrics: Metrics,
    /// The per-query records.
    pub records: Vec<QueryRecord>,
    /// Mean keypoints per reference image.
    pub reference_keypoints: f64,
    /// Mean keypoints per training image.
    pub training_keypoints: f64,
    /// Size of the saved map file, bytes.
    pub map_bytes: u64,
    /// Dictionary training (k-means) time, ms.
    pub train_ms: f64,
    /// Map build time (VLAD encoding and building the search), ms.
    pub build_ms: f64,
}

/// The best match of one query, for the report's pictures.
#[derive(Clone, Debug)]
pub struct MatchExample {
    /// Detector spec, short form.
    pub detector: String,
    /// Query sequence.
    pub query: String,
    /// Query image index in its sequence.
    pub query_index: usize,
    /// Query image name.
    pub query_name: String,
    /// Retrieved reference index, `None` when the query was empty.
    pub reference: Option<usize>,
    /// Whether the retrieved reference is in the ground truth.
    pub correct: bool,
}

/// Everything one dataset produced.
pub struct DatasetRun {
    /// Dataset name.
    pub name: String,
    /// Query sequence names, in order.
    pub queries: Vec<String>,
    /// Detector specs (short form), in order.
    pub detectors: Vec<String>,
    /// Seeds, in order.
    pub seeds: Vec<u64>,
    /// Every cell, in run order.
    pub cells: Vec<Cell>,
    /// Correlation coefficients per detector.
    pub correlations: Vec<(String, Correlation)>,
    /// For each detector and query sequence, the best match of its middle query.
    pub matches: Vec<MatchExample>,
    /// Per detector, the keypoints of the middle frame of the first query sequence.
    pub frame_keypoints: Vec<(String, Vec<features::KeyPoint>)>,
    /// The images, kept for the pictures: references, then queries by sequence.
    pub reference_images: Vec<GrayImage>,
    /// Query images by sequence.
    pub query_images: Vec<Vec<GrayImage>>,
    /// Feature cache counters, summed over detectors.
    pub cache: CacheStats,
    /// The localiser's steps per detector and query sequence, in run order
    /// (empty when the steps are off).
    pub steps: Vec<StepRow>,
}

/// Loads the first `limit` images of `source`, in parallel.
fn load_all(source: &dyn ImageSource, what: &str, limit: usize) -> Result<Vec<GrayImage>> {
    par_indexed(source.len().min(limit), what, |i| source.load(i))
}

/// Images in memory under their names (the `ImageSource` the map builder reads).
struct Loaded<'a> {
    names: Vec<String>,
    images: &'a [GrayImage],
}

impl ImageSource for Loaded<'_> {
    fn len(&self) -> usize {
        self.images.len()
    }

    fn name(&self, i: usize) -> String {
        self.names[i].clone()
    }

    fn load(&self, i: usize) -> Result<GrayImage> {
        Ok(self.images[i].clone())
    }
}

fn names(source: &dyn ImageSource) -> Vec<String> {
    (0..source.len()).map(|i| source.name(i)).collect()
}

fn mean_keypoints(features: &[Arc<Features>]) -> f64 {
    if features.is_empty() {
        return 0.0;
    }
    features.iter().map(|f| f.keypoints.len()).sum::<usize>() as f64 / features.len() as f64
}

fn millis(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

/// How the study runs a dataset.
pub struct RunOptions<'a> {
    /// Canonical detector specs.
    pub detectors: &'a [String],
    /// k-means seeds.
    pub seeds: &'a [u64],
    /// Divide each detector's vocabulary size by this (1 = the study's).
    pub words_divisor: usize,
    /// Use only the first this many training images (`None`: all).
    pub training_limit: Option<usize>,
    /// Folder of the feature cache.
    pub cache_dir: &'a Path,
    /// Folder for the temporary map files (their size is measured).
    pub scratch_dir: &'a Path,
    /// The localiser's steps to run (`None`: none).
    pub steps: Option<StepsOptions>,
}

/// Runs the study on one dataset, calling `done` after each detector with
/// the results so far (so that an interrupted study leaves its files
/// written for the detectors finished). `geometric`, one truth per query
/// sequence, scores the localiser's steps a second time (synthetic
/// datasets: the footprint truth).
pub fn run_dataset(
    dataset: &Dataset,
    opts: &RunOptions,
    geometric: Option<&[GroundTruth]>,
    done: &mut dyn FnMut(&DatasetRun) -> Result<()>,
) -> Result<DatasetRun> {
    if geometric.is_some_and(|g| g.len() != dataset.queries.len()) {
        return Err(Error::invalid(format!(
            "{}: a geometric truth per query sequence is needed",
            dataset.name
        )));
    }
    let ladder = opts.steps.and_then(|s| s.ladder().map(|l| (s, l)));
    if opts.seeds.is_empty() || opts.detectors.is_empty() {
        return Err(Error::invalid(
            "the study needs at least one seed and one detector",
        ));
    }
    pipeline::check_dataset(dataset)?;
    let queries = QueryThread::new()?;
    let training_limit = opts.training_limit.unwrap_or(usize::MAX);
    let training_images = load_all(dataset.training.as_ref(), "training", training_limit)?;
    let reference_images = load_all(dataset.reference.as_ref(), "reference", usize::MAX)?;
    let query_images = dataset
        .queries
        .iter()
        .map(|seq| load_all(seq.images.as_ref(), &seq.name, usize::MAX))
        .collect::<Result<Vec<_>>>()?;
    let mut out = DatasetRun {
        name: dataset.name.clone(),
        queries: dataset.queries.iter().map(|q| q.name.clone()).collect(),
        detectors: Vec::new(),
        seeds: opts.seeds.to_vec(),
        cells: Vec::new(),
        correlations: Vec::new(),
        matches: Vec::new(),
        frame_keypoints: Vec::new(),
        reference_images,
        query_images,
        cache: CacheStats::default(),
        steps: Vec::new(),
    };
    let (reference_images, query_images) = (&out.reference_images, &out.query_images);
    let training_src = Loaded {
        names: names(dataset.training.as_ref())
            .into_iter()
            .take(training_images.len())
            .collect(),
        images: &training_images,
    };
    let reference_src = Loaded {
        names: names(dataset.reference.as_ref()),
        images: reference_images,
    };
    std::fs::create_dir_all(opts.scratch_dir).map_err(|e| Error::io(opts.scratch_dir, e))?;
    for spec in opts.detectors {
        let short = features::registry::short(spec);
        let detector = features::detector(spec)?;
        let cached = CachedDetector::new(detector.as_ref(), opts.cache_dir);
        eprintln!("vpr study: {} on `{}`", short, dataset.name);
        let extract = |images: &[GrayImage], what: &str| -> Result<Vec<Arc<Features>>> {
            par_indexed(images.len(), what, |i| cached.features(&images[i]))
        };
        let training_features = extract(&training_images, "training")?;
        let reference_features = extract(reference_images, "reference")?;
        // Step 2.2: the queries, timed one at a time on the query thread.
        let mut query_features: Vec<Vec<(Features, f64)>> = Vec::new();
        for (seq, images) in dataset.queries.iter().zip(query_images) {
            let what = format!("{} extract", seq.name);
            query_features.push(queries.run(images.len(), &what, |i| {
                let t = Instant::now();
                let f = detector.detect_and_compute(&images[i])?;
                Ok((f, millis(t)))
            })?);
        }
        let mut base = MapParams::for_detector(spec)?;
        base.words = (base.words / opts.words_divisor.max(1)).max(1);
        for training in TrainingSet::ALL {
            let (train_src, train_features): (&dyn ImageSource, &[Arc<Features>]) = match training {
                TrainingSet::Unrelated => (&training_src, &training_features),
                TrainingSet::Reference => (&reference_src, &reference_features),
            };
            for &seed in opts.seeds {
                let params = MapParams {
                    seed,
                    ..base.clone()
                };
                let t = Instant::now();
                let vocab = map::train_vocabulary(&params, &cached, train_src)?;
                let train_ms = millis(t);
                // The first seed's unrelated dictionary: the correlation,
                // the pictures' matches and the localiser's steps use it.
                let first = training == TrainingSet::Unrelated && seed == opts.seeds[0];
                if first {
                    let c = correlation::compute(
                        &vocab,
                        &params,
                        train_features,
                        &reference_features,
                        &query_features,
                        &out.queries,
                    )?;
                    out.correlations.push((short.clone(), c));
                }
                let steps_vocab = ladder.as_ref().filter(|_| first).map(|_| vocab.clone());
                let t = Instant::now();
                let map = Map::build(&params, vocab, &cached, &reference_src)?;
                let build_ms = millis(t);
                let scratch = opts.scratch_dir.join("map.vprmap");
                map.save(&scratch)?;
                let map_bytes = std::fs::metadata(&scratch)
                    .map_err(|e| Error::io(&scratch, e))?
                    .len();
                let _ = std::fs::remove_file(&scratch);
                for (qi, seq) in dataset.queries.iter().enumerate() {
                    let label = format!("{} {} s{seed} {}", short, training.name(), seq.name);
                    let features = &query_features[qi];
                    let records = queries.run(features.len(), &label, |i| {
                        let (f, extract_ms) = &features[i];
                        let loc = map.query_descriptors(&f.descriptors, TOP)?;
                        let truth = seq.ground_truth.matches[i].clone();
                        Ok(QueryRecord {
                            keypoints: f.keypoints.len(),
                            extract_ms: *extract_ms,
                            ..QueryRecord::new(seq.images.name(i), truth, &loc)
                        })
                    });
                    let records = records?;
                    if first {
                        let mid = records.len() / 2;
                        if let Some(r) = records.get(mid) {
                            let best = r.ranked.first().filter(|_| !r.empty).map(|b| b.0);
                            out.matches.push(MatchExample {
                                detector: short.clone(),
                                query: seq.name.clone(),
                                query_index: mid,
                                query_name: r.query.clone(),
                                reference: best,
                                correct: best.is_some_and(|b| r.truth.contains(&b)),
                            });
                        }
                    }
                    out.cells.push(Cell {
                        detector: short.clone(),
                        query: seq.name.clone(),
                        training,
                        seed,
                        words: params.words,
                        references: map.len(),
                        metrics: evaluate(&records),
                        records,
                        reference_keypoints: mean_keypoints(&reference_features),
                        training_keypoints: mean_keypoints(train_features),
                        map_bytes,
                        train_ms,
                        build_ms,
                    });
                }
                if let (Some(vocab), Some((steps_opts, ladder))) = (steps_vocab, &ladder) {
                    let map = Map::build_verified(
                        &params,
                        vocab,
                        &cached,
                        &reference_src,
                        steps_opts.verify_keypoints,
                    )?;
                    for (qi, seq) in dataset.queries.iter().enumerate() {
                        let images = Loaded {
                            names: names(seq.images.as_ref()),
                            images: &query_images[qi],
                        };
                        out.steps.extend(steps::run_sequence(
                            &queries,
                            &map,
                            detector.as_ref(),
                            &images,
                            &seq.ground_truth,
                            geometric.map(|g| &g[qi]),
                            *steps_opts,
                            ladder,
                            (&short, &seq.name),
                        )?);
                    }
                }
            }
        }
        if let Some(first) = query_features.first() {
            if let Some((f, _)) = first.get(first.len() / 2) {
                out.frame_keypoints
                    .push((short.clone(), f.keypoints.clone()));
            }
        }
        let s = cached.stats();
        out.cache.hits += s.hits;
        out.cache.misses += s.misses;
        out.cache.rejected += s.rejected;
        out.detectors.push(short);
        done(&out)?;
    }
    Ok(out)
}
