//! Separable linear filtering of 8-bit images on OpenCV's floating-point
//! path (`sepFilter2D` with `f32` kernels, and `GaussianBlur` when it does
//! not take the fixed-point path).
//!
//! # Algorithm (`imgproc/src/filter.simd.hpp`)
//! With a kernel of odd length `n = 2r + 1`:
//! 1. rows (`RowFilter<uchar, float, RowVec_8u32f>`): for every source row,
//!    `R(x) = Σₖ kxₖ·S(x − r + k)`, summed in increasing `k` in `f32`;
//! 2. columns, symmetric kernel (`SymmColumnFilter<Cast<float, uchar>,
//!    SymmColumnVec_32f8u>`): `D(y) = ky₀'·R(y) + Σ_{k=1..r} ky'ₖ·(R(y+k) + R(y−k))`,
//!    where `ky'` is the kernel from its centre, summed in increasing `k`;
//! 3. output `saturate_cast<uchar>`: round half to even, clamp to [0, 255].
//!
//! OpenCV's portable build computes every `a·b + c` as a multiply then an
//! add (no FMA), which this module does too, so results do not depend on
//! the CPU. (Optimised x86 builds may fuse them; the references are
//! produced with `setUseOptimized(False)`.) The loops run on blocks of 32
//! pixels whose accumulators stay in registers; on x86_64 an AVX2 variant is
//! chosen at run time, which performs the same IEEE operations per lane
//! (Rust never contracts a multiply and an add into an FMA).
//!
//! # When OpenCV runs this path
//! `GaussianBlur` on an 8-bit image takes a bit-exact fixed-point path when
//! the source is a whole image or the border is `BORDER_ISOLATED`
//! (`smooth.dispatch.cpp`); only a region of interest of a larger buffer
//! with a non-isolated border gets this floating-point path. ORB blurs its
//! pyramid levels that way: each level is a ROI of one bordered buffer, so
//! the pixels around the ROI are read for real and the border mode only
//! applies beyond the whole buffer. [`sep_filter_symm_u8_roi`] takes the
//! whole buffer and the ROI for that reason.

use super::border::{border_interpolate, BorderMode};
use super::fastmath::round_small_to_i32;
use super::{GrayImage, Rect};

/// Filters the region `roi` of `whole` with the symmetric separable kernel
/// (`kx`, `ky`) on OpenCV's float path and returns the filtered region.
///
/// Pixels outside `roi` but inside `whole` are read as they are; beyond
/// `whole` they are extrapolated with `border` (OpenCV's non-isolated ROI).
///
/// # Panics
/// If a kernel is empty, of even length or not symmetric, or `roi` is not
/// inside `whole`.
pub fn sep_filter_symm_u8_roi(
    whole: &GrayImage,
    roi: Rect,
    kx: &[f32],
    ky: &[f32],
    border: BorderMode,
) -> GrayImage {
    for k in [kx, ky] {
        assert!(k.len() % 2 == 1, "kernel length must be odd");
        assert!(
            (0..k.len()).all(|i| k[i] == k[k.len() - 1 - i]),
            "kernel must be symmetric"
        );
    }
    assert!(roi.x + roi.width <= whole.width() && roi.y + roi.height <= whole.height());
    #[cfg(target_arch = "x86_64")]
    if super::simd::avx512() {
        #[target_feature(enable = "avx512f")]
        fn avx512(
            whole: &GrayImage,
            roi: Rect,
            kx: &[f32],
            ky: &[f32],
            border: BorderMode,
        ) -> GrayImage {
            filter_impl::<BLOCK_AVX512>(whole, roi, kx, ky, border)
        }
        // SAFETY: `avx512()` checked that AVX-512F is available; as for
        // AVX2 below, the lanes change no result.
        return unsafe { avx512(whole, roi, kx, ky, border) };
    }
    #[cfg(target_arch = "x86_64")]
    if super::simd::avx2() {
        #[target_feature(enable = "avx2")]
        fn avx2(
            whole: &GrayImage,
            roi: Rect,
            kx: &[f32],
            ky: &[f32],
            border: BorderMode,
        ) -> GrayImage {
            filter_impl::<BLOCK>(whole, roi, kx, ky, border)
        }
        // SAFETY: `avx2()` checked that AVX2 is available. The wider
        // registers change no result: every lane performs the same IEEE
        // multiply and add in the same order (Rust never fuses them).
        return unsafe { avx2(whole, roi, kx, ky, border) };
    }
    filter_impl::<BLOCK>(whole, roi, kx, ky, border)
}

