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
//! # The search: a bound from the shared blocks, then the exact distance
//! Computing that distance for every reference reads all of the
//! reference's blocks. Most of them are not the query's, and
//! `‖q − r‖² = ‖q‖² + ‖r‖² − 2 q·r` needs only the blocks the two share
//! for `q·r`. So [`SparseScan::knn`] works in two passes:
//!
//! 1. **Bound.** For every reference, `S̃ = ‖q‖² + ‖r‖² − 2 q·r` in `f64`
//!    (products of `f32` values are exact in `f64`; `‖r‖²` is kept per
//!    vector), `q·r` over the shared blocks only, found through a table
//!    word → position of the query's block (an inverted file of one
//!    query). From it a lower bound `L` on the `f32` distance `s`:
//!    with `S` the exact `‖q − r‖²`, `|S̃ − S| ≤ E₆₄ = 4 γ⁶⁴_{D+4} (‖q‖² + ‖r‖²)`
//!    (`f64` sums of at most `D` terms, `2 |q_i r_i| ≤ q_i² + r_i²`, the
//!    factor 2 over the plain bound covering the rounding of the norms
//!    themselves), and the `f32` distance rounds each difference and
//!    square and adds into each partial at most `m = (b_q + b_r)·d/8`
//!    terms (`b_q`, `b_r` the blocks of the query and of the reference,
//!    `d` the block size: the merge's additions; the dense sum's others
//!    add `+0`, exactly), then reduces 3 deep, so
//!    `s ≥ S (1 − γ_{m+6}) − (2D + 16)·2⁻¹⁴⁹` (the last term for gradual
//!    underflow; an overflow to `+∞` only makes `s` larger). Hence
//!    `L = max(0, S̃ − E₆₄)(1 − γ_{m+6})(1 − 10⁻¹²) − (2D + 16)·2⁻¹⁴⁹ ≤ s`,
//!    the factor `1 − 10⁻¹²` covering the evaluation of `L` itself
//!    (`γ_n = n u/(1 − n u)`, `u = 2⁻²⁴` for `f32`, `2⁻⁵³` for `f64`;
//!    Higham, *Accuracy and Stability of Numerical Algorithms*, §3.1).
//! 2. **Exact distances in bound order.** References are taken by
//!    increasing (`L`, index); each one's exact distance (the merge above)
//!    is offered to the `k` best. Once `k` are held, the first reference
//!    whose `L` exceeds the `k`-th distance ends the search: it and every
//!    later one have `s ≥ L >` the `k`-th distance, so none can enter,
//!    not even on a tie.
//!
//! The `k` best are kept by (distance, index) whatever the order they are
//! offered in, so the result is the brute-force one. For unit VLADs of 2048
//! SIFT words with a few hundred blocks each, `γ_{m+6} ≈ 10⁻³`: only references whose distance is
//! within a few thousandths of the `k`-th one are computed exactly besides
//! the `k` best.
//!
//! # Cost
//! Pass 1 reads, per reference, its block indices and the values of the
//! blocks it shares with the query (about `ρ_q ρ_r D` values for densities
//! `ρ_q, ρ_r`, against `ρ_r D` for the exact merge and `D` for a dense
//! scan); pass 2 merges the union of blocks (`≈ (ρ_q + ρ_r) D` values) of a
//! few references.
//!
//! ```
//! use vpr::index::{FlatScan, SparseRows};
//! // Three 4-block vectors of block size 8: most blocks zero.
//! let mut rows = vec![0.0f32; 3 * 32];
//! rows[0..8].fill(0.5);
//! rows[32 + 8..32 + 16].fill(0.5);
//! rows[64..72].fill(0.4);
//! let mut s = SparseRows::new(32, 8)?;
//! rows.chunks_exact(32).for_each(|r| s.push(r));
//! let s = s.finish();
//! assert_eq!(s.stored_blocks(), 3);
//! let q = &rows[64..96];
//! assert_eq!(s.knn(q, 3), FlatScan::build(&rows, 32)?.knn(q, 3));
//! # Ok::<(), vpr::Error>(())
//! ```

use super::{neighbours, offer, Neighbor};
use crate::distance::{gamma, LANES, UNDERFLOW_SLACK};
use crate::error::{Error, Result};

