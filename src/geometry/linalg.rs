//! The small dense linear algebra the solvers need, in `f64`: the
//! eigen-decomposition of a symmetric matrix by cyclic Jacobi rotations and
//! 3 × 3 products.
//!
//! # Algorithm
//! Cyclic Jacobi (Golub & Van Loan, *Matrix Computations*, §8.5): sweep the
//! off-diagonal pairs `(p, q)` in row order; for each, the rotation
//! `J(p, q, θ)` with `t = tan θ = sign(τ)/(|τ| + √(1 + τ²))`,
//! `τ = (a_qq − a_pp)/(2 a_pq)`, zeroes `a_pq`; the product of the rotations
//! accumulates the eigenvectors. Sweeps repeat until the off-diagonal mass
//! is below `ε²` of the total, or [`MAX_SWEEPS`]. For the 9 × 9 normal
//! matrices of the DLT and the 8-point algorithm this takes 6–10 sweeps.
//!
//! # Determinism
//! A fixed order of plain `f64` operations (Rust never contracts `a * b + c`
//! into a fused multiply-add) and `libm::sqrt`, so the bits are the same on
//! x86_64, aarch64 and armv7 and on any thread count.

// Index loops follow the matrix notation of the algorithm.
#![allow(clippy::needless_range_loop)]

/// Sweeps after which Jacobi stops even if not converged (never reached on
/// the solvers' matrices; a NaN input reaches it and gives NaNs, which the
/// callers reject).
pub(crate) const MAX_SWEEPS: usize = 50;

/// Eigenvalues (ascending) and eigenvectors of the symmetric `N × N` matrix
/// `a` (row-major; only its upper triangle is read). Column `j` of the
/// returned row-major vector matrix, `v[i][j]`, is the eigenvector of
/// eigenvalue `j`. Ties keep Jacobi's order (stable sort).
pub(crate) fn sym_eigen<const N: usize>(a: &[[f64; N]; N]) -> ([f64; N], [[f64; N]; N]) {
    let mut m = *a;
    for i in 0..N {
        for j in 0..i {
            m[i][j] = m[j][i];
        }
    }
    let mut v = [[0.0f64; N]; N];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for _ in 0..MAX_SWEEPS {
        let mut off = 0.0;
        let mut total = 0.0;
        for (i, row) in m.iter().enumerate() {
            for (j, &x) in row.iter().enumerate() {
                total += x * x;
                if i != j {
                    off += x * x;
                }
            }
        }
        if off <= f64::EPSILON * f64::EPSILON * total
            || off.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
        {
            break;
        }
        for p in 0..N {
            for q in p + 1..N {
                let apq = m[p][q];
                if apq == 0.0 {
                    continue;
                }
                let tau = (m[q][q] - m[p][p]) / (2.0 * apq);
                let t = if tau >= 0.0 {
                    1.0 / (tau + libm::sqrt(1.0 + tau * tau))
                } else {
                    -1.0 / (-tau + libm::sqrt(1.0 + tau * tau))
                };
                let c = 1.0 / libm::sqrt(1.0 + t * t);
                let s = t * c;
                for k in 0..N {
                    let mkp = m[k][p];
                    let mkq = m[k][q];
                    m[k][p] = c * mkp - s * mkq;
                    m[k][q] = s * mkp + c * mkq;
                }
                for k in 0..N {
                    let mpk = m[p][k];
                    let mqk = m[q][k];
                    m[p][k] = c * mpk - s * mqk;
                    m[q][k] = s * mpk + c * mqk;
                }
                for row in v.iter_mut() {
                    let vkp = row[p];
                    let vkq = row[q];
                    row[p] = c * vkp - s * vkq;
                    row[q] = s * vkp + c * vkq;
                }
            }
        }
    }
    let mut order = [0usize; N];
    for (i, o) in order.iter_mut().enumerate() {
        *o = i;
    }
    order.sort_by(|&x, &y| m[x][x].total_cmp(&m[y][y]));
    let mut values = [0.0; N];
    let mut vectors = [[0.0; N]; N];
    for (j, &o) in order.iter().enumerate() {
        values[j] = m[o][o];
        for i in 0..N {
            vectors[i][j] = v[i][o];
        }
    }
    (values, vectors)
}

