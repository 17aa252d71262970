//! SIFT: the scale-invariant feature transform, reproducing OpenCV 4.10's
//! `cv2.SIFT_create()` (`features2d/src/sift.dispatch.cpp`, `sift.simd.hpp`).
//!
//! ```
//! use vpr::features::Detector;
//!
//! let image = vpr::image::load_gray(concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/images/box.png"))?;
//! let sift = vpr::features::detector("sift:nfeatures=50")?;
//! let f = sift.detect_and_compute(&image)?;
//! assert_eq!(f.keypoints.len(), 50);
//! assert_eq!(f.descriptors.cols(), 128);
//! # Ok::<(), vpr::Error>(())
//! ```
//!
//! # Algorithm (Lowe, "Distinctive Image Features from Scale-Invariant
//! Keypoints", IJCV 2004), in OpenCV's order, one module per step
//! 1. `base`: the image as `f32` 0..255, upsampled 2× (`INTER_LINEAR`) and
//!    blurred to σ = 1.6 (`σ_diff = 1.249`);
//! 2. `pyramid`: `s + 3` Gaussian images per octave, blurred incrementally
//!    (`BORDER_REFLECT_101`), octaves linked by `INTER_NEAREST` halving;
//!    `s + 2` DoG images per octave (their rows computed inside the extrema
//!    scan, never stored whole);
//! 3. `extrema`: 26-neighbour extrema of DoG layers 1..s above
//!    `⌊0.5·0.04/s·255⌋`;
//! 4. `refine`: quadratic sub-pixel refinement, contrast and edge tests,
//!    OpenCV's packed octave, size and response;
//! 5. `orientation`: 36-bin gradient histogram, smoothed; every peak
//!    ≥ 0.8·max gives a keypoint, angle `360 − 10·bin`;
//! 6. `keypoints`: sort and de-duplicate (`removeDuplicatedSorted`), the
//!    optional `nfeatures` cut (`retainBest`: libstdc++'s `nth_element`,
//!    reproduced, so even the order of the kept keypoints is OpenCV's), back
//!    to input coordinates;
//! 7. `descriptor`: the 4×4×8 histogram, clamped at 0.2, scaled to 0..255.
//!
//! # OpenCV parity
//! The reference is OpenCV with `setUseOptimized(False)`, the code that runs
//! on a build without AVX2/IPP (on x86 wheels this is the SSE3 baseline: its
//! 4-lane loops are reproduced where they group sums differently from the
//! scalar code — the orientation smoothing and the descriptor's first norm).
//! No FMA is used anywhere. Shared primitives live in [`crate::image`]
//! (`filter_f32`, `resize_f32`, `fastmath_hal`, `kernel`). OpenCV's optimised
//! build itself agrees with its portable build on 99.8% of SIFT keypoints
//! (FMA in the blurs); `tests/sift_stages.rs` measures this crate against
//! the portable reference.
//!
//! On every fixture image this reproduces the reference exactly: the same
//! keypoints (all seven fields bit-equal, same order) and bit-identical
//! descriptors, also when describing OpenCV's keypoints with
//! [`Detector::compute`].
//!
//! A detection mask ([`Detector::detect_masked`]) is applied last, as in
//! `SIFT_Impl::detectAndCompute`: `runByPixelsMask` after `retainBest` and
//! the rescaling to input coordinates (so `nfeatures` counts unmasked
//! keypoints).
//!
//! # Performance
//! Blurs run in parallel bands with register-blocked loops, their two
//! passes fused through a ring of rows; extrema are scanned in parallel
//! bands of rows, the DoG rows computed on the fly into a three-row ring
//! (no DoG image is stored) and a vectorised 8-neighbour pre-test first;
//! descriptors run in parallel over keypoints, visited in memory order and
//! written back in keypoint order. Hot loops (blurs, extrema pre-test, orientation histogram,
//! descriptor) have AVX2 and AVX-512 builds chosen at run time (no FMA,
//! identical bits; `VPR_FORCE_SCALAR=1` / `VPR_FORCE_AVX2=1` cap the choice).
//! Nothing depends on the thread count (`tests/thread_invariance.rs`).
//! With the `profile` feature, `Sift::profile_stages` times each step.
//!
//! Elementary functions sit exactly where OpenCV calls them: `cosf`/`sinf`
//! (descriptor rotation) and `pow`/`exp` in double (σ schedule, kernel taps)
//! from the `libm` crate; `powf` (keypoint size) from the platform, because
//! OpenCV's glibc `powf` and musl's differ in the last bit on ~10% of
//! keypoints (see the determinism rule in [`crate::image`]).
//!
//! # Differences
//! - `enable_precise_upscale` (a `warpAffine` upsampling, off by default) is
//!   not offered; descriptors are `f32` (`CV_32F`, the default) only.
//! - No mask argument (the [`Detector`] trait has none).

