//! RANSAC over putative correspondences, deterministic from a seed.
//!
//! # Algorithm
//! Fischler & Bolles (1981), as OpenCV's `RANSACPointSetRegistrator`
//! (`modules/calib3d/src/ptsetreg.cpp`, 4.10) runs it:
//! 1. draw a minimal sample (4 pairs for a homography, 8 for a fundamental
//!    matrix) of distinct indices; redraw up to [`MAX_ATTEMPTS`] times while
//!    the model's `check_sample` refuses it;
//! 2. fit the model to it and count the pairs whose error (squared
//!    pixels) is ≤ `threshold²`;
//! 3. keep the model with the most inliers (ties: the first found) and
//!    lower the iteration budget to OpenCV's `RANSACUpdateNumIters`:
//!    `⌈log(1 − confidence) / log(1 − (1 − ε)ᵐ)⌉`, `ε` the outlier ratio of
//!    the best model, `m` the sample size;
//! 4. refit on the best model's inliers and recount, while that adds
//!    inliers (at most [`REFITS`] times) — our least-squares step where
//!    OpenCV refines by Levenberg–Marquardt.
//!
//! # Determinism
//! Samples come from ChaCha8 seeded with [`RansacParams::seed`], drawn as
//! `u32` (a `usize` range would draw differently on 32-bit targets), so the
//! model and its inliers are the same on every platform and thread count.

use super::{fundamental, homography};
use crate::error::{Error, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Redraws of a refused sample before the iteration is given up, OpenCV's
/// `maxAttempts`.
pub const MAX_ATTEMPTS: usize = 300;
/// Least-squares refits on the inliers after sampling.
pub const REFITS: usize = 3;

/// The geometric model RANSAC estimates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Model {
    /// A plane-induced homography (a downward or planar view), 4-point DLT.
    #[default]
    Homography,
    /// A fundamental matrix (a general 3-D scene), 8-point algorithm.
    Fundamental,
}

impl Model {
    /// Correspondences in a minimal sample.
    pub fn sample_size(self) -> usize {
        match self {
            Model::Homography => homography::SAMPLE,
            Model::Fundamental => fundamental::SAMPLE,
        }
    }

    fn fit(self, src: &[[f64; 2]], dst: &[[f64; 2]], idx: &[usize]) -> Option<[f64; 9]> {
        match self {
            Model::Homography => homography::fit(src, dst, idx),
            Model::Fundamental => fundamental::fit(src, dst, idx),
        }
    }

    fn error(self, m: &[f64; 9], s: [f64; 2], d: [f64; 2]) -> f64 {
        match self {
            Model::Homography => homography::error(m, s, d),
            Model::Fundamental => fundamental::error(m, s, d),
        }
    }

    fn check_sample(self, src: &[[f64; 2]], dst: &[[f64; 2]], idx: &[usize]) -> bool {
        match self {
            Model::Homography => homography::check_sample(src, dst, idx),
            Model::Fundamental => true,
        }
    }
}

/// Parameters of [`Ransac`]. The defaults are `findHomography`'s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RansacParams {
    /// The model. Default [`Model::Homography`].
    pub model: Model,
    /// Inlier threshold in pixels (> 0), OpenCV's `ransacReprojThreshold`.
    /// Default 3.
    pub threshold: f64,
    /// Probability that the result is outlier-free, in (0, 1). Default 0.995.
    pub confidence: f64,
    /// Most iterations (≥ 1), OpenCV's `maxIters`. Default 2000.
    pub max_iters: usize,
    /// Seed of the sampler. Default 0.
    pub seed: u64,
}

impl Default for RansacParams {
    fn default() -> Self {
        RansacParams {
            model: Model::Homography,
            threshold: 3.0,
            confidence: 0.995,
            max_iters: 2000,
            seed: 0,
        }
    }
}

impl RansacParams {
    /// Fails unless every field is in its range.
    pub fn check(&self) -> Result<()> {
        if !(self.threshold > 0.0
            && self.threshold.is_finite()
            && self.confidence > 0.0
            && self.confidence < 1.0
            && self.max_iters > 0)
        {
            return Err(Error::invalid(format!(
                "RANSAC needs threshold > 0, 0 < confidence < 1 and max_iters ≥ 1 \
                 (got {}, {}, {})",
                self.threshold, self.confidence, self.max_iters
            )));
        }
        Ok(())
    }
}

