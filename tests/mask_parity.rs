//! Detection masks against OpenCV 4.10, bit for bit.
//!
//! `tools/mask_reference.py` draws one mask per image
//! (`fixtures/masks/<image>.png`: zero rectangles and a disc, a band of
//! value 128, a 0/7 checkerboard) and writes cv2's
//! `detectAndCompute(img, mask)` (`detect` for FAST and AGAST) to
//! `fixtures/opencv/masked/<spec>/`. Each detector applies a mask in its
//! own place (ORB down its pyramid before the level budgets, SIFT after
//! `retainBest`, AKAZE before `max_points`, FAST and AGAST after their
//! non-maximum suppression, BRISK before its border filter, SURF by the
//! mask's integral over each candidate's box before interpolation), so only
//! an exact match shows that the place is right: every case is bit-exact.
//! SURF's references come from the nonfree build
//! (`tools/build_opencv_nonfree.sh`), which reproduces every other
//! detector's masked reference byte for byte.
//!
//! The masks are also checked to change the output (a mask that the code
//! ignored would otherwise pass wherever it excludes nothing).

mod common;

use common::parity::first_difference;
use vpr::features::json::FeatureFile;
use vpr::features::{detector, Detector};

/// `(spec, reference folder under fixtures/opencv/masked/, images)`.
const CASES: &[(&str, &str, &[&str])] = &[
    ("orb", "orb", &["box", "basketball1", "graf1"]),
    ("brisk", "brisk", &["box", "basketball1"]),
    ("akaze", "akaze", &["box", "basketball1"]),
    ("sift", "sift", &["box", "basketball1"]),
    ("sift:nfeatures=200", "sift_nfeatures-200", &["box"]),
    ("surf", "surf", &["box", "basketball1"]),
    ("fast", "fast", &["box", "basketball1"]),
    ("agast", "agast", &["box", "basketball1"]),
];

fn mask(image: &str) -> vpr::image::GrayImage {
    vpr::image::load_gray(
        common::fixtures()
            .join("masks")
            .join(format!("{image}.png")),
    )
    .unwrap_or_else(|e| panic!("mask of {image}: {e}"))
}

#[test]
fn masked_detection_is_bit_exact_with_opencv() {
    let mut failures = Vec::new();
    for &(spec, dir, images) in CASES {
        let d = detector(spec).unwrap();
        for &image in images {
            let img = common::fixture_image(image);
            let m = mask(image);
            let reference = common::reference(&format!("masked/{dir}"), image);
            let ours = FeatureFile::extract_masked(d.as_ref(), &img, Some(&m)).unwrap();
            let unmasked = FeatureFile::extract(d.as_ref(), &img).unwrap();
            eprintln!(
                "{spec:20} {image:12} {:5} masked keypoints (OpenCV {:5}), {:5} unmasked",
                ours.keypoints.len(),
                reference.keypoints.len(),
                unmasked.keypoints.len()
            );
            if let Some(diff) = first_difference(&reference, &ours) {
                failures.push(format!("{spec} on {image}: {diff}"));
            }
            if ours.keypoints == unmasked.keypoints {
                failures.push(format!("{spec} on {image}: the mask changed nothing"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn a_mask_of_another_size_is_an_error() {
    let img = common::fixture_image("box");
    let m = vpr::image::GrayImage::filled(img.width() - 1, img.height(), 255);
    for name in ["orb", "brisk", "akaze", "sift", "surf", "fast", "agast"] {
        let d = detector(name).unwrap();
        let e = d.detect_masked(&img, Some(&m)).unwrap_err().to_string();
        assert!(e.contains("mask"), "{name}: {e}");
        assert!(d.descriptor().is_none() || d.detect_and_compute_masked(&img, Some(&m)).is_err());
    }
}

#[test]
fn a_full_mask_changes_nothing_and_an_empty_one_finds_nothing() {
    let img = common::fixture_image("box");
    let full = vpr::image::GrayImage::filled(img.width(), img.height(), 255);
    let none = vpr::image::GrayImage::filled(img.width(), img.height(), 0);
    for name in ["orb", "brisk", "akaze", "sift", "surf", "fast", "agast"] {
        let d: Box<dyn Detector> = detector(name).unwrap();
        assert_eq!(
            d.detect_masked(&img, Some(&full)).unwrap(),
            d.detect(&img).unwrap(),
            "{name}"
        );
        assert!(
            d.detect_masked(&img, Some(&none)).unwrap().is_empty(),
            "{name}"
        );
    }
}

#[test]
fn the_cli_takes_a_mask_file() {
    let f = common::fixtures();
    let out = common::vpr_command()
        .args(["features", "-d", "brisk", "--json", "-", "--mask"])
        .arg(f.join("masks/box.png"))
        .arg(f.join("images/box.png"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let ours = FeatureFile::from_json(
        &String::from_utf8(out.stdout).unwrap(),
        std::path::Path::new("stdout"),
    )
    .unwrap();
    let reference = common::reference("masked/brisk", "box");
    assert_eq!(first_difference(&reference, &ours), None);
    let bad = common::vpr_command()
        .args(["features", "-d", "orb", "--mask"])
        .arg(f.join("images/tiny24.png"))
        .arg(f.join("images/box.png"))
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("mask"));
}
