//! SIFT step 5: dominant orientations from a gradient histogram.
//!
//! # Algorithm (`calcOrientationHist` and its caller, `sift.simd.hpp`; Lowe 2004 §5)
//! Around the refined sample `(c, r)` of the Gaussian image of its layer,
//! with `σ_o = 1.5·scl` and radius `cvRound(4.5·scl)`, `scl` the keypoint's
//! scale in octave pixels (`size/2/2ᵒ`):
//! 1. for every pixel of the square window not on the image's outer ring:
//!    `dx = I(x+1) − I(x−1)`, `dy = I(y−1) − I(y+1)` (y up), weight
//!    `w = exp32f((i² + j²)·(−1/(2σ_o²)))`, angle `fastAtan2(dy, dx)` in
//!    degrees and magnitude `sqrt(dx² + dy²)`;
//! 2. bin `cvRound(36/360·angle)` (wrapped into 0..35) receives `w·mag`, in
//!    raster order;
//! 3. circular smoothing `h = (t₋₂ + t₂)/16 + ((t₋₁ + t₁)·4/16 + t₀·6/16)`,
//!    grouped as OpenCV's 4-lane vector loop groups it (it covers all 36 bins);
//! 4. every bin that is a strict local maximum and ≥ 0.8·max gives a
//!    keypoint: the peak is refined by the parabola through its neighbours,
//!    `b = j + ½(h₋ − h₊)/(h₋ − 2h₀ + h₊)`, wrapped into [0, 36), and
//!    `angle = 360 − 10·b`, with 360 replaced by 0.
//!
//! # Conventions
//! Angles are in degrees, [0, 360), measured counter-clockwise from the x
//! axis with y pointing up (OpenCV's `KeyPoint::angle` for SIFT).

use crate::image::fastmath_hal::{cv_round_small, exp32f_slice, fast_atan2_slice, magnitude32f};
use crate::image::float::FloatImage;

/// `SIFT_ORI_HIST_BINS`.
pub(crate) const SIFT_ORI_HIST_BINS: usize = 36;
/// `SIFT_ORI_SIG_FCTR`: window σ in units of the keypoint scale.
pub(crate) const SIFT_ORI_SIG_FCTR: f32 = 1.5;
/// `SIFT_ORI_RADIUS = 3·SIFT_ORI_SIG_FCTR`: window radius in units of scale.
pub(crate) const SIFT_ORI_RADIUS: f32 = 4.5;
/// `SIFT_ORI_PEAK_RATIO`: secondary peaks at least this fraction of the maximum.
const SIFT_ORI_PEAK_RATIO: f32 = 0.8;

/// Reusable sample buffers (one per worker thread).
#[derive(Default)]
pub(crate) struct OriScratch {
    x: Vec<f32>,
    y: Vec<f32>,
    w: Vec<f32>,
    ori: Vec<f32>,
    mag: Vec<f32>,
    /// Each sample's index into the wrapped histogram `t` (its bin + 2).
    bin: Vec<u32>,
}

/// `calcOrientationHist(img, (c, r), radius, σ, hist, 36)`: the smoothed
/// histogram and its maximum, on the widest vector unit available (all
/// variants give the same bits: no FMA).
pub(crate) fn orientation_histogram(
    img: &FloatImage,
    c: usize,
    r: usize,
    radius: i32,
    sigma: f32,
    s: &mut OriScratch,
) -> ([f32; SIFT_ORI_HIST_BINS], f32) {
    #[cfg(target_arch = "x86_64")]
    if crate::image::simd::avx512() {
        // SAFETY: `avx512()` checked that the CPU supports AVX-512F.
        return unsafe { orientation_histogram_avx512(img, c, r, radius, sigma, s) };
    }
    #[cfg(target_arch = "x86_64")]
    if crate::image::simd::avx2() {
        // SAFETY: `avx2()` checked that the CPU supports AVX2.
        return unsafe { orientation_histogram_avx2(img, c, r, radius, sigma, s) };
    }
    orientation_histogram_body(img, c, r, radius, sigma, s)
}

