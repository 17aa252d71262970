//! `cv::sepFilter2D` with whole-row (vectorisable) loops that skip zero
//! taps: the same bits as [`sep_filter2d`]
//! at a fraction of the cost, for the kernels AKAZE uses (its Scharr-type
//! derivative kernels of size `2s + 1`, which have two or three non-zero
//! taps out of up to nine, Scharr's 3-tap kernels and small Gaussians).
//!
//! # Why skipping zero taps keeps OpenCV's bits
//! A zero tap contributes `0·x = ±0`, and adding `±0` to a non-zero sum
//! leaves it unchanged; so OpenCV's sum equals the sum of its non-zero
//! terms taken in OpenCV's order, except possibly for the sign of a zero
//! result. The order is kept where it matters (see
//! [`sep_filter2d`]'s table):
//! - rows, general path (length > 5, or not symmetric/antisymmetric):
//!   `Σ kᵢ·sᵢ` over the non-zero taps in increasing `i`;
//! - rows, folded small path (length 3 or 5, symmetric or antisymmetric):
//!   `(centre + pair₁) + pair₂` over the non-zero terms; OpenCV's SIMD loop
//!   adds the same two operands last in the other order (see `row_terms`);
//! - columns, folded path: `k'₀·c + Σ k'ⱼ(bⱼ ± aⱼ)` over the non-zero `k'ⱼ`,
//!   in increasing `j` (see `column_terms` for 3 taps); general path:
//!   `Σ kᵢ·sᵢ` in order.
//!
//! OpenCV adds `delta` (here 0) right after the first column term, so its
//! output is never `−0`; adding `+0` last does the same here. The kernels
//! OpenCV special-cases (`[1, ±2, 1]`, `[1, 0, −2, 0, 1]`, length 1) and
//! other borders are passed to `sep_filter2d`.
//!
//! # Performance
//! The two passes are fused through the ring of
//! [`filter_f32`](super::filter_f32)'s separable filter: each source row is
//! row-filtered once into a ring of the `2r + 1` rows the column kernel
//! spans, and each output row is the column pass over the ring. The
//! row-filtered image is never stored whole, so it stays in the cache
//! between the passes. Each output sample is the same sum, in the same
//! order, as with a whole intermediate image.
//!
//! Both passes accumulate blocks of 64 outputs (128 in the AVX-512 build)
//! in registers over all terms, and store each output once; on x86_64 the
//! AVX2 and AVX-512 builds of that loop are chosen at run time, on aarch64
//! its NEON build (`neon`, unless `VPR_FORCE_SCALAR=1`); no FMA: the same
//! operations, so the same bits. `SparseRows` hands out one output
//! row at a time, so that a caller can run several filters side by side
//! and combine their rows while they are in the cache (AKAZE's conductivity
//! from both Scharr derivatives, its Hessian determinant from three second
//! derivatives) without storing the filtered images; `for_row_bands` runs
//! such row loops in bands over the rayon pool (one band on one thread).

use super::border::BorderMode;
use super::filter_f32::RowRing;
use super::float::FloatImage;
use super::sep_filter::sep_filter2d;
use crate::error::Result;
use rayon::prelude::*;

/// Longest row kernel OpenCV filters with its folded small-kernel loops.
const SMALL_ROW_KSIZE: usize = 5;

#[derive(Clone, Copy, PartialEq, Eq)]
enum Symmetry {
    Symmetric,
    Antisymmetric,
    General,
}

/// OpenCV's `getKernelType` symmetry (odd length, centre anchor).
fn symmetry(k: &[f32]) -> Symmetry {
    let n = k.len();
    if n % 2 == 1 && (0..n).all(|i| k[i] == k[n - 1 - i]) {
        Symmetry::Symmetric
    } else if n % 2 == 1 && (0..n).all(|i| k[i] == -k[n - 1 - i]) {
        Symmetry::Antisymmetric
    } else {
        Symmetry::General
    }
}

/// One weighted term of the row pass: `(weight, offsets)`; a folded term
/// reads `ext[x + o₁] ± ext[x + o₂]`.
#[derive(Clone, Copy)]
enum Term {
    One(f32, usize),
    Sum(f32, usize, usize),
    Diff(f32, usize, usize),
}

