//! SURF: speeded-up robust features, reproducing OpenCV 4.10's
//! `cv2.xfeatures2d.SURF_create()` (`opencv_contrib/modules/xfeatures2d/src/surf.cpp`).
//!
//! SURF finds blobs as maxima of the determinant of an approximate Hessian
//! and describes each with summed Haar wavelet responses. Its trick is that
//! every filter is a handful of boxes, so each response costs a few lookups
//! in an integral image whatever the scale: the scale space is built by
//! growing the filters, never by blurring or shrinking the image.
//!
//! Bay, Ess, Tuytelaars & Van Gool, "Speeded-Up Robust Features (SURF)",
//! Computer Vision and Image Understanding 110(3), 2008; the interpolation
//! is Brown & Lowe, "Invariant Features from Interest Point Groups", BMVC 2002.
//!
//! **OpenCV ships SURF as "nonfree"**: it is in opencv_contrib and compiled
//! only with `-DOPENCV_ENABLE_NONFREE=ON`, because SURF was patented; the
//! pip wheels do not contain it. The references of this crate come from
//! such a build, made by `tools/build_opencv_nonfree.sh`.
//!
//! # Algorithm, in OpenCV's order, one module per step
//! 1. the integral image of the 8-bit input, in 32-bit integers
//!    ([`crate::image::integral`]);
//! 2. `hessian`: for octave `o` and layer `l`, box filters of size
//!    `(9 + 6l)·2ᵒ` sampled every `2ᵒ` pixels, `det = Dxx·Dyy − 0.81·Dxy²`;
//!    box corners `cvRound((size/9)·c)`, box sums in `f64`, `det` in `f32`
//!    (`haar`: the box-filter evaluation shared with the orientation);
//! 3. `extrema`: strict maxima over the 3×3×3 neighbourhood above
//!    `hessian_threshold`, one Newton step of quadratic interpolation in
//!    (x, y, size) (kept only if every offset is within ±1), then the sort
//!    by response ↓, size ↓, octave ↓, y ↓, x ↑;
//! 4. `orientation`: with `s = 1.2·size/9`, Haar responses of side `4s` at
//!    113 points of a disc of radius `6s`, Gaussian weighted (σ = 2.5s); the
//!    longest vector sum over a sliding 60° window gives the angle
//!    (`upright`: 270°, OpenCV's value for "no rotation");
//! 5. `descriptor`: a `21s` window rotated to the angle and sampled
//!    bilinearly, `INTER_AREA`-resized to 21×21, 2×2 Haar gradients weighted
//!    by a σ = 3.3 Gaussian, 4×4 cells of (Σdx, Σdy, Σ|dx|, Σ|dy|)
//!    (`extended`: 8 values, split by sign), normalised to unit length.
//!
//! Keypoints whose orientation wavelet is larger than the image, or with
//! no orientation sample inside it, are dropped (as OpenCV drops them).
//!
//! # OpenCV parity
//! `surf.cpp` of opencv_contrib 4.10.0: `calcLayerDetAndTrace` (`:172`),
//! `findMaximaInLayer` (`:351`), `interpolateKeypoint` (`:234`),
//! `KeypointGreater` (`:450`), `SURFInvoker` (`:520`–`:854`) and
//! `detectAndCompute` (`:886`), run single-threaded on the CPU path (the
//! OpenCL path is not reproduced). `surf.cpp` is baseline code, so there
//! is no FMA to reproduce; every `f32`/`f64` operation is done in OpenCV's
//! order and precision, and `fastAtan2`, `getGaussianKernel`, `cvRound`,
//! `Matx33f::solve` and `INTER_AREA` come from [`crate::image`]. The
//! descriptor rotation uses glibc's `sinf`/`cosf` as OpenCV does
//! ([`crate::image::sincosf`]; the libm crate's differ in the last bit on a
//! few angles, see `window`). Note `SURF_DESC_SIGMA` is the `float` 3.3. On every fixture
//! image the output is bit-identical to OpenCV's: the same keypoints in the
//! same order, every field and every descriptor value equal, also for
//! `compute`, `extended` and `upright` (`tests/surf_parity.rs`).
//!
//! A detection mask ([`Detector::detect_masked`]) enters where
//! `SURF_Impl::detectAndCompute` uses it: maxima whose filter box is less
//! than half inside the mask are skipped, then keypoints on zero mask
//! pixels (at `cvRound` of their position) dropped (`extrema`).
//!
//! # Conventions
//! Keypoint coordinates are input pixels; `size` is the filter size (the
//! blob's diameter is about `size·1.2/9·2`); `angle` in degrees [0, 360),
//! from the x axis towards y (down); `octave` is the octave index; `class_id`
//! is the sign of the Laplacian `Dxx + Dyy` (+1 for a dark blob on a
//! lighter ground, −1 for a bright one), which matchers may use to skip
//! comparisons; `response` is the determinant at the detected sample.
//!
//! # Differences
//! No mask argument (the [`Detector`] trait has none); colour input is
//! already gray here. [`Surf::compute`] rejects keypoints with non-finite
//! coordinates, and keypoints too small to sample (`21·s < 1`), for which
//! OpenCV's `resize` fails.
//!
//! # Example
//! ```
//! use vpr::features::surf::{Surf, SurfParams};
//! use vpr::features::Detector;
//! use vpr::image::GrayImage;
//!
//! // A dark disc of radius 6 on a light ground, centred off the pixel grid
//! // (a perfectly symmetric blob has tied maxima, which the strict 3×3×3
//! // test rejects): one blob.
//! let (w, h) = (96usize, 96usize);
//! let data = (0..w * h)
//!     .map(|i| {
//!         let (x, y) = ((i % w) as f32 - 47.3, (i / w) as f32 - 46.6);
//!         if x * x + y * y < 36.0 { 40 } else { 200 }
//!     })
//!     .collect();
//! let img = GrayImage::from_vec(w, h, data)?;
//! let surf = Surf::new(SurfParams::default())?;
//! let f = surf.detect_and_compute(&img)?;
//! let near = |k: &&vpr::features::KeyPoint| (k.x - 47.3).abs() < 0.5 && (k.y - 46.6).abs() < 0.5;
//! let blob = f.keypoints.iter().find(near).expect("the disc is found");
//! assert_eq!(blob.class_id, 1); // a dark blob: positive Laplacian
//! assert_eq!(f.descriptors.cols(), 64);
//! # Ok::<(), vpr::error::Error>(())
//! ```

