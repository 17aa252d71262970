//! `vpr eval`: evaluate detectors on a dataset and report precision-recall,
//! Recall@N and time per query.
//!
//! The dataset is, in order of precedence: an ad-hoc folder pair
//! (`--reference`, `--query`, `--ground-truth`, optional `--training`), a
//! datasets.toml entry (`--dataset NAME`), or the embedded synthetic default.
//! The catalogue is `--datasets FILE`, else ./datasets.toml if it exists,
//! else the copy embedded in the binary.

use super::map::EncodeArgs;
use super::vocab::TrainArgs;
use std::path::PathBuf;
use vpr::dataset::config::{DatasetsFile, OpenOptions, DEFAULT_DATASET};
use vpr::dataset::{adhoc, Dataset};
use vpr::error::{Error, Result};
use vpr::eval::report::{Report, SequenceResult};
use vpr::features;
use vpr::features::registry::{self, DetectorSpec};
use vpr::image::Loader;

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
    #[arg(long, value_name = "SPECS")]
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
    /// Root folder of the datasets' files (default: $VPR_DATA_ROOT).
    #[arg(long, value_name = "DIR")]
    data_root: Option<PathBuf>,
    /// Ad-hoc dataset: folder of reference (map) images.
    #[arg(long, value_name = "DIR", requires_all = ["query", "ground_truth"])]
    reference: Option<PathBuf>,
    /// Ad-hoc dataset: folder of query images.
    #[arg(long, value_name = "DIR", requires_all = ["reference", "ground_truth"])]
    query: Option<PathBuf>,
    /// Ad-hoc dataset: ground-truth CSV, lines `query,refs` (refs separated by `;`).
    #[arg(long, value_name = "CSV", requires_all = ["reference", "query"])]
    ground_truth: Option<PathBuf>,
    /// Ad-hoc dataset: folder of dictionary training images (default: the reference folder).
    #[arg(long, value_name = "DIR", requires = "reference")]
    training: Option<PathBuf>,
    /// Synthetic datasets: render at half size, 376×240 (overrides datasets.toml).
    #[arg(long, conflicts_with = "full_size")]
    half_size: bool,
    /// Synthetic datasets: render at full size, 752×480 (overrides datasets.toml).
    #[arg(long)]
    full_size: bool,
}

fn open_dataset(args: &DatasetArgs, loader: Loader) -> Result<Dataset> {
    if let (Some(r), Some(q), Some(g)) = (&args.reference, &args.query, &args.ground_truth) {
        if args.half_size || args.full_size {
            return Err(Error::invalid(
                "--half-size and --full-size apply to synthetic datasets only, not to --reference/--query folders",
            ));
        }
        return adhoc(r, q, g, args.training.as_deref(), loader);
    }
    let catalogue = match &args.datasets {
        Some(path) => DatasetsFile::read(path)?,
        None if std::path::Path::new(DATASETS_FILE).is_file() => {
            DatasetsFile::read(std::path::Path::new(DATASETS_FILE))?
        }
        None => DatasetsFile::embedded()?,
    };
    let mut options = OpenOptions {
        loader,
        ..OpenOptions::with_data_root(args.data_root.clone())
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
    let dataset = open_dataset(&args.data, loader)?;
    let detectors = detectors(&args)?;
    let mut report = Report {
        dataset: dataset.name.clone(),
        reference_names: (0..dataset.reference.len())
            .map(|i| dataset.reference.name(i))
            .collect(),
        results: Vec::new(),
    };
    for detector in &detectors {
        let mut params = args.train.params(detector)?;
        args.encode.apply(&mut params)?;
        if !args.json {
            eprintln!(
                "vpr eval: {} on `{}` ({} words{}, compact {}, {} references, {} query sequences)",
                detector,
                dataset.name,
                params.words,
                if params.intra_normalize {
                    ", intra-normalised"
                } else {
                    ""
                },
                params.compact.spec(),
                dataset.reference.len(),
                dataset.queries.len()
            );
        }
        let runs = vpr::pipeline::run(&dataset, &params, features::detector(detector)?.as_ref())?;
        report
            .results
            .extend(runs.into_iter().map(SequenceResult::from_run));
    }
    let written = report.write(&args.out)?;
    if args.json {
        print!("{}", report.summary_json(false));
    } else {
        print!("{}", report.table());
        let names: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
        eprintln!("vpr eval: wrote {}", names.join(", "));
    }
    Ok(())
}
