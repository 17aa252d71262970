//! Exact k-nearest-neighbour search over the reference VLADs: a ball tree,
//! a flat scan and a block-sparse scan, one chosen per map ([`Search`]).
//!
//! The map answers "which reference images look most like this query?" by
//! exact Euclidean k-NN among the reference VLADs. The reference study used
//! scikit-learn's `BallTree(leaf_size=40)`; [`BallTree`] is the same structure and
//! returns the same neighbours as brute force (property-tested).
//!
//! # Overview
//! ```
//! use vpr::index::BallTree;
//! let points = [0.0, 0.0, 1.0, 0.0, 5.0, 5.0]; // three 2-d points
//! let tree = BallTree::build(&points, 2, 40)?;
//! let hits = tree.knn(&[0.9, 0.1], 2);
//! assert_eq!((hits[0].index, hits[1].index), (1, 0));
//! # Ok::<(), vpr::Error>(())
//! ```
//! The tree ([`BallTree`]) is built once and immutable (`Send + Sync`); the
//! per-query buffers live in a [`Searcher`], one per thread, reused across
//! queries (VLFeat's forest/searcher split).
//!
//! # Algorithm
//! **Build** (top down, Omohundro, *Five balloon construction algorithms*,
//! 1989; the variant scikit-learn uses). A node owns a contiguous range of a
//! permutation of the points and the ball that holds them: its centre is the
//! mean of its points (computed in `f64`, stored as `f32`) and its radius the
//! largest distance from the centre to one of them. A node with at most
//! `leaf_size` points, or whose points are all equal, is a leaf. Otherwise
//! its points are split at the median (`⌊m/2⌋` points to the left) of the
//! coordinate with the largest spread `max − min` (ties: lowest coordinate),
//! points ordered by (coordinate value, point index), and both halves are
//! built recursively. Nodes are stored in depth-first (pre-)order.
//!
//! **Search** (depth first, branch and bound). The `k` best candidates so
//! far are kept sorted by (squared distance, point index). A node is visited
//! only if the lower bound `max(0, ‖q − centre‖ − radius)` on the distance of
//! its points can beat the current `k`-th candidate; of two children the one
//! whose centre is nearer is visited first (ties: the left one). Leaves are
//! scanned point by point.
//!
//! # Ties and exactness
//! Distances are computed by one function (the crate's fixed-order squared
//! distance, shared with k-means) for every point, and candidates are ordered by
//! (squared distance, index), so equal distances rank the lower index first
//! and the result equals a brute-force scan of all points, order included.
//! Pruning uses `f32` bounds; to stay exact despite their rounding a node is
//! pruned only when its bound exceeds the `k`-th distance by more than a
//! relative [`PRUNE_SLACK`] of the quantities involved, which can only make
//! the search visit slightly more nodes.
//!
//! # The flat scan, and choosing
//! [`FlatScan`] computes the distance of the query to every point and
//! keeps the `k` best by (squared distance, index): brute force itself, by
//! construction equal to it. Its distances are the same function, compiled
//! for the widest vector unit (see the crate's `distance` module), so both
//! searches return the same neighbours in the same order with the same
//! distances (property-tested against a brute-force twin). [`Search`] holds
//! one or the other; [`Search::auto`] is the measured rule that picks the
//! faster for given points.
//!
//! # Block-sparse vectors
//! A VLAD's word blocks are zero where the image has no descriptor of that
//! word; at 2048 SIFT words and a few hundred descriptors most are.
//! [`SparseScan`] (the `sparse` submodule) stores only the non-zero blocks
//! and computes the same distances bit for bit over them, pruned by an
//! exact bound from the blocks query and reference share;
//! [`Search::auto_sparse`] keeps it when at most [`SPARSE_MAX_DENSITY`] of
//! the blocks are stored. Every [`Search`] owns the one copy of its points
//! ([`Search::row_into`] reads them back), so a map holds its reference
//! vectors once.
//!
//! # Cost
//! Building costs `O(n log n · D)`; a query visits about `log n` nodes when
//! the data are clustered, and degrades gracefully towards brute force
//! (`n · D`) in high dimensions — VLADs of a few hundred images are in the
//! latter regime, where the tree costs little more than a scan.

