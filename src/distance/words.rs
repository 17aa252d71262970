//! Exact nearest-word assignment by a blocked kernel, optionally pruned by
//! a projection.
//!
//! [`Words::assign`] gives, for every row of a descriptor matrix, exactly
//! what [`nearest`](super::nearest) gives — the index of the word with the
//! smallest [`sq_dist`] (ties to the lowest index) and that `sq_dist` —
//! but computes most of it as a small matrix product, several times faster.
//!
//! # Algorithm
//! For a descriptor `x` and words `c_j`, `‖x − c_j‖² = ‖x‖² − 2 x·c_j + ‖c_j‖²`,
//! and `‖x‖²` is the same for every word, so the nearest word minimises
//! `e_j = ‖c_j‖² − 2 x·c_j`.
//!
//! 1. **Pack** (once per set of words): the words are cut into panels of
//!    [`PANEL`] words, each stored transposed (dimension-major, `PANEL`
//!    values per dimension), and `‖c_j‖²` is summed in `f32` in dimension
//!    order.
//! 2. **Dot products**: a block of [`BLOCK`] descriptor rows is packed
//!    transposed, a tile of rows at a time; for a tile and a panel, every
//!    `x·c_j` is summed in `f32`, one product per dimension, in dimension
//!    order; the words of a panel are the vector lanes and each row of the
//!    tile has its own accumulators. No fused multiply-add. Every
//!    `e_j = ‖c_j‖² − 2 x·c_j` is rounded once. Words that only pad the
//!    last panel have `‖c_j‖² = +∞`, so `e_j = +∞` for a finite row.
//! 3. **Candidates**: with `m = min_j e_j` (a vector minimum), every word
//!    with `e_j ≤ m + S(x)` is a candidate (`S` below), found a panel at
//!    a time by one vector comparison with the `f32` just below
//!    `m + S(x)` (the bound is computed in `f64`; for an `f32` `v`,
//!    `v ≤ ⌊t⌋_f32` exactly when `v ≤ t`).
//! 4. **Exact re-check**: each candidate's [`sq_dist`] is computed, in
//!    increasing word order; the smallest wins, the first on a tie.
//!
//! # Why it is exact
//! Write `t_j` for the exact `‖x − c_j‖²`, `s_j` for its [`sq_dist`] and
//! `e_j` for step 2's value; `X = ‖x‖²`, `C = max_j ‖c_j‖²`, `u = 2⁻²⁴`,
//! `γ_n = n u / (1 − n u)` (Higham, *Accuracy and Stability of Numerical
//! Algorithms*, §3.1), `D` the dimension. A sum of `n` rounded terms is off
//! by at most `γ_n` times the sum of their magnitudes, and
//! `2 Σ |x_d c_d| ≤ X + ‖c‖²`, so
//!
//! - `|e_j − (t_j − X)| ≤ E_a = γ_{D+1} (X + 2C)` (the dot product, the
//!   norm and the final subtraction);
//! - `|s_j − t_j| ≤ E_s = γ_{D+6} · 2 (X + C)` ([`sq_dist`] rounds each
//!   difference and square, then sums at most `D/8 + 3` deep).
//!
//! Let `j*` be the naive winner (`s_{j*} ≤ s_j` for all `j`) and `j₀` the
//! word of `m`. Then `e_{j*} ≤ t_{j*} − X + E_a ≤ s_{j*} + E_s − X + E_a ≤
//! s_{j₀} + E_s − X + E_a ≤ t_{j₀} + 2E_s − X + E_a ≤ m + 2E_s + 2E_a`.
//! So `S = 16 γ_{D+6} (X + C)` (twice `2E_a + 2E_s ≤ 8 γ_{D+6} (X + C)`,
//! the factor 2 covering the `f64` evaluation of `X` — eight partial
//! sums — and of `S`), plus
//! [`UNDERFLOW_SLACK`] per operation for gradual underflow, keeps `j*`
//! among the candidates; step 4 then picks it, because no candidate has a
//! smaller `s` and none of equal `s` has a lower index. Rows for which the
//! bound cannot hold — a non-finite value in the row or in a word (then
//! `X` or `C` is not finite), or `2 (X + C)` within a factor 2 of
//! `f32::MAX`, where a sum could overflow — are assigned by the naive scan
//! instead; for every other row each `e_j` of a word is finite. For SIFT descriptors (`X ≈ 2.6·10⁵`, `D = 128`) `S` is
//! about 33, far below typical gaps between the nearest two words, so
//! almost every row has a single candidate.
//!
//! # Pruned search
//! Step 2 costs `k · D` multiply-adds a row, which for SIFT (2048 words ×
//! 128) no longer fits a 512 KB L2 and dominated its query time on an
//! AVX2-only host. [`Words::with_basis`] adds a `p × D` matrix `V` (the
//! vocabulary passes its `p` leading principal axes, `vocab`), and the
//! search runs on `p + 1` coordinates: the `p` projections and one more
//! for what lies off the axes. With `P` the orthogonal projector onto
//! `V`'s row space and `μ` the words' mean (any fixed vector would do),
//! `‖x − c‖² = ‖P(x − c)‖² + ‖(I − P)(x − c)‖²`, and by the triangle
//! inequality `‖(I − P)(x − c)‖ ≥ |a − b|` with `a = ‖(I − P)(x − μ)‖`
//! and `b = ‖(I − P)(c − μ)‖`: a descriptor far from the words' mean off
//! the axes cannot be near a word that is close to it there.
//!
//! - **P0.** For every word once and for every row, the off-axes
//!   coordinate: `b_j` (resp. `a`) scaled by `√(1 + δ)` (below), computed
//!   from [`sq_dist`]`(c_j, μ)` and `‖ẑ_j − Vμ‖` as an `f32` `β_j`
//!   (resp. `α`) with a rigorous bound `h_β ≥ max_j |β_j − √(1+δ) b_j|`
//!   (resp. `h_α`): `‖P z‖²` lies between `‖V z‖² / (1 + δ)` and
//!   `‖V z‖² / (1 − δ')` (Gershgorin's bounds on `V V^T`'s eigenvalues,
//!   `σ_min(V)² ≥ 1 − δ' > 0`), so `‖(I − P) z‖² = ‖z‖² − ‖P z‖²` lies in
//!   an interval computed in `f64`, widened for every rounding; `α` and
//!   `β_j` are its midpoint's `f32`. When Gershgorin cannot show
//!   `1 − δ' > 0`, every `α` and `β_j` is 0 with no error.
//! - **P1.** Project the row, `ŷ = V x`, and every word once, `ẑ_j = V c_j`
//!   (each value summed in `f32` in dimension order, eight axes at a time
//!   in one vector), and run steps 2 and 3's minimum on the `(p + 1)`-
//!   dimension `ŷ' = (ŷ, α)` and `ẑ'_j = (ẑ_j, β_j)`: `e'_j = ‖ẑ'_j‖² −
//!   2 ŷ'·ẑ'_j` and its first minimum `j₀`, at `(p + 1) / D` of the cost.
//! - **P2.** Compute `s_{j₀}` = [`sq_dist`]`(x, c_{j₀})`; it is the best so
//!   far, `s_b`.
//! - **P3.** Scan the words in increasing order; skip every `j` whose `e'_j`
//!   exceeds the threshold `θ(s_b)` below, compute `s_j` for the others,
//!   and take it as the best when `s_j < s_b`, or `s_j = s_b` and `j` is
//!   lower (then `θ` is recomputed).
//!
//! A skipped word has `s_j > s_b`, so it is neither the naive winner nor
//! tied with it, and P3 returns [`nearest`](super::nearest)'s answer
//! exactly. Why: with `δ` such that `σ_max(V)² ≤ 1 + δ` (Gershgorin's bound
//! on `V Vᵀ`, computed in `f64` and rounded up), `‖V(x − c_j)‖² ≤ (1 + δ)
//! ‖P(x − c_j)‖²`, so `(1 + δ) t_j ≥ ‖V(x − c_j)‖² + (1 + δ)(a − b_j)² =
//! ‖u_j‖²` for `u_j = (V(x − c_j), √(1+δ)(a − b_j))`, for any `V`. The
//! computed projections are off by at most `‖ŷ − Vx‖ ≤ γ_{D+4} ‖V‖_F ‖x‖`
//! and `‖ẑ_j − V c_j‖ ≤ γ_{D+4} ‖V‖_F √C` (sum `ε`, doubled with underflow
//! slack), and `|(α − β_j) − √(1+δ)(a − b_j)| ≤ h_α + h_β`, so
//! `‖(ŷ' − ẑ'_j) − u_j‖ ≤ ε' = ε + h_α + h_β`; and `e'_j` is off by at most
//! `E_w = γ_{p+2} (Y + 2Z)` (doubled, as `E_a` above, with `Y = ‖ŷ'‖²`,
//! `Z = max_j ‖ẑ'_j‖²`) from `‖ŷ' − ẑ'_j‖² − Y`. [`sq_dist`] sums
//! non-negative terms, so `s_j ≥ t_j (1 − γ_{D+6}) − D · 2⁻¹⁴⁹`. Let
//! `t = (s_b + D · 2⁻¹⁴⁹) / (1 − γ_{D+6})`, `r = √(t (1 + δ))` and
//! `θ = (r + ε')² + E_w − Y`, inflated by `10⁻¹²` of its terms for the
//! `f64` evaluation. Then `e'_j > θ` gives `‖ŷ' − ẑ'_j‖ > r + ε'`, so
//! `‖u_j‖ > r`, so `t_j > t`, so `s_j > s_b`. The bound holds for any
//! finite `V`; the principal axes only make it tight. Rows or words outside
//! the range of step 3's bound fall back to the naive scan, as there.
//!
//! On BRISK's 64 bytes against 1024 words (frames of the default dataset,
//! 24 axes), the off-axes coordinate cut the exact checks from 19–33 words
//! a row to 5–7, and the vocabulary now takes fewer axes (`vocab`: 20 for
//! BRISK, 24 for SIFT's 128 dimensions and 2048 words, whose projected
//! words, `2048 × 25 × 4` bytes, 200 KB, fit a 512 KB L2 where the full
//! ones, 1 MB, did not). With the AVX2 projection below, BRISK's VLAD went
//! from 38.8 M to 31.0 M x86 instructions a frame (callgrind,
//! `examples/vlad_share`, 15° frames 000–002).
//!
//! # Determinism and speed
//! Every `e_j` is one sequence of IEEE operations fixed by the source,
//! whatever the tile shape and vector width. The whole assignment (packing,
//! dot products, minimum, candidate scan) is compiled three times and
//! chosen at run time by [`crate::image::simd`] (`VPR_FORCE_SCALAR=1` and
//! `VPR_FORCE_AVX2=1` select the narrower builds): the portable and AVX2
//! builds run tiles of 4 rows × 16 words (eight AVX2 registers of
//! accumulators), the portable one from a portable body, the AVX2 one
//! written with intrinsics; the AVX-512 build runs tiles of 8 rows × 32
//! words (sixteen registers), also with intrinsics. The AVX2 and AVX-512
//! builds also check candidates with an AVX2 [`sq_dist`] (its eight
//! partial sums in one register). The intrinsics are needed: passed to the
//! shared body as a function, the portable tile was compiled apart from
//! the AVX2 build, for SSE2 with its accumulators in memory, and the
//! compiler split `sq_dist`'s partial sums over SSE and scalar registers;
//! together with a scalar search for the first minimum and an SSE2
//! projection, that was 60 % of BRISK's VLAD time on an AVX2 host. On
//! aarch64 the portable build runs NEON kernels for the same three steps
//! (`assign_neon`, unless `VPR_FORCE_SCALAR=1`): the 4 × 16 tile with
//! sixteen accumulators of four words and the four rows' values of a
//! dimension in one register, multiplied by lane; the masks a comparison
//! per four words, narrowed to bytes; [`sq_dist`]'s partial sums in two
//! registers; and the projection, up to 32 axes a pass. Every axis of the
//! projection `ŷ` is summed in dimension order in every build (eight axes
//! per vector on x86_64). All builds perform the same operations, so they give the same
//! bits, and the result of [`Words::assign`] is
//! [`nearest`](super::nearest)'s in any case.
//!
//! Measured on the shared 2-core Xeon (AVX-512, load 5–7): against the
//! previous kernel (4 × 16 tiles on every build, a scalar epilogue,
//! minimum and candidate scan), the assignment of 4,254 SIFT descriptors
//! to 2048 words takes 0.57× the time and a VLAD of 500 ORB descriptors
//! (256 words) 0.5×. The old AVX-512 tile was bound by the latency of its
//! four accumulator chains; 6 × 32 tiles and blocks of 24 or 32 rows
//! measured the same as 8 × 32 and 16.

