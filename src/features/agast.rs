//! AGAST and OAST corners (Mair et al.), exactly as OpenCV's
//! `AgastFeatureDetector`, and the AGAST corner scores BRISK is built on.
//!
//! # Algorithm
//! A pixel `p` of intensity `v` is tested against the `n` pixels `cₖ` of a
//! ring around it (the *mask*): OAST-9/16 uses the Bresenham circle of
//! radius 3 (16 pixels), AGAST-7/12d a diamond of radius 3, AGAST-7/12s a
//! square of radius 2 (12 pixels each) and AGAST-5/8 the 8-neighbourhood.
//! 1. **Accelerated segment test**: `p` is a corner at threshold `t` when
//!    `k` contiguous ring pixels (9, 7, 7 or 5) are all brighter than `v + t`
//!    or all darker than `v − t`. Pixels closer to the edge than the ring's
//!    radius are not tested.
//! 2. **Score** (`agast_cornerScore`): the largest threshold at which `p` is
//!    still a corner, found by OpenCV with a binary search over `[t, 255)`.
//!    The test is monotone in the threshold, so the search returns
//!    `M − 1` for a corner, with
//!    `M = max over the n arcs A of k pixels of max(min_A c − v, v − max_A c)`,
//!    and the lower bound `b` of the search when `p` fails at `b` already.
//!    This module computes `M` directly and never runs the search.
//! 3. **Non-maximum suppression** (optional, `agast.cpp` `AGAST`): corners
//!    that touch horizontally or vertically (the one to the left, the one
//!    above) are merged into blocks by a union-find pass in raster order; a
//!    corner whose score is lower than its block's maximum points to it, and
//!    a tie keeps the later corner. The block maxima are kept.
//!
//! Keypoints are emitted in raster order with `size = 7`, `angle = −1`,
//! `octave = 0`, `class_id = −1` and `response = score`.
//!
//! # OpenCV parity
//! `features2d/src/agast.cpp` (`AGAST`, `OAST_9_16`, `AGAST_5_8`, …) and
//! `agast_score.cpp` (`makeAgastOffsets`, `agast_cornerScore`), OpenCV 4.10.
//! OpenCV evaluates the segment test with generated decision trees (two
//! per AGAST mask, switched by how homogeneous the last pixel was); the
//! trees are complete, so they decide exactly the segment test, which this
//! module evaluates by arc minima and maxima instead. Integer arithmetic
//! only: the corners and scores are exact (`tests/agast_parity.rs`).
//!
//! A detection mask ([`Detector::detect_masked`]) is applied as
//! `AgastFeatureDetector::detect` applies it: `runByPixelsMask` after the
//! non-maximum suppression.
//!
//! # Speed
//! Scores are computed in chunks of 32 pixels of a row, 16 or 32 lanes at a
//! time (`u8` saturating arithmetic, which compiles to SSE2 / NEON / AVX2),
//! with the arc extremes built from windows of 1, 2, 4 and 8 ring pixels,
//! and only where they are needed: a chunk whose four compass pixels already
//! rule out a corner at the threshold is skipped (`LazyScores`), so an image
//! with few corners costs little more than reading it.
//!
//! Mair, Hager, Burschka, Suppa, Hirzinger, "Adaptive and Generic Corner
//! Detection Based on the Accelerated Segment Test", ECCV 2010.
//!
//! # Example
//! ```
//! use vpr::features::agast::{detect_agast, AgastParams};
//! use vpr::image::GrayImage;
//!
//! let mut img = GrayImage::filled(15, 15, 10);
//! img.data_mut()[7 * 15 + 7] = 200;
//! let kps = detect_agast(&img, &AgastParams::default())?;
//! assert_eq!(kps.len(), 1);
//! // Every circle pixel is 190 darker than the centre.
//! assert_eq!((kps[0].x, kps[0].y, kps[0].response), (7.0, 7.0, 189.0));
//! # Ok::<(), vpr::error::Error>(())
//! ```

use super::params::{Access, Param, Params};
use super::{keypoints_only, DescriptorKind, Detector, Features, KeyPoint};
use crate::error::Result;
use crate::image::GrayImage;

