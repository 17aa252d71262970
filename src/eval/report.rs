//! Reports of an evaluation: a JSON summary, a CSV of per-query results, an
//! SVG plot of the precision-recall curves and a text table.
//!
//! Files written by [`Report::write`] into the output folder (created if
//! needed, each file written atomically):
//!
//! - `summary.json`: `{"dataset", "results": [...], "skipped": [...]}`
//!   (`skipped` names the images `--skip-bad` left out), one result per
//!   detector and query sequence with `detector`, `query`, `words`,
//!   `queries`, `references`, `auc_pr`, `recall_at` (`"1"`, `"5"`, `"10"`),
//!   `timing_ms` (`extract_median`, `vlad_median`, `search_median`,
//!   `query_median`, and the four `_mean`s), `queries_with_truth` and
//!   `empty_queries`. Undefined figures (no query with a true match) are
//!   `null`. `vpr eval --json` prints the same object without the means
//!   and the two counts.
//! - `queries.csv`: one line per query: detector, query sequence, query
//!   image, keypoints, empty (0/1), best reference (name), its distance,
//!   correct (0/1), the ground truth and the ranked reference indices
//!   (`;`-separated), and the three stage times in ms.
//! - `pr_curves.csv`: every point of every precision-recall curve:
//!   detector, query sequence, recall, precision, score threshold (empty
//!   for the start point).
//! - `pr.svg`: one panel per query sequence, as in the study's figure, with
//!   one curve per detector (recall on x, precision on y) in the detector's
//!   study colour, and a legend under each panel giving each curve's AUC-PR.
//!   The SVG is written as text; its labels are `<text>` elements rendered
//!   by the viewer, so no font library is involved.

use super::chart::{self, detector_colour, Panel, Panels, Series};
use super::metrics::{evaluate, Metrics, RECALL_AT};
use super::QueryRecord;
use crate::error::{Error, Result};
use crate::pipeline::SequenceRun;
use crate::util::write_atomic;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// File name of the JSON summary.
pub const SUMMARY_FILE: &str = "summary.json";
/// File name of the per-query CSV.
pub const QUERIES_FILE: &str = "queries.csv";
/// File name of the precision-recall curves CSV.
pub const CURVES_FILE: &str = "pr_curves.csv";
/// File name of the precision-recall plot.
pub const PLOT_FILE: &str = "pr.svg";

/// The results of one detector on one query sequence.
#[derive(Clone, Debug)]
pub struct SequenceResult {
    /// Detector registry name.
    pub detector: String,
    /// Query sequence name.
    pub query: String,
    /// Vocabulary size.
    pub words: usize,
    /// Number of reference images in the map.
    pub references: usize,
    /// Accuracy and cost.
    pub metrics: Metrics,
    /// The per-query records.
    pub records: Vec<QueryRecord>,
}

impl SequenceResult {
    /// Evaluates one run of the evaluation runner.
    pub fn from_run(run: SequenceRun) -> SequenceResult {
        SequenceResult {
            metrics: evaluate(&run.records),
            detector: run.detector,
            query: run.query,
            words: run.words,
            references: run.references,
            records: run.records,
        }
    }
}

/// Everything an evaluation reports.
#[derive(Clone, Debug)]
pub struct Report {
    /// Dataset name.
    pub dataset: String,
    /// Names of the map's reference images, by index.
    pub reference_names: Vec<String>,
    /// One result per detector and query sequence, in run order.
    pub results: Vec<SequenceResult>,
    /// Images left out as unreadable (`--skip-bad`), as
    /// `sequence/name` for a query and `name` for a reference.
    pub skipped: Vec<String>,
}

/// `recall_at` of a summary row: Recall@1, @5, @10.
#[derive(Serialize)]
struct RecallAt {
    #[serde(rename = "1")]
    r1: Option<f64>,
    #[serde(rename = "5")]
    r5: Option<f64>,
    #[serde(rename = "10")]
    r10: Option<f64>,
}

/// `timing_ms` of a summary row; the means only in the detailed summary.
#[derive(Serialize)]
struct TimingMs {
    extract_median: f64,
    vlad_median: f64,
    search_median: f64,
    query_median: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    extract_mean: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    vlad_mean: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    search_mean: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    query_mean: Option<f64>,
}

/// One row of the summary, keys in the documented order.
#[derive(Serialize)]
struct Row<'a> {
    detector: &'a str,
    query: &'a str,
    words: usize,
    queries: usize,
    references: usize,
    auc_pr: Option<f64>,
    recall_at: RecallAt,
    timing_ms: TimingMs,
    #[serde(skip_serializing_if = "Option::is_none")]
    queries_with_truth: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    empty_queries: Option<usize>,
}

