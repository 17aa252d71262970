//! The detector registry: one table that says everything the crate knows
//! about each detector, and the detector spec that selects and configures one.
//!
//! # The table
//! [`REGISTRY`] has one [`DetectorInfo`] per detector: its name, the OpenCV
//! factory it reproduces, its parameter keys, the study's vocabulary size,
//! the options the parity comparison uses, and a constructor. Nothing else in
//! the crate matches detector names: the pipeline, the CLI, the map files
//! and the parity harness all ask this table. Adding a detector means adding
//! one entry here and one module.
//!
//! # Detector specs
//! A spec is `NAME[:KEY=VALUE[,KEY=VALUE…]]`, for example
//! `orb:nfeatures=1000,scale_factor=1.3` or `sift:contrast_threshold=0.03`.
//! Keys are the argument names of OpenCV's `create()` in snake_case; a key
//! that is not given keeps OpenCV's default. Values are text: integers in
//! decimal, reals in any form Rust parses (written back in the shortest form
//! that round-trips), booleans `true`/`false`, enumerations by lower-case
//! name. An unknown key, a value of the wrong type or one outside OpenCV's
//! range is an error that lists the valid keys.
//!
//! The **canonical spec** ([`Detector::spec`]) lists every key, in OpenCV's
//! argument order, with its value. Map and vocabulary files store it, so a
//! map built with one configuration refuses queries from another.
//!
//! ```
//! use vpr::features::registry::DetectorSpec;
//!
//! let spec = DetectorSpec::parse("orb:nfeatures=100")?;
//! let orb = spec.build()?;
//! assert_eq!(orb.name(), "orb");
//! assert!(orb.spec().starts_with("orb:nfeatures=100,scale_factor=1.2,"));
//! assert!(DetectorSpec::parse("orb:n_features=100").is_err());
//! # Ok::<(), vpr::Error>(())
//! ```

use super::{agast, akaze, brisk, fast, orb, sift, surf, Detector};
use crate::error::{Error, Result};
use crate::parity::{CompareOptions, OctaveRule};

/// The parameters of a detector, settable by key from text.
///
/// Implemented by each detector's parameter struct, whose `Default` is
/// OpenCV's `create()` defaults.
pub trait Params: Default + Clone + std::fmt::Debug + PartialEq + Send + Sync + 'static {
    /// Parameter keys: OpenCV's `create()` argument names in snake_case, in
    /// OpenCV's argument order.
    const KEYS: &'static [&'static str];

    /// Sets the parameter `key` (one of [`Params::KEYS`]) from its text.
    ///
    /// Fails on a value of the wrong type or outside OpenCV's range, naming
    /// the key and the range, and on a key not in [`Params::KEYS`]
    /// ([`unknown_key`]).
    fn set(&mut self, key: &str, value: &str) -> Result<()>;

    /// The current values as text, in [`Params::KEYS`] order; each
    /// round-trips through [`Params::set`].
    fn values(&self) -> Vec<String>;
}

/// `name:k1=v1,k2=v2,…` with every parameter of `params`.
pub fn canonical_spec<P: Params>(name: &str, params: &P) -> String {
    let pairs: Vec<String> = P::KEYS
        .iter()
        .zip(params.values())
        .map(|(k, v)| format!("{k}={v}"))
        .collect();
    if pairs.is_empty() {
        name.to_string()
    } else {
        format!("{name}:{}", pairs.join(","))
    }
}

/// The error for a key that is not one of `keys`.
pub fn unknown_key(key: &str, keys: &[&str]) -> Error {
    Error::invalid(format!(
        "unknown parameter `{key}` (valid keys: {})",
        keys.join(", ")
    ))
}

fn bad_value(key: &str, value: &str, expected: &str) -> Error {
    Error::invalid(format!("`{key}={value}`: expected {expected}"))
}

/// An integer in `min..=max`.
pub fn parse_int(key: &str, value: &str, min: i64, max: i64) -> Result<i64> {
    let expected = format!("an integer in {min}..={max}");
    let v: i64 = value
        .trim()
        .parse()
        .map_err(|_| bad_value(key, value, &expected))?;
    if (min..=max).contains(&v) {
        Ok(v)
    } else {
        Err(bad_value(key, value, &expected))
    }
}

