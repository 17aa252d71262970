//! `vpr eval`: evaluate detectors on a dataset and report precision-recall,
//! Recall@N and time per query.
//!
//! The dataset is, in order of precedence: an ad-hoc folder pair
//! (`--reference`, `--query`, `--ground-truth`, optional `--training`), a
//! datasets.toml entry (`--dataset NAME`), or the embedded synthetic default.
//! The catalogue is `--datasets FILE`, else ./datasets.toml if it exists,
//! else the copy embedded in the binary. Its relative paths resolve against
//! `--data-root`, else `$VPR_DATA_ROOT`, else the folder of `--datasets
//! FILE` when given ([`data_root`]).

use super::map::EncodeArgs;
use super::vocab::TrainArgs;
use std::path::{Path, PathBuf};
use vpr::dataset::config::{DatasetsFile, OpenOptions, DATA_ROOT_ENV, DEFAULT_DATASET};
use vpr::dataset::{adhoc, Dataset};
use vpr::error::{Error, Result};
use vpr::eval::report::{Report, SequenceResult};
use vpr::features;
use vpr::features::registry::{self, DetectorSpec};
use vpr::image::Loader;
use vpr::study::Folders;

/// Default catalogue, read when it exists in the working directory.
const DATASETS_FILE: &str = "datasets.toml";
/// Default report folder.
const DEFAULT_OUT: &str = "target/vpr-report";

/// Arguments of `vpr eval`.
#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    #[command(flatten)]
    data: Box<DatasetArgs>,
    /// Detector specs to evaluate, comma-separated or repeated, e.g.
    /// `orb:nfeatures=1000,sift` (default: every implemented detector).
    #[arg(long, short, value_name = "SPECS")]
    detector: Vec<String>,
    /// Dictionary options and the preset.
    #[command(flatten)]
    train: TrainArgs,
    /// VLAD and compact-map options.
    #[command(flatten)]
    encode: EncodeArgs,
    /// Folder the reports are written to.
    #[arg(long, value_name = "DIR", default_value = DEFAULT_OUT)]
    out: PathBuf,
    /// Print the JSON summary to stdout instead of the table.
    #[arg(long)]
    json: bool,
    /// Skip images that cannot be read (training, reference or query; listed
    /// on stderr and in the summary) instead of stopping at the first. The
    /// ground truth follows: a skipped reference is dropped from the truth of
    /// every query, a skipped query from its sequence.
    #[arg(long)]
    skip_bad: bool,
    /// Also evaluate the streaming localiser with geometric verification of
    /// the first K candidates (`+verify`; see docs/localise.md).
    #[arg(long, default_value_t = 0, value_name = "K")]
    verify: usize,
    /// Also evaluate it with sequence matching over the last L frames
    /// (`+sequence`, and `+both` with --verify).
    #[arg(long, default_value_t = 0, value_name = "L")]
    sequence: usize,
    /// Keypoints kept per reference for --verify.
    #[arg(long, default_value_t = vpr::map::DEFAULT_VERIFY_KEYPOINTS, value_name = "N")]
    verify_keypoints: usize,
}

/// Which dataset `vpr eval` runs (boxed: it is most of the arguments' size).
#[derive(clap::Args, Debug)]
struct DatasetArgs {
    /// Dataset from the catalogue (default: the embedded synthetic dataset).
    #[arg(long, conflicts_with_all = ["reference", "query", "ground_truth", "training"])]
    dataset: Option<String>,
    /// Catalogue of datasets (default: ./datasets.toml, else the embedded copy).
    #[arg(long, value_name = "FILE")]
    datasets: Option<PathBuf>,
    /// Root folder of the datasets' relative paths (default: $VPR_DATA_ROOT,
    /// else the folder of --datasets FILE when given).
    #[arg(long, value_name = "DIR")]
    data_root: Option<PathBuf>,
    /// The ad-hoc dataset's folders.
    #[command(flatten)]
    folders: FolderArgs,
    /// Synthetic datasets: render at half size, 376×240 (overrides datasets.toml).
    #[arg(long, conflicts_with = "full_size")]
    half_size: bool,
    /// Synthetic datasets: render at full size, 752×480 (overrides datasets.toml).
    #[arg(long)]
    full_size: bool,
}

/// An ad-hoc dataset given as folders (`vpr eval` and `vpr study`).
#[derive(clap::Args, Debug)]
pub(crate) struct FolderArgs {
    /// Ad-hoc dataset: folder of reference (map) images.
    #[arg(long, value_name = "DIR", requires_all = ["query", "ground_truth"])]
    pub reference: Option<PathBuf>,
    /// Ad-hoc dataset: folder of query images.
    #[arg(long, value_name = "DIR", requires_all = ["reference", "ground_truth"])]
    pub query: Option<PathBuf>,
    /// Ad-hoc dataset: ground-truth CSV, lines `query,refs` (refs separated by `;`).
    #[arg(long, value_name = "CSV", requires_all = ["reference", "query"])]
    pub ground_truth: Option<PathBuf>,
    /// Ad-hoc dataset: folder of dictionary training images (default: the reference folder).
    #[arg(long, value_name = "DIR", requires = "reference")]
    pub training: Option<PathBuf>,
}