pub(crate) mod descriptor;
pub(crate) mod extrema;
pub(crate) mod haar;
pub(crate) mod hessian;
pub(crate) mod orientation;
#[cfg(feature = "stages")]
mod stages;
pub(crate) mod window;

use crate::error::{Error, Result};
use crate::features::params::{Access, Bounds, Param, Params};
use crate::features::{DescriptorKind, Descriptors, Detector, Features, KeyPoint};
use crate::image::GrayImage;
use descriptor::{DescScratch, Rotation, SURF_DESC_LEN, SURF_DESC_LEN_EXTENDED};
use haar::Integral;
use hessian::{layer_size, Layer, SAMPLE_STEP0};
use orientation::{OriSamples, OriScratch};
use rayon::prelude::*;

/// Largest `n_octaves` accepted: filter sizes stay far inside `i32`.
#[doc(hidden)]
pub const MAX_OCTAVES: usize = 24;
/// Largest `n_octave_layers` accepted.
#[doc(hidden)]
pub const MAX_OCTAVE_LAYERS: usize = 32;
/// `360 − 90`: the angle OpenCV gives every keypoint with `upright`.
const UPRIGHT_ANGLE: f32 = 360.0 - 90.0;
/// `1.2/9`: the σ per unit of filter size (a 9×9 filter approximates σ = 1.2).
const SCALE_PER_SIZE: (f32, f32) = (1.2, 9.0);

/// SURF parameters; `Default` equals `cv2.xfeatures2d.SURF_create()`. The
/// ranges are those of [`Params::TABLE`], checked by [`Surf::new`].
#[derive(Clone, Debug, PartialEq)]
pub struct SurfParams {
    /// `hessianThreshold`: minimum determinant of a keypoint (compared in
    /// `f32`), 0..=1e12. Default 100.
    pub hessian_threshold: f64,
    /// `nOctaves`: octaves of the scale space, 1..=[`MAX_OCTAVES`]. Default 4.
    pub n_octaves: usize,
    /// `nOctaveLayers`: layers searched per octave (each octave computes
    /// two more), 1..=[`MAX_OCTAVE_LAYERS`]. Default 3.
    pub n_octave_layers: usize,
    /// `extended`: 128-value descriptors instead of 64. Default false.
    pub extended: bool,
    /// `upright`: skip the orientation (every angle is 270°) and sample the
    /// descriptor axis-aligned. Default false.
    pub upright: bool,
}

impl Default for SurfParams {
    fn default() -> Self {
        SurfParams {
            hessian_threshold: 100.0,
            n_octaves: 4,
            n_octave_layers: 3,
            extended: false,
            upright: false,
        }
    }
}

