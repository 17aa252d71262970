//! The localiser's steps evaluated on the pipeline: single-image, with
//! verification, with sequence matching and with both, on the same map and
//! the same extracted frames, as [`QueryRecord`]s that the metrics of
//! `vpr eval` (PR curve, AUC-PR, R@N) score side by side.
//!
//! # Steps
//! 1. Each query image, in sequence order on the [`QueryThread`], is
//!    extracted once with the map's detector (timed).
//! 2. Its features go to one [`Localiser`] per [`Step`] (each with its own
//!    sequence window), through [`Localiser::push_features`].
//! 3. Each fix becomes one record per ground truth: the place first, then
//!    the localiser's other candidates in its order (so R@N looks down the
//!    sequence's re-ranking), up to [`TOP`]; the score of the fix is
//!    - `−distance` of the place (no verification, no sequence: the record
//!      is then the single-image query's, exactly);
//!    - `−sequence score` with sequence matching;
//!    - with verification, the confidence; past its saturation at 1 the
//!      confidence is `1 + inliers`, so confident fixes still rank by their
//!      evidence.
//!
//!    The time recorded is the whole fix: extraction + VLAD + search
//!    (`search_ms` also holds sequence and verification).

use super::{QueryThread, TOP};
use crate::dataset::GroundTruth;
use crate::error::{Error, Result};
use crate::eval::QueryRecord;
use crate::features::Detector;
use crate::localise::{Fix, FixTimes, Localiser, LocaliserParams};
use crate::map::Map;
use crate::source::ImageSource;
use std::time::Instant;

/// One setting of the localiser under evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// Row label: `single`, `+verify`, `+sequence` or `+both`.
    pub name: String,
    /// Its parameters.
    pub params: LocaliserParams,
}

impl Step {
    /// The steps that `verify` (K) and `sequence` (L) enable, in order:
    /// `single`, then `+verify` (K ≥ 1), `+sequence` (L ≥ 2), `+both`
    /// (both); other parameters default.
    pub fn ladder(verify: usize, sequence: usize) -> Vec<Step> {
        let step = |name: &str, verify, sequence| Step {
            name: name.to_string(),
            params: LocaliserParams {
                verify,
                sequence,
                ..LocaliserParams::default()
            },
        };
        let (v, s) = (verify >= 1, sequence >= 2);
        let mut steps = vec![step("single", 0, 0)];
        if v {
            steps.push(step("+verify", verify, 0));
        }
        if s {
            steps.push(step("+sequence", 0, sequence));
        }
        if v && s {
            steps.push(step("+both", verify, sequence));
        }
        steps
    }
}

/// One step's answers on one query sequence.
#[derive(Clone, Debug)]
pub struct StepRun {
    /// The step's name.
    pub step: String,
    /// `records[t][q]`: query `q`'s record under ground truth `t`.
    pub records: Vec<Vec<QueryRecord>>,
    /// Whether each query's fix was confident.
    pub confident: Vec<bool>,
    /// Each query's time per stage (extraction included).
    pub times: Vec<FixTimes>,
}

impl StepRun {
    /// Confident fixes and the fraction of them that are correct under
    /// truth `t` (`None` when no fix is confident).
    pub fn confident_precision(&self, t: usize) -> (usize, Option<f64>) {
        let picked: Vec<&QueryRecord> = self.records[t]
            .iter()
            .zip(&self.confident)
            .filter(|(_, &c)| c)
            .map(|(r, _)| r)
            .collect();
        let right = picked
            .iter()
            .filter(|r| r.ranked.first().is_some_and(|b| r.truth.contains(&b.0)))
            .count();
        let n = picked.len();
        (n, (n > 0).then(|| right as f64 / n as f64))
    }
}

/// The score of a fix (see the module docs).
fn score(fix: &Fix, params: &LocaliserParams) -> f64 {
    if params.verify > 0 {
        if fix.confidence >= 1.0 {
            1.0 + fix.inliers as f64
        } else {
            fix.confidence
        }
    } else if let Some(s) = fix.sequence_score {
        -f64::from(s)
    } else {
        -f64::from(fix.distance)
    }
}

