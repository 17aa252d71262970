//! The pipeline at flight scale (`vpr bench-map`).
//!
//! 1. A long synthetic flight of `references` map frames
//!    ([`SyntheticParams::long_flight`]: the embedded generator, strip
//!    variants laid end to end, the default 26 px spacing) and one query pass
//!    yawed by 15° and offset by half a step (the offset pass), rendered
//!    with `supersample` sub-samples per pixel and axis.
//! 2. The dictionary is trained on the embedded training photographs, and
//!    the map built from the frames with the first compact option, on every
//!    core (`build_s`: extraction, encoding, PCA and coding of the
//!    references). Several compact options derive each map from one full map
//!    ([`Map::compacted`]; `build_s` then adds the compaction to the full
//!    build).
//! 3. `queries` frames of the offset pass, evenly spaced along it, are
//!    rendered (not timed) and localised one after another on the
//!    [`QueryThread`] (`query_ms_median`: extraction + VLAD + projection +
//!    search; `search_ms_median`: the search alone).
//! 4. Recall@1 and AUC-PR of those queries (the metrics of `vpr eval`).
//!
//! With [`FlightBench::save`] the first option's map is also written to
//! `DIR/map.vprmap` and the picked query frames to `DIR/queries/` (PNG,
//! in query order), so other tools can search the same map with the same
//! queries (`tools/engines.py`).

use super::{QueryThread, Step};
use crate::compact::{self, CompactParams};
use crate::dataset::synthetic::{self, SyntheticParams};
use crate::dataset::QuerySequence;
use crate::error::{Error, Result};
use crate::eval::metrics;
use crate::features;
use crate::map::{self, Map, MapParams};
use crate::source::ImageSource;
use serde::Serialize;
use std::time::Instant;

/// What to measure.
#[derive(Clone, Debug)]
pub struct FlightBench {
    /// The map's parameters; `compact` is ignored (see `compact`).
    pub params: MapParams,
    /// Map frames (≥ 2; at most about 7,700).
    pub references: usize,
    /// Compact options, one report each (at least one).
    pub compact: Vec<CompactParams>,
    /// Query frames, evenly spaced along the offset pass (≥ 1).
    pub queries: usize,
    /// Render at half size, 376×240.
    pub half_size: bool,
    /// Renderer sub-samples per pixel and axis.
    pub supersample: usize,
    /// Folder to write the first option's map and the query frames to.
    pub save: Option<std::path::PathBuf>,
    /// Verify the first K candidates in the localiser's steps (0 = off).
    pub verify: usize,
    /// Sequence window L of the localiser's steps (0 or 1 = off).
    pub sequence: usize,
    /// Keypoints kept per reference when `verify ≥ 1`.
    pub verify_keypoints: usize,
}

/// One compact option's figures.
#[derive(Clone, Debug, Serialize)]
pub struct FlightReport {
    /// Detector spec, short form.
    pub detector: String,
    /// Map frames.
    pub references: usize,
    /// VLAD dimension.
    pub dim: usize,
    /// Compact option ([`CompactParams::spec`]).
    pub compact: String,
    /// [`Map::heap_bytes`].
    pub map_bytes: usize,
    /// Map build time, s.
    pub build_s: f64,
    /// Median query time (extraction + VLAD + search), ms.
    pub query_ms_median: f64,
    /// Median search time, ms.
    pub search_ms_median: f64,
    /// Recall@1 of the queries.
    pub recall_at_1: Option<f64>,
    /// AUC-PR of the queries.
    pub auc_pr: Option<f64>,
    /// Dimension the search runs in.
    pub index_dim: usize,
    /// Vocabulary size.
    pub words: usize,
    /// Queries timed.
    pub queries: usize,
    /// Rendered at half size.
    pub half_size: bool,
    /// Dictionary training time, s.
    pub train_s: f64,
    /// Median extraction time, ms.
    pub extract_ms_median: f64,
    /// Median VLAD encoding time, ms.
    pub vlad_ms_median: f64,
    /// The process's peak resident memory after this option, bytes (Linux).
    pub peak_rss_bytes: Option<u64>,
    /// The localiser's steps on the same frames (empty without `verify`
    /// and `sequence`), `single` first.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub steps: Vec<StepReport>,
}

