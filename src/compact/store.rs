//! Compact storage of the map's vectors and the exact scan over them.
//!
//! - **f16**: every value rounded to the nearest IEEE binary16 (ties to
//!   even, the `half` crate); 2 bytes a value.
//! - **int8**: per vector, `scale = max|v| / 127` and
//!   `code = round(v / scale)` (half away from zero) in `−127 … 127`; the
//!   stored vector is `code · scale`. One byte a value plus 4 per vector.
//!
//! A search decodes each stored vector into `f32` and takes the crate's one
//! squared distance to the `f32` query (asymmetric distance: the query is
//! not quantised), keeping the `k` best by (distance, index). The ranking is
//! therefore exactly the brute-force ranking of the decoded vectors
//! (property-tested against a naive twin); what it loses against the `f32`
//! map is the rounding of the stored values, measured in
//! `benches/BENCHMARKS.md`.

use crate::distance::sq_dist;
use crate::index::Neighbor;
use serde::{Deserialize, Serialize};

/// How the map's vectors are stored.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Storage {
    /// `f32`, searched by the map's index (ball tree, flat or block-sparse scan).
    #[default]
    F32,
    /// IEEE binary16, searched by a decoding scan.
    F16,
    /// 8-bit codes with one `f32` scale a vector, searched by a decoding scan.
    Int8,
}

impl Storage {
    /// The name used in compact specs.
    pub fn name(self) -> &'static str {
        match self {
            Storage::F32 => "f32",
            Storage::F16 => "f16",
            Storage::Int8 => "int8",
        }
    }
}

/// Vectors of `dim` values stored as f16 or int8.
#[derive(Clone, Debug, PartialEq)]
pub struct Codes {
    pub(crate) dim: usize,
    pub(crate) data: CodeData,
}

/// The stored values.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum CodeData {
    /// binary16 bits, `n × dim`.
    F16(Vec<u16>),
    /// Codes `n × dim` and one scale per vector.
    Int8 { codes: Vec<i8>, scales: Vec<f32> },
}

/// Largest int8 code magnitude.
const INT8_MAX: f32 = 127.0;

impl Codes {
    /// An empty store of `dim`-value vectors in `storage` (`F16` or `Int8`).
    ///
    /// # Panics
    /// If `storage` is `F32` (kept by the map itself, not here).
    pub fn new(storage: Storage, dim: usize) -> Codes {
        let data = match storage {
            Storage::F16 => CodeData::F16(Vec::new()),
            Storage::Int8 => CodeData::Int8 {
                codes: Vec::new(),
                scales: Vec::new(),
            },
            Storage::F32 => panic!("f32 vectors are not coded"),
        };
        Codes { dim, data }
    }

    /// The storage kind.
    pub fn storage(&self) -> Storage {
        match self.data {
            CodeData::F16(_) => Storage::F16,
            CodeData::Int8 { .. } => Storage::Int8,
        }
    }

    /// Values per vector.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of vectors.
    pub fn len(&self) -> usize {
        match &self.data {
            CodeData::F16(v) => v.len() / self.dim.max(1),
            CodeData::Int8 { scales, .. } => scales.len(),
        }
    }

    /// `true` when no vector is stored.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Heap bytes of the stored values.
    pub fn heap_bytes(&self) -> usize {
        match &self.data {
            CodeData::F16(v) => 2 * v.len(),
            CodeData::Int8 { codes, scales } => codes.len() + 4 * scales.len(),
        }
    }

    /// Appends `v` (`dim` finite values).
    pub fn push(&mut self, v: &[f32]) {
        debug_assert_eq!(v.len(), self.dim);
        match &mut self.data {
            CodeData::F16(out) => out.extend(v.iter().map(|&x| half::f16::from_f32(x).to_bits())),
            CodeData::Int8 { codes, scales } => {
                let peak = v.iter().fold(0.0f32, |m, x| m.max(x.abs()));
                let scale = peak / INT8_MAX;
                scales.push(scale);
                codes.extend(v.iter().map(|&x| {
                    if scale > 0.0 {
                        (x / scale).round().clamp(-INT8_MAX, INT8_MAX) as i8
                    } else {
                        0
                    }
                }));
            }
        }
    }

    /// Decodes vector `i` into `out` (`dim` values).
    pub fn decode(&self, i: usize, out: &mut [f32]) {
        let d = self.dim;
        match &self.data {
            CodeData::F16(v) => {
                for (o, &b) in out.iter_mut().zip(&v[i * d..(i + 1) * d]) {
                    *o = half::f16::from_bits(b).to_f32();
                }
            }
            CodeData::Int8 { codes, scales } => {
                let s = scales[i];
                for (o, &c) in out.iter_mut().zip(&codes[i * d..(i + 1) * d]) {
                    *o = f32::from(c) * s;
                }
            }
        }
    }

