//! Datasets: image sources, datasets.toml, ground truth and the synthetic generator.
//!
//! A [`Dataset`] is what an evaluation needs: a training set for the visual
//! dictionary, a reference sequence (the map) and one or more query
//! sequences, each with its ground truth (for each query image, the
//! reference images that show the same place). Datasets come from three
//! places:
//!
//! 1. **The embedded default** ([`synthetic`]): a flight along a planar scene
//!    textured with real photographs, rendered at 0°, 15°, 30° and 45° of
//!    yaw; it needs no files, so `vpr eval` works on a fresh machine.
//! 2. **An entry of datasets.toml** ([`config`]), e.g. the V4RL
//!    wide-baseline sequences under a user-supplied data root.
//! 3. **An ad-hoc folder pair** ([`config::adhoc`]): `--reference DIR --query DIR
//!    --ground-truth CSV [--training DIR]`; without `--training` the
//!    dictionary is trained on the reference folder.
//!
//! # datasets.toml
//! One `[[dataset]]` table per dataset; unknown keys are errors.
//!
//! | key | type | meaning |
//! |---|---|---|
//! | `name` | string | unique; what `--dataset` takes |
//! | `citation` | string | how to cite the data |
//! | `licence` | string, optional | licence or terms of use |
//! | `url` | string, optional | where to obtain the data |
//! | `kind` | `"folder"` or `"synthetic"` | image folders, or generated |
//! | `reference` | string, optional | the sequence the map is built from; an entry without one is a training set only |
//! | `queries` | array of strings, optional | query sequences; default every sequence but the reference |
//! | `training` | `{ path = "DIR" }` or `{ dataset = "NAME" }`, optional | dictionary training images: a folder, or another entry's training folder; default the reference folder |
//! | `ground_truth` | `{ csv = "FILE" }` or `{ tolerance = n }`, optional | default ground truth of the queries |
//! | `[[dataset.sequence]]` | table | `name`; `path` (an image folder) or `bag` and `topic` (an image topic of a ROS bag, read by [`crate::bag`]; optional `every`, keep every n-th frame); optional `angle_deg` (degrees), optional `ground_truth` (overrides the entry's) |
//! | `[dataset.synthetic]` | table | generation parameters of a synthetic entry ([`synthetic::SyntheticParams`]) |
//!
//! Ground truth CSV (see [`ground_truth`]): lines `query,refs`, the refs
//! separated by `;`, images named by file name or by index in file-name
//! order; an optional header `query,refs`; an empty refs field, or a query
//! not listed, means the query has no true match in the map. The tolerance
//! rule `{ tolerance = n }` matches query `q` with references `|q − r| ≤ n`.
//!
//! Relative paths are resolved against the data root ([`OpenOptions::data_root`]).
//! The `vpr` command takes it from `--data-root DIR`, else the environment
//! variable `VPR_DATA_ROOT` ([`config::DATA_ROOT_ENV`]); else, for a
//! catalogue of the user's own given as `--datasets FILE`, the folder
//! holding FILE.
//! A missing root, folder, image or CSV file is an error naming the
//! dataset, the sequence and the path; a malformed datasets.toml or CSV is an
//! [`crate::Error::Format`] naming the file and line.

#[doc(hidden)]
pub mod config;
#[doc(hidden)]
pub mod ground_truth;
pub mod synthetic;

pub use crate::source::{FolderSource, ImageSource, MemorySource, Skipped, Subset};
#[doc(hidden)]
pub use config::DEFAULT_DATASET;
pub use config::{adhoc, DatasetsFile, OpenOptions};

/// For each query image (by index), the indices of the reference images that
/// show the same place. An empty list means the query has no true match in
/// the map (it still counts for precision, not for recall).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct GroundTruth {
    /// `matches[q]` = sorted reference indices that are correct for query `q`.
    pub matches: Vec<Vec<usize>>,
}

impl GroundTruth {
    /// The ground truth of a subset of the queries and references: query
    /// `j` of the result is query `queries[j]` of `self`, and its matches
    /// are the positions in `references` (ascending inner indices, as
    /// [`Subset::kept`]) of its matches that are kept. A reference left out
    /// is dropped from every list; the others keep their images, never
    /// their neighbours'.
    pub fn restrict(&self, queries: &[usize], references: &[usize]) -> GroundTruth {
        let matches = queries
            .iter()
            .map(|&q| {
                self.matches
                    .get(q)
                    .into_iter()
                    .flatten()
                    .filter_map(|r| references.binary_search(r).ok())
                    .collect()
            })
            .collect();
        GroundTruth { matches }
    }
}

/// One query sequence of a dataset (for example the 30° pass of L'Agout).
pub struct QuerySequence {
    /// Sequence name, e.g. `"15deg"`.
    pub name: String,
    /// Camera angle in degrees, when the dataset records one.
    pub angle_deg: Option<f64>,
    /// The query images.
    pub images: Box<dyn ImageSource + Send>,
    /// Ground truth against the dataset's reference sequence.
    pub ground_truth: GroundTruth,
}