/// [`orientation_histogram_body`] compiled for AVX2 (no FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn orientation_histogram_avx2(
    img: &FloatImage,
    c: usize,
    r: usize,
    radius: i32,
    sigma: f32,
    s: &mut OriScratch,
) -> ([f32; SIFT_ORI_HIST_BINS], f32) {
    orientation_histogram_body(img, c, r, radius, sigma, s)
}

/// [`orientation_histogram_body`] compiled for AVX-512 (no FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn orientation_histogram_avx512(
    img: &FloatImage,
    c: usize,
    r: usize,
    radius: i32,
    sigma: f32,
    s: &mut OriScratch,
) -> ([f32; SIFT_ORI_HIST_BINS], f32) {
    orientation_histogram_body(img, c, r, radius, sigma, s)
}

/// The histogram computation itself (see the module docs).
#[inline(always)]
fn orientation_histogram_body(
    img: &FloatImage,
    c: usize,
    r: usize,
    radius: i32,
    sigma: f32,
    s: &mut OriScratch,
) -> ([f32; SIFT_ORI_HIST_BINS], f32) {
    const N: usize = SIFT_ORI_HIST_BINS;
    let expf_scale = -1.0 / (2.0 * sigma * sigma);
    s.x.clear();
    s.y.clear();
    s.w.clear();
    let (rows, cols) = (img.height() as i64, img.width() as i64);
    for i in -radius..=radius {
        let y = r as i64 + i as i64;
        if y <= 0 || y >= rows - 1 {
            continue;
        }
        let (up, row, down) = (
            img.row(y as usize - 1),
            img.row(y as usize),
            img.row(y as usize + 1),
        );
        // Columns j with x = c + j inside (0, cols − 1), as one run, so
        // that the three pushes vectorise.
        let jlo = i64::from(-radius).max(1 - c as i64) as i32;
        let jhi = i64::from(radius).min(cols - 2 - c as i64) as i32;
        if jlo > jhi {
            continue;
        }
        let (x0, n) = (
            (c as i64 + i64::from(jlo)) as usize,
            (jhi - jlo + 1) as usize,
        );
        let (right, left) = (&row[x0 + 1..x0 + 1 + n], &row[x0 - 1..x0 - 1 + n]);
        s.x.extend(right.iter().zip(left).map(|(a, b)| a - b));
        s.y.extend(
            up[x0..x0 + n]
                .iter()
                .zip(&down[x0..x0 + n])
                .map(|(a, b)| a - b),
        );
        let ii = i * i;
        s.w.extend((jlo..jhi + 1).map(|j| (ii + j * j) as f32 * expf_scale));
    }
    let len = s.x.len();
    s.ori.resize(len, 0.0);
    s.mag.resize(len, 0.0);
    exp32f_slice(&mut s.w);
    fast_atan2_slice(&s.y, &s.x, &mut s.ori);
    magnitude32f(&s.x, &s.y, &mut s.mag);

    // temphist with two wrap-around bins on each side.
    let mut t = [0.0f32; N + 4];
    let bins_per_degree = N as f32 / 360.0;
    // Bins and weighted magnitudes first, in a branch-free loop over all
    // samples (which vectorises), then the additions in sample order, which
    // fix the summation order: one load, add and store a sample instead of
    // the rounding, wrap and bounds check done lane by lane.
    s.bin.resize(len, 0);
    let (bins, wm) = (&mut s.bin[..len], &mut s.w[..len]);
    for ((b, w), (&o, &m)) in bins
        .iter_mut()
        .zip(wm.iter_mut())
        .zip(s.ori.iter().zip(&s.mag))
    {
        // angle ∈ [0, 360] so the bin is in [0, 36].
        let mut bin = cv_round_small(bins_per_degree * o);
        bin = if bin >= N as i32 { bin - N as i32 } else { bin };
        bin = if bin < 0 { bin + N as i32 } else { bin };
        *b = (bin + 2) as u32;
        *w *= m;
    }
    for (&b, &v) in bins.iter().zip(wm.iter()) {
        t[b as usize] += v;
    }
    t[1] = t[N + 1];
    t[0] = t[N];
    t[N + 2] = t[2];
    t[N + 3] = t[3];
    let mut hist = [0.0f32; N];
    for (i, h) in hist.iter_mut().enumerate() {
        let q = i + 2;
        *h = (t[q - 2] + t[q + 2]) * (1.0 / 16.0)
            + ((t[q - 1] + t[q + 1]) * (4.0 / 16.0) + t[q] * (6.0 / 16.0));
    }
    let maxval = hist[1..].iter().fold(hist[0], |m, &v| m.max(v));
    (hist, maxval)
}

