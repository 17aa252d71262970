//! Online sequence matching in the spirit of SeqSLAM (Milford & Wyeth,
//! ICRA 2012): a place is scored by the evidence of the last `L` frames.
//!
//! # Algorithm
//! Each frame contributes a row of the query-to-reference distance matrix:
//! its `M` nearest references (the VLAD search's candidates) at their VLAD
//! distances, every other reference at the frame's *penalty*, the `M`-th
//! distance (a reference outside the top `M` is at least that far). For a
//! candidate end point `j` of the current frame `t` and a velocity `v`
//! (references per frame), the trajectory visits reference
//! `round(j − v·k)` at frame `t − k`, `k = 0 … L−1` (a reference off the
//! map costs the penalty); its score is the mean distance along it. The
//! candidate's sequence score is its best trajectory's, and the place is
//! the candidate of lowest score (ties: the VLAD order).
//!
//! # Velocity range
//! [`Velocity`]: `steps` velocities evenly spaced over `[min, max]`
//! references per frame; default 0 to 2 in 9 steps, which covers hovering
//! (0), a query flown at the reference pass's speed and frame rate (1) and
//! up to twice as fast. Reverse flight needs a negative `min`.
//!
//! # Memory and cost
//! Bounded by `L` and the map size: an `L × N` ring of distances and an
//! `L × M` ring of the indices set in it, allocated once. A frame costs
//! `O(M)` to record and `O(M · steps · L)` to score — at `M = 20`,
//! 9 velocities and `L = 10`, 1,800 look-ups, independent of `N`.
//!
//! # When it helps and when it hurts
//! It helps when single frames are ambiguous but the flight is regular:
//! aliased texture, or oblique views whose best single match lies a few
//! frames off the truth, as long as the query moves along the reference
//! path at a speed inside the velocity range. It hurts after a turn, a
//! jump (re-localisation after a gap) or a change of speed outside the
//! range, for the `L` frames the window takes to forget the old path, and
//! at the first `L − 1` frames of a stream, where the window is short.

use crate::error::{Error, Result};

/// The velocities a trajectory may have, in references per frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Velocity {
    /// Lowest velocity. Default 0.
    pub min: f32,
    /// Highest velocity (≥ `min`). Default 2.
    pub max: f32,
    /// Number of velocities tried, evenly spaced (≥ 1; 1 tries `min`).
    /// Default 9.
    pub steps: usize,
}

impl Default for Velocity {
    fn default() -> Self {
        Velocity {
            min: 0.0,
            max: 2.0,
            steps: 9,
        }
    }
}

impl Velocity {
    fn check(&self) -> Result<()> {
        if !(self.min.is_finite() && self.max.is_finite() && self.min <= self.max)
            || self.steps == 0
        {
            return Err(Error::invalid(format!(
                "the velocity range needs finite min ≤ max and steps ≥ 1 (got {}, {}, {})",
                self.min, self.max, self.steps
            )));
        }
        Ok(())
    }

    fn at(&self, s: usize) -> f32 {
        if self.steps == 1 {
            self.min
        } else {
            self.min + (self.max - self.min) * s as f32 / (self.steps - 1) as f32
        }
    }
}

/// The window of the last `L` frames (see the module docs).
#[derive(Clone, Debug)]
pub(crate) struct Sequence {
    len: usize,
    refs: usize,
    candidates: usize,
    velocity: Velocity,
    /// `L × N` distances; NaN where a frame has no candidate.
    dist: Vec<f32>,
    /// `L × M` reference indices set in `dist` (usize::MAX: unused).
    set: Vec<usize>,
    penalty: Vec<f32>,
    /// Frames seen so far (the slot of frame `t` is `t % L`).
    frames: u64,
}

impl Sequence {
    /// A window of `len` frames over `refs` references, `candidates` per
    /// frame.
    pub(crate) fn new(
        len: usize,
        refs: usize,
        candidates: usize,
        velocity: Velocity,
    ) -> Result<Self> {
        velocity.check()?;
        let cells = len
            .checked_mul(refs)
            .ok_or_else(|| Error::invalid("the sequence window overflows memory"))?;
        Ok(Sequence {
            len,
            refs,
            candidates,
            velocity,
            dist: vec![f32::NAN; cells],
            set: vec![usize::MAX; len * candidates],
            penalty: vec![f32::INFINITY; len],
            frames: 0,
        })
    }