    /// The `k` stored vectors among `rows` nearest to `query`, nearest first
    /// (ties: earlier position in `rows`); `Neighbor::index` is the position
    /// in `rows`, the same convention as a ball tree over those rows.
    pub fn knn(&self, rows: &[usize], query: &[f32], k: usize) -> Vec<Neighbor> {
        let mut buf = vec![0.0f32; self.dim];
        let mut best: Vec<(f32, usize)> = Vec::with_capacity(k + 1);
        if k == 0 {
            return Vec::new();
        }
        for (t, &i) in rows.iter().enumerate() {
            self.decode(i, &mut buf);
            let d = sq_dist(query, &buf);
            if best.len() == k && d >= best[k - 1].0 {
                continue;
            }
            let pos = best.partition_point(|c| c.0 <= d);
            best.insert(pos, (d, t));
            best.truncate(k);
        }
        best.into_iter()
            .map(|(d, index)| Neighbor {
                index,
                distance: d.sqrt(),
            })
            .collect()
    }

    /// Checks a store read from a file holding `n` vectors.
    pub(crate) fn check(&self, n: usize) -> std::result::Result<(), String> {
        let ok = match &self.data {
            // Checked products: on 32 bits 2¹⁶ vectors of 2¹⁶ values would
            // wrap to 0 and pass with no codes at all.
            CodeData::F16(v) => n.checked_mul(self.dim) == Some(v.len()),
            CodeData::Int8 { codes, scales } => {
                n.checked_mul(self.dim) == Some(codes.len())
                    && scales.len() == n
                    && scales.iter().all(|s| s.is_finite() && *s >= 0.0)
                    && codes.iter().all(|&c| c != i8::MIN)
            }
        };
        if !ok {
            return Err(format!(
                "{} codes do not hold {n} vectors of {} values",
                self.storage().name(),
                self.dim
            ));
        }
        if let CodeData::F16(v) = &self.data {
            if v.iter().any(|&b| !half::f16::from_bits(b).is_finite()) {
                return Err("the f16 codes hold a non-finite value".into());
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Naive twin of [`Codes::knn`]: decode everything, sort by (distance,
    /// position), take `k`.
    fn brute(codes: &Codes, rows: &[usize], q: &[f32], k: usize) -> Vec<Neighbor> {
        let mut all: Vec<(f32, usize)> = rows
            .iter()
            .enumerate()
            .map(|(t, &i)| {
                let mut buf = vec![0.0; codes.dim()];
                codes.decode(i, &mut buf);
                (sq_dist(q, &buf), t)
            })
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        all.truncate(k);
        all.into_iter()
            .map(|(d, index)| Neighbor {
                index,
                distance: d.sqrt(),
            })
            .collect()
    }

    proptest! {
        #[test]
        fn scan_equals_brute_force_and_decoding_is_close(
            raw in proptest::collection::vec(-4i8..=4, 0..=12 * 80),
            q in proptest::collection::vec(-4i8..=4, 12),
            k in 0usize..12,
            int8 in any::<bool>(),
            skip in 0usize..5,
        ) {
            // Coarse grids make exact distance ties common.
            let values: Vec<f32> = raw[..raw.len() / 12 * 12].iter().map(|&v| f32::from(v) / 4.0).collect();
            let q: Vec<f32> = q.iter().map(|&v| f32::from(v) / 3.0).collect();
            let storage = if int8 { Storage::Int8 } else { Storage::F16 };
            let mut codes = Codes::new(storage, 12);
            for r in values.chunks_exact(12) {
                codes.push(r);
            }
            prop_assert_eq!(codes.len(), values.len() / 12);
            prop_assert!(codes.check(codes.len()).is_ok());
            let rows: Vec<usize> = (0..codes.len()).filter(|i| i % 5 != skip).collect();
            prop_assert_eq!(codes.knn(&rows, &q, k), brute(&codes, &rows, &q, k));
            let mut buf = vec![0.0; 12];
            for (i, r) in values.chunks_exact(12).enumerate() {
                codes.decode(i, &mut buf);
                let peak = r.iter().fold(0.0f32, |m, x| m.max(x.abs()));
                for (a, b) in r.iter().zip(&buf) {
                    // f16: these quarter steps are exact; int8: half a step of peak/127.
                    let tol = if int8 { peak / 254.0 + 1e-6 } else { 0.0 };
                    prop_assert!((a - b).abs() <= tol, "{a} vs {b}");
                }
            }
        }
    }

    #[test]
    fn f16_rounds_to_nearest_even_and_int8_keeps_zero() {
        let mut c = Codes::new(Storage::F16, 3);
        c.push(&[1.0 + 1.0 / 2048.0, 65504.0, -0.0]);
        let mut out = [9.0; 3];
        c.decode(0, &mut out);
        assert_eq!(out, [1.0, 65504.0, 0.0]);
        let mut z = Codes::new(Storage::Int8, 2);
        z.push(&[0.0, 0.0]);
        z.decode(0, &mut out[..2]);
        assert_eq!(&out[..2], &[0.0, 0.0]);
        assert!(z.check(2).is_err());
    }

    /// 2¹⁶ vectors of 2¹⁶ values are 2³² codes: on a 32-bit target an
    /// unchecked product wraps to 0 and would pass a store with none.
    #[test]
    fn a_shape_whose_size_wraps_32_bits_is_refused() {
        for storage in [Storage::F16, Storage::Int8] {
            let c = Codes::new(storage, 1 << 16);
            assert!(c.check(1 << 16).is_err());
        }
    }
}