/// One step of the localiser on the bench's frames, timed frame by frame
/// back to back with the others (one extraction per frame shared by all).
#[derive(Clone, Debug, Serialize)]
pub struct StepReport {
    /// `single`, `+verify`, `+sequence` or `+both`.
    pub step: String,
    /// Median time per frame, all stages, ms.
    pub frame_ms_median: f64,
    /// Median verification time, ms.
    pub verify_ms_median: f64,
    /// Median sequence-scoring time, ms.
    pub sequence_ms_median: f64,
    /// `frame_ms_median` over the `single` step's.
    pub ratio_to_single: f64,
    /// Recall@1 of the fixes.
    pub recall_at_1: Option<f64>,
    /// AUC-PR of the fixes ranked by their score.
    pub auc_pr: Option<f64>,
    /// Confident fixes.
    pub confident: usize,
}

/// Median of `v` (sorted in place; NaN when empty).
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => (v[n / 2 - 1] + v[n / 2]) / 2.0,
    }
}

/// A few of another source's images, renumbered `0 … picks.len() − 1`.
struct Picked<'a> {
    inner: &'a dyn ImageSource,
    picks: &'a [usize],
}

impl ImageSource for Picked<'_> {
    fn len(&self) -> usize {
        self.picks.len()
    }

    fn name(&self, i: usize) -> String {
        self.inner.name(self.picks[i])
    }

    fn load(&self, i: usize) -> Result<crate::image::GrayImage> {
        self.inner.load(self.picks[i])
    }
}

