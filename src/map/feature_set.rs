//! Feature files: the keypoints and descriptors of many images, extracted
//! once (on many machines, one share each) and built into a dictionary or a
//! map later.
//!
//! # The job-array pattern
//! 1. Each of N workers extracts a deterministic share of one folder or bag
//!    ([`Shard`]: worker `I` takes images `⌊I·n/N⌋ … ⌊(I+1)·n/N⌋ − 1` of the
//!    `n` in file-name or frame order) into its own file
//!    (`vpr features --images DIR --shard I/N --out part-I.vprfeat`).
//! 2. One process merges the files ([`FeatureSet::load_all`], in any order:
//!    the shards are put back in order and must all be there) and builds
//!    from them ([`train_vocabulary_from_features`](super::train_vocabulary_from_features),
//!    [`Map::build_from_features`](super::Map::build_from_features)).
//!
//! The features are those [`Map::build`](super::Map::build) would extract,
//! bit for bit, so a map built from the shards is byte-identical to the
//! map built from the images (tested in `tests/shards.rs`).
//!
//! # Layout
//! The container of map files (`file` submodule: magic [`FEATURES_MAGIC`],
//! version [`FEATURES_VERSION`], length, payload, CRC-32), its payload:
//! 1. the header as JSON: `detector` (the canonical spec), `shard`
//!    (`"I/N"`), `source_images` (`n`, the images of the whole folder or
//!    bag), `images` (those in this file), `skipped` (names of the share's
//!    images left out as unreadable);
//! 2. per image, in source order: its name; the keypoint count and the
//!    keypoints, 28 bytes each (`x`, `y`, `size`, `angle`, `response` as
//!    `f32`, `octave`, `class_id` as `i32`); the descriptor kind (`u64` 0
//!    binary, 1 float), width and row count, and the rows (bytes, or `f32`).
//!
//! A damaged or inconsistent file is an [`Error::Format`](crate::Error::Format)
//! naming it; counts are checked against the payload before anything is
//! allocated from them.

#[cfg(doc)]
use super::file::FEATURES_VERSION;
use super::file::{self, Reader, Writer, FEATURES_MAGIC};
use crate::error::{Error, Result};
use crate::features::{registry, Descriptors, Detector, Features, KeyPoint};
use crate::source::{ImageSource, Shard};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::path::{Path, PathBuf};

/// Bytes of one stored keypoint.
const KEYPOINT_BYTES: usize = 28;
/// Widest descriptor row accepted from a file (SIFT's is 128 values).
const MAX_DESCRIPTOR_COLS: usize = 1 << 16;

/// The features of a set of images, with the detector that extracted them
/// and where the images came from (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct FeatureSet {
    detector: String,
    shard: Shard,
    source_images: usize,
    names: Vec<String>,
    features: Vec<Features>,
    skipped: Vec<String>,
}

/// The JSON header of a feature file.
#[derive(Serialize, Deserialize)]
struct Header {
    detector: String,
    shard: String,
    source_images: usize,
    images: usize,
    #[serde(default)]
    skipped: Vec<String>,
}

impl FeatureSet {
    /// Extracts the features of every image of `images` with `detector`, in
    /// parallel (one image per task), in image order: the extraction of
    /// [`Map::build`](super::Map::build). The set is the whole source
    /// (shard `0/1`); see [`FeatureSet::of_shard`].
    pub fn extract(detector: &dyn Detector, images: &dyn ImageSource) -> Result<FeatureSet> {
        let features = super::extract_all(detector, images, "features")?;
        Ok(FeatureSet {
            detector: detector.spec(),
            shard: Shard::WHOLE,
            source_images: images.len(),
            names: (0..images.len()).map(|i| images.name(i)).collect(),
            features,
            skipped: Vec::new(),
        })
    }

    /// Records that this set is `shard` of a source of `source_images`
    /// images, of which the share's images named in `skipped` were left out
    /// as unreadable. Fails unless the set holds the rest of that share.
    pub fn of_shard(
        self,
        shard: Shard,
        source_images: usize,
        skipped: Vec<String>,
    ) -> Result<FeatureSet> {
        let share = shard.range(source_images).len();
        if self.len() + skipped.len() != share {
            return Err(Error::invalid(format!(
                "shard {shard} of {source_images} images holds {share}; the set has {} \
                 and {} were skipped",
                self.len(),
                skipped.len()
            )));
        }
        Ok(FeatureSet {
            shard,
            source_images,
            skipped,
            ..self
        })
    }

