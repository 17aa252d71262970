//! The streaming localiser's steps in the study: single-image, with
//! geometric verification, with sequence matching and with both
//! (`vpr study --verify K --sequence L`, issue 28 §4), measured on the same
//! frames as the study's single-image query and reported beside it.
//!
//! # Steps, per dataset and detector
//! 1. With the study's first dictionary (unrelated training set, first
//!    seed), a second map of the reference sequence is built that keeps each
//!    reference's [`StepsOptions::verify_keypoints`] strongest keypoints
//!    ([`crate::map::Map::build_verified`], features from the study's
//!    cache). The study's own map, whose saved size the results report, is
//!    left as it was.
//! 2. Every query sequence runs through [`QueryThread::localise_steps`], the
//!    call `vpr eval --verify K --sequence L` makes: one extraction per
//!    frame on the query thread feeds one localiser per step
//!    ([`Step::ladder`]), so the steps are timed back to back.
//! 3. Each step is scored under the study's truth and, for a synthetic
//!    dataset, under the geometric (footprint) truth
//!    ([`crate::dataset::synthetic::footprint_truths`] at
//!    [`FOOTPRINT_OVERLAP`](crate::dataset::synthetic::FOOTPRINT_OVERLAP)):
//!    R@1, AUC-PR, confident fixes and the fraction of them that are right,
//!    and the median time per query.
//!
//! The `single` step's records rank exactly as the study's single-image
//! query with the same dictionary, so its R@1 and AUC-PR equal the
//! `unrelated`, first-seed row of `results.csv` (`tests/study.rs` checks
//! it). The rows go to `steps.csv`, to `results.json` under `steps`, and to
//! a report section whose sentences ([`explain`]) are generated from them.
//!
//! # Cost and default
//! The steps run once per detector and query sequence (one map, not one per
//! seed and training set), K = 5 and L = 5 by default (docs/localise.md's
//! recommendation for near-nadir flight): issue 28 asks the study's report
//! to carry them. What they add is one more extraction per query frame, a
//! second map build on cached features and the verification itself:
//! `vpr study --quick`, all five detectors, took 1.78× the CPU time
//! (40.7 s against 22.9 s) with them as without (docs/guide.md). `vpr study
//! --verify 0 --sequence 0` turns them off: then no step runs, and no
//! `steps.csv`, `steps` key or report section is written (a `steps.csv`
//! left by an earlier run is removed).
//!
//! # The feature cache
//! The cache ([`super::cache`]) holds only per-image features, which do not
//! depend on K or L; step results are never cached, so a run with other
//! settings always recomputes its rows (and records K and L in each row).

use crate::dataset::GroundTruth;
use crate::error::Result;
use crate::eval::metrics::{evaluate, Metrics};
use crate::pipeline::{QueryThread, Step, StepRun};
use serde_json::{Map as JsonMap, Value};

/// What the steps run with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StepsOptions {
    /// Candidates verified (`--verify K`; 0: no verification step).
    pub verify: usize,
    /// Frames of the sequence window (`--sequence L`; below 2: no sequence step).
    pub sequence: usize,
    /// Keypoints kept per reference for verification.
    pub verify_keypoints: usize,
}

impl StepsOptions {
    /// The steps run, in order; `None` when neither verification nor
    /// sequence matching is on (the study then runs no step at all).
    pub fn ladder(&self) -> Option<Vec<Step>> {
        let steps = Step::ladder(self.verify, self.sequence);
        (steps.len() > 1).then_some(steps)
    }
}

/// One truth's figures of one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scored {
    /// Recall@1.
    pub recall_at_1: Option<f64>,
    /// Area under the precision-recall curve.
    pub auc_pr: Option<f64>,
    /// Fraction of the confident fixes that are right (`None`: none confident).
    pub precision: Option<f64>,
}

/// One step on one query sequence of one detector.
#[derive(Clone, Debug, PartialEq)]
pub struct StepRow {
    /// Detector spec, short form.
    pub detector: String,
    /// Query sequence.
    pub query: String,
    /// Step name: `single`, `+verify`, `+sequence` or `+both`.
    pub step: String,
    /// The settings of the run.
    pub options: StepsOptions,
    /// Query frames.
    pub queries: usize,
    /// Confident fixes.
    pub confident: usize,
    /// Under the study's truth.
    pub study: Scored,
    /// Under the geometric truth (synthetic datasets only).
    pub geometric: Option<Scored>,
    /// Median time per query, every stage, ms.
    pub query_ms: f64,
    /// Median verification time per query, ms.
    pub verify_ms: f64,
    /// Median sequence-scoring time per query, ms.
    pub sequence_ms: f64,
}

