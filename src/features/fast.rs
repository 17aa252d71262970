//! FAST corners (Rosten & Drummond), exactly as OpenCV's
//! `FastFeatureDetector` with its three circles: `TYPE_9_16` (the default),
//! `TYPE_7_12` and `TYPE_5_8`.
//!
//! ```
//! use vpr::features::fast::{detect_fast, FastParams};
//! use vpr::image::GrayImage;
//!
//! // One bright pixel on black: all 16 circle pixels are darker.
//! let mut data = vec![0u8; 32 * 32];
//! data[16 * 32 + 16] = 200;
//! let image = GrayImage::from_vec(32, 32, data)?;
//! let corners = detect_fast(&image, &FastParams::default());
//! assert_eq!(corners.len(), 1);
//! assert_eq!((corners[0].x, corners[0].y), (16.0, 16.0));
//! // The largest threshold at which it is still a corner: 200 − 1.
//! assert_eq!(corners[0].response, 199.0);
//! # Ok::<(), vpr::Error>(())
//! ```
//!
//! # Algorithm
//! For every pixel `p` with intensity `v` at least 3 pixels from the image
//! edge (for every circle: OpenCV's loops start at 3), look at the `P`
//! pixels `cₖ` on a Bresenham circle ([`FastType`]: radius 3 with `P = 16`,
//! radius 2 with `P = 12`, radius 1 with `P = 8`; OpenCV's order starts
//! below `p` and turns counter-clockwise on screen). With `K = P/2`:
//! 1. **Segment test**: `p` is a corner when `K + 1` contiguous circle
//!    pixels are all brighter than `v + t` or all darker than `v − t`
//!    (`t` = threshold).
//!    A cheap pre-test on the four compass pixels rejects most pixels: any
//!    9-arc contains two compass pixels a quarter turn apart.
//! 2. **Score** (`fast_score.cpp`, `cornerScore<P>`): with `dₖ = v − cₖ`,
//!    `score = max over the P arcs A of K + 1 of max(min_A d, −max_A d) − 1`,
//!    i.e. the largest threshold for which `p` would still be a corner.
//! 3. **Non-maximum suppression** (optional): a corner is kept only when its
//!    score is strictly greater than the score of each of its 8 neighbours
//!    (non-corners score 0).
//!
//! Keypoints are emitted in raster order (row by row, left to right), with
//! `size = 7` (for every type), `angle = −1`, `octave = 0`, `class_id = −1`
//! and `response = score`; without suppression OpenCV never computes the
//! score and the response is 0, which is reproduced.
//!
//! # OpenCV parity
//! `features2d/src/fast.cpp` (`FAST_t<16>`, `FAST_t<12>`, `FAST_t<8>`) and
//! `fast_score.cpp` (`makeOffsets`, `cornerScore<16/12/8>`), OpenCV 4.10.
//! For `TYPE_9_16` the SIMD and scalar paths of OpenCV give the same corners
//! and scores; this module reproduces both exactly (integer arithmetic only).
//! The threshold is clamped to [0, 255] as OpenCV's scalar path does.
//!
//! `TYPE_7_12` and `TYPE_5_8` only have OpenCV's scalar path, whose
//! pre-test is written for 16 pixels: it tests the pairs `(cₖ, cₖ₊₈)` for
//! `k = 0, 2, 4, 6, 1, 3, 5, 7` with indices taken modulo `P`, and keeps
//! the pixel only if every pair has a member beyond `v ± t` on the same side.
//! For `P = 12` that rejects some genuine 7-arcs (e.g. `c₁…c₇`, which
//! misses both `c₀` and `c₈`); for `P = 8` it demands all 8 neighbours on
//! one side. This is what OpenCV detects, so it is reproduced, and the
//! module's tests check it against `FastFeatureDetector_create(type=…)`.
//!
//! A detection mask ([`Detector::detect_masked`]) is applied as
//! `FastFeatureDetector::detect` applies it: `runByPixelsMask` after the
//! non-maximum suppression, so a masked-out corner still suppresses its
//! neighbours.
//!
//! # Speed
//! The 9/16 segment test and score run on 16 pixels at a time in portable
//! lane loops that compile to SSE2 / NEON, and on 32 at a time in an AVX2
//! variant chosen at run time on x86_64 (integer instructions only, so the
//! corners are the same either way; a property test compares the widths).
//! One arc-minimum/maximum computation gives both the corner test and the
//! score, so corners need no second, per-pixel pass. The smaller circles
//! run pixel by pixel, as OpenCV does.
//!
//! Rosten, Porter & Drummond, "Faster and better: a machine learning
//! approach to corner detection", PAMI 2009.
//!
//! # Example
//! ```
//! use vpr::features::fast::{detect_fast, FastParams, FastType};
//! use vpr::image::GrayImage;
//!
//! let mut img = GrayImage::filled(15, 15, 10);
//! img.data_mut()[7 * 15 + 7] = 200;
//! for t in [FastType::Type9_16, FastType::Type7_12, FastType::Type5_8] {
//!     let p = FastParams { r#type: t, ..FastParams::default() };
//!     let kps = detect_fast(&img, &p);
//!     assert_eq!((kps.len(), kps[0].x, kps[0].response), (1, 7.0, 189.0));
//! }
//! ```