/// The row-pass terms in OpenCV's order, or `None` for the kernels OpenCV
/// special-cases (`[1, 2, 1]`, `[1, −2, 1]`, `[1, 0, −2, 0, 1]`, length 1).
///
/// The folded small path (length 3 or 5) sums `((centre + pair₁) + pair₂)`
/// in its pair and tail loops and `pair₂ + (centre + pair₁)` in its SIMD
/// loop: the same two operands of the last addition, so the same bits.
fn row_terms(k: &[f32]) -> Option<Vec<Term>> {
    let n = k.len();
    let sym = symmetry(k);
    if sym == Symmetry::General || n > SMALL_ROW_KSIZE {
        let t: Vec<Term> = k
            .iter()
            .enumerate()
            .filter(|(_, &v)| v != 0.0)
            .map(|(i, &v)| Term::One(v, i))
            .collect();
        return (!t.is_empty()).then_some(t);
    }
    let r = n / 2;
    let kc = &k[r..];
    let special = n == 1
        || (sym == Symmetry::Symmetric
            && ((n == 3 && kc[0].abs() == 2.0 && kc[1] == 1.0) || kc == [-2.0, 0.0, 1.0]));
    if special {
        return None;
    }
    let mut t = Vec::new();
    if sym == Symmetry::Symmetric && k[r] != 0.0 {
        t.push(Term::One(k[r], r));
    }
    for j in 1..=r {
        let kj = k[r + j];
        if kj != 0.0 {
            t.push(match sym {
                Symmetry::Symmetric => Term::Sum(kj, r - j, r + j),
                _ => Term::Diff(kj, r + j, r - j),
            });
        }
    }
    (!t.is_empty()).then_some(t)
}

/// The column-pass terms (offsets relative to `y − anchor`), or `None` for
/// the 3-tap kernels OpenCV special-cases (`[1, ±2, 1]`-like).
///
/// 3-tap columns: OpenCV's SIMD loop computes `(a + b)·k'₁ + (c·k'₀ + δ)`
/// and its tail `((a + b)·k'₁ + c·k'₀) + δ`: with `δ = 0` both are the sum
/// of the same two terms (up to the sign of zero, fixed by the final `+0`).
fn column_terms(k: &[f32]) -> Option<Vec<Term>> {
    let n = k.len();
    let sym = symmetry(k);
    if n == 3 && sym == Symmetry::Symmetric && k[1].abs() == 2.0 && k[2] == 1.0 {
        return None;
    }
    let t: Vec<Term> = if sym == Symmetry::General {
        k.iter()
            .enumerate()
            .filter(|(_, &v)| v != 0.0)
            .map(|(i, &v)| Term::One(v, i))
            .collect()
    } else {
        let r = n / 2;
        let mut t = Vec::new();
        if sym == Symmetry::Symmetric && k[r] != 0.0 {
            t.push(Term::One(k[r], r));
        }
        for j in 1..=r {
            let kj = k[r + j];
            if kj != 0.0 {
                t.push(match sym {
                    Symmetry::Symmetric => Term::Sum(kj, r + j, r - j),
                    _ => Term::Diff(kj, r + j, r - j),
                });
            }
        }
        if n == 3 && t.len() > 2 {
            return None;
        }
        t
    };
    (!t.is_empty()).then_some(t)
}

/// Most non-zero terms of one pass (the longest kernel AKAZE filters with
/// has 9 taps); longer kernels go to [`sep_filter2d`].
const MAX_TERMS: usize = 16;

/// Where a term's source row starts in the pass's buffer: the extended row
/// shifted by the term's offset (row pass), or ring row `(first + o) mod
/// span` of width `w` (column pass).
#[derive(Clone, Copy)]
enum Rows {
    Shift,
    Ring { first: usize, span: usize, w: usize },
}

impl Rows {
    #[inline(always)]
    fn at(self, o: usize) -> usize {
        match self {
            Rows::Shift => o,
            Rows::Ring { first, span, w } => (first + o) % span * w,
        }
    }
}

impl Term {
    /// The term with its offsets turned into start indices in the pass's
    /// buffer (once per call, not once per block: a ring offset costs a
    /// division).
    #[inline(always)]
    fn resolved(self, rows: Rows) -> Term {
        match self {
            Term::One(k, o) => Term::One(k, rows.at(o)),
            Term::Sum(k, o1, o2) => Term::Sum(k, rows.at(o1), rows.at(o2)),
            Term::Diff(k, o1, o2) => Term::Diff(k, rows.at(o1), rows.at(o2)),
        }
    }
}

/// Pixels accumulated together in registers: every term adds into `BLOCK`
/// independent sums (so the adds of one term do not wait for the previous
/// term's), and each output is stored once. 64 fills 4 AVX-512, 8 AVX2 or
/// 16 NEON registers.
const BLOCK: usize = 64;
/// [`BLOCK`] of the AVX-512 build.
#[cfg(target_arch = "x86_64")]
const BLOCK_AVX512: usize = 128;
/// The narrower block that finishes a row.
const TAIL_BLOCK: usize = 16;
/// The block of rows shorter than [`TAIL_BLOCK`].
const SHORT_BLOCK: usize = 4;