impl FolderArgs {
    /// The ad-hoc dataset's folders, when they are given.
    pub(crate) fn folders(&self) -> Option<Folders> {
        let (Some(r), Some(q), Some(g)) = (&self.reference, &self.query, &self.ground_truth) else {
            return None;
        };
        Some(Folders {
            reference: r.clone(),
            query: q.clone(),
            ground_truth: g.clone(),
            training: self.training.clone(),
        })
    }
}

/// The catalogue: `--datasets FILE`, else ./datasets.toml if it exists,
/// else the embedded copy.
pub(crate) fn catalogue(datasets: Option<&Path>) -> Result<DatasetsFile> {
    match datasets {
        Some(path) => DatasetsFile::read(path),
        None if Path::new(DATASETS_FILE).is_file() => DatasetsFile::read(Path::new(DATASETS_FILE)),
        None => DatasetsFile::embedded(),
    }
}

/// The data root: `--data-root`, else `$VPR_DATA_ROOT`; else, for a
/// catalogue given with `--datasets FILE`, the folder holding FILE (its
/// relative paths are the user's, written beside it).
pub(crate) fn data_root(datasets: Option<&Path>, data_root: Option<&Path>) -> Option<PathBuf> {
    data_root
        .map(Path::to_path_buf)
        .or_else(|| std::env::var_os(DATA_ROOT_ENV).map(PathBuf::from))
        .or_else(|| {
            datasets.map(|file| match file.parent() {
                Some(dir) if !dir.as_os_str().is_empty() => dir.to_path_buf(),
                _ => PathBuf::from("."),
            })
        })
}

fn open_dataset(args: &DatasetArgs, loader: Loader) -> Result<Dataset> {
    if let Some(f) = args.folders.folders() {
        if args.half_size || args.full_size {
            return Err(Error::invalid(
                "--half-size and --full-size apply to synthetic datasets only, not to --reference/--query folders",
            ));
        }
        return adhoc(
            &f.reference,
            &f.query,
            &f.ground_truth,
            f.training.as_deref(),
            loader,
        );
    }
    let catalogue = catalogue(args.datasets.as_deref())?;
    let mut options = OpenOptions {
        loader,
        ..OpenOptions::with_data_root(data_root(
            args.datasets.as_deref(),
            args.data_root.as_deref(),
        ))
    };
    options.half_size = match (args.half_size, args.full_size) {
        (true, _) => Some(true),
        (_, true) => Some(false),
        _ => None,
    };
    let name = args.dataset.as_deref().unwrap_or(DEFAULT_DATASET);
    catalogue.open(name, &options)
}

/// The detector specs to evaluate, in canonical form.
fn detectors(args: &EvalArgs) -> Result<Vec<String>> {
    let specs: Vec<String> = if args.detector.is_empty() {
        registry::STUDY_DETECTORS
            .into_iter()
            .map(String::from)
            .collect()
    } else {
        let mut specs = Vec::new();
        for list in &args.detector {
            for spec in DetectorSpec::parse_list(list)? {
                specs.push(spec.canonical()?);
            }
        }
        specs
    };
    if specs.is_empty() {
        return Err(Error::invalid("no detector is implemented in this build"));
    }
    Ok(specs)
}

/// Runs `vpr eval`.
pub fn run(args: EvalArgs, loader: Loader) -> Result<()> {
    let mut dataset = open_dataset(&args.data, loader)?;
    let mut skipped = Vec::new();
    if args.skip_bad {
        vpr::pipeline::check_dataset(&dataset)?;
        let (kept, bad) = dataset.skip_unreadable()?;
        dataset = kept;
        skipped = super::map::report_skipped(bad.iter().map(|(seq, s)| (seq.as_str(), s)));
    }
    let detectors = detectors(&args)?;
    // With neither flag the ladder is `single` alone: the study's pipeline.
    let steps = vpr::pipeline::Step::ladder(args.verify, args.sequence);
    let mut report = Report {
        dataset: dataset.name.clone(),
        reference_names: (0..dataset.reference.len())
            .map(|i| dataset.reference.name(i))
            .collect(),
        results: Vec::new(),
        skipped,
    };
    for detector in &detectors {
        let mut params = args.train.params(detector)?;
        args.encode.apply(&mut params)?;
        if !args.json {
            eprintln!(
                "vpr eval: {} on `{}` ({} words{}, compact {}, {} references, {} query {})",
                registry::short(detector),
                dataset.name,
                params.words,
                if params.intra_normalize {
                    ", intra-normalised"
                } else {
                    ""
                },
                params.compact.spec(),
                dataset.reference.len(),
                dataset.queries.len(),
                if dataset.queries.len() == 1 {
                    "sequence"
                } else {
                    "sequences"
                }
            );
        }
        let detector = features::detector(detector)?;
        let runs = if steps.len() > 1 {
            let keep = if args.verify > 0 {
                args.verify_keypoints
            } else {
                0
            };
            vpr::pipeline::run_steps(&dataset, &params, detector.as_ref(), &steps, keep)?
        } else {
            vpr::pipeline::run(&dataset, &params, detector.as_ref())?
        };
        report
            .results
            .extend(runs.into_iter().map(SequenceResult::from_run));
    }
    let written = report.write(&args.out)?;
    if args.json {
        print!("{}", report.summary_json(false));
    } else {
        print!("{}", report.table());
        if !report.skipped.is_empty() {
            println!(
                "{}",
                super::map::skipped_note(&report.skipped).trim_start_matches("; ")
            );
        }
        let names: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
        eprintln!("vpr eval: wrote {}", names.join(", "));
    }
    Ok(())
}
