//! `vpr detectors`, run as a user runs it: the listing and its JSON come
//! from the registry's parameter tables.

mod common;

use std::process::Output;
use vpr::features::registry::REGISTRY;

fn vpr(args: &[&str]) -> Output {
    common::vpr_command().args(args).output().expect("vpr runs")
}

fn stdout(out: &Output) -> String {
    assert!(
        out.status.success(),
        "vpr failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout.clone()).expect("UTF-8")
}

#[test]
fn the_table_lists_every_detector_and_parameter() {
    let text = stdout(&vpr(&["detectors"]));
    let full = text.find("Detectors (keypoints and descriptors)").unwrap();
    let kp = text.find("Keypoint detectors (keypoints only)").unwrap();
    assert!(full < kp);
    for info in REGISTRY {
        let block = text
            .find(&format!("\n{} - ", info.name))
            .unwrap_or_else(|| panic!("no block for {}", info.name));
        assert_eq!(block > kp, info.default_words.is_none(), "{}", info.name);
        assert!(text.contains(&format!("reproduces {}", info.factory)));
        for p in (info.params)() {
            let row = text[block..]
                .lines()
                .find(|l| l.split_whitespace().next() == Some(p.key))
                .unwrap_or_else(|| panic!("no row for {}:{}", info.name, p.key));
            // The cells in order (a range may hold a space: `(1, 16]`).
            let range = p.kind.range();
            let mut rest = row;
            for cell in [p.key, p.kind.type_name(), &p.default, &range, p.opencv] {
                let at = rest
                    .find(&format!(" {cell} "))
                    .unwrap_or_else(|| panic!("`{cell}` not in order in `{row}`"));
                rest = &rest[at + cell.len() + 1..];
            }
            assert!(row.ends_with(p.doc), "{row}");
        }
    }
    // Spot checks against OpenCV's documented defaults and ranges.
    let orb_wta = text
        .lines()
        .find(|l| l.trim_start().starts_with("wta_k"))
        .unwrap();
    assert_eq!(
        orb_wta.split_whitespace().take(5).collect::<Vec<_>>(),
        ["wta_k", "int", "2", "2..=4", "WTA_K"]
    );
    assert!(text.contains("canonical spec: brisk:thresh=30,octaves=3,pattern_scale=1\n"));
    assert!(text.contains("study vocabulary: 2048 words"));
}

#[test]
fn one_detector_and_its_json() {
    let text = stdout(&vpr(&["detectors", "sift"]));
    assert!(text.starts_with("Detectors (keypoints and descriptors)\n\nsift - "));
    assert!(!text.contains("\norb - "));
    assert!(text.contains("reproduces cv2.SIFT_create"));
    assert!(text.contains("descriptor (defaults): float, 128 values"));

    let all: serde_json::Value =
        serde_json::from_str(&stdout(&vpr(&["detectors", "--json"]))).unwrap();
    let list = all["detectors"].as_array().unwrap();
    let names: Vec<&str> = list.iter().map(|d| d["name"].as_str().unwrap()).collect();
    let registry: Vec<&str> = REGISTRY.iter().map(|d| d.name).collect();
    assert_eq!(names, registry);
    let orb = &list[0];
    assert_eq!(orb["factory"], "cv2.ORB_create");
    assert_eq!(orb["kind"], "detector");
    assert_eq!(orb["descriptor"]["type"], "binary");
    assert_eq!(orb["descriptor"]["bytes"], 32);
    assert_eq!(orb["default_words"], 256);
    assert_eq!(
        orb["canonical"],
        "orb:nfeatures=500,scale_factor=1.2,nlevels=8,edge_threshold=31,first_level=0,wta_k=2,score_type=harris,patch_size=31,fast_threshold=20"
    );
    let p = |d: &serde_json::Value, k: &str| {
        d["params"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["key"] == k)
            .cloned()
            .unwrap()
    };
    let sf = p(orb, "scale_factor");
    assert_eq!(
        (sf["type"].as_str(), sf["opencv"].as_str()),
        (Some("f32"), Some("scaleFactor"))
    );
    assert_eq!(
        (
            sf["min"].as_f64(),
            sf["min_open"].as_bool(),
            sf["max"].as_f64()
        ),
        (Some(1.0), Some(true), Some(16.0))
    );
    assert_eq!(sf["default"], "1.2");
    let st = p(orb, "score_type");
    assert_eq!(st["choices"], serde_json::json!(["harris", "fast"]));
    let fast = list.iter().find(|d| d["name"] == "fast").unwrap();
    assert_eq!(fast["kind"], "keypoints");
    assert!(fast["descriptor"].is_null() && fast["default_words"].is_null());
    assert_eq!(p(fast, "threshold")["max"], 255);
    let akaze = list.iter().find(|d| d["name"] == "akaze").unwrap();
    let t = p(akaze, "threshold");
    assert!(t["min"].is_null() && t["max"].is_null(), "{t}");
    assert_eq!(t["range"], "finite");

    let one: serde_json::Value =
        serde_json::from_str(&stdout(&vpr(&["detectors", "agast", "--json"]))).unwrap();
    assert_eq!(one["detectors"].as_array().unwrap().len(), 1);
    assert_eq!(
        one["detectors"][0]["factory"],
        "cv2.AgastFeatureDetector_create"
    );
}

#[test]
fn an_unknown_detector_is_an_error() {
    let out = vpr(&["detectors", "kaze"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("unknown detector `kaze`") && err.contains("orb"),
        "{err}"
    );
}
