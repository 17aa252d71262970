//! AGAST against OpenCV 4.10's `cv2.AgastFeatureDetector_create()`, bit for bit.
//!
//! References: `fixtures/opencv/agast/<image>.vprf.gz` (defaults: threshold
//! 10, suppression on, OAST-9/16) on every fixture image, and
//! `fixtures/opencv/params/agast_*/graf1.vprf.gz` for the three AGAST masks,
//! no suppression and other thresholds, all written by
//! `tools/opencv_reference.py`. A missing reference is a failure.
//!
//! # Thresholds and why
//! AGAST is integer arithmetic throughout, so every case is
//! exact: the same keypoints in OpenCV's raster order, every
//! field equal.

mod common;

use common::fixture_images;
use common::parity::{run, Case};
use vpr::features::registry::detector;

#[test]
fn agast_is_bit_exact_on_every_fixture_and_mask() {
    let mut cases = vec![Case::detect("agast", "agast", fixture_images())];
    for (spec, dir) in [
        ("agast:threshold=30", "params/agast_threshold-30"),
        (
            "agast:nonmax_suppression=false",
            "params/agast_nonmax_suppression-false",
        ),
        ("agast:type=agast_5_8", "params/agast_type-agast_5_8"),
        ("agast:type=agast_7_12d", "params/agast_type-agast_7_12d"),
        ("agast:type=agast_7_12s", "params/agast_type-agast_7_12s"),
        (
            "agast:type=agast_5_8,nonmax_suppression=false,threshold=5",
            "params/agast_type-agast_5_8_nonmax_suppression-false_threshold-5",
        ),
    ] {
        cases.push(Case::detect(spec, dir, &["graf1"]));
    }
    run("OpenCV parity: AGAST", &cases);
}

#[test]
fn agast_is_keypoint_only_and_checks_its_spec() {
    let d = detector("agast").unwrap();
    assert!(d.descriptor().is_none());
    assert_eq!(
        d.spec(),
        "agast:threshold=10,nonmax_suppression=true,type=oast_9_16"
    );
    let img = vpr::image::GrayImage::filled(32, 32, 5);
    assert!(d.detect_and_compute(&img).is_err());
    for spec in [
        "agast:threshold=256",
        "agast:type=oast_5_8",
        "agast:nms=true",
    ] {
        assert!(detector(spec).is_err(), "{spec}");
    }
}