/// A finite real in `min..=max`.
pub fn parse_float(key: &str, value: &str, min: f64, max: f64) -> Result<f64> {
    let expected = format!("a number in [{min}, {max}]");
    let v: f64 = value
        .trim()
        .parse()
        .map_err(|_| bad_value(key, value, &expected))?;
    if v.is_finite() && (min..=max).contains(&v) {
        Ok(v)
    } else {
        Err(bad_value(key, value, &expected))
    }
}

/// `true` or `false`.
pub fn parse_bool(key: &str, value: &str) -> Result<bool> {
    match value.trim() {
        "true" => Ok(true),
        "false" => Ok(false),
        _ => Err(bad_value(key, value, "true or false")),
    }
}

/// One of `choices` (case-insensitive); returns its index.
pub fn parse_choice(key: &str, value: &str, choices: &[&str]) -> Result<usize> {
    let v = value.trim().to_ascii_lowercase();
    choices
        .iter()
        .position(|c| *c == v)
        .ok_or_else(|| bad_value(key, value, &format!("one of {}", choices.join(", "))))
}

/// What the crate knows about one detector.
pub struct DetectorInfo {
    /// Registry name, as in specs (`orb`, `sift`, …).
    pub name: &'static str,
    /// One line naming the OpenCV factory it reproduces.
    pub summary: &'static str,
    /// Parameter keys, in OpenCV's argument order.
    pub keys: &'static [&'static str],
    /// The study's vocabulary size; `None` for keypoint-only detectors,
    /// which cannot feed a dictionary.
    pub default_words: Option<usize>,
    /// How the parity comparison pairs and judges this detector's output.
    pub compare: CompareOptions,
    /// Builds the detector a spec describes (keys already checked).
    pub build: fn(&DetectorSpec) -> Result<Box<dyn Detector>>,
}

impl std::fmt::Debug for DetectorInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DetectorInfo")
            .field("name", &self.name)
            .finish_non_exhaustive()
    }
}

const EXACT_OCTAVE: CompareOptions = CompareOptions {
    radius: 0.5,
    octave: OctaveRule::Exact,
    binary_bits: 8,
    float_relative: 0.02,
};

/// Every detector, keypoint-only ones last.
pub static REGISTRY: &[DetectorInfo] = &[
    DetectorInfo {
        name: "orb",
        summary: "ORB, as cv2.ORB_create (features2d/src/orb.cpp)",
        keys: <orb::OrbParams as Params>::KEYS,
        default_words: Some(256),
        compare: EXACT_OCTAVE,
        build: |s| s.build_with(orb::Orb::new),
    },
    DetectorInfo {
        name: "brisk",
        summary: "BRISK, as cv2.BRISK_create (features2d/src/brisk.cpp, agast.cpp)",
        keys: <brisk::BriskParams as Params>::KEYS,
        default_words: Some(1024),
        compare: EXACT_OCTAVE,
        build: |s| s.build_with(brisk::Brisk::new),
    },
    DetectorInfo {
        name: "akaze",
        summary: "AKAZE, as cv2.AKAZE_create (features2d/src/kaze/AKAZEFeatures.cpp)",
        keys: <akaze::AkazeParams as Params>::KEYS,
        default_words: Some(1024),
        compare: EXACT_OCTAVE,
        build: |s| s.build_with(akaze::Akaze::new),
    },
    DetectorInfo {
        name: "sift",
        summary: "SIFT, as cv2.SIFT_create (features2d/src/sift.dispatch.cpp)",
        keys: <sift::SiftParams as Params>::KEYS,
        default_words: Some(2048),
        // The scale byte of SIFT's packed octave may differ by one between
        // OpenCV builds; octave and layer must agree.
        compare: CompareOptions {
            octave: OctaveRule::Low16,
            ..EXACT_OCTAVE
        },
        build: |s| s.build_with(sift::Sift::new),
    },
    DetectorInfo {
        name: "surf",
        summary: "SURF, as cv2.xfeatures2d.SURF_create (opencv_contrib xfeatures2d/src/surf.cpp, nonfree)",
        keys: <surf::SurfParams as Params>::KEYS,
        default_words: Some(2048),
        compare: EXACT_OCTAVE,
        build: |s| s.build_with(surf::Surf::new),
    },
    DetectorInfo {
        name: "fast",
        summary: "FAST corners alone (keypoints only), as cv2.FastFeatureDetector_create (features2d/src/fast.cpp)",
        keys: <fast::FastParams as Params>::KEYS,
        default_words: None,
        compare: EXACT_OCTAVE,
        build: |s| s.build_with(fast::Fast::new),
    },
    DetectorInfo {
        name: "agast",
        summary: "AGAST corners alone (keypoints only), as cv2.AgastFeatureDetector_create (features2d/src/agast.cpp)",
        keys: <agast::AgastParams as Params>::KEYS,
        default_words: None,
        compare: EXACT_OCTAVE,
        build: |s| s.build_with(agast::Agast::new),
    },
];

