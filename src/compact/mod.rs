//! Compact maps: smaller reference vectors for a flight computer, and
//! PCA-whitening for accuracy.
//!
//! A map of 6,711 SIFT images holds 6,711 VLADs of 262,144 `f32` values,
//! 7 GB. A compact map stores instead, per reference image:
//!
//! - a **PCA projection** of its VLAD to `dims` values (the `pca` submodule:
//!   trained on the map's own reference VLADs by the dual/Gram trick, so the
//!   `D × D` covariance is never formed; the `dims × D` matrix is kept in
//!   the map), optionally **whitened** (Jégou & Chum, ECCV 2012) and
//!   re-normalised;
//! - and/or its vector (the VLAD, or its projection) in **f16** or **int8**
//!   (the `store` submodule), searched by an exact decoding scan.
//!
//! The options are recorded in the map's parameters ([`CompactParams`],
//! `MapParams::compact`) and the trained projection and codes in the map
//! file (a versioned, checksummed part, see `map::codec`); a query is
//! encoded, projected and searched the same way automatically.
//!
//! # Specs
//! `--compact` takes `NAME[:KEY=VALUE,…]`:
//!
//! | name | meaning |
//! |---|---|
//! | `none` | full `f32` VLADs (default) |
//! | `f16` | VLADs stored as binary16 |
//! | `int8` | VLADs stored as 8-bit codes with a scale per vector |
//! | `pca` | PCA to `dims` (default [`DEFAULT_PCA_DIMS`]) |
//! | `whiten` | PCA-whitening, every component (`dims=0`) unless given |
//! | `flight` | the recommended flight-computer setting: `pca:dims=256` |
//!
//! Keys: `dims` (components kept, `0` = all of the numerical rank),
//! `sample` (references the PCA is trained on, evenly spaced, default
//! [`DEFAULT_PCA_SAMPLE`]), `store` (`f32`, `f16`, `int8`: how the projected
//! vectors are kept). Example: `pca:dims=128,store=int8`.
//!
//! ```
//! use vpr::compact::{CompactParams, Storage};
//! let c = CompactParams::parse("pca:dims=128,store=int8")?;
//! assert_eq!((c.pca_dims, c.storage, c.whiten), (Some(128), Storage::Int8, false));
//! assert_eq!(CompactParams::parse("flight")?.spec(), "flight");
//! assert!(CompactParams::parse("none")?.is_none());
//! assert!(CompactParams::parse("pca:dims=x").is_err());
//! # Ok::<(), vpr::Error>(())
//! ```
//!
//! # Exactness and determinism
//! The projection uses fixed-order `f64` dot products and no fused
//! multiply-add; the Gram matrix's entries are computed one per task, the
//! eigen-decomposition sequentially, so a compact map is the same on any
//! thread count. A search over projected `f32` vectors is the map's exact
//! index over them; a search over f16/int8 codes is exact with respect to
//! the decoded vectors. What is lost against the full map is the
//! projection's truncation and the rounding of the codes: measured, not
//! claimed (`benches/BENCHMARKS.md`).

mod pca;
pub(crate) use pca::jacobi;
mod store;

pub use pca::Projection;
pub(crate) use store::CodeData;
pub use store::{Codes, Storage};

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// Default PCA components of `pca` and `flight`.
#[doc(hidden)]
pub const DEFAULT_PCA_DIMS: usize = 256;
/// Default number of references the PCA is trained on.
#[doc(hidden)]
pub const DEFAULT_PCA_SAMPLE: usize = 512;

/// Compact-map options (see the module docs). `Default` is `none`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CompactParams {
    /// PCA components kept (`Some(0)` = every component of the numerical
    /// rank); `None`: no projection. Default `None`.
    pub pca_dims: Option<usize>,
    /// Whiten the PCA components and L2-normalise again. Default `false`.
    pub whiten: bool,
    /// References the PCA is trained on (evenly spaced over the map), ≥ 2.
    /// Default [`DEFAULT_PCA_SAMPLE`].
    pub pca_sample: usize,
    /// How the (projected) vectors are stored. Default [`Storage::F32`].
    pub storage: Storage,
}

impl Default for CompactParams {
    fn default() -> Self {
        CompactParams {
            pca_dims: None,
            whiten: false,
            pca_sample: DEFAULT_PCA_SAMPLE,
            storage: Storage::F32,
        }
    }
}

impl CompactParams {
    /// The recommended flight-computer setting.
    pub fn flight() -> CompactParams {
        CompactParams {
            pca_dims: Some(DEFAULT_PCA_DIMS),
            ..CompactParams::default()
        }
    }

