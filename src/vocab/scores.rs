//! Every word's score `e_j = ‖c_j‖² − 2 x·c_j` for blocks of rows, kept
//! whole for the bounds of the accelerated Lloyd iterations, and the same
//! scores for one row against a few groups of words.
//!
//! # Algorithm
//! [`Panels`] is the blocked product of the crate's nearest-word kernel
//! (`distance::Words`, whose module doc derives the error bounds used
//! here), computed by the same sequence of IEEE operations, but handing
//! back all `k` scores of a row instead of its nearest word: the
//! accelerated iterations ([`super::yinyang`]) need them for the per-group
//! lower bounds as well as for the exact pick.
//!
//! 1. **Pack** once per iteration: the centres cut into panels of [`PANEL`]
//!    words, each stored dimension-major, and `‖c_j‖²` summed in `f32` in
//!    dimension order.
//! 2. **Dot products** for a tile of [`TILE`] rows and a panel: every `x·c_j`
//!    summed in `f32`, one product per dimension, in dimension order, the
//!    panel's words in the vector lanes, no fused multiply-add; then
//!    `e_j = ‖c_j‖² − 2 x·c_j`, rounded once.
//!
//! [`Slabs`] packs the words group after group in slabs of eight, for a
//! row that needs only some groups' scores; its dot products use eight
//! partial sums per word, so that one row keeps the adders busy.
//!
//! With `X = ‖x‖²`, `C = max_j ‖c_j‖²`, `t_j` the exact `‖x − c_j‖²` and `D`
//! the dimension, `|e_j − (t_j − X)| ≤ γ_{D+1} (X + 2C)` for [`Panels`]
//! (Higham's `γ_n`; the derivation is `distance::Words`'s) and
//! `≤ γ_{max(D, ⌈D/8⌉+4)+1} (X + 2C)` for [`Slabs`] (at most `⌈D/8⌉ + 4`
//! roundings per product in the dot product): both within
//! `γ_{D+6} (X + 2C)`, the bound the callers use. No sum can overflow when
//! `2 (X + C) < f32::MAX / 2`, which the callers check.
//!
//! # Determinism
//! Each score is one fixed sequence of operations whatever the tile a row
//! falls in and whatever the vector width: the AVX2 and AVX-512 builds
//! (chosen at run time by [`crate::image::simd`]) compile the same body.

use crate::image::simd::Build;

/// Words per panel: the vector lanes (two AVX2 registers).
pub(super) const PANEL: usize = 16;
/// Rows per micro-tile (four rows × two registers of accumulators).
const TILE: usize = 4;
/// Rows scored at once by [`Panels::scores`]; a multiple of [`TILE`].
pub(super) const BLOCK: usize = 16;

/// `k` centres of `dim` dimensions packed for [`Panels::scores`].
pub(super) struct Panels {
    dim: usize,
    /// `⌈k / PANEL⌉` panels of `dim × PANEL`; missing words are zeros.
    panels: Vec<f32>,
    /// `‖c_j‖²` in `f32`, dimension order; `PANEL`-padded with zeros.
    norms: Vec<f32>,
    /// `max_j ‖c_j‖²`, in `f64` (exact squares, rounded sum).
    pub(super) max_norm: f64,
}

impl Panels {
    /// Packs the row-major `centroids` of `dim ≥ 1` columns.
    pub(super) fn new(centroids: &[f32], dim: usize) -> Panels {
        let (panels, norms, max_norm) = crate::distance::pack_panels(centroids, dim, PANEL, 0.0);
        Panels {
            dim,
            panels,
            norms,
            max_norm,
        }
    }

    /// Scores per row in the output of [`Panels::scores`]: `k` rounded up
    /// to a multiple of [`PANEL`] (the padding words score `0`).
    pub(super) fn stride(&self) -> usize {
        self.norms.len()
    }

    /// The scores of the (at most [`BLOCK`]) row-major `rows`: row `r`'s
    /// score of word `j` at `out[r * stride + j]`. `tile` is scratch of
    /// `BLOCK × dim` values.
    pub(super) fn scores(&self, rows: &[f32], tile: &mut [f32], out: &mut [f32]) {
        let (dim, kp) = (self.dim, self.stride());
        let n = rows.len() / dim;
        debug_assert!(n <= BLOCK && tile.len() >= BLOCK * dim && out.len() >= n * kp);
        let used = n.div_ceil(TILE) * TILE;
        tile[..rows.len()].copy_from_slice(rows);
        tile[rows.len()..used * dim].fill(0.0);
        let build = Build::pick();
        for p in 0..kp / PANEL {
            let panel = &self.panels[p * dim * PANEL..(p + 1) * dim * PANEL];
            let norms = &self.norms[p * PANEL..(p + 1) * PANEL];
            for t in 0..used / TILE {
                let acc = tile_dots(build, &tile[t * TILE * dim..(t + 1) * TILE * dim], panel);
                for (r, a) in acc.iter().enumerate().take(n.saturating_sub(t * TILE)) {
                    let o = &mut out[(t * TILE + r) * kp + p * PANEL..][..PANEL];
                    for ((o, &nc), &dot) in o.iter_mut().zip(norms).zip(a) {
                        *o = nc - 2.0 * dot;
                    }
                }
            }
        }
    }
}

