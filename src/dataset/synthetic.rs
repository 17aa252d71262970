//! The embedded default dataset: a synthetic flight along a planar scene
//! textured with real photographs, built the way V4RL's L'Agout was flown.
//!
//! # What it models
//! A camera flies a straight line parallel to a planar scene (a facade, or
//! the ground seen by a drone), several times, each pass with the camera
//! yawed by a different angle towards the direction of travel: 0° (looking
//! straight at the plane), 15°, 30°, 45°. The 0° pass is the map, the others
//! are queries. The scene is a long strip assembled from real photographs
//! (OpenCV's sample images building, graf1, leuvenA, aero1, box_in_scene,
//! embedded in the binary). The dictionary is trained on twenty other
//! photographs that are not part of the strip, as the study trained on
//! VASE-JBL, unrelated to the maps.
//!
//! # Geometry
//! World frame = the frame of a virtual fronto-parallel "texture camera"
//! at the origin: X along the strip (columns), Y down the strip (rows), Z
//! towards the plane, which is `Z = d` (`distance_px`). Plane units are strip
//! pixels, so the texture camera `K_s = [[d, 0, 0], [0, d, r₀], [0, 0, 1]]`
//! (with `r₀ = (strip_height − 1)/2`) images the plane exactly as the strip:
//! plane point `(s, r − r₀, d)` ↔ strip pixel `(s, r)`.
//!
//! A frame is defined by where its optical axis meets the plane, `(h, 0, d)`,
//! and its yaw `θ`: the camera centre is `C = (h − d·tanθ, 0, 0)` and its
//! camera-to-world rotation is the rotation about Y by θ,
//! `R_cw = [[cosθ, 0, sinθ], [0, 1, 0], [−sinθ, 0, cosθ]]`, so the axis
//! `(0, 0, 1)` becomes `(sinθ, 0, cosθ)` and meets the plane at `h`.
//! With `R = R_cwᵀ`, `t = −R·C` and the plane `nᵀX + d = 0`, `n = (0, 0, −1)`,
//! the plane-induced homography from strip pixels to frame pixels is
//!
//! `H = K (R − t nᵀ/d) K_s⁻¹`,
//!
//! and each frame pixel `p` is rendered by sampling the strip at `H⁻¹ p`.
//!
//! # Rendering
//! 1. The strip photos are decoded, each resized (bilinear, pixel centres
//!    aligned) to `strip_height` rows keeping its aspect ratio, and placed
//!    side by side in the order above.
//! 2. Every frame pixel is the mean of `supersample²` bilinear samples of the
//!    strip on a regular sub-pixel grid (an approximation of the sensor's
//!    integration over the pixel that keeps the far, foreshortened side of
//!    the oblique views from aliasing), rounded half up to a gray level.
//! 3. Outside the strip the texture is mirrored (reflect without repeating
//!    the edge pixel), so the frustum is always filled by the scene even
//!    where an oblique view looks far along or across the strip. Validation
//!    keeps every view ray at least [`MIN_GRAZING_DEG`] from parallel to the
//!    plane, and keeps the reference pass's whole view inside the strip.
//! 4. Rows are rendered in parallel (rayon); each pixel is computed by the
//!    same sequence of f64 operations (no fused multiply-add), so frames are
//!    bit-identical on any thread count and platform.
//!
//! # Camera
//! V4RL's synthetic camera: 752×480 pixels, f = 455 px, principal point
//! (376.5, 240.5) ([`V4RL_CAMERA`]). The half-size option (for speed; the
//! default is full size) is the same camera at half resolution: 376×240, f = 227.5 and the
//! principal point mapped through the pixel-centre relation
//! `x_half = (x_full + 0.5)/2 − 0.5`, i.e. (188.0, 120.0), so a half-size
//! frame is exactly the full-size frame's geometry downsampled by two.
//!
//! # Path and ground truth
//! The reference pass's optical-axis hits are `a + i·step`, `i = 0..frames`;
//! every query pass's are `a + (i + query_offset)·step` (by default half a
//! step, so queries fall between map frames as in a real re-flight), with
//! `a` and `step` chosen so that the whole reference view stays `margin_px`
//! inside the strip. A query frame matches the reference frames whose
//! optical-axis/plane intersection lies within `match_radius_px` strip
//! pixels of its own (`|h_q − h_r| ≤ match_radius_px`): the study's truth.
//!
//! # Geometric ground truth
//! Beside it, [`footprint_truths`] gives a second truth from what the
//! cameras see: a reference is correct when at least
//! [`FOOTPRINT_OVERLAP`] (one half) of its footprint on the plane (its
//! pixel grid's corners mapped by `H⁻¹`) lies inside the query's footprint.
//! An oblique query images mostly the ground *behind* its optical-axis hit,
//! so this truth admits the references behind the study's window that show
//! that ground (the `footprint` submodule has the maths and the tests).
//!
//! # Why these defaults
//! - `strip_height = 480` keeps the photos near their native resolution
//!   (the five photos are 384–640 rows), so the strip is 3214 px long.
//! - `distance_px = 360`: a 0° frame then sees 595×380 strip pixels,
//!   magnified 1.26× at full size (0.63× at half size), and its rows stay
//!   inside the strip (49…428 of 480), so the map never shows mirrored
//!   texture; a few hundred pixels of strip per frame is a few salient
//!   structures (windows, a graffiti figure, a roof line), as in L'Agout.
//! - At 45° the camera's 39.6° half field of view brings the far edge of
//!   the frame to 84.6° from the plane normal: the far half of the frame is
//!   strongly foreshortened and reaches mirrored texture, which is what
//!   makes wide yaw hard for VLAD of local features, as in the study. The
//!   near half still overlaps the map frames, so the task stays solvable.
//! - `frames = 100` gives a step of ≈ 26 px (consecutive map frames overlap
//!   by 96 %, like a video), and `match_radius_px = 100` (a sixth of the
//!   view width) gives each query 8 true map frames out of 100: chance
//!   precision is ≈ 8 %.
//! - `supersample = 2` removes most of the aliasing of the foreshortened far
//!   side at 4× the cost of plain bilinear sampling.
//! - Full size by default: with ORB the whole default run (420 frames
//!   rendered and described, a 256-word dictionary, 300 queries) takes
//!   about 25 s of CPU; the half-size camera is 3× cheaper.

