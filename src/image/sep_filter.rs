//! General separable filtering, `cv::sepFilter2D`, of `f32` images (and the
//! exact-integer 8-bit → 16-bit path that `cv::Sobel` takes), for any
//! kernels: symmetric, antisymmetric or neither, odd or even length.
//!
//! # Algorithm (`imgproc/src/filter.dispatch.cpp`, `filter.simd.hpp`, OpenCV 4.10)
//! With row kernel `kx` (length `m`, anchor `⌊m/2⌋`) and column kernel `ky`
//! (length `n`, anchor `⌊n/2⌋`), pixels outside the image taken from the
//! border mode (`BORDER_CONSTANT` pads with 0, as `sepFilter2D` does):
//! 1. rows: `R(x, y) = Σᵢ kxᵢ·S(x − ⌊m/2⌋ + i, y)`;
//! 2. columns: `D(x, y) = Σⱼ kyⱼ·R(x, y − ⌊n/2⌋ + j) + delta`.
//!
//! The sums are the same in exact arithmetic, but in `f32` the result
//! depends on the order, and OpenCV's order depends on the kernel *type*
//! (`getKernelType`: `KERNEL_SYMMETRICAL` when `kᵢ = k_{n−1−i}`,
//! `KERNEL_ASYMMETRICAL` when `kᵢ = −k_{n−1−i}`, both needing an odd length
//! and the centre anchor) and, for the small kernels, on the column index,
//! because the baseline SIMD loop (4 lanes on SSE2 and NEON) and the scalar
//! loops that finish a row do not associate the same way. With `c` the
//! centre sample, `aⱼ`/`bⱼ` the samples `j` before/after it and `k'ⱼ` the
//! kernel indexed from its centre, this module reproduces:
//!
//! | pass | kernel | first `⌊w/4⌋·4` columns (SIMD) | next pair (`i + 2 ≤ w`) | last column |
//! |---|---|---|---|---|
//! | row, `m ≤ 5` sym., `k' = (2, 1)` | `SymmRowSmallFilter` | `((a₁ + b₁) + c) + c` | `(a₁ + 2c) + b₁` | `2c + (b₁ + a₁)` |
//! | row, `m ≤ 5` sym., `k' = (−2, 1)` | | `(a₁ + b₁) − (c + c)` | `(a₁ − 2c) + b₁` | general |
//! | row, `m = 5`, `k' = (−2, 0, 1)` | | `(a₂ + b₂) − (c + c)` | `(−2c + a₂) + b₂` | general |
//! | row, `m ≤ 5` sym., other | | `c·k'₀ + (a₁+b₁)·k'₁ [+ (a₂+b₂)·k'₂]` | same | `k'₀c + Σ k'ⱼ(bⱼ + aⱼ)` |
//! | row, `m ≤ 5` antisym. | | `Σ (bⱼ − aⱼ)·k'ⱼ` (`k'₁ = 1`: no product) | same | `k'₀c + Σ k'ⱼ(bⱼ − aⱼ)` |
//! | row, other | `RowFilter` | `Σᵢ kᵢ·sᵢ` in order | same | same |
//! | column, `n = 3` sym., `k' = (±2, 1)` | `SymmColumnSmallFilter` | `(((a + b) + δ) + c) + c` / `((a + b) + δ) − (c + c)` | — | `((a ± 2c) + b) + δ` |
//! | column, `n = 3` sym., other | | `(a + b)·k'₁ + (c·k'₀ + δ)` | — | `((a + b)·k'₁ + c·k'₀) + δ` |
//! | column, `n = 3` antisym. | | `(b − a)·k'₁ + δ` (`k'₁ = ±1`: `±(b − a) + δ`) | — | same |
//! | column, other sym./antisym. | `SymmColumnFilter` | `k'₀c + δ + Σ k'ⱼ(bⱼ ± aⱼ)` | — | same |
//! | column, other | `ColumnFilter` | `k₀s₀ + δ + Σ kᵢsᵢ` | — | same |
//!
//! (The product `2c` is the kernel's own `2.0·c`; "general" is the last
//! column's formula of the row `sym., other` line.) Every `a·b + c` is a
//! multiply and an add: this is the path of a build without FMA, which is
//! OpenCV's baseline x86_64 code with `setUseOptimized(False)` and the
//! reference here. (OpenCV's aarch64 build fuses `v_muladd` and so differs
//! in the last bit; this module gives the x86 reference bits everywhere.)
//!
//! **8-bit → 16-bit** ([`sep_filter2d_u8_i16`]): with integer kernels
//! OpenCV filters in exact `i32` (the `KERNEL_INTEGER` branch of
//! `createSeparableLinearFilter`), so the order does not matter; the output
//! is `saturate_cast<short>(sum + cvRound(delta))`.
//!
//! # Where it differs
//! - Only the centre anchor is offered (`Point(-1, -1)`), and only a zero
//!   `BORDER_CONSTANT` value (the one `sepFilter2D` uses).
//! - The 8-bit path requires integer kernels and an integer `delta`
//!   (otherwise OpenCV switches to a float path not reproduced here), and
//!   OpenCV's 3-row SIMD column loop adds `delta` after saturating to 16
//!   bits, so the two differ when `|sum| > 32767` with a non-zero `delta`.
//!
//! # Example
//! ```
//! use vpr::image::border::BorderMode;
//! use vpr::image::filter_f32::sep_filter2d;
//! use vpr::image::float::FloatImage;
//!
//! let img = FloatImage::from_vec(3, 1, vec![1.0, 2.0, 4.0]).unwrap();
//! // An even kernel is anchored at its second tap: R(x) = S(x) − S(x − 1),
//! // a backward difference (the replicated left edge gives 0).
//! let d = sep_filter2d(&img, &[-1.0, 1.0], &[1.0], 0.0, BorderMode::Replicate)?;
//! assert_eq!(d.data(), &[0.0, 1.0, 2.0]);
//! # Ok::<(), vpr::error::Error>(())
//! ```

