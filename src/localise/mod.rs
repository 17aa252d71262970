//! The streaming localiser: camera frames in, a verified place out.
//!
//! # Overview
//! A [`Localiser`] owns a [`Map`] and answers one frame at a time
//! ([`Localiser::push`]), in five stages, each timed ([`FixTimes`]):
//! 1. **extract**: the map's detector on the frame;
//! 2. **VLAD**: encode with the map's dictionary;
//! 3. **search**: the `candidates` nearest references (VLAD distance);
//! 4. **sequence** (`sequence ≥ 2`): re-rank the candidates by the evidence
//!    of the last `L` frames (the [`sequence`](Velocity) submodule: SeqSLAM
//!    trajectories through the distance matrix, online);
//! 5. **verify** (`verify ≥ 1`): for the first `K` candidates, match the
//!    frame's descriptors with the keypoints the map keeps for the
//!    reference ([`crate::geometry::Matcher`]) and estimate a homography (or
//!    a fundamental matrix) by RANSAC; the place is the candidate with the
//!    most inliers (ties: the earlier one). RANSAC runs on the candidates
//!    in the order of decreasing putative matches and stops at the first
//!    that cannot win (its matches fewer than the best's inliers), which
//!    changes no fix. With [`LocaliserParams::first_confident`] the place is
//!    instead the first candidate (in the search's or the sequence's order)
//!    whose fix is confident, and verification stops there.
//!
//! # Confidence
//! With verification, the confidence is a-contrario (Moisan & Stival,
//! "A probabilistic criterion to detect rigid point matches between two
//! images", IJCV 2004): if the `n` putative matches were random, each would
//! fall within RANSAC's threshold `t` of a model's prediction with
//! probability `p = π t² / A` (`A` the frame's area in pixels), so beyond a
//! minimal sample of `m` the inlier count would follow `Binomial(n − m, p)`.
//! The number of false alarms of `I` inliers is
//! `NFA = iterations · P[Binomial(n − m, p) ≥ I − m]` (one test per RANSAC
//! model), and the confidence is `max(0, 1 − NFA)`: a threshold `c` admits
//! a match whose inlier count random matches would reach less than `1 − c`
//! times in the RANSAC run. The probability uses `libm::lgamma`, so it is
//! the same on every platform. The frame is **confident** when the
//! confidence is ≥ [`LocaliserParams::min_confidence`] (default 0.99).
//! Without verification there are no inliers; the confidence is then the
//! VLAD margin `1 − d₁/d₂` of the two nearest candidates, which ranks
//! frames but is not calibrated, and no frame is confident.
//!
//! # Memory
//! Built once in [`Localiser::new`]: the sequence window (`L × N` floats),
//! the matcher's and RANSAC's scratch. After warm-up `push` holds no heap
//! memory that grows with the number of frames (`tests/localise_alloc.rs`
//! counts it with a counting allocator over 10,000 frames): per-frame
//! buffers are freed before `push` returns, or reused.
//!
//! # Example
//! ```
//! use vpr::dataset::{synthetic::TrainingSource, ImageSource, MemorySource};
//! use vpr::localise::{Localiser, LocaliserParams};
//! use vpr::map::{train_vocabulary, Map, MapParams};
//!
//! let detector = vpr::features::detector("orb:nfeatures=300")?;
//! let params = MapParams { words: 16, ..MapParams::for_detector(&detector.spec())? };
//! let photos = TrainingSource;
//! let vocab = train_vocabulary(&params, detector.as_ref(), &photos)?;
//! let refs = MemorySource {
//!     images: (0..6).map(|i| Ok((photos.name(i), photos.load(i)?))).collect::<vpr::Result<_>>()?,
//! };
//! // Keep 200 keypoints per reference for verification.
//! let map = Map::build_verified(&params, vocab, detector.as_ref(), &refs, 200)?;
//! let mut localiser = Localiser::new(map, LocaliserParams { verify: 3, ..Default::default() })?;
//! let fix = localiser.push(&refs.images[4].1)?;
//! assert_eq!(fix.place, Some(4));
//! assert!(fix.confident && fix.inliers >= 100);
//! # Ok::<(), vpr::Error>(())
//! ```

mod sequence;

pub use sequence::Velocity;

