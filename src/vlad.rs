//! VLAD: the Vector of Locally Aggregated Descriptors of an image.
//!
//! VLAD (Jégou, Douze, Schmid, Pérez, *Aggregating local descriptors into a
//! compact image representation*, CVPR 2010) turns the variable-size set of
//! local descriptors of an image into one fixed-size vector: for every visual
//! word it records how the image's descriptors assigned to that word deviate,
//! in sum, from the word. Two images of the same place give nearby VLADs, so
//! place recognition becomes nearest-neighbour search ([`crate::index`]).
//!
//! ```
//! use vpr::features::Descriptors;
//! use vpr::vlad::{encode, VladParams};
//! use vpr::vocab::{KMeansParams, Vocabulary};
//!
//! // Two 2-d words, and an image with three descriptors.
//! let x = [0.0, 0.0, 0.0, 1.0, 10.0, 10.0, 10.0, 11.0];
//! let vocab = Vocabulary::train(&x, 2, &KMeansParams { words: 2, ..KMeansParams::default() })?;
//! let image = Descriptors::Float { cols: 2, data: vec![0.0, 2.0, 10.0, 12.0, 11.0, 10.0] };
//! let v = encode(&vocab, &image, &VladParams::default())?;
//! assert_eq!(v.values.len(), 2 * 2); // k · D
//! let norm: f32 = v.values.iter().map(|a| a * a).sum::<f32>().sqrt();
//! assert!((norm - 1.0).abs() < 1e-6);
//! # Ok::<(), vpr::Error>(())
//! ```
//!
//! # Algorithm
//! With a vocabulary of `k` centres `c_1 … c_k ∈ ℝᴰ` ([`crate::vocab`]) and
//! the image's descriptors `x_1 … x_n` (converted to vectors the same way as
//! the training descriptors, [`crate::vocab::descriptor_matrix`]):
//!
//! 1. **Assign** each `x_i` to its nearest word `NN(x_i)` (Euclidean, ties to
//!    the lowest word index).
//! 2. **Aggregate residuals**: `v_j = Σ_{i : NN(x_i) = j} (x_i − c_j)`, summed
//!    in `f64` in descriptor order; a word with no descriptor gives `v_j = 0`.
//! 3. **Flatten** `v = [v_1, …, v_k]` to `k·D` values, word-major.
//! 4. **Signed square root** (power normalisation, α = ½):
//!    `v ← sign(v) · √|v|`.
//! 5. *Optional* **intra-normalisation** (Arandjelović & Zisserman, *All
//!    about VLAD*, CVPR 2013): each word block `v_j ← v_j / ‖v_j‖₂`, blocks of
//!    norm zero left at zero ([`VladParams::intra_normalize`]).
//! 6. **Global L2**: `v ← v / ‖v‖₂`.
//!
//! Steps 1–4 and 6 are exactly pyVLAD's `VLAD()` followed by its power and L2
//! normalisation, the reference study's encoding and the default here.
//!
//! # Degenerate input
//! An image without descriptors has no residuals: its VLAD is all zeros and
//! flagged [`Vlad::empty`]. A VLAD whose norm is zero for another reason
//! (every descriptor exactly on its word) is also all zeros, not flagged.
//! Neither ever divides by zero, so no value is NaN. An all-zero VLAD lies at
//! distance 1 from every unit-norm VLAD: as a query it ranks the map
//! arbitrarily (the flag lets the evaluation say so), and as a reference it
//! would outrank most true matches, so the map leaves empty references out
//! of its index ([`crate::map`]).
//!
//! # Determinism and cost
//! Encoding runs on the calling thread: `n · k · D` multiply-adds for the
//! assignment (≈ 4·10⁶ for 500 ORB descriptors and 256 words, 4·10⁸ for
//! 1,500 SIFT descriptors and 2048 words), then `n · D` additions; the map
//! builder parallelises over images instead. The assignment is the
//! blocked nearest-word kernel ([`Vocabulary::assign`]), whose words equal
//! the one-pair argmin's bit for bit, so the VLAD does too. The result is
//! stored as `f32`.
//!
//! Steps 2–6 touch only the blocks of the words that received a descriptor,
//! kept in word order: every other block stays exactly zero through steps
//! 4–6, and in the norms' left-to-right sums its terms are `+0`, which
//! leaves a sum unchanged (but for the sign of a zero total, which divides
//! nothing). So the bits are those of the dense computation over all
//! `k · D` values (a test pins them), at a fraction of the work when the
//! image has fewer descriptors than the vocabulary has words.

