//! The visual dictionary: k-means clustering of local descriptors.
//!
//! A *visual word* is the centre of a cluster of local descriptors; the
//! dictionary ([`Vocabulary`]) is the set of `k` centres learnt from the
//! stacked descriptors of a training image set that is unrelated to the map
//! (the study used VASE-JBL). VLAD ([`crate::vlad`]) then describes an image by
//! how its descriptors deviate from their nearest words.
//!
//! # Overview
//! ```
//! use vpr::vocab::{KMeansParams, Vocabulary};
//! // Six 2-d points in two obvious clusters.
//! let x = [0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 10.0, 10.0, 10.0, 11.0, 11.0, 10.0];
//! let params = KMeansParams { words: 2, ..KMeansParams::default() };
//! let vocab = Vocabulary::train(&x, 2, &params)?;
//! assert_ne!(vocab.nearest(&[0.5, 0.5]), vocab.nearest(&[10.5, 10.5]));
//! # Ok::<(), vpr::Error>(())
//! ```
//!
//! # Algorithm
//! Given `n` descriptors `x_1 … x_n ∈ ℝᴰ`, k-means looks for centres
//! `c_1 … c_k` minimising the *inertia* `J = Σ_i min_j ‖x_i − c_j‖²`.
//!
//! 1. **Descriptor matrix** ([`descriptor_matrix`]). Float descriptors are used
//!    as they are. Binary descriptors are read, as in the reference study, as
//!    their bytes taken for numbers 0…255 ([`BinaryMode::Bytes`]: ORB = 32
//!    dimensions), or optionally bit-unpacked into 0/1 values
//!    ([`BinaryMode::Bits`]: ORB = 256 dimensions, least significant bit of
//!    each byte first). Under `Bits` the squared Euclidean distance between two
//!    descriptors is their Hamming distance.
//! 2. **Subsampling** (optional, [`KMeansParams::max_training`]): when there
//!    are more descriptors than the cap, a uniformly random subset of exactly
//!    `max_training` rows is kept (partial Fisher–Yates shuffle driven by
//!    `ChaCha8Rng(seed)`), in increasing row order.
//! 3. **k-means++ initialisation** (Arthur & Vassilvitskii, *k-means++: the
//!    advantages of careful seeding*, SODA 2007), from `ChaCha8Rng(seed)`
//!    (the stream that continues after the subsampling): the first centre is
//!    a uniformly random row; each further centre is row `i` drawn with
//!    probability `D(x_i)² / Σ_j D(x_j)²`, where `D(x)` is the distance to the
//!    nearest centre chosen so far. The draw takes `u ∈ [0, 1)` from the RNG
//!    and picks the first row whose running sum of `D²` exceeds `u · Σ D²`.
//!    This is the plain (one candidate per step) k-means++, not scikit-learn's
//!    greedy variant with `2 + ln k` candidates.
//! 4. **Lloyd iterations**: assign every row to its nearest centre (ties go to
//!    the lowest centre index), giving the inertia `J_t`; stop when
//!    `(J_{t−1} − J_t) / J_{t−1} < tol` (or `J_t = 0`), or after `max_iter`
//!    assignments; otherwise move each centre to the mean of its rows and
//!    repeat. The returned centres are the ones of the last assignment.
//! 5. **Empty clusters**: a centre that receives no row is moved onto the row
//!    farthest from its own centre (largest distance, ties to the lowest row
//!    index), and that row is taken out of the mean of the cluster it left —
//!    scikit-learn's `_relocate_empty_clusters` rule — except that a row is
//!    used at most once per iteration and never taken from a cluster it is
//!    the only row of (so a relocation cannot empty another cluster; with
//!    `n ≥ k` a donor always exists). Empty clusters are handled in
//!    increasing centre order.
//!
//! # Determinism
//! For a seed, training gives the same centres bit for bit on any thread
//! count and on x86_64 and aarch64:
//! - the per-row work (nearest centre, `D²` update) is independent of every
//!   other row, so scheduling cannot change it;
//! - sums over rows (cluster sums, inertia, `Σ D²`) are taken in `f64` over
//!   fixed blocks of [`CHUNK_ROWS`] rows, each block summed in row order and
//!   the block sums combined in block order — never in the order threads
//!   finish;
//! - squared distances are summed in a fixed lane pattern (the crate's `distance`
//!   module), with no fused multiply-add.
//!
//! # Cost
//! One Lloyd iteration costs at most `n · k · D` multiply-adds. The nearest
//! word is found by a blocked kernel (`‖c‖² − 2x·c` as a small matrix
//! product), and every word within a rigorous rounding bound of the best
//! is re-checked with the direct `Σ (x − c)²`, so the labels and distances
//! are exactly those of the one-pair scan and the centres those of plain
//! Lloyd's (the crate's `distance` module proves the bound). From 256 words
//! on, Yinyang bounds (Ding et al., ICML 2015, made exact for the rounded
//! distances) let most rows skip most words after the first iterations,
//! with the same labels and distances, hence the same centres; k-means++
//! skips, likewise exactly, the `D²` update of rows whose nearest centre is
//! far from the new one, and reads byte-valued rows (SIFT's, binary ones
//! as bytes) as bytes (the `lloyd` module, and `benches/BENCHMARKS.md`,
//! "k-means: exact Yinyang bounds", for the figures).
//!
//! # Parameters
//! | field of [`KMeansParams`] | default | turning it up |
//! |---|---|---|
//! | `words` | 256 (ORB's; the registry's `default_words` per detector) | finer words, longer VLADs, slower training and encoding (linear) |
//! | `max_iter` | 300 | rarely binds; the tolerance stops first |
//! | `tol` | 1e-4 | stops earlier, coarser centres |
//! | `max_training` | all rows (the map uses 100 000) | better-sampled words, slower training (linear) |
//! | `seed` | 0 | another, equally good dictionary |
//!
//! # Errors
//! Training needs at least `words` *distinct* training descriptors: with fewer
//! rows it fails with a message naming both counts, and when k-means++ runs
//! out of distinct rows (all remaining `D²` are zero) it fails likewise. The
//! vocabulary size is never clamped silently.

