//! Comparison of a detector's output with an OpenCV reference.
//!
//! Auditors and the parity tests ask the same question: how close are our
//! keypoints and descriptors to what OpenCV 4.10 computes on the same image?
//! [`compare`] answers it with a [`ParityReport`].
//!
//! # Algorithm
//! 1. **Pairing.** Every (reference, candidate) keypoint pair whose centres
//!    lie within [`CompareOptions::radius`] pixels and whose octaves agree
//!    (under [`OctaveRule`]) is a possible pair. Possible pairs are taken
//!    nearest first (ties by reference index, then candidate index) and each
//!    keypoint is used at most once, giving a one-to-one pairing. Keypoints
//!    are paired by position, never by index: OpenCV's output order depends
//!    on `std::nth_element` and sorts that are not stable.
//! 2. **Counts.** recall = matched / reference, precision = matched /
//!    candidate. With no reference keypoint recall is 1; with no candidate
//!    precision is 1 (nothing was claimed that is wrong).
//! 3. **Descriptors**, for each pair: binary descriptors by Hamming distance
//!    in bits; float descriptors by ‖d − d_ref‖ / ‖d_ref‖. A pair is
//!    *identical* at distance 0, and *within tolerance* at ≤
//!    [`CompareOptions::binary_bits`] bits or ≤ [`CompareOptions::float_relative`].
//!    The shares are over matched pairs (1 when nothing matched).
//! 4. **Worst differences** over pairs: position (px), size (relative),
//!    angle (degrees, on the circle), response (relative).
//!
//! # Conventions
//! SIFT packs `octave | layer << 8 | scale << 16` into `octave`; the scale
//! byte may differ by one between builds, so SIFT pairs compare only the low
//! 16 bits ([`OctaveRule::Low16`]).
//!
//! # Rules per detector
//! [`compare_options`] gives the options the parity tests and `vpr audit`
//! use for each registry detector: [`CompareOptions::default`] for all but
//! SIFT, which pairs under [`OctaveRule::Low16`]. The rules live here, not
//! in the detector registry, so that `features` does not depend on this
//! module.

use crate::error::{Error, Result};
use crate::features::json::FeatureFile;
use crate::features::{Descriptors, Features, KeyPoint};
use serde::Serialize;

/// How the `octave` fields of a pair must agree.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OctaveRule {
    /// The fields are equal.
    Exact,
    /// The low 16 bits are equal (SIFT: octave and layer).
    Low16,
}

/// Options of [`compare`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CompareOptions {
    /// Largest centre distance of a pair, pixels. Default 0.5.
    pub radius: f32,
    /// Octave agreement required of a pair. Default [`OctaveRule::Exact`].
    pub octave: OctaveRule,
    /// A binary descriptor pair is within tolerance at ≤ this many differing bits. Default 8.
    pub binary_bits: u32,
    /// A float descriptor pair is within tolerance at ≤ this relative L2 distance. Default 0.02.
    pub float_relative: f32,
}

impl Default for CompareOptions {
    fn default() -> Self {
        EXACT_OCTAVE
    }
}

/// [`CompareOptions::default`], as a constant for [`DETECTOR_OPTIONS`].
const EXACT_OCTAVE: CompareOptions = CompareOptions {
    radius: 0.5,
    octave: OctaveRule::Exact,
    binary_bits: 8,
    float_relative: 0.02,
};

/// The comparison rules of every registry detector, by registry name.
#[doc(hidden)]
pub const DETECTOR_OPTIONS: &[(&str, CompareOptions)] = &[
    ("orb", EXACT_OCTAVE),
    ("brisk", EXACT_OCTAVE),
    ("akaze", EXACT_OCTAVE),
    // The scale byte of SIFT's packed octave may differ by one between
    // OpenCV builds; octave and layer must agree.
    (
        "sift",
        CompareOptions {
            octave: OctaveRule::Low16,
            ..EXACT_OCTAVE
        },
    ),
    ("surf", EXACT_OCTAVE),
    ("fast", EXACT_OCTAVE),
    ("agast", EXACT_OCTAVE),
];

/// How the output of the detector of `spec` (a registry name, or a spec
/// whose name is one) is paired with OpenCV's.
pub fn compare_options(spec: &str) -> Result<CompareOptions> {
    let name = spec.split(':').next().unwrap_or(spec).trim();
    DETECTOR_OPTIONS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|&(_, o)| o)
        .ok_or_else(|| {
            let known: Vec<&str> = DETECTOR_OPTIONS.iter().map(|(n, _)| *n).collect();
            Error::invalid(format!(
                "no comparison rule for detector `{name}` (known: {})",
                known.join(", ")
            ))
        })
}

