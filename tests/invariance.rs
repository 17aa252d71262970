//! Behavioural tests shared by every detector: rotation and scale
//! invariance, measured as keypoint repeatability and descriptor match
//! rates, in the manner of OpenCV's `test_detectors_invariance.cpp` and
//! `test_descriptors_invariance.cpp` (`modules/features2d/test/`).
//!
//! Parity (`tests/*_parity.rs`) pins OpenCV's outputs bit for bit; this
//! suite shows that those outputs behave as features should, and records
//! where a detector is not invariant by design.
//!
//! # What is measured
//! Images: a 320×240 centre crop of `aero1` for rotation (its rotated canvas
//! is 400×400), the whole 640×480 `aero1` for scale. Transforms, all done
//! here by a bilinear warp with zero borders (`warp`), coordinates and
//! angles in `f64` through `libm`, so the images are the same bits on every
//! platform:
//! - **rotation by 90°, 180°, 270°**: exact pixel permutations (`quarter_turn`);
//! - **rotation by arbitrary angles** (15°, 40°, 75°, 130°, 200°, 315°)
//!   about the centre onto a canvas of the diagonal's size, as OpenCV's
//!   `rotateImage` (its `warpPerspective`, bilinear, border 0);
//! - **scaling** by 1/1.5, 1/2, 1/2.5 (OpenCV's scales; bilinear sampling
//!   with OpenCV's pixel-centre convention, what `INTER_LINEAR_EXACT` does
//!   when downscaling).
//!
//! Measures (as OpenCV's tests; a match needs an overlap ≥ 0.5, the
//! intersection over union of the two keypoint discs of diameter `size`,
//! after mapping one keypoint into the other image):
//! - **repeatability**: keypoints detected in both images, matched one to
//!   one by best overlap; for rotation the share of the original's keypoints
//!   (those ≥ 16 px inside, OpenCV's mask, and only transformed keypoints
//!   that map back inside that border count), for scale the share of the
//!   smaller image's keypoints;
//! - **angle consistency** (rotation): share of matches whose angles differ
//!   by the rotation within 15°; **size consistency** (scale): share whose
//!   sizes agree within a factor 0.8;
//! - **descriptor match rate**: OpenCV's `compute` on the original's
//!   keypoints and on the same keypoints carried into the transformed image
//!   (position, angle + rotation, size × scale); each original descriptor's
//!   nearest neighbour (Hamming or L2) among the transformed ones is an
//!   inlier when its keypoint overlaps the carried keypoint by ≥ 0.5; the
//!   rate is inliers over the described keypoints.
//!
//! # Thresholds and why
//! The measured minimum and maximum over the transforms a bound applies to
//! are printed beside it (the table goes to stderr, straight, so that it
//! shows in CI logs). Every
//! detector's output is bit-identical to OpenCV's and the transforms are
//! bit-identical across platforms, so the figures are the same everywhere;
//! each bound sits a little below the measured minimum (about 0.05, see
//! [`EXPECTATIONS`]) so that an honest change in a warp or crop does not
//! need retuning, while a broken orientation, pyramid or descriptor (which
//! drops rates to near zero) fails. Bounds that say a variant is *not*
//! invariant sit a little above its measured maximum.
//!
//! # Not invariant by design
//! - **Upright variants** (`surf:upright=true`,
//!   `akaze:descriptor_type=mldb_upright`): the detector finds the same
//!   points as the oriented variant, but the descriptor is not rotated, so
//!   its match rate under rotations of 30° and more is asserted to be *low*
//!   (both still match at 15°: 0.94 and 0.79, upright descriptors tolerate
//!   small rotations). SURF's upright keypoints also all carry one fixed
//!   angle, so their angle consistency is asserted low; AKAZE computes the
//!   angle even for its upright descriptor (as OpenCV does), so its angle
//!   consistency stays high.
//! - **FAST and AGAST** are single-scale corner detectors without
//!   orientation or descriptor: only rotation repeatability is tested (their
//!   keypoints all have size 7, so OpenCV's overlap criterion cannot match
//!   them across scales at all).
//! - **ORB**: its fixed 8-level pyramid (factor 1.2) and per-level feature
//!   budget make its scale repeatability the lowest of the five, which its
//!   bound records; its `compute` takes the pyramid level from the
//!   keypoint's `octave`, and a keypoint carried into a smaller image needs a
//!   level finer than the image, which ORB's pyramid does not have, so ORB's
//!   descriptor scale test is left out (OpenCV's suite leaves it out too).
//!
//! - **SIFT's positions** carry OpenCV's coordinate convention: a pixel `i`
//!   of the doubled base image is reported at `i / 2`, where `INTER_LINEAR`
//!   put it at `i / 2 − 0.25`, so every keypoint sits (+0.25, +0.25) px off.
//!   A rotation by θ turns that offset, which then differs from the
//!   detected one by up to 0.71 px at 180°, and the smallest keypoints
//!   (octave −1, about 70% of them, 2–3 px wide) overlap by less than 0.5:
//!   measured repeatability 0.369 at 180° and 0.340 at 200°, against 0.879
//!   at 90°. Shifting the keypoints by −0.25 px raises them to 0.939 and
//!   0.664 (measured once, not kept: the test checks OpenCV's keypoints).
//!   The bound records the raw figure.
//!
//! Under `VPR_REDUCED=1` (emulated ARM runs) a subset of the transforms is
//! used (90°, 40°, 200°, scale 1/2) with the same bounds.
//!
//! Cost: one test per detector spec, 18 s of CPU in all in release on the
//! 2-core AMD EPYC host (61 s wall at a load average of 16).

