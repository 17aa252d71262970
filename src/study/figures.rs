//! The study's figures of one dataset, as SVG ([`crate::eval::chart`]):
//!
//! - `pr_<dataset>.svg`: one panel per query sequence, one precision-recall
//!   curve per detector (first seed, unrelated training), the legend giving
//!   AUC-PR as mean ± spread over the seeds.
//! - `timing_<dataset>.svg`: per query sequence, one bar per detector,
//!   stacked extraction / VLAD / search medians (first seed, unrelated
//!   training), the whisker spanning the interquartile range of the time
//!   per query.
//! - `training_<dataset>.svg`: a panel per detector and query sequence with
//!   the curve of the dictionary trained on the unrelated training set
//!   (solid) and on the reference sequence itself (dashed), AUC-PR mean ±
//!   spread in the legend.
//!
//! A detector has the same colour in every figure
//! ([`crate::eval::chart::detector_colour`]).

use super::claims::auc;
use super::run::{Cell, DatasetRun, TrainingSet};
use crate::eval::chart::{self, detector_colour, Bar, Bars, Group, Panel, Panels, Series};

fn first_cell<'a>(
    run: &'a DatasetRun,
    detector: &str,
    query: &str,
    training: TrainingSet,
) -> Option<&'a Cell> {
    run.cells.iter().find(|c| {
        c.detector == detector
            && c.query == query
            && c.training == training
            && c.seed == run.seeds[0]
    })
}

fn curve(cell: &Cell) -> Vec<(f64, f64)> {
    cell.metrics
        .pr_curve
        .iter()
        .map(|p| (p.recall, p.precision))
        .collect()
}

fn auc_text(run: &DatasetRun, d: &str, q: &str, t: TrainingSet) -> String {
    auc(run, d, q, t).map_or("-".into(), |s| s.show(3))
}

/// `pr_<dataset>.svg`.
pub fn pr(run: &DatasetRun) -> String {
    let panels = run
        .queries
        .iter()
        .map(|q| Panel {
            title: format!("query {q}"),
            series: run
                .detectors
                .iter()
                .filter_map(|d| {
                    first_cell(run, d, q, TrainingSet::Unrelated).map(|c| Series {
                        label: format!("{d}  AUC {}", auc_text(run, d, q, TrainingSet::Unrelated)),
                        colour: detector_colour(d).into(),
                        dashed: false,
                        points: curve(c),
                    })
                })
                .collect(),
        })
        .collect();
    chart::panels_svg(&Panels {
        title: format!(
            "Precision-recall, {} (dictionary from the unrelated training set; AUC mean ± spread over {} seeds)",
            run.name,
            run.seeds.len()
        ),
        x_label: "Recall".into(),
        y_label: "Precision".into(),
        columns: run.queries.len().clamp(1, 3),
        panels,
    })
}

/// The interquartile range of the per-query total time (linear interpolation between order statistics).
pub fn quartiles(cell: &Cell) -> (f64, f64) {
    let mut t: Vec<f64> = cell
        .records
        .iter()
        .map(|r| r.extract_ms + r.vlad_ms + r.search_ms)
        .collect();
    if t.is_empty() {
        return (0.0, 0.0);
    }
    t.sort_by(f64::total_cmp);
    let at = |p: f64| {
        let x = p * (t.len() - 1) as f64;
        let (lo, hi) = (libm::floor(x) as usize, libm::ceil(x) as usize);
        t[lo] + (t[hi] - t[lo]) * (x - lo as f64)
    };
    (at(0.25), at(0.75))
}

/// `timing_<dataset>.svg`.
pub fn timing(run: &DatasetRun) -> String {
    let groups = run
        .queries
        .iter()
        .map(|q| Group {
            label: format!("query {q}"),
            bars: run
                .detectors
                .iter()
                .filter_map(|d| {
                    first_cell(run, d, q, TrainingSet::Unrelated).map(|c| {
                        let t = &c.metrics.timing;
                        Bar {
                            colour: detector_colour(d).into(),
                            segments: vec![t.extract.median, t.vlad.median, t.search.median],
                            iqr: quartiles(c),
                        }
                    })
                })
                .collect(),
        })
        .collect();
    chart::bars_svg(&Bars {
        title: format!(
            "Localisation time per query, {} (one thread; medians)",
            run.name
        ),
        y_label: "time per query (ms)".into(),
        segments: vec!["extraction".into(), "VLAD".into(), "search".into()],
        colours: run
            .detectors
            .iter()
            .map(|d| (d.clone(), detector_colour(d).to_string()))
            .collect(),
        groups,
    })
}

/// `training_<dataset>.svg`.
pub fn training(run: &DatasetRun) -> String {
    let mut panels = Vec::new();
    for d in &run.detectors {
        for q in &run.queries {
            let series = TrainingSet::ALL
                .iter()
                .filter_map(|&t| {
                    first_cell(run, d, q, t).map(|c| Series {
                        label: format!(
                            "{} dictionary  AUC {}",
                            match t {
                                TrainingSet::Unrelated => "unrelated",
                                TrainingSet::Reference => "reference-sequence",
                            },
                            auc_text(run, d, q, t)
                        ),
                        colour: detector_colour(d).into(),
                        dashed: t == TrainingSet::Reference,
                        points: curve(c),
                    })
                })
                .collect();
            panels.push(Panel {
                title: format!("{d}, query {q}"),
                series,
            });
        }
    }
    chart::panels_svg(&Panels {
        title: format!(
            "Environment-related training, {}: unrelated training set (solid) vs the reference sequence (dashed)",
            run.name
        ),
        x_label: "Recall".into(),
        y_label: "Precision".into(),
        columns: run.queries.len().max(1),
        panels,
    })
}
