//! The BRISK scale space (`BriskLayer`, `BriskScaleSpace::constructPyramid`,
//! `brisk.cpp:943–962` and `2169–2406`) and its AGAST score access.
//!
//! # Layers
//! `layers = 2·octaves` (1 when `octaves = 0`): the octaves `c_i` are the
//! image and its successive halvings, the intra-octaves `d_i` lie between
//! them, starting from a 2/3 reduction of the image:
//!
//! | layer | 0 | 1 | 2 | 3 | 4 | 5 |
//! |---|---|---|---|---|---|---|
//! | made from | image | 2/3 of 0 | ½ of 0 | ½ of 1 | ½ of 2 | ½ of 3 |
//! | scale `t` | 1 | 1.5 | 2 | 3 | 4 | 6 |
//!
//! Each reduction is `INTER_AREA` to `(cols/2, rows/2)` or
//! `(2·(cols/3), 2·(rows/3))`. A layer pixel `(x, y)` sits at
//! `x·t + offset` in the image, `offset = 0.5·t − 0.5`.
//!
//! # Scores and their cache
//! OpenCV keeps one `uchar` score image per layer (`scores_`): the OAST-9/16
//! corners at the detection threshold write their score, and
//! `getAgastScore(x, y, t)` fills other pixels lazily (a stored value above 2
//! is returned as is; otherwise the score searched from `t − 1` is stored,
//! or 0 when below `t`). `isMax2D` reads this image directly, so which
//! pixels have been filled when it runs changes its tie-breaks: this module
//! reproduces the cache and its fill order exactly. The scores themselves
//! come from [`agast::LazyScores`](crate::features::agast), which computes
//! them in lanes, a chunk of a row at a time, only where they are asked
//! for (most of an image with few corners is never scored).

use std::borrow::Cow;

use crate::features::agast::{AgastType, LazyScores};
use crate::image::resize_area::resize_area;
use crate::image::GrayImage;

/// The OAST-9/16 ring radius: `getAgastScore` gives 0 this close to the edge.
const OAST_BORDER: i32 = 3;
/// The AGAST-5/8 ring radius (`getAgastScore_5_8`).
const AGAST58_BORDER: i32 = 2;

/// One layer: its image, OpenCV's score cache and its place in the image.
/// Layer 0 borrows the input image; the others own their reduction.
pub(crate) struct Layer<'a> {
    pub img: Cow<'a, GrayImage>,
    /// `M` of every pixel (see `agast::LazyScores`): corner at `t` iff `raw > t`.
    raw: LazyScores,
    /// `M` of the AGAST-5/8 mask, for layer 0 of a multi-layer pyramid
    /// (which stands in for the layer below it).
    raw_5_8: Option<LazyScores>,
    /// OpenCV's `scores_`.
    pub scores: Vec<u8>,
    /// `scale_`.
    pub scale: f32,
    /// `offset_`.
    pub offset: f32,
    pub w: i32,
    pub h: i32,
}

