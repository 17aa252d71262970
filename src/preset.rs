//! Pipeline presets: the dictionary size, intra-normalisation and
//! PCA-whitening of each detector, chosen by measurement for a frame size.
//!
//! The reference study uses one dictionary size per detector whatever the
//! image size: 2048 words for SIFT and SURF, 1024 for BRISK and AKAZE, 256
//! for ORB, with pyVLAD's encoding (no intra-normalisation, no whitening).
//! That suits its 752×480 frames, but small frames give few descriptors —
//! a few hundred at 188×120 — so most of a large dictionary's words stay
//! empty and the VLAD is mostly zeros; there a smaller dictionary ranks
//! better and costs less. A preset records, per detector, the settings that
//! measured best on frames of one size:
//!
//! | preset | frames | what was measured |
//! |---|---|---|
//! | `study` (default) | 752×480 | the study's settings |
//! | `medium` | about 376×240 | the embedded default at half size, 3 seeds |
//! | `small` | about 200×120 | the embedded default area-resized to 188×120, 3 seeds |
//!
//! Intra-normalisation and PCA-whitening are part of a [`Setting`], but no
//! preset sets them: intra-normalisation lowered the mean AUC-PR of ORB
//! and SIFT on the embedded default, and at 188×120 intra-normalisation and
//! whitening lowered it for every detector but SURF, where both stayed
//! within the spread of the seeds.
//!
//! The measurements, every alternative tried and the per-seed figures are
//! in `benches/BENCHMARKS.md` ("Presets"). A preset only fills in
//! [`MapParams`]: explicit options (`--words`, `--intra-normalize`,
//! `--compact`, `--whiten`) still override it, and a map file records the
//! resulting parameters, not the preset's name, so it reads back the same
//! without this table.
//!
//! ```
//! use vpr::map::MapParams;
//! use vpr::preset;
//!
//! let mut p = MapParams::for_detector("sift")?;
//! assert_eq!(p.words, 2048);
//! preset::find("small")?.apply(&mut p)?;
//! assert_eq!(p.words, 64);
//! assert!(preset::find("huge").is_err());
//! # Ok::<(), vpr::Error>(())
//! ```

use crate::compact::CompactParams;
use crate::error::{Error, Result};
use crate::features::registry::DetectorSpec;
use crate::map::MapParams;

/// The settings of one detector under a preset.
#[doc(hidden)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Setting {
    /// Dictionary size `k` (≥ 1).
    pub words: usize,
    /// L2-normalise each VLAD word block before the global L2
    /// ([`crate::vlad::VladParams::intra_normalize`]).
    pub intra_normalize: bool,
    /// PCA-whiten the VLADs to this many components (`compact`
    /// `whiten:dims=N`); `None`: no whitening.
    pub whiten_dims: Option<usize>,
}

/// A named set of per-detector settings.
#[derive(Debug)]
pub struct Preset {
    /// The name `--preset` takes.
    pub name: &'static str,
    /// What it is for, one line.
    pub summary: &'static str,
    /// Per registry name; a detector not listed keeps the study's settings.
    pub settings: &'static [(&'static str, Setting)],
}

/// Shorthand for the table below: `words` alone, pyVLAD's encoding.
const fn words(words: usize) -> Setting {
    Setting {
        words,
        intra_normalize: false,
        whiten_dims: None,
    }
}

/// Every preset; the first is the default.
pub static PRESETS: &[Preset] = &[
    Preset {
        name: "study",
        summary: "the reference study's settings (752×480 frames): 2048 words SIFT/SURF, \
                  1024 BRISK/AKAZE, 256 ORB, no intra-normalisation, no whitening",
        settings: &[],
    },
    Preset {
        name: "medium",
        summary: "frames of about 376×240 px (measured on the embedded default at half size, \
                  3 seeds): 64 words ORB, 256 BRISK/AKAZE/SIFT/SURF",
        settings: &[
            ("orb", words(64)),
            ("brisk", words(256)),
            ("akaze", words(256)),
            ("sift", words(256)),
            ("surf", words(256)),
        ],
    },
    Preset {
        name: "small",
        summary: "frames of about 200×120 px (measured at 188×120, 3 seeds): \
                  16 words ORB, 64 SIFT, 256 BRISK/SURF, 1024 AKAZE",
        // AKAZE keeps the study's 1024 words: 256 measured 0.006 lower (within
        // the seeds' spread, at a sixth of the VLAD's cost). Intra-normalisation
        // and whitening (to 32 components) measured lower for every detector
        // but SURF, where both were within +0.006, so none is set.
        settings: &[
            ("orb", words(16)),
            ("brisk", words(256)),
            ("sift", words(64)),
            ("surf", words(256)),
        ],
    },
];