use super::border::{border_interpolate, BorderMode};
use super::fastmath::cv_round_f64;
use super::float::FloatImage;
use super::GrayImage;
use crate::error::{Error, Result};

/// `f32` lanes of OpenCV's baseline SIMD filter loops (SSE2, NEON).
const SIMD_LANES: usize = 4;
/// Longest row kernel OpenCV filters with `SymmRowSmallFilter`.
const SMALL_ROW_KSIZE: usize = 5;

/// `getKernelType`'s symmetry classes (`KERNEL_SYMMETRICAL` wins when both hold).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Symmetry {
    Symmetric,
    Antisymmetric,
    General,
}

fn symmetry(k: &[f32]) -> Symmetry {
    let n = k.len();
    if n.is_multiple_of(2) {
        return Symmetry::General;
    }
    let (a, b) = (k.iter(), k.iter().rev());
    if a.clone().zip(b.clone()).all(|(x, y)| x == y) {
        Symmetry::Symmetric
    } else if a.zip(b).all(|(x, y)| *x == -*y) {
        Symmetry::Antisymmetric
    } else {
        Symmetry::General
    }
}

/// Checks what both entry points accept.
fn validate(w: usize, h: usize, kx: &[f32], ky: &[f32], border: BorderMode) -> Result<()> {
    if kx.is_empty() || ky.is_empty() {
        return Err(Error::invalid("sepFilter2D: empty kernel"));
    }
    if w == 0 || h == 0 {
        return Err(Error::invalid("sepFilter2D: empty image"));
    }
    if matches!(border, BorderMode::Constant(v) if v != 0) {
        return Err(Error::invalid(
            "sepFilter2D: BORDER_CONSTANT pads with 0 (OpenCV passes no border value)",
        ));
    }
    Ok(())
}

/// Source index of each of the `len + k − 1` extended positions
/// (`None`: the constant border).
fn index_table(len: usize, k: usize, border: BorderMode) -> Vec<Option<usize>> {
    let anchor = (k / 2) as isize;
    (0..len + k - 1)
        .map(|i| border_interpolate(i as isize - anchor, len, border))
        .collect()
}