use super::params::{Access, Param, Params};
use super::{keypoints_only, DescriptorKind, Detector, Features, KeyPoint};
use crate::error::Result;
use crate::image::{GrayImage, View};

/// The circle of the segment test (`FastFeatureDetector::DetectorType`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FastType {
    /// `TYPE_5_8`: 5 contiguous of the 8 pixels at radius 1.
    Type5_8,
    /// `TYPE_7_12`: 7 contiguous of the 12 pixels at radius 2.
    Type7_12,
    /// `TYPE_9_16`: 9 contiguous of the 16 pixels at radius 3 (the default).
    #[default]
    Type9_16,
}

impl FastType {
    /// The number of circle pixels `P` (OpenCV's `patternSize`).
    pub fn pattern_size(self) -> usize {
        match self {
            FastType::Type5_8 => 8,
            FastType::Type7_12 => 12,
            FastType::Type9_16 => 16,
        }
    }
}

/// `FastFeatureDetector::create()` parameters; `Default` equals
/// `cv2.FastFeatureDetector_create()`. The ranges are those of
/// [`Params::TABLE`], checked by [`Fast::new`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FastParams {
    /// Intensity difference a circle pixel must exceed (`threshold`,
    /// gray levels, 0..=255; default 10). [`detect_fast`] clamps other
    /// values, as OpenCV does.
    pub threshold: i32,
    /// Keep only strict local maxima of the score (`nonmaxSuppression`,
    /// default `true`).
    pub nonmax_suppression: bool,
    /// The circle (`type`, default [`FastType::Type9_16`]).
    pub r#type: FastType,
}

impl Default for FastParams {
    fn default() -> Self {
        FastParams {
            threshold: 10,
            nonmax_suppression: true,
            r#type: FastType::Type9_16,
        }
    }
}

/// The circle of radius 3 as (dx, dy), in OpenCV's `offsets16` order.
const CIRCLE: [(isize, isize); 16] = [
    (0, 3),
    (1, 3),
    (2, 2),
    (3, 1),
    (3, 0),
    (3, -1),
    (2, -2),
    (1, -3),
    (0, -3),
    (-1, -3),
    (-2, -2),
    (-3, -1),
    (-3, 0),
    (-3, 1),
    (-2, 2),
    (-1, 3),
];
/// OpenCV's `offsets12`: the circle of radius 2.
const CIRCLE12: [(isize, isize); 12] = [
    (0, 2),
    (1, 2),
    (2, 1),
    (2, 0),
    (2, -1),
    (1, -2),
    (0, -2),
    (-1, -2),
    (-2, -1),
    (-2, 0),
    (-2, 1),
    (-1, 2),
];
/// OpenCV's `offsets8`: the circle of radius 1.
const CIRCLE8: [(isize, isize); 8] = [
    (0, 1),
    (1, 1),
    (1, 0),
    (1, -1),
    (0, -1),
    (-1, -1),
    (-1, 0),
    (-1, 1),
];
/// Contiguous circle pixels a 9/16 corner needs (`K + 1` with `K = 8`).
const ARC: usize = 9;
/// The margin OpenCV's `FAST_t` skips on every side, for every circle
/// (its loops run over rows and columns `3..n − 3`).
const RADIUS: usize = 3;
/// Length of OpenCV's wrapped offset table (`pixel[25]` in `makeOffsets`).
const PIXEL_TABLE: usize = 25;
/// Circle indices of the pairs `(k, k + 8)` of `FAST_t`'s scalar pre-test,
/// in its order (indices are taken modulo the pattern size).
const PRETEST_PAIRS: [usize; 8] = [0, 2, 4, 6, 1, 3, 5, 7];
/// `KeyPoint::size` of a FAST keypoint (`7.f` in `FAST_t`).
const FAST_KEYPOINT_SIZE: f32 = 7.0;