    /// The canonical spec of the detector that extracted the features.
    pub fn detector(&self) -> &str {
        &self.detector
    }

    /// Which share of its source the set is (`0/1`: the whole).
    pub fn shard(&self) -> Shard {
        self.shard
    }

    /// Images in the whole source the set was cut from.
    pub fn source_images(&self) -> usize {
        self.source_images
    }

    /// Number of images.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// `true` when the set holds no image.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// Image names, in source order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The features of image `i`.
    ///
    /// # Panics
    /// If `i ≥ self.len()`.
    pub fn features(&self, i: usize) -> &Features {
        &self.features[i]
    }

    /// Names of the images left out as unreadable (`--skip-bad`).
    pub fn skipped(&self) -> &[String] {
        &self.skipped
    }

    /// Writes the set to `path` atomically.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        let header = Header {
            detector: self.detector.clone(),
            shard: self.shard.to_string(),
            source_images: self.source_images,
            images: self.len(),
            skipped: self.skipped.clone(),
        };
        let mut w = Writer::default();
        w.str(&serde_json::to_string(&header).map_err(|e| Error::caused("feature header", e))?);
        for (name, f) in self.names.iter().zip(&self.features) {
            w.str(name);
            w.usize(f.keypoints.len());
            for k in &f.keypoints {
                for v in [k.x, k.y, k.size, k.angle, k.response] {
                    w.raw(&v.to_bits().to_le_bytes());
                }
                w.raw(&k.octave.to_le_bytes());
                w.raw(&k.class_id.to_le_bytes());
            }
            match &f.descriptors {
                Descriptors::Binary { cols, data } => {
                    w.u64(0);
                    w.usize(*cols);
                    w.usize(f.descriptors.rows());
                    w.raw(data);
                }
                Descriptors::Float { cols, data } => {
                    w.u64(1);
                    w.usize(*cols);
                    w.usize(f.descriptors.rows());
                    for v in data {
                        w.raw(&v.to_bits().to_le_bytes());
                    }
                }
            }
        }
        file::write(path.as_ref(), FEATURES_MAGIC, &w.bytes)
    }

    /// Loads a set written by [`FeatureSet::save`]. A truncated, corrupt,
    /// wrong-version or inconsistent file is an
    /// [`Error::Format`](crate::Error::Format) naming it.
    pub fn load(path: impl AsRef<Path>) -> Result<FeatureSet> {
        let mut r = file::read(path.as_ref(), FEATURES_MAGIC)?;
        let json = r.str("header")?;
        let header: Header =
            serde_json::from_str(&json).map_err(|e| r.caused("bad feature header", e))?;
        let canonical = registry::canonical(&header.detector)
            .map_err(|e| r.caused("bad detector in the header", e))?;
        if canonical != header.detector {
            return Err(r.error(format!(
                "detector `{}` is not in canonical form (`{canonical}`)",
                header.detector
            )));
        }
        let shard = Shard::parse(&header.shard).map_err(|e| r.caused("bad shard", e))?;
        let mut names = Vec::new();
        let mut features = Vec::new();
        for _ in 0..header.images {
            names.push(r.str("image name")?);
            features.push(read_features(&mut r)?);
        }
        r.finish()?;
        FeatureSet {
            detector: header.detector,
            shard: Shard::WHOLE,
            source_images: names.len(),
            names,
            features,
            skipped: Vec::new(),
        }
        .of_shard(shard, header.source_images, header.skipped)
        .map_err(|e| r.caused("inconsistent header", e))
    }

    /// Loads the files `paths` and merges them into one set: the shards of
    /// one source (`I/N`, every `I` of `0 … N − 1` once, given in any
    /// order), put back in shard order, or whole sets (`0/1`), concatenated
    /// in the order given. Fails, naming the files, if they were extracted
    /// by two detector configurations (both specs named), mix shards of
    /// different splits or sources, or a shard is missing or repeated.
    pub fn load_all(paths: &[PathBuf]) -> Result<FeatureSet> {
        let sets = paths
            .iter()
            .map(|p| FeatureSet::load(p).map(|s| (p.as_path(), s)))
            .collect::<Result<Vec<_>>>()?;
        merge(sets)
    }
}

