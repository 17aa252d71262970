//! Sub-pixel and scale refinement (`BriskScaleSpace::getKeypoints`,
//! `refine3D`, `getScoreMaxAbove`/`Below`, `subpixel2D`, `refine1D*`;
//! `brisk.cpp:965–1085` and `1349–1928`).
//!
//! # Steps, for each corner of each layer (layers in order, corners in
//! raster order)
//! 1. **2-D maximum**: [`is_max_2d`](super::nonmax::is_max_2d).
//! 2. **Neighbour layers**: the scores of the layer above (and below) are
//!    sampled over the area the pixel covers there, by bilinear
//!    interpolation truncated to `uchar`. If any exceeds the centre score
//!    the corner is not a 3-D maximum and is dropped. The largest sample is
//!    refined by a 2-D quadratic fit; its offset, mapped back to this layer,
//!    must stay within one pixel or only the unrefined maximum is used.
//!    Below layer 0 there is no layer: the AGAST-5/8 scores of layer 0
//!    stand in for the virtual layer of scale 0.75 (`d₋₁`).
//! 3. **2-D fit** in the layer (`subpixel2D`): the least-squares quadratic
//!    `f(x, y) = (c₁x² + c₂y² + c₃x + c₄y + c₅xy + c₆)/18` through the 3×3
//!    scores, in integers; its maximum inside `[−1, 1]²` (or on the border
//!    of that square, or at a corner when the fit has no maximum).
//! 4. **Scale** (`refine1D`, `_1`, `_2`): a parabola through the three
//!    maxima (below, here, above) at the relative scales (0.75, 1, 1.5) or
//!    (2/3, 1, 4/3), with the scores ×1024 in integers, its maximum clamped
//!    to that interval. Around octave 0 the coefficients are those of
//!    samples at (0.5, 1, 1.5) and the clamp is to [0.7, 1.5], as in
//!    OpenCV's `refine1D_2`. The position is interpolated between this
//!    layer's and the neighbour's offsets in proportion.
//! 5. The keypoint is kept when the refined score exceeds the threshold:
//!    `pt = (x + δ)·t + offset`, `size = 12·t·scale`, `response` = refined
//!    score, `octave` = layer index. The top layer has no layer above: it
//!    is refined in 2-D only, after the check against the layer below.

use super::nonmax::is_max_2d;
use super::scale_space::Layer;
use crate::features::KeyPoint;

/// `BriskScaleSpace::basicSize_`: keypoint size at scale 1.
const BASIC_SIZE: f32 = 12.0;
/// `BriskScaleSpace::safetyFactor_`.
const SAFETY_FACTOR: f32 = 1.0;

/// The 3×3 patch around `(x, y)`: `p[a][b]` is OpenCV's `s_a_b`, the score
/// at `(x − 1 + a, y − 1 + b)`.
pub(crate) type Patch = [[i32; 3]; 3];

fn patch(layer: &mut Layer, x: i32, y: i32) -> Patch {
    let mut p = [[0; 3]; 3];
    for (a, col) in p.iter_mut().enumerate() {
        for (b, v) in col.iter_mut().enumerate() {
            *v = layer.score(x - 1 + a as i32, y - 1 + b as i32, 1);
        }
    }
    p
}

/// The same patch through the float accessor, as OpenCV reads it when the
/// keypoint position is a float (`getAgastScore(point.x − 1, …)`).
fn patch_f(layer: &mut Layer, x: f32, y: f32) -> Patch {
    let mut p = [[0; 3]; 3];
    for (a, col) in p.iter_mut().enumerate() {
        for (b, v) in col.iter_mut().enumerate() {
            *v = layer.score_f(x - 1.0 + a as f32, y - 1.0 + b as f32, 1);
        }
    }
    p
}

/// `getKeypoints`: every keypoint of the pyramid, before orientation.
pub(crate) fn get_keypoints(pyr: &mut [Layer], threshold: i32) -> Vec<KeyPoint> {
    get_keypoints_tapped::<false>(pyr, threshold, &mut Tap::default())
}

#[cfg_attr(not(feature = "stages"), allow(dead_code))]
/// A 3×3 score neighbourhood the refinement read, and its quadratic fit
/// (feature `stages`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Neighbourhood {
    /// The layer it was read from; `None` for the virtual layer below
    /// layer 0 (layer 0 scored by AGAST-5/8).
    pub layer: Option<usize>,
    /// Its centre, in that layer's pixels.
    pub x: i32,
    /// Its centre, in that layer's pixels.
    pub y: i32,
    /// The scan box of `getScoreMaxAbove`/`Below` in that layer
    /// `(x₋₁, x₁, y₋₁, y₁)`, or the centre's 3×3 for the keypoint's own layer.
    pub window: (f32, f32, f32, f32),
    /// `patch[a][b]`: the score at `(x − 1 + a, y − 1 + b)`.
    pub patch: Patch,
    /// `subpixel2D` of the patch: `(max, δx, δy)` in that layer's pixels.
    pub fit: (f32, f32, f32),
    /// The maximum the scale parabola uses.
    pub max: f32,
    /// The fitted offset mapped into the keypoint's layer (clamped to ±1).
    pub dx: f32,
    /// The fitted offset mapped into the keypoint's layer (clamped to ±1).
    pub dy: f32,
}