/// `cv::sepFilter2D(src, dst, CV_32F, kx, ky, Point(-1, -1), delta, border)`
/// on an `f32` image, summed in the order of OpenCV's portable path (see the
/// module docs).
///
/// Fails on an empty image or kernel, or a non-zero constant border.
pub fn sep_filter2d(
    src: &FloatImage,
    kx: &[f32],
    ky: &[f32],
    delta: f64,
    border: BorderMode,
) -> Result<FloatImage> {
    let (w, h) = (src.width(), src.height());
    validate(w, h, kx, ky, border)?;
    let xtab = index_table(w, kx.len(), border);
    let rsym = symmetry(kx);
    let mut ext = vec![0f32; w + kx.len() - 1];
    let mut rows = vec![0f32; w * h];
    for y in 0..h {
        let s = src.row(y);
        for (e, t) in ext.iter_mut().zip(&xtab) {
            *e = t.map_or(0.0, |x| s[x]);
        }
        row_filter(&ext, kx, rsym, &mut rows[y * w..(y + 1) * w]);
    }
    // OpenCV row-filters a constant row once for the rows outside the image.
    let zero_row = {
        let mut r = vec![0f32; w];
        ext.iter_mut().for_each(|e| *e = 0.0);
        row_filter(&ext, kx, rsym, &mut r);
        r
    };
    let ytab = index_table(h, ky.len(), border);
    let csym = symmetry(ky);
    let d = delta as f32;
    let mut out = FloatImage::filled(w, h, 0.0);
    for y in 0..h {
        let taps: Vec<&[f32]> = ytab[y..y + ky.len()]
            .iter()
            .map(|t| t.map_or(&zero_row[..], |r| &rows[r * w..(r + 1) * w]))
            .collect();
        column_filter(&taps, ky, csym, d, out.row_mut(y));
    }
    Ok(out)
}

/// The row pass of one extended row (`ext[i + anchor]` is pixel `i`).
fn row_filter(ext: &[f32], k: &[f32], sym: Symmetry, dst: &mut [f32]) {
    let w = dst.len();
    let n = k.len();
    if sym == Symmetry::General || n > SMALL_ROW_KSIZE {
        for (i, d) in dst.iter_mut().enumerate() {
            let mut s = k[0] * ext[i];
            for (j, &kj) in k.iter().enumerate().skip(1) {
                s += kj * ext[i + j];
            }
            *d = s;
        }
        return;
    }
    let r = n / 2;
    let kc = &k[r..];
    // SymmRowSmallVec_32f covers ⌊w/4⌋·4 columns (none for a 1-tap kernel),
    // then SymmRowSmallFilter's pair loop, then its one-column tail.
    let vec_end = if n == 1 {
        0
    } else {
        w / SIMD_LANES * SIMD_LANES
    };
    let pair_end = vec_end + (w - vec_end) / 2 * 2;
    let at = |i: usize, j: isize| ext[(i as isize + r as isize + j) as usize];
    let tail = |i: usize| -> f32 {
        let mut s = kc[0] * at(i, 0);
        for (j, &kj) in kc.iter().enumerate().skip(1) {
            let (a, b) = (at(i, -(j as isize)), at(i, j as isize));
            s += kj
                * if sym == Symmetry::Symmetric {
                    b + a
                } else {
                    b - a
                };
        }
        s
    };
    for (i, d) in dst.iter_mut().enumerate() {
        let c = at(i, 0);
        let (a1, b1) = if n >= 3 {
            (at(i, -1), at(i, 1))
        } else {
            (0.0, 0.0)
        };
        let (a2, b2) = if n >= 5 {
            (at(i, -2), at(i, 2))
        } else {
            (0.0, 0.0)
        };
        *d = if i < vec_end {
            match (sym, n) {
                (Symmetry::Symmetric, 3) if kc[0].abs() == 2.0 && kc[1] == 1.0 => {
                    if kc[0] > 0.0 {
                        ((a1 + b1) + c) + c
                    } else {
                        (a1 + b1) - (c + c)
                    }
                }
                (Symmetry::Symmetric, 3) => c * kc[0] + (a1 + b1) * kc[1],
                (Symmetry::Symmetric, _) if kc == [-2.0, 0.0, 1.0] => (a2 + b2) - (c + c),
                (Symmetry::Symmetric, _) => (b2 + a2) * kc[2] + (c * kc[0] + (a1 + b1) * kc[1]),
                (_, 3) if kc[1] == 1.0 => b1 - a1,
                (_, 3) => (b1 - a1) * kc[1],
                _ => (b2 - a2) * kc[2] + (b1 - a1) * kc[1],
            }
        } else if i < pair_end {
            match (sym, n) {
                (Symmetry::Symmetric, 1) if kc[0] == 1.0 => c,
                (Symmetry::Symmetric, 1) => tail(i),
                (Symmetry::Symmetric, 3) if kc == [2.0, 1.0] => (a1 + c * 2.0) + b1,
                (Symmetry::Symmetric, 3) if kc == [-2.0, 1.0] => (a1 - c * 2.0) + b1,
                (Symmetry::Symmetric, 3) => c * kc[0] + (a1 + b1) * kc[1],
                (Symmetry::Symmetric, _) if kc == [-2.0, 0.0, 1.0] => (-2.0 * c + a2) + b2,
                (Symmetry::Symmetric, _) => (c * kc[0] + (a1 + b1) * kc[1]) + (a2 + b2) * kc[2],
                (_, 3) if kc[1] == 1.0 => b1 - a1,
                (_, 3) => (b1 - a1) * kc[1],
                _ => (b1 - a1) * kc[1] + (b2 - a2) * kc[2],
            }
        } else {
            tail(i)
        };
    }
}

