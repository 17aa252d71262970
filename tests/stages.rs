//! `vpr stages`: the pictures are the detectors' own buffers, and the pages
//! are well-formed with every image they reference present.
//!
//! "Same buffer" is checked against the stage tests' OpenCV values where
//! they exist (SIFT's Gaussian octave CRC-32s on `box.png`, shared with
//! `tests/sift_stages.rs` through `tests/common/stage_crcs.rs`; AKAZE's
//! `Lt`/`Ldet` CRC-32s in `fixtures/opencv/akaze_stages/`), and elsewhere
//! against what the detector itself returns (keypoints and descriptor
//! rows, which the parity tests compare with OpenCV bit for bit; BRISK's
//! layers against the `INTER_AREA` resize `tests/primitives.rs` checks).
#![cfg(feature = "stages")]

mod common;

use common::stage_crcs::{crc_f32, SIFT_BOX_OCTAVE0, SIFT_BOX_OCTAVE1_FIRST};
use std::path::Path;
use vpr::features::akaze::{Akaze, AkazeParams};
use vpr::features::orb::{Orb, OrbParams};
use vpr::features::sift::Sift;
use vpr::features::stages::{Content, Picture, Stages};
use vpr::features::{Descriptors, Detector};

fn picture<'a>(stages: &'a Stages, name: &str) -> &'a Picture {
    stages
        .stages
        .iter()
        .flat_map(|s| &s.pictures)
        .find(|p| p.name == name)
        .unwrap_or_else(|| panic!("{}: no picture {name}", stages.detector))
}

fn float_crc(p: &Picture) -> u32 {
    match &p.content {
        Content::Float { image, .. } => crc_f32(image.data()),
        other => panic!("{}: not a float picture: {other:?}", p.name),
    }
}

fn number<'a>(stages: &'a Stages, stage: usize, name: &str) -> &'a str {
    let s = &stages.stages[stage];
    s.numbers
        .iter()
        .find(|(k, _)| k == name)
        .map(|(_, v)| v.as_str())
        .unwrap_or_else(|| panic!("{}: no number `{name}`", s.title))
}

#[test]
fn sift_pictures_are_the_buffers_checked_against_opencv() {
    let img = common::fixture_image("box");
    let sift = Sift::default();
    let stages = sift.stages(&img).unwrap();
    assert_eq!(float_crc(picture(&stages, "base")), SIFT_BOX_OCTAVE0[0]);
    for (l, want) in SIFT_BOX_OCTAVE0.iter().enumerate() {
        let got = float_crc(picture(&stages, &format!("gauss_o0_l{l}")));
        assert_eq!(got, *want, "octave 0 image {l}");
    }
    assert_eq!(
        float_crc(picture(&stages, "gauss_o1_l0")),
        SIFT_BOX_OCTAVE1_FIRST
    );
    // The keypoints and the descriptor row shown are the detector's.
    let f = sift.detect_and_compute(&img).unwrap();
    assert_eq!(
        number(&stages, 3, "after the nfeatures cut"),
        f.keypoints.len().to_string()
    );
    let Descriptors::Float { data, .. } = &f.descriptors else {
        panic!("SIFT descriptors are float");
    };
    let Content::Grid { values, .. } = &picture(&stages, "descriptor").content else {
        panic!("the descriptor is a grid");
    };
    assert!(data.chunks_exact(128).any(|row| row == values.as_slice()));
    // Kept extrema + rejections = all extrema.
    let n = |k: &str| number(&stages, 3, k).parse::<usize>().unwrap();
    assert_eq!(
        n("kept")
            + n("rejected: unstable interpolation")
            + n("rejected: low contrast")
            + n("rejected: edge response"),
        n("26-neighbour extrema")
    );
    assert!(n("rejected: low contrast") > 0 && n("rejected: edge response") > 0);
}

