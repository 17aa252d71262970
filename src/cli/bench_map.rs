//! `vpr bench-map`: the pipeline at flight scale ([`vpr::pipeline::flight`]).
//!
//! `--json` prints, per compact option, a line `{"detector", "references", "dim", "compact",
//! "map_bytes", "build_s", "query_ms_median", "search_ms_median",
//! "recall_at_1", "auc_pr"}` followed by `index_dim`, `words`, `queries`,
//! `half_size`, `train_s`, `extract_ms_median`, `vlad_ms_median` and
//! `peak_rss_bytes` (the process's peak resident memory, Linux only), and,
//! with `--verify K` or `--sequence L`, `steps`: one object per localiser
//! step (`step`, `frame_ms_median`, `verify_ms_median`,
//! `sequence_ms_median`, `ratio_to_single`, `recall_at_1`, `auc_pr`,
//! `confident`), timed back to back on the same frames.
//! `map_bytes` is `Map::heap_bytes`.

use vpr::compact::CompactParams;
use vpr::error::{Error, Result};
use vpr::map::MapParams;
use vpr::pipeline::flight::{self, FlightBench};

/// Arguments of `vpr bench-map`.
#[derive(clap::Args, Debug)]
pub struct BenchMapArgs {
    /// Detector spec, `NAME[:KEY=VALUE,…]`.
    #[arg(long, short)]
    pub detector: String,
    /// Map frames (≥ 2; at most about 7,700).
    #[arg(long)]
    pub references: usize,
    /// Compact-map options, `;`-separated: `none`, `f16`, `int8`,
    /// `pca[:dims=N,…]`, `whiten[:…]`, `flight`. One option builds that map
    /// directly; several derive each from one full map (`build_s` then adds
    /// the compaction to the full build) and print one row each.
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
    /// Also write the first option's map to `DIR/map.vprmap` and the
    /// query frames to `DIR/queries/` (for `vpr export` and
    /// `tools/engines.py`).
    #[arg(long, value_name = "DIR")]
    pub save: Option<std::path::PathBuf>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Also time the localiser with verification of the first K candidates
    /// (the map then keeps --verify-keypoints per reference).
    #[arg(long, default_value_t = 0, value_name = "K")]
    pub verify: usize,
    /// Also time it with sequence matching over the last L frames (the
    /// queries are then consecutive frames from the middle of the pass).
    #[arg(long, default_value_t = 0, value_name = "L")]
    pub sequence: usize,
    /// Keypoints kept per reference for --verify.
    #[arg(long, default_value_t = vpr::map::DEFAULT_VERIFY_KEYPOINTS, value_name = "N")]
    pub verify_keypoints: usize,
}

/// Runs `vpr bench-map`.
pub fn run(args: BenchMapArgs) -> Result<()> {
    if args.words == Some(0) {
        return Err(Error::invalid("--words must be at least 1"));
    }
    let mut params = MapParams::for_detector(&args.detector)?;
    if let Some(w) = args.words {
        params.words = w;
    }
    params.intra_normalize = args.intra_normalize;
    let bench = FlightBench {
        params,
        references: args.references,
        compact: args
            .compact
            .split(';')
            .map(CompactParams::parse)
            .collect::<Result<Vec<_>>>()?,
        queries: args.queries,
        half_size: args.half_size,
        supersample: args.supersample,
        save: args.save,
        verify: args.verify,
        sequence: args.sequence,
        verify_keypoints: args.verify_keypoints,
    };
    let json = args.json;
    let reports = flight::bench(&bench, &|m| {
        if !json {
            eprintln!("vpr bench-map: {m}");
        }
    })?;
    if args.json {
        for report in &reports {
            println!(
                "{}",
                serde_json::to_string(report).map_err(|e| Error::caused("JSON output", e))?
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
    for report in reports.iter().filter(|r| !r.steps.is_empty()) {
        println!(
            "{:<10} {:>9} {:>9} {:>11} {:>8} {:>6} {:>6} {:>9}   ({}, {})",
            "step",
            "frame ms",
            "verify ms",
            "sequence ms",
            "ratio",
            "R@1",
            "AUC",
            "confident",
            report.detector,
            report.compact
        );
        for s in &report.steps {
            println!(
                "{:<10} {:>9.2} {:>9.2} {:>11.3} {:>8.2} {:>6} {:>6} {:>9}",
                s.step,
                s.frame_ms_median,
                s.verify_ms_median,
                s.sequence_ms_median,
                s.ratio_to_single,
                opt(s.recall_at_1),
                opt(s.auc_pr),
                s.confident
            );
        }
    }
    if let Some(rss) = reports.last().and_then(|r| r.peak_rss_bytes) {
        println!("peak resident memory {:.1} MB", rss as f64 / 1e6);
    }
    Ok(())
}