/// The AGAST mask (`AgastFeatureDetector::DetectorType`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum AgastType {
    /// `AGAST_5_8` (0): 5 of the 8 neighbours.
    Agast5_8,
    /// `AGAST_7_12d` (1): 7 of 12 pixels on a diamond of radius 3.
    Agast7_12d,
    /// `AGAST_7_12s` (2): 7 of 12 pixels on a square of radius 2.
    Agast7_12s,
    /// `OAST_9_16` (3, the default): 9 of the 16 pixels of the radius-3 circle.
    Oast9_16,
}

impl AgastType {
    /// Every mask, in OpenCV's enum order; the index is OpenCV's value.
    pub const ALL: [AgastType; 4] = [
        AgastType::Agast5_8,
        AgastType::Agast7_12d,
        AgastType::Agast7_12s,
        AgastType::Oast9_16,
    ];

    /// The names used in detector specs, in the order of [`AgastType::ALL`].
    pub const NAMES: [&'static str; 4] = ["agast_5_8", "agast_7_12d", "agast_7_12s", "oast_9_16"];

    /// The lower-case name used in detector specs (`agast_5_8`, …, `oast_9_16`).
    pub fn name(self) -> &'static str {
        AgastType::NAMES[self as usize]
    }

    /// The ring as (dx, dy) in OpenCV's `makeAgastOffsets` order.
    pub(crate) fn ring(self) -> &'static [(isize, isize)] {
        match self {
            AgastType::Agast5_8 => &OFFSETS_8,
            AgastType::Agast7_12d => &OFFSETS_12D,
            AgastType::Agast7_12s => &OFFSETS_12S,
            AgastType::Oast9_16 => &OFFSETS_16,
        }
    }

    /// Contiguous ring pixels a corner needs (the lane code takes it as a
    /// const parameter).
    #[cfg(test)]
    pub(crate) fn arc(self) -> usize {
        match self {
            AgastType::Agast5_8 => 5,
            AgastType::Agast7_12d | AgastType::Agast7_12s => 7,
            AgastType::Oast9_16 => 9,
        }
    }

    /// Largest |dx| or |dy| of the ring: corners are tested this far inside.
    pub(crate) fn radius(self) -> usize {
        match self {
            AgastType::Agast5_8 => 1,
            AgastType::Agast7_12s => 2,
            AgastType::Agast7_12d | AgastType::Oast9_16 => 3,
        }
    }
}

/// `offsets16` of `makeAgastOffsets` (the OAST-9/16 ring, shared with
/// BRISK's tests).
pub(crate) const OFFSETS_16: [(isize, isize); 16] = [
    (-3, 0),
    (-3, -1),
    (-2, -2),
    (-1, -3),
    (0, -3),
    (1, -3),
    (2, -2),
    (3, -1),
    (3, 0),
    (3, 1),
    (2, 2),
    (1, 3),
    (0, 3),
    (-1, 3),
    (-2, 2),
    (-3, 1),
];
/// `offsets12d` of `makeAgastOffsets`.
const OFFSETS_12D: [(isize, isize); 12] = [
    (-3, 0),
    (-2, -1),
    (-1, -2),
    (0, -3),
    (1, -2),
    (2, -1),
    (3, 0),
    (2, 1),
    (1, 2),
    (0, 3),
    (-1, 2),
    (-2, 1),
];
/// `offsets12s` of `makeAgastOffsets`.
const OFFSETS_12S: [(isize, isize); 12] = [
    (-2, 0),
    (-2, -1),
    (-1, -2),
    (0, -2),
    (1, -2),
    (2, -1),
    (2, 0),
    (2, 1),
    (1, 2),
    (0, 2),
    (-1, 2),
    (-2, 1),
];
/// `offsets8` of `makeAgastOffsets`.
const OFFSETS_8: [(isize, isize); 8] = [
    (-1, 0),
    (-1, -1),
    (0, -1),
    (1, -1),
    (1, 0),
    (1, 1),
    (0, 1),
    (-1, 1),
];

/// `KeyPoint::size` of an AGAST keypoint (`KeyPoint(Point2f(x, y), 7.0f)`).
const AGAST_KEYPOINT_SIZE: f32 = 7.0;

/// `AgastFeatureDetector::create()` parameters; `Default` equals
/// `cv2.AgastFeatureDetector_create()`. The ranges are those of
/// [`Params::TABLE`], checked by [`Agast::new`] and [`detect_agast`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AgastParams {
    /// Intensity difference the arc pixels must exceed (`threshold`, gray
    /// levels, 0..=255; default 10).
    pub threshold: i32,
    /// Keep only the maximum of each block of touching corners
    /// (`nonmaxSuppression`, default `true`).
    pub nonmax_suppression: bool,
    /// The mask (`type`, default [`AgastType::Oast9_16`]).
    pub kind: AgastType,
}