mod common;

use std::fmt::Write as _;
use std::io::Write as _;
use vpr::features::{Descriptors, Detector, KeyPoint};
use vpr::image::GrayImage;

/// A similarity transform from the original image to the transformed one.
#[derive(Clone, Copy, Debug)]
struct Transform {
    /// `x' = m[0]·x + m[1]·y + m[2]`, `y' = m[3]·x + m[4]·y + m[5]`.
    m: [f64; 6],
    /// Degrees added to a keypoint's angle.
    angle: f64,
    /// Factor on a keypoint's size.
    scale: f64,
    /// Size of the transformed image.
    width: usize,
    height: usize,
    /// Quarter turns when the rotation is an exact pixel permutation.
    quarter_turns: Option<u8>,
    /// Name for the table.
    label: &'static str,
}

impl Transform {
    /// Rotation by `degrees` about the centre of a `w × h` image onto a
    /// square canvas of its diagonal (OpenCV's `rotateImage`), or for
    /// multiples of 90° the exact rotation of the pixel grid.
    fn rotation(w: usize, h: usize, degrees: u32, label: &'static str) -> Transform {
        let (wf, hf) = (w as f64, h as f64);
        if degrees.is_multiple_of(90) {
            let (c, s, tx, ty, width, height) = match degrees % 360 {
                0 => (1.0, 0.0, 0.0, 0.0, w, h),
                90 => (0.0, 1.0, hf - 1.0, 0.0, h, w),
                180 => (-1.0, 0.0, wf - 1.0, hf - 1.0, w, h),
                _ => (0.0, -1.0, 0.0, wf - 1.0, h, w),
            };
            return Transform {
                m: [c, -s, tx, s, c, ty],
                angle: degrees as f64,
                scale: 1.0,
                width,
                height,
                quarter_turns: Some((degrees / 90 % 4) as u8),
                label,
            };
        }
        let rad = degrees as f64 * std::f64::consts::PI / 180.0;
        let (s, c) = (libm::sin(rad), libm::cos(rad));
        let diag = libm::sqrt(wf * wf + hf * hf);
        // OpenCV's centre is (cols/2, rows/2) in integers; the canvas centre diag/2.
        let (cx, cy) = ((w / 2) as f64, (h / 2) as f64);
        let side = diag.round() as usize;
        Transform {
            m: [
                c,
                -s,
                diag / 2.0 - c * cx + s * cy,
                s,
                c,
                diag / 2.0 - s * cx - c * cy,
            ],
            angle: degrees as f64,
            scale: 1.0,
            width: side,
            height: side,
            quarter_turns: None,
            label,
        }
    }

    /// Downscaling by `1/factor` with pixel centres aligned, as `cv::resize`.
    fn downscale(w: usize, h: usize, factor: f64, label: &'static str) -> Transform {
        let k = 1.0 / factor;
        let off = 0.5 * k - 0.5;
        Transform {
            m: [k, 0.0, off, 0.0, k, off],
            angle: 0.0,
            scale: k,
            width: (w as f64 * k).round() as usize,
            height: (h as f64 * k).round() as usize,
            quarter_turns: None,
            label,
        }
    }

