//! BRISK against OpenCV 4.10's `cv2.BRISK_create()`, bit for bit.
//!
//! References, all written by `tools/opencv_reference.py` on OpenCV's
//! portable path (its optimised path gives the same BRISK output):
//! - `fixtures/opencv/brisk/<image>.vprf.gz`: `detectAndCompute` with the
//!   defaults, on every fixture image, edge cases included (blank and tiny24
//!   give no keypoint; noise);
//! - `fixtures/opencv/compute/brisk/<image>.vprf.gz`: `compute` on the
//!   keypoints of the default reference, so that a detector difference
//!   cannot hide a descriptor bug;
//! - `fixtures/opencv/params/brisk_*/graf1.vprf.gz`: non-default `thresh`
//!   (10, 60), `octaves` (0, 1, 5) and `pattern_scale` (0.7, 1.5), given
//!   through detector specs.
//!
//! A missing reference is a failure.
//!
//! # Thresholds and why
//! BRISK is integer and fixed-point arithmetic with a few float expressions
//! that the module reproduces operation for operation, so every case is
//! exact: the same keypoint count, every keypoint field
//! bit-equal in OpenCV's output order, every descriptor byte equal. The
//! table is printed to stderr by the shared harness (`tests/common/parity.rs`).

mod common;

use common::fixture_images;
use common::parity::{run, Case};
use vpr::features::brisk::{Brisk, BriskParams};
use vpr::features::registry::detector;
use vpr::image::GrayImage;

#[test]
fn brisk_is_bit_exact_on_every_fixture() {
    let images = fixture_images();
    run(
        "OpenCV parity: BRISK (default parameters)",
        &[
            Case::detect("brisk", "brisk", images),
            Case::compute("brisk", "brisk", "compute/brisk", images),
        ],
    );
}

#[test]
fn non_default_parameters_through_the_spec_are_bit_exact() {
    let specs = [
        ("brisk:thresh=10", "params/brisk_thresh-10"),
        ("brisk:thresh=60", "params/brisk_thresh-60"),
        ("brisk:octaves=0", "params/brisk_octaves-0"),
        ("brisk:octaves=1", "params/brisk_octaves-1"),
        ("brisk:octaves=5", "params/brisk_octaves-5"),
        ("brisk:pattern_scale=0.7", "params/brisk_pattern_scale-0.7"),
        ("brisk:pattern_scale=1.5", "params/brisk_pattern_scale-1.5"),
    ];
    let cases: Vec<Case> = specs
        .iter()
        .map(|(spec, dir)| Case::detect(spec, dir, &["graf1"]))
        .collect();
    run("OpenCV parity: BRISK (non-default parameters)", &cases);
}

#[test]
fn detect_gives_the_keypoints_of_detect_and_compute() {
    let brisk = Brisk::new(BriskParams::default()).unwrap();
    let img = common::fixture_image("box");
    let kps = brisk.detect(&img).unwrap();
    assert_eq!(kps.len(), 1662);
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
        assert_eq!(f.descriptors.cols(), 64);
    }
}

#[test]
fn out_of_range_parameters_are_errors() {
    for spec in [
        "brisk:thresh=-1",
        "brisk:thresh=256",
        "brisk:octaves=-1",
        "brisk:octaves=9",
        "brisk:pattern_scale=0",
        "brisk:pattern_scale=nan",
        "brisk:pattern_scale=17",
        "brisk:threshold=30",
    ] {
        assert!(detector(spec).is_err(), "{spec}");
    }
    let spec = detector("brisk:octaves=5,pattern_scale=0.7")
        .unwrap()
        .spec();
    assert_eq!(spec, "brisk:thresh=30,octaves=5,pattern_scale=0.7");
}

#[test]
fn compute_rejects_non_finite_keypoints() {
    let brisk = Brisk::new(BriskParams::default()).unwrap();
    let img = GrayImage::filled(64, 64, 0);
    let kp = vpr::features::KeyPoint {
        x: f32::NAN,
        y: 30.0,
        size: 12.0,
        angle: -1.0,
        response: 0.0,
        octave: 0,
        class_id: -1,
    };
    assert!(brisk.compute(&img, &[kp]).is_err());
}