/// The result of [`compare`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ParityReport {
    /// Reference keypoints.
    pub reference: usize,
    /// Candidate keypoints.
    pub candidate: usize,
    /// One-to-one pairs found.
    pub matched: usize,
    /// matched / reference (1 when there is no reference keypoint).
    pub recall: f64,
    /// matched / candidate (1 when there is no candidate keypoint).
    pub precision: f64,
    /// Share of pairs whose descriptors are identical.
    pub identical: f64,
    /// Share of pairs whose descriptors are within tolerance.
    pub within_tolerance: f64,
    /// Largest descriptor distance over pairs (bits, or relative L2).
    pub worst_descriptor: f64,
    /// Largest centre distance over pairs, pixels.
    pub worst_position: f64,
    /// Largest relative size difference over pairs.
    pub worst_size: f64,
    /// Largest angle difference over pairs, degrees.
    pub worst_angle: f64,
    /// Largest relative response difference over pairs.
    pub worst_response: f64,
}

impl ParityReport {
    /// Column titles matching [`ParityReport::row`].
    pub fn header() -> String {
        format!(
            "{:>6} {:>6} {:>6} {:>7} {:>7} {:>7} {:>7} {:>9} {:>8} {:>8} {:>8} {:>8}",
            "ref",
            "ours",
            "pairs",
            "recall",
            "prec",
            "ident",
            "in-tol",
            "worst-d",
            "d-pos",
            "d-size",
            "d-angle",
            "d-resp"
        )
    }

    /// One table row of the report.
    pub fn row(&self) -> String {
        format!(
            "{:>6} {:>6} {:>6} {:>7.4} {:>7.4} {:>7.4} {:>7.4} {:>9.4} {:>8.2e} {:>8.2e} {:>8.2e} {:>8.2e}",
            self.reference,
            self.candidate,
            self.matched,
            self.recall,
            self.precision,
            self.identical,
            self.within_tolerance,
            self.worst_descriptor,
            self.worst_position,
            self.worst_size,
            self.worst_angle,
            self.worst_response
        )
    }
}

fn octaves_agree(rule: OctaveRule, a: i32, b: i32) -> bool {
    match rule {
        OctaveRule::Exact => a == b,
        OctaveRule::Low16 => (a & 0xffff) == (b & 0xffff),
    }
}

/// One-to-one pairs `(reference index, candidate index)`, nearest first
/// (step 1 of the module docs).
#[doc(hidden)]
pub fn pair_keypoints(
    reference: &[KeyPoint],
    candidate: &[KeyPoint],
    options: &CompareOptions,
) -> Vec<(usize, usize)> {
    let r = options.radius.max(0.0);
    // Bucket candidates on a grid of cell `r` so each reference looks at 3×3 cells.
    let cell = r.max(1e-3) as f64;
    let key = |k: &KeyPoint| {
        (
            (k.x as f64 / cell).floor() as i64,
            (k.y as f64 / cell).floor() as i64,
        )
    };
    let mut grid: std::collections::BTreeMap<(i64, i64), Vec<usize>> = Default::default();
    for (j, k) in candidate.iter().enumerate() {
        grid.entry(key(k)).or_default().push(j);
    }
    let mut possible: Vec<(f32, usize, usize)> = Vec::new();
    for (i, a) in reference.iter().enumerate() {
        let (cx, cy) = key(a);
        for gy in cy - 1..=cy + 1 {
            for gx in cx - 1..=cx + 1 {
                for &j in grid.get(&(gx, gy)).into_iter().flatten() {
                    let b = &candidate[j];
                    let d = ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt();
                    if d <= r && octaves_agree(options.octave, a.octave, b.octave) {
                        possible.push((d, i, j));
                    }
                }
            }
        }
    }
    possible.sort_by(|p, q| p.0.total_cmp(&q.0).then(p.1.cmp(&q.1)).then(p.2.cmp(&q.2)));
    let mut used_ref = vec![false; reference.len()];
    let mut used_cand = vec![false; candidate.len()];
    let mut pairs = Vec::new();
    for (_, i, j) in possible {
        if !used_ref[i] && !used_cand[j] {
            used_ref[i] = true;
            used_cand[j] = true;
            pairs.push((i, j));
        }
    }
    pairs
}

