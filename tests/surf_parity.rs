//! SURF against OpenCV 4.10's nonfree `cv2.xfeatures2d.SURF_create()`, bit
//! for bit, on every fixture image.
//!
//! References: `fixtures/opencv/surf/<image>.vprf.gz`, written by
//! `tools/opencv_reference.py --detectors surf` with the nonfree build of
//! `tools/build_opencv_nonfree.sh` (`setNumThreads(1)`,
//! `setUseOptimized(False)`; `fixtures/opencv/VERSION`, block `[nonfree]`,
//! records that build), `fixtures/opencv/compute/surf/` for `compute` on
//! OpenCV's keypoints (`--compute --detectors surf --only
//! aero1,graf1,box,noise,blank,tiny24`), and
//! `fixtures/opencv/params/surf_*` for `extended` and `upright`
//! (`--spec surf:extended=true --only graf1`, likewise `upright=true`). A
//! missing reference is a failure, never a skip.
//!
//! # What is asserted
//! The issue asks for recall and precision ≥ 0.999, positions, sizes and
//! responses within 1e-4 relative, angles within 0.01° and ≥ 99.5% of
//! descriptors within 1e-4 relative L2, with bit-exactness as the stretch
//! goal. The measured result is bit-exact, so that is what is asserted
//! (exact): the same keypoint count, every keypoint field
//! bit-equal in OpenCV's output order, every descriptor value bit-equal —
//! on every image including the edge cases (blank and tiny24 give no
//! keypoint; noise), for `compute` on OpenCV's own keypoints (so that a
//! detector difference cannot hide a descriptor bug),
//! and for `extended` (128 values) and `upright`.
//!
//! The table goes straight to stderr (the harness's [`run`]), so that it
//! shows in every CI log.

mod common;

use common::fixture_images;
use common::parity::{run, Case};

#[test]
fn surf_is_bit_exact_on_every_fixture() {
    let images = fixture_images();
    run(
        "OpenCV parity: SURF (nonfree build, default parameters)",
        &[Case::detect("surf", "surf", images)],
    );
}

/// `compute` on OpenCV's keypoints, on the images whose references are
/// committed (`--compute --detectors surf --only …`: float descriptors of
/// every image would double the fixtures' size).
const COMPUTE_IMAGES: [&str; 6] = ["aero1", "graf1", "box", "noise", "blank", "tiny24"];

#[test]
fn compute_on_opencv_keypoints_is_bit_exact() {
    run(
        "OpenCV parity: SURF compute() on OpenCV's keypoints",
        &[Case::compute(
            "surf",
            "surf",
            "compute/surf",
            &COMPUTE_IMAGES,
        )],
    );
}

#[test]
fn extended_and_upright_are_bit_exact() {
    run(
        "OpenCV parity: SURF extended and upright",
        &[
            Case::detect(
                "surf:extended=true",
                "params/surf_extended-true",
                &["graf1"],
            ),
            Case::detect("surf:upright=true", "params/surf_upright-true", &["graf1"]),
        ],
    );
}