mod sparse;

#[doc(hidden)]
pub use sparse::{SparseRows, SparseScan};

use crate::distance::{sq_dist, sq_dist_wide};
use crate::error::{Error, Result};

/// scikit-learn's `BallTree` default leaf size, used by the study.
#[doc(hidden)]
pub const LEAF_SIZE: usize = 40;

/// Relative slack of the pruning test (see the module docs); far above the
/// few-ulp rounding of `f32` norms, far below any gap that matters.
#[doc(hidden)]
pub const PRUNE_SLACK: f32 = 1e-4;

/// Marks a leaf in [`Node::left`].
const NO_CHILD: usize = usize::MAX;

/// One ball of the tree.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Node {
    /// First position (in the permutation) of the node's points.
    pub(crate) start: usize,
    /// One past its last position.
    pub(crate) end: usize,
    /// Index of the left child, or [`NO_CHILD`] for a leaf; the right child
    /// follows the left child's subtree.
    pub(crate) left: usize,
    /// Index of the right child (unused for a leaf).
    pub(crate) right: usize,
    /// Largest distance from the centre to one of the node's points.
    pub(crate) radius: f32,
}

/// One neighbour found by a search.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Neighbor {
    /// Index of the point, in the order the points were given to the build.
    pub index: usize,
    /// Euclidean distance to the query.
    pub distance: f32,
}

/// A ball tree over `n` points of `dim` dimensions (immutable once built).
#[doc(hidden)]
#[derive(Clone, Debug, PartialEq)]
pub struct BallTree {
    dim: usize,
    leaf_size: usize,
    /// Points in permutation order, `n × dim`, so leaves are contiguous.
    points: Vec<f32>,
    /// `ids[p]` = original index of the point at position `p`.
    ids: Vec<usize>,
    /// `positions[i]` = position of original point `i` (inverse of `ids`).
    positions: Vec<usize>,
    nodes: Vec<Node>,
    /// Node centres, `nodes.len() × dim`.
    centres: Vec<f32>,
}