fn median(mut xs: Vec<f64>) -> f64 {
    if xs.is_empty() {
        return 0.0;
    }
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    if n % 2 == 1 {
        xs[n / 2]
    } else {
        (xs[n / 2 - 1] + xs[n / 2]) / 2.0
    }
}

fn scored(run: &StepRun, t: usize) -> (Scored, Metrics) {
    let m = evaluate(&run.records[t]);
    let s = Scored {
        recall_at_1: m.recall(1),
        auc_pr: m.auc_pr,
        precision: run.confident_precision(t).1,
    };
    (s, m)
}

/// Runs the steps of `opts` on one query sequence (see the module docs):
/// `truth` is the study's, `geometric` the footprint truth if any.
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_sequence(
    thread: &QueryThread,
    map: &crate::map::Map,
    detector: &dyn crate::features::Detector,
    images: &dyn crate::source::ImageSource,
    truth: &GroundTruth,
    geometric: Option<&GroundTruth>,
    opts: StepsOptions,
    steps: &[Step],
    labels: (&str, &str),
) -> Result<Vec<StepRow>> {
    let (detector_name, query) = labels;
    let mut truths = vec![truth];
    truths.extend(geometric);
    let what = format!("{detector_name} steps {query}");
    let runs = thread.localise_steps(map, detector, images, &truths, steps, &what)?;
    Ok(runs
        .iter()
        .map(|run| {
            let (study, m) = scored(run, 0);
            StepRow {
                detector: detector_name.to_string(),
                query: query.to_string(),
                step: run.step.clone(),
                options: opts,
                queries: m.queries,
                confident: run.confident.iter().filter(|&&c| c).count(),
                study,
                geometric: (run.records.len() > 1).then(|| scored(run, 1).0),
                query_ms: m.timing.query.median,
                verify_ms: median(run.times.iter().map(|t| t.verify_ms).collect()),
                sequence_ms: median(run.times.iter().map(|t| t.sequence_ms).collect()),
            }
        })
        .collect())
}

fn show(x: Option<f64>) -> String {
    x.map_or("–".into(), |v| format!("{v:.3}"))
}

/// The time of `row` over that of the `single` row of its set.
fn ratio(row: &StepRow, single: Option<&StepRow>) -> Option<f64> {
    single
        .filter(|s| s.query_ms > 0.0)
        .map(|s| row.query_ms / s.query_ms)
}

/// The rows grouped by (detector, query), in run order.
fn sets(rows: &[StepRow]) -> Vec<Vec<&StepRow>> {
    let mut out: Vec<Vec<&StepRow>> = Vec::new();
    for r in rows {
        match out.last_mut() {
            Some(set) if set[0].detector == r.detector && set[0].query == r.query => set.push(r),
            _ => out.push(vec![r]),
        }
    }
    out
}