    /// Parses a spec (see the module docs).
    pub fn parse(spec: &str) -> Result<CompactParams> {
        let bad = |m: String| Error::invalid(format!("compact spec `{spec}`: {m}"));
        let (name, keys) = spec.split_once(':').unwrap_or((spec, ""));
        let mut c = match name.trim() {
            "none" => CompactParams::default(),
            "f16" => CompactParams {
                storage: Storage::F16,
                ..CompactParams::default()
            },
            "int8" => CompactParams {
                storage: Storage::Int8,
                ..CompactParams::default()
            },
            "pca" | "flight" => CompactParams::flight(),
            "whiten" => CompactParams {
                pca_dims: Some(0),
                whiten: true,
                ..CompactParams::default()
            },
            other => {
                return Err(bad(format!(
                    "unknown option `{other}` (none, f16, int8, pca, whiten, flight)"
                )))
            }
        };
        for kv in keys.split(',').filter(|s| !s.trim().is_empty()) {
            let (k, v) = kv
                .split_once('=')
                .ok_or_else(|| bad(format!("`{kv}` is not KEY=VALUE")))?;
            let number = || {
                v.trim()
                    .parse::<usize>()
                    .map_err(|_| bad(format!("{k} = `{v}` is not a whole number")))
            };
            match k.trim() {
                "dims" if c.pca_dims.is_some() => c.pca_dims = Some(number()?),
                "sample" if c.pca_dims.is_some() => c.pca_sample = number()?,
                "store" => {
                    c.storage = match v.trim() {
                        "f32" => Storage::F32,
                        "f16" => Storage::F16,
                        "int8" => Storage::Int8,
                        s => return Err(bad(format!("store = `{s}` (f32, f16, int8)"))),
                    }
                }
                other => return Err(bad(format!("key `{other}` does not apply to `{name}`"))),
            }
        }
        c.check()?;
        Ok(c)
    }

    /// [`CompactParams::parse`], then with `whiten` set: whitening of the
    /// spec's PCA, or of a PCA of every component when the spec has none
    /// (the `--whiten` flag of `vpr eval` and `vpr map`).
    pub fn parse_with_whiten(spec: &str, whiten: bool) -> Result<CompactParams> {
        let mut c = CompactParams::parse(spec)?;
        if whiten {
            c.whiten = true;
            c.pca_dims = c.pca_dims.or(Some(0));
        }
        Ok(c)
    }

    /// The canonical spec: a preset's name when it is one, else every key.
    pub fn spec(&self) -> String {
        if self.is_none() {
            return "none".into();
        }
        if *self == CompactParams::flight() {
            return "flight".into();
        }
        match self.pca_dims {
            None => self.storage.name().into(),
            Some(d) => format!(
                "{}:dims={d},sample={},store={}",
                if self.whiten { "whiten" } else { "pca" },
                self.pca_sample,
                self.storage.name()
            ),
        }
    }

    /// `true` for the full `f32` map.
    pub fn is_none(&self) -> bool {
        self.pca_dims.is_none() && self.storage == Storage::F32
    }

    /// Checks the options.
    pub fn check(&self) -> Result<()> {
        if self.pca_dims.is_some() && self.pca_sample < 2 {
            return Err(Error::invalid(format!(
                "the PCA needs a sample of at least 2 references (got {})",
                self.pca_sample
            )));
        }
        if self.whiten && self.pca_dims.is_none() {
            return Err(Error::invalid("whitening needs a PCA (pca_dims)"));
        }
        Ok(())
    }
}

/// The evenly spaced positions of a `sample`-element subset of `0..n`:
/// `⌊i·n/sample⌋`, every position when `sample ≥ n`.
#[doc(hidden)]
pub fn sample_positions(n: usize, sample: usize) -> Vec<usize> {
    if sample >= n {
        return (0..n).collect();
    }
    (0..sample).map(|i| i * n / sample).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_round_trip_and_bad_ones_are_errors() {
        for s in [
            "none",
            "f16",
            "int8",
            "flight",
            "pca:dims=64,sample=300,store=f16",
            "whiten:dims=0,sample=512,store=f32",
        ] {
            let c = CompactParams::parse(s).unwrap();
            assert_eq!(c.spec(), s);
            assert_eq!(CompactParams::parse(&c.spec()).unwrap(), c);
        }
        for s in [
            "",
            "pq",
            "f16:dims=3",
            "pca:dims=-1",
            "pca:sample=1",
            "pca:store=f8",
            "pca:dims",
        ] {
            assert!(CompactParams::parse(s).is_err(), "{s}");
        }
    }

    #[test]
    fn sample_positions_are_spread_and_distinct() {
        assert_eq!(sample_positions(3, 10), vec![0, 1, 2]);
        assert_eq!(sample_positions(10, 4), vec![0, 2, 5, 7]);
    }
}