/// The column pass of one output row; `taps[j]` is the row-filtered row at
/// offset `j − anchor`.
fn column_filter(taps: &[&[f32]], k: &[f32], sym: Symmetry, d: f32, dst: &mut [f32]) {
    let w = dst.len();
    let n = k.len();
    if sym == Symmetry::General {
        for (i, o) in dst.iter_mut().enumerate() {
            let mut s = k[0] * taps[0][i] + d;
            for (t, &kj) in taps.iter().zip(k).skip(1) {
                s += kj * t[i];
            }
            *o = s;
        }
        return;
    }
    let r = n / 2;
    let kc = &k[r..];
    if n != 3 {
        for (i, o) in dst.iter_mut().enumerate() {
            let mut s = if sym == Symmetry::Symmetric {
                kc[0] * taps[r][i] + d
            } else {
                d
            };
            for (j, &kj) in kc.iter().enumerate().skip(1) {
                let (b, a) = (taps[r + j][i], taps[r - j][i]);
                s += kj
                    * if sym == Symmetry::Symmetric {
                        b + a
                    } else {
                        b - a
                    };
            }
            *o = s;
        }
        return;
    }
    let vec_end = w / SIMD_LANES * SIMD_LANES;
    let (up, mid, dn) = (taps[0], taps[1], taps[2]);
    let (k0, k1) = (kc[0], kc[1]);
    for (i, o) in dst.iter_mut().enumerate() {
        let (a, c, b) = (up[i], mid[i], dn[i]);
        *o = match sym {
            Symmetry::Symmetric if i < vec_end && k0.abs() == 2.0 && k1 == 1.0 => {
                if k0 > 0.0 {
                    (((a + b) + d) + c) + c
                } else {
                    ((a + b) + d) - (c + c)
                }
            }
            Symmetry::Symmetric if i < vec_end => (a + b) * k1 + (c * k0 + d),
            Symmetry::Symmetric if k0 == 2.0 && k1 == 1.0 => ((a + c * 2.0) + b) + d,
            Symmetry::Symmetric if k0 == -2.0 && k1 == 1.0 => ((a - c * 2.0) + b) + d,
            Symmetry::Symmetric => ((a + b) * k1 + c * k0) + d,
            _ if k1 == 1.0 => (b - a) + d,
            _ if k1 == -1.0 => (a - b) + d,
            _ => (b - a) * k1 + d,
        };
    }
}

/// A single-channel `i16` image (OpenCV `CV_16S`), the output of the 8-bit
/// derivative filters.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ImageI16 {
    width: usize,
    height: usize,
    data: Vec<i16>,
}

impl ImageI16 {
    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Row-major pixels.
    pub fn data(&self) -> &[i16] {
        &self.data
    }

    /// Pixel at (x, y).
    ///
    /// # Panics
    /// If (x, y) is outside the image.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> i16 {
        assert!(x < self.width, "column out of range");
        self.data[y * self.width + x]
    }
}