use super::{dot64, nearest, sq_dist};
use crate::image::simd::Build;

/// Words per panel: the vector lanes of the widest kernel (two AVX-512
/// registers, four AVX2 ones).
pub(crate) const PANEL: usize = 32;
/// Descriptor rows whose `e` values are kept at once (`BLOCK × k` floats);
/// a multiple of every build's tile height.
const BLOCK: usize = 16;
/// Absolute slack per rounded operation for gradual underflow: half the
/// spacing of subnormal `f32`, `2⁻¹⁵⁰`, rounded up to `2⁻¹⁴⁹`.
pub(crate) const UNDERFLOW_SLACK: f64 = 1.401298464324817e-45;
/// `2⁻²⁴`, the unit roundoff of `f32`.
const U: f64 = 5.960464477539063e-8;

/// `γ_n = n u / (1 − n u)`, or infinity when `n u ≥ 1`.
pub(crate) fn gamma(n: usize) -> f64 {
    let nu = n as f64 * U;
    if nu >= 1.0 {
        f64::INFINITY
    } else {
        nu / (1.0 - nu)
    }
}

/// A set of `k` words of `dim` dimensions packed for [`Words::assign`].
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Words {
    dim: usize,
    /// `k × dim`, row-major: the words as given.
    centroids: Vec<f32>,
    /// `⌈k / PANEL⌉` panels of `dim × PANEL`; missing words are zeros.
    panels: Vec<f32>,
    /// `‖c_j‖²` in `f32`, dimension order; `PANEL`-padded with `+∞`, so
    /// that a missing word's `e` is `+∞` for every finite row.
    norms: Vec<f32>,
    /// `max_j ‖c_j‖²` in `f64`, or `+∞` when a word has a non-finite value.
    max_norm: f64,
    /// The projection that prunes the search ([`Words::with_basis`]).
    projection: Option<Box<Projection>>,
}

/// The words projected on `p` axes, for the pruned search of the module
/// docs: `ẑ_j = V c_j` and the off-axes coordinate `β_j`, packed as words
/// of `p + 1` dimensions.
#[derive(Clone, Debug, PartialEq)]
struct Projection {
    /// `Vᵀ`, `dim × lanes` row-major: `V`'s `p` rows as columns, padded
    /// with zero columns to `lanes`, a multiple of [`PROJECT_LANES`].
    transposed: Vec<f32>,
    /// The `(ẑ_j, β_j)`, packed for the dot-product kernel.
    words: Words,
    /// `1 + δ ≥ σ_max(V)²` (Gershgorin on `V Vᵀ`, rounded up).
    spread: f64,
    /// `≥ ‖V‖_F`.
    frobenius: f64,
    /// The off-axes coordinate's data, or `None` when Gershgorin cannot
    /// show `V Vᵀ` positive definite (then every `α`, `β_j` is 0).
    off_axes: Option<OffAxes>,
}

/// What the off-axes coordinate of a row needs (P0 of the module docs).
#[derive(Clone, Debug, PartialEq)]
struct OffAxes {
    /// `μ`, the words' mean rounded to `f32`.
    mean: Vec<f32>,
    /// `‖μ‖` in `f64`.
    mean_norm: f64,
    /// `V μ` in `f64`.
    projected_mean: Vec<f64>,
    /// `≥` the error of `projected_mean`, as a vector.
    projected_mean_error: f64,
    /// `0 < 1 − δ' ≤ σ_min(V)²` (Gershgorin on `V Vᵀ`, rounded down).
    floor: f64,
    /// `h_β ≥ max_j |β_j − b_j|`.
    word_error: f64,
}

impl Words {
    /// Packs the row-major `centroids` of `dim` columns (`dim ≥ 1`).
    pub(crate) fn new(centroids: Vec<f32>, dim: usize) -> Words {
        debug_assert!(dim > 0 && centroids.len().is_multiple_of(dim));
        let (panels, norms, mut max_norm) = pack_panels(&centroids, dim, PANEL, f32::INFINITY);
        if !centroids.iter().all(|v| v.is_finite()) {
            max_norm = f64::INFINITY;
        }
        Words {
            dim,
            centroids,
            panels,
            norms,
            max_norm,
            projection: None,
        }
    }

    /// These words with the pruned search of the module docs, by the
    /// `p × dim` row-major `basis` (any finite matrix keeps the search
    /// exact; principal axes of the words make it fast). A basis that is
    /// empty, ragged or not finite leaves the plain search.
    pub(crate) fn with_basis(mut self, basis: Vec<f32>) -> Words {
        let dim = self.dim;
        let p = basis.len() / dim;
        if p == 0 || !basis.len().is_multiple_of(dim) || !basis.iter().all(|v| v.is_finite()) {
            self.projection = None;
            return self;
        }
        let lanes = p.next_multiple_of(PROJECT_LANES);
        let mut transposed = vec![0.0f32; dim * lanes];
        for (a, row) in basis.chunks_exact(dim).enumerate() {
            for (d, &v) in row.iter().enumerate() {
                transposed[d * lanes + a] = v;
            }
        }
        let mut projected = Vec::with_capacity(self.len() * p);
        project_rows(&transposed, p, &self.centroids, &mut projected);
        let rows: Vec<&[f32]> = basis.chunks_exact(dim).collect();
        // Gershgorin: every eigenvalue of `G = V Vᵀ` lies within
        // Σ_{l≠i} |G_il| of some G_ii. The products of `f32` are exact in
        // `f64`; each sum's rounding is below 10⁻¹⁴ of the largest
        // Σ_l |G_il| for the sizes used, which the 10⁻⁹ covers.
        let gram: Vec<Vec<f64>> = rows
            .iter()
            .map(|a| rows.iter().map(|b| dot64(a, b)).collect())
            .collect();
        let spread = gram
            .iter()
            .map(|g| g.iter().map(|v| v.abs()).sum::<f64>())
            .fold(0.0f64, f64::max)
            * (1.0 + 1e-9);
        let floor = gram
            .iter()
            .enumerate()
            .map(|(i, g)| 2.0 * g[i] - g.iter().map(|v| v.abs()).sum::<f64>())
            .fold(f64::INFINITY, f64::min)
            - 1e-9 * spread;
        let frobenius = rows.iter().map(|a| dot64(a, a)).sum::<f64>().sqrt() * (1.0 + 1e-9);
        let off_axes = (floor > 0.0 && self.max_norm.is_finite())
            .then(|| OffAxes::new(&self.centroids, &projected, &rows, floor, spread, frobenius));
        let mut words = Vec::with_capacity(self.len() * (p + 1));
        for (j, z) in projected.chunks_exact(p).enumerate() {
            words.extend_from_slice(z);
            words.push(off_axes.as_ref().map_or(0.0, |(_, betas)| betas[j]));
        }
        self.projection = Some(Box::new(Projection {
            transposed,
            words: Words::new(words, p + 1),
            spread,
            frobenius,
            off_axes: off_axes.map(|(o, _)| o),
        }));
        self
    }

    /// Number of words.
    pub(crate) fn len(&self) -> usize {
        self.centroids.len() / self.dim
    }

    /// Dimensions of a word.
    pub(crate) fn dim(&self) -> usize {
        self.dim
    }

    /// The words, row-major.
    pub(crate) fn centroids(&self) -> &[f32] {
        &self.centroids
    }

    /// The nearest word to every row of `x` and its [`sq_dist`], exactly as
    /// [`nearest`] gives them (see the module docs).
    ///
    /// # Panics
    /// If `x` does not hold `labels.len()` rows of `dim` values, or
    /// `dists.len() != labels.len()`.
    pub(crate) fn assign(&self, x: &[f32], labels: &mut [usize], dists: &mut [f32]) {
        assert!(x.len() == labels.len() * self.dim && dists.len() == labels.len());
        assign_build(Build::pick(), self, x, labels, dists);
    }

    /// Step 3's bound `S(x)` for a row of squared norm about `xx`.
    fn slack(&self, xx: f64) -> f64 {
        16.0 * gamma(self.dim + 6) * (xx + self.max_norm)
            + (4 * self.dim + 16) as f64 * UNDERFLOW_SLACK
    }
}

/// The words cut into panels of `panel` words, each stored dimension-major
/// (`panel` values per dimension, missing words zeros); `‖c_j‖²` summed in
/// `f32` in dimension order, padded with `pad_norm`; and `max_j ‖c_j‖²` in
/// `f64` (exact squares, rounded sum). Step 1 of the module docs, shared
/// with the k-means score kernels.
pub(crate) fn pack_panels(
    centroids: &[f32],
    dim: usize,
    panel: usize,
    pad_norm: f32,
) -> (Vec<f32>, Vec<f32>, f64) {
    let panels_n = (centroids.len() / dim).div_ceil(panel);
    let mut panels = vec![0.0f32; panels_n * dim * panel];
    let mut norms = vec![pad_norm; panels_n * panel];
    let mut max_norm = 0.0f64;
    for (j, c) in centroids.chunks_exact(dim).enumerate() {
        let (p, l) = (j / panel, j % panel);
        for (d, &v) in c.iter().enumerate() {
            panels[(p * dim + d) * panel + l] = v;
        }
        norms[j] = c.iter().fold(0.0f32, |s, &v| s + v * v);
        let exact: f64 = c.iter().map(|&v| f64::from(v) * f64::from(v)).sum();
        max_norm = max_norm.max(exact);
    }
    (panels, norms, max_norm)
}

