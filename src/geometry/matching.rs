//! Putative correspondences between two descriptor sets: brute-force
//! nearest neighbours, Lowe's ratio test and an optional mutual check.
//!
//! # Algorithm
//! One pass over the `n × m` distance matrix, row by row (query descriptor
//! `i`, reference descriptor `j` ascending):
//! 1. the distance: Hamming (`popcount` of the XOR, eight bytes at a time,
//!    then the tail bytes) for binary descriptors, Euclidean (`√Σ(a−b)²`,
//!    `f32`, summed in index order, `libm::sqrtf`) for float ones;
//! 2. per row, the nearest and second-nearest reference descriptor (ties:
//!    the lower index is nearer); per column, the nearest query descriptor;
//! 3. query `i` keeps its nearest `j` if `d₁ < ratio · d₂` (Lowe 2004, §7.1:
//!    a distinctive match is much nearer than the next one) and, with
//!    `mutual`, if `i` is also `j`'s nearest query descriptor (the
//!    cross-check of OpenCV's `BFMatcher(crossCheck=true)`).
//!
//! A set of fewer than two reference descriptors has no second neighbour,
//! so no match passes the ratio test.
//!
//! # Thresholds
//! [`MatchParams::default`]: `ratio = 0.8`, Lowe's value (it removes 90 %
//! of the false matches and 5 % of the correct ones on his data), for both
//! kinds; `mutual = true`, which on the embedded default removes most of the
//! many-to-one matches that repeated texture produces before RANSAC sees them.
//!
//! # Cost
//! `n · m` distances: for ORB's 32 bytes, four `popcount`s each; for SIFT's
//! 128 floats, 128 subtractions and multiply-adds. Scratch (the per-column
//! nearest, the byte copies below) is kept in a [`Matcher`], so matching
//! frame after frame does not allocate once the buffers have grown to the
//! largest set.
//!
//! # Binary descriptors
//! Hamming distances are integers, and their `f32` values (exact below
//! 2²⁴ bits) order alike, so binary sets take an integer loop: one query's
//! distances into a row, then the nearest, second nearest and each
//! column's nearest on the integers, in the same order and with the same
//! ties as above. On x86_64 with AVX2 it is compiled with the `popcnt`
//! instruction (checked at run time); the baseline x86_64 target counts
//! bits in software. The same matches in every build; for ORB (a frame's
//! 500 descriptors against 200 kept ones, 40 frames × 5 candidates)
//! callgrind counts 542 M instructions against the generic loop's 1,626 M.
//!
//! # Byte-valued float descriptors
//! SIFT's descriptors are integers in 0..=255 stored as `f32` (OpenCV
//! saturates them to `uchar` before the conversion). For such rows every
//! term `(a − b)²` and every partial sum of `Σ(a − b)²` is an integer below
//! `2²⁴` while `cols · 255² < 2²⁴` (`cols ≤ 258`), so the `f32` sum is exact
//! in any order and equals the integer sum. When both sets are byte-valued
//! the matcher therefore copies them to `i16` and sums the squares in
//! integers, which the compiler vectorises freely (`pmaddwd` under AVX2,
//! chosen at run time; an `f32` sum in index order cannot be reordered),
//! then takes the same square root (`f32::sqrt`, correctly rounded like
//! `libm::sqrtf`): the same distances bit for bit, so
//! the same matches, about ten times faster. Other float sets (SURF's) take
//! the `f32` path.

use crate::error::{Error, Result};
use crate::features::Descriptors;

/// A borrowed set of descriptors, one row per keypoint.
#[derive(Clone, Copy, Debug)]
pub enum DescriptorView<'a> {
    /// Binary rows of `cols` bytes.
    Binary {
        /// Bytes per row.
        cols: usize,
        /// Row-major bytes.
        data: &'a [u8],
    },
    /// Float rows of `cols` values.
    Float {
        /// Values per row.
        cols: usize,
        /// Row-major values.
        data: &'a [f32],
    },
}

