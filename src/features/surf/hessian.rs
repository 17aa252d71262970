//! SURF step 1: the determinant of the box-filter Hessian, layer by layer.
//!
//! # Algorithm (`surf.cpp`, `fastHessianDetector` and `calcLayerDetAndTrace`; Bay et al. 2008 §3.1–3.3)
//! Octave `o` (0..`n_octaves`) has `n_octave_layers + 2` layers; layer `l`
//! uses box filters of size `(SURF_HAAR_SIZE0 + SURF_HAAR_SIZE_INC·l)·2ᵒ`
//! = `(9 + 6l)·2ᵒ` and samples the image every `2ᵒ` pixels. The filters are
//! the 9×9 approximations of the Gaussian second derivatives,
//!
//! ```text
//! Dxx: [ 0 2 3 7 +1] [ 3 2 6 7 −2] [ 6 2 9 7 +1]        (x₁ y₁ x₂ y₂ w)
//! Dyy: [ 2 0 7 3 +1] [ 2 3 7 6 −2] [ 2 6 7 9 +1]
//! Dxy: [ 1 1 4 4 +1] [ 5 1 8 4 −1] [ 1 5 4 8 −1] [ 5 5 8 8 +1]
//! ```
//!
//! scaled to the layer's size with OpenCV's rounding ([`super::haar`]).
//! For sample `(i, j)` of a layer the filters' top-left corner is at pixel
//! `(j·step, i·step)` and the value is stored at `(i + m, j + m)` with
//! `m = ⌊⌊size/2⌋/step⌋`, so that the stored position is the filter's centre:
//!
//! `det = Dxx·Dyy − 0.81·Dxy²` (in `f32`: `dx·dy − (0.81f·dxy)·dxy`).
//!
//! There are `1 + ⌊(H − size)/step⌋` × `1 + ⌊(W − size)/step⌋` samples; a
//! layer whose filter is larger than the image is left empty. The 0.81 is
//! `w²` for the paper's relative weight `w = 0.9` (eq. 4: the ratio of the
//! Frobenius norms of the Gaussian and box `Dxy` and `Dyy` at σ = 1.2,
//! 0.912…, rounded), which balances the box approximation of `Dxy`.
//!
//! The trace `Dxx + Dyy` (the Laplacian, whose sign becomes `class_id`) is
//! recomputed only at the keypoints that survive ([`trace_sign`]); OpenCV
//! stores it for every sample, which gives the same values.
//!
//! # Differences
//! OpenCV leaves the margin of each layer (where the filter leaves the
//! image) uninitialised and never reads it; here it is zero.

use super::haar::Integral;
use super::haar::{haar_sum, resize_haar_pattern, HaarBox};
use rayon::prelude::*;

/// `SURF_HAAR_SIZE0`: filter size of layer 0 of octave 0.
pub(crate) const SURF_HAAR_SIZE0: i32 = 9;
/// `SURF_HAAR_SIZE_INC`: filter size increment between layers (even, so
/// that the sizes of an octave are all odd and samples align across layers).
pub(crate) const SURF_HAAR_SIZE_INC: i32 = 6;
/// `SAMPLE_STEP0`: sampling step of octave 0, doubled every octave.
pub(crate) const SAMPLE_STEP0: i32 = 1;
/// The weight `0.81f` of `Dxy²` in the determinant (`w² = 0.9²`).
const DET_DXY_WEIGHT: f32 = 0.81;

/// `dx_s` of `calcLayerDetAndTrace`: the 9×9 `Dxx` pattern.
const DX_S: [[i32; 5]; 3] = [[0, 2, 3, 7, 1], [3, 2, 6, 7, -2], [6, 2, 9, 7, 1]];
/// `dy_s`: the 9×9 `Dyy` pattern.
const DY_S: [[i32; 5]; 3] = [[2, 0, 7, 3, 1], [2, 3, 7, 6, -2], [2, 6, 7, 9, 1]];
/// `dxy_s`: the 9×9 `Dxy` pattern.
const DXY_S: [[i32; 5]; 4] = [
    [1, 1, 4, 4, 1],
    [5, 1, 8, 4, -1],
    [1, 5, 4, 8, -1],
    [5, 5, 8, 8, 1],
];

/// Filter size of `layer` in `octave`: `(9 + 6·layer) << octave`.
pub(crate) fn layer_size(octave: usize, layer: usize) -> i32 {
    (SURF_HAAR_SIZE0 + SURF_HAAR_SIZE_INC * layer as i32) << octave
}

/// The three scaled patterns of one filter size.
#[derive(Clone, Copy, Debug)]
pub(crate) struct HessianPatterns {
    dx: [HaarBox; 3],
    dy: [HaarBox; 3],
    dxy: [HaarBox; 4],
}