/// See [`FeatureSet::load_all`].
fn merge(mut sets: Vec<(&Path, FeatureSet)>) -> Result<FeatureSet> {
    let Some((first_path, first)) = sets.first() else {
        return Err(Error::invalid("no feature file given"));
    };
    let name = |p: &Path| p.display().to_string();
    for (p, s) in &sets[1..] {
        if s.detector != first.detector {
            return Err(Error::invalid(format!(
                "feature files of two detector configurations: {} has `{}`, {} has `{}`",
                name(first_path),
                first.detector,
                name(p),
                s.detector
            )));
        }
    }
    let count = first.shard.count;
    if count > 1 || sets.iter().any(|(_, s)| s.shard.count != count) {
        for (p, s) in &sets {
            if s.shard.count != count || s.source_images != first.source_images {
                return Err(Error::invalid(format!(
                    "{} is shard {} of {} images, {} is shard {} of {}: not one split of \
                     one source",
                    name(first_path),
                    first.shard,
                    first.source_images,
                    name(p),
                    s.shard,
                    s.source_images
                )));
            }
        }
        sets.sort_by_key(|(_, s)| s.shard.index);
        for pair in sets.windows(2) {
            if pair[0].1.shard.index == pair[1].1.shard.index {
                return Err(Error::invalid(format!(
                    "shard {} given twice: {} and {}",
                    pair[0].1.shard,
                    name(pair[0].0),
                    name(pair[1].0)
                )));
            }
        }
        if let Some(missing) =
            (0..count).find(|&i| sets.get(i).is_none_or(|(_, s)| s.shard.index != i))
        {
            return Err(Error::invalid(format!(
                "shard {missing}/{count} is missing ({} of {count} feature files given)",
                sets.len()
            )));
        }
    }
    let mut sets = sets.into_iter().map(|(_, s)| s);
    let mut all = sets.next().expect("one set at least");
    for s in sets {
        all.names.extend(s.names);
        all.features.extend(s.features);
        all.skipped.extend(s.skipped);
        all.source_images += if count > 1 { 0 } else { s.source_images };
    }
    all.shard = Shard::WHOLE;
    Ok(all)
}

/// One image's keypoints and descriptors (see the layout).
fn read_features(r: &mut Reader) -> Result<Features> {
    let n = r.count(KEYPOINT_BYTES, "keypoints")?;
    let bytes = r.raw(n * KEYPOINT_BYTES, "keypoints")?;
    let keypoints = bytes
        .chunks_exact(KEYPOINT_BYTES)
        .map(|c| {
            let word = |i: usize| <[u8; 4]>::try_from(&c[4 * i..4 * i + 4]).expect("4 bytes");
            let f = |i| f32::from_bits(u32::from_le_bytes(word(i)));
            KeyPoint {
                x: f(0),
                y: f(1),
                size: f(2),
                angle: f(3),
                response: f(4),
                octave: i32::from_le_bytes(word(5)),
                class_id: i32::from_le_bytes(word(6)),
            }
        })
        .collect();
    let kind = r.u64("descriptor kind")?;
    let cols = r.usize("descriptor width")?;
    if !(1..=MAX_DESCRIPTOR_COLS).contains(&cols) {
        return Err(r.error(format!(
            "descriptor width {cols} (1 to {MAX_DESCRIPTOR_COLS})"
        )));
    }
    let descriptors = match kind {
        0 => {
            let rows = r.count(cols, "descriptors")?;
            Descriptors::Binary {
                cols,
                data: r.raw(rows * cols, "descriptors")?,
            }
        }
        1 => {
            let rows = r.count(4 * cols, "descriptors")?;
            let data: Vec<f32> = r
                .raw(4 * rows * cols, "descriptors")?
                .chunks_exact(4)
                .map(|c| f32::from_bits(u32::from_le_bytes(c.try_into().expect("4 bytes"))))
                .collect();
            if data.iter().any(|v| !v.is_finite()) {
                return Err(r.error("a float descriptor holds a value that is not finite"));
            }
            Descriptors::Float { cols, data }
        }
        k => return Err(r.error(format!("descriptor kind {k} (0 binary, 1 float)"))),
    };
    Ok(Features {
        keypoints,
        descriptors,
    })
}

impl super::FeatureSource for FeatureSet {
    fn len(&self) -> usize {
        self.names.len()
    }