use super::{Dataset, GroundTruth, ImageSource, QuerySequence};
use crate::error::{Error, Result};
use crate::image::{decode_gray, GrayImage};
use glam::DVec3;
use serde::Deserialize;
use std::path::Path;
use std::sync::Arc;

mod flight;
mod footprint;
mod render;

#[doc(hidden)]
pub use flight::MAX_STRIP_VARIANTS;
#[doc(hidden)]
pub use footprint::FOOTPRINT_OVERLAP;
use render::{homography, render};
#[doc(hidden)]
pub use render::{Camera, Pose, V4RL_CAMERA};

/// Every view ray must make at least this angle (degrees) with the plane;
/// closer to grazing, the texture would be sampled at a vanishing point.
#[doc(hidden)]
pub const MIN_GRAZING_DEG: f64 = 5.0;

#[cfg(feature = "synthetic")]
mod photos;
/// Without the `synthetic` feature no photograph is compiled in, and the
/// synthetic dataset is refused with an error that names the feature.
#[cfg(not(feature = "synthetic"))]
mod photos {
    pub(super) const STRIP_PHOTOS: &[(&str, &[u8])] = &[];
    pub(super) const TRAINING_PHOTOS: &[(&str, &[u8])] = &[];
}
use photos::{STRIP_PHOTOS, TRAINING_PHOTOS};