impl<'a> Layer<'a> {
    fn new(img: Cow<'a, GrayImage>, scale: f32, offset: f32) -> Layer<'a> {
        let raw = LazyScores::new(&img, AgastType::Oast9_16);
        let (w, h) = (img.width() as i32, img.height() as i32);
        Layer {
            scores: vec![0; img.width() * img.height()],
            raw,
            raw_5_8: None,
            img,
            scale,
            offset,
            w,
            h,
        }
    }

    /// `getAgastPoints`: the OAST-9/16 corners at `threshold` in raster
    /// order, their scores written into the cache.
    pub(crate) fn agast_points(&mut self, threshold: i32) -> Vec<(i32, i32)> {
        let w = self.w as usize;
        let corners = self.raw.corners(&self.img, threshold);
        let mut out = Vec::with_capacity(corners.len());
        for (x, y) in corners {
            // The keypoint's response is the score searched from the
            // threshold, `M − 1`; `saturate_cast<uchar>` keeps it.
            self.scores[y * w + x] = self.raw.get(&self.img, x, y) - 1;
            out.push((x as i32, y as i32));
        }
        out
    }

    /// `getAgastScore(int x, int y, int threshold)`, with its cache.
    #[inline]
    pub(crate) fn score(&mut self, x: i32, y: i32, threshold: i32) -> i32 {
        if x < OAST_BORDER
            || y < OAST_BORDER
            || x >= self.w - OAST_BORDER
            || y >= self.h - OAST_BORDER
        {
            return 0;
        }
        let i = (y * self.w + x) as usize;
        let cached = self.scores[i];
        if cached > 2 {
            return cached as i32;
        }
        // agast_cornerScore(…, threshold − 1): M − 1 if the pixel passes at
        // the search's lower bound, else that bound; then cast to uchar.
        let b = threshold - 1;
        let m = self.raw.get(&self.img, x as usize, y as usize) as i32;
        let searched = if m > b { m - 1 } else { b };
        let mut s = searched as u8;
        if (s as i32) < threshold {
            s = 0;
        }
        self.scores[i] = s;
        s as i32
    }

    /// `getAgastScore_5_8(x, y, threshold)`: the AGAST-5/8 score, uncached
    /// (layer 0 of a multi-layer pyramid only).
    pub(crate) fn score_5_8(&mut self, x: i32, y: i32, threshold: i32) -> i32 {
        if x < AGAST58_BORDER
            || y < AGAST58_BORDER
            || x >= self.w - AGAST58_BORDER
            || y >= self.h - AGAST58_BORDER
        {
            return 0;
        }
        let raw_5_8 = self
            .raw_5_8
            .as_mut()
            .expect("AGAST-5/8 scores asked of a layer other than 0 of a pyramid");
        let m = raw_5_8.get(&self.img, x as usize, y as usize) as i32;
        let b = threshold - 1;
        let searched = if m > b { m - 1 } else { b };
        let s = searched as u8 as i32;
        if s < threshold {
            0
        } else {
            s
        }
    }

    /// `getAgastScore(float xf, float yf, int threshold, 1.0f)`: bilinear
    /// interpolation of the four integer scores, truncated to `uchar`.
    #[inline]
    pub(crate) fn score_f(&mut self, xf: f32, yf: f32, threshold: i32) -> i32 {
        let x = xf as i32;
        let rx1 = xf - x as f32;
        let rx = 1.0 - rx1;
        let y = yf as i32;
        let ry1 = yf - y as f32;
        let ry = 1.0 - ry1;
        let s00 = self.score(x, y, threshold) as f32;
        let s10 = self.score(x + 1, y, threshold) as f32;
        let s01 = self.score(x, y + 1, threshold) as f32;
        let s11 = self.score(x + 1, y + 1, threshold) as f32;
        let v = rx * ry * s00 + rx1 * ry * s10 + rx * ry1 * s01 + rx1 * ry1 * s11;
        // A C float-to-uchar cast: truncate to int, keep the low byte.
        (v as i32) as u8 as i32
    }

    /// The OAST-9/16 score searched from 0 (`M − 1`, 0 where `M = 0`) of
    /// every pixel, row-major (feature `stages`): the values behind
    /// [`Layer::score`], completed where detection did not need them. The
    /// cache `scores` is left as detection left it.
    #[cfg(feature = "stages")]
    pub(crate) fn score_map(&mut self) -> Vec<u8> {
        let (w, h) = (self.w as usize, self.h as usize);
        let mut out = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                out.push(self.raw.get(&self.img, x, y).saturating_sub(1));
            }
        }
        out
    }

    /// The cached score image value at `(x, y)` as `isMax2D` reads it.
    #[inline]
    pub(crate) fn cached(&self, x: i32, y: i32) -> i32 {
        self.scores[(y * self.w + x) as usize] as i32
    }
}

