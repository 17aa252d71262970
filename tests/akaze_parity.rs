//! AKAZE against OpenCV 4.10 (`cv2.AKAZE_create()`), bit for bit.
//!
//! References: `fixtures/opencv/akaze/` (defaults, every fixture image),
//! `fixtures/opencv/compute/akaze/` (OpenCV's `compute` on its own
//! keypoints, so that a detector difference cannot hide a descriptor bug)
//! and `fixtures/opencv/params/akaze_*/` (non-default specs on graf1), all
//! written by `tools/opencv_reference.py` on the portable path
//! (`setNumThreads(1)`, `setUseOptimized(False)`). A missing reference is a
//! failure.
//!
//! Issue 11's bars are recall and precision ≥ 0.999, equal size, octave and
//! class_id, ≥ 99.5% identical descriptors, all within 8 bits (what
//! OpenCV's optimised build achieves against its portable build). This
//! module does better, so every case is exact: the same keypoint
//! count, every keypoint field bit-equal in OpenCV's order, every descriptor
//! byte equal — including the edge cases (blank and tiny24 give no keypoint;
//! noise; every size class, listed at `tests/common`'s `FIXTURE_IMAGES`).
//!
//! The non-default cases cover every diffusivity (PM_G1 and WEICKERT go
//! through OpenCV's table `cv::exp`), the upright descriptor, the random bit
//! selection with 1, 2 and 3 channels (OpenCV's `RNG(1024)`), fewer octaves
//! and layers with another threshold, and `max_points`.

mod common;

use common::fixture_images;
use common::parity::{run, Case};

#[test]
fn akaze_is_bit_exact_on_every_fixture() {
    let images = fixture_images();
    let cases = [
        Case::detect("akaze", "akaze", images),
        Case::compute("akaze", "akaze", "compute/akaze", images),
    ];
    run("OpenCV parity: AKAZE (default parameters)", &cases);
}

/// `tools/opencv_reference.py`'s folder for a spec: `:` and `,` as `_`, `=` as `-`.
fn spec_dir(spec: &str) -> String {
    format!("params/{}", spec.replace([':', ','], "_").replace('=', "-"))
}

#[test]
fn akaze_non_default_parameters_are_bit_exact() {
    let specs = [
        "akaze:diffusivity=pm_g1",
        "akaze:diffusivity=weickert",
        "akaze:diffusivity=charbonnier",
        "akaze:descriptor_type=mldb_upright",
        "akaze:descriptor_size=256",
        "akaze:descriptor_type=mldb_upright,descriptor_size=160,descriptor_channels=2",
        "akaze:descriptor_size=100,descriptor_channels=1",
        "akaze:threshold=0.003,n_octaves=2,n_octave_layers=3",
        "akaze:max_points=500",
    ];
    let cases: Vec<Case> = specs
        .iter()
        .map(|s| Case::detect(s, &spec_dir(s), &["graf1"]))
        .collect();
    run("OpenCV parity: AKAZE non-default parameters", &cases);
}