    fn forward(&self, x: f64, y: f64) -> (f64, f64) {
        let m = &self.m;
        (m[0] * x + m[1] * y + m[2], m[3] * x + m[4] * y + m[5])
    }

    fn inverse(&self, x: f64, y: f64) -> (f64, f64) {
        let m = &self.m;
        let det = m[0] * m[4] - m[1] * m[3];
        let (dx, dy) = (x - m[2], y - m[5]);
        ((m[4] * dx - m[1] * dy) / det, (m[0] * dy - m[3] * dx) / det)
    }

    /// The transformed image.
    fn apply(&self, img: &GrayImage) -> GrayImage {
        match self.quarter_turns {
            Some(q) => quarter_turn(img, q),
            None => warp(img, self),
        }
    }

    /// A keypoint carried into the transformed image.
    fn keypoint(&self, k: &KeyPoint) -> KeyPoint {
        let (x, y) = self.forward(k.x as f64, k.y as f64);
        let mut angle = k.angle;
        if k.angle >= 0.0 {
            angle = (k.angle as f64 + self.angle).rem_euclid(360.0) as f32;
        }
        KeyPoint {
            x: x as f32,
            y: y as f32,
            size: (k.size as f64 * self.scale) as f32,
            angle,
            ..*k
        }
    }
}

/// `img` turned by `q` quarter turns (x right, y down: 90° takes (x, y) to
/// (h − 1 − y, x)), pixel for pixel.
fn quarter_turn(img: &GrayImage, q: u8) -> GrayImage {
    let (w, h) = (img.width(), img.height());
    let (ow, oh) = if q % 2 == 1 { (h, w) } else { (w, h) };
    let mut out = vec![0u8; ow * oh];
    for y in 0..h {
        for x in 0..w {
            let (nx, ny) = match q {
                0 => (x, y),
                1 => (h - 1 - y, x),
                2 => (w - 1 - x, h - 1 - y),
                _ => (y, w - 1 - x),
            };
            out[ny * ow + nx] = img.get(x, y);
        }
    }
    GrayImage::from_vec(ow, oh, out).unwrap()
}

/// Bilinear inverse-mapping warp; samples outside the source read 0.
fn warp(img: &GrayImage, t: &Transform) -> GrayImage {
    let (w, h) = (img.width() as isize, img.height() as isize);
    let px = |x: isize, y: isize| -> f64 {
        if x < 0 || y < 0 || x >= w || y >= h {
            0.0
        } else {
            img.get(x as usize, y as usize) as f64
        }
    };
    let mut out = vec![0u8; t.width * t.height];
    for y in 0..t.height {
        for x in 0..t.width {
            let (sx, sy) = t.inverse(x as f64, y as f64);
            let (x0, y0) = (sx.floor(), sy.floor());
            let (fx, fy) = (sx - x0, sy - y0);
            let (x0, y0) = (x0 as isize, y0 as isize);
            let top = px(x0, y0) * (1.0 - fx) + px(x0 + 1, y0) * fx;
            let bottom = px(x0, y0 + 1) * (1.0 - fx) + px(x0 + 1, y0 + 1) * fx;
            out[y * t.width + x] = (top * (1.0 - fy) + bottom * fy).round().clamp(0.0, 255.0) as u8;
        }
    }
    GrayImage::from_vec(t.width, t.height, out).unwrap()
}

/// The centre `w × h` crop of `img`.
fn crop(img: &GrayImage, w: usize, h: usize) -> GrayImage {
    let (x0, y0) = ((img.width() - w) / 2, (img.height() - h) / 2);
    let data = (y0..y0 + h)
        .flat_map(|y| img.row(y)[x0..x0 + w].iter().copied())
        .collect();
    GrayImage::from_vec(w, h, data).unwrap()
}

