//! The detector registry: one table that says everything the crate knows
//! about each detector, and the detector spec that selects and configures one.
//!
//! # The table
//! [`REGISTRY`] has one [`DetectorInfo`] per detector: its name, the OpenCV
//! factory it reproduces, its parameter table (from [`super::params`]), the
//! study's vocabulary size and a constructor. The pipeline, the CLI, the map
//! files, the presets and the charts (colours in [`STUDY_DETECTORS`] order)
//! look detectors up here. Two tables outside `features` are keyed by
//! detector name, because what they hold is not a property of the detector
//! but of a tool: the parity harness's comparison rules
//! (`parity::compare_options`) and the presets' measured dictionary sizes
//! (`preset::PRESETS`); their tests check that every name they hold is a
//! registry name. Adding a detector means one module, one entry here and
//! one comparison rule.
//!
//! Nothing inside `features` imports this module: the detectors import the
//! parameter machinery ([`super::params`]), and this table imports them.
//!
//! # Detector specs
//! A spec is `NAME[:KEY=VALUE[,KEY=VALUE…]]`, for example
//! `orb:nfeatures=1000,scale_factor=1.3` or `sift:contrast_threshold=0.03`.
//! Keys are the argument names of OpenCV's `create()` in snake_case; a key
//! that is not given keeps OpenCV's default. Values are text: integers in
//! decimal, reals in any form Rust parses (written back in the shortest form
//! that round-trips), booleans `true`/`false`, enumerations by lower-case
//! name. An unknown key is an error that lists the valid keys; a value of
//! the wrong type or outside its range (the table's, which OpenCV accepts
//! and this crate can run) is an error that names the key and the range.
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

use super::params::{keys, ParamInfo, Params};
use super::{agast, akaze, brisk, fast, orb, sift, surf, Detector};
use crate::error::{Error, Result};