/// Largest `hessian_threshold` accepted through a spec (any `f32` threshold
/// above ~1e12 finds nothing on 8-bit images).
const MAX_HESSIAN_THRESHOLD: f64 = 1e12;

impl Params for SurfParams {
    const DETECTOR: &'static str = "surf";

    const TABLE: &'static [Param<Self>] = &[
        Param {
            key: "hessian_threshold",
            opencv: "hessianThreshold",
            doc: "minimum Hessian determinant of a keypoint",
            access: Access::F64 {
                bounds: Bounds::closed(0.0, MAX_HESSIAN_THRESHOLD),
                get: |p| p.hessian_threshold,
                set: |p, v| p.hessian_threshold = v,
            },
        },
        Param {
            key: "n_octaves",
            opencv: "nOctaves",
            doc: "octaves of the scale space",
            access: Access::Int {
                min: 1,
                max: MAX_OCTAVES as i64,
                get: |p| p.n_octaves as i64,
                set: |p, v| p.n_octaves = v as usize,
            },
        },
        Param {
            key: "n_octave_layers",
            opencv: "nOctaveLayers",
            doc: "layers searched per octave (each octave computes two more)",
            access: Access::Int {
                min: 1,
                max: MAX_OCTAVE_LAYERS as i64,
                get: |p| p.n_octave_layers as i64,
                set: |p, v| p.n_octave_layers = v as usize,
            },
        },
        Param {
            key: "extended",
            opencv: "extended",
            doc: "128-value descriptors instead of 64",
            access: Access::Bool {
                get: |p| p.extended,
                set: |p, v| p.extended = v,
            },
        },
        Param {
            key: "upright",
            opencv: "upright",
            doc: "no orientation (every angle 270°), axis-aligned descriptors",
            access: Access::Bool {
                get: |p| p.upright,
                set: |p, v| p.upright = v,
            },
        },
    ];
}

/// The SURF detector and descriptor.
#[derive(Clone, Debug)]
pub struct Surf {
    params: SurfParams,
    ori_samples: OriSamples,
    desc_weights: Vec<f32>,
}

impl Default for Surf {
    fn default() -> Self {
        Surf::new(SurfParams::default()).expect("the defaults are valid")
    }
}