/// A dataset ready to evaluate: everything resolved and checked.
pub struct Dataset {
    /// Dataset name (the datasets.toml entry, or `adhoc`).
    pub name: String,
    /// Images the visual dictionary is trained on.
    pub training: Box<dyn ImageSource + Send>,
    /// The reference sequence, from which the map is built.
    pub reference: Box<dyn ImageSource + Send>,
    /// The query sequences.
    pub queries: Vec<QuerySequence>,
}

impl std::fmt::Debug for QuerySequence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("QuerySequence")
            .field("name", &self.name)
            .field("angle_deg", &self.angle_deg)
            .field("images", &self.images.len())
            .field("ground_truth", &self.ground_truth)
            .finish()
    }
}

impl Dataset {
    /// The dataset without its unreadable images (`--skip-bad`): each of
    /// its sources is decoded once and replaced by the [`Subset`] that
    /// loads, and the ground truth is restricted to match
    /// ([`GroundTruth::restrict`]). Returns what was left out, each with
    /// the name of its sequence (`training`, `reference` or the query
    /// sequence's).
    pub fn skip_unreadable(self) -> crate::Result<(Dataset, Vec<(String, Skipped)>)> {
        let mut skipped = Vec::new();
        let mut subset = |source: Box<dyn ImageSource + Send>, what: &str| {
            let (subset, bad) = Subset::readable(source, &format!("{}: {what}", self.name))?;
            skipped.extend(bad.into_iter().map(|b| (what.to_string(), b)));
            crate::Result::Ok(subset)
        };
        let training = subset(self.training, "training")?;
        let reference = subset(self.reference, "reference")?;
        let mut queries = Vec::new();
        for seq in self.queries {
            let images = subset(seq.images, &seq.name)?;
            let ground_truth = seq.ground_truth.restrict(images.kept(), reference.kept());
            queries.push(QuerySequence {
                images: Box::new(images),
                ground_truth,
                ..seq
            });
        }
        let dataset = Dataset {
            name: self.name,
            training: Box::new(training),
            reference: Box::new(reference),
            queries,
        };
        Ok((dataset, skipped))
    }
}

impl std::fmt::Debug for Dataset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Dataset")
            .field("name", &self.name)
            .field("training", &self.training.len())
            .field("reference", &self.reference.len())
            .field("queries", &self.queries)
            .finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::GrayImage;

    fn memory(names: &[&str]) -> MemorySource {
        MemorySource {
            images: names
                .iter()
                .map(|n| (n.to_string(), GrayImage::filled(8, 8, 7)))
                .collect(),
        }
    }

    /// A source whose images named `bad*` fail to load.
    struct Flaky(MemorySource);

    impl ImageSource for Flaky {
        fn len(&self) -> usize {
            self.0.len()
        }
        fn name(&self, i: usize) -> String {
            self.0.name(i)
        }
        fn load(&self, i: usize) -> crate::Result<GrayImage> {
            match self.name(i) {
                n if n.starts_with("bad") => Err(crate::Error::invalid(format!("{n}: damaged"))),
                _ => self.0.load(i),
            }
        }
    }

    #[test]
    fn a_skipped_reference_cannot_shift_the_ground_truth_of_the_others() {
        let refs = ["r0", "bad1", "r2", "r3"];
        let dataset = Dataset {
            name: "t".into(),
            training: Box::new(memory(&refs)),
            reference: Box::new(Flaky(memory(&refs))),
            queries: vec![QuerySequence {
                name: "q".into(),
                angle_deg: None,
                images: Box::new(Flaky(memory(&["q0", "bad-q1", "q2", "q3"]))),
                // q0 sees r0 and the damaged r1; q2 sees r2; q3 sees r3.
                ground_truth: GroundTruth {
                    matches: vec![vec![0, 1], vec![1], vec![2], vec![3]],
                },
            }],
        };
        let (d, skipped) = dataset.skip_unreadable().unwrap();
        let skipped: Vec<(&str, &str)> = skipped
            .iter()
            .map(|(seq, s)| (seq.as_str(), s.name.as_str()))
            .collect();
        assert_eq!(skipped, [("reference", "bad1"), ("q", "bad-q1")]);
        let refs: Vec<String> = (0..d.reference.len())
            .map(|i| d.reference.name(i))
            .collect();
        assert_eq!(refs, ["r0", "r2", "r3"]);
        let seq = &d.queries[0];
        let named: Vec<(String, Vec<&str>)> = (0..seq.images.len())
            .map(|q| {
                let m = &seq.ground_truth.matches[q];
                (
                    seq.images.name(q),
                    m.iter().map(|&r| refs[r].as_str()).collect(),
                )
            })
            .collect();
        assert_eq!(
            named,
            [
                ("q0".to_string(), vec!["r0"]),
                ("q2".to_string(), vec!["r2"]),
                ("q3".to_string(), vec!["r3"])
            ]
        );
    }
}