impl Default for AgastParams {
    fn default() -> Self {
        AgastParams {
            threshold: 10,
            nonmax_suppression: true,
            kind: AgastType::Oast9_16,
        }
    }
}

/// Detects AGAST corners like `cv::AgastFeatureDetector::detect`.
#[doc(hidden)]
pub fn detect_agast(img: &GrayImage, params: &AgastParams) -> Result<Vec<KeyPoint>> {
    params.validate()?;
    let mut map = LazyScores::new(img, params.kind);
    let mut corners: Vec<(usize, usize, u8)> = map
        .corners(img, params.threshold)
        .into_iter()
        .map(|(x, y)| (x, y, map.get(img, x, y) - 1))
        .collect();
    if params.nonmax_suppression {
        corners = suppress(&corners);
    }
    Ok(corners
        .into_iter()
        .map(|(x, y, s)| KeyPoint {
            x: x as f32,
            y: y as f32,
            size: AGAST_KEYPOINT_SIZE,
            angle: -1.0,
            response: s as f32,
            octave: 0,
            class_id: -1,
        })
        .collect())
}

impl Params for AgastParams {
    const DETECTOR: &'static str = "agast";

    const TABLE: &'static [Param<Self>] = &[
        Param {
            key: "threshold",
            opencv: "threshold",
            doc: "intensity difference the arc pixels must exceed, in gray levels",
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
            doc: "keep only the maximum of each block of touching corners",
            access: Access::Bool {
                get: |p| p.nonmax_suppression,
                set: |p, v| p.nonmax_suppression = v,
            },
        },
        Param {
            key: "type",
            opencv: "type",
            doc: "the mask: AGAST 5/8, 7/12 diamond, 7/12 square or OAST 9/16",
            access: Access::Choice {
                choices: &AgastType::NAMES,
                get: |p| p.kind as usize,
                set: |p, i| p.kind = AgastType::ALL[i],
            },
        },
    ];
}

/// AGAST as a keypoint-only [`Detector`] (registry name `agast`).
#[derive(Clone, Debug, Default)]
pub struct Agast {
    params: AgastParams,
}

impl Agast {
    /// An AGAST detector with the given parameters.
    pub fn new(params: AgastParams) -> Result<Agast> {
        params.validate()?;
        Ok(Agast { params })
    }
}

