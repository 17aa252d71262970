//! Stage tests of FAST and ORB on OpenCV 4.10's own outputs.
//!
//! The references in `fixtures/opencv/{fast,orb}/*.vprf.gz` were made by
//! `tools/opencv_reference.py` with `cv2.setNumThreads(1)` and
//! `cv2.setUseOptimized(False)` on the gray PNGs of `fixtures/images/`.
//! A missing fixture is a failure, never a skip.
//!
//! Exactness: every comparison here is exact, in OpenCV's output order (it
//! comes from libstdc++'s `nth_element`, reproduced in `vpr::features::orb`).
//! The detection parity on every fixture image is `tests/opencv_parity.rs`;
//! this file checks parameter variants and the stages below the detector.

mod common;

use common::parity::first_difference;
use std::path::{Path, PathBuf};
use vpr::features::orb::{Orb, OrbParams, ScoreType};
use vpr::features::{Descriptors, Detector, KeyPoint};
use vpr::image::load_gray;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn image(name: &str) -> vpr::image::GrayImage {
    let p = root().join(format!("fixtures/images/{name}.png"));
    assert!(Path::new(&p).exists(), "missing fixture {}", p.display());
    load_gray(&p).unwrap()
}

fn bytes(d: &Descriptors) -> &[u8] {
    match d {
        Descriptors::Binary { data, .. } => data,
        Descriptors::Float { .. } => panic!("ORB descriptors must be binary"),
    }
}

#[test]
fn orb_parameter_variants_are_identical() {
    let d = OrbParams::default();
    let variants = [
        (
            "wta3",
            OrbParams {
                nfeatures: 100,
                wta_k: 3,
                ..d
            },
        ),
        (
            "wta4",
            OrbParams {
                nfeatures: 100,
                wta_k: 4,
                ..d
            },
        ),
        (
            "fastscore",
            OrbParams {
                nfeatures: 100,
                score_type: ScoreType::Fast,
                ..d
            },
        ),
        (
            "patch21",
            OrbParams {
                nfeatures: 100,
                patch_size: 21,
                edge_threshold: 15,
                ..d
            },
        ),
        (
            "firstlevel2",
            OrbParams {
                nfeatures: 100,
                first_level: 2,
                ..d
            },
        ),
        (
            "levels3sf15",
            OrbParams {
                nfeatures: 100,
                nlevels: 3,
                scale_factor: 1.5,
                fast_threshold: 12,
                ..d
            },
        ),
    ];
    let img = image("box");
    for (name, params) in variants {
        let want = common::reference("primitives", &format!("orb_{name}_box"));
        assert!(
            !want.keypoints.is_empty(),
            "{name}: the reference has keypoints"
        );
        let orb = Orb::new(params).unwrap();
        let got = orb.detect_and_compute(&img).unwrap();
        assert_eq!(
            first_difference(&want, &got),
            None,
            "{name}: detectAndCompute bit for bit"
        );
        let want_descriptors = want.descriptors.as_ref().unwrap();
        // compute() drops keypoints within edgeThreshold of the image border
        // (cvRound of the position), as OpenCV's compute does; with
        // firstLevel > 0 some detected keypoints are that close.
        let edge = params.edge_threshold as f32;
        let inside = |k: &KeyPoint| {
            let (x, y) = (k.x.round_ties_even(), k.y.round_ties_even());
            x >= edge
                && x < img.width() as f32 - edge
                && y >= edge
                && y < img.height() as f32 - edge
        };
        let kept: Vec<usize> = (0..want.keypoints.len())
            .filter(|&i| inside(&want.keypoints[i]))
            .collect();
        let described = orb.compute(&img, &want.keypoints).unwrap();
        assert_eq!(
            described.keypoints.len(),
            kept.len(),
            "{name}: keypoints kept by compute"
        );
        let (gd, wd) = (bytes(&described.descriptors), bytes(want_descriptors));
        let differing = kept
            .iter()
            .enumerate()
            .filter(|&(r, &i)| {
                described.keypoints[r] != want.keypoints[i]
                    || gd[r * 32..r * 32 + 32] != wd[i * 32..i * 32 + 32]
            })
            .count();
        assert_eq!(
            differing, 0,
            "{name}: compute on OpenCV's keypoints, rows differing"
        );
    }
}

#[test]
fn pyramid_sizes_and_budget_match_opencv() {
    let orb = Orb::new(OrbParams::default()).unwrap();
    assert_eq!(orb.level_budget(), vec![109, 90, 75, 63, 52, 44, 36, 31]);
    assert_eq!(
        orb.level_sizes(640, 480),
        vec![
            (640, 480),
            (533, 400),
            (444, 333),
            (370, 278),
            (309, 231),
            (257, 193),
            (214, 161),
            (179, 134)
        ]
    );
}

#[test]
fn linear_exact_resize_matches_opencv() {
    let dir = root().join("fixtures/opencv/primitives");
    let src = load_gray(dir.join("resize_src.png")).expect("missing fixture resize_src.png");
    for (w, h) in [
        (53, 40),
        (37, 28),
        (80, 60),
        (7, 5),
        (1, 1),
        (64, 20),
        (33, 48),
        // Exactly half: OpenCV switches to INTER_AREA.
        (32, 24),
    ] {
        let want =
            load_gray(dir.join(format!("resize_{w}x{h}.png"))).expect("missing resize fixture");
        let got = vpr::image::resize::resize_linear_exact(&src, w, h);
        assert_eq!(got, want, "INTER_LINEAR_EXACT to {w}x{h}");
    }
}

#[test]
fn gaussian_kernels_match_opencv() {
    let p = root().join("fixtures/opencv/primitives/gaussian_kernels.json");
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    for k in doc.as_array().unwrap() {
        let n = k["n"].as_u64().unwrap() as usize;
        let sigma = k["sigma"].as_f64().unwrap();
        let want: Vec<f64> = k["f64_bits"]
            .as_array()
            .unwrap()
            .iter()
            .map(|b| f64::from_bits(u64::from_str_radix(b.as_str().unwrap(), 16).unwrap()))
            .collect();
        let got = vpr::image::kernel::gaussian_kernel_f64(n, sigma).unwrap();
        assert_eq!(got, want, "getGaussianKernel({n}, {sigma}, CV_64F)");
        let got32 = vpr::image::kernel::gaussian_kernel_f32(n, sigma).unwrap();
        let want32: Vec<f32> = want.iter().map(|&v| v as f32).collect();
        assert_eq!(got32, want32, "getGaussianKernel({n}, {sigma}, CV_32F)");
    }
}