/// A corner found by [`detect_corners`]: column, row and score.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Corner {
    /// Column.
    pub x: usize,
    /// Row.
    pub y: usize,
    /// `cornerScore<16>` (0 when suppression is off: OpenCV leaves it unset).
    pub score: u8,
}

/// Detects FAST corners like `cv::FastFeatureDetector::detect`.
#[doc(hidden)]
pub fn detect_fast(img: &GrayImage, params: &FastParams) -> Vec<KeyPoint> {
    let (w, h) = (img.width(), img.height());
    detect_corners_of_type(
        View::of(img),
        params.r#type,
        params.threshold,
        params.nonmax_suppression,
        (0, w, 0, h),
    )
    .into_iter()
    .map(|c| KeyPoint {
        x: c.x as f32,
        y: c.y as f32,
        size: FAST_KEYPOINT_SIZE,
        angle: -1.0,
        response: c.score as f32,
        octave: 0,
        class_id: -1,
    })
    .collect()
}

impl Params for FastParams {
    const DETECTOR: &'static str = "fast";

    const TABLE: &'static [Param<Self>] = &[
        Param {
            key: "threshold",
            opencv: "threshold",
            doc: "intensity difference a circle pixel must exceed, in gray levels",
            access: Access::Int {
                min: 0,
                max: 255,
                get: |p| i64::from(p.threshold),
                set: |p, v| p.threshold = v as i32,
            },
        },
        Param {
            key: "nonmax_suppression",
            opencv: "nonmaxSuppression",
            doc: "keep only strict local maxima of the score",
            access: Access::Bool {
                get: |p| p.nonmax_suppression,
                set: |p, v| p.nonmax_suppression = v,
            },
        },
        Param {
            key: "type",
            opencv: "type",
            doc: "the circle: 5 of 8, 7 of 12 or 9 of 16 contiguous pixels",
            access: Access::Choice {
                choices: &FAST_TYPE_NAMES,
                get: |p| p.r#type as usize,
                set: |p, i| {
                    p.r#type = [FastType::Type5_8, FastType::Type7_12, FastType::Type9_16][i]
                },
            },
        },
    ];
}

/// The spec names of [`FastType`]'s variants, in declaration order.
const FAST_TYPE_NAMES: [&str; 3] = ["5_8", "7_12", "9_16"];

/// FAST as a keypoint-only [`Detector`] (registry name `fast`).
#[derive(Clone, Debug, Default)]
pub struct Fast {
    params: FastParams,
}

impl Fast {
    /// A FAST detector with the given parameters; fails on a threshold
    /// outside 0..=255 ([`detect_fast`] itself clamps it, as OpenCV does).
    pub fn new(params: FastParams) -> Result<Fast> {
        params.validate()?;
        Ok(Fast { params })
    }
}

impl Detector for Fast {
    fn name(&self) -> &'static str {
        "fast"
    }

    fn spec(&self) -> String {
        self.params.canonical()
    }

    fn descriptor(&self) -> Option<DescriptorKind> {
        None
    }

    fn detect(&self, image: &GrayImage) -> Result<Vec<KeyPoint>> {
        Ok(detect_fast(image, &self.params))
    }

    /// OpenCV's `detect(img, kps, mask)`: every corner is detected and
    /// suppressed unmasked, then `runByPixelsMask` drops the masked ones,
    /// so a masked-out corner can still suppress an unmasked neighbour.
    fn detect_masked(&self, image: &GrayImage, mask: Option<&GrayImage>) -> Result<Vec<KeyPoint>> {
        crate::features::check_mask(image, mask)?;
        let mut kps = detect_fast(image, &self.params);
        if let Some(m) = mask {
            crate::features::keypoint_filter::run_by_pixels_mask(&mut kps, m);
        }
        Ok(kps)
    }

    fn detect_and_compute(&self, _image: &GrayImage) -> Result<Features> {
        Err(keypoints_only(self.name()))
    }

    fn compute(&self, _image: &GrayImage, _keypoints: &[KeyPoint]) -> Result<Features> {
        Err(keypoints_only(self.name()))
    }
}

/// The FAST-9/16 corners of `img` whose position lies in
/// `keep = (x0, x1, y0, y1)` (half-open), in raster order.
///
/// The result equals filtering the full-image corner list to `keep`
/// (suppression still sees the neighbours just outside `keep`); only the
/// work outside `keep` is skipped, which ORB uses to avoid detecting in its
/// edge margin.
pub(crate) fn detect_corners(
    img: View<'_>,
    threshold: i32,
    nonmax: bool,
    keep: (usize, usize, usize, usize),
) -> Vec<Corner> {
    detect_corners_of_type(img, FastType::Type9_16, threshold, nonmax, keep)
}