impl OffAxes {
    /// The data for the words `centroids`, their computed projections
    /// `projected` on the axes `rows` (whose Gershgorin bounds are `floor`
    /// and `spread`, `frobenius ≥ ‖V‖_F`), and every word's `β_j`.
    fn new(
        centroids: &[f32],
        projected: &[f32],
        rows: &[&[f32]],
        floor: f64,
        spread: f64,
        frobenius: f64,
    ) -> (OffAxes, Vec<f32>) {
        let dim = rows[0].len();
        let k = centroids.len() / dim;
        let mut sum = vec![0.0f64; dim];
        for c in centroids.chunks_exact(dim) {
            sum.iter_mut().zip(c).for_each(|(s, &v)| *s += f64::from(v));
        }
        let mean: Vec<f32> = sum.iter().map(|&s| (s / k as f64) as f32).collect();
        let projected_mean = rows.iter().map(|v| dot64(v, &mean)).collect();
        let mean_norm = dot64(&mean, &mean).sqrt();
        let mut data = OffAxes {
            projected_mean_error: f64_slack(dim) * frobenius * mean_norm,
            mean,
            mean_norm,
            projected_mean,
            floor,
            word_error: 0.0,
        };
        let p = rows.len();
        let mut betas = Vec::with_capacity(k);
        for (c, z) in centroids.chunks_exact(dim).zip(projected.chunks_exact(p)) {
            let (beta, h) = data.coordinate(c, z, spread, frobenius, sq_dist);
            betas.push(beta);
            data.word_error = data.word_error.max(h);
        }
        (data, betas)
    }

    /// The off-axes coordinate of a row or word `x` and a bound on its
    /// error, from `x`'s computed projection `y` (P0 of the module docs),
    /// with `dist` this build's [`sq_dist`].
    #[inline(always)]
    fn coordinate(
        &self,
        x: &[f32],
        y: &[f32],
        spread: f64,
        frobenius: f64,
        dist: impl Fn(&[f32], &[f32]) -> f32,
    ) -> (f32, f64) {
        let dim = x.len();
        let rel = f64_slack(dim);
        // `sq_dist` is within `γ_{D+6}` of `‖x − μ‖²` (relative), plus
        // underflow, in both directions (module docs).
        let s = f64::from(dist(x, &self.mean));
        let (g, under) = (gamma(dim + 6), dim as f64 * UNDERFLOW_SLACK);
        let (zz_lo, zz_hi) = ((s - under) / (1.0 + g), (s + under) / (1.0 - g));
        let mut vv = 0.0f64;
        for (&y, &m) in y.iter().zip(&self.projected_mean) {
            let d = f64::from(y) - m;
            vv += d * d;
        }
        let nv = vv.sqrt();
        // `‖ŷ − V x‖ ≤ γ_{D+4} ‖V‖_F ‖x‖`, doubled as in P3, with
        // `‖x‖ ≤ ‖x − μ‖ + ‖μ‖`.
        let norm = zz_hi.max(0.0).sqrt() + self.mean_norm;
        let err = 2.0 * gamma(dim + 4) * frobenius * norm * (1.0 + rel)
            + (y.len() * dim) as f64 * UNDERFLOW_SLACK
            + self.projected_mean_error
            + rel * nv;
        let (v_lo, v_hi) = ((nv - err).max(0.0), nv + err);
        // `‖P z‖²` lies between `‖V z‖² / spread` and `‖V z‖² / floor`,
        // so `‖(I − P) z‖² = ‖z‖² − ‖P z‖²` between these two.
        let lo = zz_lo * (1.0 - rel) - v_hi * v_hi / self.floor * (1.0 + rel);
        let hi = zz_hi * (1.0 + rel) - v_lo * v_lo / spread * (1.0 - rel);
        let scale = spread.sqrt();
        let a_lo = lo.max(0.0).sqrt() * scale * (1.0 - rel);
        let a_hi = hi.max(0.0).sqrt() * scale * (1.0 + rel);
        let a = (0.5 * (a_lo + a_hi)) as f32;
        let h = (a_hi - f64::from(a)).max(f64::from(a) - a_lo) * (1.0 + rel);
        (a, h)
    }
}

/// A relative bound on the rounding of the few `f64` operations of
/// [`OffAxes::coordinate`] and of `dim`-term `f64` sums: `4 (dim + 8) ·
/// 2⁻⁵²`, several times `γ_dim` in `f64`.
fn f64_slack(dim: usize) -> f64 {
    4.0 * (dim + 8) as f64 * f64::EPSILON
}

/// The off-axes coordinates `α` of the rows `x` (`dim` values a row, P0),
/// whose computed projections are `y` (`p` values a row), appended to
/// them: the rows of `p + 1` values the projected kernel runs on, and each
/// `α`'s bound `h_α`.
#[inline(always)]
fn with_off_axes(
    pr: &Projection,
    dim: usize,
    x: &[f32],
    y: &[f32],
    dist: impl Fn(&[f32], &[f32]) -> f32,
) -> (Vec<f32>, Vec<f64>) {
    let p = pr.words.dim - 1;
    let n = x.len() / dim;
    let mut out = vec![0.0f32; n * (p + 1)];
    let mut errors = vec![0.0f64; n];
    for (((o, e), row), z) in out
        .chunks_exact_mut(p + 1)
        .zip(errors.iter_mut())
        .zip(x.chunks_exact(dim))
        .zip(y.chunks_exact(p))
    {
        o[..p].copy_from_slice(z);
        if let Some(off) = &pr.off_axes {
            (o[p], *e) = off.coordinate(row, z, pr.spread, pr.frobenius, &dist);
        }
    }
    (out, errors)
}

/// [`with_off_axes`] compiled for AVX2 (still no FMA), with
/// [`sq_dist_avx2`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn with_off_axes_avx2(pr: &Projection, dim: usize, x: &[f32], y: &[f32]) -> (Vec<f32>, Vec<f64>) {
    with_off_axes(pr, dim, x, y, |a, b| sq_dist_avx2(a, b))
}

/// [`Words::assign`] by `build`, which this CPU must run ([`Build::pick`],
/// or a test's check).
fn assign_build(build: Build, words: &Words, x: &[f32], labels: &mut [usize], dists: &mut [f32]) {
    match &words.projection {
        None => run(build, words, x, labels, dists, &Plain { words, x }),
        Some(projection) => {
            let (y, errors) = project_build(build, projection, x);
            let finish = Pruned {
                words,
                projection,
                x,
                y: &y,
                errors: &errors,
            };
            run(build, &projection.words, &y, labels, dists, &finish)
        }
    }
}

/// Steps 2–4 by `build` for the rows `x` of `words.dim` values, each row
/// finished by `finish`.
fn run<F: Finish>(
    build: Build,
    words: &Words,
    x: &[f32],
    labels: &mut [usize],
    dists: &mut [f32],
    finish: &F,
) {
    match build {
        #[cfg(target_arch = "aarch64")]
        Build::Portable if crate::image::simd::neon() => {
            assign_neon(words, x, labels, dists, finish)
        }
        Build::Portable => {
            let dist = |a: &[f32], b: &[f32]| sq_dist(a, b);
            let ops = Ops { dist, le: le_mask };
            assign_body::<4, 1, _, _, _, _>(words, x, labels, dists, tile_e::<4, 1>, &ops, finish)
        }
        // SAFETY: `Build::pick` checked that the CPU has the feature.
        #[cfg(target_arch = "x86_64")]
        Build::Avx2 => unsafe { assign_avx2(words, x, labels, dists, finish) },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        Build::Avx512 => unsafe { assign_avx512(words, x, labels, dists, finish) },
    }
}

/// [`assign_body`] compiled for AVX2 (still no FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn assign_avx2<F: Finish>(
    words: &Words,
    x: &[f32],
    labels: &mut [usize],
    dists: &mut [f32],
    finish: &F,
) {
    let tiles = |t: &[f32], p: &[f32], h, n: &[f32], e: &mut [f32], at, kp| {
        tile_e_avx2::<4>(t, p, h, n, e, at, kp)
    };
    let ops = Ops {
        dist: |a: &[f32], b: &[f32]| sq_dist_avx2(a, b),
        le: |c: &[f32; PANEL], t| le_mask_avx2(c, t),
    };
    assign_body::<4, 1, _, _, _, _>(words, x, labels, dists, tiles, &ops, finish)
}

/// [`tile_e`] for 16 words, written with AVX2 intrinsics: passed as a
/// function, the portable body was compiled apart from the AVX2 build,
/// for SSE2, with its accumulators in memory (a third of BRISK's VLAD
/// time), and inlined, its `e` values were still written one at a time
/// (a fifth of the assignment). The same multiplications and additions in
/// the same order (no FMA), and the same `‖c‖² − 2 x·c` a vector at a time,
/// so the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn tile_e_avx2<const R: usize>(
    tile: &[f32],
    panel: &[f32],
    h: usize,
    norms: &[f32],
    e: &mut [f32],
    at: usize,
    kp: usize,
) {
    use std::arch::x86_64::{_mm256_add_ps, _mm256_loadu_ps, _mm256_mul_ps, _mm256_set1_ps};
    use std::arch::x86_64::{_mm256_setzero_ps, _mm256_storeu_ps, _mm256_sub_ps};
    let mut acc = [[_mm256_setzero_ps(); 2]; R];
    let (xs, _) = tile.as_chunks::<R>();
    let (cs, _) = panel.as_chunks::<PANEL>();
    for (xv, c) in xs.iter().zip(cs) {
        let c = &c[h..h + 16];
        // SAFETY: `c` holds 16 values.
        let (c0, c1) = unsafe {
            (
                _mm256_loadu_ps(c.as_ptr()),
                _mm256_loadu_ps(c.as_ptr().add(8)),
            )
        };
        for (a, &x) in acc.iter_mut().zip(xv) {
            let x = _mm256_set1_ps(x);
            a[0] = _mm256_add_ps(a[0], _mm256_mul_ps(x, c0));
            a[1] = _mm256_add_ps(a[1], _mm256_mul_ps(x, c1));
        }
    }
    let norms = &norms[..16];
    // SAFETY: `norms` holds 16 values.
    let n = unsafe {
        [
            _mm256_loadu_ps(norms.as_ptr()),
            _mm256_loadu_ps(norms.as_ptr().add(8)),
        ]
    };
    let two = _mm256_set1_ps(2.0);
    for (r, a) in acc.iter().enumerate() {
        let out = &mut e[at + r * kp..][..16];
        for (o, (&n, &a)) in out.chunks_exact_mut(8).zip(n.iter().zip(a)) {
            // SAFETY: `o` holds 8 values.
            unsafe { _mm256_storeu_ps(o.as_mut_ptr(), _mm256_sub_ps(n, _mm256_mul_ps(two, a))) };
        }
    }
}

/// [`le_mask`] with AVX2 intrinsics: one comparison (ordered, so `false`
/// for NaN, as `<=`) and one `movemask` per eight words; the compiler built
/// part of the mask a bit at a time.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn le_mask_avx2(c: &[f32; PANEL], limit: f32) -> u32 {
    use std::arch::x86_64::_CMP_LE_OQ;
    use std::arch::x86_64::{_mm256_cmp_ps, _mm256_loadu_ps, _mm256_movemask_ps, _mm256_set1_ps};
    let t = _mm256_set1_ps(limit);
    let mut mask = 0u32;
    for (i, c) in c.chunks_exact(8).enumerate() {
        // SAFETY: `c` holds 8 values.
        let v = unsafe { _mm256_loadu_ps(c.as_ptr()) };
        let bits = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(v, t));
        mask |= (bits as u32) << (8 * i);
    }
    mask
}