/// The names the study compares, in its order; those not in [`REGISTRY`]
/// are not implemented in this build.
pub const STUDY_DETECTORS: [&str; 5] = ["orb", "brisk", "akaze", "sift", "surf"];

/// The registry entry called `name`.
pub fn info(name: &str) -> Result<&'static DetectorInfo> {
    REGISTRY.iter().find(|d| d.name == name).ok_or_else(|| {
        let known: Vec<&str> = REGISTRY.iter().map(|d| d.name).collect();
        let missing: Vec<&str> = STUDY_DETECTORS
            .iter()
            .copied()
            .filter(|n| !known.contains(n))
            .collect();
        if missing.contains(&name) {
            Error::invalid(format!(
                "detector `{name}` is not implemented yet (implemented: {})",
                known.join(", ")
            ))
        } else {
            Error::invalid(format!(
                "unknown detector `{name}` (known: {})",
                known.join(", ")
            ))
        }
    })
}

/// The study's detectors that this build implements, in the study's order.
pub fn implemented() -> Vec<&'static str> {
    STUDY_DETECTORS
        .iter()
        .copied()
        .filter(|n| info(n).is_ok())
        .collect()
}

/// A parsed detector spec: a registry entry and the parameters given.
#[derive(Clone, Debug)]
pub struct DetectorSpec {
    info: &'static DetectorInfo,
    pairs: Vec<(String, String)>,
}

impl DetectorSpec {
    /// Parses `NAME[:KEY=VALUE[,KEY=VALUE…]]`, checking the name and keys
    /// (values are checked by [`DetectorSpec::build`]).
    pub fn parse(text: &str) -> Result<DetectorSpec> {
        let text = text.trim();
        let (name, rest) = match text.split_once(':') {
            Some((n, r)) => (n.trim(), Some(r)),
            None => (text, None),
        };
        let info = info(name)?;
        let mut pairs: Vec<(String, String)> = Vec::new();
        for item in rest.into_iter().flat_map(|r| r.split(',')) {
            let item = item.trim();
            if item.is_empty() {
                continue;
            }
            let Some((k, v)) = item.split_once('=') else {
                return Err(Error::invalid(format!(
                    "detector spec `{text}`: `{item}` is not KEY=VALUE ({})",
                    valid_keys(info)
                )));
            };
            let k = k.trim();
            if !info.keys.contains(&k) {
                return Err(Error::invalid(format!(
                    "detector spec `{text}`: unknown key `{k}` ({})",
                    valid_keys(info)
                )));
            }
            if pairs.iter().any(|(p, _)| p == k) {
                return Err(Error::invalid(format!(
                    "detector spec `{text}`: key `{k}` given twice"
                )));
            }
            pairs.push((k.to_string(), v.trim().to_string()));
        }
        Ok(DetectorSpec { info, pairs })
    }

    /// Parses a comma-separated list of specs, such as `orb,sift` or
    /// `orb:nfeatures=100,scale_factor=1.3,sift`: a piece holding `=` but
    /// no `:` is a parameter of the spec before it.
    pub fn parse_list(text: &str) -> Result<Vec<DetectorSpec>> {
        let mut specs: Vec<String> = Vec::new();
        for piece in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            match specs.last_mut() {
                Some(last) if piece.contains('=') && !piece.contains(':') => {
                    last.push(if last.contains(':') { ',' } else { ':' });
                    last.push_str(piece);
                }
                _ => specs.push(piece.to_string()),
            }
        }
        specs.iter().map(|s| DetectorSpec::parse(s)).collect()
    }

    /// The registry entry.
    pub fn info(&self) -> &'static DetectorInfo {
        self.info
    }

    /// The detector name.
    pub fn name(&self) -> &'static str {
        self.info.name
    }

    /// Builds the detector, checking every value.
    pub fn build(&self) -> Result<Box<dyn Detector>> {
        (self.info.build)(self)
    }

    /// The canonical spec (every parameter), checking every value.
    pub fn canonical(&self) -> Result<String> {
        Ok(self.build()?.spec())
    }

    /// Builds a detector from parameters `P`, starting at OpenCV's defaults
    /// and applying the given keys in order; for [`DetectorInfo::build`].
    pub fn build_with<P: Params, D: Detector + 'static>(
        &self,
        new: fn(P) -> Result<D>,
    ) -> Result<Box<dyn Detector>> {
        let mut params = P::default();
        for (k, v) in &self.pairs {
            params.set(k, v).map_err(|e| {
                Error::invalid(format!(
                    "detector `{}`: {e} ({})",
                    self.info.name,
                    valid_keys(self.info)
                ))
            })?;
        }
        let detector = new(params).map_err(|e| {
            Error::invalid(format!(
                "detector `{}`: {e} ({})",
                self.info.name,
                valid_keys(self.info)
            ))
        })?;
        Ok(Box::new(detector))
    }
}

