//! The `vpr` command line: argument parsing and dispatch only. Every
//! algorithm lives in the library; each subcommand's module turns its
//! arguments into library calls and prints the results.

mod audit;
mod bag;
mod bench;
mod bench_map;
mod detectors;
mod eval;
mod export;
mod features;
mod localise;
mod map;
mod map_add;
mod query;
mod stages;
mod study;
mod vocab;

use clap::{Parser, Subcommand};

/// The help heading of the options every subcommand takes.
const GLOBAL: &str = "Global options";

/// Visual place recognition for small drones: local features, VLAD, exact search.
#[derive(Parser, Debug)]
#[command(name = "vpr", version, about, long_about = None)]
pub struct Cli {
    /// Worker threads (rayon pool); 1 runs everything on one thread.
    /// Defaults to the number of cores. Results do not depend on it.
    #[arg(long, global = true, help_heading = GLOBAL)]
    pub threads: Option<usize>,
    /// Largest image accepted, in pixels (width × height); a larger one, or
    /// a decompression bomb declaring one, is refused from its header.
    #[arg(long, global = true, help_heading = GLOBAL, default_value_t = vpr::image::DEFAULT_MAX_PIXELS)]
    pub max_pixels: u64,
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands of `vpr`.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Evaluate detectors on a dataset: precision-recall, recall@N, time per query.
    Eval(eval::EvalArgs),
    /// Train a visual dictionary (k-means) from a folder of images.
    Vocab(vocab::VocabArgs),
    /// Build a map file (dictionary + reference VLADs + their search) from a folder.
    Map(map::MapArgs),
    /// Localise a stream of frames (folder or ROS bag) against a map, one JSON line per frame.
    Localise(localise::LocaliseArgs),
    /// Rank the reference images of a map for one or more query images.
    Query(query::QueryArgs),
    /// Detect and describe one image (optionally as feature JSON), or many into a feature file.
    Features(features::FeaturesArgs),
    /// Write a map's vectors, names and description for a vector engine (npy, fvecs).
    Export(export::ExportArgs),
    /// Write the query vectors of images against a map (npy, fvecs), one row per image.
    Vlad(export::VladArgs),
    /// Compare a detector's output on an image with an OpenCV reference.
    Audit(audit::AuditArgs),
    /// Time feature extraction per image (median over repeats, decoding excluded).
    Bench(bench::BenchArgs),
    /// Build a map of N synthetic frames and time its queries (flight scale).
    BenchMap(bench_map::BenchMapArgs),
    /// Inspect a ROS bag, or extract an image topic as gray PNGs.
    Bag(bag::BagArgs),
    /// Regenerate the reference study: figures, tables, report and claims.
    Study(study::StudyArgs),
    /// List every detector with its parameters, defaults, ranges and OpenCV factory.
    Detectors(detectors::DetectorsArgs),
    /// Write a detector's intermediate buffers as pictures, and a walk-through page.
    Stages(stages::StagesArgs),
}

/// Parses the process arguments, runs the subcommand and returns the exit status.
pub fn main() -> i32 {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("vpr: error: {e}");
            1
        }
    }
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> vpr::Result<()> {
    let threads = cli.threads.unwrap_or(0);
    let loader = vpr::image::Loader {
        max_pixels: cli.max_pixels,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| vpr::Error::caused(format!("cannot start {threads} threads"), e))?;
    pool.install(|| match cli.command {
        Command::Eval(a) => eval::run(a, loader),
        Command::Vocab(a) => vocab::run(a, loader),
        Command::Map(a) => map::run(a, loader),
        Command::Localise(a) => localise::run(a, loader),
        Command::Query(a) => query::run(a, loader),
        Command::Features(a) => features::run(a, loader),
        Command::Export(a) => export::run(a),
        Command::Vlad(a) => export::run_vlad(a, loader),
        Command::Audit(a) => audit::run(a, loader),
        Command::Bench(a) => bench::run(a, loader),
        Command::BenchMap(a) => bench_map::run(a),
        Command::Bag(a) => bag::run(a, loader),
        Command::Study(a) => study::run(a, loader),
        Command::Detectors(a) => detectors::run(a),
        Command::Stages(a) => stages::run(a, loader),
    })
}