impl Detector for Agast {
    fn name(&self) -> &'static str {
        "agast"
    }

    fn spec(&self) -> String {
        self.params.canonical()
    }

    fn descriptor(&self) -> Option<DescriptorKind> {
        None
    }

    fn detect(&self, image: &GrayImage) -> Result<Vec<KeyPoint>> {
        detect_agast(image, &self.params)
    }

    /// OpenCV's `detect(img, kps, mask)`: every corner is detected and
    /// suppressed unmasked, then `runByPixelsMask` drops the masked ones,
    /// so a masked-out corner can still suppress an unmasked neighbour.
    fn detect_masked(&self, image: &GrayImage, mask: Option<&GrayImage>) -> Result<Vec<KeyPoint>> {
        crate::features::check_mask(image, mask)?;
        let mut kps = detect_agast(image, &self.params)?;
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

/// OpenCV's block suppression (`AGAST`, `nonmax_suppression`) over corners
/// `(x, y, score)` in raster order: `flag[i]` is −1 for a block maximum or
/// the index of a larger corner of the same block.
fn suppress(kpts: &[(usize, usize, u8)]) -> Vec<(usize, usize, u8)> {
    let n = kpts.len();
    let mut flags = vec![-1isize; n];
    let (mut last_row, mut next_last_row) = (0usize, 0usize);
    let (mut last_row_ind, mut next_last_row_ind) = (0usize, 0usize);
    let root = |flags: &[isize], mut w: usize| {
        while flags[w] != -1 {
            w = flags[w] as usize;
        }
        w
    };
    for curr in 0..n {
        let (cx, cy, cs) = kpts[curr];
        if last_row + 1 < cy {
            last_row = next_last_row;
            last_row_ind = next_last_row_ind;
        }
        if next_last_row != cy {
            next_last_row = cy;
            next_last_row_ind = curr;
        }
        if last_row + 1 == cy {
            // The corner directly above, if any (OpenCV's scan stops at
            // `curr` at the latest, which is on the current row).
            while kpts[last_row_ind].0 < cx && kpts[last_row_ind].1 == last_row {
                last_row_ind += 1;
            }
            if kpts[last_row_ind].0 == cx && last_row_ind != curr {
                let w = root(&flags, last_row_ind);
                if cs < kpts[w].2 {
                    flags[curr] = w as isize;
                } else {
                    flags[w] = curr as isize;
                }
            }
        }
        if curr != 0 && kpts[curr - 1].1 == cy && kpts[curr - 1].0 + 1 == cx {
            let above = flags[curr];
            let t = root(&flags, curr - 1);
            if above == -1 {
                if t != curr {
                    if cs < kpts[t].2 {
                        flags[curr] = t as isize;
                    } else {
                        flags[t] = curr as isize;
                    }
                }
            } else if t as isize != above {
                let a = above as usize;
                if kpts[a].2 < kpts[t].2 {
                    flags[a] = t as isize;
                    flags[curr] = t as isize;
                } else {
                    flags[t] = above;
                    flags[curr] = above;
                }
            }
        }
    }
    kpts.iter()
        .zip(&flags)
        .filter(|(_, &f)| f == -1)
        .map(|(k, _)| *k)
        .collect()
}

/// `M` of the module docs, saturated to `0..=255`, computed a chunk of
/// [`CHUNK`] pixels of a row at a time, when first needed (OpenCV scores
/// lazily too: `agast_cornerScore` runs only where BRISK asks).
///
/// A pixel is a corner at threshold `t ≥ 0` iff its value exceeds `t`, and
/// then `value − 1` is `agast_cornerScore`. `value.saturating_sub(1)` is the
/// score searched from 0 (`agast_cornerScore(…, 0)`), which BRISK uses.
/// Pixels within the ring's radius of the edge have `M = 0`.
///
/// [`corners`](LazyScores::corners) skips a chunk without computing it
/// when a cheap bound shows no pixel of it can be a corner: every arc of
/// `K` contiguous ring pixels contains two *compass* pixels a quarter of
/// the ring apart (`K ≥ N/2 + 1`), so
/// `M ≤ max over those four pairs (a, b) of max(min(a, b) − v, v − max(a, b))`.
pub(crate) struct LazyScores {
    kind: AgastType,
    w: usize,
    h: usize,
    /// `M` by row; a row is allocated when its first chunk is computed
    /// (most rows of an image with few corners never are).
    rows: Vec<Vec<u8>>,
    /// Per row and chunk: whether `rows` holds its values.
    done: Vec<bool>,
    /// Chunks per row (0 when the image is smaller than the ring).
    chunks: usize,
    wide: bool,
}

/// Pixels per chunk of a [`LazyScores`] row (one AVX2 register, two SSE2 /
/// NEON ones).
const CHUNK: usize = 32;

impl LazyScores {
    /// An empty map of `img`'s size: nothing computed yet.
    pub(crate) fn new(img: &GrayImage, kind: AgastType) -> LazyScores {
        let (w, h) = (img.width(), img.height());
        let r = kind.radius();
        let chunks = if w > 2 * r && h > 2 * r {
            (w - 2 * r).div_ceil(CHUNK)
        } else {
            0
        };
        LazyScores {
            kind,
            w,
            h,
            rows: vec![Vec::new(); h],
            done: vec![false; h * chunks],
            chunks,
            wide: wide_lanes_available(),
        }
    }

    /// `M` at `(x, y)` of `img` (the image the map was made for).
    #[inline]
    pub(crate) fn get(&mut self, img: &GrayImage, x: usize, y: usize) -> u8 {
        let r = self.kind.radius();
        if x < r || y < r || x + r >= self.w || y + r >= self.h {
            return 0;
        }
        let c = ((x - r) / CHUNK).min(self.chunks - 1);
        if !self.done[y * self.chunks + c] {
            self.fill(img, y, c);
        }
        self.rows[y][x]
    }

    /// Every pixel with `M > t` (`t ≥ 0`), in raster order, as `(x, y)`.
    pub(crate) fn corners(&mut self, img: &GrayImage, t: i32) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        let r = self.kind.radius();
        if self.chunks == 0 {
            return out;
        }
        let narrow = self.w - 2 * r < CHUNK;
        for y in r..self.h - r {
            for c in 0..self.chunks {
                let own0 = r + c * CHUNK;
                let own1 = (own0 + CHUNK).min(self.w - r);
                if !self.done[y * self.chunks + c] {
                    if !narrow && i32::from(self.bound(img, y, c)) <= t {
                        continue;
                    }
                    self.fill(img, y, c);
                }
                let row = &self.rows[y];
                for (x, &m) in row.iter().enumerate().take(own1).skip(own0) {
                    if i32::from(m) > t {
                        out.push((x, y));
                    }
                }
            }
        }
        out
    }

    /// First column of chunk `c` (the last chunk is shifted left to end at
    /// `w − r`, overlapping its neighbour).
    fn start(&self, c: usize) -> usize {
        let r = self.kind.radius();
        (r + c * CHUNK).min(self.w - r - CHUNK)
    }

    /// The compass bound of the module docs, maximised over chunk `c` of
    /// row `y` (a full chunk: the row is at least [`CHUNK`] wide).
    fn bound(&self, img: &GrayImage, y: usize, c: usize) -> u8 {
        let centre = y * self.w + self.start(c);
        let (data, w, wide) = (img.data(), self.w, self.wide);
        match self.kind {
            AgastType::Oast9_16 => {
                chunk_bound::<16>(data, centre, &offsets(self.kind.ring(), w), wide)
            }
            AgastType::Agast7_12d | AgastType::Agast7_12s => {
                chunk_bound::<12>(data, centre, &offsets(self.kind.ring(), w), wide)
            }
            AgastType::Agast5_8 => {
                chunk_bound::<8>(data, centre, &offsets(self.kind.ring(), w), wide)
            }
        }
    }

    /// Computes chunk `c` of row `y` into `rows`.
    fn fill(&mut self, img: &GrayImage, y: usize, c: usize) {
        let r = self.kind.radius();
        let (data, w, wide) = (img.data(), self.w, self.wide);
        self.done[y * self.chunks + c] = true;
        if self.rows[y].is_empty() {
            self.rows[y] = vec![0; w];
        }
        let row = &mut self.rows[y];
        if w - 2 * r < CHUNK {
            // Narrower than one chunk: pixel by pixel.
            for (x, out) in row.iter_mut().enumerate().take(w - r).skip(r) {
                let centre = y * w + x;
                *out = match self.kind {
                    AgastType::Oast9_16 => {
                        pixel_score::<16, 9>(data, centre, &offsets(self.kind.ring(), w))
                    }
                    AgastType::Agast7_12d | AgastType::Agast7_12s => {
                        pixel_score::<12, 7>(data, centre, &offsets(self.kind.ring(), w))
                    }
                    AgastType::Agast5_8 => {
                        pixel_score::<8, 5>(data, centre, &offsets(self.kind.ring(), w))
                    }
                };
            }
            return;
        }
        let x0 = self.start(c);
        let centre = y * w + x0;
        let out = &mut self.rows[y][x0..x0 + CHUNK];
        match self.kind {
            AgastType::Oast9_16 => {
                chunk_fill::<16, 9>(data, centre, &offsets(self.kind.ring(), w), out, wide)
            }
            AgastType::Agast7_12d | AgastType::Agast7_12s => {
                chunk_fill::<12, 7>(data, centre, &offsets(self.kind.ring(), w), out, wide)
            }
            AgastType::Agast5_8 => {
                chunk_fill::<8, 5>(data, centre, &offsets(self.kind.ring(), w), out, wide)
            }
        }
    }
}

