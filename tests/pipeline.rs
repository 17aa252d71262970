//! Integration tests of the pipeline core: dictionary, VLAD, search, map
//! files and the evaluation runner, on crops of the fixture photographs.
//!
//! The registry detectors are tested elsewhere; here a small test-only
//! detector ([`PatchDetector`]) stands in so these tests exercise the
//! pipeline alone, with binary descriptors of ORB's width.

mod common;

use vpr::dataset::{Dataset, GroundTruth, ImageSource, MemorySource, QuerySequence};
use vpr::features::{DescriptorKind, Descriptors, Detector, Features, KeyPoint};
use vpr::image::{load_gray, GrayImage};
use vpr::map::{self, Map, MapParams};
use vpr::vocab::{BinaryMode, Vocabulary};
use vpr::Result;

/// Half-side of the neighbourhood a keypoint must be the strict maximum of.
const NMS_RADIUS: usize = 2;
/// Patch half-width and half-height, pixels (32 samples on a 2-pixel
/// lattice: 8 × 4 over 16 × 8 pixels).
const HALF_W: usize = 8;
const HALF_H: usize = 4;
/// Patches whose gray range is below this are skipped (flat regions).
const MIN_RANGE: u8 = 24;

/// A test-only detector: keypoints at strict local maxima of the gray
/// level whose patch is not flat (so they follow the content when the image
/// shifts); the descriptor is 32 bytes, the patch subsampled every 2 pixels.
struct PatchDetector;

impl Detector for PatchDetector {
    fn name(&self) -> &'static str {
        "patch"
    }

    fn spec(&self) -> String {
        "patch".into()
    }

    fn descriptor(&self) -> Option<DescriptorKind> {
        Some(DescriptorKind::Binary { bytes: 32 })
    }

    fn detect(&self, image: &GrayImage) -> Result<Vec<KeyPoint>> {
        Ok(self.detect_and_compute(image)?.keypoints)
    }

    fn detect_and_compute(&self, image: &GrayImage) -> Result<Features> {
        let mut keypoints = Vec::new();
        let mut data = Vec::new();
        let (w, h) = (image.width(), image.height());
        let m = HALF_W.max(NMS_RADIUS);
        for y in m..h.saturating_sub(m) {
            for x in m..w.saturating_sub(m) {
                let v = image.get(x, y);
                let is_max = (y - NMS_RADIUS..=y + NMS_RADIUS).all(|yy| {
                    (x - NMS_RADIUS..=x + NMS_RADIUS)
                        .all(|xx| (xx, yy) == (x, y) || image.get(xx, yy) < v)
                });
                if !is_max {
                    continue;
                }
                let mut d = Vec::with_capacity(32);
                for yy in (y - HALF_H..y + HALF_H).step_by(2) {
                    for xx in (x - HALF_W..x + HALF_W).step_by(2) {
                        d.push(image.get(xx, yy));
                    }
                }
                let (lo, hi) = (d.iter().min().unwrap(), d.iter().max().unwrap());
                if hi - lo < MIN_RANGE {
                    continue;
                }
                data.extend_from_slice(&d);
                keypoints.push(KeyPoint {
                    x: x as f32,
                    y: y as f32,
                    size: (2 * HALF_W) as f32,
                    angle: -1.0,
                    response: f32::from(hi - lo),
                    octave: 0,
                    class_id: -1,
                });
            }
        }
        Ok(Features {
            keypoints,
            descriptors: Descriptors::Binary { cols: 32, data },
        })
    }

    fn compute(&self, image: &GrayImage, _keypoints: &[KeyPoint]) -> Result<Features> {
        self.detect_and_compute(image)
    }
}

fn fixture(name: &str) -> GrayImage {
    let path = format!("{}/fixtures/images/{name}.png", env!("CARGO_MANIFEST_DIR"));
    load_gray(&path).unwrap_or_else(|e| panic!("fixture missing: {e}"))
}

fn crop(img: &GrayImage, x: usize, y: usize, w: usize, h: usize) -> GrayImage {
    let data = (y..y + h)
        .flat_map(|r| img.row(r)[x..x + w].to_vec())
        .collect();
    GrayImage::from_vec(w, h, data).unwrap()
}

