//! Criterion benchmarks of SURF on fixture photographs.
//!
//! `cargo bench --bench surf`; single-threaded unless `RAYON_NUM_THREADS`
//! says otherwise. The side-by-side comparison with OpenCV's nonfree build
//! (same images, same run) is `tools/bench_vs_opencv.py --detector surf`,
//! recorded in `benches/BENCHMARKS.md`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use vpr::features::surf::Surf;
use vpr::features::Detector;
use vpr::image::load_gray;

fn bench(c: &mut Criterion) {
    let root = env!("CARGO_MANIFEST_DIR");
    let surf = Surf::default();
    let mut group = c.benchmark_group("surf");
    group.sample_size(10);
    for name in ["aero1", "aero3", "basketball1", "blank"] {
        let img = load_gray(format!("{root}/fixtures/images/{name}.png")).expect("fixture image");
        group.bench_function(name, |b| {
            b.iter(|| surf.detect_and_compute(black_box(&img)).expect("SURF runs"))
        });
        group.bench_function(format!("{name}/detect"), |b| {
            b.iter(|| surf.detect(black_box(&img)).expect("SURF runs"))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
