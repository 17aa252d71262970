//! Evaluation of the localiser on a query sequence with ground truth:
//! single-image, + verification and + sequence compared on the same map.

use super::{Localiser, LocaliserParams};
use crate::dataset::GroundTruth;
use crate::error::{Error, Result};
use crate::map::Map;
use crate::source::ImageSource;

/// The localiser's accuracy on one query sequence.
#[derive(Clone, Debug, PartialEq)]
pub struct LocaliseScore {
    /// Queries localised (those with descriptors).
    pub queries: usize,
    /// Fraction of queries whose place is correct (recall@1 of the fix).
    pub recall_at_1: f64,
    /// Queries marked confident.
    pub confident: usize,
    /// Fraction of the confident fixes that are correct (1 when none).
    pub confident_precision: f64,
    /// Area under the precision-recall curve of the fixes ranked by
    /// confidence (ties: stream order), average precision (each correct
    /// fix's precision, over the queries).
    pub auc_pr: f64,
    /// Median total time per frame, ms.
    pub median_ms: f64,
}

/// Localises every image of `queries` in order with a fresh localiser over
/// `map` and scores the fixes against `truth` (`truth.matches[q]`: the
/// correct references of query `q`). Fails if `truth` does not cover every
/// query, or an image cannot be loaded or localised.
pub fn evaluate(
    map: Map,
    params: LocaliserParams,
    queries: &dyn ImageSource,
    truth: &GroundTruth,
) -> Result<LocaliseScore> {
    if truth.matches.len() != queries.len() {
        return Err(Error::invalid(format!(
            "ground truth for {} queries, {} query images",
            truth.matches.len(),
            queries.len()
        )));
    }
    let mut localiser = Localiser::new(map, params)?;
    let mut scored = Vec::with_capacity(queries.len());
    let mut times = Vec::with_capacity(queries.len());
    for q in 0..queries.len() {
        let fix = localiser.push(&queries.load(q)?)?;
        times.push(fix.timing.total_ms());
        let Some(place) = fix.place else { continue };
        let correct = truth.matches[q].binary_search(&place).is_ok();
        scored.push((fix.confidence, fix.confident, correct));
    }
    let n = scored.len();
    let correct = scored.iter().filter(|s| s.2).count();
    let confident = scored.iter().filter(|s| s.1).count();
    let confident_correct = scored.iter().filter(|s| s.1 && s.2).count();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| scored[b].0.total_cmp(&scored[a].0));
    let (mut hits, mut ap) = (0usize, 0.0);
    for (rank, &i) in order.iter().enumerate() {
        if scored[i].2 {
            hits += 1;
            ap += hits as f64 / (rank + 1) as f64;
        }
    }
    times.sort_by(f64::total_cmp);
    Ok(LocaliseScore {
        queries: n,
        recall_at_1: correct as f64 / n.max(1) as f64,
        confident,
        confident_precision: if confident == 0 {
            1.0
        } else {
            confident_correct as f64 / confident as f64
        },
        auc_pr: ap / n.max(1) as f64,
        median_ms: times.get(times.len() / 2).copied().unwrap_or(f64::NAN),
    })
}
