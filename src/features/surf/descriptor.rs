//! SURF step 6: the descriptor, 4×4 cells of summed Haar responses.
//!
//! # Algorithm (`surf.cpp`, `SURFInvoker::operator()`; Bay et al. 2008 §4.2)
//! With `s = size·1.2f/9.0f` and the orientation θ:
//! 1. **Window.** A square of `win = (int)(21·s)` pixels (`PATCH_SZ + 1 =
//!    21` cells of side `s`), centred on the keypoint and rotated by θ, is
//!    resampled from the image. Its row `i` starts at
//!    `start + i·(sin, cos)` and steps by `(cos, −sin)` along the row, with
//!    `sin = −sinf(θ·π/180)`, `cos = cosf(θ·π/180)` and `start = c +
//!    o·(cos + sin, cos − sin)`, `o = −(win − 1)/2`; the start is advanced
//!    in `f32`, the position along a row in `f64` (as OpenCV declares them).
//!    A position `(px, py)` with `0 ≤ ⌊px⌋ < W − 1` and `0 ≤ ⌊py⌋ < H − 1`
//!    is interpolated bilinearly, `cvRound(p₀₀(1−a)(1−b) + p₀₁a(1−b) +
//!    p₁₀(1−a)b + p₁₁ab)` in `f32`; any other takes the nearest pixel,
//!    clamped to the image. With `upright` the window is not rotated:
//!    pixel `(x₀ + i, y₀ − j)` lands at row `i`, column `j` (the window is
//!    stored transposed and flipped, matching θ = 270° of the rotated path),
//!    `x₀ = cvRound(cx + o)`, `y₀ = cvRound(cy − o)`, clamped to the image
//!    (sampling: [`super::window`]).
//! 2. **Resize** to 21×21 with `INTER_AREA` (so each pixel covers `s`).
//! 3. **Gradients** on the 20×20 grid of 2×2 blocks: `dx = (P[i][j+1] −
//!    P[i][j] + P[i+1][j+1] − P[i+1][j])·w`, `dy = (P[i+1][j] − P[i][j] +
//!    P[i+1][j+1] − P[i][j+1])·w`, the integer difference times the weight
//!    `w = G(i)·G(j)`, `G = getGaussianKernel(20, SURF_DESC_SIGMA = 3.3f, CV_32F)`
//!    (σ is the `float` 3.3, i.e. 3.2999999523…).
//! 4. **Cells.** Each of the 4×4 cells of 5×5 gradients gives `(Σdx, Σdy,
//!    Σ|dx|, Σ|dy|)`, summed in `f32` in raster order; with `extended`,
//!    eight values: `Σdx, Σ|dx|` split by the sign of `dy` (`dy ≥ 0` first)
//!    and `Σdy, Σ|dy|` split by the sign of `dx`.
//! 5. **Normalisation** to unit length: `‖v‖²` accumulates the `f32`
//!    squares in `f64`, and every value is multiplied by
//!    `(float)(1/(sqrt(‖v‖²) + FLT_EPSILON))`.

use super::window::{sample_rotated, sample_upright};
use crate::image::kernel::gaussian_kernel_f32;
use crate::image::resize_area::resize_area;
use crate::image::GrayImage;

/// `PATCH_SZ`: gradient samples per side of the descriptor window.
pub(crate) const PATCH_SZ: usize = 20;
/// `SURF_DESC_SIGMA = 3.3f`: σ of the gradient weights, in samples. It is
/// a `float` constant, so `getGaussianKernel` receives `(double)3.3f` =
/// 3.2999999523…, whose taps differ from those of σ = 3.3 in the last bit.
const SURF_DESC_SIGMA: f32 = 3.3;
/// Cells per side of the descriptor grid.
const CELLS: usize = 4;
/// Gradient samples per cell side (`PATCH_SZ / CELLS`).
const CELL_SZ: usize = PATCH_SZ / CELLS;
/// Length of the standard descriptor (4 values per cell).
pub(crate) const SURF_DESC_LEN: usize = 64;
/// Length of the extended descriptor (8 values per cell).
pub(crate) const SURF_DESC_LEN_EXTENDED: usize = 128;

/// The gradient weights `DW[i·20 + j] = G(i)·G(j)`, built once.
pub(crate) fn descriptor_weights() -> Vec<f32> {
    let g = gaussian_kernel_f32(PATCH_SZ, SURF_DESC_SIGMA as f64)
        .expect("a positive σ always gives a kernel");
    let mut dw = Vec::with_capacity(PATCH_SZ * PATCH_SZ);
    for gi in &g {
        for gj in &g {
            dw.push(gi * gj);
        }
    }
    dw
}