impl BallTree {
    /// Builds a tree over the row-major `points` of `dim` columns.
    ///
    /// Fails if `dim` or `leaf_size` is zero, the matrix is ragged or a value
    /// is not finite. Zero points give an empty tree whose searches return
    /// nothing.
    pub fn build(points: &[f32], dim: usize, leaf_size: usize) -> Result<BallTree> {
        if dim == 0 || leaf_size == 0 || !points.len().is_multiple_of(dim) {
            return Err(Error::invalid(format!(
                "ball tree needs dim ≥ 1, leaf size ≥ 1 and a full matrix \
                 (got {} values, dim {dim}, leaf size {leaf_size})",
                points.len()
            )));
        }
        if points.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid("ball tree points hold a non-finite value"));
        }
        let n = points.len() / dim;
        let mut tree = BallTree {
            dim,
            leaf_size,
            points: Vec::new(),
            ids: (0..n).collect(),
            positions: vec![0; n],
            nodes: Vec::new(),
            centres: Vec::new(),
        };
        if n > 0 {
            tree.build_node(points, 0, n);
        }
        for (p, &i) in tree.ids.iter().enumerate() {
            tree.positions[i] = p;
        }
        tree.points = tree
            .ids
            .iter()
            .flat_map(|&i| points[i * dim..(i + 1) * dim].iter().copied())
            .collect();
        Ok(tree)
    }

    /// Builds the node over positions `start..end`; returns its index.
    fn build_node(&mut self, points: &[f32], start: usize, end: usize) -> usize {
        let dim = self.dim;
        let row = |i: usize| &points[i * dim..(i + 1) * dim];
        let mut mean = vec![0.0f64; dim];
        for &i in &self.ids[start..end] {
            for (m, &v) in mean.iter_mut().zip(row(i)) {
                *m += f64::from(v);
            }
        }
        let count = (end - start) as f64;
        let centre: Vec<f32> = mean.iter().map(|m| (m / count) as f32).collect();
        let radius = self.ids[start..end]
            .iter()
            .map(|&i| sq_dist(row(i), &centre).sqrt())
            .fold(0.0f32, f32::max);
        let me = self.nodes.len();
        self.nodes.push(Node {
            start,
            end,
            left: NO_CHILD,
            right: NO_CHILD,
            radius,
        });
        self.centres.extend_from_slice(&centre);
        if end - start <= self.leaf_size {
            return me;
        }
        let mut split = (0, 0.0f32);
        for d in 0..dim {
            let (lo, hi) = self.ids[start..end]
                .iter()
                .map(|&i| points[i * dim + d])
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), v| {
                    (lo.min(v), hi.max(v))
                });
            if hi - lo > split.1 {
                split = (d, hi - lo);
            }
        }
        if split.1 == 0.0 {
            return me;
        }
        let d = split.0;
        let mid = (end - start) / 2;
        self.ids[start..end].select_nth_unstable_by(mid, |&a, &b| {
            points[a * dim + d]
                .total_cmp(&points[b * dim + d])
                .then(a.cmp(&b))
        });
        let left = self.build_node(points, start, start + mid);
        let right = self.build_node(points, start + mid, end);
        self.nodes[me].left = left;
        self.nodes[me].right = right;
        me
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.ids.len()
    }

    /// `true` when the tree holds no point.
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// Dimensions of a point.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The leaf size the tree was built with.
    pub fn leaf_size(&self) -> usize {
        self.leaf_size
    }

    /// Original point `i` (in the order given to the build).
    ///
    /// # Panics
    /// If `i ≥ self.len()`.
    pub fn point(&self, i: usize) -> &[f32] {
        let p = self.positions[i];
        &self.points[p * self.dim..(p + 1) * self.dim]
    }

    /// Heap bytes held: points, centres, permutation and its inverse, nodes.
    pub fn heap_bytes(&self) -> usize {
        4 * (self.points.len() + self.centres.len())
            + 8 * (self.ids.len() + self.positions.len())
            + std::mem::size_of_val(&self.nodes[..])
    }

    /// The point permutation (position → original index).
    pub(crate) fn ids(&self) -> &[usize] {
        &self.ids
    }

    /// The nodes, depth-first.
    pub(crate) fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// The node centres, `nodes × dim`.
    pub(crate) fn centres(&self) -> &[f32] {
        &self.centres
    }

    /// Per-query buffers for searching this tree.
    pub fn searcher(&self) -> Searcher {
        Searcher::default()
    }

    /// The `k` nearest points to `query`, nearest first (ties: lower index
    /// first); fewer if the tree has fewer points. Allocates a [`Searcher`];
    /// use one explicitly to search many queries.
    ///
    /// # Panics
    /// If `query.len() != self.dim()`.
    pub fn knn(&self, query: &[f32], k: usize) -> Vec<Neighbor> {
        self.searcher().knn(self, query, k)
    }
}

/// The mutable state of a search: candidates and the node stack.
#[doc(hidden)]
#[derive(Clone, Debug, Default)]
pub struct Searcher {
    /// (squared distance, original index), sorted, at most `k`.
    best: Vec<(f32, usize)>,
    stack: Vec<usize>,
    /// Distances evaluated by the last search (centres and points).
    evaluations: usize,
}