/// Intersection over union of two discs (OpenCV's `calcIntersectRatio`).
fn overlap(ax: f64, ay: f64, ar: f64, bx: f64, by: f64, br: f64) -> f64 {
    let c = libm::hypot(ax - bx, ay - by);
    if ar + br <= c {
        return 0.0;
    }
    let (lo, hi) = (ar.min(br), ar.max(br));
    let pi = std::f64::consts::PI;
    let inter = if c + lo <= hi {
        pi * lo * lo
    } else {
        let a0 = 2.0 * libm::acos(((ar * ar + c * c - br * br) / (2.0 * ar * c)).clamp(-1.0, 1.0));
        let a1 = 2.0 * libm::acos(((br * br + c * c - ar * ar) / (2.0 * br * c)).clamp(-1.0, 1.0));
        0.5 * ar * ar * (a0 - libm::sin(a0)) + 0.5 * br * br * (a1 - libm::sin(a1))
    };
    inter / (pi * (ar * ar + br * br) - inter)
}

fn kp_overlap(a: &KeyPoint, b: &KeyPoint) -> f64 {
    overlap(
        a.x as f64,
        a.y as f64,
        0.5 * a.size as f64,
        b.x as f64,
        b.y as f64,
        0.5 * b.size as f64,
    )
}

/// One-to-one matches (i in `a`, j in `b`) by best overlap ≥ 0.5, taken
/// greedily in `a`'s order as OpenCV's `matchKeyPoints`.
fn match_keypoints(a: &[KeyPoint], b: &[KeyPoint]) -> Vec<(usize, usize)> {
    let mut used = vec![false; b.len()];
    let mut out = Vec::new();
    for (i, ka) in a.iter().enumerate() {
        let best = b
            .iter()
            .enumerate()
            .filter(|&(j, _)| !used[j])
            .map(|(j, kb)| (kp_overlap(ka, kb), j))
            .filter(|&(o, _)| o >= 0.5)
            .max_by(|x, y| x.0.total_cmp(&y.0).then(y.1.cmp(&x.1)));
        if let Some((_, j)) = best {
            used[j] = true;
            out.push((i, j));
        }
    }
    out
}

/// The nearest row of `b` to row `i` of `a` (Hamming or squared L2; ties to the lower index).
fn nearest(a: &Descriptors, i: usize, b: &Descriptors) -> Option<usize> {
    let c = a.cols();
    match (a, b) {
        (Descriptors::Binary { data: x, .. }, Descriptors::Binary { data: y, .. }) => {
            let q = &x[i * c..(i + 1) * c];
            (0..b.rows()).min_by_key(|&j| {
                let r = &y[j * c..(j + 1) * c];
                q.iter()
                    .zip(r)
                    .map(|(u, v)| (u ^ v).count_ones())
                    .sum::<u32>()
            })
        }
        (Descriptors::Float { data: x, .. }, Descriptors::Float { data: y, .. }) => {
            let q = &x[i * c..(i + 1) * c];
            (0..b.rows())
                .map(|j| {
                    let r = &y[j * c..(j + 1) * c];
                    let d: f32 = q.iter().zip(r).map(|(u, v)| (u - v) * (u - v)).sum();
                    (d, j)
                })
                .min_by(|p, q| p.0.total_cmp(&q.0).then(p.1.cmp(&q.1)))
                .map(|(_, j)| j)
        }
        _ => None,
    }
}

/// Inside the original image, `border` pixels in from every side.
fn inside(x: f64, y: f64, w: usize, h: usize, border: f64) -> bool {
    x >= border && y >= border && x < w as f64 - border && y < h as f64 - border
}

/// OpenCV's mask border of the rotation tests.
const BORDER: f64 = 16.0;

/// Figures of one detector under one transform.
#[derive(Clone, Copy, Debug, Default)]
struct Figures {
    repeatability: f64,
    /// Angle (rotation) or size (scale) consistency of the matches.
    consistency: Option<f64>,
    descriptors: Option<f64>,
    /// A rotation by less than 30° (either way).
    small_rotation: bool,
}

