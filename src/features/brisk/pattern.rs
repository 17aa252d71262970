//! The BRISK sampling pattern (`BRISK_Impl::generateKernel`,
//! `brisk.cpp:383–545`): 60 points on 5 concentric rings, their smoothing
//! σ, 64 scales × 1024 rotations, and the short and long point pairs.
//!
//! # Formulas
//! With `f = 0.85·patternScale`, ring `r` has radius
//! `R_r = (float)(f·{0, 2.9, 4.9, 7.4, 10.8}_r)` and `n_r = {1, 10, 14, 15, 20}_r`
//! points at angles `α = num·2π/n_r`. Scale `s` of 64 is
//! `σ_s = (float)2^(s·(float)(log₂30)/64)`, so 64 scales span a factor 30.
//! - Pattern point `(s, θ, i)` of ring `r`:
//!   `x = (float)(ρ·(cos θ cos α − sin θ sin α))`,
//!   `y = (float)(ρ·(sin θ cos α + cos θ sin α))` with `ρ = (double)(σ_s·R_r)`
//!   (the product is a float product) and `θ = 2π·rot/1024`, whose sine and
//!   cosine come from a double-precision rotation recurrence, not from
//!   `sin`/`cos` of each angle.
//! - Its smoothing: `σ = 1.3f·σ_s·0.5f` on ring 0, otherwise
//!   `(float)(1.3f·σ_s·R_r·sin(π/n_r))`, half the distance to the ring's next point.
//! - The border a keypoint of scale `s` needs: `max_r ⌈σ_s·R_r + σ⌉ + 1`.
//! - Pairs `(i, j)`, `j < i`, of the unrotated scale-0 points: *long* when
//!   `d² > dMin²` (`dMin = 8.2·patternScale`), with gradient weights
//!   `int(dx/d²·2048 + 0.5)` (a C cast: toward zero); otherwise *short* when
//!   `d² < dMax²` (`dMax = 5.85·patternScale`). The default pattern has 512
//!   short pairs (64 bytes) and 870 long ones.
//!
//! # Memory
//! OpenCV stores all 60 × 64 × 1024 points (47 MB). Every point is a pure
//! function of its scale, rotation and index, so this module keeps only the
//! per-ring, per-scale and per-rotation factors (about 20 kB) and computes
//! a point when it is needed, with the same operations, hence the same bits.

use super::intensity::{PatternPoint, Smoothing};
use crate::image::fastmath::cv_ceil;

/// `BRISK_Impl::scales_`: scale discretisation.
pub(crate) const SCALES: usize = 64;
/// `BRISK_Impl::n_rot_`: rotation discretisation.
pub(crate) const N_ROT: usize = 1024;
/// `BRISK_Impl::scalerange_`: the span of the 64 scales (`30.f`).
pub(crate) const SCALE_RANGE: f32 = 30.0;
/// Radii of the 5 rings before `0.85·patternScale` (`setPatternScale`).
const RING_RADII: [f64; 5] = [0.0, 2.9, 4.9, 7.4, 10.8];
/// `0.85` in `const double f = 0.85 * patternScale`.
const RADIUS_FACTOR: f64 = 0.85;
/// Points per ring (`nList` of `setPatternScale`).
const RING_POINTS: [usize; 5] = [1, 10, 14, 15, 20];
/// `5.85` in `dMax = (float)(5.85 * patternScale)`: short-pair distance bound.
const D_MAX: f64 = 5.85;
/// `8.2` in `dMin = (float)(8.2 * patternScale)`: long-pair distance bound.
const D_MIN: f64 = 8.2;
/// `sigma_scale` of `generateKernel`.
const SIGMA_SCALE: f32 = 1.3;

/// A short pair: bit `k` of the descriptor is `I(i) > I(j)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct ShortPair {
    pub i: usize,
    pub j: usize,
}

/// A long pair and its gradient weights `int(d/‖d‖²·2048 + 0.5)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct LongPair {
    pub i: usize,
    pub j: usize,
    pub weighted_dx: i32,
    pub weighted_dy: i32,
}

/// The generated pattern.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Pattern {
    /// Ring of each point.
    ring_of: Vec<usize>,
    /// `sin α`, `cos α` of each point.
    alpha: Vec<(f64, f64)>,
    /// `(sin θ, cos θ)` of each rotation, by the recurrence.
    theta: Vec<(f64, f64)>,
    /// `(double)(σ_s·R_r)` by scale, then ring.
    radius: Vec<f64>,
    /// Smoothing box by scale, then ring.
    smoothing: Vec<Smoothing>,
    /// Border of each scale (`sizeList_`).
    size_list: Vec<u32>,
    /// Short pairs, in descriptor bit order.
    pub short_pairs: Vec<ShortPair>,
    /// Long pairs.
    pub long_pairs: Vec<LongPair>,
}