#[test]
fn orb_pictures_are_the_detectors_levels_and_keypoints() {
    let img = common::fixture_image("box");
    let orb = Orb::new(OrbParams::default()).unwrap();
    let stages = orb.stages(&img).unwrap();
    let sizes = orb.level_sizes(img.width(), img.height());
    let mut prev: Option<vpr::image::GrayImage> = None;
    for (l, &(w, h)) in sizes.iter().enumerate() {
        let Content::Gray(level) = &picture(&stages, &format!("level{l}")).content else {
            panic!("level {l} is 8-bit");
        };
        assert_eq!((level.width(), level.height()), (w, h), "level {l}");
        // Level 0 is the input; each next one the INTER_LINEAR_EXACT
        // resize of the one below (tests/orb_stages.rs checks the resize
        // against OpenCV).
        let want = match &prev {
            None => img.clone(),
            Some(p) => vpr::image::resize::resize_linear_exact(p, w, h),
        };
        assert_eq!(level, &want, "level {l}");
        prev = Some(level.clone());
    }
    let f = orb.detect_and_compute(&img).unwrap();
    let kept: usize = (0..sizes.len())
        .map(|l| {
            let v = number(
                &stages,
                1,
                &format!("level {l}: FAST corners → kept by Harris (budget)"),
            );
            let (_, right) = v.split_once(" → ").unwrap();
            right.split(' ').next().unwrap().parse::<usize>().unwrap()
        })
        .sum();
    assert_eq!(kept, f.keypoints.len());
    let Descriptors::Binary { data, .. } = &f.descriptors else {
        panic!("ORB descriptors are binary");
    };
    let (name, hex) = stages.stages[3]
        .numbers
        .iter()
        .find(|(k, _)| k.starts_with("descriptor "))
        .unwrap();
    let i: usize = name["descriptor ".len()..].parse().unwrap();
    let want: String = data[i * 32..(i + 1) * 32]
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(hex, &want);
}

#[test]
fn akaze_pictures_are_the_lt_and_ldet_checked_against_opencv() {
    use std::io::Read;
    let path = common::fixtures().join("opencv/akaze_stages/box.json.gz");
    let mut text = String::new();
    flate2::read::GzDecoder::new(std::fs::File::open(&path).unwrap())
        .read_to_string(&mut text)
        .unwrap();
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    let img = common::fixture_image("box");
    let akaze = Akaze::new(AkazeParams::default()).unwrap();
    let stages = akaze.stages(&img).unwrap();
    for (key, stem) in [("lt", "lt"), ("ldet", "ldet")] {
        let want = doc[key].as_array().unwrap();
        assert!(!want.is_empty());
        for (i, r) in want.iter().enumerate() {
            let got = float_crc(picture(&stages, &format!("{stem}{i}")));
            assert_eq!(
                u64::from(got),
                r["crc32"].as_u64().unwrap(),
                "{key} of level {i}"
            );
        }
    }
    let k = f32::from_bits(u32::try_from(doc["kcontrast_bits"].as_u64().unwrap()).unwrap());
    assert_eq!(
        number(&stages, 0, "k (70th percentile of |∇L_σ|)"),
        k.to_string()
    );
    let f = akaze.detect_and_compute(&img).unwrap();
    assert_eq!(
        number(
            &stages,
            4,
            "keypoints after refinement and the max_points cut"
        ),
        f.keypoints.len().to_string()
    );
}

#[test]
fn surf_pictures_are_the_detectors_layers_and_responses() {
    use vpr::features::surf::Surf;
    let img = common::fixture_image("box");
    let surf = Surf::default();
    let stages = surf.stages(&img).unwrap();
    let f = surf.detect_and_compute(&img).unwrap();
    assert_eq!(
        number(&stages, 2, "kept after orientation (inside the image)"),
        f.keypoints.len().to_string()
    );
    // The Haar responses shown give back the keypoint's angle, which
    // tests/surf_stages.rs checks against OpenCV.
    let angle = number(&stages, 3, "angle recomputed from these responses");
    let (_, fields) = stages.stages[3]
        .numbers
        .iter()
        .find(|(k, _)| k.starts_with("keypoint "))
        .unwrap();
    assert!(
        fields.contains(&format!("angle {angle}°")),
        "{fields} vs {angle}"
    );
    // Integral image: its last entry is the sum of all pixels.
    let total: u64 = img.data().iter().map(|&v| u64::from(v)).sum();
    assert_eq!(number(&stages, 0, "total (last entry)"), total.to_string());
    // Octave 0 has n_octave_layers + 2 layers of filters 9, 15, 21, 27.
    for size in [9, 15, 21, 27] {
        picture(&stages, &format!("det_o0_s{size}"));
    }
}

