//! Detection: response maxima, suppression within and across levels, and
//! sub-pixel refinement (`FindKeypointsSameScale`, `Find_Scale_Space_Extrema`,
//! `Do_Subpixel_Refinement`, `kaze/AKAZEFeatures.cpp:694-935`).
//!
//! 1. **Same level.** In raster order over rows and columns
//!    `[border, size − border)`, a pixel whose response exceeds `threshold`
//!    and all 8 neighbours (strictly) is a candidate. If an already accepted
//!    keypoint of the level lies within the disk of radius `r = sigma_size`
//!    (the first one found scanning the square `[y−r, y+r) × [x−r, x+r)` in
//!    raster order), the larger response wins: the old one is cleared or
//!    the candidate dropped. `border = cvRound(10√2·sigma_size) + 1`, the
//!    reach of the descriptor pattern.
//! 2. **Lower level.** For levels `i = 1..`, each keypoint is projected to
//!    level `i − 1` (coordinates × octave ratio) and clears the first
//!    keypoint there within `sigma_size·ratio` if its own response is larger.
//! 3. **Upper level.** For levels from the second-highest down, each
//!    keypoint is projected to level `i + 1` (coordinates ÷ ratio, truncated)
//!    and clears the first keypoint there within level `i+1`'s `sigma_size`
//!    if its own response is larger.
//! 4. **Refinement.** A quadratic fit to the 3×3 response: gradient
//!    `(Dx, Dy)` and Hessian from central differences, solved with
//!    `cv::solve` (2×2 Cramer in double; a singular system gives a zero
//!    offset). Offsets beyond one pixel reject the keypoint. The keypoint is
//!    `pt = (x + dx)·ratio + (ratio − 1)/2` in input pixels,
//!    `size = 2·1.5·esigma`, `response = Ldet`, `octave` the octave,
//!    `class_id` the level index; output is level by level, raster order.

use super::evolution::Level;
use crate::features::KeyPoint;
use crate::image::solve::solve_2x2;

/// `derivative_factor`: keypoint radius in units of `esigma`.
pub(crate) const DERIVATIVE_FACTOR: f32 = 1.5;

/// One level's keypoint mask (1 = keypoint), row-major, and the positions
/// ever set in it in raster order (a superset of its keypoints, so that
/// they are visited in raster order without scanning the whole mask).
pub(crate) struct Mask {
    cells: Vec<u8>,
    set: Vec<usize>,
}

impl Mask {
    /// How many positions the mask keeps (feature `stages`).
    #[cfg(feature = "stages")]
    pub(crate) fn count(&self) -> usize {
        self.keypoints().count()
    }

    /// The keypoint positions, in raster order.
    fn keypoints(&self) -> impl Iterator<Item = usize> + '_ {
        self.set.iter().copied().filter(|&j| self.cells[j] != 0)
    }
}

/// `find_neighbor_point`: the first set cell of `mask` (raster order over
/// `[y−r, y+r) × [x−r, x+r)`) within distance `r` of `(x, y)`. Cells outside
/// the mask are skipped (OpenCV never reaches them: borders exceed `r`).
fn find_neighbor_point(x: i64, y: i64, mask: &[u8], w: usize, h: usize, r: i64) -> Option<usize> {
    let (w, h) = (w as i64, h as i64);
    for i in (y - r).max(0)..(y + r).min(h) {
        let row = &mask[(i * w) as usize..((i + 1) * w) as usize];
        for j in (x - r).max(0)..(x + r).min(w) {
            if row[j as usize] == 0 {
                continue;
            }
            let (dx, dy) = (j - x, i - y);
            if dx * dx + dy * dy <= r * r {
                return Some((i * w + j) as usize);
            }
        }
    }
    None
}

/// Step 1 for one level.
fn same_level(level: &Level, threshold: f32) -> Mask {
    let (w, h) = (level.width, level.height);
    let mut mask = vec![0u8; w * h];
    let mut set = Vec::new();
    let border = level.border;
    if border + 1 >= h {
        return Mask { cells: mask, set };
    }
    let ldet = level.ldet.data();
    let r = level.sigma_size as i64;
    let x1 = w.saturating_sub(border);
    for y in border..h.saturating_sub(border) {
        let (prev, curr, next) = ((y - 1) * w, y * w, (y + 1) * w);
        let mut x = border;
        while x < x1 {
            // Most responses are at or below the threshold: skip a run of
            // them with one branch-free (vectorised) test (a NaN is not
            // skipped, as the per-pixel test would not reject it).
            let run = (x1 - x).min(SKIP_RUN);
            let any = ldet[curr + x..curr + x + run]
                .iter()
                .map(|&v| u32::from(v > threshold || v.is_nan()))
                .sum::<u32>();
            if any == 0 {
                x += run;
                continue;
            }
            let (xs, xe) = (x, x + run);
            x = xe;
            for x in xs..xe {
                if !candidate(ldet, prev, curr, next, x, threshold) {
                    continue;
                }
                let v = ldet[curr + x];
                if let Some(idx) = find_neighbor_point(x as i64, y as i64, &mask, w, h, r) {
                    if v > ldet[idx] {
                        mask[idx] = 0;
                    } else {
                        continue;
                    }
                }
                mask[curr + x] = 1;
                set.push(curr + x);
            }
        }
    }
    Mask { cells: mask, set }
}