use crate::error::{Error, Result};
use crate::features::Descriptors;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

mod lloyd;
mod scores;
mod yinyang;

use crate::distance::{sq_dist, sq_dist_bytes, Words};
use lloyd::lloyd;

/// Rows per block of the deterministic parallel sums. Any fixed value gives
/// thread-count-independent results; this one keeps blocks big enough to
/// amortise scheduling and small enough to balance two to sixteen cores.
#[doc(hidden)]
pub const CHUNK_ROWS: usize = 1024;

/// How binary descriptors become vectors for k-means and VLAD.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BinaryMode {
    /// Each byte is one dimension with value 0…255 (the reference study's
    /// convention; ORB = 32 dimensions). The default.
    #[default]
    Bytes,
    /// Each bit is one dimension with value 0 or 1, least significant bit of
    /// each byte first (ORB = 256 dimensions).
    Bits,
}

impl BinaryMode {
    /// Dimensions of a descriptor of `cols` bytes (or float values).
    pub fn dim(self, descriptors: &Descriptors) -> usize {
        match (self, descriptors) {
            (BinaryMode::Bits, Descriptors::Binary { cols, .. }) => cols * 8,
            _ => descriptors.cols(),
        }
    }
}

/// Turns descriptors into a row-major `f32` matrix; returns it with its
/// number of columns (dimensions). Float descriptors are copied as they are;
/// binary ones are converted by `mode`.
pub fn descriptor_matrix(descriptors: &Descriptors, mode: BinaryMode) -> (Vec<f32>, usize) {
    let dim = mode.dim(descriptors);
    let data = match (descriptors, mode) {
        (Descriptors::Float { data, .. }, _) => data.clone(),
        (Descriptors::Binary { data, .. }, BinaryMode::Bytes) => {
            data.iter().map(|&b| f32::from(b)).collect()
        }
        (Descriptors::Binary { data, .. }, BinaryMode::Bits) => data
            .iter()
            .flat_map(|&b| (0..8).map(move |bit| f32::from((b >> bit) & 1)))
            .collect(),
    };
    (data, dim)
}