/// Generation parameters of the synthetic dataset (`[dataset.synthetic]` in
/// datasets.toml; every field optional there, defaulting to these values).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SyntheticParams {
    /// Frames per pass (map and each query sequence). ≥ 2; default 100.
    #[serde(deserialize_with = "sizes::frames")]
    pub frames: usize,
    /// Yaw of the map pass, degrees. Default 0.
    pub reference_angle_deg: f64,
    /// Yaw of each query pass, degrees, one sequence each. Default [15, 30, 45].
    pub query_angles_deg: Vec<f64>,
    /// Distance from the camera path to the plane, strip pixels. > 0; default 360
    /// (a 0° full-size frame then sees about 595×380 strip pixels).
    pub distance_px: f64,
    /// Height the strip photos are resized to, pixels. ≥ 16; default 480.
    #[serde(deserialize_with = "sizes::strip_height")]
    pub strip_height: usize,
    /// Ground-truth radius: a query matches the references whose optical
    /// axis meets the plane within this many strip pixels of its own. ≥ 0; default 100.
    pub match_radius_px: f64,
    /// Offset of the query hits from the map hits, in steps, [0, 1). Default 0.5.
    pub query_offset: f64,
    /// Gap kept between the map pass's view and the strip ends, strip pixels. ≥ 0; default 16.
    pub margin_px: f64,
    /// Sub-samples per pixel along each axis, 1..=8 (1 = plain bilinear). Default 2.
    #[serde(deserialize_with = "sizes::supersample")]
    pub supersample: usize,
    /// Render with the half-size camera (376×240) instead of the full one. Default false.
    pub half_size: bool,
    /// Render with a camera of this `[width, height]` instead (for example
    /// `[160, 120]`, a small flight camera): V4RL's camera scaled by
    /// `width / 752` (focal length and principal point; the same horizontal
    /// field of view, square pixels). Each side 16..=4096; not with
    /// `half_size`. Default none.
    #[serde(deserialize_with = "sizes::camera")]
    pub camera_size: Option<[usize; 2]>,
    /// Copies of the strip photos laid end to end, each flipped, zoomed or
    /// cropped differently (the long flight, see [`SyntheticParams::long_flight`]);
    /// 1..=[`MAX_STRIP_VARIANTS`]. Default 1: the strip is the five photos once.
    #[serde(deserialize_with = "sizes::strip_variants")]
    pub strip_variants: usize,
}

/// The message for a size above its bound, the same at parse and in
/// [`SyntheticParams::validate`].
fn too_large(key: &str, value: u64, max: usize) -> String {
    format!("{key} = {value} (at most {max})")
}

/// Reads the sizes of `[dataset.synthetic]` as u64 and bounds them before
/// they become usize: on a 32-bit target serde's own usize would refuse
/// 10¹² as "expected usize", so the bound and its message would depend on
/// the target.
mod sizes {
    use super::{
        too_large, MAX_CAMERA_SIDE, MAX_FRAMES, MAX_STRIP_HEIGHT, MAX_STRIP_VARIANTS,
        MAX_SUPERSAMPLE,
    };
    use serde::{Deserialize, Deserializer};

    fn bounded<'de, D: Deserializer<'de>>(d: D, key: &str, max: usize) -> Result<usize, D::Error> {
        let value = u64::deserialize(d)?;
        usize::try_from(value)
            .ok()
            .filter(|&v| v <= max)
            .ok_or_else(|| serde::de::Error::custom(too_large(key, value, max)))
    }

    pub(super) fn frames<'de, D: Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
        bounded(d, "frames", MAX_FRAMES)
    }

    pub(super) fn strip_height<'de, D: Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
        bounded(d, "strip_height", MAX_STRIP_HEIGHT)
    }

    pub(super) fn supersample<'de, D: Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
        bounded(d, "supersample", MAX_SUPERSAMPLE)
    }

    pub(super) fn strip_variants<'de, D: Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
        bounded(d, "strip_variants", MAX_STRIP_VARIANTS)
    }

    pub(super) fn camera<'de, D: Deserializer<'de>>(d: D) -> Result<Option<[usize; 2]>, D::Error> {
        let Some(sides) = Option::<[u64; 2]>::deserialize(d)? else {
            return Ok(None);
        };
        let side = |v: u64| {
            usize::try_from(v)
                .ok()
                .filter(|&v| v <= MAX_CAMERA_SIDE)
                .ok_or_else(|| {
                    serde::de::Error::custom(too_large("camera_size", v, MAX_CAMERA_SIDE))
                })
        };
        Ok(Some([side(sides[0])?, side(sides[1])?]))
    }
}

impl Default for SyntheticParams {
    fn default() -> Self {
        SyntheticParams {
            frames: 100,
            reference_angle_deg: 0.0,
            query_angles_deg: vec![15.0, 30.0, 45.0],
            distance_px: 360.0,
            strip_height: 480,
            match_radius_px: 100.0,
            query_offset: 0.5,
            margin_px: 16.0,
            supersample: 2,
            half_size: false,
            camera_size: None,
            strip_variants: 1,
        }
    }
}

