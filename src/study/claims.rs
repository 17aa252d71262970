//! Seed statistics and the claims table: each of the study's conclusions,
//! our measurement, and whether it holds here.
//!
//! # Significance
//! Every accuracy figure is a mean over the k-means seeds with its
//! **spread**, the sample standard deviation over the seeds (0 with one
//! seed). Two configurations differ **significantly** only when their means
//! differ by more than the sum of their spreads, i.e. when the intervals
//! mean ± spread do not overlap.
//!
//! # The claims and how each is judged
//! 1. *SURF is the most accurate, except on Corvin where SIFT is.* Per
//!    dataset, the detector with the highest mean AUC-PR (unrelated
//!    training, averaged over the query sequences) is compared with the
//!    expected one: holds if the expected one is best, or not significantly
//!    below the best.
//! 2. *ORB is 10 to 20 times faster than SIFT and SURF*: the ratios of the
//!    median time per query (extraction + VLAD + search, averaged over
//!    sequences and seeds) must lie in [10, 20].
//! 3. *SURF takes about 60 % of SIFT's time*: the ratio must lie in
//!    [0.5, 0.7].
//! 4. *Environment-related training gives no significant gain*: holds if no
//!    (detector, query sequence) has a significantly higher AUC-PR with the
//!    dictionary trained on the reference sequence.
//! 5. *The correlation coefficients are low and nearly equal across pairs*:
//!    with the chosen definition ([`super::correlation`]), the unrelated
//!    training set against each dataset's reference must be below
//!    [`LOW_CORRELATION`] for every detector and, where there are several
//!    such pairs (several datasets), within [`NEAR_EQUAL`] of each other.

use super::correlation::CHOSEN;
use super::run::{Cell, DatasetRun, TrainingSet};

/// "Low" correlation: below this.
pub const LOW_CORRELATION: f64 = 0.5;
/// "Nearly equal" coefficients: their range is at most this.
pub const NEAR_EQUAL: f64 = 0.1;

/// Mean and spread (sample standard deviation) over seeds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spread {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (0 for fewer than two values).
    pub sd: f64,
}

impl Spread {
    /// The spread of `xs`; `None` when empty.
    pub fn of(xs: &[f64]) -> Option<Spread> {
        if xs.is_empty() {
            return None;
        }
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let sd = if xs.len() < 2 {
            0.0
        } else {
            libm::sqrt(xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0))
        };
        Some(Spread { mean, sd })
    }

    /// `true` when `self` is significantly above `other`.
    pub fn significantly_above(&self, other: &Spread) -> bool {
        self.mean - other.mean > self.sd + other.sd
    }

    /// `mean ± sd` with `digits` decimals.
    pub fn show(&self, digits: usize) -> String {
        format!("{:.digits$} ± {:.digits$}", self.mean, self.sd)
    }
}

/// AUC-PR over seeds of one (detector, query, training); undefined AUCs are skipped.
pub fn auc(run: &DatasetRun, detector: &str, query: &str, training: TrainingSet) -> Option<Spread> {
    let xs: Vec<f64> = cells(run, detector, Some(query), training)
        .filter_map(|c| c.metrics.auc_pr)
        .collect();
    Spread::of(&xs)
}

/// AUC-PR averaged over the query sequences, per seed, then over seeds.
pub fn mean_auc(run: &DatasetRun, detector: &str, training: TrainingSet) -> Option<Spread> {
    let per_seed: Vec<f64> = run
        .seeds
        .iter()
        .filter_map(|&s| {
            let xs: Vec<f64> = cells(run, detector, None, training)
                .filter(|c| c.seed == s)
                .filter_map(|c| c.metrics.auc_pr)
                .collect();
            (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
        })
        .collect();
    Spread::of(&per_seed)
}

/// Median time per query, averaged over sequences and seeds (unrelated training), ms.
pub fn query_ms(run: &DatasetRun, detector: &str) -> Option<f64> {
    let xs: Vec<f64> = cells(run, detector, None, TrainingSet::Unrelated)
        .map(|c| c.metrics.timing.query.median)
        .collect();
    (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
}

fn cells<'a>(
    run: &'a DatasetRun,
    detector: &'a str,
    query: Option<&'a str>,
    training: TrainingSet,
) -> impl Iterator<Item = &'a Cell> + 'a {
    run.cells.iter().filter(move |c| {
        c.detector == detector && c.training == training && query.is_none_or(|q| c.query == q)
    })
}

/// Whether a claim holds here.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Our measurement agrees.
    Holds,
    /// Our measurement disagrees.
    DoesNotHold,
    /// The data needed is not present.
    NotMeasurable,
}

