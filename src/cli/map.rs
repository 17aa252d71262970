//! `vpr map`: build a map file from a folder of reference images.

use super::vocab::TrainArgs;
use std::path::{Path, PathBuf};
use vpr::dataset::{FolderSource, ImageSource, Skipped, Subset};
use vpr::error::Error;
use vpr::features;
use vpr::image::Loader;
use vpr::map::{self, FeatureSet, Map, MapParams};
use vpr::source::Shard;

/// Arguments of `vpr map`.
#[derive(clap::Args, Debug)]
#[command(group(clap::ArgGroup::new("dictionary").required(true).args(["vocab", "training"])))]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct MapArgs {
    /// `vpr map add`: grow an existing map.
    #[command(subcommand)]
    pub action: Option<super::map_add::MapAction>,
    /// Detector spec, `NAME[:KEY=VALUE,…]`; optional with --vocab (taken
    /// from the file, and checked against it, parameters included, when given).
    #[arg(long, short, required_unless_present = "vocab")]
    pub detector: Option<String>,
    /// Folder of reference images (the map), in file-name order.
    #[arg(long, required_unless_present = "features")]
    pub images: Option<PathBuf>,
    /// Build from these feature files (`vpr features --out`, e.g. the
    /// shards of a job array, in any order) instead of --images.
    #[arg(long, num_args = 1.., conflicts_with_all = ["images", "shard", "skip_bad"])]
    pub features: Vec<PathBuf>,
    /// Map only share I of N of --images (0 ≤ I < N): images
    /// ⌊I·n/N⌋ … ⌊(I+1)·n/N⌋ − 1 (see `vpr features --shard`).
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Use this vocabulary file (from `vpr vocab`).
    #[arg(long, conflicts_with_all = ["preset", "words", "bits", "max_training", "seed", "max_iter", "tol"])]
    pub vocab: Option<PathBuf>,
    /// Train the vocabulary on this folder of images first.
    #[arg(long)]
    pub training: Option<PathBuf>,
    /// Map file to write (conventionally `.vprmap`).
    #[arg(long, required = true)]
    pub out: Option<PathBuf>,
    /// Keep the N strongest keypoints of each reference, with their
    /// descriptors, for `vpr localise --verify` (0 = none).
    #[arg(long, default_value_t = 0)]
    pub verify_keypoints: usize,
    /// VLAD and compact-map options.
    #[command(flatten)]
    pub encode: EncodeArgs,
    /// Ball-tree leaf size.
    #[arg(long, default_value_t = vpr::index::LEAF_SIZE)]
    pub leaf_size: usize,
    /// Dictionary options (with --training).
    #[command(flatten)]
    pub train: TrainArgs,
    /// Skip images that cannot be read (listed on stderr and in the
    /// summary, and recorded in the map) instead of stopping at the first.
    #[arg(long)]
    pub skip_bad: bool,
}

/// The images of folder `dir`: all of them, or with `skip_bad` those that
/// load, each one left out reported on stderr. Returns the names left out.
pub(crate) fn open_images(
    dir: &Path,
    loader: Loader,
    skip_bad: bool,
) -> vpr::Result<(Box<dyn ImageSource + Send>, Vec<String>)> {
    let folder = FolderSource::open(dir)?.with_loader(loader);
    share(Box::new(folder), &dir.display().to_string(), None, skip_bad)
}

/// The share `shard` of `source` (all of it without), then as
/// [`open_images`] with `skip_bad`. `what` names the source in errors.
pub(crate) fn share(
    source: Box<dyn ImageSource + Send>,
    what: &str,
    shard: Option<Shard>,
    skip_bad: bool,
) -> vpr::Result<(Box<dyn ImageSource + Send>, Vec<String>)> {
    let source: Box<dyn ImageSource + Send> = match shard {
        Some(s) => Box::new(Subset::shard(source, s)),
        None => source,
    };
    if !skip_bad {
        return Ok((source, Vec::new()));
    }
    let (subset, skipped) = Subset::readable(source, what)?;
    Ok((
        Box::new(subset),
        report_skipped(skipped.iter().map(|s| ("", s))),
    ))
}

/// Prints each skipped image and its error on stderr (`vpr: skipped …`,
/// under `sequence/` when it is not empty); returns their names.
pub(crate) fn report_skipped<'a>(
    skipped: impl Iterator<Item = (&'a str, &'a Skipped)>,
) -> Vec<String> {
    skipped
        .map(|(sequence, s)| {
            let name = match sequence {
                "" => s.name.clone(),
                seq => format!("{seq}/{}", s.name),
            };
            eprintln!("vpr: skipped {name}: {}", s.error);
            name
        })
        .collect()
}

/// The summary's note of the images skipped (empty when none was).
pub(crate) fn skipped_note(names: &[String]) -> String {
    match names.len() {
        0 => String::new(),
        n => format!("; skipped {n} unreadable: {}", names.join(", ")),
    }
}

