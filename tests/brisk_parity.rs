//! BRISK parity with OpenCV 4.10's `cv2.BRISK_create()`, exact.
//!
//! References, all written by `tools/opencv_reference.py` on OpenCV's
//! portable path (OpenCV's optimised path gives the same BRISK output):
//! - `fixtures/opencv/brisk/<image>.json.gz`: `detectAndCompute` with the
//!   defaults, on every fixture image (edge cases included);
//! - `fixtures/opencv/compute/brisk/<image>.json.gz`: `compute` on the
//!   keypoints of the default reference;
//! - `fixtures/opencv/params/brisk_*/graf1.json.gz`: non-default `thresh`
//!   (10, 60), `octaves` (0, 1, 5) and `pattern_scale` (0.7, 1.5).
//!
//! A missing reference is a failure.
//!
//! # Thresholds and why
//! BRISK is integer and fixed-point arithmetic with a few float expressions
//! that are reproduced operation for operation, so the target is exact:
//! the same number of keypoints, in OpenCV's order, every field bit-equal
//! (compared by index), and every descriptor byte equal. The per-image
//! table is written straight to stderr so that it shows in every CI log.

mod common;

use std::io::Write;
use std::path::PathBuf;
use vpr::features::brisk::{Brisk, BriskParams};
use vpr::features::json::FeatureFile;
use vpr::features::{Descriptors, Features};
use vpr::image::{load_gray, GrayImage};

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

fn image(name: &str) -> GrayImage {
    load_gray(root().join("images").join(format!("{name}.png")))
        .unwrap_or_else(|e| panic!("fixture missing: {e}"))
}

fn reference(dir: &str, name: &str) -> Features {
    FeatureFile::read(root().join(dir).join(format!("{name}.json.gz")))
        .unwrap_or_else(|e| panic!("reference missing (run tools/opencv_reference.py): {e}"))
        .features
}

fn bytes(d: &Descriptors) -> (usize, &[u8]) {
    match d {
        Descriptors::Binary { cols, data } => (*cols, data),
        Descriptors::Float { .. } => panic!("BRISK descriptors are binary"),
    }
}

/// Compares by index; appends a table row and returns the failures.
fn compare(label: &str, ours: &Features, theirs: &Features, table: &mut String) -> Vec<String> {
    let mut failures = Vec::new();
    let (ko, kt) = (&ours.keypoints, &theirs.keypoints);
    let same_kps = (0..ko.len().min(kt.len()))
        .filter(|&i| ko[i] == kt[i])
        .count();
    if ko.len() != kt.len() || same_kps != kt.len() {
        let first = (0..ko.len().max(kt.len())).find(|&i| ko.get(i) != kt.get(i));
        failures.push(format!(
            "{label}: {} keypoints vs OpenCV's {}, {same_kps} equal; first difference at {first:?}: ours {:?}, OpenCV {:?}",
            ko.len(),
            kt.len(),
            first.and_then(|i| ko.get(i)),
            first.and_then(|i| kt.get(i)),
        ));
    }
    let (co, dour) = bytes(&ours.descriptors);
    let (ct, dt) = bytes(&theirs.descriptors);
    let rows = ko.len().min(kt.len());
    let mut same_desc = 0;
    let mut worst_bits = 0;
    if co == ct && co > 0 {
        for i in 0..rows {
            let (a, b) = (&dour[i * co..(i + 1) * co], &dt[i * ct..(i + 1) * ct]);
            let bits: u32 = a.iter().zip(b).map(|(x, y)| (x ^ y).count_ones()).sum();
            same_desc += usize::from(bits == 0);
            worst_bits = worst_bits.max(bits);
        }
    }
    if !kt.is_empty() && (co != ct || same_desc != kt.len()) {
        failures.push(format!(
            "{label}: {same_desc} of {} descriptors identical (widths {co}, {ct}), worst {worst_bits} bits",
            kt.len()
        ));
    }
    table.push_str(&format!(
        "{label:<44} {:>6} {:>6} {:>6} {:>6} {:>5}\n",
        kt.len(),
        ko.len(),
        same_kps,
        same_desc,
        worst_bits
    ));
    failures
}

