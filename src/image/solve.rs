//! Small linear solves (2×2, 3×3) computed exactly as OpenCV computes them.
//!
//! Sub-pixel refinement in SIFT, SURF and AKAZE fits a quadratic and solves
//! `A·x = b` for its extremum; the detectors differ in *which* OpenCV solve
//! they call, and the two give different bits:
//!
//! # Algorithm
//! Both are Cramer's rule, `xᵢ = det(Aᵢ)/det(A)` with `Aᵢ` = `A` with column
//! `i` replaced by `b`, computed as `(1/det)·(…)`, and both fail on `det = 0`:
//! - **`Matx<float, m, m>::solve(b, DECOMP_LU)`** ([`matx22f_solve`],
//!   [`matx33f_solve`]; `core/include/opencv2/core/operations.hpp`,
//!   `Matx_FastSolveOp<_Tp, 2, 2, 1>` / `<_Tp, 3, 3, 1>`, with the
//!   determinant of `matx.inl.hpp`'s `Matx_DetOp`): everything in `f32`;
//!   a singular matrix gives `x = 0` (`Matx::zeros()`).
//! - **`cv::solve(A, b, x, DECOMP_LU)`** on `CV_32F` matrices ([`solve_2x2`],
//!   [`solve_3x3`]; `core/src/lapack.cpp`, the `src.rows <= 3` branch): the
//!   determinant (`det2`, `det3`) and the products in `f64` from `f32`
//!   inputs, each result cast to `f32`; a singular matrix is `None`
//!   (`solve` returns `false`). One product of OpenCV's second 3×3
//!   component, `bf(1)*Sf(2,2)`, is a `float` product (its cast to double
//!   comes after it); it is reproduced.
//!
//! The expressions keep OpenCV's operand order term by term; no operation
//! is fused, so the bits are the same on every platform.
//!
//! # OpenCV parity
//! `cv::solve` is checked bit for bit against `cv2.solve` in
//! `tests/primitives.rs`. `Matx::solve` has no Python binding; its 3×3 form
//! is SIFT's `adjustLocalExtrema` step, covered by the SIFT parity tests.
//!
//! # Example
//! ```
//! use vpr::image::solve::{matx33f_solve, solve_2x2};
//!
//! let x = matx33f_solve([[2.0, 0.0, 0.0], [0.0, 4.0, 0.0], [0.0, 0.0, 8.0]], [1.0, 1.0, 1.0]);
//! assert_eq!(x, [0.5, 0.25, 0.125]);
//! assert_eq!(solve_2x2([[1.0, 2.0], [2.0, 4.0]], [1.0, 1.0]), None);
//! # Ok::<(), vpr::error::Error>(())
//! ```

/// `Matx22f::solve(b, DECOMP_LU)`: Cramer's rule in `f32`; zeros if singular.
pub fn matx22f_solve(a: [[f32; 2]; 2], b: [f32; 2]) -> [f32; 2] {
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    if det == 0.0 {
        return [0.0; 2];
    }
    let d = 1.0 / det;
    [
        (b[0] * a[1][1] - b[1] * a[0][1]) * d,
        (b[1] * a[0][0] - b[0] * a[1][0]) * d,
    ]
}

/// `Matx33f::solve(b, DECOMP_LU)`: Cramer's rule in `f32`; zeros if singular.
pub fn matx33f_solve(a: [[f32; 3]; 3], b: [f32; 3]) -> [f32; 3] {
    let det = a[0][0] * (a[1][1] * a[2][2] - a[2][1] * a[1][2])
        - a[0][1] * (a[1][0] * a[2][2] - a[2][0] * a[1][2])
        + a[0][2] * (a[1][0] * a[2][1] - a[2][0] * a[1][1]);
    if det == 0.0 {
        return [0.0; 3];
    }
    let d = 1.0 / det;
    [
        d * (b[0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (b[1] * a[2][2] - a[1][2] * b[2])
            + a[0][2] * (b[1] * a[2][1] - a[1][1] * b[2])),
        d * (a[0][0] * (b[1] * a[2][2] - a[1][2] * b[2])
            - b[0] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * b[2] - b[1] * a[2][0])),
        d * (a[0][0] * (a[1][1] * b[2] - b[1] * a[2][1])
            - a[0][1] * (a[1][0] * b[2] - b[1] * a[2][0])
            + b[0] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])),
    ]
}