impl HessianPatterns {
    /// The patterns of filter size `size` on an integral image with rows
    /// of `width_step` entries.
    pub(crate) fn new(size: i32, width_step: usize) -> Self {
        HessianPatterns {
            dx: resize_haar_pattern(&DX_S, 9, size, width_step),
            dy: resize_haar_pattern(&DY_S, 9, size, width_step),
            dxy: resize_haar_pattern(&DXY_S, 9, size, width_step),
        }
    }

    /// `(Dxx, Dyy, Dxy)` of the filter whose top-left corner is at `origin`.
    #[inline(always)]
    pub(crate) fn responses(&self, sum: &[i32], origin: usize) -> (f32, f32, f32) {
        (
            haar_sum(sum, origin, &self.dx),
            haar_sum(sum, origin, &self.dy),
            haar_sum(sum, origin, &self.dxy),
        )
    }
}

/// `det = dx·dy − 0.81f·dxy·dxy`, OpenCV's operation order.
#[inline(always)]
pub(crate) fn determinant(dx: f32, dy: f32, dxy: f32) -> f32 {
    dx * dy - DET_DXY_WEIGHT * dxy * dxy
}

/// One layer of the scale space: its filter size, step and determinants
/// (`rows × cols` = `⌊H/step⌋ × ⌊W/step⌋`, row-major).
#[derive(Clone, Debug)]
pub(crate) struct Layer {
    pub(crate) size: i32,
    pub(crate) step: i32,
    pub(crate) rows: usize,
    pub(crate) cols: usize,
    pub(crate) det: Vec<f32>,
}

impl Layer {
    /// `calcLayerDetAndTrace(sum, size, step, det, trace)` (determinants only).
    pub(crate) fn compute(sum: &Integral, size: i32, step: i32) -> Layer {
        let (h, w) = (sum.rows - 1, sum.cols - 1);
        let (rows, cols) = (h / step as usize, w / step as usize);
        let mut det = vec![0.0f32; rows * cols];
        let layer_fits = size as usize <= h && size as usize <= w;
        if layer_fits && rows > 0 && cols > 0 {
            let p = HessianPatterns::new(size, sum.cols);
            let st = step as usize;
            let samples_i = 1 + (h - size as usize) / st;
            let samples_j = 1 + (w - size as usize) / st;
            let margin = (size as usize / 2) / st;
            det.par_chunks_mut(cols)
                .enumerate()
                .skip(margin)
                .take(samples_i)
                .for_each(|(r, out)| {
                    let i = r - margin;
                    let base = i * st * sum.cols;
                    let out = &mut out[margin..margin + samples_j];
                    if st == 1 {
                        row_det_contiguous(sum.data(), base, &p, out);
                    } else {
                        for (j, d) in out.iter_mut().enumerate() {
                            let (dx, dy, dxy) = p.responses(sum.data(), base + j * st);
                            *d = determinant(dx, dy, dxy);
                        }
                    }
                });
        }
        Layer {
            size,
            step,
            rows,
            cols,
            det,
        }
    }

    /// The determinant at sample `(i, j)`.
    #[inline(always)]
    pub(crate) fn at(&self, i: usize, j: usize) -> f32 {
        self.det[i * self.cols + j]
    }
}

/// Samples per block of [`row_det_contiguous`] (its accumulators stay in L1).
const ROW_BLOCK: usize = 256;

/// Determinants of `out.len()` consecutive samples (step 1) of one row
/// whose first filter origin is `base`: the same operations as
/// [`HessianPatterns::responses`] per sample, reordered box by box over a
/// block of samples so that they vectorise (each sample's `f64` sum still
/// adds its boxes in pattern order). AVX2 when the CPU has it (no FMA).
fn row_det_contiguous(sum: &[i32], base: usize, p: &HessianPatterns, out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if crate::image::simd::avx2() {
        // SAFETY: `simd::avx2()` checked that the CPU supports AVX2.
        return unsafe { row_det_contiguous_avx2(sum, base, p, out) };
    }
    row_det_contiguous_body(sum, base, p, out)
}

/// [`row_det_contiguous_body`] compiled for AVX2 (no FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn row_det_contiguous_avx2(sum: &[i32], base: usize, p: &HessianPatterns, out: &mut [f32]) {
    row_det_contiguous_body(sum, base, p, out)
}

