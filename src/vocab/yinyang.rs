//! Exact Yinyang bounds for the Lloyd assignment: rows whose nearest centre
//! provably cannot change skip the `k`-word scan, or scan only the groups
//! of centres that could hold a nearer one.
//!
//! # Algorithm
//! Ding, Zhao, Shen, Musuvathi and Mytkowicz, *Yinyang K-Means: A Drop-In
//! Replacement of the Classic K-Means with Consistent Speedup*, ICML 2015:
//! its global and group filters, with every bound made rigorous for the
//! *computed* `f32` distances, so that the assignment is bit for bit that
//! of the one-pair scan (`distance::nearest`).
//!
//! 1. **Groups** (once, from the initial centres): the `k` centres are
//!    clustered into `G = ⌈k / GROUP_SIZE⌉` groups by [`GROUP_ITERS`] plain
//!    Lloyd iterations over the centres, seeded by centres `⌊g k / G⌋`
//!    (Ding et al. use `k / 10` groups and five iterations); empty groups
//!    are dropped. `G` is capped so that the `n × G` bounds stay within
//!    [`MAX_BOUNDS`] values.
//! 2. **Bounds**: for every row `x` with label `a`, one lower bound per
//!    group, `l_g ≤ min_{j ∈ g, j ≠ a} ‖x − c_j‖` (exact real distances),
//!    kept in `f32`, rounded down.
//! 3. **Drift**: after the centres move, `δ_j ≥ ‖c_j' − c_j‖` (summed in
//!    `f64`, widened by [`F64_MARGIN`], rounded up) and
//!    `Δ_g = max_{j∈g} δ_j`; by the triangle inequality `l_g − Δ_g` bounds
//!    the new distances from below (its `f32` difference is shrunk by
//!    `1 − 2⁻²²` so that it stays below the exact one).
//! 4. **Global filter**: the row's [`sq_dist`] to its old centre, `s_a`, is
//!    computed (it is needed anyway for the inertia and the relocation of
//!    empty clusters: one `D`-operation per row). A group is *excluded*
//!    when `l_g > L*`, `L*² ≥ (s_a + η) / (1 − γ)` (rounded up); the row
//!    keeps `a` and `s_a`, looking at no other word, when every group is.
//! 5. **Group filter**: otherwise the row is scored by the one-row grouped
//!    kernel ([`super::scores`]'s `Slabs`) against the centres of the groups
//!    not excluded and of `a`'s own group, if they are at most
//!    [`RESTRICTED_MAX`] of the words; the nearest of them is picked
//!    exactly (every centre within the rounding window of the best score
//!    re-checked by [`sq_dist`], the lowest index on a tie), and those
//!    groups' bounds are renewed from the scores,
//!    `l_g = √(min_{j∈g, j≠a'} e_j + X − E)`; the other bounds stay.
//! 6. **Full rescan**: rows with more groups left (all rows at the first
//!    step) are gathered into blocks and scored by the blocked kernel
//!    against every word; the pick and the bounds as in step 5.
//!
//! Ding et al.'s third filter (per centre within a scanned group) is not
//! used: the grouped kernel scores a group's centres eight at a time.
//!
//! # Why it is exact
//! `u = 2⁻²⁴`, `γ = γ_{D+6}` (Higham's `γ_n = n u / (1 − n u)`), `t_j` the
//! exact `‖x − c_j‖²`, `s_j` its [`sq_dist`]. Every term of [`sq_dist`] is
//! non-negative and passes through at most `D/8 + 6` roundings, so
//! `(1 − γ) t_j − η ≤ s_j ≤ (1 + γ) t_j + η`, `η = (4D + 16) · 2⁻¹⁴⁹`
//! covering gradual underflow. For a centre `j ≠ a` of an excluded group,
//! `s_j ≥ (1 − γ) t_j − η ≥ (1 − γ) l_g² − η > s_a`. So when every group is
//! excluded, `a` is the unique minimum of the computed distances, which is
//! what the one-pair scan returns, with `s_a`; otherwise the minimum lies
//! in the scanned groups (`a`'s among them), strictly below every excluded
//! centre, and the exact pick among the scanned centres finds it, ties
//! included. Both kernels' scores obey `|e_j − (t_j − X)| ≤ γ (X + 2C)`
//! (`distance::Words` derives it for the blocked order; the grouped order
//! has at most `⌈D/8⌉ + 5` roundings per term), so `E = 4 γ (X + 2C) + η`
//! (the factor 4 covering the `f64` evaluation) keeps the renewed bounds
//! below the true distances, and the pick is `distance::Words`'s, proved
//! there for any set of candidates. A set of centres or rows for which a
//! sum could overflow (`2 (X + C) ≥ f32::MAX / 2`, or a non-finite value) is
//! assigned by the crate's blocked kernel instead, and the bounds are
//! rebuilt at the next step.
//!
//! # Determinism
//! Every row's result (label, distance, bounds, and which path it takes)
//! depends on that row, its bounds and the centres only; blocks of
//! [`CHUNK_ROWS`] rows run in parallel, so everything is the same on any
//! thread count. The labels and distances are the one-pair scan's in any
//! case.