#[cfg_attr(not(feature = "stages"), allow(dead_code))]
impl Neighbourhood {
    /// The patch read at `(x, y)` of `layer` over `window`, with its fit;
    /// `max`, `dx` and `dy` are left for the caller, which knows them later.
    fn read(
        layer: Option<usize>,
        x: i32,
        y: i32,
        window: (f32, f32, f32, f32),
        patch: Patch,
        fit: (f32, f32, f32),
    ) -> Self {
        Neighbourhood {
            layer,
            x,
            y,
            window,
            patch,
            fit,
            ..Neighbourhood::default()
        }
    }

    /// The 3×3 patch centred on `(x, y)` itself, fitted.
    fn centred(layer: Option<usize>, x: i32, y: i32, patch: Patch) -> Self {
        let (xf, yf) = (x as f32, y as f32);
        let window = (xf - 1.0, xf + 1.0, yf - 1.0, yf + 1.0);
        Self::read(layer, x, y, window, patch, subpixel_2d(&patch))
    }
}

#[cfg_attr(not(feature = "stages"), allow(dead_code))]
/// How one keypoint was refined (feature `stages`): the neighbourhoods
/// of its layer and of the layers below and above, and the scale parabola.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Refinement {
    /// The corner's layer and position in it.
    pub layer: usize,
    /// The corner's position in its layer.
    pub x: i32,
    /// The corner's position in its layer.
    pub y: i32,
    /// The corner's own score (the 3-D maximum test's threshold).
    pub center: i32,
    /// The layer below (none for a single-layer pyramid).
    pub below: Option<Neighbourhood>,
    /// The keypoint's own layer.
    pub here: Neighbourhood,
    /// The layer above (none for the top layer).
    pub above: Option<Neighbourhood>,
    /// The parabola's samples (below, here, above); only with both
    /// neighbours.
    pub samples: [f32; 3],
    /// The refined scale relative to the layer's (1 without a parabola).
    pub relative_scale: f32,
    /// The keypoint made.
    pub keypoint: KeyPoint,
}

impl Default for Refinement {
    fn default() -> Self {
        Refinement {
            layer: 0,
            x: 0,
            y: 0,
            center: 0,
            below: None,
            here: Neighbourhood::default(),
            above: None,
            samples: [0.0; 3],
            relative_scale: 1.0,
            keypoint: keypoint(0.0, 0.0, 0.0, 0.0, 0),
        }
    }
}

/// Per layer: the AGAST corners at the threshold, the 2-D maxima, the 3-D
/// maxima and the keypoints kept (feature `stages`).
pub(crate) type LayerCounts = [usize; 4];

#[cfg_attr(not(feature = "stages"), allow(dead_code))]
/// What [`get_keypoints_tapped`] records with its tap.
#[derive(Clone, Debug, Default)]
pub(crate) struct Tap {
    /// Counts per layer.
    pub counts: Vec<LayerCounts>,
    /// One refinement per keypoint returned, in order.
    pub refined: Vec<Refinement>,
}