/// Windows of `size` along a row of `img`, every `stride` pixels from `x0`.
fn strip(img: &GrayImage, x0: usize, stride: usize, count: usize, tag: &str) -> MemorySource {
    MemorySource {
        images: (0..count)
            .map(|i| {
                let x = x0 + i * stride;
                (format!("{tag}{i:03}"), crop(img, x, 100, 96, 96))
            })
            .collect(),
    }
}

fn training() -> MemorySource {
    let mut images = Vec::new();
    for name in ["baboon", "building", "graf1", "box_in_scene"] {
        let img = fixture(name);
        for (i, (x, y)) in [(0, 0), (150, 120), (200, 200)].into_iter().enumerate() {
            images.push((format!("{name}-{i}"), crop(&img, x, y, 120, 120)));
        }
    }
    MemorySource { images }
}

fn params(words: usize) -> MapParams {
    MapParams {
        words,
        ..MapParams::defaults_for("patch", 256)
    }
}

/// A map of 12 windows of aero1, built with a 32-word dictionary.
fn small_map() -> Map {
    let p = params(32);
    let vocab = map::train_vocabulary(&p, &PatchDetector, &training()).unwrap();
    let reference = strip(&fixture("aero1"), 0, 45, 12, "ref");
    Map::build(&p, vocab, &PatchDetector, &reference).unwrap()
}

fn brute(map: &Map, q: &[f32], k: usize) -> Vec<(usize, f32)> {
    let mut all: Vec<(usize, f32)> = (0..map.len())
        .map(|i| {
            let d: f64 = map
                .vlad(i)
                .iter()
                .zip(q)
                .map(|(&a, &b)| (f64::from(a) - f64::from(b)).powi(2))
                .sum();
            (i, d.sqrt() as f32)
        })
        .collect();
    all.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    all.truncate(k);
    all
}

#[test]
fn map_round_trips_through_a_file() {
    let map = small_map();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.vprmap");
    map.save(&path).unwrap();
    let back = Map::load(&path).unwrap();
    assert_eq!(back, map);
    let q = crop(&fixture("aero1"), 93, 102, 96, 96);
    assert_eq!(
        back.query(&PatchDetector, &q, 5).unwrap().ranked,
        map.query(&PatchDetector, &q, 5).unwrap().ranked
    );
}

#[test]
fn damaged_map_files_are_clear_errors() {
    let map = small_map();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.vprmap");
    map.save(&path).unwrap();
    let good = std::fs::read(&path).unwrap();
    let bad = dir.path().join("bad.vprmap");
    let load_err = |bytes: &[u8]| {
        std::fs::write(&bad, bytes).unwrap();
        let e = Map::load(&bad).unwrap_err();
        assert!(matches!(e, vpr::Error::Format { .. }), "{e:?}");
        let msg = e.to_string();
        assert!(msg.contains("bad.vprmap"), "{msg}");
        msg
    };
    let m = load_err(&good[..good.len() / 2]);
    assert!(m.contains("truncated"), "{m}");
    let m = load_err(&good[..5]);
    assert!(m.contains("truncated"), "{m}");
    let mut flipped = good.clone();
    flipped[good.len() / 3] ^= 0x01;
    let m = load_err(&flipped);
    assert!(m.contains("checksum"), "{m}");
    let mut version = good.clone();
    version[8] = 99;
    let m = load_err(&version);
    assert!(m.contains("version 99"), "{m}");
    let mut magic = good.clone();
    magic[0] = b'X';
    let m = load_err(&magic);
    assert!(m.contains("magic"), "{m}");
    let m = load_err(b"");
    assert!(m.contains("truncated"), "{m}");
}

#[test]
fn vocabulary_file_round_trips_and_is_not_a_map() {
    let p = params(16);
    let vocab = map::train_vocabulary(&p, &PatchDetector, &training()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("v.vprvoc");
    map::save_vocabulary(&path, &p, &vocab).unwrap();
    let (p2, v2) = map::load_vocabulary(&path).unwrap();
    assert_eq!((p2, v2), (p, vocab));
    let e = Map::load(&path).unwrap_err().to_string();
    assert!(e.contains("vocabulary file, not a map"), "{e}");
}

#[test]
fn kmeans_is_identical_on_one_and_two_threads() {
    let p = MapParams {
        max_training: Some(3000),
        ..params(48)
    };
    let on = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| map::train_vocabulary(&p, &PatchDetector, &training()).unwrap())
    };
    let (a, b) = (on(1), on(2));
    assert_eq!(a.words(), 48);
    let bits = |v: &Vocabulary| {
        v.centroids()
            .iter()
            .map(|c| c.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a), bits(&b));
}