/// Keypoint repeatability and consistency under `t`.
fn detector_figures(
    det: &dyn Detector,
    img: &GrayImage,
    t: &Transform,
    oriented: bool,
) -> (f64, Option<f64>) {
    let moved = t.apply(img);
    let (w, h) = (img.width(), img.height());
    let rotation = t.scale == 1.0;
    let k0 = det.detect(img).unwrap();
    let k1 = det.detect(&moved).unwrap();
    if rotation {
        let border = BORDER;
        let k0: Vec<KeyPoint> = k0
            .into_iter()
            .filter(|k| inside(k.x as f64, k.y as f64, w, h, border))
            .collect();
        let k1: Vec<KeyPoint> = k1
            .into_iter()
            .filter(|k| {
                let (x, y) = t.inverse(k.x as f64, k.y as f64);
                inside(x, y, w, h, border)
            })
            .collect();
        let carried: Vec<KeyPoint> = k0.iter().map(|k| t.keypoint(k)).collect();
        let m = match_keypoints(&carried, &k1);
        let rep = m.len() as f64 / k0.len().max(1) as f64;
        let angles = oriented.then(|| {
            let ok = m
                .iter()
                .filter(|&&(i, j)| {
                    let d = (carried[i].angle as f64 - k1[j].angle as f64).rem_euclid(360.0);
                    d.min(360.0 - d) < 15.0
                })
                .count();
            ok as f64 / m.len().max(1) as f64
        });
        (rep, angles)
    } else {
        // The smaller image's keypoints carried back to the original (OpenCV's `scaleKeyPoints`).
        let back: Vec<KeyPoint> = k1
            .iter()
            .map(|k| {
                let (x, y) = t.inverse(k.x as f64, k.y as f64);
                KeyPoint {
                    x: x as f32,
                    y: y as f32,
                    size: (k.size as f64 / t.scale) as f32,
                    ..*k
                }
            })
            .collect();
        let m = match_keypoints(&back, &k0);
        let rep = m.len() as f64 / back.len().max(1) as f64;
        let sizes = m
            .iter()
            .filter(|&&(i, j)| {
                let (a, b) = (back[i].size, k0[j].size);
                a.min(b) > 0.8 * a.max(b)
            })
            .count() as f64
            / m.len().max(1) as f64;
        (rep, Some(sizes))
    }
}

/// OpenCV's `SetSuitableSIFTOctave`: the octave and layer a SIFT keypoint
/// of this size would have been detected at, for `compute` on carried keypoints.
fn suitable_sift_octave(k: &mut KeyPoint) {
    let octave_layer = libm::log2(k.size as f64 / 1.6) - 1.0;
    let mut octave = octave_layer.floor() as i32;
    let mut layer = ((octave_layer - octave as f64) * 3.0).round() as i32;
    if octave < -1 {
        octave = -1;
        layer = 0;
    }
    k.octave = (layer << 8) | (octave & 255);
}

/// The evolution level (`class_id`, `octave`) an AKAZE keypoint of this
/// size would have been detected at in a `w × h` image (size = 1.5 · 1.6 ·
/// 2^(level / 4), four layers an octave), clamped to the levels the image
/// has: what [`suitable_sift_octave`] does for SIFT. OpenCV's test keeps the
/// original level, which can name a level the smaller image lacks.
fn suitable_akaze_level(k: &mut KeyPoint, w: usize, h: usize) {
    let levels = vpr::features::akaze::scale_space::level_specs(w, h, 4, 4).len() as i32;
    let level = (4.0 * libm::log2(k.size as f64 / (1.5 * 1.6))).round() as i32;
    k.class_id = level.clamp(0, levels - 1);
    k.octave = k.class_id / 4;
}

/// How a detector's `compute` picks the scale of a carried keypoint.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Rescale {
    /// From its size (BRISK, SURF), or nothing to change (rotation).
    Size,
    /// From `octave` (SIFT): set by [`suitable_sift_octave`].
    SiftOctave,
    /// From `class_id` (AKAZE): set by [`suitable_akaze_level`].
    AkazeLevel,
}