/// [`sq_dist`] with AVX2 intrinsics: its eight partial sums are one
/// register, then the same remainder and pairwise sum, so the same bits.
/// The compiler kept them in two SSE registers and some scalar ones,
/// which made the exact checks of the pruned search half of BRISK's time.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn sq_dist_avx2(a: &[f32], b: &[f32]) -> f32 {
    use super::LANES;
    use std::arch::x86_64::{_mm256_add_ps, _mm256_loadu_ps, _mm256_mul_ps, _mm256_setzero_ps};
    use std::arch::x86_64::{_mm256_storeu_ps, _mm256_sub_ps};
    debug_assert_eq!(a.len(), b.len());
    let (ca, ra) = a.as_chunks::<LANES>();
    let (cb, rb) = b.as_chunks::<LANES>();
    let mut acc = _mm256_setzero_ps();
    for (pa, pb) in ca.iter().zip(cb) {
        // SAFETY: both chunks hold LANES = 8 values.
        let d =
            unsafe { _mm256_sub_ps(_mm256_loadu_ps(pa.as_ptr()), _mm256_loadu_ps(pb.as_ptr())) };
        acc = _mm256_add_ps(acc, _mm256_mul_ps(d, d));
    }
    let mut s = [0.0f32; LANES];
    // SAFETY: `s` holds 8 values.
    unsafe { _mm256_storeu_ps(s.as_mut_ptr(), acc) };
    for (l, (&x, &y)) in ra.iter().zip(rb).enumerate() {
        let d = x - y;
        s[l] += d * d;
    }
    ((s[0] + s[1]) + (s[2] + s[3])) + ((s[4] + s[5]) + (s[6] + s[7]))
}

/// [`assign_body`] with NEON kernels for the tile, the candidate masks and
/// [`sq_dist`] (aarch64, unless `VPR_FORCE_SCALAR=1`): LLVM's own
/// vectorisation of the portable body for aarch64 is what the issue's
/// instruction counts found wanting.
#[cfg(target_arch = "aarch64")]
fn assign_neon<F: Finish>(
    words: &Words,
    x: &[f32],
    labels: &mut [usize],
    dists: &mut [f32],
    finish: &F,
) {
    let ops = Ops {
        dist: sq_dist_neon,
        le: le_mask_neon,
    };
    assign_body::<4, 1, _, _, _, _>(words, x, labels, dists, tile_e_neon, &ops, finish)
}

/// [`tile_e`] for 4 rows × 16 words with NEON: sixteen accumulators of four
/// words, and the tile's four row values of a dimension loaded as one
/// vector and multiplied by lane (`vmulq_laneq_f32`, a plain multiply). The
/// same products `x · c`, added in dimension order (`vmulq_f32` then
/// `vaddq_f32`, never `vfmaq_f32`), and the same `‖c‖² − 2 x·c`, so the
/// same bits.
#[cfg(target_arch = "aarch64")]
#[inline]
fn tile_e_neon(
    tile: &[f32],
    panel: &[f32],
    h: usize,
    norms: &[f32],
    e: &mut [f32],
    at: usize,
    kp: usize,
) {
    use std::arch::aarch64::{vaddq_f32, vdupq_n_f32, vld1q_f32, vmulq_f32};
    use std::arch::aarch64::{vmulq_laneq_f32, vst1q_f32, vsubq_f32};
    let (xs, _) = tile.as_chunks::<4>();
    let (cs, _) = panel.as_chunks::<PANEL>();
    let norms = &norms[..16];
    // SAFETY: NEON is in the aarch64 base architecture; every load reads
    // four values inside a slice of 4 (`xv`) or 16 (`c`, `norms`) values,
    // and every store writes four inside `out`, 16 values long.
    unsafe {
        let mut acc = [[vdupq_n_f32(0.0); 4]; 4];
        for (xv, c) in xs.iter().zip(cs) {
            let c = &c[h..h + 16];
            let c = [0, 4, 8, 12].map(|i| vld1q_f32(c.as_ptr().add(i)));
            let xq = vld1q_f32(xv.as_ptr());
            let rows = [
                vmulq_laneq_f32::<0>(c[0], xq),
                vmulq_laneq_f32::<1>(c[0], xq),
                vmulq_laneq_f32::<2>(c[0], xq),
                vmulq_laneq_f32::<3>(c[0], xq),
            ];
            for (r, a) in acc.iter_mut().enumerate() {
                a[0] = vaddq_f32(a[0], rows[r]);
            }
            for (i, &c) in c.iter().enumerate().skip(1) {
                acc[0][i] = vaddq_f32(acc[0][i], vmulq_laneq_f32::<0>(c, xq));
                acc[1][i] = vaddq_f32(acc[1][i], vmulq_laneq_f32::<1>(c, xq));
                acc[2][i] = vaddq_f32(acc[2][i], vmulq_laneq_f32::<2>(c, xq));
                acc[3][i] = vaddq_f32(acc[3][i], vmulq_laneq_f32::<3>(c, xq));
            }
        }
        let two = vdupq_n_f32(2.0);
        for (r, a) in acc.iter().enumerate() {
            let out = &mut e[at + r * kp..][..16];
            for (i, &a) in a.iter().enumerate() {
                let n = vld1q_f32(norms.as_ptr().add(4 * i));
                vst1q_f32(out.as_mut_ptr().add(4 * i), vsubq_f32(n, vmulq_f32(two, a)));
            }
        }
    }
}

/// [`le_mask`] with NEON: one comparison per four words (`vcleq_f32`,
/// false for NaN as `<=` is), the 32 lanes narrowed to bytes, weighted by
/// their bit and summed pairwise three times into the mask's four bytes
/// (a lane sum per four words took half again as many instructions).
#[cfg(target_arch = "aarch64")]
#[inline]
fn le_mask_neon(c: &[f32; PANEL], limit: f32) -> u32 {
    use std::arch::aarch64::{vandq_u8, vcleq_f32, vcombine_u16, vcombine_u8, vdupq_n_f32};
    use std::arch::aarch64::{vgetq_lane_u32, vld1q_f32, vld1q_u8, vmovn_u16, vmovn_u32};
    use std::arch::aarch64::{vpaddq_u8, vreinterpretq_u32_u8};
    const BITS: [u8; 16] = [1, 2, 4, 8, 16, 32, 64, 128, 1, 2, 4, 8, 16, 32, 64, 128];
    // SAFETY: NEON is in the aarch64 base architecture; every load reads
    // four values of `c` (32 long) or the 16 of `BITS`.
    unsafe {
        let t = vdupq_n_f32(limit);
        let le = |i: usize| vmovn_u32(vcleq_f32(vld1q_f32(c.as_ptr().add(4 * i)), t));
        let half = |i: usize| vmovn_u16(vcombine_u16(le(i), le(i + 1)));
        let bits = vld1q_u8(BITS.as_ptr());
        let low = vandq_u8(vcombine_u8(half(0), half(2)), bits);
        let high = vandq_u8(vcombine_u8(half(4), half(6)), bits);
        let pairs = vpaddq_u8(low, high);
        let quads = vpaddq_u8(pairs, pairs);
        vgetq_lane_u32::<0>(vreinterpretq_u32_u8(vpaddq_u8(quads, quads)))
    }
}

/// [`sq_dist`] with NEON: its eight partial sums in two registers, then the
/// same remainder and pairwise sum, so the same bits.
#[cfg(target_arch = "aarch64")]
#[inline]
fn sq_dist_neon(a: &[f32], b: &[f32]) -> f32 {
    use super::LANES;
    use std::arch::aarch64::{vaddq_f32, vdupq_n_f32, vld1q_f32, vmulq_f32, vst1q_f32, vsubq_f32};
    debug_assert_eq!(a.len(), b.len());
    let (ca, ra) = a.as_chunks::<LANES>();
    let (cb, rb) = b.as_chunks::<LANES>();
    let mut s = [0.0f32; LANES];
    // SAFETY: NEON is in the aarch64 base architecture; every load reads
    // four values of an eight-value chunk, and the stores write `s`.
    unsafe {
        let mut acc = [vdupq_n_f32(0.0); 2];
        for (pa, pb) in ca.iter().zip(cb) {
            for (h, acc) in acc.iter_mut().enumerate() {
                let d = vsubq_f32(
                    vld1q_f32(pa.as_ptr().add(4 * h)),
                    vld1q_f32(pb.as_ptr().add(4 * h)),
                );
                *acc = vaddq_f32(*acc, vmulq_f32(d, d));
            }
        }
        vst1q_f32(s.as_mut_ptr(), acc[0]);
        vst1q_f32(s.as_mut_ptr().add(4), acc[1]);
    }
    for (l, (&x, &y)) in ra.iter().zip(rb).enumerate() {
        let d = x - y;
        s[l] += d * d;
    }
    ((s[0] + s[1]) + (s[2] + s[3])) + ((s[4] + s[5]) + (s[6] + s[7]))
}

/// [`assign_body`] compiled for AVX-512 (still no FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn assign_avx512<F: Finish>(
    words: &Words,
    x: &[f32],
    labels: &mut [usize],
    dists: &mut [f32],
    finish: &F,
) {
    let tiles = |t: &[f32], p: &[f32], _, n: &[f32], e: &mut [f32], at, kp| {
        write_e(&tile_dots_avx512::<8>(t, p), n, e, at, kp)
    };
    // AVX-512 F implies AVX2, so the closures may call the AVX2 builds.
    let ops = Ops {
        dist: |a: &[f32], b: &[f32]| sq_dist_avx2(a, b),
        le: |c: &[f32; PANEL], t| le_mask_avx2(c, t),
    };
    assign_body::<8, 2, _, _, _, _>(words, x, labels, dists, tiles, &ops, finish)
}

/// [`tile_dots`] for a whole panel, written with AVX-512 intrinsics: the
/// compiler does not keep the portable body's accumulators in registers
/// beyond four (`R` rows × two registers here, sixteen for `R = 8`). The
/// same multiplications and additions in the same order (no FMA), so the
/// same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
fn tile_dots_avx512<const R: usize>(tile: &[f32], panel: &[f32]) -> [[[f32; 16]; 2]; R] {
    use std::arch::x86_64::{_mm512_add_ps, _mm512_loadu_ps, _mm512_mul_ps, _mm512_set1_ps};
    use std::arch::x86_64::{_mm512_setzero_ps, _mm512_storeu_ps};
    let mut acc = [[_mm512_setzero_ps(); 2]; R];
    let (xs, _) = tile.as_chunks::<R>();
    let (cs, _) = panel.as_chunks::<PANEL>();
    for (xv, c) in xs.iter().zip(cs) {
        // SAFETY: `c` holds PANEL = 32 values.
        let (c0, c1) = unsafe {
            (
                _mm512_loadu_ps(c.as_ptr()),
                _mm512_loadu_ps(c.as_ptr().add(16)),
            )
        };
        for (a, &x) in acc.iter_mut().zip(xv) {
            let x = _mm512_set1_ps(x);
            a[0] = _mm512_add_ps(a[0], _mm512_mul_ps(x, c0));
            a[1] = _mm512_add_ps(a[1], _mm512_mul_ps(x, c1));
        }
    }
    let mut out = [[[0.0f32; 16]; 2]; R];
    for (o, a) in out.iter_mut().zip(&acc) {
        for (o, &a) in o.iter_mut().zip(a) {
            // SAFETY: `o` holds 16 values.
            unsafe { _mm512_storeu_ps(o.as_mut_ptr(), a) };
        }
    }
    out
}