/// Map-frame spacing, strip pixels, of the long flight: that of the
/// default 100-frame flight (2586.8 / 99.5 ≈ 26.0 px, see the module docs),
/// so a long flight has the default's overlap and ground truth.
#[doc(hidden)]
pub const LONG_FLIGHT_STEP_PX: f64 = 26.0;

/// Smallest and largest camera side accepted by `camera_size`, pixels.
const MIN_CAMERA_SIDE: usize = 16;
const MAX_CAMERA_SIDE: usize = 4096;

/// Largest supersampling factor accepted.
const MAX_SUPERSAMPLE: usize = 8;
/// Smallest strip height accepted, pixels.
const MIN_STRIP_HEIGHT: usize = 16;
/// Largest strip height accepted, pixels: the strip's memory grows with the
/// square of its height (≈ 200 MB at 4096 rows), and a hostile
/// datasets.toml must not make `vpr eval` allocate without bound.
const MAX_STRIP_HEIGHT: usize = 4096;
/// Largest number of frames per sequence accepted (poses are allocated up
/// front, one per frame and sequence).
const MAX_FRAMES: usize = 100_000;
/// Largest number of frames of all sequences together (reference and
/// queries).
const MAX_TOTAL_FRAMES: usize = 1_000_000;

impl SyntheticParams {
    /// A flight of `frames` map frames at the default spacing
    /// ([`LONG_FLIGHT_STEP_PX`]), with one query pass yawed by 15°: the strip
    /// has as many variants as the path needs. Fails if `frames` needs more
    /// strip than [`MAX_STRIP_VARIANTS`] give (about 7,700 frames).
    pub fn long_flight(frames: usize, half_size: bool) -> Result<SyntheticParams> {
        let base = SyntheticParams {
            frames,
            query_angles_deg: vec![15.0],
            half_size,
            ..SyntheticParams::default()
        };
        // The map view is about 600 strip pixels wide; margins on both sides.
        let needed = (frames as f64 + base.query_offset) * LONG_FLIGHT_STEP_PX
            + 600.0
            + 2.0 * base.margin_px;
        let widths = flight::variant_widths(base.strip_height)?;
        let mut total = 0.0;
        for (i, w) in widths.iter().enumerate() {
            total += *w as f64;
            if total >= needed {
                return Ok(SyntheticParams {
                    strip_variants: i + 1,
                    ..base
                });
            }
        }
        Err(Error::invalid(format!(
            "synthetic long flight: {frames} frames need {needed:.0} px of strip, \
             the {MAX_STRIP_VARIANTS} variants give {total:.0}"
        )))
    }

    /// The camera the frames are rendered with.
    pub fn camera(&self) -> Camera {
        if let Some([width, height]) = self.camera_size {
            V4RL_CAMERA.resized(width, height)
        } else if self.half_size {
            V4RL_CAMERA.half()
        } else {
            V4RL_CAMERA
        }
    }

