//! Per-stage wall times of one ORB extraction (feature `profile` only, for
//! `examples/stages.rs` and the stage table of `benches/BENCHMARKS.md`).
//!
//! The stages run as in [`Detector::detect_and_compute`]. FAST (with the
//! border cut and first budget), Harris and the orientation run level by
//! level inside `compute_keypoints`; there each is timed into its counter
//! and the counters (kept in `detect`, which does not import this module)
//! are read here (run the profile on a 1-thread pool for
//! wall times; with more threads they sum the threads' time). Without the
//! feature none of this is compiled.

use super::detect::{ANGLE_NS, FAST_NS, HARRIS_NS};
use super::{describe, detect, pyramid, Orb};
use crate::error::Result;
use crate::features::Detector;
use crate::image::GrayImage;
use std::sync::atomic::Ordering;
use std::time::Instant;

/// Milliseconds since `t`.
fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

impl Orb {
    /// Stage names and milliseconds of one `detect_and_compute` on `image`:
    /// pyramid, FAST, Harris, orientation, blur, BRIEF.
    pub fn profile_stages(&self, image: &GrayImage) -> Result<Vec<(&'static str, f64)>> {
        let p = self.params();
        let border = self.border();
        let t = Instant::now();
        let mut levels = pyramid::build(
            image,
            p.nlevels,
            p.first_level,
            p.scale_factor as f64,
            border,
        );
        let mut out = vec![("pyramid", ms(t))];
        for c in [&FAST_NS, &HARRIS_NS, &ANGLE_NS] {
            c.store(0, Ordering::Relaxed);
        }
        let keypoints = detect::compute_keypoints(&levels, None, border, p);
        for (name, c) in [
            ("FAST", &FAST_NS),
            ("Harris", &HARRIS_NS),
            ("orientation", &ANGLE_NS),
        ] {
            out.push((name, c.load(Ordering::Relaxed) as f64 * 1e-6));
        }
        let t = Instant::now();
        describe::blur_levels(&mut levels, border, &keypoints, self.reach);
        out.push(("blur", ms(t)));
        let t = Instant::now();
        let data = self.brief(&levels, border, &keypoints);
        out.push(("BRIEF", ms(t)));
        std::hint::black_box((data, self.name()));
        Ok(out)
    }
}
