//! The dominant orientation (`Compute_Main_Orientation`,
//! `kaze/AKAZEFeatures.cpp:1253-1460`), SURF-style.
//!
//! 1. With `s = cvRound(size/2 / ratio)` and the keypoint rounded to its
//!    level, the 109 samples `(i, j)·s` with `i² + j² < 36` are taken from
//!    `Lx`, `Ly`, each weighted by the σ = 2.5 Gaussian table `gauss25[|i|][|j|]`.
//! 2. Each weighted gradient's angle, in radians, by `hal::fastAtan2`
//!    (degrees × `(float)(π/180)`), quantised into 42 slices of
//!    `(float)(2π/42)` by truncation (`quantized_counting_sort`, which keeps
//!    each slice's samples in decreasing index order).
//! 3. A window of 7 slices (π/3) slides over the 42 positions (wrapping);
//!    the window whose summed gradient has the largest squared norm
//!    (strictly larger than earlier ones) gives the orientation
//!    `fastAtan2(ΣY, ΣX)` in degrees. Windows whose content did not change
//!    are skipped, which changes nothing but the work.

use super::evolution::Level;
use crate::features::KeyPoint;
use crate::image::fastmath::{cv_round, fast_atan2};
use crate::image::fastmath_hal::fast_atan2_slice;

/// `gauss25`: the 2-D Gaussian, σ = 2.5, sampled at integer offsets (0,0)..(6,6).
#[allow(clippy::excessive_precision)]
const GAUSS25: [[f32; 7]; 7] = [
    [
        0.02546481, 0.02350698, 0.01849125, 0.01239505, 0.00708017, 0.00344629, 0.00142946,
    ],
    [
        0.02350698, 0.02169968, 0.01706957, 0.01144208, 0.00653582, 0.00318132, 0.00131956,
    ],
    [
        0.01849125, 0.01706957, 0.01342740, 0.00900066, 0.00514126, 0.00250252, 0.00103800,
    ],
    [
        0.01239505, 0.01144208, 0.00900066, 0.00603332, 0.00344629, 0.00167749, 0.00069579,
    ],
    [
        0.00708017, 0.00653582, 0.00514126, 0.00344629, 0.00196855, 0.00095820, 0.00039744,
    ],
    [
        0.00344629, 0.00318132, 0.00250252, 0.00167749, 0.00095820, 0.00046640, 0.00019346,
    ],
    [
        0.00142946, 0.00131956, 0.00103800, 0.00069579, 0.00039744, 0.00019346, 0.00008024,
    ],
];

/// `ang_size`: samples within radius 6.
const ANG_SIZE: usize = 109;
/// `slices`: angular bins over 2π.
const SLICES: usize = 42;
/// `win`: the sliding window, in slices (π/3).
const WIN: usize = 7;

/// The sample table (`gtable`): weight and offsets, `i` (rows) outer.
fn sample_table() -> [(f32, i32, i32); ANG_SIZE] {
    let mut t = [(0.0f32, 0i32, 0i32); ANG_SIZE];
    let mut k = 0;
    for i in -6i32..=6 {
        for j in -6i32..=6 {
            if i * i + j * j < 36 {
                t[k] = (
                    GAUSS25[i.unsigned_abs() as usize][j.unsigned_abs() as usize],
                    j,
                    i,
                );
                k += 1;
            }
        }
    }
    t
}

