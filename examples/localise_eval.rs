//! Single-image, + verification, + sequence and both side by side on the
//! embedded default dataset, for one detector, under the study's truth and
//! the geometric (footprint) truth:
//! `cargo run --release --example localise_eval -- orb [--half] [--verify K] [--sequence L] [--verify-keypoints N] [--first-confident] [--camera WxH]`.

use vpr::dataset::synthetic::{self, SyntheticParams, FOOTPRINT_OVERLAP};
use vpr::eval::metrics;
use vpr::map::{train_vocabulary, Map, MapParams, DEFAULT_VERIFY_KEYPOINTS};
use vpr::pipeline::{QueryThread, Step};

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
    // `--camera WxH`: frames of another size (e.g. 160x120, small frames).
    let camera_size = args
        .iter()
        .position(|a| a == "--camera")
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.split_once('x'))
        .and_then(|(w, h)| Some([w.parse().ok()?, h.parse().ok()?]));
    let params = SyntheticParams {
        half_size: args.iter().any(|a| a == "--half"),
        camera_size,
        ..SyntheticParams::default()
    };
    let data = synthetic::dataset("synthetic", &params)?;
    let geometric = synthetic::footprint_truths(&params, FOOTPRINT_OVERLAP)?;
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
        "{spec}: {} references, {} keypoints kept each, map {:.1} MB, K = {k}, L = {l}",
        map.len(),
        keypoints,
        map.heap_bytes() as f64 / 1e6
    );
    let mut steps = Step::ladder(k, l);
    for step in &mut steps {
        step.params.first_confident = args.iter().any(|a| a == "--first-confident");
    }
    let thread = QueryThread::new()?;
    println!(
        "pass   step        study R@1 AUC-PR  geometric R@1 AUC-PR  confident precision(study/geom)  median ms"
    );
    for (q, geo) in data.queries.iter().zip(&geometric) {
        let truths = [&q.ground_truth, geo];
        let runs = thread.localise_steps(
            &map,
            detector.as_ref(),
            q.images.as_ref(),
            &truths,
            &steps,
            &q.name,
        )?;
        for run in &runs {
            let (study, geom) = (
                metrics::evaluate(&run.records[0]),
                metrics::evaluate(&run.records[1]),
            );
            let f = |x: Option<f64>| x.map_or("–".to_string(), |v| format!("{v:.3}"));
            let (n, p0) = run.confident_precision(0);
            let (_, p1) = run.confident_precision(1);
            println!(
                "{:<6} {:<10}  {}   {}      {}   {}   {:>3}/{:<3}  {}/{}  {:.1}",
                q.name,
                run.step,
                f(study.recall(1)),
                f(study.auc_pr),
                f(geom.recall(1)),
                f(geom.auc_pr),
                n,
                run.confident.len(),
                f(p0),
                f(p1),
                study.timing.query.median,
            );
        }
    }
    Ok(())
}