/// [`get_keypoints`], and with `TAP` the counts of each cut and every
/// keypoint's refinement pushed on `tap` (a compile-time constant: without
/// it nothing is recorded and nothing allocated).
pub(crate) fn get_keypoints_tapped<const TAP: bool>(
    pyr: &mut [Layer],
    threshold: i32,
    tap: &mut Tap,
) -> Vec<KeyPoint> {
    let layers = pyr.len();
    let safe_threshold = (threshold as f32 * SAFETY_FACTOR) as i32;
    let points: Vec<Vec<(i32, i32)>> = pyr
        .iter_mut()
        .map(|l| l.agast_points(safe_threshold))
        .collect();
    if TAP {
        tap.counts = points.iter().map(|p| [p.len(), 0, 0, 0]).collect();
    }
    let mut out = Vec::new();
    if layers == 1 {
        let l = &mut pyr[0];
        for &(x, y) in &points[0] {
            if !is_max_2d(l, x, y) {
                continue;
            }
            let p = patch_f(l, x as f32, y as f32);
            let (max, dx, dy) = subpixel_2d(&p);
            let kp = keypoint(x as f32 + dx, y as f32 + dy, BASIC_SIZE, max, 0);
            if TAP {
                tap.counts[0][1..].iter_mut().for_each(|c| *c += 1);
                tap.refined.push(flat_refinement(0, x, y, None, p, kp));
            }
            out.push(kp);
        }
        return out;
    }
    // The tap's records (`r` reset per corner only with the tap, `below`
    // written whole by each read): the normal path neither fills nor
    // clears them.
    let mut below = Neighbourhood::default();
    let mut r = Refinement::default();
    for i in 0..layers {
        if i == layers - 1 {
            for &(x, y) in &points[i] {
                if !is_max_2d(&pyr[i], x, y) {
                    continue;
                }
                if TAP {
                    tap.counts[i][1] += 1;
                }
                let center = pyr[i].score_f(x as f32, y as f32, safe_threshold);
                let (max_below, ismax, dx_below, dy_below) =
                    score_max_below::<TAP>(pyr, i, x, y, center, &mut below);
                if !ismax {
                    continue;
                }
                let l = &mut pyr[i];
                let p = patch_f(l, x as f32, y as f32);
                let (max, dx, dy) = subpixel_2d(&p);
                let kp = keypoint(
                    (x as f32 + dx) * l.scale + l.offset,
                    (y as f32 + dy) * l.scale + l.offset,
                    BASIC_SIZE * l.scale,
                    max,
                    i as i32,
                );
                if TAP {
                    tap.counts[i][2..].iter_mut().for_each(|c| *c += 1);
                    (below.max, below.dx, below.dy) = (max_below, dx_below, dy_below);
                    let mut r = flat_refinement(i, x, y, Some(below), p, kp);
                    r.center = center;
                    tap.refined.push(r);
                }
                out.push(kp);
            }
        } else {
            for &(x, y) in &points[i] {
                if !is_max_2d(&pyr[i], x, y) {
                    continue;
                }
                if TAP {
                    r = Refinement::default();
                }
                let refined = refine_3d::<TAP>(pyr, i, x, y, &mut r);
                if TAP {
                    tap.counts[i][1] += 1;
                    tap.counts[i][2] += usize::from(refined.is_some());
                }
                let Some((score, kx, ky, scale)) = refined else {
                    continue;
                };
                if score > threshold as f32 {
                    let kp = keypoint(kx, ky, BASIC_SIZE * scale, score, i as i32);
                    if TAP {
                        tap.counts[i][3] += 1;
                        r.keypoint = kp;
                        tap.refined.push(r);
                    }
                    out.push(kp);
                }
            }
        }
    }
    out
}

#[cfg_attr(not(feature = "stages"), allow(dead_code))]
/// The refinement record of a keypoint fitted in its own layer only (a
/// single-layer pyramid, or the top layer).
fn flat_refinement(
    layer: usize,
    x: i32,
    y: i32,
    below: Option<Neighbourhood>,
    patch: Patch,
    keypoint: KeyPoint,
) -> Refinement {
    Refinement {
        layer,
        x,
        y,
        center: 0,
        below,
        // The keypoint's response is its own patch's fitted maximum.
        here: own_neighbourhood(layer, x, y, patch, keypoint.response),
        above: None,
        samples: [0.0; 3],
        relative_scale: 1.0,
        keypoint,
    }
}

fn keypoint(x: f32, y: f32, size: f32, response: f32, octave: i32) -> KeyPoint {
    KeyPoint {
        x,
        y,
        size,
        angle: -1.0,
        response,
        octave,
        class_id: -1,
    }
}