impl Pattern {
    /// `setPatternScale(pattern_scale)`.
    pub(crate) fn new(pattern_scale: f32) -> Pattern {
        let f = RADIUS_FACTOR * pattern_scale as f64;
        let radii: Vec<f32> = RING_RADII.iter().map(|&r| (f * r) as f32).collect();
        let d_max = (D_MAX * pattern_scale as f64) as f32;
        let d_min = (D_MIN * pattern_scale as f64) as f32;

        let mut theta = Vec::with_capacity(N_ROT);
        let (mut cosval, mut sinval) = (1.0f64, 0.0f64);
        let step = 2.0 * std::f64::consts::PI / N_ROT as f64;
        let (dcos, dsin) = (libm::cos(step), libm::sin(step));
        for _ in 0..N_ROT {
            theta.push((sinval, cosval));
            let t = sinval * dcos + cosval * dsin;
            cosval = cosval * dcos - sinval * dsin;
            sinval = t;
        }

        let mut ring_of = Vec::new();
        let mut alpha = Vec::new();
        for (ring, &n) in RING_POINTS.iter().enumerate() {
            for num in 0..n {
                let a = num as f64 * 2.0 * std::f64::consts::PI / n as f64;
                ring_of.push(ring);
                alpha.push((libm::sin(a), libm::cos(a)));
            }
        }

        // `std::log` of the float `scalerange_` is `logf`.
        let lb_scale = (libm::logf(SCALE_RANGE) as f64 / libm::log(2.0)) as f32;
        let lb_scale_step = lb_scale / SCALES as f32;
        let rings = RING_POINTS.len();
        let mut radius = Vec::with_capacity(SCALES * rings);
        let mut smoothing = Vec::with_capacity(SCALES * rings);
        let mut size_list = Vec::with_capacity(SCALES);
        for s in 0..SCALES {
            let scale = libm::pow(2.0, (s as f32 * lb_scale_step) as f64) as f32;
            let mut size = 0u32;
            for (ring, &n) in RING_POINTS.iter().enumerate() {
                let product = scale * radii[ring];
                let sg = if ring == 0 {
                    SIGMA_SCALE * scale * 0.5
                } else {
                    ((SIGMA_SCALE * scale) as f64
                        * radii[ring] as f64
                        * libm::sin(std::f64::consts::PI / n as f64)) as f32
                };
                size = size.max((cv_ceil((product + sg) as f64) + 1) as u32);
                radius.push(product as f64);
                smoothing.push(Smoothing::new(sg));
            }
            size_list.push(size);
        }

        let mut pattern = Pattern {
            ring_of,
            alpha,
            theta,
            radius,
            smoothing,
            size_list,
            short_pairs: Vec::new(),
            long_pairs: Vec::new(),
        };
        let (d_min_sq, d_max_sq) = (d_min * d_min, d_max * d_max);
        let points = pattern.points();
        for i in 1..points {
            for j in 0..i {
                let (pi, pj) = (pattern.point(0, 0, i), pattern.point(0, 0, j));
                let dx = pj.x - pi.x;
                let dy = pj.y - pi.y;
                let norm_sq = dx * dx + dy * dy;
                if norm_sq > d_min_sq {
                    pattern.long_pairs.push(LongPair {
                        i,
                        j,
                        weighted_dx: ((dx / norm_sq) as f64 * 2048.0 + 0.5) as i32,
                        weighted_dy: ((dy / norm_sq) as f64 * 2048.0 + 0.5) as i32,
                    });
                } else if norm_sq < d_max_sq {
                    pattern.short_pairs.push(ShortPair { i, j });
                }
            }
        }
        pattern
    }

    /// Number of pattern points (`points_`, 60).
    pub(crate) fn points(&self) -> usize {
        self.ring_of.len()
    }

    /// Descriptor bytes (`strings_ = ceil(short pairs / 128)·16`).
    pub(crate) fn bytes(&self) -> usize {
        self.short_pairs.len().div_ceil(128) * 16
    }

    /// The border keypoints of scale index `scale` need (`sizeList_`).
    pub(crate) fn size_list(&self, scale: usize) -> u32 {
        self.size_list[scale]
    }

    /// `patternPoints_[scale·n_rot·points + rot·points + point]`.
    #[inline]
    pub(crate) fn point(&self, scale: usize, rot: usize, point: usize) -> PatternPoint {
        let ring = self.ring_of[point];
        let k = scale * RING_POINTS.len() + ring;
        let rho = self.radius[k];
        let (sin_a, cos_a) = self.alpha[point];
        let (sin_t, cos_t) = self.theta[rot];
        PatternPoint {
            x: (rho * (cos_t * cos_a - sin_t * sin_a)) as f32,
            y: (rho * (sin_t * cos_a + cos_t * sin_a)) as f32,
            smoothing: self.smoothing[k],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_pattern_has_opencvs_pair_counts() {
        let p = Pattern::new(1.0);
        assert_eq!(p.points(), 60);
        assert_eq!(p.short_pairs.len(), 512);
        assert_eq!(p.long_pairs.len(), 870);
        assert_eq!(p.bytes(), 64);
    }

    #[test]
    fn rotation_zero_and_scale_zero_is_the_plain_ring() {
        let p = Pattern::new(1.0);
        // Point 1 is the first point of ring 1, at angle 0: (0.85·2.9, 0).
        let q = p.point(0, 0, 1);
        assert_eq!(q.x, (0.85f64 * 2.9) as f32);
        assert_eq!(q.y, 0.0);
        // A quarter turn (rotation 256) moves it to the y axis, up to rounding.
        let r = p.point(0, 256, 1);
        assert!(r.x.abs() < 1e-6 && (r.y - q.x).abs() < 1e-6);
    }
}
