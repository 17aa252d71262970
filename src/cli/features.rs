//! `vpr features`: detect and describe one image, optionally as feature
//! JSON; or many (a folder or a bag topic, or one share of it) into a
//! binary feature file for `vpr vocab --features` and `vpr map --features`.

use std::path::{Path, PathBuf};
use vpr::bag::{BagSource, FrameOptions};
use vpr::dataset::{FolderSource, ImageSource, MemorySource};
use vpr::error::Error;
use vpr::features::json::FeatureFile;
use vpr::image::Loader;
use vpr::map::FeatureSet;
use vpr::source::Shard;

/// Arguments of `vpr features`.
#[derive(clap::Args, Debug)]
#[command(group(clap::ArgGroup::new("input").required(true).args(["image", "images", "bag"])))]
pub struct FeaturesArgs {
    /// The image (PNG or JPEG; converted to gray as OpenCV's IMREAD_GRAYSCALE).
    pub image: Option<PathBuf>,
    /// A folder of images (in file-name order), for --out.
    #[arg(long, requires = "out", conflicts_with_all = ["json", "draw", "mask"])]
    pub images: Option<PathBuf>,
    /// A ROS bag (with --topic), its frames in order, for --out.
    #[arg(long, requires_all = ["out", "topic"], conflicts_with_all = ["json", "draw", "mask"])]
    pub bag: Option<PathBuf>,
    /// Image topic of the bag.
    #[arg(long)]
    pub topic: Option<String>,
    /// Write the features of every image to this binary feature file
    /// (conventionally `.vprfeat`; see docs/formats.md).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Extract only share I of N of the folder or bag (0 ≤ I < N): images
    /// ⌊I·n/N⌋ … ⌊(I+1)·n/N⌋ − 1, for worker I of a job array.
    #[arg(long, value_name = "I/N", requires = "out", conflicts_with = "image")]
    pub shard: Option<String>,
    /// Detector spec, `NAME[:KEY=VALUE,…]` (e.g. `orb:nfeatures=1000`; `fast` gives keypoints only).
    #[arg(long, short)]
    pub detector: String,
    /// Write feature JSON here (`-` for stdout; a `.gz` name is gzip-compressed).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Draw the keypoints on the image into this PNG: a circle of each
    /// keypoint's size and a tick for its orientation.
    #[arg(long, value_name = "OUT.png")]
    pub draw: Option<PathBuf>,
    /// Detection mask, an image of the input's size read as gray: keypoints
    /// are found only where it is nonzero, with OpenCV's semantics for each
    /// detector (the `mask` of `detect` / `detectAndCompute`).
    #[arg(long, value_name = "FILE")]
    pub mask: Option<PathBuf>,
    /// An unreadable image is skipped, as in a batch of `vpr map
    /// --skip-bad`: reported on stderr and in the summary, nothing written,
    /// exit status 0.
    #[arg(long)]
    pub skip_bad: bool,
}

/// Runs `vpr features`.
pub fn run(args: FeaturesArgs, loader: Loader) -> vpr::Result<()> {
    if let Some(out) = &args.out {
        return write_set(&args, out, loader);
    }
    let Some(image) = &args.image else {
        return Err(Error::invalid(
            "give an image, or --out with --images or --bag",
        ));
    };
    let detector = vpr::features::detector(&args.detector)?;
    let json_to_stdout = args.json.as_ref().is_some_and(|p| p.as_os_str() == "-");
    let img = match loader.load(image) {
        Ok(img) => img,
        Err(e) if args.skip_bad => {
            eprintln!("vpr: skipped {}: {e}", image.display());
            if !json_to_stdout {
                println!("{}: skipped 1 unreadable", image.display());
            }
            return Ok(());
        }
        Err(e) => return Err(e),
    };
    let mask = args.mask.as_ref().map(|m| loader.load(m)).transpose()?;
    let start = std::time::Instant::now();
    let file = FeatureFile::extract_masked(detector.as_ref(), &img, mask.as_ref())?;
    let ms = start.elapsed().as_secs_f64() * 1e3;
    if let Some(out) = &args.draw {
        use vpr::eval::{chart::detector_colour, draw};
        let colour = draw::hex_colour(detector_colour(detector.name()));
        let png = draw::png(&draw::keypoints(&img, &file.keypoints, colour))?;
        vpr::util::write_atomic(out, &png)?;
    }
    match &args.json {
        Some(p) if p.as_os_str() == "-" => println!("{}", file.to_json()),
        Some(p) => file.write(p)?,
        None => {}
    }
    if !json_to_stdout {
        println!(
            "{}: {} {}x{}: {} keypoints, {:.2} ms",
            image.display(),
            file.detector,
            img.width(),
            img.height(),
            file.keypoints.len(),
            ms
        );
    }
    Ok(())
}

/// `vpr features --out`: the features of an image, a folder or a bag topic
/// (or one share of it) into a feature file.
fn write_set(args: &FeaturesArgs, out: &Path, loader: Loader) -> vpr::Result<()> {
    let detector = vpr::features::detector(&args.detector)?;
    let shard = args.shard.as_deref().map(Shard::parse).transpose()?;
    let (source, what): (Box<dyn ImageSource + Send>, String) =
        match (&args.image, &args.images, &args.bag) {
            (Some(path), _, _) => {
                let name = path.file_name().map_or_else(
                    || path.display().to_string(),
                    |n| n.to_string_lossy().into_owned(),
                );
                let images = vec![(name, loader.load(path)?)];
                (
                    Box::new(MemorySource { images }),
                    path.display().to_string(),
                )
            }
            (None, Some(dir), _) => (
                Box::new(FolderSource::open(dir)?.with_loader(loader)),
                dir.display().to_string(),
            ),
            (None, None, Some(bag)) => {
                let topic = args.topic.as_deref().unwrap_or_default();
                let frames = FrameOptions {
                    loader,
                    ..FrameOptions::default()
                };
                let source = BagSource::open(bag, topic, &frames)?;
                for w in source.warnings() {
                    eprintln!("vpr: warning: {w}");
                }
                (Box::new(source), format!("{} {topic}", bag.display()))
            }
            (None, None, None) => return Err(Error::invalid("give --images or --bag")),
        };
    let total = source.len();
    let (images, skipped) = super::map::share(source, &what, shard, args.skip_bad)?;
    let start = std::time::Instant::now();
    let set = FeatureSet::extract(detector.as_ref(), images.as_ref())?.of_shard(
        shard.unwrap_or(Shard::WHOLE),
        total,
        skipped,
    )?;
    let s = start.elapsed().as_secs_f64();
    set.save(out)?;
    let keypoints: usize = (0..set.len())
        .map(|i| set.features(i).keypoints.len())
        .sum();
    println!(
        "{}: {} images{} of {what}, {keypoints} keypoints, {}, {s:.1} s{}",
        out.display(),
        set.len(),
        shard.map_or(String::new(), |s| format!(
            " (shard {s}: {:?} of {total})",
            s.range(total)
        )),
        set.detector(),
        super::map::skipped_note(set.skipped())
    );
    Ok(())
}
