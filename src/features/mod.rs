//! Local features: keypoints, descriptors, the [`Detector`] trait and the
//! registry of the five detectors by name.
//!
//! Each detector lives in a module of its own, named for it, and reproduces
//! OpenCV 4.10's `detectAndCompute` with default parameters. Their outputs
//! are exchanged as [`Features`], whose fields mean exactly what the fields
//! of `cv::KeyPoint` and the descriptor `cv::Mat` mean for that detector.

pub mod fast;
pub mod json;
pub(crate) mod keypoint_filter;
pub(crate) mod nth_element;
pub mod orb;
pub mod sift;
pub mod surf;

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

/// A local feature: detection and description, as OpenCV's `Feature2D`.
///
/// Implementations are immutable after construction and may be shared across
/// threads; per-call buffers are allocated inside each call.
pub trait Detector: Send + Sync {
    /// The registry name (`orb`, `brisk`, `akaze`, `sift`, `surf`).
    fn name(&self) -> &'static str;

    /// Detects keypoints and computes their descriptors
    /// (OpenCV's `detectAndCompute(img, noArray(), kps, desc)`).
    ///
    /// An image without keypoints (blank, or smaller than the detector's
    /// border) gives empty [`Features`], not an error.
    fn detect_and_compute(&self, image: &GrayImage) -> Result<Features>;

    /// Describes the given keypoints (OpenCV's `compute`). As in OpenCV, the
    /// detector may drop keypoints it cannot describe (too close to the
    /// border) and may rewrite fields it recomputes; the returned keypoints
    /// are the ones described.
    fn compute(&self, image: &GrayImage, keypoints: &[KeyPoint]) -> Result<Features>;
}

/// Names of every detector the project knows, in the study's order.
pub const ALL_DETECTORS: [&str; 5] = ["orb", "brisk", "akaze", "sift", "surf"];

/// Names of the detectors implemented in this build.
pub fn implemented() -> Vec<&'static str> {
    ALL_DETECTORS
        .iter()
        .copied()
        .filter(|name| by_name(name).is_ok())
        .collect()
}

/// Runs the detector called `name` with OpenCV's defaults on `image`.
///
/// Besides the registry's five, `fast` runs the FAST-9 keypoint detector
/// alone (as `cv2.FastFeatureDetector_create()`), giving keypoints without
/// descriptors.
pub fn extract(name: &str, image: &GrayImage) -> Result<Features> {
    if name == "fast" {
        return Ok(Features {
            keypoints: fast::detect_fast(image, &fast::FastParams::default()),
            descriptors: Descriptors::Binary {
                cols: 0,
                data: Vec::new(),
            },
        });
    }
    by_name(name)?.detect_and_compute(image)
}

/// The detector called `name`, with OpenCV's default parameters.
pub fn by_name(name: &str) -> Result<Box<dyn Detector>> {
    match name {
        "orb" => Ok(Box::new(orb::Orb::new(orb::OrbParams::default())?)),
        "sift" => Ok(Box::new(sift::Sift::default())),
        "brisk" | "akaze" | "surf" => Err(Error::invalid(format!(
            "detector `{name}` is not implemented yet (implemented: orb, sift)"
        ))),
        other => Err(Error::invalid(format!(
            "unknown detector `{other}` (known: {})",
            ALL_DETECTORS.join(", ")
        ))),
    }
}
