//! The VLAD encoding's cost against the extraction's, per image, on the
//! calling thread, with a trained vocabulary: what issue 29's "VLAD ≤ 25 %
//! of extraction" measures, without the rest of `vpr eval`.
//!
//! `cargo run --release --example vlad_share -- DETECTOR VOCAB IMAGE...`
//! (`VOCAB` from `vpr vocab`, e.g. on the training photographs of
//! `examples/export_synthetic`) prints the median over the images of the
//! extraction time and of the VLAD time (each image's best of three runs
//! of each) and their ratio. Run it under `taskset -c 0`, with `tools/memload.sh 1` beside it
//! for the loaded figure.
//!
//! With `VLAD_SHARE_REPEAT=N` it times nothing: it extracts each image once
//! and encodes its VLAD `N` times, for instruction counters (callgrind,
//! qemu's `libinsn`), where two runs' difference over their `N`s is the
//! VLAD's count alone.

use std::time::Instant;
use vpr::vocab::{descriptor_matrix, BinaryMode};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 3 {
        return Err("usage: vlad_share DETECTOR VOCAB IMAGE...".into());
    }
    let (_, vocab) = vpr::map::load_vocabulary(&args[1])?;
    let detector = vpr::features::detector(&args[0])?;
    if let Ok(n) = std::env::var("VLAD_SHARE_REPEAT") {
        let n: usize = n.parse()?;
        for path in &args[2..] {
            let f = detector.detect_and_compute(&vpr::image::load_gray(path)?)?;
            let (x, _) = descriptor_matrix(&f.descriptors, BinaryMode::Bytes);
            for _ in 0..n {
                std::hint::black_box(vpr::vlad::encode_matrix(&vocab, &x, false));
            }
        }
        return Ok(());
    }
    let (mut extract, mut vlad, mut rows) = (Vec::new(), Vec::new(), 0);
    for path in &args[2..] {
        let image = vpr::image::load_gray(path)?;
        let f = detector.detect_and_compute(&image)?;
        let (x, _) = descriptor_matrix(&f.descriptors, BinaryMode::Bytes);
        rows += f.descriptors.rows();
        extract.push(best_of_three(|| {
            std::hint::black_box(detector.detect_and_compute(&image).map(|_| ()))
        }));
        vlad.push(best_of_three(|| {
            std::hint::black_box(vpr::vlad::encode_matrix(&vocab, &x, false));
        }));
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let n = args.len() - 2;
    let (e, v) = (median(&mut extract), median(&mut vlad));
    println!(
        "{}: {n} images, {} descriptors per image, {} words: extraction {e:.2} ms, \
         VLAD {v:.2} ms, VLAD / extraction {:.1} %",
        args[0],
        rows / n,
        vocab.words(),
        100.0 * v / e
    );
    Ok(())
}

/// The shortest of three runs of `f`, in ms: the same rule for both
/// stages, the least disturbed by other load.
fn best_of_three<T>(mut f: impl FnMut() -> T) -> f64 {
    (0..3)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .fold(f64::INFINITY, f64::min)
}