/// The report's table header.
pub fn table_header() -> Vec<String> {
    [
        "detector",
        "query",
        "step",
        "R@1",
        "AUC-PR",
        "geometric R@1",
        "geometric AUC-PR",
        "confident",
        "precision (study / geometric)",
        "query ms",
        "× single",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

/// The report's table rows.
pub fn table_rows(rows: &[StepRow]) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    for set in sets(rows) {
        let single = set.iter().copied().find(|r| r.step == "single");
        for r in set {
            let g = r.geometric.as_ref();
            out.push(vec![
                r.detector.clone(),
                r.query.clone(),
                r.step.clone(),
                show(r.study.recall_at_1),
                show(r.study.auc_pr),
                show(g.and_then(|g| g.recall_at_1)),
                show(g.and_then(|g| g.auc_pr)),
                format!("{}/{}", r.confident, r.queries),
                format!(
                    "{} / {}",
                    show(r.study.precision),
                    show(g.and_then(|g| g.precision))
                ),
                format!("{:.1}", r.query_ms),
                ratio(r, single).map_or("–".into(), |x| format!("{x:.2}")),
            ]);
        }
    }
    out
}

/// How a figure moved from the single-image one: `raises`, `lowers` or
/// `keeps`, with both values.
fn moved(from: Option<f64>, to: Option<f64>) -> String {
    match (from, to) {
        (Some(a), Some(b)) if b > a => format!("raises {a:.3} to {b:.3}"),
        (Some(a), Some(b)) if b < a => format!("lowers {a:.3} to {b:.3}"),
        (Some(a), Some(_)) => format!("keeps {a:.3}"),
        _ => "leaves undefined".into(),
    }
}

/// One sentence per (detector, query) row set, from its figures: how each
/// step moves R@1 from the single-image query under each truth, how many
/// fixes are confident and how precise, the best step, and what it costs.
pub fn explain(rows: &[StepRow]) -> Vec<String> {
    let mut out = Vec::new();
    for set in sets(rows) {
        let Some(single) = set.iter().copied().find(|r| r.step == "single") else {
            continue;
        };
        let mut parts = Vec::new();
        for r in set.iter().filter(|r| r.step != "single") {
            let mut p = format!(
                "{} {} R@1 under the study's truth",
                r.step,
                moved(single.study.recall_at_1, r.study.recall_at_1)
            );
            if let (Some(g0), Some(g)) = (&single.geometric, &r.geometric) {
                p.push_str(&format!(
                    " and {} under the geometric truth",
                    moved(g0.recall_at_1, g.recall_at_1)
                ));
            }
            if r.confident > 0 {
                p.push_str(&format!(
                    ", with {} of {} fixes confident ({} of them right",
                    r.confident,
                    r.queries,
                    show(r.study.precision)
                ));
                if let Some(g) = &r.geometric {
                    p.push_str(&format!(", {} geometrically", show(g.precision)));
                }
                p.push(')');
            }
            if let Some(x) = ratio(r, Some(single)) {
                p.push_str(&format!(", at {x:.2}× the single-image time"));
            }
            parts.push(p);
        }
        let best = set
            .iter()
            .copied()
            .max_by(|a, b| {
                let key = |r: &StepRow| r.study.recall_at_1.unwrap_or(-1.0);
                // Ties go to the earlier (cheaper) step.
                key(a).total_cmp(&key(b)).then(std::cmp::Ordering::Greater)
            })
            .map_or("single", |r| r.step.as_str());
        out.push(format!(
            "{} {}: {}; the best step under the study's truth is {best}.",
            single.detector,
            single.query,
            parts.join("; ")
        ));
    }
    out
}

/// One sentence over every row set: for each step, in how many sets it
/// raises, keeps or lowers R@1 from the single-image query, under each
/// truth. `None` without row sets.
pub fn overview(rows: &[StepRow]) -> Option<String> {
    let sets = sets(rows);
    let first = sets.first()?;
    let count = |step: &str, truth: fn(&StepRow) -> Option<f64>| {
        let mut c = [0usize; 3];
        for set in &sets {
            let at = |name: &str| set.iter().find(|r| r.step == name).and_then(|r| truth(r));
            if let (Some(a), Some(b)) = (at("single"), at(step)) {
                c[usize::from(b >= a) + usize::from(b > a)] += 1;
            }
        }
        format!(
            "raises it in {}, keeps it in {}, lowers it in {}",
            c[2], c[1], c[0]
        )
    };
    let mut parts = Vec::new();
    for r in first.iter().filter(|r| r.step != "single") {
        let mut p = format!(
            "{} {} under the study's truth",
            r.step,
            count(&r.step, |r| r.study.recall_at_1)
        );
        if r.geometric.is_some() {
            p.push_str(&format!(
                " and {} under the geometric truth",
                count(&r.step, |r| r.geometric.and_then(|g| g.recall_at_1))
            ));
        }
        parts.push(p);
    }
    Some(format!(
        "Over the {} (detector, query) sets, against the single-image R@1: {}.",
        sets.len(),
        parts.join("; ")
    ))
}

/// The columns of `steps.csv` and of `results.json`'s `steps`, in order.
pub const COLUMNS: [&str; 19] = [
    "dataset",
    "detector",
    "query",
    "step",
    "verify",
    "sequence",
    "verify_keypoints",
    "queries",
    "confident",
    "recall_at_1",
    "auc_pr",
    "confident_precision",
    "geometric_recall_at_1",
    "geometric_auc_pr",
    "geometric_confident_precision",
    "query_median_ms",
    "verify_median_ms",
    "sequence_median_ms",
    "ratio_to_single",
];

fn number(x: Option<f64>) -> Value {
    x.filter(|v| v.is_finite())
        .and_then(serde_json::Number::from_f64)
        .map_or(Value::Null, Value::Number)
}

/// The values of every row of `runs` (dataset name, its rows), in column order.
pub fn values<'a>(runs: impl IntoIterator<Item = (&'a str, &'a [StepRow])>) -> Vec<Vec<Value>> {
    let mut out = Vec::new();
    for (dataset, rows) in runs {
        for set in sets(rows) {
            let single = set.iter().copied().find(|r| r.step == "single");
            for r in set {
                let g = r.geometric.as_ref();
                out.push(vec![
                    Value::from(dataset),
                    Value::from(r.detector.as_str()),
                    Value::from(r.query.as_str()),
                    Value::from(r.step.as_str()),
                    Value::from(r.options.verify),
                    Value::from(r.options.sequence),
                    Value::from(r.options.verify_keypoints),
                    Value::from(r.queries),
                    Value::from(r.confident),
                    number(r.study.recall_at_1),
                    number(r.study.auc_pr),
                    number(r.study.precision),
                    number(g.and_then(|g| g.recall_at_1)),
                    number(g.and_then(|g| g.auc_pr)),
                    number(g.and_then(|g| g.precision)),
                    number(Some(r.query_ms)),
                    number(Some(r.verify_ms)),
                    number(Some(r.sequence_ms)),
                    number(ratio(r, single)),
                ]);
            }
        }
    }
    out
}