    pub(crate) fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::invalid(format!("synthetic dataset: {m}")));
        if self.frames < 2 {
            return bad(format!("frames = {} (need at least 2)", self.frames));
        }
        if self.frames > MAX_FRAMES {
            return bad(too_large("frames", self.frames as u64, MAX_FRAMES));
        }
        let sequences = self.query_angles_deg.len().saturating_add(1);
        if self.frames.saturating_mul(sequences) > MAX_TOTAL_FRAMES {
            return bad(format!(
                "{} frames × {sequences} sequences (at most {MAX_TOTAL_FRAMES} frames in all)",
                self.frames
            ));
        }
        if self.strip_height > MAX_STRIP_HEIGHT {
            return bad(too_large(
                "strip_height",
                self.strip_height as u64,
                MAX_STRIP_HEIGHT,
            ));
        }
        if !(self.distance_px.is_finite() && self.distance_px > 0.0) {
            return bad(format!("distance_px = {} (must be > 0)", self.distance_px));
        }
        if self.strip_height < MIN_STRIP_HEIGHT {
            return bad(format!(
                "strip_height = {} (need ≥ {MIN_STRIP_HEIGHT})",
                self.strip_height
            ));
        }
        if !(self.match_radius_px.is_finite() && self.match_radius_px >= 0.0) {
            return bad(format!(
                "match_radius_px = {} (must be ≥ 0)",
                self.match_radius_px
            ));
        }
        if !(0.0..1.0).contains(&self.query_offset) {
            return bad(format!(
                "query_offset = {} (must be in [0, 1))",
                self.query_offset
            ));
        }
        if !(self.margin_px.is_finite() && self.margin_px >= 0.0) {
            return bad(format!("margin_px = {} (must be ≥ 0)", self.margin_px));
        }
        if !(1..=MAX_SUPERSAMPLE).contains(&self.supersample) {
            return bad(format!(
                "supersample = {} (must be 1..={MAX_SUPERSAMPLE})",
                self.supersample
            ));
        }
        if !(1..=MAX_STRIP_VARIANTS).contains(&self.strip_variants) {
            return bad(format!(
                "strip_variants = {} (must be 1..={MAX_STRIP_VARIANTS})",
                self.strip_variants
            ));
        }
        if let Some([w, h]) = self.camera_size {
            if self.half_size {
                return bad("camera_size and half_size are exclusive".into());
            }
            if !(MIN_CAMERA_SIDE..=MAX_CAMERA_SIDE).contains(&w)
                || !(MIN_CAMERA_SIDE..=MAX_CAMERA_SIDE).contains(&h)
            {
                return bad(format!(
                    "camera_size = [{w}, {h}] (each side {MIN_CAMERA_SIDE}..={MAX_CAMERA_SIDE})"
                ));
            }
        }
        if self.query_angles_deg.is_empty() {
            return bad("query_angles_deg is empty".into());
        }
        let camera = self.camera();
        let half_fov =
            libm::atan(camera.cx.max(camera.width as f64 - 1.0 - camera.cx) / camera.focal)
                .to_degrees();
        for &angle in std::iter::once(&self.reference_angle_deg).chain(&self.query_angles_deg) {
            if !angle.is_finite() || angle.abs() + half_fov > 90.0 - MIN_GRAZING_DEG {
                return bad(format!(
                    "yaw {angle}° plus the camera's half field of view ({half_fov:.1}°) leaves \
                     less than {MIN_GRAZING_DEG}° between a view ray and the plane"
                ));
            }
        }
        Ok(())
    }
}

/// The scene strip: the strip photos resized to `height` rows, side by side.
#[doc(hidden)]
pub fn strip(height: usize) -> Result<GrayImage> {
    strip_variants(height, 1)
}

/// The decoded strip photos.
fn strip_photos() -> Result<Vec<GrayImage>> {
    if STRIP_PHOTOS.is_empty() {
        return Err(Error::invalid(
            "this build has no embedded photographs for the synthetic dataset \
             (rebuild with the `synthetic` feature)",
        ));
    }
    STRIP_PHOTOS
        .iter()
        .map(|(name, bytes)| decode_gray(bytes, Path::new(&format!("{name}.png"))))
        .collect()
}

/// The long strip: variants `0 … variants − 1` of the strip photos (see
/// the `flight` submodule), each the five photos side by side, end to end.
/// Variant 0 is [`strip`].
#[doc(hidden)]
pub fn strip_variants(height: usize, variants: usize) -> Result<GrayImage> {
    let photos = strip_photos()?;
    let parts: Vec<GrayImage> = (0..variants.min(MAX_STRIP_VARIANTS))
        .flat_map(|v| {
            photos
                .iter()
                .map(move |img| flight::variant(img, height, v))
        })
        .collect();
    let width: usize = parts.iter().map(GrayImage::width).sum();
    let mut data = vec![0u8; width * height];
    let mut x0 = 0;
    for part in &parts {
        for y in 0..height {
            data[y * width + x0..y * width + x0 + part.width()].copy_from_slice(part.row(y));
        }
        x0 += part.width();
    }
    GrayImage::from_vec(width, height, data)
}

/// Frames rendered on demand from the shared strip.
#[doc(hidden)]
pub struct SyntheticSource {
    strip: Arc<GrayImage>,
    camera: Camera,
    distance: f64,
    supersample: usize,
    prefix: String,
    poses: Vec<Pose>,
}

impl SyntheticSource {
    /// The poses of the frames, in index order.
    pub fn poses(&self) -> &[Pose] {
        &self.poses
    }
}

impl ImageSource for SyntheticSource {
    fn len(&self) -> usize {
        self.poses.len()
    }