use super::scores::{Panels, Slabs, BLOCK};
use super::CHUNK_ROWS;
use crate::distance::{gamma, nearest, sq_dist, Words, UNDERFLOW_SLACK};
use rayon::prelude::*;

/// Centres per group: Ding et al.'s `G = k / 10`.
pub(super) const GROUP_SIZE: usize = 10;
/// Lloyd iterations that group the centres (Ding et al.: five).
const GROUP_ITERS: usize = 5;
/// A row that fails the global filter is scored against the centres of
/// the groups it cannot exclude by the one-row kernel while they are at
/// most this fraction (numerator, denominator) of the `k` words, and by
/// the blocked kernel against all of them otherwise.
const RESTRICTED_MAX: (usize, usize) = (1, 4);
/// Cap on the stored lower bounds, `n × G` values of `f32` (128 MiB).
const MAX_BOUNDS: usize = 1 << 25;
/// Relative widening of every `f64` bound computation, `2⁻⁴⁰`, far above
/// the `f64` rounding of the sums involved (`≤ 2⁻⁵³ · (D + 4)` relative).
const F64_MARGIN: f64 = 9.094947017729282e-13;

/// The bounds of every row, carried from one assignment to the next.
pub(super) struct Yinyang {
    dim: usize,
    /// The group of every centre.
    group: Vec<usize>,
    groups: usize,
    /// The centres in group order (increasing index within a group).
    members: Vec<usize>,
    /// Group `g`'s centres are `members[start[g]..start[g + 1]]`.
    start: Vec<usize>,
    /// `n × groups` lower bounds on the distances (not squared).
    lower: Vec<f32>,
    /// The centres the bounds hold for; `None` before the first full scan
    /// and after an iteration that fell back to the plain kernel.
    prev: Option<Vec<f32>>,
    /// `max_i ‖x_i‖²` (infinite if a value is not finite).
    max_row_norm: f64,
}

/// What one block's rows need, shared by every block.
struct Step<'a> {
    dim: usize,
    k: usize,
    groups: usize,
    group: &'a [usize],
    members: &'a [usize],
    start: &'a [usize],
    centroids: &'a [f32],
    panels: &'a Panels,
    slabs: &'a Slabs,
    /// `Δ_g` per group, when the bounds are valid.
    drift: Option<&'a [f32]>,
    /// `γ_{D+6}`.
    gamma: f64,
    /// `η`, the underflow slack of a sum of `D` squares.
    eta: f64,
}

impl Yinyang {
    /// Groups the initial `centroids` into at most `max_groups` groups
    /// (capped by [`MAX_BOUNDS`]) for the `n` rows of `x`.
    pub(super) fn new(x: &[f32], dim: usize, centroids: &[f32], max_groups: usize) -> Yinyang {
        let n = x.len() / dim;
        let cap = (MAX_BOUNDS / n.max(1)).max(1);
        let (group, groups) = group_centres(centroids, dim, max_groups.clamp(1, cap));
        let max_row_norm = x
            .par_chunks(dim)
            .map(|r| {
                if r.iter().all(|v| v.is_finite()) {
                    r.iter().map(|&v| f64::from(v) * f64::from(v)).sum()
                } else {
                    f64::INFINITY
                }
            })
            .reduce(|| 0.0, f64::max);
        let mut members: Vec<usize> = (0..group.len()).collect();
        members.sort_by_key(|&j| group[j]);
        let mut start = vec![0usize; groups + 1];
        for &g in &group {
            start[g + 1] += 1;
        }
        for g in 0..groups {
            start[g + 1] += start[g];
        }
        Yinyang {
            dim,
            group,
            groups,
            members,
            start,
            lower: vec![0.0; n * groups],
            prev: None,
            max_row_norm,
        }
    }

