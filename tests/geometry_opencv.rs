//! The geometry solvers against OpenCV 4.10's `findHomography` (RANSAC,
//! threshold 3 px, 2000 iterations, confidence 0.995) and
//! `findFundamentalMat` (FM_RANSAC, 3 px, 0.99, 1000) on the fixtures of
//! `tools/gen_geometry_fixtures.py`.
//!
//! # Tolerance
//! RANSAC is random and OpenCV's sampler is not ours, so the comparison is
//! of inlier sets, not bits. Among the planted inliers (sub-pixel noise),
//! the two sets may differ only in points that are borderline — whose
//! squared error under one of the two models is within a factor of 4 of
//! the threshold's, in [t²/4, 4t²] — or that both models classify alike
//! (OpenCV's mask comes from its RANSAC model, before its refinement), and
//! in at most 10 % of the points. A planted outlier (uniform over the image)
//! may lie within the threshold of one model by chance — for a fundamental
//! matrix, near its epipolar line — so it may differ freely, but we must
//! accept no more of them than OpenCV plus 1 % of the points (at least one). A wrong model
//! would differ in far more.

use vpr::geometry::{Model, Ransac, RansacParams};

struct Case {
    kind: Model,
    src: Vec<[f64; 2]>,
    dst: Vec<[f64; 2]>,
    model: [f64; 9],
    inliers: Vec<usize>,
    planted_outliers: Vec<usize>,
    threshold: f64,
}

fn points(v: &serde_json::Value) -> Vec<[f64; 2]> {
    v.as_array()
        .expect("points")
        .iter()
        .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
        .collect()
}

fn load(name: &str) -> Case {
    let path = format!(
        "{}/fixtures/geometry/{name}.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["opencv"], "4.10.0");
    let model: Vec<f64> = v["model"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    Case {
        kind: match v["kind"].as_str().unwrap() {
            "homography" => Model::Homography,
            _ => Model::Fundamental,
        },
        src: points(&v["src"]),
        dst: points(&v["dst"]),
        model: model.try_into().unwrap(),
        inliers: v["inliers"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_u64().unwrap() as usize)
            .collect(),
        planted_outliers: v["planted_outliers"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_u64().unwrap() as usize)
            .collect(),
        threshold: v["threshold"].as_f64().unwrap(),
    }
}

/// OpenCV's model errors (squared pixels), written out here as the
/// comparison's own reference.
fn error(kind: Model, m: &[f64; 9], s: [f64; 2], d: [f64; 2]) -> f64 {
    match kind {
        Model::Homography => {
            let w = m[6] * s[0] + m[7] * s[1] + m[8];
            let dx = (m[0] * s[0] + m[1] * s[1] + m[2]) / w - d[0];
            let dy = (m[3] * s[0] + m[4] * s[1] + m[5]) / w - d[1];
            dx * dx + dy * dy
        }
        Model::Fundamental => {
            let l2 = [
                m[0] * s[0] + m[1] * s[1] + m[2],
                m[3] * s[0] + m[4] * s[1] + m[5],
                m[6] * s[0] + m[7] * s[1] + m[8],
            ];
            let l1 = [
                m[0] * d[0] + m[3] * d[1] + m[6],
                m[1] * d[0] + m[4] * d[1] + m[7],
                m[2] * d[0] + m[5] * d[1] + m[8],
            ];
            let e2 =
                (d[0] * l2[0] + d[1] * l2[1] + l2[2]).powi(2) / (l2[0].powi(2) + l2[1].powi(2));
            let e1 =
                (s[0] * l1[0] + s[1] * l1[1] + l1[2]).powi(2) / (l1[0].powi(2) + l1[1].powi(2));
            e1.max(e2)
        }
    }
}

fn compare(name: &str) {
    let c = load(name);
    let params = match c.kind {
        Model::Homography => RansacParams::default(),
        Model::Fundamental => RansacParams {
            model: Model::Fundamental,
            confidence: 0.99,
            max_iters: 1000,
            ..RansacParams::default()
        },
    };
    let mut r = Ransac::new(params).unwrap();
    let e = r.estimate(&c.src, &c.dst).unwrap().expect("a model");
    let ours = r.inliers().to_vec();
    assert_eq!(e.inliers, ours.len());
    let t2 = c.threshold * c.threshold;
    let n = c.src.len();
    let planted = |i: &usize| c.planted_outliers.binary_search(i).is_ok();
    let differing: Vec<usize> = (0..n)
        .filter(|i| !planted(i))
        .filter(|i| ours.binary_search(i).is_ok() != c.inliers.binary_search(i).is_ok())
        .collect();
    let accepted_outliers = |set: &[usize]| set.iter().filter(|i| planted(i)).count();
    assert!(
        accepted_outliers(&ours) <= accepted_outliers(&c.inliers) + n.div_ceil(100),
        "{name}: we accept {} planted outliers, OpenCV {}",
        accepted_outliers(&ours),
        accepted_outliers(&c.inliers)
    );
    eprintln!(
        "{name}: {} inliers ours, {} OpenCV's, {} differ",
        ours.len(),
        c.inliers.len(),
        differing.len()
    );
    for &i in &differing {
        let a = error(c.kind, &e.model, c.src[i], c.dst[i]);
        let b = error(c.kind, &c.model, c.src[i], c.dst[i]);
        let borderline = |x: f64| (t2 / 4.0..=4.0 * t2).contains(&x);
        assert!(
            borderline(a) || borderline(b) || (a <= t2) == (b <= t2),
            "{name}: point {i} differs and is not borderline: error {a} (ours), {b} (OpenCV)"
        );
    }
    assert!(
        differing.len() * 10 <= n,
        "{name}: {} of {n} points differ ({} inliers ours, {} OpenCV's)",
        differing.len(),
        ours.len(),
        c.inliers.len()
    );
}

#[test]
fn homographies_agree_with_find_homography() {
    for i in 0..3 {
        compare(&format!("homography_{i}"));
    }
}

#[test]
fn fundamental_matrices_agree_with_find_fundamental_mat() {
    for i in 0..2 {
        compare(&format!("fundamental_{i}"));
    }
}