/// [`detect_corners`] for any circle.
pub(crate) fn detect_corners_of_type(
    img: View<'_>,
    fast_type: FastType,
    threshold: i32,
    nonmax: bool,
    keep: (usize, usize, usize, usize),
) -> Vec<Corner> {
    let (width, height) = (img.width, img.height);
    let mut out = Vec::new();
    if width < 2 * RADIUS + 1 || height < 2 * RADIUS + 1 {
        return out;
    }
    let t = threshold.clamp(0, 255) as u8;
    // Rows and columns where OpenCV tests corners.
    let (vx0, vx1, vy0, vy1) = (RADIUS, width - RADIUS, RADIUS, height - RADIUS);
    let (kx0, kx1) = (keep.0.max(vx0), keep.1.min(vx1));
    let (ky0, ky1) = (keep.2.max(vy0), keep.3.min(vy1));
    if kx0 >= kx1 || ky0 >= ky1 {
        return out;
    }
    let m = usize::from(nonmax);
    // Evaluated region: `keep` plus the ring of neighbours suppression reads.
    let (ex0, ex1) = (kx0.saturating_sub(m).max(vx0), (kx1 + m).min(vx1));
    let (ey0, ey1) = (ky0.saturating_sub(m).max(vy0), (ky1 + m).min(vy1));
    let ew = ex1 - ex0;
    // Scores of the evaluated rows, with a zero column on each side so that
    // suppression needs no bounds tests.
    let sw = ew + 2;
    let mut scores = vec![0u8; sw * (ey1 - ey0 + 2)];
    let offsets: [isize; 16] = CIRCLE.map(|(dx, dy)| dx + dy * img.stride as isize);
    let small = small_circle_offsets(fast_type, img.stride);
    let mut found: Vec<Corner> = Vec::new();
    let wide = wide_lanes_available();
    for y in ey0..ey1 {
        let srow = &mut scores[(y - ey0 + 1) * sw..(y - ey0 + 2) * sw];
        let keep_row = (ky0..ky1).contains(&y);
        let mut emit = |x: usize, score1: u8| {
            let score = if nonmax { score1 - 1 } else { 0 };
            srow[x - ex0 + 1] = score;
            if keep_row && (kx0..kx1).contains(&x) {
                found.push(Corner { x, y, score });
            }
        };
        let base = img.origin + y * img.stride;
        if let Some((p, table)) = &small {
            for x in ex0..ex1 {
                if let Some(s1) = segment_test_small(img.data, base + x, table, *p, t) {
                    emit(x, s1);
                }
            }
        } else if wide {
            scan_row_wide(img.data, base, ex0, ex1, t, &offsets, &mut emit);
        } else {
            scan_row::<LANES>(img.data, base, ex0, ex1, t, &offsets, &mut emit);
        }
    }
    if !nonmax {
        return found;
    }
    for c in found {
        let s = (c.y - ey0 + 1) * sw + (c.x - ex0 + 1);
        let v = scores[s];
        let neighbours = [
            scores[s - sw - 1],
            scores[s - sw],
            scores[s - sw + 1],
            scores[s - 1],
            scores[s + 1],
            scores[s + sw - 1],
            scores[s + sw],
            scores[s + sw + 1],
        ];
        if neighbours.iter().all(|&n| v > n) {
            out.push(c);
        }
    }
    out
}

/// For the 12- and 8-pixel circles, `P` and OpenCV's wrapped offset table
/// (`makeOffsets`: `pixel[k] = offset(k mod P)` for `k < 25`); `None` for 9/16.
fn small_circle_offsets(
    fast_type: FastType,
    stride: usize,
) -> Option<(usize, [isize; PIXEL_TABLE])> {
    let circle: &[(isize, isize)] = match fast_type {
        FastType::Type9_16 => return None,
        FastType::Type7_12 => &CIRCLE12,
        FastType::Type5_8 => &CIRCLE8,
    };
    let p = circle.len();
    let table = std::array::from_fn(|k| {
        let (dx, dy) = circle[k % p];
        dx + dy * stride as isize
    });
    Some((p, table))
}

