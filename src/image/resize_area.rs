//! `cv::resize(…, INTER_AREA)` at any ratio, up and down, for 8-bit and
//! `f32` images, as OpenCV 4.10's generic (non-IPP) code computes it.
//!
//! # Algorithm (`imgproc/src/resize.cpp`, `hal::resize`)
//! With `inv_scale = dst / src` and `scale = 1 / inv_scale` per axis (in
//! double, as `cv::resize` derives them from the requested size), OpenCV
//! picks one of three paths:
//!
//! 1. **Integer ratio** (`scale_x`, `scale_y` both within `DBL_EPSILON` of
//!    integers `iₓ`, `i_y`, both ≥ 1: `resizeAreaFast_`): every output is
//!    the mean of an `iₓ × i_y` block.
//!    - 8-bit, 2×2 (`ResizeAreaFastVec`): `(a + b + c + d + 2) >> 2`
//!      ([`super::resize::resize_area_half`]);
//!    - 8-bit, other blocks: the integer sum `s`, then
//!      `saturate_cast<uchar>(s·(1.f/(iₓ·i_y)))` (round half to even);
//!    - `f32`, 2×2: the SIMD loop (4 lanes, `ResizeAreaFastVec_SIMD_32f`)
//!      computes `((a + b) + (c + d))·0.25` for the first `⌊w/4⌋·4`
//!      columns, the scalar tail `(0 + (((a + b) + c) + d))·0.25` for the rest;
//!    - `f32`, other blocks: the block pixels in row-major order, summed in
//!      groups of four (`CV_ENABLE_UNROLLED`: `sum += p₀ + p₁ + p₂ + p₃`),
//!      then singly, then `·(1.f/(iₓ·i_y))`.
//! 2. **Downscale at another ratio** (`scale ≥ 1` on both axes:
//!    `computeResizeAreaTab` + `ResizeArea_Invoker`): per axis, destination
//!    cell `d` covers source `[d·scale, (d+1)·scale)`; with
//!    `w = min(scale, src − d·scale)` each overlapped source pixel gets the
//!    weight (overlap length)/`w` as an `f32` (partial overlaps under 10⁻³
//!    are dropped). Then, over the table of rows in order, each source row
//!    is reduced horizontally, `buf[dx] += S[sx]·α` (in `f32`, table order),
//!    and accumulated `sum = β·buf` on the first row of an output row,
//!    `sum += β·buf` on the next ones; the output is `saturate_cast` of
//!    `sum` (8-bit: round half to even and clamp; `f32`: a copy).
//! 3. **Any axis upscaled** (`scale < 1` on either axis): bilinear
//!    interpolation (`resizeGeneric_`, `HResizeLinear` + `VResizeLinear`)
//!    with the area coefficients: `sx = ⌊dx·scale⌋` and
//!    `fx = (float)((dx + 1) − (sx + 1)·inv_scale)`, `fx = fx ≤ 0 ? 0 : fx − ⌊fx⌋`
//!    (so the weight is 0 except where a destination cell straddles two
//!    source pixels), the last source column copied where `sx + 1 ≥ src`;
//!    rows alike but clamped (`clip(sy)`, `clip(sy + 1)`) instead of copied.
//!    8-bit images use OpenCV's fixed point: weights `cvRound(c·2048)`
//!    (`INTER_RESIZE_COEF_BITS = 11`), rows `h = S₀·a₀ + S₁·a₁` (exact
//!    integers), output `((b₀·(h₀ >> 4)) >> 16) + ((b₁·(h₁ >> 4)) >> 16) + 2) >> 2`
//!    (the `VResizeLinear<uchar, int, short, …>` specialisation, which its
//!    SIMD loop computes identically). `f32` images use
//!    [`super::resize_f32`]'s bilinear code with these coefficients.
//!
//! Equal sizes are a copy (`cv::resize`).
//!
//! # OpenCV parity
//! `tests/primitives.rs` checks every path against `cv2.resize(…,
//! interpolation=cv2.INTER_AREA)` bit for bit, on odd sizes and at the
//! ratios the detectors use (BRISK 2/3 and 1/2, SURF's 20×20 windows from
//! larger and smaller ones, AKAZE's float halving). The summation order is
//! OpenCV's and no operation is fused, so the result is the same on every
//! platform (OpenCV's own NEON and SSE loops of path 1 both have 4 `f32`
//! lanes, which is what the 2×2 `f32` split reproduces).
//!
//! # Example
//! ```
//! use vpr::image::{resize::resize_area, GrayImage};
//!
//! let img = GrayImage::from_vec(3, 1, vec![0, 90, 180])?;
//! // Each output pixel covers 1.5 source pixels: (0 + 90/2)/1.5 = 30, (90/2 + 180)/1.5 = 150.
//! assert_eq!(resize_area(&img, 2, 1).data(), &[30, 150]);
//! # Ok::<(), vpr::error::Error>(())
//! ```

