//! SIFT step 7: the 4×4×8 gradient-histogram descriptor.
//!
//! # Algorithm (`calcSIFTDescriptor`, `sift.simd.hpp`; Lowe 2004 §6)
//! For a keypoint at `pt` (octave pixels) with scale `scl` and rotation
//! `ori = 360 − angle` (degrees), on the Gaussian image of its layer:
//! 1. `hist_width = 3·scl`; window radius `cvRound(hist_width·√2·5·½)`,
//!    clipped to the image diagonal; `cos_t, sin_t = cosf, sinf(ori·π/180) / hist_width`;
//! 2. for each offset `(j, i)` of the window (rows outer), rotated
//!    `c_rot = j·cos_t − i·sin_t`, `r_rot = j·sin_t + i·cos_t`, bin
//!    coordinates `rbin = r_rot + 1.5`, `cbin = c_rot + 1.5`; samples with
//!    both in (−1, 4) and not on the image's outer ring contribute
//!    `dx = I(x+1) − I(x−1)`, `dy = I(y−1) − I(y+1)`, magnitude
//!    `sqrt(dx² + dy²)·exp32f(−(c_rot² + r_rot²)/8)` at orientation
//!    bin `(fastAtan2(dy, dx) − ori)·8/360`;
//! 3. each contribution is spread trilinearly over the 2×2×2 neighbouring
//!    (row, column, orientation) bins of a (4+2)×(4+2)×(8+2) array, with
//!    OpenCV's exact product order, in raster order of the samples;
//! 4. the orientation wrap bins are folded back, the 128 values are
//!    clamped at `0.2·‖v‖` and the result scaled by `512/max(‖v'‖, ε)`,
//!    rounded half to even and saturated to 0..255 (stored as `f32`).
//!
//! The first norm is summed as OpenCV's 4-lane vector loop sums it (four
//! interleaved partial sums, reduced as `(s₀ + s₂) + (s₁ + s₃)`); the
//! second is a plain running sum, as in OpenCV.
//!
//! `cosf`/`sinf` come from the `libm` crate (musl's, in Rust), the only
//! elementary functions on the descriptor path. OpenCV calls glibc's; on
//! every fixture keypoint the two agree to the bit, and `libm` keeps x86_64
//! and ARM identical (see the determinism rule in [`crate::image`]).

use crate::image::fastmath::cv_round;
use crate::image::fastmath_hal::{
    cv_floor_small, cv_round_small, exp32f_slice, fast_atan2_slice, magnitude32f,
};
use crate::image::float::FloatImage;

/// `SIFT_DESCR_WIDTH`: spatial bins per side.
pub(crate) const SIFT_DESCR_WIDTH: usize = 4;
/// `SIFT_DESCR_HIST_BINS`: orientation bins.
pub(crate) const SIFT_DESCR_HIST_BINS: usize = 8;
/// Descriptor length, 4·4·8.
pub(crate) const SIFT_DESCR_LEN: usize = SIFT_DESCR_WIDTH * SIFT_DESCR_WIDTH * SIFT_DESCR_HIST_BINS;
/// The padded histogram's length, (4+2)·(4+2)·(8+2).
pub(crate) const HIST_LEN: usize =
    (SIFT_DESCR_WIDTH + 2) * (SIFT_DESCR_WIDTH + 2) * (SIFT_DESCR_HIST_BINS + 2);
/// `SIFT_DESCR_SCL_FCTR`: spatial bin width in units of the keypoint scale.
const SIFT_DESCR_SCL_FCTR: f32 = 3.0;
/// `SIFT_DESCR_MAG_THR`: clamp of each normalised entry.
const SIFT_DESCR_MAG_THR: f32 = 0.2;
/// `SIFT_INT_DESCR_FCTR`: final scale of the normalised vector.
const SIFT_INT_DESCR_FCTR: f32 = 512.0;

/// Reusable sample buffers (one per worker thread).
#[derive(Default)]
pub(crate) struct DescScratch {
    x: Vec<f32>,
    y: Vec<f32>,
    w: Vec<f32>,
    rbin: Vec<f32>,
    cbin: Vec<f32>,
    ori: Vec<f32>,
    mag: Vec<f32>,
    /// Histogram index of each sample's (r0, c0, o0) corner.
    idx: Vec<u32>,
    /// The eight trilinear shares of each sample, `rco[r·4 + c·2 + o]`.
    rco: [Vec<f32>; 8],
}

