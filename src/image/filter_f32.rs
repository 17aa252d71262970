//! Separable Gaussian filtering of `f32` images, summed in the order of
//! OpenCV's portable `sepFilter2D` path (`GaussianBlur` on `CV_32F`).
//!
//! # Algorithm (`imgproc/src/filter.simd.hpp`, OpenCV 4.10)
//! For a symmetric kernel of odd length `n = 2r + 1`, with every pixel
//! outside the image taken from `BORDER_REFLECT_101` (`gfedcb|abcdefgh|gfedcba`):
//! 1. rows, `n > 5` (`RowFilter<float, float, RowVec_32f>`):
//!    `R(x) = Σₖ kxₖ·S(x − r + k)`, summed in increasing `k`;
//! 2. rows, `n ≤ 5` (`SymmRowSmallFilter`, `SymmRowSmallVec_32f`):
//!    `R(x) = kx'₀·S(x) + (S(x−1) + S(x+1))·kx'₁ [+ (S(x−2) + S(x+2))·kx'₂]`,
//!    with `kx'` indexed from the kernel centre;
//! 3. columns (`SymmColumnFilter`, `SymmColumnVec_32f`):
//!    `D(y) = ky'₀·R(y) + Σ_{k=1..r} ky'ₖ·(R(y+k) + R(y−k))`, increasing `k`.
//!
//! Every `a·b + c` is a multiply then an add: OpenCV's baseline build (the
//! `setUseOptimized(False)` path, and any build without AVX2/FMA) does not
//! fuse them, and neither does this module, so x86_64 and aarch64 agree.
//! The per-lane SIMD code in OpenCV performs the same operations in the same
//! order as its scalar tails, so one scalar formula describes both.
//!
//! [`gaussian_blur_f32`] adds `GaussianBlur`'s kernel choice: automatic size
//! `cvRound(σ·4·2 + 1) | 1` for float images, `getGaussianKernel(n, σ,
//! CV_32F)` taps, and a length-1 kernel along an axis of length 1.
//!
//! # Performance
//! The two passes are fused per band of output rows: every source row of
//! the band (and of its `2r`-row halo) is row-filtered once into a ring of
//! the `2r + 1` rows the column kernel spans, and each output row is the
//! column pass over that ring, so the row-filtered image is never stored
//! whole and stays in the cache between the passes. On one thread the
//! image is one band, written row by row into fresh capacity (no zero-fill
//! first); with more threads, bands (4 per thread) run in parallel with
//! rayon. Both passes accumulate blocks of 64 outputs (128 in the AVX-512
//! build) in registers over all taps: independent adds, which the compiler
//! vectorises (SSE, AVX2, AVX-512). On x86_64 AVX2 and AVX-512 builds of
//! the same loops are chosen at run time (no FMA: the same operations, so
//! the same bits). For aarch64 LLVM leaves most of the row pass's adds
//! scalar, so both passes have NEON builds of their own (`neon` below, the
//! same operations per output; `VPR_FORCE_SCALAR=1` runs the portable
//! loops). The result does not depend on the number of threads or bands.

use super::border::{border_interpolate, BorderMode};
use super::float::FloatImage;
use super::kernel::{gaussian_kernel_f32, gaussian_ksize};
use rayon::prelude::*;

pub use super::sep_filter::sep_filter2d;

/// Longest row kernel OpenCV filters with the folded small-kernel formula.
const SMALL_ROW_KSIZE: usize = 5;

/// `GaussianBlur(src, dst, Size(), σ, σ, BORDER_REFLECT_101)` on an `f32`
/// image (OpenCV's default border).
///
/// # Panics
/// If `sigma` is not positive and finite.
pub fn gaussian_blur_f32(src: &FloatImage, sigma: f64) -> FloatImage {
    assert!(sigma > 0.0 && sigma.is_finite(), "sigma must be positive");
    let n = gaussian_ksize(sigma, false);
    let kernel = gaussian_kernel_f32(n, sigma).expect("positive sigma gives a kernel");
    // GaussianBlur shrinks the kernel to 1 along an axis of length 1.
    let one = [1.0f32];
    let kx: &[f32] = if src.width() == 1 { &one } else { &kernel };
    let ky: &[f32] = if src.height() == 1 { &one } else { &kernel };
    if kx.len() == 1 && ky.len() == 1 {
        return src.clone();
    }
    sep_filter_symm_f32(src, kx, ky)
}