/// The preset called `name`.
pub fn find(name: &str) -> Result<&'static Preset> {
    PRESETS.iter().find(|p| p.name == name).ok_or_else(|| {
        let known: Vec<&str> = PRESETS.iter().map(|p| p.name).collect();
        Error::invalid(format!(
            "unknown preset `{name}` (known: {})",
            known.join(", ")
        ))
    })
}

impl Preset {
    /// This preset's setting for the detector of the spec `detector`;
    /// `None` when it keeps the study's.
    pub fn setting(&self, detector: &str) -> Result<Option<Setting>> {
        let name = DetectorSpec::parse(detector)?.name();
        Ok(self
            .settings
            .iter()
            .find(|(d, _)| *d == name)
            .map(|&(_, s)| s))
    }

    /// Writes this preset's setting for `params.detector` into `params`
    /// (words, intra-normalisation and, when it whitens, `compact`).
    pub fn apply(&self, params: &mut MapParams) -> Result<()> {
        if let Some(s) = self.setting(&params.detector)? {
            params.words = s.words;
            params.intra_normalize = s.intra_normalize;
            if let Some(dims) = s.whiten_dims {
                params.compact = CompactParams {
                    pca_dims: Some(dims),
                    whiten: true,
                    ..CompactParams::default()
                };
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::registry::{self, REGISTRY};

    #[test]
    fn study_is_the_default_and_changes_nothing() {
        assert_eq!(PRESETS[0].name, "study");
        for d in registry::STUDY_DETECTORS {
            let mut p = MapParams::for_detector(d).unwrap();
            let before = p.clone();
            find("study").unwrap().apply(&mut p).unwrap();
            assert_eq!(p, before, "{d}");
        }
    }

    #[test]
    fn every_setting_names_a_descriptor_detector_once_and_is_valid() {
        for preset in PRESETS {
            for (i, (d, s)) in preset.settings.iter().enumerate() {
                let info = REGISTRY.iter().find(|r| r.name == *d);
                assert!(
                    info.is_some_and(|r| r.default_words.is_some()),
                    "{}: {d}",
                    preset.name
                );
                assert!(
                    preset.settings[..i].iter().all(|(e, _)| e != d),
                    "{}: {d} twice",
                    preset.name
                );
                assert!(s.words >= 1);
            }
        }
    }

    #[test]
    fn apply_keeps_the_detector_parameters_and_sets_the_rest() {
        let mut p = MapParams::for_detector("orb:nfeatures=300").unwrap();
        find("small").unwrap().apply(&mut p).unwrap();
        assert_eq!(p.words, 16);
        assert_eq!(
            p.detector,
            registry::canonical("orb:nfeatures=300").unwrap()
        );
        let e = find("nope").unwrap_err().to_string();
        assert!(e.contains("study") && e.contains("small"), "{e}");
    }

    #[test]
    fn a_whitening_setting_becomes_the_compact_spec() {
        let whitening = Preset {
            name: "test",
            summary: "",
            settings: &[(
                "sift",
                Setting {
                    words: 8,
                    intra_normalize: true,
                    whiten_dims: Some(32),
                },
            )],
        };
        let mut p = MapParams::for_detector("sift").unwrap();
        whitening.apply(&mut p).unwrap();
        assert_eq!((p.words, p.intra_normalize), (8, true));
        assert_eq!(
            p.compact,
            CompactParams::parse("whiten:dims=32").unwrap(),
            "{}",
            p.compact.spec()
        );
        let mut orb = MapParams::for_detector("orb").unwrap();
        whitening.apply(&mut orb).unwrap();
        assert_eq!(orb, MapParams::for_detector("orb").unwrap());
    }
}