/// The detector spec of feature files, checked against `--detector` when
/// it is given.
pub(crate) fn features_detector(set: &FeatureSet, given: Option<&str>) -> vpr::Result<String> {
    if let Some(d) = given {
        let given = features::registry::canonical(d)?;
        if given != set.detector() {
            return Err(Error::invalid(format!(
                "the feature files were extracted with `{}`; --detector is `{given}`",
                set.detector()
            )));
        }
    }
    Ok(set.detector().to_string())
}

/// VLAD and compact-map options shared by `vpr map` and `vpr eval`.
#[derive(clap::Args, Debug)]
pub struct EncodeArgs {
    /// L2-normalise each VLAD word block before the global L2
    /// (intra-normalisation, Arandjelović & Zisserman 2013).
    #[arg(long)]
    pub intra_normalize: bool,
    /// Compact-map option: `none`, `f16`, `int8`, `pca[:dims=N,sample=M,store=…]`,
    /// `whiten`, `flight` (see the `compact` module). Default: the
    /// preset's (`none` unless it whitens).
    #[arg(long)]
    pub compact: Option<String>,
    /// PCA-whiten the VLADs (Jégou & Chum 2012); with `--compact pca:…`
    /// whitens that PCA, else keeps every component.
    #[arg(long)]
    pub whiten: bool,
}

impl EncodeArgs {
    /// Applies these options over `params` (a preset's or a vocabulary
    /// file's): each one given replaces the setting.
    pub(crate) fn apply(&self, params: &mut MapParams) -> vpr::Result<()> {
        params.intra_normalize |= self.intra_normalize;
        if self.compact.is_some() || self.whiten {
            params.compact = vpr::compact::CompactParams::parse_with_whiten(
                self.compact.as_deref().unwrap_or("none"),
                self.whiten,
            )?;
        }
        Ok(())
    }
}

/// Runs `vpr map`.
pub fn run(args: MapArgs, loader: Loader) -> vpr::Result<()> {
    if let Some(super::map_add::MapAction::Add(a)) = args.action {
        return super::map_add::run(a, loader);
    }
    let Some(out) = &args.out else {
        return Err(Error::invalid("give --out"));
    };
    let features = match args.features.as_slice() {
        [] => None,
        files => Some(FeatureSet::load_all(files)?),
    };
    let detector_arg = match &features {
        Some(set) => Some(features_detector(set, args.detector.as_deref())?),
        None => args.detector.clone(),
    };
    let (mut params, vocab) = match (&args.vocab, &args.training) {
        (Some(path), _) => {
            let (params, vocab) = map::load_vocabulary(path)?;
            if let Some(d) = &detector_arg {
                let given = features::registry::canonical(d)?;
                if given != params.detector {
                    return Err(Error::invalid(format!(
                        "{}: the vocabulary was trained for `{}`; --detector is `{given}`",
                        path.display(),
                        params.detector
                    )));
                }
            }
            (params, vocab)
        }
        (None, Some(dir)) => {
            let detector = detector_arg.as_deref().unwrap_or_default();
            let params = args.train.params(detector)?;
            let det = features::detector(&params.detector)?;
            let (training, skipped) = open_images(dir, loader, args.skip_bad)?;
            let vocab = map::train_vocabulary(&params, det.as_ref(), training.as_ref())?;
            if !skipped.is_empty() {
                eprintln!(
                    "vpr map: dictionary trained without {} unreadable images",
                    skipped.len()
                );
            }
            (params, vocab)
        }
        (None, None) => return Err(Error::invalid("give --vocab or --training")),
    };
    args.encode.apply(&mut params)?;
    params.leaf_size = args.leaf_size;
    let map = match (&features, &args.images) {
        (Some(set), _) => {
            params.skipped = set.skipped().to_vec();
            Map::build_from_features(&params, vocab, set, args.verify_keypoints)?
        }
        (None, Some(dir)) => {
            let detector = features::detector(&params.detector)?;
            let shard = args.shard.as_deref().map(Shard::parse).transpose()?;
            let folder = FolderSource::open(dir)?.with_loader(loader);
            let (images, skipped) = share(
                Box::new(folder),
                &dir.display().to_string(),
                shard,
                args.skip_bad,
            )?;
            params.skipped = skipped;
            Map::build_verified(
                &params,
                vocab,
                detector.as_ref(),
                images.as_ref(),
                args.verify_keypoints,
            )?
        }
        (None, None) => return Err(Error::invalid("give --images or --features")),
    };
    map.save(out)?;
    let empty = map.empty_flags().iter().filter(|&&e| e).count();
    println!(
        "{}: {} reference images ({} without descriptors), {} words, VLAD of {} dims, \
         compact {} ({} dims searched, {:.1} MB in memory){}",
        out.display(),
        map.len(),
        empty,
        params.words,
        map.vlad_dim(),
        params.compact.spec(),
        map.index_dim(),
        map.heap_bytes() as f64 / 1e6,
        skipped_note(&params.skipped)
    );
    Ok(())
}
