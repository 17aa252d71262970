//! NEON (`std::arch::aarch64`) builds of hot loops that LLVM does not
//! vectorise well for aarch64 by itself.
//!
//! Each kernel performs, lane by lane, the same IEEE operations in the same
//! order as the portable loop it replaces (a multiply, then an add: never a
//! fused multiply-add), so it gives the same bits; a property test beside
//! each compares the two on random input, and `scripts/cross-test.sh` runs
//! them under qemu. They were chosen from the aarch64 instruction profile of
//! `tools/arm_insn_count.py --profile` (docs/arm.md).
//!
//! Advanced SIMD is part of the aarch64 base architecture, so there is no
//! run-time detection; `VPR_FORCE_SCALAR=1` selects the portable loops
//! instead ([`super::simd::neon`]), as it does for the x86_64 builds.

use std::arch::aarch64::*;

/// `V` vectors (`4V` values) from `p`, four per `ld1` where `V` allows:
/// the loads of the `f32` filters' NEON blocks (`filter_f32`,
/// `sep_filter_sparse`).
///
/// # Safety
/// `p .. p + 4V` must be readable.
#[inline(always)]
pub(crate) unsafe fn load<const V: usize>(p: *const f32) -> [float32x4_t; V] {
    let mut v = [vdupq_n_f32(0.0); V];
    // SAFETY: the caller's contract covers every load below.
    unsafe {
        if V % 4 == 0 {
            for g in 0..V / 4 {
                let q = vld1q_f32_x4(p.add(16 * g));
                v[4 * g..4 * g + 4].copy_from_slice(&[q.0, q.1, q.2, q.3]);
            }
        } else {
            for (i, x) in v.iter_mut().enumerate() {
                *x = vld1q_f32(p.add(4 * i));
            }
        }
    }
    v
}

/// Pixels per block of [`row_filter`]: eight 4-lane accumulators, which stay
/// in registers (with the tap's broadcast and loads) across the taps.
pub(crate) const ROW_BLOCK: usize = 32;

/// `dst[x] = Σⱼ k[j]·ext[x + j]` for the leading whole blocks of
/// [`ROW_BLOCK`] pixels of `dst`, in the order of
/// `filter::row_filter`: `k[0]·ext[x]`, then `+ k[j]·ext[x + j]` in
/// increasing `j`. Returns how many pixels it wrote (a multiple of
/// [`ROW_BLOCK`]); the caller filters the rest.
///
/// # Panics
/// If `k` is empty or `ext` is shorter than `dst.len() + k.len() − 1`.
pub(crate) fn row_filter(ext: &[f32], k: &[f32], dst: &mut [f32]) -> usize {
    assert!(!k.is_empty() && ext.len() + 1 >= dst.len() + k.len());
    let blocks = dst.len() / ROW_BLOCK;
    for b in 0..blocks {
        let x0 = b * ROW_BLOCK;
        // SAFETY: NEON is in the aarch64 base architecture; every load reads
        // ext[x0 + j + 4v .. + 4] with j < k.len() and 4v + 4 ≤ ROW_BLOCK, inside
        // ext by the assertion, and every store writes dst[x0 + 4v .. + 4],
        // inside dst since x0 + ROW_BLOCK ≤ dst.len().
        unsafe {
            let e = ext.as_ptr().add(x0);
            let mut acc = [vdupq_n_f32(0.0); ROW_BLOCK / 4];
            let k0 = vdupq_n_f32(k[0]);
            for (v, a) in acc.iter_mut().enumerate() {
                *a = vmulq_f32(k0, vld1q_f32(e.add(4 * v)));
            }
            for (j, &kj) in k.iter().enumerate().skip(1) {
                let kv = vdupq_n_f32(kj);
                for (v, a) in acc.iter_mut().enumerate() {
                    *a = vaddq_f32(*a, vmulq_f32(kv, vld1q_f32(e.add(j + 4 * v))));
                }
            }
            let d = dst.as_mut_ptr().add(x0);
            for (v, a) in acc.iter().enumerate() {
                vst1q_f32(d.add(4 * v), *a);
            }
        }
    }
    blocks * ROW_BLOCK
}