    /// Assigns every row of `x` to its nearest centre, exactly as the
    /// one-pair scan does (label and [`sq_dist`]); `labels` must hold the
    /// previous assignment's labels. Returns the work done.
    pub(super) fn assign(
        &mut self,
        x: &[f32],
        centroids: &[f32],
        labels: &mut [usize],
        dists: &mut [f32],
    ) -> Work {
        let dim = self.dim;
        let panels = Panels::new(centroids, dim);
        // `false` for NaN too.
        let fits = 2.0 * (self.max_row_norm + panels.max_norm) < f64::from(f32::MAX) / 2.0;
        if !fits {
            self.prev = None;
            return assign_plain(x, dim, centroids, labels, dists);
        }
        let drift = self
            .prev
            .as_deref()
            .map(|p| group_drift(p, centroids, dim, &self.group, self.groups));
        let slabs = Slabs::new(centroids, dim, &self.members, &self.start);
        let step = Step {
            dim,
            k: centroids.len() / dim,
            groups: self.groups,
            group: &self.group,
            members: &self.members,
            start: &self.start,
            centroids,
            panels: &panels,
            slabs: &slabs,
            drift: drift.as_deref(),
            gamma: gamma(dim + 6),
            eta: (4 * dim + 16) as f64 * UNDERFLOW_SLACK,
        };
        let work = labels
            .par_chunks_mut(CHUNK_ROWS)
            .zip(dists.par_chunks_mut(CHUNK_ROWS))
            .zip(self.lower.par_chunks_mut(CHUNK_ROWS * self.groups))
            .zip(x.par_chunks(CHUNK_ROWS * dim))
            .map(|(((l, d), lower), rows)| step.block(rows, l, d, lower))
            .sum();
        self.prev = Some(centroids.to_vec());
        work
    }
}