use super::fastmath::{cv_ceil, cv_floor, cv_round, cv_round_f64, round_small_to_i32};
use super::float::FloatImage;
use super::resize::resize_area_half;
use super::resize_f32::{linear_f32_with, LinearTap};
use super::GrayImage;

/// `INTER_RESIZE_COEF_BITS`: fractional bits of the 8-bit bilinear weights.
const INTER_RESIZE_COEF_BITS: u32 = 11;
/// `INTER_RESIZE_COEF_SCALE = 1 << INTER_RESIZE_COEF_BITS`.
const INTER_RESIZE_COEF_SCALE: i32 = 1 << INTER_RESIZE_COEF_BITS;
/// Partial overlaps at most this long are dropped from the area table
/// (`1e-3` in `computeResizeAreaTab`).
const AREA_MIN_OVERLAP: f64 = 1e-3;
/// `f32` lanes of OpenCV's `ResizeAreaFastVec_SIMD_32f` (128-bit SSE and NEON).
const AREA_FAST_F32_LANES: usize = 4;

/// How `hal::resize` handles an `INTER_AREA` request of this size.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Path {
    /// Same size: a copy.
    Copy,
    /// Integer block means (`resizeAreaFast_`), block `ix × iy`.
    Fast { ix: usize, iy: usize },
    /// The weight tables (`ResizeArea_Invoker`).
    Table { sx: f64, sy: f64 },
    /// Bilinear with area coefficients (`resizeGeneric_`).
    Linear,
}

/// The scale factors and path of `cv::resize(src → dst, INTER_AREA)`.
fn choose_path(sw: usize, sh: usize, w: usize, h: usize) -> Path {
    if (sw, sh) == (w, h) {
        return Path::Copy;
    }
    let scale_x = 1.0 / (w as f64 / sw as f64);
    let scale_y = 1.0 / (h as f64 / sh as f64);
    let ix = cv_round_f64(scale_x);
    let iy = cv_round_f64(scale_y);
    let fast =
        (scale_x - ix as f64).abs() < f64::EPSILON && (scale_y - iy as f64).abs() < f64::EPSILON;
    if scale_x >= 1.0 && scale_y >= 1.0 {
        if fast {
            Path::Fast {
                ix: ix as usize,
                iy: iy as usize,
            }
        } else {
            Path::Table {
                sx: scale_x,
                sy: scale_y,
            }
        }
    } else {
        Path::Linear
    }
}

/// One entry of `computeResizeAreaTab`: source index, destination index and weight.
#[derive(Clone, Copy, Debug, PartialEq)]
struct AreaTap {
    si: usize,
    di: usize,
    alpha: f32,
}

/// `computeResizeAreaTab(ssize, dsize, 1, scale)`.
fn area_tab(ssize: usize, dsize: usize, scale: f64) -> Vec<AreaTap> {
    let mut tab = Vec::with_capacity(2 * ssize);
    for dx in 0..dsize {
        let fsx1 = dx as f64 * scale;
        let fsx2 = fsx1 + scale;
        let cell_width = scale.min(ssize as f64 - fsx1);
        let mut sx1 = cv_ceil(fsx1);
        let mut sx2 = cv_floor(fsx2);
        sx2 = sx2.min(ssize as i32 - 1);
        sx1 = sx1.min(sx2);
        if sx1 as f64 - fsx1 > AREA_MIN_OVERLAP {
            tab.push(AreaTap {
                si: (sx1 - 1) as usize,
                di: dx,
                alpha: ((sx1 as f64 - fsx1) / cell_width) as f32,
            });
        }
        for sx in sx1..sx2 {
            tab.push(AreaTap {
                si: sx as usize,
                di: dx,
                alpha: (1.0 / cell_width) as f32,
            });
        }
        if fsx2 - sx2 as f64 > AREA_MIN_OVERLAP {
            tab.push(AreaTap {
                si: sx2 as usize,
                di: dx,
                alpha: ((fsx2 - sx2 as f64).min(1.0).min(cell_width) / cell_width) as f32,
            });
        }
    }
    tab
}