/// The body of [`sep_filter_symm_u8_roi`], inlined into each target variant.
#[inline(always)]
fn filter_impl<const B: usize>(
    whole: &GrayImage,
    roi: Rect,
    kx: &[f32],
    ky: &[f32],
    border: BorderMode,
) -> GrayImage {
    let (w, h) = (roi.width, roi.height);
    let mut out = GrayImage::filled(w, h, 0);
    if w == 0 || h == 0 {
        return out;
    }
    let rx = kx.len() / 2;
    let ry = ky.len() / 2;
    let fill = match border {
        BorderMode::Constant(v) => v as f32,
        _ => 0.0,
    };
    // Source column of every extended column, or None for a constant border.
    let xtab: Vec<Option<usize>> = (0..w + 2 * rx)
        .map(|i| {
            border_interpolate(
                roi.x as isize + i as isize - rx as isize,
                whole.width(),
                border,
            )
        })
        .collect();
    // Whether the extended row is a straight copy of the source row.
    let x_direct = roi.x >= rx && roi.x + w + rx <= whole.width();
    let n_rows = 2 * ry + 1;
    let mut ring = vec![0f32; n_rows * w];
    let mut ext = vec![0f32; w + 2 * rx];
    let src = RowSource {
        whole,
        x0: roi.x,
        w,
        rx,
        x_direct,
        xtab: &xtab,
        fill,
        kx,
    };
    let src_row = |i: isize| border_interpolate(roi.y as isize + i, whole.height(), border);
    // Prime the ring with rows −ry..ry−1 (relative to the ROI top).
    for i in -(ry as isize)..ry as isize {
        let slot = (i + ry as isize) as usize % n_rows;
        row_pass::<B>(
            &src,
            src_row(i),
            &mut ext,
            &mut ring[slot * w..(slot + 1) * w],
        );
    }
    let dst = out.data_mut();
    // Ring slot of each of the n_rows rows the current output row reads,
    // refreshed per row (one allocation per call, not one per row).
    let mut slots = vec![0usize; n_rows];
    let mut acc = vec![0f32; w];
    for y in 0..h {
        let i = y as isize + ry as isize;
        let slot = (i + ry as isize) as usize % n_rows;
        row_pass::<B>(
            &src,
            src_row(i),
            &mut ext,
            &mut ring[slot * w..(slot + 1) * w],
        );
        // Row y − ry + j sits in slot (y + j) % n_rows.
        for (j, s) in slots.iter_mut().enumerate() {
            *s = (y + j) % n_rows;
        }
        column_filter_symm(
            &ring,
            w,
            &slots,
            ky,
            0..w,
            &mut acc,
            &mut dst[y * w..(y + 1) * w],
        );
    }
    out
}

