//! `vpr features` and `vpr audit`, run as a user runs them.

mod common;

use std::path::PathBuf;
use std::process::Output;

fn vpr(args: &[&str]) -> Output {
    common::vpr_command()
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("vpr runs")
}

/// OpenCV's reference for `detector` on `image`, written as feature JSON
/// (what `tools/opencv_reference.py --json` writes for an auditor) to `dir`.
fn json_reference(dir: &std::path::Path, detector: &str, image: &str) -> String {
    let r = common::reference(detector, image);
    let path = dir.join(format!("{image}.json.gz"));
    vpr::features::json::FeatureFile {
        detector: r.detector,
        width: r.width,
        height: r.height,
        keypoints: r.keypoints,
        descriptors: r.descriptors,
    }
    .write(&path)
    .unwrap();
    path.display().to_string()
}

fn fixture(rel: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(rel)
        .display()
        .to_string()
}

#[test]
fn features_json_has_the_exchange_schema() {
    let out = vpr(&[
        "features",
        &fixture("images/box.png"),
        "--detector",
        "orb",
        "--json",
        "-",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stdout is JSON");
    // The full canonical spec, so a file says how it was made.
    assert!(v["detector"]
        .as_str()
        .is_some_and(|d| d.starts_with("orb:nfeatures=500,scale_factor=1.2,")));
    assert_eq!(
        (v["width"].as_u64(), v["height"].as_u64()),
        (Some(324), Some(223))
    );
    let kps = v["keypoints"].as_array().expect("keypoints array");
    assert!(!kps.is_empty());
    for field in ["x", "y", "size", "angle", "response", "octave", "class_id"] {
        assert!(kps[0][field].is_number(), "keypoint field {field}");
    }
    let d = &v["descriptors"];
    assert_eq!(d["type"], "u8");
    assert_eq!(d["cols"], 32);
    assert_eq!(d["rows"].as_u64(), Some(kps.len() as u64));
    let rows = d["data"].as_array().expect("data rows");
    assert_eq!(rows.len(), kps.len());
    assert!(rows
        .iter()
        .all(|r| r.as_array().is_some_and(|r| r.len() == 32)));
}

#[test]
fn features_gz_output_reads_back_as_the_same_features() {
    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("f.json.gz");
    let out = vpr(&[
        "features",
        &fixture("images/box.png"),
        "--detector",
        "fast",
        "--json",
        out_path.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let ours = vpr::features::json::FeatureFile::read(&out_path).unwrap();
    assert_eq!(ours.keypoints, common::reference("fast", "box").keypoints);
}

#[test]
fn audit_prints_the_report_and_exits_zero() {
    let dir = tempfile::tempdir().unwrap();
    let out = vpr(&[
        "audit",
        &fixture("images/box.png"),
        "--detector",
        "orb",
        "--reference",
        &json_reference(dir.path(), "orb", "box"),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["report"]["reference"], 453);
    assert_eq!(v["report"]["recall"], 1.0);
}

#[test]
fn audit_against_a_reference_of_another_image_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = vpr(&[
        "audit",
        &fixture("images/aero1.png"),
        "--detector",
        "orb",
        "--reference",
        &json_reference(dir.path(), "orb", "box"),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("box.json.gz") && !err.contains("panicked"),
        "{err}"
    );
}

#[test]
fn features_on_a_truncated_image_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(fixture("images/box.png")).unwrap();
    let bad = dir.path().join("truncated.png");
    std::fs::write(&bad, &bytes[..bytes.len() / 3]).unwrap();
    let out = vpr(&["features", bad.to_str().unwrap(), "--detector", "orb"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("truncated.png") && !err.contains("panicked"),
        "{err}"
    );
}
