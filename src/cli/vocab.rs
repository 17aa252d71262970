//! `vpr vocab`: train a visual dictionary from a folder of images.

use std::path::PathBuf;
use vpr::features;
use vpr::image::Loader;
use vpr::map::{self, FeatureSet, MapParams};
use vpr::vocab::BinaryMode;

/// Dictionary options shared by `vpr vocab`, `vpr map --training` and
/// `vpr eval`.
#[derive(clap::Args, Debug)]
pub struct TrainArgs {
    /// Settings measured for a frame size (`vpr::preset`): `study` (the
    /// default, 752×480 frames), `medium` (about 376×240) or `small` (about
    /// 200×120). Sets the words
    /// and, in `vpr map` and `vpr eval`, the VLAD options; explicit options
    /// override it.
    #[arg(long, default_value = "study")]
    pub preset: String,
    /// Vocabulary size (words). Default: the preset's for the detector
    /// (the study's: 2048 SIFT/SURF, 1024 BRISK/AKAZE, 256 ORB).
    #[arg(long)]
    pub words: Option<usize>,
    /// k-means seed (subsampling and k-means++).
    #[arg(long, default_value_t = map::DEFAULT_SEED)]
    pub seed: u64,
    /// Cluster at most this many training descriptors (a seeded subsample);
    /// 0 uses them all.
    #[arg(long, default_value_t = map::DEFAULT_MAX_TRAINING)]
    pub max_training: usize,
    /// Maximum k-means iterations.
    #[arg(long, default_value_t = 300)]
    pub max_iter: usize,
    /// k-means stops when the relative inertia change falls below this.
    #[arg(long, default_value_t = 1e-4)]
    pub tol: f64,
    /// Cluster binary descriptors bit by bit (ORB: 256 dims of 0/1) instead
    /// of byte by byte (ORB: 32 dims of 0…255, the study's convention).
    #[arg(long)]
    pub bits: bool,
}

impl TrainArgs {
    /// Map parameters for `detector`: the preset's, then these options.
    pub(crate) fn params(&self, detector: &str) -> vpr::Result<MapParams> {
        let mut p = MapParams::for_detector(detector)?;
        vpr::preset::find(&self.preset)?.apply(&mut p)?;
        if let Some(w) = self.words {
            if w == 0 {
                return Err(vpr::Error::invalid("--words must be at least 1"));
            }
            p.words = w;
        }
        p.seed = self.seed;
        p.max_training = (self.max_training > 0).then_some(self.max_training);
        p.max_iter = self.max_iter;
        p.tol = self.tol;
        if self.bits {
            p.binary_mode = BinaryMode::Bits;
        }
        Ok(p)
    }
}

/// Arguments of `vpr vocab`.
#[derive(clap::Args, Debug)]
#[command(group(clap::ArgGroup::new("input").required(true).args(["images", "features"])))]
pub struct VocabArgs {
    /// Detector spec, `NAME[:KEY=VALUE,…]` (e.g. `orb` or `orb:nfeatures=1000`);
    /// optional with --features (taken from the files, and checked against
    /// them when given).
    #[arg(long, short, required_unless_present = "features")]
    pub detector: Option<String>,
    /// Folder of training images (png, jpg; not recursive).
    #[arg(long)]
    pub images: Option<PathBuf>,
    /// Train on these feature files (`vpr features --out`, e.g. the shards
    /// of a job array, in any order) instead of --images.
    #[arg(long, num_args = 1.., conflicts_with = "skip_bad")]
    pub features: Vec<PathBuf>,
    /// Vocabulary file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Dictionary options.
    #[command(flatten)]
    pub train: TrainArgs,
    /// Skip images that cannot be read (listed on stderr and in the
    /// summary, and recorded in the file) instead of stopping at the first.
    #[arg(long)]
    pub skip_bad: bool,
}

/// Runs `vpr vocab`.
pub fn run(args: VocabArgs, loader: Loader) -> vpr::Result<()> {
    let (params, vocab, images) = match (&args.images, args.features.as_slice()) {
        (Some(dir), _) => {
            let mut params = args
                .train
                .params(args.detector.as_deref().unwrap_or_default())?;
            let detector = features::detector(&params.detector)?;
            let (images, skipped) = super::map::open_images(dir, loader, args.skip_bad)?;
            params.skipped = skipped;
            let vocab = map::train_vocabulary(&params, detector.as_ref(), images.as_ref())?;
            (params, vocab, images.len())
        }
        (None, files) => {
            let set = FeatureSet::load_all(files)?;
            let detector = super::map::features_detector(&set, args.detector.as_deref())?;
            let mut params = args.train.params(&detector)?;
            params.skipped = set.skipped().to_vec();
            let vocab = map::train_vocabulary_from_features(&params, &set)?;
            (params, vocab, set.len())
        }
    };
    map::save_vocabulary(&args.out, &params, &vocab)?;
    println!(
        "{}: {} words of {} dims from {} images{}",
        args.out.display(),
        vocab.words(),
        vocab.dim(),
        images,
        super::map::skipped_note(&params.skipped)
    );
    Ok(())
}
