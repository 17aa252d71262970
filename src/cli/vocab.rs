//! `vpr vocab`: train a visual dictionary from a folder of images.

use std::path::PathBuf;
use vpr::features;
use vpr::image::Loader;
use vpr::map::{self, MapParams};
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
pub struct VocabArgs {
    /// Detector spec, `NAME[:KEY=VALUE,…]` (e.g. `orb` or `orb:nfeatures=1000`).
    #[arg(long, short)]
    pub detector: String,
    /// Folder of training images (png, jpg; not recursive).
    #[arg(long)]
    pub images: PathBuf,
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
    let mut params = args.train.params(&args.detector)?;
    let detector = features::detector(&params.detector)?;
    let (images, skipped) = super::map::open_images(&args.images, loader, args.skip_bad)?;
    params.skipped = skipped;
    let vocab = map::train_vocabulary(&params, detector.as_ref(), images.as_ref())?;
    map::save_vocabulary(&args.out, &params, &vocab)?;
    println!(
        "{}: {} words of {} dims from {} images{}",
        args.out.display(),
        vocab.words(),
        vocab.dim(),
        images.len(),
        super::map::skipped_note(&params.skipped)
    );
    Ok(())
}