/// `M` of every pixel of `img`, row-major: the whole [`LazyScores`] map.
#[cfg(test)]
pub(crate) fn raw_score_map(img: &GrayImage, kind: AgastType) -> Vec<u8> {
    let mut map = LazyScores::new(img, kind);
    let mut out = vec![0u8; img.width() * img.height()];
    for y in 0..img.height() {
        for x in 0..img.width() {
            out[y * img.width() + x] = map.get(img, x, y);
        }
    }
    out
}

/// The ring as index offsets for a row stride (`makeAgastOffsets`).
///
/// # Panics
/// If `ring` does not have `N` pixels (the callers pass the mask's own ring).
fn offsets<const N: usize>(ring: &[(isize, isize)], stride: usize) -> [isize; N] {
    assert_eq!(ring.len(), N, "ring of the wrong length");
    std::array::from_fn(|k| ring[k].0 + ring[k].1 * stride as isize)
}

/// Pixels scored together on the baseline target (one SSE2 / NEON register).
const LANES: usize = 16;
/// Pixels scored together when AVX2 is available.
#[cfg(target_arch = "x86_64")]
const WIDE_LANES: usize = 32;

/// Whether the 32-lane AVX2 variant may run (integer instructions only, so
/// the scores are the same either way).
fn wide_lanes_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// `M` of the [`CHUNK`] pixels from index `centre` into `out`.
fn chunk_fill<const N: usize, const K: usize>(
    data: &[u8],
    centre: usize,
    offsets: &[isize; N],
    out: &mut [u8],
    wide: bool,
) {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        fn avx2<const N: usize, const K: usize>(
            data: &[u8],
            centre: usize,
            offsets: &[isize; N],
            out: &mut [u8],
        ) {
            chunk_fill_lanes::<N, K, WIDE_LANES>(data, centre, offsets, out);
        }
        if wide {
            assert!(wide_lanes_available(), "AVX2 path called without AVX2");
            // SAFETY: the CPU supports AVX2 (checked just above); `avx2` is
            // safe code otherwise.
            unsafe { avx2::<N, K>(data, centre, offsets, out) };
            return;
        }
    }
    let _ = wide;
    chunk_fill_lanes::<N, K, LANES>(data, centre, offsets, out);
}