/// `BriskScaleSpace::constructPyramid`: the layers of `img`.
///
/// `reduce(src, w, h)` is `cv::resize(…, INTER_AREA)`; a layer that would be
/// empty is an empty image (OpenCV would throw; here it has no corners).
pub(crate) fn build_pyramid(img: &GrayImage, layers: usize) -> Vec<Layer<'_>> {
    let mut pyr = vec![Layer::new(Cow::Borrowed(img), 1.0, 0.0)];
    if layers > 1 {
        pyr[0].raw_5_8 = Some(LazyScores::new(img, AgastType::Agast5_8));
        let (w, h) = (2 * (img.width() / 3), 2 * (img.height() / 3));
        let scale = 1.5f32;
        pyr.push(Layer::new(
            Cow::Owned(reduce(img, w, h)),
            scale,
            0.5 * scale - 0.5,
        ));
    }
    let mut i = 2;
    while i < layers {
        for k in [i - 2, i - 1] {
            let src = &pyr[k];
            let (w, h) = (src.img.width() / 2, src.img.height() / 2);
            let scale = src.scale * 2.0;
            let next = Layer::new(Cow::Owned(reduce(&src.img, w, h)), scale, 0.5 * scale - 0.5);
            pyr.push(next);
        }
        i += 2;
    }
    pyr
}

/// `INTER_AREA` to `w × h`, or an empty image.
fn reduce(src: &GrayImage, w: usize, h: usize) -> GrayImage {
    if w == 0 || h == 0 || src.width() == 0 || src.height() == 0 {
        return GrayImage::filled(0, 0, 0);
    }
    resize_area(src, w, h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    use crate::features::agast::OFFSETS_16 as RING;

    /// Naive twin of `getAgastScore(x, y, t)` without a cache: OpenCV's
    /// border test, the segment test by counting, the binary search of
    /// `agast_cornerScore` from `t − 1`, the `uchar` cast and the cut at `t`.
    fn naive_score(img: &GrayImage, x: i32, y: i32, t: i32) -> i32 {
        let (w, h) = (img.width() as i32, img.height() as i32);
        if x < 3 || y < 3 || x >= w - 3 || y >= h - 3 {
            return 0;
        }
        let v = img.get(x as usize, y as usize) as i32;
        let corner = |b: i32| {
            let (mut cb, mut cd) = (0, 0);
            for k in 0..32 {
                let (dx, dy) = (RING[k % 16].0 as i32, RING[k % 16].1 as i32);
                let p = img.get((x + dx) as usize, (y + dy) as usize) as i32;
                cb = if p > v + b { cb + 1 } else { 0 };
                cd = if p < v - b { cd + 1 } else { 0 };
                if cb >= 9 || cd >= 9 {
                    return true;
                }
            }
            false
        };
        let (mut bmin, mut bmax) = (t - 1, 255);
        let mut b = (bmin + bmax) / 2;
        let searched = loop {
            if corner(b) {
                bmin = b;
            } else {
                bmax = b;
            }
            if bmin == bmax - 1 || bmin == bmax {
                break bmin;
            }
            b = (bmin + bmax) / 2;
        };
        let s = searched as u8 as i32;
        if s < t {
            0
        } else {
            s
        }
    }

    fn random_image(w: usize, h: usize, seed: u64) -> GrayImage {
        crate::image::test_levels(w, h, seed, 4)
    }

    proptest! {
        /// The precomputed scores behind the cache give OpenCV's lazily
        /// searched scores, whatever was asked before.
        #[test]
        fn cached_scores_equal_the_searched_scores(w in 1usize..40, h in 1usize..30, seed in any::<u64>(),
                                                    queries in proptest::collection::vec((-2i32..42, -2i32..32, 1i32..40), 1..60)) {
            let img = random_image(w, h, seed);
            let mut layer = Layer::new(Cow::Borrowed(&img), 1.0, 0.0);
            layer.agast_points(30);
            for (x, y, t) in queries {
                prop_assert_eq!(layer.score(x, y, t), naive_score(&img, x, y, t), "({}, {}) t={}", x, y, t);
            }
        }
    }

    #[test]
    fn layer_sizes_follow_opencv() {
        let img = GrayImage::filled(800, 640, 9);
        let sizes: Vec<(usize, usize, f32, f32)> = build_pyramid(&img, 6)
            .iter()
            .map(|l| (l.img.width(), l.img.height(), l.scale, l.offset))
            .collect();
        assert_eq!(
            sizes,
            [
                (800, 640, 1.0, 0.0),
                (532, 426, 1.5, 0.25),
                (400, 320, 2.0, 0.5),
                (266, 213, 3.0, 1.0),
                (200, 160, 4.0, 1.5),
                (133, 106, 6.0, 2.5),
            ]
        );
    }
}