/// Parameters of k-means training.
#[derive(Clone, Debug, PartialEq)]
pub struct KMeansParams {
    /// Number of clusters `k` (visual words), ≥ 1. Default 256 (ORB's).
    pub words: usize,
    /// Maximum number of assignment steps, ≥ 1. Default 300.
    pub max_iter: usize,
    /// Relative inertia change below which iterations stop, ≥ 0. Default 1e-4.
    pub tol: f64,
    /// Seed of the `ChaCha8Rng` used for subsampling and k-means++. Default 0.
    pub seed: u64,
    /// Cap on the training rows; more are subsampled (seeded) to this many.
    /// `None` uses every row. Default `None`.
    pub max_training: Option<usize>,
}

impl Default for KMeansParams {
    fn default() -> Self {
        KMeansParams {
            words: 256,
            max_iter: 300,
            tol: 1e-4,
            seed: 0,
            max_training: None,
        }
    }
}

/// What training did, for reports.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainStats {
    /// Rows clustered (after subsampling).
    pub rows: usize,
    /// Assignment steps run.
    pub iterations: usize,
    /// Inertia of the final assignment.
    pub inertia: f64,
    /// Empty clusters relocated, summed over iterations.
    pub relocated: usize,
}

/// A trained visual dictionary: `k` centres of `dim` dimensions.
///
/// Immutable after training and `Send + Sync`; lookups need no scratch.
#[derive(Clone, Debug, PartialEq)]
pub struct Vocabulary {
    /// The centres, packed for the blocked nearest-word kernel.
    words: Words,
}

impl Vocabulary {
    /// Wraps `k × dim` row-major centres. Fails on an empty or ragged matrix
    /// or a non-finite value.
    pub fn from_centroids(centroids: Vec<f32>, dim: usize) -> Result<Vocabulary> {
        if dim == 0 || centroids.is_empty() || !centroids.len().is_multiple_of(dim) {
            return Err(Error::invalid(format!(
                "vocabulary of {} values is not a non-empty matrix of {dim} columns",
                centroids.len()
            )));
        }
        if centroids.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid("vocabulary holds a non-finite value"));
        }
        Ok(Vocabulary {
            words: packed(centroids, dim),
        })
    }

    /// Trains a vocabulary on the row-major matrix `data` of `dim` columns.
    pub fn train(data: &[f32], dim: usize, params: &KMeansParams) -> Result<Vocabulary> {
        Self::train_with_stats(data, dim, params).map(|(v, _)| v)
    }

    /// As [`Vocabulary::train`], also returning what training did.
    pub fn train_with_stats(
        data: &[f32],
        dim: usize,
        params: &KMeansParams,
    ) -> Result<(Vocabulary, TrainStats)> {
        if dim == 0 || !data.len().is_multiple_of(dim) {
            return Err(Error::invalid(format!(
                "training matrix of {} values is not a matrix of {dim} columns",
                data.len()
            )));
        }
        if params.words == 0 || params.max_iter == 0 || params.tol.is_nan() || params.tol < 0.0 {
            return Err(Error::invalid(format!(
                "k-means needs words ≥ 1, max_iter ≥ 1 and tol ≥ 0 (got {}, {}, {})",
                params.words, params.max_iter, params.tol
            )));
        }
        if data.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid(
                "training descriptors hold a non-finite value",
            ));
        }
        let n = data.len() / dim;
        let k = params.words;
        if n < k {
            return Err(Error::invalid(format!(
                "{n} training descriptors are fewer than the {k} words asked for; \
                 use more training images or fewer words"
            )));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
        let sampled;
        let x: &[f32] = match params.max_training {
            Some(cap) if cap < n => {
                if cap < k {
                    return Err(Error::invalid(format!(
                        "max_training = {cap} is fewer than the {k} words asked for"
                    )));
                }
                sampled = subsample(data, dim, cap, &mut rng);
                &sampled
            }
            _ => data,
        };
        let mut centroids = kmeans_pp(x, dim, k, &mut rng)?;
        let (iterations, inertia, relocated) = lloyd(x, dim, &mut centroids, params);
        let stats = TrainStats {
            rows: x.len() / dim,
            iterations,
            inertia,
            relocated,
        };
        Ok((
            Vocabulary {
                words: packed(centroids, dim),
            },
            stats,
        ))
    }

    /// Number of words `k`.
    pub fn words(&self) -> usize {
        self.words.len()
    }

    /// Dimensions of a word (and of the descriptors it accepts).
    pub fn dim(&self) -> usize {
        self.words.dim()
    }

    /// The `k × dim` row-major centres.
    pub fn centroids(&self) -> &[f32] {
        self.words.centroids()
    }

    /// Centre of word `j`.
    pub fn centroid(&self, j: usize) -> &[f32] {
        let dim = self.dim();
        &self.centroids()[j * dim..(j + 1) * dim]
    }

    /// The nearest word to `x` (Euclidean; ties go to the lowest index).
    ///
    /// # Panics
    /// If `x.len() != self.dim()`.
    pub fn nearest(&self, x: &[f32]) -> usize {
        assert_eq!(
            x.len(),
            self.dim(),
            "descriptor width differs from the vocabulary's"
        );
        self.assign(x)[0]
    }

    /// The nearest word to every row of the row-major matrix `x` (ties to
    /// the lowest index), by the blocked kernel: the same words as calling
    /// [`Vocabulary::nearest`] row by row, several times faster.
    ///
    /// # Panics
    /// If `x.len()` is not a multiple of `self.dim()`.
    pub fn assign(&self, x: &[f32]) -> Vec<usize> {
        assert!(
            x.len().is_multiple_of(self.dim()),
            "descriptor width differs from the vocabulary's"
        );
        let n = x.len() / self.dim();
        let (mut labels, mut dists) = (vec![0; n], vec![0.0; n]);
        self.words.assign(x, &mut labels, &mut dists);
        labels
    }
}

