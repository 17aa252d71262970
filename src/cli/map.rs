//! `vpr map`: build a map file from a folder of reference images.

use super::vocab::TrainArgs;
use std::path::PathBuf;
use vpr::dataset::FolderSource;
use vpr::error::Error;
use vpr::features;
use vpr::map::{self, Map, MapParams};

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
    #[arg(long, required_unless_present = "vocab")]
    pub detector: Option<String>,
    /// Folder of reference images (the map), in file-name order.
    #[arg(long, required = true)]
    pub images: Option<PathBuf>,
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
pub fn run(args: MapArgs) -> vpr::Result<()> {
    if let Some(super::map_add::MapAction::Add(a)) = args.action {
        return super::map_add::run(a);
    }
    let (Some(images), Some(out)) = (&args.images, &args.out) else {
        return Err(Error::invalid("give --images and --out"));
    };
    let (mut params, vocab) = match (&args.vocab, &args.training) {
        (Some(path), _) => {
            let (params, vocab) = map::load_vocabulary(path)?;
            if let Some(d) = &args.detector {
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
            let detector = args.detector.as_deref().unwrap_or_default();
            let params = args.train.params(detector)?;
            let det = features::detector(&params.detector)?;
            let training = FolderSource::open(dir)?;
            let vocab = map::train_vocabulary(&params, det.as_ref(), &training)?;
            (params, vocab)
        }
        (None, None) => return Err(Error::invalid("give --vocab or --training")),
    };
    args.encode.apply(&mut params)?;
    params.leaf_size = args.leaf_size;
    let detector = features::detector(&params.detector)?;
    let images = FolderSource::open(images)?;
    let map = Map::build_verified(
        &params,
        vocab,
        detector.as_ref(),
        &images,
        args.verify_keypoints,
    )?;
    map.save(out)?;
    let empty = map.empty_flags().iter().filter(|&&e| e).count();
    println!(
        "{}: {} reference images ({} without descriptors), {} words, VLAD of {} dims, \
         compact {} ({} dims searched, {:.1} MB in memory)",
        out.display(),
        map.len(),
        empty,
        params.words,
        map.vlad_dim(),
        params.compact.spec(),
        map.index_dim(),
        map.heap_bytes() as f64 / 1e6
    );
    Ok(())
}
