//! Evaluation: per-query records, precision-recall, recall@N, timing, reports.
//!
//! The pipeline runner ([`crate::pipeline`]) trains the dictionary, builds the
//! map and localises every query image, producing one [`QueryRecord`] per
//! query; [`metrics`]
//! turns the records of a query sequence into AUC-PR, Recall@N and time per
//! query (VPR-Bench's convention, stated there exactly); [`report`] writes
//! them as JSON, CSV and an SVG figure ([`chart`]).

#[doc(hidden)]
pub mod chart;
#[doc(hidden)]
pub mod draw;
#[doc(hidden)]
pub mod metrics;
#[doc(hidden)]
pub mod report;

pub use metrics::{evaluate, Metrics};
pub use report::Report;

/// The outcome of localising one query image against a map.
#[derive(Clone, Debug, PartialEq)]
pub struct QueryRecord {
    /// Query image name.
    pub query: String,
    /// Best matches first: (reference index, Euclidean VLAD distance); at most 10.
    pub ranked: Vec<(usize, f32)>,
    /// Reference indices that are correct for this query (ground truth).
    pub truth: Vec<usize>,
    /// `true` when the query had no descriptor (all-zero VLAD).
    pub empty: bool,
    /// Number of keypoints extracted from the query.
    pub keypoints: usize,
    /// Feature extraction time, ms.
    pub extract_ms: f64,
    /// VLAD encoding time, ms.
    pub vlad_ms: f64,
    /// Search time (ball tree, flat or block-sparse scan), ms.
    pub search_ms: f64,
    /// How sure the answer is, higher = surer, when it is not the VLAD
    /// distance: the localiser's steps ([`crate::pipeline::Step`]) score a
    /// fix by its sequence score or its verification. `None` (single-image
    /// VLAD + search, the study): the score is `−distance` of the best.
    pub score: Option<f64>,
}

impl QueryRecord {
    /// The record of the query image `query` whose answer was `loc`, with
    /// its ground truth `truth`.
    pub fn new(query: String, truth: Vec<usize>, loc: &crate::map::Localisation) -> QueryRecord {
        QueryRecord {
            query,
            ranked: loc.ranked.iter().map(|r| (r.index, r.distance)).collect(),
            truth,
            empty: loc.empty,
            keypoints: loc.keypoints,
            extract_ms: loc.timing.extract_ms,
            vlad_ms: loc.timing.vlad_ms,
            search_ms: loc.timing.search_ms,
            score: None,
        }
    }
}