/// `sepFilter2D(src, dst, CV_32F, kx, ky, Point(-1,-1), 0,
/// BORDER_REFLECT_101)` for symmetric odd-length kernels.
///
/// # Panics
/// If a kernel is empty, of even length or not symmetric.
pub fn sep_filter_symm_f32(src: &FloatImage, kx: &[f32], ky: &[f32]) -> FloatImage {
    for k in [kx, ky] {
        assert!(k.len() % 2 == 1, "kernel length must be odd");
        assert!(
            (0..k.len()).all(|i| k[i] == k[k.len() - 1 - i]),
            "kernel must be symmetric"
        );
    }
    let (w, h) = (src.width(), src.height());
    if w == 0 || h == 0 {
        return src.clone();
    }
    let r = ky.len() / 2;
    let threads = rayon::current_num_threads();
    if threads == 1 || h < 16 * r.max(1) {
        // One band, written row by row into fresh capacity: no zero-fill
        // of the output first.
        let mut data = Vec::with_capacity(w * h);
        filter_band(src, kx, ky, 0..h, |row| data.extend_from_slice(row));
        return FloatImage::from_vec(w, h, data).expect("every row was written");
    }
    // One band per task; bands only split the work (every output is
    // computed the same way in any band), so their number, which follows
    // the pool size, changes no bit. Each band re-filters the 2r rows of
    // its halo, so bands are kept much taller than the kernel.
    let band_rows = h.div_ceil((threads * 4).min(h / (8 * r).max(1)));
    let mut out = FloatImage::filled(w, h, 0.0);
    out.data_mut()
        .par_chunks_mut(w * band_rows)
        .enumerate()
        .for_each(|(band, out)| {
            let (y0, n) = (band * band_rows, out.len() / w);
            let mut rows = out.chunks_exact_mut(w);
            filter_band(src, kx, ky, y0..y0 + n, |row| {
                rows.next().expect("one slot per row").copy_from_slice(row)
            });
        });
    out
}

/// Output rows `rows` of the separable symmetric filter, passed to `emit`
/// in order (the ring is kept by [`fused_rows`]).
fn filter_band(
    src: &FloatImage,
    kx: &[f32],
    ky: &[f32],
    rows: std::ops::Range<usize>,
    mut emit: impl FnMut(&[f32]),
) {
    let (rx, ry) = (kx.len() / 2, ky.len() / 2);
    let mut dst = vec![0.0f32; src.width()];
    let kc = &ky[ry..];
    #[cfg(target_arch = "x86_64")]
    let (avx512, avx2) = (super::simd::avx512(), super::simd::avx2());
    let row_pass = |ext: &[f32], dst: &mut [f32]| {
        if kx.len() <= SMALL_ROW_KSIZE {
            row_small(ext, kx, dst);
        } else {
            row_general(ext, kx, dst);
        }
    };
    let column_pass = |window: &[&[f32]]| {
        let dst = &mut dst[..];
        let below: Vec<&[f32]> = window[ry + 1..].to_vec();
        let above: Vec<&[f32]> = window[..ry].iter().rev().copied().collect();
        let centre = window[ry];
        #[cfg(target_arch = "x86_64")]
        if avx512 {
            // SAFETY: `avx512()` checked that the CPU supports AVX-512F.
            unsafe { column_row_avx512(centre, &below, &above, kc, dst, 0) };
            return emit(dst);
        }
        #[cfg(target_arch = "x86_64")]
        if avx2 {
            // SAFETY: `avx2()` checked that the CPU supports AVX2.
            unsafe { column_row_avx2(centre, &below, &above, kc, dst, 0) };
            return emit(dst);
        }
        #[cfg(target_arch = "aarch64")]
        if super::simd::neon() {
            neon::column_row(centre, &below, &above, kc, dst);
            return emit(dst);
        }
        column_row_body::<BLOCK>(centre, &below, &above, kc, dst, 0);
        emit(dst);
    };
    fused_rows(
        src,
        (rx, ry),
        BorderMode::Reflect101,
        rows,
        row_pass,
        column_pass,
    );
}