/// Vocabularies from this many words on search with the pruning of
/// principal axes; smaller ones scan every word (the product is cheap).
const PRUNE_FROM_WORDS: usize = 512;

/// The words packed for the nearest-word kernel: from
/// [`PRUNE_FROM_WORDS`] words on with the pruning by their principal axes
/// (`5 dim / 16` of them, at most 24), which finds the same words faster.
/// With the off-axes coordinate of `distance::words`, these counts cost
/// least in x86 instructions per VLAD (callgrind, frames of the default
/// dataset): BRISK 20 axes (16 to 24 tried), AKAZE 19 (16–22), SIFT 24
/// (20–32); SURF would take 16 (58 M against 67 M at 20).
fn packed(centroids: Vec<f32>, dim: usize) -> Words {
    let k = centroids.len() / dim;
    let axes = (dim * 5 / 16).min(24);
    let words = Words::new(centroids, dim);
    if k < PRUNE_FROM_WORDS || axes == 0 {
        return words;
    }
    let basis = principal_axes(words.centroids(), dim, axes);
    words.with_basis(basis)
}

/// The `axes` leading principal axes of the rows of `c` (`dim` columns),
/// as the rows of an `axes × dim` matrix: the eigenvectors of their
/// covariance with the largest eigenvalues, by Jacobi rotations.
fn principal_axes(c: &[f32], dim: usize, axes: usize) -> Vec<f32> {
    let k = c.len() / dim;
    let mut mean = vec![0.0f64; dim];
    for row in c.chunks_exact(dim) {
        for (m, &v) in mean.iter_mut().zip(row) {
            *m += f64::from(v);
        }
    }
    mean.iter_mut().for_each(|m| *m /= k as f64);
    let mut cov = vec![0.0f64; dim * dim];
    let mut centred = vec![0.0f64; dim];
    for row in c.chunks_exact(dim) {
        for ((o, &v), &m) in centred.iter_mut().zip(row).zip(&mean) {
            *o = f64::from(v) - m;
        }
        for (i, &a) in centred.iter().enumerate() {
            for (s, &b) in cov[i * dim..(i + 1) * dim].iter_mut().zip(&centred).skip(i) {
                *s += a * b;
            }
        }
    }
    for i in 0..dim {
        for j in 0..i {
            cov[i * dim + j] = cov[j * dim + i];
        }
    }
    let (_, vectors) = crate::compact::jacobi(cov, dim);
    (0..axes)
        .flat_map(|a| (0..dim).map(move |d| (a, d)))
        .map(|(a, d)| vectors[d * dim + a] as f32)
        .collect()
}