/// `dst[x] = t₀(x) + t₁(x) + …` left to right over the terms (then `+ 0`
/// with `plus_zero`), the order of OpenCV's loops (module docs): the first
/// term is `k·a`, `(a + b)·k` or `a − b` (`(a − b)·k` unless `k = 1`), each
/// further term adds `k·a`, `(a + b)·k` or `(a − b)·k`, where `a`, `b` are
/// the term's source rows in `base` (see [`Rows`]). Blocks of `B` outputs
/// (then of [`TAIL_BLOCK`], then of [`SHORT_BLOCK`]) run every term before
/// they are stored; each output sees the same operations in the same order
/// for any block, so a row's last block may overlap the one before it
/// (recomputing some outputs, to the same bits) instead of finishing the
/// row one output at a time. Only rows shorter than `SHORT_BLOCK` (the
/// `rx` border columns `RowRing` filters apart) take the one-output loop.
#[inline(always)]
fn eval_body<const B: usize>(
    terms: &[Term],
    base: &[f32],
    rows: Rows,
    dst: &mut [f32],
    plus_zero: bool,
) {
    if let Rows::Ring { .. } = rows {
        let mut buf = [Term::One(0.0, 0); MAX_TERMS];
        return eval_resolved::<B>(resolve(terms, rows, &mut buf), base, dst, plus_zero);
    }
    eval_resolved::<B>(terms, base, dst, plus_zero)
}

/// The terms with their offsets resolved for `rows` ([`Term::resolved`]),
/// into `buf`. Only ring passes need it (a row pass's offsets already are
/// start indices); callers keep the two cases apart, so that each compiles
/// to its own loop.
#[inline(always)]
fn resolve<'t>(terms: &[Term], rows: Rows, buf: &'t mut [Term; MAX_TERMS]) -> &'t [Term] {
    assert!(terms.len() <= MAX_TERMS, "at most MAX_TERMS terms");
    for (r, &t) in buf.iter_mut().zip(terms) {
        *r = t.resolved(rows);
    }
    &buf[..terms.len()]
}

/// [`eval_body`] once the terms' offsets are start indices in `base`
/// ([`Term::resolved`]; a row pass's offsets already are).
#[inline(always)]
fn eval_resolved<const B: usize>(terms: &[Term], base: &[f32], dst: &mut [f32], plus_zero: bool) {
    let w = dst.len();
    let full = w / B * B;
    eval_blocks::<B>(terms, base, &mut dst[..full], 0, plus_zero);
    if full < w && w >= TAIL_BLOCK {
        let part = full + (w - full) / TAIL_BLOCK * TAIL_BLOCK;
        eval_blocks::<TAIL_BLOCK>(terms, base, &mut dst[full..part], full, plus_zero);
        if part < w {
            let x = w - TAIL_BLOCK;
            eval_blocks::<TAIL_BLOCK>(terms, base, &mut dst[x..], x, plus_zero);
        }
    } else if full < w && w >= SHORT_BLOCK {
        let part = w / SHORT_BLOCK * SHORT_BLOCK;
        eval_blocks::<SHORT_BLOCK>(terms, base, &mut dst[..part], 0, plus_zero);
        if part < w {
            let x = w - SHORT_BLOCK;
            eval_blocks::<SHORT_BLOCK>(terms, base, &mut dst[x..], x, plus_zero);
        }
    } else {
        eval_blocks::<1>(terms, base, &mut dst[full..], full, plus_zero);
    }
}

/// Outputs `x0 .. x0 + dst.len()` (a multiple of `B`) in blocks of `B`;
/// the terms' offsets are start indices in `base` ([`Term::resolved`]).
#[inline(always)]
fn eval_blocks<const B: usize>(
    terms: &[Term],
    base: &[f32],
    dst: &mut [f32],
    x0: usize,
    plus_zero: bool,
) {
    let src = |o: usize, x: usize| -> &[f32; B] {
        let at = o + x;
        base[at..at + B].try_into().expect("B values")
    };
    for (b, out) in dst.chunks_exact_mut(B).enumerate() {
        let x = x0 + b * B;
        let mut acc = [0.0f32; B];
        match terms[0] {
            Term::One(k, o) => {
                for (d, &v) in acc.iter_mut().zip(src(o, x)) {
                    *d = k * v;
                }
            }
            Term::Sum(k, o1, o2) => {
                for (d, (&p, &q)) in acc.iter_mut().zip(src(o1, x).iter().zip(src(o2, x))) {
                    *d = (p + q) * k;
                }
            }
            Term::Diff(k, o1, o2) => {
                let it = acc.iter_mut().zip(src(o1, x).iter().zip(src(o2, x)));
                if k == 1.0 {
                    it.for_each(|(d, (&p, &q))| *d = p - q);
                } else {
                    it.for_each(|(d, (&p, &q))| *d = (p - q) * k);
                }
            }
        }
        for &t in &terms[1..] {
            match t {
                Term::One(k, o) => {
                    for (d, &v) in acc.iter_mut().zip(src(o, x)) {
                        *d += k * v;
                    }
                }
                Term::Sum(k, o1, o2) => {
                    for (d, (&p, &q)) in acc.iter_mut().zip(src(o1, x).iter().zip(src(o2, x))) {
                        *d += (p + q) * k;
                    }
                }
                Term::Diff(k, o1, o2) => {
                    for (d, (&p, &q)) in acc.iter_mut().zip(src(o1, x).iter().zip(src(o2, x))) {
                        *d += (p - q) * k;
                    }
                }
            }
        }
        if plus_zero {
            acc.iter_mut().for_each(|v| *v += 0.0);
        }
        out.copy_from_slice(&acc);
    }
}

