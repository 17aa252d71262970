//! Lloyd iterations and the centre update with empty-cluster relocation.
//!
//! # Algorithm
//! Each iteration assigns every row to its nearest centre (`k` squared
//! distances per row, ties to the lowest index), sums the inertia, tests
//! convergence, and moves each centre to the mean of its rows ([`update`]).
//!
//! # Parallelism
//! Rows are processed in blocks of [`CHUNK_ROWS`]; the assignment is per
//! row, the cluster sums per block in `f64`, combined in block order, so the
//! result does not depend on the thread count.
//!
//! # Acceleration tried and rejected
//! Hamerly's bounds (*Making k-means even faster*, SDM 2010), made exact by
//! widening every bound by a relative 10⁻⁴, gave bit-identical centres but
//! skipped only about 30 % of the rows on 32-dimensional byte descriptors
//! with 256 words (uniform and clustered test data alike: with many words
//! per natural cluster, the gap to the second-nearest word is small), and
//! ran slower than the plain scan. Plain Lloyd is kept.

use super::{det_sum, KMeansParams, CHUNK_ROWS};
use crate::distance::Words;
use rayon::prelude::*;

/// Per-block cluster sums: `k × dim` sums and `k` counts, in `f64`.
struct BlockSums {
    sums: Vec<f64>,
    counts: Vec<u64>,
}

/// Lloyd iterations from `centroids` (updated in place); returns
/// (assignment steps, final inertia, relocated empty clusters).
pub(crate) fn lloyd(
    x: &[f32],
    dim: usize,
    centroids: &mut [f32],
    params: &KMeansParams,
) -> (usize, f64, usize) {
    let n = x.len() / dim;
    let mut labels = vec![0usize; n];
    let mut dists = vec![0f32; n];
    let mut prev = f64::INFINITY;
    let mut relocated = 0;
    for iter in 1..=params.max_iter {
        let words = Words::new(centroids.to_vec(), dim);
        labels
            .par_chunks_mut(CHUNK_ROWS)
            .zip(dists.par_chunks_mut(CHUNK_ROWS))
            .zip(x.par_chunks(CHUNK_ROWS * dim))
            .for_each(|((l, d), rows)| words.assign(rows, l, d));
        let inertia = det_sum(&dists);
        let converged =
            inertia == 0.0 || (prev.is_finite() && (prev - inertia) / prev < params.tol);
        if converged || iter == params.max_iter {
            return (iter, inertia, relocated);
        }
        prev = inertia;
        relocated += update(x, dim, &labels, &dists, centroids);
    }
    unreachable!("the loop returns at iter == max_iter ≥ 1");
}

/// Moves each centre to the mean of its rows, relocating empty clusters
/// (see the module docs). Returns the number of relocated clusters.
fn update(x: &[f32], dim: usize, labels: &[usize], dists: &[f32], centroids: &mut [f32]) -> usize {
    let k = centroids.len() / dim;
    let blocks: Vec<BlockSums> = labels
        .par_chunks(CHUNK_ROWS)
        .zip(x.par_chunks(CHUNK_ROWS * dim))
        .map(|(l, rows)| {
            let mut b = BlockSums {
                sums: vec![0.0; k * dim],
                counts: vec![0; k],
            };
            for (&j, r) in l.iter().zip(rows.chunks_exact(dim)) {
                b.counts[j] += 1;
                for (s, &v) in b.sums[j * dim..(j + 1) * dim].iter_mut().zip(r) {
                    *s += f64::from(v);
                }
            }
            b
        })
        .collect();
    let mut sums = vec![0.0f64; k * dim];
    let mut counts = vec![0u64; k];
    for b in &blocks {
        for (s, v) in sums.iter_mut().zip(&b.sums) {
            *s += v;
        }
        for (c, v) in counts.iter_mut().zip(&b.counts) {
            *c += v;
        }
    }
    let empty: Vec<usize> = (0..k).filter(|&j| counts[j] == 0).collect();
    if !empty.is_empty() {
        // Farthest rows first, ties to the lowest row index; a row is taken
        // only from a cluster that keeps at least one other row, so no
        // relocation empties another cluster (Σ counts = n ≥ k guarantees one).
        let mut far: Vec<usize> = (0..labels.len()).collect();
        far.sort_by(|&a, &b| dists[b].total_cmp(&dists[a]).then(a.cmp(&b)));
        let mut cursor = far.into_iter();
        for &j in &empty {
            let row = cursor
                .by_ref()
                .find(|&row| counts[labels[row]] > 1)
                .expect("n ≥ k leaves a cluster with two rows while one is empty");
            let r = &x[row * dim..(row + 1) * dim];
            let old = labels[row];
            counts[old] -= 1;
            for (s, &v) in sums[old * dim..(old + 1) * dim].iter_mut().zip(r) {
                *s -= f64::from(v);
            }
            counts[j] = 1;
            for (s, &v) in sums[j * dim..(j + 1) * dim].iter_mut().zip(r) {
                *s = f64::from(v);
            }
        }
    }
    for j in 0..k {
        if counts[j] > 0 {
            let inv = counts[j] as f64;
            for (c, &s) in centroids[j * dim..(j + 1) * dim]
                .iter_mut()
                .zip(&sums[j * dim..(j + 1) * dim])
            {
                *c = (s / inv) as f32;
            }
        }
    }
    empty.len()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_clusters_are_relocated_to_the_farthest_row() {
        // Centres 0, 100, 11: the middle one gets no row. The farthest rows
        // (distance 1) are 1, 2 and 4; row 1 is the lowest and its cluster
        // keeps row 0, so the empty centre moves onto row 1.
        let x = [0.0f32, 1.0, 10.0, 11.0, 12.0];
        let mut c = [0.0f32, 100.0, 11.0];
        let labels = [0, 0, 2, 2, 2];
        let dists = [0.0, 1.0, 1.0, 0.0, 1.0];
        assert_eq!(update(&x, 1, &labels, &dists, &mut c), 1);
        assert_eq!(c, [0.0, 1.0, 11.0]);
    }
}