/// `refine3D`: `(score, x, y, scale)` of a 3-D maximum, or `None`; with
/// `TAP` the neighbourhoods and the parabola are written to `rec`.
fn refine_3d<const TAP: bool>(
    pyr: &mut [Layer],
    layer: usize,
    x: i32,
    y: i32,
    rec: &mut Refinement,
) -> Option<(f32, f32, f32, f32)> {
    let center = pyr[layer].score(x, y, 1);
    let mut above = Neighbourhood::default();
    let (max_above, ismax, dx_above, dy_above) =
        score_max_above::<TAP>(pyr, layer, x, y, center, &mut above);
    if !ismax {
        return None;
    }
    let mut below = Neighbourhood::default();
    if TAP {
        (above.max, above.dx, above.dy) = (max_above, dx_above, dy_above);
        (rec.layer, rec.x, rec.y, rec.center) = (layer, x, y, center);
        rec.above = Some(above);
    }
    let (max, kx, ky, mut scale);
    if layer.is_multiple_of(2) {
        let (max_below, dx_below, dy_below);
        if layer == 0 {
            let l = &mut pyr[0];
            let mut p = [[0; 3]; 3];
            let mut m = 0;
            for (a, col) in p.iter_mut().enumerate() {
                for (b, v) in col.iter_mut().enumerate() {
                    *v = l.score_5_8(x - 1 + a as i32, y - 1 + b as i32, 1);
                    m = m.max(*v);
                }
            }
            let (_, dxb, dyb) = subpixel_2d(&p);
            (max_below, dx_below, dy_below) = (m as f32, dxb, dyb);
            if TAP {
                below = Neighbourhood::centred(None, x, y, p);
            }
        } else {
            let (mb, ok, dxb, dyb) = score_max_below::<TAP>(pyr, layer, x, y, center, &mut below);
            if !ok {
                return None;
            }
            (max_below, dx_below, dy_below) = (mb, dxb, dyb);
        }
        let this = &mut pyr[layer];
        let p = patch(this, x, y);
        let (max_layer, dx_layer, dy_layer) = subpixel_2d(&p);
        let mid = (center as f32).max(max_layer);
        (scale, max) = if layer == 0 {
            refine_1d_2(max_below, mid, max_above)
        } else {
            refine_1d(max_below, mid, max_above)
        };
        if TAP {
            (below.max, below.dx, below.dy) = (max_below, dx_below, dy_below);
            rec.below = Some(below);
            rec.here = own_neighbourhood(layer, x, y, p, mid);
            rec.samples = [max_below, mid, max_above];
        }
        let (t, o) = (this.scale, this.offset);
        if scale > 1.0 {
            let r0 = (1.5 - scale) / 0.5;
            let r1 = 1.0 - r0;
            kx = (r0 * dx_layer + r1 * dx_above + x as f32) * t + o;
            ky = (r0 * dy_layer + r1 * dy_above + y as f32) * t + o;
        } else if layer == 0 {
            let r0 = (scale - 0.5) / 0.5;
            let r_1 = 1.0 - r0;
            kx = r0 * dx_layer + r_1 * dx_below + x as f32;
            ky = r0 * dy_layer + r_1 * dy_below + y as f32;
        } else {
            let r0 = (scale - 0.75) / 0.25;
            let r_1 = 1.0 - r0;
            kx = (r0 * dx_layer + r_1 * dx_below + x as f32) * t + o;
            ky = (r0 * dy_layer + r_1 * dy_below + y as f32) * t + o;
        }
    } else {
        let (max_below, ok, dx_below, dy_below) =
            score_max_below::<TAP>(pyr, layer, x, y, center, &mut below);
        if !ok {
            return None;
        }
        let this = &mut pyr[layer];
        let p = patch(this, x, y);
        let (max_layer, dx_layer, dy_layer) = subpixel_2d(&p);
        let mid = (center as f32).max(max_layer);
        (scale, max) = refine_1d_1(max_below, mid, max_above);
        if TAP {
            (below.max, below.dx, below.dy) = (max_below, dx_below, dy_below);
            rec.below = Some(below);
            rec.here = own_neighbourhood(layer, x, y, p, mid);
            rec.samples = [max_below, mid, max_above];
        }
        let (t, o) = (this.scale, this.offset);
        if scale > 1.0 {
            let r0 = 4.0 - scale * 3.0;
            let r1 = 1.0 - r0;
            kx = (r0 * dx_layer + r1 * dx_above + x as f32) * t + o;
            ky = (r0 * dy_layer + r1 * dy_above + y as f32) * t + o;
        } else {
            let r0 = scale * 3.0 - 2.0;
            let r_1 = 1.0 - r0;
            kx = (r0 * dx_layer + r_1 * dx_below + x as f32) * t + o;
            ky = (r0 * dy_layer + r_1 * dy_below + y as f32) * t + o;
        }
    }
    if TAP {
        rec.relative_scale = scale;
    }
    scale *= pyr[layer].scale;
    Some((max, kx, ky, scale))
}

#[cfg_attr(not(feature = "stages"), allow(dead_code))]
/// The record of the keypoint's own 3×3 neighbourhood (feature `stages`).
fn own_neighbourhood(layer: usize, x: i32, y: i32, patch: Patch, max: f32) -> Neighbourhood {
    let here = Neighbourhood::centred(Some(layer), x, y, patch);
    Neighbourhood {
        max,
        dx: here.fit.1,
        dy: here.fit.2,
        ..here
    }
}

