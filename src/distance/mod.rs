//! The squared Euclidean distance shared by k-means, VLAD and the index's searches.
//!
//! It sits below both the dictionary (`vocab`, and VLAD through it) and the
//! index (`index`), so that neither depends on the other; one function for
//! every distance keeps their results consistent bit for bit.
//!
//! # Summation order
//! `Σ (a_i − b_i)²` is accumulated in [`LANES`] = 8 partial sums, element
//! `i` into partial `i mod 8`, each partial in increasing `i`; the partials
//! are then added pairwise, `((p0+p1)+(p2+p3))+((p4+p5)+(p6+p7))`. No fused
//! multiply-add is used. The order is fixed by the source, not by the SIMD
//! width the compiler picks, so x86_64 and aarch64 give the same bits.
//!
//! # Nearest word
//! [`nearest`] scans the words one pair at a time; [`Words::assign`]
//! gives the same answer for many descriptors at once, bit for bit,
//! through a blocked matrix-product kernel with an exact re-check (the
//! `words` submodule). Everything that assigns descriptors to words (VLAD,
//! k-means) goes through the latter; [`nearest`] is its reference and its
//! fallback.
//!
//! # Speed
//! The eight partials are two SSE2 registers and the loop vectorises.
//! Measured on a shared 2-core Xeon (x86_64, rustc 1.95, release): about
//! 6 ns per descriptor–centre pair at 32 dimensions and 30 ns at 128.
//! Variants tried and rejected because they were slower there: blocking four
//! centres per pass, sixteen partials, an AVX2 copy selected at run time, and
//! abandoning a centre early once its running sum exceeds the best.

mod words;

pub(crate) use words::{gamma, pack_panels, Words, UNDERFLOW_SLACK};

/// Number of partial sums (see the module docs).
pub(crate) const LANES: usize = 8;

/// Squared Euclidean distance in the fixed order of the module docs.
#[inline]
pub(crate) fn sq_dist(a: &[f32], b: &[f32]) -> f32 {
    sq_dist_body(a, b, |v| v)
}

/// [`sq_dist`] of a row stored as bytes (each converted exactly to `f32`)
/// and a float row: the same operations, so the same bits as [`sq_dist`] of
/// the converted row, reading a quarter of the memory.
#[inline]
pub(crate) fn sq_dist_bytes(a: &[u8], b: &[f32]) -> f32 {
    sq_dist_body(a, b, f32::from)
}

/// The body of [`sq_dist`], `a`'s values read through `value`.
#[inline(always)]
fn sq_dist_body<T: Copy>(a: &[T], b: &[f32], value: impl Fn(T) -> f32) -> f32 {
    lane_sum(a, b, |x, y| {
        let d = value(x) - y;
        d * d
    })
}

/// `Σ term(a_i, b_i)` in the fixed order of the module docs.
#[inline(always)]
fn lane_sum<T: Copy>(a: &[T], b: &[f32], term: impl Fn(T, f32) -> f32) -> f32 {
    debug_assert_eq!(a.len(), b.len());
    let mut acc = [0.0f32; LANES];
    let mut ca = a.chunks_exact(LANES);
    let mut cb = b.chunks_exact(LANES);
    for (pa, pb) in ca.by_ref().zip(cb.by_ref()) {
        for l in 0..LANES {
            acc[l] += term(pa[l], pb[l]);
        }
    }
    for (l, (&x, &y)) in ca.remainder().iter().zip(cb.remainder()).enumerate() {
        acc[l] += term(x, y);
    }
    ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))
}

/// Dot product in `f64` of two `f32` rows, in index order, 8 partial sums
/// (element `i` into partial `i mod 8`), added pairwise: a fixed order.
/// Every product is exact.
pub(crate) fn dot64(a: &[f32], b: &[f32]) -> f64 {
    let mut acc = [0.0f64; 8];
    let mut ca = a.chunks_exact(8);
    let mut cb = b.chunks_exact(8);
    for (pa, pb) in ca.by_ref().zip(cb.by_ref()) {
        for l in 0..8 {
            acc[l] += f64::from(pa[l]) * f64::from(pb[l]);
        }
    }
    for (l, (x, y)) in ca.remainder().iter().zip(cb.remainder()).enumerate() {
        acc[l] += f64::from(*x) * f64::from(*y);
    }
    ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))
}