#[inline(always)]
fn row_det_contiguous_body(sum: &[i32], base: usize, p: &HessianPatterns, out: &mut [f32]) {
    let mut acc = [[0.0f64; ROW_BLOCK]; 3];
    for (block, out) in out.chunks_mut(ROW_BLOCK).enumerate() {
        let n = out.len();
        let origin = base + block * ROW_BLOCK;
        for (a, boxes) in acc.iter_mut().zip([&p.dx[..], &p.dy[..], &p.dxy[..]]) {
            let a = &mut a[..n];
            a.fill(0.0);
            for b in boxes {
                let s0 = &sum[origin + b.p0..][..n];
                let s1 = &sum[origin + b.p1..][..n];
                let s2 = &sum[origin + b.p2..][..n];
                let s3 = &sum[origin + b.p3..][..n];
                for j in 0..n {
                    let v = s0[j]
                        .wrapping_add(s3[j])
                        .wrapping_sub(s1[j])
                        .wrapping_sub(s2[j]);
                    a[j] += (v as f32 * b.w) as f64;
                }
            }
        }
        for (j, d) in out.iter_mut().enumerate() {
            *d = determinant(acc[0][j] as f32, acc[1][j] as f32, acc[2][j] as f32);
        }
    }
}

/// Sign of the trace `Dxx + Dyy` at the filter of `size` whose top-left
/// corner is pixel `(x, y)`: `(t > 0) − (t < 0)`, OpenCV's `class_id`.
pub(crate) fn trace_sign(sum: &Integral, size: i32, x: usize, y: usize) -> i32 {
    let p = HessianPatterns::new(size, sum.cols);
    let (dx, dy, _) = p.responses(sum.data(), y * sum.cols + x);
    let t = dx + dy;
    (t > 0.0) as i32 - (t < 0.0) as i32
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Naive twin of [`Layer::compute`]: every stored sample computed on
    /// its own from OpenCV's indexing, `f64` box sums written out.
    fn naive_layer(sum: &Integral, size: i32, step: i32) -> Vec<f32> {
        let (h, w) = (sum.rows - 1, sum.cols - 1);
        let (rows, cols) = (h / step as usize, w / step as usize);
        let mut det = vec![0.0f32; rows * cols];
        if size as usize > h || size as usize > w {
            return det;
        }
        let ratio = size as f32 / 9.0;
        let boxes = |pat: &[[i32; 5]]| -> Vec<(i32, i32, i32, i32, f32)> {
            pat.iter()
                .map(|b| {
                    let r = |c: i32| (ratio * c as f32).round_ties_even() as i32;
                    let (x1, y1, x2, y2) = (r(b[0]), r(b[1]), r(b[2]), r(b[3]));
                    (
                        x1,
                        y1,
                        x2,
                        y2,
                        b[4] as f32 / ((x2 - x1) as f32 * (y2 - y1) as f32),
                    )
                })
                .collect()
        };
        let s = |x: i32, y: i32| sum.data()[y as usize * sum.cols + x as usize];
        let apply = |bx: &[(i32, i32, i32, i32, f32)], x0: i32, y0: i32| -> f32 {
            let mut d = 0.0f64;
            for &(x1, y1, x2, y2, wt) in bx {
                let v = s(x0 + x1, y0 + y1) + s(x0 + x2, y0 + y2)
                    - s(x0 + x1, y0 + y2)
                    - s(x0 + x2, y0 + y1);
                d += (v as f32 * wt) as f64;
            }
            d as f32
        };
        let (bx, by, bxy) = (boxes(&DX_S), boxes(&DY_S), boxes(&DXY_S));
        let margin = (size / 2) / step;
        for i in 0..1 + (h as i32 - size) / step {
            for j in 0..1 + (w as i32 - size) / step {
                let (x0, y0) = (j * step, i * step);
                let (dx, dy, dxy) = (apply(&bx, x0, y0), apply(&by, x0, y0), apply(&bxy, x0, y0));
                det[((i + margin) as usize) * cols + (j + margin) as usize] =
                    dx * dy - 0.81f32 * dxy * dxy;
            }
        }
        det
    }

    fn pseudo_random_image(w: usize, h: usize, seed: u64) -> crate::image::GrayImage {
        crate::image::test_noise(w, h, seed)
    }

    #[test]
    fn sizes_follow_the_octave_schedule() {
        assert_eq!(layer_size(0, 0), 9);
        assert_eq!(layer_size(0, 3), 27);
        assert_eq!(layer_size(1, 1), 30);
        assert_eq!(layer_size(3, 4), 264);
    }

    proptest::proptest! {
        #[test]
        fn layer_matches_naive(w in 1usize..60, h in 1usize..60, octave in 0usize..3,
                               layer in 0usize..5, seed in proptest::prelude::any::<u64>()) {
            let img = pseudo_random_image(w, h, seed);
            let sum = Integral::new(&img);
            let size = layer_size(octave, layer);
            let step = SAMPLE_STEP0 << octave;
            let got = Layer::compute(&sum, size, step);
            proptest::prop_assert_eq!(got.det, naive_layer(&sum, size, step));
        }
    }
}