/// `getScoreMaxAbove`: `(max, ismax, dx, dy)`; with `TAP` the
/// scan box, the maximum's neighbourhood and its fit are written to `rec`.
fn score_max_above<const TAP: bool>(
    pyr: &mut [Layer],
    layer: usize,
    x_layer: i32,
    y_layer: i32,
    threshold: i32,
    rec: &mut Neighbourhood,
) -> (f32, bool, f32, f32) {
    let (x_1, x1, y_1, y1) = if layer.is_multiple_of(2) {
        (
            (4 * x_layer - 1 - 2) as f32 / 6.0,
            (4 * x_layer - 1 + 2) as f32 / 6.0,
            (4 * y_layer - 1 - 2) as f32 / 6.0,
            (4 * y_layer - 1 + 2) as f32 / 6.0,
        )
    } else {
        (
            (6 * x_layer - 1 - 3) as f32 / 8.0,
            (6 * x_layer - 1 + 3) as f32 / 8.0,
            (6 * y_layer - 1 - 3) as f32 / 8.0,
            (6 * y_layer - 1 + 3) as f32 / 8.0,
        )
    };
    let above = &mut pyr[layer + 1];
    let (max_x, max_y, maxval) = match scan_max(above, (x_1, x1, y_1, y1), threshold, false) {
        Some(m) => m,
        None => return (0.0, false, 0.0, 0.0),
    };
    let p = patch(above, max_x, max_y);
    let (refined, dx_1, dy_1) = subpixel_2d(&p);
    if TAP {
        *rec = Neighbourhood::read(
            Some(layer + 1),
            max_x,
            max_y,
            (x_1, x1, y_1, y1),
            p,
            (refined, dx_1, dy_1),
        );
    }
    let real_x = max_x as f32 + dx_1;
    let real_y = max_y as f32 + dy_1;
    let (dx, dy) = if layer.is_multiple_of(2) {
        (
            (real_x * 6.0 + 1.0) / 4.0 - x_layer as f32,
            (real_y * 6.0 + 1.0) / 4.0 - y_layer as f32,
        )
    } else {
        (
            (real_x * 8.0 + 1.0) / 6.0 - x_layer as f32,
            (real_y * 8.0 + 1.0) / 6.0 - y_layer as f32,
        )
    };
    finish_max(refined, maxval, dx, dy)
}

/// `getScoreMaxBelow`: `(max, ismax, dx, dy)`; with `TAP` the
/// scan box, the maximum's neighbourhood and its fit are written to `rec`.
fn score_max_below<const TAP: bool>(
    pyr: &mut [Layer],
    layer: usize,
    x_layer: i32,
    y_layer: i32,
    threshold: i32,
    rec: &mut Neighbourhood,
) -> (f32, bool, f32, f32) {
    let (x_1, x1, y_1, y1) = if layer.is_multiple_of(2) {
        (
            (8 * x_layer + 1 - 4) as f32 / 6.0,
            (8 * x_layer + 1 + 4) as f32 / 6.0,
            (8 * y_layer + 1 - 4) as f32 / 6.0,
            (8 * y_layer + 1 + 4) as f32 / 6.0,
        )
    } else {
        (
            (6 * x_layer + 1 - 3) as f32 / 4.0,
            (6 * x_layer + 1 + 3) as f32 / 4.0,
            (6 * y_layer + 1 - 3) as f32 / 4.0,
            (6 * y_layer + 1 + 3) as f32 / 4.0,
        )
    };
    let below = &mut pyr[layer - 1];
    let (max_x, max_y, maxval) = match scan_max(below, (x_1, x1, y_1, y1), threshold, true) {
        Some(m) => m,
        None => return (0.0, false, 0.0, 0.0),
    };
    let p = patch(below, max_x, max_y);
    let (refined, dx_1, dy_1) = subpixel_2d(&p);
    if TAP {
        *rec = Neighbourhood::read(
            Some(layer - 1),
            max_x,
            max_y,
            (x_1, x1, y_1, y1),
            p,
            (refined, dx_1, dy_1),
        );
    }
    let real_x = (max_x as f32 + dx_1) as f64;
    let real_y = (max_y as f32 + dy_1) as f64;
    let (dx, dy) = if layer.is_multiple_of(2) {
        (
            ((real_x * 6.0 + 1.0) / 8.0) as f32 - x_layer as f32,
            ((real_y * 6.0 + 1.0) / 8.0) as f32 - y_layer as f32,
        )
    } else {
        (
            ((real_x * 4.0 - 1.0) / 6.0) as f32 - x_layer as f32,
            ((real_y * 4.0 - 1.0) / 6.0) as f32 - y_layer as f32,
        )
    };
    finish_max(refined, maxval, dx, dy)
}

/// The common tail of `getScoreMax*`: saturate the offset to one pixel and
/// return the refined maximum only when it was not saturated.
fn finish_max(refined: f32, maxval: f32, mut dx: f32, mut dy: f32) -> (f32, bool, f32, f32) {
    let mut returnrefined = true;
    if dx > 1.0 {
        dx = 1.0;
        returnrefined = false;
    }
    if dx < -1.0 {
        dx = -1.0;
        returnrefined = false;
    }
    if dy > 1.0 {
        dy = 1.0;
        returnrefined = false;
    }
    if dy < -1.0 {
        dy = -1.0;
        returnrefined = false;
    }
    let max = if returnrefined {
        refined.max(maxval)
    } else {
        maxval
    };
    (max, true, dx, dy)
}

