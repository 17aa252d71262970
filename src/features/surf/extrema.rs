//! SURF steps 2–4: 3×3×3 maxima of the determinant, their quadratic
//! interpolation, and OpenCV's keypoint order.
//!
//! # Algorithm (`surf.cpp`, `findMaximaInLayer`, `interpolateKeypoint`, `KeypointGreater`)
//! For each middle layer `l` (1..=`n_octave_layers`) of octave `o`, with
//! filter size `S`, step `2ᵒ` and `m = ⌊⌊S₊/2⌋/step⌋ + 1` where `S₊` is the
//! size of layer `l + 1` (so the 3×3×3 neighbourhood exists above):
//! 1. every sample `(i, j)` with `m ≤ i < rows − m`, `m ≤ j < cols − m` and
//!    `det > hessianThreshold` (compared in `f32`) that is strictly greater
//!    than its 26 neighbours in layers `l − 1, l, l + 1` is a maximum;
//! 2. its filter's top-left pixel is `(x₀, y₀) = step·(j − ⌊S/2⌋/step, i −
//!    ⌊S/2⌋/step)` and the keypoint starts at the filter centre
//!    `x₀ + (S − 1)·0.5`, `y₀ + (S − 1)·0.5`, size `S`, response `det`,
//!    octave `o`, `class_id` = sign of the trace `Dxx + Dyy`;
//! 3. Brown & Lowe's interpolation (BMVC 2002): with central differences of
//!    the 3×3×3 samples `N`, the gradient `g` and Hessian `A` in (x, y, s),
//!    solve `A·x = −g` (`Matx33f::solve(DECOMP_LU)`, float Cramer's rule);
//!    the keypoint is kept only if `x ≠ 0` and `|xᵢ| ≤ 1` for every i, and
//!    then moves by `(x₀·step, x₁·step)` and takes size
//!    `cvRound(S + x₂·(S − S₋))`, `S₋` the size of layer `l − 1`. The
//!    response stays the sample's `det` (not the interpolated peak);
//! 4. all keypoints are sorted by response ↓, size ↓, octave ↓, y ↓, x ↑.
//!
//! A detection mask enters twice, as in `SURF_Impl::detectAndCompute`: in
//! step 1 a sample whose filter box is less than half inside the mask is
//! skipped (before the maximum test, which changes nothing: both must
//! pass), and after step 4 a keypoint is dropped if the mask is 0 at
//! `Point(pt)`, its position rounded with `cvRound`.
//!
//! The differences are in `f32`, in OpenCV's order: `−(N₅ − N₃)/2`,
//! `N₃ − 2N₄ + N₅`, `(N₈ − N₆ − N₂ + N₀)/4`.

use super::haar::{haar_sum, resize_haar_pattern, Integral};
use super::hessian::{trace_sign, Layer};
use crate::features::KeyPoint;
use rayon::prelude::*;
use std::cmp::Ordering;

/// `dm`, the mask's one-box pattern at the base size 9.
const MASK_BOX: [[i32; 5]; 1] = [[0, 0, 9, 9, 1]];

/// The 3×3×3 neighbourhood `N9[layer][3·di + dj]` (layer below, own, above;
/// rows then columns), OpenCV's layout.
type N9 = [[f32; 9]; 3];