/// `calcSIFTDescriptor(img, ptf, ori, scl, 4, 8, dst, row)`, on the widest
/// vector unit available (every variant performs the same `f32` operations
/// without FMA, so all give the same bits).
pub(crate) fn sift_descriptor(
    img: &FloatImage,
    ptf: (f32, f32),
    ori: f32,
    scl: f32,
    s: &mut DescScratch,
) -> [f32; SIFT_DESCR_LEN] {
    #[cfg(target_arch = "x86_64")]
    if crate::image::simd::avx512() {
        // SAFETY: `avx512()` checked that the CPU supports AVX-512F.
        return unsafe { sift_descriptor_avx512(img, ptf, ori, scl, s) };
    }
    #[cfg(target_arch = "x86_64")]
    if crate::image::simd::avx2() {
        // SAFETY: `avx2()` checked that the CPU supports AVX2.
        return unsafe { sift_descriptor_avx2(img, ptf, ori, scl, s) };
    }
    sift_descriptor_body(img, ptf, ori, scl, s)
}

/// [`sift_descriptor_body`] compiled for AVX2 (no FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn sift_descriptor_avx2(
    img: &FloatImage,
    ptf: (f32, f32),
    ori: f32,
    scl: f32,
    s: &mut DescScratch,
) -> [f32; SIFT_DESCR_LEN] {
    sift_descriptor_body(img, ptf, ori, scl, s)
}

/// [`sift_descriptor_body`] compiled for AVX-512 (16 lanes; no FMA), as
/// OpenCV's wheel dispatches `calcSIFTDescriptor` to AVX-512 on such CPUs.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn sift_descriptor_avx512(
    img: &FloatImage,
    ptf: (f32, f32),
    ori: f32,
    scl: f32,
    s: &mut DescScratch,
) -> [f32; SIFT_DESCR_LEN] {
    sift_descriptor_body(img, ptf, ori, scl, s)
}

/// The descriptor computation itself (see the module docs).
#[inline(always)]
fn sift_descriptor_body(
    img: &FloatImage,
    ptf: (f32, f32),
    ori: f32,
    scl: f32,
    s: &mut DescScratch,
) -> [f32; SIFT_DESCR_LEN] {
    const D: usize = SIFT_DESCR_WIDTH;
    const N: usize = SIFT_DESCR_HIST_BINS;
    let (px, py) = (cv_round(ptf.0) as i64, cv_round(ptf.1) as i64);
    let angle_rad = ori * (std::f64::consts::PI / 180.0) as f32;
    let mut cos_t = libm::cosf(angle_rad);
    let mut sin_t = libm::sinf(angle_rad);
    let exp_scale = -1.0 / (D as f32 * D as f32 * 0.5);
    let hist_width = SIFT_DESCR_SCL_FCTR * scl;
    let (rows, cols) = (img.height() as i64, img.width() as i64);
    let diag = ((cols as f64) * (cols as f64) + (rows as f64) * (rows as f64)).sqrt() as i32;
    let radius = cv_round(hist_width * std::f32::consts::SQRT_2 * (D + 1) as f32 * 0.5).min(diag);
    cos_t /= hist_width;
    sin_t /= hist_width;

    let half = (D / 2) as f32;
    // Columns j with c = px + j inside (0, cols − 1).
    let (jmin_img, jmax_img) = (
        (1 - px).max(-(radius as i64)),
        (cols - 2 - px).min(radius as i64),
    );
    // Samples are written unconditionally and kept by advancing `len` only
    // when they fall inside the bins (branch-free compaction, raster order).
    let mut len = 0usize;
    for i in -radius..=radius {
        let r = py + i as i64;
        if !(r > 0 && r < rows - 1) {
            continue;
        }
        let (ru, fi) = (r as usize, i as f32);
        let (up, row, down) = (img.row(ru - 1), img.row(ru), img.row(ru + 1));
        let (jlo, jhi) = bin_window(fi, cos_t, sin_t, jmin_img, jmax_img);
        let Some((ja, jb)) = inside_run(fi, cos_t, sin_t, jlo, jhi) else {
            continue;
        };
        // Every column of ja..=jb is inside the bins: no per-sample test
        // or compaction, so the loop below vectorises.
        let n = (jb - ja + 1) as usize;
        for v in [&mut s.x, &mut s.y, &mut s.rbin, &mut s.cbin, &mut s.w] {
            if v.len() < len + n {
                v.resize(len + n, 0.0);
            }
        }
        let c0 = (px + ja) as usize;
        let (right, left) = (&row[c0 + 1..c0 + 1 + n], &row[c0 - 1..c0 - 1 + n]);
        let (up, down) = (&up[c0..c0 + n], &down[c0..c0 + n]);
        let (xs, ys) = (&mut s.x[len..len + n], &mut s.y[len..len + n]);
        let (rbs, cbs) = (&mut s.rbin[len..len + n], &mut s.cbin[len..len + n]);
        let ws = &mut s.w[len..len + n];
        // Three loops over zipped slices rather than one indexed loop
        // writing five arrays, which the compiler left scalar.
        for ((x, &a), &b) in xs.iter_mut().zip(right).zip(left) {
            *x = a - b;
        }
        for ((y, &a), &b) in ys.iter_mut().zip(up).zip(down) {
            *y = a - b;
        }
        let j0 = ja as i32;
        for (k, ((rb, cb), w)) in rbs
            .iter_mut()
            .zip(cbs.iter_mut())
            .zip(ws.iter_mut())
            .enumerate()
        {
            let j = (j0 + k as i32) as f32;
            let c_rot = j * cos_t - fi * sin_t;
            let r_rot = j * sin_t + fi * cos_t;
            *rb = r_rot + half - 0.5;
            *cb = c_rot + half - 0.5;
            *w = (c_rot * c_rot + r_rot * r_rot) * exp_scale;
        }
        len += n;
    }
    s.ori.resize(len, 0.0);
    s.mag.resize(len, 0.0);
    fast_atan2_slice(&s.y[..len], &s.x[..len], &mut s.ori);
    magnitude32f(&s.x[..len], &s.y[..len], &mut s.mag);
    exp32f_slice(&mut s.w[..len]);

    let mut hist = [0.0f32; HIST_LEN];
    #[cfg(target_arch = "aarch64")]
    if crate::image::simd::neon() {
        let samples = neon::Samples {
            rbin: &s.rbin[..len],
            cbin: &s.cbin[..len],
            ori: &s.ori[..len],
            mag: &s.mag[..len],
            w: &s.w[..len],
        };
        neon::accumulate(&samples, ori, &mut hist);
    } else {
        accumulate(s, len, ori, &mut hist);
    }
    #[cfg(not(target_arch = "aarch64"))]
    accumulate(s, len, ori, &mut hist);

    let mut raw = [0.0f32; SIFT_DESCR_LEN];
    for i in 0..D {
        for j in 0..D {
            let idx = ((i + 1) * (D + 2) + (j + 1)) * (N + 2);
            hist[idx] += hist[idx + N];
            hist[idx + 1] += hist[idx + N + 1];
            raw[(i * D + j) * N..(i * D + j + 1) * N].copy_from_slice(&hist[idx..idx + N]);
        }
    }
    finalize(&mut raw);
    raw
}

