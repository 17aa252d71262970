//! The shared image primitives against OpenCV 4.10, bit for bit.
//!
//! The references in `fixtures/opencv/primitives/*.json.gz` were written by
//! `tools/gen_primitives.py` (cv2 4.10.0, `setNumThreads(1)`,
//! `setUseOptimized(False)`) from crops of `resize_src.png`, from 1×1 to the
//! whole 64×48 photo crop, for every border mode the detectors use. Every
//! comparison is exact: small outputs value by value (a failure names the
//! pixel), large ones by the CRC-32 of each row (a failure names the row).
//! A missing fixture is a failure, never a skip.

mod common;

use serde_json::Value;
use std::path::PathBuf;
use vpr::image::border::BorderMode;
use vpr::image::deriv;
use vpr::image::filter_f32::sep_filter2d;
use vpr::image::float::FloatImage;
use vpr::image::integral::Integral;
use vpr::image::{load_gray, GrayImage};

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/opencv/primitives")
}

/// The cases of one fixture file.
fn cases(file: &str) -> Vec<Value> {
    let p = dir().join(file);
    let f =
        std::fs::File::open(&p).unwrap_or_else(|e| panic!("missing fixture {}: {e}", p.display()));
    let doc: Value = serde_json::from_reader(flate2::read::GzDecoder::new(f))
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let v = doc.as_array().expect("a list of cases").clone();
    assert!(!v.is_empty(), "{file}: no cases");
    v
}

fn source() -> GrayImage {
    load_gray(dir().join("resize_src.png")).expect("missing fixture resize_src.png")
}