/// Filters, in place, parts of the region `roi` of `img` with the symmetric
/// kernel `k` on both axes: the region is cut into bands of `band` rows
/// (the last one shorter), and band `t` is filtered only on the column
/// ranges `runs[t]` (relative to `roi.x`, disjoint, each inside the
/// region). Every filtered pixel gets exactly the byte
/// [`sep_filter_symm_u8_roi`] gives it on the unfiltered `img` (the pixels
/// around `roi` are read as they are), and every other pixel is left as it
/// was.
///
/// Steps: one ring of row-filtered source rows for the whole region, each
/// source row filtered once on the union of the ranges of the bands that
/// read it; then each output row is column-filtered on its band's ranges
/// and written back. A source row is row-filtered before any output row
/// it feeds is written, and an output row is written only after the last
/// source row that reads it (it lies `r` rows above the newest ring row),
/// so the writes never reach a row still to be read.
///
/// # Panics
/// If `k` is empty, of even length or not symmetric, if `roi` widened by
/// the kernel radius leaves `img` (no border mode is applied), if there
/// are more runs than bands or a run leaves the region.
pub(crate) fn sep_filter_symm_u8_runs_in_place(
    img: &mut GrayImage,
    roi: Rect,
    band: usize,
    runs: &[Vec<std::ops::Range<usize>>],
    k: &[f32],
) {
    assert!(k.len() % 2 == 1, "kernel length must be odd");
    assert!(
        (0..k.len()).all(|i| k[i] == k[k.len() - 1 - i]),
        "kernel must be symmetric"
    );
    let r = k.len() / 2;
    assert!(
        roi.x >= r
            && roi.y >= r
            && roi.x + roi.width + r <= img.width()
            && roi.y + roi.height + r <= img.height(),
        "region and its kernel apron inside the image"
    );
    assert!(band > 0 && runs.len() <= roi.height.div_ceil(band));
    assert!(runs
        .iter()
        .flatten()
        .all(|c| c.start <= c.end && c.end <= roi.width));
    #[cfg(target_arch = "x86_64")]
    if super::simd::avx512() {
        #[target_feature(enable = "avx512f")]
        fn avx512(
            img: &mut GrayImage,
            roi: Rect,
            band: usize,
            runs: &[Vec<std::ops::Range<usize>>],
            k: &[f32],
        ) {
            runs_impl::<BLOCK_AVX512>(img, roi, band, runs, k)
        }
        // SAFETY: `avx512()` checked that AVX-512F is available; the lanes
        // change no result (as in `sep_filter_symm_u8_roi`).
        return unsafe { avx512(img, roi, band, runs, k) };
    }
    #[cfg(target_arch = "x86_64")]
    if super::simd::avx2() {
        #[target_feature(enable = "avx2")]
        fn avx2(
            img: &mut GrayImage,
            roi: Rect,
            band: usize,
            runs: &[Vec<std::ops::Range<usize>>],
            k: &[f32],
        ) {
            runs_impl::<BLOCK>(img, roi, band, runs, k)
        }
        // SAFETY: `avx2()` checked that AVX2 is available; the lanes change
        // no result.
        return unsafe { avx2(img, roi, band, runs, k) };
    }
    runs_impl::<BLOCK>(img, roi, band, runs, k)
}