/// Step 3 on the first `len` samples of `s` (`rbin`, `cbin`, `ori`, `mag`,
/// `w`), for keypoint orientation `ori`: every sample's eight trilinear
/// shares added to `hist`, the padded histogram.
#[inline(always)]
fn accumulate(s: &mut DescScratch, len: usize, ori: f32, hist: &mut [f32; HIST_LEN]) {
    const D: usize = SIFT_DESCR_WIDTH;
    const N: usize = SIFT_DESCR_HIST_BINS;
    let bins_per_deg = N as f32 / 360.0;
    // Trilinear shares first, in a branch-free loop over all samples (the
    // compiler vectorises it, as OpenCV's SIMD loop does), then the
    // scattered additions in sample order, which fixes the summation order.
    s.idx.resize(len, 0);
    for v in s.rco.iter_mut() {
        v.resize(len, 0.0);
    }
    {
        let [r000, r001, r010, r011, r100, r101, r110, r111] = &mut s.rco;
        let (r000, r001, r010, r011) = (
            &mut r000[..len],
            &mut r001[..len],
            &mut r010[..len],
            &mut r011[..len],
        );
        let (r100, r101, r110, r111) = (
            &mut r100[..len],
            &mut r101[..len],
            &mut r110[..len],
            &mut r111[..len],
        );
        let (rb, cb, so, sm, sw) = (
            &s.rbin[..len],
            &s.cbin[..len],
            &s.ori[..len],
            &s.mag[..len],
            &s.w[..len],
        );
        let sidx = &mut s.idx[..len];
        for k in 0..len {
            let (mut rbin, mut cbin) = (rb[k], cb[k]);
            let mut obin = (so[k] - ori) * bins_per_deg;
            let mag = sm[k] * sw[k];
            // rbin, cbin ∈ (−1, 4) and obin ∈ (−8, 8): small enough for the fast floor.
            let r0 = cv_floor_small(rbin);
            let c0 = cv_floor_small(cbin);
            let mut o0 = cv_floor_small(obin);
            rbin -= r0 as f32;
            cbin -= c0 as f32;
            obin -= o0 as f32;
            o0 = if o0 < 0 { o0 + N as i32 } else { o0 };
            o0 = if o0 >= N as i32 { o0 - N as i32 } else { o0 };
            let v_r1 = mag * rbin;
            let v_r0 = mag - v_r1;
            let v_rc11 = v_r1 * cbin;
            let v_rc10 = v_r1 - v_rc11;
            let v_rc01 = v_r0 * cbin;
            let v_rc00 = v_r0 - v_rc01;
            let v_rco111 = v_rc11 * obin;
            let v_rco101 = v_rc10 * obin;
            let v_rco011 = v_rc01 * obin;
            let v_rco001 = v_rc00 * obin;
            r111[k] = v_rco111;
            r110[k] = v_rc11 - v_rco111;
            r101[k] = v_rco101;
            r100[k] = v_rc10 - v_rco101;
            r011[k] = v_rco011;
            r010[k] = v_rc01 - v_rco011;
            r001[k] = v_rco001;
            r000[k] = v_rc00 - v_rco001;
            sidx[k] = (((r0 + 1) * (D as i32 + 2) + (c0 + 1)) * (N as i32 + 2) + o0) as u32;
        }
    }
    let [r000, r001, r010, r011, r100, r101, r110, r111] = &s.rco;
    // Every share array re-sliced to `len`, so that indexing by `k < len`
    // needs no bounds check of its own.
    let (r000, r001, r010, r011) = (&r000[..len], &r001[..len], &r010[..len], &r011[..len]);
    let (r100, r101, r110, r111) = (&r100[..len], &r101[..len], &r110[..len], &r111[..len]);
    for (k, &idx) in s.idx[..len].iter().enumerate() {
        let idx = idx as usize;
        // One bounds check for the 2×2×2 cell block instead of eight.
        let cell: &mut [f32; (D + 3) * (N + 2) + 2] = (&mut hist[idx..idx + (D + 3) * (N + 2) + 2])
            .try_into()
            .expect("bins lie inside the padded histogram");
        // Histogram strides: one column of bins, one row of columns.
        const C: usize = N + 2;
        const R: usize = (D + 2) * (N + 2);
        // Each pair of neighbouring orientation bins in one two-lane add
        // (the same two `f32` additions, in the same order per bin).
        add_pair(&mut cell[0..2], r000[k], r001[k]);
        add_pair(&mut cell[C..C + 2], r010[k], r011[k]);
        add_pair(&mut cell[R..R + 2], r100[k], r101[k]);
        add_pair(&mut cell[R + C..R + C + 2], r110[k], r111[k]);
    }
}

