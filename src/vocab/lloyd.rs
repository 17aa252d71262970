//! Lloyd iterations and the centre update with empty-cluster relocation.
//!
//! # Algorithm
//! Each iteration assigns every row to its nearest centre (ties to the
//! lowest index), sums the inertia, tests convergence, and moves each centre
//! to the mean of its rows ([`update`]). The assignment is exactly the
//! one-pair scan's (labels and `f32` distances, bit for bit), by one of:
//!
//! - the crate's blocked nearest-word kernel (the centres packed once per
//!   iteration) for fewer than [`BOUNDS_MIN_WORDS`] words;
//! - Yinyang bounds ([`super::yinyang`]) from [`BOUNDS_MIN_WORDS`] words on:
//!   per row one lower bound per group of about ten centres, carried across
//!   iterations and widened by a proven rounding margin, so that a row
//!   scores only the groups that could hold a nearer centre.
//!
//! Either way the centres are those of plain Lloyd's. The naive twin in the
//! tests is the one-pair scan with the update as it was before its counting
//! sort, and property tests compare centres, iterations, inertia and
//! relocations bit for bit on both paths, random and adversarial data.
//!
//! # When the bounds are used
//! Measured with the timing tool below (2 threads, the machine shared, so
//! CPU seconds vary by ±30 % from run to run; figures in
//! `benches/BENCHMARKS.md`, "k-means: exact Yinyang bounds"):
//!
//! - 2048 SIFT words on 100,000 descriptors: the bounds score 62 % of the
//!   row–word pairs at the second iteration, 14 % at the sixth and 3–5 %
//!   from the twentieth on (4.2 iterations' worth over 26), and the Lloyd
//!   part takes about 60 % of the CPU time of the blocked kernel alone
//!   (≈ 19 s against ≈ 31 s, seeding excluded). Rows wholly skipped by the global filter stay few (0–8 %):
//!   most rows rescan a handful of groups.
//! - ORB's 256 words on 52,411 descriptors of 32 bytes, 35 iterations:
//!   skip rates 15–36 % of the rows, 8–30 % of the pairs scored after the
//!   fifth iteration; 1.5–1.6 s CPU against 1.9 s.
//!
//! Hence the bounds from [`BOUNDS_MIN_WORDS`] = 256 words (the smallest
//! default dictionary) on; smaller dictionaries, not measured, keep the
//! blocked kernel alone.
//!
//! # Parallelism
//! Rows are processed in blocks of [`CHUNK_ROWS`]; the assignment is per
//! row; a cluster's sum is taken per block in `f64` and the block sums
//! are added in block order, so the result does not depend on the thread
//! count.

use super::yinyang::{assign_plain, Work, Yinyang, GROUP_SIZE};
use super::{det_sum, KMeansParams, CHUNK_ROWS};
use rayon::prelude::*;

/// Fewest words for which the iterations use the bounds (see the module
/// docs for the measurement behind it).
const BOUNDS_MIN_WORDS: usize = 256;

/// What a run of [`iterate`] did.
struct Run {
    iterations: usize,
    inertia: f64,
    relocated: usize,
    /// Work of every assignment step (read by the tests and the timing
    /// tool, which report the skip rates).
    #[cfg_attr(not(test), allow(dead_code))]
    work: Vec<Work>,
}

/// Lloyd iterations from `centroids` (updated in place); returns
/// (assignment steps, final inertia, relocated empty clusters).
pub(crate) fn lloyd(
    x: &[f32],
    dim: usize,
    centroids: &mut [f32],
    params: &KMeansParams,
) -> (usize, f64, usize) {
    let k = centroids.len() / dim;
    let groups = (k >= BOUNDS_MIN_WORDS).then(|| k.div_ceil(GROUP_SIZE));
    let r = iterate(x, dim, centroids, params, groups);
    (r.iterations, r.inertia, r.relocated)
}