/// The body of [`sep_filter_symm_u8_runs_in_place`].
#[inline(always)]
fn runs_impl<const B: usize>(
    img: &mut GrayImage,
    roi: Rect,
    band: usize,
    runs: &[Vec<std::ops::Range<usize>>],
    k: &[f32],
) {
    let (w, h) = (roi.width, roi.height);
    let r = k.len() / 2;
    let n_rows = 2 * r + 1;
    // Columns of each band that are filtered (the union of its runs), or
    // None.
    let spans: Vec<Option<std::ops::Range<usize>>> = runs
        .iter()
        .map(|rs| {
            let a = rs.iter().filter(|c| !c.is_empty()).map(|c| c.start).min()?;
            let b = rs.iter().map(|c| c.end).max()?;
            Some(a..b)
        })
        .collect();
    let Some(first) = spans.iter().position(Option::is_some) else {
        return;
    };
    let last = spans.iter().rposition(Option::is_some).unwrap_or(first);
    let (y0, y1) = (first * band, ((last + 1) * band).min(h));
    // The columns source row `s` (relative to the region top, from −r) must
    // be row-filtered on: the union of the spans of the bands it feeds.
    let need = |s: isize| -> Option<std::ops::Range<usize>> {
        let lo = (s - r as isize).max(y0 as isize);
        let hi = (s + r as isize).min(y1 as isize - 1);
        if lo > hi {
            return None;
        }
        let (t0, t1) = (lo as usize / band, hi as usize / band);
        let spans = spans[t0..=t1.min(spans.len() - 1)].iter().flatten();
        let a = spans.clone().map(|c| c.start).min()?;
        let b = spans.map(|c| c.end).max()?;
        Some(a..b)
    };
    let stride = img.width();
    let mut ring = vec![0f32; n_rows * w];
    let mut ext = vec![0f32; w + 2 * r];
    let mut acc = vec![0f32; w];
    let mut out = vec![0u8; w];
    let mut slots = vec![0usize; n_rows];
    // Source row `s` enters the ring; then output row `s − r`, whose last
    // source row it is, is column-filtered and written back.
    for s in y0 as isize - r as isize..(y1 + r) as isize {
        if let Some(cols) = need(s) {
            let slot = (s + r as isize) as usize % n_rows;
            let at = (roi.y as isize + s) as usize * stride + roi.x + cols.start - r;
            let src = &img.data()[at..at + cols.len() + 2 * r];
            let e = &mut ext[..cols.len() + 2 * r];
            e.iter_mut().zip(src).for_each(|(e, &p)| *e = p as f32);
            row_filter::<B>(e, k, &mut ring[slot * w + cols.start..slot * w + cols.end]);
        }
        let y = s - r as isize;
        if y < y0 as isize {
            continue;
        }
        let y = y as usize;
        let Some(rs) = runs.get(y / band) else {
            continue;
        };
        for (j, slot) in slots.iter_mut().enumerate() {
            *slot = (y + j) % n_rows;
        }
        let row = (roi.y + y) * stride + roi.x;
        for cols in rs.iter().filter(|c| !c.is_empty()) {
            let o = &mut out[..cols.len()];
            column_filter_symm(&ring, w, &slots, k, cols.clone(), &mut acc, o);
            img.data_mut()[row + cols.start..row + cols.end].copy_from_slice(o);
        }
    }
}

/// What [`row_pass`] needs to extend and filter one source row.
struct RowSource<'a> {
    whole: &'a GrayImage,
    /// ROI left column.
    x0: usize,
    /// ROI width.
    w: usize,
    /// Kernel radius.
    rx: usize,
    /// The extended row lies inside `whole`: a straight copy.
    x_direct: bool,
    /// Source column of each extended column (`None`: constant border).
    xtab: &'a [Option<usize>],
    /// Constant-border value.
    fill: f32,
    /// Row kernel.
    kx: &'a [f32],
}

/// Extends source row `sy` (`None`: a constant-border row) by the kernel
/// radius on each side, as `f32`, and row-filters it into `dst`.
#[inline(always)]
fn row_pass<const B: usize>(
    src: &RowSource<'_>,
    sy: Option<usize>,
    ext: &mut [f32],
    dst: &mut [f32],
) {
    match sy {
        None => ext.iter_mut().for_each(|e| *e = src.fill),
        Some(sy) => {
            let srow = src.whole.row(sy);
            if src.x_direct {
                let s = &srow[src.x0 - src.rx..src.x0 + src.w + src.rx];
                ext.iter_mut().zip(s).for_each(|(e, &p)| *e = p as f32);
            } else {
                for (e, t) in ext.iter_mut().zip(src.xtab) {
                    *e = t.map_or(src.fill, |sx| srow[sx] as f32);
                }
            }
        }
    }
    row_filter::<B>(ext, src.kx, dst);
}