/// The summary: `{"dataset", "results"}`.
#[derive(Serialize)]
struct Summary<'a> {
    dataset: &'a str,
    results: Vec<Row<'a>>,
    skipped: &'a [String],
}

impl Report {
    /// The JSON summary as text; `detailed` adds the means and the query counts.
    pub fn summary_json(&self, detailed: bool) -> String {
        let finite = |x: Option<f64>| x.filter(|v| v.is_finite());
        let results = self
            .results
            .iter()
            .map(|r| {
                let m = &r.metrics;
                let t = &m.timing;
                let mean = |x: f64| detailed.then_some(x);
                Row {
                    detector: &r.detector,
                    query: &r.query,
                    words: r.words,
                    queries: m.queries,
                    references: r.references,
                    auc_pr: finite(m.auc_pr),
                    recall_at: RecallAt {
                        r1: finite(m.recall(RECALL_AT[0])),
                        r5: finite(m.recall(RECALL_AT[1])),
                        r10: finite(m.recall(RECALL_AT[2])),
                    },
                    timing_ms: TimingMs {
                        extract_median: t.extract.median,
                        vlad_median: t.vlad.median,
                        search_median: t.search.median,
                        query_median: t.query.median,
                        extract_mean: mean(t.extract.mean),
                        vlad_mean: mean(t.vlad.mean),
                        search_mean: mean(t.search.mean),
                        query_mean: mean(t.query.mean),
                    },
                    queries_with_truth: detailed.then_some(m.with_truth),
                    empty_queries: detailed.then_some(m.empty),
                }
            })
            .collect();
        let summary = Summary {
            dataset: &self.dataset,
            results,
            skipped: &self.skipped,
        };
        let mut text = serde_json::to_string_pretty(&summary)
            .expect("the summary holds only strings, integers and finite floats");
        text.push('\n');
        text
    }

    /// The precision-recall curves as CSV: one line per point.
    pub fn pr_csv(&self) -> String {
        let mut out = String::from("detector,sequence,recall,precision,threshold\n");
        for r in &self.results {
            for p in &r.metrics.pr_curve {
                let threshold = p.threshold.map_or(String::new(), |t| t.to_string());
                let _ = writeln!(
                    out,
                    "{},{},{},{},{threshold}",
                    csv_field(&r.detector),
                    csv_field(&r.query),
                    p.recall,
                    p.precision
                );
            }
        }
        out
    }

    /// The per-query CSV.
    pub fn queries_csv(&self) -> String {
        let mut out = String::from(
            "detector,sequence,query,keypoints,empty,best_reference,best_distance,correct,truth,ranked,extract_ms,vlad_ms,search_ms\n",
        );
        let join = |xs: &mut dyn Iterator<Item = usize>| {
            xs.map(|i| i.to_string()).collect::<Vec<_>>().join(";")
        };
        for r in &self.results {
            for q in &r.records {
                let best = q.ranked.first().filter(|_| !q.empty);
                let (name, distance, correct) = match best {
                    Some(&(i, d)) => (
                        self.reference_names
                            .get(i)
                            .cloned()
                            .unwrap_or_else(|| i.to_string()),
                        d.to_string(),
                        u8::from(q.truth.contains(&i)).to_string(),
                    ),
                    None => (String::new(), String::new(), "0".to_string()),
                };
                let fields = [
                    csv_field(&r.detector),
                    csv_field(&r.query),
                    csv_field(&q.query),
                    q.keypoints.to_string(),
                    u8::from(q.empty).to_string(),
                    csv_field(&name),
                    distance,
                    correct,
                    join(&mut q.truth.iter().copied()),
                    join(&mut q.ranked.iter().map(|x| x.0)),
                    q.extract_ms.to_string(),
                    q.vlad_ms.to_string(),
                    q.search_ms.to_string(),
                ];
                out.push_str(&fields.join(","));
                out.push('\n');
            }
        }
        out
    }