impl Searcher {
    /// The `k` nearest points of `tree` to `query` (see [`BallTree::knn`]).
    ///
    /// # Panics
    /// If `query.len() != tree.dim()`.
    pub fn knn(&mut self, tree: &BallTree, query: &[f32], k: usize) -> Vec<Neighbor> {
        assert_eq!(query.len(), tree.dim, "query width differs from the tree's");
        self.best.clear();
        self.stack.clear();
        self.evaluations = 0;
        if k == 0 || tree.is_empty() {
            return Vec::new();
        }
        let dim = tree.dim;
        self.stack.push(0);
        while let Some(n) = self.stack.pop() {
            let node = &tree.nodes[n];
            let centre = &tree.centres[n * dim..(n + 1) * dim];
            if self.prunes(query, centre, node.radius, k) {
                continue;
            }
            if node.left == NO_CHILD {
                self.evaluations += node.end - node.start;
                for p in node.start..node.end {
                    let d = sq_dist_wide(query, &tree.points[p * dim..(p + 1) * dim]);
                    offer(&mut self.best, d, tree.ids[p], k);
                }
                continue;
            }
            self.evaluations += 2;
            let dl = sq_dist_wide(query, &tree.centres[node.left * dim..(node.left + 1) * dim]);
            let dr = sq_dist_wide(
                query,
                &tree.centres[node.right * dim..(node.right + 1) * dim],
            );
            // Pushed last = visited first: the nearer child, the left on a tie.
            if dr < dl {
                self.stack.push(node.left);
                self.stack.push(node.right);
            } else {
                self.stack.push(node.right);
                self.stack.push(node.left);
            }
        }
        neighbours(&self.best)
    }

    /// `true` when no point of the ball can enter the `k` best.
    fn prunes(&mut self, query: &[f32], centre: &[f32], radius: f32, k: usize) -> bool {
        if self.best.len() < k {
            return false;
        }
        let worst = self.best[k - 1].0.sqrt();
        self.evaluations += 1;
        let to_centre = sq_dist_wide(query, centre).sqrt();
        let bound = to_centre - radius;
        bound - PRUNE_SLACK * (to_centre + radius + worst) > worst
    }
}

/// Inserts a candidate into `best` (sorted, at most `k ≥ 1`) if it ranks
/// among the `k` best by (squared distance, index).
fn offer(best: &mut Vec<(f32, usize)>, d: f32, index: usize, k: usize) {
    let key = (d, index);
    let less = |a: &(f32, usize), b: &(f32, usize)| a.0 < b.0 || (a.0 == b.0 && a.1 < b.1);
    if best.len() == k && !less(&key, &best[k - 1]) {
        return;
    }
    let pos = best.partition_point(|c| less(c, &key));
    best.insert(pos, key);
    best.truncate(k);
}

/// The candidates as neighbours (square roots of their distances).
fn neighbours(best: &[(f32, usize)]) -> Vec<Neighbor> {
    best.iter()
        .map(|&(d, index)| Neighbor {
            index,
            distance: d.sqrt(),
        })
        .collect()
}

/// Exact k-NN by scanning every point (immutable once built).
#[doc(hidden)]
#[derive(Clone, Debug, PartialEq)]
pub struct FlatScan {
    dim: usize,
    /// `n × dim`, row-major, in the order given.
    points: Vec<f32>,
}

impl FlatScan {
    /// Keeps the row-major `points` of `dim` columns. Fails as
    /// [`BallTree::build`] does on bad input.
    pub fn build(points: &[f32], dim: usize) -> Result<FlatScan> {
        FlatScan::from_vec(points.to_vec(), dim)
    }