#[test]
fn brisk_pictures_are_the_detectors_layers_and_keypoints() {
    use vpr::features::brisk::{Brisk, BriskParams};
    use vpr::image::resize::resize_area;
    let img = common::fixture_image("box");
    let brisk = Brisk::new(BriskParams::default()).unwrap();
    let stages = brisk.stages(&img).unwrap();
    // Layer 0 is the input, layer 1 its INTER_AREA reduction to 2/3, every
    // other the INTER_AREA halving of the layer two below
    // (tests/primitives.rs checks INTER_AREA against OpenCV).
    let mut layers: Vec<vpr::image::GrayImage> = Vec::new();
    for i in 0..6 {
        let Content::Gray(layer) = &picture(&stages, &format!("layer{i}")).content else {
            panic!("layer {i} is 8-bit");
        };
        let want = match i {
            0 => img.clone(),
            1 => resize_area(&img, 2 * (img.width() / 3), 2 * (img.height() / 3)),
            _ => {
                let src = &layers[i - 2];
                resize_area(src, src.width() / 2, src.height() / 2)
            }
        };
        assert_eq!(layer, &want, "layer {i}");
        let Content::Float { image: score, .. } = &picture(&stages, &format!("score{i}")).content
        else {
            panic!("score {i} is a float picture");
        };
        assert_eq!(
            (score.width(), score.height()),
            (want.width(), want.height())
        );
        layers.push(want);
    }
    // The keypoints and descriptor shown are those `detect_and_compute`
    // returns (tests/brisk_parity.rs checks them against OpenCV).
    let f = brisk.detect_and_compute(&img).unwrap();
    let refined: usize = number(&stages, 3, "keypoints refined (before the border cut)")
        .parse()
        .unwrap();
    assert_eq!(
        number(&stages, 5, "keypoints kept by the border cut"),
        format!("{} of {refined}", f.keypoints.len())
    );
    let kept: usize = (0..6)
        .map(|l| {
            let v = number(
                &stages,
                2,
                &format!("layer {l}: corners → 2-D maxima → 3-D maxima → kept"),
            );
            let counts: Vec<usize> = v.split(" → ").map(|c| c.parse().unwrap()).collect();
            assert!(counts.windows(2).all(|w| w[0] >= w[1]), "layer {l}: {v}");
            counts[3]
        })
        .sum();
    assert_eq!(kept, refined);
    // The refinement record is the keypoint the detector returned.
    let fields = number(&stages, 3, "refined keypoint");
    assert!(
        f.keypoints.iter().any(|k| fields
            == format!(
                "x {} y {} size {} response {}",
                k.x, k.y, k.size, k.response
            )),
        "{fields}"
    );
    let Descriptors::Binary { data, .. } = &f.descriptors else {
        panic!("BRISK descriptors are binary");
    };
    let (name, hex) = stages.stages[5]
        .numbers
        .iter()
        .find(|(k, _)| k.starts_with("descriptor "))
        .unwrap();
    let i: usize = name["descriptor ".len()..].parse().unwrap();
    let want: String = data[i * 64..(i + 1) * 64]
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(hex, &want);
    let (_, row) = stages.stages[4]
        .numbers
        .iter()
        .find(|(k, _)| k == &format!("keypoint {i}"))
        .unwrap();
    let k = f.keypoints[i];
    assert!(row.starts_with(&format!(
        "x {} y {} size {} angle {}°",
        k.x, k.y, k.size, k.angle
    )));
    for name in [
        "patch_below",
        "patch_here",
        "patch_above",
        "scale_parabola",
        "pattern_short_pairs",
        "pattern_long_pairs",
    ] {
        picture(&stages, name);
    }
}