    /// Records the current frame's candidates (reference, distance),
    /// nearest first.
    pub(crate) fn push(&mut self, ranked: impl Iterator<Item = (usize, f32)>) {
        let slot = (self.frames % self.len as u64) as usize;
        let row = &mut self.dist[slot * self.refs..(slot + 1) * self.refs];
        let set = &mut self.set[slot * self.candidates..(slot + 1) * self.candidates];
        for s in set.iter_mut() {
            if *s != usize::MAX {
                row[*s] = f32::NAN;
                *s = usize::MAX;
            }
        }
        let mut penalty = f32::INFINITY;
        for ((j, d), s) in ranked.zip(set.iter_mut()) {
            row[j] = d;
            *s = j;
            penalty = d;
        }
        self.penalty[slot] = penalty;
        self.frames += 1;
    }

    /// The sequence score of ending at reference `j` on the last pushed
    /// frame: the mean distance along its best trajectory.
    pub(crate) fn score(&self, j: usize) -> f32 {
        let depth = (self.frames.min(self.len as u64)) as usize;
        let now = self.frames - 1;
        let mut best = f32::INFINITY;
        for s in 0..self.velocity.steps {
            let v = self.velocity.at(s);
            let mut sum = 0.0f32;
            for k in 0..depth {
                let slot = ((now - k as u64) % self.len as u64) as usize;
                let r = libm::roundf(j as f32 - v * k as f32);
                let d = if r >= 0.0 && (r as usize) < self.refs {
                    self.dist[slot * self.refs + r as usize]
                } else {
                    f32::NAN
                };
                sum += if d.is_nan() { self.penalty[slot] } else { d };
            }
            let mean = sum / depth as f32;
            if mean < best {
                best = mean;
            }
        }
        best
    }

    /// Heap bytes held (fixed at construction).
    pub(crate) fn heap_bytes(&self) -> usize {
        4 * self.dist.len() + 8 * self.set.len() + 4 * self.penalty.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The naive twin: the full distance matrix of the window, every
    /// trajectory summed from it.
    fn score_naive(
        rows: &[Vec<(usize, f32)>],
        refs: usize,
        len: usize,
        v: &Velocity,
        j: usize,
    ) -> f32 {
        let window = &rows[rows.len().saturating_sub(len)..];
        let matrix: Vec<(Vec<f32>, f32)> = window
            .iter()
            .map(|r| {
                let pen = r.last().map_or(f32::INFINITY, |x| x.1);
                let mut m = vec![pen; refs];
                for &(i, d) in r {
                    m[i] = d;
                }
                (m, pen)
            })
            .collect();
        (0..v.steps)
            .map(|s| {
                let vel = v.at(s);
                let mut sum = 0.0f32;
                for k in 0..matrix.len() {
                    let (m, pen) = &matrix[matrix.len() - 1 - k];
                    let r = libm::roundf(j as f32 - vel * k as f32);
                    sum += if r >= 0.0 && (r as usize) < refs {
                        m[r as usize]
                    } else {
                        *pen
                    };
                }
                sum / matrix.len() as f32
            })
            .fold(f32::INFINITY, f32::min)
    }

    #[test]
    fn online_scores_equal_the_naive_matrix() {
        let refs = 40;
        let v = Velocity::default();
        let mut seq = Sequence::new(5, refs, 4, v).unwrap();
        let mut rows = Vec::new();
        let mut s = 12345u64;
        for t in 0..30 {
            let mut r: Vec<(usize, f32)> = (0..4)
                .map(|c| {
                    s = s.wrapping_mul(6364136223846793005).wrapping_add(1);
                    (
                        ((t + c * 7 + (s >> 60) as usize) % refs),
                        0.5 + 0.1 * c as f32,
                    )
                })
                .collect();
            r.sort_by_key(|x| x.0);
            r.dedup_by_key(|x| x.0);
            r.sort_by(|a, b| a.1.total_cmp(&b.1));
            seq.push(r.iter().copied());
            rows.push(r);
            for j in 0..refs {
                assert_eq!(
                    seq.score(j),
                    score_naive(&rows, refs, 5, &v, j),
                    "t {t} j {j}"
                );
            }
        }
    }

    #[test]
    fn a_steady_flight_wins_over_a_single_better_frame() {
        let refs = 30;
        let mut seq = Sequence::new(5, refs, 2, Velocity::default()).unwrap();
        for t in 0..5 {
            // The true place t·1 at 0.6; a distractor that only the last frame likes.
            if t < 4 {
                seq.push([(10 + t, 0.6), (25, 0.9)].into_iter());
            } else {
                seq.push([(25, 0.5), (14, 0.6)].into_iter());
            }
        }
        assert!(seq.score(14) < seq.score(25));
        assert!(Velocity {
            min: 1.0,
            max: 0.0,
            steps: 2
        }
        .check()
        .is_err());
    }
}
