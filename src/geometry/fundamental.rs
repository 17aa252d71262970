//! The fundamental matrix of two views of a general 3-D scene by the
//! normalised 8-point algorithm.
//!
//! # Algorithm
//! Hartley, "In defense of the eight-point algorithm" (PAMI 1997); Hartley
//! & Zisserman, Alg. 11.1; OpenCV's `run8Point`
//! (`modules/calib3d/src/fundam.cpp`, 4.10):
//! 1. each point set is centred on its centroid and scaled so the mean
//!    distance to it is √2;
//! 2. each correspondence `x₁ ↦ x₂` adds
//!    `r = (x₂x₁, x₂y₁, x₂, y₂x₁, y₂y₁, y₂, x₁, y₁, 1)` as `r rᵀ` to the 9 × 9
//!    normal matrix;
//! 3. `f` is the eigenvector of its smallest eigenvalue (Jacobi); a second
//!    eigenvalue below `f64::EPSILON` means the points do not constrain `F`
//!    (refused, as OpenCV does);
//! 4. the rank-2 constraint: `F ← F (I − v₃v₃ᵀ)` with `v₃` the unit
//!    eigenvector of the smallest eigenvalue of `FᵀF`, which zeroes the
//!    smallest singular value — OpenCV's `SVDecomp`, `W₂ = 0`, `U W Vᵀ` —
//!    without a general SVD;
//! 5. `F = T₂ᵀ F T₁`, scaled so `F₃₃ = 1` when it is not ≈ 0.
//!
//! Convention: `x₂ᵀ F x₁ = 0`, `x₁` the source (query) point. The model
//! error is OpenCV's: the larger of the squared distances of `x₂` to the
//! epipolar line `F x₁` and of `x₁` to `Fᵀ x₂`.
//!
//! # Differences from OpenCV
//! OpenCV's `FM_RANSAC` draws 7-point samples (the 7-point algorithm, up to
//! three solutions each); we draw 8-point samples, one solution each, and
//! refit on the inliers. A homography-consistent (planar) scene leaves `F`
//! undetermined; the synthetic flights are planar, so the localiser's default
//! model is the homography.

// Index loops follow the matrix notation of the algorithm.
#![allow(clippy::needless_range_loop)]

use super::linalg::{mat3, mul3, smallest_eigenvector, sym_eigen, transpose3, Mat3};

/// Correspondences in a minimal sample.
pub(crate) const SAMPLE: usize = 8;

fn normaliser(p: &[[f64; 2]], idx: &[usize]) -> Option<Mat3> {
    let n = idx.len() as f64;
    let mut c = [0.0; 2];
    for &i in idx {
        c[0] += p[i][0];
        c[1] += p[i][1];
    }
    c = [c[0] / n, c[1] / n];
    let mut d = 0.0;
    for &i in idx {
        let (dx, dy) = (p[i][0] - c[0], p[i][1] - c[1]);
        d += libm::sqrt(dx * dx + dy * dy);
    }
    d /= n;
    if d < f64::EPSILON {
        return None;
    }
    let s = std::f64::consts::SQRT_2 / d;
    Some([[s, 0.0, -s * c[0]], [0.0, s, -s * c[1]], [0.0, 0.0, 1.0]])
}

fn apply_affine(t: &Mat3, p: [f64; 2]) -> [f64; 2] {
    [t[0][0] * p[0] + t[0][2], t[1][1] * p[1] + t[1][2]]
}

/// The fundamental matrix with `dst[i]ᵀ F src[i] = 0` for `i` in `idx`
/// (≥ 8), least squares in the normalised algebraic error, rank 2; `None`
/// if degenerate.
pub(crate) fn fit(src: &[[f64; 2]], dst: &[[f64; 2]], idx: &[usize]) -> Option<[f64; 9]> {
    if idx.len() < SAMPLE {
        return None;
    }
    let t1 = normaliser(src, idx)?;
    let t2 = normaliser(dst, idx)?;
    let mut a = [[0.0f64; 9]; 9];
    for &i in idx {
        let [x1, y1] = apply_affine(&t1, src[i]);
        let [x2, y2] = apply_affine(&t2, dst[i]);
        let r = [x2 * x1, x2 * y1, x2, y2 * x1, y2 * y1, y2, x1, y1, 1.0];
        for j in 0..9 {
            for k in j..9 {
                a[j][k] += r[j] * r[k];
            }
        }
    }
    let (values, vectors) = sym_eigen(&a);
    if values[1].abs() < f64::EPSILON {
        return None;
    }
    let mut f0 = [0.0; 9];
    for (i, v) in f0.iter_mut().enumerate() {
        *v = vectors[i][0];
    }
    let f0 = mat3(&f0);
    let ftf = mul3(&transpose3(&f0), &f0);
    let (v3, _) = smallest_eigenvector(&ftf);
    let mut p: Mat3 = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            p[i][j] = f64::from(u8::from(i == j)) - v3[i] * v3[j];
        }
    }
    let f = mul3(&mul3(&transpose3(&t2), &mul3(&f0, &p)), &t1);
    let s = if f[2][2].abs() > f64::from(f32::EPSILON) {
        1.0 / f[2][2]
    } else {
        1.0
    };
    let mut out = [0.0; 9];
    for (k, o) in out.iter_mut().enumerate() {
        *o = f[k / 3][k % 3] * s;
    }
    out.iter().all(|v| v.is_finite()).then_some(out)
}