/// `(int)(21·s)`: the side of the sampled window.
pub(crate) fn window_size(s: f32) -> usize {
    ((PATCH_SZ + 1) as f32 * s) as usize
}

/// Per-thread buffers of [`describe`].
#[derive(Default)]
pub(crate) struct DescScratch {
    window: Vec<u8>,
}

/// How the window is sampled.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Rotation {
    /// Rotated by the keypoint's angle, in degrees.
    Angle(f32),
    /// `upright`: axis-aligned integer sampling.
    Upright,
}

/// The descriptor of the keypoint at `(cx, cy)` with scale `s`, written to
/// `out` (64 or, with `extended`, 128 values). `win` ≥ 1 is
/// [`window_size`]`(s)`.
pub(crate) fn describe(
    img: &GrayImage,
    (cx, cy): (f32, f32),
    win: usize,
    rotation: Rotation,
    dw: &[f32],
    scratch: &mut DescScratch,
    out: &mut [f32],
) {
    scratch.window.clear();
    scratch.window.resize(win * win, 0);
    match rotation {
        Rotation::Angle(angle) => sample_rotated(img, (cx, cy), win, angle, &mut scratch.window),
        Rotation::Upright => sample_upright(img, (cx, cy), win, &mut scratch.window),
    }
    let window = GrayImage::from_vec(win, win, std::mem::take(&mut scratch.window))
        .expect("the window holds win² pixels");
    let patch = resize_area(&window, PATCH_SZ + 1, PATCH_SZ + 1);
    scratch.window = window.into_vec();
    let p = patch.data();
    let stride = PATCH_SZ + 1;
    let mut dx = [0.0f32; PATCH_SZ * PATCH_SZ];
    let mut dy = [0.0f32; PATCH_SZ * PATCH_SZ];
    for i in 0..PATCH_SZ {
        for j in 0..PATCH_SZ {
            let (a, b) = (p[i * stride + j] as i32, p[i * stride + j + 1] as i32);
            let (c, d) = (
                p[(i + 1) * stride + j] as i32,
                p[(i + 1) * stride + j + 1] as i32,
            );
            let w = dw[i * PATCH_SZ + j];
            dx[i * PATCH_SZ + j] = (b - a + d - c) as f32 * w;
            dy[i * PATCH_SZ + j] = (c - a + d - b) as f32 * w;
        }
    }
    let extended = out.len() == SURF_DESC_LEN_EXTENDED;
    out.fill(0.0);
    let mut square_mag = 0.0f64;
    let per_cell = if extended { 8 } else { 4 };
    for ci in 0..CELLS {
        for cj in 0..CELLS {
            let v = &mut out[(ci * CELLS + cj) * per_cell..][..per_cell];
            for y in ci * CELL_SZ..(ci + 1) * CELL_SZ {
                for x in cj * CELL_SZ..(cj + 1) * CELL_SZ {
                    let (tx, ty) = (dx[y * PATCH_SZ + x], dy[y * PATCH_SZ + x]);
                    if extended {
                        if ty >= 0.0 {
                            v[0] += tx;
                            v[1] += tx.abs();
                        } else {
                            v[2] += tx;
                            v[3] += tx.abs();
                        }
                        if tx >= 0.0 {
                            v[4] += ty;
                            v[5] += ty.abs();
                        } else {
                            v[6] += ty;
                            v[7] += ty.abs();
                        }
                    } else {
                        v[0] += tx;
                        v[1] += ty;
                        v[2] += tx.abs();
                        v[3] += ty.abs();
                    }
                }
            }
            for &e in v.iter() {
                square_mag += (e * e) as f64;
            }
        }
    }
    let scale = (1.0 / (square_mag.sqrt() + f32::EPSILON as f64)) as f32;
    for e in out.iter_mut() {
        *e *= scale;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_are_a_separable_gaussian() {
        let dw = descriptor_weights();
        assert_eq!(dw.len(), 400);
        // Even length: the four central weights are equal and largest.
        assert_eq!(dw[9 * 20 + 9], dw[10 * 20 + 10]);
        assert_eq!(dw[9 * 20 + 10], dw[10 * 20 + 9]);
        assert!(dw.iter().all(|&v| v <= dw[9 * 20 + 9]));
    }

    #[test]
    fn a_flat_window_gives_a_zero_descriptor() {
        let img = GrayImage::filled(100, 100, 77);
        let mut out = [1.0f32; SURF_DESC_LEN];
        let dw = descriptor_weights();
        let mut s = DescScratch::default();
        describe(
            &img,
            (50.0, 50.0),
            42,
            Rotation::Angle(33.0),
            &dw,
            &mut s,
            &mut out,
        );
        assert!(out.iter().all(|&v| v == 0.0));
    }
}
