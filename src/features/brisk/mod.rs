//! BRISK: Binary Robust Invariant Scalable Keypoints (Leutenegger, Chli,
//! Siegwart, ICCV 2011), bit for bit as OpenCV 4.10's `cv2.BRISK_create()`.
//!
//! # Algorithm
//! BRISK finds corners that are maxima both in the image plane and across
//! scale, then describes each by 512 brightness comparisons between
//! smoothed samples of a fixed ring pattern, rotated to the keypoint's
//! dominant gradient direction. Binary strings compare by Hamming distance.
//! 1. **Scale space** (`scale_space.rs`): `2·octaves` layers, octaves `c_i`
//!    (the image halved `i` times) interleaved with intra-octaves `d_i`
//!    (starting from a 2/3 reduction), all made with `INTER_AREA`; scales
//!    1, 1.5, 2, 3, 4, 6, ….
//! 2. **Corners**: OAST-9/16 ([`agast`](crate::features::agast)) at
//!    `thresh` on every layer, without suppression; the score of a pixel is
//!    the largest threshold at which it is still a corner.
//! 3. **2-D maxima** (`nonmax.rs`): ≥ all 8 neighbours, ties broken by a
//!    smoothed score.
//! 4. **3-D refinement** (`refine.rs`): the corner must also beat the
//!    interpolated scores of the layers above and below; a 2-D quadratic
//!    fit in each layer and a parabola across the three give the sub-pixel
//!    position, the continuous scale and the response, kept when
//!    `response > thresh`. `size = 12·scale`, `octave` = layer index.
//! 5. **Pattern** (`pattern.rs`): 60 points on rings of radii
//!    `0.85·patternScale·{0, 2.9, 4.9, 7.4, 10.8}`, each smoothed by a box
//!    of half-size σ growing with the ring; 64 scales, 1024 rotations.
//!    512 short pairs (distance < 5.85·patternScale) make the bits, 870 long
//!    pairs (distance > 8.2·patternScale) estimate the orientation.
//! 6. **Description** (`descriptor.rs`, `intensity.rs`): keypoints too close to
//!    the border for their pattern scale are dropped; the long-pair
//!    gradient gives the angle, and the short pairs of the rotated pattern
//!    the 64 bytes.
//!
//! # OpenCV parity
//! `features2d/src/brisk.cpp` (whole file, `BRISK_Impl`, `BriskLayer`,
//! `BriskScaleSpace`), with `agast.cpp` and `agast_score.cpp`, OpenCV 4.10.
//! OpenCV's optimised and portable builds give identical BRISK output, and
//! this module follows its integer and fixed-point arithmetic, its float
//! expressions in their order, its C casts (truncation toward zero) and the
//! lazily filled score cache whose state `isMax2D` sees. The target is
//! exact: the same keypoints in the same order, every field equal, every
//! descriptor byte equal (`tests/brisk_parity.rs`).
//!
//! Deliberate differences: OpenCV precomputes all 3.9 million rotated and
//! scaled pattern points (47 MB); here each point is computed when needed
//! from the same factors with the same operations (`pattern.rs`). OpenCV
//! scores pixels lazily with a binary search over decision trees; here all
//! scores of a layer are computed up front in SIMD lanes, and the cache
//! only records which values OpenCV would have filled. An image so small
//! that a layer would be empty gives no keypoints on it (OpenCV throws).
//! `sin`, `cos`, `atan2`, `pow` and `logf` come from `libm`.
//!
//! A detection mask ([`Brisk::detect_masked`]) is applied as
//! `computeKeypointsNoOrientation` applies it: `runByPixelsMask` on the
//! scale-space keypoints, before the border filter and the orientation.
//!
//! # Conventions
//! Angles in degrees in `[0, 360)`, measured from the x axis towards y
//! (clockwise on screen, y down), as `cv::KeyPoint::angle`. Descriptor bit
//! `k` (short pair `k`) is bit `k mod 8` of byte `k / 8`.
//!
//! # Example
//! ```
//! use vpr::features::brisk::{Brisk, BriskParams};
//! use vpr::image::GrayImage;
//!
//! // A bright square on a dark background has four corners.
//! let mut img = GrayImage::filled(96, 96, 20);
//! for y in 32..64 {
//!     for x in 32..64 {
//!         img.data_mut()[y * 96 + x] = 220;
//!     }
//! }
//! let brisk = Brisk::new(BriskParams::default())?;
//! let features = brisk.detect_and_compute(&img)?;
//! assert_eq!(features.descriptors.rows(), features.keypoints.len());
//! assert_eq!(features.descriptors.cols(), 64);
//! assert!(brisk.detect_and_compute(&GrayImage::filled(64, 64, 128))?.keypoints.is_empty());
//! # Ok::<(), vpr::error::Error>(())
//! ```