/// `findMaximaInLayer` for the middle layer `mid`, appending its
/// interpolated keypoints in OpenCV's raster order.
///
/// With `mask_sum`, the integral of `min(mask, 1)`, a sample is skipped
/// unless the mean of that 0/1 mask over its filter's `S × S` box (the
/// Haar box `(0, 0, 9, 9)` scaled to `S`) is at least 0.5.
pub(crate) fn find_maxima_in_layer(
    sum: &Integral,
    mask_sum: Option<&Integral>,
    layers: [&Layer; 3],
    octave: usize,
    hessian_threshold: f32,
    out: &mut Vec<KeyPoint>,
) {
    let [below, mid, above] = layers;
    let (size, step) = (mid.size, mid.step);
    let margin = ((above.size / 2) / step + 1) as usize;
    if mid.rows <= 2 * margin || mid.cols <= 2 * margin {
        return;
    }
    let half = ((size / 2) / step) as usize;
    let mask_box = mask_sum.map(|m| (m, resize_haar_pattern(&MASK_BOX, 9, size, m.cols)));
    let rows: Vec<Vec<KeyPoint>> = (margin..mid.rows - margin)
        .into_par_iter()
        .map(|i| {
            let mut found = Vec::new();
            let row = &mid.det[i * mid.cols..(i + 1) * mid.cols];
            for (j, &val0) in row.iter().enumerate().take(mid.cols - margin).skip(margin) {
                if val0 <= hessian_threshold {
                    continue;
                }
                if !is_local_maximum(layers, i, j, val0) {
                    continue;
                }
                let x0 = step as usize * (j - half);
                let y0 = step as usize * (i - half);
                if let Some((m, b)) = &mask_box {
                    if haar_sum(m.data(), y0 * m.cols + x0, b) < 0.5 {
                        continue;
                    }
                }
                let n9 = neighbourhood(layers, i, j);
                let centre = (size - 1) as f32 * 0.5;
                let mut kpt = KeyPoint {
                    x: x0 as f32 + centre,
                    y: y0 as f32 + centre,
                    size: size as f32,
                    angle: -1.0,
                    response: val0,
                    octave: octave as i32,
                    class_id: trace_sign(sum, size, x0, y0),
                };
                if interpolate_keypoint(&n9, step, step, size - below.size, &mut kpt) {
                    found.push(kpt);
                }
            }
            found
        })
        .collect();
    out.extend(rows.into_iter().flatten());
}

/// Strictly greater than all 26 neighbours (OpenCV tests them in N9 order;
/// the order does not change the outcome). Determinants are never NaN.
#[inline(always)]
fn is_local_maximum(layers: [&Layer; 3], i: usize, j: usize, val0: f32) -> bool {
    for (k, l) in layers.iter().enumerate() {
        for r in i - 1..=i + 1 {
            let row = &l.det[r * l.cols + j - 1..r * l.cols + j + 2];
            for (c, &v) in row.iter().enumerate() {
                if k == 1 && r == i && c == 1 {
                    continue;
                }
                if val0 <= v {
                    return false;
                }
            }
        }
    }
    true
}

fn neighbourhood(layers: [&Layer; 3], i: usize, j: usize) -> N9 {
    let mut n = [[0.0f32; 9]; 3];
    for (k, l) in layers.iter().enumerate() {
        for di in 0..3 {
            for dj in 0..3 {
                n[k][3 * di + dj] = l.at(i + di - 1, j + dj - 1);
            }
        }
    }
    n
}

/// `interpolateKeypoint(N9, dx, dy, ds, kpt)`: one Newton step on the
/// quadratic through the neighbourhood; `false` rejects the keypoint.
pub(crate) fn interpolate_keypoint(n: &N9, dx: i32, dy: i32, ds: i32, kpt: &mut KeyPoint) -> bool {
    let b = [
        -(n[1][5] - n[1][3]) / 2.0,
        -(n[1][7] - n[1][1]) / 2.0,
        -(n[2][4] - n[0][4]) / 2.0,
    ];
    let dxy = (n[1][8] - n[1][6] - n[1][2] + n[1][0]) / 4.0;
    let dxs = (n[2][5] - n[2][3] - n[0][5] + n[0][3]) / 4.0;
    let dys = (n[2][7] - n[2][1] - n[0][7] + n[0][1]) / 4.0;
    let a = [
        [n[1][3] - 2.0 * n[1][4] + n[1][5], dxy, dxs],
        [dxy, n[1][1] - 2.0 * n[1][4] + n[1][7], dys],
        [dxs, dys, n[0][4] - 2.0 * n[1][4] + n[2][4]],
    ];
    let x = crate::image::solve::matx33f_solve(a, b);
    let ok = (x[0] != 0.0 || x[1] != 0.0 || x[2] != 0.0)
        && x[0].abs() <= 1.0
        && x[1].abs() <= 1.0
        && x[2].abs() <= 1.0;
    if ok {
        kpt.x += x[0] * dx as f32;
        kpt.y += x[1] * dy as f32;
        kpt.size = crate::image::fastmath::cv_round(kpt.size + x[2] * ds as f32) as f32;
    }
    ok
}

