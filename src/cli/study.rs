//! `vpr study`: regenerate the reference study's figures, tables and claims
//! (the library's [`vpr::study`]).

use std::path::PathBuf;
use vpr::error::{Error, Result};
use vpr::features::registry::DetectorSpec;
use vpr::image::Loader;
use vpr::study::{self, StudyOptions};

/// Arguments of `vpr study`.
#[derive(clap::Args, Debug)]
pub struct StudyArgs {
    /// Dataset to run (repeatable; default: the synthetic dataset and every
    /// V4RL dataset present under the data root).
    #[arg(long, value_name = "NAME")]
    dataset: Vec<String>,
    /// Catalogue of datasets (default: ./datasets.toml, else the embedded copy).
    #[arg(long, value_name = "FILE")]
    datasets: Option<PathBuf>,
    /// Root folder of the datasets' relative paths (default: $VPR_DATA_ROOT,
    /// else the folder of --datasets FILE when given).
    #[arg(long, value_name = "DIR")]
    data_root: Option<PathBuf>,
    /// An ad-hoc dataset of your own folders, as `vpr eval` takes it (run
    /// alone unless --dataset names others).
    #[command(flatten)]
    folders: super::eval::FolderArgs,
    /// Detector specs, comma-separated or repeated (default: every implemented study detector).
    #[arg(long, short, value_name = "SPECS")]
    detector: Vec<String>,
    /// k-means seeds, comma-separated.
    #[arg(
        long,
        value_name = "LIST",
        value_delimiter = ',',
        default_value = "0,1,2"
    )]
    seeds: Vec<u64>,
    /// Reduced run for tests and CI: fewer frames, fewer words, two seeds.
    #[arg(long)]
    quick: bool,
    /// Output folder (figures, tables, reports and the feature cache).
    #[arg(long, value_name = "DIR", default_value = "target/vpr-study")]
    out: PathBuf,
    /// The localiser's steps: verify the top K candidates (0: no
    /// verification step; with --sequence 0 too, no step rows at all).
    #[arg(long, default_value_t = 5, value_name = "K")]
    verify: usize,
    /// The localiser's steps: sequence matching over the last L frames (0: off).
    #[arg(long, default_value_t = 5, value_name = "L")]
    sequence: usize,
    /// Keypoints kept per reference for the verification step.
    #[arg(long, default_value_t = vpr::map::DEFAULT_VERIFY_KEYPOINTS, value_name = "N")]
    verify_keypoints: usize,
}

/// Runs `vpr study`.
pub fn run(args: StudyArgs, loader: Loader) -> Result<()> {
    let catalogue = super::eval::catalogue(args.datasets.as_deref())?;
    let folders = args.folders.folders();
    let mut detectors = Vec::new();
    for list in &args.detector {
        for spec in DetectorSpec::parse_list(list)? {
            if spec.info().default_words.is_none() {
                return Err(Error::invalid(format!(
                    "detector `{}` has no descriptors, so it cannot build a dictionary",
                    spec.name()
                )));
            }
            detectors.push(spec.canonical()?);
        }
    }
    let outcome = study::run(&StudyOptions {
        datasets: args.dataset,
        catalogue,
        data_root: super::eval::data_root(args.datasets.as_deref(), args.data_root.as_deref()),
        detectors,
        seeds: args.seeds,
        quick: args.quick,
        out: args.out.clone(),
        loader,
        folders,
        verify: args.verify,
        sequence: args.sequence,
        verify_keypoints: args.verify_keypoints,
    })?;
    for (name, why) in &outcome.skipped {
        println!("skipped {name}: {why}");
    }
    println!("| claim | measurement | verdict |\n|---|---|---|");
    for c in &outcome.claims {
        println!("| {} | {} | {} |", c.claim, c.measurement, c.verdict.text());
    }
    let c = outcome.cache;
    println!(
        "feature cache: {} hits, {} misses, {} rejected (damaged or foreign, recomputed)",
        c.hits, c.misses, c.rejected
    );
    println!(
        "vpr study: {} in {:.0} s; report: {}",
        outcome.datasets.join(", "),
        outcome.wall_s,
        args.out.join(study::REPORT_HTML).display()
    );
    Ok(())
}