/// Distance between descriptor row `i` of `a` and row `j` of `b`: Hamming
/// bits for binary descriptors, L2 relative to row `i`'s norm for float ones.
/// `None` when the kinds or widths differ or a row is missing.
#[doc(hidden)]
pub fn descriptor_distance(a: &Descriptors, i: usize, b: &Descriptors, j: usize) -> Option<f64> {
    match (a, b) {
        (
            Descriptors::Binary { cols: ca, data: da },
            Descriptors::Binary { cols: cb, data: db },
        ) if ca == cb && (i + 1) * ca <= da.len() && (j + 1) * cb <= db.len() => {
            let ra = &da[i * ca..(i + 1) * ca];
            let rb = &db[j * cb..(j + 1) * cb];
            Some(
                ra.iter()
                    .zip(rb)
                    .map(|(x, y)| (x ^ y).count_ones())
                    .sum::<u32>() as f64,
            )
        }
        (Descriptors::Float { cols: ca, data: da }, Descriptors::Float { cols: cb, data: db })
            if ca == cb && (i + 1) * ca <= da.len() && (j + 1) * cb <= db.len() =>
        {
            let ra = &da[i * ca..(i + 1) * ca];
            let rb = &db[j * cb..(j + 1) * cb];
            let diff: f64 = ra
                .iter()
                .zip(rb)
                .map(|(x, y)| (*x as f64 - *y as f64).powi(2))
                .sum::<f64>()
                .sqrt();
            let norm: f64 = ra.iter().map(|x| (*x as f64).powi(2)).sum::<f64>().sqrt();
            Some(if diff == 0.0 {
                0.0
            } else if norm == 0.0 {
                f64::INFINITY
            } else {
                diff / norm
            })
        }
        _ => None,
    }
}

fn relative(a: f32, b: f32) -> f64 {
    let d = (a as f64 - b as f64).abs();
    if d == 0.0 {
        0.0
    } else {
        d / (a as f64).abs().max(f64::MIN_POSITIVE)
    }
}

fn angle_difference(a: f32, b: f32) -> f64 {
    let d = (a as f64 - b as f64).rem_euclid(360.0);
    d.min(360.0 - d)
}

/// Keypoints and, when the detector has them, their descriptors: what
/// [`compare`] reads from [`Features`] or a [`FeatureFile`].
#[derive(Clone, Copy, Debug)]
pub struct FeatureRef<'a> {
    /// The keypoints.
    pub keypoints: &'a [KeyPoint],
    /// One row per keypoint, or `None` (keypoint-only detectors).
    pub descriptors: Option<&'a Descriptors>,
}

impl<'a> From<&'a Features> for FeatureRef<'a> {
    fn from(f: &'a Features) -> Self {
        FeatureRef {
            keypoints: &f.keypoints,
            descriptors: Some(&f.descriptors),
        }
    }
}

impl<'a> From<&'a FeatureFile> for FeatureRef<'a> {
    fn from(f: &'a FeatureFile) -> Self {
        FeatureRef {
            keypoints: &f.keypoints,
            descriptors: f.descriptors.as_ref(),
        }
    }
}

/// Compares `candidate` (ours) with `reference` (OpenCV's), as the module docs describe.
///
/// Descriptor shares are computed only when both sides carry descriptors
/// for every keypoint; otherwise (e.g. FAST, which has none) they are 1.
pub fn compare<'a, 'b>(
    reference: impl Into<FeatureRef<'a>>,
    candidate: impl Into<FeatureRef<'b>>,
    options: &CompareOptions,
) -> ParityReport {
    let (reference, candidate) = (reference.into(), candidate.into());
    let (rk, ck) = (reference.keypoints, candidate.keypoints);
    let pairs = pair_keypoints(rk, ck, options);
    let descriptors = match (reference.descriptors, candidate.descriptors) {
        (Some(r), Some(c)) if r.rows() == rk.len() && c.rows() == ck.len() => Some((r, c)),
        _ => None,
    };
    let mut identical = 0usize;
    let mut within = 0usize;
    let mut report = ParityReport {
        reference: rk.len(),
        candidate: ck.len(),
        matched: pairs.len(),
        recall: ratio(pairs.len(), rk.len()),
        precision: ratio(pairs.len(), ck.len()),
        identical: 1.0,
        within_tolerance: 1.0,
        worst_descriptor: 0.0,
        worst_position: 0.0,
        worst_size: 0.0,
        worst_angle: 0.0,
        worst_response: 0.0,
    };
    for &(i, j) in &pairs {
        let (a, b) = (&rk[i], &ck[j]);
        let pos = ((a.x as f64 - b.x as f64).powi(2) + (a.y as f64 - b.y as f64).powi(2)).sqrt();
        report.worst_position = report.worst_position.max(pos);
        report.worst_size = report.worst_size.max(relative(a.size, b.size));
        report.worst_angle = report.worst_angle.max(angle_difference(a.angle, b.angle));
        report.worst_response = report.worst_response.max(relative(a.response, b.response));
        if let Some((rd, cd)) = descriptors {
            let d = descriptor_distance(rd, i, cd, j).unwrap_or(f64::INFINITY);
            report.worst_descriptor = report.worst_descriptor.max(d);
            identical += (d == 0.0) as usize;
            let tolerance = if rd.is_binary() {
                options.binary_bits as f64
            } else {
                options.float_relative as f64
            };
            within += (d <= tolerance) as usize;
        }
    }
    if descriptors.is_some() && !pairs.is_empty() {
        report.identical = identical as f64 / pairs.len() as f64;
        report.within_tolerance = within as f64 / pairs.len() as f64;
    }
    report
}