/// `KeypointGreater`: response ↓, size ↓, octave ↓, y ↓, x ↑.
fn keypoint_order(a: &KeyPoint, b: &KeyPoint) -> Ordering {
    let desc = |p: f32, q: f32| q.partial_cmp(&p).unwrap_or(Ordering::Equal);
    desc(a.response, b.response)
        .then(desc(a.size, b.size))
        .then(b.octave.cmp(&a.octave))
        .then(desc(a.y, b.y))
        .then(a.x.partial_cmp(&b.x).unwrap_or(Ordering::Equal))
}

/// `std::sort(keypoints, KeypointGreater())`. Keypoints equal in all five
/// keys (never seen) keep their detection order, where `std::sort` leaves
/// them in an unspecified order.
pub(crate) fn sort_keypoints(kpts: &mut [KeyPoint]) {
    kpts.sort_by(keypoint_order);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kp(response: f32, size: f32, octave: i32, x: f32, y: f32) -> KeyPoint {
        KeyPoint {
            x,
            y,
            size,
            angle: -1.0,
            response,
            octave,
            class_id: 1,
        }
    }

    #[test]
    fn order_is_keypoint_greater() {
        let mut v = vec![
            kp(5.0, 20.0, 0, 1.0, 1.0),
            kp(9.0, 20.0, 0, 1.0, 1.0),
            kp(5.0, 21.0, 0, 1.0, 1.0),
            kp(5.0, 20.0, 1, 1.0, 1.0),
            kp(5.0, 20.0, 0, 1.0, 2.0),
            kp(5.0, 20.0, 0, 0.5, 1.0),
        ];
        sort_keypoints(&mut v);
        let got: Vec<_> = v
            .iter()
            .map(|k| (k.response, k.size, k.octave, k.x, k.y))
            .collect();
        assert_eq!(
            got,
            vec![
                (9.0, 20.0, 0, 1.0, 1.0),
                (5.0, 21.0, 0, 1.0, 1.0),
                (5.0, 20.0, 1, 1.0, 1.0),
                (5.0, 20.0, 0, 1.0, 2.0),
                (5.0, 20.0, 0, 0.5, 1.0),
                (5.0, 20.0, 0, 1.0, 1.0),
            ]
        );
    }

    /// A quadratic peak `−(x − 0.25)² − (y + 0.5)²/2 − (s − 0.1)²` sampled
    /// on the 3×3×3 grid is recovered exactly by one Newton step.
    #[test]
    fn interpolation_finds_a_quadratic_peak() {
        let f = |x: f32, y: f32, s: f32| {
            100.0 - (x - 0.25) * (x - 0.25) - (y + 0.5) * (y + 0.5) / 2.0 - (s - 0.1) * (s - 0.1)
        };
        let mut n = [[0.0f32; 9]; 3];
        for (k, layer) in n.iter_mut().enumerate() {
            for (idx, v) in layer.iter_mut().enumerate() {
                *v = f(
                    (idx % 3) as f32 - 1.0,
                    (idx / 3) as f32 - 1.0,
                    k as f32 - 1.0,
                );
            }
        }
        let mut k = kp(1.0, 15.0, 0, 10.0, 20.0);
        assert!(interpolate_keypoint(&n, 2, 2, 6, &mut k));
        assert!((k.x - 10.5).abs() < 1e-5 && (k.y - 19.0).abs() < 1e-5);
        assert_eq!(k.size, 16.0); // cvRound(15 + 0.1·6)
                                  // A flat neighbourhood is singular: rejected, keypoint untouched.
        let mut k2 = kp(1.0, 15.0, 0, 10.0, 20.0);
        assert!(!interpolate_keypoint(&[[1.0; 9]; 3], 1, 1, 6, &mut k2));
        assert_eq!(k2.x, 10.0);
    }
}
