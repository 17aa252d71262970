//! Local features: keypoints, descriptors, the [`Detector`] trait, the
//! parameter tables ([`params`]) and the [`registry`] that names and
//! configures every detector.
//!
//! Each detector lives in a module of its own, named for it, and reproduces
//! OpenCV 4.10's `detect`, `detectAndCompute` and `compute` for any
//! parameters its spec accepts. Their outputs are exchanged as [`Features`],
//! whose fields mean exactly what the fields of `cv::KeyPoint` and the
//! descriptor `cv::Mat` mean for that detector.
//!
//! # Layering
//! This module's own items (the types below) and [`params`] import no
//! detector; each detector imports them; [`registry`] imports every
//! detector, and nothing in `features` imports the registry back (the
//! re-export below is for users). Inside each detector's folder the files
//! form a hierarchy too: the folder's `mod.rs` orchestrates its stages, and
//! no stage imports the `mod.rs`. `tests/layering.rs` checks all of this.

pub mod agast;
pub mod akaze;
pub mod brisk;
pub mod fast;
#[cfg(feature = "json")]
pub mod json;
pub(crate) mod keypoint_filter;
pub(crate) mod nth_element;
pub mod orb;
pub mod params;
pub mod registry;
pub mod sift;
#[cfg(feature = "stages")]
#[doc(hidden)]
pub mod stages;
pub mod surf;

pub use registry::{detector, DetectorSpec};

use crate::error::{Error, Result};
use crate::image::GrayImage;

/// A keypoint, field for field OpenCV's `cv::KeyPoint` (and, under these
/// names, a keypoint of the feature JSON format).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct KeyPoint {
    /// Column of the keypoint centre, in pixels of the input image.
    pub x: f32,
    /// Row of the keypoint centre, in pixels of the input image.
    pub y: f32,
    /// Diameter of the meaningful neighbourhood, in pixels.
    pub size: f32,
    /// Orientation in degrees, [0, 360), or −1 when not applicable.
    pub angle: f32,
    /// Detector response (the score keypoints are ranked by).
    pub response: f32,
    /// Pyramid octave (detector-specific encoding, as in OpenCV).
    pub octave: i32,
    /// Object class, or −1 (AKAZE stores its evolution level, SURF the sign of the Laplacian).
    pub class_id: i32,
}

/// The descriptors of a set of keypoints, one row per keypoint.
#[derive(Clone, Debug, PartialEq)]
pub enum Descriptors {
    /// Binary descriptors (ORB, BRISK, AKAZE): `cols` bytes a row, OpenCV's bytes.
    Binary {
        /// Bytes per descriptor.
        cols: usize,
        /// Row-major bytes, `rows * cols`.
        data: Vec<u8>,
    },
    /// Float descriptors (SIFT, SURF): `cols` values a row.
    Float {
        /// Values per descriptor.
        cols: usize,
        /// Row-major values, `rows * cols`.
        data: Vec<f32>,
    },
}

impl Descriptors {
    /// Values per row (bytes for binary descriptors).
    pub fn cols(&self) -> usize {
        match self {
            Descriptors::Binary { cols, .. } | Descriptors::Float { cols, .. } => *cols,
        }
    }

    /// Number of descriptors.
    pub fn rows(&self) -> usize {
        match self {
            Descriptors::Binary { cols, data } => data.len().checked_div(*cols).unwrap_or(0),
            Descriptors::Float { cols, data } => data.len().checked_div(*cols).unwrap_or(0),
        }
    }

    /// An empty set of the same kind and width.
    pub fn empty_like(&self) -> Descriptors {
        match self {
            Descriptors::Binary { cols, .. } => Descriptors::Binary {
                cols: *cols,
                data: Vec::new(),
            },
            Descriptors::Float { cols, .. } => Descriptors::Float {
                cols: *cols,
                data: Vec::new(),
            },
        }
    }

    /// `true` for binary descriptors.
    pub fn is_binary(&self) -> bool {
        matches!(self, Descriptors::Binary { .. })
    }
}

/// Keypoints and their descriptors, in the same order.
#[derive(Clone, Debug, PartialEq)]
pub struct Features {
    /// The keypoints.
    pub keypoints: Vec<KeyPoint>,
    /// One descriptor row per keypoint.
    pub descriptors: Descriptors,
}

/// What a detector's descriptors are.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum DescriptorKind {
    /// Binary strings of `bytes` bytes, compared by Hamming distance.
    Binary {
        /// Bytes per descriptor.
        bytes: usize,
    },
    /// Real vectors of `len` values, compared by Euclidean distance.
    Float {
        /// Values per descriptor.
        len: usize,
    },
}