/// The ring of a fused separable filter, shared by every separable filter
/// of `image`: output rows `rows` are computed in order.
///
/// Each source row (rows outside the image taken from `border`) is
/// extended by `rx` columns either side (also from `border`) and
/// row-filtered once, by `row_pass(ext, dst)`, into a ring of the
/// `2ry + 1` rows the column kernel spans; `column_pass(window)` then
/// computes (and stores) each output row `y` from `window`, the row-filtered rows
/// `y − ry ..= y + ry` in order (a reflected row is filtered again, to the
/// same bits). The row-filtered image is never stored whole, so it stays in
/// the cache between the two passes, and nothing is zero-filled per call
/// beyond the ring.
///
/// # Panics
/// With [`BorderMode::Constant`] (it has no source row to take), or an
/// empty `src`.
pub(crate) fn fused_rows(
    src: &FloatImage,
    (rx, ry): (usize, usize),
    border: BorderMode,
    rows: std::ops::Range<usize>,
    mut row_pass: impl FnMut(&[f32], &mut [f32]),
    mut column_pass: impl FnMut(&[&[f32]]),
) {
    let img = (src.data(), src.width(), src.height());
    let mut ring = RowRing::new(img, (rx, ry), border, rows.start, &mut row_pass);
    for _ in rows {
        ring.advance(&mut row_pass);
        let window: Vec<&[f32]> = (0..=2 * ry).map(|o| ring.window_row(o)).collect();
        column_pass(&window);
    }
}

/// The row ring of [`fused_rows`] as a value, for callers that interleave
/// several filters row by row (each output row of one is consumed before
/// the next is computed): `advance` row-filters the one new source row the
/// next output row needs, and `window_row(o)` is then its window row
/// `y − ry + o`.
pub(crate) struct RowRing<'a> {
    src: &'a [f32],
    width: usize,
    height: usize,
    rx: usize,
    ry: usize,
    border: BorderMode,
    ring: Vec<f32>,
    ext: Vec<f32>,
    /// Source column of every column of the extended row `[−rx, w + rx)`.
    xtab: Vec<usize>,
    /// The first output row.
    y0: usize,
    /// The next output row.
    y: usize,
}