fn ratio(matched: usize, total: usize) -> f64 {
    if total == 0 {
        1.0
    } else {
        matched as f64 / total as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kp(x: f32, y: f32, octave: i32) -> KeyPoint {
        KeyPoint {
            x,
            y,
            size: 31.0,
            angle: 10.0,
            response: 1.0,
            octave,
            class_id: -1,
        }
    }

    fn binary(rows: &[[u8; 2]]) -> Descriptors {
        Descriptors::Binary {
            cols: 2,
            data: rows.iter().flatten().copied().collect(),
        }
    }

    #[test]
    fn identical_features_match_fully() {
        let f = Features {
            keypoints: vec![kp(1.0, 1.0, 0), kp(5.0, 5.0, 1)],
            descriptors: binary(&[[1, 2], [3, 4]]),
        };
        let r = compare(&f, &f, &CompareOptions::default());
        assert_eq!(
            (r.matched, r.recall, r.precision, r.identical),
            (2, 1.0, 1.0, 1.0)
        );
        assert_eq!(r.worst_position, 0.0);
    }

    #[test]
    fn pairing_is_nearest_first_and_one_to_one() {
        // Candidate 0 is within reach of both references; reference 1 is nearer and wins it.
        let reference = [kp(0.0, 0.0, 0), kp(0.6, 0.0, 0)];
        let candidate = [kp(0.45, 0.0, 0)];
        let pairs = pair_keypoints(&reference, &candidate, &CompareOptions::default());
        assert_eq!(pairs, vec![(1, 0)]);
    }

    #[test]
    fn octave_and_radius_are_respected() {
        let reference = [kp(0.0, 0.0, 0), kp(10.0, 0.0, 0x0102_0001)];
        let candidate = [
            kp(0.0, 0.0, 1),
            kp(10.2, 0.0, 0x0103_0001),
            kp(20.0, 0.0, 0),
        ];
        let exact = pair_keypoints(&reference, &candidate, &CompareOptions::default());
        assert!(exact.is_empty());
        let sift = pair_keypoints(
            &reference,
            &candidate,
            &CompareOptions {
                octave: OctaveRule::Low16,
                ..CompareOptions::default()
            },
        );
        assert_eq!(sift, vec![(1, 1)]);
    }

    #[test]
    fn hamming_and_tolerance() {
        let a = Features {
            keypoints: vec![kp(0.0, 0.0, 0), kp(9.0, 9.0, 0)],
            descriptors: binary(&[[0, 0], [0, 0]]),
        };
        let b = Features {
            keypoints: a.keypoints.clone(),
            descriptors: binary(&[[0b111, 0], [0xff, 0xff]]),
        };
        let r = compare(&a, &b, &CompareOptions::default());
        assert_eq!(r.identical, 0.0);
        assert_eq!(r.within_tolerance, 0.5);
        assert_eq!(r.worst_descriptor, 16.0);
    }

    #[test]
    fn float_distance_is_relative_to_reference_norm() {
        let a = Descriptors::Float {
            cols: 2,
            data: vec![3.0, 4.0],
        };
        let b = Descriptors::Float {
            cols: 2,
            data: vec![3.0, 4.1],
        };
        let d = descriptor_distance(&a, 0, &b, 0).unwrap();
        assert!((d - 0.02).abs() < 1e-6, "{d}");
    }

    #[test]
    fn empty_sides() {
        let empty = Features {
            keypoints: vec![],
            descriptors: binary(&[]),
        };
        let r = compare(&empty, &empty, &CompareOptions::default());
        assert_eq!((r.recall, r.precision), (1.0, 1.0));
    }

    #[test]
    fn angles_compare_on_the_circle() {
        assert!((angle_difference(359.9, 0.1) - 0.2).abs() < 1e-4);
    }

    #[test]
    fn every_registry_detector_has_one_rule_and_nothing_else_does() {
        let registry: Vec<&str> = crate::features::registry::REGISTRY
            .iter()
            .map(|d| d.name)
            .collect();
        let ours: Vec<&str> = DETECTOR_OPTIONS.iter().map(|(n, _)| *n).collect();
        assert_eq!(ours, registry);
        assert_eq!(
            compare_options("sift:nfeatures=5").unwrap().octave,
            OctaveRule::Low16
        );
        assert_eq!(compare_options("orb").unwrap(), CompareOptions::default());
        assert!(compare_options("patch").is_err());
    }
}
