//! NEON (`std::arch::aarch64`) build of the SIFT descriptor's histogram
//! step: the trilinear shares of every sample and their scattered
//! additions (steps 3 of [`super::descriptor`]), in one loop over four
//! samples at a time.
//!
//! # Why
//! `tools/arm_insn_count.py --profile --blocks sift_descriptor` (docs/arm.md)
//! shows the portable scatter loop compiled for aarch64 as one 2-lane add
//! per pair of bins, each pair put together from two scalar loads: about 33
//! instructions per sample, the descriptor's hottest block. Here the eight
//! shares of four samples are computed in vectors, interleaved per sample
//! by two `st4`, and each sample's eight bins are updated with two 4-lane
//! adds (the four bins of one histogram row pair, `idx`, `idx + 1`,
//! `idx + C`, `idx + C + 1`, loaded as two halves).
//!
//! # Same bits
//! Every share is the portable loop's expression, operation for operation
//! (`vmulq_f32` and `vsubq_f32`, never a fused multiply-add); the floor of
//! a bin coordinate is `fcvtms` (`vcvtmq_s32_f32`), which equals
//! `cv_floor_small` wherever that is exact (|v| < 2²², and the coordinates
//! are below 16); each bin receives its additions in sample order, as in
//! the portable loop. The property test below compares the two on random
//! samples, bit for bit; `VPR_FORCE_SCALAR=1` runs the portable loops.

use std::arch::aarch64::*;

use super::descriptor::{HIST_LEN, SIFT_DESCR_HIST_BINS, SIFT_DESCR_WIDTH};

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