fn valid_keys(info: &DetectorInfo) -> String {
    if info.keys.is_empty() {
        format!("`{}` takes no parameters", info.name)
    } else {
        format!("valid keys of `{}`: {}", info.name, info.keys.join(", "))
    }
}

/// The detector a spec describes (see the module docs).
pub fn detector(spec: &str) -> Result<Box<dyn Detector>> {
    DetectorSpec::parse(spec)?.build()
}

/// The canonical form of a spec: every parameter with its value.
pub fn canonical(spec: &str) -> Result<String> {
    DetectorSpec::parse(spec)?.canonical()
}

/// The short form of a spec: the name and only the parameters that differ
/// from OpenCV's defaults (`orb` for the defaults), for tables and reports.
/// A spec that does not parse is returned as it is.
pub fn short(spec: &str) -> String {
    let (Ok(full), Some(name)) = (canonical(spec), spec.split(':').next()) else {
        return spec.to_string();
    };
    let Ok(defaults) = canonical(name) else {
        return spec.to_string();
    };
    let pairs = |s: &str| -> Vec<String> {
        s.split_once(':')
            .map(|(_, r)| r.split(',').map(String::from).collect())
            .unwrap_or_default()
    };
    let default_pairs = pairs(&defaults);
    let changed: Vec<String> = pairs(&full)
        .into_iter()
        .filter(|p| !default_pairs.contains(p))
        .collect();
    if changed.is_empty() {
        name.trim().to_string()
    } else {
        format!("{}:{}", name.trim(), changed.join(","))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_entry_builds_with_defaults_and_round_trips() {
        for info in REGISTRY {
            let d = detector(info.name).unwrap();
            assert_eq!(d.name(), info.name);
            let spec = d.spec();
            assert_eq!(canonical(&spec).unwrap(), spec, "{}", info.name);
            assert_eq!(d.descriptor().is_some(), info.default_words.is_some());
        }
    }

    #[test]
    fn bad_specs_are_clear_errors() {
        let msg = |s: &str| detector(s).err().unwrap().to_string();
        assert!(msg("orb:bogus=1").contains("valid keys of `orb`: nfeatures"));
        assert!(msg("orb:nfeatures=many").contains("nfeatures"));
        assert!(msg("orb:wta_k=5").contains("wta_k"));
        assert!(msg("orb:scale_factor=1").contains("scale_factor"));
        assert!(msg("orb:nfeatures").contains("KEY=VALUE"));
        assert!(msg("orb:nfeatures=1,nfeatures=2").contains("twice"));
        assert!(msg("sift:contrast_threshold=-1").contains("contrast_threshold"));
        assert!(msg("nope").contains("unknown detector"));
        assert!(msg("fast:nonmax_suppression=yes").contains("true or false"));
    }

    #[test]
    fn short_specs_keep_only_changed_parameters() {
        assert_eq!(short("orb"), "orb");
        assert_eq!(short(&canonical("orb").unwrap()), "orb");
        assert_eq!(
            short("orb:scale_factor=1.3,nfeatures=100,nlevels=8"),
            "orb:nfeatures=100,scale_factor=1.3"
        );
        assert_eq!(short("patch"), "patch");
    }

    #[test]
    fn lists_split_between_specs_not_inside_them() {
        let l = DetectorSpec::parse_list("orb:nfeatures=100,scale_factor=1.3,sift").unwrap();
        assert_eq!(l.len(), 2);
        assert!(l[0]
            .canonical()
            .unwrap()
            .starts_with("orb:nfeatures=100,scale_factor=1.3,"));
        assert_eq!(l[1].name(), "sift");
        assert!(DetectorSpec::parse_list("orb,bogus=1").is_err());
    }
}
