//! FAST, ORB and SIFT against OpenCV 4.10, bit for bit, on every fixture image.
//!
//! References are `fixtures/opencv/<detector>/<image>.vprf.gz`, written by
//! `tools/opencv_reference.py` from `fixtures/images/*.png` on OpenCV's
//! portable code path (`setNumThreads(1)`, `setUseOptimized(False)`), and
//! `fixtures/opencv/params/<spec>/` for non-default parameters
//! (`tools/opencv_reference.py --spec …`). A missing reference is a failure.
//!
//! README claims all seven detectors are identical to OpenCV; this file
//! checks these three (AGAST, BRISK, AKAZE and SURF have their own
//! `*_parity.rs`). Every case is exact: the same keypoint count,
//! every keypoint field bit-equal in OpenCV's output order, and every
//! descriptor byte (ORB) or `f32` (SIFT) bit-equal. That includes the edge
//! cases (blank and tiny24 give no keypoint; noise), `compute` on OpenCV's
//! own keypoints (so that a detector difference cannot hide a descriptor
//! bug), and non-default parameters given through detector specs.
//!
//! Each image is detected once per case; under `VPR_REDUCED=1` (emulated
//! ARM runs) the reduced image set of `tests/common` is used.

mod common;

use common::fixture_images;
use common::parity::{run, Case};

#[test]
fn fast_orb_and_sift_are_bit_exact_on_every_fixture() {
    let images = fixture_images();
    let mut cases = Vec::new();
    for name in ["fast", "orb", "sift"] {
        cases.push(Case::detect(name, name, images));
    }
    for name in ["orb", "sift"] {
        cases.push(Case::compute(name, name, name, images));
    }
    run(
        "OpenCV parity: FAST, ORB, SIFT (default parameters)",
        &cases,
    );
}

#[test]
fn non_default_parameters_through_the_spec_are_bit_exact() {
    let images: &[&str] = &["basketball1", "box", "graf1", "blank", "tiny24", "noise"];
    let cases = [
        Case::detect(
            "orb:nfeatures=100,scale_factor=1.3",
            "params/orb_nfeatures-100_scale_factor-1.3",
            &["graf1", "aero1"],
        ),
        Case::detect(
            "sift:contrast_threshold=0.03",
            "params/sift_contrast_threshold-0.03",
            &["graf1"],
        ),
        // retainBest's nth_element order, and its ties (aero1 keeps 501).
        Case::detect(
            "sift:nfeatures=500",
            "params/sift_nfeatures-500",
            &["graf1", "aero1"],
        ),
        Case::detect(
            "fast:threshold=25,nonmax_suppression=false",
            "params/fast_threshold-25_nonmax_suppression-false",
            &["box"],
        ),
        Case::detect("fast:type=7_12", "params/fast_type-7_12", images),
        Case::detect("fast:type=5_8", "params/fast_type-5_8", images),
        Case::detect(
            "fast:type=7_12,nonmax_suppression=false,threshold=30",
            "params/fast_type-7_12_nonmax_suppression-false_threshold-30",
            &["box", "tiny24"],
        ),
    ];
    run("OpenCV parity: non-default parameters", &cases);
}