/// `pair[0] += a; pair[1] += b`, written so the compiler can fuse the two
/// into one vector add.
#[inline(always)]
fn add_pair(pair: &mut [f32], a: f32, b: f32) {
    let [p, q] = <&mut [f32; 2]>::try_from(pair).expect("a pair of bins");
    *p += a;
    *q += b;
}

/// A range of window columns `j` that contains every `j` of row `i` whose
/// rotated bin coordinates can lie in (−1, D): the exact real-number
/// interval of `|j·a + i·b| < D/2 + ½` for both rotated axes, widened by one
/// column on each side so that float rounding cannot exclude a sample. The
/// caller still applies OpenCV's exact `f32` test to every `j` in it, so
/// narrowing the loop changes no result. Empty ranges come out as `lo > hi`.
fn bin_window(i: f32, cos_t: f32, sin_t: f32, lo: i64, hi: i64) -> (i64, i64) {
    let lim = f64::from(SIFT_DESCR_WIDTH as f32 / 2.0 + 0.5);
    let (i, c, s) = (f64::from(i), f64::from(cos_t), f64::from(sin_t));
    let (mut jlo, mut jhi) = (lo as f64, hi as f64);
    // r_rot = j·sin + i·cos, c_rot = j·cos − i·sin.
    for (a, b) in [(s, i * c), (c, -i * s)] {
        if a.abs() > 1e-12 {
            let (p, q) = ((-lim - b) / a, (lim - b) / a);
            jlo = jlo.max(p.min(q).floor() - 1.0);
            jhi = jhi.min(p.max(q).ceil() + 1.0);
        } else if b.abs() >= lim + 1e-6 {
            return (1, 0);
        }
    }
    (jlo as i64, jhi as i64)
}

/// Whether window offset (`j`, `i`) falls inside the bins: OpenCV's exact
/// `f32` test `−1 < rbin < d ∧ −1 < cbin < d`.
#[inline]
fn in_bins(j: i64, i: f32, cos_t: f32, sin_t: f32) -> bool {
    let d = SIFT_DESCR_WIDTH as f32;
    let half = d / 2.0;
    let c_rot = j as f32 * cos_t - i * sin_t;
    let r_rot = j as f32 * sin_t + i * cos_t;
    let (rbin, cbin) = (r_rot + half - 0.5, c_rot + half - 0.5);
    rbin > -1.0 && rbin < d && cbin > -1.0 && cbin < d
}