/// [`eval_body`] compiled for AVX2 (8 lanes; still no FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn eval_avx2(terms: &[Term], base: &[f32], rows: Rows, dst: &mut [f32], plus_zero: bool) {
    eval_body::<BLOCK>(terms, base, rows, dst, plus_zero)
}

/// [`eval_body`] compiled for AVX-512 (16 lanes; still no FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn eval_avx512(terms: &[Term], base: &[f32], rows: Rows, dst: &mut [f32], plus_zero: bool) {
    eval_body::<BLOCK_AVX512>(terms, base, rows, dst, plus_zero)
}

/// The build of [`eval_body`] a filter runs: the widest vector unit
/// available, chosen once per filter (the check costs more than a short
/// row's pass); every build gives the same bits.
#[derive(Clone, Copy)]
enum Build {
    Portable,
    #[cfg(target_arch = "aarch64")]
    Neon,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Build {
    fn pick() -> Build {
        #[cfg(target_arch = "x86_64")]
        if super::simd::avx512() {
            return Build::Avx512;
        }
        #[cfg(target_arch = "x86_64")]
        if super::simd::avx2() {
            return Build::Avx2;
        }
        #[cfg(target_arch = "aarch64")]
        if super::simd::neon() {
            return Build::Neon;
        }
        Build::Portable
    }

    /// [`eval_body`] in this build. Rows shorter than [`SHORT_BLOCK`] (the
    /// border columns of a row pass) take the inlined one-output loop,
    /// which every build shares.
    #[inline]
    fn eval(self, terms: &[Term], base: &[f32], rows: Rows, dst: &mut [f32], plus_zero: bool) {
        if dst.len() < SHORT_BLOCK {
            return eval_body::<1>(terms, base, rows, dst, plus_zero);
        }
        match self {
            Build::Portable => eval_body::<BLOCK>(terms, base, rows, dst, plus_zero),
            #[cfg(target_arch = "aarch64")]
            Build::Neon => match rows {
                Rows::Shift => neon::eval(terms, base, dst, plus_zero),
                Rows::Ring { .. } => {
                    let mut buf = [Term::One(0.0, 0); MAX_TERMS];
                    neon::eval(resolve(terms, rows, &mut buf), base, dst, plus_zero)
                }
            },
            // SAFETY: `pick` chose this build after `avx2()` checked that
            // the CPU supports AVX2.
            #[cfg(target_arch = "x86_64")]
            Build::Avx2 => unsafe { eval_avx2(terms, base, rows, dst, plus_zero) },
            // SAFETY: `pick` chose this build after `avx512()` checked that
            // the CPU supports AVX-512F.
            #[cfg(target_arch = "x86_64")]
            Build::Avx512 => unsafe { eval_avx512(terms, base, rows, dst, plus_zero) },
        }
    }
}

/// The NEON build of the term loop (aarch64): [`eval_resolved`]'s blocks
/// with the same operations per output in the same order, so the same bits
/// (the property tests below compare it with the one-output loop).
///
/// For aarch64 LLVM compiles the portable 64-output block with its
/// accumulators on the stack: every term loads and stores the 64 sums
/// around its own loads and arithmetic. Here sixteen 4-lane accumulators
/// stay in registers over all terms, each term's sources are read four
/// vectors per `ld1`, and a term is `vmulq_f32` of the two operands as the
/// portable loop orders them, added by `vaddq_f32` (never a fused
/// multiply-add). Rows end as the portable loop ends them: blocks of 16,
/// then one block of 16 overlapping the one before it, or for rows of 4 to
/// 15 outputs blocks of 4 and an overlapping last one.
#[cfg(target_arch = "aarch64")]
mod neon {
    use std::arch::aarch64::*;

    use super::{Term, BLOCK, SHORT_BLOCK, TAIL_BLOCK};
    use crate::image::neon::load;

    /// `acc[i] = f(acc[i], a[i], b[i])` for the `V` vectors of one term.
    #[inline(always)]
    fn each<const V: usize>(
        acc: &mut [float32x4_t; V],
        a: &[float32x4_t; V],
        b: &[float32x4_t; V],
        f: impl Fn(float32x4_t, float32x4_t, float32x4_t) -> float32x4_t,
    ) {
        for ((d, &p), &q) in acc.iter_mut().zip(a).zip(b) {
            *d = f(*d, p, q);
        }
    }

