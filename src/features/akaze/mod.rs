//! AKAZE: accelerated KAZE features in a nonlinear scale space, reproducing
//! OpenCV 4.10's `cv2.AKAZE_create()` (`features2d/src/akaze.cpp`,
//! `kaze/AKAZEFeatures.cpp`, `kaze/fed.cpp`, `kaze/nldiffusion_functions.cpp`).
//!
//! # Algorithm
//! Alcantarilla, Nuevo and Bartoli, "Fast Explicit Diffusion for Accelerated
//! Features in Nonlinear Scale Spaces", BMVC 2013, building on Alcantarilla,
//! Bartoli and Davison, "KAZE Features", ECCV 2012. A Gaussian scale space
//! blurs edges as much as noise; KAZE instead evolves the image under
//! Perona–Malik diffusion, which smooths within regions but not across
//! their boundaries, so that keypoints stay on object structure at coarse
//! scales. AKAZE makes this fast with FED cycles and pairs it with a binary
//! descriptor. The steps, in OpenCV's order, one module per step:
//!
//! 1. [`contrast`]: the contrast factor `k`, the 70th percentile of the
//!    gradient magnitude of the 5×5, σ = 1 blur of `I/255`;
//! 2. [`fed`]: the FED step sizes `τₖ` reaching each level's diffusion time
//!    `t = σ²/2` from the previous one;
//! 3. [`diffusion`]: the conductivity `g(|∇L_σ|²/k²)` (four choices) and the
//!    explicit step `L += (τ/2)·Σₙ(g_c + g_n)(L_n − L_c)` with OpenCV's
//!    border stencil; `scale_space` runs them over `octaves × layers` levels
//!    (σ = 1.6·2^(o + j/layers)), halving with `INTER_AREA` at each octave;
//! 4. [`hessian`]: `Ldet = (Lxx·Lyy − Lxy²)·s⁴` from Scharr-type kernels of
//!    size `2s + 1`, `s = cvRound(1.5σ/2ᵒ)`;
//! 5. [`detect`]: strict 3×3 maxima above `threshold`, suppression within a
//!    level and across neighbouring levels, quadratic sub-pixel refinement;
//! 6. [`orientation`]: the SURF-like dominant direction of weighted
//!    gradients in a sliding π/3 window over 42 angular slices;
//! 7. [`descriptor`]: M-LDB, binary comparisons of cell means of intensity
//!    and rotated gradients over 2×2, 3×3 and 4×4 grids (486 bits), or
//!    OpenCV's random selection of fewer bits.
//!
//! # OpenCV parity
//! The reference is OpenCV with `setUseOptimized(False)` and one thread
//! (`fixtures/opencv/akaze/`); `AKAZEFeatures.cpp` is baseline code on x86
//! (no FMA), and so is this module. On every fixture image the output is
//! OpenCV's bit for bit: the same keypoints in the same order with every
//! field equal, and every descriptor byte equal; so is `compute` on
//! OpenCV's keypoints and every non-default configuration tested
//! (`tests/akaze_parity.rs`). `tests/akaze_stages.rs` checks each stage on
//! OpenCV's intermediate values (level schedule, contrast factor, FED
//! steps, CRCs of every `Lt` and `Ldet`).
//!
//! What that takes: the shared primitives' exact summation orders
//! (`sepFilter2D`, `INTER_AREA`, `cv::solve`, `hal::fastAtan2`, OpenCV's
//! table `cv::exp` for PM_G1 and WEICKERT), and glibc's `cosf`/`sinf`
//! ([`crate::image::sincosf`]), which OpenCV calls for the FED step sizes
//! and the descriptor rotation: musl's `cosf` changes 3 of the 15 FED
//! cycles of a 640×480 image by a few ulps.
//!
//! Keypoint fields mean what they mean in OpenCV: `size = 2·1.5·σ` in
//! input pixels, `angle` in degrees, `response = Ldet`, `octave` the octave
//! index, `class_id` the evolution level index (which `compute` needs to
//! find the keypoint's level).
//!
//! A detection mask ([`Detector::detect_masked`]) is applied as
//! `AKAZE_Impl::detectAndCompute` applies it: `runByPixelsMask` after the
//! detection, before the `max_points` cut.
//!
//! # Performance
//! The Hessian's derivative kernels of size `2s + 1` have two or three
//! non-zero taps; they, the 5×5 blurs and Scharr run through
//! [`crate::image::sep_filter_sparse`] (whole-row blocked loops, zero taps
//! skipped, OpenCV's bits, AVX2/AVX-512 builds chosen at run time). Filters
//! whose outputs are only combined are fused row by row: the conductivity
//! is computed from both Scharr rows and the determinant from the three
//! second-derivative rows without storing those images, and the contrast
//! factor stores only gradient magnitudes. Each level is built and its
//! response computed before the next (the response alongside the FED
//! cycle); the FED steps run out of place between the level's `Lt` and one
//! scratch image, so no level is copied; and the detector keeps its last
//! scale space's buffers for the next image ([`evolution::BufferPool`]; a
//! small-memory target turns this off with [`Akaze::with_buffer_pool`]).
//! M-LDB samples each of its 21×21 positions once for the three grids.
//! With more than one thread the filters, the FED steps, the per-level
//! maxima, orientations and descriptors run in parallel (bands of rows,
//! levels, keypoints); nothing depends on the thread count. Timings against
//! OpenCV are in `benches/BENCHMARKS.md`.
//!
//! # Differences
//! - The KAZE float descriptors (`DESCRIPTOR_KAZE`, `_UPRIGHT`) are not
//!   offered; `descriptor_type` is `mldb` or `mldb_upright`.
//! - No mask argument (the [`Detector`] trait has none).
//! - With `max_points > 0` the kept keypoints are the strongest, as
//!   OpenCV's `partial_sort`, in decreasing response; on equal responses at
//!   the cut this keeps the earlier keypoint (a stable sort) where
//!   libstdc++'s heap may keep another (graf1 with 500 agrees exactly).
//! - A one-step FED cycle (only with many layers per octave) takes its one
//!   step; OpenCV reads before its step array there ([`fed`]).
//! - `descriptor_size = 0` (the full descriptor) with 1 or 2 channels is an
//!   error here; OpenCV 4.10 fails an assertion (`MLDB`) or corrupts memory
//!   (`MLDB_UPRIGHT`) there. One and two channels work with the random bit
//!   selection (`descriptor_size > 0`), as in OpenCV.
//!
//! # Example
//! ```
//! use vpr::features::akaze::{Akaze, AkazeParams};
//! use vpr::features::Detector;
//! use vpr::image::GrayImage;
//!
//! let (w, h) = (160usize, 120usize);
//! let data = (0..w * h)
//!     .map(|i| {
//!         let (x, y) = ((i % w) as f32 - 80.0, (i / w) as f32 - 60.0);
//!         if x * x + y * y < 400.0 { 220 } else { 30 }
//!     })
//!     .collect();
//! let img = GrayImage::from_vec(w, h, data)?;
//! let akaze = Akaze::new(AkazeParams::default())?;
//! let features = akaze.detect_and_compute(&img)?;
//! assert_eq!(features.descriptors.cols(), 61);
//! assert_eq!(features.descriptors.rows(), features.keypoints.len());
//! # Ok::<(), vpr::Error>(())
//! ```

