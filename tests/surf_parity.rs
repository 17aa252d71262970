//! SURF against OpenCV 4.10's nonfree `cv2.xfeatures2d.SURF_create()`, on
//! every fixture image.
//!
//! References: `fixtures/opencv/surf/<image>.json.gz`, written by
//! `tools/opencv_reference.py --detectors surf` with the nonfree build of
//! `tools/build_opencv_nonfree.sh` (`setNumThreads(1)`,
//! `setUseOptimized(False)`); `fixtures/opencv/VERSION` records that
//! build. A missing reference is a failure, never a skip.
//!
//! The per-image table is written straight to stderr (not through
//! `eprintln!`, which the harness captures), so that it shows in CI logs.
//!
//! # What is asserted, and why
//! The bars, on every image including the edge cases (blank and
//! tiny24: no keypoint; noise; large): keypoints paired one-to-one by
//! position (0.5 px) with equal octave (`vpr::parity`), recall and
//! precision ≥ 0.999; for every pair position, size and response within
//! 1e-4 relative and the angle within 0.01°; descriptors within 1e-4
//! relative L2 for ≥ 99.5% of pairs. On top of the bars the test asserts
//! what is measured: the output is bit-identical to OpenCV's — the same
//! keypoints in the same order, every field equal, every descriptor value
//! equal ([`assert_identical`]).

mod common;

use std::io::Write;
use std::path::PathBuf;
use vpr::features::json::FeatureFile;
use vpr::features::surf::Surf;
use vpr::features::{Descriptors, Features, KeyPoint};
use vpr::image::{load_gray, GrayImage};
use vpr::parity::{compare, pair_keypoints, CompareOptions, ParityReport};

use common::FIXTURE_IMAGES as IMAGES;

/// The images of the reduced mode (`VPR_REDUCED=1`, ARM emulation).
const REDUCED_IMAGES: [&str; 5] = ["aero1", "box", "blank", "tiny24", "noise"];

/// Recall and precision bar.
const MIN_RECALL: f64 = 0.999;
/// Relative bar of position, size and response.
const MAX_REL: f64 = 1e-4;
/// Angle bar, degrees.
const MAX_ANGLE: f64 = 0.01;
/// A descriptor pair is within tolerance at this relative L2 distance.
const DESC_REL: f32 = 1e-4;
/// Share of pairs within [`DESC_REL`].
const MIN_DESC_WITHIN: f64 = 0.995;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures")
}

fn images() -> &'static [&'static str] {
    if std::env::var("VPR_REDUCED").is_ok_and(|v| v == "1") {
        &REDUCED_IMAGES
    } else {
        &IMAGES
    }
}

fn image(name: &str) -> GrayImage {
    load_gray(root().join("images").join(format!("{name}.png")))
        .unwrap_or_else(|e| panic!("fixture image {name}: {e}"))
}

/// `fixtures/opencv/<dir>/<name>.json.gz`.
fn reference(dir: &str, name: &str) -> Features {
    let path = root()
        .join("opencv")
        .join(dir)
        .join(format!("{name}.json.gz"));
    FeatureFile::read(&path)
        .unwrap_or_else(|e| panic!("reference missing (run tools/opencv_reference.py): {e}"))
        .features
}

fn options() -> CompareOptions {
    CompareOptions {
        float_relative: DESC_REL,
        ..CompareOptions::for_detector("surf")
    }
}

fn rel(a: f32, b: f32) -> f64 {
    (a as f64 - b as f64).abs() / (b as f64).abs().max(1.0)
}

/// The bars on one comparison; failures are appended.
fn check_bars(
    what: &str,
    reference: &Features,
    ours: &Features,
    report: &ParityReport,
    f: &mut Vec<String>,
) {
    let mut check = |ok: bool, msg: String| {
        if !ok {
            f.push(format!("{what}: {msg}"));
        }
    };
    check(
        report.recall >= MIN_RECALL,
        format!("recall {:.4}", report.recall),
    );
    check(
        report.precision >= MIN_RECALL,
        format!("precision {:.4}", report.precision),
    );
    check(
        report.within_tolerance >= MIN_DESC_WITHIN,
        format!(
            "descriptors within {DESC_REL:e}: {:.4}",
            report.within_tolerance
        ),
    );
    check(
        report.worst_angle <= MAX_ANGLE,
        format!("angle differs by {:e}°", report.worst_angle),
    );
    for (i, j) in pair_keypoints(&reference.keypoints, &ours.keypoints, &options()) {
        let (r, o) = (&reference.keypoints[i], &ours.keypoints[j]);
        let worst = rel(o.x, r.x)
            .max(rel(o.y, r.y))
            .max(rel(o.size, r.size))
            .max(rel(o.response, r.response));
        check(
            worst <= MAX_REL,
            format!("keypoint {i} differs by {worst:e} relative: {o:?} vs {r:?}"),
        );
    }
}

fn rows(d: &Descriptors) -> Vec<&[f32]> {
    match d {
        Descriptors::Float { cols, data } => data.chunks(*cols).collect(),
        Descriptors::Binary { .. } => panic!("SURF descriptors are float"),
    }
}

