//! AKAZE's stages against OpenCV's intermediate values
//! (`fixtures/opencv/akaze_stages/`, written by `tools/akaze_stages.py`).
//!
//! OpenCV's Python API exposes no AKAZE intermediate, so the script rebuilds
//! the scale space as `kaze/AKAZEFeatures.cpp` does, with cv2's own
//! primitives (GaussianBlur, Scharr, INTER_AREA, sepFilter2D) and numpy
//! float32 arithmetic for the inline code, and checks the rebuild against
//! `cv2.AKAZE_create()`'s keypoint responses. Each stage is asserted exact:
//! the level schedule (sizes, σ bit patterns, derivative scales, borders),
//! the contrast factor's bits, every FED step's bits, and the CRC-32 of
//! every evolution image `Lt` and response `Ldet`. When a CRC differs the
//! failure message gives the level's sum and largest value on both sides.

use flate2::read::GzDecoder;
use serde_json::Value;
use std::io::Read;
use std::path::PathBuf;
use vpr::features::akaze::scale_space::{build, fed_steps, level_specs};
use vpr::features::akaze::Diffusivity;
use vpr::image::float::FloatImage;
use vpr::image::load_gray;

const STAGE_IMAGES: [&str; 6] = ["aero1", "box", "graf1", "noise", "tiny24", "blank"];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures")
}

fn load(image: &str) -> Value {
    let path = root()
        .join("opencv/akaze_stages")
        .join(format!("{image}.json.gz"));
    let file = std::fs::File::open(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (run tools/akaze_stages.py)", path.display()));
    let mut text = String::new();
    GzDecoder::new(file).read_to_string(&mut text).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn summary(img: &FloatImage) -> (u32, f64, f64) {
    let bytes: Vec<u8> = img.data().iter().flat_map(|v| v.to_le_bytes()).collect();
    let sum = img.data().iter().map(|&v| f64::from(v)).sum();
    let max = img
        .data()
        .iter()
        .fold(0.0f64, |m, &v| m.max(f64::from(v).abs()));
    (crc32fast::hash(&bytes), sum, max)
}

fn u(v: &Value) -> u64 {
    v.as_u64().expect("an unsigned integer")
}

#[test]
fn schedule_contrast_fed_and_evolution_match_opencv() {
    let mut failures = Vec::new();
    for image in STAGE_IMAGES {
        let doc = load(image);
        let img = load_gray(root().join("images").join(format!("{image}.png"))).unwrap();
        let specs = level_specs(img.width(), img.height(), 4, 4);
        let levels = doc["levels"].as_array().unwrap();
        assert_eq!(specs.len(), levels.len(), "{image}: level count");
        for (s, l) in specs.iter().zip(levels) {
            assert_eq!(s.width as u64, u(&l["width"]), "{image}");
            assert_eq!(s.height as u64, u(&l["height"]), "{image}");
            assert_eq!(
                u64::from(s.esigma.to_bits()),
                u(&l["esigma_bits"]),
                "{image}: esigma"
            );
            assert_eq!(s.sigma_size as u64, u(&l["sigma_size"]), "{image}");
            assert_eq!(s.octave as u64, u(&l["octave"]), "{image}");
            assert_eq!(s.border as u64, u(&l["border"]), "{image}");
        }
        let fed = fed_steps(&specs);
        let ref_fed = doc["fed"].as_array().unwrap();
        assert_eq!(fed.len(), ref_fed.len(), "{image}: FED cycles");
        for (i, (ours, theirs)) in fed.iter().zip(ref_fed).enumerate() {
            let theirs: Vec<u32> = theirs
                .as_array()
                .unwrap()
                .iter()
                .map(|v| u(v) as u32)
                .collect();
            let ours: Vec<u32> = ours.iter().map(|v| v.to_bits()).collect();
            if ours != theirs {
                failures.push(format!(
                    "{image}: FED steps of level {} differ: {ours:?} vs {theirs:?}",
                    i + 1
                ));
            }
        }
        let (built, trace) = build(&img, &specs, Diffusivity::PmG2);
        if u64::from(trace.kcontrast.to_bits()) != u(&doc["kcontrast_bits"]) {
            failures.push(format!(
                "{image}: contrast factor {} differs",
                trace.kcontrast
            ));
        }
        for (what, key) in [("Lt", "lt"), ("Ldet", "ldet")] {
            for (i, (level, r)) in built.iter().zip(doc[key].as_array().unwrap()).enumerate() {
                let (crc, sum, max) = summary(if key == "lt" { &level.lt } else { &level.ldet });
                if u64::from(crc) != u(&r["crc32"]) {
                    failures.push(format!(
                        "{image}: {what} of level {i} differs: sum {sum} vs {}, max |v| {max} vs {}",
                        r["sum"], r["max_abs"]
                    ));
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "AKAZE stage failures:\n{}",
        failures.join("\n")
    );
}