#[test]
fn map_building_is_identical_on_one_and_two_threads() {
    let on = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(small_map)
    };
    assert_eq!(on(1), on(2));
}

#[test]
fn vlads_have_unit_norm_or_are_flagged_empty() {
    let p = params(32);
    let vocab = map::train_vocabulary(&p, &PatchDetector, &training()).unwrap();
    let mut reference = strip(&fixture("aero3"), 10, 60, 6, "ref");
    reference
        .images
        .push(("blank".into(), crop(&fixture("blank"), 0, 0, 96, 96)));
    let map = Map::build(&p, vocab, &PatchDetector, &reference).unwrap();
    for i in 0..map.len() {
        let norm: f64 = map
            .vlad(i)
            .iter()
            .map(|&v| f64::from(v).powi(2))
            .sum::<f64>()
            .sqrt();
        if map.empty_flags()[i] {
            assert!(map.vlad(i).iter().all(|&v| v == 0.0));
        } else {
            assert!((norm - 1.0).abs() < 1e-5, "image {i}: norm {norm}");
        }
    }
    assert_eq!(
        map.empty_flags(),
        &[false, false, false, false, false, false, true]
    );
    // The empty reference is never returned, even to a query it would
    // otherwise beat every true match for (distance 1).
    assert_eq!(map.searchable(), &[0, 1, 2, 3, 4, 5]);
    let q = crop(&fixture("aero3"), 13, 100, 96, 96);
    let loc = map.query(&PatchDetector, &q, 7).unwrap();
    assert_eq!(loc.ranked.len(), 6);
    assert!(loc.ranked.iter().all(|r| r.index != 6));
    let blank = crop(&fixture("blank"), 0, 0, 96, 96);
    let loc = map.query(&PatchDetector, &blank, 3).unwrap();
    assert!(loc.empty);
    assert_eq!(loc.keypoints, 0);
    // Every reference is at distance ‖v‖ = 1 (to f32 rounding of the norm).
    assert_eq!(loc.ranked.len(), 3);
    assert!(loc
        .ranked
        .iter()
        .all(|r| (r.distance - 1.0).abs() < 1e-6 && r.index != 6));
    // Saved and loaded, the map keeps the exclusion.
    let dir = tempfile::tempdir().unwrap();
    map.save(dir.path().join("e.vprmap")).unwrap();
    assert_eq!(Map::load(dir.path().join("e.vprmap")).unwrap(), map);
}

#[test]
fn queries_equal_brute_force_and_find_their_place() {
    let map = small_map();
    let aero = fixture("aero1");
    let mut correct = 0;
    for i in 0..map.len() {
        // Shift each reference window by a few pixels.
        let q = crop(&aero, i * 45 + 3, 102, 96, 96);
        let loc = map.query(&PatchDetector, &q, 4).unwrap();
        assert!(!loc.empty && loc.keypoints > 0);
        let got: Vec<(usize, f32)> = loc.ranked.iter().map(|r| (r.index, r.distance)).collect();
        let want = brute(
            &map,
            &vpr::vlad::encode(
                map.vocabulary(),
                &PatchDetector.detect_and_compute(&q).unwrap().descriptors,
                &map.params().vlad(),
            )
            .unwrap()
            .values,
            4,
        );
        assert_eq!(
            got.iter().map(|g| g.0).collect::<Vec<_>>(),
            want.iter().map(|w| w.0).collect::<Vec<_>>()
        );
        for (g, w) in got.iter().zip(&want) {
            assert!((g.1 - w.1).abs() < 1e-5, "{g:?} vs {w:?}");
        }
        assert_eq!(loc.ranked[0].name, map.names()[loc.ranked[0].index]);
        correct += usize::from(loc.ranked[0].index == i);
    }
    // A 3-pixel shift of a 96-pixel window: most windows find themselves.
    assert!(
        correct >= 9,
        "only {correct} of {} windows found",
        map.len()
    );
    // A reference image itself is at distance 0, rank 1.
    let r0 = crop(&aero, 0, 100, 96, 96);
    let loc = map.query(&PatchDetector, &r0, 1).unwrap();
    assert_eq!((loc.ranked[0].index, loc.ranked[0].distance), (0, 0.0));
}

