//! Accuracy and cost of one query sequence: precision-recall, AUC-PR,
//! Recall@N and time per query, following the VPR-Bench convention
//! (Zaffar et al., "VPR-Bench: An open-source visual place recognition
//! evaluation framework with quantifiable viewpoint and appearance change",
//! IJCV 2021).
//!
//! # Precision-recall
//! 1. Each query contributes exactly one prediction: its best match (the
//!    first of its ranked references), with score `s = −distance` (or the
//!    record's own [`score`](QueryRecord::score), for the localiser's steps).
//! 2. The prediction is **correct** if the retrieved reference is in the
//!    query's ground truth. A query without ground truth can only give a
//!    false positive.
//! 3. A query whose VLAD is empty (no descriptors, [`QueryRecord::empty`]) or
//!    that retrieved nothing makes **no prediction**: it never counts as a
//!    positive, and it still counts in the recall denominator if it has a
//!    true match (a drone that sees nothing has not recognised the place).
//! 4. The threshold `τ` sweeps every distinct score, from the highest down.
//!    At each `τ` the predictions with `s ≥ τ` are accepted (ties enter
//!    together, so the curve does not depend on the order of equal scores):
//!    `precision = TP / (TP + FP)`, `recall = TP / P`, where `P` is the
//!    number of queries with at least one true match in the map.
//! 5. The curve starts at `(recall 0, precision 1)`, as scikit-learn's
//!    `precision_recall_curve` (which VPR-Bench uses) ends, and has one point
//!    per distinct score after it.
//! 6. `AUC-PR = Σᵢ (rᵢ − rᵢ₋₁)·(pᵢ + pᵢ₋₁)/2` over consecutive points (the
//!    trapezoid rule, as scikit-learn's `auc(recall, precision)`). It is
//!    undefined (`None`) when `P = 0`.
//!
//! Where this deliberately differs from VPR-Bench's code
//! (`performance_comparison.py`): VPR-Bench passes the per-query
//! correctness itself to `precision_recall_curve` as the labels, so its
//! recall is normalised by the number of *correct best matches* and every
//! curve ends at recall 1. Here recall is normalised by the number of
//! queries that have a true match in the map, so a method that retrieves
//! the wrong place for half the queries cannot reach recall above ½ — the
//! curve ends at (Recall@1, precision of all predictions).
//!
//! # Recall@N
//! The fraction of the `P` queries with a true match whose first `N` ranked
//! references contain one (an empty query never does). Undefined when `P = 0`.
//!
//! # Time per query
//! Median and mean, over all queries of the sequence, of the extraction,
//! VLAD and search times and of their per-query sum. The median of an even
//! count is the mean of the two middle values.

use super::QueryRecord;
use serde::Serialize;

/// The N of the Recall@N figures reported.
pub const RECALL_AT: [usize; 3] = [1, 5, 10];

/// One point of a precision-recall curve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PrPoint {
    /// Recall, [0, 1].
    pub recall: f64,
    /// Precision, [0, 1].
    pub precision: f64,
    /// The score threshold τ (−distance) of this point; `None` for the start point.
    pub threshold: Option<f64>,
}

/// Median and mean of one timing, ms.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Stat {
    /// Median, ms.
    pub median: f64,
    /// Mean, ms.
    pub mean: f64,
}

/// Time per query, ms.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Timing {
    /// Feature extraction.
    pub extract: Stat,
    /// VLAD encoding.
    pub vlad: Stat,
    /// k-NN search (ball tree, flat or block-sparse scan).
    pub search: Stat,
    /// Extraction + VLAD + search, per query.
    pub query: Stat,
}

/// Accuracy and cost of one query sequence.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// Number of queries.
    pub queries: usize,
    /// Queries with at least one true match in the map (`P`).
    pub with_truth: usize,
    /// Queries with an empty VLAD (no prediction).
    pub empty: usize,
    /// Area under the precision-recall curve; `None` when `P = 0`.
    pub auc_pr: Option<f64>,
    /// `(N, Recall@N)` for each N of [`RECALL_AT`]; `None` when `P = 0`.
    pub recall_at: Vec<(usize, Option<f64>)>,
    /// The precision-recall curve, starting at (0, 1).
    pub pr_curve: Vec<PrPoint>,
    /// Time per query.
    pub timing: Timing,
}

impl Metrics {
    /// Recall@`n`, if it was computed and is defined.
    pub fn recall(&self, n: usize) -> Option<f64> {
        self.recall_at
            .iter()
            .find(|(k, _)| *k == n)
            .and_then(|(_, r)| *r)
    }
}

/// The prediction of one query: (score, correct), or `None` when it makes none.
fn prediction(record: &QueryRecord) -> Option<(f64, bool)> {
    if record.empty {
        return None;
    }
    let &(best, distance) = record.ranked.first()?;
    let score = record.score.unwrap_or(-f64::from(distance));
    Some((score, record.truth.contains(&best)))
}