#[inline(always)]
fn chunk_fill_lanes<const N: usize, const K: usize, const L: usize>(
    data: &[u8],
    centre: usize,
    offsets: &[isize; N],
    out: &mut [u8],
) {
    for s in (0..CHUNK).step_by(L) {
        out[s..s + L].copy_from_slice(&chunk_scores::<N, K, L>(data, centre + s, offsets));
    }
}

/// The compass bound of [`LazyScores`], maximised over the [`CHUNK`]
/// pixels from index `centre`.
fn chunk_bound<const N: usize>(data: &[u8], centre: usize, offsets: &[isize; N], wide: bool) -> u8 {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        fn avx2<const N: usize>(data: &[u8], centre: usize, offsets: &[isize; N]) -> u8 {
            chunk_bound_lanes::<N, WIDE_LANES>(data, centre, offsets)
        }
        if wide {
            assert!(wide_lanes_available(), "AVX2 path called without AVX2");
            // SAFETY: the CPU supports AVX2 (checked just above); `avx2` is
            // safe code otherwise.
            return unsafe { avx2::<N>(data, centre, offsets) };
        }
    }
    let _ = wide;
    chunk_bound_lanes::<N, LANES>(data, centre, offsets)
}

#[inline(always)]
fn chunk_bound_lanes<const N: usize, const L: usize>(
    data: &[u8],
    centre: usize,
    offsets: &[isize; N],
) -> u8 {
    let q = N / 4;
    let mut acc = [0u8; L];
    for s in (0..CHUNK).step_by(L) {
        let v = load::<L>(data, centre + s);
        let p: [[u8; L]; 4] = std::array::from_fn(|j| {
            load::<L>(
                data,
                (centre as isize + s as isize + offsets[j * q]) as usize,
            )
        });
        for j in 0..4 {
            let (a, b) = (&p[j], &p[(j + 1) % 4]);
            for i in 0..L {
                let m = v[i]
                    .saturating_sub(a[i].max(b[i]))
                    .max(a[i].min(b[i]).saturating_sub(v[i]));
                acc[i] = acc[i].max(m);
            }
        }
    }
    acc.into_iter().max().unwrap_or(0)
}

/// Scalar `M` of the pixel at index `centre`.
fn pixel_score<const N: usize, const K: usize>(
    data: &[u8],
    centre: usize,
    offsets: &[isize; N],
) -> u8 {
    let p: [u8; N] = std::array::from_fn(|k| data[(centre as isize + offsets[k]) as usize]);
    arc_score::<N, K>(data[centre], &p)
}

/// Scalar `M` (saturated) from the centre and its ring.
#[inline(always)]
fn arc_score<const N: usize, const K: usize>(v: u8, p: &[u8; N]) -> u8 {
    let mut best = 0u8;
    for start in 0..N {
        let (mut mn, mut mx) = (255u8, 0u8);
        for j in 0..K {
            let q = p[(start + j) % N];
            mn = mn.min(q);
            mx = mx.max(q);
        }
        best = best.max(v.saturating_sub(mx)).max(mn.saturating_sub(v));
    }
    best
}