/// [`sq_dist`] compiled for the widest vector unit available: the same
/// operations in the same order, so the same bits. For long vectors (VLADs),
/// where the run-time choice costs nothing against the sum.
pub(crate) fn sq_dist_wide(a: &[f32], b: &[f32]) -> f32 {
    #[cfg(target_arch = "x86_64")]
    if crate::image::simd::avx2() {
        // SAFETY: `avx2()` checked that the CPU supports AVX2.
        return unsafe { sq_dist_avx2(a, b) };
    }
    sq_dist(a, b)
}

/// [`sq_dist`] compiled for AVX2 (still no FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn sq_dist_avx2(a: &[f32], b: &[f32]) -> f32 {
    sq_dist(a, b)
}

/// The nearest row of `centroids` (`dim` columns) to `x` and its squared
/// distance; ties go to the lowest index.
pub(crate) fn nearest(centroids: &[f32], dim: usize, x: &[f32]) -> (usize, f32) {
    let mut best = (0, f32::INFINITY);
    for (j, c) in centroids.chunks_exact(dim).enumerate() {
        let d = sq_dist(x, c);
        if d < best.1 {
            best = (j, d);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Naive twin of [`sq_dist`]: a plain left-to-right sum in `f64`.
    fn sq_dist_naive(a: &[f32], b: &[f32]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(&x, &y)| (f64::from(x) - f64::from(y)).powi(2))
            .sum()
    }

    proptest! {
        #[test]
        fn byte_rows_give_the_same_bits(v in proptest::collection::vec((0u8..=255, -300f32..300f32), 0..300)) {
            let a: Vec<u8> = v.iter().map(|p| p.0).collect();
            let af: Vec<f32> = a.iter().map(|&x| f32::from(x)).collect();
            let b: Vec<f32> = v.iter().map(|p| p.1).collect();
            prop_assert_eq!(sq_dist_bytes(&a, &b).to_bits(), sq_dist(&af, &b).to_bits());
        }

        #[test]
        fn wide_build_gives_the_same_bits(v in proptest::collection::vec((-3f32..3f32, -3f32..3f32), 0..300)) {
            let a: Vec<f32> = v.iter().map(|p| p.0).collect();
            let b: Vec<f32> = v.iter().map(|p| p.1).collect();
            prop_assert_eq!(sq_dist_wide(&a, &b).to_bits(), sq_dist(&a, &b).to_bits());
        }

        #[test]
        fn sq_dist_matches_naive(v in proptest::collection::vec((-300f32..300f32, -300f32..300f32), 0..150)) {
            let a: Vec<f32> = v.iter().map(|p| p.0).collect();
            let b: Vec<f32> = v.iter().map(|p| p.1).collect();
            let fast = f64::from(sq_dist(&a, &b));
            let naive = sq_dist_naive(&a, &b);
            prop_assert!((fast - naive).abs() <= 1e-5 * naive.max(1.0), "{fast} vs {naive}");
        }

        #[test]
        fn nearest_matches_f64_on_byte_data(
            c in proptest::collection::vec(0u8..=3, 5 * 32..=5 * 32),
            x in proptest::collection::vec(0u8..=255, 32..=32),
            scale in 1u8..=85,
        ) {
            // Byte descriptors: every squared distance is an exact integer in
            // f32, so the nearest centre (ties included: coarse centres tie
            // often) must be exactly the f64 one.
            let c: Vec<f32> = c.into_iter().map(|v| f32::from(v * scale)).collect();
            let x: Vec<f32> = x.into_iter().map(f32::from).collect();
            let naive = (0..5)
                .map(|j| (sq_dist_naive(&x, &c[j * 32..(j + 1) * 32]), j))
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
                .unwrap();
            let (j, d) = nearest(&c, 32, &x);
            prop_assert_eq!((j, f64::from(d)), (naive.1, naive.0));
        }
    }
}