    fn name(&self, i: usize) -> String {
        format!("{}_{i:03}.png", self.prefix)
    }

    fn load(&self, i: usize) -> Result<GrayImage> {
        let pose = self.poses.get(i).ok_or_else(|| {
            Error::invalid(format!(
                "{}: no frame {i} (has {})",
                self.prefix,
                self.poses.len()
            ))
        })?;
        let h = homography(&self.camera, pose, self.distance, self.strip.height());
        Ok(render(
            &self.strip,
            &self.camera,
            &h.inverse(),
            self.supersample,
        ))
    }
}

/// The embedded training photographs, decoded on demand.
pub struct TrainingSource;

impl ImageSource for TrainingSource {
    fn len(&self) -> usize {
        TRAINING_PHOTOS.len()
    }

    fn name(&self, i: usize) -> String {
        TRAINING_PHOTOS[i].0.to_string()
    }

    fn load(&self, i: usize) -> Result<GrayImage> {
        let (name, bytes) = TRAINING_PHOTOS
            .get(i)
            .ok_or_else(|| Error::invalid(format!("no embedded training image {i}")))?;
        decode_gray(bytes, Path::new(name))
    }
}

/// Name of a pass yawed by `angle` degrees, e.g. `15deg`.
#[doc(hidden)]
pub fn sequence_name(angle: f64) -> String {
    format!("{angle}deg")
}

/// Strip columns `(first map hit, step)` keeping the map view `margin` inside the strip.
fn path_layout(params: &SyntheticParams, camera: &Camera, strip: &GrayImage) -> Result<(f64, f64)> {
    let pose = Pose {
        hit: 0.0,
        yaw_deg: params.reference_angle_deg,
    };
    let h_inv = homography(camera, &pose, params.distance_px, strip.height()).inverse();
    let (w, h) = (camera.width as f64 - 1.0, camera.height as f64 - 1.0);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut top, mut bottom) = (f64::INFINITY, f64::NEG_INFINITY);
    for (u, v) in [
        (0.0, 0.0),
        (w, 0.0),
        (0.0, h),
        (w, h),
        (w / 2.0, 0.0),
        (w / 2.0, h),
    ] {
        let p = h_inv * DVec3::new(u, v, 1.0);
        lo = lo.min(p.x / p.z);
        hi = hi.max(p.x / p.z);
        top = top.min(p.y / p.z);
        bottom = bottom.max(p.y / p.z);
    }
    if top < 0.0 || bottom > strip.height() as f64 - 1.0 {
        return Err(Error::invalid(format!(
            "synthetic dataset: the map view spans strip rows {top:.0}..{bottom:.0} but the strip \
             has {} rows: lower distance_px or raise strip_height",
            strip.height()
        )));
    }
    let first = params.margin_px - lo;
    let last = strip.width() as f64 - 1.0 - params.margin_px - hi;
    if last <= first {
        return Err(Error::invalid(format!(
            "synthetic dataset: the strip ({} px) is too short for a map view of {:.0} px: \
             lower distance_px",
            strip.width(),
            hi - lo
        )));
    }
    let step = (last - first) / (params.frames as f64 - 1.0 + params.query_offset);
    Ok((first, step))
}

/// Ground truth by optical-axis distance: query `q` matches references within `radius`.
#[doc(hidden)]
pub fn ground_truth(queries: &[Pose], references: &[Pose], radius: f64) -> GroundTruth {
    GroundTruth {
        matches: queries
            .iter()
            .map(|q| {
                (0..references.len())
                    .filter(|&r| (references[r].hit - q.hit).abs() <= radius)
                    .collect()
            })
            .collect(),
    }
}

/// The poses of one pass yawed by `angle`, its hits offset by `offset` steps.
fn pass_poses(
    params: &SyntheticParams,
    first: f64,
    step: f64,
    angle: f64,
    offset: f64,
) -> Vec<Pose> {
    (0..params.frames)
        .map(|i| Pose {
            hit: first + (i as f64 + offset) * step,
            yaw_deg: angle,
        })
        .collect()
}

