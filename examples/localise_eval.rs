//! Single-image, + verification and + sequence side by side on the
//! embedded default dataset, for one detector:
//! `cargo run --release --example localise_eval -- orb [--half] [--verify K] [--sequence L]`.

use vpr::dataset::synthetic::{self, SyntheticParams};
use vpr::localise::{evaluate, LocaliserParams};
use vpr::map::{train_vocabulary, Map, MapParams, DEFAULT_VERIFY_KEYPOINTS};

fn main() -> vpr::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let spec = args.first().map_or("orb", String::as_str);
    let flag = |name: &str, default: usize| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .and_then(|v| v.parse().ok())
            .unwrap_or(default)
    };
    let (k, l) = (flag("--verify", 5), flag("--sequence", 5));
    let keypoints = flag("--verify-keypoints", DEFAULT_VERIFY_KEYPOINTS);
    let params = SyntheticParams {
        half_size: args.iter().any(|a| a == "--half"),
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
        keypoints,
    )?;
    println!(
        "{spec}: {} references, {} keypoints kept each, map {:.1} MB",
        map.len(),
        keypoints,
        map.heap_bytes() as f64 / 1e6
    );
    let settings = [
        ("single", LocaliserParams::default()),
        (
            "+verify",
            LocaliserParams {
                verify: k,
                ..Default::default()
            },
        ),
        (
            "+sequence",
            LocaliserParams {
                sequence: l,
                ..Default::default()
            },
        ),
        (
            "+both",
            LocaliserParams {
                verify: k,
                sequence: l,
                ..Default::default()
            },
        ),
    ];
    println!("pass   setting     R@1    AUC-PR  confident  precision  median ms");
    for q in &data.queries {
        for (name, p) in settings {
            let s = evaluate(map.clone(), p, q.images.as_ref(), &q.ground_truth)?;
            println!(
                "{:<6} {name:<10} {:.3}  {:.3}   {:>4}/{:<4}  {:.3}      {:.1}",
                q.name,
                s.recall_at_1,
                s.auc_pr,
                s.confident,
                s.queries,
                s.confident_precision,
                s.median_ms
            );
        }
    }
    Ok(())
}