#[doc(hidden)]
pub mod contrast;
#[doc(hidden)]
pub mod descriptor;
#[doc(hidden)]
pub mod detect;
#[doc(hidden)]
pub mod diffusion;
#[doc(hidden)]
pub mod evolution;
#[doc(hidden)]
pub mod fed;
#[doc(hidden)]
pub mod hessian;
#[doc(hidden)]
pub mod orientation;
#[doc(hidden)]
pub mod scale_space;
#[cfg(feature = "stages")]
mod stages;

use crate::error::{Error, Result};
use crate::features::params::{Access, Bounds, Param, Params};
use crate::features::{DescriptorKind, Descriptors, Detector, Features, KeyPoint};
use crate::image::GrayImage;
use descriptor::{generate_subsample, Subsample, FULL_BITS_PER_CHANNEL};
use evolution::{BufferPool, Level};
use rayon::prelude::*;
use scale_space::LevelSpec;

pub use diffusion::Diffusivity;

/// `AKAZE::DescriptorType` (the binary ones).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DescriptorType {
    /// `DESCRIPTOR_MLDB_UPRIGHT` (4): M-LDB without rotation.
    MldbUpright,
    /// `DESCRIPTOR_MLDB` (5): M-LDB in the keypoint's orientation.
    Mldb,
}

