//! `vpr bench`: times feature extraction per image.
//!
//! Every image is decoded once, outside the timing. Each is then extracted
//! once untimed (warm-up) and `--repeat` times timed, one after another;
//! the median wall time is reported. The global `--threads` sets the rayon
//! pool the detector runs in. A final batch measurement extracts all images
//! in parallel across the pool (`--repeat` times, median), which is what the
//! `--threads 2` speed-up is measured with.
//!
//! `--json` prints
//! `{"detector", "threads", "batch_ms", "images": [{"path", "width", "height",
//! "keypoints", "median_ms", "min_ms"}]}` (the minimum is the figure least
//! disturbed by other load on the machine).

use rayon::prelude::*;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;
use vpr::error::{Error, Result};
use vpr::features::json::FeatureFile;
use vpr::image::Loader;

/// Arguments of `vpr bench`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Detector spec, `NAME[:KEY=VALUE,…]` (e.g. `orb` or `sift:nfeatures=500`).
    #[arg(long, short)]
    pub detector: String,
    /// Timed extractions per image; the median is reported (≥ 1).
    #[arg(long, default_value_t = 10)]
    pub repeat: usize,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Images to time.
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
}

#[derive(Serialize)]
struct ImageTiming {
    path: String,
    width: usize,
    height: usize,
    keypoints: usize,
    median_ms: f64,
    min_ms: f64,
}

#[derive(Serialize)]
struct Report {
    detector: String,
    threads: usize,
    batch_ms: f64,
    images: Vec<ImageTiming>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Runs `vpr bench`.
pub fn run(args: BenchArgs, loader: Loader) -> Result<()> {
    if args.repeat == 0 {
        return Err(Error::invalid("--repeat must be at least 1"));
    }
    let detector = vpr::features::detector(&args.detector)?;
    let extract = |img| FeatureFile::extract(detector.as_ref(), img).map(|f| f.keypoints.len());
    let images = args
        .images
        .iter()
        .map(|p| loader.load(p).map(|img| (p, img)))
        .collect::<Result<Vec<_>>>()?;
    let mut timings = Vec::with_capacity(images.len());
    for (path, img) in &images {
        let keypoints = extract(img)?;
        let mut times = Vec::with_capacity(args.repeat);
        for _ in 0..args.repeat {
            let t = Instant::now();
            let f = extract(img)?;
            times.push(t.elapsed().as_secs_f64() * 1e3);
            std::hint::black_box(f);
        }
        timings.push(ImageTiming {
            path: path.display().to_string(),
            width: img.width(),
            height: img.height(),
            keypoints,
            min_ms: times.iter().copied().fold(f64::INFINITY, f64::min),
            median_ms: median(times),
        });
    }
    let mut batch = Vec::with_capacity(args.repeat);
    for _ in 0..args.repeat {
        let t = Instant::now();
        images
            .par_iter()
            .map(|(_, img)| extract(img))
            .collect::<Result<Vec<_>>>()?;
        batch.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let report = Report {
        detector: detector.spec(),
        threads: rayon::current_num_threads(),
        batch_ms: median(batch),
        images: timings,
    };
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&report).map_err(|e| Error::caused("JSON output", e))?
        );
    } else {
        println!(
            "detector {} · threads {} · median of {} runs",
            report.detector, report.threads, args.repeat
        );
        println!("{:>10} {:>10} {:>10}  image", "size", "keypoints", "ms");
        for t in &report.images {
            println!(
                "{:>10} {:>10} {:>10.3}  {}",
                format!("{}x{}", t.width, t.height),
                t.keypoints,
                t.median_ms,
                t.path
            );
        }
        println!(
            "batch of {} images: {:.3} ms",
            report.images.len(),
            report.batch_ms
        );
    }
    Ok(())
}