impl Verdict {
    /// `holds`, `does not hold` or `not measurable here`.
    pub fn text(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::DoesNotHold => "does not hold",
            Verdict::NotMeasurable => "not measurable here",
        }
    }
}

/// One row of the claims table.
#[derive(Clone, Debug, PartialEq)]
pub struct Claim {
    /// The study's conclusion.
    pub claim: String,
    /// Our measurement.
    pub measurement: String,
    /// The verdict.
    pub verdict: Verdict,
}

fn has(run: &DatasetRun, d: &str) -> bool {
    run.detectors.iter().any(|x| x == d)
}

fn claim_accuracy(runs: &[&DatasetRun]) -> Claim {
    let mut parts = Vec::new();
    let mut verdicts = Vec::new();
    for run in runs {
        let expected = if run.name == "corvin" { "sift" } else { "surf" };
        let scores: Vec<(String, Spread)> = run
            .detectors
            .iter()
            .filter_map(|d| mean_auc(run, d, TrainingSet::Unrelated).map(|s| (d.clone(), s)))
            .collect();
        let Some((best, best_s)) = scores
            .iter()
            .max_by(|a, b| a.1.mean.total_cmp(&b.1.mean))
            .cloned()
        else {
            continue;
        };
        let Some((_, exp_s)) = scores.iter().find(|(d, _)| d == expected) else {
            parts.push(format!("{}: {expected} not run", run.name));
            continue;
        };
        let ok = best == expected || !best_s.significantly_above(exp_s);
        verdicts.push(ok);
        let per_query: Vec<String> = run
            .queries
            .iter()
            .filter_map(|q| {
                run.detectors
                    .iter()
                    .filter_map(|d| auc(run, d, q, TrainingSet::Unrelated).map(|s| (d, s)))
                    .max_by(|a, b| a.1.mean.total_cmp(&b.1.mean))
                    .map(|(d, s)| format!("{q}: {d} {}", s.show(3)))
            })
            .collect();
        let versus = if best == expected {
            String::new()
        } else if ok {
            format!(
                ", {expected} {} (within the spread of the best: a tie, which counts as holding)",
                exp_s.show(3)
            )
        } else {
            format!(
                ", {expected} {} (significantly below the best)",
                exp_s.show(3)
            )
        };
        parts.push(format!(
            "{}: best mean AUC-PR {best} {}{versus}; per sequence best {}",
            run.name,
            best_s.show(3),
            per_query.join(", ")
        ));
    }
    if !runs.iter().any(|r| r.name == "corvin") {
        parts.push("Corvin (SIFT best) not present".into());
    }
    Claim {
        claim: "SURF is the most accurate, except where SIFT is better (Corvin)".into(),
        measurement: parts.join("; "),
        verdict: verdict(&verdicts),
    }
}

fn verdict(oks: &[bool]) -> Verdict {
    if oks.is_empty() {
        Verdict::NotMeasurable
    } else if oks.iter().all(|&o| o) {
        Verdict::Holds
    } else {
        Verdict::DoesNotHold
    }
}

fn claim_ratio(
    runs: &[&DatasetRun],
    claim: &str,
    pairs: &[(&str, &str)],
    range: (f64, f64),
) -> Claim {
    let mut parts = Vec::new();
    let mut oks = Vec::new();
    for run in runs {
        for &(num, den) in pairs {
            if !(has(run, num) && has(run, den)) {
                continue;
            }
            if let (Some(a), Some(b)) = (query_ms(run, num), query_ms(run, den)) {
                let r = a / b;
                oks.push(r >= range.0 && r <= range.1);
                parts.push(format!(
                    "{}: {num}/{den} = {r:.2} ({a:.1} / {b:.1} ms per query)",
                    run.name
                ));
            }
        }
    }
    if parts.is_empty() {
        parts.push("the detectors compared were not run".into());
    }
    Claim {
        claim: claim.into(),
        measurement: parts.join("; "),
        verdict: verdict(&oks),
    }
}