/// What the crate knows about one detector.
#[doc(hidden)]
pub struct DetectorInfo {
    /// Registry name, as in specs (`orb`, `sift`, …).
    pub name: &'static str,
    /// The OpenCV factory it reproduces (`cv2.ORB_create`).
    pub factory: &'static str,
    /// One line: what it is and the OpenCV source it follows.
    pub summary: &'static str,
    /// Spec keys, in OpenCV's argument order (from the parameter table).
    pub keys: fn() -> Vec<&'static str>,
    /// The parameter table for people: keys, types, ranges, OpenCV names,
    /// defaults ([`Params::describe`]).
    pub params: fn() -> Vec<ParamInfo>,
    /// The study's vocabulary size; `None` for keypoint-only detectors,
    /// which cannot feed a dictionary.
    pub default_words: Option<usize>,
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

/// Every detector, keypoint-only ones last.
#[doc(hidden)]
pub static REGISTRY: &[DetectorInfo] = &[
    DetectorInfo {
        name: "orb",
        factory: "cv2.ORB_create",
        summary: "ORB: oriented FAST and rotated BRIEF (features2d/src/orb.cpp)",
        keys: keys::<orb::OrbParams>,
        params: orb::OrbParams::describe,
        default_words: Some(256),
        build: |s| s.build_with(orb::Orb::new),
    },
    DetectorInfo {
        name: "brisk",
        factory: "cv2.BRISK_create",
        summary: "BRISK: AGAST corners in scale space, ring-pattern binary descriptor \
                  (features2d/src/brisk.cpp, agast.cpp)",
        keys: keys::<brisk::BriskParams>,
        params: brisk::BriskParams::describe,
        default_words: Some(1024),
        build: |s| s.build_with(brisk::Brisk::new),
    },
    DetectorInfo {
        name: "akaze",
        factory: "cv2.AKAZE_create",
        summary: "AKAZE: nonlinear scale space, M-LDB binary descriptor \
                  (features2d/src/kaze/AKAZEFeatures.cpp)",
        keys: keys::<akaze::AkazeParams>,
        params: akaze::AkazeParams::describe,
        default_words: Some(1024),
        build: |s| s.build_with(akaze::Akaze::new),
    },
    DetectorInfo {
        name: "sift",
        factory: "cv2.SIFT_create",
        summary: "SIFT: DoG extrema, gradient-histogram float descriptor \
                  (features2d/src/sift.dispatch.cpp)",
        keys: keys::<sift::SiftParams>,
        params: sift::SiftParams::describe,
        default_words: Some(2048),
        build: |s| s.build_with(sift::Sift::new),
    },
    DetectorInfo {
        name: "surf",
        factory: "cv2.xfeatures2d.SURF_create",
        summary: "SURF: box-filter Hessian, Haar-wavelet float descriptor \
                  (opencv_contrib xfeatures2d/src/surf.cpp, nonfree)",
        keys: keys::<surf::SurfParams>,
        params: surf::SurfParams::describe,
        default_words: Some(2048),
        build: |s| s.build_with(surf::Surf::new),
    },
    DetectorInfo {
        name: "fast",
        factory: "cv2.FastFeatureDetector_create",
        summary: "FAST corners alone, keypoints only (features2d/src/fast.cpp)",
        keys: keys::<fast::FastParams>,
        params: fast::FastParams::describe,
        default_words: None,
        build: |s| s.build_with(fast::Fast::new),
    },
    DetectorInfo {
        name: "agast",
        factory: "cv2.AgastFeatureDetector_create",
        summary: "AGAST corners alone, keypoints only (features2d/src/agast.cpp)",
        keys: keys::<agast::AgastParams>,
        params: agast::AgastParams::describe,
        default_words: None,
        build: |s| s.build_with(agast::Agast::new),
    },
];

/// The detectors the study compares, in its order (every one is in
/// [`REGISTRY`]; the registry's tests check it).
#[doc(hidden)]
pub const STUDY_DETECTORS: [&str; 5] = ["orb", "brisk", "akaze", "sift", "surf"];

/// The registry entry called `name`.
#[doc(hidden)]
pub fn info(name: &str) -> Result<&'static DetectorInfo> {
    REGISTRY.iter().find(|d| d.name == name).ok_or_else(|| {
        let known: Vec<&str> = REGISTRY.iter().map(|d| d.name).collect();
        Error::invalid(format!(
            "unknown detector `{name}` (known: {})",
            known.join(", ")
        ))
    })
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
            if !(info.keys)().contains(&k) {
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

    /// The parameters `P` this spec gives: OpenCV's defaults with the given
    /// keys applied in order (each value checked by [`Params::set`]; the
    /// detector's constructor checks the whole set).
    pub fn params<P: Params>(&self) -> Result<P> {
        let mut params = P::default();
        for (k, v) in &self.pairs {
            params.set(k, v)?;
        }
        Ok(params)
    }

    /// Builds a detector from parameters `P`, starting at OpenCV's defaults
    /// and applying the given keys in order; for [`DetectorInfo::build`].
    /// Errors name the detector, the key and its range ([`Params::set`],
    /// [`Params::validate`]).
    pub fn build_with<P: Params, D: Detector + 'static>(
        &self,
        new: fn(P) -> Result<D>,
    ) -> Result<Box<dyn Detector>> {
        Ok(Box::new(new(self.params()?)?))
    }
}

fn valid_keys(info: &DetectorInfo) -> String {
    let keys = (info.keys)();
    if keys.is_empty() {
        format!("`{}` takes no parameters", info.name)
    } else {
        format!("valid keys of `{}`: {}", info.name, keys.join(", "))
    }
}

/// The detector a spec describes (see the module docs).
pub fn detector(spec: &str) -> Result<Box<dyn Detector>> {
    DetectorSpec::parse(spec)?.build()
}

/// The canonical form of a spec: every parameter with its value.
#[doc(hidden)]
pub fn canonical(spec: &str) -> Result<String> {
    DetectorSpec::parse(spec)?.canonical()
}

/// The short form of a spec: the name and only the parameters that differ
/// from OpenCV's defaults (`orb` for the defaults), for tables and reports.
/// A spec that does not parse is returned as it is.
#[doc(hidden)]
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
        for name in STUDY_DETECTORS {
            assert!(info(name).unwrap().default_words.is_some(), "{name}");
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
