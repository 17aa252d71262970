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
//! Relative paths are resolved against the data root: `--data-root DIR`,
//! else the environment variable `VPR_DATA_ROOT` ([`config::DATA_ROOT_ENV`]).
//! A missing root, folder, image or CSV file is an error naming the
//! dataset, the sequence and the path; a malformed datasets.toml or CSV is an
//! [`crate::Error::Format`] naming the file and line.

#[doc(hidden)]
pub mod config;
#[doc(hidden)]
pub mod ground_truth;
pub mod synthetic;

pub use crate::source::{FolderSource, ImageSource, MemorySource};
pub use config::{adhoc, DatasetsFile, OpenOptions, DEFAULT_DATASET};

/// For each query image (by index), the indices of the reference images that
/// show the same place. An empty list means the query has no true match in
/// the map (it still counts for precision, not for recall).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct GroundTruth {
    /// `matches[q]` = sorted reference indices that are correct for query `q`.
    pub matches: Vec<Vec<usize>>,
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