/// Centres per slab of [`Slabs`]: one AVX2 register.
const LANES: usize = 8;
/// Partial sums per lane in [`Slabs::group_scores`]: dimension `d` goes
/// to partial `d mod PARTIALS`, so that eight additions are in flight.
const PARTIALS: usize = 8;

/// The centres grouped (group after group, each in slabs of [`LANES`]
/// centres stored dimension-major) for the scores of one row against a
/// few groups. A score is `‖c‖² − 2 x·c` as in [`Panels`], the dot product
/// summed in [`PARTIALS`] partials (dimension `d` into partial `d mod 8`,
/// in increasing `d`), added pairwise `((p0+p1)+(p2+p3))+((p4+p5)+(p6+p7))`:
/// at most `⌈D/8⌉ + 4` roundings per product, so the error bound of the
/// scores, taken with `γ_{D+6}`, holds for both kernels.
pub(super) struct Slabs {
    dim: usize,
    /// Slabs of `dim × LANES` values; missing centres are zeros.
    data: Vec<f32>,
    /// Group `g`'s slabs are `slab_start[g]..slab_start[g + 1]`.
    slab_start: Vec<usize>,
    /// `‖c‖²` per slot, as [`Panels`] computes it.
    norms: Vec<f32>,
}

impl Slabs {
    /// Packs the row-major `centroids`, group `g` being
    /// `members[start[g]..start[g + 1]]`.
    pub(super) fn new(centroids: &[f32], dim: usize, members: &[usize], start: &[usize]) -> Slabs {
        let mut slab_start = vec![0usize; start.len()];
        for g in 0..start.len() - 1 {
            slab_start[g + 1] = slab_start[g] + (start[g + 1] - start[g]).div_ceil(LANES);
        }
        let slabs = slab_start[start.len() - 1];
        let mut data = vec![0.0f32; slabs * dim * LANES];
        let mut norms = vec![0.0f32; slabs * LANES];
        for g in 0..start.len() - 1 {
            for (slot, &j) in members[start[g]..start[g + 1]].iter().enumerate() {
                let (b, l) = (slab_start[g] + slot / LANES, slot % LANES);
                let c = &centroids[j * dim..(j + 1) * dim];
                for (d, &v) in c.iter().enumerate() {
                    data[(b * dim + d) * LANES + l] = v;
                }
                norms[b * LANES + l] = c.iter().fold(0.0f32, |s, &v| s + v * v);
            }
        }
        Slabs {
            dim,
            data,
            slab_start,
            norms,
        }
    }

    /// Score slots in all: the scratch size for [`Slabs::group_scores`].
    pub(super) fn slots(&self) -> usize {
        self.norms.len()
    }

    /// The first slot of group `g`.
    pub(super) fn offset(&self, g: usize) -> usize {
        self.slab_start[g] * LANES
    }

    /// The scores of row `x` against group `g`'s centres, in member order,
    /// into `out` (at least the group's slots long).
    pub(super) fn group_scores(&self, x: &[f32], g: usize, out: &mut [f32]) {
        let (dim, build) = (self.dim, Build::pick());
        for (s, b) in (self.slab_start[g]..self.slab_start[g + 1]).enumerate() {
            let dots = slab_dots(build, x, &self.data[b * dim * LANES..(b + 1) * dim * LANES]);
            let norms = &self.norms[b * LANES..(b + 1) * LANES];
            for ((o, &nc), &dot) in out[s * LANES..(s + 1) * LANES]
                .iter_mut()
                .zip(norms)
                .zip(&dots)
            {
                *o = nc - 2.0 * dot;
            }
        }
    }
}

/// `x·c` for one row and the [`LANES`] centres of `slab`.
#[inline]
fn slab_dots(build: Build, x: &[f32], slab: &[f32]) -> [f32; LANES] {
    match build {
        Build::Portable => slab_body(x, slab),
        // SAFETY: `Build::pick` checked that the CPU has the feature.
        #[cfg(target_arch = "x86_64")]
        Build::Avx2 => unsafe { slab_avx2(x, slab) },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        Build::Avx512 => unsafe { slab_avx512(x, slab) },
    }
}

/// `x·c` for the [`TILE`] rows of `tile` and the words of `panel`.
#[inline]
fn tile_dots(build: Build, tile: &[f32], panel: &[f32]) -> [[f32; PANEL]; TILE] {
    match build {
        Build::Portable => dots_body(tile, panel),
        // SAFETY: `Build::pick` checked that the CPU has the feature.
        #[cfg(target_arch = "x86_64")]
        Build::Avx2 => unsafe { dots_avx2(tile, panel) },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        Build::Avx512 => unsafe { dots_avx512(tile, panel) },
    }
}