impl<'a> From<&'a Descriptors> for DescriptorView<'a> {
    fn from(d: &'a Descriptors) -> Self {
        match d {
            Descriptors::Binary { cols, data } => DescriptorView::Binary { cols: *cols, data },
            Descriptors::Float { cols, data } => DescriptorView::Float { cols: *cols, data },
        }
    }
}

impl DescriptorView<'_> {
    /// Number of rows.
    pub fn rows(&self) -> usize {
        match self {
            DescriptorView::Binary { cols, data } => data.len().checked_div(*cols).unwrap_or(0),
            DescriptorView::Float { cols, data } => data.len().checked_div(*cols).unwrap_or(0),
        }
    }
}

/// Parameters of [`Matcher`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MatchParams {
    /// Lowe's ratio: keep a match if nearest < `ratio` × second nearest.
    /// Range (0, 1]; 1 keeps every strict nearest. Default 0.8.
    pub ratio: f32,
    /// Keep only mutual nearest neighbours. Default `true`.
    pub mutual: bool,
}

impl Default for MatchParams {
    fn default() -> Self {
        MatchParams {
            ratio: 0.8,
            mutual: true,
        }
    }
}

/// One putative correspondence.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Match {
    /// Row in the query set.
    pub query: u32,
    /// Row in the reference set.
    pub reference: u32,
    /// Their distance (Hamming bits, or Euclidean).
    pub distance: f32,
}

/// A descriptor matcher with reusable scratch.
#[derive(Clone, Debug, Default)]
pub struct Matcher {
    params: MatchParams,
    column_best: Vec<(f32, u32)>,
    /// The integer paths' scratch, binary and byte-valued (see the module
    /// docs).
    bytes: ByteScratch,
}

/// Hamming distance between two byte strings of equal length.
#[inline(always)]
pub(crate) fn hamming(a: &[u8], b: &[u8]) -> u32 {
    let mut d = 0;
    let (a8, at) = a.split_at(a.len() / 8 * 8);
    let (b8, bt) = b.split_at(a8.len());
    for (x, y) in a8.chunks_exact(8).zip(b8.chunks_exact(8)) {
        let x = u64::from_le_bytes(x.try_into().expect("8 bytes"));
        let y = u64::from_le_bytes(y.try_into().expect("8 bytes"));
        d += (x ^ y).count_ones();
    }
    for (x, y) in at.iter().zip(bt) {
        d += (x ^ y).count_ones();
    }
    d
}

/// Euclidean distance, summed in index order.
pub(crate) fn l2(a: &[f32], b: &[f32]) -> f32 {
    let mut s = 0.0f32;
    for (x, y) in a.iter().zip(b) {
        let t = x - y;
        s += t * t;
    }
    libm::sqrtf(s)
}

/// Bound below which `sqrtf` is strictly increasing on the integers: for
/// `n < 2²²` the root is below 2048, where `f32`'s spacing (2⁻¹³) is less
/// than `√(n+1) − √n > 2⁻¹²`, so distinct squared distances keep distinct,
/// ordered roots and can be compared as integers.
const INJECTIVE_SQUARES: u64 = 1 << 22;

/// Copies `data` into `out` as `i16` if every value is an integer in
/// 0..=255, and returns the largest squared norm of its rows of `cols`;
/// `None` (and `out` unspecified) otherwise.
fn bytes_exactly(data: &[f32], cols: usize, out: &mut Vec<i16>) -> Option<u64> {
    out.clear();
    out.reserve(data.len());
    let mut largest = 0;
    for row in data.chunks_exact(cols) {
        let mut norm = 0u64;
        for &v in row {
            // NaN fails the range test; a fraction fails the round trip.
            if !(0.0..=255.0).contains(&v) || f32::from(v as u8) != v {
                return None;
            }
            out.push(i16::from(v as u8));
            norm += u64::from(v as u8) * u64::from(v as u8);
        }
        largest = largest.max(norm);
    }
    Some(largest)
}