impl Surf {
    /// A detector with the given parameters.
    ///
    /// Fails if a parameter is outside its documented range.
    pub fn new(params: SurfParams) -> Result<Self> {
        params.validate()?;
        Ok(Surf {
            params,
            ori_samples: OriSamples::new(),
            desc_weights: descriptor::descriptor_weights(),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &SurfParams {
        &self.params
    }

    /// Values per descriptor: 64, or 128 with `extended`.
    pub fn descriptor_len(&self) -> usize {
        if self.params.extended {
            SURF_DESC_LEN_EXTENDED
        } else {
            SURF_DESC_LEN
        }
    }

    fn features(&self, keypoints: Vec<KeyPoint>, data: Vec<f32>) -> Features {
        Features {
            keypoints,
            descriptors: Descriptors::Float {
                cols: self.descriptor_len(),
                data,
            },
        }
    }

    /// `fastHessianDetector`: the scale space and its maxima, sorted.
    ///
    /// Octaves are independent, and a maximum needs only its layer and the
    /// two next to it, so each octave keeps three layers at a time; the
    /// keypoints come out in OpenCV's order (octave, layer, row, column)
    /// before the sort.
    ///
    /// With a `mask` (checked against the image by the caller), samples
    /// mostly outside it are skipped and keypoints on its zero pixels
    /// dropped, see [`extrema`].
    fn fast_hessian(&self, sum: &Integral, mask: Option<&GrayImage>) -> Vec<KeyPoint> {
        self.fast_hessian_tapped::<false>(sum, mask, &mut Vec::new())
    }

    /// [`Surf::fast_hessian`], and with `TAP` a copy of every layer it
    /// computes, octave by octave, pushed on `layers` (a compile-time
    /// constant: without it nothing is copied).
    fn fast_hessian_tapped<const TAP: bool>(
        &self,
        sum: &Integral,
        mask: Option<&GrayImage>,
        layers: &mut Vec<(usize, Layer)>,
    ) -> Vec<KeyPoint> {
        let p = &self.params;
        let threshold = p.hessian_threshold as f32;
        let min_side = (sum.rows - 1).min(sum.cols - 1) as i64;
        // `cv::min(mask, 1, mask1); integral(mask1, msum, CV_32S)`.
        let mask_sum = mask.map(|m| {
            let ones: Vec<u8> = m.data().iter().map(|&v| v.min(1)).collect();
            Integral::new(&GrayImage::from_vec(m.width(), m.height(), ones).expect("same size"))
        });
        let mut kpts = Vec::new();
        for octave in 0..p.n_octaves {
            // No filter of this octave fits: neither here nor above can a
            // maximum exist (OpenCV computes nothing for such layers either).
            if ((hessian::SURF_HAAR_SIZE0 as i64) << octave) > min_side {
                break;
            }
            let step = SAMPLE_STEP0 << octave;
            let mut below = Layer::compute(sum, layer_size(octave, 0), step);
            let mut mid = Layer::compute(sum, layer_size(octave, 1), step);
            if TAP {
                layers.extend([(octave, below.clone()), (octave, mid.clone())]);
            }
            for layer in 1..=p.n_octave_layers {
                let above = Layer::compute(sum, layer_size(octave, layer + 1), step);
                if TAP {
                    layers.push((octave, above.clone()));
                }
                extrema::find_maxima_in_layer(
                    sum,
                    mask_sum.as_ref(),
                    [&below, &mid, &above],
                    octave,
                    threshold,
                    &mut kpts,
                );
                below = std::mem::replace(&mut mid, above);
            }
        }
        extrema::sort_keypoints(&mut kpts);
        if let Some(m) = mask {
            crate::features::keypoint_filter::run_by_rounded_mask(&mut kpts, m);
        }
        kpts
    }

    /// `SURFInvoker` over all keypoints and the removal of the dropped
    /// ones: the kept keypoints (angle set) and, if `describe`, their
    /// descriptors. Keypoints run in parallel; each result depends only on
    /// its own keypoint and results are kept in keypoint order.
    fn orient_and_describe(
        &self,
        image: &GrayImage,
        sum: &Integral,
        kpts: Vec<KeyPoint>,
        describe: bool,
    ) -> Result<(Vec<KeyPoint>, Vec<f32>)> {
        let len = self.descriptor_len();
        let upright = self.params.upright;
        type Row = Result<Option<(KeyPoint, Vec<f32>)>>;
        let rows: Vec<Row> = kpts
            .into_par_iter()
            .map_init(
                || (OriScratch::default(), DescScratch::default()),
                |(ori_scratch, desc_scratch), mut kp| -> Row {
                    // OpenCV removes every keypoint whose size is not > 0.
                    if kp.size.is_nan() || kp.size <= 0.0 {
                        return Ok(None);
                    }
                    let s = kp.size * SCALE_PER_SIZE.0 / SCALE_PER_SIZE.1;
                    let gws = orientation::grad_wav_size(s);
                    if (sum.rows as i64) < gws as i64 || (sum.cols as i64) < gws as i64 {
                        return Ok(None);
                    }
                    kp.angle = if upright {
                        UPRIGHT_ANGLE
                    } else {
                        match orientation::dominant_orientation(
                            sum,
                            &self.ori_samples,
                            (kp.x, kp.y),
                            s,
                            gws,
                            ori_scratch,
                        ) {
                            Some(a) => a,
                            None => return Ok(None),
                        }
                    };
                    if !describe {
                        return Ok(Some((kp, Vec::new())));
                    }
                    let win = descriptor::window_size(s);
                    if win == 0 {
                        return Err(Error::invalid(format!(
                            "SURF keypoint of size {} is too small to describe",
                            kp.size
                        )));
                    }
                    let rotation = if upright {
                        Rotation::Upright
                    } else {
                        Rotation::Angle(kp.angle)
                    };
                    let mut out = vec![0.0f32; len];
                    descriptor::describe(
                        image,
                        (kp.x, kp.y),
                        win,
                        rotation,
                        &self.desc_weights,
                        desc_scratch,
                        &mut out,
                    );
                    Ok(Some((kp, out)))
                },
            )
            .collect();
        let mut keypoints = Vec::with_capacity(rows.len());
        let mut data = Vec::with_capacity(if describe { rows.len() * len } else { 0 });
        for row in rows {
            if let Some((kp, d)) = row? {
                keypoints.push(kp);
                data.extend_from_slice(&d);
            }
        }
        Ok((keypoints, data))
    }
}

impl Detector for Surf {
    fn name(&self) -> &'static str {
        "surf"
    }

    fn spec(&self) -> String {
        self.params.canonical()
    }

    fn descriptor(&self) -> Option<DescriptorKind> {
        Some(DescriptorKind::Float {
            len: self.descriptor_len(),
        })
    }

    /// Keypoints with their orientation (OpenCV's `detect`, which runs the
    /// orientation stage too and drops what it cannot orient).
    fn detect(&self, image: &GrayImage) -> Result<Vec<KeyPoint>> {
        self.detect_masked(image, None)
    }

    fn detect_and_compute(&self, image: &GrayImage) -> Result<Features> {
        self.detect_and_compute_masked(image, None)
    }

    fn detect_masked(&self, image: &GrayImage, mask: Option<&GrayImage>) -> Result<Vec<KeyPoint>> {
        crate::features::check_mask(image, mask)?;
        let sum = Integral::new(image);
        let kpts = self.fast_hessian(&sum, mask);
        Ok(self.orient_and_describe(image, &sum, kpts, false)?.0)
    }

    fn detect_and_compute_masked(
        &self,
        image: &GrayImage,
        mask: Option<&GrayImage>,
    ) -> Result<Features> {
        crate::features::check_mask(image, mask)?;
        let sum = Integral::new(image);
        let kpts = self.fast_hessian(&sum, mask);
        let (keypoints, data) = self.orient_and_describe(image, &sum, kpts, true)?;
        Ok(self.features(keypoints, data))
    }

    /// OpenCV's `compute`: the angle of each keypoint is recomputed (270°
    /// with `upright`) and keypoints that cannot be oriented are dropped;
    /// the other fields are kept.
    ///
    /// Fails on a keypoint with a non-finite position or too small to
    /// sample (`(int)(21·1.2·size/9) = 0`, where OpenCV's `resize` fails).
    fn compute(&self, image: &GrayImage, keypoints: &[KeyPoint]) -> Result<Features> {
        if let Some(k) = keypoints
            .iter()
            .find(|k| !(k.x.is_finite() && k.y.is_finite()))
        {
            return Err(Error::invalid(format!(
                "SURF compute: keypoint at ({}, {}) is not finite",
                k.x, k.y
            )));
        }
        let sum = Integral::new(image);
        let (keypoints, data) = self.orient_and_describe(image, &sum, keypoints.to_vec(), true)?;
        Ok(self.features(keypoints, data))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::registry::detector;

    #[test]
    fn spec_round_trips_and_checks_ranges() {
        let d = detector("surf:extended=true,hessian_threshold=400.5").unwrap();
        assert_eq!(
            d.spec(),
            "surf:hessian_threshold=400.5,n_octaves=4,n_octave_layers=3,extended=true,upright=false"
        );
        assert_eq!(d.descriptor(), Some(DescriptorKind::Float { len: 128 }));
        for bad in [
            "surf:hessian_threshold=-1",
            "surf:n_octaves=0",
            "surf:n_octave_layers=33",
            "surf:upright=yes",
        ] {
            assert!(detector(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn defaults_match_opencv() {
        let p = SurfParams::default();
        assert_eq!(p.hessian_threshold, 100.0);
        assert_eq!(p.n_octaves, 4);
        assert_eq!(p.n_octave_layers, 3);
        assert!(!p.extended && !p.upright);
        for bad in [
            SurfParams {
                hessian_threshold: -1.0,
                ..SurfParams::default()
            },
            SurfParams {
                n_octaves: 0,
                ..SurfParams::default()
            },
            SurfParams {
                n_octave_layers: MAX_OCTAVE_LAYERS + 1,
                ..SurfParams::default()
            },
        ] {
            assert!(Surf::new(bad).is_err());
        }
    }

    #[test]
    fn blank_and_tiny_images_give_no_keypoints() {
        let surf = Surf::default();
        for (w, h) in [(1, 1), (3, 2), (24, 24), (60, 40)] {
            let f = surf
                .detect_and_compute(&GrayImage::filled(w, h, 128))
                .unwrap();
            assert!(f.keypoints.is_empty());
            assert_eq!(f.descriptors.rows(), 0);
        }
    }

    #[test]
    fn compute_drops_what_it_cannot_orient_and_rejects_bad_input() {
        let img = GrayImage::filled(50, 50, 9);
        let surf = Surf::default();
        let kp = KeyPoint {
            x: 25.0,
            y: 25.0,
            size: 20.0,
            angle: -1.0,
            response: 0.0,
            octave: 0,
            class_id: 1,
        };
        // Too large a wavelet, and a non-positive size: dropped, as OpenCV does.
        let big = KeyPoint { size: 200.0, ..kp };
        let zero = KeyPoint { size: 0.0, ..kp };
        let f = surf.compute(&img, &[kp, big, zero]).unwrap();
        assert_eq!(f.keypoints.len(), 1);
        assert_eq!(f.descriptors.rows(), 1);
        let nan = KeyPoint { x: f32::NAN, ..kp };
        assert!(surf.compute(&img, &[nan]).is_err());
        let tiny = KeyPoint { size: 0.2, ..kp };
        assert!(surf.compute(&img, &[tiny]).is_err());
    }
}
