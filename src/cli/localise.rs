//! `vpr localise`: localise a stream of frames (a folder or a ROS bag topic)
//! against a map, one JSON line per frame, and a latency summary.

use serde_json::json;
use std::io::Write;
use std::path::PathBuf;
use vpr::bag::{BagSource, FrameOptions};
use vpr::dataset::{FolderSource, ImageSource};
use vpr::error::Error;
use vpr::geometry::{Model, RansacParams};
use vpr::image::Loader;
use vpr::localise::{Fix, Localiser, LocaliserParams};
use vpr::map::Map;

/// Arguments of `vpr localise`.
#[derive(clap::Args, Debug)]
#[command(group(clap::ArgGroup::new("stream").required(true).args(["images", "bag"])))]
pub struct LocaliseArgs {
    /// Map file (from `vpr map`; with --verify, built with --verify-keypoints).
    pub map: PathBuf,
    /// Folder of frames, in file-name order.
    #[arg(long)]
    pub images: Option<PathBuf>,
    /// ROS bag holding the frames.
    #[arg(long, requires = "topic")]
    pub bag: Option<PathBuf>,
    /// Image topic of the bag.
    #[arg(long)]
    pub topic: Option<String>,
    /// Localise every N-th frame only.
    #[arg(long, default_value_t = 1)]
    pub every: usize,
    /// Verify the first K candidates geometrically (0 = off).
    #[arg(long, default_value_t = 0)]
    pub verify: usize,
    /// Sequence matching over the last L frames (0 = off).
    #[arg(long, default_value_t = 0)]
    pub sequence: usize,
    /// Candidates kept from the VLAD search per frame.
    #[arg(long, default_value_t = 20)]
    pub candidates: usize,
    /// Verification model: `homography` (planar or downward views) or
    /// `fundamental` (general 3-D scenes).
    #[arg(long, default_value = "homography")]
    pub model: String,
    /// Confidence at and above which a fix is confident.
    #[arg(long, default_value_t = 0.99)]
    pub min_confidence: f64,
    /// Take the first verified candidate that is confident (and stop
    /// verifying) instead of the one with the most inliers.
    #[arg(long)]
    pub first_confident: bool,
    /// Write one JSON line per frame to this file, or `-` for standard
    /// output (the summary then goes to standard error).
    #[arg(long)]
    pub jsonl: Option<String>,
}

/// `q`-quantile (nearest rank) of `v`, sorted in place.
fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let rank = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[rank - 1]
}

fn fix_json(fix: &Fix, map: &Map) -> serde_json::Value {
    let t = &fix.timing;
    json!({
        "place": fix.place,
        "reference": fix.place.map(|p| map.names()[p].clone()),
        "distance": fix.place.map(|_| fix.distance),
        "inliers": fix.inliers,
        "confidence": fix.confidence,
        "confident": fix.confident,
        "sequence_score": fix.sequence_score,
        "keypoints": fix.keypoints,
        "timing_ms": {
            "extract": t.extract_ms,
            "vlad": t.vlad_ms,
            "search": t.search_ms,
            "verify": t.verify_ms,
            "sequence": t.sequence_ms,
            "total": t.total_ms(),
        },
    })
}