impl<'a> RowRing<'a> {
    /// A ring for output rows from `y0` on, of the row-major `(data, width,
    /// height)` image, with the `2ry` window rows before `y0`'s last already
    /// row-filtered.
    ///
    /// # Panics
    /// With [`BorderMode::Constant`], or an empty image.
    pub(crate) fn new(
        (src, width, height): (&'a [f32], usize, usize),
        (rx, ry): (usize, usize),
        border: BorderMode,
        y0: usize,
        row_pass: &mut impl FnMut(&[f32], &mut [f32]),
    ) -> Self {
        let span = 2 * ry + 1;
        let xtab = (0..width + 2 * rx)
            .map(|i| interp(i as isize - rx as isize, width, border))
            .collect();
        let mut ring = RowRing {
            src,
            width,
            height,
            rx,
            ry,
            border,
            ring: vec![0.0f32; span * width],
            ext: vec![0.0f32; (width + 2 * rx).max(6 * rx)],
            xtab,
            y0,
            y: y0,
        };
        let top = y0 as isize - ry as isize;
        for y in top..y0 as isize + ry as isize {
            ring.filter_row(y, row_pass);
        }
        ring
    }

    /// Ring slot of virtual row `y` (any integer ≥ `y0 − ry`).
    #[inline]
    fn slot(&self, y: isize) -> usize {
        (y - self.y0 as isize + self.ry as isize) as usize % (2 * self.ry + 1)
    }

    /// Row-filters virtual source row `y` into its slot.
    ///
    /// `row_pass(ext, dst)` computes `dst[x]` from `ext[x ..= x + 2rx]`
    /// alone, so it can be run on pieces of the row: the columns
    /// `rx..w − rx` straight from the source row (no copy), and the `rx`
    /// columns at either end from the `3rx` extended values around them.
    /// Rows narrower than `2rx` are extended whole.
    fn filter_row(&mut self, y: isize, row_pass: &mut impl FnMut(&[f32], &mut [f32])) {
        let (w, rx) = (self.width, self.rx);
        let sy = interp(y, self.height, self.border);
        let srow = &self.src[sy * w..(sy + 1) * w];
        let slot = self.slot(y);
        let dst = &mut self.ring[slot * w..(slot + 1) * w];
        if w < 2 * rx {
            self.ext[rx..rx + w].copy_from_slice(srow);
            for i in (0..rx).chain(rx + w..w + 2 * rx) {
                self.ext[i] = srow[self.xtab[i]];
            }
            return row_pass(&self.ext, dst);
        }
        if w > 2 * rx {
            row_pass(srow, &mut dst[rx..w - rx]);
        }
        if rx > 0 {
            let (left, right) = self.ext.split_at_mut(3 * rx);
            for (i, v) in left.iter_mut().enumerate() {
                *v = srow[self.xtab[i]];
            }
            for (i, v) in right[..3 * rx].iter_mut().enumerate() {
                *v = srow[self.xtab[w - rx + i]];
            }
            row_pass(left, &mut dst[..rx]);
            row_pass(&right[..3 * rx], &mut dst[w - rx..]);
        }
    }

    /// Moves to the next output row: row-filters the last row of its window.
    pub(crate) fn advance(&mut self, row_pass: &mut impl FnMut(&[f32], &mut [f32])) {
        let y = self.y as isize;
        self.filter_row(y + self.ry as isize, row_pass);
        self.y += 1;
    }

    /// The ring and the slot of window row 0 of the output row last
    /// advanced to: window row `o` is ring row `(first + o) mod span`.
    pub(crate) fn window(&self) -> (&[f32], usize, usize) {
        let first = self.slot(self.y as isize - 1 - self.ry as isize);
        (&self.ring, first, 2 * self.ry + 1)
    }

    /// Row `y − ry + o` of the window of the output row `y` last advanced to.
    #[inline]
    pub(crate) fn window_row(&self, o: usize) -> &[f32] {
        let v = self.y as isize - 1 - self.ry as isize + o as isize;
        let s = self.slot(v);
        &self.ring[s * self.width..(s + 1) * self.width]
    }
}

/// The source index of position `p` on an axis of `len` under `border`.
fn interp(p: isize, len: usize, border: BorderMode) -> usize {
    border_interpolate(p, len, border).expect("a border with a source pixel")
}

/// Pixels accumulated together in registers by the blocked loops: every
/// tap adds into `BLOCK` independent sums, so the adds of one tap do not
/// wait for those of the previous tap (the loops are bound by the latency
/// of the add chain otherwise). 64 fills 4 AVX-512, 8 AVX2 or 16 NEON
/// registers; the AVX-512 build uses twice as many.
const BLOCK: usize = 64;
/// [`BLOCK`] of the AVX-512 builds.
#[cfg(target_arch = "x86_64")]
const BLOCK_AVX512: usize = 128;
/// The narrower block that finishes a row before the scalar tail.
const TAIL_BLOCK: usize = 16;

/// `R(x) = Σₖ kₖ·ext(x + k)` in increasing `k` (`RowVec_32f`).
///
/// Blocks of `B` outputs (then of [`TAIL_BLOCK`]) are accumulated in
/// registers over all taps (the compiler turns the fixed-size inner loops
/// into vector code); the order of operations per output is the same as the
/// plain loop's, so the block size changes no bit.
#[inline(always)]
fn row_general_body<const B: usize>(ext: &[f32], k: &[f32], dst: &mut [f32]) {
    let w = dst.len();
    let full = w / B * B;
    row_general_blocks::<B>(ext, k, &mut dst[..full], 0);
    let part = full + (w - full) / TAIL_BLOCK * TAIL_BLOCK;
    row_general_blocks::<TAIL_BLOCK>(ext, k, &mut dst[full..part], full);
    if part < w && w >= TAIL_BLOCK {
        // The last few outputs as one block ending at the row's end: it
        // recomputes some outputs already written, with the same
        // operations, so the same bits (a vector block instead of a
        // scalar loop over every tap).
        row_general_blocks::<TAIL_BLOCK>(ext, k, &mut dst[w - TAIL_BLOCK..], w - TAIL_BLOCK);
        return;
    }
    for x in part..w {
        let mut s = ext[x] * k[0];
        for (i, &ki) in k.iter().enumerate().skip(1) {
            s += ext[x + i] * ki;
        }
        dst[x] = s;
    }
}

/// Row outputs `x0 .. x0 + dst.len()` (a multiple of `B`) in blocks of `B`.
#[inline(always)]
fn row_general_blocks<const B: usize>(ext: &[f32], k: &[f32], dst: &mut [f32], x0: usize) {
    let n = k.len();
    for (b, out) in dst.chunks_exact_mut(B).enumerate() {
        let xb = x0 + b * B;
        let mut acc = [0.0f32; B];
        let e = &ext[xb..xb + B + n - 1];
        for (a, &v) in acc.iter_mut().zip(&e[..B]) {
            *a = v * k[0];
        }
        for (i, &ki) in k.iter().enumerate().skip(1) {
            for (a, &v) in acc.iter_mut().zip(&e[i..i + B]) {
                *a += v * ki;
            }
        }
        out.copy_from_slice(&acc);
    }
}

/// [`row_general_body`] compiled for AVX2 (8 lanes; still no FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn row_general_avx2(ext: &[f32], k: &[f32], dst: &mut [f32]) {
    row_general_body::<BLOCK>(ext, k, dst)
}

/// [`row_general_body`] compiled for AVX-512 (16 lanes, one register per
/// block; still no FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn row_general_avx512(ext: &[f32], k: &[f32], dst: &mut [f32]) {
    row_general_body::<BLOCK_AVX512>(ext, k, dst)
}