/// A pixel type of the area resize: 8-bit or `f32`.
trait AreaPixel: Copy + Default {
    /// Whether a zero-weight tap, `acc + S·0`, leaves every sum unchanged:
    /// true for 8-bit sources (finite, ≥ 0, so `S·0 = +0` and the sums are
    /// ≥ +0), not for `f32` ones (`−0`, infinities, NaN).
    const PAD_EXACT: bool;
    fn to_f32(self) -> f32;
    /// `saturate_cast<T>(float)`.
    fn from_f32(v: f32) -> Self;
}

impl AreaPixel for u8 {
    const PAD_EXACT: bool = true;
    #[inline]
    fn to_f32(self) -> f32 {
        f32::from(self)
    }
    /// The area paths' sums of 8-bit pixels are weighted means, within
    /// `[0, 256)`: far inside `round_small_to_i32`'s `|v| < 2²²`, where it
    /// equals `cvRound`, and branch-free so the store loop vectorises.
    #[inline]
    fn from_f32(v: f32) -> u8 {
        debug_assert!(v.abs() < 4_194_304.0);
        round_small_to_i32(v).clamp(0, 255) as u8
    }
}

impl AreaPixel for f32 {
    const PAD_EXACT: bool = false;
    #[inline]
    fn to_f32(self) -> f32 {
        self
    }
    #[inline]
    fn from_f32(v: f32) -> f32 {
        v
    }
}

/// `ResizeArea_Invoker` over the whole image (`src` is `sw` wide, row-major).
///
/// OpenCV scatters each source row into the output columns,
/// `buf[x.di] += S[x.si]·x.alpha` over the table, from `buf = 0`. The table
/// lists the taps of one output column together (it is built column by
/// column), so each column's sum is accumulated here in a register in the
/// same order, `((0 + S·α₀) + S·α₁) + …`: the same operations, without the
/// read-modify-write through memory. A source row used by two output rows
/// (consecutive in the row table) gives the same `buf` both times, so it is
/// reduced once.
fn area_table<T: AreaPixel>(
    src: &[T],
    sw: usize,
    sh: usize,
    w: usize,
    h: usize,
    sx: f64,
    sy: f64,
) -> Vec<T> {
    let xtab = area_tab(sw, w, sx);
    let ytab = area_tab(sh, h, sy);
    let mut starts = vec![0usize; w + 1];
    for x in &xtab {
        starts[x.di + 1] += 1;
    }
    let most = starts.iter().copied().max().unwrap_or(0);
    let uniform = starts[1..].iter().all(|&c| c == most);
    for d in 0..w {
        starts[d + 1] += starts[d];
    }
    // Every column padded to `most` taps with zero weights, when that is
    // exact (see `AreaPixel::PAD_EXACT`), so the fixed-tap loop serves.
    let padded = (uniform || T::PAD_EXACT) && (2..=4).contains(&most);
    let taps: Vec<(usize, f32)> = if padded {
        (0..w)
            .flat_map(|d| {
                let col = &xtab[starts[d]..starts[d + 1]];
                let last = col.last().map_or(0, |x| x.si);
                col.iter()
                    .map(|x| (x.si, x.alpha))
                    .chain(std::iter::repeat((last, 0.0)))
                    .take(most)
            })
            .collect()
    } else {
        xtab.iter().map(|x| (x.si, x.alpha)).collect()
    };
    let hpass = |row: &[T], buf: &mut [f32]| match (padded, most) {
        (true, 2) => reduce_fixed::<T, 2>(row, &taps, buf),
        (true, 3) => reduce_fixed::<T, 3>(row, &taps, buf),
        (true, 4) => reduce_fixed::<T, 4>(row, &taps, buf),
        _ => {
            for (d, b) in buf.iter_mut().enumerate() {
                *b = column_sum(row, &taps[starts[d]..starts[d + 1]]);
            }
        }
    };
    let mut out = vec![T::default(); w * h];
    let mut buf = vec![0f32; w];
    let mut sum = vec![0f32; w];
    let mut prev_dy = ytab[0].di;
    let mut reduced = None;
    for t in &ytab {
        if reduced != Some(t.si) {
            hpass(&src[t.si * sw..(t.si + 1) * sw], &mut buf);
            reduced = Some(t.si);
        }
        let beta = t.alpha;
        if t.di != prev_dy {
            store(&sum, &mut out[prev_dy * w..(prev_dy + 1) * w]);
            for (s, &b) in sum.iter_mut().zip(&buf) {
                *s = beta * b;
            }
            prev_dy = t.di;
        } else {
            for (s, &b) in sum.iter_mut().zip(&buf) {
                *s += beta * b;
            }
        }
    }
    store(&sum, &mut out[prev_dy * w..(prev_dy + 1) * w]);
    out
}

