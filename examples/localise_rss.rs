//! Steady-state resident memory of the localiser over a long stream:
//! `cargo run --release --example localise_rss -- [DETECTOR] [--frames N] [--half] [--verify K] [--sequence L]`.
//!
//! Builds a verified map of the embedded default's 100 reference frames,
//! renders its 15° pass once, then pushes N frames (default 10,000), the
//! pass played forwards and backwards over and over (a drone flying the
//! route to and fro), with verification and sequence matching on. It reads
//! the process's resident set (`VmRSS`, /proc/self/status) after a warm-up
//! of one pass (100 frames) and at the end, and prints the growth. Linux
//! only (elsewhere the figures are missing).

use vpr::dataset::synthetic::{self, SyntheticParams};
use vpr::localise::{Localiser, LocaliserParams};
use vpr::map::{train_vocabulary, Map, MapParams, DEFAULT_VERIFY_KEYPOINTS};
use vpr::pipeline::flight::proc_status_bytes;

fn main() -> vpr::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let spec = args
        .first()
        .filter(|a| !a.starts_with("--"))
        .map_or("orb", String::as_str);
    let flag = |name: &str, default: usize| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .and_then(|v| v.parse().ok())
            .unwrap_or(default)
    };
    let (frames, k, l) = (
        flag("--frames", 10_000),
        flag("--verify", 5),
        flag("--sequence", 10),
    );
    let params = SyntheticParams {
        half_size: args.iter().any(|a| a == "--half"),
        query_angles_deg: vec![15.0],
        ..SyntheticParams::default()
    };
    let data = synthetic::dataset("synthetic", &params)?;
    let detector = vpr::features::detector(spec)?;
    let mp = MapParams::for_detector(&detector.spec())?;
    let vocab = train_vocabulary(&mp, detector.as_ref(), data.training.as_ref())?;
    let map = Map::build_verified(
        &mp,
        vocab,
        detector.as_ref(),
        data.reference.as_ref(),
        DEFAULT_VERIFY_KEYPOINTS,
    )?;
    let pass = &data.queries[0].images;
    let images = (0..pass.len())
        .map(|i| pass.load(i))
        .collect::<vpr::Result<Vec<_>>>()?;
    let mut localiser = Localiser::new(
        map,
        LocaliserParams {
            verify: k,
            sequence: l,
            ..LocaliserParams::default()
        },
    )?;
    let n = images.len();
    let frame = |i: usize| {
        let (lap, j) = (i / n, i % n);
        &images[if lap % 2 == 0 { j } else { n - 1 - j }]
    };
    let warm = n.min(frames);
    let mut confident = 0usize;
    for i in 0..warm {
        confident += usize::from(localiser.push(frame(i))?.confident);
    }
    let before = proc_status_bytes("VmRSS");
    for i in warm..frames {
        confident += usize::from(localiser.push(frame(i))?.confident);
    }
    let after = proc_status_bytes("VmRSS");
    let mb = |b: Option<u64>| b.map_or("–".to_string(), |b| format!("{:.2}", b as f64 / 1e6));
    println!(
        "{spec}: {frames} frames (K = {k}, L = {l}), {confident} confident; \
         RSS after {warm} frames {} MB, after {frames} {} MB, growth {} MB; \
         localiser state {} bytes",
        mb(before),
        mb(after),
        match (before, after) {
            (Some(b), Some(a)) => format!("{:.3}", (a as f64 - b as f64) / 1e6),
            _ => "–".to_string(),
        },
        localiser.state_bytes()
    );
    Ok(())
}
