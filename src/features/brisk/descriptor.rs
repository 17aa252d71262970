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
//!    (double `atan2`, rounded to float). Integer sums, so the AVX2 build
//!    adds 8 pairs at a time (gathered intensities) to the same values.
//! 3. **Rotation index** `θ = int(1024·angle/360 + 0.5)`, wrapped into
//!    `0..1024`; the angle is then moved into `[0, 360)`.
//! 4. **Descriptor**: the 60 intensities of the pattern rotated by `θ`; bit
//!    `k` is `I_i > I_j` for short pair `k`, bit `k mod 8` of byte `k / 8`
//!    (OpenCV writes 32-bit words, little-endian).

use super::intensity::Sampler;
use super::pattern::{LongPair, Pattern, N_ROT, SCALES, SCALE_RANGE};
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

/// Lanes of the gradient sum: 8 long pairs per vector.
const LANES: usize = 8;

/// The long pairs in separate arrays (point indices, weights), padded to a
/// multiple of [`LANES`] with pairs `(0, 0)` of zero weight, which add 0.
struct LongLanes {
    i: Vec<i32>,
    j: Vec<i32>,
    wdx: Vec<i32>,
    wdy: Vec<i32>,
}

impl LongLanes {
    fn new(pairs: &[LongPair]) -> LongLanes {
        let n = pairs.len().next_multiple_of(LANES);
        let pad = |v: Vec<i32>| {
            let mut v = v;
            v.resize(n, 0);
            v
        };
        // Indices below 64 (60 pattern points), so that the lookups of
        // `values: [i32; 64]` are in bounds in every build.
        let index = |k: usize| (k & 63) as i32;
        LongLanes {
            i: pad(pairs.iter().map(|p| index(p.i)).collect()),
            j: pad(pairs.iter().map(|p| index(p.j)).collect()),
            wdx: pad(pairs.iter().map(|p| p.weighted_dx).collect()),
            wdy: pad(pairs.iter().map(|p| p.weighted_dy).collect()),
        }
    }

    /// `Σ trunc((I_i − I_j)·w/1024)` for both weights, over the long pairs:
    /// integer sums, so the same values in any order and any build (none
    /// overflows: `|I| ≤ 255·1024`, `|w| ≤ 2048/dMin`, 870 pairs).
    fn gradient(&self, values: &[i32; 64]) -> (i32, i32) {
        #[cfg(target_arch = "x86_64")]
        if crate::image::simd::avx2() {
            // SAFETY: `avx2()` checked that the CPU supports AVX2.
            return unsafe { self.gradient_avx2(values) };
        }
        self.gradient_portable(values)
    }

    fn gradient_portable(&self, values: &[i32; 64]) -> (i32, i32) {
        let (mut d0, mut d1) = (0i32, 0i32);
        for (((&i, &j), &wdx), &wdy) in self.i.iter().zip(&self.j).zip(&self.wdx).zip(&self.wdy) {
            let delta = values[i as usize & 63] - values[j as usize & 63];
            d0 += delta * wdx / 1024;
            d1 += delta * wdy / 1024;
        }
        (d0, d1)
    }

    /// [`Self::gradient_portable`] 8 pairs at a time: gathered values, and
    /// the division toward zero as `(x + (x < 0 ? 1023 : 0)) >> 10`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn gradient_avx2(&self, values: &[i32; 64]) -> (i32, i32) {
        use std::arch::x86_64::*;
        let load = |v: &[i32], k: usize| {
            let lane: &[i32; LANES] = v[k..k + LANES].try_into().expect("8 lanes");
            // SAFETY: `lane` is 8 readable i32 (an unaligned load).
            unsafe { _mm256_loadu_si256(lane.as_ptr().cast()) }
        };
        let div1024 = |x: __m256i| {
            let bias = _mm256_srli_epi32::<22>(_mm256_srai_epi32::<31>(x));
            _mm256_srai_epi32::<10>(_mm256_add_epi32(x, bias))
        };
        let (mut a0, mut a1) = (_mm256_setzero_si256(), _mm256_setzero_si256());
        for k in (0..self.i.len()).step_by(LANES) {
            // SAFETY: every index is below 64 (`LongLanes::new`), inside `values`.
            let (vi, vj) = unsafe {
                (
                    _mm256_i32gather_epi32::<4>(values.as_ptr(), load(&self.i, k)),
                    _mm256_i32gather_epi32::<4>(values.as_ptr(), load(&self.j, k)),
                )
            };
            let delta = _mm256_sub_epi32(vi, vj);
            a0 = _mm256_add_epi32(a0, div1024(_mm256_mullo_epi32(delta, load(&self.wdx, k))));
            a1 = _mm256_add_epi32(a1, div1024(_mm256_mullo_epi32(delta, load(&self.wdy, k))));
        }
        let sum = |a: __m256i| {
            let mut l = [0i32; LANES];
            // SAFETY: `l` holds 8 writable i32 (an unaligned store).
            unsafe { _mm256_storeu_si256(l.as_mut_ptr().cast(), a) };
            l.iter().sum::<i32>()
        };
        (sum(a0), sum(a1))
    }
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
    let lanes = LongLanes::new(&pattern.long_pairs);
    for (kp, &scale) in keypoints.iter_mut().zip(scales) {
        let (x, y) = (kp.x, kp.y);
        for (i, v) in values[..n].iter_mut().enumerate() {
            *v = sampler.intensity(x, y, pattern.point(scale, 0, i));
        }
        let (d0, d1) = lanes.gradient(&values);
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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The AVX2 gradient against the portable one (the pattern's long
        /// pairs, intensities over the whole range `0..=255·1024` and
        /// beyond, so that both signs of every product are truncated).
        #[test]
        fn gradient_builds_agree(scale in 0.5f32..2.0,
                                 vals in proptest::collection::vec(-300_000i32..300_000, 64)) {
            let lanes = LongLanes::new(&Pattern::new(scale).long_pairs);
            let values: [i32; 64] = vals.try_into().unwrap();
            let want = lanes.gradient_portable(&values);
            let mut naive = (0i32, 0i32);
            for p in &Pattern::new(scale).long_pairs {
                let delta = values[p.i] - values[p.j];
                naive.0 += delta * p.weighted_dx / 1024;
                naive.1 += delta * p.weighted_dy / 1024;
            }
            prop_assert_eq!(want, naive);
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: AVX2 was detected just above.
                prop_assert_eq!(unsafe { lanes.gradient_avx2(&values) }, want);
            }
        }
    }
}