/// AKAZE parameters; `Default` equals `cv2.AKAZE_create()`. The ranges are
/// those of [`Params::TABLE`], checked by [`Akaze::new`] with the rules
/// between `descriptor_size` and `descriptor_channels`.
#[derive(Clone, Debug, PartialEq)]
pub struct AkazeParams {
    /// `descriptor_type`: rotated or upright M-LDB. Default `Mldb`.
    pub descriptor_type: DescriptorType,
    /// `descriptor_size`: bits kept by OpenCV's random selection, in
    /// `1..=162·descriptor_channels`; 0 (default) keeps the full
    /// `162·channels` bits (486 for 3 channels: 61 bytes).
    pub descriptor_size: usize,
    /// `descriptor_channels`: 1 (intensity), 2 (+ gradient magnitude) or 3
    /// (+ both rotated gradient components). Default 3.
    pub descriptor_channels: usize,
    /// `threshold`: minimum detector response `Ldet` (of the image scaled to
    /// 0..1), ≥ 0 in practice. Default 0.001.
    pub threshold: f32,
    /// `nOctaves`: maximum octaves, 1..=32 (fewer if the image gets smaller
    /// than 80×40). Default 4.
    pub n_octaves: usize,
    /// `nOctaveLayers`: sublevels per octave, 1..=32. Default 4.
    pub n_octave_layers: usize,
    /// `diffusivity`: the conductivity function. Default `PmG2`.
    pub diffusivity: Diffusivity,
    /// `max_points`: keep at most this many keypoints, strongest first;
    /// ≤ 0 (default −1) keeps all.
    pub max_points: i32,
}

impl Default for AkazeParams {
    fn default() -> Self {
        AkazeParams {
            descriptor_type: DescriptorType::Mldb,
            descriptor_size: 0,
            descriptor_channels: 3,
            threshold: 0.001,
            n_octaves: 4,
            n_octave_layers: 4,
            diffusivity: Diffusivity::PmG2,
            max_points: -1,
        }
    }
}

/// `descriptor_type` names, in the order of [`DescriptorType`].
const DESCRIPTOR_TYPES: [&str; 2] = ["mldb_upright", "mldb"];
/// `diffusivity` names, in the order of [`Diffusivity`].
const DIFFUSIVITIES: [&str; 4] = ["pm_g1", "pm_g2", "weickert", "charbonnier"];

impl Params for AkazeParams {
    const DETECTOR: &'static str = "akaze";