/// `Σ(a − b)²` of two byte-valued rows, in integers.
#[inline(always)]
fn sq_dist_i16(a: &[i16], b: &[i16]) -> u32 {
    let mut s = 0i32;
    for (x, y) in a.iter().zip(b) {
        // |x − y| ≤ 255: the difference and its square fit `i16`×`i16` → `i32`.
        let t = i32::from(x.wrapping_sub(*y));
        s += t * t;
    }
    s as u32
}

/// The integer paths' per-query scratch: one query's distances, and each
/// reference row's nearest query so far.
#[derive(Clone, Debug, Default)]
struct Rows {
    row: Vec<u32>,
    column_d: Vec<u32>,
    column_i: Vec<u32>,
}

/// Integer distances between the rows of two descriptor sets, which order
/// as the generic loop's `f32` distances do (ties included).
trait IntegerDistances {
    /// Query and reference rows.
    fn rows(&self) -> (usize, usize);
    /// Query `i`'s distances to every reference row, into `row`.
    fn fill(&self, i: usize, row: &mut [u32]);
    /// The `f32` distance the generic loop compares for `d`.
    fn root(d: u32) -> f32;
}

impl Rows {
    /// The matcher's loop on the integer distances `dist`: the nearest,
    /// second nearest and each column's nearest are found as the generic
    /// loop finds them, on the integers, and [`IntegerDistances::root`] is
    /// taken only of a row's two nearest. (A trait rather than closures:
    /// a closure is a function of its own, which a `target_feature`
    /// caller does not always inline, and which is then compiled without
    /// the caller's features.)
    #[inline(always)]
    fn run<D: IntegerDistances>(&mut self, dist: &D, params: MatchParams, out: &mut Vec<Match>) {
        let (n, m) = dist.rows();
        self.row.clear();
        self.row.resize(m, 0);
        self.column_d.clear();
        self.column_d.resize(m, u32::MAX);
        self.column_i.clear();
        self.column_i.resize(m, u32::MAX);
        for i in 0..n {
            dist.fill(i, &mut self.row);
            for ((&d, cd), ci) in self
                .row
                .iter()
                .zip(&mut self.column_d)
                .zip(&mut self.column_i)
            {
                if d < *cd {
                    *cd = d;
                    *ci = i as u32;
                }
            }
            if m < 2 {
                continue;
            }
            let d1 = self.row.iter().copied().fold(u32::MAX, u32::min);
            let j1 = self.row.iter().position(|&d| d == d1).unwrap_or(0);
            let d2 = self
                .row
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != j1)
                .fold(u32::MAX, |a, (_, &d)| a.min(d));
            let (r1, r2) = (D::root(d1), D::root(d2));
            if r1 < params.ratio * r2 {
                out.push(Match {
                    query: i as u32,
                    reference: j1 as u32,
                    distance: r1,
                });
            }
        }
        if params.mutual {
            out.retain(|mt| self.column_i[mt.reference as usize] == mt.query);
        }
    }
}

/// Scratch of the byte path: the `i16` copies and the integer loop's rows.
#[derive(Clone, Debug, Default)]
struct ByteScratch {
    query: Vec<i16>,
    reference: Vec<i16>,
    rows: Rows,
}

impl ByteScratch {
    /// Copies both sets to `i16` and says whether the byte path holds for
    /// them: every value an integer in 0..=255, and every squared distance
    /// below [`INJECTIVE_SQUARES`] (for rows ≥ 0, `‖a − b‖² ≤ ‖a‖² + ‖b‖²`).
    fn load(&mut self, query: &[f32], reference: &[f32], cols: usize) -> bool {
        bytes_exactly(query, cols, &mut self.query)
            .and_then(|nq| bytes_exactly(reference, cols, &mut self.reference).map(|nr| nq + nr))
            .is_some_and(|bound| bound < INJECTIVE_SQUARES)
    }
}