/// `cap` rows of `data` drawn without replacement, in increasing row order.
fn subsample(data: &[f32], dim: usize, cap: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
    let n = data.len() / dim;
    let mut order: Vec<usize> = (0..n).collect();
    for i in 0..cap {
        let j = rng.gen_range(i..n);
        order.swap(i, j);
    }
    let mut kept = order[..cap].to_vec();
    kept.sort_unstable();
    let mut out = Vec::with_capacity(cap * dim);
    for i in kept {
        out.extend_from_slice(&data[i * dim..(i + 1) * dim]);
    }
    out
}

/// Sum of `values` over blocks of [`CHUNK_ROWS`], each block in order, the
/// block sums combined in order: the same `f64` on any thread count.
pub(crate) fn det_sum(values: &[f32]) -> f64 {
    let partial: Vec<f64> = values
        .par_chunks(CHUNK_ROWS)
        .map(|c| c.iter().map(|&v| f64::from(v)).sum())
        .collect();
    partial.iter().sum()
}

/// k-means++ seeding: `k` centres drawn from the rows of `x`.
pub(crate) fn kmeans_pp(x: &[f32], dim: usize, k: usize, rng: &mut ChaCha8Rng) -> Result<Vec<f32>> {
    let n = x.len() / dim;
    let mut centroids = Vec::with_capacity(k * dim);
    let first = rng.gen_range(0..n);
    centroids.extend_from_slice(&x[first * dim..(first + 1) * dim]);
    let mut d2: Vec<f32> = x
        .par_chunks(dim)
        .map(|r| sq_dist(r, &centroids[..dim]))
        .collect();
    // Byte-valued rows (SIFT's, binary descriptors read as bytes) are
    // streamed as bytes: the same distances from a quarter of the memory.
    let bytes: Option<Vec<u8>> = x
        .iter()
        .all(|&v| f32::from(v as u8).to_bits() == v.to_bits())
        .then(|| x.iter().map(|&v| v as u8).collect());
    // The centre each `D²` was measured to, and its `seeding_reach`.
    let mut near = vec![0usize; n];
    let mut reach: Vec<f32> = d2.par_iter().map(|&d| seeding_reach(d, dim)).collect();
    for chosen in 1..k {
        let total = det_sum(&d2);
        if total <= 0.0 {
            return Err(Error::invalid(format!(
                "the training descriptors hold only {chosen} distinct values, \
                 fewer than the {k} words asked for"
            )));
        }
        let target = rng.gen::<f64>() * total;
        let mut running = 0.0f64;
        // Rows with D² = 0 (already a centre) can never be picked; the last row
        // with D² > 0 catches a target lost to rounding at the end of the sum.
        let mut pick = None;
        for (i, &d) in d2.iter().enumerate() {
            if d > 0.0 {
                running += f64::from(d);
                pick = Some(i);
                if running > target {
                    break;
                }
            }
        }
        let pick = pick.expect("a positive total has a row with positive D²");
        let c = x[pick * dim..(pick + 1) * dim].to_vec();
        // `D²` can only fall for rows whose nearest centre is far enough
        // from the new one (see `seeding_reach`); the others skip the
        // distance, which changes nothing: the same `D²`, bit for bit.
        let sep: Vec<f32> = centroids
            .par_chunks(dim)
            .map(|a| {
                let d: f64 = a
                    .iter()
                    .zip(&c)
                    .map(|(&p, &q)| (f64::from(p) - f64::from(q)).powi(2))
                    .sum();
                yinyang::down_f32(d.sqrt())
            })
            .collect();
        let lower = |d: &mut f32, nr: &mut usize, rc: &mut f32, s: &dyn Fn() -> f32| {
            if sep[*nr] < *rc {
                let m = d.min(s());
                if m.to_bits() != d.to_bits() {
                    (*d, *nr, *rc) = (m, chosen, seeding_reach(m, dim));
                }
            }
        };
        let rows = d2
            .par_iter_mut()
            .zip(near.par_iter_mut())
            .zip(reach.par_iter_mut());
        match &bytes {
            Some(b) => rows
                .zip(b.par_chunks(dim))
                .for_each(|(((d, nr), rc), r)| lower(d, nr, rc, &|| sq_dist_bytes(r, &c))),
            None => rows
                .zip(x.par_chunks(dim))
                .for_each(|(((d, nr), rc), r)| lower(d, nr, rc, &|| sq_dist(r, &c))),
        }
        centroids.extend_from_slice(&c);
    }
    Ok(centroids)
}

