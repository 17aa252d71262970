//! Criterion benchmarks of AKAZE on the 640×480 fixture photographs.
//!
//! `cargo bench --bench akaze`; single-threaded unless `RAYON_NUM_THREADS`
//! says otherwise. The side-by-side comparison with OpenCV (same images,
//! same run) is `tools/bench_vs_opencv.py --detector akaze`, recorded in
//! `benches/BENCHMARKS.md`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use vpr::features::akaze::{Akaze, AkazeParams};
use vpr::features::Detector;
use vpr::image::load_gray;

fn bench(c: &mut Criterion) {
    let root = env!("CARGO_MANIFEST_DIR");
    let akaze = Akaze::new(AkazeParams::default()).expect("default parameters");
    let mut group = c.benchmark_group("akaze");
    group.sample_size(10);
    for name in ["aero1", "aero3", "basketball1", "blank"] {
        let img = load_gray(format!("{root}/fixtures/images/{name}.png")).expect("fixture image");
        group.bench_function(name, |b| {
            b.iter(|| {
                akaze
                    .detect_and_compute(black_box(&img))
                    .expect("AKAZE runs")
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