/// The unit eigenvector of the smallest eigenvalue of the symmetric `a`,
/// and that eigenvalue.
pub(crate) fn smallest_eigenvector<const N: usize>(a: &[[f64; N]; N]) -> ([f64; N], f64) {
    let (values, vectors) = sym_eigen(a);
    let mut x = [0.0; N];
    for (i, xi) in x.iter_mut().enumerate() {
        *xi = vectors[i][0];
    }
    (x, values[0])
}

/// A 3 × 3 matrix, row-major.
pub(crate) type Mat3 = [[f64; 3]; 3];

/// `a · b`.
pub(crate) fn mul3(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    c
}

/// `aᵀ`.
pub(crate) fn transpose3(a: &Mat3) -> Mat3 {
    let mut t = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            t[i][j] = a[j][i];
        }
    }
    t
}

/// The 9 values of `h` as a 3 × 3 matrix, row-major.
pub(crate) fn mat3(h: &[f64; 9]) -> Mat3 {
    [[h[0], h[1], h[2]], [h[3], h[4], h[5]], [h[6], h[7], h[8]]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The naive twin: `a·v − λ·v` for each eigenpair, and `VᵀV − I`.
    fn residuals<const N: usize>(a: &[[f64; N]; N], l: &[f64; N], v: &[[f64; N]; N]) -> f64 {
        let mut worst: f64 = 0.0;
        for j in 0..N {
            for i in 0..N {
                let av: f64 = (0..N).map(|k| a[i][k] * v[k][j]).sum();
                worst = worst.max((av - l[j] * v[i][j]).abs());
            }
            for k in 0..N {
                let dot: f64 = (0..N).map(|i| v[i][j] * v[i][k]).sum();
                worst = worst.max((dot - f64::from(u8::from(j == k))).abs());
            }
        }
        worst
    }

    proptest! {
        #[test]
        fn jacobi_diagonalises_random_symmetric_9x9(vals in prop::collection::vec(-10.0f64..10.0, 81)) {
            let mut a = [[0.0; 9]; 9];
            for i in 0..9 {
                for j in 0..9 {
                    a[i][j] = vals[9 * i.min(j) + i.max(j)];
                }
            }
            let (l, v) = sym_eigen(&a);
            prop_assert!(l.windows(2).all(|w| w[0] <= w[1]));
            let scale = l.iter().fold(1.0f64, |m, x| m.max(x.abs()));
            prop_assert!(residuals(&a, &l, &v) < 1e-10 * scale);
        }

        #[test]
        fn gram_matrices_have_their_null_vector_smallest(x in prop::collection::vec(-1.0f64..1.0, 9)) {
            // a = I·|x|² − x xᵀ is positive semi-definite with null vector x.
            let n2: f64 = x.iter().map(|v| v * v).sum();
            prop_assume!(n2 > 1e-3);
            let mut a = [[0.0; 9]; 9];
            for i in 0..9 {
                for j in 0..9 {
                    a[i][j] = if i == j { n2 } else { 0.0 } - x[i] * x[j];
                }
            }
            let (e, l) = smallest_eigenvector(&a);
            prop_assert!(l.abs() < 1e-10);
            let dot: f64 = e.iter().zip(&x).map(|(a, b)| a * b).sum();
            prop_assert!((dot.abs() - n2.sqrt()).abs() < 1e-9);
        }
    }

    #[test]
    fn diagonal_input_is_returned_sorted() {
        let a = [[3.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 2.0]];
        let (l, v) = sym_eigen(&a);
        assert_eq!(l, [-1.0, 2.0, 3.0]);
        assert_eq!(v, [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
    }
}