/// The horizontal pass of [`area_table`] when every output column has `K`
/// taps (`K` consecutive entries of `taps`, zero-weight padding included):
/// `K` fixed at compile time so the sum is unrolled.
fn reduce_fixed<T: AreaPixel, const K: usize>(row: &[T], taps: &[(usize, f32)], buf: &mut [f32]) {
    for (b, col) in buf.iter_mut().zip(taps.chunks_exact(K)) {
        *b = column_sum(row, col);
    }
}

/// One output column of the horizontal pass: `((0 + S·α₀) + S·α₁) + …` over
/// its taps in table order (OpenCV's scatter adds them to a zeroed `buf` in
/// that order).
#[inline(always)]
fn column_sum<T: AreaPixel>(row: &[T], col: &[(usize, f32)]) -> f32 {
    let mut acc = 0f32;
    for &(si, alpha) in col {
        acc += row[si].to_f32() * alpha;
    }
    acc
}

/// `inter_area::saturate_store`.
fn store<T: AreaPixel>(sum: &[f32], dst: &mut [T]) {
    for (d, &s) in dst.iter_mut().zip(sum) {
        *d = T::from_f32(s);
    }
}

/// `resizeAreaFast_<uchar, int>` for a block other than 2×2.
fn area_fast_u8(src: &GrayImage, w: usize, h: usize, ix: usize, iy: usize) -> GrayImage {
    let scale = 1.0f32 / (ix * iy) as f32;
    let mut out = GrayImage::filled(w, h, 0);
    for dy in 0..h {
        for dx in 0..w {
            let mut s = 0i32;
            for y in dy * iy..(dy + 1) * iy {
                for &p in &src.row(y)[dx * ix..(dx + 1) * ix] {
                    s += p as i32;
                }
            }
            out.data_mut()[dy * w + dx] = u8::from_f32(s as f32 * scale);
        }
    }
    out
}

/// `resizeAreaFast_<float, float>`: the 2×2 SIMD/tail split
/// ([`area_half_f32`]), or the unrolled-by-four block sum for other blocks.
fn area_fast_f32(src: &FloatImage, w: usize, h: usize, ix: usize, iy: usize) -> FloatImage {
    if (ix, iy) == (2, 2) {
        return area_half_f32(src, w, h);
    }
    let area = ix * iy;
    let scale = 1.0f32 / area as f32;
    let mut out = FloatImage::filled(w, h, 0.0);
    let mut block = vec![0f32; area];
    for dy in 0..h {
        for dx in 0..w {
            for (k, b) in block.iter_mut().enumerate() {
                *b = src.get(dx * ix + k % ix, dy * iy + k / ix);
            }
            let mut s = 0f32;
            let mut quads = block.chunks_exact(4);
            for q in &mut quads {
                s += q[0] + q[1] + q[2] + q[3];
            }
            for &p in quads.remainder() {
                s += p;
            }
            out.row_mut(dy)[dx] = s * scale;
        }
    }
    out
}