#[test]
fn bits_mode_builds_a_256_dim_vocabulary() {
    let p = MapParams {
        binary_mode: BinaryMode::Bits,
        ..params(16)
    };
    let vocab = map::train_vocabulary(&p, &PatchDetector, &training()).unwrap();
    assert_eq!(vocab.dim(), 256);
    assert!(vocab.centroids().iter().all(|&c| (0.0..=1.0).contains(&c)));
    let reference = strip(&fixture("aero1"), 0, 90, 3, "ref");
    let map = Map::build(&p, vocab, &PatchDetector, &reference).unwrap();
    assert_eq!(map.vlad_dim(), 16 * 256);
}

#[test]
fn too_few_descriptors_is_an_error_naming_the_count() {
    let one = MemorySource {
        images: vec![("a".into(), crop(&fixture("baboon"), 0, 0, 40, 20))],
    };
    let e = map::train_vocabulary(&params(256), &PatchDetector, &one)
        .unwrap_err()
        .to_string();
    assert!(e.contains("fewer than the 256 words"), "{e}");
    let blank = MemorySource {
        images: vec![("b".into(), fixture("blank"))],
    };
    let e = map::train_vocabulary(&params(8), &PatchDetector, &blank)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no descriptor"), "{e}");
    let vocab = map::train_vocabulary(&params(8), &PatchDetector, &training()).unwrap();
    let e = Map::build(&params(8), vocab, &PatchDetector, &blank)
        .unwrap_err()
        .to_string();
    assert!(e.contains("none of the 1 reference images"), "{e}");
}

#[test]
fn unknown_detectors_are_rejected() {
    assert!(MapParams::for_detector("nope").is_err());
    assert!(MapParams::for_detector("patch").is_err());
}

#[test]
fn querying_with_another_detector_is_an_error() {
    struct Other;
    impl Detector for Other {
        fn name(&self) -> &'static str {
            "other"
        }
        fn spec(&self) -> String {
            "other:k=1".into()
        }
        fn descriptor(&self) -> Option<DescriptorKind> {
            PatchDetector.descriptor()
        }
        fn detect(&self, image: &GrayImage) -> Result<Vec<KeyPoint>> {
            PatchDetector.detect(image)
        }
        fn detect_and_compute(&self, image: &GrayImage) -> Result<Features> {
            PatchDetector.detect_and_compute(image)
        }
        fn compute(&self, image: &GrayImage, k: &[KeyPoint]) -> Result<Features> {
            PatchDetector.compute(image, k)
        }
    }
    let map = small_map();
    let q = crop(&fixture("aero1"), 0, 100, 96, 96);
    let e = map.query(&Other, &q, 3).unwrap_err().to_string();
    assert!(
        e.contains("built with `patch`; the query detector is `other:k=1`"),
        "{e}"
    );
}

fn dataset() -> Dataset {
    let aero = fixture("aero1");
    let queries = strip(&aero, 4, 45, 8, "q");
    let truth = GroundTruth {
        matches: (0..8).map(|i| vec![i]).collect(),
    };
    Dataset {
        name: "crops".into(),
        training: Box::new(training()),
        reference: Box::new(strip(&aero, 0, 45, 10, "ref")),
        queries: vec![QuerySequence {
            name: "shift4".into(),
            angle_deg: Some(0.0),
            images: Box::new(queries),
            ground_truth: truth,
        }],
    }
}

#[test]
fn eval_run_records_every_query() {
    let ds = dataset();
    let runs = vpr::pipeline::run(&ds, &params(32), &PatchDetector).unwrap();
    assert_eq!(runs.len(), 1);
    let r = &runs[0];
    assert_eq!(
        (r.detector.as_str(), r.query.as_str(), r.words, r.references),
        ("patch", "shift4", 32, 10)
    );
    assert_eq!(r.records.len(), 8);
    for (i, rec) in r.records.iter().enumerate() {
        assert_eq!(rec.query, format!("q{i:03}"));
        assert_eq!(rec.truth, vec![i]);
        assert_eq!(rec.ranked.len(), 10);
        assert!(rec.ranked.windows(2).all(|w| w[0].1 <= w[1].1));
        assert!(rec.keypoints > 0 && !rec.empty);
        assert!(rec.extract_ms >= 0.0 && rec.vlad_ms >= 0.0 && rec.search_ms >= 0.0);
    }
    let top1 = r
        .records
        .iter()
        .enumerate()
        .filter(|(i, rec)| rec.ranked[0].0 == *i)
        .count();
    assert!(top1 >= 6, "only {top1} of 8 queries found at rank 1");
}