impl Step<'_> {
    /// The smallest lower bound `L*` on the distances to some centres for
    /// which `l > L*` proves that each of their [`sq_dist`]s exceeds `s`:
    /// `L*² ≥ (s + η) / (1 − γ)`, rounded up (module docs).
    fn beaten_below(&self, s: f32) -> f32 {
        let t = (f64::from(s) + self.eta) / ((1.0 - self.gamma) * (1.0 - F64_MARGIN));
        up_f32(t.sqrt() * (1.0 + F64_MARGIN))
    }

    /// Steps 3 to 6 for one block of rows.
    fn block(
        &self,
        rows: &[f32],
        labels: &mut [usize],
        dists: &mut [f32],
        lower: &mut [f32],
    ) -> Work {
        let (dim, g) = (self.dim, self.groups);
        let mut work = Work::default();
        let mut full: Vec<usize> = Vec::new();
        let mut picked: Vec<usize> = Vec::with_capacity(g);
        let mut e = vec![0.0f32; self.slabs.slots()];
        match self.drift {
            None => full = (0..labels.len()).collect(),
            Some(drift) => {
                for (i, x) in rows.chunks_exact(dim).enumerate() {
                    let a = labels[i];
                    let s = sq_dist(x, &self.centroids[a * dim..(a + 1) * dim]);
                    let lw = &mut lower[i * g..(i + 1) * g];
                    let mut low = f32::INFINITY;
                    for (l, &dg) in lw.iter_mut().zip(drift) {
                        *l = shrink(*l - dg);
                        low = low.min(*l);
                    }
                    let beaten = self.beaten_below(s);
                    if low > beaten {
                        dists[i] = s;
                        continue;
                    }
                    work.rows += 1;
                    picked.clear();
                    let mut size = 0;
                    for (gi, &l) in lw.iter().enumerate() {
                        if gi == self.group[a] || l <= beaten {
                            picked.push(gi);
                            size += self.start[gi + 1] - self.start[gi];
                        }
                    }
                    if size * RESTRICTED_MAX.1 > self.k * RESTRICTED_MAX.0 {
                        full.push(i);
                    } else {
                        work.scores += size;
                        (labels[i], dists[i]) = self.restricted(x, &picked, lw, &mut e);
                    }
                }
            }
        }
        if self.drift.is_none() {
            work.rows += full.len();
        }
        work.scores += full.len() * self.k;
        let kp = self.panels.stride();
        let mut gathered = vec![0.0f32; BLOCK * dim];
        let mut tile = vec![0.0f32; BLOCK * dim];
        let mut e = vec![0.0f32; BLOCK * kp];
        for chunk in full.chunks(BLOCK) {
            for (r, &i) in chunk.iter().enumerate() {
                gathered[r * dim..(r + 1) * dim].copy_from_slice(&rows[i * dim..(i + 1) * dim]);
            }
            self.panels
                .scores(&gathered[..chunk.len() * dim], &mut tile, &mut e);
            for (r, &i) in chunk.iter().enumerate() {
                let x = &rows[i * dim..(i + 1) * dim];
                let (j, s) = self.rescan(
                    x,
                    &e[r * kp..r * kp + self.k],
                    &mut lower[i * g..(i + 1) * g],
                );
                labels[i] = j;
                dists[i] = s;
            }
        }
        work
    }

    /// `‖x‖²` in `f64`, and the slack `E` of the lower bounds from scores.
    fn norm_and_slack(&self, x: &[f32]) -> (f64, f64) {
        let xx: f64 = x.iter().map(|&v| f64::from(v) * f64::from(v)).sum();
        (
            xx,
            4.0 * self.gamma * (xx + 2.0 * self.panels.max_norm) + self.eta,
        )
    }

    /// The rounding window of the exact pick (`distance::Words`'s).
    fn window(&self, xx: f64) -> f64 {
        16.0 * self.gamma * (xx + self.panels.max_norm)
            + (4 * self.dim + 16) as f64 * UNDERFLOW_SLACK
    }

    /// Step 6 for one row with the scores `e` of every word: the exact
    /// nearest word and its [`sq_dist`], and new bounds in `lower`.
    fn rescan(&self, x: &[f32], e: &[f32], lower: &mut [f32]) -> (usize, f32) {
        let (xx, slack) = self.norm_and_slack(x);
        let m = e.iter().copied().fold(f32::INFINITY, f32::min);
        let threshold = f64::from(m) + self.window(xx);
        let mut best = (0, f32::INFINITY);
        for (j, &v) in e.iter().enumerate() {
            if f64::from(v) <= threshold {
                let d = sq_dist(x, &self.centroids[j * self.dim..(j + 1) * self.dim]);
                if d < best.1 {
                    best = (j, d);
                }
            }
        }
        for (gi, l) in lower.iter_mut().enumerate() {
            let near = self.members[self.start[gi]..self.start[gi + 1]]
                .iter()
                .filter(|&&j| j != best.0)
                .map(|&j| e[j])
                .fold(f32::INFINITY, f32::min);
            *l = bound(near, xx, slack);
        }
        best
    }

    /// Step 5 for one row: scores of the centres of the `picked` groups
    /// only (`e` is scratch of [`Slabs::slots`]), the exact nearest among
    /// them, and new bounds for those groups in `lower`.
    fn restricted(
        &self,
        x: &[f32],
        picked: &[usize],
        lower: &mut [f32],
        e: &mut [f32],
    ) -> (usize, f32) {
        let (xx, slack) = self.norm_and_slack(x);
        let mut m = f32::INFINITY;
        for &gi in picked {
            let (o, n) = (self.slabs.offset(gi), self.start[gi + 1] - self.start[gi]);
            self.slabs.group_scores(x, gi, &mut e[o..]);
            m = e[o..o + n].iter().copied().fold(m, f32::min);
        }
        let threshold = f64::from(m) + self.window(xx);
        let mut best = (usize::MAX, f32::INFINITY);
        for &gi in picked {
            let ids = &self.members[self.start[gi]..self.start[gi + 1]];
            for (&j, &v) in ids.iter().zip(&e[self.slabs.offset(gi)..]) {
                if f64::from(v) <= threshold {
                    let d = sq_dist(x, &self.centroids[j * self.dim..(j + 1) * self.dim]);
                    if d < best.1 || (d == best.1 && j < best.0) {
                        best = (j, d);
                    }
                }
            }
        }
        for &gi in picked {
            let ids = &self.members[self.start[gi]..self.start[gi + 1]];
            let near = ids
                .iter()
                .zip(&e[self.slabs.offset(gi)..])
                .filter(|(&j, _)| j != best.0)
                .map(|(_, &v)| v)
                .fold(f32::INFINITY, f32::min);
            lower[gi] = bound(near, xx, slack);
        }
        best
    }
}

/// Every row's nearest centre and its distance by the blocked kernel alone,
/// rows in blocks of [`CHUNK_ROWS`]; the work is every row–word score. The
/// plain Lloyd iteration (`lloyd`) and the overflow fallback above both
/// use it.
pub(super) fn assign_plain(
    x: &[f32],
    dim: usize,
    centroids: &[f32],
    labels: &mut [usize],
    dists: &mut [f32],
) -> Work {
    let words = Words::new(centroids.to_vec(), dim);
    labels
        .par_chunks_mut(CHUNK_ROWS)
        .zip(dists.par_chunks_mut(CHUNK_ROWS))
        .zip(x.par_chunks(CHUNK_ROWS * dim))
        .for_each(|((l, d), rows)| words.assign(rows, l, d));
    Work {
        rows: labels.len(),
        scores: labels.len() * (centroids.len() / dim),
    }
}