/// `L` consecutive pixels starting at `at`.
#[inline(always)]
fn load<const L: usize>(data: &[u8], at: usize) -> [u8; L] {
    let mut v = [0u8; L];
    v.copy_from_slice(&data[at..at + L]);
    v
}

/// `M` (saturated) of the `L` pixels starting at `centre`, lane-parallel.
#[inline(always)]
fn chunk_scores<const N: usize, const K: usize, const L: usize>(
    data: &[u8],
    centre: usize,
    offsets: &[isize; N],
) -> [u8; L] {
    let v = load::<L>(data, centre);
    let p: [[u8; L]; N] =
        std::array::from_fn(|k| load::<L>(data, (centre as isize + offsets[k]) as usize));
    // Circular windows of 2, 4 and 8 ring pixels.
    let window = |a: &[[u8; L]; N], step: usize, f: fn(u8, u8) -> u8| {
        let mut out = [[0u8; L]; N];
        for k in 0..N {
            for i in 0..L {
                out[k][i] = f(a[k][i], a[(k + step) % N][i]);
            }
        }
        out
    };
    let mx2 = window(&p, 1, u8::max);
    let mn2 = window(&p, 1, u8::min);
    let mx4 = window(&mx2, 2, u8::max);
    let mn4 = window(&mn2, 2, u8::min);
    let mut score = [0u8; L];
    for k in 0..N {
        // The arc of K pixels from k: windows of 4 and then 4 or 2 and 1.
        let (mut mx, mut mn) = (mx4[k], mn4[k]);
        let mut off = 4;
        let mut rest = K - 4;
        if rest >= 4 {
            for i in 0..L {
                mx[i] = mx[i].max(mx4[(k + off) % N][i]);
                mn[i] = mn[i].min(mn4[(k + off) % N][i]);
            }
            off += 4;
            rest -= 4;
        }
        if rest >= 2 {
            for i in 0..L {
                mx[i] = mx[i].max(mx2[(k + off) % N][i]);
                mn[i] = mn[i].min(mn2[(k + off) % N][i]);
            }
            off += 2;
            rest -= 2;
        }
        if rest == 1 {
            for i in 0..L {
                mx[i] = mx[i].max(p[(k + off) % N][i]);
                mn[i] = mn[i].min(p[(k + off) % N][i]);
            }
        }
        for i in 0..L {
            let s = v[i].saturating_sub(mx[i]).max(mn[i].saturating_sub(v[i]));
            score[i] = score[i].max(s);
        }
    }
    score
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Naive twin of the lane code: `M` saturated to `0..=255` at index
    /// `centre` of a row-major image of width `stride`, arc by arc.
    fn raw_score_at(data: &[u8], stride: usize, centre: usize, kind: AgastType) -> u8 {
        let ring = kind.ring();
        let n = ring.len();
        let k = kind.arc();
        let v = data[centre];
        let at = |i: usize| {
            let (dx, dy) = ring[i % n];
            data[(centre as isize + dx + dy * stride as isize) as usize]
        };
        let mut best = 0u8;
        for start in 0..n {
            let (mut mn, mut mx) = (255u8, 0u8);
            for j in 0..k {
                let p = at(start + j);
                mn = mn.min(p);
                mx = mx.max(p);
            }
            best = best.max(v.saturating_sub(mx)).max(mn.saturating_sub(v));
        }
        best
    }

    /// Naive twin of OpenCV's `agast_cornerScore`: the segment test by
    /// counting consecutive pixels around the ring twice, and the binary
    /// search of `agast_score.cpp` over `[b, 255)`.
    fn naive_is_corner(img: &GrayImage, x: usize, y: usize, kind: AgastType, t: i32) -> bool {
        let ring = kind.ring();
        let n = ring.len();
        let v = img.get(x, y) as i32;
        let (mut cb, mut cd) = (0, 0);
        for k in 0..2 * n {
            let (dx, dy) = ring[k % n];
            let p = img.get((x as isize + dx) as usize, (y as isize + dy) as usize) as i32;
            cb = if p > v + t { cb + 1 } else { 0 };
            cd = if p < v - t { cd + 1 } else { 0 };
            if cb >= kind.arc() || cd >= kind.arc() {
                return true;
            }
        }
        false
    }

    fn naive_score(img: &GrayImage, x: usize, y: usize, kind: AgastType, b: i32) -> i32 {
        let (mut bmin, mut bmax) = (b, 255);
        let mut test = (bmin + bmax) / 2;
        loop {
            if naive_is_corner(img, x, y, kind, test) {
                bmin = test;
            } else {
                bmax = test;
            }
            if bmin == bmax - 1 || bmin == bmax {
                return bmin;
            }
            test = (bmin + bmax) / 2;
        }
    }

    fn random_image(w: usize, h: usize, seed: u64, levels: u8) -> GrayImage {
        crate::image::test_levels(w, h, seed, levels)
    }

    fn kind_strategy() -> impl Strategy<Value = AgastType> {
        (0usize..4).prop_map(|i| AgastType::ALL[i])
    }

    #[test]
    fn blank_and_tiny_images_have_no_corners() {
        for kind in AgastType::ALL {
            let p = AgastParams {
                kind,
                ..AgastParams::default()
            };
            assert!(detect_agast(&GrayImage::filled(50, 40, 128), &p)
                .unwrap()
                .is_empty());
            assert!(detect_agast(&GrayImage::filled(2, 2, 0), &p)
                .unwrap()
                .is_empty());
        }
    }

    #[test]
    fn out_of_range_threshold_is_an_error() {
        let p = AgastParams {
            threshold: 256,
            ..AgastParams::default()
        };
        assert!(detect_agast(&GrayImage::filled(20, 20, 0), &p).is_err());
    }

    proptest! {
        #[test]
        fn score_map_matches_binary_search(w in 3usize..70, h in 3usize..20, seed in any::<u64>(),
                                           levels in 2u8..7, kind in kind_strategy(), b in 0i32..40) {
            let img = random_image(w, h, seed, levels);
            let raw = raw_score_map(&img, kind);
            let r = kind.radius();
            for y in 0..h {
                for x in 0..w {
                    let s = raw[y * w + x];
                    let inside = x >= r && y >= r && x + r < w && y + r < h;
                    if !inside {
                        prop_assert_eq!(s, 0);
                        continue;
                    }
                    prop_assert_eq!(s, raw_score_at(img.data(), w, y * w + x, kind));
                    // Corner at b iff s > b, and then the search returns s − 1;
                    // otherwise it returns its lower bound.
                    let corner = naive_is_corner(&img, x, y, kind, b);
                    prop_assert_eq!(corner, i32::from(s) > b);
                    let want = naive_score(&img, x, y, kind, b);
                    let got = if corner { i32::from(s) - 1 } else { b };
                    prop_assert_eq!(got, want);
                }
            }
        }

        /// The chunk skipping of `corners` loses no corner, and the lazily
        /// filled map is the same whichever lanes fill it.
        #[test]
        fn corners_are_the_pixels_above_the_threshold(w in 3usize..110, h in 3usize..14, seed in any::<u64>(),
                                                      levels in 2u8..7, kind in kind_strategy(), t in 0i32..80,
                                                      wide in any::<bool>()) {
            let img = random_image(w, h, seed, levels);
            let full = raw_score_map(&img, kind);
            let mut map = LazyScores::new(&img, kind);
            map.wide = wide && wide_lanes_available();
            let want: Vec<(usize, usize)> = (0..w * h)
                .filter(|&i| i32::from(full[i]) > t)
                .map(|i| (i % w, i / w))
                .collect();
            prop_assert_eq!(map.corners(&img, t), want);
            for y in 0..h {
                for x in 0..w {
                    prop_assert_eq!(map.get(&img, x, y), full[y * w + x]);
                }
            }
        }

        #[test]
        fn suppression_keeps_one_maximum_per_isolated_corner(w in 7usize..40, h in 7usize..30,
                                                             seed in any::<u64>()) {
            let img = random_image(w, h, seed, 3);
            let all = detect_agast(&img, &AgastParams { nonmax_suppression: false, ..AgastParams::default() }).unwrap();
            let kept = detect_agast(&img, &AgastParams::default()).unwrap();
            // Every kept corner is a corner, and a corner without 4-neighbours is kept.
            for k in &kept {
                prop_assert!(all.contains(k));
            }
            for k in &all {
                let touching = all.iter().any(|o| (o.x - k.x).abs() + (o.y - k.y).abs() == 1.0);
                if !touching {
                    prop_assert!(kept.contains(k));
                }
            }
        }
    }
}