    /// [`FlatScan::build`], keeping `points` itself rather than a copy.
    pub fn from_vec(points: Vec<f32>, dim: usize) -> Result<FlatScan> {
        if dim == 0 || !points.len().is_multiple_of(dim) {
            return Err(Error::invalid(format!(
                "flat scan needs dim ≥ 1 and a full matrix (got {} values, dim {dim})",
                points.len()
            )));
        }
        if points.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid("flat scan points hold a non-finite value"));
        }
        Ok(FlatScan { dim, points })
    }

    /// Point `i`.
    ///
    /// # Panics
    /// If `i ≥ self.len()`.
    pub fn point(&self, i: usize) -> &[f32] {
        &self.points[i * self.dim..(i + 1) * self.dim]
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len() / self.dim
    }

    /// `true` when the scan holds no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Dimensions of a point.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The `k` nearest points to `query`, as [`BallTree::knn`] gives them.
    ///
    /// # Panics
    /// If `query.len() != self.dim()`.
    pub fn knn(&self, query: &[f32], k: usize) -> Vec<Neighbor> {
        assert_eq!(query.len(), self.dim, "query width differs from the scan's");
        let mut best = Vec::with_capacity(k.min(self.len()) + 1);
        if k > 0 {
            for (i, p) in self.points.chunks_exact(self.dim).enumerate() {
                offer(&mut best, sq_dist_wide(query, p), i, k);
            }
        }
        neighbours(&best)
    }
}

/// Which exact search a [`Search`] runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SearchKind {
    /// [`BallTree`].
    Tree,
    /// [`FlatScan`].
    Flat,
    /// [`SparseScan`].
    Sparse,
}

/// Probe queries [`Search::auto`] runs through the tree: points spread
/// evenly over the input order.
#[doc(hidden)]
pub const PROBES: usize = 16;

/// [`Search::auto`] keeps the tree when its probes evaluate at most this
/// fraction of the `n` distances a flat scan evaluates (see there).
#[doc(hidden)]
pub const TREE_MAX_COST: f64 = 0.8;

/// [`Search::auto_sparse`] keeps the block-sparse scan when at most this
/// fraction of all blocks is stored (see there).
#[doc(hidden)]
pub const SPARSE_MAX_DENSITY: f64 = 0.5;

/// Neighbours per probe query (the evaluation's ten).
const PROBE_K: usize = 10;

/// An exact k-NN search over fixed points: a ball tree, a flat scan or a
/// block-sparse scan, the same answers (bit for bit) any way. The search
/// owns the one copy of the points; [`Search::row_into`] reads them back.
#[derive(Clone, Debug, PartialEq)]
pub enum Search {
    /// A ball tree.
    Tree(BallTree),
    /// A flat scan.
    Flat(FlatScan),
    /// A block-sparse scan.
    Sparse(SparseScan),
}

impl Search {
    /// The faster dense search over the row-major `points` of `dim` columns, by
    /// a deterministic cost model rather than a clock.
    ///
    /// A ball tree of `leaf_size` is built and [`PROBES`] of the points
    /// (evenly spaced) are searched in it for their ten nearest neighbours,
    /// counting the distances evaluated (to node centres and to points).
    /// The tree is kept when the mean count is at most [`TREE_MAX_COST`]
    /// times `n`, the count of a flat scan; otherwise the flat scan is
    /// (taking `points` itself, so the points are held once).
    ///
    /// Why a count: a tree's evaluation and a flat scan's cost the same
    /// (one pass of the same kernel over `dim` values, memory-bound for
    /// VLADs), and the tree adds its bookkeeping. Measured
    /// (`benches/pipeline.rs`, `search/*`, ten neighbours): on VLAD-like
    /// data whose vectors are nearly orthogonal beyond a few neighbours the
    /// tree prunes nothing and the flat scan is 5–20 % faster at every size
    /// measured (100–6,711 points, 8,192–262,144 dimensions); on data lying
    /// along a smooth path the tree evaluates a few per cent of the points
    /// and wins up to 25-fold from 400 points on. So neither size nor
    /// dimension decides: the data's structure does, and the probes see it.
    /// The count depends on the points only, so the choice is the same on
    /// every machine and thread count.
    pub fn auto(points: Vec<f32>, dim: usize, leaf_size: usize) -> Result<Search> {
        let tree = BallTree::build(&points, dim, leaf_size)?;
        let n = tree.len();
        if n == 0 {
            return Ok(Search::Tree(tree));
        }
        let mut searcher = tree.searcher();
        let probes = PROBES.min(n);
        let mut evaluations = 0usize;
        for p in 0..probes {
            let i = p * n / probes;
            searcher.knn(&tree, &points[i * dim..(i + 1) * dim], PROBE_K);
            evaluations += searcher.evaluations;
        }
        if evaluations as f64 <= TREE_MAX_COST * (probes * n) as f64 {
            Ok(Search::Tree(tree))
        } else {
            drop(tree);
            Ok(Search::Flat(FlatScan::from_vec(points, dim)?))
        }
    }