/// A build's kernels for steps 3 and 4: [`sq_dist`] and [`le_mask`].
struct Ops<S, M> {
    dist: S,
    le: M,
}

/// Steps 2–4 over blocks of [`BLOCK`] rows, with tiles of `R` rows × `16 H`
/// words (`16 H` divides [`PANEL`], `R` divides [`BLOCK`]) whose `e` values
/// `tiles(tile, panel, first word, norms, e, at, kp)` writes as
/// [`tile_e`] does.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn assign_body<const R: usize, const H: usize, T, S, M, F>(
    words: &Words,
    x: &[f32],
    labels: &mut [usize],
    dists: &mut [f32],
    tiles_e: T,
    ops: &Ops<S, M>,
    finish: &F,
) where
    T: Fn(&[f32], &[f32], usize, &[f32], &mut [f32], usize, usize),
    S: Fn(&[f32], &[f32]) -> f32,
    M: Fn(&[f32; PANEL], f32) -> u32,
    F: Finish,
{
    let dim = words.dim;
    let kp = words.norms.len();
    let w = 16 * H;
    // The rows of a block, `R` at a time, transposed (dimension-major).
    let mut xt = vec![0.0f32; BLOCK * dim];
    let mut e = vec![0.0f32; BLOCK * kp];
    for (b, ((rows, labels), dists)) in x
        .chunks(BLOCK * dim)
        .zip(labels.chunks_mut(BLOCK))
        .zip(dists.chunks_mut(BLOCK))
        .enumerate()
    {
        let n = labels.len();
        let tiles = n.div_ceil(R);
        for (t, tile) in xt.chunks_exact_mut(R * dim).take(tiles).enumerate() {
            for r in 0..R {
                let row = rows.chunks_exact(dim).nth(t * R + r);
                for d in 0..dim {
                    tile[d * R + r] = row.map_or(0.0, |row| row[d]);
                }
            }
        }
        for (p, (panel, norms)) in words
            .panels
            .chunks_exact(dim * PANEL)
            .zip(words.norms.chunks_exact(PANEL))
            .enumerate()
        {
            for h in (0..PANEL).step_by(w) {
                let norms = &norms[h..h + w];
                for (t, tile) in xt.chunks_exact(R * dim).take(tiles).enumerate() {
                    tiles_e(
                        tile,
                        panel,
                        h,
                        norms,
                        &mut e,
                        t * R * kp + p * PANEL + h,
                        kp,
                    );
                }
            }
        }
        for r in 0..n {
            (labels[r], dists[r]) = finish.finish(b * BLOCK + r, &e[r * kp..(r + 1) * kp], ops);
        }
    }
}

/// Step 2 for a tile: `e = ‖c‖² − 2 x·c` (`norms` the `‖c‖²`) of the `R`
/// transposed rows of `tile` and the `16 H` words of `panel` from lane
/// `h` on, row `r`'s at `e[at + r · kp..]`.
#[inline(always)]
fn tile_e<const R: usize, const H: usize>(
    tile: &[f32],
    panel: &[f32],
    h: usize,
    norms: &[f32],
    e: &mut [f32],
    at: usize,
    kp: usize,
) {
    write_e(&tile_dots::<R, H>(tile, panel, h), norms, e, at, kp)
}

/// `e = ‖c‖² − 2 x·c` from a tile's dot products `acc`, each rounded once,
/// row `r`'s at `e[at + r · kp..]`.
#[inline(always)]
fn write_e<const R: usize, const H: usize>(
    acc: &[[[f32; 16]; H]; R],
    norms: &[f32],
    e: &mut [f32],
    at: usize,
    kp: usize,
) {
    for (r, a) in acc.iter().enumerate() {
        let out = &mut e[at + r * kp..][..16 * H];
        for ((o, &nc), &dot) in out.iter_mut().zip(norms).zip(a.as_flattened()) {
            *o = nc - 2.0 * dot;
        }
    }
}

/// `x·c` for the `R` transposed rows of `tile` and the `H × 16` words of
/// `panel` from lane `h` on: each summed in dimension order.
#[inline(always)]
fn tile_dots<const R: usize, const H: usize>(
    tile: &[f32],
    panel: &[f32],
    h: usize,
) -> [[[f32; 16]; H]; R] {
    let mut acc = [[[0.0f32; 16]; H]; R];
    let (xs, _) = tile.as_chunks::<R>();
    let (cs, _) = panel.as_chunks::<PANEL>();
    for (xv, c) in xs.iter().zip(cs) {
        let (c, _) = c[h..].as_chunks::<16>();
        for (a, &xv) in acc.iter_mut().zip(xv) {
            for (a, c) in a.iter_mut().zip(c) {
                for (s, &cv) in a.iter_mut().zip(c) {
                    *s += xv * cv;
                }
            }
        }
    }
    acc
}

/// What becomes of a row once its `e` values are known: its word and that
/// word's [`sq_dist`].
trait Finish {
    /// Row `r` of the call, given its `e` values (`PANEL`-padded), by
    /// this build's kernels `ops`.
    fn finish<S, M>(&self, r: usize, e: &[f32], ops: &Ops<S, M>) -> (usize, f32)
    where
        S: Fn(&[f32], &[f32]) -> f32,
        M: Fn(&[f32; PANEL], f32) -> u32;
}

/// The plain search: steps 3 and 4 ([`pick`]) on the rows `x`.
struct Plain<'a> {
    words: &'a Words,
    x: &'a [f32],
}

impl Finish for Plain<'_> {
    #[inline(always)]
    fn finish<S, M>(&self, r: usize, e: &[f32], ops: &Ops<S, M>) -> (usize, f32)
    where
        S: Fn(&[f32], &[f32]) -> f32,
        M: Fn(&[f32; PANEL], f32) -> u32,
    {
        let dim = self.words.dim;
        pick(self.words, &self.x[r * dim..(r + 1) * dim], e, ops)
    }
}

/// The pruned search ([`pick_pruned`]) on the rows `x`, whose projections
/// are `y` (`p + 1` values a row, `α` last, within `errors` of `a`) and
/// whose `e` values are the projected ones.
struct Pruned<'a> {
    words: &'a Words,
    projection: &'a Projection,
    x: &'a [f32],
    y: &'a [f32],
    errors: &'a [f64],
}

impl Finish for Pruned<'_> {
    #[inline(always)]
    fn finish<S, M>(&self, r: usize, e: &[f32], ops: &Ops<S, M>) -> (usize, f32)
    where
        S: Fn(&[f32], &[f32]) -> f32,
        M: Fn(&[f32; PANEL], f32) -> u32,
    {
        let (dim, p) = (self.words.dim, self.projection.words.dim);
        let x = &self.x[r * dim..(r + 1) * dim];
        let y = &self.y[r * p..(r + 1) * p];
        pick_pruned(self.words, self.projection, x, y, self.errors[r], e, ops)
    }
}

/// Outputs of [`project_rows`] computed together: one AVX2 register.
const PROJECT_LANES: usize = 8;

/// `V x` for every row `x` of `rows` (`Vᵀ` = `transposed`, `dim × lanes`),
/// `p` values a row appended to `out`: each value summed in `f32` in
/// dimension order, one product per dimension (no FMA), `PROJECT_LANES`
/// values at a time, so the same bits in every build.
#[inline(always)]
fn project_rows(transposed: &[f32], p: usize, rows: &[f32], out: &mut Vec<f32>) {
    let lanes = p.next_multiple_of(PROJECT_LANES);
    let dim = transposed.len() / lanes;
    for row in rows.chunks_exact(dim) {
        for c in (0..p).step_by(PROJECT_LANES) {
            let mut acc = [0.0f32; PROJECT_LANES];
            for (&x, v) in row.iter().zip(transposed[c..].chunks(lanes)) {
                for (a, &v) in acc.iter_mut().zip(&v[..PROJECT_LANES]) {
                    *a += x * v;
                }
            }
            out.extend_from_slice(&acc[..(p - c).min(PROJECT_LANES)]);
        }
    }
}

/// The projections `(ŷ, α)` of the rows `x` (steps P0 and P1) by
/// `build`, and each `α`'s bound `h_α`.
fn project_build(build: Build, pr: &Projection, x: &[f32]) -> (Vec<f32>, Vec<f64>) {
    let p = pr.words.dim - 1;
    let dim = pr.transposed.len() / p.next_multiple_of(PROJECT_LANES);
    let mut y = Vec::with_capacity(x.len() / dim * p);
    match build {
        #[cfg(target_arch = "aarch64")]
        Build::Portable if crate::image::simd::neon() => {
            project_neon(&pr.transposed, p, x, &mut y);
            with_off_axes(pr, dim, x, &y, sq_dist_neon)
        }
        Build::Portable => {
            project_rows(&pr.transposed, p, x, &mut y);
            with_off_axes(pr, dim, x, &y, sq_dist)
        }
        // SAFETY: `Build::pick` checked that the CPU has AVX2 (every
        // AVX-512 CPU has it too).
        #[cfg(target_arch = "x86_64")]
        Build::Avx2 | Build::Avx512 => unsafe {
            project_avx2(&pr.transposed, p, x, &mut y);
            with_off_axes_avx2(pr, dim, x, &y)
        },
    }
}

/// [`project_rows`] with AVX2 intrinsics: up to 32 axes (four registers)
/// summed in one pass over the row's dimensions. The portable loop,
/// compiled for AVX2, made three passes of eight axes with the bounds of
/// its chunks checked on every dimension: 6.0 M x86 instructions of
/// BRISK's 38.8 M per frame (callgrind), against 1.3 M here. The same
/// products `x · v` added in dimension order (`_mm256_mul_ps` then
/// `_mm256_add_ps`, no FMA), so the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn project_avx2(transposed: &[f32], p: usize, rows: &[f32], out: &mut Vec<f32>) {
    project_passes(transposed, p, rows, out, |g, lanes, c, row| match g {
        1 => project_axes_avx2::<1>(transposed, lanes, c, row),
        2 => project_axes_avx2::<2>(transposed, lanes, c, row),
        3 => project_axes_avx2::<3>(transposed, lanes, c, row),
        _ => project_axes_avx2::<4>(transposed, lanes, c, row),
    })
}

/// The passes of the vector builds of [`project_rows`]: for every row, up
/// to 32 axes at a time (`4 · PROJECT_LANES`), `axes(g, lanes, c, row)`
/// giving the `8 g` projections from axis `c` on (`g ≤ 4`, `Vᵀ`'s rows of
/// `lanes` values).
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
#[inline(always)]
fn project_passes(
    transposed: &[f32],
    p: usize,
    rows: &[f32],
    out: &mut Vec<f32>,
    axes: impl Fn(usize, usize, usize, &[f32]) -> [f32; 4 * PROJECT_LANES],
) {
    const AXES: usize = 4 * PROJECT_LANES;
    let lanes = p.next_multiple_of(PROJECT_LANES);
    let dim = transposed.len() / lanes;
    for row in rows.chunks_exact(dim) {
        for c in (0..p).step_by(AXES) {
            let acc = axes(((lanes - c) / PROJECT_LANES).min(4), lanes, c, row);
            out.extend_from_slice(&acc[..(p - c).min(AXES)]);
        }
    }
}

