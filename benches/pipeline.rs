//! Benchmarks of the pipeline core.
//!
//! - `pipeline/*`: ORB-shaped data at the sizes of the embedded default
//!   (256 words, 32-byte descriptors, 500 descriptors per image, 100
//!   reference images): k-means training, VLAD encoding, ball-tree search.
//!   Descriptors are seeded uniform bytes, the worst case for k-means
//!   convergence.
//! - `vlad_vs_extract/*`: on one fixture photograph (aero1, 752×480 as the
//!   embedded default's frames are), a detector's extraction against the
//!   VLAD encoding of the same descriptors, with SIFT (2048 words, 128
//!   dimensions) and ORB (256 words, 32 bytes). The dictionaries are
//!   trained for a few iterations on the embedded training photographs:
//!   encoding costs the same for any dictionary of that size.
//! - `search/*`: the exact flat scan against the ball tree (leaf 40) over
//!   `n` reference VLADs of `dim` dimensions, for the crossover rule of
//!   [`vpr::index::Search::auto`]. The references are a seeded walk on
//!   the unit sphere (see `walk`), the query a small step off the
//!   reference in the middle.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Duration;
use vpr::dataset::{synthetic::TrainingSource, ImageSource};
use vpr::features::Detector;
use vpr::index::{BallTree, FlatScan};
use vpr::vlad::encode_matrix;
use vpr::vocab::{descriptor_matrix, BinaryMode, KMeansParams, Vocabulary};

const DIM: usize = 32;
const PER_IMAGE: usize = 500;
const TRAINING_ROWS: usize = 20 * PER_IMAGE;
const REFERENCES: usize = 100;

fn bytes(rows: usize, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..rows * DIM)
        .map(|_| f32::from(rng.gen::<u8>()))
        .collect()
}

fn pipeline(c: &mut Criterion) {
    let training = bytes(TRAINING_ROWS, 1);
    let params = KMeansParams::default();
    let mut group = c.benchmark_group("pipeline");
    group.sample_size(10);
    group.bench_function("kmeans_10k_x32_256words", |b| {
        b.iter(|| Vocabulary::train(&training, DIM, &params).expect("trains"))
    });
    let vocab = Vocabulary::train(&training, DIM, &params).expect("trains");
    let images = bytes(REFERENCES * PER_IMAGE, 2);
    let query = &images[..PER_IMAGE * DIM];
    group.bench_function("vlad_500_descriptors", |b| {
        b.iter(|| encode_matrix(&vocab, query, false))
    });
    let vlads: Vec<f32> = images
        .chunks_exact(PER_IMAGE * DIM)
        .flat_map(|x| encode_matrix(&vocab, x, false).values)
        .collect();
    let tree = BallTree::build(&vlads, vocab.words() * DIM, 40).expect("builds");
    let q = encode_matrix(&vocab, &bytes(PER_IMAGE, 3), false).values;
    let mut searcher = tree.searcher();
    group.bench_function("knn10_100refs_8192dims", |b| {
        b.iter(|| searcher.knn(&tree, &q, 10))
    });
    group.finish();
}

/// A dictionary of `words` words for `detector`, from the embedded
/// training photographs, after a few Lloyd iterations.
fn dictionary(detector: &dyn Detector, words: usize) -> Vocabulary {
    let photos = TrainingSource;
    let mut stacked = Vec::new();
    let mut dim = 0;
    for i in 0..photos.len() {
        let f = detector
            .detect_and_compute(&photos.load(i).expect("embedded photo"))
            .expect("extracts");
        let (m, d) = descriptor_matrix(&f.descriptors, BinaryMode::Bytes);
        stacked.extend_from_slice(&m);
        dim = d;
    }
    let params = KMeansParams {
        words,
        max_iter: 5,
        max_training: Some(40_000),
        ..KMeansParams::default()
    };
    Vocabulary::train(&stacked, dim, &params).expect("trains")
}

fn vlad_vs_extract(c: &mut Criterion) {
    let image = vpr::image::load_gray("fixtures/images/aero1.png").expect("fixture");
    let mut group = c.benchmark_group("vlad_vs_extract");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(4));
    for (spec, words) in [("sift", 2048), ("orb", 256)] {
        let detector = vpr::features::detector(spec).expect("registered");
        let vocab = dictionary(detector.as_ref(), words);
        let f = detector.detect_and_compute(&image).expect("extracts");
        let (x, _) = descriptor_matrix(&f.descriptors, BinaryMode::Bytes);
        eprintln!(
            "{spec}: {} descriptors, {words} words, {} dims",
            f.descriptors.rows(),
            vocab.dim()
        );
        group.bench_function(format!("{spec}_extract"), |b| {
            b.iter(|| detector.detect_and_compute(black_box(&image)))
        });
        group.bench_function(format!("{spec}_vlad_{words}words"), |b| {
            b.iter(|| encode_matrix(&vocab, black_box(&x), false))
        });
    }
    group.finish();
}

/// `n` unit vectors of `dim` dimensions, a seeded autoregressive walk
/// `v_i ∝ ρ v_{i−1} + √(1 − ρ²) ξ_i` with [`RHO`]: consecutive vectors are
/// about 0.5 apart and vectors twenty steps apart nearly orthogonal, as the
/// VLADs of a flight's overlapping frames are.
fn walk(n: usize, dim: usize, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let unit = |v: &mut Vec<f32>| {
        let norm = v.iter().map(|s| s * s).sum::<f32>().sqrt();
        v.iter_mut().for_each(|s| *s /= norm);
    };
    let noise = |rng: &mut ChaCha8Rng| {
        let mut v: Vec<f32> = (0..dim).map(|_| rng.gen_range(-1f32..1.0)).collect();
        unit(&mut v);
        v
    };
    let mut v = noise(&mut rng);
    let mut out = Vec::with_capacity(n * dim);
    let side = (1.0 - RHO * RHO).sqrt();
    for _ in 0..n {
        let xi = noise(&mut rng);
        v.iter_mut()
            .zip(&xi)
            .for_each(|(s, x)| *s = RHO * *s + side * x);
        unit(&mut v);
        out.extend_from_slice(&v);
    }
    out
}

/// Correlation of consecutive VLADs in [`walk`]: distance √(2(1 − ρ)) = 0.5.
const RHO: f32 = 0.875;

fn search(c: &mut Criterion) {
    let mut group = c.benchmark_group("search");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(2));
    group.warm_up_time(Duration::from_millis(500));
    for (dim, sizes) in [
        (8192, &[100usize, 400, 1600, 6711][..]),
        (65536, &[100, 400, 1600][..]),
        (262144, &[100, 400][..]),
    ] {
        for &n in sizes {
            let points = walk(n, dim, 7);
            let mut q = points[n / 2 * dim..(n / 2 + 1) * dim].to_vec();
            let mut rng = ChaCha8Rng::seed_from_u64(8);
            q.iter_mut()
                .for_each(|s| *s += 0.001 * rng.gen_range(-1f32..1.0));
            let tree = BallTree::build(&points, dim, 40).expect("builds");
            let flat = FlatScan::build(&points, dim).expect("builds");
            let mut searcher = tree.searcher();
            group.bench_function(format!("tree_{n}refs_{dim}dims"), |b| {
                b.iter(|| searcher.knn(&tree, black_box(&q), 10))
            });
            group.bench_function(format!("flat_{n}refs_{dim}dims"), |b| {
                b.iter(|| flat.knn(black_box(&q), 10))
            });
        }
    }
    group.finish();
}

criterion_group!(benches, pipeline, vlad_vs_extract, search);
criterion_main!(benches);