use crate::error::{Error, Result};
use crate::features::Descriptors;
use crate::vocab::{descriptor_matrix, BinaryMode, Vocabulary};

/// Options of the VLAD encoding.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct VladParams {
    /// How binary descriptors become vectors; must be the mode the
    /// vocabulary was trained with. Default [`BinaryMode::Bytes`].
    pub binary_mode: BinaryMode,
    /// L2-normalise each word block before the global L2 (step 5).
    /// Default `false` (pyVLAD's encoding).
    pub intra_normalize: bool,
}

/// The VLAD of one image.
#[derive(Clone, Debug, PartialEq)]
pub struct Vlad {
    /// `k · D` values, word-major; unit L2 norm, or all zero.
    pub values: Vec<f32>,
    /// `true` when the image had no descriptor (the values are all zero).
    pub empty: bool,
}

/// Encodes `descriptors` against `vocab`.
///
/// Fails if the descriptors (after conversion by `params.binary_mode`) do not
/// have the vocabulary's number of dimensions.
pub fn encode(vocab: &Vocabulary, descriptors: &Descriptors, params: &VladParams) -> Result<Vlad> {
    if descriptors.rows() == 0 {
        return Ok(Vlad {
            values: vec![0.0; vocab.words() * vocab.dim()],
            empty: true,
        });
    }
    // Float descriptors are the matrix already: no copy.
    let converted;
    let (x, dim) = match descriptors {
        Descriptors::Float { cols, data } => (data.as_slice(), *cols),
        Descriptors::Binary { .. } => {
            converted = descriptor_matrix(descriptors, params.binary_mode);
            (converted.0.as_slice(), converted.1)
        }
    };
    if dim != vocab.dim() {
        return Err(Error::invalid(format!(
            "descriptors have {dim} dimensions, the vocabulary {} \
             (another detector or binary mode?)",
            vocab.dim()
        )));
    }
    Ok(encode_matrix(vocab, x, params.intra_normalize))
}

/// Encodes the row-major matrix `x` of `vocab.dim()` columns (steps 1–6).
///
/// # Panics
/// If `x.len()` is not a multiple of `vocab.dim()`.
#[doc(hidden)]
pub fn encode_matrix(vocab: &Vocabulary, x: &[f32], intra_normalize: bool) -> Vlad {
    let dim = vocab.dim();
    assert_eq!(
        x.len() % dim,
        0,
        "matrix width differs from the vocabulary's"
    );
    let k = vocab.words();
    let labels = vocab.assign(x);
    // Only the blocks of words that received a descriptor can be non-zero;
    // they are kept in word order, `slot[j]` giving word `j`'s block.
    let mut slot = vec![UNUSED; k];
    for &j in &labels {
        slot[j] = 0;
    }
    let mut used = Vec::new();
    for (j, s) in slot.iter_mut().enumerate() {
        if *s == 0 {
            *s = used.len();
            used.push(j);
        }
    }
    let mut v = vec![0.0f64; used.len() * dim];
    for (row, &j) in x.chunks_exact(dim).zip(&labels) {
        for ((s, &xi), &ci) in v[slot[j] * dim..(slot[j] + 1) * dim]
            .iter_mut()
            .zip(row)
            .zip(vocab.centroid(j))
        {
            *s += f64::from(xi) - f64::from(ci);
        }
    }
    for s in v.iter_mut() {
        *s = s.signum() * s.abs().sqrt();
    }
    if intra_normalize {
        for block in v.chunks_exact_mut(dim) {
            scale_to_unit(block);
        }
    }
    scale_to_unit(&mut v);
    let mut values = vec![0.0f32; k * dim];
    for (&j, block) in used.iter().zip(v.chunks_exact(dim)) {
        for (o, &s) in values[j * dim..(j + 1) * dim].iter_mut().zip(block) {
            *o = s as f32;
        }
    }
    Vlad {
        values,
        empty: x.is_empty(),
    }
}

/// `slot` of a word without descriptors.
const UNUSED: usize = usize::MAX;

