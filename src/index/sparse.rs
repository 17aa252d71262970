//! An exact k-NN scan over block-sparse vectors: the reference VLADs of a
//! map whose images leave most words empty.
//!
//! # Storage
//! A VLAD of `words × d` values is made of `words` blocks of `d` values;
//! block `w` is zero when no descriptor of the image was assigned to word
//! `w`, and power- and L2-normalisation keep it zero. A half-size SIFT frame
//! (376×240) has a few hundred descriptors for 2048 words, so most blocks
//! are zero. [`SparseScan`] keeps, per vector, the indices of its non-zero
//! blocks (increasing) and their values, contiguous: `n × (nnz · d)` floats
//! instead of `n × words · d`.
//!
//! # Exactness: the same bits as the dense distance
//! The crate's squared distance (`distance::sq_dist`) adds `(a_i − b_i)²`
//! into partial sum `i mod 8`, each partial in increasing `i`, then reduces
//! the eight partials pairwise. The block size is a multiple of
//! [`LANES`] = 8, so element `j` of block `w` (dimension `w·d + j`) goes to
//! partial `j mod 8` whatever `w` is. The scan visits the union of the two
//! vectors' non-zero blocks in increasing block order, with the same eight
//! partials, and:
//!
//! - a block non-zero in both adds `(q_j − r_j)²`, as the dense sum does;
//! - a block non-zero in one vector only adds `x_j²`; the dense sum adds
//!   `(x_j − (±0))²` or `((±0) − x_j)²`, and `x − (±0) = x`, `(±0) − x = −x`
//!   exactly in IEEE arithmetic, and `(−x)² = x²`: the same bits;
//! - a block zero in both is skipped; the dense sum adds `((±0) − (±0))²`,
//!   which is `+0`, and every partial is `≥ +0` (it starts at `+0` and only
//!   ever adds squares), where `p + (+0) = p` exactly, `+0 + +0` included.
//!
//! So each partial receives the same non-zero terms in the same order, the
//! skipped terms change nothing, and the final pairwise reduction is the
//! same expression: the distance has the same bits as the dense one
//! (property-tested against `sq_dist` and a brute-force twin). Candidates
//! are kept by (squared distance, index), so the neighbours, their order
//! and their distances equal the flat scan's.
//!
//! # Cost
//! A query visits, per reference, the union of its blocks and the query's:
//! with densities `ρ_q, ρ_r` about `(ρ_q + ρ_r)·D` values, and reads only
//! the reference's `ρ_r·D` from memory (the query's blocks stay in cache).
//!
//! ```
//! use vpr::index::{FlatScan, SparseScan};
//! // Three 4-block vectors of block size 8: most blocks zero.
//! let mut rows = vec![0.0f32; 3 * 32];
//! rows[0..8].fill(0.5);
//! rows[32 + 8..32 + 16].fill(0.5);
//! rows[64..72].fill(0.4);
//! let mut s = SparseScan::new(32, 8)?;
//! rows.chunks_exact(32).for_each(|r| s.push(r));
//! assert_eq!(s.stored_blocks(), 3);
//! let q = &rows[64..96];
//! assert_eq!(s.knn(q, 3), FlatScan::build(&rows, 32)?.knn(q, 3));
//! # Ok::<(), vpr::Error>(())
//! ```

use super::{neighbours, offer, Neighbor};
use crate::distance::LANES;
use crate::error::{Error, Result};

/// Block-sparse vectors of `dim` values in blocks of `block`, and an exact
/// scan over them (see the module docs). Immutable once filled.
#[derive(Clone, Debug, PartialEq)]
pub struct SparseScan {
    dim: usize,
    block: usize,
    /// Vector `t`'s blocks are `blocks[offsets[t]..offsets[t + 1]]`.
    offsets: Vec<usize>,
    /// Block indices, increasing within a vector.
    blocks: Vec<u32>,
    /// `blocks.len() × block` values, in the order of `blocks`.
    values: Vec<f32>,
}

impl SparseScan {
    /// An empty store of `dim`-value vectors cut into blocks of `block`.
    ///
    /// Fails unless `block` is a positive multiple of [`LANES`] that divides
    /// `dim`, with fewer than 2³² blocks a vector (see the module docs for
    /// why the lanes must align).
    pub fn new(dim: usize, block: usize) -> Result<SparseScan> {
        if block == 0 || !block.is_multiple_of(LANES) || dim == 0 || !dim.is_multiple_of(block) {
            return Err(Error::invalid(format!(
                "a sparse scan needs a block size that is a positive multiple of {LANES} \
                 and divides the dimensions (got block {block}, dim {dim})"
            )));
        }
        if u32::try_from(dim / block).is_err() {
            return Err(Error::invalid(format!("{} blocks a vector", dim / block)));
        }
        Ok(SparseScan {
            dim,
            block,
            offsets: vec![0],
            blocks: Vec::new(),
            values: Vec::new(),
        })
    }