/// Lloyd iterations, by the plain blocked kernel (`groups = None`) or with
/// Yinyang bounds over at most `groups` groups of centres: the same
/// labels, distances and hence centres either way.
fn iterate(
    x: &[f32],
    dim: usize,
    centroids: &mut [f32],
    params: &KMeansParams,
    groups: Option<usize>,
) -> Run {
    let n = x.len() / dim;
    let mut labels = vec![0usize; n];
    let mut dists = vec![0f32; n];
    let mut prev = f64::INFINITY;
    let mut relocated = 0;
    let mut bounds = groups.map(|g| Yinyang::new(x, dim, centroids, g));
    let mut work = Vec::new();
    for iter in 1..=params.max_iter {
        work.push(match bounds.as_mut() {
            Some(b) => b.assign(x, centroids, &mut labels, &mut dists),
            None => assign_plain(x, dim, centroids, &mut labels, &mut dists),
        });
        let inertia = det_sum(&dists);
        let converged =
            inertia == 0.0 || (prev.is_finite() && (prev - inertia) / prev < params.tol);
        if converged || iter == params.max_iter {
            return Run {
                iterations: iter,
                inertia,
                relocated,
                work,
            };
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
    // The rows of every cluster in row order (a counting sort), then every
    // cluster's sum over them, clusters in parallel: per block of
    // CHUNK_ROWS rows a partial from 0 in row order, the partials added to
    // the total in block order. That is the arithmetic of summing each
    // block's clusters and then the blocks, minus the additions of 0 for
    // blocks without a row of the cluster, which change nothing (a sum
    // started from +0 is never −0): the same bits on any thread count.
    let mut counts = vec![0u64; k];
    for &j in labels {
        counts[j] += 1;
    }
    let mut start = vec![0usize; k + 1];
    for j in 0..k {
        start[j + 1] = start[j] + counts[j] as usize;
    }
    let mut order = vec![0usize; labels.len()];
    let mut next = start.clone();
    for (i, &j) in labels.iter().enumerate() {
        order[next[j]] = i;
        next[j] += 1;
    }
    let mut sums = vec![0.0f64; k * dim];
    sums.par_chunks_mut(dim).enumerate().for_each(|(j, total)| {
        let mut partial = vec![0.0f64; dim];
        let mut block = None;
        for &i in &order[start[j]..start[j + 1]] {
            if block != Some(i / CHUNK_ROWS) {
                if block.is_some() {
                    for (t, &p) in total.iter_mut().zip(&partial) {
                        *t += p;
                    }
                }
                partial.fill(0.0);
                block = Some(i / CHUNK_ROWS);
            }
            for (p, &v) in partial.iter_mut().zip(&x[i * dim..(i + 1) * dim]) {
                *p += f64::from(v);
            }
        }
        if block.is_some() {
            for (t, &p) in total.iter_mut().zip(&partial) {
                *t += p;
            }
        }
    });
    relocate_and_divide(x, dim, labels, dists, &mut sums, &mut counts, centroids)
}

/// Relocates every empty cluster onto the farthest rows (see the module
/// docs), then moves each centre to its sum over its count; returns the
/// number of relocated clusters. `sums` and `counts` are the clusters' `f64`
/// sums and row counts.
fn relocate_and_divide(
    x: &[f32],
    dim: usize,
    labels: &[usize],
    dists: &[f32],
    sums: &mut [f64],
    counts: &mut [u64],
    centroids: &mut [f32],
) -> usize {
    let k = counts.len();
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
    use crate::distance::nearest;
    use crate::vocab::KMeansParams;
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Naive twin of [`lloyd`]: the same iterations with the one-pair
    /// [`nearest`] scan instead of the blocked kernel and the bounds, and
    /// [`update_naive`] (the code before either).
    fn lloyd_naive(
        x: &[f32],
        dim: usize,
        centroids: &mut [f32],
        params: &KMeansParams,
    ) -> (usize, f64, usize) {
        let n = x.len() / dim;
        let (mut labels, mut dists) = (vec![0usize; n], vec![0f32; n]);
        let mut prev = f64::INFINITY;
        let mut relocated = 0;
        for iter in 1..=params.max_iter {
            labels
                .par_chunks_mut(CHUNK_ROWS)
                .zip(dists.par_chunks_mut(CHUNK_ROWS))
                .zip(x.par_chunks(CHUNK_ROWS * dim))
                .for_each(|((l, d), rows)| {
                    for ((li, di), r) in l.iter_mut().zip(d.iter_mut()).zip(rows.chunks_exact(dim))
                    {
                        (*li, *di) = nearest(centroids, dim, r);
                    }
                });
            let inertia = det_sum(&dists);
            let converged =
                inertia == 0.0 || (prev.is_finite() && (prev - inertia) / prev < params.tol);
            if converged || iter == params.max_iter {
                return (iter, inertia, relocated);
            }
            prev = inertia;
            relocated += update_naive(x, dim, &labels, &dists, centroids);
        }
        unreachable!()
    }

    /// Per-block cluster sums: `k × dim` sums and `k` counts, in `f64`.
    struct BlockSums {
        sums: Vec<f64>,
        counts: Vec<u64>,
    }

    /// Naive twin of [`update`]: every block's cluster sums, then the
    /// blocks added in order (the code before the counting sort).
    fn update_naive(
        x: &[f32],
        dim: usize,
        labels: &[usize],
        dists: &[f32],
        centroids: &mut [f32],
    ) -> usize {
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
        relocate_and_divide(x, dim, labels, dists, &mut sums, &mut counts, centroids)
    }

    fn bits(c: &[f32]) -> Vec<u32> {
        c.iter().map(|v| v.to_bits()).collect()
    }

    /// `iterate` with and without bounds against the naive twin: centres
    /// bit for bit, iterations, inertia bits and relocations.
    fn check_all(
        x: &[f32],
        dim: usize,
        start: &[f32],
        p: &KMeansParams,
        groups: usize,
    ) -> Result<(), TestCaseError> {
        let mut b = start.to_vec();
        let naive = lloyd_naive(x, dim, &mut b, p);
        for g in [None, Some(groups)] {
            let mut a = start.to_vec();
            let r = iterate(x, dim, &mut a, p, g);
            prop_assert_eq!(r.iterations, naive.0);
            prop_assert_eq!(r.inertia.to_bits(), naive.1.to_bits());
            prop_assert_eq!(r.relocated, naive.2);
            prop_assert_eq!(bits(&a), bits(&b));
        }
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn centres_are_bit_identical_to_naive_lloyd(
            seed in any::<u64>(), n in 20usize..400, k in 1usize..40, dim in 1usize..40,
            bytes in any::<bool>(), coarse in 1u8..=64, groups in 1usize..12,
        ) {
            // Byte data rounded to a coarse grid (ties and empty clusters
            // abound) or floats.
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let x: Vec<f32> = (0..n * dim)
                .map(|_| if bytes { f32::from(rng.gen::<u8>() / coarse * coarse) } else { rng.gen_range(-5f32..5.0) })
                .collect();
            let k = k.min(n);
            let p = KMeansParams { words: k, max_iter: 30, ..KMeansParams::default() };
            check_all(&x, dim, &x[..k * dim], &p, groups)?;
        }

        #[test]
        fn bounds_are_exact_on_adversarial_data(
            seed in any::<u64>(), n in 20usize..300, k in 2usize..30, dim in 1usize..20,
            exp in -140i32..=100, groups in 1usize..8, duplicates in 1usize..6,
        ) {
            // Few distinct rows, each repeated (duplicate rows, tied
            // distances, duplicate starting centres hence empty clusters
            // and relocations), points near midpoints of pairs of distinct
            // rows (near-ties), at a magnitude from subnormal to huge (the
            // largest fall back to the plain kernel).
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let s = 2f32.powi(exp);
            let distinct: Vec<Vec<f32>> = (0..(n / duplicates).max(2))
                .map(|_| (0..dim).map(|_| rng.gen_range(-4i32..=4) as f32 * s).collect())
                .collect();
            let x: Vec<f32> = (0..n)
                .flat_map(|_| {
                    let a = &distinct[rng.gen_range(0..distinct.len())];
                    let b = &distinct[rng.gen_range(0..distinct.len())];
                    let mid = rng.gen_bool(0.3);
                    a.iter().zip(b).map(move |(&u, &v)| if mid { 0.5 * u + 0.5 * v } else { u }).collect::<Vec<_>>()
                })
                .collect();
            let k = k.min(n);
            let p = KMeansParams { words: k, max_iter: 40, tol: 0.0, ..KMeansParams::default() };
            check_all(&x, dim, &x[..k * dim], &p, groups)?;
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(16))]
        #[test]
        fn update_equals_its_naive_twin(
            seed in any::<u64>(), n in 1000usize..3500, k in 1usize..60, dim in 1usize..9,
            exp in -20i32..20, empty in 0usize..5,
        ) {
            // Several blocks of CHUNK_ROWS rows, float values spanning many
            // exponents (so the f64 sums round), some clusters left empty.
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let x: Vec<f32> = (0..n * dim)
                .map(|_| rng.gen_range(-1f32..1.0) * 2f32.powi(rng.gen_range(-exp.abs()..=exp.abs())))
                .collect();
            let labels: Vec<usize> = (0..n).map(|_| rng.gen_range(0..k) / (empty + 1) * (empty + 1)).collect();
            let dists: Vec<f32> = (0..n).map(|_| f32::from(rng.gen::<u8>())).collect();
            let start: Vec<f32> = (0..k * dim).map(|_| rng.gen_range(-1f32..1.0)).collect();
            let (mut a, mut b) = (start.clone(), start);
            prop_assert_eq!(update(&x, dim, &labels, &dists, &mut a), update_naive(&x, dim, &labels, &dists, &mut b));
            prop_assert_eq!(bits(&a), bits(&b));
        }
    }

    #[test]
    fn bounds_are_thread_count_independent() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let x: Vec<f32> = (0..3000 * 6).map(|_| rng.gen_range(-1f32..1.0)).collect();
        let p = KMeansParams {
            words: 70,
            max_iter: 12,
            ..KMeansParams::default()
        };
        let on = |t| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .unwrap()
                .install(|| {
                    let mut c = x[..70 * 6].to_vec();
                    let r = iterate(&x, 6, &mut c, &p, Some(7));
                    (bits(&c), r.iterations, r.inertia.to_bits(), r.relocated)
                })
        };
        assert_eq!(on(1), on(3));
    }

    #[test]
    fn extreme_and_non_finite_values_fall_back_exactly() {
        // Values near f32::MAX overflow the kernel's sums (plain fallback),
        // a NaN row poisons every bound; both must still match the twin.
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for big in [f32::MAX / 4.0, 1e19, 1e-42] {
            let x: Vec<f32> = (0..60 * 3)
                .map(|_| rng.gen_range(-1f32..1.0) * big)
                .collect();
            let p = KMeansParams {
                words: 5,
                max_iter: 10,
                ..KMeansParams::default()
            };
            check_all(&x, 3, &x[..15], &p, 2).unwrap();
        }
        let mut x: Vec<f32> = (0..60 * 3).map(|_| rng.gen_range(-1f32..1.0)).collect();
        x[40] = f32::NAN;
        let p = KMeansParams {
            words: 5,
            max_iter: 10,
            ..KMeansParams::default()
        };
        let mut b = x[..15].to_vec();
        let naive = lloyd_naive(&x, 3, &mut b, &p);
        let mut a = x[..15].to_vec();
        let r = iterate(&x, 3, &mut a, &p, Some(2));
        assert_eq!((r.iterations, r.relocated), (naive.0, naive.2));
        assert_eq!(r.inertia.to_bits(), naive.1.to_bits());
        assert_eq!(bits(&a), bits(&b));
    }

    /// SIFT descriptors of the embedded training photographs (the map's
    /// dictionary data), then of the fixture photographs, up to `cap` rows.
    fn sift_training(cap: usize) -> Vec<f32> {
        training("sift", cap)
    }

    /// As [`sift_training`], for any detector's descriptors (bytes for
    /// binary ones), rows of [`BinaryMode::dim`](crate::vocab::BinaryMode::dim).
    fn training(detector: &str, cap: usize) -> Vec<f32> {
        use crate::dataset::{synthetic::TrainingSource, ImageSource};
        let sift = crate::features::detector(detector).unwrap();
        let photos = TrainingSource;
        let fixtures = [
            "large",
            "aero1",
            "aero3",
            "graf1",
            "graf3",
            "building",
            "leuvenA",
            "baboon",
            "box_in_scene",
            "basketball1",
            "box",
        ]
        .map(|f| format!("{}/fixtures/images/{f}.png", env!("CARGO_MANIFEST_DIR")));
        // More photographs for the timing tool, e.g. OpenCV's sample data.
        let mut extra: Vec<_> = std::env::var("VPR_EXTRA_PHOTOS")
            .ok()
            .and_then(|d| std::fs::read_dir(d).ok())
            .into_iter()
            .flatten()
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "jpg" || x == "png"))
            .collect();
        extra.sort();
        let images = (0..photos.len())
            .map(|i| photos.load(i).unwrap())
            .chain(
                fixtures
                    .iter()
                    .filter_map(|p| crate::image::load_gray(p).ok()),
            )
            .chain(extra.iter().filter_map(|p| crate::image::load_gray(p).ok()));
        let (mut x, mut dim) = (Vec::new(), 1);
        for image in images {
            let f = sift.detect_and_compute(&image).unwrap();
            let (m, d) = crate::vocab::descriptor_matrix(&f.descriptors, Default::default());
            x.extend(m);
            dim = d;
            if x.len() >= cap * dim {
                break;
            }
        }
        x.truncate(cap * dim);
        x
    }

    #[test]
    fn larger_sift_run_is_bit_identical_to_naive_lloyd() {
        // 6,000 real SIFT descriptors, 256 words, 8 iterations.
        let x = sift_training(6000);
        let start = x[..256 * 128].to_vec();
        let p = KMeansParams {
            words: 256,
            max_iter: 8,
            ..KMeansParams::default()
        };
        let mut b = start.clone();
        let naive = lloyd_naive(&x, 128, &mut b, &p);
        for groups in [None, Some(1), Some(26)] {
            let mut a = start.clone();
            let r = iterate(&x, 128, &mut a, &p, groups);
            assert_eq!((r.iterations, r.inertia, r.relocated), naive);
            assert_eq!(bits(&a), bits(&b));
            if groups.is_some() {
                // The bounds must skip rows, or this tests nothing.
                assert!(r.work[1..].iter().all(|w| w.rows < x.len() / 128));
            }
        }
    }

    /// Timing tool, not a test: `cargo test --release --lib
    /// sift_training_time -- --ignored --nocapture`. Trains the map's SIFT
    /// dictionary (2048 words, the map's cap of 100,000 rows; with
    /// `VPR_TIMING_DETECTOR=orb`, ORB's 256 words on bytes) on the
    /// embedded training photographs' descriptors (then the fixture
    /// photographs', then those of the photographs in `VPR_EXTRA_PHOTOS`),
    /// k-means++ seeding included, and prints the time and the rows
    /// rescanned per iteration. `VPR_LLOYD` picks the iterations:
    /// `naive` (the one-pair twin), `plain` (the blocked kernel alone),
    /// `groups=G` (bounds over at most `G` groups), default what
    /// [`lloyd`] picks.
    #[test]
    #[ignore]
    fn sift_training_time() {
        let detector = std::env::var("VPR_TIMING_DETECTOR").unwrap_or_else(|_| "sift".into());
        let (k, dim) = if detector == "orb" {
            (256, 32)
        } else {
            (2048, 128)
        };
        let x = training(&detector, 100_000);
        let n = x.len() / dim;
        let p = KMeansParams {
            words: k,
            max_training: Some(100_000),
            ..KMeansParams::default()
        };
        let mode = std::env::var("VPR_LLOYD").unwrap_or_default();
        // CPU seconds of this process (Linux), which a loaded machine
        // inflates far less than wall time.
        let cpu = || {
            let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
            let f: Vec<f64> = stat
                .rsplit(')')
                .next()
                .unwrap_or("")
                .split_whitespace()
                .filter_map(|v| v.parse().ok())
                .collect();
            // utime and stime: fields 14 and 15, in 100 Hz ticks.
            f.get(10)
                .zip(f.get(11))
                .map_or(0.0, |(u, s)| (u + s) / 100.0)
        };
        let (t, c0) = (std::time::Instant::now(), cpu());
        let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
        let mut c = crate::vocab::kmeans_pp(&x, dim, k, &mut rng).unwrap();
        let seeding = (t.elapsed().as_secs_f64(), cpu() - c0);
        let (iterations, inertia, work) = if mode == "naive" {
            let (it, inertia, _) = lloyd_naive(&x, dim, &mut c, &p);
            (it, inertia, vec![])
        } else {
            let groups = match mode.strip_prefix("groups=") {
                Some(g) => Some(g.parse().expect("VPR_LLOYD=groups=G")),
                None if mode == "plain" => None,
                None => (k >= BOUNDS_MIN_WORDS).then(|| k.div_ceil(GROUP_SIZE)),
            };
            let r = iterate(&x, dim, &mut c, &p, groups);
            (r.iterations, r.inertia, r.work)
        };
        let (wall, cpu_s) = (t.elapsed().as_secs_f64(), cpu() - c0);
        let rates: Vec<String> = work
            .iter()
            .map(|w| {
                format!(
                    "{:.0}/{:.0}",
                    100.0 * (1.0 - w.rows as f64 / n as f64),
                    100.0 * w.scores as f64 / (n * k) as f64
                )
            })
            .collect();
        eprintln!(
            "Lloyd ({}): {n} rows × {dim}, {k} words, {} threads: {iterations} iterations, \
             inertia {inertia:.6e}, {wall:.1} s wall, {cpu_s:.1} s CPU (k-means++ seeding \
             {:.1} s wall, {:.1} s CPU); % rows skipped / % scores computed per iteration: {}",
            if mode.is_empty() { "default" } else { &mode },
            rayon::current_num_threads(),
            seeding.0,
            seeding.1,
            rates.join(" ")
        );
    }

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