/// The orientation of `kpt` in degrees (`kpt.angle` after
/// `Compute_Main_Orientation`), or `None` when the sample disk leaves the
/// level (OpenCV asserts; detected keypoints never do).
pub(crate) fn main_orientation(kpt: &KeyPoint, e: &Level) -> Option<f32> {
    let ratio = e.octave_ratio;
    let scale = cv_round(0.5f32 * kpt.size / ratio);
    let x0 = cv_round(kpt.x / ratio);
    let y0 = cv_round(kpt.y / ratio);
    let (w, h) = (e.width as i32, e.height as i32);
    if x0 - 6 * scale < 0 || x0 + 6 * scale >= w || y0 - 6 * scale < 0 || y0 + 6 * scale >= h {
        return None;
    }
    let table = sample_table();
    let mut res_x = [0.0f32; ANG_SIZE];
    let mut res_y = [0.0f32; ANG_SIZE];
    let (lx, ly) = (e.lx.data(), e.ly.data());
    for (k, &(wgt, xi, yi)) in table.iter().enumerate() {
        let idx = ((y0 + yi * scale) * w + x0 + xi * scale) as usize;
        res_x[k] = wgt * lx[idx];
        res_y[k] = wgt * ly[idx];
    }
    let mut ang = [0.0f32; ANG_SIZE];
    fast_atan2_slice(&res_y, &res_x, &mut ang);
    let to_rad = (std::f64::consts::PI / 180.0) as f32;
    for a in ang.iter_mut() {
        *a *= to_rad;
    }
    let ang_step = (2.0 * std::f64::consts::PI / SLICES as f64) as f32;
    let (sorted, slice) = quantized_counting_sort(&ang, ang_step);
    let window = |from: usize, to: usize, sx: &mut f32, sy: &mut f32| {
        for &idx in &sorted[slice[from]..slice[to]] {
            *sx += res_x[idx];
            *sy += res_y[idx];
        }
    };
    let (mut max_x, mut max_y) = (0.0f32, 0.0f32);
    window(0, WIN, &mut max_x, &mut max_y);
    let mut max_norm = max_x * max_x + max_y * max_y;
    for sn in 1..=SLICES - WIN {
        if slice[sn] == slice[sn - 1] && slice[sn + WIN] == slice[sn + WIN - 1] {
            continue;
        }
        let (mut sx, mut sy) = (0.0f32, 0.0f32);
        window(sn, sn + WIN, &mut sx, &mut sy);
        let norm = sx * sx + sy * sy;
        if norm > max_norm {
            (max_norm, max_x, max_y) = (norm, sx, sy);
        }
    }
    for sn in SLICES - WIN + 1..SLICES {
        let remain = sn + WIN - SLICES;
        if slice[sn] == slice[sn - 1] && slice[remain] == slice[remain - 1] {
            continue;
        }
        let (mut sx, mut sy) = (0.0f32, 0.0f32);
        window(sn, SLICES, &mut sx, &mut sy);
        window(0, remain, &mut sx, &mut sy);
        let norm = sx * sx + sy * sy;
        if norm > max_norm {
            (max_norm, max_x, max_y) = (norm, sx, sy);
        }
    }
    Some(fast_atan2(max_y, max_x))
}

/// `quantized_counting_sort(a, n, quantum, nkeys, idx, cum)`: indices
/// sorted by `(int)(a/quantum)` (out-of-range keys count as 0), and the
/// start of every key's run (`cum[nkeys]` = n). Within a key the indices
/// come out in decreasing order, as OpenCV fills each run from its end.
fn quantized_counting_sort(
    a: &[f32; ANG_SIZE],
    quantum: f32,
) -> ([usize; ANG_SIZE], [usize; SLICES + 1]) {
    let key = |v: f32| {
        let b = (v / quantum) as i32;
        if (0..SLICES as i32).contains(&b) {
            b as usize
        } else {
            0
        }
    };
    let mut cum = [0usize; SLICES + 1];
    for &v in a {
        cum[key(v)] += 1;
    }
    for i in 1..=SLICES {
        cum[i] += cum[i - 1];
    }
    let mut idx = [0usize; ANG_SIZE];
    for (i, &v) in a.iter().enumerate() {
        let b = key(v);
        cum[b] -= 1;
        idx[cum[b]] = i;
    }
    (idx, cum)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_has_109_samples_centre_weighted() {
        let t = sample_table();
        assert_eq!(t[54], (GAUSS25[0][0], 0, 0));
        assert_eq!(t[0], (GAUSS25[5][3], -3, -5));
    }

    #[test]
    fn counting_sort_runs() {
        let mut a = [0.0f32; ANG_SIZE];
        a[3] = 0.2;
        a[5] = 0.2;
        a[7] = 6.0;
        let (idx, cum) = quantized_counting_sort(&a, 0.15);
        assert_eq!(cum[0], 0);
        assert_eq!(cum[1], ANG_SIZE - 3);
        assert_eq!(&idx[cum[1]..cum[2]], &[5, 3]);
        assert_eq!(idx[cum[40]], 7);
        assert_eq!(cum[SLICES], ANG_SIZE);
    }
}