    /// The `4V` outputs from `x` on, into `dst[x..]`: `eval_blocks`'s block.
    ///
    /// # Safety
    /// Every term's offsets plus `x + 4V` must be at most `base.len()`, and
    /// `x + 4V` at most `dst.len()`.
    #[inline(always)]
    unsafe fn block<const V: usize>(
        terms: &[Term],
        base: &[f32],
        dst: &mut [f32],
        x: usize,
        plus_zero: bool,
    ) {
        // SAFETY: the caller's contract bounds every load and the store.
        unsafe {
            let at = |o: usize| load::<V>(base.as_ptr().add(o + x));
            let mut acc = [vdupq_n_f32(0.0); V];
            match terms[0] {
                Term::One(k, o) => {
                    let kv = vdupq_n_f32(k);
                    let a = at(o);
                    each(&mut acc, &a, &a, |_, p, _| vmulq_f32(kv, p));
                }
                Term::Sum(k, o1, o2) => {
                    let kv = vdupq_n_f32(k);
                    each(&mut acc, &at(o1), &at(o2), |_, p, q| {
                        vmulq_f32(vaddq_f32(p, q), kv)
                    });
                }
                Term::Diff(k, o1, o2) => {
                    let (a, b) = (at(o1), at(o2));
                    if k == 1.0 {
                        each(&mut acc, &a, &b, |_, p, q| vsubq_f32(p, q));
                    } else {
                        let kv = vdupq_n_f32(k);
                        each(&mut acc, &a, &b, |_, p, q| vmulq_f32(vsubq_f32(p, q), kv));
                    }
                }
            }
            for &t in &terms[1..] {
                match t {
                    Term::One(k, o) => {
                        let kv = vdupq_n_f32(k);
                        let a = at(o);
                        each(&mut acc, &a, &a, |d, p, _| vaddq_f32(d, vmulq_f32(kv, p)));
                    }
                    Term::Sum(k, o1, o2) => {
                        let kv = vdupq_n_f32(k);
                        each(&mut acc, &at(o1), &at(o2), |d, p, q| {
                            vaddq_f32(d, vmulq_f32(vaddq_f32(p, q), kv))
                        });
                    }
                    Term::Diff(k, o1, o2) => {
                        let kv = vdupq_n_f32(k);
                        each(&mut acc, &at(o1), &at(o2), |d, p, q| {
                            vaddq_f32(d, vmulq_f32(vsubq_f32(p, q), kv))
                        });
                    }
                }
            }
            if plus_zero {
                let z = vdupq_n_f32(0.0);
                acc.iter_mut().for_each(|a| *a = vaddq_f32(*a, z));
            }
            let d = dst.as_mut_ptr().add(x);
            for (i, a) in acc.iter().enumerate() {
                vst1q_f32(d.add(4 * i), *a);
            }
        }
    }

    /// `eval_resolved` with NEON blocks: `dst` (at least [`SHORT_BLOCK`]
    /// outputs) from the terms, whose offsets are start indices in `base`.
    ///
    /// # Panics
    /// If `dst` is shorter than `SHORT_BLOCK`, `terms` is empty, or a
    /// term reads past `base`.
    pub(super) fn eval(terms: &[Term], base: &[f32], dst: &mut [f32], plus_zero: bool) {
        let w = dst.len();
        let reach = terms
            .iter()
            .map(|t| match *t {
                Term::One(_, o) => o,
                Term::Sum(_, a, b) | Term::Diff(_, a, b) => a.max(b),
            })
            .max()
            .expect("at least one term");
        assert!(
            w >= SHORT_BLOCK && reach + w <= base.len(),
            "terms inside the buffer"
        );
        const V: usize = BLOCK / 4;
        const VT: usize = TAIL_BLOCK / 4;
        const VS: usize = SHORT_BLOCK / 4;
        let full = w / BLOCK * BLOCK;
        // SAFETY: every block below lies inside 0..w, and each term reads
        // base[o + x .. o + x + 4V] with o + w ≤ base.len() (asserted).
        unsafe {
            for x in (0..full).step_by(BLOCK) {
                block::<V>(terms, base, dst, x, plus_zero);
            }
            if full < w && w >= TAIL_BLOCK {
                let part = full + (w - full) / TAIL_BLOCK * TAIL_BLOCK;
                for x in (full..part).step_by(TAIL_BLOCK) {
                    block::<VT>(terms, base, dst, x, plus_zero);
                }
                if part < w {
                    block::<VT>(terms, base, dst, w - TAIL_BLOCK, plus_zero);
                }
            } else if full < w {
                let part = w / SHORT_BLOCK * SHORT_BLOCK;
                for x in (0..part).step_by(SHORT_BLOCK) {
                    block::<VS>(terms, base, dst, x, plus_zero);
                }
                if part < w {
                    block::<VS>(terms, base, dst, w - SHORT_BLOCK, plus_zero);
                }
            }
        }
    }
}

/// The output rows of one `sepFilter2D` in order, one at a time, so that
/// several filters can run row by row side by side (and their rows be
/// combined while they are in the cache) without storing whole images.
pub(crate) struct SparseRows<'a> {
    kind: Kind<'a>,
}