#[test]
fn eval_run_rejects_inconsistent_ground_truth() {
    let mut ds = dataset();
    ds.queries[0].ground_truth.matches.pop();
    let e = vpr::pipeline::run(&ds, &params(32), &PatchDetector).unwrap_err();
    assert!(
        e.to_string().contains("8 images but ground truth for 7"),
        "{e}"
    );
    let mut ds = dataset();
    ds.queries[0].ground_truth.matches[0] = vec![10];
    let e = vpr::pipeline::run(&ds, &params(32), &PatchDetector).unwrap_err();
    assert!(e.to_string().contains("names reference 10"), "{e}");
}

/// Training and building run on the calling pool, queries on the one-thread
/// query thread: the rankings, distances and counts do not depend on the
/// thread count, only the times do.
#[test]
fn eval_run_gives_the_same_records_on_any_thread_count() {
    let ds = dataset();
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let runs = pool
            .install(|| vpr::pipeline::run(&ds, &params(32), &PatchDetector))
            .unwrap();
        runs[0]
            .records
            .iter()
            .map(|r| (r.query.clone(), r.ranked.clone(), r.keypoints, r.empty))
            .collect::<Vec<_>>()
    };
    let one = on(1);
    assert_eq!(one.len(), 8);
    assert_eq!(on(3), one);
}

/// Of several failing query images the first in sequence order is named.
#[test]
fn eval_run_names_the_first_failing_query() {
    struct Flaky(MemorySource);
    impl ImageSource for Flaky {
        fn len(&self) -> usize {
            self.0.len()
        }
        fn name(&self, i: usize) -> String {
            self.0.name(i)
        }
        fn load(&self, i: usize) -> Result<GrayImage> {
            if i >= 5 {
                Err(vpr::Error::format(format!("q{i}.png"), "cannot decode"))
            } else {
                self.0.load(i)
            }
        }
    }
    let mut ds = dataset();
    let aero = fixture("aero1");
    ds.queries[0].images = Box::new(Flaky(strip(&aero, 4, 45, 8, "q")));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap();
    let e = pool
        .install(|| vpr::pipeline::run(&ds, &params(32), &PatchDetector))
        .unwrap_err()
        .to_string();
    assert!(e.contains("q5.png"), "{e}");
}

#[test]
fn a_failing_reference_image_is_reported_by_name() {
    struct Broken;
    impl ImageSource for Broken {
        fn len(&self) -> usize {
            3
        }
        fn name(&self, i: usize) -> String {
            format!("img{i}")
        }
        fn load(&self, i: usize) -> Result<GrayImage> {
            if i == 0 {
                Ok(crop(&fixture("aero1"), 0, 0, 96, 96))
            } else {
                Err(vpr::Error::format(format!("img{i}.png"), "cannot decode"))
            }
        }
    }
    let p = params(16);
    let vocab = map::train_vocabulary(&p, &PatchDetector, &training()).unwrap();
    let e = Map::build(&p, vocab, &PatchDetector, &Broken)
        .unwrap_err()
        .to_string();
    assert!(e.contains("img1.png"), "{e}");
}

fn vpr(args: &[&str]) -> (i32, String, String) {
    let out = common::vpr_command().args(args).output().expect("runs vpr");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn cli_reports_bad_map_files_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let map_path = dir.path().join("m.vprmap");
    small_map().save(&map_path).unwrap();
    let image = format!("{}/fixtures/images/box.png", env!("CARGO_MANIFEST_DIR"));
    let bytes = std::fs::read(&map_path).unwrap();
    let cut = dir.path().join("cut.vprmap");
    std::fs::write(&cut, &bytes[..bytes.len() - 9]).unwrap();
    let (code, _, err) = vpr(&["query", cut.to_str().unwrap(), &image]);
    assert_eq!(code, 1);
    assert!(
        err.contains("cut.vprmap") && err.contains("truncated"),
        "{err}"
    );
    let missing = dir.path().join("none.vprmap");
    let (code, _, err) = vpr(&["query", missing.to_str().unwrap(), &image]);
    assert_eq!(code, 1);
    assert!(err.contains("none.vprmap"), "{err}");
    // A map built with a detector this build does not have is refused clearly.
    let (code, _, err) = vpr(&["query", map_path.to_str().unwrap(), &image]);
    assert_eq!(code, 1);
    assert!(err.contains("unknown detector `patch`"), "{err}");
}