/// Responses tested together before the per-pixel test of [`same_level`].
const SKIP_RUN: usize = 16;

/// Above `threshold` and strictly above all 8 neighbours.
#[inline]
fn candidate(
    ldet: &[f32],
    prev: usize,
    curr: usize,
    next: usize,
    x: usize,
    threshold: f32,
) -> bool {
    let v = ldet[curr + x];
    !(v <= threshold
        || v <= ldet[curr + x - 1]
        || v <= ldet[curr + x + 1]
        || v <= ldet[prev + x - 1]
        || v <= ldet[prev + x]
        || v <= ldet[prev + x + 1]
        || v <= ldet[next + x - 1]
        || v <= ldet[next + x]
        || v <= ldet[next + x + 1])
}

/// Steps 1–3: the surviving keypoint mask of every level.
pub(crate) fn find_scale_space_extrema(levels: &[Level], threshold: f32) -> Vec<Mask> {
    use rayon::prelude::*;
    let mut masks: Vec<Mask> = levels
        .par_iter()
        .map(|l| same_level(l, threshold))
        .collect();
    for i in 1..levels.len() {
        let (lo, hi) = masks.split_at_mut(i);
        let (prev_mask, mask) = (&mut lo[i - 1], &hi[0]);
        let (e, ep) = (&levels[i], &levels[i - 1]);
        let ratio = (e.octave_ratio as i64) / (ep.octave_ratio as i64);
        let r = e.sigma_size as i64 * ratio;
        let (ldet, ldet_prev) = (e.ldet.data(), ep.ldet.data());
        for j in mask.keypoints() {
            let (x, y) = ((j % e.width) as i64, (j / e.width) as i64);
            let cells = &mut prev_mask.cells;
            if let Some(idx) =
                find_neighbor_point(x * ratio, y * ratio, cells, ep.width, ep.height, r)
            {
                if ldet[j] > ldet_prev[idx] {
                    cells[idx] = 0;
                }
            }
        }
    }
    for i in (0..levels.len().saturating_sub(1)).rev() {
        let (lo, hi) = masks.split_at_mut(i + 1);
        let (mask, next_mask) = (&lo[i], &mut hi[0]);
        let (e, en) = (&levels[i], &levels[i + 1]);
        let ratio = (en.octave_ratio as i64) / (e.octave_ratio as i64);
        let r = en.sigma_size as i64;
        let (ldet, ldet_next) = (e.ldet.data(), en.ldet.data());
        for j in mask.keypoints() {
            let (x, y) = ((j % e.width) as i64, (j / e.width) as i64);
            let cells = &mut next_mask.cells;
            if let Some(idx) =
                find_neighbor_point(x / ratio, y / ratio, cells, en.width, en.height, r)
            {
                if ldet[j] > ldet_next[idx] {
                    cells[idx] = 0;
                }
            }
        }
    }
    masks
}

/// Step 4: the refined keypoints, level by level in raster order
/// (`angle` is 0 until the orientation is assigned).
pub(crate) fn subpixel_refinement(levels: &[Level], masks: &[Mask]) -> Vec<KeyPoint> {
    let mut out = Vec::new();
    for (i, (e, mask)) in levels.iter().zip(masks).enumerate() {
        let l = e.ldet.data();
        let w = e.width;
        let ratio = e.octave_ratio;
        for j in mask.keypoints() {
            let (x, y) = (j % w, j / w);
            let c = l[j];
            let (left, right, up, down) = (l[j - 1], l[j + 1], l[j - w], l[j + w]);
            let dx = 0.5f32 * (right - left);
            let dy = 0.5f32 * (down - up);
            let dxx = right + left - 2.0f32 * c;
            let dyy = down + up - 2.0f32 * c;
            let dxy = 0.25f32 * (l[j + w + 1] + l[j - w - 1] - l[j - w + 1] - l[j + w - 1]);
            let [ox, oy] = solve_2x2([[dxx, dxy], [dxy, dyy]], [-dx, -dy]).unwrap_or([0.0, 0.0]);
            if ox.abs() > 1.0 || oy.abs() > 1.0 {
                continue;
            }
            let half = 0.5f32 * (ratio - 1.0f32);
            out.push(KeyPoint {
                x: x as f32 * ratio + (ox * ratio + half),
                y: y as f32 * ratio + (oy * ratio + half),
                size: e.esigma * DERIVATIVE_FACTOR * 2.0f32,
                angle: 0.0,
                response: c,
                octave: e.octave as i32,
                class_id: i as i32,
            });
        }
    }
    out
}