impl QueryThread {
    /// Localises every image of `images` in order with one fresh
    /// [`Localiser`] over `map` per step of `steps` (see the module docs),
    /// recording each fix under each of `truths` (`truths[t].matches[i]`:
    /// the correct references of image `i`). Fails if a truth does not
    /// cover every image, or an image cannot be loaded or localised.
    pub fn localise_steps(
        &self,
        map: &Map,
        detector: &dyn Detector,
        images: &dyn ImageSource,
        truths: &[&GroundTruth],
        steps: &[Step],
        what: &str,
    ) -> Result<Vec<StepRun>> {
        if let Some(t) = truths.iter().find(|t| t.matches.len() != images.len()) {
            return Err(Error::invalid(format!(
                "ground truth for {} queries, {} query images",
                t.matches.len(),
                images.len()
            )));
        }
        let mut localisers = steps
            .iter()
            .map(|s| Localiser::new(map.clone(), s.params))
            .collect::<Result<Vec<_>>>()?;
        let mut runs: Vec<StepRun> = steps
            .iter()
            .map(|s| StepRun {
                step: s.name.clone(),
                records: vec![Vec::with_capacity(images.len()); truths.len()],
                confident: Vec::with_capacity(images.len()),
                times: Vec::with_capacity(images.len()),
            })
            .collect();
        self.run(images.len(), what, |i| {
            let image = images.load(i)?;
            let t = Instant::now();
            let features = detector
                .detect_and_compute(&image)
                .map_err(|e| e.context(images.name(i)))?;
            let extract_ms = t.elapsed().as_secs_f64() * 1e3;
            let size = (image.width(), image.height());
            for ((localiser, run), step) in localisers.iter_mut().zip(&mut runs).zip(steps) {
                let fix = localiser
                    .push_features(&features, size)
                    .map_err(|e| e.context(images.name(i)))?;
                let mut ranked: Vec<(usize, f32)> = Vec::with_capacity(TOP);
                if let Some(place) = fix.place {
                    ranked.push((place, fix.distance));
                    ranked.extend(
                        localiser
                            .candidates()
                            .filter(|c| c.0 != place)
                            .take(TOP - 1),
                    );
                }
                let tm = &fix.timing;
                for (records, truth) in run.records.iter_mut().zip(truths) {
                    records.push(QueryRecord {
                        query: images.name(i),
                        ranked: ranked.clone(),
                        truth: truth.matches[i].clone(),
                        empty: fix.place.is_none(),
                        keypoints: fix.keypoints,
                        extract_ms,
                        vlad_ms: tm.vlad_ms,
                        search_ms: tm.search_ms + tm.sequence_ms + tm.verify_ms,
                        score: Some(score(&fix, &step.params)),
                    });
                }
                run.confident.push(fix.confident);
                run.times.push(FixTimes {
                    extract_ms,
                    ..fix.timing
                });
            }
            Ok(())
        })?;
        Ok(runs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::synthetic::{self, SyntheticParams};
    use crate::eval::metrics;
    use crate::map::MapParams;

    #[test]
    fn the_ladder_names_the_enabled_steps() {
        let names =
            |v, s| -> Vec<String> { Step::ladder(v, s).into_iter().map(|s| s.name).collect() };
        assert_eq!(names(0, 0), ["single"]);
        assert_eq!(names(3, 1), ["single", "+verify"]);
        assert_eq!(names(0, 4), ["single", "+sequence"]);
        assert_eq!(names(3, 4), ["single", "+verify", "+sequence", "+both"]);
    }

    /// The single step's records rank as the single-image query's, and the
    /// steps with verification answer with verified places.
    #[test]
    fn the_single_step_is_the_single_image_query() {
        let small = SyntheticParams {
            frames: 8,
            query_angles_deg: vec![15.0],
            half_size: true,
            supersample: 1,
            ..SyntheticParams::default()
        };
        let data = synthetic::dataset("tiny", &small).unwrap();
        let detector = crate::features::detector("orb:nfeatures=200").unwrap();
        let params = MapParams {
            words: 16,
            ..MapParams::for_detector(&detector.spec()).unwrap()
        };
        let vocab =
            crate::map::train_vocabulary(&params, detector.as_ref(), data.training.as_ref())
                .unwrap();
        let map = Map::build_verified(
            &params,
            vocab,
            detector.as_ref(),
            data.reference.as_ref(),
            100,
        )
        .unwrap();
        let seq = &data.queries[0];
        let thread = QueryThread::new().unwrap();
        let picks: Vec<usize> = (0..seq.images.len()).collect();
        let baseline = thread
            .localise(
                &map,
                detector.as_ref(),
                seq.images.as_ref(),
                &picks,
                &seq.ground_truth,
                "q",
            )
            .unwrap();
        let geometric =
            &synthetic::footprint_truths(&small, synthetic::FOOTPRINT_OVERLAP).unwrap()[0];
        let steps = Step::ladder(2, 3);
        let runs = thread
            .localise_steps(
                &map,
                detector.as_ref(),
                seq.images.as_ref(),
                &[&seq.ground_truth, geometric],
                &steps,
                "q",
            )
            .unwrap();
        assert_eq!(runs.len(), 4);
        let single = &runs[0].records[0];
        for (a, b) in single.iter().zip(&baseline) {
            assert_eq!(a.ranked, b.ranked);
            assert_eq!(a.score, Some(-f64::from(b.ranked[0].1)));
        }
        let (m, s) = (metrics::evaluate(&baseline), metrics::evaluate(single));
        assert_eq!((m.auc_pr, m.recall(1)), (s.auc_pr, s.recall(1)));
        assert!(runs[0].confident.iter().all(|&c| !c));
        // The geometric truth of a 15° pass holds the study's window here.
        for (g, t) in geometric.matches.iter().zip(&seq.ground_truth.matches) {
            assert!(t.iter().all(|r| g.contains(r)), "{g:?} {t:?}");
        }
        for run in &runs[1..] {
            assert_eq!(run.records.len(), 2);
            assert!(run.records[1].iter().all(|r| r.ranked.len() <= TOP));
        }
        // Verified fixes on an 8-frame flight are confident and right.
        let (n, precision) = runs[1].confident_precision(1);
        assert!(n >= 6 && precision == Some(1.0), "{n} {precision:?}");
    }
}