    /// Assembles a store from its parts (as a map file holds them): the
    /// blocks of vector `t` are `blocks[offsets[t]..offsets[t + 1]]`.
    ///
    /// Every part is checked, so hostile data is an `Err` naming the first
    /// fault, never a panic: the shape (see [`SparseScan::new`]), offsets
    /// starting at 0, non-decreasing and ending at `blocks.len()`, block
    /// indices strictly increasing within a vector and below `dim / block`,
    /// `blocks.len() × block` values, all finite, and no stored block all
    /// zero (the form [`SparseScan::push`] gives, so a store has one form).
    pub fn from_parts(
        dim: usize,
        block: usize,
        offsets: Vec<usize>,
        blocks: Vec<u32>,
        values: Vec<f32>,
    ) -> std::result::Result<SparseScan, String> {
        let s = SparseScan::new(dim, block).map_err(|e| e.to_string())?;
        let per_row = dim / block;
        if offsets.first() != Some(&0) || offsets.last() != Some(&blocks.len()) {
            return Err("sparse offsets do not start at 0 and end at the block count".into());
        }
        if blocks.len().checked_mul(block) != Some(values.len()) {
            return Err(format!(
                "{} sparse blocks of {block} values, but {} values",
                blocks.len(),
                values.len()
            ));
        }
        for w in offsets.windows(2) {
            if w[0] > w[1] {
                return Err("sparse offsets decrease".into());
            }
            let row = &blocks[w[0]..w[1]];
            if row.windows(2).any(|b| b[0] >= b[1]) {
                return Err("sparse block indices not strictly increasing".into());
            }
            if row.last().is_some_and(|&b| b as usize >= per_row) {
                return Err(format!("a sparse block index beyond the {per_row} blocks"));
            }
        }
        if values.iter().any(|v| !v.is_finite()) {
            return Err("sparse values hold a non-finite value".into());
        }
        if values
            .chunks_exact(block)
            .any(|b| b.iter().all(|&v| v == 0.0))
        {
            return Err("a stored sparse block is all zero".into());
        }
        Ok(SparseScan {
            offsets,
            blocks,
            values,
            ..s
        })
    }

    /// Appends the dense vector `row` (`dim` values), keeping its blocks
    /// that hold a non-zero value.
    ///
    /// # Panics
    /// If `row.len() != self.dim()`.
    pub fn push(&mut self, row: &[f32]) {
        assert_eq!(row.len(), self.dim, "row width differs from the store's");
        for (w, b) in row.chunks_exact(self.block).enumerate() {
            if b.iter().any(|&v| v != 0.0) {
                self.blocks.push(w as u32);
                self.values.extend_from_slice(b);
            }
        }
        self.offsets.push(self.blocks.len());
    }

    /// Number of vectors.
    pub fn len(&self) -> usize {
        self.offsets.len() - 1
    }

    /// `true` when the store holds no vector.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Dimensions of a vector.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Values per block.
    pub fn block(&self) -> usize {
        self.block
    }

    /// Blocks stored, over all vectors.
    pub fn stored_blocks(&self) -> usize {
        self.blocks.len()
    }

    /// The stored fraction of all blocks (0 for an empty store).
    pub fn density(&self) -> f64 {
        let all = self.len() * (self.dim / self.block);
        if all == 0 {
            0.0
        } else {
            self.blocks.len() as f64 / all as f64
        }
    }

    /// The offsets, block indices and values (see [`SparseScan::from_parts`]).
    pub fn parts(&self) -> (&[usize], &[u32], &[f32]) {
        (&self.offsets, &self.blocks, &self.values)
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        8 * self.offsets.len() + 4 * self.blocks.len() + 4 * self.values.len()
    }

    /// Writes vector `t` densely into `out` (`dim` values).
    ///
    /// # Panics
    /// If `t ≥ self.len()` or `out.len() != self.dim()`.
    pub fn row_into(&self, t: usize, out: &mut [f32]) {
        assert_eq!(out.len(), self.dim, "output width differs from the store's");
        out.fill(0.0);
        let (blocks, values) = self.row(t);
        for (&w, v) in blocks.iter().zip(values.chunks_exact(self.block)) {
            let at = w as usize * self.block;
            out[at..at + self.block].copy_from_slice(v);
        }
    }

    fn row(&self, t: usize) -> (&[u32], &[f32]) {
        let (a, b) = (self.offsets[t], self.offsets[t + 1]);
        (
            &self.blocks[a..b],
            &self.values[a * self.block..b * self.block],
        )
    }

