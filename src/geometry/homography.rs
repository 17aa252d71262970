//! The plane-induced homography between two views by the normalised direct
//! linear transform (DLT), as OpenCV's `findHomography` kernel computes it.
//!
//! # Algorithm
//! Hartley & Zisserman, *Multiple View Geometry*, 2nd ed., Alg. 4.2, with
//! OpenCV's normalisation (`modules/calib3d/src/fundam.cpp`,
//! `HomographyEstimatorCallback::runKernel`, 4.10):
//! 1. each point set is centred on its centroid `c` and scaled per axis by
//!    `n / Σ|x − cₓ|` (and likewise in `y`), so the mean absolute deviation
//!    is 1;
//! 2. each correspondence `X ↦ x` adds the rows
//!    `(X, Y, 1, 0, 0, 0, −xX, −xY, −x)` and `(0, 0, 0, X, Y, 1, −yX, −yY, −y)`
//!    of `L` to the 9 × 9 normal matrix `LᵀL`;
//! 3. `h` is the eigenvector of the smallest eigenvalue of `LᵀL` (Jacobi,
//!    [`super::linalg`]);
//! 4. `H = T_dst⁻¹ · H₀ · T_src`, scaled so `H₃₃ = 1`.
//!
//! The model error of a correspondence is OpenCV's: the squared forward
//! transfer distance `‖π(H·X) − x‖²`. A minimal sample (4 pairs) is refused,
//! as OpenCV's `checkSubset` does, when three of its points are collinear in
//! either view, or when the four triangles it forms do not all keep (or all
//! flip) their orientation.
//!
//! # Differences from OpenCV
//! OpenCV refines the RANSAC model by Levenberg–Marquardt on the inliers
//! and keeps RANSAC's inlier mask; we refit the DLT on the inliers (see
//! [`super::ransac`]) and recount them. Inlier sets agree within RANSAC's
//! tolerance (`tests/geometry_opencv.rs`), not bit for bit.

// Index loops follow the matrix notation of the algorithm.
#![allow(clippy::needless_range_loop)]

use super::linalg::{mat3, mul3, smallest_eigenvector, Mat3};

/// Correspondences in a minimal sample.
pub(crate) const SAMPLE: usize = 4;