/// `8 G` projections of `row` from axis `c` on (`Vᵀ` = `transposed`, rows
/// of `lanes`), each summed in dimension order; `c + 8 G ≤ lanes`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn project_axes_avx2<const G: usize>(
    transposed: &[f32],
    lanes: usize,
    c: usize,
    row: &[f32],
) -> [f32; 4 * PROJECT_LANES] {
    use std::arch::x86_64::{_mm256_add_ps, _mm256_loadu_ps, _mm256_mul_ps, _mm256_set1_ps};
    use std::arch::x86_64::{_mm256_setzero_ps, _mm256_storeu_ps};
    let mut out = [0.0f32; 4 * PROJECT_LANES];
    let mut acc = [_mm256_setzero_ps(); 4];
    // Checked once here, so that the loop's slices need no checks.
    assert!(c + 8 * G <= lanes);
    for (&x, v) in row.iter().zip(transposed.chunks_exact(lanes)) {
        let v = &v[c..c + 8 * G];
        let x = _mm256_set1_ps(x);
        for (g, a) in acc.iter_mut().take(G).enumerate() {
            // SAFETY: `v` holds `8 G` values.
            *a = _mm256_add_ps(
                *a,
                _mm256_mul_ps(x, unsafe { _mm256_loadu_ps(v.as_ptr().add(8 * g)) }),
            );
        }
    }
    for (g, a) in acc.iter().take(G).enumerate() {
        // SAFETY: `out` holds 32 values.
        unsafe { _mm256_storeu_ps(out.as_mut_ptr().add(8 * g), *a) };
    }
    out
}

/// [`project_rows`] with NEON: up to 32 axes (eight registers) summed in
/// one pass over the row's dimensions, where LLVM's build of the portable
/// loop spent half its instructions on the bounds of its chunks, eight
/// axes a pass. The same products `x · v` added in dimension order
/// (`vmulq_f32` then `vaddq_f32`), so the same bits.
#[cfg(target_arch = "aarch64")]
fn project_neon(transposed: &[f32], p: usize, rows: &[f32], out: &mut Vec<f32>) {
    project_passes(transposed, p, rows, out, |g, lanes, c, row| match g {
        1 => project_axes_neon::<1>(transposed, lanes, c, row),
        2 => project_axes_neon::<2>(transposed, lanes, c, row),
        3 => project_axes_neon::<3>(transposed, lanes, c, row),
        _ => project_axes_neon::<4>(transposed, lanes, c, row),
    })
}

/// `8 G` projections of `row` from axis `c` on (`Vᵀ` = `transposed`, rows
/// of `lanes`), each summed in dimension order; `c + 8 G ≤ lanes`.
#[cfg(target_arch = "aarch64")]
#[inline(always)]
fn project_axes_neon<const G: usize>(
    transposed: &[f32],
    lanes: usize,
    c: usize,
    row: &[f32],
) -> [f32; 4 * PROJECT_LANES] {
    use std::arch::aarch64::{vaddq_f32, vdupq_n_f32, vld1q_f32, vmulq_f32, vst1q_f32};
    let mut out = [0.0f32; 4 * PROJECT_LANES];
    // SAFETY: NEON is in the aarch64 base architecture; every load reads
    // four of the `8 G` values of `v`, every store four of `out`'s 32.
    unsafe {
        let mut acc = [vdupq_n_f32(0.0); 8];
        for (d, &x) in row.iter().enumerate() {
            let v = &transposed[d * lanes + c..][..8 * G];
            let x = vdupq_n_f32(x);
            for (i, a) in acc.iter_mut().take(2 * G).enumerate() {
                *a = vaddq_f32(*a, vmulq_f32(x, vld1q_f32(v.as_ptr().add(4 * i))));
            }
        }
        for (i, a) in acc.iter().take(2 * G).enumerate() {
            vst1q_f32(out.as_mut_ptr().add(4 * i), *a);
        }
    }
    out
}

/// The pruned search for one row `x`, given its projection `y` and the
/// projected `e` values (steps P1–P3 of the module docs).
#[inline(always)]
fn pick_pruned(
    words: &Words,
    pr: &Projection,
    x: &[f32],
    y: &[f32],
    error: f64,
    e: &[f32],
    ops: &Ops<impl Fn(&[f32], &[f32]) -> f32, impl Fn(&[f32; PANEL], f32) -> u32>,
) -> (usize, f32) {
    let Ops { dist, le } = ops;
    let (dim, p) = (words.dim, pr.words.dim);
    let xx = sum_of_squares(x);
    let yy = sum_of_squares(y);
    let limit = f64::from(f32::MAX) / 2.0;
    if !(2.0 * (xx + words.max_norm) < limit && 2.0 * (yy + pr.words.max_norm) < limit) {
        return nearest(&words.centroids, dim, x);
    }
    let (es, _) = e.as_chunks::<PANEL>();
    let mut low = [f32::INFINITY; PANEL];
    for c in es {
        for (m, &v) in low.iter_mut().zip(c) {
            *m = if v < *m { v } else { *m };
        }
    }
    let m = low.iter().copied().fold(f32::INFINITY, f32::min);
    let first = first_equal(es, m, le);
    let word = |j: usize| &words.centroids[j * dim..(j + 1) * dim];
    let mut best = (first, dist(x, word(first)));
    // The bound's parts that do not depend on the best distance so far.
    let gd = gamma(dim + 4);
    let under = (p * dim) as f64 * UNDERFLOW_SLACK;
    let off = pr.off_axes.as_ref().map_or(0.0, |o| error + o.word_error);
    let eps = 2.0 * gd * pr.frobenius * (xx.sqrt() + words.max_norm.sqrt()) + 2.0 * under + off;
    let ew =
        2.0 * gamma(p + 1) * (yy + 2.0 * pr.words.max_norm) + (4 * p + 16) as f64 * UNDERFLOW_SLACK;
    let keep = 1.0 - gamma(dim + 6);
    let threshold = |s: f32| {
        let t = (f64::from(s) + dim as f64 * UNDERFLOW_SLACK) / keep;
        let r = (t * pr.spread).sqrt() + eps;
        let theta = r * r + ew - yy;
        below(theta + 1e-12 * (r * r + yy + ew))
    };
    let mut limit = threshold(best.1);
    for (q, c) in es.iter().enumerate() {
        let mut mask = le(c, limit);
        while mask != 0 {
            let j = q * PANEL + mask.trailing_zeros() as usize;
            mask &= mask - 1;
            if j == first || e[j] > limit {
                continue;
            }
            let d = dist(x, word(j));
            if d < best.1 || (d == best.1 && j < best.0) {
                best = (j, d);
                limit = threshold(d);
            }
        }
    }
    best
}

/// The first index of the minimum `m` of the panels `es`, a panel at a
/// time (`le`, [`le_mask`] in this build: as no value lies below the
/// minimum, `v ≤ m` holds exactly when `v = m`, and neither when `v` is
/// NaN), or 0 when it is absent.
#[inline(always)]
fn first_equal(es: &[[f32; PANEL]], m: f32, le: impl Fn(&[f32; PANEL], f32) -> u32) -> usize {
    for (q, c) in es.iter().enumerate() {
        let mask = le(c, m);
        if mask != 0 {
            return q * PANEL + mask.trailing_zeros() as usize;
        }
    }
    0
}

/// Bit `l` set when `c[l] ≤ t` (`false` for NaN): one panel's candidates.
#[inline(always)]
fn le_mask(c: &[f32; PANEL], t: f32) -> u32 {
    let mut mask = 0u32;
    for (l, &v) in c.iter().enumerate() {
        mask |= u32::from(v <= t) << l;
    }
    mask
}

/// Steps 3 and 4 for one row, given its `e` values (`PANEL`-padded).
#[inline(always)]
fn pick(
    words: &Words,
    x: &[f32],
    e: &[f32],
    ops: &Ops<impl Fn(&[f32], &[f32]) -> f32, impl Fn(&[f32; PANEL], f32) -> u32>,
) -> (usize, f32) {
    let Ops { dist, le } = ops;
    let xx = sum_of_squares(x);
    // `false` for NaN (a non-finite row) as well as for values that could
    // overflow; with finite rows and words every `e` is then finite.
    let fits = 2.0 * (xx + words.max_norm) < f64::from(f32::MAX) / 2.0;
    if !fits {
        return nearest(&words.centroids, words.dim, x);
    }
    let (es, _) = e.as_chunks::<PANEL>();
    let mut low = [f32::INFINITY; PANEL];
    for c in es {
        for (m, &v) in low.iter_mut().zip(c) {
            *m = if v < *m { v } else { *m };
        }
    }
    let m = low.iter().copied().fold(f32::INFINITY, f32::min);
    let threshold = below(f64::from(m) + words.slack(xx));
    let mut best = (0, f32::INFINITY);
    for (p, c) in es.iter().enumerate() {
        let mut mask = le(c, threshold);
        while mask != 0 {
            let j = p * PANEL + mask.trailing_zeros() as usize;
            mask &= mask - 1;
            let d = dist(x, &words.centroids[j * words.dim..(j + 1) * words.dim]);
            if d < best.1 {
                best = (j, d);
            }
        }
    }
    best
}

/// `‖x‖²` in `f64`, eight partial sums (only a bound depends on it).
#[inline(always)]
fn sum_of_squares(x: &[f32]) -> f64 {
    let mut acc = [0.0f64; 8];
    let (xs, rest) = x.as_chunks::<8>();
    for c in xs {
        for (a, &v) in acc.iter_mut().zip(c) {
            *a += f64::from(v) * f64::from(v);
        }
    }
    let tail: f64 = rest.iter().map(|&v| f64::from(v) * f64::from(v)).sum();
    acc.iter().sum::<f64>() + tail
}

