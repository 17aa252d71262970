//! Intra-image parallelism changes no bit: every detector extracts each
//! fixture image in a 1-thread and in a 2-thread rayon pool, and the two
//! outputs are asserted equal (keypoint count, every keypoint field's bits
//! in order, every descriptor byte or `f32` bit).
//!
//! The detectors split one image's work across the pool (blur rows and
//! bands, pyramid levels, extrema rows, keypoint blocks for orientation and
//! descriptors, ORB levels); each piece's arithmetic is fixed, so the
//! thread count must not show in the output. Every fixture image is used:
//! sizes from 24×24 to 868×600 (the size classes and odd widths listed at
//! `tests/common`'s `FIXTURE_IMAGES`), so bands and blocks of every shape
//! are split; under `VPR_REDUCED=1` the reduced image set is used.

mod common;

use common::parity::keypoint_bits;
use common::{fixture_image, fixture_images};
use vpr::features::{Descriptors, Features};

/// Descriptor contents as comparable bits.
fn descriptor_bits(f: &Features) -> (usize, Vec<u32>) {
    match &f.descriptors {
        Descriptors::Binary { cols, data } => (*cols, data.iter().map(|&b| u32::from(b)).collect()),
        Descriptors::Float { cols, data } => (*cols, data.iter().map(|v| v.to_bits()).collect()),
    }
}

fn extract_in_pool(threads: usize, spec: &str, image: &vpr::image::GrayImage) -> Features {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    let det = vpr::features::detector(spec).expect("registered detector");
    pool.install(|| det.detect_and_compute(image).expect("extraction runs"))
}

#[test]
fn one_and_two_threads_give_the_same_bits() {
    for spec in ["orb", "sift", "brisk", "akaze", "surf"] {
        for name in fixture_images() {
            let img = fixture_image(name);
            let one = extract_in_pool(1, spec, &img);
            let two = extract_in_pool(2, spec, &img);
            assert_eq!(
                one.keypoints.len(),
                two.keypoints.len(),
                "{spec} on {name}: keypoint counts differ between 1 and 2 threads"
            );
            for (i, (a, b)) in one.keypoints.iter().zip(&two.keypoints).enumerate() {
                assert_eq!(
                    keypoint_bits(a),
                    keypoint_bits(b),
                    "{spec} on {name}: keypoint {i} differs between 1 and 2 threads"
                );
            }
            assert!(
                descriptor_bits(&one) == descriptor_bits(&two),
                "{spec} on {name}: descriptors differ between 1 and 2 threads"
            );
        }
    }
}
