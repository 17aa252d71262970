//! PCA of reference VLADs by the dual (Gram) trick, optionally whitened.
//!
//! A VLAD has `D = k·d` dimensions (262,144 for SIFT with 2048 words), so
//! the `D × D` covariance cannot even be stored. The `m` training vectors
//! span at most `m − 1` dimensions once centred, and the principal
//! directions lie in that span:
//!
//! 1. **Centre**: `μ = mean(x_i)` (summed in `f64`, in sample order),
//!    `x̄_i = x_i − μ`.
//! 2. **Gram**: `G_ij = x̄_i · x̄_j` (`m × m`, each entry a fixed-order dot
//!    product accumulated in `f64`; rows computed in parallel, each entry by
//!    one task, so the matrix is the same on any thread count).
//! 3. **Eigen**: `G a_k = λ_k a_k` by cyclic Jacobi rotations in `f64`
//!    (sequential, a fixed sweep order), eigenvalues sorted decreasing
//!    (ties: lower index).
//! 4. **Components**: `u_k = Σ_i a_ik x̄_i / √λ_k`, unit vectors of `ℝᴰ`,
//!    for the `dims` largest `λ_k` above [`RANK_EPS`]`·λ_1` (the numerical
//!    rank).
//! 5. **Project** a vector: `y_k = s_k · u_k·(x − μ)`, `s_k = 1`, or
//!    `s_k = 1/√(λ_k/m)` when whitening (Jégou & Chum, *Negative evidences
//!    and co-occurrences in image retrieval: the benefit of PCA and
//!    whitening*, ECCV 2012), after which `y` is L2-normalised again as they
//!    do.
//!
//! Cost: `m²·D/2` for the Gram matrix, `~10·4m³` for Jacobi, `dims·m·D` for
//! the components; a query costs `dims·D`. The matrix is `dims × D` `f32`
//! values: 256 components of a SIFT VLAD take 268 MB, which is how the
//! projection stays affordable (the `D × D` matrix would take 275 GB).
//!
//! Without whitening and with every component kept (`dims ≥ m − 1`), the
//! projection is an isometry on the span of the training vectors: distances
//! between training vectors, and the ranking of any query against them, are
//! those of the full VLADs up to rounding (the part of a query outside the
//! span adds the same amount to every distance).

use crate::distance::dot64;
use crate::error::{Error, Result};
use rayon::prelude::*;

/// Eigenvalues below this fraction of the largest are numerically zero.
pub const RANK_EPS: f64 = 1e-9;
/// Jacobi stops after this many sweeps even if not converged.
const MAX_SWEEPS: usize = 60;

/// A trained projection (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Projection {
    /// Input dimensions `D`.
    pub(crate) in_dim: usize,
    /// `μ`, `D` values.
    pub(crate) mean: Vec<f32>,
    /// `u_k`, `out_dim × D`, row-major.
    pub(crate) components: Vec<f32>,
    /// `s_k`, `out_dim` values.
    pub(crate) scale: Vec<f32>,
    /// L2-normalise the projection (with whitening).
    pub(crate) renormalize: bool,
    /// `u_k·μ`, derived from `mean` and `components` (not stored).
    offset: Vec<f64>,
}

/// Query values are projected in chunks of this many; an all-zero chunk
/// (a VLAD word block of a word no descriptor chose) is skipped.
const CHUNK: usize = 32;

