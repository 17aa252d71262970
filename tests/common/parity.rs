//! The OpenCV parity harness every detector's parity test runs through.
//!
//! A [`Case`] names a detector spec, the reference fixtures it is checked
//! against, the images and what is run (`detectAndCompute`, `detect`, or
//! `compute` on OpenCV's keypoints). Every case must be exact: the same
//! number of keypoints, every keypoint field bit-equal in OpenCV's output
//! order, and every descriptor value bit-equal. README claims this for all
//! seven detectors, and every case of every parity test asserts it: ORB,
//! FAST and SIFT (`tests/opencv_parity.rs`), AGAST (`tests/agast_parity.rs`),
//! BRISK (`tests/brisk_parity.rs`), AKAZE (`tests/akaze_parity.rs`) and SURF
//! (`tests/surf_parity.rs`). The table's tolerance columns show how far a
//! failing case is from OpenCV, but there is no tolerance to pass within.
//!
//! [`run`] prints one table for all cases straight to stderr (not through
//! `eprintln!`, which the harness captures), so that it shows in every CI
//! log, then fails with every failure listed. Each image is detected once
//! per case; a missing fixture is a failure, never a skip. References are
//! read by [`super::vprf`].

#![allow(dead_code)]

use std::fmt::Write as _;
use std::io::Write as _;
use vpr::features::{Descriptors, Detector, DetectorSpec, KeyPoint};
use vpr::parity::{compare, compare_options, FeatureRef, ParityReport};

/// What a case runs.
#[derive(Clone, Debug)]
pub enum Mode {
    /// `detectAndCompute` (or `detect` for keypoint-only detectors).
    Detect,
    /// `compute` on the keypoints of the references in `fixtures/opencv/<input>/`.
    Compute {
        /// Reference folder whose keypoints are described.
        input: String,
    },
}

/// One detector configuration checked against one folder of references.
#[derive(Clone, Debug)]
pub struct Case {
    /// The detector spec, e.g. `orb:nfeatures=100`.
    pub spec: String,
    /// Folder of references under `fixtures/opencv/`, e.g. `orb` or `params/orb_nfeatures-100`.
    pub reference: String,
    /// Image names (`fixtures/images/<name>.png`).
    pub images: Vec<&'static str>,
    /// What is run.
    pub mode: Mode,
}