/// The columns of `lo..=hi` in row `i` that pass [`in_bins`], as one run
/// `(first, last)`, or `None`. They are a run: `rbin` and `cbin` are each
/// monotonic in `j` (a product by a constant, then additions of constants,
/// each rounded, and rounding is monotonic), so each test holds on an
/// interval of `j`, and so does their conjunction. Only the ends are tested.
fn inside_run(i: f32, cos_t: f32, sin_t: f32, lo: i64, hi: i64) -> Option<(i64, i64)> {
    let mut a = lo;
    while a <= hi && !in_bins(a, i, cos_t, sin_t) {
        a += 1;
    }
    let mut b = hi;
    while b > a && !in_bins(b, i, cos_t, sin_t) {
        b -= 1;
    }
    (a <= b).then_some((a, b))
}

/// Clamp, renormalise and scale to 0..255 (step 4), in place.
fn finalize(raw: &mut [f32; SIFT_DESCR_LEN]) {
    let mut lanes = [0.0f32; 4];
    for chunk in raw.chunks_exact(4) {
        for (acc, &v) in lanes.iter_mut().zip(chunk) {
            *acc += v * v;
        }
    }
    let nrm2 = (lanes[0] + lanes[2]) + (lanes[1] + lanes[3]);
    let thr = nrm2.sqrt() * SIFT_DESCR_MAG_THR;
    let mut nrm2 = 0.0f32;
    for v in raw.iter_mut() {
        let c = v.min(thr);
        *v = c;
        nrm2 += c * c;
    }
    let scale = SIFT_INT_DESCR_FCTR / nrm2.sqrt().max(f32::EPSILON);
    for v in raw.iter_mut() {
        // v·scale ≤ 512·(1 + rounding): well inside the fast rounding's range.
        *v = cv_round_small(*v * scale).clamp(0, 255) as f32;
    }
}

/// NEON (`std::arch::aarch64`) build of the SIFT descriptor's histogram
/// step: the trilinear shares of every sample and their scattered
/// additions (step 3 of this module), in one loop over four
/// samples at a time.
///
/// # Why
/// `tools/arm_insn_count.py --profile --blocks sift_descriptor` (docs/arm.md)
/// shows the portable scatter loop compiled for aarch64 as one 2-lane add
/// per pair of bins, each pair put together from two scalar loads: about 33
/// instructions per sample, the descriptor's hottest block. Here the eight
/// shares of four samples are computed in vectors, interleaved per sample
/// by two `st4`, and each sample's eight bins are updated with two 4-lane
/// adds (the four bins of one histogram row pair, `idx`, `idx + 1`,
/// `idx + C`, `idx + C + 1`, loaded as two halves).
///
/// # Same bits
/// Every share is the portable loop's expression, operation for operation
/// (`vmulq_f32` and `vsubq_f32`, never a fused multiply-add); the floor of
/// a bin coordinate is `fcvtms` (`vcvtmq_s32_f32`), which equals
/// `cv_floor_small` wherever that is exact (|v| < 2²², and the coordinates
/// are below 16); each bin receives its additions in sample order, as in
/// the portable loop. The property test below compares the two on random
/// samples, bit for bit; `VPR_FORCE_SCALAR=1` runs the portable loops.
#[cfg(target_arch = "aarch64")]
mod neon {
    use std::arch::aarch64::*;

    use super::{HIST_LEN, SIFT_DESCR_HIST_BINS, SIFT_DESCR_WIDTH};

    /// Histogram strides: one column of bins, one row of columns.
    const C: usize = SIFT_DESCR_HIST_BINS + 2;
    const R: usize = (SIFT_DESCR_WIDTH + 2) * C;
    /// The cells one sample touches, from its corner index on.
    const CELL: usize = R + C + 2;