    fn name(&self, i: usize) -> String {
        self.names[i].clone()
    }

    fn features(&self, i: usize) -> Result<Cow<'_, Features>> {
        Ok(Cow::Borrowed(&self.features[i]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(detector: &str, shard: Shard, source: usize) -> FeatureSet {
        let share = shard.range(source);
        let features = share
            .clone()
            .map(|i| Features {
                keypoints: vec![KeyPoint {
                    x: i as f32,
                    y: 2.5,
                    size: 31.0,
                    angle: -1.0,
                    response: 1e-3,
                    octave: -65536,
                    class_id: -1,
                }],
                descriptors: if i % 2 == 0 {
                    Descriptors::Binary {
                        cols: 2,
                        data: vec![i as u8, 255],
                    }
                } else {
                    Descriptors::Float {
                        cols: 1,
                        data: Vec::new(),
                    }
                },
            })
            .collect();
        FeatureSet {
            detector: detector.into(),
            shard: Shard::WHOLE,
            source_images: share.len(),
            names: share.map(|i| format!("{i:03}.png")).collect(),
            features,
            skipped: Vec::new(),
        }
        .of_shard(shard, source, Vec::new())
        .unwrap()
    }

    fn orb() -> String {
        registry::canonical("orb").unwrap()
    }

    #[test]
    fn round_trip_and_shards_merge_in_any_order() {
        let dir = tempfile::tempdir().unwrap();
        let whole = set(&orb(), Shard::WHOLE, 7);
        let p = dir.path().join("all.vprfeat");
        whole.save(&p).unwrap();
        assert_eq!(FeatureSet::load(&p).unwrap(), whole);
        let paths: Vec<PathBuf> = [2, 0, 1]
            .iter()
            .map(|&i| {
                let p = dir.path().join(format!("{i}.vprfeat"));
                set(&orb(), Shard { index: i, count: 3 }, 7)
                    .save(&p)
                    .unwrap();
                p
            })
            .collect();
        assert_eq!(FeatureSet::load_all(&paths).unwrap(), whole);
        let e = FeatureSet::load_all(&paths[..2]).unwrap_err().to_string();
        assert!(e.contains("shard 1/3 is missing"), "{e}");
        let twice = [paths[0].clone(), paths[1].clone(), paths[0].clone()];
        let e = FeatureSet::load_all(&twice).unwrap_err().to_string();
        assert!(e.contains("shard 2/3 given twice"), "{e}");
        let e = FeatureSet::load_all(&[paths[0].clone(), p.clone()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("not one split of one source"), "{e}");
    }

    #[test]
    fn two_detector_configurations_are_refused_naming_both() {
        let dir = tempfile::tempdir().unwrap();
        let other = registry::canonical("orb:nfeatures=100").unwrap();
        let a = dir.path().join("a.vprfeat");
        let b = dir.path().join("b.vprfeat");
        set(&orb(), Shard::WHOLE, 2).save(&a).unwrap();
        set(&other, Shard::WHOLE, 2).save(&b).unwrap();
        let e = FeatureSet::load_all(&[a, b]).unwrap_err().to_string();
        assert!(
            e.contains(&orb()) && e.contains(&other) && e.contains("two detector"),
            "{e}"
        );
    }

    #[test]
    fn every_truncation_and_hostile_count_is_a_format_error() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f.vprfeat");
        set(&orb(), Shard { index: 1, count: 2 }, 5)
            .save(&p)
            .unwrap();
        let bytes = std::fs::read(&p).unwrap();
        for len in (0..bytes.len()).step_by(7) {
            std::fs::write(&p, &bytes[..len]).unwrap();
            let e = FeatureSet::load(&p).unwrap_err().to_string();
            assert!(e.contains("f.vprfeat"), "{e}");
        }
        // A payload announcing more keypoints than it holds, rewrapped in a
        // valid container, is refused before allocating.
        let mut w = Writer::default();
        let header =
            r#"{"detector":"D","shard":"0/1","source_images":1,"images":1}"#.replace('D', &orb());
        w.str(&header);
        w.str("x.png");
        w.u64(u64::MAX);
        file::write(&p, FEATURES_MAGIC, &w.bytes).unwrap();
        let e = FeatureSet::load(&p).unwrap_err().to_string();
        assert!(e.contains("do not fit in the payload"), "{e}");
    }
}