impl Case {
    /// `detectAndCompute` with `spec` on `images`, against `fixtures/opencv/<reference>/`.
    pub fn detect(spec: &str, reference: &str, images: &[&'static str]) -> Case {
        Case {
            spec: spec.into(),
            reference: reference.into(),
            images: images.to_vec(),
            mode: Mode::Detect,
        }
    }

    /// `compute` with `spec` on the keypoints of `fixtures/opencv/<input>/`,
    /// against `fixtures/opencv/<reference>/`.
    pub fn compute(spec: &str, input: &str, reference: &str, images: &[&'static str]) -> Case {
        Case {
            spec: spec.into(),
            reference: reference.into(),
            images: images.to_vec(),
            mode: Mode::Compute {
                input: input.into(),
            },
        }
    }
}

/// Every field of `k` as bits, for bit-exact comparison.
pub fn keypoint_bits(k: &KeyPoint) -> [u32; 7] {
    [
        k.x.to_bits(),
        k.y.to_bits(),
        k.size.to_bits(),
        k.angle.to_bits(),
        k.response.to_bits(),
        k.octave as u32,
        k.class_id as u32,
    ]
}

fn descriptor_row_bits(d: &Descriptors, i: usize) -> Vec<u32> {
    let c = d.cols();
    match d {
        Descriptors::Binary { data, .. } => {
            data[i * c..(i + 1) * c].iter().map(|&b| b as u32).collect()
        }
        Descriptors::Float { data, .. } => data[i * c..(i + 1) * c]
            .iter()
            .map(|v| v.to_bits())
            .collect(),
    }
}

/// The first difference between `ours` and `reference`, bit for bit, or `None`.
pub fn first_difference<'a, 'b>(
    reference: impl Into<FeatureRef<'a>>,
    ours: impl Into<FeatureRef<'b>>,
) -> Option<String> {
    let (reference, ours) = (reference.into(), ours.into());
    let (rk, ok) = (reference.keypoints, ours.keypoints);
    if rk.len() != ok.len() {
        return Some(format!("{} keypoints, OpenCV has {}", ok.len(), rk.len()));
    }
    if let Some(i) = (0..rk.len()).find(|&i| keypoint_bits(&rk[i]) != keypoint_bits(&ok[i])) {
        return Some(format!(
            "keypoint {i} differs: ours {:?}, OpenCV {:?}",
            ok[i], rk[i]
        ));
    }
    match (reference.descriptors, ours.descriptors) {
        (None, None) => None,
        (Some(rd), Some(od)) => {
            if rd.is_binary() != od.is_binary() || rd.cols() != od.cols() {
                return Some(format!(
                    "descriptor kind or width differs: ours {} values, OpenCV {}",
                    od.cols(),
                    rd.cols()
                ));
            }
            (0..rk.len())
                .find(|&i| descriptor_row_bits(rd, i) != descriptor_row_bits(od, i))
                .map(|i| format!("descriptor {i} differs"))
        }
        (r, o) => Some(format!(
            "descriptors present: ours {}, OpenCV {}",
            o.is_some(),
            r.is_some()
        )),
    }
}

/// Our output for one case and image: keypoints and, unless the detector
/// is keypoint-only, descriptors.
fn ours(
    case: &Case,
    detector: &dyn Detector,
    image: &str,
) -> Result<(Vec<KeyPoint>, Option<Descriptors>), String> {
    let img = super::fixture_image(image);
    let with_descriptors = |f: vpr::features::Features| (f.keypoints, Some(f.descriptors));
    match &case.mode {
        Mode::Detect if detector.descriptor().is_none() => detector
            .detect(&img)
            .map(|k| (k, None))
            .map_err(|e| e.to_string()),
        Mode::Detect => detector
            .detect_and_compute(&img)
            .map(with_descriptors)
            .map_err(|e| e.to_string()),
        Mode::Compute { input } => {
            let kps = super::reference(input, image).keypoints;
            detector
                .compute(&img, &kps)
                .map(with_descriptors)
                .map_err(|e| e.to_string())
        }
    }
}

/// Checks every case on every image, prints the table, and fails with
/// every failure.
pub fn run(title: &str, cases: &[Case]) {
    let mut table = format!("\n{title}\n");
    let mut failures = Vec::new();
    for case in cases {
        let what = match &case.mode {
            Mode::Detect => "detect".to_string(),
            Mode::Compute { input } => format!("compute on {input}"),
        };
        let spec = DetectorSpec::parse(&case.spec)
            .unwrap_or_else(|e| panic!("bad spec `{}`: {e}", case.spec));
        let options = compare_options(spec.name())
            .unwrap_or_else(|e| panic!("no comparison rule for `{}`: {e}", case.spec));
        let detector = spec
            .build()
            .unwrap_or_else(|e| panic!("bad spec `{}`: {e}", case.spec));
        let _ = write!(
            table,
            "\n{} ({what}) vs fixtures/opencv/{}/\n{:<13} {} {:>6}\n",
            case.spec,
            case.reference,
            "image",
            ParityReport::header(),
            "exact"
        );
        for &image in &case.images {
            let reference = super::reference(&case.reference, image);
            let (keypoints, descriptors) = match ours(case, detector.as_ref(), image) {
                Ok(f) => f,
                Err(e) => {
                    failures.push(format!("{} on {image}: {e}", case.spec));
                    continue;
                }
            };
            let ours = FeatureRef {
                keypoints: &keypoints,
                descriptors: descriptors.as_ref(),
            };
            let report = compare(&reference, ours, &options);
            let diff = first_difference(&reference, ours);
            let _ = writeln!(
                table,
                "{image:<13} {} {:>6}",
                report.row(),
                if diff.is_none() { "yes" } else { "no" }
            );
            if let Some(d) = diff {
                failures.push(format!("{} ({what}) on {image}: {d}", case.spec));
            }
        }
    }
    let _ = std::io::stderr().write_all(table.as_bytes());
    assert!(
        failures.is_empty(),
        "parity failures:\n{}",
        failures.join("\n")
    );
}
