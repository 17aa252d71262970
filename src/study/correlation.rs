//! The study's "correlation coefficient between training and mapping
//! datasets", with the definition this reproduction chose, two alternatives
//! measured beside it, and same-set baselines.
//!
//! The study reports one coefficient per (training set, mapping set) pair
//! and detector — about 0.15 for ORB, 0.22 for BRISK, SURF and AKAZE, 0.31
//! for SIFT, nearly the same for every pair — without defining it. Every
//! candidate below is computed under the dictionary trained on the
//! unrelated training set (first seed), from the features of each set's
//! images:
//!
//! - **`bow_pearson`** (the chosen one): the Pearson correlation of the two
//!   sets' normalised word-occupancy histograms. For a set `S`,
//!   `h_S[w] = n_S(w) / Σ_w' n_S(w')`, where `n_S(w)` counts the descriptors
//!   of `S`'s images whose nearest word is `w`; the coefficient is
//!   `r = Σ (h_A − h̄_A)(h_B − h̄_B) / √(Σ (h_A − h̄_A)² · Σ (h_B − h̄_B)²)`.
//!   It asks whether the two sets use the dictionary's words in the same
//!   proportions, which is what makes a dictionary "fit" a map.
//! - **`vlad_cosine`**: the mean cosine similarity between the VLADs of
//!   every image of `A` and every image of `B` (empty VLADs left out). Since
//!   VLADs have unit norm it equals `⟨v̄_A, v̄_B⟩`, the dot product of the
//!   sets' mean VLADs, which is how it is computed.
//! - **`set_vlad_cosine`**: the cosine between the two mean VLADs,
//!   `⟨v̄_A, v̄_B⟩ / (‖v̄_A‖ ‖v̄_B‖)` (a set-level VLAD comparison).
//!
//! Which fits the study is measured, not assumed: the report lists all
//! three for every pair, and the README states which matched the study's
//! magnitudes and per-detector ordering. The **baselines** are the same
//! definitions between two halves of one set (the reference sequence's
//! first and second halves; the training set's even and odd images), so a
//! reader can judge a coefficient of "unrelated" sets against one of a set
//! with itself.

use crate::error::Result;
use crate::features::Features;
use crate::map::MapParams;
use crate::vlad;
use crate::vocab::{descriptor_matrix, Vocabulary};
use rayon::prelude::*;
use std::sync::Arc;

/// One definition of the coefficient: its name in files and how to read it off a [`Pair`].
#[derive(Clone, Copy, Debug)]
pub struct Definition {
    /// Name in `correlation.csv`'s `definition` column.
    pub name: &'static str,
    /// One line for the report.
    pub description: &'static str,
    /// The coefficient of a pair.
    pub value: fn(&Pair) -> f64,
}

/// The three definitions, in the order of the files.
pub const DEFINITIONS: [Definition; 3] = [
    Definition {
        name: "bow_pearson",
        description: "Pearson correlation of the two sets' normalised word-occupancy histograms",
        value: |p| p.bow_pearson,
    },
    Definition {
        name: "vlad_cosine",
        description: "mean cosine between the VLADs of the two sets' images",
        value: |p| p.vlad_cosine,
    },
    Definition {
        name: "set_vlad_cosine",
        description: "cosine between the two sets' mean VLADs",
        value: |p| p.set_vlad_cosine,
    },
];

/// The definition the claims table and the report lead with.
pub const CHOSEN: Definition = DEFINITIONS[0];

/// The coefficients of one (training, mapping) pair.
#[derive(Clone, Debug, PartialEq)]
pub struct Pair {
    /// First set (the study's "training set" column).
    pub training: String,
    /// Second set (the "mapping set").
    pub mapping: String,
    /// `true` for a same-set baseline (two halves of one set).
    pub baseline: bool,
    /// Pearson correlation of the word-occupancy histograms (the chosen definition).
    pub bow_pearson: f64,
    /// Mean cosine between the sets' image VLADs.
    pub vlad_cosine: f64,
    /// Cosine between the sets' mean VLADs.
    pub set_vlad_cosine: f64,
}

/// Every pair of one detector, the study's pairs first, then the baselines.
#[derive(Clone, Debug, PartialEq)]
pub struct Correlation {
    /// The pairs.
    pub pairs: Vec<Pair>,
}

/// Per image: word counts and VLAD.
struct Summary {
    counts: Vec<f64>,
    vlad: Option<Vec<f32>>,
}

fn summarise(vocab: &Vocabulary, params: &MapParams, f: &Features) -> Result<Summary> {
    let mut counts = vec![0.0; vocab.words()];
    let (x, dim) = descriptor_matrix(&f.descriptors, params.binary_mode);
    if dim == vocab.dim() {
        for row in x.chunks_exact(dim) {
            counts[vocab.nearest(row)] += 1.0;
        }
    }
    let v = vlad::encode(vocab, &f.descriptors, &params.vlad())?;
    Ok(Summary {
        counts,
        vlad: (!v.empty).then_some(v.values),
    })
}

fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        let (dx, dy) = (x - ma, y - mb);
        sab += dx * dy;
        saa += dx * dx;
        sbb += dy * dy;
    }
    if saa == 0.0 || sbb == 0.0 {
        return 0.0;
    }
    sab / libm::sqrt(saa * sbb)
}

/// The normalised histogram and the mean VLAD of a set of images.
fn set_stats(set: &[&Summary]) -> (Vec<f64>, Vec<f64>) {
    let words = set.first().map_or(0, |s| s.counts.len());
    let mut h = vec![0.0; words];
    for s in set {
        for (a, c) in h.iter_mut().zip(&s.counts) {
            *a += c;
        }
    }
    let total: f64 = h.iter().sum();
    if total > 0.0 {
        h.iter_mut().for_each(|v| *v /= total);
    }
    let vlads: Vec<&Vec<f32>> = set.iter().filter_map(|s| s.vlad.as_ref()).collect();
    let dim = vlads.first().map_or(0, |v| v.len());
    let mut mean = vec![0.0; dim];
    for v in &vlads {
        for (m, x) in mean.iter_mut().zip(v.iter()) {
            *m += f64::from(*x);
        }
    }
    if !vlads.is_empty() {
        let n = vlads.len() as f64;
        mean.iter_mut().for_each(|m| *m /= n);
    }
    (h, mean)
}

fn pair(training: &str, mapping: &str, baseline: bool, a: &[&Summary], b: &[&Summary]) -> Pair {
    let (ha, va) = set_stats(a);
    let (hb, vb) = set_stats(b);
    let dot: f64 = va.iter().zip(&vb).map(|(x, y)| x * y).sum();
    let na = libm::sqrt(va.iter().map(|x| x * x).sum::<f64>());
    let nb = libm::sqrt(vb.iter().map(|x| x * x).sum::<f64>());
    Pair {
        training: training.to_string(),
        mapping: mapping.to_string(),
        baseline,
        bow_pearson: pearson(&ha, &hb),
        vlad_cosine: dot,
        set_vlad_cosine: if na > 0.0 && nb > 0.0 {
            dot / (na * nb)
        } else {
            0.0
        },
    }
}

/// The coefficients of the study's pairs — each query sequence and the
/// training set against the reference — and the same-set baselines, under
/// `vocab`.
pub fn compute(
    vocab: &Vocabulary,
    params: &MapParams,
    training: &[Arc<Features>],
    reference: &[Arc<Features>],
    queries: &[Vec<(Features, f64)>],
    query_names: &[String],
) -> Result<Correlation> {
    let summarise_all = |fs: Vec<&Features>| -> Result<Vec<Summary>> {
        fs.par_iter().map(|f| summarise(vocab, params, f)).collect()
    };
    fn all(s: &[Summary]) -> Vec<&Summary> {
        s.iter().collect()
    }
    let t = summarise_all(training.iter().map(|f| f.as_ref()).collect())?;
    let r = summarise_all(reference.iter().map(|f| f.as_ref()).collect())?;
    let mut pairs = Vec::new();
    for (q, name) in queries.iter().zip(query_names) {
        let qs = summarise_all(q.iter().map(|(f, _)| f).collect())?;
        pairs.push(pair(name, "reference", false, &all(&qs), &all(&r)));
    }
    pairs.push(pair("training", "reference", false, &all(&t), &all(&r)));
    let half = r.len() / 2;
    pairs.push(pair(
        "reference (1st half)",
        "reference (2nd half)",
        true,
        &r[..half].iter().collect::<Vec<_>>(),
        &r[half..].iter().collect::<Vec<_>>(),
    ));
    let even: Vec<&Summary> = t.iter().step_by(2).collect();
    let odd: Vec<&Summary> = t.iter().skip(1).step_by(2).collect();
    pairs.push(pair("training (even)", "training (odd)", true, &even, &odd));
    Ok(Correlation { pairs })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pearson_of_lines() {
        assert!((pearson(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0]) - 1.0).abs() < 1e-12);
        assert!((pearson(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
        assert_eq!(pearson(&[1.0, 1.0], &[1.0, 2.0]), 0.0);
    }

    #[test]
    fn a_set_against_itself_is_one() {
        let s = [
            Summary {
                counts: vec![3.0, 1.0, 0.0],
                vlad: Some(vec![0.6, 0.8]),
            },
            Summary {
                counts: vec![0.0, 1.0, 2.0],
                vlad: Some(vec![1.0, 0.0]),
            },
        ];
        let refs: Vec<&Summary> = s.iter().collect();
        let p = pair("a", "a", true, &refs, &refs);
        assert!((p.bow_pearson - 1.0).abs() < 1e-12);
        assert!((p.set_vlad_cosine - 1.0).abs() < 1e-12);
        // Mean of the four cosines: (1 + 0.6 + 0.6 + 1) / 4.
        assert!((p.vlad_cosine - 0.8).abs() < 1e-6);
    }
}