    /// The `k` nearest vectors to the dense `query`, as
    /// [`FlatScan::knn`](super::FlatScan::knn) gives them: nearest first,
    /// ties to the lower index, the same distances bit for bit.
    ///
    /// # Panics
    /// If `query.len() != self.dim()`.
    pub fn knn(&self, query: &[f32], k: usize) -> Vec<Neighbor> {
        assert_eq!(
            query.len(),
            self.dim,
            "query width differs from the store's"
        );
        let mut q = SparseScan::new(self.dim, self.block).expect("same shape as self");
        q.push(query);
        let mut best = Vec::with_capacity(k.min(self.len()) + 1);
        if k > 0 {
            for t in 0..self.len() {
                let (rb, rv) = self.row(t);
                let d = merge_dist(&q.blocks, &q.values, rb, rv, self.block);
                offer(&mut best, d, t, k);
            }
        }
        neighbours(&best)
    }
}

/// The squared distance of two block-sparse vectors, in the dense order
/// (see the module docs), compiled for the widest vector unit available.
fn merge_dist(qb: &[u32], qv: &[f32], rb: &[u32], rv: &[f32], block: usize) -> f32 {
    #[cfg(target_arch = "x86_64")]
    if crate::image::simd::avx2() {
        // SAFETY: `avx2()` checked that the CPU supports AVX2.
        return unsafe { merge_dist_avx2(qb, qv, rb, rv, block) };
    }
    merge_dist_portable(qb, qv, rb, rv, block)
}

/// [`merge_dist_portable`] compiled for AVX2 (still no FMA): the same
/// operations in the same order, so the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn merge_dist_avx2(qb: &[u32], qv: &[f32], rb: &[u32], rv: &[f32], block: usize) -> f32 {
    merge_dist_portable(qb, qv, rb, rv, block)
}

#[inline(always)]
fn merge_dist_portable(qb: &[u32], qv: &[f32], rb: &[u32], rv: &[f32], block: usize) -> f32 {
    let mut acc = [0.0f32; LANES];
    let (mut i, mut j) = (0, 0);
    while i < qb.len() && j < rb.len() {
        if qb[i] < rb[j] {
            add_squares(&mut acc, &qv[i * block..(i + 1) * block]);
            i += 1;
        } else if rb[j] < qb[i] {
            add_squares(&mut acc, &rv[j * block..(j + 1) * block]);
            j += 1;
        } else {
            add_differences(
                &mut acc,
                &qv[i * block..(i + 1) * block],
                &rv[j * block..(j + 1) * block],
            );
            i += 1;
            j += 1;
        }
    }
    add_squares(&mut acc, &qv[i * block..]);
    add_squares(&mut acc, &rv[j * block..]);
    ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))
}

/// `acc[l] += x_i²` for `i ≡ l (mod 8)`, in increasing `i` (`x.len()` is a
/// multiple of 8).
#[inline(always)]
fn add_squares(acc: &mut [f32; LANES], x: &[f32]) {
    for c in x.chunks_exact(LANES) {
        for l in 0..LANES {
            acc[l] += c[l] * c[l];
        }
    }
}