/// Descriptor match rate under `t` (OpenCV's descriptor invariance test).
fn descriptor_rate(det: &dyn Detector, img: &GrayImage, t: &Transform, rescale: Rescale) -> f64 {
    let (w, h) = (img.width(), img.height());
    let rotation = t.scale == 1.0;
    let k0: Vec<KeyPoint> = det
        .detect(img)
        .unwrap()
        .into_iter()
        .filter(|k| !rotation || inside(k.x as f64, k.y as f64, w, h, BORDER))
        .collect();
    let f0 = det.compute(img, &k0).unwrap();
    let carried: Vec<KeyPoint> = f0
        .keypoints
        .iter()
        .map(|k| {
            let mut c = t.keypoint(k);
            match rescale {
                _ if rotation => {}
                Rescale::Size => {}
                Rescale::SiftOctave => suitable_sift_octave(&mut c),
                Rescale::AkazeLevel => suitable_akaze_level(&mut c, t.width, t.height),
            }
            c
        })
        .collect();
    let f1 = det.compute(&t.apply(img), &carried).unwrap();
    // compute may drop keypoints near the border: pair the survivors by
    // overlap with the carried keypoints, as OpenCV's test pairs by index.
    let inliers = (0..f0.keypoints.len())
        .filter(|&i| {
            nearest(&f0.descriptors, i, &f1.descriptors)
                .is_some_and(|j| kp_overlap(&carried[i], &f1.keypoints[j]) >= 0.5)
        })
        .count();
    inliers as f64 / f0.keypoints.len().max(1) as f64
}

/// A bound on a figure: at least (invariant) or at most (not invariant by design).
#[derive(Clone, Copy, Debug)]
enum Bound {
    AtLeast(f64),
    AtMost(f64),
}

impl Bound {
    fn holds(&self, v: f64) -> bool {
        match *self {
            Bound::AtLeast(b) => v >= b,
            Bound::AtMost(b) => v <= b,
        }
    }

    fn text(&self) -> String {
        match *self {
            Bound::AtLeast(b) => format!("≥ {b:.2}"),
            Bound::AtMost(b) => format!("≤ {b:.2}"),
        }
    }
}

/// What one detector spec must show; `None` is not tested.
#[derive(Clone, Copy, Debug)]
struct Expectation {
    spec: &'static str,
    /// Rotation: repeatability, angle consistency, descriptor match rate.
    rotation: [Option<Bound>; 3],
    /// Scale: repeatability, size consistency, descriptor match rate.
    scale: [Option<Bound>; 3],
    /// The spec used for the descriptor scale test, when it differs.
    scale_spec: Option<&'static str>,
}

use Bound::{AtLeast, AtMost};

/// Every detector and the bounds it must meet; the figures measured on
/// this suite's images are in the table the test prints (minimum over the
/// transforms for an `AtLeast`, maximum for an `AtMost`), and each bound is
/// that figure less (or plus) about 0.05, rounded to 0.05.
const EXPECTATIONS: [Expectation; 9] = [
    // Measured: rotation rep 0.530, angles 0.656, descriptors 1.000;
    // scale rep 0.299 (1/2.5; 0.596 at 1/1.5), sizes 0.883.
    Expectation {
        spec: "orb",
        rotation: [
            Some(AtLeast(0.45)),
            Some(AtLeast(0.60)),
            Some(AtLeast(0.95)),
        ],
        scale: [Some(AtLeast(0.25)), Some(AtLeast(0.80)), None],
        scale_spec: None,
    },
    // Measured: rotation rep 0.637, angles 0.825, descriptors 0.989;
    // scale rep 0.703, sizes 0.716, descriptors 0.509 (1/2.5; 0.983 at 1/1.5).
    Expectation {
        spec: "brisk",
        rotation: [
            Some(AtLeast(0.55)),
            Some(AtLeast(0.75)),
            Some(AtLeast(0.90)),
        ],
        scale: [
            Some(AtLeast(0.65)),
            Some(AtLeast(0.65)),
            Some(AtLeast(0.45)),
        ],
        scale_spec: None,
    },
    // Measured: rotation rep 0.840, angles 0.844, descriptors 1.000;
    // scale rep 0.546, sizes 0.714, descriptors 0.712.
    Expectation {
        spec: "akaze",
        rotation: [
            Some(AtLeast(0.75)),
            Some(AtLeast(0.75)),
            Some(AtLeast(0.95)),
        ],
        scale: [
            Some(AtLeast(0.45)),
            Some(AtLeast(0.65)),
            Some(AtLeast(0.65)),
        ],
        scale_spec: None,
    },
    // The detector and its angles are AKAZE's (measured as above); the
    // descriptor ignores the angle: 0.000–0.012 from 40° on (0.936 at 15°).
    Expectation {
        spec: "akaze:descriptor_type=mldb_upright",
        rotation: [Some(AtLeast(0.75)), Some(AtLeast(0.75)), Some(AtMost(0.10))],
        scale: [None, None, None],
        scale_spec: None,
    },
    // Measured: rotation rep 0.340 (200°; 0.879 at 90°), angles 0.751,
    // descriptors 0.971; scale (contrast threshold 0.09 for the
    // descriptors, as OpenCV's test) rep 0.683, sizes 0.996, descriptors 0.907.
    Expectation {
        spec: "sift",
        rotation: [
            Some(AtLeast(0.25)),
            Some(AtLeast(0.70)),
            Some(AtLeast(0.90)),
        ],
        scale: [
            Some(AtLeast(0.60)),
            Some(AtLeast(0.90)),
            Some(AtLeast(0.85)),
        ],
        scale_spec: Some("sift:contrast_threshold=0.09"),
    },
    // Measured: rotation rep 0.633 (1.000 at quarter turns), angles 0.692,
    // descriptors 0.766; scale rep 0.759, sizes 0.892, descriptors 0.817.
    Expectation {
        spec: "surf",
        rotation: [
            Some(AtLeast(0.55)),
            Some(AtLeast(0.60)),
            Some(AtLeast(0.70)),
        ],
        scale: [
            Some(AtLeast(0.70)),
            Some(AtLeast(0.80)),
            Some(AtLeast(0.75)),
        ],
        scale_spec: None,
    },
    // Same points as SURF; every angle is OpenCV's fixed upright value
    // (consistency 0.000) and the descriptor is not rotated: 0.000–0.022
    // from 40° on (0.792 at 15°).
    Expectation {
        spec: "surf:upright=true",
        rotation: [Some(AtLeast(0.55)), Some(AtMost(0.05)), Some(AtMost(0.10))],
        scale: [None, None, None],
        scale_spec: None,
    },
    // Measured: rep 0.704 (1.000 at quarter turns: the Bresenham circle is
    // symmetric under them).
    Expectation {
        spec: "fast",
        rotation: [Some(AtLeast(0.65)), None, None],
        scale: [None, None, None],
        scale_spec: None,
    },
    // Measured: rep 0.676 (0.994–0.998 at quarter turns).
    Expectation {
        spec: "agast",
        rotation: [Some(AtLeast(0.60)), None, None],
        scale: [None, None, None],
        scale_spec: None,
    },
];