/// A distance `r` from the nearest centre chosen so far, for a row at
/// `D² = s` from it, such that a new centre at least `r` from that centre
/// cannot lower the row's `D²`: with `γ = γ_{D+6}` and `η` the underflow
/// slack of [`sq_dist`] (`lloyd`'s bounds), the exact squared distance to
/// the nearest centre is at most `U = (s + η) / (1 − γ)`, the new centre's
/// [`sq_dist`] is at least `s` once its exact squared distance reaches
/// `W = ((1 + γ) U + 2η) / (1 − γ)`, and the triangle inequality gives that
/// when the centres are `√W + √U` apart. Rounded up; `NaN` (never passed)
/// for a `NaN` `s`, infinite for an infinite one.
fn seeding_reach(s: f32, dim: usize) -> f32 {
    let (gamma, eta) = (
        crate::distance::gamma(dim + 6),
        (4 * dim + 16) as f64 * crate::distance::UNDERFLOW_SLACK,
    );
    let u = (f64::from(s) + eta) / (1.0 - gamma);
    let w = ((1.0 + gamma) * u + 2.0 * eta) / (1.0 - gamma);
    yinyang::up_f32((w.sqrt() + u.sqrt()) * (1.0 + 1e-12))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn blobs(n_per: usize, centres: &[[f32; 3]], seed: u64) -> Vec<f32> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::new();
        for c in centres {
            for _ in 0..n_per {
                for &v in c {
                    out.push(v + rng.gen_range(-0.5f32..0.5));
                }
            }
        }
        out
    }

    #[test]
    fn a_pruned_vocabulary_assigns_the_naive_words() {
        // 600 words (pruned by 6 principal axes) of coarse byte values, so
        // that duplicate words and exact ties abound.
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let dim = 16;
        let c: Vec<f32> = (0..600 * dim)
            .map(|_| f32::from(rng.gen_range(0u8..6) * 40))
            .collect();
        let x: Vec<f32> = (0..300 * dim).map(|_| f32::from(rng.gen::<u8>())).collect();
        let vocab = Vocabulary::from_centroids(c.clone(), dim).unwrap();
        assert_ne!(vocab.words, Words::new(c.clone(), dim), "pruned");
        let naive: Vec<usize> = x
            .chunks_exact(dim)
            .map(|r| crate::distance::nearest(&c, dim, r).0)
            .collect();
        assert_eq!(vocab.assign(&x), naive);
    }

    #[test]
    fn ties_go_to_the_lowest_index() {
        let v = Vocabulary::from_centroids(vec![1.0, 0.0, -1.0, 0.0, 1.0, 0.0], 2).unwrap();
        assert_eq!(v.nearest(&[0.0, 0.0]), 0);
        assert_eq!(v.nearest(&[1.0, 0.0]), 0);
        assert_eq!(v.nearest(&[-1.0, 0.0]), 1);
    }

    #[test]
    fn bits_mode_is_lsb_first_and_hamming() {
        let d = Descriptors::Binary {
            cols: 2,
            data: vec![0b0000_0101, 0b1000_0000, 0xFF, 0x00],
        };
        let (m, dim) = descriptor_matrix(&d, BinaryMode::Bits);
        assert_eq!(dim, 16);
        assert_eq!(&m[..8], &[1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(&m[8..16], &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        // Under Bits the squared distance is the Hamming distance.
        let hamming = (0b0000_0101u8 ^ 0xFF).count_ones() + 0b1000_0000u8.count_ones();
        assert_eq!(sq_dist(&m[..16], &m[16..]), hamming as f32);
        let (b, dim) = descriptor_matrix(&d, BinaryMode::Bytes);
        assert_eq!((b, dim), (vec![5.0, 128.0, 255.0, 0.0], 2));
    }

    #[test]
    fn finds_well_separated_clusters() {
        let centres = [
            [0.0, 0.0, 0.0],
            [20.0, 0.0, 0.0],
            [0.0, 20.0, 0.0],
            [0.0, 0.0, 20.0],
        ];
        let x = blobs(50, &centres, 1);
        let params = KMeansParams {
            words: 4,
            seed: 3,
            ..KMeansParams::default()
        };
        let (v, stats) = Vocabulary::train_with_stats(&x, 3, &params).unwrap();
        assert!(stats.iterations < 300);
        // Every blob maps to one word, and different blobs to different words.
        let mut words: Vec<usize> = centres.iter().map(|c| v.nearest(c)).collect();
        for (b, c) in centres.iter().enumerate() {
            for r in x[b * 150..(b + 1) * 150].chunks_exact(3) {
                assert_eq!(v.nearest(r), v.nearest(c));
            }
        }
        words.sort_unstable();
        words.dedup();
        assert_eq!(words.len(), 4);
        // Inertia of uniform noise in [−0.5, 0.5)³: 200 rows × 3 × 1/12 ≈ 50.
        assert!(
            stats.inertia < 70.0 && stats.inertia > 30.0,
            "{}",
            stats.inertia
        );
    }

    #[test]
    fn same_seed_same_vocabulary_other_seed_differs() {
        let x = blobs(40, &[[0.0, 0.0, 0.0], [5.0, 5.0, 5.0]], 2);
        let p = |seed| KMeansParams {
            words: 7,
            seed,
            ..KMeansParams::default()
        };
        let a = Vocabulary::train(&x, 3, &p(1)).unwrap();
        assert_eq!(a, Vocabulary::train(&x, 3, &p(1)).unwrap());
        assert_ne!(a, Vocabulary::train(&x, 3, &p(2)).unwrap());
    }

    #[test]
    fn too_few_rows_or_distinct_rows_is_an_error() {
        let x = [0.0f32, 1.0, 2.0, 3.0];
        let p = KMeansParams {
            words: 3,
            ..KMeansParams::default()
        };
        let e = Vocabulary::train(&x, 2, &p).unwrap_err().to_string();
        assert!(
            e.contains("2 training descriptors") && e.contains("3 words"),
            "{e}"
        );
        let dup = [1.0f32, 1.0, 1.0, 1.0, 2.0, 2.0];
        let e = Vocabulary::train(&dup, 2, &p).unwrap_err().to_string();
        assert!(e.contains("2 distinct"), "{e}");
    }

    #[test]
    fn subsample_is_seeded_sorted_and_exact_size() {
        let x: Vec<f32> = (0..100).map(|i| i as f32).collect();
        let mut r1 = ChaCha8Rng::seed_from_u64(9);
        let mut r2 = ChaCha8Rng::seed_from_u64(9);
        let a = subsample(&x, 1, 10, &mut r1);
        assert_eq!(a, subsample(&x, 1, 10, &mut r2));
        assert_eq!(a.len(), 10);
        assert!(a.windows(2).all(|w| w[0] < w[1]));
    }

    /// Naive twin of [`kmeans_pp`]: every row's `D²` updated by every new
    /// centre, without the bound.
    fn kmeans_pp_naive(x: &[f32], dim: usize, k: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
        let n = x.len() / dim;
        let first = rng.gen_range(0..n);
        let mut centroids = x[first * dim..(first + 1) * dim].to_vec();
        let mut d2: Vec<f32> = x
            .chunks(dim)
            .map(|r| sq_dist(r, &centroids[..dim]))
            .collect();
        for _ in 1..k {
            let total: f64 = d2
                .chunks(CHUNK_ROWS)
                .map(|c| c.iter().map(|&v| f64::from(v)).sum::<f64>())
                .sum();
            let target = rng.gen::<f64>() * total;
            let (mut running, mut pick) = (0.0f64, 0);
            for (i, &d) in d2.iter().enumerate() {
                if d > 0.0 {
                    running += f64::from(d);
                    pick = i;
                    if running > target {
                        break;
                    }
                }
            }
            let c = x[pick * dim..(pick + 1) * dim].to_vec();
            for (d, r) in d2.iter_mut().zip(x.chunks(dim)) {
                *d = d.min(sq_dist(r, &c));
            }
            centroids.extend_from_slice(&c);
        }
        centroids
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(32))]
        #[test]
        fn seeding_equals_its_naive_twin(
            seed in proptest::prelude::any::<u64>(),
            rows in 50usize..600,
            words in 1usize..50,
            dim in 1usize..40,
            exp in -130i32..=60,
            grid in proptest::prelude::any::<bool>(),
            byte_rows in proptest::prelude::any::<bool>(),
        ) {
            // Clustered values (so the bound skips many rows), bytes, or on
            // an integer grid (exact ties) or not, from subnormal to large
            // magnitudes.
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let s = 2f32.powi(exp);
            let blobs: Vec<f32> = (0..8 * dim).map(|_| rng.gen_range(-50f32..50.0)).collect();
            let x: Vec<f32> = (0..rows)
                .flat_map(|_| {
                    let b = rng.gen_range(0..8);
                    (0..dim)
                        .map(|d| {
                            let v = blobs[b * dim + d] + rng.gen_range(-2f32..2.0);
                            match grid {
                                // Byte values: the seeding streams bytes.
                                _ if byte_rows => v.abs().round().min(255.0),
                                true => v.round() * s,
                                false => v * s,
                            }
                        })
                        .collect::<Vec<_>>()
                })
                .collect();
            let (mut r1, mut r2) = (ChaCha8Rng::seed_from_u64(seed), ChaCha8Rng::seed_from_u64(seed));
            let bits = |v: &[f32]| v.iter().map(|c| c.to_bits()).collect::<Vec<_>>();
            // Too few distinct rows is an error (the naive twin would pick
            // a row twice): nothing to compare then.
            if let Ok(fast) = kmeans_pp(&x, dim, words, &mut r1) {
                proptest::prop_assert_eq!(bits(&fast), bits(&kmeans_pp_naive(&x, dim, words, &mut r2)));
            }
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(16))]
        #[test]
        fn training_is_thread_count_independent(
            seed in proptest::prelude::any::<u64>(),
            rows in 1500usize..4000,
            words in 1usize..40,
            dim in 1usize..40,
            cap in proptest::option::of(1000usize..3000),
        ) {
            // Float data over several blocks of CHUNK_ROWS rows, so that the
            // sums' order would show if it depended on the threads.
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let x: Vec<f32> = (0..rows * dim).map(|_| rng.gen_range(-1f32..1f32)).collect();
            let p = KMeansParams { words, seed, max_training: cap, ..KMeansParams::default() };
            let on = |t| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(t)
                    .build()
                    .unwrap()
                    .install(|| Vocabulary::train_with_stats(&x, dim, &p).unwrap())
            };
            let (a, sa) = on(1);
            let (b, sb) = on(3);
            let bits = |v: &Vocabulary| v.centroids().iter().map(|c| c.to_bits()).collect::<Vec<_>>();
            proptest::prop_assert_eq!(bits(&a), bits(&b));
            proptest::prop_assert_eq!(sa, sb);
        }
    }
}