/// Two descriptor sets as rows of `cols` values, for the integer paths:
/// bytes held as `i16` (squared distances) or binary rows (Hamming).
struct Pairs<'a, T> {
    query: &'a [T],
    reference: &'a [T],
    cols: usize,
}

impl<T> Pairs<'_, T> {
    #[inline(always)]
    fn counts(&self) -> (usize, usize) {
        (
            self.query.len() / self.cols,
            self.reference.len() / self.cols,
        )
    }

    #[inline(always)]
    fn query_row(&self, i: usize) -> &[T] {
        &self.query[i * self.cols..(i + 1) * self.cols]
    }
}

/// The byte path: byte-valued rows whose squared distances are all below
/// [`INJECTIVE_SQUARES`]. Every comparison of the `f32` path is made on the
/// integer squares instead, which orders them alike (ties included), and
/// `sqrtf` is taken only of a row's two nearest.
impl IntegerDistances for Pairs<'_, i16> {
    #[inline(always)]
    fn rows(&self) -> (usize, usize) {
        self.counts()
    }

    #[inline(always)]
    fn fill(&self, i: usize, row: &mut [u32]) {
        let q = self.query_row(i);
        for (d, r) in row.iter_mut().zip(self.reference.chunks_exact(self.cols)) {
            *d = sq_dist_i16(q, r);
        }
    }

    /// IEEE 754 rounds a square root correctly, so `f32::sqrt` of the
    /// exact squares (< 2²⁴) equals `libm::sqrtf`, as `l2` takes it.
    #[inline(always)]
    fn root(d: u32) -> f32 {
        (d as f32).sqrt()
    }
}

/// Binary rows: Hamming distances as integers, compared as the generic
/// loop compares them as `f32` (exact below 2²⁴ bits), so the same matches
/// and distances.
impl IntegerDistances for Pairs<'_, u8> {
    #[inline(always)]
    fn rows(&self) -> (usize, usize) {
        self.counts()
    }

    #[inline(always)]
    fn fill(&self, i: usize, row: &mut [u32]) {
        let q = self.query_row(i);
        // ORB's and BRISK's widths as constants: the rows' words unrolled,
        // without the loop a width known only at run time costs per pair.
        match self.cols {
            32 => hamming_rows::<32>(q, self.reference, row),
            64 => hamming_rows::<64>(q, self.reference, row),
            _ => {
                for (d, r) in row.iter_mut().zip(self.reference.chunks_exact(self.cols)) {
                    *d = hamming(q, r);
                }
            }
        }
    }

    #[inline(always)]
    fn root(d: u32) -> f32 {
        d as f32
    }
}

