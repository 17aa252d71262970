//! `vpr features`: detect and describe one image, optionally as feature JSON.

use std::path::PathBuf;
use vpr::features::json::FeatureFile;
use vpr::image::Loader;

/// Arguments of `vpr features`.
#[derive(clap::Args, Debug)]
pub struct FeaturesArgs {
    /// The image (PNG or JPEG; converted to gray as OpenCV's IMREAD_GRAYSCALE).
    pub image: PathBuf,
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
    let detector = vpr::features::detector(&args.detector)?;
    let json_to_stdout = args.json.as_ref().is_some_and(|p| p.as_os_str() == "-");
    let img = match loader.load(&args.image) {
        Ok(img) => img,
        Err(e) if args.skip_bad => {
            eprintln!("vpr: skipped {}: {e}", args.image.display());
            if !json_to_stdout {
                println!("{}: skipped 1 unreadable", args.image.display());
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
            args.image.display(),
            file.detector,
            img.width(),
            img.height(),
            file.keypoints.len(),
            ms
        );
    }
    Ok(())
}