/// The 2×2 block of [`area_fast_f32`] (AKAZE's octave halving) read
/// straight from the two source rows: `((a + b) + (c + d))·¼` over the
/// SIMD-width columns and `(0 + ((a + b) + c) + d)·¼` after them, where
/// `a, b` are the top row's pair and `c, d` the bottom row's, the same
/// operations as the general block loop without its per-pixel gather.
fn area_half_f32(src: &FloatImage, w: usize, h: usize) -> FloatImage {
    let vec_end = w / AREA_FAST_F32_LANES * AREA_FAST_F32_LANES;
    let mut data = Vec::with_capacity(w * h);
    for dy in 0..h {
        let (top, bottom) = (&src.row(2 * dy)[..2 * w], &src.row(2 * dy + 1)[..2 * w]);
        let (top_v, top_t) = top.split_at(2 * vec_end);
        let (bottom_v, bottom_t) = bottom.split_at(2 * vec_end);
        data.extend(
            top_v
                .chunks_exact(2)
                .zip(bottom_v.chunks_exact(2))
                .map(|(t, b)| ((t[0] + t[1]) + (b[0] + b[1])) * 0.25),
        );
        data.extend(
            top_t
                .chunks_exact(2)
                .zip(bottom_t.chunks_exact(2))
                .map(|(t, b)| (0.0 + (((t[0] + t[1]) + b[0]) + b[1])) * 0.25),
        );
    }
    FloatImage::from_vec(w, h, data).expect("w·h block means")
}

/// The area coefficients of the bilinear fallback along one axis: for
/// every destination index, `(sx, fx)` before any edge clamping.
fn area_linear_coeff(d: usize, scale: f64, inv_scale: f64) -> (i32, f32) {
    let s = cv_floor(d as f64 * scale);
    let mut f = ((d + 1) as f64 - (s + 1) as f64 * inv_scale) as f32;
    f = if f <= 0.0 {
        0.0
    } else {
        f - cv_floor(f as f64) as f32
    };
    (s, f)
}

/// The horizontal taps of the bilinear fallback (`HResizeLinear`'s
/// `xofs`/`alpha` and its copy tail from `xmax` on).
fn linear_xtaps(sw: usize, w: usize) -> Vec<LinearTap> {
    let inv = w as f64 / sw as f64;
    let scale = 1.0 / inv;
    (0..w)
        .map(|dx| {
            let (mut sx, mut fx) = area_linear_coeff(dx, scale, inv);
            if sx < 0 {
                sx = 0;
                fx = 0.0;
            }
            let copy = sx as usize + 1 >= sw;
            if sx as usize >= sw - 1 {
                sx = sw as i32 - 1;
                fx = 0.0;
            }
            LinearTap {
                s: sx as usize,
                f: fx,
                copy,
            }
        })
        .collect()
}

/// The vertical taps: `(sy, fy)` with no clamping (rows are clipped when read).
fn linear_ytaps(sh: usize, h: usize) -> Vec<(i32, f32)> {
    let inv = h as f64 / sh as f64;
    let scale = 1.0 / inv;
    (0..h).map(|dy| area_linear_coeff(dy, scale, inv)).collect()
}

/// `clip(v, 0, n)` of `resizeGeneric_Invoker`.
#[inline]
fn clip(v: i32, n: usize) -> usize {
    v.clamp(0, n as i32 - 1) as usize
}

/// The 8-bit bilinear fallback in OpenCV's 11-bit fixed point.
fn linear_area_u8(src: &GrayImage, w: usize, h: usize) -> GrayImage {
    let (sw, sh) = (src.width(), src.height());
    let weight = |c: f32| cv_round(c * INTER_RESIZE_COEF_SCALE as f32);
    let xt: Vec<(usize, i32, i32, bool)> = linear_xtaps(sw, w)
        .into_iter()
        .map(|t| (t.s, weight(1.0 - t.f), weight(t.f), t.copy))
        .collect();
    let hpass = |y: usize, out: &mut [i32]| {
        let s = src.row(y);
        for (d, &(sx, a0, a1, copy)) in out.iter_mut().zip(&xt) {
            *d = if copy {
                s[sx] as i32 * INTER_RESIZE_COEF_SCALE
            } else {
                s[sx] as i32 * a0 + s[sx + 1] as i32 * a1
            };
        }
    };
    let mut out = GrayImage::filled(w, h, 0);
    let (mut r0, mut r1) = (vec![0i32; w], vec![0i32; w]);
    for (dy, (sy, fy)) in linear_ytaps(sh, h).into_iter().enumerate() {
        let (b0, b1) = (weight(1.0 - fy), weight(fy));
        hpass(clip(sy, sh), &mut r0);
        hpass(clip(sy + 1, sh), &mut r1);
        for ((d, &p), &q) in out.data_mut()[dy * w..(dy + 1) * w]
            .iter_mut()
            .zip(&r0)
            .zip(&r1)
        {
            *d = ((((b0 * (p >> 4)) >> 16) + ((b1 * (q >> 4)) >> 16) + 2) >> 2) as u8;
        }
    }
    out
}