impl Projection {
    /// Trains on the rows of `sample` (`dim` columns): at most `dims`
    /// components (`0` = every component of the numerical rank).
    pub fn train(sample: &[f32], dim: usize, dims: usize, whiten: bool) -> Result<Projection> {
        if dim == 0 || !sample.len().is_multiple_of(dim) || sample.len() < 2 * dim {
            return Err(Error::invalid(format!(
                "PCA needs at least two training vectors of {dim} dimensions (got {} values)",
                sample.len()
            )));
        }
        let m = sample.len() / dim;
        let mut mean = vec![0.0f64; dim];
        for row in sample.chunks_exact(dim) {
            for (s, &v) in mean.iter_mut().zip(row) {
                *s += f64::from(v);
            }
        }
        let mean: Vec<f32> = mean.iter().map(|s| (s / m as f64) as f32).collect();
        let centred: Vec<f32> = sample
            .chunks_exact(dim)
            .flat_map(|row| row.iter().zip(&mean).map(|(v, u)| v - u))
            .collect();
        let rows: Vec<&[f32]> = centred.chunks_exact(dim).collect();
        let upper: Vec<Vec<f64>> = (0..m)
            .into_par_iter()
            .map(|i| (i..m).map(|j| dot64(rows[i], rows[j])).collect())
            .collect();
        let mut gram = vec![0.0f64; m * m];
        for (i, r) in upper.iter().enumerate() {
            for (o, &g) in r.iter().enumerate() {
                gram[i * m + i + o] = g;
                gram[(i + o) * m + i] = g;
            }
        }
        let (values, vectors) = jacobi(gram, m);
        let top = values.first().copied().unwrap_or(0.0);
        let keep: Vec<usize> = (0..m)
            .filter(|&k| values[k] > RANK_EPS * top && values[k] > 0.0)
            .take(if dims == 0 { m } else { dims })
            .collect();
        if keep.is_empty() {
            return Err(Error::invalid(
                "PCA: the training vectors are all equal (no principal direction)",
            ));
        }
        let components: Vec<f32> = keep
            .par_iter()
            .flat_map_iter(|&k| {
                let mut u = vec![0.0f64; dim];
                for (i, row) in rows.iter().enumerate() {
                    let a = vectors[i * m + k];
                    for (s, &x) in u.iter_mut().zip(*row) {
                        *s += a * f64::from(x);
                    }
                }
                let inv = 1.0 / values[k].sqrt();
                u.into_iter().map(move |s| (s * inv) as f32)
            })
            .collect();
        let scale = keep
            .iter()
            .map(|&k| {
                if whiten {
                    (1.0 / (values[k] / m as f64).sqrt()) as f32
                } else {
                    1.0
                }
            })
            .collect();
        Ok(Projection::new(dim, mean, components, scale, whiten))
    }

    /// A projection from its parts (the offsets `u_k·μ` are derived).
    pub(crate) fn new(
        in_dim: usize,
        mean: Vec<f32>,
        components: Vec<f32>,
        scale: Vec<f32>,
        renormalize: bool,
    ) -> Projection {
        let offset = if in_dim == 0 || mean.len() != in_dim {
            Vec::new()
        } else {
            components
                .chunks_exact(in_dim)
                .map(|u| dot64(u, &mean))
                .collect()
        };
        Projection {
            in_dim,
            mean,
            components,
            scale,
            renormalize,
            offset,
        }
    }

    /// Output dimensions.
    pub fn out_dim(&self) -> usize {
        self.scale.len()
    }

    /// Input dimensions.
    pub fn in_dim(&self) -> usize {
        self.in_dim
    }

    /// Heap bytes of the projection.
    pub fn heap_bytes(&self) -> usize {
        4 * (self.mean.len() + self.components.len() + self.scale.len())
    }

    /// Projects `x` (`in_dim` values), step 5, as
    /// `y_k = s_k·(Σ_c u_k[c]·x[c] − u_k·μ)` over the chunks `c` of
    /// `CHUNK` = 32 values of `x` that are not all zero, in order: a VLAD is
    /// mostly zero blocks (a SIFT image uses a few hundred of 2048 words),
    /// so this costs a fraction of `dims·D`. Each term is a fixed-order
    /// `f64` dot product and the chunks are summed in order: deterministic.
    ///
    /// # Panics
    /// If `x.len() != self.in_dim()`.
    pub fn apply(&self, x: &[f32]) -> Vec<f32> {
        assert_eq!(x.len(), self.in_dim, "vector width differs from the PCA's");
        let live: Vec<usize> = x
            .chunks(CHUNK)
            .enumerate()
            .filter(|(_, c)| c.iter().any(|&v| v != 0.0))
            .map(|(i, _)| i * CHUNK)
            .collect();
        let mut y: Vec<f64> = self
            .components
            .chunks_exact(self.in_dim)
            .zip(&self.scale)
            .zip(&self.offset)
            .map(|((u, &s), &o)| {
                let mut sum = 0.0f64;
                for &at in &live {
                    let end = (at + CHUNK).min(self.in_dim);
                    sum += dot64(&u[at..end], &x[at..end]);
                }
                (sum - o) * f64::from(s)
            })
            .collect();
        if self.renormalize {
            let n = y.iter().map(|v| v * v).sum::<f64>().sqrt();
            if n > 0.0 {
                y.iter_mut().for_each(|v| *v /= n);
            }
        }
        y.into_iter().map(|v| v as f32).collect()
    }