pub(crate) mod base;
pub(crate) mod descriptor;
pub(crate) mod extrema;
pub(crate) mod keypoints;
pub(crate) mod orientation;
#[cfg(feature = "profile")]
mod profile;
pub(crate) mod pyramid;
pub(crate) mod refine;
#[cfg(feature = "stages")]
mod stages;

use crate::error::{Error, Result};
use crate::features::params::{Access, Bounds, Param, Params};
use crate::features::{DescriptorKind, Descriptors, Detector, Features, KeyPoint};
use crate::image::float::FloatImage;
use crate::image::GrayImage;
use descriptor::{sift_descriptor, DescScratch, SIFT_DESCR_LEN};
use keypoints::unpack_octave;
use rayon::prelude::*;
use refine::RefineParams;

/// SIFT parameters; `Default` equals `cv2.SIFT_create()`. The ranges are
/// those of [`Params::TABLE`], checked by [`Sift::new`].
#[derive(Clone, Debug, PartialEq)]
pub struct SiftParams {
    /// `nfeatures`: keep the best this many keypoints by response (ties kept);
    /// 0 keeps all; at most 10⁷. Default 0.
    pub n_features: usize,
    /// `nOctaveLayers`: DoG layers searched per octave, 1..=32. Default 3.
    pub n_octave_layers: usize,
    /// `contrastThreshold`: minimum |DoG| (0..1 intensity scale) times
    /// `n_octave_layers`, in (0, 10⁶]. Default 0.04.
    pub contrast_threshold: f64,
    /// `edgeThreshold`: maximum principal-curvature ratio `r` of the
    /// `tr²/det < (r+1)²/r` test, in (0, 10⁶]. Default 10.
    pub edge_threshold: f64,
    /// `sigma`: blur of octave 0's first image, in pixels of that octave, in
    /// (0, 100]. Default 1.6.
    pub sigma: f64,
}

impl Default for SiftParams {
    fn default() -> Self {
        SiftParams {
            n_features: 0,
            n_octave_layers: 3,
            contrast_threshold: 0.04,
            edge_threshold: 10.0,
            sigma: 1.6,
        }
    }
}

impl Params for SiftParams {
    const DETECTOR: &'static str = "sift";

    const TABLE: &'static [Param<Self>] = &[
        Param {
            key: "nfeatures",
            opencv: "nfeatures",
            doc: "keep the best this many keypoints by response (ties kept); 0 keeps all",
            access: Access::Int {
                min: 0,
                max: 10_000_000,
                get: |p| p.n_features as i64,
                set: |p, v| p.n_features = v as usize,
            },
        },
        Param {
            key: "n_octave_layers",
            opencv: "nOctaveLayers",
            doc: "DoG layers searched per octave",
            access: Access::Int {
                min: 1,
                max: 32,
                get: |p| p.n_octave_layers as i64,
                set: |p, v| p.n_octave_layers = v as usize,
            },
        },
        Param {
            key: "contrast_threshold",
            opencv: "contrastThreshold",
            doc: "minimum |DoG| (intensity 0..1) times n_octave_layers",
            access: Access::F64 {
                bounds: Bounds::above(0.0, 1e6),
                get: |p| p.contrast_threshold,
                set: |p, v| p.contrast_threshold = v,
            },
        },
        Param {
            key: "edge_threshold",
            opencv: "edgeThreshold",
            doc: "largest principal-curvature ratio kept",
            access: Access::F64 {
                bounds: Bounds::above(0.0, 1e6),
                get: |p| p.edge_threshold,
                set: |p, v| p.edge_threshold = v,
            },
        },
        Param {
            key: "sigma",
            opencv: "sigma",
            doc: "blur of the first octave's first image, in its pixels",
            access: Access::F64 {
                bounds: Bounds::above(0.0, 100.0),
                get: |p| p.sigma,
                set: |p, v| p.sigma = v,
            },
        },
    ];
}

/// The SIFT detector and descriptor.
#[derive(Clone, Debug, Default)]
pub struct Sift {
    params: SiftParams,
}

impl Sift {
    /// A detector with the given parameters.
    ///
    /// Fails if a parameter is outside its documented range.
    pub fn new(params: SiftParams) -> Result<Self> {
        params.validate()?;
        Ok(Sift { params })
    }

    /// The parameters.
    pub fn params(&self) -> &SiftParams {
        &self.params
    }

    fn refine_params(&self) -> RefineParams {
        RefineParams {
            n_layers: self.params.n_octave_layers,
            contrast_threshold: self.params.contrast_threshold as f32,
            edge_threshold: self.params.edge_threshold as f32,
            sigma: self.params.sigma as f32,
        }
    }

