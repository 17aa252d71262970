//! Per-stage times of SIFT or ORB (the `profile` feature's
//! `profile_stages`), for `tools/bench_stages.py`.
//!
//! `cargo run --release --features profile --example stages -- sift|orb REPEAT THREADS IMAGE...`
//! prints one JSON line per image: `{"path", "keypoints", "stages": [[name, ms], …]}`,
//! the minimum over REPEAT runs (after one warm-up run) of each stage (the
//! figure least disturbed by other load), in a rayon pool of THREADS threads.

use vpr::features::orb::{Orb, OrbParams};
use vpr::features::sift::Sift;
use vpr::features::Detector;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 4 {
        return Err("usage: stages sift|orb REPEAT THREADS IMAGE...".into());
    }
    let repeat: usize = args[1].parse()?;
    let threads: usize = args[2].parse()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let (sift, orb) = (Sift::default(), Orb::new(OrbParams::default())?);
    for path in &args[3..] {
        let img = vpr::image::load_gray(path)?;
        let run = || match args[0].as_str() {
            "sift" => sift.profile_stages(&img),
            _ => orb.profile_stages(&img),
        };
        let keypoints = match args[0].as_str() {
            "sift" => sift.detect(&img)?.len(),
            "orb" => orb.detect(&img)?.len(),
            other => return Err(format!("unknown detector {other}").into()),
        };
        pool.install(run)?;
        let runs: Vec<Vec<(&str, f64)>> = (0..repeat.max(1))
            .map(|_| pool.install(run))
            .collect::<Result<_, _>>()?;
        let stages: Vec<(String, f64)> = (0..runs[0].len())
            .map(|i| {
                let min = runs.iter().map(|r| r[i].1).fold(f64::INFINITY, f64::min);
                (runs[0][i].0.to_string(), min)
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({"path": path, "keypoints": keypoints, "stages": stages})
        );
    }
    Ok(())
}