    /// Checks a projection read from a file.
    pub(crate) fn check(&self) -> std::result::Result<(), String> {
        let d = self.out_dim();
        if self.in_dim == 0
            || d == 0
            || self.mean.len() != self.in_dim
            || d.checked_mul(self.in_dim) != Some(self.components.len())
        {
            return Err(format!(
                "PCA of {} × {} holds {} mean and {} matrix values",
                d,
                self.in_dim,
                self.mean.len(),
                self.components.len()
            ));
        }
        let finite = |v: &[f32]| v.iter().all(|x| x.is_finite());
        if !(finite(&self.mean) && finite(&self.components) && finite(&self.scale)) {
            return Err("the PCA holds a non-finite value".into());
        }
        Ok(())
    }
}

/// Eigen-decomposition of the symmetric `n × n` row-major `a` by cyclic
/// Jacobi rotations: eigenvalues decreasing (ties: lower index) and the
/// eigenvectors as the columns of the returned `n × n` matrix, in the same
/// order.
///
/// A rotation in the plane `(p, q)` makes `a'_pq = 0`; by symmetry only rows
/// `p` and `q` are computed (contiguous), and mirrored into columns `p` and
/// `q`. The eigenvectors are accumulated as the rows of `Vᵀ`, also
/// contiguous.
pub(crate) fn jacobi(mut a: Vec<f64>, n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut vt = vec![0.0f64; n * n];
    for i in 0..n {
        vt[i * n + i] = 1.0;
    }
    let mut rp = vec![0.0f64; n];
    let mut rq = vec![0.0f64; n];
    for _ in 0..MAX_SWEEPS {
        let off: f64 = (0..n)
            .map(|i| {
                a[i * n + i + 1..(i + 1) * n]
                    .iter()
                    .map(|x| x * x)
                    .sum::<f64>()
            })
            .sum();
        let diag: f64 = (0..n).map(|i| a[i * n + i] * a[i * n + i]).sum();
        if off <= 1e-30 * diag || off == 0.0 {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq == 0.0 {
                    continue;
                }
                let (app, aqq) = (a[p * n + p], a[q * n + q]);
                if apq.abs() <= 1e-18 * (app.abs() * aqq.abs()).sqrt() {
                    a[p * n + q] = 0.0;
                    a[q * n + p] = 0.0;
                    continue;
                }
                let theta = (aqq - app) / (2.0 * apq);
                let t = if theta == 0.0 {
                    1.0
                } else {
                    theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
                };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (x, y) = (a[p * n + k], a[q * n + k]);
                    rp[k] = c * x - s * y;
                    rq[k] = s * x + c * y;
                }
                rp[p] = app - t * apq;
                rq[q] = aqq + t * apq;
                rp[q] = 0.0;
                rq[p] = 0.0;
                a[p * n..(p + 1) * n].copy_from_slice(&rp);
                a[q * n..(q + 1) * n].copy_from_slice(&rq);
                for k in 0..n {
                    a[k * n + p] = rp[k];
                    a[k * n + q] = rq[k];
                }
                for k in 0..n {
                    let (x, y) = (vt[p * n + k], vt[q * n + k]);
                    vt[p * n + k] = c * x - s * y;
                    vt[q * n + k] = s * x + c * y;
                }
            }
        }
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| a[j * n + j].total_cmp(&a[i * n + i]).then(i.cmp(&j)));
    let values = order.iter().map(|&i| a[i * n + i]).collect();
    let mut vectors = vec![0.0f64; n * n];
    for (new, &old) in order.iter().enumerate() {
        for k in 0..n {
            vectors[k * n + new] = vt[old * n + k];
        }
    }
    (values, vectors)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distance::sq_dist;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn jacobi_diagonalises(raw in proptest::collection::vec(-5i8..=5, 1..=64)) {
            // A random symmetric integer matrix: A v = λ v and VᵀV = I.
            let n = (raw.len() as f64).sqrt() as usize;
            let mut a = vec![0.0; n * n];
            for i in 0..n {
                for j in i..n {
                    let x = f64::from(raw[i * n + j]);
                    a[i * n + j] = x;
                    a[j * n + i] = x;
                }
            }
            let (values, vectors) = jacobi(a.clone(), n);
            for k in 0..n {
                for i in 0..n {
                    let av: f64 = (0..n).map(|j| a[i * n + j] * vectors[j * n + k]).sum();
                    prop_assert!((av - values[k] * vectors[i * n + k]).abs() < 1e-9);
                }
                for l in 0..n {
                    let d: f64 = (0..n).map(|i| vectors[i * n + k] * vectors[i * n + l]).sum();
                    prop_assert!((d - f64::from(u8::from(k == l))).abs() < 1e-9);
                }
            }
            prop_assert!(values.windows(2).all(|w| w[0] >= w[1]));
        }

        /// Every component kept, no whitening: the projection preserves the
        /// distances between training vectors. Measured error below 1e-5 on
        /// squared distances of order 1 (f32 storage of components and output).
        #[test]
        fn full_rank_pca_is_an_isometry_on_the_training_vectors(
            raw in proptest::collection::vec(-1f32..1f32, 40 * 12..=40 * 12),
        ) {
            let p = Projection::train(&raw, 40, 0, false).unwrap();
            prop_assert!(p.out_dim() <= 11);
            let y: Vec<Vec<f32>> = raw.chunks_exact(40).map(|r| p.apply(r)).collect();
            for i in 0..12 {
                for j in 0..12 {
                    let full = sq_dist(&raw[i * 40..(i + 1) * 40], &raw[j * 40..(j + 1) * 40]);
                    let small = sq_dist(&y[i], &y[j]);
                    prop_assert!((full - small).abs() < 1e-4 * full.max(1.0), "{full} vs {small}");
                }
            }
        }
    }

    proptest! {
        /// Naive twin of [`Projection::apply`]: `s_k·u_k·(x − μ)` over every
        /// value. Chunk skipping only reorders exact-zero terms and moves
        /// `u_k·μ` out of the sum, so the two agree to the `f32` rounding of
        /// the output; the tolerance, 1e-5 relative, is far above it.
        #[test]
        fn apply_equals_the_centred_product(
            raw in proptest::collection::vec(-1f32..1f32, 70 * 6..=70 * 6),
            x in proptest::collection::vec(-1f32..1f32, 70),
            zero in proptest::collection::vec(any::<bool>(), 3),
            whiten in any::<bool>(),
        ) {
            let p = Projection::train(&raw, 70, 0, whiten).unwrap();
            let mut x = x;
            for (c, z) in zero.iter().enumerate() {
                if *z {
                    x[c * CHUNK..((c + 1) * CHUNK).min(70)].iter_mut().for_each(|v| *v = 0.0);
                }
            }
            let mut naive: Vec<f64> = (0..p.out_dim())
                .map(|k| {
                    let u = &p.components[k * 70..(k + 1) * 70];
                    let d: f64 = (0..70)
                        .map(|i| f64::from(u[i]) * (f64::from(x[i]) - f64::from(p.mean[i])))
                        .sum();
                    d * f64::from(p.scale[k])
                })
                .collect();
            if whiten {
                let n = naive.iter().map(|v| v * v).sum::<f64>().sqrt();
                naive.iter_mut().for_each(|v| *v /= n);
            }
            for (a, b) in p.apply(&x).iter().zip(&naive) {
                prop_assert!((f64::from(*a) - b).abs() < 1e-5 * b.abs().max(1.0), "{a} vs {b}");
            }
        }
    }

    #[test]
    fn whitened_projection_is_unit_and_degenerate_input_is_an_error() {
        let raw: Vec<f32> = (0..60).map(|i| ((i * 7) % 11) as f32).collect();
        let p = Projection::train(&raw, 6, 3, true).unwrap();
        assert_eq!(p.out_dim(), 3);
        let y = p.apply(&raw[..6]);
        let n: f32 = y.iter().map(|v| v * v).sum();
        assert!((n - 1.0).abs() < 1e-5, "{n}");
        assert!(Projection::train(&[1.0; 12], 6, 0, false).is_err());
        assert!(Projection::train(&[1.0; 6], 6, 0, false).is_err());
        assert!(p.check().is_ok());
        // 2¹⁶ × 2¹⁶ components would wrap to 0 in a 32-bit usize.
        let wide = Projection::new(
            1 << 16,
            vec![0.0; 1 << 16],
            Vec::new(),
            vec![1.0; 1 << 16],
            false,
        );
        assert!(wide.check().is_err());
    }
}