/// The precision-recall curve of `records` (see the module docs).
pub fn pr_curve(records: &[QueryRecord]) -> Vec<PrPoint> {
    let positives = records.iter().filter(|r| !r.truth.is_empty()).count();
    let mut predictions: Vec<(f64, bool)> = records.iter().filter_map(prediction).collect();
    predictions.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut curve = vec![PrPoint {
        recall: 0.0,
        precision: 1.0,
        threshold: None,
    }];
    if positives == 0 {
        return curve;
    }
    let (mut tp, mut accepted) = (0usize, 0usize);
    let mut i = 0;
    while i < predictions.len() {
        let threshold = predictions[i].0;
        while i < predictions.len() && predictions[i].0 == threshold {
            tp += usize::from(predictions[i].1);
            accepted += 1;
            i += 1;
        }
        curve.push(PrPoint {
            recall: tp as f64 / positives as f64,
            precision: tp as f64 / accepted as f64,
            threshold: Some(threshold),
        });
    }
    curve
}

/// Area under `curve` by the trapezoid rule.
pub fn auc(curve: &[PrPoint]) -> f64 {
    curve
        .windows(2)
        .map(|w| (w[1].recall - w[0].recall) * (w[1].precision + w[0].precision) / 2.0)
        .sum()
}

/// Recall@`n` of `records`; `None` when no query has a true match.
pub fn recall_at(records: &[QueryRecord], n: usize) -> Option<f64> {
    let with_truth: Vec<&QueryRecord> = records.iter().filter(|r| !r.truth.is_empty()).collect();
    if with_truth.is_empty() {
        return None;
    }
    let hits = with_truth
        .iter()
        .filter(|r| !r.empty && r.ranked.iter().take(n).any(|(i, _)| r.truth.contains(i)))
        .count();
    Some(hits as f64 / with_truth.len() as f64)
}

fn stat(mut values: Vec<f64>) -> Stat {
    if values.is_empty() {
        return Stat::default();
    }
    values.sort_by(f64::total_cmp);
    let n = values.len();
    let median = if n % 2 == 1 {
        values[n / 2]
    } else {
        (values[n / 2 - 1] + values[n / 2]) / 2.0
    };
    let mean = values.iter().sum::<f64>() / n as f64;
    Stat { median, mean }
}

/// Time per query of `records`.
pub fn timing(records: &[QueryRecord]) -> Timing {
    let column = |f: fn(&QueryRecord) -> f64| stat(records.iter().map(f).collect());
    Timing {
        extract: column(|r| r.extract_ms),
        vlad: column(|r| r.vlad_ms),
        search: column(|r| r.search_ms),
        query: column(|r| r.extract_ms + r.vlad_ms + r.search_ms),
    }
}