use crate::error::{Error, Result};
use crate::features::{Detector, Features};
use crate::geometry::{DescriptorView, Match, MatchParams, Matcher, Ransac, RansacParams};
use crate::image::GrayImage;
use crate::map::Map;
use sequence::Sequence;
use std::time::Instant;

/// Parameters of a [`Localiser`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocaliserParams {
    /// References kept from the VLAD search per frame, `M` (≥ 1; capped at
    /// the map's size). Default 20.
    pub candidates: usize,
    /// Candidates verified geometrically, `K` (0 = off; ≤ `candidates`).
    /// Needs a map with verification data. Default 0.
    pub verify: usize,
    /// Frames of the sequence window, `L` (0 or 1 = off). Default 0.
    pub sequence: usize,
    /// Velocities of the sequence trajectories. Default [`Velocity::default`].
    pub velocity: Velocity,
    /// Descriptor matching. Default [`MatchParams::default`].
    pub matching: MatchParams,
    /// RANSAC. Default [`RansacParams::default`] (homography, 3 px).
    pub ransac: RansacParams,
    /// Confidence at and above which a fix is confident, in [0, 1].
    /// Default 0.99.
    pub min_confidence: f64,
    /// Verification as a check rather than a re-ranking: verify the
    /// candidates in order and take the first confident one (stopping
    /// there); only when none is confident, the one with the most inliers.
    /// Default `false` (the most inliers among the first `K`).
    pub first_confident: bool,
}

impl Default for LocaliserParams {
    fn default() -> Self {
        LocaliserParams {
            candidates: 20,
            verify: 0,
            sequence: 0,
            velocity: Velocity::default(),
            matching: MatchParams::default(),
            ransac: RansacParams::default(),
            min_confidence: 0.99,
            first_confident: false,
        }
    }
}

/// Time spent in each stage of one frame, in milliseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FixTimes {
    /// Feature extraction.
    pub extract_ms: f64,
    /// VLAD encoding (and PCA of a compact map).
    pub vlad_ms: f64,
    /// k-NN search.
    pub search_ms: f64,
    /// Descriptor matching and RANSAC of the verified candidates.
    pub verify_ms: f64,
    /// Sequence scoring.
    pub sequence_ms: f64,
}

impl FixTimes {
    /// The sum of the stages.
    pub fn total_ms(&self) -> f64 {
        self.extract_ms + self.vlad_ms + self.search_ms + self.verify_ms + self.sequence_ms
    }
}

/// The localiser's answer for one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fix {
    /// Index of the frame in the stream (0 for the first pushed).
    pub frame: u64,
    /// The best reference ([`Map::names`] names it); `None` when the frame
    /// has no descriptor.
    pub place: Option<usize>,
    /// Its VLAD distance to the frame.
    pub distance: f32,
    /// RANSAC inliers of the place (0 without verification).
    pub inliers: usize,
    /// Confidence in [0, 1] (see the module docs).
    pub confidence: f64,
    /// The place's sequence score (mean VLAD distance along its best
    /// trajectory), when sequence matching is on.
    pub sequence_score: Option<f32>,
    /// Whether the fix is a confident match.
    pub confident: bool,
    /// Keypoints extracted from the frame.
    pub keypoints: usize,
    /// Time per stage.
    pub timing: FixTimes,
}

/// A streaming localiser over one map (see the module docs).
pub struct Localiser {
    map: Map,
    detector: Box<dyn Detector>,
    params: LocaliserParams,
    sequence: Option<Sequence>,
    matcher: Matcher,
    ransac: Ransac,
    matches: Vec<Match>,
    src: Vec<[f64; 2]>,
    dst: Vec<[f64; 2]>,
    /// Per verified candidate: its rank, and the start and length of its
    /// pairs in `src`/`dst`.
    spans: Vec<(usize, usize, usize)>,
    /// Candidates of the current frame: reference, VLAD distance, sequence score.
    candidates: Vec<(usize, f32, f32)>,
    frames: u64,
}