/// `{"columns": [...], "rows": [{column: value}, ...]}` of the rows.
pub fn json(rows: &[Vec<Value>]) -> Value {
    let objects = rows
        .iter()
        .map(|r| {
            let m: JsonMap<String, Value> = COLUMNS
                .iter()
                .zip(r)
                .map(|(k, v)| ((*k).to_string(), v.clone()))
                .collect();
            Value::Object(m)
        })
        .collect();
    let mut doc = JsonMap::new();
    doc.insert("columns".into(), Value::from(COLUMNS.to_vec()));
    doc.insert("rows".into(), Value::Array(objects));
    Value::Object(doc)
}

/// `steps.csv`.
pub fn csv(rows: &[Vec<Value>]) -> String {
    super::results::csv_with(&COLUMNS, rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(step: &str, r1: f64, g1: f64, ms: f64, confident: usize) -> StepRow {
        StepRow {
            detector: "orb".into(),
            query: "15deg".into(),
            step: step.into(),
            options: StepsOptions {
                verify: 5,
                sequence: 5,
                verify_keypoints: 200,
            },
            queries: 10,
            confident,
            study: Scored {
                recall_at_1: Some(r1),
                auc_pr: Some(r1),
                precision: (confident > 0).then_some(r1),
            },
            geometric: Some(Scored {
                recall_at_1: Some(g1),
                auc_pr: Some(g1),
                precision: (confident > 0).then_some(g1),
            }),
            query_ms: ms,
            verify_ms: 0.0,
            sequence_ms: 0.0,
        }
    }

    #[test]
    fn sentences_follow_the_figures() {
        let rows = vec![
            row("single", 0.9, 0.95, 10.0, 0),
            row("+verify", 0.8, 1.0, 15.0, 10),
            row("+sequence", 0.9, 0.9, 10.0, 0),
        ];
        let s = explain(&rows);
        assert_eq!(s.len(), 1);
        assert_eq!(
            s[0],
            "orb 15deg: +verify lowers 0.900 to 0.800 R@1 under the study's truth and raises \
             0.950 to 1.000 under the geometric truth, with 10 of 10 fixes confident (0.800 of \
             them right, 1.000 geometrically), at 1.50× the single-image time; +sequence keeps \
             0.900 R@1 under the study's truth and lowers 0.950 to 0.900 under the geometric \
             truth, at 1.00× the single-image time; the best step under the study's truth is single."
        );
        assert_eq!(
            overview(&rows).unwrap(),
            "Over the 1 (detector, query) sets, against the single-image R@1: +verify raises it \
             in 0, keeps it in 0, lowers it in 1 under the study's truth and raises it in 1, \
             keeps it in 0, lowers it in 0 under the geometric truth; +sequence raises it in 0, \
             keeps it in 1, lowers it in 0 under the study's truth and raises it in 0, keeps it \
             in 0, lowers it in 1 under the geometric truth."
        );
        assert!(overview(&[]).is_none());
        let mut better = rows.clone();
        better[2].study.recall_at_1 = Some(0.95);
        assert!(explain(&better)[0].ends_with("is +sequence."));
        let table = table_rows(&rows);
        assert_eq!(table[1][10], "1.50");
        assert_eq!(table[1][8], "0.800 / 1.000");
        assert_eq!(table[0][8], "– / –");
    }

    #[test]
    fn no_step_runs_when_both_are_off() {
        let opts = |verify, sequence| StepsOptions {
            verify,
            sequence,
            verify_keypoints: 200,
        };
        assert!(opts(0, 0).ladder().is_none());
        assert!(opts(0, 1).ladder().is_none());
        assert_eq!(opts(5, 0).ladder().unwrap().len(), 2);
        assert_eq!(opts(5, 5).ladder().unwrap().len(), 4);
    }
}