    const TABLE: &'static [Param<Self>] = &[
        Param {
            key: "descriptor_type",
            opencv: "descriptor_type",
            doc: "M-LDB in the keypoint's orientation, or upright",
            access: Access::Choice {
                choices: &DESCRIPTOR_TYPES,
                get: |p| p.descriptor_type as usize,
                set: |p, i| {
                    p.descriptor_type = [DescriptorType::MldbUpright, DescriptorType::Mldb][i]
                },
            },
        },
        Param {
            key: "descriptor_size",
            opencv: "descriptor_size",
            doc: "bits of OpenCV's random selection (at most 162 per channel); 0 keeps all",
            access: Access::Int {
                min: 0,
                max: 3 * FULL_BITS_PER_CHANNEL as i64,
                get: |p| p.descriptor_size as i64,
                set: |p, v| p.descriptor_size = v as usize,
            },
        },
        Param {
            key: "descriptor_channels",
            opencv: "descriptor_channels",
            doc: "1: intensity, 2: + gradient magnitude, 3: + both gradient components",
            access: Access::Int {
                min: 1,
                max: 3,
                get: |p| p.descriptor_channels as i64,
                set: |p, v| p.descriptor_channels = v as usize,
            },
        },
        Param {
            key: "threshold",
            opencv: "threshold",
            doc: "minimum detector response (of the image scaled to 0..1)",
            access: Access::F32 {
                bounds: Bounds::FINITE,
                get: |p| p.threshold,
                set: |p, v| p.threshold = v,
            },
        },
        Param {
            key: "n_octaves",
            opencv: "nOctaves",
            doc: "maximum octaves (fewer when the image gets smaller than 80x40)",
            access: Access::Int {
                min: 1,
                max: MAX_LEVELS_PER_AXIS as i64,
                get: |p| p.n_octaves as i64,
                set: |p, v| p.n_octaves = v as usize,
            },
        },
        Param {
            key: "n_octave_layers",
            opencv: "nOctaveLayers",
            doc: "sublevels per octave",
            access: Access::Int {
                min: 1,
                max: MAX_LEVELS_PER_AXIS as i64,
                get: |p| p.n_octave_layers as i64,
                set: |p, v| p.n_octave_layers = v as usize,
            },
        },
        Param {
            key: "diffusivity",
            opencv: "diffusivity",
            doc: "conductivity function of the nonlinear diffusion",
            access: Access::Choice {
                choices: &DIFFUSIVITIES,
                get: |p| p.diffusivity as usize,
                set: |p, i| {
                    p.diffusivity = [
                        Diffusivity::PmG1,
                        Diffusivity::PmG2,
                        Diffusivity::Weickert,
                        Diffusivity::Charbonnier,
                    ][i]
                },
            },
        },
        Param {
            key: "max_points",
            opencv: "max_points",
            doc: "keep at most this many keypoints, strongest first; <= 0 keeps all",
            access: Access::Int {
                min: i32::MIN as i64,
                max: i32::MAX as i64,
                get: |p| i64::from(p.max_points),
                set: |p, v| p.max_points = v as i32,
            },
        },
    ];

    fn check_combination(&self) -> std::result::Result<(), String> {
        let full = FULL_BITS_PER_CHANNEL * self.descriptor_channels;
        if self.descriptor_size > full {
            return Err(format!(
                "descriptor_size={} is above {full}, the 162 bits of each of descriptor_channels={}",
                self.descriptor_size, self.descriptor_channels
            ));
        }
        if self.descriptor_size == 0 && self.descriptor_channels != 3 {
            return Err(format!(
                "descriptor_channels={} needs descriptor_size > 0 (OpenCV 4.10's full \
                 descriptor supports 3 channels only and fails otherwise)",
                self.descriptor_channels
            ));
        }
        Ok(())
    }
}

/// Most octaves or layers accepted (each level holds several full images).
const MAX_LEVELS_PER_AXIS: usize = 32;
/// Smallest image side AKAZE processes; smaller images give no keypoints
/// (OpenCV's contrast step needs an interior).
const MIN_SIDE: usize = 3;

/// The AKAZE detector and descriptor.
#[derive(Clone, Debug)]
pub struct Akaze {
    params: AkazeParams,
    subsample: Option<Subsample>,
    /// The last scale space's image buffers ([`evolution::BufferPool`]).
    pool: BufferPool,
}