/// Pixels per block of the fused loops: the accumulators of a block stay in
/// registers across the kernel taps. The block size changes no result
/// (every pixel sees the same operations in the same order).
const BLOCK: usize = 32;
/// [`BLOCK`] of the AVX-512 build: four independent 16-lane accumulators,
/// so the adds of a tap do not wait on each other.
#[cfg(target_arch = "x86_64")]
const BLOCK_AVX512: usize = 64;
/// The block of a row shorter than the build's block.
const TAIL_BLOCK: usize = 16;

/// `R(x) = Σₖ k[k]·ext[x + k]` in increasing `k` (OpenCV's row order). On
/// aarch64 the whole blocks go through the NEON build (the same bits: LLVM
/// leaves much of this loop's adds scalar there).
#[inline(always)]
fn row_filter<const B: usize>(ext: &[f32], k: &[f32], dst: &mut [f32]) {
    #[cfg(target_arch = "aarch64")]
    if super::simd::neon() {
        let done = super::neon::row_filter(ext, k, dst);
        return row_filter_portable::<B>(&ext[done..], k, &mut dst[done..]);
    }
    row_filter_portable::<B>(ext, k, dst)
}

/// The portable body of [`row_filter`]: whole blocks of `B` pixels with
/// fixed-size views of `ext` (bounds checked once per tap, not per lane),
/// then the rest in blocks of [`TAIL_BLOCK`] or pixel by pixel.
#[inline(always)]
fn row_filter_portable<const B: usize>(ext: &[f32], k: &[f32], dst: &mut [f32]) {
    let w = dst.len();
    let mut x0 = 0;
    while x0 + B <= w {
        let e = &ext[x0..x0 + B + k.len() - 1];
        let block = |j: usize| -> &[f32; B] { e[j..j + B].try_into().expect("B lanes") };
        let mut acc = [0f32; B];
        let e0 = block(0);
        for i in 0..B {
            acc[i] = k[0] * e0[i];
        }
        for (j, &kj) in k.iter().enumerate().skip(1) {
            let ej = block(j);
            for i in 0..B {
                acc[i] += kj * ej[i];
            }
        }
        dst[x0..x0 + B].copy_from_slice(&acc);
        x0 += B;
    }
    if x0 == w {
        return;
    }
    if B > TAIL_BLOCK && w - x0 >= TAIL_BLOCK {
        // A short run (narrow ORB tiles) in narrower blocks, not scalar.
        return row_filter_portable::<TAIL_BLOCK>(&ext[x0..], k, &mut dst[x0..]);
    }
    for x in x0..w {
        let mut s = k[0] * ext[x];
        for (j, &kj) in k.iter().enumerate().skip(1) {
            s += kj * ext[x + j];
        }
        dst[x] = s;
    }
}