/// The horizontal pass of `resize::linear_exact_impl` on 8 pixels at a time:
/// `out[x] = (w0·v[i] + w1·v[i+1] + 2¹⁵) >> 16` with `i = ofs[x]`, where
/// `pairs[i] = v[i] | v[i+1] << 16` and `wpk[x] = w0 | w1 << 16`. NEON has
/// no gather: the four pairs of a vector are loaded one by one, then
/// multiplied (`u16 × u16 → u32`, exact), added pairwise and rounded as
/// the portable loop does, so every pixel is the same integer. Returns how
/// many leading pixels it wrote (a multiple of 8).
///
/// # Safety
/// Every `ofs[x]` for `x < out.len()` must index `pairs`, and `ofs` and
/// `wpk` must be at least as long as `out`.
pub(crate) unsafe fn resize_hpass(
    pairs: &[u32],
    ofs: &[u32],
    wpk: &[u32],
    out: &mut [u8],
) -> usize {
    debug_assert!(ofs.len() >= out.len() && wpk.len() >= out.len());
    let n = out.len() / 8 * 8;
    // SAFETY: NEON is in the aarch64 base architecture; x + 8 ≤ n ≤ the
    // lengths of `ofs`, `wpk` and `out`, and every offset indexes `pairs`
    // (the caller's contract).
    unsafe {
        let gather = |x: usize| -> uint32x4_t {
            let g = [
                *pairs.get_unchecked(*ofs.get_unchecked(x) as usize),
                *pairs.get_unchecked(*ofs.get_unchecked(x + 1) as usize),
                *pairs.get_unchecked(*ofs.get_unchecked(x + 2) as usize),
                *pairs.get_unchecked(*ofs.get_unchecked(x + 3) as usize),
            ];
            vld1q_u32(g.as_ptr())
        };
        let half = vdupq_n_u32(1 << 15);
        // Four pixels: (w0·lo, w1·hi) per pixel as u32, summed pairwise,
        // rounded and shifted to 16 bits.
        let four = |x: usize| -> uint16x4_t {
            let p = vreinterpretq_u16_u32(gather(x));
            let w = vreinterpretq_u16_u32(vld1q_u32(wpk.as_ptr().add(x)));
            let lo = vmull_u16(vget_low_u16(p), vget_low_u16(w));
            let hi = vmull_high_u16(p, w);
            vshrn_n_u32::<16>(vaddq_u32(vpaddq_u32(lo, hi), half))
        };
        for x in (0..n).step_by(8) {
            let r = vcombine_u16(four(x), four(x + 4));
            vst1_u8(out.as_mut_ptr().add(x), vmovn_u16(r));
        }
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Against the portable loop of `resize::linear_exact_impl`, pixel
        /// by pixel, on any pairs, offsets and weights (w0 + w1 = 256).
        #[test]
        fn resize_hpass_gives_the_portable_pixels(
            pairs in proptest::collection::vec(0u32..=0xffff_ffff, 1..64),
            px in proptest::collection::vec((any::<u32>(), 0u32..=256), 0..80),
        ) {
            // Each half of a pair is a vertical sum ≤ 256·255.
            let pairs: Vec<u32> = pairs.iter().map(|&p| (p & 0xffff) % 65281 | ((p >> 16) % 65281) << 16).collect();
            let ofs: Vec<u32> = px.iter().map(|&(o, _)| o % pairs.len() as u32).collect();
            let wpk: Vec<u32> = px.iter().map(|&(_, b)| (256 - b) | b << 16).collect();
            let want: Vec<u8> = ofs.iter().zip(&wpk).map(|(&i, &w)| {
                let p = pairs[i as usize];
                let v = (w & 0xffff) * (p & 0xffff) + (w >> 16) * (p >> 16);
                ((v + (1 << 15)) >> 16) as u8
            }).collect();
            let mut got = vec![0u8; px.len()];
            // SAFETY: every offset is reduced modulo pairs.len().
            let done = unsafe { resize_hpass(&pairs, &ofs, &wpk, &mut got) };
            prop_assert_eq!(done, px.len() / 8 * 8);
            prop_assert_eq!(&got[..done], &want[..done]);
        }
    }
}