/// A memory figure of this process in bytes, where /proc tells it: `field`
/// is a kB line of /proc/self/status, e.g. `VmHWM` (peak resident set) or
/// `VmRSS` (resident set now).
pub fn proc_status_bytes(field: &str) -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status
        .lines()
        .find(|l| l.strip_prefix(field).is_some_and(|r| r.starts_with(':')))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Writes `DIR/map.vprmap` (the first option's map: `built`, or derived
/// from it) and the `picks` of `queries` as `DIR/queries/qNNNNN.png`.
fn save(
    dir: &std::path::Path,
    built: &Map,
    b: &FlightBench,
    queries: &dyn crate::source::ImageSource,
    picks: &[usize],
) -> Result<()> {
    let qdir = dir.join("queries");
    std::fs::create_dir_all(&qdir).map_err(|e| Error::io(&qdir, e))?;
    let first = &b.compact[0];
    if b.compact.len() == 1 || first.is_none() {
        built.save(dir.join("map.vprmap"))?;
    } else {
        built.compacted(first)?.save(dir.join("map.vprmap"))?;
    }
    for (j, &i) in picks.iter().enumerate() {
        crate::image::save_png(&queries.load(i)?, qdir.join(format!("q{j:05}.png")))?;
    }
    Ok(())
}

/// Runs the measurement; `say` receives progress lines.
pub fn bench(b: &FlightBench, say: &dyn Fn(String)) -> Result<Vec<FlightReport>> {
    if b.queries == 0 || b.compact.is_empty() {
        return Err(Error::invalid(
            "bench-map needs at least one query and one compact option",
        ));
    }
    let mut params = b.params.clone();
    // One option is built directly (a compact map never holds the full
    // VLADs); several are derived from one full map.
    params.compact = match b.compact.as_slice() {
        [one] => one.clone(),
        _ => CompactParams::default(),
    };
    let detector = features::detector(&params.detector)?;
    let flight = SyntheticParams {
        supersample: b.supersample,
        ..SyntheticParams::long_flight(b.references, b.half_size)?
    };
    let data = synthetic::dataset("flight", &flight)?;
    say(format!(
        "{} · {} references ({} strip variants) · {} words",
        params.detector, b.references, flight.strip_variants, params.words
    ));
    let t = Instant::now();
    let vocab = map::train_vocabulary(&params, detector.as_ref(), data.training.as_ref())?;
    let train_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let steps = Step::ladder(b.verify, b.sequence);
    let keep = if b.verify > 0 { b.verify_keypoints } else { 0 };
    let built = Map::build_verified(
        &params,
        vocab,
        detector.as_ref(),
        data.reference.as_ref(),
        keep,
    )?;
    let build_s = t.elapsed().as_secs_f64();
    say(format!("map built in {build_s:.1} s"));
    let seq = &data.queries[0];
    // Sequence matching needs consecutive frames: then the queries are a
    // run from the middle of the pass instead of evenly spaced.
    let picks = if b.sequence >= 2 {
        let n = b.queries.min(seq.images.len());
        let start = (seq.images.len() - n) / 2;
        (start..start + n).collect()
    } else {
        compact::sample_positions(seq.images.len(), b.queries)
    };
    let thread = QueryThread::new()?;
    if let Some(dir) = &b.save {
        save(dir, &built, b, seq.images.as_ref(), &picks)?;
    }
    let measure = |map: &Map, build_s: f64| -> Result<FlightReport> {
        let records = thread.localise(
            map,
            detector.as_ref(),
            seq.images.as_ref(),
            &picks,
            &seq.ground_truth,
            "queries",
        )?;
        let m = metrics::evaluate(&records);
        let steps = if steps.len() > 1 {
            step_reports(map, detector.as_ref(), seq, &picks, &steps, &thread)?
        } else {
            Vec::new()
        };
        Ok(FlightReport {
            detector: features::registry::short(&map.params().detector),
            references: map.len(),
            dim: map.vlad_dim(),
            compact: map.params().compact.spec(),
            map_bytes: map.heap_bytes(),
            build_s,
            query_ms_median: m.timing.query.median,
            search_ms_median: m.timing.search.median,
            recall_at_1: m.recall(1),
            auc_pr: m.auc_pr,
            index_dim: map.index_dim(),
            words: map.params().words,
            queries: records.len(),
            half_size: b.half_size,
            train_s,
            extract_ms_median: m.timing.extract.median,
            vlad_ms_median: m.timing.vlad.median,
            peak_rss_bytes: proc_status_bytes("VmHWM"),
            steps,
        })
    };
    if b.compact.len() == 1 {
        return Ok(vec![measure(&built, build_s)?]);
    }
    b.compact
        .iter()
        .map(|c| {
            if c.is_none() {
                return measure(&built, build_s);
            }
            let t = Instant::now();
            let map = built.compacted(c)?;
            measure(&map, build_s + t.elapsed().as_secs_f64())
        })
        .collect()
}

/// The localiser's `steps` on the frames `picks` of `seq`.
fn step_reports(
    map: &Map,
    detector: &dyn features::Detector,
    seq: &QuerySequence,
    picks: &[usize],
    steps: &[Step],
    thread: &QueryThread,
) -> Result<Vec<StepReport>> {
    let frames = Picked {
        inner: seq.images.as_ref(),
        picks,
    };
    let truth = seq
        .ground_truth
        .restrict(picks, &(0..map.len()).collect::<Vec<_>>());
    let runs = thread.localise_steps(map, detector, &frames, &[&truth], steps, "steps")?;
    let mut single = f64::NAN;
    Ok(runs
        .iter()
        .map(|run| {
            let column = |f: fn(&crate::localise::FixTimes) -> f64| {
                median(&mut run.times.iter().map(f).collect::<Vec<_>>())
            };
            let frame = column(|t| t.total_ms());
            if run.step == "single" {
                single = frame;
            }
            let m = metrics::evaluate(&run.records[0]);
            StepReport {
                step: run.step.clone(),
                frame_ms_median: frame,
                verify_ms_median: column(|t| t.verify_ms),
                sequence_ms_median: column(|t| t.sequence_ms),
                ratio_to_single: frame / single,
                recall_at_1: m.recall(1),
                auc_pr: m.auc_pr,
                confident: run.confident.iter().filter(|&&c| c).count(),
            }
        })
        .collect())
}
