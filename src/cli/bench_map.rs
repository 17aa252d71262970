//! `vpr bench-map`: the pipeline at flight scale.
//!
//! 1. A long synthetic flight of `--references N` map frames
//!    ([`SyntheticParams::long_flight`]: the embedded generator, strip
//!    variants laid end to end, the default 26 px spacing) and one query pass
//!    yawed by 15° and offset by half a step (the offset pass), rendered
//!    with `--supersample` (default 1) sub-samples per pixel and axis.
//! 2. The dictionary is trained on the embedded training photographs, and
//!    the map built from the N frames with `--compact`, on every core
//!    (`build_s`: extraction, encoding, PCA and coding of the references).
//! 3. `--queries` frames of the offset pass, evenly spaced along it, are
//!    rendered (not timed) and localised one after another on one thread
//!    (`query_ms_median`: extraction + VLAD + projection + search;
//!    `search_ms_median`: the search alone).
//! 4. Recall@1 and AUC-PR of those queries (the metrics of `vpr eval`).
//!
//! `--json` prints, per compact option, a line `{"detector", "references", "dim", "compact",
//! "map_bytes", "build_s", "query_ms_median", "search_ms_median",
//! "recall_at_1", "auc_pr"}` followed by `index_dim`, `words`, `queries`,
//! `half_size`, `train_s`, `extract_ms_median`, `vlad_ms_median` and
//! `peak_rss_bytes` (the process's peak resident memory, Linux only).
//! `map_bytes` is [`Map::heap_bytes`](vpr::map::Map::heap_bytes).

use serde::Serialize;
use std::time::Instant;
use vpr::compact::{self, CompactParams};
use vpr::dataset::synthetic::{self, SyntheticParams};
use vpr::error::{Error, Result};
use vpr::eval::{metrics, run::TOP, QueryRecord};
use vpr::features;
use vpr::map::{self, Map, MapParams};