/// `cv::solve(A, b, x, DECOMP_LU)` for a 2×2 `CV_32F` system: `f64`
/// Cramer's rule, results cast to `f32`; `None` if `det = 0`.
pub fn solve_2x2(a: [[f32; 2]; 2], b: [f32; 2]) -> Option<[f32; 2]> {
    let s = |y: usize, x: usize| a[y][x] as f64;
    let det = s(0, 0) * s(1, 1) - s(0, 1) * s(1, 0);
    if det == 0.0 {
        return None;
    }
    let d = 1.0 / det;
    let (b0, b1) = (b[0] as f64, b[1] as f64);
    Some([
        ((b0 * s(1, 1) - b1 * s(0, 1)) * d) as f32,
        ((b1 * s(0, 0) - b0 * s(1, 0)) * d) as f32,
    ])
}

/// `cv::solve(A, b, x, DECOMP_LU)` for a 3×3 `CV_32F` system: `f64`
/// Cramer's rule (with OpenCV's one `f32` product), results cast to `f32`;
/// `None` if `det = 0`.
pub fn solve_3x3(a: [[f32; 3]; 3], b: [f32; 3]) -> Option<[f32; 3]> {
    let s = |y: usize, x: usize| a[y][x] as f64;
    let (b0, b1, b2) = (b[0] as f64, b[1] as f64, b[2] as f64);
    let det = s(0, 0) * (s(1, 1) * s(2, 2) - s(1, 2) * s(2, 1))
        - s(0, 1) * (s(1, 0) * s(2, 2) - s(1, 2) * s(2, 0))
        + s(0, 2) * (s(1, 0) * s(2, 1) - s(1, 1) * s(2, 0));
    if det == 0.0 {
        return None;
    }
    let d = 1.0 / det;
    let t0 = d
        * (b0 * (s(1, 1) * s(2, 2) - s(1, 2) * s(2, 1)) - s(0, 1) * (b1 * s(2, 2) - s(1, 2) * b2)
            + s(0, 2) * (b1 * s(2, 1) - s(1, 1) * b2));
    // `(double)(bf(1)*Sf(2,2) - (double)Sf(1,2)*bf(2))`: the first product is `float`.
    let f_b1_a22 = (b[1] * a[2][2]) as f64;
    let t1 = d
        * (s(0, 0) * (f_b1_a22 - s(1, 2) * b2) - b0 * (s(1, 0) * s(2, 2) - s(1, 2) * s(2, 0))
            + s(0, 2) * (s(1, 0) * b2 - b1 * s(2, 0)));
    let t2 = d
        * (s(0, 0) * (s(1, 1) * b2 - b1 * s(2, 1)) - s(0, 1) * (s(1, 0) * b2 - b1 * s(2, 0))
            + b0 * (s(1, 0) * s(2, 1) - s(1, 1) * s(2, 0)));
    Some([t0 as f32, t1 as f32, t2 as f32])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cramer_solves_a_known_system() {
        let a = [[4.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 2.0]];
        let x_true = [1.0f32, -2.0, 0.5];
        let b = [
            4.0 * 1.0 + 1.0 * -2.0,
            1.0 * 1.0 + 3.0 * -2.0 + 0.5,
            -2.0 + 2.0 * 0.5,
        ];
        for x in [matx33f_solve(a, b), solve_3x3(a, b).unwrap()] {
            for (u, v) in x.iter().zip(x_true) {
                assert!((u - v).abs() < 1e-5);
            }
        }
        assert_eq!(matx33f_solve([[0.0; 3]; 3], [1.0, 2.0, 3.0]), [0.0; 3]);
        assert_eq!(solve_3x3([[0.0; 3]; 3], [1.0, 2.0, 3.0]), None);
        assert_eq!(
            matx22f_solve([[2.0, 1.0], [1.0, 3.0]], [3.0, 4.0]),
            [1.0, 1.0]
        );
        assert_eq!(
            matx22f_solve([[1.0, 1.0], [1.0, 1.0]], [3.0, 4.0]),
            [0.0, 0.0]
        );
        assert_eq!(
            solve_2x2([[2.0, 1.0], [1.0, 3.0]], [3.0, 4.0]),
            Some([1.0, 1.0])
        );
    }
}