enum Kind<'a> {
    /// The row ring and both passes' terms.
    Ring {
        ring: RowRing<'a>,
        rt: Vec<Term>,
        ct: Vec<Term>,
        build: Build,
    },
    /// Kernels and borders this module does not handle: the rows of the
    /// whole image filtered by [`sep_filter2d`].
    Dense { img: FloatImage, y: usize },
}

impl<'a> SparseRows<'a> {
    /// The filter of the row-major `(data, width, height)` image, producing
    /// rows from `y0` on. Fails as [`sep_filter2d`] does (empty image or kernel).
    pub(crate) fn new(
        (src, w, h): (&'a [f32], usize, usize),
        kx: &[f32],
        ky: &[f32],
        border: BorderMode,
        y0: usize,
    ) -> Result<Self> {
        let kind = match fast_terms(kx, ky, border).filter(|_| w > 0 && h > 0) {
            Some((rt, ct)) => {
                let build = Build::pick();
                let ring = RowRing::new(
                    (src, w, h),
                    (kx.len() / 2, ky.len() / 2),
                    border,
                    y0,
                    &mut row_pass_of(&rt, build),
                );
                Kind::Ring {
                    ring,
                    rt,
                    ct,
                    build,
                }
            }
            _ => {
                let img = FloatImage::from_vec(w, h, src[..w * h].to_vec()).expect("w·h pixels");
                Kind::Dense {
                    img: sep_filter2d(&img, kx, ky, 0.0, border)?,
                    y: y0,
                }
            }
        };
        Ok(SparseRows { kind })
    }

    /// The next output row, into `dst` (the image's width).
    pub(crate) fn next_row(&mut self, dst: &mut [f32]) {
        match &mut self.kind {
            Kind::Ring {
                ring,
                rt,
                ct,
                build,
            } => {
                ring.advance(&mut row_pass_of(rt, *build));
                let (base, first, span) = ring.window();
                let w = dst.len();
                build.eval(ct, base, Rows::Ring { first, span, w }, dst, true);
            }
            Kind::Dense { img, y } => {
                dst.copy_from_slice(img.row(*y));
                *y += 1;
            }
        }
    }
}

/// Both passes' terms, or `None` where [`sep_filter2d`] serves: kernels
/// OpenCV special-cases, too many taps, or borders other than
/// `BORDER_REFLECT_101` and `BORDER_REPLICATE`.
fn fast_terms(kx: &[f32], ky: &[f32], border: BorderMode) -> Option<(Vec<Term>, Vec<Term>)> {
    let plain = matches!(border, BorderMode::Reflect101 | BorderMode::Replicate);
    let (rt, ct) = row_terms(kx).zip(column_terms(ky))?;
    (plain && rt.len() <= MAX_TERMS && ct.len() <= MAX_TERMS).then_some((rt, ct))
}

/// The row pass of the terms `rt`: output `x` reads the extended row at `x + o`.
fn row_pass_of(rt: &[Term], build: Build) -> impl FnMut(&[f32], &mut [f32]) + '_ {
    move |ext: &[f32], dst: &mut [f32]| build.eval(rt, ext, Rows::Shift, dst, false)
}

/// Runs `f(rows, outputs)` over bands of the rows `0..h` of `N` row-major
/// outputs of width `w` (each output's slice holding the band's rows), in
/// parallel when the pool has more than one thread; the band results in
/// band order.
///
/// With one thread the image is one band. Otherwise bands (two per thread)
/// are at least `8·halo` rows tall, since each band's filters re-filter the
/// `2·halo` rows around it. Callers compute every output row the same way in
/// any band, so the band count, which follows the pool size, changes no bit.
pub(crate) fn for_row_bands<const N: usize, R: Send>(
    w: usize,
    h: usize,
    halo: usize,
    outs: [&mut [f32]; N],
    f: impl Fn(std::ops::Range<usize>, [&mut [f32]; N]) -> R + Sync,
) -> Vec<R> {
    let threads = rayon::current_num_threads();
    let bands = if threads == 1 || w == 0 {
        1
    } else {
        (threads * 2).min(h / (8 * halo.max(1))).max(1)
    };
    let band_rows = h.div_ceil(bands).max(1);
    if bands == 1 {
        return vec![f(0..h, outs)];
    }
    let mut per_band: Vec<Vec<&mut [f32]>> =
        (0..h.div_ceil(band_rows)).map(|_| Vec::new()).collect();
    for out in outs {
        for (b, chunk) in out[..w * h].chunks_mut(band_rows * w).enumerate() {
            per_band[b].push(chunk);
        }
    }
    per_band
        .into_par_iter()
        .enumerate()
        .map(|(b, o)| {
            let y0 = b * band_rows;
            let o: [&mut [f32]; N] = o
                .try_into()
                .unwrap_or_else(|_| unreachable!("N slices per band"));
            f(y0..(y0 + band_rows).min(h), o)
        })
        .collect()
}

