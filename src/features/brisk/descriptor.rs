//! Orientation and descriptor (`BRISK_Impl::computeDescriptorsAndOrOrientation`,
//! `brisk.cpp:747–915`).
//!
//! # Steps, per keypoint
//! 1. **Pattern scale**: `s = max(int(64/log₂30 · log₂(size/7.2) + 0.5), 0)`,
//!    at most 63 (in float, with `logf`, as OpenCV). A keypoint closer to the
//!    image edge than the pattern's extent at that scale (`sizeList_[s]`) is
//!    dropped, keeping the others in order.
//! 2. **Orientation**: the 60 smoothed intensities of the unrotated pattern;
//!    over the 870 long pairs, `g += trunc((I_i − I_j)·w/1024)` with the
//!    pair's weights `w = d/‖d‖²·2048`; `angle = atan2(g_y, g_x)` in degrees
//!    (double `atan2`, rounded to float).
//! 3. **Rotation index** `θ = int(1024·angle/360 + 0.5)`, wrapped into
//!    `0..1024`; the angle is then moved into `[0, 360)`.
//! 4. **Descriptor**: the 60 intensities of the pattern rotated by `θ`; bit
//!    `k` is `I_i > I_j` for short pair `k`, bit `k mod 8` of byte `k / 8`
//!    (OpenCV writes 32-bit words, little-endian).

use super::intensity::Sampler;
use super::pattern::{Pattern, N_ROT, SCALES, SCALE_RANGE};
use crate::features::KeyPoint;

/// `BRISK_Impl::basicSize_`.
const BASIC_SIZE: f32 = 12.0;
/// `static const float log2 = 0.693147180559945f` (the float nearest ln 2).
const LOG2: f32 = std::f32::consts::LN_2;

/// The pattern scale index of each keypoint, and whether it is far enough
/// from the edge of a `cols × rows` image; drops the others, in order.
pub(crate) fn drop_border_keypoints(
    pattern: &Pattern,
    keypoints: &mut Vec<KeyPoint>,
    cols: usize,
    rows: usize,
) -> Vec<usize> {
    let lb_scalerange = libm::logf(SCALE_RANGE) / LOG2;
    let basic_size06 = BASIC_SIZE * 0.6;
    let mut scales = Vec::with_capacity(keypoints.len());
    keypoints.retain(|kp| {
        let s = (SCALES as f32 / lb_scalerange * (libm::logf(kp.size / basic_size06) / LOG2))
            as f64
            + 0.5;
        let scale = (s as i32).max(0).min(SCALES as i32 - 1) as usize;
        let border = pattern.size_list(scale) as i32;
        let (bx, by) = (cols as i32 - border, rows as i32 - border);
        let outside =
            kp.x < border as f32 || kp.x >= bx as f32 || kp.y < border as f32 || kp.y >= by as f32;
        if !outside {
            scales.push(scale);
        }
        !outside
    });
    scales
}

/// The pattern rotation of an angle in degrees: `int(1024·angle/360 + 0.5)`
/// wrapped into `0..1024` (0 for OpenCV's "no angle", −1).
pub(crate) fn rotation_index(angle: f32) -> usize {
    if angle == -1.0 {
        return 0;
    }
    let mut t = (N_ROT as f64 * (angle as f64 / 360.0) + 0.5) as i32;
    if t < 0 {
        t += N_ROT as i32;
    }
    if t >= N_ROT as i32 {
        t -= N_ROT as i32;
    }
    t as usize
}

/// Orients the keypoints and, when `with_descriptors`, computes their
/// descriptors (`pattern.bytes()` each, row-major; empty otherwise).
pub(crate) fn describe(
    pattern: &Pattern,
    sampler: &Sampler<'_>,
    keypoints: &mut [KeyPoint],
    scales: &[usize],
    with_descriptors: bool,
) -> Vec<u8> {
    let bytes = pattern.bytes();
    let n = pattern.points();
    let rows = if with_descriptors { keypoints.len() } else { 0 };
    let mut out = vec![0u8; rows * bytes];
    let mut rows = out.chunks_exact_mut(bytes.max(1));
    // Indices are below 64 (the pattern has 60 points), so the masked
    // lookups need no bounds checks.
    let mut values = [0i32; 64];
    assert!(n <= values.len(), "BRISK patterns have at most 64 points");
    for (kp, &scale) in keypoints.iter_mut().zip(scales) {
        let (x, y) = (kp.x, kp.y);
        for (i, v) in values[..n].iter_mut().enumerate() {
            *v = sampler.intensity(x, y, pattern.point(scale, 0, i));
        }
        let (mut d0, mut d1) = (0i32, 0i32);
        for p in &pattern.long_pairs {
            let delta = values[p.i & 63] - values[p.j & 63];
            d0 += delta * p.weighted_dx / 1024;
            d1 += delta * p.weighted_dy / 1024;
        }
        kp.angle =
            (libm::atan2(d1 as f32 as f64, d0 as f32 as f64) / std::f64::consts::PI * 180.0) as f32;
        let Some(desc) = rows.next() else {
            // Orientation only (`detect`): OpenCV moves the angle into [0, 360) here.
            if kp.angle < 0.0 {
                kp.angle += 360.0;
            }
            continue;
        };
        let theta = rotation_index(kp.angle);
        if kp.angle < 0.0 {
            kp.angle += 360.0;
        }
        for (i, v) in values[..n].iter_mut().enumerate() {
            *v = sampler.intensity(x, y, pattern.point(scale, theta, i));
        }
        // Eight comparisons to a byte, without branches (the outcomes are
        // unpredictable).
        for (byte, pairs) in desc.iter_mut().zip(pattern.short_pairs.chunks(8)) {
            let mut b = 0u8;
            for (bit, p) in pairs.iter().enumerate() {
                b |= u8::from(values[p.i & 63] > values[p.j & 63]) << bit;
            }
            *byte = b;
        }
    }
    out
}