/// Work done by an assignment, for the measurements in the module docs.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Work {
    /// Rows that failed the global filter.
    pub(super) rows: usize,
    /// Scores computed (row–centre pairs).
    pub(super) scores: usize,
}

impl std::iter::Sum for Work {
    fn sum<I: Iterator<Item = Work>>(iter: I) -> Work {
        iter.fold(Work::default(), |a, b| Work {
            rows: a.rows + b.rows,
            scores: a.scores + b.scores,
        })
    }
}

/// The lower bound on the distances to centres whose smallest score is
/// `near` (`+∞` for none), for a row of norm `xx` and slack `slack`.
fn bound(near: f32, xx: f64, slack: f64) -> f32 {
    if near.is_finite() {
        let t = (f64::from(near) + xx - slack) * (1.0 - F64_MARGIN);
        down_f32(t.max(0.0).sqrt())
    } else {
        f32::INFINITY
    }
}

/// `v` rounded down to `f32`, and `0` for a negative `v` (a distance is
/// never below `0`); `+∞` stays `+∞`.
pub(super) fn down_f32(v: f64) -> f32 {
    if v <= 0.0 {
        return 0.0;
    }
    let v = v * (1.0 - F64_MARGIN);
    let f = v as f32;
    if f64::from(f) > v {
        f.next_down()
    } else {
        f
    }
}

/// `v` rounded up to `f32`.
pub(super) fn up_f32(v: f64) -> f32 {
    let f = v as f32;
    if f64::from(f) < v {
        f.next_up()
    } else {
        f
    }
}

/// `2⁻²² ` below one: [`shrink`]'s factor.
const SHRINK: f32 = 1.0 - 2.384_185_8e-7;

/// A lower bound on `l − Δ` from its rounded `f32` difference `v`: the
/// difference is within a relative `2⁻²⁴` of the exact one (exact when
/// subnormal), so `v · (1 − 2⁻²²)`, rounded, stays below it; clamped at
/// `0`. Branch-free, so the per-row update of the bounds vectorises.
#[inline]
fn shrink(v: f32) -> f32 {
    (v * SHRINK).max(0.0)
}

/// `Δ_g`, an upper bound on the largest move of a centre of group `g`
/// from `old` to `new`, rounded up to `f32`.
fn group_drift(old: &[f32], new: &[f32], dim: usize, group: &[usize], groups: usize) -> Vec<f32> {
    let mut drift = vec![0.0f32; groups];
    for ((a, b), &g) in old.chunks_exact(dim).zip(new.chunks_exact(dim)).zip(group) {
        let d2: f64 = a
            .iter()
            .zip(b)
            .map(|(&p, &q)| (f64::from(p) - f64::from(q)).powi(2))
            .sum();
        drift[g] = drift[g].max(up_f32(d2.sqrt() * (1.0 + F64_MARGIN)));
    }
    drift
}

/// Step 1: the group of every centre and the number of (non-empty) groups.
fn group_centres(centroids: &[f32], dim: usize, groups: usize) -> (Vec<usize>, usize) {
    let k = centroids.len() / dim;
    let groups = groups.min(k);
    let mut seeds: Vec<f32> = (0..groups)
        .flat_map(|g| centroids[g * k / groups * dim..][..dim].iter().copied())
        .collect();
    let mut group = vec![0usize; k];
    for it in 0..=GROUP_ITERS {
        for (g, c) in group.iter_mut().zip(centroids.chunks_exact(dim)) {
            *g = nearest(&seeds, dim, c).0;
        }
        if it == GROUP_ITERS {
            break;
        }
        let mut sums = vec![0.0f64; groups * dim];
        let mut counts = vec![0usize; groups];
        for (&g, c) in group.iter().zip(centroids.chunks_exact(dim)) {
            counts[g] += 1;
            for (s, &v) in sums[g * dim..(g + 1) * dim].iter_mut().zip(c) {
                *s += f64::from(v);
            }
        }
        for g in (0..groups).filter(|&g| counts[g] > 0) {
            for (c, &s) in seeds[g * dim..(g + 1) * dim]
                .iter_mut()
                .zip(&sums[g * dim..])
            {
                *c = (s / counts[g] as f64) as f32;
            }
        }
    }
    let mut renumber = vec![usize::MAX; groups];
    let mut used = 0;
    for g in group.iter_mut() {
        if renumber[*g] == usize::MAX {
            renumber[*g] = used;
            used += 1;
        }
        *g = renumber[*g];
    }
    (group, used)
}