impl DescriptorKind {
    /// An empty [`Descriptors`] of this kind.
    pub fn empty(self) -> Descriptors {
        match self {
            DescriptorKind::Binary { bytes } => Descriptors::Binary {
                cols: bytes,
                data: Vec::new(),
            },
            DescriptorKind::Float { len } => Descriptors::Float {
                cols: len,
                data: Vec::new(),
            },
        }
    }
}

/// A local feature detector, as OpenCV's `Feature2D`.
///
/// Implementations are immutable after construction and may be shared across
/// threads. Working buffers are allocated inside each call, except AKAZE's:
/// an `Akaze` keeps its last scale space's buffers for the next image
/// (behind a lock, so concurrent calls stay correct; each takes its own) —
/// [`akaze::Akaze::with_buffer_pool`] turns this off. Keypoint-only
/// detectors (FAST) have no [`Detector::descriptor`]; their
/// [`Detector::detect_and_compute`] and [`Detector::compute`] fail.
pub trait Detector: Send + Sync {
    /// The registry name ([`registry::REGISTRY`]).
    fn name(&self) -> &'static str;

    /// The canonical detector spec: the name and every parameter
    /// ([`params::Params::canonical`]).
    fn spec(&self) -> String;

    /// The descriptors this detector computes, or `None` for a
    /// keypoint-only detector.
    fn descriptor(&self) -> Option<DescriptorKind>;

    /// Detects keypoints only (OpenCV's `detect(img, kps)`).
    ///
    /// An image without keypoints (blank, or smaller than the detector's
    /// border) gives no keypoint, not an error.
    fn detect(&self, image: &GrayImage) -> Result<Vec<KeyPoint>>;

    /// Detects keypoints and computes their descriptors
    /// (OpenCV's `detectAndCompute(img, noArray(), kps, desc)`).
    ///
    /// An image without keypoints gives empty [`Features`], not an error.
    fn detect_and_compute(&self, image: &GrayImage) -> Result<Features>;

    /// [`Detector::detect`] with OpenCV's detection `mask`
    /// (`detect(img, kps, mask)`): `None` is no mask; otherwise a mask of the
    /// image's size whose zero pixels may hold no keypoint. Each detector
    /// applies it where and how its OpenCV code does (see its module docs),
    /// so the output is OpenCV's, not merely `detect` filtered afterwards.
    ///
    /// The default supports no mask (a detector of outside this crate that
    /// does not implement it fails rather than silently ignore the mask);
    /// every detector of the [`registry`] implements it.
    fn detect_masked(&self, image: &GrayImage, mask: Option<&GrayImage>) -> Result<Vec<KeyPoint>> {
        match mask {
            None => self.detect(image),
            Some(_) => Err(masks_unsupported(self.name())),
        }
    }

    /// [`Detector::detect_and_compute`] with OpenCV's detection `mask`
    /// (`detectAndCompute(img, mask, kps, desc)`), as
    /// [`Detector::detect_masked`].
    fn detect_and_compute_masked(
        &self,
        image: &GrayImage,
        mask: Option<&GrayImage>,
    ) -> Result<Features> {
        match mask {
            None => self.detect_and_compute(image),
            Some(_) => Err(masks_unsupported(self.name())),
        }
    }

    /// Describes the given keypoints (OpenCV's `compute`). As in OpenCV, the
    /// detector may drop keypoints it cannot describe (too close to the
    /// border) and may rewrite fields it recomputes; the returned keypoints
    /// are the ones described.
    fn compute(&self, image: &GrayImage, keypoints: &[KeyPoint]) -> Result<Features>;
}

fn masks_unsupported(name: &str) -> Error {
    Error::invalid(format!(
        "detector `{name}` does not support detection masks"
    ))
}

/// Checks a detection mask against its image: OpenCV requires a `CV_8UC1`
/// mask of the image's size (a [`GrayImage`] is always 8-bit, one channel).
pub(crate) fn check_mask(image: &GrayImage, mask: Option<&GrayImage>) -> Result<()> {
    match mask {
        Some(m) if (m.width(), m.height()) != (image.width(), image.height()) => {
            Err(Error::invalid(format!(
                "mask is {}x{} but the image is {}x{}; a detection mask must have the image's size",
                m.width(),
                m.height(),
                image.width(),
                image.height()
            )))
        }
        _ => Ok(()),
    }
}

/// The error of [`Detector::detect_and_compute`] and [`Detector::compute`]
/// for a keypoint-only detector.
pub(crate) fn keypoints_only(name: &str) -> Error {
    Error::invalid(format!(
        "detector `{name}` detects keypoints only; it has no descriptor"
    ))
}