/// Dispatches [`row_general_body`] to the widest vector unit available;
/// every variant gives the same bits.
#[inline]
fn row_general(ext: &[f32], k: &[f32], dst: &mut [f32]) {
    #[cfg(target_arch = "aarch64")]
    if super::simd::neon() {
        return neon::row_general(ext, k, dst);
    }
    #[cfg(target_arch = "x86_64")]
    if super::simd::avx512() {
        // SAFETY: `avx512()` checked that the CPU supports AVX-512F.
        return unsafe { row_general_avx512(ext, k, dst) };
    }
    #[cfg(target_arch = "x86_64")]
    if super::simd::avx2() {
        // SAFETY: `avx2()` checked that the CPU supports AVX2.
        return unsafe { row_general_avx2(ext, k, dst) };
    }
    row_general_body::<BLOCK>(ext, k, dst)
}

/// The folded small-kernel row formula (`SymmRowSmallVec_32f`): centre
/// first, then each symmetric pair summed before it is weighted.
#[inline]
fn row_small(ext: &[f32], k: &[f32], dst: &mut [f32]) {
    let r = k.len() / 2;
    let w = dst.len();
    let kc = &k[r..];
    for (d, &e) in dst.iter_mut().zip(&ext[r..r + w]) {
        *d = e * kc[0];
    }
    for j in 1..=r {
        let (lo, hi) = (&ext[r - j..r - j + w], &ext[r + j..r + j + w]);
        for ((d, &a), &b) in dst.iter_mut().zip(lo).zip(hi) {
            *d += (a + b) * kc[j];
        }
    }
}

/// One output row of the column pass: `D = ky'₀·R(y) + Σ ky'ⱼ·(R(y+j) + R(y−j))`.
/// `above[j − 1]` is row `y − j`, `below[j − 1]` row `y + j`; `dst` holds
/// the output columns `x0 .. x0 + dst.len()`. Blocked as
/// [`row_general_body`] (same bits for any block size).
#[inline(always)]
fn column_row_body<const B: usize>(
    centre: &[f32],
    below: &[&[f32]],
    above: &[&[f32]],
    kc: &[f32],
    dst: &mut [f32],
    x0: usize,
) {
    let w = dst.len();
    let full = w / B * B;
    column_row_blocks::<B>(centre, below, above, kc, &mut dst[..full], x0);
    let part = full + (w - full) / TAIL_BLOCK * TAIL_BLOCK;
    column_row_blocks::<TAIL_BLOCK>(centre, below, above, kc, &mut dst[full..part], x0 + full);
    if part < w && w >= TAIL_BLOCK {
        // One overlapping block ending at the row's end, as in
        // `row_general_body`: the same operations per output.
        let last = w - TAIL_BLOCK;
        column_row_blocks::<TAIL_BLOCK>(centre, below, above, kc, &mut dst[last..], x0 + last);
        return;
    }
    for (x, d) in (x0 + part..).zip(&mut dst[part..]) {
        let mut s = centre[x] * kc[0];
        for ((p, q), &kj) in below.iter().zip(above).zip(&kc[1..]) {
            s += (p[x] + q[x]) * kj;
        }
        *d = s;
    }
}

/// Column outputs `x0 .. x0 + dst.len()` (a multiple of `B`) in blocks of `B`.
#[inline(always)]
fn column_row_blocks<const B: usize>(
    centre: &[f32],
    below: &[&[f32]],
    above: &[&[f32]],
    kc: &[f32],
    dst: &mut [f32],
    x0: usize,
) {
    for (b, out) in dst.chunks_exact_mut(B).enumerate() {
        let xb = x0 + b * B;
        let mut acc = [0.0f32; B];
        for (a, &v) in acc.iter_mut().zip(&centre[xb..xb + B]) {
            *a = v * kc[0];
        }
        for ((p, q), &kj) in below.iter().zip(above).zip(&kc[1..]) {
            let (p, q) = (&p[xb..xb + B], &q[xb..xb + B]);
            for ((a, &u), &v) in acc.iter_mut().zip(p).zip(q) {
                *a += (u + v) * kj;
            }
        }
        out.copy_from_slice(&acc);
    }
}

/// [`column_row_body`] compiled for AVX2 (8 lanes; still no FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn column_row_avx2(
    centre: &[f32],
    below: &[&[f32]],
    above: &[&[f32]],
    kc: &[f32],
    dst: &mut [f32],
    x0: usize,
) {
    column_row_body::<BLOCK>(centre, below, above, kc, dst, x0)
}