/// All metrics of one query sequence.
pub fn evaluate(records: &[QueryRecord]) -> Metrics {
    let with_truth = records.iter().filter(|r| !r.truth.is_empty()).count();
    let pr = pr_curve(records);
    Metrics {
        queries: records.len(),
        with_truth,
        empty: records.iter().filter(|r| r.empty).count(),
        auc_pr: (with_truth > 0).then(|| auc(&pr)),
        recall_at: RECALL_AT
            .iter()
            .map(|&n| (n, recall_at(records, n)))
            .collect(),
        pr_curve: pr,
        timing: timing(records),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn record(ranked: &[(usize, f32)], truth: &[usize]) -> QueryRecord {
        QueryRecord {
            query: "q".into(),
            ranked: ranked.to_vec(),
            truth: truth.to_vec(),
            empty: false,
            keypoints: 10,
            extract_ms: 1.0,
            vlad_ms: 0.5,
            search_ms: 0.25,
            score: None,
        }
    }

    fn points(curve: &[PrPoint]) -> Vec<(f64, f64)> {
        curve.iter().map(|p| (p.recall, p.precision)).collect()
    }

    #[test]
    fn hand_computed_curve_and_auc() {
        // Best matches by distance: 0.1 correct, 0.2 wrong, 0.3 correct, 0.4 wrong.
        let records = vec![
            record(&[(0, 0.1)], &[0]),
            record(&[(5, 0.2)], &[1]),
            record(&[(2, 0.3)], &[2, 3]),
            record(&[(9, 0.4)], &[4]),
        ];
        let curve = pr_curve(&records);
        assert_eq!(
            points(&curve),
            vec![
                (0.0, 1.0),
                (0.25, 1.0),
                (0.25, 0.5),
                (0.5, 2.0 / 3.0),
                (0.5, 0.5)
            ]
        );
        // 0.25·1 + 0 + 0.25·(0.5 + 2/3)/2 + 0 = 0.25 + 0.145833…
        let expected = 0.25 + 0.25 * (0.5 + 2.0 / 3.0) / 2.0;
        assert!((auc(&curve) - expected).abs() < 1e-12);
        let m = evaluate(&records);
        assert_eq!(m.auc_pr, Some(auc(&curve)));
        assert_eq!(m.recall(1), Some(0.5));
    }

    #[test]
    fn perfect_retrieval_has_unit_auc() {
        let records: Vec<_> = (0..5)
            .map(|i| record(&[(i, 0.1 * i as f32)], &[i]))
            .collect();
        assert!((evaluate(&records).auc_pr.unwrap() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn ties_enter_together() {
        // Two queries at the same distance, one right, one wrong: one point (0.5, 0.5),
        // whichever order they come in.
        let a = vec![record(&[(0, 0.5)], &[0]), record(&[(3, 0.5)], &[1])];
        let b = vec![a[1].clone(), a[0].clone()];
        for records in [a, b] {
            let curve = pr_curve(&records);
            assert_eq!(points(&curve), vec![(0.0, 1.0), (0.5, 0.5)]);
            assert!((auc(&curve) - 0.5 * 1.5 / 2.0).abs() < 1e-12);
        }
    }

    #[test]
    fn empty_queries_make_no_prediction_but_count_for_recall() {
        let mut empty = record(&[(1, 0.0)], &[1]);
        empty.empty = true;
        let records = vec![record(&[(0, 0.2)], &[0]), empty];
        let m = evaluate(&records);
        assert_eq!(points(&m.pr_curve), vec![(0.0, 1.0), (0.5, 1.0)]);
        assert_eq!(m.auc_pr, Some(0.5));
        assert_eq!(m.recall(1), Some(0.5));
        assert_eq!(m.recall(10), Some(0.5));
        assert_eq!(m.empty, 1);
    }

    #[test]
    fn queries_without_truth_are_false_positives_only() {
        let records = vec![record(&[(7, 0.1)], &[]), record(&[(0, 0.2)], &[0])];
        let m = evaluate(&records);
        assert_eq!(
            points(&m.pr_curve),
            vec![(0.0, 1.0), (0.0, 0.0), (1.0, 0.5)]
        );
        assert_eq!(m.with_truth, 1);
        assert_eq!(m.recall(1), Some(1.0));
        assert!((m.auc_pr.unwrap() - 0.25).abs() < 1e-12);
        let none = evaluate(&records[..1]);
        assert_eq!(none.auc_pr, None);
        assert_eq!(none.recall(5), None);
    }

    #[test]
    fn recall_at_n_looks_down_the_ranking() {
        let ranked: Vec<(usize, f32)> = (0..10).map(|i| (i, i as f32)).collect();
        let records = vec![
            record(&ranked, &[3]),
            record(&ranked, &[7]),
            record(&ranked, &[0]),
        ];
        assert_eq!(recall_at(&records, 1), Some(1.0 / 3.0));
        assert_eq!(recall_at(&records, 5), Some(2.0 / 3.0));
        assert_eq!(recall_at(&records, 10), Some(1.0));
    }

    #[test]
    fn timing_medians_and_means() {
        let mut records: Vec<_> = (0..4).map(|_| record(&[(0, 0.0)], &[0])).collect();
        for (i, r) in records.iter_mut().enumerate() {
            r.extract_ms = [4.0, 1.0, 3.0, 10.0][i];
        }
        let t = timing(&records);
        assert_eq!(
            t.extract,
            Stat {
                median: 3.5,
                mean: 4.5
            }
        );
        assert_eq!(
            t.vlad,
            Stat {
                median: 0.5,
                mean: 0.5
            }
        );
        assert_eq!(t.query.median, 3.5 + 0.75);
        assert_eq!(timing(&[]).query, Stat::default());
    }

    /// Naive twin of [`pr_curve`]: for every distinct score, count from scratch.
    fn naive_curve(records: &[QueryRecord]) -> Vec<(f64, f64)> {
        let p = records.iter().filter(|r| !r.truth.is_empty()).count() as f64;
        let preds: Vec<(f64, bool)> = records.iter().filter_map(prediction).collect();
        let mut scores: Vec<f64> = preds.iter().map(|x| x.0).collect();
        scores.sort_by(|a, b| b.total_cmp(a));
        scores.dedup();
        let mut out = vec![(0.0, 1.0)];
        for s in scores {
            let acc: Vec<_> = preds.iter().filter(|x| x.0 >= s).collect();
            let tp = acc.iter().filter(|x| x.1).count() as f64;
            out.push((tp / p, tp / acc.len() as f64));
        }
        out
    }

    proptest! {
        #[test]
        fn curve_equals_naive_sweep(
            raw in proptest::collection::vec((0u8..6, 0usize..4, 0usize..4, any::<bool>()), 1..40)
        ) {
            let records: Vec<QueryRecord> = raw
                .iter()
                .map(|&(d, best, t, has_truth)| {
                    let truth = if has_truth { vec![t] } else { vec![] };
                    record(&[(best, f32::from(d) / 4.0)], &truth)
                })
                .collect();
            if records.iter().any(|r| !r.truth.is_empty()) {
                prop_assert_eq!(points(&pr_curve(&records)), naive_curve(&records));
                let a = auc(&pr_curve(&records));
                prop_assert!((0.0..=1.0).contains(&a));
            }
        }
    }
}