/// `D = ky[r]·R₀ + Σ_{k=1..r} ky[r+k]·(R_k + R_−k)`, rounded half to even
/// and saturated; the row-filtered row at offset `j − r` is the `w` values
/// of `ring` from `slots[j]·w`. One pass over the row per tap pair, with
/// the sums in `acc` (`w` values): simple streaming loops, which vectorise
/// at any width, and each pixel still sees its operations in this order.
/// Only columns `cols` of the rows are filtered, into `dst` (one byte per
/// column of `cols`).
#[inline(always)]
fn column_filter_symm(
    ring: &[f32],
    w: usize,
    slots: &[usize],
    ky: &[f32],
    cols: std::ops::Range<usize>,
    acc: &mut [f32],
    dst: &mut [u8],
) {
    let r = ky.len() / 2;
    let n = cols.len();
    let row = |j: usize| &ring[slots[j] * w + cols.start..slots[j] * w + cols.end];
    let (acc, dst) = (&mut acc[..n], &mut dst[..n]);
    let k0 = ky[r];
    for (a, &c) in acc.iter_mut().zip(row(r)) {
        *a = k0 * c;
    }
    for k in 1..=r {
        let kk = ky[r + k];
        for ((a, &up), &dn) in acc.iter_mut().zip(row(r + k)).zip(row(r - k)) {
            *a += kk * (up + dn);
        }
    }
    for (o, &a) in dst.iter_mut().zip(acc.iter()) {
        *o = round_small_to_i32(a).clamp(0, 255) as u8;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Naive twin: every output pixel from its own (2r+1)² neighbourhood,
    /// rows first, in OpenCV's summation order.
    fn naive(
        whole: &GrayImage,
        roi: Rect,
        kx: &[f32],
        ky: &[f32],
        border: BorderMode,
    ) -> GrayImage {
        let (rx, ry) = (kx.len() / 2, ky.len() / 2);
        let px = |x: isize, y: isize| -> f32 {
            let sx = border_interpolate(x, whole.width(), border);
            let sy = border_interpolate(y, whole.height(), border);
            match (sx, sy, border) {
                (Some(a), Some(b), _) => whole.get(a, b) as f32,
                (_, _, BorderMode::Constant(v)) => v as f32,
                _ => unreachable!(),
            }
        };
        let mut out = GrayImage::filled(roi.width, roi.height, 0);
        for y in 0..roi.height {
            for x in 0..roi.width {
                let gx = (roi.x + x) as isize;
                let gy = (roi.y + y) as isize;
                let r = |dy: isize| -> f32 {
                    let mut s = kx[0] * px(gx - rx as isize, gy + dy);
                    for (k, &kk) in kx.iter().enumerate().skip(1) {
                        s += kk * px(gx - rx as isize + k as isize, gy + dy);
                    }
                    s
                };
                let mut s = ky[ry] * r(0);
                for k in 1..=ry {
                    s += ky[ry + k] * (r(k as isize) + r(-(k as isize)));
                }
                out.data_mut()[y * roi.width + x] = s.round_ties_even().clamp(0.0, 255.0) as u8;
            }
        }
        out
    }

    proptest! {
        #[test]
        fn ring_buffer_matches_naive(
            w in 1usize..24, h in 1usize..24, rx0 in 0usize..6, ry0 in 0usize..6,
            rw in 1usize..24, rh in 1usize..24, seed in any::<u64>(), mode in 0u8..3
        ) {
            let (rw, rh) = (rw.min(w), rh.min(h));
            let roi = Rect { x: rx0.min(w - rw), y: ry0.min(h - rh), width: rw, height: rh };
            let mut s = seed;
            let data = (0..w * h).map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (s >> 56) as u8
            }).collect();
            let img = GrayImage::from_vec(w, h, data).unwrap();
            let border = [BorderMode::Reflect101, BorderMode::Replicate, BorderMode::Constant(77)][mode as usize];
            let k = crate::image::kernel::gaussian_kernel_f32(7, 2.0).unwrap();
            let k5 = crate::image::kernel::gaussian_kernel_f32(5, 1.1).unwrap();
            prop_assert_eq!(
                sep_filter_symm_u8_roi(&img, roi, &k, &k5, border),
                naive(&img, roi, &k, &k5, border)
            );
        }

        /// ROIs wide enough for the full blocks of every build: the
        /// dispatched build (AVX-512 or AVX2 where the CPU has it) and the
        /// portable body at every block size equal the naive twin.
        #[test]
        fn builds_agree_on_wide_rois(w in 20usize..200, h in 3usize..12, seed in any::<u64>()) {
            let mut s = seed;
            let data = (0..w * h).map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (s >> 56) as u8
            }).collect();
            let img = GrayImage::from_vec(w, h, data).unwrap();
            let roi = Rect { x: 3, y: 1, width: w - 6, height: h - 2 };
            let k = crate::image::kernel::gaussian_kernel_f32(7, 2.0).unwrap();
            let b = BorderMode::Reflect101;
            let expect = naive(&img, roi, &k, &k, b);
            prop_assert_eq!(&sep_filter_symm_u8_roi(&img, roi, &k, &k, b), &expect);
            prop_assert_eq!(&filter_impl::<BLOCK>(&img, roi, &k, &k, b), &expect);
            prop_assert_eq!(&filter_impl::<TAIL_BLOCK>(&img, roi, &k, &k, b), &expect);
            #[cfg(target_arch = "x86_64")]
            prop_assert_eq!(&filter_impl::<BLOCK_AVX512>(&img, roi, &k, &k, b), &expect);
        }

        /// The banded in-place blur gives, on every run, the bytes of the
        /// region filter on the unfiltered image, and leaves every other
        /// pixel alone, for any bands and runs (overlapping aprons included).
        #[test]
        fn runs_in_place_equal_region_filters(
            w in 8usize..120, h in 8usize..90, band in 1usize..40, seed in any::<u64>(),
            marks in proptest::collection::vec(any::<bool>(), 64),
        ) {
            let mut s = seed;
            let data = (0..w * h).map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (s >> 56) as u8
            }).collect();
            let img = GrayImage::from_vec(w, h, data).unwrap();
            let k = crate::image::kernel::gaussian_kernel_f32(7, 2.0).unwrap();
            let roi = Rect { x: 3, y: 3, width: w - 6, height: h - 6 };
            // Runs of `band`-wide tiles, marked from `marks`.
            let (tw, th) = (roi.width.div_ceil(band), roi.height.div_ceil(band));
            let runs: Vec<Vec<std::ops::Range<usize>>> = (0..th).map(|ty| {
                let mut rs = Vec::new();
                let mut tx = 0;
                while tx < tw {
                    if !marks[(ty * tw + tx) % marks.len()] { tx += 1; continue; }
                    let start = tx;
                    while tx < tw && marks[(ty * tw + tx) % marks.len()] { tx += 1; }
                    rs.push(start * band..(tx * band).min(roi.width));
                }
                rs
            }).collect();
            let mut expect = img.clone();
            for (ty, rs) in runs.iter().enumerate() {
                for c in rs {
                    let y0 = ty * band;
                    let part = Rect { x: roi.x + c.start, y: roi.y + y0, width: c.len(), height: band.min(roi.height - y0) };
                    let f = sep_filter_symm_u8_roi(&img, part, &k, &k, BorderMode::Reflect101);
                    for y in 0..part.height {
                        let d = (part.y + y) * w + part.x;
                        expect.data_mut()[d..d + part.width].copy_from_slice(f.row(y));
                    }
                }
            }
            let mut got = img.clone();
            sep_filter_symm_u8_runs_in_place(&mut got, roi, band, &runs, &k);
            prop_assert_eq!(got, expect);
        }

        /// The NEON row filter (whole blocks, then the portable tail) gives
        /// the portable loop's bits on any values and kernel length.
        #[cfg(target_arch = "aarch64")]
        #[test]
        fn neon_row_filter_gives_the_portable_bits(
            w in 1usize..150, taps in 0usize..8, seed in any::<u64>()
        ) {
            let n = 2 * taps + 1;
            let mut s = seed;
            let mut next = || {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((s >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 600.0
            };
            let k: Vec<f32> = (0..n).map(|_| next() / 300.0).collect();
            let ext: Vec<f32> = (0..w + n - 1).map(|_| next()).collect();
            let mut want = vec![0f32; w];
            row_filter_portable::<BLOCK>(&ext, &k, &mut want);
            let mut got = vec![0f32; w];
            let done = crate::image::neon::row_filter(&ext, &k, &mut got);
            row_filter_portable::<BLOCK>(&ext[done..], &k, &mut got[done..]);
            prop_assert_eq!(done, w / crate::image::neon::ROW_BLOCK * crate::image::neon::ROW_BLOCK);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            prop_assert_eq!(bits(&got), bits(&want));
        }
    }
}
