//! ORB: oriented FAST keypoints and rotated BRIEF descriptors, reproducing
//! OpenCV 4.10's `cv::ORB` bit for bit.
//!
//! ```
//! use vpr::features::orb::{Orb, OrbParams};
//! use vpr::features::Detector;
//!
//! let image = vpr::image::load_gray(concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/images/box.png"))?;
//! let orb = Orb::new(OrbParams { nfeatures: 100, ..OrbParams::default() })?;
//! let f = orb.detect_and_compute(&image)?;
//! assert!(!f.keypoints.is_empty() && f.keypoints.len() <= 100);
//! assert_eq!(f.descriptors.rows(), f.keypoints.len());
//! assert_eq!(f.descriptors.cols(), 32); // 256 bits
//! # Ok::<(), vpr::Error>(())
//! ```
//!
//! # Algorithm
//! 1. **Pyramid** (`pyramid`): `nlevels` levels, each `scaleFactor` times
//!    smaller than the previous, made with OpenCV's bit-exact linear resize
//!    and padded with `BORDER_REFLECT_101`.
//! 2. **Detection** (`detect`): FAST-9/16 on every level, a per-level
//!    budget, Harris re-ranking, and the intensity-centroid orientation.
//! 3. **Description** (`describe`): each level is blurred (7×7 Gaussian,
//!    σ = 2) and 256 rotated intensity comparisons of OpenCV's learned
//!    pattern give a 32-byte descriptor.
//!
//! Rublee, Rabaud, Konolige & Bradski, "ORB: an efficient alternative to
//! SIFT or SURF", ICCV 2011.
//!
//! # OpenCV parity
//! `features2d/src/orb.cpp`, `fast.cpp`, `fast_score.cpp`,
//! `keypoint.cpp` (OpenCV 4.10.0), CPU path. Every stage uses the same
//! integer or `f32` operations in the same order, so keypoints, responses,
//! angles and descriptors are identical, and so is their order: the order
//! OpenCV leaves inside a level comes from libstdc++'s `nth_element`, which
//! `features::nth_element` reproduces (OpenCV's Linux wheels are GCC builds; a
//! build with another C++ library could order ties differently, never
//! change the set). A detection mask ([`Detector::detect_masked`]) is
//! resized down the pyramid as OpenCV does (`pyramid`) and each level's
//! FAST corners are filtered by their level's mask before the per-level
//! cuts, so a mask changes which corners compete for each level's budget.
//!
//! # Performance
//! Levels are detected (FAST, Harris, orientation) and blurred in parallel
//! and descriptors computed in blocks of keypoints; each piece depends on
//! its own level or keypoint only and results are concatenated in level
//! order, so the output is the same on any thread count. The blur has an
//! AVX-512 build next to its AVX2 one. With the `profile` feature,
//! `Orb::profile_stages` times each step.
//!
//! # Conventions
//! Keypoint coordinates are in input-image pixels; `angle` is in degrees in
//! [0, 360), measured from the x axis towards y (down); `octave` is the
//! pyramid level; `response` the Harris (or FAST) score; `size` is
//! `patchSize·scale`.

pub(crate) mod describe;
pub(crate) mod detect;
mod params;
pub(crate) mod pattern;
#[cfg(feature = "profile")]
mod profile;
pub(crate) mod pyramid;
#[cfg(feature = "stages")]
mod stages;

pub use params::{OrbParams, ScoreType};

use super::params::Params;
use super::{DescriptorKind, Descriptors, Detector, Features, KeyPoint};
use crate::error::{Error, Result};
use crate::image::fastmath::{cv_ceil, cv_round};
use crate::image::GrayImage;
use rayon::prelude::*;

/// `HARRIS_BLOCK_SIZE` of `detectAndCompute` (9), which only sizes the
/// pyramid border; the Harris responses themselves use a 7×7 block (the
/// literal `computeKeyPoints` passes, `detect::HARRIS_RESPONSE_BLOCK`).
const HARRIS_BLOCK_SIZE: i32 = 9;

/// The ORB detector and descriptor.
#[derive(Clone, Debug)]
pub struct Orb {
    params: OrbParams,
    pattern: describe::PatternF32,
    /// [`describe::pattern_reach`] of the pattern.
    reach: usize,
}