pub(crate) mod descriptor;
pub(crate) mod intensity;
pub(crate) mod nonmax;
pub(crate) mod pattern;
pub(crate) mod refine;
pub(crate) mod scale_space;
#[cfg(feature = "stages")]
mod stages;

use super::params::{Access, Bounds, Param, Params};
use super::{DescriptorKind, Descriptors, Detector, Features, KeyPoint};
use crate::error::{Error, Result};
use crate::image::integral::Integral;
use crate::image::GrayImage;
use intensity::Sampler;
use pattern::Pattern;

/// `BRISK::create(thresh, octaves, patternScale)` parameters; `Default`
/// equals `cv2.BRISK_create()`. The ranges are those of [`Params::TABLE`],
/// checked by [`Brisk::new`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BriskParams {
    /// AGAST detection threshold and minimum refined score (`thresh`, gray
    /// levels, 0..=255; default 30).
    pub thresh: i32,
    /// Detection octaves (`octaves`, 0..=8; 0 detects on the image alone;
    /// default 3, i.e. 6 layers).
    pub octaves: i32,
    /// Scale of the sampling pattern (`patternScale`, > 0 and ≤ 16;
    /// default 1.0).
    pub pattern_scale: f32,
}

impl Default for BriskParams {
    fn default() -> Self {
        BriskParams {
            thresh: 30,
            octaves: 3,
            pattern_scale: 1.0,
        }
    }
}

/// Largest `octaves` accepted: 8 octaves reduce the image 2⁸ = 256 times,
/// more than any image supports (OpenCV sets no bound).
const MAX_OCTAVES: i32 = 8;
/// Largest `pattern_scale` accepted: 16 times the standard pattern (which
/// then spans ±147 px at scale 1, ±4400 px at the largest scale).
const MAX_PATTERN_SCALE: f32 = 16.0;

/// A configured BRISK detector and descriptor (immutable, `Send + Sync`).
#[derive(Clone, Debug)]
pub struct Brisk {
    params: BriskParams,
    pattern: Pattern,
}