/// Block-sparse vectors being collected, one dense row at a time, for a
/// [`SparseScan`] ([`SparseRows::finish`]).
#[derive(Clone, Debug, PartialEq)]
pub struct SparseRows {
    dim: usize,
    block: usize,
    /// Vector `t`'s blocks are `blocks[offsets[t]..offsets[t + 1]]`.
    offsets: Vec<usize>,
    /// Block indices, increasing within a vector.
    blocks: Vec<u32>,
    /// `blocks.len() × block` values, in the order of `blocks`.
    values: Vec<f32>,
}

impl SparseRows {
    /// No vector yet, of `dim` values cut into blocks of `block`.
    ///
    /// Fails unless `block` is a positive multiple of 8 (the distance's lanes) that divides
    /// `dim`, with fewer than 2³² blocks a vector (see the module docs for
    /// why the lanes must align).
    pub fn new(dim: usize, block: usize) -> Result<SparseRows> {
        if block == 0 || !block.is_multiple_of(LANES) || dim == 0 || !dim.is_multiple_of(block) {
            return Err(Error::invalid(format!(
                "a sparse scan needs a block size that is a positive multiple of {LANES} \
                 and divides the dimensions (got block {block}, dim {dim})"
            )));
        }
        if u32::try_from(dim / block).is_err() {
            return Err(Error::invalid(format!("{} blocks a vector", dim / block)));
        }
        Ok(SparseRows {
            dim,
            block,
            offsets: vec![0],
            blocks: Vec::new(),
            values: Vec::new(),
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

    /// `true` when no vector was pushed.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Dimensions of a vector.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The scan over the vectors, their blocks regrouped word by word.
    ///
    /// # Panics
    /// If 2³² vectors or more were pushed.
    pub fn finish(self) -> SparseScan {
        let n = u32::try_from(self.len()).expect("fewer than 2³² sparse vectors");
        let (block, words) = (self.block, self.dim / self.block);
        let mut word_offsets = vec![0usize; words + 1];
        for &w in &self.blocks {
            word_offsets[w as usize + 1] += 1;
        }
        for w in 0..words {
            word_offsets[w + 1] += word_offsets[w];
        }
        let mut next = word_offsets.clone();
        let mut word_vectors = vec![0u32; self.blocks.len()];
        let mut slots = vec![0usize; self.blocks.len()];
        let mut values = vec![0.0f32; self.values.len()];
        let mut norms = Vec::with_capacity(n as usize);
        for (t, r) in self.offsets.windows(2).enumerate() {
            let own = self.values[r[0] * block..r[1] * block].chunks_exact(block);
            for ((&w, slot), v) in self.blocks[r[0]..r[1]]
                .iter()
                .zip(&mut slots[r[0]..r[1]])
                .zip(own)
            {
                let k = next[w as usize];
                next[w as usize] += 1;
                word_vectors[k] = t as u32;
                *slot = k;
                values[k * block..(k + 1) * block].copy_from_slice(v);
            }
            norms.push(norm64(&self.values[r[0] * block..r[1] * block]));
        }
        SparseScan {
            dim: self.dim,
            block,
            offsets: self.offsets,
            blocks: self.blocks,
            slots,
            word_offsets,
            word_vectors,
            values,
            norms,
        }
    }
}

/// Block-sparse vectors of `dim` values in blocks of `block`, and an exact
/// search over them (see the module docs). Immutable.
///
/// The values are stored word by word (every vector's block of word 0, then
/// of word 1, …), so pass 1 of [`SparseScan::knn`] streams the blocks of
/// the query's words only; each vector keeps its block indices and where
/// its blocks are, for the exact distance.
#[derive(Clone, Debug, PartialEq)]
pub struct SparseScan {
    dim: usize,
    block: usize,
    /// Vector `t`'s blocks are `blocks[offsets[t]..offsets[t + 1]]`.
    offsets: Vec<usize>,
    /// Block indices, increasing within a vector.
    blocks: Vec<u32>,
    /// `slots[j]`: where block `j` (of `blocks`) is in `values`, in blocks.
    slots: Vec<usize>,
    /// Word `w`'s blocks are `word_offsets[w]..word_offsets[w + 1]` of
    /// `values`, vectors increasing.
    word_offsets: Vec<usize>,
    /// The vector of each stored block, word by word.
    word_vectors: Vec<u32>,
    /// `blocks.len() × block` values, word by word.
    values: Vec<f32>,
    /// `‖r‖²` of every vector in `f64`, blocks in order (for the bound of
    /// [`SparseScan::knn`]).
    norms: Vec<f64>,
}

/// `2⁻⁵³`, the unit roundoff of `f64`.
const U64: f64 = 1.1102230246251565e-16;

/// `γ⁶⁴_n = n u / (1 − n u)` for `f64`, or infinity when `n u ≥ 1`.
fn gamma64(n: usize) -> f64 {
    let nu = n as f64 * U64;
    if nu >= 1.0 {
        f64::INFINITY
    } else {
        nu / (1.0 - nu)
    }
}

/// Relative slack for evaluating the lower bound itself in `f64`.
const BOUND_EVALUATION_SLACK: f64 = 1e-12;

impl SparseScan {
    /// Assembles a store from its parts (as a map file holds them): the
    /// blocks of vector `t` are `blocks[offsets[t]..offsets[t + 1]]`, their
    /// values in that order.
    ///
    /// Every part is checked, so hostile data is an `Err` naming the first
    /// fault, never a panic: the shape (see [`SparseRows::new`]), offsets
    /// starting at 0, non-decreasing and ending at `blocks.len()`, fewer
    /// than 2³² vectors, block indices strictly increasing within a vector
    /// and below `dim / block`, `blocks.len() × block` values, all finite,
    /// and no stored block all zero (the form [`SparseRows::push`] gives,
    /// so a store has one form).
    pub fn from_parts(
        dim: usize,
        block: usize,
        offsets: Vec<usize>,
        blocks: Vec<u32>,
        values: Vec<f32>,
    ) -> std::result::Result<SparseScan, String> {
        let rows = SparseRows::new(dim, block).map_err(|e| e.to_string())?;
        let per_row = dim / block;
        if offsets.first() != Some(&0) || offsets.last() != Some(&blocks.len()) {
            return Err("sparse offsets do not start at 0 and end at the block count".into());
        }
        if u32::try_from(offsets.len() - 1).is_err() {
            return Err(format!("{} sparse vectors", offsets.len() - 1));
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
        Ok(SparseRows {
            offsets,
            blocks,
            values,
            ..rows
        }
        .finish())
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

    /// The offsets, block indices and values vector by vector, as
    /// [`SparseScan::from_parts`] takes them.
    pub fn parts(&self) -> (&[usize], &[u32], Vec<f32>) {
        let b = self.block;
        let values = self
            .slots
            .iter()
            .flat_map(|&k| self.values[k * b..(k + 1) * b].iter().copied())
            .collect();
        (&self.offsets, &self.blocks, values)
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        8 * (self.offsets.len() + self.slots.len() + self.word_offsets.len() + self.norms.len())
            + 4 * (self.blocks.len() + self.word_vectors.len() + self.values.len())
    }

    /// Writes vector `t` densely into `out` (`dim` values).
    ///
    /// # Panics
    /// If `t ≥ self.len()` or `out.len() != self.dim()`.
    pub fn row_into(&self, t: usize, out: &mut [f32]) {
        assert_eq!(out.len(), self.dim, "output width differs from the store's");
        out.fill(0.0);
        let b = self.block;
        let (a, e) = (self.offsets[t], self.offsets[t + 1]);
        for (&w, &k) in self.blocks[a..e].iter().zip(&self.slots[a..e]) {
            let at = w as usize * b;
            out[at..at + b].copy_from_slice(&self.values[k * b..(k + 1) * b]);
        }
    }

    /// The `k` nearest vectors to the dense `query`, as
    /// [`FlatScan::knn`](super::FlatScan::knn) gives them: nearest first,
    /// ties to the lower index, the same distances bit for bit (the two
    /// passes of the module docs).
    ///
    /// # Panics
    /// If `query.len() != self.dim()`.
    pub fn knn(&self, query: &[f32], k: usize) -> Vec<Neighbor> {
        assert_eq!(
            query.len(),
            self.dim,
            "query width differs from the store's"
        );
        if k == 0 || self.is_empty() {
            return Vec::new();
        }
        let mut q = SparseRows::new(self.dim, self.block).expect("same shape as self");
        q.push(query);
        let mut order = self.lower_bounds(&q.blocks, &q.values, norm64(&q.values));
        order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut best: Vec<(f32, usize)> = Vec::with_capacity(k + 1);
        for (bound, t) in order {
            if best.len() == k && bound > f64::from(best[k - 1].0) {
                break;
            }
            let d = self.exact(&q.blocks, &q.values, t);
            offer(&mut best, d, t, k);
        }
        neighbours(&best)
    }

    /// The exact squared distance of vector `t` to the query of blocks `qb`
    /// and values `qv` (the dense bits).
    fn exact(&self, qb: &[u32], qv: &[f32], t: usize) -> f32 {
        let (a, e) = (self.offsets[t], self.offsets[t + 1]);
        merge_dist(
            qb,
            qv,
            &self.blocks[a..e],
            &self.slots[a..e],
            &self.values,
            self.block,
        )
    }

    /// Pass 1 of [`SparseScan::knn`]: the lower bound `L` of every vector
    /// and its index, for the query's blocks `qb` (values `qv`, `‖q‖² = qn`).
    /// `q·r` is accumulated word by word over the query's words only, in
    /// increasing word order for every vector.
    fn lower_bounds(&self, qb: &[u32], qv: &[f32], qn: f64) -> Vec<(f64, usize)> {
        let b = self.block;
        let mut dots = vec![0.0f64; self.len()];
        for (&w, q) in qb.iter().zip(qv.chunks_exact(b)) {
            let (s, e) = (
                self.word_offsets[w as usize],
                self.word_offsets[w as usize + 1],
            );
            accumulate_dots(
                &mut dots,
                &self.word_vectors[s..e],
                q,
                &self.values[s * b..e * b],
            );
        }
        let d = self.dim;
        let underflow = (2 * d + 16) as f64 * UNDERFLOW_SLACK;
        let g64 = 4.0 * gamma64(d + 4);
        dots.into_iter()
            .zip(&self.norms)
            .enumerate()
            .map(|(t, (dot, &rn))| {
                // Each partial of the merge adds one term per 8 values of
                // the union of blocks: at most this many.
                let terms = (qb.len() + self.offsets[t + 1] - self.offsets[t]) * b / LANES;
                let shrink = (1.0 - gamma(terms + 6)) * (1.0 - BOUND_EVALUATION_SLACK);
                let approx = (qn + rn) - 2.0 * dot;
                ((approx - g64 * (qn + rn)).max(0.0) * shrink - underflow, t)
            })
            .collect()
    }
}

/// `‖x‖²` in `f64` (each square exact), in order.
fn norm64(x: &[f32]) -> f64 {
    x.iter().map(|&v| f64::from(v) * f64::from(v)).sum()
}

/// `dots[vectors[i]] += q·r_i` in `f64`, `r_i` the `i`-th block of
/// `values` (one word's blocks). Compiled for the widest vector unit
/// available.
fn accumulate_dots(dots: &mut [f64], vectors: &[u32], q: &[f32], values: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    if crate::image::simd::avx2() {
        // SAFETY: `avx2()` checked that the CPU supports AVX2.
        return unsafe { accumulate_dots_avx2(dots, vectors, q, values) };
    }
    accumulate_dots_portable(dots, vectors, q, values)
}

/// [`accumulate_dots_portable`] compiled for AVX2 (no FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn accumulate_dots_avx2(dots: &mut [f64], vectors: &[u32], q: &[f32], values: &[f32]) {
    accumulate_dots_portable(dots, vectors, q, values)
}

#[inline(always)]
fn accumulate_dots_portable(dots: &mut [f64], vectors: &[u32], q: &[f32], values: &[f32]) {
    for (&t, r) in vectors.iter().zip(values.chunks_exact(q.len())) {
        let mut acc = [0.0f64; 4];
        for (cq, cr) in q.chunks_exact(4).zip(r.chunks_exact(4)) {
            for l in 0..4 {
                acc[l] += f64::from(cq[l]) * f64::from(cr[l]);
            }
        }
        dots[t as usize] += (acc[0] + acc[1]) + (acc[2] + acc[3]);
    }
}

/// The squared distance of two block-sparse vectors, in the dense order
/// (see the module docs): the query's blocks `qb` with values `qv`
/// contiguous, the reference's blocks `rb` at blocks `rs` of `values`.
/// Compiled for the widest vector unit available.
fn merge_dist(
    qb: &[u32],
    qv: &[f32],
    rb: &[u32],
    rs: &[usize],
    values: &[f32],
    block: usize,
) -> f32 {
    #[cfg(target_arch = "x86_64")]
    if crate::image::simd::avx2() {
        // SAFETY: `avx2()` checked that the CPU supports AVX2.
        return unsafe { merge_dist_avx2(qb, qv, rb, rs, values, block) };
    }
    merge_dist_portable(qb, qv, rb, rs, values, block)
}

/// [`merge_dist_portable`] compiled for AVX2 (still no FMA): the same
/// operations in the same order, so the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn merge_dist_avx2(
    qb: &[u32],
    qv: &[f32],
    rb: &[u32],
    rs: &[usize],
    values: &[f32],
    block: usize,
) -> f32 {
    merge_dist_portable(qb, qv, rb, rs, values, block)
}

#[inline(always)]
fn merge_dist_portable(
    qb: &[u32],
    qv: &[f32],
    rb: &[u32],
    rs: &[usize],
    values: &[f32],
    block: usize,
) -> f32 {
    let r = |j: usize| &values[rs[j] * block..(rs[j] + 1) * block];
    let mut acc = [0.0f32; LANES];
    let (mut i, mut j) = (0, 0);
    while i < qb.len() && j < rb.len() {
        if qb[i] < rb[j] {
            add_squares(&mut acc, &qv[i * block..(i + 1) * block]);
            i += 1;
        } else if rb[j] < qb[i] {
            add_squares(&mut acc, r(j));
            j += 1;
        } else {
            add_differences(&mut acc, &qv[i * block..(i + 1) * block], r(j));
            i += 1;
            j += 1;
        }
    }
    add_squares(&mut acc, &qv[i * block..]);
    for j in j..rb.len() {
        add_squares(&mut acc, r(j));
    }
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
        let mut s = SparseRows::new(dim, block).unwrap();
        rows.chunks_exact(dim).for_each(|r| s.push(r));
        s.finish()
    }

    /// The dense bits of the merge, both vectors pushed as rows.
    fn merged(a: &[f32], b: &[f32], block: usize, wide: bool) -> f32 {
        let mut q = SparseRows::new(a.len(), block).unwrap();
        q.push(a);
        let r = store(b, b.len(), block);
        let (qb, qv) = (&q.blocks, &q.values);
        let (rb, rs) = (&r.blocks[..], &r.slots[..]);
        if wide {
            merge_dist(qb, qv, rb, rs, &r.values, block)
        } else {
            merge_dist_portable(qb, qv, rb, rs, &r.values, block)
        }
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
            let d = merged(&a, &b, block, false);
            prop_assert_eq!(d.to_bits(), sq_dist(&a, &b).to_bits());
            prop_assert_eq!(merged(&a, &b, block, true).to_bits(), d.to_bits());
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
            prop_assert_eq!(SparseScan::from_parts(dim, 8, o.to_vec(), b.to_vec(), v).unwrap(), s.clone());
        }
    }

    proptest! {
        #[test]
        fn knn_equals_brute_force_on_near_ties(
            base in proptest::collection::vec(-1f32..1f32, 64),
            nudges in proptest::collection::vec((0usize..64, -3i32..=3), 40),
            drop in proptest::collection::vec(0usize..8, 40),
            k in 1usize..8,
        ) {
            // Forty unit-norm copies of one vector, each with a block
            // dropped and one value nudged by a few ulps: distances to the
            // query within rounding of one another, the bound's worst case.
            let mut rows = Vec::new();
            for (&(i, ulps), &b) in nudges.iter().zip(&drop) {
                let mut r = base.clone();
                r[i] = f32::from_bits((r[i].to_bits() as i32 + ulps) as u32);
                r[b * 8..b * 8 + 8].fill(0.0);
                let n = r.iter().map(|v| v * v).sum::<f32>().sqrt().max(1e-6);
                rows.extend(r.iter().map(|v| v / n));
            }
            let s = store(&rows, 64, 8);
            for q in [&base[..], &rows[..64]] {
                prop_assert_eq!(s.knn(q, k), brute(&rows, 64, q, k));
            }
        }
    }

    #[test]
    fn bad_shapes_and_hostile_parts_are_errors() {
        assert!(SparseRows::new(64, 12).is_err());
        assert!(SparseRows::new(60, 8).is_err());
        assert!(SparseRows::new(0, 8).is_err());
        assert!(SparseRows::new(64, 0).is_err());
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
        let empty = SparseRows::new(32, 8).unwrap().finish();
        assert!(empty.is_empty() && empty.knn(&[0.0; 32], 3).is_empty());
        assert_eq!(empty.density(), 0.0);
    }
}
