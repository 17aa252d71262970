//! `cv::resize` of `f32` images with `INTER_LINEAR` and `INTER_NEAREST`,
//! as OpenCV 4.10's generic (non-IPP) code computes them.
//!
//! # Algorithm (`imgproc/src/resize.cpp`)
//! With `scale = src / dst` along an axis (OpenCV's `1 / inv_scale`, in double):
//!
//! **`INTER_LINEAR`** (`hal::resize` → `resizeGeneric_<HResizeLinear, VResizeLinear>`)
//! 1. per destination column: `fx = (float)((dx + 0.5)·scale − 0.5)`,
//!    `sx = cvFloor(fx)`, `fx −= sx`; left of the image (`sx < 0`) becomes
//!    `sx = 0, fx = 0`; where `sx + 1 ≥ src_w` the column copies `S(sx)` with
//!    `sx` clamped to `src_w − 1` (`HResizeLinear`'s tail);
//! 2. horizontal: `T(dx) = S(sx)·(1 − fx) + S(sx + 1)·fx`;
//! 3. per destination row the same `fy`, `sy`, but **without** the edge
//!    clamp: the two source rows are `clip(sy)` and `clip(sy + 1)`
//!    (clamped into `[0, src_h)`) weighted `1 − fy` and `fy`;
//! 4. vertical: `D = T₀·(1 − fy) + T₁·fy` (multiply, multiply, add).
//!
//! An exact 2× reduction switches to `INTER_AREA` in OpenCV, and here too.
//! `INTER_AREA` at any ratio is [`resize_area_f32`] (`resize_area.rs`),
//! whose upscaling fallback reuses this bilinear code with other coefficients.
//!
//! **`INTER_NEAREST`** (`resizeNN`): `sx = min(cvFloor(dx·scale), src_w − 1)`
//! in double, and the same for rows. For SIFT's octave halving of an odd
//! length this is *not* `2·dx`: e.g. 25 → 12 columns gives `scale = 25/12`.
//!
//! The destination size is given; `scale` is `src / dst` computed from it,
//! exactly as `cv::resize(src, dst, dsize)` does.

use super::fastmath::cv_floor;
use super::float::FloatImage;
use rayon::prelude::*;

pub use super::resize_area::resize_area_f32;

/// `cv::resize(src, dst, Size(width, height), 0, 0, INTER_LINEAR)` on `f32`.
///
/// An exact 2× reduction is `INTER_AREA` in OpenCV, and here
/// ([`resize_area_f32`]).
///
/// # Panics
/// If `src` or the destination has no pixels.
pub fn resize_linear_f32(src: &FloatImage, width: usize, height: usize) -> FloatImage {
    let (sw, sh) = (src.width(), src.height());
    assert!(sw > 0 && sh > 0 && width > 0 && height > 0, "empty resize");
    if (sw, sh) == (width, height) {
        return src.clone();
    }
    if sw == 2 * width && sh == 2 * height {
        return resize_area_f32(src, width, height);
    }
    let scale_x = 1.0 / (width as f64 / sw as f64);
    let scale_y = 1.0 / (height as f64 / sh as f64);
    let xtaps: Vec<LinearTap> = (0..width)
        .map(|dx| {
            let mut fx = ((dx as f64 + 0.5) * scale_x - 0.5) as f32;
            let mut sx = cv_floor(fx as f64);
            fx -= sx as f32;
            if sx < 0 {
                fx = 0.0;
                sx = 0;
            }
            let copy = sx as usize + 1 >= sw;
            if sx as usize >= sw - 1 {
                fx = 0.0;
                sx = sw as i32 - 1;
            }
            LinearTap {
                s: sx as usize,
                f: fx,
                copy,
            }
        })
        .collect();
    let ytaps: Vec<(i32, f32)> = (0..height)
        .map(|dy| {
            let fy = ((dy as f64 + 0.5) * scale_y - 0.5) as f32;
            let sy = cv_floor(fy as f64);
            (sy, fy - sy as f32)
        })
        .collect();
    linear_f32_with(src, &xtaps, &ytaps)
}

/// One destination column of the bilinear resize: the left source column,
/// the weight `f` of its right neighbour (`1 − f` on it), and whether the
/// column is a copy of `S(s)` (`HResizeLinear`'s tail from `xmax`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct LinearTap {
    /// Left source column.
    pub s: usize,
    /// Weight of column `s + 1`.
    pub f: f32,
    /// The column copies `S(s)`.
    pub copy: bool,
}