/// `cv::sepFilter2D(src, dst, CV_32F, kx, ky, Point(-1,-1), 0, border)`
/// into `dst` (`w·h` values), bit-identical to [`sep_filter2d`], in bands
/// over the pool (see [`for_row_bands`]). `src` is the row-major
/// `(data, width, height)` image.
///
/// Fails as `sep_filter2d` does (empty image or kernel).
pub(crate) fn sep_filter2d_sparse_into(
    src: (&[f32], usize, usize),
    kx: &[f32],
    ky: &[f32],
    border: BorderMode,
    dst: &mut [f32],
) -> Result<()> {
    let (w, h) = (src.1, src.2);
    if w == 0 || h == 0 || fast_terms(kx, ky, border).is_none() {
        let img = FloatImage::from_vec(w, h, src.0[..w * h].to_vec()).expect("w·h pixels");
        dst[..w * h].copy_from_slice(sep_filter2d(&img, kx, ky, 0.0, border)?.data());
        return Ok(());
    }
    let halo = kx.len().max(ky.len()) / 2;
    for_row_bands(w, h, halo, [dst], |rows, [band]| {
        let mut f = SparseRows::new(src, kx, ky, border, rows.start)?;
        for row in band.chunks_exact_mut(w) {
            f.next_row(row);
        }
        Ok(())
    })
    .into_iter()
    .collect()
}

