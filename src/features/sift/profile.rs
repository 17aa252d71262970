//! Per-stage wall times of one SIFT extraction (feature `profile` only, for
//! `examples/stages.rs` and the stage table of `benches/BENCHMARKS.md`).
//!
//! The stages run exactly as in [`Detector::detect_and_compute`], one after
//! another, each timed on its own. Orientation histograms are computed
//! inside the extrema scan (as in OpenCV); their time is summed there by
//! `extrema::ORIENTATION_NS` and subtracted from the scan's, so the two figures
//! are apart. Without the feature none of this is compiled.

use super::extrema::ORIENTATION_NS;
use super::{base, extrema, keypoints, pyramid, Sift};
use crate::error::Result;
use crate::features::Detector;
use crate::image::GrayImage;
use std::sync::atomic::Ordering;
use std::time::Instant;

/// Milliseconds since `t`.
fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

impl Sift {
    /// Stage names and milliseconds of one `detect_and_compute` on `image`:
    /// base image, Gaussian pyramid, DoG with extrema and refinement (the
    /// DoG rows are computed inside the scan), orientation, sort and de-duplication, descriptor.
    pub fn profile_stages(&self, image: &GrayImage) -> Result<Vec<(&'static str, f64)>> {
        let p = self.params();
        let mut out = Vec::new();
        let t = Instant::now();
        let base = base::initial_image(image, true, p.sigma as f32);
        out.push(("base image", ms(t)));
        let t = Instant::now();
        let n_octaves = pyramid::octave_count(base.width(), base.height(), -1);
        let gpyr = pyramid::gaussian_pyramid(base, n_octaves, p.n_octave_layers, p.sigma)?;
        out.push(("Gaussian pyramid", ms(t)));
        ORIENTATION_NS.store(0, Ordering::Relaxed);
        let t = Instant::now();
        let mut kpts =
            extrema::find_scale_space_extrema(&gpyr, &self.refine_params(), p.contrast_threshold);
        let scan = ms(t);
        let ori = ORIENTATION_NS.load(Ordering::Relaxed) as f64 * 1e-6;
        out.push(("DoG + extrema + refinement", scan - ori));
        out.push(("orientation", ori));
        let t = Instant::now();
        keypoints::remove_duplicated_sorted(&mut kpts);
        if p.n_features > 0 {
            crate::features::keypoint_filter::retain_best(&mut kpts, p.n_features);
        }
        keypoints::to_input_coordinates(&mut kpts, -1);
        out.push(("sort + dedupe", ms(t)));
        let t = Instant::now();
        let desc = self.describe(&gpyr, &kpts, -1)?;
        out.push(("descriptor", ms(t)));
        std::hint::black_box((desc, self.name()));
        Ok(out)
    }
}