/// The scan of `getScoreMaxAbove`/`Below` over the box `(x_1, x1, y_1, y1)`
/// of the neighbour layer: `(max_x, max_y, max)`, or `None` as soon as a
/// sample of the first rows exceeds `threshold` (the bottom row is not
/// checked, as in OpenCV). `below` adds the smoothed tie-break on interior
/// samples of `getScoreMaxBelow`.
fn scan_max(
    l: &mut Layer,
    (x_1, x1, y_1, y1): (f32, f32, f32, f32),
    threshold: i32,
    below: bool,
) -> Option<(i32, i32, f32)> {
    let thr = threshold as f32;
    let mut max_x = x_1 as i32 + 1;
    let mut max_y = y_1 as i32 + 1;
    let mut max = l.score_f(x_1, y_1, 1) as f32;
    if max > thr {
        return None;
    }
    for x in x_1 as i32 + 1..=x1 as i32 {
        let t = l.score_f(x as f32, y_1, 1) as f32;
        if t > thr {
            return None;
        }
        if t > max {
            max = t;
            max_x = x;
        }
    }
    let t = l.score_f(x1, y_1, 1) as f32;
    if t > thr {
        return None;
    }
    if t > max {
        max = t;
        max_x = x1 as i32;
    }
    for y in y_1 as i32 + 1..=y1 as i32 {
        let t = l.score_f(x_1, y as f32, 1) as f32;
        if t > thr {
            return None;
        }
        if t > max {
            max = t;
            max_x = (x_1 + 1.0) as i32;
            max_y = y;
        }
        for x in x_1 as i32 + 1..=x1 as i32 {
            let t = l.score(x, y, 1) as f32;
            if t > thr {
                return None;
            }
            if below && t == max {
                let t1 = ring_weight(l, x, y);
                let t2 = ring_weight(l, max_x, max_y);
                if t1 > t2 {
                    max_x = x;
                    max_y = y;
                }
            }
            if t > max {
                max = t;
                max_x = x;
                max_y = y;
            }
        }
        let t = l.score_f(x1, y as f32, 1) as f32;
        if t > thr {
            return None;
        }
        if t > max {
            max = t;
            max_x = x1 as i32;
            max_y = y;
        }
    }
    let t = l.score_f(x_1, y1, 1) as f32;
    if t > max {
        max = t;
        max_x = (x_1 + 1.0) as i32;
        max_y = y1 as i32;
    }
    for x in x_1 as i32 + 1..=x1 as i32 {
        let t = l.score_f(x as f32, y1, 1) as f32;
        if t > max {
            max = t;
            max_x = x;
            max_y = y1 as i32;
        }
    }
    let t = l.score_f(x1, y1, 1) as f32;
    if t > max {
        max = t;
        max_x = x1 as i32;
        max_y = y1 as i32;
    }
    Some((max_x, max_y, max))
}

/// The tie-break weight of `getScoreMaxBelow`: twice the 4 direct
/// neighbours plus the 4 diagonal ones.
fn ring_weight(l: &mut Layer, x: i32, y: i32) -> i32 {
    2 * (l.score(x - 1, y, 1) + l.score(x + 1, y, 1) + l.score(x, y + 1, 1) + l.score(x, y - 1, 1))
        + (l.score(x + 1, y + 1, 1)
            + l.score(x - 1, y + 1, 1)
            + l.score(x + 1, y - 1, 1)
            + l.score(x - 1, y - 1, 1))
}

