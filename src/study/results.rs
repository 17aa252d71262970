//! `results.csv` and `results.json`: one row per (dataset, detector, query
//! sequence, training set, seed).
//!
//! # Columns (both files, this order; [`COLUMNS`])
//! | column | meaning |
//! |---|---|
//! | `dataset` | dataset name |
//! | `detector` | detector spec, short form (`orb`, or with its non-default parameters) |
//! | `query` | query sequence |
//! | `training` | dictionary training set: `unrelated` (the dataset's training set) or `reference` (the reference sequence itself) |
//! | `seed` | k-means seed |
//! | `words` | vocabulary size |
//! | `queries`, `references` | query images, reference images |
//! | `auc_pr` | area under the precision-recall curve ([`crate::eval::metrics`]); empty/`null` when undefined |
//! | `recall_at_1`, `recall_at_5`, `recall_at_10` | Recall@N |
//! | `extract_median_ms`, `vlad_median_ms`, `search_median_ms`, `query_median_ms` | per-stage medians over the queries, ms; `query` is the per-query sum of the three |
//! | `extract_mean_ms`, `vlad_mean_ms`, `search_mean_ms`, `query_mean_ms` | the same means |
//! | `query_keypoints_mean` | mean keypoints per query image |
//! | `reference_keypoints_mean`, `training_keypoints_mean` | mean keypoints per reference / dictionary training image |
//! | `map_bytes` | size of the saved map file (dictionary, VLADs, their search) |
//! | `train_ms` | dictionary training (k-means on cached features), ms |
//! | `build_ms` | map build (reference VLADs and their search, on cached features), ms |
//!
//! `results.json` is `{"columns": [...], "rows": [{column: value}, ...]}`;
//! `columns` gives the order (JSON objects have none). Undefined figures
//! are `null` in JSON and empty in CSV. With the localiser's steps on,
//! `results.json` also has `"steps": {"columns": [...], "rows": [...]}`,
//! the rows of `steps.csv` (columns in [`super::steps::COLUMNS`]).

use super::run::Cell;
use crate::eval::metrics::RECALL_AT;
use serde_json::{Map, Value};

/// The columns of both files, in order.
pub const COLUMNS: [&str; 26] = [
    "dataset",
    "detector",
    "query",
    "training",
    "seed",
    "words",
    "queries",
    "references",
    "auc_pr",
    "recall_at_1",
    "recall_at_5",
    "recall_at_10",
    "extract_median_ms",
    "vlad_median_ms",
    "search_median_ms",
    "query_median_ms",
    "extract_mean_ms",
    "vlad_mean_ms",
    "search_mean_ms",
    "query_mean_ms",
    "query_keypoints_mean",
    "reference_keypoints_mean",
    "training_keypoints_mean",
    "map_bytes",
    "train_ms",
    "build_ms",
];

fn number(x: Option<f64>) -> Value {
    x.filter(|v| v.is_finite())
        .and_then(serde_json::Number::from_f64)
        .map_or(Value::Null, Value::Number)
}

/// The values of one cell, in column order.
fn values(dataset: &str, c: &Cell) -> Vec<Value> {
    let m = &c.metrics;
    let t = &m.timing;
    let kp = if c.records.is_empty() {
        0.0
    } else {
        c.records.iter().map(|r| r.keypoints).sum::<usize>() as f64 / c.records.len() as f64
    };
    vec![
        Value::from(dataset),
        Value::from(c.detector.as_str()),
        Value::from(c.query.as_str()),
        Value::from(c.training.name()),
        Value::from(c.seed),
        Value::from(c.words),
        Value::from(m.queries),
        Value::from(c.references),
        number(m.auc_pr),
        number(m.recall(RECALL_AT[0])),
        number(m.recall(RECALL_AT[1])),
        number(m.recall(RECALL_AT[2])),
        number(Some(t.extract.median)),
        number(Some(t.vlad.median)),
        number(Some(t.search.median)),
        number(Some(t.query.median)),
        number(Some(t.extract.mean)),
        number(Some(t.vlad.mean)),
        number(Some(t.search.mean)),
        number(Some(t.query.mean)),
        number(Some(kp)),
        number(Some(c.reference_keypoints)),
        number(Some(c.training_keypoints)),
        Value::from(c.map_bytes),
        number(Some(c.train_ms)),
        number(Some(c.build_ms)),
    ]
}

/// The rows of every dataset's cells.
pub fn rows<'a>(runs: impl IntoIterator<Item = (&'a str, &'a Cell)>) -> Vec<Vec<Value>> {
    runs.into_iter().map(|(d, c)| values(d, c)).collect()
}

/// `results.json`; `steps`, when given, is added under the key `steps`
/// (the localiser's step rows, [`super::steps::json`]).
pub fn json(rows: &[Vec<Value>], steps: Option<Value>) -> String {
    let objects: Vec<Value> = rows
        .iter()
        .map(|r| {
            let mut m = Map::new();
            for (k, v) in COLUMNS.iter().zip(r) {
                m.insert((*k).to_string(), v.clone());
            }
            Value::Object(m)
        })
        .collect();
    let mut doc = Map::new();
    doc.insert("columns".into(), Value::from(COLUMNS.to_vec()));
    doc.insert("rows".into(), Value::Array(objects));
    if let Some(steps) = steps {
        doc.insert("steps".into(), steps);
    }
    let mut text = serde_json::to_string_pretty(&Value::Object(doc))
        .expect("rows hold only strings, integers, finite floats and nulls");
    text.push('\n');
    text
}

/// `results.csv`.
pub fn csv(rows: &[Vec<Value>]) -> String {
    csv_with(&COLUMNS, rows)
}

/// A CSV file of `rows` under the header `columns` (`null` an empty field).
pub fn csv_with(columns: &[&str], rows: &[Vec<Value>]) -> String {
    let mut out = columns.join(",");
    out.push('\n');
    for r in rows {
        let fields: Vec<String> = r
            .iter()
            .map(|v| match v {
                Value::Null => String::new(),
                Value::String(s) => super::report::csv_field(s),
                other => other.to_string(),
            })
            .collect();
        out.push_str(&fields.join(","));
        out.push('\n');
    }
    out
}