impl Akaze {
    /// A detector with the given parameters.
    ///
    /// Fails if a parameter is outside its documented range.
    pub fn new(params: AkazeParams) -> Result<Self> {
        params.validate()?;
        let p = &params;
        let subsample = (p.descriptor_size > 0)
            .then(|| generate_subsample(p.descriptor_size, p.descriptor_channels));
        Ok(Akaze {
            params,
            subsample,
            pool: BufferPool::default(),
        })
    }

    /// The same detector, keeping (`true`, the default of [`Akaze::new`])
    /// or not keeping (`false`) the last scale space's image buffers for
    /// the next image.
    ///
    /// Kept buffers save the page faults of fresh memory (a quarter of the
    /// time on 320×240 images) but hold about 97 bytes per input pixel
    /// while the detector is idle (30 MB for 640×480); without them each
    /// call allocates its own and frees them on return. Features are
    /// identical either way. Not a parameter of the spec: it changes no
    /// output, so maps do not record it.
    ///
    /// ```
    /// use vpr::features::akaze::{Akaze, AkazeParams};
    /// let lean = Akaze::new(AkazeParams::default())?.with_buffer_pool(false);
    /// assert!(!lean.keeps_buffers());
    /// # Ok::<(), vpr::Error>(())
    /// ```
    pub fn with_buffer_pool(mut self, keep: bool) -> Self {
        self.pool = if keep {
            BufferPool::default()
        } else {
            BufferPool::disabled()
        };
        self
    }

    /// `true` when the detector keeps its buffers between images
    /// ([`Akaze::with_buffer_pool`]).
    pub fn keeps_buffers(&self) -> bool {
        self.pool.is_enabled()
    }

    /// The parameters.
    pub fn params(&self) -> &AkazeParams {
        &self.params
    }

    /// Bytes per descriptor (`AKAZE::descriptorSize()`).
    pub fn descriptor_bytes(&self) -> usize {
        let bits = match self.params.descriptor_size {
            0 => FULL_BITS_PER_CHANNEL * self.params.descriptor_channels,
            n => n,
        };
        bits.div_ceil(8)
    }

    fn specs(&self, image: &GrayImage) -> Option<Vec<LevelSpec>> {
        if image.width() < MIN_SIDE || image.height() < MIN_SIDE {
            return None;
        }
        Some(scale_space::level_specs(
            image.width(),
            image.height(),
            self.params.n_octaves,
            self.params.n_octave_layers,
        ))
    }

    fn empty(&self) -> Features {
        Features {
            keypoints: Vec::new(),
            descriptors: Descriptors::Binary {
                cols: self.descriptor_bytes(),
                data: Vec::new(),
            },
        }
    }

    /// The scale space, in buffers of the last one where they fit.
    fn build(&self, image: &GrayImage, specs: &[LevelSpec]) -> Vec<Level> {
        scale_space::build_with(image, specs, self.params.diffusivity, &self.pool).0
    }

    /// `Feature_Detection`, the detection mask (`runByPixelsMask`, before
    /// the cut, as OpenCV's `detectAndCompute`), and the `max_points` cut.
    /// Orientation depends on each keypoint alone, so masking before it
    /// changes nothing but the work.
    fn find(&self, levels: &[Level], mask: Option<&GrayImage>) -> Vec<KeyPoint> {
        let masks = detect::find_scale_space_extrema(levels, self.params.threshold);
        let mut kpts = detect::subpixel_refinement(levels, &masks);
        if let Some(m) = mask {
            crate::features::keypoint_filter::run_by_pixels_mask(&mut kpts, m);
        }
        let angles: Vec<Option<f32>> = kpts
            .par_iter()
            .map(|k| orientation::main_orientation(k, &levels[k.class_id as usize]))
            .collect();
        for (k, a) in kpts.iter_mut().zip(angles) {
            // Detected keypoints lie inside the descriptor border, beyond
            // the orientation disk, so the angle always exists.
            k.angle = a.unwrap_or(0.0);
        }
        if self.params.max_points > 0 && kpts.len() > self.params.max_points as usize {
            kpts.sort_by(|a, b| b.response.total_cmp(&a.response));
            kpts.truncate(self.params.max_points as usize);
        }
        kpts
    }