impl Brisk {
    /// Builds the pattern for `params` (`BRISK::create`).
    pub fn new(params: BriskParams) -> Result<Brisk> {
        params.validate()?;
        Ok(Brisk {
            params,
            pattern: Pattern::new(params.pattern_scale),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &BriskParams {
        &self.params
    }

    /// Descriptor length in bytes (`descriptorSize()`, 64 for the standard pattern).
    pub fn descriptor_bytes(&self) -> usize {
        self.pattern.bytes()
    }

    /// Keypoints with their orientation (`detect`): border keypoints
    /// dropped, angles in `[0, 360)`.
    pub fn detect(&self, image: &GrayImage) -> Result<Vec<KeyPoint>> {
        self.detect_masked(image, None)
    }

    /// [`Brisk::detect`] with OpenCV's detection mask: `runByPixelsMask`
    /// after the scale-space detection, before the border filter and the
    /// orientation (`computeKeypointsNoOrientation`).
    pub fn detect_masked(
        &self,
        image: &GrayImage,
        mask: Option<&GrayImage>,
    ) -> Result<Vec<KeyPoint>> {
        crate::features::check_mask(image, mask)?;
        let mut kps = self.keypoints_without_orientation(image, mask);
        self.run(image, &mut kps, false);
        Ok(kps)
    }

    /// Keypoints and descriptors (`detectAndCompute`).
    pub fn detect_and_compute(&self, image: &GrayImage) -> Result<Features> {
        self.detect_and_compute_masked(image, None)
    }

    /// [`Brisk::detect_and_compute`] with OpenCV's detection mask, applied
    /// as in [`Brisk::detect_masked`].
    pub fn detect_and_compute_masked(
        &self,
        image: &GrayImage,
        mask: Option<&GrayImage>,
    ) -> Result<Features> {
        crate::features::check_mask(image, mask)?;
        let mut kps = self.keypoints_without_orientation(image, mask);
        let data = self.run(image, &mut kps, true);
        Ok(self.features(kps, data))
    }

    /// Descriptors of given keypoints (`compute`): keypoints too close to
    /// the border are dropped and every angle is recomputed, as OpenCV does.
    pub fn compute(&self, image: &GrayImage, keypoints: &[KeyPoint]) -> Result<Features> {
        let mut kps = keypoints.to_vec();
        if kps
            .iter()
            .any(|k| !(k.x.is_finite() && k.y.is_finite() && k.size.is_finite()))
        {
            return Err(Error::invalid(
                "brisk compute: keypoint with a non-finite position or size",
            ));
        }
        let data = self.run(image, &mut kps, true);
        Ok(self.features(kps, data))
    }

    fn features(&self, keypoints: Vec<KeyPoint>, data: Vec<u8>) -> Features {
        Features {
            keypoints,
            descriptors: Descriptors::Binary {
                cols: self.pattern.bytes(),
                data,
            },
        }
    }

    /// `computeKeypointsNoOrientation`.
    fn keypoints_without_orientation(
        &self,
        image: &GrayImage,
        mask: Option<&GrayImage>,
    ) -> Vec<KeyPoint> {
        let layers = if self.params.octaves == 0 {
            1
        } else {
            2 * self.params.octaves as usize
        };
        let mut pyr = scale_space::build_pyramid(image, layers);
        let mut kps = refine::get_keypoints(&mut pyr, self.params.thresh);
        if let Some(m) = mask {
            crate::features::keypoint_filter::run_by_pixels_mask(&mut kps, m);
        }
        kps
    }

    /// `computeDescriptorsAndOrOrientation` on `kps`: drops border
    /// keypoints, orients the rest and, when `descriptors`, describes them.
    fn run(&self, image: &GrayImage, kps: &mut Vec<KeyPoint>, descriptors: bool) -> Vec<u8> {
        let scales =
            descriptor::drop_border_keypoints(&self.pattern, kps, image.width(), image.height());
        if kps.is_empty() {
            return Vec::new();
        }
        let integral = Integral::new(image);
        let sampler = Sampler {
            img: image.data(),
            cols: image.width(),
            integral: integral.sums(),
        };
        descriptor::describe(&self.pattern, &sampler, kps, &scales, descriptors)
    }
}

impl Params for BriskParams {
    const DETECTOR: &'static str = "brisk";

    const TABLE: &'static [Param<Self>] = &[
        Param {
            key: "thresh",
            opencv: "thresh",
            doc: "AGAST threshold and minimum refined score, in gray levels",
            access: Access::Int {
                min: 0,
                max: 255,
                get: |p| i64::from(p.thresh),
                set: |p, v| p.thresh = v as i32,
            },
        },
        Param {
            key: "octaves",
            opencv: "octaves",
            doc: "detection octaves (0: the image alone; n: 2n layers)",
            access: Access::Int {
                min: 0,
                max: MAX_OCTAVES as i64,
                get: |p| i64::from(p.octaves),
                set: |p, v| p.octaves = v as i32,
            },
        },
        Param {
            key: "pattern_scale",
            opencv: "patternScale",
            doc: "scale of the sampling pattern",
            access: Access::F32 {
                bounds: Bounds::above(0.0, MAX_PATTERN_SCALE as f64),
                get: |p| p.pattern_scale,
                set: |p, v| p.pattern_scale = v,
            },
        },
    ];
}

impl Detector for Brisk {
    fn name(&self) -> &'static str {
        "brisk"
    }

    fn spec(&self) -> String {
        self.params.canonical()
    }

    fn descriptor(&self) -> Option<DescriptorKind> {
        Some(DescriptorKind::Binary {
            bytes: self.pattern.bytes(),
        })
    }

    fn detect(&self, image: &GrayImage) -> Result<Vec<KeyPoint>> {
        Brisk::detect(self, image)
    }

    fn detect_and_compute(&self, image: &GrayImage) -> Result<Features> {
        Brisk::detect_and_compute(self, image)
    }

    fn detect_masked(&self, image: &GrayImage, mask: Option<&GrayImage>) -> Result<Vec<KeyPoint>> {
        Brisk::detect_masked(self, image, mask)
    }

    fn detect_and_compute_masked(
        &self,
        image: &GrayImage,
        mask: Option<&GrayImage>,
    ) -> Result<Features> {
        Brisk::detect_and_compute_masked(self, image, mask)
    }

    fn compute(&self, image: &GrayImage, keypoints: &[KeyPoint]) -> Result<Features> {
        Brisk::compute(self, image, keypoints)
    }
}