/// `cv::sepFilter2D(src, dst, CV_16S, kx, ky, Point(-1, -1), delta, border)`
/// of an 8-bit image with integer kernels: OpenCV's exact `i32` path.
///
/// Fails on an empty image or kernel, a non-zero constant border, a
/// non-integer kernel tap or `delta` (see the module docs), or a kernel
/// that is neither symmetric nor antisymmetric (OpenCV filters those on its
/// float path).
pub fn sep_filter2d_u8_i16(
    src: &GrayImage,
    kx: &[i32],
    ky: &[i32],
    delta: f64,
    border: BorderMode,
) -> Result<ImageI16> {
    let (w, h) = (src.width(), src.height());
    let fx: Vec<f32> = kx.iter().map(|&v| v as f32).collect();
    let fy: Vec<f32> = ky.iter().map(|&v| v as f32).collect();
    validate(w, h, &fx, &fy, border)?;
    if symmetry(&fx) == Symmetry::General || symmetry(&fy) == Symmetry::General {
        return Err(Error::invalid(
            "sepFilter2D 8U→16S: only symmetric or antisymmetric kernels take the integer path",
        ));
    }
    if delta.fract() != 0.0 || !delta.is_finite() {
        return Err(Error::invalid(
            "sepFilter2D 8U→16S: delta must be an integer",
        ));
    }
    let d = cv_round_f64(delta);
    let xtab = index_table(w, kx.len(), border);
    let mut rows = vec![0i32; w * h];
    let mut ext = vec![0i32; w + kx.len() - 1];
    for y in 0..h {
        let s = src.row(y);
        for (e, t) in ext.iter_mut().zip(&xtab) {
            *e = t.map_or(0, |x| s[x] as i32);
        }
        for (i, o) in rows[y * w..(y + 1) * w].iter_mut().enumerate() {
            *o = kx
                .iter()
                .zip(&ext[i..])
                .fold(0i32, |s, (&k, &p)| s.wrapping_add(k.wrapping_mul(p)));
        }
    }
    let ytab = index_table(h, ky.len(), border);
    let zero = vec![0i32; w];
    let mut data = vec![0i16; w * h];
    for y in 0..h {
        let taps: Vec<&[i32]> = ytab[y..y + ky.len()]
            .iter()
            .map(|t| t.map_or(&zero[..], |r| &rows[r * w..(r + 1) * w]))
            .collect();
        for (i, o) in data[y * w..(y + 1) * w].iter_mut().enumerate() {
            let s = taps
                .iter()
                .zip(ky)
                .fold(d, |s, (t, &k)| s.wrapping_add(k.wrapping_mul(t[i])));
            *o = s.clamp(i16::MIN as i32, i16::MAX as i32) as i16;
        }
    }
    Ok(ImageI16 {
        width: w,
        height: h,
        data,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn kernel_types_follow_get_kernel_type() {
        assert_eq!(symmetry(&[1.0, 2.0, 1.0]), Symmetry::Symmetric);
        assert_eq!(symmetry(&[-1.0, 0.0, 1.0]), Symmetry::Antisymmetric);
        assert_eq!(symmetry(&[0.0, 0.0, 0.0]), Symmetry::Symmetric);
        assert_eq!(symmetry(&[1.0, 1.0]), Symmetry::General);
        assert_eq!(symmetry(&[1.0, 2.0, 3.0]), Symmetry::General);
    }

    #[test]
    fn bad_arguments_are_errors() {
        let img = FloatImage::filled(3, 3, 1.0);
        assert!(sep_filter2d(&img, &[], &[1.0], 0.0, BorderMode::Reflect101).is_err());
        assert!(sep_filter2d(&img, &[1.0], &[1.0], 0.0, BorderMode::Constant(3)).is_err());
        let g = GrayImage::filled(3, 3, 1);
        assert!(sep_filter2d_u8_i16(&g, &[1, 2, 3], &[1], 0.0, BorderMode::Replicate).is_err());
        assert!(sep_filter2d_u8_i16(&g, &[1, 2, 1], &[1], 0.5, BorderMode::Replicate).is_err());
    }

    fn image(w: usize, h: usize, seed: u64) -> FloatImage {
        crate::image::test_float_image(w, h, seed, |s| ((s >> 40) % 2000) as f32 / 7.0 - 100.0)
    }

    proptest! {
        /// On symmetric Gaussian kernels (no special-cased taps) the general
        /// filter and the Gaussian fast path of `filter_f32` agree.
        #[test]
        fn gaussian_fast_path_matches(w in 1usize..24, h in 1usize..24, sigma in 0.3f64..3.0, seed in any::<u64>()) {
            let img = image(w, h, seed);
            let n = crate::image::kernel::gaussian_ksize(sigma, false);
            let k = crate::image::kernel::gaussian_kernel_f32(n, sigma).unwrap();
            let fast = crate::image::filter_f32::sep_filter_symm_f32(&img, &k, &k);
            let general = sep_filter2d(&img, &k, &k, 0.0, BorderMode::Reflect101).unwrap();
            prop_assert_eq!(fast, general);
        }
    }
}