/// OpenCV's collinearity test of `haveCollinearPoints`: the cross product of
/// two edges of the triangle `a, b, c` within `FLT_EPSILON` of their sizes.
pub(crate) fn collinear(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> bool {
    let (dx1, dy1) = (b[0] - a[0], b[1] - a[1]);
    let (dx2, dy2) = (c[0] - a[0], c[1] - a[1]);
    (dx2 * dy1 - dy2 * dx1).abs()
        <= f64::from(f32::EPSILON) * (dx1.abs() + dy1.abs() + dx2.abs() + dy2.abs())
}

fn orientation(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Whether a minimal sample (indices into `src`/`dst`) can define a
/// homography (see the module docs).
pub(crate) fn check_sample(src: &[[f64; 2]], dst: &[[f64; 2]], idx: &[usize]) -> bool {
    for set in [src, dst] {
        for a in 0..idx.len() {
            for b in a + 1..idx.len() {
                for c in b + 1..idx.len() {
                    if collinear(set[idx[a]], set[idx[b]], set[idx[c]]) {
                        return false;
                    }
                }
            }
        }
    }
    if idx.len() == SAMPLE {
        const TT: [[usize; 3]; 4] = [[0, 1, 2], [1, 2, 3], [0, 2, 3], [0, 1, 3]];
        let negative = TT
            .iter()
            .filter(|t| {
                let s = orientation(src[idx[t[0]]], src[idx[t[1]]], src[idx[t[2]]]);
                let d = orientation(dst[idx[t[0]]], dst[idx[t[1]]], dst[idx[t[2]]]);
                s * d < 0.0
            })
            .count();
        if negative != 0 && negative != 4 {
            return false;
        }
    }
    true
}

/// Centroid and per-axis scale `n / Σ|x − c|` of the points `idx` of `p`;
/// `None` when a scale is degenerate (all points on a line x or y = const).
fn normaliser(p: &[[f64; 2]], idx: &[usize]) -> Option<([f64; 2], [f64; 2])> {
    let n = idx.len() as f64;
    let mut c = [0.0; 2];
    for &i in idx {
        c[0] += p[i][0];
        c[1] += p[i][1];
    }
    c = [c[0] / n, c[1] / n];
    let mut s = [0.0; 2];
    for &i in idx {
        s[0] += (p[i][0] - c[0]).abs();
        s[1] += (p[i][1] - c[1]).abs();
    }
    if s[0] < f64::EPSILON || s[1] < f64::EPSILON {
        return None;
    }
    Some((c, [n / s[0], n / s[1]]))
}

/// The homography mapping `src[i]` to `dst[i]` for `i` in `idx` (≥ 4),
/// least squares in the normalised algebraic error; `None` if degenerate.
pub(crate) fn fit(src: &[[f64; 2]], dst: &[[f64; 2]], idx: &[usize]) -> Option<[f64; 9]> {
    if idx.len() < SAMPLE {
        return None;
    }
    let (cs, ss) = normaliser(src, idx)?;
    let (cd, sd) = normaliser(dst, idx)?;
    let mut ltl = [[0.0f64; 9]; 9];
    for &i in idx {
        let xs = (src[i][0] - cs[0]) * ss[0];
        let ys = (src[i][1] - cs[1]) * ss[1];
        let x = (dst[i][0] - cd[0]) * sd[0];
        let y = (dst[i][1] - cd[1]) * sd[1];
        let lx = [xs, ys, 1.0, 0.0, 0.0, 0.0, -x * xs, -x * ys, -x];
        let ly = [0.0, 0.0, 0.0, xs, ys, 1.0, -y * xs, -y * ys, -y];
        for j in 0..9 {
            for k in j..9 {
                ltl[j][k] += lx[j] * lx[k] + ly[j] * ly[k];
            }
        }
    }
    let (h0, _) = smallest_eigenvector(&ltl);
    let inv_dst: Mat3 = [
        [1.0 / sd[0], 0.0, cd[0]],
        [0.0, 1.0 / sd[1], cd[1]],
        [0.0, 0.0, 1.0],
    ];
    let t_src: Mat3 = [
        [ss[0], 0.0, -cs[0] * ss[0]],
        [0.0, ss[1], -cs[1] * ss[1]],
        [0.0, 0.0, 1.0],
    ];
    let h = mul3(&mul3(&inv_dst, &mat3(&h0)), &t_src);
    if h[2][2].abs() < f64::EPSILON {
        return None;
    }
    let s = 1.0 / h[2][2];
    let mut out = [0.0; 9];
    for (k, o) in out.iter_mut().enumerate() {
        *o = h[k / 3][k % 3] * s;
    }
    out.iter().all(|v| v.is_finite()).then_some(out)
}

/// OpenCV's model error: the squared distance between `H·s` and `d`.
pub(crate) fn error(h: &[f64; 9], s: [f64; 2], d: [f64; 2]) -> f64 {
    let w = 1.0 / (h[6] * s[0] + h[7] * s[1] + h[8]);
    let dx = (h[0] * s[0] + h[1] * s[1] + h[2]) * w - d[0];
    let dy = (h[3] * s[0] + h[4] * s[1] + h[5]) * w - d[1];
    dx * dx + dy * dy
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use proptest::prelude::*;

    pub(crate) fn apply(h: &[f64; 9], p: [f64; 2]) -> [f64; 2] {
        let w = h[6] * p[0] + h[7] * p[1] + h[8];
        [
            (h[0] * p[0] + h[1] * p[1] + h[2]) / w,
            (h[3] * p[0] + h[4] * p[1] + h[5]) / w,
        ]
    }

    /// The naive twin: the unnormalised DLT with `h₃₃ = 1`, the 8 × 8
    /// linear system of four correspondences solved by Gaussian elimination
    /// with partial pivoting.
    fn fit_naive(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Option<[f64; 9]> {
        let mut a = [[0.0f64; 9]; 8];
        for i in 0..4 {
            let ([x, y], [u, v]) = (src[i], dst[i]);
            a[2 * i] = [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, u];
            a[2 * i + 1] = [0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, v];
        }
        for c in 0..8 {
            let p = (c..8).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
            a.swap(c, p);
            if a[c][c].abs() < 1e-12 {
                return None;
            }
            for r in 0..8 {
                if r != c {
                    let f = a[r][c] / a[c][c];
                    for k in c..9 {
                        a[r][k] -= f * a[c][k];
                    }
                }
            }
        }
        let mut h = [1.0; 9];
        for i in 0..8 {
            h[i] = a[i][8] / a[i][i];
        }
        Some(h)
    }

    /// A random, well-conditioned homography: a perturbed similarity.
    pub(crate) fn random_h(v: &[f64]) -> [f64; 9] {
        let (a, s) = (v[0] * 3.0, 0.7 + 0.6 * v[1].abs());
        [
            s * a.cos() + 0.1 * v[2],
            -s * a.sin() + 0.1 * v[3],
            100.0 * v[4],
            s * a.sin() + 0.1 * v[5],
            s * a.cos() + 0.1 * v[6],
            100.0 * v[7],
            2e-4 * v[8],
            2e-4 * v[9],
            1.0,
        ]
    }

    proptest! {
        #[test]
        fn four_exact_pairs_give_the_naive_solution(
            v in prop::collection::vec(-1.0f64..1.0, 10),
            pts in prop::collection::vec(0.0f64..640.0, 8),
        ) {
            let h = random_h(&v);
            let src: Vec<[f64; 2]> = pts.chunks(2).map(|p| [p[0], p[1]]).collect();
            let dst: Vec<[f64; 2]> = src.iter().map(|&p| apply(&h, p)).collect();
            let idx = [0, 1, 2, 3];
            prop_assume!(check_sample(&src, &dst, &idx));
            // Keep away from nearly degenerate quadrilaterals, where both
            // solvers are right but far apart.
            prop_assume!((0..4).all(|i| (i + 1..4).all(|j| {
                (src[i][0] - src[j][0]).abs() + (src[i][1] - src[j][1]).abs() > 40.0
            })));
            let tri = |a: usize, b: usize, c: usize| orientation(src[a], src[b], src[c]).abs();
            prop_assume!(tri(0, 1, 2).min(tri(1, 2, 3)).min(tri(0, 2, 3)).min(tri(0, 1, 3)) > 2000.0);
            let ours = fit(&src, &dst, &idx).unwrap();
            let naive = fit_naive(&src, &dst).unwrap();
            for p in &src {
                let (a, b) = (apply(&ours, *p), apply(&naive, *p));
                prop_assert!((a[0] - b[0]).abs() < 1e-6 && (a[1] - b[1]).abs() < 1e-6);
            }
        }

        #[test]
        fn many_exact_pairs_recover_the_homography(
            v in prop::collection::vec(-1.0f64..1.0, 10),
            pts in prop::collection::vec(0.0f64..640.0, 40),
        ) {
            let h = random_h(&v);
            let src: Vec<[f64; 2]> = pts.chunks(2).map(|p| [p[0], p[1]]).collect();
            let dst: Vec<[f64; 2]> = src.iter().map(|&p| apply(&h, p)).collect();
            let idx: Vec<usize> = (0..src.len()).collect();
            let ours = fit(&src, &dst, &idx).unwrap();
            for (s, d) in src.iter().zip(&dst) {
                prop_assert!(error(&ours, *s, *d) < 1e-12);
            }
        }
    }

    #[test]
    fn degenerate_samples_are_refused() {
        let line = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [5.0, 0.0]];
        let square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert!(!check_sample(&line, &square, &[0, 1, 2, 3]));
        assert!(check_sample(&square, &square, &[0, 1, 2, 3]));
        // A "bow tie": two corners swapped flips some triangles only.
        let bow = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]];
        assert!(!check_sample(&square, &bow, &[0, 1, 2, 3]));
        assert!(fit(&line, &line, &[0, 1, 2]).is_none());
    }
}