/// OpenCV's model error (see the module docs).
pub(crate) fn error(f: &[f64; 9], m1: [f64; 2], m2: [f64; 2]) -> f64 {
    let a = f[0] * m1[0] + f[1] * m1[1] + f[2];
    let b = f[3] * m1[0] + f[4] * m1[1] + f[5];
    let c = f[6] * m1[0] + f[7] * m1[1] + f[8];
    let s2 = 1.0 / (a * a + b * b);
    let d2 = m2[0] * a + m2[1] * b + c;
    let a = f[0] * m2[0] + f[3] * m2[1] + f[6];
    let b = f[1] * m2[0] + f[4] * m2[1] + f[7];
    let c = f[2] * m2[0] + f[5] * m2[1] + f[8];
    let s1 = 1.0 / (a * a + b * b);
    let d1 = m1[0] * a + m1[1] * b + c;
    (d1 * d1 * s1).max(d2 * d2 * s2)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Two views of random 3-D points: camera 1 at the origin looking down
    /// +Z, camera 2 rotated about Y by `yaw` and translated by `t`; both
    /// with focal length 400 and principal point (320, 240).
    pub(crate) fn two_views(pts: &[f64], yaw: f64, t: [f64; 3]) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
        let (c, s) = (yaw.cos(), yaw.sin());
        let project = |x: f64, y: f64, z: f64| [400.0 * x / z + 320.0, 400.0 * y / z + 240.0];
        let mut a = Vec::new();
        let mut b = Vec::new();
        for p in pts.chunks(3) {
            let (x, y, z) = (p[0] * 4.0 - 2.0, p[1] * 3.0 - 1.5, 4.0 + 6.0 * p[2]);
            a.push(project(x, y, z));
            let (x2, y2, z2) = (c * x + s * z + t[0], y + t[1], -s * x + c * z + t[2]);
            b.push(project(x2, y2, z2));
        }
        (a, b)
    }

    /// The naive twin of the rank-2 step: the determinant of `F`.
    fn det(f: &[f64; 9]) -> f64 {
        f[0] * (f[4] * f[8] - f[5] * f[7]) - f[1] * (f[3] * f[8] - f[5] * f[6])
            + f[2] * (f[3] * f[7] - f[4] * f[6])
    }

    proptest! {
        #[test]
        fn exact_views_satisfy_the_epipolar_constraint(
            pts in prop::collection::vec(0.0f64..1.0, 3 * 30),
            yaw in -0.3f64..0.3,
            tx in 0.2f64..1.0,
            ty in -0.3f64..0.3,
        ) {
            let (a, b) = two_views(&pts, yaw, [tx, ty, 0.1]);
            let idx: Vec<usize> = (0..a.len()).collect();
            let f = fit(&a, &b, &idx).unwrap();
            let norm: f64 = f.iter().map(|v| v * v).sum::<f64>().sqrt();
            prop_assert!(det(&f).abs() < 1e-9 * norm * norm * norm);
            for (p, q) in a.iter().zip(&b) {
                prop_assert!(error(&f, *p, *q) < 1e-8, "{}", error(&f, *p, *q));
            }
        }
    }

    #[test]
    fn coincident_points_are_refused() {
        let p = vec![[1.0, 2.0]; 8];
        let idx: Vec<usize> = (0..8).collect();
        assert!(fit(&p, &p, &idx).is_none());
        assert!(fit(&p, &p, &idx[..7]).is_none());
    }
}