/// The 8-bit crop `[x, y, w, h]` of the source named by a case.
fn crop_u8(case: &Value) -> GrayImage {
    let c: Vec<usize> = case["crop"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    let src = source();
    let data = (c[1]..c[1] + c[3])
        .flat_map(|y| src.row(y)[c[0]..c[0] + c[2]].to_vec())
        .collect();
    GrayImage::from_vec(c[2], c[3], data).unwrap()
}

/// The float crop: `(v − 100) / 7` in `f32`, as the generator computes it.
fn crop_f32(case: &Value) -> FloatImage {
    let g = crop_u8(case);
    let data = g.data().iter().map(|&v| (v as f32 - 100.0) / 7.0).collect();
    FloatImage::from_vec(g.width(), g.height(), data).unwrap()
}

/// One output value: its exact identity (integer value or IEEE bits) and
/// its little-endian bytes.
trait Cell: Copy + std::fmt::Debug {
    const DTYPE: &'static str;
    fn key(self) -> i128;
    fn le(self, out: &mut Vec<u8>);
}

macro_rules! int_cell {
    ($t:ty, $name:literal) => {
        impl Cell for $t {
            const DTYPE: &'static str = $name;
            fn key(self) -> i128 {
                self as i128
            }
            fn le(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
        }
    };
}
int_cell!(u8, "u8");
int_cell!(i16, "i16");
int_cell!(i32, "i32");

impl Cell for f32 {
    const DTYPE: &'static str = "f32";
    fn key(self) -> i128 {
        self.to_bits() as i128
    }
    fn le(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}

impl Cell for f64 {
    const DTYPE: &'static str = "f64";
    fn key(self) -> i128 {
        self.to_bits() as i128
    }
    fn le(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}

/// Asserts that `got` (`w × h`, row-major) equals the reference record `rec`.
fn check<T: Cell>(what: &str, rec: &Value, w: usize, h: usize, got: &[T]) {
    assert_eq!(rec["dtype"].as_str(), Some(T::DTYPE), "{what}: output type");
    let (rw, rh) = (
        rec["width"].as_u64().unwrap() as usize,
        rec["height"].as_u64().unwrap() as usize,
    );
    assert_eq!((w, h), (rw, rh), "{what}: output size");
    assert_eq!(got.len(), w * h, "{what}: output length");
    if let Some(data) = rec["data"].as_array() {
        for (i, (g, want)) in got.iter().zip(data).enumerate() {
            let want = want
                .as_i64()
                .map(i128::from)
                .or(want.as_u64().map(i128::from))
                .unwrap();
            assert_eq!(
                g.key(),
                want,
                "{what}: differs at (x {}, y {}): got {:?}",
                i % w.max(1),
                i / w.max(1),
                g
            );
        }
        assert_eq!(data.len(), got.len(), "{what}: reference length");
    } else {
        let crcs = rec["rows_crc32"].as_array().expect("data or rows_crc32");
        assert_eq!(crcs.len(), h, "{what}: reference rows");
        for (y, want) in crcs.iter().enumerate() {
            let mut bytes = Vec::new();
            got[y * w..(y + 1) * w]
                .iter()
                .for_each(|v| v.le(&mut bytes));
            assert_eq!(
                crc32fast::hash(&bytes) as u64,
                want.as_u64().unwrap(),
                "{what}: row {y} differs (first values {:?})",
                &got[y * w..(y * w + 4).min((y + 1) * w)]
            );
        }
    }
}

fn name(case: &Value) -> String {
    let mut c = case.as_object().unwrap().clone();
    c.retain(|k, _| !k.starts_with("out"));
    serde_json::to_string(&c).unwrap()
}

#[test]
fn integral_matches_opencv() {
    for case in cases("integral.json.gz") {
        let img = crop_u8(&case);
        let what = name(&case);
        let ii = Integral::with_squares(&img);
        let (w, h) = (ii.width(), ii.height());
        check(&format!("{what} sum"), &case["out"], w, h, ii.sums());
        check(
            &format!("{what} sqsum"),
            &case["out_sq"],
            w,
            h,
            ii.sq_sums().unwrap(),
        );
        assert_eq!(Integral::new(&img).sums(), ii.sums());
    }
}

#[test]
fn resize_area_matches_opencv() {
    for case in cases("resize_area.json.gz") {
        let what = name(&case);
        let size: Vec<usize> = case["size"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as usize)
            .collect();
        let (w, h) = (size[0], size[1]);
        if case["input"] == "u8" {
            let got = vpr::image::resize::resize_area(&crop_u8(&case), w, h);
            check(&what, &case["out"], w, h, got.data());
        } else {
            let got = vpr::image::resize_f32::resize_area_f32(&crop_f32(&case), w, h);
            check(&what, &case["out"], w, h, got.data());
        }
    }
}

fn border(case: &Value) -> BorderMode {
    match case["border"].as_str().unwrap() {
        "reflect101" => BorderMode::Reflect101,
        "replicate" => BorderMode::Replicate,
        "constant" => BorderMode::Constant(0),
        "reflect" => BorderMode::Reflect,
        other => panic!("unknown border {other}"),
    }
}

fn f32_bits(v: &Value) -> Vec<f32> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|b| f32::from_bits(b.as_u64().unwrap() as u32))
        .collect()
}

#[test]
fn sobel_and_scharr_match_opencv() {
    for case in cases("deriv.json.gz") {
        let what = name(&case);
        let (dx, dy) = (
            case["dx"].as_u64().unwrap() as usize,
            case["dy"].as_u64().unwrap() as usize,
        );
        let ksize = case["ksize"].as_i64().unwrap() as i32;
        let scale = case["scale"].as_f64().unwrap();
        let delta = case["delta"].as_f64().unwrap();
        let b = border(&case);
        let scharr = case["op"] == "scharr";
        if case["input"] == "u8" {
            let img = crop_u8(&case);
            let got = if scharr {
                deriv::scharr_u8(&img, dx, dy, scale, delta, b)
            } else {
                deriv::sobel_u8(&img, dx, dy, ksize, scale, delta, b)
            }
            .unwrap_or_else(|e| panic!("{what}: {e}"));
            check(&what, &case["out"], got.width(), got.height(), got.data());
        } else {
            let img = crop_f32(&case);
            let got = if scharr {
                deriv::scharr_f32(&img, dx, dy, scale, delta, b)
            } else {
                deriv::sobel_f32(&img, dx, dy, ksize, scale, delta, b)
            }
            .unwrap_or_else(|e| panic!("{what}: {e}"));
            check(&what, &case["out"], got.width(), got.height(), got.data());
        }
    }
}

#[test]
fn sep_filter2d_matches_opencv() {
    for case in cases("sep_filter.json.gz") {
        let what = name(&case);
        let (kx, ky) = (f32_bits(&case["kx"]), f32_bits(&case["ky"]));
        let delta = case["delta"].as_f64().unwrap();
        let got = sep_filter2d(&crop_f32(&case), &kx, &ky, delta, border(&case))
            .unwrap_or_else(|e| panic!("{what}: {e}"));
        check(&what, &case["out"], got.width(), got.height(), got.data());
    }
}

#[test]
fn solve_matches_opencv() {
    use vpr::image::solve::{solve_2x2, solve_3x3};
    for case in cases("solve.json.gz") {
        let what = serde_json::to_string(&case).unwrap();
        let (a, b) = (f32_bits(&case["a"]), f32_bits(&case["b"]));
        let got: Option<Vec<f32>> = if case["n"] == 2 {
            solve_2x2([[a[0], a[1]], [a[2], a[3]]], [b[0], b[1]]).map(|x| x.to_vec())
        } else {
            let m = [[a[0], a[1], a[2]], [a[3], a[4], a[5]], [a[6], a[7], a[8]]];
            solve_3x3(m, [b[0], b[1], b[2]]).map(|x| x.to_vec())
        };
        let want = case["x"].as_array().map(|_| f32_bits(&case["x"]));
        let bits = |v: &Option<Vec<f32>>| {
            v.as_ref()
                .map(|x| x.iter().map(|f| f.to_bits()).collect::<Vec<_>>())
        };
        assert_eq!(bits(&got), bits(&want), "{what}");
    }
}

/// `FastFeatureDetector_create(type=…)` for the two smaller circles (the
/// 9/16 default is checked on every image by the detector parity tests),
/// on `fixtures/opencv/params/fast_type-*` from `tools/opencv_reference.py
/// --spec`: the same keypoints, fields and raster order.
#[test]
fn fast_circles_match_opencv() {
    use vpr::features::fast::{detect_fast, FastParams, FastType};
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let sets: [(&str, FastParams, &[&str]); 3] = [
        (
            "fast_type-7_12",
            FastParams {
                r#type: FastType::Type7_12,
                ..FastParams::default()
            },
            &["box", "graf1", "noise", "tiny24", "blank", "basketball1"],
        ),
        (
            "fast_type-5_8",
            FastParams {
                r#type: FastType::Type5_8,
                ..FastParams::default()
            },
            &["box", "graf1", "noise", "tiny24", "blank", "basketball1"],
        ),
        (
            "fast_type-7_12_nonmax_suppression-false_threshold-30",
            FastParams {
                r#type: FastType::Type7_12,
                nonmax_suppression: false,
                threshold: 30,
            },
            &["box", "tiny24"],
        ),
    ];
    for (dir, params, images) in sets {
        for image in images {
            let want = common::reference(&format!("params/{dir}"), image).keypoints;
            let img = load_gray(root.join(format!("fixtures/images/{image}.png"))).unwrap();
            let got = detect_fast(&img, &params);
            assert_eq!(got.len(), want.len(), "{dir}/{image}: keypoint count");
            for (i, (g, w)) in got.iter().zip(&want).enumerate() {
                assert_eq!(g, w, "{dir}/{image}: keypoint {i}");
            }
        }
    }
}