    /// The text table `vpr eval` prints: the columns of README's results
    /// table, times as medians in ms (extraction, VLAD, search, the query).
    pub fn table(&self) -> String {
        let mut out = format!(
            "{:<8} {:<12} {:>6} {:>7} {:>6} {:>6} {:>6} {:>8} {:>8} {:>8} {:>9}\n",
            "detector",
            "query",
            "words",
            "AUC-PR",
            "R@1",
            "R@5",
            "R@10",
            "extract",
            "VLAD",
            "search",
            "ms/query"
        );
        let f = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.3}"));
        for r in &self.results {
            let m = &r.metrics;
            let t = &m.timing;
            let _ = writeln!(
                out,
                "{:<8} {:<12} {:>6} {:>7} {:>6} {:>6} {:>6} {:>8.1} {:>8.1} {:>8.1} {:>9.1}",
                r.detector,
                r.query,
                r.words,
                f(m.auc_pr),
                f(m.recall(RECALL_AT[0])),
                f(m.recall(RECALL_AT[1])),
                f(m.recall(RECALL_AT[2])),
                t.extract.median,
                t.vlad.median,
                t.search.median,
                t.query.median
            );
        }
        out
    }

    /// The precision-recall figure: one panel per query sequence (in the
    /// order the results first name them), one curve per result on it,
    /// coloured by detector and labelled with its AUC-PR. A curve whose
    /// colour is already on its panel (a second dictionary size, or a second
    /// spec of one detector) is dashed; dictionary sizes of one spec are told
    /// apart by their word count.
    fn pr_panels(&self) -> Panels {
        let mut panels: Vec<Panel> = Vec::new();
        for r in &self.results {
            let at = match panels.iter().position(|p| p.title == r.query) {
                Some(i) => i,
                None => {
                    panels.push(Panel {
                        title: r.query.clone(),
                        series: Vec::new(),
                    });
                    panels.len() - 1
                }
            };
            let panel = &mut panels[at];
            let colour = detector_colour(&r.detector);
            let dashed = panel.series.iter().any(|s| s.colour == colour);
            let repeat = self
                .results
                .iter()
                .any(|o| o.query == r.query && o.detector == r.detector && o.words != r.words);
            let auc = r
                .metrics
                .auc_pr
                .map_or("-".to_string(), |a| format!("{a:.3}"));
            let name = if repeat {
                format!("{} ({} words)", r.detector, r.words)
            } else {
                r.detector.clone()
            };
            panel.series.push(Series {
                label: format!("{name}  AUC {auc}"),
                colour: colour.into(),
                dashed,
                points: r
                    .metrics
                    .pr_curve
                    .iter()
                    .map(|p| (p.recall, p.precision))
                    .collect(),
            });
        }
        Panels {
            title: format!("Precision-recall: {}", self.dataset),
            x_label: "Recall".to_string(),
            y_label: "Precision".to_string(),
            columns: panels.len().clamp(1, 3),
            panels,
        }
    }

    /// Writes summary.json, queries.csv, pr_curves.csv and pr.svg into `dir`; returns their paths.
    pub fn write(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let files = [
            (SUMMARY_FILE, self.summary_json(true)),
            (QUERIES_FILE, self.queries_csv()),
            (CURVES_FILE, self.pr_csv()),
            (PLOT_FILE, chart::panels_svg(&self.pr_panels())),
        ];
        let mut written = Vec::new();
        for (name, text) in files {
            let path = dir.join(name);
            write_atomic(&path, text.as_bytes())?;
            written.push(path);
        }
        Ok(written)
    }
}