    /// The samples of the descriptor window, one slice per quantity, all of
    /// one length (the portable loop's inputs).
    pub(super) struct Samples<'a> {
        /// Row bin coordinate `rbin`.
        pub rbin: &'a [f32],
        /// Column bin coordinate `cbin`.
        pub cbin: &'a [f32],
        /// Gradient orientation in degrees.
        pub ori: &'a [f32],
        /// Gradient magnitude.
        pub mag: &'a [f32],
        /// Gaussian weight.
        pub w: &'a [f32],
    }

    /// Adds every sample's trilinear shares to `hist` (the padded
    /// `(D+2)×(D+2)×(N+2)` array), as `sift_descriptor_body`'s share and
    /// scatter loops do, for keypoint orientation `ori` (degrees).
    ///
    /// # Panics
    /// If the slices differ in length, or a sample's bins fall outside the
    /// histogram (which the bin window rules out, as in the portable loop).
    pub(super) fn accumulate(s: &Samples<'_>, ori: f32, hist: &mut [f32; HIST_LEN]) {
        let len = s.rbin.len();
        assert!([s.cbin.len(), s.ori.len(), s.mag.len(), s.w.len()]
            .iter()
            .all(|&n| n == len));
        let mut k = 0;
        while k + 4 <= len {
            // SAFETY: NEON is in the aarch64 base architecture; k + 4 ≤ len,
            // the length of every slice.
            let v = unsafe {
                let at = |x: &[f32]| vld1q_f32(x.as_ptr().add(k));
                Lanes {
                    rbin: at(s.rbin),
                    cbin: at(s.cbin),
                    ori: at(s.ori),
                    mag: at(s.mag),
                    w: at(s.w),
                }
            };
            four(&v, ori, 4, hist);
            k += 4;
        }
        if k < len {
            // The last one to three samples, padded to a vector with zeros;
            // only the real ones are added.
            let n = len - k;
            let pad = |x: &[f32]| {
                let mut a = [0.0f32; 4];
                a[..n].copy_from_slice(&x[k..]);
                // SAFETY: four values from a local array.
                unsafe { vld1q_f32(a.as_ptr()) }
            };
            let v = Lanes {
                rbin: pad(s.rbin),
                cbin: pad(s.cbin),
                ori: pad(s.ori),
                mag: pad(s.mag),
                w: pad(s.w),
            };
            four(&v, ori, n, hist);
        }
    }

    /// Four samples' inputs, one lane each.
    struct Lanes {
        rbin: float32x4_t,
        cbin: float32x4_t,
        ori: float32x4_t,
        mag: float32x4_t,
        w: float32x4_t,
    }

    /// The shares of the four samples of `v`, added to `hist` for the first
    /// `n` of them, in lane order.
    #[inline(always)]
    fn four(v: &Lanes, ori: f32, n: usize, hist: &mut [f32; HIST_LEN]) {
        const NB: i32 = SIFT_DESCR_HIST_BINS as i32;
        const D: i32 = SIFT_DESCR_WIDTH as i32;
        let bins_per_deg = SIFT_DESCR_HIST_BINS as f32 / 360.0;
        let mut lo = [0.0f32; 16];
        let mut hi = [0.0f32; 16];
        let mut idx = [0i32; 4];
        // SAFETY: NEON is in the aarch64 base architecture; the stores write
        // the local arrays `lo`, `hi` (16 values each) and `idx` (4).
        unsafe {
            let obin = vmulq_f32(
                vsubq_f32(v.ori, vdupq_n_f32(ori)),
                vdupq_n_f32(bins_per_deg),
            );
            let mag = vmulq_f32(v.mag, v.w);
            let r0 = vcvtmq_s32_f32(v.rbin);
            let c0 = vcvtmq_s32_f32(v.cbin);
            let o0 = vcvtmq_s32_f32(obin);
            let rbin = vsubq_f32(v.rbin, vcvtq_f32_s32(r0));
            let cbin = vsubq_f32(v.cbin, vcvtq_f32_s32(c0));
            let obin = vsubq_f32(obin, vcvtq_f32_s32(o0));
            // o0 += N where o0 < 0, then o0 −= N where o0 ≥ N, as the portable loop.
            let nb = vdupq_n_s32(NB);
            let o0 = vbslq_s32(vcltzq_s32(o0), vaddq_s32(o0, nb), o0);
            let o0 = vbslq_s32(vcgeq_s32(o0, nb), vsubq_s32(o0, nb), o0);
            let v_r1 = vmulq_f32(mag, rbin);
            let v_r0 = vsubq_f32(mag, v_r1);
            let v_rc11 = vmulq_f32(v_r1, cbin);
            let v_rc10 = vsubq_f32(v_r1, v_rc11);
            let v_rc01 = vmulq_f32(v_r0, cbin);
            let v_rc00 = vsubq_f32(v_r0, v_rc01);
            let v_rco111 = vmulq_f32(v_rc11, obin);
            let v_rco101 = vmulq_f32(v_rc10, obin);
            let v_rco011 = vmulq_f32(v_rc01, obin);
            let v_rco001 = vmulq_f32(v_rc00, obin);
            // Per sample [r000, r001, r010, r011] in `lo`, [r100 … r111] in `hi`.
            vst4q_f32(
                lo.as_mut_ptr(),
                float32x4x4_t(
                    vsubq_f32(v_rc00, v_rco001),
                    v_rco001,
                    vsubq_f32(v_rc01, v_rco011),
                    v_rco011,
                ),
            );
            vst4q_f32(
                hi.as_mut_ptr(),
                float32x4x4_t(
                    vsubq_f32(v_rc10, v_rco101),
                    v_rco101,
                    vsubq_f32(v_rc11, v_rco111),
                    v_rco111,
                ),
            );
            let one = vdupq_n_s32(1);
            let cell = vmulq_n_s32(
                vaddq_s32(vmulq_n_s32(vaddq_s32(r0, one), D + 2), vaddq_s32(c0, one)),
                NB + 2,
            );
            vst1q_s32(idx.as_mut_ptr(), vaddq_s32(cell, o0));
        }
        for l in 0..n {
            let cell: &mut [f32; CELL] = usize::try_from(idx[l])
                .ok()
                .and_then(|i| hist.get_mut(i..i + CELL))
                .and_then(|c| c.try_into().ok())
                .expect("bins lie inside the padded histogram");
            // SAFETY: NEON is in the aarch64 base architecture; the loads and
            // stores cover cell[0..2], [C..C+2], [R..R+2] and [R+C..R+C+2],
            // inside the CELL values of `cell`, and lo/hi[4l..4l+4], l < 4.
            unsafe {
                let p = cell.as_mut_ptr();
                for (base, shares) in [(0, &lo), (R, &hi)] {
                    let q = p.add(base);
                    let h = vcombine_f32(vld1_f32(q), vld1_f32(q.add(C)));
                    let h = vaddq_f32(h, vld1q_f32(shares.as_ptr().add(4 * l)));
                    vst1_f32(q, vget_low_f32(h));
                    vst1_f32(q.add(C), vget_high_f32(h));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn textured(w: usize, h: usize) -> FloatImage {
        let data = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                128.0 + 60.0 * (x * 0.37).sin() * (y * 0.23).cos() + 0.5 * x
            })
            .collect();
        FloatImage::from_vec(w, h, data).unwrap()
    }

    #[test]
    fn descriptor_is_normalised_and_bounded() {
        let img = textured(64, 64);
        let mut s = DescScratch::default();
        let d = sift_descriptor(&img, (32.0, 31.5), 30.0, 2.5, &mut s);
        assert!(d
            .iter()
            .all(|&v| (0.0..=255.0).contains(&v) && v.fract() == 0.0));
        let norm = d.iter().map(|v| v * v).sum::<f32>().sqrt();
        // ‖v‖ = 512 before rounding to integers.
        assert!((norm - 512.0).abs() < 8.0, "{norm}");
    }

    #[test]
    fn flat_patch_gives_zero_descriptor() {
        let img = FloatImage::filled(40, 40, 9.0);
        let mut s = DescScratch::default();
        let d = sift_descriptor(&img, (20.0, 20.0), 0.0, 2.0, &mut s);
        assert!(d.iter().all(|&v| v == 0.0));
    }

    /// Naive twin of the sample loop: every offset of the square window.
    fn naive_samples(r: i32, cos_t: f32, sin_t: f32) -> Vec<(i32, i32)> {
        let mut v = Vec::new();
        for i in -r..=r {
            for j in -r..=r {
                let c_rot = j as f32 * cos_t - i as f32 * sin_t;
                let r_rot = j as f32 * sin_t + i as f32 * cos_t;
                let (rb, cb) = (r_rot + 2.0 - 0.5, c_rot + 2.0 - 0.5);
                if rb > -1.0 && rb < 4.0 && cb > -1.0 && cb < 4.0 {
                    v.push((i, j));
                }
            }
        }
        v
    }

    #[cfg(target_arch = "x86_64")]
    proptest::proptest! {
        /// The AVX2 and AVX-512 builds (where the CPU has them) give the
        /// portable build's bits.
        #[test]
        fn wide_builds_equal_portable_build(
            x in 14f32..50.0, y in 14f32..50.0, ori in 0f32..360.0, scl in 0.8f32..4.0,
        ) {
            let img = textured(64, 64);
            let mut scratch = DescScratch::default();
            let portable = sift_descriptor_body(&img, (x, y), ori, scl, &mut scratch);
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: AVX2 is available (checked above).
                let wide = unsafe { sift_descriptor_avx2(&img, (x, y), ori, scl, &mut scratch) };
                proptest::prop_assert!(portable.iter().zip(&wide).all(|(a, b)| a.to_bits() == b.to_bits()));
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: AVX-512F is available (checked above).
                let wide = unsafe { sift_descriptor_avx512(&img, (x, y), ori, scl, &mut scratch) };
                proptest::prop_assert!(portable.iter().zip(&wide).all(|(a, b)| a.to_bits() == b.to_bits()));
            }
        }
    }

    #[cfg(target_arch = "aarch64")]
    proptest::proptest! {
        /// The NEON build of step 3 gives the portable histogram, bit for
        /// bit: samples anywhere in the bins' range (every floor and
        /// orientation wrap), any keypoint orientation, any count (the
        /// padded last vector included).
        #[test]
        fn neon_histogram_equals_portable_histogram(
            samples in proptest::collection::vec(
                (-0.999f32..3.999, -0.999f32..3.999, 0f32..360.0, 0f32..400.0, 0f32..1.0), 0..70),
            ori in 0f32..=360.0,
        ) {
            let mut s = DescScratch::default();
            let len = samples.len();
            s.rbin = samples.iter().map(|p| p.0).collect();
            s.cbin = samples.iter().map(|p| p.1).collect();
            s.ori = samples.iter().map(|p| p.2).collect();
            s.mag = samples.iter().map(|p| p.3).collect();
            s.w = samples.iter().map(|p| p.4).collect();
            let mut want = [0.0f32; HIST_LEN];
            let mut got = [0.0f32; HIST_LEN];
            let neon = super::neon::Samples {
                rbin: &s.rbin, cbin: &s.cbin, ori: &s.ori, mag: &s.mag, w: &s.w,
            };
            super::neon::accumulate(&neon, ori, &mut got);
            accumulate(&mut s, len, ori, &mut want);
            proptest::prop_assert_eq!(got.map(f32::to_bits), want.map(f32::to_bits));
        }
    }

    proptest::proptest! {
        #[test]
        fn bin_window_keeps_every_sample(angle in 0f32..360.0, scl in 0.5f32..12.0) {
            let hw = 3.0 * scl;
            let r = cv_round(hw * std::f32::consts::SQRT_2 * 5.0 * 0.5);
            let a = angle * (std::f64::consts::PI / 180.0) as f32;
            let (c, s) = (a.cos() / hw, a.sin() / hw);
            for (i, j) in naive_samples(r, c, s) {
                let (lo, hi) = bin_window(i as f32, c, s, -(r as i64), r as i64);
                proptest::prop_assert!(lo <= j as i64 && j as i64 <= hi, "i {} j {} not in {}..{}", i, j, lo, hi);
            }
        }
    }

    proptest::proptest! {
        /// The run of [`inside_run`] is exactly the set of columns that
        /// pass the per-sample test, on every row of the window.
        #[test]
        fn inside_run_is_the_per_sample_test(angle in 0f32..360.0, scl in 0.5f32..12.0) {
            let hw = 3.0 * scl;
            let r = cv_round(hw * std::f32::consts::SQRT_2 * 5.0 * 0.5) as i64;
            let a = angle * (std::f64::consts::PI / 180.0) as f32;
            let (c, s) = (libm::cosf(a) / hw, libm::sinf(a) / hw);
            for i in -r..=r {
                let fi = i as f32;
                let naive: Vec<i64> = (-r..=r).filter(|&j| in_bins(j, fi, c, s)).collect();
                let (lo, hi) = bin_window(fi, c, s, -r, r);
                let run: Vec<i64> = match inside_run(fi, c, s, lo, hi) {
                    Some((p, q)) => (p..=q).collect(),
                    None => Vec::new(),
                };
                proptest::prop_assert_eq!(run, naive);
            }
        }
    }

    /// Naive finalisation: clamp at 0.2·‖raw‖, with ‖raw‖² summed in the
    /// order `first_norm`, then scale to 512 and round.
    fn naive_finalize(raw: &[f32; SIFT_DESCR_LEN], first_norm: fn(&[f32]) -> f32) -> Vec<f32> {
        let thr = first_norm(raw).sqrt() * 0.2;
        let clamped: Vec<f32> = raw.iter().map(|v| v.min(thr)).collect();
        let n2 = clamped.iter().fold(0.0f32, |a, c| a + c * c);
        let sc = 512.0 / n2.sqrt();
        clamped
            .iter()
            .map(|c| (c * sc).round_ties_even().clamp(0.0, 255.0))
            .collect()
    }

    /// OpenCV's SSE3 baseline: four interleaved partial sums, combined as
    /// (s0 + s2) + (s1 + s3).
    fn four_lanes(raw: &[f32]) -> f32 {
        let mut s = [0.0f32; 4];
        for (k, v) in raw.iter().enumerate() {
            s[k % 4] += v * v;
        }
        (s[0] + s[2]) + (s[1] + s[3])
    }

    /// The scalar order, which OpenCV's portable build does not use.
    fn sequential(raw: &[f32]) -> f32 {
        raw.iter().fold(0.0f32, |a, v| a + v * v)
    }

    /// The first norm's summation order changes the output on some inputs:
    /// a seeded search finds spiky histograms (so that clamping happens)
    /// whose result differs between the two orders, and on each of them
    /// `finalize` gives the four-lane result.
    #[test]
    fn first_norm_uses_four_interleaved_lanes() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut found = 0;
        for _ in 0..200_000 {
            let mut raw = [0.0f32; SIFT_DESCR_LEN];
            for v in raw.iter_mut() {
                *v = if rng.gen_bool(0.1) {
                    rng.gen_range(5.0..40.0)
                } else {
                    rng.gen_range(0.0..3.0)
                };
            }
            let lanes = naive_finalize(&raw, four_lanes);
            if lanes == naive_finalize(&raw, sequential) {
                continue;
            }
            let mut ours = raw;
            finalize(&mut ours);
            assert_eq!(ours.to_vec(), lanes, "finalize must sum in four lanes");
            found += 1;
            if found == 5 {
                return;
            }
        }
        panic!("the search found only {found} inputs where the summation order matters");
    }
}