/// OpenCV's scalar `FAST_t<P>` test at `centre` for `P` = 12 or 8, with its
/// 16-pixel pre-test (see the module docs); `Some(score + 1)` for a corner.
fn segment_test_small(
    data: &[u8],
    centre: usize,
    pixel: &[isize; PIXEL_TABLE],
    p: usize,
    t: u8,
) -> Option<u8> {
    let v = data[centre] as i32;
    let t = t as i32;
    let px = |k: usize| data[(centre as isize + pixel[k]) as usize] as i32;
    // `threshold_tab`: 1 darker than v − t, 2 brighter than v + t.
    let tab = |k: usize| -> u8 {
        let d = px(k) - v;
        if d < -t {
            1
        } else if d > t {
            2
        } else {
            0
        }
    };
    let pair = |k: usize| tab(k) | tab(k + 8);
    let mut d = pair(PRETEST_PAIRS[0]);
    if d == 0 {
        return None;
    }
    for &k in &PRETEST_PAIRS[1..4] {
        d &= pair(k);
    }
    if d == 0 {
        return None;
    }
    for &k in &PRETEST_PAIRS[4..] {
        d &= pair(k);
    }
    let half = p / 2;
    let run = |beyond: &dyn Fn(i32) -> bool| {
        let mut count = 0;
        for k in 0..p + half + 1 {
            if beyond(px(k)) {
                count += 1;
                if count > half {
                    return true;
                }
            } else {
                count = 0;
            }
        }
        false
    };
    let corner = (d & 1 != 0 && run(&|x| x < v - t)) || (d & 2 != 0 && run(&|x| x > v + t));
    if !corner {
        return None;
    }
    // cornerScore<P> (its SIMD form, used on every OpenCV build):
    // max over the P arcs of K + 1 of max(min d, −max d), minus 1.
    let dk: Vec<i32> = (0..p).map(|k| v - px(k)).collect();
    let best = (0..p)
        .map(|s| {
            let arc = (0..=half).map(|j| dk[(s + j) % p]);
            let (mn, mx) = arc.fold((i32::MAX, i32::MIN), |(a, b), x| (a.min(x), b.max(x)));
            mn.max(-mx)
        })
        .max()
        .unwrap_or(0);
    Some(best as u8)
}

/// Pixels processed together by [`chunk_corners`] on the baseline target
/// (one SSE2 / NEON register).
const LANES: usize = 16;
/// Pixels processed together when AVX2 is available (one AVX2 register).
#[cfg(target_arch = "x86_64")]
const WIDE_LANES: usize = 32;

/// Whether [`scan_row_wide`] may use AVX2. Only integer instructions
/// differ, so the corners are the same either way.
fn wide_lanes_available() -> bool {
    crate::image::simd::avx2()
}

/// [`scan_row`] with 32 lanes compiled for AVX2.
#[cfg(target_arch = "x86_64")]
fn scan_row_wide(
    data: &[u8],
    base: usize,
    ex0: usize,
    ex1: usize,
    t: u8,
    offsets: &[isize; 16],
    emit: &mut impl FnMut(usize, u8),
) {
    #[target_feature(enable = "avx2")]
    fn avx2<F: FnMut(usize, u8)>(
        data: &[u8],
        base: usize,
        ex0: usize,
        ex1: usize,
        t: u8,
        offsets: &[isize; 16],
        emit: &mut F,
    ) {
        scan_row::<WIDE_LANES>(data, base, ex0, ex1, t, offsets, emit);
    }
    assert!(wide_lanes_available(), "AVX2 path called without AVX2");
    // SAFETY: the CPU supports AVX2 (checked just above); `avx2` is safe
    // code otherwise.
    unsafe { avx2(data, base, ex0, ex1, t, offsets, emit) }
}

/// Without AVX2 the wide path is the baseline one.
#[cfg(not(target_arch = "x86_64"))]
fn scan_row_wide(
    data: &[u8],
    base: usize,
    ex0: usize,
    ex1: usize,
    t: u8,
    offsets: &[isize; 16],
    emit: &mut impl FnMut(usize, u8),
) {
    scan_row::<LANES>(data, base, ex0, ex1, t, offsets, emit);
}

/// Runs the segment test on columns `ex0..ex1` of the row starting at
/// `base`, calling `emit(x, score + 1)` for every corner, left to right.
#[inline(always)]
fn scan_row<const L: usize>(
    data: &[u8],
    base: usize,
    ex0: usize,
    ex1: usize,
    t: u8,
    offsets: &[isize; 16],
    emit: &mut (impl FnMut(usize, u8) + ?Sized),
) {
    if ex1 - ex0 < L {
        for x in ex0..ex1 {
            if let Some(s1) = segment_test(data, base + x, offsets, t) {
                emit(x, s1);
            }
        }
        return;
    }
    // Every chunk's loads lie between the first chunk's lowest circle pixel
    // and the last chunk's highest one: one check per row instead of one
    // per load.
    let lo = offsets.iter().copied().min().unwrap_or(0).min(0);
    let hi = offsets.iter().copied().max().unwrap_or(0).max(0);
    assert!(
        (base + ex0) as isize + lo >= 0 && (base + ex1) as isize + hi <= data.len() as isize,
        "FAST circle inside the image"
    );
    // Chunks of L pixels; the last one is shifted left to end at ex1 and
    // skips the lanes the previous chunk covered.
    let mut done = ex0;
    while done < ex1 {
        let start = done.min(ex1 - L);
        // SAFETY: base + ex0 ≤ base + start ≤ base + ex1 − L, so every
        // load of the chunk lies inside `data` (asserted above).
        let (mut mask, s1) = unsafe { chunk_corners::<L>(data, base + start, offsets, t) };
        mask &= !0u64 << (done - start);
        while mask != 0 {
            let i = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            emit(start + i, s1[i]);
        }
        done = start + L;
    }
}

