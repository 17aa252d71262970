//! Criterion benchmarks of BRISK and AGAST on fixture photographs.
//!
//! `cargo bench --bench brisk`. The comparison with OpenCV is
//! `tools/bench_vs_opencv.py --detector brisk`, which times both in the same run.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use vpr::features::agast::{detect_agast, AgastParams};
use vpr::features::brisk::{Brisk, BriskParams};
use vpr::image::load_gray;

fn bench(c: &mut Criterion) {
    let root = env!("CARGO_MANIFEST_DIR");
    let brisk = Brisk::new(BriskParams::default()).expect("default BRISK parameters are valid");
    for name in ["aero1", "basketball1", "graf1"] {
        let img = load_gray(format!("{root}/fixtures/images/{name}.png")).expect("fixture image");
        c.bench_function(&format!("brisk/{name}"), |b| {
            b.iter(|| {
                brisk
                    .detect_and_compute(black_box(&img))
                    .expect("BRISK runs")
            })
        });
        c.bench_function(&format!("brisk_detect/{name}"), |b| {
            b.iter(|| brisk.detect(black_box(&img)).expect("BRISK runs"))
        });
        c.bench_function(&format!("agast/{name}"), |b| {
            b.iter(|| detect_agast(black_box(&img), &AgastParams::default()).expect("AGAST runs"))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