    /// The search over the vectors of `store`: the block-sparse scan itself
    /// when it stores at most [`SPARSE_MAX_DENSITY`] of all blocks, else
    /// [`Search::auto`] over the vectors made dense.
    ///
    /// Why density: a dense scan reads `D` values a reference, the sparse
    /// one the reference's `ρ·D` (plus index bookkeeping, one block index a
    /// block), and computes over the union of its blocks and the query's,
    /// `< 2ρ·D` values; both are memory-bound on VLADs, so below half
    /// density the sparse scan reads and computes less. The density depends
    /// on the vectors only, so the choice is the same on every machine.
    pub fn auto_sparse(store: SparseScan, leaf_size: usize) -> Result<Search> {
        if store.density() <= SPARSE_MAX_DENSITY {
            return Ok(Search::Sparse(store));
        }
        let dim = store.dim();
        let mut points = vec![0.0f32; store.len() * dim];
        for (t, row) in points.chunks_exact_mut(dim).enumerate() {
            store.row_into(t, row);
        }
        drop(store);
        Search::auto(points, dim, leaf_size)
    }

    /// Builds a search of `kind` over the row-major `points` of `dim`
    /// columns (`leaf_size` is the tree's; `block` the sparse scan's).
    pub fn build(
        points: Vec<f32>,
        dim: usize,
        leaf_size: usize,
        kind: SearchKind,
        block: usize,
    ) -> Result<Search> {
        Ok(match kind {
            SearchKind::Tree => Search::Tree(BallTree::build(&points, dim, leaf_size)?),
            SearchKind::Flat => Search::Flat(FlatScan::from_vec(points, dim)?),
            SearchKind::Sparse => {
                if points.iter().any(|v| !v.is_finite()) {
                    return Err(Error::invalid("sparse scan points hold a non-finite value"));
                }
                let mut s = SparseRows::new(dim, block)?;
                points.chunks_exact(dim).for_each(|r| s.push(r));
                Search::Sparse(s.finish())
            }
        })
    }