fn claim_training(runs: &[&DatasetRun]) -> Claim {
    let mut gains = Vec::new();
    let mut losses = 0;
    let mut total = 0;
    let mut largest: Option<(f64, String)> = None;
    for run in runs {
        for d in &run.detectors {
            for q in &run.queries {
                let (Some(u), Some(r)) = (
                    auc(run, d, q, TrainingSet::Unrelated),
                    auc(run, d, q, TrainingSet::Reference),
                ) else {
                    continue;
                };
                total += 1;
                let delta = r.mean - u.mean;
                let text = format!("{} {d} {q}: {:+.3}", run.name, delta);
                if largest.as_ref().is_none_or(|(v, _)| delta.abs() > v.abs()) {
                    largest = Some((delta, text.clone()));
                }
                if r.significantly_above(&u) {
                    gains.push(text);
                } else if u.significantly_above(&r) {
                    losses += 1;
                }
            }
        }
    }
    let measurement = if total == 0 {
        "no dataset was run with both dictionaries".to_string()
    } else {
        format!(
            "significant gain in {} of {total} (detector, sequence) cells{}; significant loss in {losses}; largest ΔAUC-PR (reference − unrelated) {}",
            gains.len(),
            if gains.is_empty() {
                String::new()
            } else {
                format!(" ({})", gains.join(", "))
            },
            largest.map_or("-".into(), |l| l.1)
        )
    };
    Claim {
        claim: "Environment-related training gives no significant gain".into(),
        measurement,
        verdict: if total == 0 {
            Verdict::NotMeasurable
        } else if gains.is_empty() {
            Verdict::Holds
        } else {
            Verdict::DoesNotHold
        },
    }
}

fn claim_correlation(runs: &[&DatasetRun]) -> Claim {
    let mut per_detector: Vec<(String, Vec<f64>)> = Vec::new();
    for run in runs {
        for (d, c) in &run.correlations {
            if let Some(p) = c
                .pairs
                .iter()
                .find(|p| p.training == "training" && p.mapping == "reference")
            {
                match per_detector.iter_mut().find(|(x, _)| x == d) {
                    Some((_, v)) => v.push((CHOSEN.value)(p)),
                    None => per_detector.push((d.clone(), vec![(CHOSEN.value)(p)])),
                }
            }
        }
    }
    if per_detector.is_empty() {
        return Claim {
            claim: "The correlation coefficients are low and nearly equal across pairs".into(),
            measurement: "no correlation was computed".into(),
            verdict: Verdict::NotMeasurable,
        };
    }
    let low = per_detector
        .iter()
        .all(|(_, v)| v.iter().all(|&x| x < LOW_CORRELATION));
    let pairs = per_detector[0].1.len();
    let ranges: Vec<f64> = per_detector
        .iter()
        .map(|(_, v)| {
            v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min)
        })
        .collect();
    let equal = ranges.iter().all(|&r| r <= NEAR_EQUAL);
    let values: Vec<String> = per_detector
        .iter()
        .map(|(d, v)| {
            let v: Vec<String> = v.iter().map(|x| format!("{x:.2}")).collect();
            format!("{d} {}", v.join("/"))
        })
        .collect();
    let (measurement_tail, verdict) = if pairs < 2 {
        (
            format!(
                "; equality across pairs not measurable with {pairs} unrelated training/mapping pair (one dataset)"
            ),
            if low {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            },
        )
    } else {
        (
            format!(
                "; range across the {pairs} pairs ≤ {:.2}",
                ranges.iter().cloned().fold(0.0, f64::max)
            ),
            if low && equal {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            },
        )
    };
    Claim {
        claim: "The correlation coefficients are low and nearly equal across pairs".into(),
        measurement: format!(
            "unrelated training set vs reference ({}): {}; {} {LOW_CORRELATION}{measurement_tail}",
            CHOSEN.name,
            values.join(", "),
            if low { "all below" } else { "not all below" }
        ),
        verdict,
    }
}

/// The claims table of the datasets run.
pub fn claims(runs: &[&DatasetRun]) -> Vec<Claim> {
    vec![
        claim_accuracy(runs),
        claim_ratio(
            runs,
            "ORB is 10 to 20 times faster than SIFT and SURF",
            &[("sift", "orb"), ("surf", "orb")],
            (10.0, 20.0),
        ),
        claim_ratio(
            runs,
            "SURF takes about 60% of SIFT's time",
            &[("surf", "sift")],
            (0.5, 0.7),
        ),
        claim_training(runs),
        claim_correlation(runs),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_and_significance() {
        let a = Spread::of(&[0.9, 0.92, 0.94]).unwrap();
        assert!((a.mean - 0.92).abs() < 1e-12 && (a.sd - 0.02).abs() < 1e-12);
        let b = Spread::of(&[0.85]).unwrap();
        assert_eq!(b.sd, 0.0);
        assert!(a.significantly_above(&b));
        let c = Spread::of(&[0.89, 0.91]).unwrap();
        assert!(!a.significantly_above(&c) && !c.significantly_above(&a));
        assert_eq!(Spread::of(&[]), None);
    }
}