/// [`hamming`] of the `B`-byte row `q` against each row of `reference`,
/// into `row`.
#[inline(always)]
fn hamming_rows<const B: usize>(q: &[u8], reference: &[u8], row: &mut [u32]) {
    let q: &[u8; B] = q.try_into().expect("a row of B bytes");
    for (d, r) in row.iter_mut().zip(reference.chunks_exact(B)) {
        let r: &[u8; B] = r.try_into().expect("a row of B bytes");
        *d = hamming(q, r);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
fn run_integer_avx2<D: IntegerDistances>(
    rows: &mut Rows,
    dist: &D,
    params: MatchParams,
    out: &mut Vec<Match>,
) {
    rows.run(dist, params, out);
}

/// [`Rows::run`] on `dist` in `build`: with AVX2 (the byte path's squares)
/// and the `popcnt` instruction (the baseline x86_64 target counts bits in
/// software) where the CPU has them. Integer arithmetic, so every build
/// gives the same matches.
fn run_integer<D: IntegerDistances>(
    build: crate::image::simd::Build,
    rows: &mut Rows,
    dist: &D,
    params: MatchParams,
    out: &mut Vec<Match>,
) {
    match build {
        #[cfg(target_arch = "x86_64")]
        crate::image::simd::Build::Avx2 | crate::image::simd::Build::Avx512
            if std::arch::is_x86_feature_detected!("popcnt") =>
        {
            // SAFETY: `Build::pick` chose AVX2 (or wider) and the CPU has
            // `popcnt`, just checked.
            unsafe { run_integer_avx2(rows, dist, params, out) }
        }
        _ => rows.run(dist, params, out),
    }
}

impl Matcher {
    /// A matcher with `params` (checked: `0 < ratio ≤ 1`).
    pub fn new(params: MatchParams) -> Result<Matcher> {
        if !(params.ratio > 0.0 && params.ratio <= 1.0) {
            return Err(Error::invalid(format!(
                "the ratio test needs 0 < ratio ≤ 1 (got {})",
                params.ratio
            )));
        }
        Ok(Matcher {
            params,
            ..Matcher::default()
        })
    }

    /// The parameters.
    pub fn params(&self) -> &MatchParams {
        &self.params
    }

    /// Matches `query` against `reference` into `out` (cleared first), in
    /// increasing query row. Fails if the two sets are of different kinds
    /// or widths.
    pub fn match_into(
        &mut self,
        query: DescriptorView<'_>,
        reference: DescriptorView<'_>,
        out: &mut Vec<Match>,
    ) -> Result<()> {
        out.clear();
        match (query, reference) {
            (
                DescriptorView::Binary { cols: a, data: q },
                DescriptorView::Binary { cols: b, data: r },
            ) if a == b && a > 0 => {
                let build = crate::image::simd::Build::pick();
                let (q, r) = (&q[..q.len() / a * a], &r[..r.len() / a * a]);
                let dist = Pairs {
                    query: q,
                    reference: r,
                    cols: a,
                };
                run_integer(build, &mut self.bytes.rows, &dist, self.params, out);
                Ok(())
            }
            (
                DescriptorView::Float { cols: a, data: q },
                DescriptorView::Float { cols: b, data: r },
            ) if a == b && a > 0 => {
                if self.bytes.load(q, r, a) {
                    let build = crate::image::simd::Build::pick();
                    let s = &mut self.bytes;
                    let dist = Pairs {
                        query: &s.query,
                        reference: &s.reference,
                        cols: a,
                    };
                    run_integer(build, &mut s.rows, &dist, self.params, out);
                } else {
                    self.run(q.chunks_exact(a), r.chunks_exact(a), l2, out);
                }
                Ok(())
            }
            _ => Err(Error::invalid(format!(
                "cannot match {} descriptors against {} ones",
                kind_name(&query),
                kind_name(&reference)
            ))),
        }
    }

    fn run<'a, T: 'a + ?Sized, I>(
        &mut self,
        query: I,
        reference: I,
        dist: impl Fn(&T, &T) -> f32,
        out: &mut Vec<Match>,
    ) where
        I: Iterator<Item = &'a T> + Clone + ExactSizeIterator,
    {
        let m = reference.len();
        self.column_best.clear();
        self.column_best.resize(m, (f32::INFINITY, u32::MAX));
        for (i, q) in query.enumerate() {
            let (mut d1, mut d2, mut j1) = (f32::INFINITY, f32::INFINITY, u32::MAX);
            for (j, r) in reference.clone().enumerate() {
                let d = dist(q, r);
                if d < d1 {
                    d2 = d1;
                    d1 = d;
                    j1 = j as u32;
                } else if d < d2 {
                    d2 = d;
                }
                let c = &mut self.column_best[j];
                if d < c.0 {
                    *c = (d, i as u32);
                }
            }
            if m >= 2 && d1 < self.params.ratio * d2 {
                out.push(Match {
                    query: i as u32,
                    reference: j1,
                    distance: d1,
                });
            }
        }
        if self.params.mutual {
            let best = &self.column_best;
            out.retain(|mt| best[mt.reference as usize].1 == mt.query);
        }
    }
}

fn kind_name(d: &DescriptorView<'_>) -> String {
    match d {
        DescriptorView::Binary { cols, .. } => format!("{cols}-byte binary"),
        DescriptorView::Float { cols, .. } => format!("{cols}-value float"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn hamming_naive(a: &[u8], b: &[u8]) -> u32 {
        let mut d = 0;
        for (x, y) in a.iter().zip(b) {
            for bit in 0..8 {
                d += u32::from((x >> bit) & 1 != (y >> bit) & 1);
            }
        }
        d
    }

    /// The naive twin of the matcher: every distance into a matrix, each
    /// row sorted, the ratio test and the mutual check from the matrix.
    fn matches_naive(d: &[Vec<f32>], ratio: f32, mutual: bool) -> Vec<Match> {
        let mut out = Vec::new();
        for (i, row) in d.iter().enumerate() {
            let mut order: Vec<usize> = (0..row.len()).collect();
            order.sort_by(|&a, &b| row[a].total_cmp(&row[b]).then(a.cmp(&b)));
            if order.len() < 2 || row[order[0]] >= ratio * row[order[1]] {
                continue;
            }
            let j = order[0];
            let col_best = (0..d.len())
                .min_by(|&a, &b| d[a][j].total_cmp(&d[b][j]).then(a.cmp(&b)))
                .unwrap();
            if !mutual || col_best == i {
                out.push(Match {
                    query: i as u32,
                    reference: j as u32,
                    distance: row[j],
                });
            }
        }
        out
    }

    proptest! {
        #[test]
        fn hamming_equals_bit_count(a in prop::collection::vec(any::<u8>(), 0..70), seed in any::<u8>()) {
            let b: Vec<u8> = a.iter().map(|x| x.wrapping_mul(seed) ^ seed).collect();
            prop_assert_eq!(hamming(&a, &b), hamming_naive(&a, &b));
        }

        #[test]
        fn binary_matching_equals_naive(
            q in prop::collection::vec(any::<u8>(), 0..12 * 61),
            r in prop::collection::vec(any::<u8>(), 0..15 * 61),
            cols in prop::sample::select(vec![1usize, 8, 32, 61]),
            ratio in 0.5f32..1.0,
            mutual in any::<bool>(),
        ) {
            let (q, r) = (&q[..q.len() / cols * cols], &r[..r.len() / cols * cols]);
            let d: Vec<Vec<f32>> = q.chunks(cols)
                .map(|a| r.chunks(cols).map(|b| hamming_naive(a, b) as f32).collect())
                .collect();
            let naive = matches_naive(&d, ratio, mutual);
            let params = MatchParams { ratio, mutual };
            let mut m = Matcher::new(params).unwrap();
            let mut out = Vec::new();
            m.match_into(
                DescriptorView::Binary { cols, data: q },
                DescriptorView::Binary { cols, data: r },
                &mut out,
            ).unwrap();
            prop_assert_eq!(&out, &naive);
            // The portable build too, which ARM and older x86 run.
            out.clear();
            let build = crate::image::simd::Build::Portable;
            let dist = Pairs { query: q, reference: r, cols };
            run_integer(build, &mut Rows::default(), &dist, params, &mut out);
            prop_assert_eq!(&out, &naive);
        }

        #[test]
        fn float_matching_equals_naive(
            q in prop::collection::vec(-1.0f32..1.0, 0..10 * 16),
            r in prop::collection::vec(-1.0f32..1.0, 0..14 * 16),
            ratio in 0.5f32..1.0,
            mutual in any::<bool>(),
        ) {
            let cols = 16;
            let (q, r) = (&q[..q.len() / cols * cols], &r[..r.len() / cols * cols]);
            let d: Vec<Vec<f32>> = q.chunks(cols)
                .map(|a| r.chunks(cols).map(|b| l2(a, b)).collect())
                .collect();
            let mut m = Matcher::new(MatchParams { ratio, mutual }).unwrap();
            let mut out = Vec::new();
            m.match_into(
                DescriptorView::Float { cols, data: q },
                DescriptorView::Float { cols, data: r },
                &mut out,
            ).unwrap();
            prop_assert_eq!(out, matches_naive(&d, ratio, mutual));
        }
    }

    proptest! {
        /// SIFT-like rows (integers 0..=255 as `f32`, norms within the
        /// bound) take the integer path: the same matches, distances bit
        /// for bit, as the naive twin over [`l2`], in every build. Rows too
        /// long for the bound (`wide`), or one fractional value, send the
        /// set down the `f32` path, with the same answer.
        #[test]
        fn byte_valued_float_matching_equals_naive(
            q in prop::collection::vec(0u8..=120, 0..9 * 128),
            r in prop::collection::vec(prop::sample::select(vec![0u8, 1, 7, 60, 119, 120]), 0..12 * 128),
            cols in prop::sample::select(vec![4usize, 32, 128]),
            ratio in 0.5f32..1.0,
            mutual in any::<bool>(),
            wide in any::<bool>(),
            fraction in any::<bool>(),
        ) {
            let scale = if wide { 2.0 } else { 1.0 };
            let q: Vec<f32> = q[..q.len() / cols * cols].iter().map(|&v| scale * f32::from(v)).collect();
            let mut r: Vec<f32> = r[..r.len() / cols * cols].iter().map(|&v| scale * f32::from(v)).collect();
            if fraction && !r.is_empty() {
                r[0] += 0.5;
            }
            let d: Vec<Vec<f32>> = q.chunks(cols)
                .map(|a| r.chunks(cols).map(|b| l2(a, b)).collect())
                .collect();
            let naive = matches_naive(&d, ratio, mutual);
            let params = MatchParams { ratio, mutual };
            let mut m = Matcher::new(params).unwrap();
            let mut out = Vec::new();
            m.match_into(
                DescriptorView::Float { cols, data: &q },
                DescriptorView::Float { cols, data: &r },
                &mut out,
            ).unwrap();
            prop_assert_eq!(&out, &naive);
            let mut s = ByteScratch::default();
            if s.load(&q, &r, cols) {
                out.clear();
                let dist = Pairs { query: &s.query, reference: &s.reference, cols };
                run_integer(crate::image::simd::Build::Portable, &mut s.rows, &dist, params, &mut out);
                prop_assert_eq!(&out, &naive);
            }
        }
    }

    #[test]
    fn square_roots_of_integers_below_the_bound_are_distinct() {
        let mut last = -1.0f32;
        for n in 0..INJECTIVE_SQUARES as u32 {
            let r = (n as f32).sqrt();
            assert!(r > last, "{n}");
            assert_eq!(r.to_bits(), libm::sqrtf(n as f32).to_bits(), "{n}");
            last = r;
        }
        let mut v = Vec::new();
        assert_eq!(bytes_exactly(&[1.0, 256.0], 2, &mut v), None);
        assert_eq!(bytes_exactly(&[f32::NAN], 1, &mut v), None);
        assert_eq!(bytes_exactly(&[-1.0], 1, &mut v), None);
        assert_eq!(
            bytes_exactly(&[3.0, 255.0, 4.0, 0.0], 2, &mut v),
            Some(65034)
        );
        assert_eq!(v, [3, 255, 4, 0]);
    }

    #[test]
    fn kinds_must_agree_and_ratio_is_checked() {
        let mut m = Matcher::default();
        let mut out = Vec::new();
        let e = m
            .match_into(
                DescriptorView::Binary {
                    cols: 32,
                    data: &[0; 64],
                },
                DescriptorView::Float {
                    cols: 32,
                    data: &[0.0; 64],
                },
                &mut out,
            )
            .unwrap_err();
        assert!(e.to_string().contains("32-byte binary"), "{e}");
        assert!(Matcher::new(MatchParams {
            ratio: 0.0,
            mutual: false
        })
        .is_err());
        assert!(Matcher::new(MatchParams {
            ratio: f32::NAN,
            mutual: false
        })
        .is_err());
    }
}