/// The keypoint angles (degrees) of every accepted histogram peak, in bin order.
pub(crate) fn peak_angles(hist: &[f32; SIFT_ORI_HIST_BINS], maxval: f32) -> Vec<f32> {
    const N: usize = SIFT_ORI_HIST_BINS;
    let mag_thr = maxval * SIFT_ORI_PEAK_RATIO;
    let mut angles = Vec::new();
    for j in 0..N {
        let l = if j > 0 { j - 1 } else { N - 1 };
        let r2 = if j < N - 1 { j + 1 } else { 0 };
        if hist[j] > hist[l] && hist[j] > hist[r2] && hist[j] >= mag_thr {
            let mut bin =
                j as f32 + 0.5 * (hist[l] - hist[r2]) / (hist[l] - 2.0 * hist[j] + hist[r2]);
            bin = if bin < 0.0 {
                N as f32 + bin
            } else if bin >= N as f32 {
                bin - N as f32
            } else {
                bin
            };
            let mut angle = 360.0 - (360.0 / N as f32) * bin;
            if (angle - 360.0).abs() < f32::EPSILON {
                angle = 0.0;
            }
            angles.push(angle);
        }
    }
    angles
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `w × h` image of hashed values (quarter steps below 250), one
    /// per `seed`: the property tests' input.
    fn hashed_image(w: usize, h: usize, seed: u32) -> FloatImage {
        let data = (0..(w * h) as u32)
            .map(|i| ((i.wrapping_mul(2654435761) ^ seed) % 997) as f32 * 0.25)
            .collect();
        FloatImage::from_vec(w, h, data).unwrap()
    }

    #[cfg(target_arch = "x86_64")]
    proptest::proptest! {
        /// The AVX2 and AVX-512 builds (where the CPU has them) give the
        /// portable build's bits.
        #[test]
        fn wide_builds_equal_portable_build(
            seed in 0u32..1000, c in 10usize..30, r in 10usize..30, radius in 1i32..10,
            sigma in 0.8f32..6.0,
        ) {
            let img = hashed_image(41, 41, seed);
            let mut scratch = OriScratch::default();
            let portable = orientation_histogram_body(&img, c, r, radius, sigma, &mut scratch);
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: AVX2 is available (checked above).
                let wide = unsafe { orientation_histogram_avx2(&img, c, r, radius, sigma, &mut scratch) };
                proptest::prop_assert_eq!(portable.1.to_bits(), wide.1.to_bits());
                proptest::prop_assert!(portable.0.iter().zip(&wide.0).all(|(a, b)| a.to_bits() == b.to_bits()));
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: AVX-512F is available (checked above).
                let wide = unsafe { orientation_histogram_avx512(&img, c, r, radius, sigma, &mut scratch) };
                proptest::prop_assert_eq!(portable.1.to_bits(), wide.1.to_bits());
                proptest::prop_assert!(portable.0.iter().zip(&wide.0).all(|(a, b)| a.to_bits() == b.to_bits()));
            }
        }
    }

    /// `calcOrientationHist` as OpenCV's scalar code reads: one pixel at a
    /// time, its weight, angle and magnitude from the scalar functions, and
    /// its bin updated at once.
    fn naive(img: &FloatImage, c: usize, r: usize, radius: i32, sigma: f32) -> [f32; 36] {
        use crate::image::fastmath::fast_atan2;
        use crate::image::fastmath_hal::exp32f;
        let scale = -1.0 / (2.0 * sigma * sigma);
        let (w, h) = (img.width() as i64, img.height() as i64);
        let mut t = [0.0f32; 40];
        for i in -radius..=radius {
            for j in -radius..=radius {
                let (y, x) = (r as i64 + i64::from(i), c as i64 + i64::from(j));
                if y <= 0 || y >= h - 1 || x <= 0 || x >= w - 1 {
                    continue;
                }
                let at = |y: i64, x: i64| img.row(y as usize)[x as usize];
                let dx = at(y, x + 1) - at(y, x - 1);
                let dy = at(y - 1, x) - at(y + 1, x);
                let wt = exp32f((i * i + j * j) as f32 * scale);
                let mag = (dx * dx + dy * dy).sqrt();
                let mut bin = cv_round_small(36.0 / 360.0 * fast_atan2(dy, dx));
                bin = if bin >= 36 { bin - 36 } else { bin };
                bin = if bin < 0 { bin + 36 } else { bin };
                t[bin as usize + 2] += wt * mag;
            }
        }
        (t[1], t[0], t[38], t[39]) = (t[37], t[36], t[2], t[3]);
        std::array::from_fn(|i| {
            let q = i + 2;
            (t[q - 2] + t[q + 2]) * (1.0 / 16.0)
                + ((t[q - 1] + t[q + 1]) * (4.0 / 16.0) + t[q] * (6.0 / 16.0))
        })
    }

    proptest::proptest! {
        /// The histogram is the naive twin's, bit for bit, for windows
        /// inside the image and across each of its borders.
        #[test]
        fn histogram_equals_naive_twin(
            seed in 0u32..1000, c in 0usize..41, r in 0usize..41, radius in 0i32..16,
            sigma in 0.8f32..6.0,
        ) {
            let img = hashed_image(41, 37, seed);
            let (c, r) = (c.min(40), r.min(36));
            let mut scratch = OriScratch::default();
            let (hist, _) = orientation_histogram(&img, c, r, radius, sigma, &mut scratch);
            let want = naive(&img, c, r, radius, sigma);
            proptest::prop_assert_eq!(hist.map(f32::to_bits), want.map(f32::to_bits));
        }
    }

    /// A ramp rising towards +x and −y (up) has its gradient at 45°.
    #[test]
    fn ramp_gives_one_peak_at_its_gradient_angle() {
        let data = (0..41 * 41)
            .map(|i| ((i % 41) as f32 - (i / 41) as f32) * 2.0 + 200.0)
            .collect();
        let img = FloatImage::from_vec(41, 41, data).unwrap();
        let mut s = OriScratch::default();
        let (hist, maxval) = orientation_histogram(&img, 20, 20, 9, 3.0, &mut s);
        let angles = peak_angles(&hist, maxval);
        assert_eq!(angles.len(), 1);
        // Gradient direction 45° (dx = dy = 4 with y up) falls in bin
        // cvRound(4.5) = 4; the symmetric peak refines to 4.0: 360 − 40.
        assert!((angles[0] - 320.0).abs() < 1e-3, "{angles:?}");
    }

    #[test]
    fn flat_image_has_no_peak() {
        let img = FloatImage::filled(21, 21, 7.0);
        let mut s = OriScratch::default();
        let (hist, maxval) = orientation_histogram(&img, 10, 10, 6, 2.0, &mut s);
        assert_eq!(maxval, 0.0);
        assert!(peak_angles(&hist, maxval).is_empty());
    }
}
