//! Peak resident memory of one detector on one large generated image, for
//! the README's table (issue 17):
//!
//! ```text
//! cargo run --release --example fuzz_peak_rss -- DETECTOR SIDE
//! ```
//!
//! Generates a SIDE × SIDE textured image (random gray rectangles: corners
//! and blobs at every scale, so detectors keep many keypoints), runs the
//! registry's DETECTOR with its defaults on one thread, and prints the
//! process's peak resident set (`VmHWM` of `/proc/self/status`, Linux)
//! after generating the image and after detecting, with the keypoint count.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn vm_hwm_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("VmHWM:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        })
        .unwrap_or(0)
}

fn main() -> vpr::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (Some(name), Some(side)) = (args.first(), args.get(1).and_then(|s| s.parse().ok())) else {
        eprintln!("usage: fuzz_peak_rss DETECTOR SIDE");
        std::process::exit(2);
    };
    let side: usize = side;
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let mut data = vec![128u8; side * side];
    for _ in 0..side * side / 400 {
        let (x0, y0) = (rng.gen_range(0..side), rng.gen_range(0..side));
        let (w, h) = (rng.gen_range(2..40), rng.gen_range(2..40));
        let v: u8 = rng.gen();
        for y in y0..(y0 + h).min(side) {
            data[y * side + x0..y * side + (x0 + w).min(side)].fill(v);
        }
    }
    let img = vpr::image::GrayImage::from_vec(side, side, data)?;
    let before = vm_hwm_kib();
    let det = vpr::features::detector(name)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| vpr::Error::invalid(e.to_string()))?;
    let t = std::time::Instant::now();
    let n = pool.install(|| -> vpr::Result<usize> {
        Ok(if det.descriptor().is_some() {
            det.detect_and_compute(&img)?.keypoints.len()
        } else {
            det.detect(&img)?.len()
        })
    })?;
    let after = vm_hwm_kib();
    println!(
        "{name} {side}x{side}: {n} keypoints in {:.1} s; peak RSS {:.0} MiB (image alone {:.0} MiB), {:.0} bytes per pixel above the image",
        t.elapsed().as_secs_f64(),
        after as f64 / 1024.0,
        before as f64 / 1024.0,
        (after.saturating_sub(before) * 1024) as f64 / (side * side) as f64
    );
    Ok(())
}