/// The dot products of a tile and a panel: each `x·c_j` summed in
/// dimension order, the panel's words in the vector lanes.
#[inline(always)]
fn dots_body(tile: &[f32], panel: &[f32]) -> [[f32; PANEL]; TILE] {
    let dim = panel.len() / PANEL;
    debug_assert_eq!(tile.len(), TILE * dim);
    let mut acc = [[0.0f32; PANEL]; TILE];
    for (d, c) in panel.chunks_exact(PANEL).enumerate() {
        let c: &[f32; PANEL] = c.try_into().expect("a panel row has PANEL values");
        for (r, a) in acc.iter_mut().enumerate() {
            let xv = tile[r * dim + d];
            for (s, &cv) in a.iter_mut().zip(c) {
                *s += xv * cv;
            }
        }
    }
    acc
}

/// The dot products of one row and a slab, in the partials of [`Slabs`].
#[inline(always)]
fn slab_body(x: &[f32], slab: &[f32]) -> [f32; LANES] {
    debug_assert_eq!(slab.len(), x.len() * LANES);
    let mut acc = [[0.0f32; LANES]; PARTIALS];
    let mut xs = x.chunks_exact(PARTIALS);
    let mut cs = slab.chunks_exact(PARTIALS * LANES);
    for (xp, cp) in xs.by_ref().zip(cs.by_ref()) {
        for (p, a) in acc.iter_mut().enumerate() {
            let xv = xp[p];
            for (s, &cv) in a.iter_mut().zip(&cp[p * LANES..(p + 1) * LANES]) {
                *s += xv * cv;
            }
        }
    }
    for ((a, &xv), c) in acc
        .iter_mut()
        .zip(xs.remainder())
        .zip(cs.remainder().chunks_exact(LANES))
    {
        for (s, &cv) in a.iter_mut().zip(c) {
            *s += xv * cv;
        }
    }
    let mut out = [0.0f32; LANES];
    for (l, o) in out.iter_mut().enumerate() {
        *o = ((acc[0][l] + acc[1][l]) + (acc[2][l] + acc[3][l]))
            + ((acc[4][l] + acc[5][l]) + (acc[6][l] + acc[7][l]));
    }
    out
}

/// [`slab_body`] compiled for AVX2 (still no FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn slab_avx2(x: &[f32], slab: &[f32]) -> [f32; LANES] {
    slab_body(x, slab)
}

/// [`slab_body`] compiled for AVX-512 (no FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn slab_avx512(x: &[f32], slab: &[f32]) -> [f32; LANES] {
    slab_body(x, slab)
}

/// [`dots_body`] compiled for AVX2 (still no FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn dots_avx2(tile: &[f32], panel: &[f32]) -> [[f32; PANEL]; TILE] {
    dots_body(tile, panel)
}

/// [`dots_body`] compiled for AVX-512 (one register per row; no FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn dots_avx512(tile: &[f32], panel: &[f32]) -> [[f32; PANEL]; TILE] {
    dots_body(tile, panel)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Naive twin: each score by a plain loop in the same operation order.
    fn scores_naive(c: &[f32], dim: usize, x: &[f32]) -> Vec<u32> {
        x.chunks_exact(dim)
            .flat_map(|r| {
                c.chunks_exact(dim).map(move |w| {
                    let nc = w.iter().fold(0.0f32, |s, &v| s + v * v);
                    let dot = r.iter().zip(w).fold(0.0f32, |s, (&a, &b)| s + a * b);
                    (nc - 2.0 * dot).to_bits()
                })
            })
            .collect()
    }

    proptest! {
        #[test]
        fn scores_equal_the_naive_loop(
            seed in any::<u64>(), k in 1usize..40, dim in 1usize..40, n in 0usize..=BLOCK,
        ) {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let c: Vec<f32> = (0..k * dim).map(|_| rng.gen_range(-100f32..100.0)).collect();
            let x: Vec<f32> = (0..n * dim).map(|_| rng.gen_range(-100f32..100.0)).collect();
            let p = Panels::new(&c, dim);
            let (mut tile, mut out) = (vec![0.0; BLOCK * dim], vec![f32::NAN; BLOCK * p.stride()]);
            p.scores(&x, &mut tile, &mut out);
            let fast: Vec<u32> = (0..n)
                .flat_map(|r| out[r * p.stride()..r * p.stride() + k].iter().map(|v| v.to_bits()))
                .collect();
            prop_assert_eq!(fast, scores_naive(&c, dim, &x));
        }
    }

    #[test]
    fn every_kernel_build_gives_the_portable_bits() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let dim = 29;
        let t: Vec<f32> = (0..TILE * dim).map(|_| rng.gen_range(-3f32..3.0)).collect();
        let p: Vec<f32> = (0..PANEL * dim)
            .map(|_| rng.gen_range(-3f32..3.0))
            .collect();
        let bits = |a: [[f32; PANEL]; TILE]| a.map(|r| r.map(f32::to_bits));
        let want = bits(dots_body(&t, &p));
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: checked just above.
                assert_eq!(bits(unsafe { dots_avx2(&t, &p) }), want);
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: checked just above.
                assert_eq!(bits(unsafe { dots_avx512(&t, &p) }), want);
            }
        }
        assert_eq!(bits(tile_dots(Build::pick(), &t, &p)), want);
    }
}