impl Orb {
    /// An ORB with the given parameters; fails on values OpenCV rejects or
    /// cannot run with.
    pub fn new(params: OrbParams) -> Result<Orb> {
        params.validate()?;
        let p = &params;
        let points = describe::pattern(p.patch_size, p.wta_k);
        Ok(Orb {
            pattern: describe::PatternF32::new(&points),
            reach: describe::pattern_reach(&points),
            params,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &OrbParams {
        &self.params
    }

    /// The unpadded size of every pyramid level for a `width × height`
    /// input, as OpenCV computes it (levels of size 0 are omitted).
    pub fn level_sizes(&self, width: usize, height: usize) -> Vec<(usize, usize)> {
        let p = &self.params;
        (0..p.nlevels)
            .map(|l| {
                let s = pyramid::level_scale(l, p.first_level, p.scale_factor as f64);
                pyramid::level_size(width, height, s)
            })
            .take_while(|&(w, h)| w > 0 && h > 0)
            .collect()
    }

    /// The number of keypoints each level may keep (`nfeaturesPerLevel`).
    pub fn level_budget(&self) -> Vec<usize> {
        let p = &self.params;
        detect::features_per_level(p.nfeatures, p.scale_factor as f64, p.nlevels)
    }

    /// The pyramid border: `max(edgeThreshold, ⌈(patchSize/2)·√2⌉, 4) + 1`.
    fn border(&self) -> usize {
        let half = (self.params.patch_size / 2) as f64;
        let desc = cv_ceil(half * std::f64::consts::SQRT_2);
        (self
            .params
            .edge_threshold
            .max(desc)
            .max(HARRIS_BLOCK_SIZE / 2)
            + 1) as usize
    }

    /// Descriptors of `keypoints` (sorted by octave) on the blurred levels.
    fn descriptors(
        &self,
        levels: &mut [pyramid::Level],
        border: usize,
        keypoints: &[KeyPoint],
    ) -> Vec<u8> {
        describe::blur_levels(levels, border, keypoints, self.reach);
        self.brief(levels, border, keypoints)
    }

    /// The BRIEF bytes of `keypoints` on levels already blurred.
    fn brief(&self, levels: &[pyramid::Level], border: usize, keypoints: &[KeyPoint]) -> Vec<u8> {
        let mut data = vec![0u8; keypoints.len() * describe::DESCRIPTOR_BYTES];
        // Each descriptor depends on its keypoint alone: blocks of keypoints
        // are described in parallel, each row written at its own index.
        data.par_chunks_mut(describe::DESCRIPTOR_BYTES)
            .zip(keypoints)
            .with_min_len(32)
            .for_each(|(out, k)| {
                let l = k.octave as usize;
                describe::describe(
                    &levels[l].padded,
                    border,
                    levels[l].scale,
                    k,
                    &self.pattern,
                    self.params.wta_k,
                    out,
                );
            });
        data
    }

    /// The padded pyramid of `image` (all `nlevels`) and its border.
    fn pyramid(&self, image: &GrayImage) -> (Vec<pyramid::Level>, usize) {
        let p = &self.params;
        let border = self.border();
        let levels = pyramid::build(
            image,
            p.nlevels,
            p.first_level,
            p.scale_factor as f64,
            border,
        );
        (levels, border)
    }

    /// The mask pyramid of `levels`, if there is a mask.
    fn mask_pyramid(
        &self,
        levels: &[pyramid::Level],
        mask: Option<&GrayImage>,
    ) -> Option<Vec<GrayImage>> {
        let sizes: Vec<(usize, usize)> = levels.iter().map(|l| (l.width, l.height)).collect();
        mask.map(|m| pyramid::build_masks(m, &sizes, self.params.first_level))
    }

    fn empty() -> Features {
        Features {
            keypoints: Vec::new(),
            descriptors: Descriptors::Binary {
                cols: describe::DESCRIPTOR_BYTES,
                data: Vec::new(),
            },
        }
    }
}

impl Detector for Orb {
    fn name(&self) -> &'static str {
        "orb"
    }

    fn spec(&self) -> String {
        self.params.canonical()
    }

    fn descriptor(&self) -> Option<DescriptorKind> {
        Some(DescriptorKind::Binary {
            bytes: describe::DESCRIPTOR_BYTES,
        })
    }

    fn detect(&self, image: &GrayImage) -> Result<Vec<KeyPoint>> {
        self.detect_masked(image, None)
    }

    fn detect_and_compute(&self, image: &GrayImage) -> Result<Features> {
        self.detect_and_compute_masked(image, None)
    }

    fn detect_masked(&self, image: &GrayImage, mask: Option<&GrayImage>) -> Result<Vec<KeyPoint>> {
        crate::features::check_mask(image, mask)?;
        if image.width() == 0 || image.height() == 0 {
            return Ok(Vec::new());
        }
        let (levels, border) = self.pyramid(image);
        let masks = self.mask_pyramid(&levels, mask);
        Ok(detect::compute_keypoints(
            &levels,
            masks.as_deref(),
            border,
            &self.params,
        ))
    }

    fn detect_and_compute_masked(
        &self,
        image: &GrayImage,
        mask: Option<&GrayImage>,
    ) -> Result<Features> {
        crate::features::check_mask(image, mask)?;
        if image.width() == 0 || image.height() == 0 {
            return Ok(Orb::empty());
        }
        let (mut levels, border) = self.pyramid(image);
        let masks = self.mask_pyramid(&levels, mask);
        let keypoints = detect::compute_keypoints(&levels, masks.as_deref(), border, &self.params);
        if keypoints.is_empty() {
            return Ok(Orb::empty());
        }
        let data = self.descriptors(&mut levels, border, &keypoints);
        Ok(Features {
            keypoints,
            descriptors: Descriptors::Binary {
                cols: describe::DESCRIPTOR_BYTES,
                data,
            },
        })
    }

    fn compute(&self, image: &GrayImage, keypoints: &[KeyPoint]) -> Result<Features> {
        if image.width() == 0 || image.height() == 0 || keypoints.is_empty() {
            return Ok(Orb::empty());
        }
        if let Some(k) = keypoints.iter().find(|k| k.octave < 0) {
            return Err(Error::invalid(format!(
                "ORB compute: keypoint at ({}, {}) has negative octave {}",
                k.x, k.y, k.octave
            )));
        }
        let p = &self.params;
        let nlevels = keypoints
            .iter()
            .map(|k| k.octave as usize)
            .max()
            .unwrap_or(0)
            + 1;
        let mut kps = keypoints.to_vec();
        let edge = p.edge_threshold as usize;
        crate::features::keypoint_filter::run_by_image_border(
            &mut kps,
            image.width(),
            image.height(),
            edge,
        );
        // OpenCV regroups by octave (stably) only when the input is unsorted;
        // a stable sort does exactly that and is a no-op otherwise.
        kps.sort_by_key(|k| k.octave);
        if kps.is_empty() {
            return Ok(Orb::empty());
        }
        let border = self.border();
        let mut levels =
            pyramid::build(image, nlevels, p.first_level, p.scale_factor as f64, border);
        if let Some(k) = kps.iter().find(|k| k.octave as usize >= levels.len()) {
            return Err(Error::invalid(format!(
                "ORB compute: octave {} of keypoint ({}, {}) is an empty pyramid level for a {}x{} image",
                k.octave,
                k.x,
                k.y,
                image.width(),
                image.height()
            )));
        }
        // OpenCV reads out of its buffer for keypoints whose pattern leaves
        // the padded level (possible with a small edgeThreshold); refuse them.
        let margin = border as i64 - self.reach as i64;
        if let Some(k) = kps.iter().find(|k| {
            let lv = &levels[k.octave as usize];
            let inv = 1.0f32 / lv.scale;
            let (cx, cy) = (k.x * inv, k.y * inv);
            let (x, y) = (cv_round(cx) as i64, cv_round(cy) as i64);
            !(cx.is_finite() && cy.is_finite())
                || x < -margin
                || y < -margin
                || x >= lv.width as i64 + margin
                || y >= lv.height as i64 + margin
        }) {
            return Err(Error::invalid(format!(
                "ORB compute: keypoint ({}, {}) at octave {} is too close to the border of the {}x{} image to describe",
                k.x,
                k.y,
                k.octave,
                image.width(),
                image.height()
            )));
        }
        let data = self.descriptors(&mut levels, border, &kps);
        Ok(Features {
            keypoints: kps,
            descriptors: Descriptors::Binary {
                cols: describe::DESCRIPTOR_BYTES,
                data,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noise(w: usize, h: usize) -> GrayImage {
        crate::image::test_noise(w, h, 12345)
    }

    #[test]
    fn tiny_and_thin_images_run_without_keypoints_or_panics() {
        let orb = Orb::new(OrbParams::default()).unwrap();
        for (w, h) in [
            (1, 1),
            (2, 3),
            (7, 7),
            (24, 24),
            (62, 200),
            (200, 62),
            (1, 300),
        ] {
            let f = orb.detect_and_compute(&noise(w, h)).unwrap();
            assert!(f.keypoints.is_empty(), "{w}x{h}");
        }
        let f = orb.detect_and_compute(&noise(63, 63)).unwrap();
        assert_eq!(f.descriptors.rows(), f.keypoints.len());
    }

    #[test]
    fn compute_rejects_what_it_cannot_describe() {
        let img = noise(120, 100);
        let loose = Orb::new(OrbParams {
            edge_threshold: 0,
            ..OrbParams::default()
        })
        .unwrap();
        let kp = KeyPoint {
            x: -30.0,
            y: 50.0,
            size: 31.0,
            angle: 0.0,
            response: 0.0,
            octave: 0,
            class_id: -1,
        };
        assert!(loose.compute(&img, &[kp]).is_err());
        let negative = KeyPoint {
            octave: -1,
            x: 60.0,
            ..kp
        };
        assert!(loose.compute(&img, &[negative]).is_err());
        let fine = KeyPoint { x: 60.0, ..kp };
        assert_eq!(loose.compute(&img, &[fine]).unwrap().descriptors.rows(), 1);
        let orb = Orb::new(OrbParams::default()).unwrap();
        // Dropped by the edge filter, as OpenCV does: no error, no row.
        assert_eq!(orb.compute(&img, &[kp]).unwrap().keypoints.len(), 0);
    }

    #[test]
    fn bad_parameters_are_errors() {
        let d = OrbParams::default();
        assert!(Orb::new(OrbParams { wta_k: 5, ..d }).is_err());
        assert!(Orb::new(OrbParams { patch_size: 1, ..d }).is_err());
        assert!(Orb::new(OrbParams {
            first_level: 8,
            ..d
        })
        .is_err());
        assert!(Orb::new(OrbParams {
            scale_factor: 1.0,
            ..d
        })
        .is_err());
    }
}