/// `acc[l] += (a_i − b_i)²` for `i ≡ l (mod 8)`, in increasing `i`.
#[inline(always)]
fn add_differences(acc: &mut [f32; LANES], a: &[f32], b: &[f32]) {
    for (ca, cb) in a.chunks_exact(LANES).zip(b.chunks_exact(LANES)) {
        for l in 0..LANES {
            let d = ca[l] - cb[l];
            acc[l] += d * d;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distance::sq_dist;
    use proptest::prelude::*;

    /// Vectors of `blocks` blocks of `block` values, each block zero with
    /// probability about ½; values small integers over 8 (ties common),
    /// signed zeros included.
    fn sparse_rows(block: usize, blocks: usize, max_n: usize) -> impl Strategy<Value = Vec<f32>> {
        let dim = block * blocks;
        proptest::collection::vec(
            (
                proptest::collection::vec(any::<bool>(), blocks),
                proptest::collection::vec(-4i8..=4, dim),
                proptest::collection::vec(any::<bool>(), dim),
            ),
            1..=max_n,
        )
        .prop_map(move |rows| {
            rows.into_iter()
                .flat_map(|(zero, v, neg)| {
                    (0..dim)
                        .map(|i| {
                            let x = if zero[i / block] {
                                0.0
                            } else {
                                f32::from(v[i]) / 8.0
                            };
                            if neg[i] && x == 0.0 {
                                -0.0
                            } else {
                                x
                            }
                        })
                        .collect::<Vec<_>>()
                })
                .collect()
        })
    }

    /// Naive twin of [`SparseScan::knn`]: the dense distance to every
    /// vector, sorted by (distance, index).
    fn brute(rows: &[f32], dim: usize, q: &[f32], k: usize) -> Vec<Neighbor> {
        let mut all: Vec<(f32, usize)> = rows
            .chunks_exact(dim)
            .enumerate()
            .map(|(i, r)| (sq_dist(q, r), i))
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        all.truncate(k);
        neighbours(&all)
    }

    fn store(rows: &[f32], dim: usize, block: usize) -> SparseScan {
        let mut s = SparseScan::new(dim, block).unwrap();
        rows.chunks_exact(dim).for_each(|r| s.push(r));
        s
    }

    proptest! {
        #[test]
        fn merge_distance_has_the_dense_bits(
            block_lanes in 1usize..4,
            rows in sparse_rows(16, 6, 2),
            scale in prop_oneof![Just(1.0f32), Just(1e-20), Just(1e19), Just(3.7)],
        ) {
            // Two vectors of 6 blocks; scales that underflow and overflow
            // the squares are included.
            let block = 8 * block_lanes;
            let dim = rows.len() / 2 / block * block;
            prop_assume!(dim > 0 && rows.len() >= 2 * dim);
            let a: Vec<f32> = rows[..dim].iter().map(|v| v * scale).collect();
            let b: Vec<f32> = rows[dim..2 * dim].iter().map(|v| v * scale).collect();
            let (sa, sb) = (store(&a, dim, block), store(&b, dim, block));
            let d = merge_dist_portable(&sa.blocks, &sa.values, &sb.blocks, &sb.values, block);
            prop_assert_eq!(d.to_bits(), sq_dist(&a, &b).to_bits());
            let w = merge_dist(&sa.blocks, &sa.values, &sb.blocks, &sb.values, block);
            prop_assert_eq!(w.to_bits(), d.to_bits());
        }

        #[test]
        fn knn_equals_brute_force(
            rows in sparse_rows(8, 7, 60),
            qi in 0usize..60,
            k in 0usize..12,
        ) {
            let dim = 56;
            let n = rows.len() / dim;
            let s = store(&rows, dim, 8);
            prop_assert_eq!(s.len(), n);
            // A stored vector and a perturbed one as queries.
            let q = rows[(qi % n) * dim..(qi % n + 1) * dim].to_vec();
            prop_assert_eq!(s.knn(&q, k), brute(&rows, dim, &q, k));
            let q2: Vec<f32> = q.iter().enumerate().map(|(i, v)| if i % 9 == 0 { v + 0.25 } else { *v }).collect();
            prop_assert_eq!(s.knn(&q2, k), brute(&rows, dim, &q2, k));
            let mut back = vec![0.0; dim];
            for t in 0..n {
                s.row_into(t, &mut back);
                let want = &rows[t * dim..(t + 1) * dim];
                // Dense equality (±0 may differ in sign, never in value).
                prop_assert!(back.iter().zip(want).all(|(a, b)| a == b));
            }
            let (o, b, v) = s.parts();
            prop_assert_eq!(SparseScan::from_parts(dim, 8, o.to_vec(), b.to_vec(), v.to_vec()).unwrap(), s.clone());
        }
    }

    #[test]
    fn bad_shapes_and_hostile_parts_are_errors() {
        assert!(SparseScan::new(64, 12).is_err());
        assert!(SparseScan::new(60, 8).is_err());
        assert!(SparseScan::new(0, 8).is_err());
        assert!(SparseScan::new(64, 0).is_err());
        let ok = |o: Vec<usize>, b: Vec<u32>, v: Vec<f32>| SparseScan::from_parts(32, 8, o, b, v);
        let one = vec![1.0f32; 8];
        assert!(ok(vec![0, 1], vec![3], one.clone()).is_ok());
        for (o, b, v) in [
            (vec![], vec![], vec![]),
            (vec![1, 1], vec![3], one.clone()),
            (vec![0, 2], vec![3], one.clone()),
            (vec![0, 1], vec![4], one.clone()),
            (vec![0, 1], vec![u32::MAX], one.clone()),
            (vec![0, 2], vec![1, 1], [one.clone(), one.clone()].concat()),
            (vec![0, 2], vec![2, 1], [one.clone(), one.clone()].concat()),
            (
                vec![0, 2, 1],
                vec![1, 2],
                [one.clone(), one.clone()].concat(),
            ),
            (vec![0, 1], vec![0], vec![1.0; 7]),
            (vec![0, 1], vec![0], vec![0.0; 8]),
            (vec![0, 1], vec![0], vec![f32::NAN; 8]),
            (vec![0, usize::MAX], vec![0], one.clone()),
        ] {
            assert!(ok(o.clone(), b.clone(), v.clone()).is_err(), "{o:?} {b:?}");
        }
        let empty = SparseScan::new(32, 8).unwrap();
        assert!(empty.is_empty() && empty.knn(&[0.0; 32], 3).is_empty());
        assert_eq!(empty.density(), 0.0);
    }
}
