//! ORB's parameters (`cv::ORB::create`) and their table.

use crate::features::params::{Access, Bounds, Param, Params};

/// How ORB ranks FAST corners (`ORB::ScoreType`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScoreType {
    /// `ORB::HARRIS_SCORE` (default): Harris corner measure.
    Harris,
    /// `ORB::FAST_SCORE`: the FAST score itself.
    Fast,
}

/// `cv::ORB::create` parameters; `Default` equals `cv2.ORB_create()`.
/// The ranges are those of [`Params::TABLE`], checked by `Orb::new`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbParams {
    /// Maximum number of keypoints kept (`nfeatures`, 0..=10⁷; default 500).
    pub nfeatures: usize,
    /// Ratio between pyramid levels (`scaleFactor`, in (1, 16]; default 1.2 as `f32`).
    pub scale_factor: f32,
    /// Number of pyramid levels (`nlevels`, 1..=32; default 8).
    pub nlevels: usize,
    /// Margin in pixels where no keypoint is detected (`edgeThreshold`,
    /// 0..=1024; default 31). Should be at least `patch_size / 2`.
    pub edge_threshold: i32,
    /// Level holding the input image (`firstLevel`, below `nlevels`;
    /// default 0); lower levels are upsampled.
    pub first_level: usize,
    /// Points per descriptor test (`WTA_K`: 2, 3 or 4; default 2).
    pub wta_k: usize,
    /// Corner ranking (`scoreType`; default [`ScoreType::Harris`]).
    pub score_type: ScoreType,
    /// Side of the oriented patch (`patchSize`, 2..=1024; default 31).
    pub patch_size: usize,
    /// FAST threshold in gray levels (`fastThreshold`, 0..=255; default 20).
    pub fast_threshold: i32,
}

impl Default for OrbParams {
    fn default() -> Self {
        OrbParams {
            nfeatures: 500,
            scale_factor: 1.2,
            nlevels: 8,
            edge_threshold: 31,
            first_level: 0,
            wta_k: 2,
            score_type: ScoreType::Harris,
            patch_size: 31,
            fast_threshold: 20,
        }
    }
}

/// Largest `nfeatures` accepted: far above any image's corner count,
/// small enough that per-level budgets cannot overflow.
const MAX_FEATURES: i64 = 10_000_000;
/// Largest `nlevels` accepted: at 32 levels of the smallest factor
/// accepted every image has shrunk below ORB's border long before.
const MAX_LEVELS: i64 = 32;
/// Largest `edge_threshold` and `patch_size` accepted.
const MAX_MARGIN: i64 = 1024;

impl Params for OrbParams {
    const DETECTOR: &'static str = "orb";

    const TABLE: &'static [Param<Self>] = &[
        Param {
            key: "nfeatures",
            opencv: "nfeatures",
            doc: "maximum number of keypoints kept",
            access: Access::Int {
                min: 0,
                max: MAX_FEATURES,
                get: |p| p.nfeatures as i64,
                set: |p, v| p.nfeatures = v as usize,
            },
        },
        Param {
            key: "scale_factor",
            opencv: "scaleFactor",
            doc: "ratio between consecutive pyramid levels",
            access: Access::F32 {
                bounds: Bounds::above(1.0, 16.0),
                get: |p| p.scale_factor,
                set: |p, v| p.scale_factor = v,
            },
        },
        Param {
            key: "nlevels",
            opencv: "nlevels",
            doc: "number of pyramid levels",
            access: Access::Int {
                min: 1,
                max: MAX_LEVELS,
                get: |p| p.nlevels as i64,
                set: |p, v| p.nlevels = v as usize,
            },
        },
        Param {
            key: "edge_threshold",
            opencv: "edgeThreshold",
            doc: "margin in pixels where no keypoint is detected",
            access: Access::Int {
                min: 0,
                max: MAX_MARGIN,
                get: |p| i64::from(p.edge_threshold),
                set: |p, v| p.edge_threshold = v as i32,
            },
        },
        Param {
            key: "first_level",
            opencv: "firstLevel",
            doc: "pyramid level of the input image (below nlevels); lower levels are upsampled",
            access: Access::Int {
                min: 0,
                max: MAX_LEVELS - 1,
                get: |p| p.first_level as i64,
                set: |p, v| p.first_level = v as usize,
            },
        },
        Param {
            key: "wta_k",
            opencv: "WTA_K",
            doc: "points compared by each descriptor test",
            access: Access::Int {
                min: 2,
                max: 4,
                get: |p| p.wta_k as i64,
                set: |p, v| p.wta_k = v as usize,
            },
        },
        Param {
            key: "score_type",
            opencv: "scoreType",
            doc: "corner ranking: the Harris measure or the FAST score",
            access: Access::Choice {
                choices: &["harris", "fast"],
                get: |p| p.score_type as usize,
                set: |p, i| p.score_type = [ScoreType::Harris, ScoreType::Fast][i],
            },
        },
        Param {
            key: "patch_size",
            opencv: "patchSize",
            doc: "side of the oriented patch the descriptor samples",
            access: Access::Int {
                min: 2,
                max: MAX_MARGIN,
                get: |p| p.patch_size as i64,
                set: |p, v| p.patch_size = v as usize,
            },
        },
        Param {
            key: "fast_threshold",
            opencv: "fastThreshold",
            doc: "FAST threshold in gray levels",
            access: Access::Int {
                min: 0,
                max: 255,
                get: |p| i64::from(p.fast_threshold),
                set: |p, v| p.fast_threshold = v as i32,
            },
        },
    ];

    fn check_combination(&self) -> Result<(), String> {
        if self.first_level >= self.nlevels {
            return Err(format!(
                "first_level={} must be below nlevels={}",
                self.first_level, self.nlevels
            ));
        }
        Ok(())
    }
}