/// Divides `v` by its L2 norm; leaves a zero vector at zero.
fn scale_to_unit(v: &mut [f64]) {
    let norm = v.iter().map(|s| s * s).sum::<f64>().sqrt();
    if norm > 0.0 {
        for s in v.iter_mut() {
            *s /= norm;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Naive twin of [`encode_matrix`]: pyVLAD's formula word by word, with a
    /// brute-force nearest word.
    fn encode_naive(c: &[f32], dim: usize, x: &[f32], intra: bool) -> Vec<f64> {
        let k = c.len() / dim;
        let label = |r: &[f32]| {
            (0..k)
                .min_by(|&a, &b| {
                    let da: f64 = (0..dim)
                        .map(|i| f64::from(r[i] - c[a * dim + i]).powi(2))
                        .sum();
                    let db: f64 = (0..dim)
                        .map(|i| f64::from(r[i] - c[b * dim + i]).powi(2))
                        .sum();
                    da.total_cmp(&db).then(a.cmp(&b))
                })
                .unwrap()
        };
        let mut v = vec![0.0; k * dim];
        for j in 0..k {
            for r in x.chunks_exact(dim).filter(|r| label(r) == j) {
                for i in 0..dim {
                    v[j * dim + i] += f64::from(r[i]) - f64::from(c[j * dim + i]);
                }
            }
        }
        let mut v: Vec<f64> = v.iter().map(|s| s.signum() * s.abs().sqrt()).collect();
        if intra {
            for b in v.chunks_exact_mut(dim) {
                let n = b.iter().map(|s| s * s).sum::<f64>().sqrt();
                if n > 0.0 {
                    b.iter_mut().for_each(|s| *s /= n);
                }
            }
        }
        let n = v.iter().map(|s| s * s).sum::<f64>().sqrt();
        if n > 0.0 {
            v.iter_mut().for_each(|s| *s /= n);
        }
        v
    }

    /// Dense twin of [`encode_matrix`]: every word block kept, the nearest
    /// word by the one-pair scan. Its bits are the ones [`encode_matrix`]
    /// must give (the encoding before the block-sparse sums).
    fn encode_dense(vocab: &Vocabulary, x: &[f32], intra: bool) -> Vec<f32> {
        let dim = vocab.dim();
        let mut v = vec![0.0f64; vocab.words() * dim];
        for row in x.chunks_exact(dim) {
            let (j, _) = crate::distance::nearest(vocab.centroids(), dim, row);
            for ((s, &xi), &ci) in v[j * dim..(j + 1) * dim]
                .iter_mut()
                .zip(row)
                .zip(vocab.centroid(j))
            {
                *s += f64::from(xi) - f64::from(ci);
            }
        }
        for s in v.iter_mut() {
            *s = s.signum() * s.abs().sqrt();
        }
        if intra {
            for block in v.chunks_exact_mut(dim) {
                scale_to_unit(block);
            }
        }
        scale_to_unit(&mut v);
        v.into_iter().map(|s| s as f32).collect()
    }

    fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|s| s.to_bits()).collect()
    }

    fn bytes(v: Vec<u8>) -> Vec<f32> {
        v.into_iter().map(f32::from).collect()
    }

    proptest! {
        #[test]
        fn matches_naive_and_has_unit_or_zero_norm(
            c in proptest::collection::vec(0u8..=255, 4 * 6..=4 * 6),
            x in proptest::collection::vec(0u8..=255, 0..=6 * 30),
            intra in any::<bool>(),
        ) {
            let x = bytes(x[..x.len() / 6 * 6].to_vec());
            let vocab = Vocabulary::from_centroids(bytes(c.clone()), 6).unwrap();
            let v = encode_matrix(&vocab, &x, intra);
            let naive = encode_naive(&bytes(c), 6, &x, intra);
            for (a, b) in v.values.iter().zip(&naive) {
                prop_assert!((f64::from(*a) - b).abs() < 1e-6, "{a} vs {b}");
            }
            let norm: f64 = v.values.iter().map(|&s| f64::from(s).powi(2)).sum::<f64>().sqrt();
            let zero = v.values.iter().all(|&s| s == 0.0);
            prop_assert!(zero || (norm - 1.0).abs() < 1e-5, "norm {norm}");
            prop_assert_eq!(v.empty, x.is_empty());
            prop_assert!(v.values.iter().all(|s| s.is_finite()));
        }
    }

    proptest! {
        #[test]
        fn has_the_dense_encodings_bits(
            seed in any::<u64>(), k in 1usize..40, dim in 1usize..20, n in 0usize..50,
            intra in any::<bool>(), coarse in any::<bool>(),
        ) {
            use rand::{Rng, SeedableRng};
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            // Coarse values give exact ties, zero residuals and unused words.
            let val = |rng: &mut rand_chacha::ChaCha8Rng| {
                if coarse { f32::from(rng.gen_range(0u8..4)) } else { rng.gen_range(-50f32..50.0) }
            };
            let c: Vec<f32> = (0..k * dim).map(|_| val(&mut rng)).collect();
            let x: Vec<f32> = (0..n * dim).map(|_| val(&mut rng)).collect();
            let vocab = Vocabulary::from_centroids(c, dim).unwrap();
            let v = encode_matrix(&vocab, &x, intra);
            prop_assert_eq!(bits(&v.values), bits(&encode_dense(&vocab, &x, intra)));
        }
    }

    #[test]
    fn sift_shaped_vlad_has_the_dense_encodings_bits() {
        // 128-dimension byte rows against 300 words: many words unused.
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let c: Vec<f32> = (0..300 * 128)
            .map(|_| f32::from(rng.gen::<u8>() / 2))
            .collect();
        let x: Vec<f32> = (0..200 * 128)
            .map(|_| f32::from(rng.gen::<u8>() / 2))
            .collect();
        let vocab = Vocabulary::from_centroids(c, 128).unwrap();
        for intra in [false, true] {
            let v = encode_matrix(&vocab, &x, intra);
            assert_eq!(bits(&v.values), bits(&encode_dense(&vocab, &x, intra)));
        }
    }

    #[test]
    fn no_descriptors_give_a_flagged_zero_vlad() {
        let vocab = Vocabulary::from_centroids(vec![0.0; 2 * 32], 32).unwrap();
        let d = Descriptors::Binary {
            cols: 32,
            data: Vec::new(),
        };
        let v = encode(&vocab, &d, &VladParams::default()).unwrap();
        assert!(v.empty);
        assert_eq!(v.values, vec![0.0; 64]);
    }

    #[test]
    fn descriptors_on_their_words_give_an_unflagged_zero_vlad() {
        let vocab = Vocabulary::from_centroids(vec![0.0, 0.0, 1.0, 1.0], 2).unwrap();
        let v = encode_matrix(&vocab, &[1.0, 1.0, 0.0, 0.0], false);
        assert!(!v.empty);
        assert_eq!(v.values, vec![0.0; 4]);
    }

    #[test]
    fn hand_computed_example() {
        // Words 0 and 10 (1-d). Descriptors 1, 4 → word 0 (residual 5);
        // 9 → word 1 (residual −1). SSR: (√5, −1); L2: /√6.
        let vocab = Vocabulary::from_centroids(vec![0.0, 10.0], 1).unwrap();
        let v = encode_matrix(&vocab, &[1.0, 4.0, 9.0], false);
        let s6 = 6f64.sqrt();
        assert_eq!(
            v.values,
            vec![(5f64.sqrt() / s6) as f32, (-1.0 / s6) as f32]
        );
        // Intra-normalised 1-d blocks become ±1, then /√2.
        let v = encode_matrix(&vocab, &[1.0, 4.0, 9.0], true);
        let h = (1.0 / 2f64.sqrt()) as f32;
        assert_eq!(v.values, vec![h, -h]);
    }

    #[test]
    fn width_mismatch_is_an_error() {
        let vocab = Vocabulary::from_centroids(vec![0.0; 2 * 32], 32).unwrap();
        let d = Descriptors::Binary {
            cols: 32,
            data: vec![1; 64],
        };
        let bits = VladParams {
            binary_mode: BinaryMode::Bits,
            ..VladParams::default()
        };
        let e = encode(&vocab, &d, &bits).unwrap_err().to_string();
        assert!(e.contains("256 dimensions") && e.contains("32"), "{e}");
        assert!(encode(&vocab, &d, &VladParams::default()).is_ok());
    }
}