/// [`column_row_body`] compiled for AVX-512 (16 lanes; still no FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn column_row_avx512(
    centre: &[f32],
    below: &[&[f32]],
    above: &[&[f32]],
    kc: &[f32],
    dst: &mut [f32],
    x0: usize,
) {
    column_row_body::<BLOCK_AVX512>(centre, below, above, kc, dst, x0)
}

/// NEON builds of the row pass ([`row_general_body`]) and the column pass
/// ([`column_row_body`]), chosen on aarch64 unless `VPR_FORCE_SCALAR=1`.
///
/// LLVM compiles the portable blocks for aarch64 with scalar adds, lane
/// moves and spills (docs/arm.md). These keep 8 four-lane accumulators
/// (32 outputs) in registers over all taps, and load four vectors with one
/// `ld1` (`vld1q_f32_x4`). Every output performs the portable operations
/// in the portable order (the first tap's product, then per tap a product
/// and an add: `vmulq_f32` and `vaddq_f32`, never a fused multiply-add),
/// so the block sizes and the overlapping last block change no bit.
#[cfg(target_arch = "aarch64")]
mod neon {
    use std::arch::aarch64::*;

    use crate::image::neon::load;

    /// Outputs of the wide block: eight vectors.
    const WIDE: usize = 32;

    /// The output blocks of a row of `w` outputs: whole blocks of [`WIDE`],
    /// then at most one of 16, then of 4, and a last block of 4 ending at
    /// the row's end (recomputing some outputs, to the same bits), each
    /// passed as `block(first output, vectors)`. Returns whether they cover
    /// the row: a row narrower than 4 is left to the caller's scalar loop.
    fn blocks(w: usize, mut block: impl FnMut(usize, usize)) -> bool {
        let mut x = 0;
        while x + WIDE <= w {
            block(x, WIDE / 4);
            x += WIDE;
        }
        if x + 16 <= w {
            block(x, 4);
            x += 16;
        }
        while x + 4 <= w {
            block(x, 1);
            x += 4;
        }
        if x < w && w >= 4 {
            block(w - 4, 1);
            x = w;
        }
        x == w
    }

    /// `R(x) = ext[x]·k₀ + Σₖ ext[x + k]·kₖ` for `x` in `x0 .. x0 + 4V`.
    ///
    /// # Safety
    /// `ext` must hold `x0 + 4V + k.len() − 1` values, `dst` `x0 + 4V`.
    #[inline(always)]
    unsafe fn row_block<const V: usize>(ext: &[f32], k: &[f32], dst: &mut [f32], x0: usize) {
        // SAFETY: every load reads ext[x0 + j .. x0 + j + 4V] with j < k.len(),
        // every store dst[x0 .. x0 + 4V]: inside both by the caller's contract.
        unsafe {
            let e = ext.as_ptr().add(x0);
            let k0 = vdupq_n_f32(k[0]);
            let mut acc = load::<V>(e);
            for a in acc.iter_mut() {
                *a = vmulq_f32(*a, k0);
            }
            for (j, &kj) in k.iter().enumerate().skip(1) {
                let kv = vdupq_n_f32(kj);
                let x = load::<V>(e.add(j));
                for (a, &x) in acc.iter_mut().zip(&x) {
                    *a = vaddq_f32(*a, vmulq_f32(x, kv));
                }
            }
            let d = dst.as_mut_ptr().add(x0);
            for (i, a) in acc.iter().enumerate() {
                vst1q_f32(d.add(4 * i), *a);
            }
        }
    }

    /// [`row_general_body`](super::row_general_body)'s outputs.
    ///
    /// # Panics
    /// If `k` is empty or `ext` is shorter than `dst.len() + k.len() − 1`.
    pub(super) fn row_general(ext: &[f32], k: &[f32], dst: &mut [f32]) {
        assert!(!k.is_empty() && ext.len() + 1 >= dst.len() + k.len());
        let w = dst.len();
        // SAFETY: `blocks` passes blocks inside 0..w, and ext holds
        // w + k.len() − 1 values (asserted).
        let whole = blocks(w, |x0, v| unsafe {
            match v {
                8 => row_block::<8>(ext, k, dst, x0),
                4 => row_block::<4>(ext, k, dst, x0),
                _ => row_block::<1>(ext, k, dst, x0),
            }
        });
        if !whole {
            super::row_general_blocks::<1>(ext, k, dst, 0);
        }
    }

