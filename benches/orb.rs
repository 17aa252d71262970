//! Criterion benchmarks of ORB and FAST on the fixture photographs.
//!
//! `cargo bench --bench orb`. The comparison with OpenCV is
//! `tools/bench_vs_opencv.py`, which times both in the same run.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use vpr::features::fast::{detect_fast, FastParams};
use vpr::features::orb::{Orb, OrbParams};
use vpr::features::Detector;
use vpr::image::load_gray;

fn bench(c: &mut Criterion) {
    let root = env!("CARGO_MANIFEST_DIR");
    let orb = Orb::new(OrbParams::default()).expect("default ORB parameters are valid");
    for name in ["aero1", "basketball1", "graf1"] {
        let img = load_gray(format!("{root}/fixtures/images/{name}.png")).expect("fixture image");
        c.bench_function(&format!("orb/{name}"), |b| {
            b.iter(|| orb.detect_and_compute(black_box(&img)).expect("ORB runs"))
        });
        let fast = FastParams {
            threshold: 20,
            nonmax_suppression: true,
            ..FastParams::default()
        };
        c.bench_function(&format!("fast20/{name}"), |b| {
            b.iter(|| detect_fast(black_box(&img), &fast))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