/// `subpixel2D`: `(max, δx, δy)` of the quadratic fit to a 3×3 patch.
pub(crate) fn subpixel_2d(p: &Patch) -> (f32, f32, f32) {
    let [[s_0_0, s_0_1, s_0_2], [s_1_0, s_1_1, s_1_2], [s_2_0, s_2_1, s_2_2]] = *p;
    let tmp1 = s_0_0 + s_0_2 - 2 * s_1_1 + s_2_0 + s_2_2;
    let coeff1 = 3 * (tmp1 + s_0_1 - ((s_1_0 + s_1_2) << 1) + s_2_1);
    let coeff2 = 3 * (tmp1 - ((s_0_1 + s_2_1) << 1) + s_1_0 + s_1_2);
    let tmp2 = s_0_2 - s_2_0;
    let tmp3 = s_0_0 + tmp2 - s_2_2;
    let tmp4 = tmp3 - 2 * tmp2;
    let coeff3 = -3 * (tmp3 + s_0_1 - s_2_1);
    let coeff4 = -3 * (tmp4 + s_1_0 - s_1_2);
    let coeff5 = (s_0_0 - s_0_2 - s_2_0 + s_2_2) << 2;
    let coeff6 =
        -(s_0_0 + s_0_2 - ((s_1_0 + s_0_1 + s_1_2 + s_2_1) << 1) - 5 * s_1_1 + s_2_0 + s_2_2) << 1;
    let h_det = 4 * coeff1 * coeff2 - coeff5 * coeff5;
    if h_det == 0 {
        return (coeff6 as f32 / 18.0, 0.0, 0.0);
    }
    let quad = |dx: f32, dy: f32| {
        (coeff1 as f32 * dx * dx
            + coeff2 as f32 * dy * dy
            + coeff3 as f32 * dx
            + coeff4 as f32 * dy
            + coeff5 as f32 * dx * dy
            + coeff6 as f32)
            / 18.0
    };
    if !(h_det > 0 && coeff1 < 0) {
        // No maximum inside: the best of the four corners.
        let mut tmp_max = coeff3 + coeff4 + coeff5;
        let (mut dx, mut dy) = (1.0, 1.0);
        let tmp = -coeff3 + coeff4 - coeff5;
        if tmp > tmp_max {
            tmp_max = tmp;
            (dx, dy) = (-1.0, 1.0);
        }
        let tmp = coeff3 - coeff4 - coeff5;
        if tmp > tmp_max {
            tmp_max = tmp;
            (dx, dy) = (1.0, -1.0);
        }
        let tmp = -coeff3 - coeff4 + coeff5;
        if tmp > tmp_max {
            tmp_max = tmp;
            (dx, dy) = (-1.0, -1.0);
        }
        return ((tmp_max + coeff1 + coeff2 + coeff6) as f32 / 18.0, dx, dy);
    }
    let dx = (2 * coeff2 * coeff3 - coeff4 * coeff5) as f32 / (-h_det) as f32;
    let dy = (2 * coeff1 * coeff4 - coeff3 * coeff5) as f32 / (-h_det) as f32;
    let (tx, tx_) = (dx > 1.0, dx < -1.0);
    let (ty, ty_) = (dy > 1.0, dy < -1.0);
    if tx || tx_ || ty || ty_ {
        // The maximum lies outside: the better of the two border candidates.
        let (mut dx1, mut dx2, mut dy1, mut dy2) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
        if tx {
            dx1 = 1.0;
            dy1 = (-(coeff4 + coeff5) as f32 / (2 * coeff2) as f32).clamp(-1.0, 1.0);
        } else if tx_ {
            dx1 = -1.0;
            dy1 = (-(coeff4 - coeff5) as f32 / (2 * coeff2) as f32).clamp(-1.0, 1.0);
        }
        if ty {
            dy2 = 1.0;
            dx2 = (-(coeff3 + coeff5) as f32 / (2 * coeff1) as f32).clamp(-1.0, 1.0);
        } else if ty_ {
            dy2 = -1.0;
            dx2 = (-(coeff3 - coeff5) as f32 / (2 * coeff1) as f32).clamp(-1.0, 1.0);
        }
        let max1 = quad(dx1, dy1);
        let max2 = quad(dx2, dy2);
        return if max1 > max2 {
            (max1, dx1, dy1)
        } else {
            (max2, dx2, dy2)
        };
    }
    (quad(dx, dy), dx, dy)
}

/// The parabola of `refine1D*`, in integers ×1024: `(scale, max)`.
///
/// `rows` are the three coefficient rows `(a, b, c)` of the fit (OpenCV's
/// `three_a`, … up to the common factor `denominator`), `bounds` the scales
/// of the three samples.
fn refine_parabola(
    s: [f32; 3],
    rows: [[i32; 3]; 3],
    bounds: [f32; 3],
    denominator: f32,
) -> (f32, f32) {
    let i: [i32; 3] = s.map(|v| (1024.0 * v as f64 + 0.5) as i32);
    let dot = |r: [i32; 3]| r[0] * i[0] + r[1] * i[1] + r[2] * i[2];
    let a = dot(rows[0]);
    let [s_05, s0, s05] = s;
    if a >= 0 {
        if s0 >= s_05 && s0 >= s05 {
            return (1.0, s0);
        }
        if s_05 >= s0 && s_05 >= s05 {
            return (bounds[0], s_05);
        }
        if s05 >= s0 && s05 >= s_05 {
            return (bounds[2], s05);
        }
    }
    let b = dot(rows[1]);
    let mut ret = -(b as f32) / (2 * a) as f32;
    if ret < bounds[0] {
        ret = bounds[0];
    } else if ret > bounds[2] {
        ret = bounds[2];
    }
    let c = dot(rows[2]);
    let max = (c as f32 + a as f32 * ret * ret + b as f32 * ret) / denominator;
    (ret, max)
}

/// The relative scales of the three samples of `refine1D` (octaves).
const OCTAVE_SCALES: [f32; 3] = [0.75, 1.0, 1.5];
/// ... of `refine1D_1` (intra-octaves).
const INTRA_OCTAVE_SCALES: [f32; 3] = [2.0 / 3.0, 1.0, 4.0 / 3.0];
/// ... the interval `refine1D_2` (octave 0, against the virtual layer
/// below) clamps to; its coefficients place the samples at 0.5, 1, 1.5.
const OCTAVE0_SCALES: [f32; 3] = [0.7, 1.0, 1.5];