/// The largest `f32` not above `t`, so that `v ≤ below(t)` exactly when
/// `f64::from(v) ≤ t` for every `f32` `v`.
fn below(t: f64) -> f32 {
    let r = t as f32;
    if f64::from(r) > t {
        r.next_down()
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The naive twin: [`nearest`] row by row.
    fn naive(c: &[f32], dim: usize, x: &[f32]) -> Vec<(usize, u32)> {
        x.chunks_exact(dim)
            .map(|r| {
                let (j, d) = nearest(c, dim, r);
                (j, d.to_bits())
            })
            .collect()
    }

    /// Every build this CPU can run.
    fn builds() -> Vec<Build> {
        #[allow(unused_mut)]
        let mut v = vec![Build::Portable];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                v.push(Build::Avx2);
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                v.push(Build::Avx512);
            }
        }
        v
    }

    /// [`Words::assign`] by every build; fails unless they all agree.
    fn fast(c: &[f32], dim: usize, x: &[f32]) -> Vec<(usize, u32)> {
        let n = x.len() / dim;
        let words = Words::new(c.to_vec(), dim);
        let runs: Vec<Vec<(usize, u32)>> = builds()
            .into_iter()
            .map(|k| {
                let (mut l, mut d) = (vec![0; n], vec![0.0; n]);
                assign_build(k, &words, x, &mut l, &mut d);
                l.into_iter().zip(d.iter().map(|v| v.to_bits())).collect()
            })
            .collect();
        assert!(runs.windows(2).all(|w| w[0] == w[1]), "builds differ");
        runs.into_iter().next().expect("the portable build")
    }

    /// [`fast`] with the pruned search by `basis`.
    fn fast_pruned(c: &[f32], dim: usize, x: &[f32], basis: &[f32]) -> Vec<(usize, u32)> {
        let n = x.len() / dim;
        let words = Words::new(c.to_vec(), dim).with_basis(basis.to_vec());
        assert!(words.projection.is_some(), "the pruned search runs");
        let runs: Vec<Vec<(usize, u32)>> = builds()
            .into_iter()
            .map(|k| {
                let (mut l, mut d) = (vec![0; n], vec![0.0; n]);
                assign_build(k, &words, x, &mut l, &mut d);
                l.into_iter().zip(d.iter().map(|v| v.to_bits())).collect()
            })
            .collect();
        assert!(runs.windows(2).all(|w| w[0] == w[1]), "builds differ");
        runs.into_iter().next().expect("the portable build")
    }

    /// `p` rows of `dim` values: orthonormal (Gram–Schmidt in `f64`) and
    /// then scaled by `scale`, or, with `scale = 0`, just random.
    fn basis(seed: u64, p: usize, dim: usize, scale: f64) -> Vec<f32> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut rows: Vec<Vec<f64>> = Vec::new();
        while rows.len() < p {
            let mut v: Vec<f64> = (0..dim).map(|_| rng.gen_range(-1.0..1.0)).collect();
            if scale == 0.0 {
                rows.push(v);
                continue;
            }
            for r in &rows {
                let d: f64 = v.iter().zip(r).map(|(a, b)| a * b).sum();
                v.iter_mut().zip(r).for_each(|(a, b)| *a -= d * b);
            }
            let n = v.iter().map(|a| a * a).sum::<f64>().sqrt();
            if n > 1e-6 {
                rows.push(v.iter().map(|a| a / n).collect());
            } else if rows.len() == dim {
                break;
            }
        }
        let s = if scale == 0.0 { 1.0 } else { scale };
        rows.into_iter().flatten().map(|a| (a * s) as f32).collect()
    }

    #[test]
    fn every_tile_shape_sums_in_dimension_order() {
        // The `e` values, hence the candidates, are the same for every
        // build: each dot product is the plain dimension-order f32 sum.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let dim = 37;
        let t: Vec<f32> = (0..8 * dim).map(|_| rng.gen_range(-3f32..3.0)).collect();
        let p: Vec<f32> = (0..PANEL * dim)
            .map(|_| rng.gen_range(-3f32..3.0))
            .collect();
        let dot = |rows: usize, r: usize, j: usize| {
            (0..dim).fold(0.0f32, |s, d| s + t[d * rows + r] * p[d * PANEL + j])
        };
        for h in [0, 16] {
            let acc = tile_dots::<4, 1>(&t[..4 * dim], &p, h);
            for (r, a) in acc.iter().enumerate() {
                for (l, v) in a.as_flattened().iter().enumerate() {
                    assert_eq!(v.to_bits(), dot(4, r, h + l).to_bits());
                }
            }
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // Norms of every magnitude and sign, so that the rounding of
            // `‖c‖² − 2 x·c` shows; rows 3 apart in `e`, words at lane 5 on.
            let norms: Vec<f32> = (0..PANEL)
                .map(|_| rng.gen_range(-40f32..40.0) * 2f32.powi(rng.gen_range(-20..20)))
                .collect();
            let (kp, at) = (3 * PANEL, 5);
            for h in [0, 16] {
                let mut e = vec![f32::NAN; at + 4 * kp];
                // SAFETY: checked just above.
                unsafe { tile_e_avx2::<4>(&t[..4 * dim], &p, h, &norms[h..], &mut e, at, kp) };
                let mut want = vec![f32::NAN; at + 4 * kp];
                tile_e::<4, 1>(&t[..4 * dim], &p, h, &norms[h..], &mut want, at, kp);
                for r in 0..4 {
                    for l in 0..16 {
                        let v = norms[h + l] - 2.0 * dot(4, r, h + l);
                        assert_eq!(e[at + r * kp + l].to_bits(), v.to_bits());
                    }
                }
                let bits = |v: &[f32]| v.iter().map(|a| a.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&e), bits(&want), "only the tile's values are written");
            }
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: checked just above.
            let acc = unsafe { tile_dots_avx512::<8>(&t, &p) };
            for (r, a) in acc.iter().enumerate() {
                for (l, v) in a.as_flattened().iter().enumerate() {
                    assert_eq!(v.to_bits(), dot(8, r, l).to_bits());
                }
            }
        }
    }

    #[test]
    fn projections_sum_in_dimension_order_in_every_build() {
        // `ŷ` is the plain dimension-order f32 sum of every axis, for any
        // number of axes (padding lanes included) and any build.
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for (p, dim) in [
            (1, 3),
            (7, 61),
            (8, 64),
            (22, 61),
            (32, 128),
            (13, 5),
            (45, 20),
        ] {
            let basis: Vec<f32> = (0..p * dim).map(|_| rng.gen_range(-1f32..1.0)).collect();
            let x: Vec<f32> = (0..3 * dim)
                .map(|_| rng.gen_range(-300f32..300.0))
                .collect();
            let words = Words::new(x.clone(), dim).with_basis(basis.clone());
            let pr = words.projection.as_ref().expect("a finite basis");
            let want: Vec<u32> = x
                .chunks_exact(dim)
                .flat_map(|r| {
                    basis.chunks_exact(dim).map(move |v| {
                        r.iter()
                            .zip(v)
                            .fold(0.0f32, |s, (&a, &b)| s + a * b)
                            .to_bits()
                    })
                })
                .collect();
            // The axes' values of every row, without its off-axes `α`.
            let bits = |y: &[f32]| {
                y.chunks_exact(p + 1)
                    .flat_map(|r| r[..p].iter().map(|v| v.to_bits()))
                    .collect::<Vec<_>>()
            };
            assert_eq!(bits(&pr.words.centroids), want, "p = {p}, dim = {dim}");
            for build in builds() {
                assert_eq!(bits(&project_build(build, pr, &x).0), want, "{build:?}");
            }
        }
    }

    /// Centres from a few distinct rows (so duplicates and ties abound) and
    /// descriptors near midpoints of pairs of centres (adversarial near-ties).
    fn near_ties(seed: u64, k: usize, dim: usize, n: usize, bytes: bool) -> (Vec<f32>, Vec<f32>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let val = |rng: &mut ChaCha8Rng| {
            if bytes {
                f32::from(rng.gen::<u8>())
            } else {
                rng.gen_range(-1f32..1.0)
            }
        };
        let distinct: Vec<Vec<f32>> = (0..k.div_ceil(3).max(1))
            .map(|_| (0..dim).map(|_| val(&mut rng)).collect())
            .collect();
        let c: Vec<f32> = (0..k)
            .flat_map(|_| distinct[rng.gen_range(0..distinct.len())].clone())
            .collect();
        let x: Vec<f32> = (0..n)
            .flat_map(|_| {
                let a = rng.gen_range(0..k);
                let b = rng.gen_range(0..k);
                let nudge = if bytes {
                    0.0
                } else {
                    rng.gen_range(-1e-6f32..1e-6)
                };
                (0..dim)
                    .map(|d| {
                        let m = 0.5 * (c[a * dim + d] + c[b * dim + d]);
                        if bytes {
                            m.floor()
                        } else {
                            m + nudge
                        }
                    })
                    .collect::<Vec<_>>()
            })
            .collect();
        (c, x)
    }

    proptest! {
        #[test]
        fn equals_naive_on_random_float_data(
            seed in any::<u64>(), k in 1usize..70, dim in 1usize..40, n in 0usize..60,
        ) {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let c: Vec<f32> = (0..k * dim).map(|_| rng.gen_range(-100f32..100.0)).collect();
            let x: Vec<f32> = (0..n * dim).map(|_| rng.gen_range(-100f32..100.0)).collect();
            prop_assert_eq!(fast(&c, dim, &x), naive(&c, dim, &x));
        }

        #[test]
        fn equals_naive_on_bytes(
            c in proptest::collection::vec(0u8..=255, 33 * 32..=33 * 32),
            x in proptest::collection::vec(0u8..=255, 0..=40 * 32),
            coarse in 1u8..=128,
        ) {
            // ORB-like byte rows; coarse values make exact ties common.
            let c: Vec<f32> = c.into_iter().map(|v| f32::from(v / coarse * coarse)).collect();
            let x: Vec<f32> = x[..x.len() / 32 * 32].iter().map(|&v| f32::from(v)).collect();
            prop_assert_eq!(fast(&c, 32, &x), naive(&c, 32, &x));
        }

        #[test]
        fn equals_naive_on_near_ties_and_duplicate_words(
            seed in any::<u64>(), k in 1usize..50, dim in 1usize..140, bytes in any::<bool>(),
        ) {
            let (c, x) = near_ties(seed, k, dim, 37, bytes);
            prop_assert_eq!(fast(&c, dim, &x), naive(&c, dim, &x));
        }

        #[test]
        fn equals_naive_at_extreme_magnitudes(
            seed in any::<u64>(), k in 1usize..20, dim in 1usize..12, exp in -140i32..=125,
        ) {
            // Tiny values (subnormal products) and huge ones (overflow: the
            // naive fallback) alike.
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let s = 2f32.powi(exp);
            let c: Vec<f32> = (0..k * dim).map(|_| rng.gen_range(-4f32..4.0) * s).collect();
            let x: Vec<f32> = (0..9 * dim).map(|_| rng.gen_range(-4f32..4.0) * s).collect();
            prop_assert_eq!(fast(&c, dim, &x), naive(&c, dim, &x));
        }
    }

    proptest! {
        #[test]
        fn vector_le_masks_are_the_portable_mask(
            v in proptest::collection::vec(
                prop_oneof![
                    -4f32..4.0,
                    Just(0.0f32), Just(-0.0f32), Just(f32::NAN),
                    Just(f32::INFINITY), Just(f32::NEG_INFINITY),
                ],
                PANEL..=PANEL,
            ),
            pick in 0usize..PANEL + 3,
        ) {
            // The threshold is one of the values (ties), or NaN, ±∞.
            let c: [f32; PANEL] = v.clone().try_into().expect("PANEL values");
            let t = match pick {
                PANEL => f32::NAN,
                n if n == PANEL + 1 => f32::INFINITY,
                n if n == PANEL + 2 => f32::NEG_INFINITY,
                n => c[n],
            };
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: checked just above.
                prop_assert_eq!(unsafe { le_mask_avx2(&c, t) }, le_mask(&c, t));
            }
            #[cfg(target_arch = "aarch64")]
            prop_assert_eq!(le_mask_neon(&c, t), le_mask(&c, t));
            let want = c.iter().enumerate().fold(0u32, |m, (l, &x)| m | (u32::from(x <= t) << l));
            prop_assert_eq!(le_mask(&c, t), want);
        }

        #[test]
        fn vector_sq_dists_have_the_portable_bits(
            v in proptest::collection::vec((-300f32..300f32, -300f32..300f32), 0..200),
        ) {
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                let a: Vec<f32> = v.iter().map(|p| p.0).collect();
                let b: Vec<f32> = v.iter().map(|p| p.1).collect();
                // SAFETY: checked just above.
                let wide = unsafe { sq_dist_avx2(&a, &b) };
                prop_assert_eq!(wide.to_bits(), sq_dist(&a, &b).to_bits());
            }
            #[cfg(target_arch = "aarch64")]
            {
                let a: Vec<f32> = v.iter().map(|p| p.0).collect();
                let b: Vec<f32> = v.iter().map(|p| p.1).collect();
                prop_assert_eq!(sq_dist_neon(&a, &b).to_bits(), sq_dist(&a, &b).to_bits());
            }
            let _ = v;
        }

        #[test]
        fn neon_tile_has_the_portable_bits(
            seed in any::<u64>(), dim in 1usize..80, h in prop_oneof![Just(0usize), Just(16)],
        ) {
            // Rows and words of every magnitude and sign, so that each
            // rounding of the products, their sums and `‖c‖² − 2 x·c` shows;
            // rows 3 panels apart in `e`, words from lane 5 on.
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let value = |rng: &mut ChaCha8Rng| {
                rng.gen_range(-40f32..40.0) * 2f32.powi(rng.gen_range(-20..20))
            };
            let t: Vec<f32> = (0..4 * dim).map(|_| value(&mut rng)).collect();
            let p: Vec<f32> = (0..PANEL * dim).map(|_| value(&mut rng)).collect();
            let norms: Vec<f32> = (0..PANEL).map(|_| value(&mut rng)).collect();
            let (kp, at) = (3 * PANEL, 5);
            let mut want = vec![f32::NAN; at + 4 * kp];
            tile_e::<4, 1>(&t, &p, h, &norms[h..], &mut want, at, kp);
            #[cfg(target_arch = "aarch64")]
            {
                let mut e = vec![f32::NAN; at + 4 * kp];
                tile_e_neon(&t, &p, h, &norms[h..], &mut e, at, kp);
                let bits = |v: &[f32]| v.iter().map(|a| a.to_bits()).collect::<Vec<_>>();
                prop_assert_eq!(bits(&e), bits(&want));
            }
            for r in 0..4 {
                for l in 0..16 {
                    let dot = (0..dim).fold(0.0f32, |s, d| s + t[d * 4 + r] * p[d * PANEL + h + l]);
                    let v = norms[h + l] - 2.0 * dot;
                    prop_assert_eq!(want[at + r * kp + l].to_bits(), v.to_bits());
                }
            }
        }

        #[test]
        fn pruned_equals_naive_on_random_float_data(
            seed in any::<u64>(), k in 1usize..70, dim in 1usize..40, n in 0usize..60,
            p in 1usize..8, scale in prop_oneof![Just(0.0), Just(1.0), 0.01f64..10.0],
        ) {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let c: Vec<f32> = (0..k * dim).map(|_| rng.gen_range(-100f32..100.0)).collect();
            let x: Vec<f32> = (0..n * dim).map(|_| rng.gen_range(-100f32..100.0)).collect();
            let v = basis(seed, p.min(dim), dim, scale);
            prop_assert_eq!(fast_pruned(&c, dim, &x, &v), naive(&c, dim, &x));
        }

        #[test]
        fn pruned_equals_naive_on_bytes(
            c in proptest::collection::vec(0u8..=255, 33 * 32..=33 * 32),
            x in proptest::collection::vec(0u8..=255, 0..=40 * 32),
            coarse in 1u8..=128, seed in any::<u64>(), p in 1usize..=32,
        ) {
            let c: Vec<f32> = c.into_iter().map(|v| f32::from(v / coarse * coarse)).collect();
            let x: Vec<f32> = x[..x.len() / 32 * 32].iter().map(|&v| f32::from(v)).collect();
            let v = basis(seed, p, 32, 1.0);
            prop_assert_eq!(fast_pruned(&c, 32, &x, &v), naive(&c, 32, &x));
        }

        #[test]
        fn pruned_equals_naive_on_near_ties_and_duplicate_words(
            seed in any::<u64>(), k in 1usize..50, dim in 1usize..140, bytes in any::<bool>(),
            p in 1usize..12,
        ) {
            let (c, x) = near_ties(seed, k, dim, 37, bytes);
            let v = basis(seed ^ 1, p.min(dim), dim, 1.0);
            prop_assert_eq!(fast_pruned(&c, dim, &x, &v), naive(&c, dim, &x));
        }

        #[test]
        fn pruned_equals_naive_on_exact_ties_in_the_projection(
            seed in any::<u64>(), dim in 2usize..40, n in 1usize..40,
        ) {
            // Words that differ only off the projected axis: every projected
            // distance ties, so the exact check alone must choose.
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let k = 40;
            let c: Vec<f32> = (0..k)
                .flat_map(|j| {
                    let mut w = vec![0.0f32; dim];
                    w[0] = 7.0;
                    w[1 + j % (dim - 1)] = f32::from(u8::try_from(j / (dim - 1)).unwrap_or(0) % 3);
                    w
                })
                .collect();
            let x: Vec<f32> = (0..n * dim).map(|_| f32::from(rng.gen_range(0u8..3))).collect();
            let mut v = vec![0.0f32; dim];
            v[0] = 1.0;
            prop_assert_eq!(fast_pruned(&c, dim, &x, &v), naive(&c, dim, &x));
        }

        #[test]
        fn pruned_equals_naive_at_extreme_magnitudes(
            seed in any::<u64>(), k in 1usize..20, dim in 1usize..12, exp in -140i32..=125,
            p in 1usize..4,
        ) {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let s = 2f32.powi(exp);
            let c: Vec<f32> = (0..k * dim).map(|_| rng.gen_range(-4f32..4.0) * s).collect();
            let x: Vec<f32> = (0..9 * dim).map(|_| rng.gen_range(-4f32..4.0) * s).collect();
            let v = basis(seed, p.min(dim), dim, 1.0);
            prop_assert_eq!(fast_pruned(&c, dim, &x, &v), naive(&c, dim, &x));
        }
    }

    /// `√spread · ‖(I − P) z‖` in `f64`, `P` the projector onto the span
    /// of `basis`'s rows (Gram–Schmidt, twice, in `f64`): the reference
    /// for the off-axes coordinates, within about 10⁻¹³ of `‖z‖`.
    fn off_axes_reference(basis: &[f32], dim: usize, z: &[f64], spread: f64) -> f64 {
        let mut q: Vec<Vec<f64>> = Vec::new();
        for row in basis.chunks_exact(dim) {
            let mut v: Vec<f64> = row.iter().map(|&a| f64::from(a)).collect();
            for _ in 0..2 {
                for u in &q {
                    let d: f64 = v.iter().zip(u).map(|(a, b)| a * b).sum();
                    v.iter_mut().zip(u).for_each(|(a, b)| *a -= d * b);
                }
            }
            let n = v.iter().map(|a| a * a).sum::<f64>().sqrt();
            q.push(v.iter().map(|a| a / n).collect());
        }
        let mut r = z.to_vec();
        for u in &q {
            let d: f64 = z.iter().zip(u).map(|(a, b)| a * b).sum();
            r.iter_mut().zip(u).for_each(|(a, b)| *a -= d * b);
        }
        spread.sqrt() * r.iter().map(|a| a * a).sum::<f64>().sqrt()
    }

    proptest! {
        #[test]
        fn off_axes_coordinates_are_within_their_bounds(
            seed in any::<u64>(), k in 1usize..40, dim in 2usize..24, p in 1usize..8,
            scale in prop_oneof![Just(1.0f64), Just(0.01), Just(3.0)],
            bytes in any::<bool>(),
        ) {
            // Every row's and word's `α`, `β` lies within its bound of
            // the exact scaled distance off the axes, in every build, and
            // the bound is tight enough to prune: the interval of a row's
            // squared coordinate, `(α ± h)²`, is within 10⁻³ of the
            // squared norms (the natural scale: near `α = 0` the square
            // root widens `h` to about the root of that, which is all
            // that is asked of `h_β`, the largest over the words).
            let p = p.min(dim - 1);
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut draw = |n: usize| -> Vec<f32> {
                (0..n * dim)
                    .map(|_| if bytes { f32::from(rng.gen_range(0u8..=255)) } else { rng.gen_range(-3f32..3.0) })
                    .collect()
            };
            let (c, x) = (draw(k), draw(9));
            let words = Words::new(c.clone(), dim).with_basis(basis(seed, p, dim, scale));
            let pr = words.projection.as_ref().expect("a finite basis");
            let off = pr.off_axes.as_ref().expect("an orthonormal basis, scaled");
            let v = basis(seed, p, dim, scale);
            let mu = dot64(&off.mean, &off.mean).sqrt();
            // `norm` bounds `‖x‖ + ‖μ‖` for every vector the bound `h`
            // covers: the row's own, or the largest word's for `h_β`.
            let check = |row: &[f32], got: f32, h: f64, norm: f64, own: bool| {
                let z: Vec<f64> = row.iter().zip(&off.mean).map(|(&a, &m)| f64::from(a) - f64::from(m)).collect();
                let zn = z.iter().map(|a| a * a).sum::<f64>().sqrt();
                let want = off_axes_reference(&v, dim, &z, pr.spread);
                assert!((f64::from(got) - want).abs() <= h + 1e-12 * zn, "{got} vs {want} ± {h}");
                let g = f64::from(got);
                let width = if own { (g + h).powi(2) - (g - h).max(0.0).powi(2) } else { h * h };
                assert!(width <= 1e-3 * pr.spread * norm * norm, "α = {g}, h = {h}, norm = {norm}");
            };
            for (j, row) in c.chunks_exact(dim).enumerate() {
                let norm = words.max_norm.sqrt() + mu;
                check(row, pr.words.centroids[j * (p + 1) + p], off.word_error, norm, false);
            }
            for build in builds() {
                let (y, errors) = project_build(build, pr, &x);
                for (r, row) in x.chunks_exact(dim).enumerate() {
                    check(row, y[r * (p + 1) + p], errors[r], dot64(row, row).sqrt() + mu, true);
                }
            }
        }
    }

    #[test]
    fn pruned_sift_shaped_data() {
        // Integer 128-dimension rows, several blocks and panels, a basis of
        // 24 axes.
        let (c, x) = near_ties(3, 600, 128, 70, true);
        assert_eq!(
            fast_pruned(&c, 128, &x, &basis(4, 24, 128, 1.0)),
            naive(&c, 128, &x)
        );
    }

    #[test]
    fn a_basis_that_is_not_finite_or_ragged_leaves_the_plain_search() {
        let words = Words::new(vec![0.0, 1.0, 2.0, 3.0], 2);
        for b in [vec![], vec![1.0], vec![f32::NAN, 0.0]] {
            assert!(words.clone().with_basis(b).projection.is_none());
        }
        let c = [0.0f32, 0.0, 1.0, 1.0, f32::MAX, 0.0];
        let x = [f32::NAN, 0.0, f32::INFINITY, 1.0, 0.5, 0.5, 2.0, 2.0];
        assert_eq!(fast_pruned(&c, 2, &x, &[1.0, 0.0]), naive(&c, 2, &x));
    }

    #[test]
    fn sift_shaped_data() {
        // 128-dimension integer data, as SIFT's; several blocks and panels.
        let (c, x) = near_ties(3, 300, 128, 70, true);
        assert_eq!(fast(&c, 128, &x), naive(&c, 128, &x));
    }

    #[test]
    fn non_finite_rows_fall_back_to_the_naive_scan() {
        let c = [0.0f32, 0.0, 1.0, 1.0, f32::MAX, 0.0];
        let x = [f32::NAN, 0.0, f32::INFINITY, 1.0, 0.5, 0.5, 2.0, 2.0];
        assert_eq!(fast(&c, 2, &x), naive(&c, 2, &x));
    }
}