    /// Which search this is.
    pub fn kind(&self) -> SearchKind {
        match self {
            Search::Tree(_) => SearchKind::Tree,
            Search::Flat(_) => SearchKind::Flat,
            Search::Sparse(_) => SearchKind::Sparse,
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        match self {
            Search::Tree(t) => t.len(),
            Search::Flat(f) => f.len(),
            Search::Sparse(s) => s.len(),
        }
    }

    /// `true` when the search holds no point.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Dimensions of a point.
    pub fn dim(&self) -> usize {
        match self {
            Search::Tree(t) => t.dim(),
            Search::Flat(f) => f.dim(),
            Search::Sparse(s) => s.dim(),
        }
    }

    /// Writes point `t` (in the order given to the build) into `out`.
    ///
    /// # Panics
    /// If `t ≥ self.len()` or `out.len() != self.dim()`.
    pub fn row_into(&self, t: usize, out: &mut [f32]) {
        match self {
            Search::Tree(tree) => out.copy_from_slice(tree.point(t)),
            Search::Flat(f) => out.copy_from_slice(f.point(t)),
            Search::Sparse(s) => s.row_into(t, out),
        }
    }

    /// Point `t` without a copy, for the dense searches; `None` for the
    /// sparse scan (use [`Search::row_into`]).
    pub fn dense_row(&self, t: usize) -> Option<&[f32]> {
        match self {
            Search::Tree(tree) => Some(tree.point(t)),
            Search::Flat(f) => Some(f.point(t)),
            Search::Sparse(_) => None,
        }
    }

    /// Heap bytes held (the points once, and the search's own structures).
    pub fn heap_bytes(&self) -> usize {
        match self {
            Search::Tree(t) => t.heap_bytes(),
            Search::Flat(f) => 4 * f.points.len(),
            Search::Sparse(s) => s.heap_bytes(),
        }
    }

    /// The `k` nearest points to `query`, nearest first (ties: lower index
    /// first).
    ///
    /// # Panics
    /// If `query` does not have the points' dimensions.
    pub fn knn(&self, query: &[f32], k: usize) -> Vec<Neighbor> {
        match self {
            Search::Tree(t) => t.knn(query, k),
            Search::Flat(f) => f.knn(query, k),
            Search::Sparse(s) => s.knn(query, k),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};

    /// Naive twin of [`Searcher::knn`]: scan every point, sort, take `k`.
    fn brute(points: &[f32], dim: usize, q: &[f32], k: usize) -> Vec<Neighbor> {
        let mut all: Vec<(f32, usize)> = points
            .chunks_exact(dim)
            .enumerate()
            .map(|(i, p)| (sq_dist(q, p), i))
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        all.truncate(k);
        all.into_iter()
            .map(|(d, index)| Neighbor {
                index,
                distance: d.sqrt(),
            })
            .collect()
    }

    fn matrix(dim: usize, max_n: usize) -> impl Strategy<Value = Vec<f32>> {
        // Small integer grids make exact ties common.
        proptest::collection::vec(-3i8..=3, 0..=dim * max_n).prop_map(move |v| {
            v[..v.len() / dim * dim]
                .iter()
                .map(|&x| f32::from(x))
                .collect()
        })
    }

    proptest! {
        #[test]
        fn equals_brute_force(
            dim in 1usize..6,
            seed_points in matrix(5, 300),
            q in proptest::collection::vec(-40i32..=40, 5),
            k in 0usize..15,
            leaf in 1usize..50,
        ) {
            let points: Vec<f32> = seed_points.chunks_exact(5).flat_map(|r| r[..dim].to_vec()).collect();
            let q: Vec<f32> = q[..dim].iter().map(|&v| v as f32 / 10.0).collect();
            let tree = BallTree::build(&points, dim, leaf).unwrap();
            let want = brute(&points, dim, &q, k);
            prop_assert_eq!(tree.knn(&q, k), want.clone());
            prop_assert_eq!(FlatScan::build(&points, dim).unwrap().knn(&q, k), want);
        }

        #[test]
        fn equals_brute_force_on_unit_vectors(
            raw in proptest::collection::vec(-1f32..1f32, 64 * 120..=64 * 120),
            qi in 0usize..120,
        ) {
            // VLAD-like: unit vectors of 64 dimensions, query one of them.
            let mut points = raw;
            for r in points.chunks_exact_mut(64) {
                let n = r.iter().map(|v| v * v).sum::<f32>().sqrt();
                r.iter_mut().for_each(|v| *v /= n);
            }
            let q = points[qi * 64..(qi + 1) * 64].to_vec();
            let want = brute(&points, 64, &q, 10);
            for kind in [SearchKind::Tree, SearchKind::Flat, SearchKind::Sparse] {
                let s = Search::build(points.clone(), 64, 10, kind, 16).unwrap();
                prop_assert_eq!(s.kind(), kind);
                prop_assert_eq!(s.knn(&q, 10), want.clone());
                let mut row = vec![0.0; 64];
                s.row_into(qi, &mut row);
                prop_assert_eq!(&row, &q);
            }
        }
    }

    #[test]
    fn auto_keeps_the_tree_where_it_prunes_and_scans_where_it_cannot() {
        // Points along a line: the tree visits a few leaves.
        let line: Vec<f32> = (0..2000).flat_map(|i| [i as f32, 0.0]).collect();
        assert_eq!(Search::auto(line, 2, 40).unwrap().kind(), SearchKind::Tree);
        // Nearly orthogonal unit vectors: every ball reaches every query.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let dim = 512;
        let mut ortho: Vec<f32> = (0..200 * dim).map(|_| rng.gen_range(-1f32..1.0)).collect();
        for r in ortho.chunks_exact_mut(dim) {
            let n = r.iter().map(|v| v * v).sum::<f32>().sqrt();
            r.iter_mut().for_each(|v| *v /= n);
        }
        let mut sparse = SparseRows::new(dim, 64).unwrap();
        ortho.chunks_exact(dim).for_each(|r| sparse.push(r));
        let sparse = sparse.finish();
        let s = Search::auto(ortho.clone(), dim, 40).unwrap();
        assert_eq!(s.kind(), SearchKind::Flat);
        assert_eq!(s.len(), 200);
        // Dense vectors stay dense; the same vectors with 7 of 8 blocks
        // zeroed are searched sparse.
        assert_eq!(
            Search::auto_sparse(sparse, 40).unwrap().kind(),
            SearchKind::Flat
        );
        let mut thin = SparseRows::new(dim, 64).unwrap();
        for (i, r) in ortho.chunks_exact_mut(dim).enumerate() {
            r.iter_mut()
                .enumerate()
                .filter(|(j, _)| j / 64 != i % 8)
                .for_each(|(_, v)| *v = 0.0);
            thin.push(r);
        }
        let s = Search::auto_sparse(thin.finish(), 40).unwrap();
        assert_eq!(s.kind(), SearchKind::Sparse);
        let q = &ortho[5 * dim..6 * dim];
        assert_eq!(
            s.knn(q, 10),
            FlatScan::build(&ortho, dim).unwrap().knn(q, 10)
        );
        assert!(Search::auto(Vec::new(), 3, 40).unwrap().is_empty());
    }

    #[test]
    fn equal_points_form_one_leaf_and_tie_by_index() {
        let points = vec![1.0f32; 3 * 100];
        let tree = BallTree::build(&points, 3, 4).unwrap();
        assert_eq!(tree.nodes().len(), 1);
        let hits = tree.knn(&[0.0, 0.0, 0.0], 3);
        assert_eq!(
            hits.iter().map(|h| h.index).collect::<Vec<_>>(),
            vec![0, 1, 2]
        );
    }

    #[test]
    fn leaves_respect_the_leaf_size() {
        let points: Vec<f32> = (0..1000).map(|i| ((i * 37) % 101) as f32).collect();
        let tree = BallTree::build(&points, 2, LEAF_SIZE).unwrap();
        for n in tree.nodes() {
            assert!(n.left != NO_CHILD || n.end - n.start <= LEAF_SIZE);
        }
        let mut ids = tree.ids().to_vec();
        ids.sort_unstable();
        assert_eq!(ids, (0..500).collect::<Vec<_>>());
    }

    #[test]
    fn bad_input_is_an_error_and_empty_tree_finds_nothing() {
        assert!(BallTree::build(&[1.0, 2.0, 3.0], 2, 40).is_err());
        assert!(BallTree::build(&[1.0, f32::NAN], 2, 40).is_err());
        assert!(BallTree::build(&[1.0, 2.0], 2, 0).is_err());
        let empty = BallTree::build(&[], 4, 40).unwrap();
        assert!(empty.knn(&[0.0; 4], 5).is_empty());
        assert!(FlatScan::build(&[1.0, 2.0, 3.0], 2).is_err());
        assert!(FlatScan::build(&[1.0, f32::INFINITY], 2).is_err());
        assert!(FlatScan::build(&[], 4)
            .unwrap()
            .knn(&[0.0; 4], 5)
            .is_empty());
    }
}