/// OpenCV's `RANSACUpdateNumIters`.
pub(crate) fn update_iters(confidence: f64, outliers: f64, sample: usize, max: usize) -> usize {
    let num = (1.0 - confidence).max(f64::MIN_POSITIVE);
    let denom = 1.0 - libm::pow(1.0 - outliers, sample as f64);
    if denom < f64::MIN_POSITIVE {
        return 0;
    }
    let (num, denom) = (libm::log(num), libm::log(denom));
    if denom >= 0.0 || -num >= max as f64 * -denom {
        max
    } else {
        libm::round(num / denom) as usize
    }
}

/// The result of [`Ransac::estimate`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// The model, row-major 3 × 3, scaled so its last entry is 1 (a
    /// fundamental matrix with `F₃₃ ≈ 0` is left unscaled).
    pub model: [f64; 9],
    /// Number of inliers ([`Ransac::inliers`] lists them).
    pub inliers: usize,
    /// Iterations run.
    pub iterations: usize,
}

/// A RANSAC estimator with reusable scratch (`Send`; one per thread).
#[derive(Clone, Debug)]
pub struct Ransac {
    params: RansacParams,
    sample: Vec<usize>,
    trial: Vec<usize>,
    inliers: Vec<usize>,
}

impl Ransac {
    /// An estimator with `params` (checked).
    pub fn new(params: RansacParams) -> Result<Ransac> {
        params.check()?;
        Ok(Ransac {
            params,
            sample: Vec::new(),
            trial: Vec::new(),
            inliers: Vec::new(),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &RansacParams {
        &self.params
    }

    /// Indices of the inliers of the last successful [`Ransac::estimate`],
    /// increasing.
    pub fn inliers(&self) -> &[usize] {
        &self.inliers
    }

    /// The pairs within the threshold of `m`, listed in `trial`, if they
    /// are more than `floor`. The count stops (`None`) as soon as the
    /// outliers leave no room to exceed `floor`: such a model is never
    /// kept, so stopping changes no result.
    fn count(
        &mut self,
        m: &[f64; 9],
        src: &[[f64; 2]],
        dst: &[[f64; 2]],
        floor: Option<usize>,
    ) -> Option<usize> {
        let t2 = self.params.threshold * self.params.threshold;
        let room = floor.map_or(usize::MAX, |f| src.len().saturating_sub(f));
        let mut outliers = 0;
        self.trial.clear();
        for (i, (s, d)) in src.iter().zip(dst).enumerate() {
            // NaN errors (a point on the line at infinity) are outliers.
            if self.params.model.error(m, *s, *d) <= t2 {
                self.trial.push(i);
            } else {
                outliers += 1;
                if outliers >= room {
                    return None;
                }
            }
        }
        let count = self.trial.len();
        floor.is_none_or(|f| count > f).then_some(count)
    }

    /// Estimates the model mapping `src[i]` to `dst[i]`. `None` when there
    /// are fewer pairs than a sample, or no sample gives a model. Fails if
    /// the two slices differ in length.
    pub fn estimate(&mut self, src: &[[f64; 2]], dst: &[[f64; 2]]) -> Result<Option<Estimate>> {
        if src.len() != dst.len() {
            return Err(Error::invalid(format!(
                "RANSAC got {} source and {} destination points",
                src.len(),
                dst.len()
            )));
        }
        self.inliers.clear();
        let model = self.params.model;
        let m = model.sample_size();
        let n = src.len();
        if n < m || u32::try_from(n).is_err() {
            return Ok(None);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(self.params.seed);
        let mut budget = self.params.max_iters;
        let mut best: Option<([f64; 9], usize)> = None;
        let mut iter = 0;
        while iter < budget {
            iter += 1;
            let mut drawn = false;
            for _ in 0..MAX_ATTEMPTS {
                self.sample.clear();
                while self.sample.len() < m {
                    let i = rng.gen_range(0..n as u32) as usize;
                    if !self.sample.contains(&i) {
                        self.sample.push(i);
                    }
                }
                if model.check_sample(src, dst, &self.sample) {
                    drawn = true;
                    break;
                }
            }
            if !drawn {
                break;
            }
            let sample = std::mem::take(&mut self.sample);
            let fitted = model.fit(src, dst, &sample);
            self.sample = sample;
            let Some(h) = fitted else { continue };
            if let Some(count) = self.count(&h, src, dst, best.map(|(_, b)| b)) {
                best = Some((h, count));
                std::mem::swap(&mut self.inliers, &mut self.trial);
                let outliers = (n - count) as f64 / n as f64;
                budget = update_iters(self.params.confidence, outliers, m, budget);
            }
        }
        let Some((mut h, mut count)) = best else {
            return Ok(None);
        };
        for _ in 0..REFITS {
            let inliers = std::mem::take(&mut self.inliers);
            let refit = model.fit(src, dst, &inliers);
            self.inliers = inliers;
            let Some(r) = refit else { break };
            let Some(c) = self.count(&r, src, dst, Some(count)) else {
                break;
            };
            (h, count) = (r, c);
            std::mem::swap(&mut self.inliers, &mut self.trial);
        }
        Ok(Some(Estimate {
            model: h,
            inliers: count,
            iterations: iter,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::super::homography::tests::{apply, random_h};
    use super::*;
    use proptest::prelude::*;

    /// `n` correspondences of which the first `good` follow `h` (plus noise
    /// below 0.5 px) and the rest are far off; scattered by a fixed LCG.
    fn pairs(h: &[f64; 9], n: usize, good: usize, seed: u64) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
        let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut a = Vec::new();
        let mut b = Vec::new();
        for i in 0..n {
            let p = [next() * 640.0, next() * 480.0];
            let q = apply(h, p);
            let q = if i < good {
                [q[0] + next() - 0.5, q[1] + next() - 0.5]
            } else {
                [q[0] + 40.0 + 200.0 * next(), q[1] - 40.0 - 200.0 * next()]
            };
            a.push(p);
            b.push(q);
        }
        (a, b)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        /// Against the naive twin, the exhaustive count over the true
        /// model: RANSAC finds every true inlier and no outlier.
        #[test]
        fn homography_ransac_finds_the_planted_inliers(
            v in prop::collection::vec(-1.0f64..1.0, 10),
            good in 20usize..60,
            bad in 0usize..60,
            seed in any::<u64>(),
        ) {
            let h = random_h(&v);
            let (a, b) = pairs(&h, good + bad, good, seed);
            let mut r = Ransac::new(RansacParams { seed, ..RansacParams::default() }).unwrap();
            let e = r.estimate(&a, &b).unwrap().unwrap();
            let truth: Vec<usize> = (0..good + bad)
                .filter(|&i| homography::error(&h, a[i], b[i]) <= 9.0)
                .collect();
            prop_assert_eq!(r.inliers(), &truth[..]);
            prop_assert_eq!(e.inliers, truth.len());
        }
    }

    #[test]
    fn fundamental_ransac_separates_outliers() {
        let pts: Vec<f64> = (0..3 * 80)
            .map(|i| ((i * 37 % 101) as f64) / 101.0)
            .collect();
        let (a, mut b) = fundamental::tests::two_views(&pts, 0.1, [0.6, 0.05, 0.1]);
        for q in b.iter_mut().skip(60) {
            q[0] += 60.0;
            q[1] -= 45.0;
        }
        let mut r = Ransac::new(RansacParams {
            model: Model::Fundamental,
            ..RansacParams::default()
        })
        .unwrap();
        let e = r.estimate(&a, &b).unwrap().unwrap();
        assert!(r
            .inliers()
            .iter()
            .take(60)
            .eq((0..60).collect::<Vec<_>>().iter()));
        assert!(e.inliers >= 60 && e.inliers <= 62, "{}", e.inliers);
    }

    #[test]
    fn same_seed_same_answer_and_small_inputs() {
        let h = random_h(&[0.1; 10]);
        let (a, b) = pairs(&h, 50, 25, 7);
        let run = || {
            let mut r = Ransac::new(RansacParams::default()).unwrap();
            (r.estimate(&a, &b).unwrap(), r.inliers().to_vec())
        };
        assert_eq!(run(), run());
        let mut r = Ransac::new(RansacParams::default()).unwrap();
        assert_eq!(r.estimate(&a[..3], &b[..3]).unwrap(), None);
        assert!(r.estimate(&a[..3], &b[..4]).is_err());
        assert!(Ransac::new(RansacParams {
            threshold: 0.0,
            ..RansacParams::default()
        })
        .is_err());
    }

    #[test]
    fn iteration_budget_is_opencvs() {
        // 50 % outliers, 4-point samples, 0.995: log(0.005)/log(1 − 1/16) = 82.
        assert_eq!(update_iters(0.995, 0.5, 4, 2000), 82);
        assert_eq!(update_iters(0.995, 0.0, 4, 2000), 0);
        assert_eq!(update_iters(0.995, 0.99, 4, 2000), 2000);
    }
}