#[test]
fn cli_rejects_bad_arguments() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let out = dir.path().join("v").to_str().unwrap().to_string();
    let (code, _, err) = vpr(&["vocab", "--detector", "nope", "--images", d, "--out", &out]);
    assert_eq!(code, 1);
    assert!(err.contains("unknown detector `nope`"), "{err}");
    let (code, _, err) = vpr(&["map", "--detector", "orb", "--images", d, "--out", &out]);
    assert_ne!(code, 0);
    assert!(
        err.contains("--vocab") || err.contains("--training"),
        "{err}"
    );
    let (code, _, err) = vpr(&["map", "--images", d, "--vocab", &out, "--out", &out]);
    assert_eq!(code, 1);
    assert!(err.contains(&out), "{err}");
    for cmd in ["vocab", "map", "query"] {
        let (code, text, _) = vpr(&[cmd, "--help"]);
        assert_eq!(code, 0);
        assert!(text.contains("Usage"), "{text}");
    }
}

/// Rewrites a container file (magic, version, length, payload, CRC-32) as
/// format version 1, whose parameters name the detector by its bare name.
fn as_format_1(file: &[u8], bare_name: &str) -> Vec<u8> {
    let json_len = u64::from_le_bytes(file[20..28].try_into().unwrap()) as usize;
    let json = std::str::from_utf8(&file[28..28 + json_len]).unwrap();
    let mut params: serde_json::Value = serde_json::from_str(json).unwrap();
    params["detector"] = bare_name.into();
    let json = params.to_string();
    let rest = &file[28 + json_len..file.len() - 4];
    let mut payload = (json.len() as u64).to_le_bytes().to_vec();
    payload.extend_from_slice(json.as_bytes());
    payload.extend_from_slice(rest);
    let mut out = file[..8].to_vec();
    out.extend_from_slice(&1u32.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&payload);
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// Files of format 1 (before detector specs) stored a bare detector name,
/// which meant OpenCV's defaults: they are still read, as the canonical spec
/// of those defaults, and a query with another configuration is refused.
#[test]
fn format_1_files_are_read_as_default_specs() {
    let p = MapParams {
        words: 4,
        ..MapParams::for_detector("orb").unwrap()
    };
    let x: Vec<f32> = (0..64 * 32).map(|i| ((i * 37) % 255) as f32).collect();
    let vocab = Vocabulary::train(&x, 32, &p.kmeans()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("v.vprvoc");
    map::save_vocabulary(&path, &p, &vocab).unwrap();
    let v1 = as_format_1(&std::fs::read(&path).unwrap(), "orb");
    assert_eq!(&v1[8..12], &1u32.to_le_bytes());
    std::fs::write(&path, v1).unwrap();
    let (p1, v) = map::load_vocabulary(&path).unwrap();
    assert_eq!(v, vocab);
    assert_eq!(
        p1.detector,
        vpr::features::registry::canonical("orb").unwrap()
    );
    assert_eq!(p1, p);
}

#[test]
fn a_map_refuses_a_query_detector_with_other_parameters() {
    let p = MapParams {
        words: 8,
        ..MapParams::for_detector("orb:nfeatures=200").unwrap()
    };
    let detector = vpr::features::detector(&p.detector).unwrap();
    let refs = MemorySource {
        images: (0..3)
            .map(|i| {
                (
                    format!("r{i}"),
                    crop(&fixture("aero1"), 40 * i, 0, 160, 120),
                )
            })
            .collect(),
    };
    let vocab = map::train_vocabulary(&p, detector.as_ref(), &refs).unwrap();
    let map = Map::build(&p, vocab, detector.as_ref(), &refs).unwrap();
    let other = vpr::features::detector("orb:nfeatures=300").unwrap();
    let e = map
        .query(other.as_ref(), &refs.images[0].1, 1)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("nfeatures=200") && e.contains("nfeatures=300"),
        "{e}"
    );
    assert!(map.query(detector.as_ref(), &refs.images[0].1, 1).is_ok());
}