    /// `D(x) = centre[x]·kc₀ + Σⱼ (below[j−1][x] + above[j−1][x])·kcⱼ` for
    /// `x` in `x0 .. x0 + 4V`.
    ///
    /// # Safety
    /// `centre`, every row of `below` and `above`, and `dst` must hold
    /// `x0 + 4V` values.
    #[inline(always)]
    unsafe fn column_block<const V: usize>(
        centre: &[f32],
        below: &[&[f32]],
        above: &[&[f32]],
        kc: &[f32],
        dst: &mut [f32],
        x0: usize,
    ) {
        // SAFETY: every load and store covers [x0, x0 + 4V) of a row that
        // holds it (the caller's contract).
        unsafe {
            let k0 = vdupq_n_f32(kc[0]);
            let mut acc = load::<V>(centre.as_ptr().add(x0));
            for a in acc.iter_mut() {
                *a = vmulq_f32(*a, k0);
            }
            for ((p, q), &kj) in below.iter().zip(above).zip(&kc[1..]) {
                let kv = vdupq_n_f32(kj);
                let u = load::<V>(p.as_ptr().add(x0));
                let v = load::<V>(q.as_ptr().add(x0));
                for ((a, &u), &v) in acc.iter_mut().zip(&u).zip(&v) {
                    *a = vaddq_f32(*a, vmulq_f32(vaddq_f32(u, v), kv));
                }
            }
            let d = dst.as_mut_ptr().add(x0);
            for (i, a) in acc.iter().enumerate() {
                vst1q_f32(d.add(4 * i), *a);
            }
        }
    }

