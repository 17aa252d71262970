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
//! spans, and each output row is the column pass over the ring, written
//! straight into the output's fresh capacity (no zero-fill first). The
//! row-filtered image is never stored whole, so it stays in the cache
//! between the passes. Each output sample is the same sum, in the same
//! order, as with a whole intermediate image.

use super::border::BorderMode;
use super::filter_f32::fused_rows;
use super::float::FloatImage;
use super::sep_filter::sep_filter2d;
use crate::error::Result;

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

/// `dst[x] (=|+=) term(x)` over a whole row; `src(o)` is the slice for offset `o`.
#[inline]
fn apply<'a>(first: bool, term: Term, src: impl Fn(usize) -> &'a [f32], dst: &mut [f32]) {
    let w = dst.len();
    match term {
        Term::One(kv, o) => {
            let s = &src(o)[..w];
            if first {
                dst.iter_mut().zip(s).for_each(|(d, &v)| *d = kv * v);
            } else {
                dst.iter_mut().zip(s).for_each(|(d, &v)| *d += kv * v);
            }
        }
        Term::Sum(kv, o1, o2) => {
            let (a, b) = (&src(o1)[..w], &src(o2)[..w]);
            let it = dst.iter_mut().zip(a.iter().zip(b));
            if first {
                it.for_each(|(d, (&p, &q))| *d = (p + q) * kv);
            } else {
                it.for_each(|(d, (&p, &q))| *d += (p + q) * kv);
            }
        }
        Term::Diff(kv, o1, o2) => {
            let (a, b) = (&src(o1)[..w], &src(o2)[..w]);
            let it = dst.iter_mut().zip(a.iter().zip(b));
            match (first, kv == 1.0) {
                (true, true) => it.for_each(|(d, (&p, &q))| *d = p - q),
                (true, false) => it.for_each(|(d, (&p, &q))| *d = (p - q) * kv),
                (false, _) => it.for_each(|(d, (&p, &q))| *d += (p - q) * kv),
            }
        }
    }
}

/// `apply(true, term, src, ·)` over a row of `w` outputs, appended to `out`
/// (written once, without a zero-fill or a copy from a scratch row).
#[inline]
fn extend_first<'a>(term: Term, src: impl Fn(usize) -> &'a [f32], w: usize, out: &mut Vec<f32>) {
    match term {
        Term::One(kv, o) => out.extend(src(o)[..w].iter().map(|&v| kv * v)),
        Term::Sum(kv, o1, o2) => {
            let (a, b) = (&src(o1)[..w], &src(o2)[..w]);
            out.extend(a.iter().zip(b).map(|(&p, &q)| (p + q) * kv));
        }
        Term::Diff(kv, o1, o2) => {
            let (a, b) = (&src(o1)[..w], &src(o2)[..w]);
            if kv == 1.0 {
                out.extend(a.iter().zip(b).map(|(&p, &q)| p - q));
            } else {
                out.extend(a.iter().zip(b).map(|(&p, &q)| (p - q) * kv));
            }
        }
    }
}

/// `cv::sepFilter2D(src, dst, CV_32F, kx, ky, Point(-1,-1), 0, border)`,
/// bit-identical to [`sep_filter2d`], for
/// `BORDER_REFLECT_101` or `BORDER_REPLICATE`.
///
/// Fails as `sep_filter2d` does (empty image or kernel).
pub fn sep_filter2d_sparse(
    src: &FloatImage,
    kx: &[f32],
    ky: &[f32],
    border: BorderMode,
) -> Result<FloatImage> {
    let (w, h) = (src.width(), src.height());
    let plain = matches!(border, BorderMode::Reflect101 | BorderMode::Replicate);
    let (Some(rt), Some(ct)) = (row_terms(kx), column_terms(ky)) else {
        return sep_filter2d(src, kx, ky, 0.0, border);
    };
    if !plain || w == 0 || h == 0 {
        return sep_filter2d(src, kx, ky, 0.0, border);
    }
    let mut data = Vec::with_capacity(w * h);
    let row_pass = |ext: &[f32], dst: &mut [f32]| {
        for (i, &t) in rt.iter().enumerate() {
            apply(i == 0, t, |o| &ext[o..], dst);
        }
    };
    let column_pass = |window: &[&[f32]]| {
        let start = data.len();
        extend_first(ct[0], |o| window[o], w, &mut data);
        let dst = &mut data[start..];
        for &t in &ct[1..] {
            apply(false, t, |o| window[o], dst);
        }
        dst.iter_mut().for_each(|v| *v += 0.0);
    };
    fused_rows(
        src,
        (kx.len() / 2, ky.len() / 2),
        border,
        0..h,
        row_pass,
        column_pass,
    );
    Ok(FloatImage::from_vec(w, h, data).expect("every row was written"))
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

    fn bits(img: &FloatImage) -> Vec<u32> {
        img.data().iter().map(|v| v.to_bits()).collect()
    }

    proptest! {
        /// The naive twin is the dense `sep_filter2d`: every bit equal.
        #[test]
        fn matches_dense_sep_filter(w in 1usize..40, h in 1usize..30, s in 2usize..6,
                                    seed in 0u64..1000, dx in any::<bool>(), replicate in any::<bool>()) {
            let img = image(w, h, seed);
            let (d, sm) = kernels(s);
            let (kx, ky) = if dx { (d, sm) } else { (sm, d) };
            let b = if replicate { BorderMode::Replicate } else { BorderMode::Reflect101 };
            let fast = sep_filter2d_sparse(&img, &kx, &ky, b).unwrap();
            let dense = sep_filter2d(&img, &kx, &ky, 0.0, b).unwrap();
            prop_assert_eq!(bits(&fast), bits(&dense));
        }

        /// Rows wide and tall enough that the ring wraps many times, at
        /// AKAZE's largest scales too.
        #[test]
        fn wide_images_match_dense_sep_filter(w in 60usize..300, h in 1usize..50, s in 1usize..10,
                                    seed in 0u64..1000, dx in any::<bool>(), replicate in any::<bool>()) {
            let img = image(w, h, seed);
            let (d, sm) = if s == 1 { dense_kernels(0) } else { kernels(s) };
            let (kx, ky) = if dx { (d, sm) } else { (sm, d) };
            let b = if replicate { BorderMode::Replicate } else { BorderMode::Reflect101 };
            let fast = sep_filter2d_sparse(&img, &kx, &ky, b).unwrap();
            let dense = sep_filter2d(&img, &kx, &ky, 0.0, b).unwrap();
            prop_assert_eq!(bits(&fast), bits(&dense));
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