/// Arguments of `vpr bench-map`.
#[derive(clap::Args, Debug)]
pub struct BenchMapArgs {
    /// Detector spec, `NAME[:KEY=VALUE,…]`.
    #[arg(long)]
    pub detector: String,
    /// Map frames (≥ 2; at most about 7,700).
    #[arg(long)]
    pub references: usize,
    /// Compact-map options, `;`-separated: `none`, `f16`, `int8`,
    /// `pca[:dims=N,…]`, `whiten[:…]`, `flight`. One option builds that map
    /// directly; several derive each from one full map
    /// ([`Map::compacted`]; `build_s` then adds the compaction to the full
    /// build) and print one row each.
    #[arg(long, default_value = "none")]
    pub compact: String,
    /// Query frames, evenly spaced along the offset pass (≥ 1).
    #[arg(long, default_value_t = 100)]
    pub queries: usize,
    /// Vocabulary size (default: the study's for the detector).
    #[arg(long)]
    pub words: Option<usize>,
    /// Intra-normalise VLAD word blocks.
    #[arg(long)]
    pub intra_normalize: bool,
    /// Render at half size, 376×240.
    #[arg(long)]
    pub half_size: bool,
    /// Sub-samples per pixel and axis of the renderer (the embedded
    /// default's is 2; 1, plain bilinear, renders thousands of frames 4×
    /// faster).
    #[arg(long, default_value_t = 1)]
    pub supersample: usize,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct Report {
    detector: String,
    references: usize,
    dim: usize,
    compact: String,
    map_bytes: usize,
    build_s: f64,
    query_ms_median: f64,
    search_ms_median: f64,
    recall_at_1: Option<f64>,
    auc_pr: Option<f64>,
    index_dim: usize,
    words: usize,
    queries: usize,
    half_size: bool,
    train_s: f64,
    extract_ms_median: f64,
    vlad_ms_median: f64,
    peak_rss_bytes: Option<u64>,
}

/// The process's peak resident set (`VmHWM`), where /proc tells it.
fn peak_rss() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Runs `vpr bench-map`.
pub fn run(args: BenchMapArgs) -> Result<()> {
    if args.queries == 0 || args.words == Some(0) {
        return Err(Error::invalid("--queries and --words must be at least 1"));
    }
    let mut params = MapParams::for_detector(&args.detector)?;
    if let Some(w) = args.words {
        params.words = w;
    }
    params.intra_normalize = args.intra_normalize;
    let specs = args
        .compact
        .split(';')
        .map(CompactParams::parse)
        .collect::<Result<Vec<_>>>()?;
    // One option is built directly (a compact map never holds the full
    // VLADs); several are derived from one full map.
    params.compact = match specs.as_slice() {
        [one] => one.clone(),
        _ => CompactParams::default(),
    };
    let detector = features::detector(&params.detector)?;
    let flight = SyntheticParams {
        supersample: args.supersample,
        ..SyntheticParams::long_flight(args.references, args.half_size)?
    };
    let data = synthetic::dataset("flight", &flight)?;
    let say = |m: String| {
        if !args.json {
            eprintln!("vpr bench-map: {m}");
        }
    };
    say(format!(
        "{} · {} references ({} strip variants) · {} words",
        params.detector, args.references, flight.strip_variants, params.words
    ));
    let t = Instant::now();
    let vocab = map::train_vocabulary(&params, detector.as_ref(), data.training.as_ref())?;
    let train_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let built = Map::build(&params, vocab, detector.as_ref(), data.reference.as_ref())?;
    let build_s = t.elapsed().as_secs_f64();
    say(format!("map built in {build_s:.1} s"));
    let seq = &data.queries[0];
    let picks = compact::sample_positions(seq.images.len(), args.queries);
    let images = {
        use rayon::prelude::*;
        picks
            .par_iter()
            .map(|&i| seq.images.load(i))
            .collect::<Result<Vec<_>>>()?
    };
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| Error::invalid(format!("cannot start a query thread: {e}")))?;
    let measure = |map: &Map, build_s: f64| -> Result<Report> {
        let records = one.install(|| {
            picks
                .iter()
                .zip(&images)
                .map(|(&i, image)| {
                    let loc = map.query(detector.as_ref(), image, TOP)?;
                    Ok(QueryRecord::new(
                        seq.images.name(i),
                        seq.ground_truth.matches[i].clone(),
                        &loc,
                    ))
                })
                .collect::<Result<Vec<_>>>()
        })?;
        let m = metrics::evaluate(&records);
        Ok(Report {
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
            half_size: args.half_size,
            train_s,
            extract_ms_median: m.timing.extract.median,
            vlad_ms_median: m.timing.vlad.median,
            peak_rss_bytes: peak_rss(),
        })
    };
    let mut reports = Vec::with_capacity(specs.len());
    if specs.len() == 1 {
        reports.push(measure(&built, build_s)?);
    } else {
        for spec in &specs {
            if spec.is_none() {
                reports.push(measure(&built, build_s)?);
                continue;
            }
            let t = Instant::now();
            let map = built.compacted(spec)?;
            reports.push(measure(&map, build_s + t.elapsed().as_secs_f64())?);
        }
    }
    if args.json {
        for report in &reports {
            println!(
                "{}",
                serde_json::to_string(report)
                    .map_err(|e| Error::invalid(format!("JSON output: {e}")))?
            );
        }
        return Ok(());
    }
    let opt = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.3}"));
    println!(
        "{:<8} {:>6} {:>7} {:>6} {:<24} {:>10} {:>8} {:>8} {:>8} {:>8} {:>9} {:>6} {:>6}",
        "detector",
        "refs",
        "dim",
        "index",
        "compact",
        "map MB",
        "build s",
        "extr ms",
        "vlad ms",
        "srch ms",
        "query ms",
        "R@1",
        "AUC"
    );
    for report in &reports {
        println!(
            "{:<8} {:>6} {:>7} {:>6} {:<24} {:>10.1} {:>8.1} {:>8.2} {:>8.2} {:>8.2} {:>9.2} {:>6} {:>6}",
            report.detector,
            report.references,
            report.dim,
            report.index_dim,
            report.compact,
            report.map_bytes as f64 / 1e6,
            report.build_s,
            report.extract_ms_median,
            report.vlad_ms_median,
            report.search_ms_median,
            report.query_ms_median,
            opt(report.recall_at_1),
            opt(report.auc_pr)
        );
    }
    if let Some(rss) = reports.last().and_then(|r| r.peak_rss_bytes) {
        println!("peak resident memory {:.1} MB", rss as f64 / 1e6);
    }
    Ok(())
}