    /// [`column_row_body`](super::column_row_body)'s outputs (from column 0).
    ///
    /// # Panics
    /// If `kc` is empty or a row is shorter than `dst`.
    pub(super) fn column_row(
        centre: &[f32],
        below: &[&[f32]],
        above: &[&[f32]],
        kc: &[f32],
        dst: &mut [f32],
    ) {
        let w = dst.len();
        assert!(
            !kc.is_empty()
                && std::iter::once(&centre)
                    .chain(below)
                    .chain(above)
                    .all(|r| r.len() >= w)
        );
        // SAFETY: `blocks` passes blocks inside 0..w, and every row holds
        // w values (asserted).
        let whole = blocks(w, |x0, v| unsafe {
            match v {
                8 => column_block::<8>(centre, below, above, kc, dst, x0),
                4 => column_block::<4>(centre, below, above, kc, dst, x0),
                _ => column_block::<1>(centre, below, above, kc, dst, x0),
            }
        });
        if !whole {
            super::column_row_blocks::<1>(centre, below, above, kc, dst, 0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Pixel (x, y) of `img` extended with BORDER_REFLECT_101.
    fn at(img: &FloatImage, x: isize, y: isize) -> f32 {
        let m = BorderMode::Reflect101;
        let sx = border_interpolate(x, img.width(), m).unwrap();
        let sy = border_interpolate(y, img.height(), m).unwrap();
        img.get(sx, sy)
    }

    /// The textbook per-pixel twin, in OpenCV's summation order.
    fn naive(src: &FloatImage, kx: &[f32], ky: &[f32]) -> FloatImage {
        let (w, h) = (src.width() as isize, src.height() as isize);
        let (rx, ry) = (kx.len() as isize / 2, ky.len() as isize / 2);
        let rowf = |x: isize, y: isize| -> f32 {
            if kx.len() <= SMALL_ROW_KSIZE {
                let c = rx as usize;
                let mut s = at(src, x, y) * kx[c];
                for j in 1..=rx {
                    s += (at(src, x - j, y) + at(src, x + j, y)) * kx[c + j as usize];
                }
                s
            } else {
                let mut s = at(src, x - rx, y) * kx[0];
                for k in 1..kx.len() as isize {
                    s += at(src, x - rx + k, y) * kx[k as usize];
                }
                s
            }
        };
        let mut out = FloatImage::filled(src.width(), src.height(), 0.0);
        let m = BorderMode::Reflect101;
        for y in 0..h {
            for x in 0..w {
                let rr =
                    |yy: isize| rowf(x, border_interpolate(yy, h as usize, m).unwrap() as isize);
                let c = ry as usize;
                let mut s = rr(y) * ky[c];
                for j in 1..=ry {
                    s += (rr(y + j) + rr(y - j)) * ky[c + j as usize];
                }
                out.data_mut()[(y * w + x) as usize] = s;
            }
        }
        out
    }

    fn image(w: usize, h: usize, seed: u64) -> FloatImage {
        let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        let data = (0..w * h)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((s >> 33) % 256) as f32 * 0.75
            })
            .collect();
        FloatImage::from_vec(w, h, data).unwrap()
    }

    #[cfg(target_arch = "aarch64")]
    fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn constant_image_stays_nearly_constant() {
        let img = FloatImage::filled(9, 7, 100.0);
        let out = gaussian_blur_f32(&img, 1.6);
        assert!(out.data().iter().all(|&v| (v - 100.0).abs() < 1e-3));
    }

    #[test]
    fn length_one_axis_is_not_blurred() {
        let img = image(1, 9, 3);
        let out = gaussian_blur_f32(&img, 2.0);
        let k = gaussian_kernel_f32(gaussian_ksize(2.0, false), 2.0).unwrap();
        assert_eq!(out, sep_filter_symm_f32(&img, &[1.0], &k));
        let single = image(1, 1, 4);
        assert_eq!(gaussian_blur_f32(&single, 2.0), single);
    }

    proptest! {
        #[test]
        fn matches_naive_twin(w in 1usize..24, h in 1usize..24, sigma in 0.3f64..4.0, seed in 0u64..1000) {
            let img = image(w, h, seed);
            let n = gaussian_ksize(sigma, false);
            let k = gaussian_kernel_f32(n, sigma).unwrap();
            prop_assert_eq!(sep_filter_symm_f32(&img, &k, &k), naive(&img, &k, &k));
        }

        /// Rows wide enough for full blocks of every build and several
        /// column strips, and bands cut at any row.
        #[test]
        fn wide_images_match_naive_twin(w in 100usize..700, h in 1usize..40, sigma in 0.8f64..3.2, seed in 0u64..1000) {
            let img = image(w, h, seed);
            let n = gaussian_ksize(sigma, false);
            let k = gaussian_kernel_f32(n, sigma).unwrap();
            prop_assert_eq!(sep_filter_symm_f32(&img, &k, &k), naive(&img, &k, &k));
        }

        /// The portable, AVX2, AVX-512 and NEON builds of both passes give
        /// the same bits (each build the CPU supports is called directly):
        /// rows of every block mix, narrower than one vector included.
        #[test]
        fn builds_agree(w in 1usize..400, n in 3usize..15, seed in 0u64..1000) {
            let k: Vec<f32> = image(2 * n + 1, 1, seed).data().iter().map(|v| v / 2000.0).collect();
            let ext = image(w + 2 * n, 1, seed + 1);
            let rows: Vec<FloatImage> = (0..2 * n + 1).map(|i| image(w, 1, seed + 2 + i as u64)).collect();
            let below: Vec<&[f32]> = rows[1..=n].iter().map(|r| r.data()).collect();
            let above: Vec<&[f32]> = rows[n + 1..].iter().map(|r| r.data()).collect();
            let kc = &k[..n + 1];
            let mut row_ref = vec![0.0; w];
            row_general_body::<TAIL_BLOCK>(ext.data(), &k, &mut row_ref);
            let mut col_ref = vec![0.0; w];
            column_row_body::<TAIL_BLOCK>(rows[0].data(), &below, &above, kc, &mut col_ref, 0);
            let mut out = vec![0.0; w];
            row_general_body::<BLOCK>(ext.data(), &k, &mut out);
            prop_assert_eq!(&out, &row_ref);
            column_row_body::<BLOCK>(rows[0].data(), &below, &above, kc, &mut out, 0);
            prop_assert_eq!(&out, &col_ref);
            #[cfg(target_arch = "aarch64")]
            {
                neon::row_general(ext.data(), &k, &mut out);
                prop_assert_eq!(bits(&out), bits(&row_ref));
                neon::column_row(rows[0].data(), &below, &above, kc, &mut out);
                prop_assert_eq!(bits(&out), bits(&col_ref));
            }
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: AVX2 was detected just above.
                    unsafe { row_general_avx2(ext.data(), &k, &mut out) };
                    prop_assert_eq!(&out, &row_ref);
                    // SAFETY: as above.
                    unsafe { column_row_avx2(rows[0].data(), &below, &above, kc, &mut out, 0) };
                    prop_assert_eq!(&out, &col_ref);
                }
                if std::arch::is_x86_feature_detected!("avx512f") {
                    // SAFETY: AVX-512F was detected just above.
                    unsafe { row_general_avx512(ext.data(), &k, &mut out) };
                    prop_assert_eq!(&out, &row_ref);
                    // SAFETY: as above.
                    unsafe { column_row_avx512(rows[0].data(), &below, &above, kc, &mut out, 0) };
                    prop_assert_eq!(&out, &col_ref);
                }
            }
        }
    }
}