fn header(title: &str) -> String {
    format!(
        "\n{title}\n{:<44} {:>6} {:>6} {:>6} {:>6} {:>5}\n",
        "reference", "opencv", "ours", "kp-eq", "d-eq", "bits"
    )
}

fn finish(table: String, failures: Vec<String>) {
    let _ = std::io::stderr().write_all(table.as_bytes());
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn detect_and_compute_matches_opencv_on_every_fixture() {
    let brisk = Brisk::new(BriskParams::default()).unwrap();
    let mut table = header("BRISK parity, detectAndCompute (by index, every field, every byte)");
    let mut failures = Vec::new();
    for name in images() {
        let ours = brisk.detect_and_compute(&image(name)).unwrap();
        let theirs = reference("opencv/brisk", name);
        failures.extend(compare(&format!("brisk/{name}"), &ours, &theirs, &mut table));
    }
    finish(table, failures);
}

#[test]
fn compute_on_opencv_keypoints_matches_opencv() {
    let brisk = Brisk::new(BriskParams::default()).unwrap();
    let mut table = header("BRISK parity, compute on OpenCV's keypoints");
    let mut failures = Vec::new();
    for name in images() {
        let given = reference("opencv/brisk", name).keypoints;
        let ours = brisk.compute(&image(name), &given).unwrap();
        let theirs = reference("opencv/compute/brisk", name);
        failures.extend(compare(
            &format!("compute/brisk/{name}"),
            &ours,
            &theirs,
            &mut table,
        ));
    }
    finish(table, failures);
}

#[test]
fn non_default_parameters_match_opencv() {
    let d = BriskParams::default();
    let cases = [
        ("brisk_thresh-10", BriskParams { thresh: 10, ..d }),
        ("brisk_thresh-60", BriskParams { thresh: 60, ..d }),
        ("brisk_octaves-0", BriskParams { octaves: 0, ..d }),
        ("brisk_octaves-1", BriskParams { octaves: 1, ..d }),
        ("brisk_octaves-5", BriskParams { octaves: 5, ..d }),
        (
            "brisk_pattern_scale-0.7",
            BriskParams {
                pattern_scale: 0.7,
                ..d
            },
        ),
        (
            "brisk_pattern_scale-1.5",
            BriskParams {
                pattern_scale: 1.5,
                ..d
            },
        ),
    ];
    let img = image("graf1");
    let mut table = header("BRISK parity, non-default parameters on graf1");
    let mut failures = Vec::new();
    for (dir, params) in cases {
        let ours = Brisk::new(params).unwrap().detect_and_compute(&img).unwrap();
        let theirs = reference(&format!("opencv/params/{dir}"), "graf1");
        failures.extend(compare(dir, &ours, &theirs, &mut table));
    }
    finish(table, failures);
}

#[test]
fn detect_gives_detect_and_compute_keypoints() {
    let brisk = Brisk::new(BriskParams::default()).unwrap();
    let img = image("box");
    let kps = brisk.detect(&img).unwrap();
    assert_eq!(kps, brisk.detect_and_compute(&img).unwrap().keypoints);
}

#[test]
fn blank_and_tiny_images_give_no_keypoints() {
    let brisk = Brisk::new(BriskParams::default()).unwrap();
    for (w, h) in [(0, 0), (1, 1), (5, 3), (24, 24), (640, 480)] {
        let f = brisk
            .detect_and_compute(&GrayImage::filled(w, h, 77))
            .unwrap();
        assert!(f.keypoints.is_empty(), "{w}x{h}");
        assert_eq!(f.descriptors.rows(), 0);
    }
}

#[test]
fn out_of_range_parameters_are_errors() {
    let d = BriskParams::default();
    for p in [
        BriskParams { thresh: -1, ..d },
        BriskParams { thresh: 256, ..d },
        BriskParams { octaves: -1, ..d },
        BriskParams { octaves: 9, ..d },
        BriskParams {
            pattern_scale: 0.0,
            ..d
        },
        BriskParams {
            pattern_scale: f32::NAN,
            ..d
        },
    ] {
        assert!(Brisk::new(p).is_err(), "{p:?}");
    }
}