/// Quotes a CSV field when it holds a comma, a quote or a line break.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_run() -> SequenceRun {
        let rec =
            |name: &str, ranked: Vec<(usize, f32)>, truth: Vec<usize>, empty: bool| QueryRecord {
                query: name.into(),
                ranked,
                truth,
                empty,
                keypoints: if empty { 0 } else { 100 },
                extract_ms: 2.0,
                vlad_ms: 1.0,
                search_ms: 0.5,
                score: None,
            };
        SequenceRun {
            detector: "orb".into(),
            query: "15deg".into(),
            words: 256,
            references: 3,
            records: vec![
                rec("a,1.png", vec![(0, 0.25), (1, 0.5)], vec![0], false),
                rec("b.png", vec![(2, 0.5)], vec![1], false),
                rec("c.png", vec![(0, 1.0)], vec![2], true),
            ],
        }
    }

    fn sample() -> Report {
        Report {
            dataset: "test".into(),
            reference_names: vec!["r0.png".into(), "r1.png".into(), "r2.png".into()],
            results: vec![SequenceResult::from_run(sample_run())],
            skipped: vec!["15deg/bad.png".into()],
        }
    }

    #[test]
    fn summary_has_the_documented_shape() {
        let text = sample().summary_json(false);
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["dataset"], "test");
        assert_eq!(v["skipped"], serde_json::json!(["15deg/bad.png"]));
        let row = &v["results"][0];
        assert_eq!(row["detector"], "orb");
        assert_eq!(row["queries"], 3);
        assert_eq!(row["references"], 3);
        assert_eq!(row["recall_at"]["1"], 1.0 / 3.0);
        assert_eq!(row["recall_at"]["5"], 1.0 / 3.0);
        assert_eq!(row["timing_ms"]["query_median"], 3.5);
        // Curve (0,1) → (1/3, 1) → (1/3, 1/2): AUC = 1/3.
        assert!((row["auc_pr"].as_f64().unwrap() - 1.0 / 3.0).abs() < 1e-12);
        assert!(row.get("empty_queries").is_none());
        assert!(row["timing_ms"].get("query_mean").is_none());
        let keys: Vec<&str> = [
            "\"detector\"",
            "\"query\"",
            "\"words\"",
            "\"queries\"",
            "\"references\"",
            "\"auc_pr\"",
            "\"recall_at\"",
            "\"timing_ms\"",
        ]
        .to_vec();
        let positions: Vec<usize> = keys.iter().map(|k| text.find(k).unwrap()).collect();
        assert!(
            positions.windows(2).all(|w| w[0] < w[1]),
            "key order: {text}"
        );
        let detailed: serde_json::Value =
            serde_json::from_str(&sample().summary_json(true)).unwrap();
        assert_eq!(detailed["results"][0]["empty_queries"], 1);
        assert_eq!(detailed["results"][0]["timing_ms"]["query_mean"], 3.5);
    }

    #[test]
    fn undefined_figures_are_null() {
        let mut report = sample();
        for r in &mut report.results[0].records {
            r.truth.clear();
        }
        report.results[0].metrics = evaluate(&report.results[0].records);
        let v: serde_json::Value = serde_json::from_str(&report.summary_json(false)).unwrap();
        assert!(v["results"][0]["auc_pr"].is_null());
        assert!(v["results"][0]["recall_at"]["10"].is_null());
    }

    #[test]
    fn curves_csv_lists_every_point() {
        let csv = sample().pr_csv();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 4);
        assert_eq!(lines[1], "orb,15deg,0,1,");
        assert_eq!(lines[3], "orb,15deg,0.3333333333333333,0.5,-0.5");
    }

    #[test]
    fn csv_quotes_and_names_references() {
        let csv = sample().queries_csv();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 4);
        assert!(
            lines[1].starts_with("orb,15deg,\"a,1.png\",100,0,r0.png,0.25,1,0,0;1,"),
            "{}",
            lines[1]
        );
        assert!(
            lines[3].starts_with("orb,15deg,c.png,0,1,,,0,2,0,"),
            "{}",
            lines[3]
        );
    }

    #[test]
    fn files_are_written() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("nested/report");
        let written = sample().write(&out).unwrap();
        assert_eq!(written.len(), 4);
        assert!(out.join(CURVES_FILE).is_file());
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join(SUMMARY_FILE)).unwrap())
                .unwrap();
        assert_eq!(json["results"][0]["query"], "15deg");
        assert!(std::fs::read_to_string(out.join(PLOT_FILE))
            .unwrap()
            .starts_with("<svg"));
    }

    #[test]
    fn pr_figure_has_one_panel_per_query_sequence() {
        let mut report = sample();
        report.dataset = "a<b&c".into();
        let mut sift = SequenceResult::from_run(SequenceRun {
            detector: "sift".into(),
            ..sample_run()
        });
        sift.query = "30deg".into();
        report.results.push(sift);
        let mut orb_64 = SequenceResult::from_run(sample_run());
        orb_64.words = 64;
        report.results.push(orb_64);
        let fig = report.pr_panels();
        assert_eq!(fig.title, "Precision-recall: a<b&c");
        assert_eq!(
            (fig.x_label.as_str(), fig.y_label.as_str()),
            ("Recall", "Precision")
        );
        let titles: Vec<&str> = fig.panels.iter().map(|p| p.title.as_str()).collect();
        assert_eq!(titles, ["15deg", "30deg"]);
        let first = &fig.panels[0].series;
        let labels: Vec<&str> = first.iter().map(|s| s.label.as_str()).collect();
        assert_eq!(
            labels,
            ["orb (256 words)  AUC 0.333", "orb (64 words)  AUC 0.333"]
        );
        assert_eq!(
            first.iter().map(|s| s.dashed).collect::<Vec<_>>(),
            [false, true]
        );
        assert!(first.iter().all(|s| s.colour == detector_colour("orb")));
        assert_eq!(
            first[0].points,
            vec![(0.0, 1.0), (1.0 / 3.0, 1.0), (1.0 / 3.0, 0.5)]
        );
        let second = &fig.panels[1].series;
        assert_eq!(second.len(), 1);
        assert_eq!(
            (second[0].label.as_str(), second[0].colour.as_str()),
            ("sift  AUC 0.333", detector_colour("sift"))
        );
        let svg = chart::panels_svg(&fig);
        assert!(svg.contains("a&lt;b&amp;c") && svg.contains(">30deg</text>"));
    }

    #[test]
    fn table_has_one_row_per_result() {
        let t = sample().table();
        assert_eq!(t.lines().count(), 2);
        let header: Vec<&str> = t.lines().next().unwrap().split_whitespace().collect();
        assert_eq!(
            header,
            [
                "detector", "query", "words", "AUC-PR", "R@1", "R@5", "R@10", "extract", "VLAD",
                "search", "ms/query"
            ]
        );
        assert!(
            t.lines().nth(1).unwrap().starts_with("orb      15deg"),
            "{t}"
        );
    }
}
