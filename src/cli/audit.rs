//! `vpr audit`: run a detector on an image and compare it with an OpenCV reference.
//!
//! A measuring tool: it exits with status 0 whatever the agreement, and only
//! fails when it cannot run (unreadable image or reference, unknown detector).
//! The parity tests hold the thresholds.

use std::path::PathBuf;
use vpr::features::json::FeatureFile;
use vpr::image::Loader;
use vpr::parity::{compare, compare_options, CompareOptions, ParityReport};

/// Arguments of `vpr audit`.
#[derive(clap::Args, Debug)]
pub struct AuditArgs {
    /// The image the reference was computed on.
    pub image: PathBuf,
    /// Detector spec, `NAME[:KEY=VALUE,…]`, with the parameters the reference was made with.
    #[arg(long, short)]
    pub detector: String,
    /// OpenCV's output as feature JSON (`.json` or `.json.gz`), e.g. from tools/opencv_reference.py.
    #[arg(long)]
    pub reference: PathBuf,
    /// Pairing radius in pixels.
    #[arg(long, default_value_t = 0.5)]
    pub radius: f32,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `vpr audit`.
pub fn run(args: AuditArgs, loader: Loader) -> vpr::Result<()> {
    let spec = vpr::features::DetectorSpec::parse(&args.detector)?;
    let detector = spec.build()?;
    let reference = FeatureFile::read(&args.reference)?;
    let img = loader.load(&args.image)?;
    if (reference.width, reference.height) != (img.width(), img.height()) {
        return Err(vpr::Error::format(
            &args.reference,
            format!(
                "reference is for a {}x{} image, {} is {}x{}",
                reference.width,
                reference.height,
                args.image.display(),
                img.width(),
                img.height()
            ),
        ));
    }
    let ours = FeatureFile::extract(detector.as_ref(), &img)?;
    let options = CompareOptions {
        radius: args.radius,
        ..compare_options(spec.name())?
    };
    let report = compare(&reference, &ours, &options);
    if args.json {
        let out = serde_json::json!({
            "image": args.image.display().to_string(),
            "detector": ours.detector,
            "reference": args.reference.display().to_string(),
            "radius": args.radius,
            "report": report,
        });
        println!("{out}");
    } else {
        println!(
            "{} vs {} ({}; radius {} px)",
            args.image.display(),
            args.reference.display(),
            ours.detector,
            args.radius
        );
        println!("{}", ParityReport::header());
        println!("{}", report.row());
    }
    Ok(())
}