/// `resizeGeneric_<HResizeLinear, VResizeLinear>` on `f32` with the given
/// taps (`ytaps[dy] = (sy, fy)`, rows read clipped into the image): the
/// coefficient computation differs between `INTER_LINEAR` and the
/// `INTER_AREA` upscaling fallback, the filtering does not.
pub(crate) fn linear_f32_with(
    src: &FloatImage,
    xtaps: &[LinearTap],
    ytaps: &[(i32, f32)],
) -> FloatImage {
    let (width, height) = (xtaps.len(), ytaps.len());
    let sh = src.height();
    let horizontal = |y: usize, out: &mut [f32]| {
        let s = src.row(y);
        for (d, t) in out.iter_mut().zip(xtaps) {
            *d = if t.copy {
                s[t.s]
            } else {
                s[t.s] * (1.0 - t.f) + s[t.s + 1] * t.f
            };
        }
    };
    let mut dst = FloatImage::filled(width, height, 0.0);
    if width == 0 || height == 0 {
        return dst;
    }
    // Bands of output rows, each swept in order so that a horizontally
    // interpolated source row is computed once and reused by the next
    // output row (with 2× upsampling every source row serves two); the
    // band count follows the pool size and changes no value.
    let bands = if rayon::current_num_threads() == 1 {
        1
    } else {
        rayon::current_num_threads() * 4
    };
    let band_rows = height.div_ceil(bands);
    dst.data_mut()
        .par_chunks_mut(width * band_rows)
        .enumerate()
        .for_each(|(band, out)| {
            let clip = |v: i32| v.clamp(0, sh as i32 - 1) as usize;
            // (source row, its horizontal interpolation), two most recent.
            let mut rows: [(usize, Vec<f32>); 2] = [
                (usize::MAX, vec![0.0; width]),
                (usize::MAX, vec![0.0; width]),
            ];
            for (i, out) in out.chunks_exact_mut(width).enumerate() {
                let (sy, fy) = ytaps[band * band_rows + i];
                let (y0, y1) = (clip(sy), clip(sy + 1));
                for y in [y0, y1] {
                    if rows[0].0 != y && rows[1].0 != y {
                        // Replace the row this output does not need.
                        let k = usize::from(rows[0].0 == y0 || rows[0].0 == y1);
                        horizontal(y, &mut rows[k].1);
                        rows[k].0 = y;
                    }
                }
                let pick = |y: usize| {
                    if rows[0].0 == y {
                        &rows[0].1
                    } else {
                        &rows[1].1
                    }
                };
                let (t0, t1) = (pick(y0), pick(y1));
                let (b0, b1) = (1.0 - fy, fy);
                for ((d, &p), &q) in out.iter_mut().zip(t0.iter()).zip(t1.iter()) {
                    *d = p * b0 + q * b1;
                }
            }
        });
    dst
}

/// `cv::resize(src, dst, Size(width, height), 0, 0, INTER_NEAREST)` on `f32`.
///
/// # Panics
/// If `src` or the destination has no pixels.
pub fn resize_nearest_f32(src: &FloatImage, width: usize, height: usize) -> FloatImage {
    let (sw, sh) = (src.width(), src.height());
    assert!(sw > 0 && sh > 0 && width > 0 && height > 0, "empty resize");
    if (sw, sh) == (width, height) {
        return src.clone();
    }
    let ifx = 1.0 / (width as f64 / sw as f64);
    let ify = 1.0 / (height as f64 / sh as f64);
    let xofs: Vec<usize> = (0..width)
        .map(|x| (cv_floor(x as f64 * ifx).max(0) as usize).min(sw - 1))
        .collect();
    let mut dst = FloatImage::filled(width, height, 0.0);
    for (y, out) in dst.data_mut().chunks_mut(width).enumerate() {
        let sy = (cv_floor(y as f64 * ify).max(0) as usize).min(sh - 1);
        let s = src.row(sy);
        for (d, &sx) in out.iter_mut().zip(&xofs) {
            *d = s[sx];
        }
    }
    dst
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Per-pixel twin of the linear resize, written from the formulas.
    fn naive_linear(src: &FloatImage, w: usize, h: usize) -> FloatImage {
        let (sw, sh) = (src.width() as i32, src.height() as i32);
        let sx_of = |dx: usize| {
            let s = 1.0 / (w as f64 / sw as f64);
            let mut fx = ((dx as f64 + 0.5) * s - 0.5) as f32;
            let mut sx = fx.floor() as i32;
            fx -= sx as f32;
            if sx < 0 {
                sx = 0;
                fx = 0.0;
            }
            (sx.min(sw - 1), fx, sx + 1 >= sw)
        };
        let mut out = FloatImage::filled(w, h, 0.0);
        for dy in 0..h {
            let s = 1.0 / (h as f64 / sh as f64);
            let mut fy = ((dy as f64 + 0.5) * s - 0.5) as f32;
            let sy = fy.floor() as i32;
            fy -= sy as f32;
            for dx in 0..w {
                let (sx, fx, copy) = sx_of(dx);
                let t = |y: i32| {
                    let y = y.clamp(0, sh - 1) as usize;
                    let a = src.get(sx as usize, y);
                    if copy {
                        a
                    } else {
                        a * (1.0 - fx) + src.get(sx as usize + 1, y) * fx
                    }
                };
                out.data_mut()[dy * w + dx] = t(sy) * (1.0 - fy) + t(sy + 1) * fy;
            }
        }
        out
    }

    fn image(w: usize, h: usize) -> FloatImage {
        let data = (0..w * h).map(|i| ((i * 37 + 11) % 256) as f32).collect();
        FloatImage::from_vec(w, h, data).unwrap()
    }

    #[test]
    fn upscale_2x_uses_quarter_weights() {
        let src = FloatImage::from_vec(2, 1, vec![0.0, 4.0]).unwrap();
        let up = resize_linear_f32(&src, 4, 2);
        // fx = 0 at the left edge, 0.25 and 0.75 inside, copy at the right edge.
        assert_eq!(up.row(0), &[0.0, 1.0, 3.0, 4.0]);
        assert_eq!(up.row(1), up.row(0));
    }

    #[test]
    fn nearest_halving_of_odd_sizes_follows_opencv() {
        let src = image(25, 5);
        let half = resize_nearest_f32(&src, 12, 2);
        // scale 25/12: column 11 samples floor(11·25/12) = 22, not 22 by 2x luck
        // for every column: column 6 samples floor(12.5) = 12.
        assert_eq!(half.get(11, 0), src.get(22, 0));
        assert_eq!(half.get(6, 1), src.get(12, 2));
    }

    proptest! {
        #[test]
        fn linear_matches_naive(sw in 1usize..12, sh in 1usize..12, w in 1usize..30, h in 1usize..30) {
            prop_assume!(!(sw == 2 * w && sh == 2 * h));
            let src = image(sw, sh);
            prop_assert_eq!(resize_linear_f32(&src, w, h), naive_linear(&src, w, h));
        }
    }
}