fn millis(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

/// `log P[Binomial(n, p) ≥ k]`, summed from the largest term down.
fn log_binomial_tail(n: usize, k: usize, p: f64) -> f64 {
    if k == 0 {
        return 0.0;
    }
    if k > n {
        return f64::NEG_INFINITY;
    }
    let (lp, lq) = (libm::log(p), libm::log1p(-p));
    let lgn = libm::lgamma(n as f64 + 1.0);
    let term = |i: usize| {
        lgn - libm::lgamma(i as f64 + 1.0) - libm::lgamma((n - i) as f64 + 1.0)
            + i as f64 * lp
            + (n - i) as f64 * lq
    };
    let first = term(k);
    let mut sum = 0.0;
    for i in k..=n {
        sum += libm::exp(term(i) - first);
    }
    first + libm::log(sum)
}

/// The a-contrario confidence of `inliers` among `matches` putative
/// matches, for a RANSAC run of `iterations` models of sample size
/// `sample`, threshold `threshold` px, on a frame of `area` px².
#[doc(hidden)]
pub fn confidence(
    inliers: usize,
    matches: usize,
    sample: usize,
    iterations: usize,
    threshold: f64,
    area: f64,
) -> f64 {
    if inliers <= sample || matches <= sample {
        return 0.0;
    }
    let p = (std::f64::consts::PI * threshold * threshold / area).min(0.5);
    let log_nfa = libm::log(iterations.max(1) as f64)
        + log_binomial_tail(matches - sample, inliers - sample, p);
    (1.0 - libm::exp(log_nfa)).max(0.0)
}

impl Localiser {
    /// A localiser over `map` with `params`. Fails if a parameter is out of
    /// range, or verification is asked of a map without verification data.
    pub fn new(map: Map, params: LocaliserParams) -> Result<Localiser> {
        if params.candidates == 0 || params.verify > params.candidates {
            return Err(Error::invalid(format!(
                "the localiser needs candidates ≥ 1 and verify ≤ candidates (got {}, {})",
                params.candidates, params.verify
            )));
        }
        if !(0.0..=1.0).contains(&params.min_confidence) {
            return Err(Error::invalid(format!(
                "min_confidence must be in [0, 1] (got {})",
                params.min_confidence
            )));
        }
        if params.verify > 0 && map.verification().is_none() {
            return Err(Error::invalid(
                "the map has no verification data, so it cannot verify candidates; rebuild it \
                 with `vpr map … --verify-keypoints N` (or `Map::build_verified`), or localise \
                 without --verify",
            ));
        }
        let detector = map.detector()?;
        let candidates = params.candidates.min(map.len());
        let sequence = (params.sequence >= 2)
            .then(|| Sequence::new(params.sequence, map.len(), candidates, params.velocity))
            .transpose()?;
        Ok(Localiser {
            detector,
            sequence,
            matcher: Matcher::new(params.matching)?,
            ransac: Ransac::new(params.ransac)?,
            matches: Vec::new(),
            src: Vec::new(),
            dst: Vec::new(),
            spans: Vec::with_capacity(params.verify),
            candidates: Vec::with_capacity(candidates),
            params: LocaliserParams {
                candidates,
                ..params
            },
            map,
            frames: 0,
        })
    }

    /// The map.
    pub fn map(&self) -> &Map {
        &self.map
    }

    /// The parameters (`candidates` capped at the map's size).
    pub fn params(&self) -> &LocaliserParams {
        &self.params
    }

    /// The candidates of the last frame and their VLAD distances, in the
    /// localiser's order: the search's, or the sequence score's when
    /// sequence matching is on (verification picks the place among the
    /// first `K` but does not reorder them).
    pub fn candidates(&self) -> impl Iterator<Item = (usize, f32)> + '_ {
        self.candidates.iter().map(|c| (c.0, c.1))
    }

    /// Heap bytes of the localiser's own state (the map's are
    /// [`Map::heap_bytes`]).
    pub fn state_bytes(&self) -> usize {
        self.sequence.as_ref().map_or(0, Sequence::heap_bytes)
            + 24 * self.candidates.capacity()
            + 12 * self.matches.capacity()
            + 16 * (self.src.capacity() + self.dst.capacity())
            + 24 * self.spans.capacity()
    }

    /// Localises the next frame of the stream. Fails (the frame is not
    /// counted) if the detector or the encoding fails on it.
    pub fn push(&mut self, image: &GrayImage) -> Result<Fix> {
        let t = Instant::now();
        let features = self.detector.detect_and_compute(image)?;
        let extract_ms = millis(t);
        let mut fix = self.push_features(&features, (image.width(), image.height()))?;
        fix.timing.extract_ms = extract_ms;
        Ok(fix)
    }

    /// Localises the next frame from its `features` (extracted by the map's
    /// detector from a frame of `size` = (width, height) pixels): [`push`]
    /// without the extraction, whose time is then 0. Several localisers
    /// (settings) can so share one extraction per frame, as the evaluation
    /// of the steps does.
    ///
    /// [`push`]: Localiser::push
    pub fn push_features(&mut self, features: &Features, size: (usize, usize)) -> Result<Fix> {
        let loc = self
            .map
            .query_descriptors(&features.descriptors, self.params.candidates)?;
        let frame = self.frames;
        self.frames += 1;
        let mut timing = FixTimes {
            vlad_ms: loc.timing.vlad_ms,
            search_ms: loc.timing.search_ms,
            ..FixTimes::default()
        };
        self.candidates.clear();
        self.candidates
            .extend(loc.ranked.iter().map(|r| (r.index, r.distance, f32::NAN)));
        drop(loc);
        let t = Instant::now();
        if let Some(seq) = &mut self.sequence {
            seq.push(self.candidates.iter().map(|c| (c.0, c.1)));
            for c in self.candidates.iter_mut() {
                c.2 = seq.score(c.0);
            }
            // Stable: equal scores keep the VLAD order.
            self.candidates.sort_by(|a, b| a.2.total_cmp(&b.2));
        }
        timing.sequence_ms = millis(t);
        let mut fix = Fix {
            frame,
            place: None,
            distance: f32::NAN,
            inliers: 0,
            confidence: 0.0,
            sequence_score: None,
            confident: false,
            keypoints: features.keypoints.len(),
            timing,
        };
        let Some(&(first, d, s)) = self.candidates.first() else {
            return Ok(fix);
        };
        if features.descriptors.rows() == 0 {
            return Ok(fix);
        }
        (fix.place, fix.distance) = (Some(first), d);
        fix.sequence_score = self.sequence.is_some().then_some(s);
        if let Some(&(_, d2, _)) = self.candidates.get(1) {
            if d2 > 0.0 {
                fix.confidence = f64::from(1.0 - d / d2).clamp(0.0, 1.0);
            }
        }
        if self.params.verify > 0 {
            let t = Instant::now();
            let area = (size.0 * size.1) as f64;
            let k_max = self.params.verify.min(self.candidates.len());
            let best = if self.params.first_confident {
                self.verify_first_confident(features, k_max, area)?
            } else {
                self.verify_most_inliers(features, k_max, area)?
            };
            let (inliers, conf, k) = best;
            let (place, d, s) = self.candidates[k];
            fix.place = Some(place);
            fix.distance = d;
            fix.sequence_score = self.sequence.is_some().then_some(s);
            fix.inliers = inliers;
            fix.confidence = conf;
            fix.confident = conf >= self.params.min_confidence;
            fix.timing.verify_ms = millis(t);
        }
        Ok(fix)
    }

    /// The first of the first `k_max` candidates, in order, whose fix is
    /// confident, else the one with the most inliers (ties: the earlier):
    /// `(inliers, confidence, candidate)`.
    fn verify_first_confident(
        &mut self,
        features: &Features,
        k_max: usize,
        area: f64,
    ) -> Result<(usize, f64, usize)> {
        let mut best = (0usize, 0.0f64, 0usize);
        for k in 0..k_max {
            // A candidate with fewer inliers than the best may still be
            // the first confident one: every candidate gets RANSAC.
            self.spans.clear();
            self.src.clear();
            self.dst.clear();
            self.collect_matches(features, k)?;
            let (inliers, conf) = self.estimate(0, area)?;
            let accepted = conf >= self.params.min_confidence;
            if inliers > best.0 || accepted {
                best = (inliers, conf, k);
            }
            if accepted {
                break;
            }
        }
        Ok(best)
    }

    /// The candidate with the most inliers among the first `k_max` (ties:
    /// the earlier; none with an inlier: the first), `(inliers, confidence,
    /// candidate)`. Every candidate is matched first; RANSAC then runs in
    /// the order of decreasing putative matches (ties: the earlier
    /// candidate), and stops at the first candidate that cannot win: its
    /// inliers (a subset of its matches) would be fewer than the best's, or
    /// as many with a later candidate. Each candidate's RANSAC is seeded
    /// alike, so its result does not depend on the order, and the place is
    /// the one the search order gives; the right place, whose matches are
    /// usually the most, so comes first and spares RANSAC on the wrong
    /// ones, which run to its iteration cap.
    fn verify_most_inliers(
        &mut self,
        features: &Features,
        k_max: usize,
        area: f64,
    ) -> Result<(usize, f64, usize)> {
        self.spans.clear();
        self.src.clear();
        self.dst.clear();
        for k in 0..k_max {
            self.collect_matches(features, k)?;
        }
        // Stable: equal match counts keep the search order.
        self.spans.sort_by_key(|s| std::cmp::Reverse(s.2));
        let mut best = (0usize, 0.0f64, 0usize);
        for s in 0..self.spans.len() {
            let (k, _, matches) = self.spans[s];
            if matches < best.0 || (matches == best.0 && best.0 > 0 && k > best.2) {
                break;
            }
            let (inliers, conf) = self.estimate(s, area)?;
            if inliers > best.0 || (inliers == best.0 && inliers > 0 && k < best.2) {
                best = (inliers, conf, k);
            }
        }
        Ok(best)
    }

    /// Matches the frame's `features` against candidate `k`'s reference and
    /// appends the putative pairs' points to `src`/`dst` and their span to
    /// `spans`.
    fn collect_matches(&mut self, features: &Features, k: usize) -> Result<()> {
        let start = self.src.len();
        if let Some(data) = self.map.verification() {
            let r = self.candidates[k].0;
            let points = data.points(r);
            self.matcher.match_into(
                DescriptorView::from(&features.descriptors),
                data.descriptors(r),
                &mut self.matches,
            )?;
            for m in &self.matches {
                let q = &features.keypoints[m.query as usize];
                let p = points[m.reference as usize];
                self.src.push([f64::from(q.x), f64::from(q.y)]);
                self.dst.push([f64::from(p[0]), f64::from(p[1])]);
            }
        }
        self.spans.push((k, start, self.src.len() - start));
        Ok(())
    }

    /// Inliers and confidence of the pairs of `spans[s]`.
    fn estimate(&mut self, s: usize, area: f64) -> Result<(usize, f64)> {
        let (_, start, matches) = self.spans[s];
        let range = start..start + matches;
        let Some(e) = self
            .ransac
            .estimate(&self.src[range.clone()], &self.dst[range])?
        else {
            return Ok((0, 0.0));
        };
        let rp = self.ransac.params();
        let c = confidence(
            e.inliers,
            matches,
            rp.model.sample_size(),
            e.iterations,
            rp.threshold,
            area,
        );
        Ok((e.inliers, c))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The naive twin of the binomial tail: the sum of the terms, each a
    /// product of exact binomial coefficients.
    fn tail_naive(n: usize, k: usize, p: f64) -> f64 {
        let mut c = 1.0f64;
        let mut sum = 0.0;
        for i in 0..=n {
            if i >= k {
                sum += c * p.powi(i as i32) * (1.0 - p).powi((n - i) as i32);
            }
            c = c * (n - i) as f64 / (i + 1) as f64;
        }
        sum
    }

    #[test]
    fn binomial_tail_equals_the_naive_sum() {
        for (n, k, p) in [
            (10, 3, 0.1),
            (50, 10, 0.01),
            (100, 1, 0.3),
            (30, 30, 0.5),
            (60, 0, 0.2),
        ] {
            let a = libm::exp(log_binomial_tail(n, k, p));
            let b = tail_naive(n, k, p);
            assert!((a - b).abs() <= 1e-12 + 1e-9 * b, "{n} {k} {p}: {a} {b}");
        }
        assert_eq!(log_binomial_tail(5, 6, 0.5), f64::NEG_INFINITY);
    }

    #[test]
    fn confidence_rises_with_inliers() {
        let area = 752.0 * 480.0;
        let c = |i| confidence(i, 200, 4, 100, 3.0, area);
        assert_eq!(c(4), 0.0);
        assert!(c(5) < 0.5, "{}", c(5));
        assert!(c(8) > 0.99, "{}", c(8));
        assert!((5..40).all(|i| c(i) <= c(i + 1)));
    }
}