/// The relative scales at which the parabola of `refine1D*` around
/// `layer` places its three samples (its coefficient rows are the exact
/// fit through them). Around octave 0 they are 0.5, 1, 1.5: `refine1D_2`'s
/// rows are those of equally spaced samples, while its maximum is clamped
/// to `[0.7, 1.5]` ([`OCTAVE0_SCALES`]).
#[cfg_attr(not(feature = "stages"), allow(dead_code))]
pub(crate) fn parabola_abscissae(layer: usize) -> [f32; 3] {
    match layer {
        0 => [0.5, 1.0, 1.5],
        l if l.is_multiple_of(2) => OCTAVE_SCALES,
        _ => INTRA_OCTAVE_SCALES,
    }
}

/// `refine1D`: around an octave, samples at scales 0.75, 1, 1.5.
fn refine_1d(s_05: f32, s0: f32, s05: f32) -> (f32, f32) {
    refine_parabola(
        [s_05, s0, s05],
        [[16, -24, 8], [-40, 54, -14], [24, -27, 6]],
        OCTAVE_SCALES,
        3072.0,
    )
}

/// `refine1D_1`: around an intra-octave, samples at scales 2/3, 1, 4/3.
fn refine_1d_1(s_05: f32, s0: f32, s05: f32) -> (f32, f32) {
    refine_parabola(
        [s_05, s0, s05],
        [[9, -18, 9], [-21, 36, -15], [12, -16, 6]],
        INTRA_OCTAVE_SCALES,
        2048.0,
    )
}

/// `refine1D_2`: around octave 0, samples at scales 0.5, 1, 1.5 (by its
/// coefficients), the maximum clamped to [0.7, 1.5].
fn refine_1d_2(s_05: f32, s0: f32, s05: f32) -> (f32, f32) {
    refine_parabola(
        [s_05, s0, s05],
        [[2, -4, 2], [-5, 8, -3], [3, -3, 1]],
        OCTAVE0_SCALES,
        1024.0,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The 3×3 samples of `f(x, y) = (c₁x² + c₂y² + c₃x + c₄y + c₅xy + c₆)/18`
    /// at `x, y ∈ {−1, 0, 1}`, scaled so that they are integers.
    fn samples(c: [i32; 6]) -> Patch {
        let mut p = [[0; 3]; 3];
        for (a, col) in p.iter_mut().enumerate() {
            for (b, v) in col.iter_mut().enumerate() {
                let (x, y) = (a as i32 - 1, b as i32 - 1);
                *v = c[0] * x * x + c[1] * y * y + c[2] * x + c[3] * y + c[4] * x * y + c[5];
            }
        }
        p
    }

    #[test]
    fn subpixel_fit_recovers_an_interior_maximum() {
        // f = −4x² − 4y² + 2x + 1y + 100 peaks at (0.25, 0.125) with 100.3125.
        let (max, dx, dy) = subpixel_2d(&samples([-4, -4, 2, 1, 0, 100]));
        assert!(
            (dx - 0.25).abs() < 1e-6 && (dy - 0.125).abs() < 1e-6,
            "{dx} {dy}"
        );
        // The fit's scale is 18·f (the coefficients are 18× the samples').
        assert!((max - 100.3125).abs() < 1e-4, "{max}");
    }

    #[test]
    fn subpixel_fit_without_a_maximum_takes_the_best_corner() {
        // A saddle: the best of the four corners is (1, 1).
        let (_, dx, dy) = subpixel_2d(&samples([4, -4, 1, 1, 8, 50]));
        assert_eq!((dx, dy), (1.0, 1.0));
    }

    #[test]
    fn scale_parabola_finds_the_vertex_and_clamps() {
        // Samples of a parabola in s peaking at s = 1.2 on the octave grid
        // (0.75, 1, 1.5): g(s) = 50 − 40(s − 1.2)².
        let g = |s: f32| 50.0 - 40.0 * (s - 1.2) * (s - 1.2);
        let (s, max) = refine_1d(g(0.75), g(1.0), g(1.5));
        assert!((s - 1.2).abs() < 2e-3, "{s}");
        assert!((max - 50.0).abs() < 0.05, "{max}");
        // Monotone increasing: clamped at the upper end, at the sample.
        let (s, _) = refine_1d(10.0, 20.0, 30.0);
        assert_eq!(s, 1.5);
        // Flat or convex: the largest sample's scale.
        assert_eq!(refine_1d_1(9.0, 9.0, 9.0), (1.0, 9.0));
        assert_eq!(refine_1d_1(9.0, 1.0, 5.0), (2.0 / 3.0, 9.0));
        assert_eq!(refine_1d_2(9.0, 1.0, 5.0), (0.7, 9.0));
    }
}