/// `L` consecutive pixels starting at `at`, unchecked.
///
/// # Safety
/// `at + L` must not exceed `data.len()`.
#[inline(always)]
unsafe fn load<const L: usize>(data: &[u8], at: usize) -> [u8; L] {
    debug_assert!(at + L <= data.len());
    // SAFETY: `at..at + L` lies inside `data` (caller's contract); `[u8; L]`
    // has alignment 1.
    unsafe { std::ptr::read_unaligned(data.as_ptr().add(at) as *const [u8; L]) }
}

/// The segment test and score of the `L` pixels starting at `centre`:
/// a bit mask of corners (bit `i` for pixel `centre + i`) and per lane
/// `score + 1` (meaningful where the bit is set).
///
/// A compass pre-test first (two compass pixels a quarter turn apart both
/// brighter than `v + t` or both darker than `v − t`, saturated: any 9-arc
/// contains such a pair), as OpenCV's SIMD loop. Then, with `⊖` saturating
/// subtraction, `s = max over 9-arcs A of max(v ⊖ max_A c, min_A c ⊖ v)`:
/// `p` is a corner iff `s > t` (some arc lies entirely beyond `v ± t`), and
/// for a corner `s − 1` is `cornerScore<16>` (the saturation only clips
/// arcs that do not attain the maximum). Fixed-width lane loops on `u8`, so
/// that it vectorises.
///
/// # Safety
/// `centre..centre + L` and every `centre + offsets[k]..+ L` must lie
/// inside `data`.
#[inline(always)]
unsafe fn chunk_corners<const L: usize>(
    data: &[u8],
    centre: usize,
    offsets: &[isize; 16],
    t: u8,
) -> (u64, [u8; L]) {
    let at = |k: usize| (centre as isize + offsets[k]) as usize;
    // SAFETY (every load below): inside `data` by the caller's contract.
    let v = unsafe { load::<L>(data, centre) };
    let mut hi = [0u8; L];
    let mut lo = [0u8; L];
    for i in 0..L {
        hi[i] = v[i].saturating_add(t);
        lo[i] = v[i].saturating_sub(t);
    }
    let (c0, c1) = unsafe { (load::<L>(data, at(0)), load::<L>(data, at(4))) };
    let (c2, c3) = unsafe { (load::<L>(data, at(8)), load::<L>(data, at(12))) };
    let mut flag = [0u8; L];
    for i in 0..L {
        let (h, l) = (hi[i], lo[i]);
        let b = |p: u8| 0u8.wrapping_sub(u8::from(p > h));
        let d = |p: u8| 0u8.wrapping_sub(u8::from(p < l));
        let (b0, b1, b2, b3) = (b(c0[i]), b(c1[i]), b(c2[i]), b(c3[i]));
        let (d0, d1, d2, d3) = (d(c0[i]), d(c1[i]), d(c2[i]), d(c3[i]));
        flag[i] = (b0 & b1)
            | (b1 & b2)
            | (b2 & b3)
            | (b3 & b0)
            | (d0 & d1)
            | (d1 & d2)
            | (d2 & d3)
            | (d3 & d0);
    }
    if flag.iter().fold(0u8, |a, &f| a | f) == 0 {
        return (0, [0; L]);
    }
    let p: [[u8; L]; 16] = std::array::from_fn(|k| unsafe { load::<L>(data, at(k)) });
    // Maximum and minimum of every circular 9-arc, by doubling windows of
    // 2, 4 and 8 and one more pixel.
    let window = |a: &[[u8; L]; 16], step: usize, f: fn(u8, u8) -> u8| {
        let mut out = [[0u8; L]; 16];
        for k in 0..16 {
            for i in 0..L {
                out[k][i] = f(a[k][i], a[(k + step) % 16][i]);
            }
        }
        out
    };
    let mx8 = window(&window(&window(&p, 1, u8::max), 2, u8::max), 4, u8::max);
    let mn8 = window(&window(&window(&p, 1, u8::min), 2, u8::min), 4, u8::min);
    let mut score = [0u8; L];
    for k in 0..16 {
        let last = &p[(k + ARC - 1) % 16];
        for i in 0..L {
            let mx9 = mx8[k][i].max(last[i]);
            let mn9 = mn8[k][i].min(last[i]);
            // Darker arc: v − max > t; brighter arc: min − v > t.
            let s = v[i].saturating_sub(mx9).max(mn9.saturating_sub(v[i]));
            score[i] = score[i].max(s);
        }
    }
    let mut mask = 0u64;
    for (i, &s) in score.iter().enumerate() {
        mask |= u64::from(s > t) << i;
    }
    (mask, score)
}