/// Runs `vpr stages … --html` as `scripts/make_stage_pages.sh` does, checks
/// the page and the index, and that the committed page in `docs/stages/`
/// is the same, byte for byte.
fn page_is_well_formed(detector: &str) {
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = common::vpr_command()
        .current_dir(root)
        .args([
            "stages",
            "fixtures/images/box.png",
            "--detector",
            detector,
            "--out",
        ])
        .arg(dir.path())
        .arg("--html")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let page = dir.path().join(format!("{detector}.html"));
    let text = std::fs::read_to_string(&page).unwrap();
    let options = roxmltree::ParsingOptions {
        allow_dtd: true,
        ..roxmltree::ParsingOptions::default()
    };
    let doc = roxmltree::Document::parse_with_options(&text, options)
        .unwrap_or_else(|e| panic!("{detector}.html: {e}"));
    let images: Vec<&str> = doc
        .descendants()
        .filter(|n| n.has_tag_name("img"))
        .map(|n| n.attribute("src").expect("img src"))
        .collect();
    assert!(images.len() >= 4, "{detector}: {} images", images.len());
    for src in &images {
        assert!(!src.contains(".."), "{src}");
        assert!(dir.path().join(src).is_file(), "{detector}: missing {src}");
    }
    let steps = doc
        .descendants()
        .filter(|n| n.has_tag_name("section"))
        .count();
    let index_path = dir.path().join(detector).join("index.json");
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&index_path).unwrap()).unwrap();
    let stages = index["stages"].as_array().unwrap();
    assert_eq!(stages.len(), steps, "{detector}: a section per stage");
    let mut files = 0;
    for s in stages {
        assert!(
            s["opencv"].as_str().unwrap().contains(".cpp:")
                || s["opencv"].as_str().unwrap().contains(".hpp:")
        );
        assert!(s["parity"].as_str().unwrap().contains("tests/"));
        for p in s["pictures"].as_array().unwrap() {
            let file = p["file"].as_str().unwrap();
            assert!(
                Path::new(&dir.path().join(detector).join(file)).is_file(),
                "{file}"
            );
            assert!(p["mapping"]["kind"].is_string(), "{file}: mapping");
            files += 1;
        }
    }
    assert_eq!(
        files,
        images.len(),
        "{detector}: every indexed picture is on the page"
    );
    // The module doc's algorithm is on the page, its tables as tables.
    assert!(text.contains("<h3>Algorithm"), "{detector}");
    assert!(!text.contains("|---"), "{detector}: a raw Markdown table");
    committed_page_is_current(dir.path(), &root.join("docs/stages"), detector);
}

/// `docs/stages/<detector>.html` and every file of `docs/stages/<detector>/`
/// equal those just written to `fresh`, and there are no others.
fn committed_page_is_current(fresh: &Path, docs: &Path, detector: &str) {
    let regenerate = "run scripts/make_stage_pages.sh and commit docs/stages/";
    let files = |dir: &Path| -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap_or_else(|e| panic!("{}: {e}; {regenerate}", dir.display()))
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        names
    };
    let sub = Path::new(detector);
    let names = files(&fresh.join(sub));
    assert_eq!(names, files(&docs.join(sub)), "{detector}: {regenerate}");
    let html = format!("{detector}.html");
    for file in names
        .iter()
        .map(|n| sub.join(n))
        .chain([Path::new(&html).to_path_buf()])
    {
        let want = std::fs::read(fresh.join(&file)).unwrap();
        let got = std::fs::read(docs.join(&file)).unwrap_or_default();
        assert!(
            got == want,
            "docs/stages/{} differs: {regenerate}",
            file.display()
        );
    }
}

#[test]
fn pages_are_well_formed_and_complete() {
    for detector in ["orb", "brisk", "sift", "akaze", "surf"] {
        page_is_well_formed(detector);
    }
}
