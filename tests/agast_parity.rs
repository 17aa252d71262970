//! AGAST parity with OpenCV 4.10's `cv2.AgastFeatureDetector_create()`.
//!
//! References: `fixtures/opencv/agast/<image>.json.gz` (defaults: threshold
//! 10, suppression on, OAST-9/16) for every fixture image, and
//! `fixtures/opencv/params/agast_*/graf1.json.gz` for the other masks, no
//! suppression and other thresholds, all written by
//! `tools/opencv_reference.py`. A missing reference is a failure.
//!
//! # Thresholds and why
//! AGAST is integer arithmetic throughout, so the target is exact: the same
//! keypoints in the same order (OpenCV's raster order), every field equal.
//! Keypoints are compared by index.

mod common;

use std::io::Write;
use std::path::PathBuf;
use vpr::features::agast::{detect_agast, AgastParams, AgastType};
use vpr::features::json::FeatureFile;
use vpr::features::KeyPoint;
use vpr::image::load_gray;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures")
}

fn images() -> Vec<&'static str> {
    let reduced = std::env::var("VPR_REDUCED").is_ok_and(|v| v == "1");
    if reduced {
        vec!["aero1", "box", "blank", "tiny24", "noise"]
    } else {
        common::FIXTURE_IMAGES.to_vec()
    }
}

/// The index of the first keypoint that differs in any field, if any.
fn first_difference(ours: &[KeyPoint], theirs: &[KeyPoint]) -> Option<usize> {
    (0..ours.len().max(theirs.len())).find(|&i| ours.get(i) != theirs.get(i))
}

fn check(spec_dir: &str, image: &str, params: &AgastParams, table: &mut String) -> Option<String> {
    let img = load_gray(root().join("images").join(format!("{image}.png")))
        .unwrap_or_else(|e| panic!("fixture missing: {e}"));
    let reference = FeatureFile::read(root().join(spec_dir).join(format!("{image}.json.gz")))
        .unwrap_or_else(|e| panic!("reference missing (run tools/opencv_reference.py): {e}"));
    let theirs = &reference.features.keypoints;
    let ours = detect_agast(&img, params).expect("valid parameters");
    let diff = first_difference(&ours, theirs);
    table.push_str(&format!(
        "{spec_dir:<58} {image:<13} {:>7} {:>7} {}\n",
        theirs.len(),
        ours.len(),
        if diff.is_none() { "identical" } else { "DIFFERENT" }
    ));
    diff.map(|i| {
        format!(
            "{spec_dir}/{image}: keypoint {i} differs: ours {:?}, OpenCV {:?}",
            ours.get(i),
            theirs.get(i)
        )
    })
}

#[test]
fn agast_matches_opencv_exactly() {
    let mut table = format!(
        "\nAGAST parity (by index, every field)\n{:<58} {:<13} {:>7} {:>7}\n",
        "reference", "image", "opencv", "ours"
    );
    let mut failures = Vec::new();
    for image in images() {
        failures.extend(check(
            "opencv/agast",
            image,
            &AgastParams::default(),
            &mut table,
        ));
    }
    let variants = [
        (
            "opencv/params/agast_threshold-30",
            AgastParams {
                threshold: 30,
                ..AgastParams::default()
            },
        ),
        (
            "opencv/params/agast_nonmax_suppression-false",
            AgastParams {
                nonmax_suppression: false,
                ..AgastParams::default()
            },
        ),
        (
            "opencv/params/agast_type-agast_5_8",
            AgastParams {
                kind: AgastType::Agast5_8,
                ..AgastParams::default()
            },
        ),
        (
            "opencv/params/agast_type-agast_7_12d",
            AgastParams {
                kind: AgastType::Agast7_12d,
                ..AgastParams::default()
            },
        ),
        (
            "opencv/params/agast_type-agast_7_12s",
            AgastParams {
                kind: AgastType::Agast7_12s,
                ..AgastParams::default()
            },
        ),
        (
            "opencv/params/agast_type-agast_5_8_nonmax_suppression-false_threshold-5",
            AgastParams {
                threshold: 5,
                nonmax_suppression: false,
                kind: AgastType::Agast5_8,
            },
        ),
    ];
    for (dir, params) in &variants {
        failures.extend(check(dir, "graf1", params, &mut table));
    }
    let _ = std::io::stderr().write_all(table.as_bytes());
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