/// Whether the 16-bit circular mask has 9 contiguous set bits.
#[inline]
fn has_arc(mask: u32) -> bool {
    let m = mask | (mask << 16);
    let mut r = m;
    for k in 1..ARC {
        r &= m >> k;
    }
    r & 0xFFFF != 0
}

/// The full segment test at `centre`, one pixel at a time; `Some(score + 1)`
/// for a corner.
#[inline]
fn segment_test(data: &[u8], centre: usize, offsets: &[isize; 16], t: u8) -> Option<u8> {
    let v = data[centre] as i16;
    let mut ring = [0i16; 16];
    for (r, &o) in ring.iter_mut().zip(offsets) {
        *r = data[(centre as isize + o) as usize] as i16;
    }
    let (hi, lo) = (v + t as i16, v - t as i16);
    let mut bright = 0u32;
    let mut dark = 0u32;
    for (k, &p) in ring.iter().enumerate() {
        bright |= u32::from(p > hi) << k;
        dark |= u32::from(p < lo) << k;
    }
    if !has_arc(bright) && !has_arc(dark) {
        return None;
    }
    Some(corner_score(v, &ring) + 1)
}

/// `cornerScore<16>`: `max over arcs of max(min d, −max d) − 1`, `d = v − ring`.
///
/// The minimum and maximum over each 9-arc come from windows of 2, 4 and 8
/// (doubling) plus one more element.
#[inline]
fn corner_score(v: i16, ring: &[i16; 16]) -> u8 {
    let d: [i16; 32] = std::array::from_fn(|k| v - ring[k % 16]);
    let mut mn2 = [0i16; 30];
    let mut mx2 = [0i16; 30];
    for s in 0..30 {
        mn2[s] = d[s].min(d[s + 1]);
        mx2[s] = d[s].max(d[s + 1]);
    }
    let mut mn4 = [0i16; 24];
    let mut mx4 = [0i16; 24];
    for s in 0..24 {
        mn4[s] = mn2[s].min(mn2[s + 2]);
        mx4[s] = mx2[s].max(mx2[s + 2]);
    }
    let mut best_min = i16::MIN;
    let mut least_max = i16::MAX;
    for s in 0..16 {
        let mn9 = mn4[s].min(mn4[s + 4]).min(d[s + 8]);
        let mx9 = mx4[s].max(mx4[s + 4]).max(d[s + 8]);
        best_min = best_min.max(mn9);
        least_max = least_max.min(mx9);
    }
    (best_min.max(-least_max) - 1) as u8
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Naive twin: OpenCV's scalar `FAST_t` loop and scalar `cornerScore`
    /// transcribed literally (consecutive counting over 25 pixels, score by
    /// raising the threshold until the test fails), with a full score image.
    fn naive(img: &GrayImage, threshold: i32, nonmax: bool) -> Vec<(usize, usize, u8)> {
        let (w, h) = (img.width(), img.height());
        let t = threshold.clamp(0, 255);
        let px = |x: usize, y: usize, k: usize| {
            let (dx, dy) = CIRCLE[k % 16];
            img.get((x as isize + dx) as usize, (y as isize + dy) as usize) as i32
        };
        let is_corner = |x: usize, y: usize, t: i32| {
            let v = img.get(x, y) as i32;
            let (mut cb, mut cd) = (0, 0);
            for k in 0..25 {
                let p = px(x, y, k);
                cb = if p > v + t { cb + 1 } else { 0 };
                cd = if p < v - t { cd + 1 } else { 0 };
                if cb >= 9 || cd >= 9 {
                    return true;
                }
            }
            false
        };
        let mut score = vec![0i32; w * h];
        let mut corners: Vec<(usize, usize)> = Vec::new();
        if w < 7 || h < 7 {
            return Vec::new();
        }
        for y in 3..h - 3 {
            for x in 3..w - 3 {
                if is_corner(x, y, t) {
                    let mut s = t;
                    while is_corner(x, y, s + 1) {
                        s += 1;
                    }
                    score[y * w + x] = if nonmax { s } else { 0 };
                    corners.push((x, y));
                }
            }
        }
        corners
            .into_iter()
            .filter(|&(x, y)| {
                let s = score[y * w + x];
                !nonmax
                    || [
                        (-1, -1),
                        (0, -1),
                        (1, -1),
                        (-1, 0),
                        (1, 0),
                        (-1, 1),
                        (0, 1),
                        (1, 1),
                    ]
                    .iter()
                    .all(|&(dx, dy)| {
                        let (nx, ny) = ((x as isize + dx) as usize, (y as isize + dy) as usize);
                        s > score[ny * w + nx]
                    })
            })
            .map(|(x, y)| (x, y, score[y * w + x] as u8))
            .collect()
    }

    fn view(img: &GrayImage) -> View<'_> {
        View {
            data: img.data(),
            origin: 0,
            stride: img.width(),
            width: img.width(),
            height: img.height(),
        }
    }

    fn random_image(w: usize, h: usize, seed: u64, levels: u8) -> GrayImage {
        crate::image::test_levels(w, h, seed, levels)
    }

    #[test]
    fn blank_and_tiny_images_have_no_corners() {
        let p = FastParams::default();
        assert!(detect_fast(&GrayImage::filled(50, 40, 128), &p).is_empty());
        assert!(detect_fast(&GrayImage::filled(6, 6, 0), &p).is_empty());
    }

    #[test]
    fn isolated_bright_dot_is_a_corner() {
        let mut img = GrayImage::filled(15, 15, 10);
        img.data_mut()[7 * 15 + 7] = 200;
        let kps = detect_fast(&img, &FastParams::default());
        assert_eq!(kps.len(), 1);
        let k = kps[0];
        assert_eq!(
            (k.x, k.y, k.size, k.angle, k.octave, k.class_id),
            (7.0, 7.0, 7.0, -1.0, 0, -1)
        );
        // Every circle pixel differs by 190: score 189.
        assert_eq!(k.response, 189.0);
    }

    proptest! {
        #[test]
        fn matches_naive(w in 7usize..80, h in 7usize..40, seed in any::<u64>(),
                         levels in 2u8..6, t in 0i32..60, nonmax in any::<bool>()) {
            let img = random_image(w, h, seed, levels);
            let fast: Vec<_> = detect_corners(view(&img), t, nonmax, (0, w, 0, h))
                .into_iter().map(|c| (c.x, c.y, c.score)).collect();
            prop_assert_eq!(fast, naive(&img, t, nonmax));
        }

        #[test]
        fn lane_widths_agree_with_pixelwise_test(w in 7usize..120, seed in any::<u64>(),
                                                 levels in 2u8..6, t in 0u8..60) {
            let img = random_image(w, 7, seed, levels);
            let offsets: [isize; 16] = CIRCLE.map(|(dx, dy)| dx + dy * w as isize);
            let base = 3 * w;
            let mut narrow = Vec::new();
            scan_row::<LANES>(img.data(), base, 3, w - 3, t, &offsets, &mut |x, s| narrow.push((x, s)));
            let pixelwise: Vec<_> = (3..w - 3)
                .filter_map(|x| segment_test(img.data(), base + x, &offsets, t).map(|s| (x, s)))
                .collect();
            prop_assert_eq!(&narrow, &pixelwise);
            // The wide build runs only where AVX2 is available and not
            // switched off (`VPR_FORCE_SCALAR=1`).
            if wide_lanes_available() {
                let mut wide = Vec::new();
                scan_row_wide(img.data(), base, 3, w - 3, t, &offsets, &mut |x, s| wide.push((x, s)));
                prop_assert_eq!(&wide, &pixelwise);
            }
        }

        #[test]
        fn keep_region_equals_filtering(w in 7usize..40, h in 7usize..40, seed in any::<u64>(),
                                        x0 in 0usize..20, y0 in 0usize..20, x1 in 0usize..40, y1 in 0usize..40) {
            let img = random_image(w, h, seed, 3);
            let all = detect_corners(view(&img), 20, true, (0, w, 0, h));
            let want: Vec<_> = all.into_iter()
                .filter(|c| (x0..x1).contains(&c.x) && (y0..y1).contains(&c.y)).collect();
            prop_assert_eq!(detect_corners(view(&img), 20, true, (x0, x1, y0, y1)), want);
        }
    }
}