fn reduced() -> bool {
    std::env::var("VPR_REDUCED").is_ok_and(|v| v == "1")
}

fn rotations(w: usize, h: usize) -> Vec<Transform> {
    let all: &[(u32, &str)] = &[
        (90, "rot 90° (exact)"),
        (180, "rot 180° (exact)"),
        (270, "rot 270° (exact)"),
        (15, "rot 15°"),
        (40, "rot 40°"),
        (75, "rot 75°"),
        (130, "rot 130°"),
        (200, "rot 200°"),
        (315, "rot 315°"),
    ];
    all.iter()
        .filter(|(d, _)| !reduced() || matches!(d, 90 | 40 | 200))
        .map(|&(d, l)| Transform::rotation(w, h, d, l))
        .collect()
}

fn scalings(w: usize, h: usize) -> Vec<Transform> {
    let all: &[(f64, &str)] = &[
        (1.5, "scale 1/1.5"),
        (2.0, "scale 1/2"),
        (2.5, "scale 1/2.5"),
    ];
    all.iter()
        .filter(|(s, _)| !reduced() || *s == 2.0)
        .map(|&(s, l)| Transform::downscale(w, h, s, l))
        .collect()
}

const ROTATION_NAMES: [&str; 3] = ["repeatability", "angle consistency", "descriptor match"];
const SCALE_NAMES: [&str; 3] = ["repeatability", "size consistency", "descriptor match"];