/// `cv::sepFilter2D(src, dst, CV_32F, kx, ky, Point(-1,-1), 0, border)`,
/// bit-identical to [`sep_filter2d`] (for any border; the fast path serves
/// `BORDER_REFLECT_101` and `BORDER_REPLICATE`).
///
/// Fails as `sep_filter2d` does (empty image or kernel).
pub fn sep_filter2d_sparse(
    src: &FloatImage,
    kx: &[f32],
    ky: &[f32],
    border: BorderMode,
) -> Result<FloatImage> {
    let (w, h) = (src.width(), src.height());
    let mut data = vec![0.0f32; w * h];
    sep_filter2d_sparse_into((src.data(), w, h), kx, ky, border, &mut data)?;
    Ok(FloatImage::from_vec(w, h, data).expect("w·h pixels"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn image(w: usize, h: usize, seed: u64) -> FloatImage {
        let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        let data = (0..w * h)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                // Some exact zeros and repeated values, to exercise signed zeros.
                let v = (s >> 40) % 64;
                if v < 8 {
                    0.0
                } else {
                    v as f32 / 37.0 - 0.8
                }
            })
            .collect();
        FloatImage::from_vec(w, h, data).unwrap()
    }

    /// AKAZE's kernels for scale `s`: difference and smoothing.
    fn kernels(s: usize) -> (Vec<f32>, Vec<f32>) {
        let n = 2 * s + 1;
        let w = 10.0f32 / 3.0;
        let norm = 1.0f32 / (2.0 * s as f32 * (w + 2.0));
        let mut sm = vec![0.0f32; n];
        sm[0] = norm;
        sm[s] = w * norm;
        sm[n - 1] = norm;
        let mut d = vec![0.0f32; n];
        d[0] = -1.0;
        d[n - 1] = 1.0;
        (d, sm)
    }

    /// Scharr's kernels and a 5-tap Gaussian (σ = 1) as OpenCV builds it.
    fn dense_kernels(which: u8) -> (Vec<f32>, Vec<f32>) {
        let g = crate::image::kernel::gaussian_kernel_f32(5, 1.0).unwrap();
        match which % 3 {
            0 => (vec![-1.0, 0.0, 1.0], vec![3.0, 10.0, 3.0]),
            1 => (vec![3.0, 10.0, 3.0], vec![-1.0, 0.0, 1.0]),
            _ => (g.clone(), g),
        }
    }

    fn bits_of(v: &[f32]) -> Vec<u32> {
        v.iter().map(|v| v.to_bits()).collect()
    }

    fn bits(img: &FloatImage) -> Vec<u32> {
        img.data().iter().map(|v| v.to_bits()).collect()
    }

    /// The sparse filter against the dense `sep_filter2d` at scale `s`
    /// (`s = 1`: the dense 3-tap kernels), the derivative along x or y.
    fn matches_dense(
        w: usize,
        h: usize,
        s: usize,
        seed: u64,
        dx: bool,
        replicate: bool,
    ) -> std::result::Result<(), TestCaseError> {
        let img = image(w, h, seed);
        let (d, sm) = if s == 1 { dense_kernels(0) } else { kernels(s) };
        let (kx, ky) = if dx { (d, sm) } else { (sm, d) };
        let b = if replicate {
            BorderMode::Replicate
        } else {
            BorderMode::Reflect101
        };
        let fast = sep_filter2d_sparse(&img, &kx, &ky, b).unwrap();
        let dense = sep_filter2d(&img, &kx, &ky, 0.0, b).unwrap();
        prop_assert_eq!(bits(&fast), bits(&dense));
        Ok(())
    }

    /// The portable build (any block size), the AVX2, AVX-512 and NEON
    /// builds of the blocked term loop against the one-output loop
    /// (`eval_body::<1>`), for row passes and ring-column passes (each
    /// build the CPU supports is called directly).
    fn builds_agree_on(
        w: usize,
        s: usize,
        dx: bool,
        col: bool,
        first: usize,
        seed: u64,
    ) -> std::result::Result<(), TestCaseError> {
        let (d, sm) = if s == 1 { dense_kernels(0) } else { kernels(s) };
        let k = if dx { d } else { sm };
        let terms = if col { column_terms(&k) } else { row_terms(&k) }.unwrap();
        let span = k.len();
        let base = image(w + 2 * s + 2, span, seed).data().to_vec();
        let rows = if col {
            Rows::Ring {
                first: first % span,
                span,
                w,
            }
        } else {
            Rows::Shift
        };
        let mut want = vec![0.0f32; w];
        eval_body::<1>(&terms, &base, rows, &mut want, col);
        let mut got = vec![f32::NAN; w];
        eval_body::<BLOCK>(&terms, &base, rows, &mut got, col);
        prop_assert_eq!(bits_of(&got), bits_of(&want));
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                got.fill(f32::NAN);
                // SAFETY: AVX2 was detected just above.
                unsafe { eval_avx2(&terms, &base, rows, &mut got, col) };
                prop_assert_eq!(bits_of(&got), bits_of(&want));
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                got.fill(f32::NAN);
                // SAFETY: AVX-512F was detected just above.
                unsafe { eval_avx512(&terms, &base, rows, &mut got, col) };
                prop_assert_eq!(bits_of(&got), bits_of(&want));
            }
        }
        #[cfg(target_arch = "aarch64")]
        if w >= SHORT_BLOCK {
            got.fill(f32::NAN);
            let mut buf = [Term::One(0.0, 0); MAX_TERMS];
            let t = if col {
                resolve(&terms, rows, &mut buf)
            } else {
                &terms[..]
            };
            neon::eval(t, &base, &mut got, col);
            prop_assert_eq!(bits_of(&got), bits_of(&want));
        }
        Ok(())
    }

    proptest! {
        /// The naive twin is the dense `sep_filter2d`: every bit equal.
        #[test]
        fn matches_dense_sep_filter(w in 1usize..40, h in 1usize..30, s in 2usize..6,
                                    seed in 0u64..1000, dx in any::<bool>(), replicate in any::<bool>()) {
            matches_dense(w, h, s, seed, dx, replicate)?;
        }

        /// Rows wide and tall enough that the ring wraps many times, at
        /// AKAZE's largest scales too.
        #[test]
        fn wide_images_match_dense_sep_filter(w in 60usize..300, h in 1usize..50, s in 1usize..10,
                                    seed in 0u64..1000, dx in any::<bool>(), replicate in any::<bool>()) {
            matches_dense(w, h, s, seed, dx, replicate)?;
        }

        /// Every build gives the same bits (`builds_agree_on`).
        #[test]
        fn builds_agree(w in 1usize..400, s in 1usize..6, dx in any::<bool>(), col in any::<bool>(),
                        first in 0usize..11, seed in 0u64..1000) {
            builds_agree_on(w, s, dx, col, first, seed)?;
        }

        /// Rows of every width up to a few blocks of 16: the overlapping
        /// last blocks (of 16 and of 4) and the one-output loop.
        #[test]
        fn builds_agree_on_short_rows(w in 1usize..70, s in 1usize..6, dx in any::<bool>(),
                                      col in any::<bool>(), first in 0usize..11, seed in 0u64..1000) {
            builds_agree_on(w, s, dx, col, first, seed)?;
        }

        #[test]
        fn matches_dense_sep_filter_on_scharr_and_gaussian(w in 1usize..40, h in 1usize..30,
                                    seed in 0u64..1000, which in 0u8..3, replicate in any::<bool>()) {
            let img = image(w, h, seed);
            let (kx, ky) = dense_kernels(which);
            let b = if replicate { BorderMode::Replicate } else { BorderMode::Reflect101 };
            let fast = sep_filter2d_sparse(&img, &kx, &ky, b).unwrap();
            let dense = sep_filter2d(&img, &kx, &ky, 0.0, b).unwrap();
            prop_assert_eq!(bits(&fast), bits(&dense));
        }
    }
}