/// Runs `vpr localise`.
pub fn run(args: LocaliseArgs, loader: Loader) -> vpr::Result<()> {
    if args.every == 0 {
        return Err(Error::invalid("--every must be ≥ 1"));
    }
    let model = match args.model.as_str() {
        "homography" => Model::Homography,
        "fundamental" => Model::Fundamental,
        m => {
            return Err(Error::invalid(format!(
                "--model `{m}`: use `homography` or `fundamental`"
            )))
        }
    };
    let map = Map::load(&args.map)?;
    let params = LocaliserParams {
        candidates: args.candidates,
        verify: args.verify,
        sequence: args.sequence,
        ransac: RansacParams {
            model,
            ..RansacParams::default()
        },
        min_confidence: args.min_confidence,
        first_confident: args.first_confident,
        ..LocaliserParams::default()
    };
    let mut localiser =
        Localiser::new(map, params).map_err(|e| e.context(args.map.display().to_string()))?;
    let folder = args
        .images
        .as_ref()
        .map(|d| FolderSource::open(d).map(|f| f.with_loader(loader)))
        .transpose()?;
    let bag_source = match (&folder, &args.bag) {
        (None, Some(path)) => {
            let topic = args.topic.as_deref().unwrap_or_default();
            let frames = FrameOptions {
                every: args.every,
                loader,
                ..FrameOptions::default()
            };
            let bag = BagSource::open(path, topic, &frames)?;
            for w in bag.warnings() {
                eprintln!("vpr: warning: {w}");
            }
            Some(bag)
        }
        _ => None,
    };
    let source: &dyn ImageSource = match (&folder, &bag_source) {
        (Some(f), _) => f,
        (None, Some(b)) => b,
        (None, None) => return Err(Error::invalid("give --images or --bag")),
    };
    let mut out: Box<dyn Write> = match args.jsonl.as_deref() {
        None => Box::new(std::io::sink()),
        Some("-") => Box::new(std::io::stdout().lock()),
        Some(p) => Box::new(std::io::BufWriter::new(
            std::fs::File::create(p).map_err(|e| Error::io(p, e))?,
        )),
    };
    let to_stdout = args.jsonl.as_deref() == Some("-");
    // A bag source already keeps every N-th frame.
    let step = if bag_source.is_some() { 1 } else { args.every };
    let mut stages: [Vec<f64>; 6] = Default::default();
    let (mut good, mut bad, mut confident) = (0usize, 0usize, 0usize);
    let mut size: Option<(usize, usize)> = None;
    for (frame, i) in (0..source.len()).step_by(step).enumerate() {
        let mut line = json!({ "frame": frame, "name": source.name(i) });
        if let Some(b) = &bag_source {
            line["stamp_ns"] = json!(b.time_ns(i));
        }
        let result = source.load(i).and_then(|image| {
            let dims = (image.width(), image.height());
            match size {
                Some(s) if s != dims => Err(Error::invalid(format!(
                    "frame of {}×{}, the stream's frames are {}×{}",
                    dims.0, dims.1, s.0, s.1
                ))),
                _ => {
                    size = Some(dims);
                    localiser.push(&image)
                }
            }
        });
        match result {
            Ok(fix) => {
                good += 1;
                confident += usize::from(fix.confident);
                let t = &fix.timing;
                for (v, x) in stages.iter_mut().zip([
                    t.extract_ms,
                    t.vlad_ms,
                    t.search_ms,
                    t.verify_ms,
                    t.sequence_ms,
                    t.total_ms(),
                ]) {
                    v.push(x);
                }
                if let (Some(o), serde_json::Value::Object(f)) =
                    (line.as_object_mut(), fix_json(&fix, localiser.map()))
                {
                    o.extend(f);
                }
            }
            Err(e) => {
                bad += 1;
                line["error"] = json!(e.to_string());
            }
        }
        writeln!(out, "{line}").map_err(|e| Error::io(args.jsonl.as_deref().unwrap_or("-"), e))?;
    }
    out.flush()
        .map_err(|e| Error::io(args.jsonl.as_deref().unwrap_or("-"), e))?;
    let mut summary = format!(
        "{good} frames localised, {bad} bad frames skipped, {confident} confident\n\
         stage      median ms   p99 ms\n"
    );
    for (name, v) in ["extract", "vlad", "search", "verify", "sequence", "total"]
        .iter()
        .zip(stages.iter_mut())
    {
        let (m, p) = (quantile(v, 0.5), quantile(v, 0.99));
        summary.push_str(&format!("{name:<10} {m:>9.3} {p:>8.3}\n"));
    }
    if to_stdout {
        eprint!("{summary}");
    } else {
        print!("{summary}");
    }
    Ok(())
}