/// Bit-identical output: same count, same order, every keypoint field and
/// descriptor value equal (compared as bits, so −0 ≠ +0 would show).
fn assert_identical(what: &str, reference: &Features, ours: &Features, f: &mut Vec<String>) {
    let bits = |k: &KeyPoint| {
        (
            k.x.to_bits(),
            k.y.to_bits(),
            k.size.to_bits(),
            k.angle.to_bits(),
            k.response.to_bits(),
            k.octave,
            k.class_id,
        )
    };
    if reference.keypoints.len() != ours.keypoints.len() {
        f.push(format!(
            "{what}: {} keypoints, OpenCV has {}",
            ours.keypoints.len(),
            reference.keypoints.len()
        ));
        return;
    }
    if let Some(i) = (0..ours.keypoints.len())
        .find(|&i| bits(&ours.keypoints[i]) != bits(&reference.keypoints[i]))
    {
        f.push(format!(
            "{what}: keypoint {i} is {:?}, OpenCV has {:?}",
            ours.keypoints[i], reference.keypoints[i]
        ));
    }
    if reference.descriptors.cols() != ours.descriptors.cols() {
        f.push(format!(
            "{what}: descriptor width {}",
            ours.descriptors.cols()
        ));
        return;
    }
    let (a, b) = (rows(&ours.descriptors), rows(&reference.descriptors));
    if let Some(i) = (0..a.len()).find(|&i| {
        a[i].iter()
            .map(|v| v.to_bits())
            .ne(b[i].iter().map(|v| v.to_bits()))
    }) {
        f.push(format!("{what}: descriptor {i} differs"));
    }
}

fn table_header(title: &str) -> String {
    format!("\n{title}\n{:<13} {}\n", "image", ParityReport::header())
}

#[test]
fn surf_matches_opencv_on_every_fixture() {
    let surf = Surf::default();
    let mut failures = Vec::new();
    let mut table = table_header("OpenCV parity: surf (nonfree build)");
    for &name in images() {
        let reference = reference("surf", name);
        let ours = surf
            .detect_and_compute(&image(name))
            .unwrap_or_else(|e| panic!("SURF failed on {name}: {e}"));
        let report = compare(&reference, &ours, &options());
        table.push_str(&format!("{name:<13} {}\n", report.row()));
        check_bars(
            &format!("surf/{name}"),
            &reference,
            &ours,
            &report,
            &mut failures,
        );
        assert_identical(&format!("surf/{name}"), &reference, &ours, &mut failures);
    }
    let _ = std::io::stderr().write_all(table.as_bytes());
    assert!(
        failures.is_empty(),
        "SURF parity failures:\n{}",
        failures.join("\n")
    );
}

/// `compute` on OpenCV's own keypoints (`fixtures/opencv/compute/surf/`):
/// the orientation and descriptor stages alone, so that a detector
/// difference cannot hide a descriptor bug.
#[test]
fn compute_on_opencv_keypoints_matches() {
    let surf = Surf::default();
    let mut failures = Vec::new();
    let mut table = table_header("OpenCV parity: surf compute() on OpenCV's keypoints");
    for &name in images() {
        let given = reference("surf", name);
        let reference = reference("compute/surf", name);
        let ours = surf
            .compute(&image(name), &given.keypoints)
            .unwrap_or_else(|e| panic!("SURF compute failed on {name}: {e}"));
        let report = compare(&reference, &ours, &options());
        table.push_str(&format!("{name:<13} {}\n", report.row()));
        check_bars(
            &format!("compute/{name}"),
            &reference,
            &ours,
            &report,
            &mut failures,
        );
        assert_identical(&format!("compute/{name}"), &reference, &ours, &mut failures);
    }
    let _ = std::io::stderr().write_all(table.as_bytes());
    assert!(
        failures.is_empty(),
        "SURF compute failures:\n{}",
        failures.join("\n")
    );
}

/// Image of the non-default references (`--spec ... --only`).
const PARAM_IMAGE: &str = "graf1";

/// `extended=true` (128 values) and `upright=true` (no rotation) on one image.
#[test]
fn extended_and_upright_match() {
    let mut failures = Vec::new();
    let mut table = table_header(&format!("OpenCV parity: surf options on {PARAM_IMAGE}"));
    let img = image(PARAM_IMAGE);
    for (dir, params) in [
        (
            "params/surf_extended-true",
            vpr::features::surf::SurfParams {
                extended: true,
                ..Default::default()
            },
        ),
        (
            "params/surf_upright-true",
            vpr::features::surf::SurfParams {
                upright: true,
                ..Default::default()
            },
        ),
    ] {
        let reference = reference(dir, PARAM_IMAGE);
        let ours = Surf::new(params).unwrap().detect_and_compute(&img).unwrap();
        let report = compare(&reference, &ours, &options());
        table.push_str(&format!("{:<13} {}\n", &dir[7..], report.row()));
        check_bars(dir, &reference, &ours, &report, &mut failures);
        assert_identical(dir, &reference, &ours, &mut failures);
    }
    let _ = std::io::stderr().write_all(table.as_bytes());
    assert!(
        failures.is_empty(),
        "SURF option failures:\n{}",
        failures.join("\n")
    );
}