/// `cv::resize(src, dst, Size(width, height), 0, 0, INTER_AREA)` for an
/// 8-bit image, any ratio (see the module docs for the three paths).
///
/// # Panics
/// If `src` or the requested size is empty.
pub fn resize_area(src: &GrayImage, width: usize, height: usize) -> GrayImage {
    let (sw, sh) = (src.width(), src.height());
    assert!(sw > 0 && sh > 0 && width > 0 && height > 0, "empty resize");
    match choose_path(sw, sh, width, height) {
        Path::Copy => src.clone(),
        Path::Fast { ix: 2, iy: 2 } => resize_area_half(src),
        Path::Fast { ix, iy } => area_fast_u8(src, width, height, ix, iy),
        Path::Table { sx, sy } => {
            let data = area_table(src.data(), sw, sh, width, height, sx, sy);
            GrayImage::from_vec(width, height, data).expect("area table fills width × height")
        }
        Path::Linear => linear_area_u8(src, width, height),
    }
}

/// `cv::resize(src, dst, Size(width, height), 0, 0, INTER_AREA)` for an
/// `f32` image, any ratio (see the module docs for the three paths).
///
/// # Panics
/// If `src` or the requested size is empty.
pub fn resize_area_f32(src: &FloatImage, width: usize, height: usize) -> FloatImage {
    let (sw, sh) = (src.width(), src.height());
    assert!(sw > 0 && sh > 0 && width > 0 && height > 0, "empty resize");
    match choose_path(sw, sh, width, height) {
        Path::Copy => src.clone(),
        Path::Fast { ix, iy } => area_fast_f32(src, width, height, ix, iy),
        Path::Table { sx, sy } => {
            let data = area_table(src.data(), sw, sh, width, height, sx, sy);
            FloatImage::from_vec(width, height, data).expect("area table fills width × height")
        }
        Path::Linear => linear_f32_with(src, &linear_xtaps(sw, width), &linear_ytaps(sh, height)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn image(w: usize, h: usize, seed: u64) -> GrayImage {
        crate::image::test_noise(w, h, seed)
    }

    #[test]
    fn paths_follow_opencv_choice() {
        assert_eq!(choose_path(4, 4, 4, 4), Path::Copy);
        assert_eq!(choose_path(8, 6, 4, 3), Path::Fast { ix: 2, iy: 2 });
        assert_eq!(choose_path(9, 4, 3, 4), Path::Fast { ix: 3, iy: 1 });
        assert!(matches!(choose_path(9, 6, 6, 4), Path::Table { .. }));
        assert_eq!(choose_path(9, 6, 18, 4), Path::Linear);
        assert_eq!(choose_path(9, 6, 8, 7), Path::Linear);
    }

    #[test]
    fn two_thirds_table_weights() {
        // 3 → 2: cells [0, 1.5) and [1.5, 3), each 1.5 wide.
        let t = area_tab(3, 2, 1.5);
        let w = 1.0f32 / 1.5;
        let half = (0.5f64 / 1.5) as f32;
        assert_eq!(
            t,
            vec![
                AreaTap {
                    si: 0,
                    di: 0,
                    alpha: w
                },
                AreaTap {
                    si: 1,
                    di: 0,
                    alpha: half
                },
                AreaTap {
                    si: 1,
                    di: 1,
                    alpha: half
                },
                AreaTap {
                    si: 2,
                    di: 1,
                    alpha: w
                },
            ]
        );
    }

    /// Naive twin of the 8-bit 2×2 fast path through the general block path.
    #[test]
    fn half_fast_path_is_not_the_rounded_mean() {
        // (1 + 1 + 0 + 0 + 2) >> 2 = 1, while cvRound(2·0.25) = 0.
        let img = GrayImage::from_vec(2, 2, vec![1, 1, 0, 0]).unwrap();
        assert_eq!(resize_area(&img, 1, 1).data(), &[1]);
        let four = GrayImage::from_vec(4, 1, vec![1, 1, 0, 0]).unwrap();
        assert_eq!(area_fast_u8(&four, 1, 1, 4, 1).data(), &[0]);
    }

    /// Naive twin of the weight-table path: every output pixel as the
    /// separable double sum of its overlap weights, in OpenCV's order.
    fn naive_table(src: &GrayImage, w: usize, h: usize) -> GrayImage {
        let (sw, sh) = (src.width(), src.height());
        let xt = area_tab(sw, w, 1.0 / (w as f64 / sw as f64));
        let yt = area_tab(sh, h, 1.0 / (h as f64 / sh as f64));
        let mut out = GrayImage::filled(w, h, 0);
        for dy in 0..h {
            for dx in 0..w {
                let mut sum = 0f32;
                for (j, ty) in yt.iter().enumerate().filter(|(_, t)| t.di == dy) {
                    let mut b = 0f32;
                    for tx in xt.iter().filter(|t| t.di == dx) {
                        b += src.get(tx.si, ty.si) as f32 * tx.alpha;
                    }
                    // The first row of every output row but the very first is a plain product.
                    if j > 0 && yt[j - 1].di != dy {
                        sum = ty.alpha * b;
                    } else {
                        sum += ty.alpha * b;
                    }
                }
                out.data_mut()[dy * w + dx] = u8::from_f32(sum);
            }
        }
        out
    }

    /// Naive twin of the 2×2 `f32` path: each block gathered pixel by
    /// pixel, summed as `resizeAreaFast_`'s SIMD lanes (the first
    /// `w / 4 · 4` columns) and its scalar tail do.
    fn naive_half_f32(src: &FloatImage, w: usize, h: usize) -> Vec<u32> {
        let vec_end = w / AREA_FAST_F32_LANES * AREA_FAST_F32_LANES;
        let mut out = Vec::new();
        for dy in 0..h {
            for dx in 0..w {
                let q: Vec<f32> = [(0, 0), (1, 0), (0, 1), (1, 1)]
                    .iter()
                    .map(|&(a, b)| src.get(2 * dx + a, 2 * dy + b))
                    .collect();
                let v = if dx < vec_end {
                    ((q[0] + q[1]) + (q[2] + q[3])) * 0.25
                } else {
                    let mut s = 0f32;
                    s += q[0] + q[1] + q[2] + q[3];
                    s * 0.25
                };
                out.push(v.to_bits());
            }
        }
        out
    }

    proptest! {
        /// Values with exact and signed zeros, so that the tail's `0 + …`
        /// (which turns `−0` into `+0`) is exercised.
        #[test]
        fn half_f32_matches_naive(w in 1usize..40, h in 1usize..12,
                                  vals in proptest::collection::vec(
                                      prop_oneof![Just(0.0f32), Just(-0.0f32), -1.0e3f32..1.0e3], 1..64)) {
            let data = (0..4 * w * h).map(|i| vals[i % vals.len()] * (1 + i % 7) as f32).collect();
            let src = FloatImage::from_vec(2 * w, 2 * h, data).unwrap();
            let got: Vec<u32> = resize_area_f32(&src, w, h).data().iter().map(|v| v.to_bits()).collect();
            prop_assert_eq!(got, naive_half_f32(&src, w, h));
        }

        #[test]
        fn table_matches_naive(sw in 1usize..30, sh in 1usize..30, w in 1usize..30, h in 1usize..30, seed in any::<u64>()) {
            let (w, h) = (w.min(sw), h.min(sh));
            prop_assume!(matches!(choose_path(sw, sh, w, h), Path::Table { .. }));
            let src = image(sw, sh, seed);
            prop_assert_eq!(resize_area(&src, w, h), naive_table(&src, w, h));
        }

        #[test]
        fn half_matches_block_mean(w in 1usize..20, h in 1usize..20, seed in any::<u64>()) {
            let src = image(2 * w, 2 * h, seed);
            let got = resize_area(&src, w, h);
            for y in 0..h {
                for x in 0..w {
                    let s: u32 = [(0, 0), (1, 0), (0, 1), (1, 1)].iter()
                        .map(|&(a, b)| src.get(2 * x + a, 2 * y + b) as u32).sum();
                    prop_assert_eq!(got.get(x, y) as u32, (s + 2) / 4);
                }
            }
        }
    }
}