/// Builds the synthetic dataset called `name` from `params`.
pub fn dataset(name: &str, params: &SyntheticParams) -> Result<Dataset> {
    params.validate()?;
    let camera = params.camera();
    let strip = Arc::new(strip_variants(params.strip_height, params.strip_variants)?);
    let (first, step) = path_layout(params, &camera, &strip)?;
    let source = |angle: f64, offset: f64| SyntheticSource {
        strip: Arc::clone(&strip),
        camera,
        distance: params.distance_px,
        supersample: params.supersample,
        prefix: sequence_name(angle),
        poses: pass_poses(params, first, step, angle, offset),
    };
    let reference = source(params.reference_angle_deg, 0.0);
    let queries = params
        .query_angles_deg
        .iter()
        .map(|&angle| {
            let images = source(angle, params.query_offset);
            let ground_truth =
                ground_truth(images.poses(), reference.poses(), params.match_radius_px);
            QuerySequence {
                name: sequence_name(angle),
                angle_deg: Some(angle),
                images: Box::new(images),
                ground_truth,
            }
        })
        .collect();
    Ok(Dataset {
        name: name.to_string(),
        training: Box::new(TrainingSource),
        reference: Box::new(reference),
        queries,
    })
}

/// The geometric ground truth of each query pass of [`dataset`]`(_, params)`,
/// in the order of `params.query_angles_deg`: reference `r` is correct for
/// query `q` when at least `min_overlap` (in (0, 1]; the documented choice is
/// [`FOOTPRINT_OVERLAP`]) of `r`'s footprint on the plane lies inside `q`'s
/// (see [Geometric ground truth](self#geometric-ground-truth)). The study's
/// truth, by optical-axis distance, stays the dataset's `ground_truth`.
pub fn footprint_truths(params: &SyntheticParams, min_overlap: f64) -> Result<Vec<GroundTruth>> {
    params.validate()?;
    if !(min_overlap > 0.0 && min_overlap <= 1.0) {
        return Err(Error::invalid(format!(
            "the footprint overlap must be in (0, 1] (got {min_overlap})"
        )));
    }
    let camera = params.camera();
    let strip = strip_variants(params.strip_height, params.strip_variants)?;
    let (first, step) = path_layout(params, &camera, &strip)?;
    let reference = pass_poses(params, first, step, params.reference_angle_deg, 0.0);
    Ok(params
        .query_angles_deg
        .iter()
        .map(|&angle| {
            let queries = pass_poses(params, first, step, angle, params.query_offset);
            footprint::footprint_truth(
                &camera,
                params.distance_px,
                strip.height(),
                &queries,
                &reference,
                min_overlap,
            )
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strip_is_the_five_photos_at_the_requested_height() {
        let s = strip(240).unwrap();
        assert_eq!(s.height(), 240);
        let expected: usize = [(868, 600), (800, 640), (751, 563), (640, 480), (512, 384)]
            .iter()
            .map(|&(w, h)| (w as f64 * 240.0 / h as f64).round() as usize)
            .sum();
        assert_eq!(s.width(), expected);
    }

    #[test]
    fn frames_are_identical_on_any_thread_count() {
        let params = SyntheticParams {
            frames: 4,
            half_size: true,
            ..SyntheticParams::default()
        };
        let data = dataset("synthetic", &params).unwrap();
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let a = one.install(|| data.queries[2].images.load(3).unwrap());
        let b = data.queries[2].images.load(3).unwrap();
        assert_eq!(a, b);
        assert_eq!((a.width(), a.height()), (376, 240));
        let distinct: std::collections::BTreeSet<u8> = a.data().iter().copied().collect();
        assert!(
            distinct.len() > 100,
            "frame looks blank: {} gray levels",
            distinct.len()
        );
    }

    #[test]
    fn camera_size_scales_the_camera_and_is_checked() {
        assert_eq!(V4RL_CAMERA.resized(376, 240), V4RL_CAMERA.half());
        assert_eq!(V4RL_CAMERA.resized(752, 480), V4RL_CAMERA);
        let parsed: SyntheticParams = toml::from_str("camera_size = [160, 120]").unwrap();
        assert_eq!(parsed.camera_size, Some([160, 120]));
        let e = toml::from_str::<SyntheticParams>("camera_size = [1000000000000, 120]")
            .unwrap_err()
            .to_string();
        assert!(e.contains("at most 4096"), "{e}");
        let params = SyntheticParams {
            frames: 3,
            camera_size: Some([160, 120]),
            ..SyntheticParams::default()
        };
        let data = dataset("synthetic", &params).unwrap();
        let frame = data.queries[0].images.load(1).unwrap();
        assert_eq!((frame.width(), frame.height()), (160, 120));
        assert_eq!(
            footprint_truths(&params, FOOTPRINT_OVERLAP).unwrap().len(),
            3
        );
        for bad in [
            SyntheticParams {
                half_size: true,
                ..params.clone()
            },
            SyntheticParams {
                camera_size: Some([8, 120]),
                ..params.clone()
            },
        ] {
            assert!(bad.validate().is_err());
        }
    }

    #[test]
    fn zero_degree_frame_at_unit_scale_reproduces_the_strip() {
        // With f = d and yaw 0 the frame is the strip itself, shifted:
        // column 1000 + (u − 32), row 239.5 + (v − 23.5).
        let camera = Camera {
            width: 64,
            height: 48,
            focal: 100.0,
            cx: 32.0,
            cy: 23.5,
        };
        let s = strip(480).unwrap();
        let pose = Pose {
            hit: 1000.0,
            yaw_deg: 0.0,
        };
        let h_inv = homography(&camera, &pose, 100.0, s.height()).inverse();
        let img = render(&s, &camera, &h_inv, 1);
        for v in 0..48 {
            for u in 0..64 {
                assert_eq!(img.get(u, v), s.get(968 + u, 216 + v), "({u},{v})");
            }
        }
    }

    #[test]
    fn ground_truth_follows_the_match_radius() {
        let params = SyntheticParams::default();
        let data = dataset("synthetic", &params).unwrap();
        assert_eq!(data.reference.len(), 100);
        for q in &data.queries {
            assert_eq!(q.ground_truth.matches.len(), 100);
            for refs in &q.ground_truth.matches {
                assert!(!refs.is_empty());
                assert!(
                    refs.windows(2).all(|w| w[1] == w[0] + 1),
                    "contiguous: {refs:?}"
                );
            }
        }
        // Full-size view of 0°: columns hit − 360·376.5/455 = hit − 297.9 …
        // hit + 360·374.5/455 = hit + 296.3, so the map hits run from 313.9 to
        // 2900.7 (strip 3214 px, margin 16) in steps of 2586.8 / 99.5 ≈ 26.0 px. A query half a step off sees map hits at
        // 13, 39, 65, 91 px on each side within the 100 px radius: 8 matches.
        let counts: Vec<usize> = data.queries[0]
            .ground_truth
            .matches
            .iter()
            .map(Vec::len)
            .collect();
        assert!(counts[10..90].iter().all(|&c| c == 8), "{counts:?}");
    }

    #[test]
    fn long_flight_has_the_default_spacing_and_fresh_strip() {
        let widths = flight::variant_widths(480).unwrap();
        let s = strip_variants(480, 6).unwrap();
        assert_eq!(s.width(), widths[..6].iter().sum::<usize>());
        assert_eq!(strip(480).unwrap().width(), widths[0]);
        let params = SyntheticParams::long_flight(6711, true).unwrap();
        assert!(params.strip_variants < MAX_STRIP_VARIANTS);
        let camera = params.camera();
        let full: usize = widths[..params.strip_variants].iter().sum();
        let long = GrayImage::from_vec(full, 480, vec![0; full * 480]).unwrap();
        let (_, step) = path_layout(&params, &camera, &long).unwrap();
        assert!(
            (LONG_FLIGHT_STEP_PX..LONG_FLIGHT_STEP_PX + 1.0).contains(&step),
            "step {step}"
        );
        assert!(SyntheticParams::long_flight(9000, false).is_err());
    }

    #[test]
    fn invalid_parameters_are_errors() {
        let cases = [
            SyntheticParams {
                frames: 1,
                ..Default::default()
            },
            SyntheticParams {
                query_angles_deg: vec![60.0],
                ..Default::default()
            },
            SyntheticParams {
                distance_px: 2000.0,
                ..Default::default()
            },
            SyntheticParams {
                supersample: 0,
                ..Default::default()
            },
            SyntheticParams {
                query_offset: 1.0,
                ..Default::default()
            },
            SyntheticParams {
                strip_variants: 0,
                ..Default::default()
            },
        ];
        for p in cases {
            assert!(dataset("s", &p).is_err(), "{p:?}");
        }
    }
}