/// Runs every test of `spec`'s [`Expectation`], prints its table and
/// fails with every bound that does not hold.
fn check(spec: &str) {
    let e = EXPECTATIONS
        .iter()
        .find(|e| e.spec == spec)
        .expect("an expectation for the spec");
    let full = common::fixture_image("aero1");
    let small = crop(&full, 320, 240);
    let mut table =
        String::from("\nInvariance (tests/invariance.rs): figures per transform; min/max; bound\n");
    let mut failures = Vec::new();
    {
        let det = vpr::features::detector(e.spec).unwrap();
        let oriented = e.rotation[1].is_some();
        let described = e.rotation[2].is_some();
        let mut check = |title: &str,
                         names: [&str; 3],
                         bounds: [Option<Bound>; 3],
                         rows: &[(String, Figures)]| {
            let _ = writeln!(table, "\n{} — {title}", e.spec);
            for (label, f) in rows {
                let _ = writeln!(
                    table,
                    "  {label:<18} rep {:.3}  {}  {}",
                    f.repeatability,
                    f.consistency.map_or("-".into(), |v| format!("cons {v:.3}")),
                    f.descriptors.map_or("-".into(), |v| format!("desc {v:.3}"))
                );
            }
            for (k, bound) in bounds.iter().enumerate() {
                let Some(bound) = bound else { continue };
                // Upright descriptors tolerate small rotations: "not
                // invariant" is asserted from 30° on.
                let checked: Vec<(&String, f64)> = rows
                    .iter()
                    .filter(|(_, f)| !(f.small_rotation && matches!(bound, AtMost(_))))
                    .filter_map(|(label, f)| {
                        let v = match k {
                            0 => Some(f.repeatability),
                            1 => f.consistency,
                            _ => f.descriptors,
                        };
                        v.map(|v| (label, v))
                    })
                    .collect();
                let (lo, hi) = checked
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &(_, v)| {
                        (a.min(v), b.max(v))
                    });
                let _ = writeln!(
                    table,
                    "  {:<18} min {lo:.3} max {hi:.3}  bound {} (over {} transforms)",
                    names[k],
                    bound.text(),
                    checked.len()
                );
                for (label, v) in &checked {
                    if !bound.holds(*v) {
                        failures.push(format!(
                            "{} {label}: {} {v:.3}, bound {}",
                            e.spec,
                            names[k],
                            bound.text()
                        ));
                    }
                }
            }
        };
        let rows: Vec<(String, Figures)> = rotations(small.width(), small.height())
            .iter()
            .map(|t| {
                let (repeatability, consistency) =
                    detector_figures(det.as_ref(), &small, t, oriented);
                let descriptors =
                    described.then(|| descriptor_rate(det.as_ref(), &small, t, Rescale::Size));
                (
                    t.label.to_string(),
                    Figures {
                        repeatability,
                        consistency,
                        descriptors,
                        small_rotation: t.quarter_turns.is_none()
                            && (t.angle < 30.0 || t.angle > 330.0),
                    },
                )
            })
            .collect();
        check(
            "rotation (320×240 crop of aero1)",
            ROTATION_NAMES,
            e.rotation,
            &rows,
        );
        if e.scale.iter().any(Option::is_some) {
            let scale_det = e.scale_spec.map(|s| vpr::features::detector(s).unwrap());
            let sd = scale_det.as_deref().unwrap_or(det.as_ref());
            let rows: Vec<(String, Figures)> = scalings(full.width(), full.height())
                .iter()
                .map(|t| {
                    let (repeatability, consistency) =
                        detector_figures(det.as_ref(), &full, t, true);
                    let rescale = match e.spec {
                        "sift" => Rescale::SiftOctave,
                        "akaze" => Rescale::AkazeLevel,
                        _ => Rescale::Size,
                    };
                    let descriptors = e.scale[2].map(|_| descriptor_rate(sd, &full, t, rescale));
                    (
                        t.label.to_string(),
                        Figures {
                            repeatability,
                            consistency,
                            descriptors,
                            small_rotation: false,
                        },
                    )
                })
                .collect();
            check("scale (640×480 aero1)", SCALE_NAMES, e.scale, &rows);
        }
    }
    let _ = std::io::stderr().write_all(table.as_bytes());
    assert!(
        failures.is_empty(),
        "invariance failures:\n{}",
        failures.join("\n")
    );
}

#[test]
fn orb() {
    check("orb");
}

#[test]
fn brisk() {
    check("brisk");
}

#[test]
fn akaze() {
    check("akaze");
}

#[test]
fn akaze_upright_is_not_rotation_invariant() {
    check("akaze:descriptor_type=mldb_upright");
}

#[test]
fn sift() {
    check("sift");
}

#[test]
fn surf() {
    check("surf");
}

#[test]
fn surf_upright_is_not_rotation_invariant() {
    check("surf:upright=true");
}

#[test]
fn fast() {
    check("fast");
}

#[test]
fn agast() {
    check("agast");
}