    /// `Compute_Descriptors`: one row per keypoint, in keypoint order.
    fn describe(&self, levels: &[Level], kpts: &[KeyPoint]) -> Vec<u8> {
        let cols = self.descriptor_bytes();
        let p = &self.params;
        let mut data = vec![0u8; kpts.len() * cols];
        data.par_chunks_mut(cols.max(1))
            .zip(kpts.par_iter())
            .for_each(|(row, k)| {
                let e = &levels[k.class_id as usize];
                match (&self.subsample, p.descriptor_type) {
                    (None, DescriptorType::Mldb) => descriptor::mldb_full(k, e, row),
                    (None, DescriptorType::MldbUpright) => descriptor::mldb_upright_full(k, e, row),
                    (Some(s), t) => descriptor::mldb_subset(
                        k,
                        e,
                        p.descriptor_channels,
                        t == DescriptorType::MldbUpright,
                        s,
                        row,
                    ),
                }
            });
        data
    }
}

impl Detector for Akaze {
    fn name(&self) -> &'static str {
        "akaze"
    }

    fn spec(&self) -> String {
        self.params.canonical()
    }

    fn descriptor(&self) -> Option<DescriptorKind> {
        Some(DescriptorKind::Binary {
            bytes: self.descriptor_bytes(),
        })
    }

    /// Detected keypoints (OpenCV's `detect`).
    fn detect(&self, image: &GrayImage) -> Result<Vec<KeyPoint>> {
        self.detect_masked(image, None)
    }

    /// Keypoints and descriptors (OpenCV's `detectAndCompute`).
    fn detect_and_compute(&self, image: &GrayImage) -> Result<Features> {
        self.detect_and_compute_masked(image, None)
    }

    fn detect_masked(&self, image: &GrayImage, mask: Option<&GrayImage>) -> Result<Vec<KeyPoint>> {
        crate::features::check_mask(image, mask)?;
        let Some(specs) = self.specs(image) else {
            return Ok(Vec::new());
        };
        let levels = self.build(image, &specs);
        let kpts = self.find(&levels, mask);
        self.pool.recycle(levels);
        Ok(kpts)
    }

    fn detect_and_compute_masked(
        &self,
        image: &GrayImage,
        mask: Option<&GrayImage>,
    ) -> Result<Features> {
        crate::features::check_mask(image, mask)?;
        let Some(specs) = self.specs(image) else {
            return Ok(self.empty());
        };
        let levels = self.build(image, &specs);
        let keypoints = self.find(&levels, mask);
        let data = self.describe(&levels, &keypoints);
        self.pool.recycle(levels);
        Ok(Features {
            keypoints,
            descriptors: Descriptors::Binary {
                cols: self.descriptor_bytes(),
                data,
            },
        })
    }

    /// Descriptors of the given keypoints (OpenCV's `compute`): the scale
    /// space is built and each keypoint described at its `class_id` level
    /// with its own angle; none is dropped or changed. A `class_id` outside
    /// the levels is an error (OpenCV asserts).
    fn compute(&self, image: &GrayImage, keypoints: &[KeyPoint]) -> Result<Features> {
        let specs = self.specs(image).unwrap_or_default();
        if let Some(k) = keypoints
            .iter()
            .find(|k| k.class_id < 0 || k.class_id as usize >= specs.len())
        {
            return Err(Error::invalid(format!(
                "AKAZE keypoint class_id {} is not an evolution level (0..{})",
                k.class_id,
                specs.len()
            )));
        }
        if keypoints.is_empty() {
            return Ok(self.empty());
        }
        if let Some(k) = keypoints
            .iter()
            .find(|k| k.octave as usize != specs[k.class_id as usize].octave)
        {
            return Err(Error::invalid(format!(
                "AKAZE keypoint octave {} does not match its level {}",
                k.octave, k.class_id
            )));
        }
        let levels = self.build(image, &specs);
        let data = self.describe(&levels, keypoints);
        self.pool.recycle(levels);
        Ok(Features {
            keypoints: keypoints.to_vec(),
            descriptors: Descriptors::Binary {
                cols: self.descriptor_bytes(),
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
        let p = AkazeParams::default();
        assert_eq!(p.descriptor_type, DescriptorType::Mldb);
        assert_eq!((p.descriptor_size, p.descriptor_channels), (0, 3));
        assert_eq!(p.threshold, 0.001);
        assert_eq!((p.n_octaves, p.n_octave_layers), (4, 4));
        assert_eq!(p.diffusivity, Diffusivity::PmG2);
        assert_eq!(p.max_points, -1);
        assert_eq!(Akaze::new(p).unwrap().descriptor_bytes(), 61);
    }

    #[test]
    fn bad_parameters_are_errors() {
        for p in [
            AkazeParams {
                descriptor_channels: 0,
                ..Default::default()
            },
            AkazeParams {
                descriptor_size: 487,
                ..Default::default()
            },
            AkazeParams {
                n_octaves: 0,
                ..Default::default()
            },
            AkazeParams {
                n_octave_layers: 33,
                ..Default::default()
            },
            AkazeParams {
                descriptor_type: DescriptorType::MldbUpright,
                descriptor_channels: 1,
                ..Default::default()
            },
            AkazeParams {
                descriptor_channels: 2,
                ..Default::default()
            },
        ] {
            assert!(Akaze::new(p).is_err());
        }
    }

    #[test]
    fn blank_and_tiny_images_give_no_keypoints() {
        let a = Akaze::new(AkazeParams::default()).unwrap();
        for (w, h) in [(1, 1), (2, 5), (24, 24), (100, 80)] {
            let f = a.detect_and_compute(&GrayImage::filled(w, h, 128)).unwrap();
            assert!(f.keypoints.is_empty());
            assert_eq!(f.descriptors.rows(), 0);
        }
    }

    #[test]
    fn features_do_not_depend_on_the_buffer_pool() {
        let (w, h) = (160usize, 120usize);
        let img = crate::image::test_noise(w, h, 7);
        let kept = Akaze::new(AkazeParams::default()).unwrap();
        let lean = kept.clone().with_buffer_pool(false);
        assert!(kept.keeps_buffers() && !lean.keeps_buffers());
        assert!(!lean.clone().keeps_buffers());
        // Twice each: the second call of `kept` runs on reused buffers.
        let first = kept.detect_and_compute(&img).unwrap();
        assert!(!first.keypoints.is_empty());
        for _ in 0..2 {
            assert_eq!(kept.detect_and_compute(&img).unwrap(), first);
            assert_eq!(lean.detect_and_compute(&img).unwrap(), first);
        }
        assert_eq!(lean.detect(&img).unwrap(), first.keypoints);
        assert_eq!(
            lean.compute(&img, &first.keypoints).unwrap(),
            kept.compute(&img, &first.keypoints).unwrap()
        );
        assert!(format!("{:?}", lean.pool).contains("disabled"));
    }

    #[test]
    fn compute_rejects_unknown_levels() {
        let a = Akaze::new(AkazeParams::default()).unwrap();
        let img = GrayImage::filled(100, 80, 7);
        let k = KeyPoint {
            x: 50.0,
            y: 40.0,
            size: 4.8,
            angle: 0.0,
            response: 0.01,
            octave: 0,
            class_id: 99,
        };
        assert!(a.compute(&img, &[k]).is_err());
        assert_eq!(
            a.compute(&img, &[KeyPoint { class_id: 0, ..k }])
                .unwrap()
                .descriptors
                .rows(),
            1
        );
    }
}