    /// Detected keypoints (input coordinates) and the Gaussian pyramid.
    ///
    /// A `mask` is applied as OpenCV applies it: `runByPixelsMask` last,
    /// after `retainBest` and the rescaling to input coordinates, so with
    /// `nfeatures > 0` fewer than `nfeatures` keypoints may remain.
    fn detect_with_pyramid(
        &self,
        image: &GrayImage,
        mask: Option<&GrayImage>,
    ) -> Result<(Vec<KeyPoint>, Vec<FloatImage>)> {
        crate::features::check_mask(image, mask)?;
        if image.width() == 0 || image.height() == 0 {
            // `Feature2D::detect` returns no keypoint for an empty image.
            return Ok((Vec::new(), Vec::new()));
        }
        let p = &self.params;
        let first_octave = -1;
        let base = base::initial_image(image, true, p.sigma as f32);
        let n_octaves = pyramid::octave_count(base.width(), base.height(), first_octave);
        let gpyr = pyramid::gaussian_pyramid(base, n_octaves, p.n_octave_layers, p.sigma)?;
        let mut kpts =
            extrema::find_scale_space_extrema(&gpyr, &self.refine_params(), p.contrast_threshold);
        keypoints::remove_duplicated_sorted(&mut kpts);
        if p.n_features > 0 {
            crate::features::keypoint_filter::retain_best(&mut kpts, p.n_features);
        }
        keypoints::to_input_coordinates(&mut kpts, first_octave);
        if let Some(m) = mask {
            crate::features::keypoint_filter::run_by_pixels_mask(&mut kpts, m);
        }
        Ok((kpts, gpyr))
    }

    /// `calcDescriptors`: one row per keypoint, in parallel over keypoints.
    ///
    /// Keypoints are visited grouped by pyramid image and sorted by row
    /// (so neighbouring work touches neighbouring memory) and each row is
    /// written back at its keypoint's index: every descriptor depends only
    /// on its own keypoint, so the order of work changes no value.
    fn describe(
        &self,
        gpyr: &[FloatImage],
        kpts: &[KeyPoint],
        first_octave: i32,
    ) -> Result<Vec<f32>> {
        let per = self.params.n_octave_layers + 3;
        let mut work = Vec::with_capacity(kpts.len());
        for (i, kpt) in kpts.iter().enumerate() {
            let (octave, layer, scale) = unpack_octave(kpt);
            let idx = (octave - first_octave) as usize * per + layer as usize;
            if octave < first_octave || layer as usize > per - 1 || idx >= gpyr.len() {
                return Err(Error::invalid(format!(
                    "SIFT keypoint octave {octave} layer {layer} outside the pyramid"
                )));
            }
            work.push((idx, kpt.y * scale, i, scale));
        }
        work.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)).then(a.2.cmp(&b.2)));
        let rows: Vec<(usize, [f32; SIFT_DESCR_LEN])> = work
            .par_iter()
            .map_init(DescScratch::default, |scratch, &(idx, _, i, scale)| {
                let kpt = &kpts[i];
                let size = kpt.size * scale;
                let ptf = (kpt.x * scale, kpt.y * scale);
                let mut angle = 360.0 - kpt.angle;
                if (angle - 360.0).abs() < f32::EPSILON {
                    angle = 0.0;
                }
                (
                    i,
                    sift_descriptor(&gpyr[idx], ptf, angle, size * 0.5, scratch),
                )
            })
            .collect();
        let mut data = vec![0.0f32; kpts.len() * SIFT_DESCR_LEN];
        for (i, row) in rows {
            data[i * SIFT_DESCR_LEN..(i + 1) * SIFT_DESCR_LEN].copy_from_slice(&row);
        }
        Ok(data)
    }
}

impl Detector for Sift {
    fn name(&self) -> &'static str {
        "sift"
    }

    fn spec(&self) -> String {
        self.params.canonical()
    }

    fn descriptor(&self) -> Option<DescriptorKind> {
        Some(DescriptorKind::Float {
            len: SIFT_DESCR_LEN,
        })
    }

    fn detect(&self, image: &GrayImage) -> Result<Vec<KeyPoint>> {
        self.detect_masked(image, None)
    }

    fn detect_and_compute(&self, image: &GrayImage) -> Result<Features> {
        self.detect_and_compute_masked(image, None)
    }

    fn detect_masked(&self, image: &GrayImage, mask: Option<&GrayImage>) -> Result<Vec<KeyPoint>> {
        Ok(self.detect_with_pyramid(image, mask)?.0)
    }

    fn detect_and_compute_masked(
        &self,
        image: &GrayImage,
        mask: Option<&GrayImage>,
    ) -> Result<Features> {
        let (keypoints, gpyr) = self.detect_with_pyramid(image, mask)?;
        let data = self.describe(&gpyr, &keypoints, -1)?;
        Ok(Features {
            keypoints,
            descriptors: Descriptors::Float {
                cols: SIFT_DESCR_LEN,
                data,
            },
        })
    }

    /// OpenCV's `compute` (`detectAndCompute` with provided keypoints): the
    /// pyramid spans the keypoints' octaves (doubled base only if one is at
    /// octave −1) and every keypoint is described, none dropped or changed.
    fn compute(&self, image: &GrayImage, keypoints: &[KeyPoint]) -> Result<Features> {
        let p = &self.params;
        let empty = Features {
            keypoints: Vec::new(),
            descriptors: Descriptors::Float {
                cols: SIFT_DESCR_LEN,
                data: Vec::new(),
            },
        };
        if keypoints.is_empty() {
            return Ok(empty);
        }
        if image.width() == 0 || image.height() == 0 {
            // OpenCV: "image is empty or has incorrect depth (!=CV_8U)".
            return Err(Error::invalid("SIFT compute: the image is empty"));
        }
        let mut first_octave = 0;
        let mut max_octave = i32::MIN;
        let mut n_layers = 0;
        for k in keypoints {
            let (o, l, _) = unpack_octave(k);
            first_octave = first_octave.min(o);
            max_octave = max_octave.max(o);
            n_layers = n_layers.max(l - 2);
        }
        if first_octave < -1 || n_layers > p.n_octave_layers as i32 {
            return Err(Error::invalid(format!(
                "SIFT keypoints need octave {first_octave} / {} layers; SIFT supports octave ≥ −1 and {} layers",
                n_layers + 2,
                p.n_octave_layers
            )));
        }
        let base = base::initial_image(image, first_octave < 0, p.sigma as f32);
        let n_octaves = (max_octave - first_octave + 1) as usize;
        let gpyr = pyramid::gaussian_pyramid(base, n_octaves, p.n_octave_layers, p.sigma)?;
        let data = self.describe(&gpyr, keypoints, first_octave)?;
        Ok(Features {
            keypoints: keypoints.to_vec(),
            descriptors: Descriptors::Float {
                cols: SIFT_DESCR_LEN,
                data,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_match_opencv() {
        let p = SiftParams::default();
        assert_eq!(p.n_features, 0);
        assert_eq!(p.n_octave_layers, 3);
        assert_eq!(p.contrast_threshold, 0.04);
        assert_eq!(p.edge_threshold, 10.0);
        assert_eq!(p.sigma, 1.6);
        assert!(Sift::new(SiftParams {
            sigma: 0.0,
            ..SiftParams::default()
        })
        .is_err());
    }

    #[test]
    fn blank_and_tiny_images_give_no_keypoints() {
        let sift = Sift::default();
        for (w, h) in [(0, 0), (0, 5), (5, 0), (1, 1), (3, 2), (40, 30)] {
            let f = sift
                .detect_and_compute(&GrayImage::filled(w, h, 128))
                .unwrap();
            assert!(f.keypoints.is_empty());
            assert_eq!(f.descriptors.rows(), 0);
        }
        let k = KeyPoint {
            x: 1.0,
            y: 1.0,
            size: 2.0,
            angle: 0.0,
            response: 0.0,
            octave: 0,
            class_id: -1,
        };
        assert!(sift.compute(&GrayImage::filled(0, 0, 0), &[k]).is_err());
    }

    #[test]
    fn a_bright_blob_is_found_and_described() {
        let (w, h) = (64usize, 64usize);
        let data = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32 - 31.3, (i / w) as f32 - 30.6);
                (40.0 + 180.0 * (-(x * x + y * y) / 18.0).exp()) as u8
            })
            .collect();
        let img = GrayImage::from_vec(w, h, data).unwrap();
        let sift = Sift::default();
        let f = sift.detect_and_compute(&img).unwrap();
        assert!(!f.keypoints.is_empty());
        assert!(f
            .keypoints
            .iter()
            .any(|k| (k.x - 31.3).abs() < 1.0 && (k.y - 30.6).abs() < 1.0));
        assert_eq!(f.descriptors.rows(), f.keypoints.len());
        // compute describes every given keypoint and keeps it unchanged.
        let again = sift.compute(&img, &f.keypoints).unwrap();
        assert_eq!(again.keypoints, f.keypoints);
        assert_eq!(again.descriptors.rows(), f.keypoints.len());
        // A keypoint outside the supported octaves is an error, not a panic.
        let bad = KeyPoint {
            octave: 254,
            ..f.keypoints[0]
        };
        assert!(sift.compute(&img, &[bad]).is_err());
    }
}
