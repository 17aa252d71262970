//! The M-LDB binary descriptor (Modified Local Difference Binary;
//! `kaze/AKAZEFeatures.cpp:1752-2318`).
//!
//! # Full descriptor (`descriptor_size = 0`)
//! Around the keypoint, at its level and in units of `s = cvRound(size/2 / ratio)`,
//! a square of side `2·10·s` is divided into grids of 2×2, 3×3 and 4×4
//! cells (sample steps 10, 7, 5 samples). Each cell averages, over its
//! `step²` nearest-pixel samples inside the level, three channels: the
//! intensity `Lt` and the gradient in the keypoint frame. Every pair of
//! cells of a grid gives one bit per channel, `value_i > value_j`:
//! 6 + 36 + 120 = 162 pairs, 486 bits, packed least significant bit first.
//! (OpenCV 4.10's full descriptor fails for 1 or 2 channels.)
//!
//! - **Rotated** (`MLDB`, `Get_MLDB_Full_Descriptor`): sample `(k, l)` of
//!   the grid sits at `x = xf + (−l·sinθ·s + k·cosθ·s)`,
//!   `y = yf + (l·cosθ·s + k·sinθ·s)` (`cosf`/`sinf` of the angle); the
//!   gradient channels are `(−Lx·sinθ + Ly·cosθ, Lx·cosθ + Ly·sinθ)`. Bits
//!   run grid by grid, then channel by channel, then over pairs; values
//!   are compared as their IEEE bit patterns made monotonic
//!   (`CV_TOGGLE_FLT`), so `−0.0 < +0.0`.
//! - **Upright** (`MLDB_UPRIGHT`, `Get_Upright_MLDB_Full_Descriptor`):
//!   samples at `(xf + k·s, yf + l·s)`, gradient `(Lx, Ly)`; bits grid by
//!   grid, then pair by pair, then channel; plain float `>`.
//!
//! With 1 or 2 channels (random selection only) the cells carry the
//! intensity, then `Σ|∇L|` (2 channels).
//!
//! # Random bit selection (`descriptor_size > 0`)
//! `generateDescriptorSubsample` picks `⌈bits/channels⌉` of the 162 cell
//! pairs with `cv::RNG(1024)` (the first six are forced to the 2×2 grid's
//! pairs), listing the distinct cells involved; the descriptor then sums
//! (not averages) each listed cell's samples — with slightly different
//! sample positions and channel formulas from the full descriptor, as in
//! OpenCV — and sets bit `i` when the pick's first value exceeds its second.

use super::evolution::Level;
use crate::features::KeyPoint;
use crate::image::fastmath::cv_round;
use crate::image::sincosf;

/// `descriptor_pattern_size`: half the side of the sampled square, in samples.
pub(crate) const PATTERN_SIZE: i32 = 10;
/// Bits of the full 3-channel descriptor, `(6 + 36 + 120)·3`.
pub(crate) const FULL_BITS_PER_CHANNEL: usize = 162;
/// Sample steps of the three grids: `10, divUp(20, 3), divUp(10, 2)`.
const SAMPLE_STEP: [i32; 3] = [
    PATTERN_SIZE,
    (2 * PATTERN_SIZE + 2) / 3,
    (PATTERN_SIZE + 1) / 2,
];
/// `CV_RNG_COEFF`, the multiplier of OpenCV's multiply-with-carry generator.
const CV_RNG_COEFF: u64 = 4_164_903_690;
/// The seed of `generateDescriptorSubsample`'s `RNG rng(1024)`.
const SUBSAMPLE_SEED: u64 = 1024;

/// The per-keypoint frame shared by every variant.
struct Frame<'a> {
    e: &'a Level,
    xf: f32,
    yf: f32,
}

impl Frame<'_> {
    /// `(Lt, Lx, Ly)` at the rounded sample, or `None` outside the level.
    #[inline]
    fn sample(&self, sx: f32, sy: f32) -> Option<(f32, f32, f32)> {
        let (x1, y1) = (cv_round(sx), cv_round(sy));
        if y1 < 0 || y1 >= self.e.height as i32 || x1 < 0 || x1 >= self.e.width as i32 {
            return None;
        }
        let i = y1 as usize * self.e.width + x1 as usize;
        Some((
            self.e.lt.data()[i],
            self.e.lx.data()[i],
            self.e.ly.data()[i],
        ))
    }
}

fn frame<'a>(kpt: &KeyPoint, e: &'a Level) -> (Frame<'a>, i32) {
    let ratio = (1i32 << kpt.octave.clamp(0, 30)) as f32;
    let scale = cv_round(0.5f32 * kpt.size / ratio);
    (
        Frame {
            e,
            xf: kpt.x / ratio,
            yf: kpt.y / ratio,
        },
        scale,
    )
}

/// `cos`, `sin` of the keypoint angle as `Get_MLDB_*` computes them.
fn rotation(kpt: &KeyPoint) -> (f32, f32) {
    let angle = kpt.angle * (std::f64::consts::PI / 180.0) as f32;
    (sincosf::cosf(angle), sincosf::sinf(angle))
}

/// `CV_TOGGLE_FLT`: the float's bits as an `i32` that orders like the float.
#[inline]
fn toggle(v: f32) -> i32 {
    let i = v.to_bits() as i32;
    if i < 0 {
        i ^ 0x7fff_ffff
    } else {
        i
    }
}

#[inline]
fn set_bit(desc: &mut [u8], pos: usize) {
    desc[pos >> 3] |= 1 << (pos & 7);
}

/// Sample offsets `k`, `l` of the full descriptor: every grid's cells lie in
/// `[−10, 10]` (the 3×3 grid's last cells reach 10).
const SAMPLE_SPAN: usize = 2 * PATTERN_SIZE as usize + 1;

/// `Get_MLDB_Full_Descriptor` with `MLDB_Fill_Values` and
/// `MLDB_Binary_Comparisons` (three channels: the only count OpenCV 4.10's
/// full descriptor supports).
///
/// The three grids sample the same positions `(k, l) ∈ [−10, 10]²`, and a
/// sample's value does not depend on the grid, so each position is sampled
/// once; each cell then sums its samples in OpenCV's order (`k` outer, `l`
/// inner), which keeps the bits. A sample outside the level is stored as
/// `+0.0` and not counted: adding `+0.0` to a sum that starts at `+0.0`
/// never changes it (such a sum is never `−0.0`), so every sum is OpenCV's,
/// without a branch per sample. The cells of one row of a grid are summed
/// side by side (independent chains, each in its own order).
pub(crate) fn mldb_full(kpt: &KeyPoint, e: &Level, desc: &mut [u8]) {
    const CHANNELS: usize = 3;
    let (f, iscale) = frame(kpt, e);
    let scale = iscale as f32;
    let (co, si) = rotation(kpt);
    // Per channel (Lt, rotated x gradient, rotated y gradient), row k, column l.
    let mut samples = [[[0.0f32; SAMPLE_SPAN]; SAMPLE_SPAN]; CHANNELS];
    let mut inside = [[true; SAMPLE_SPAN]; SAMPLE_SPAN];
    let mut all_inside = true;
    // The l-only and k-only products of the sample position, as OpenCV
    // groups them: y = yf + (l·co·s + k·si·s), x = xf + (−l·si·s + k·co·s).
    let mut ly = [0.0f32; SAMPLE_SPAN];
    let mut lx = [0.0f32; SAMPLE_SPAN];
    for (li, (a, b)) in ly.iter_mut().zip(lx.iter_mut()).enumerate() {
        let l = li as i32 - PATTERN_SIZE;
        *a = l as f32 * co * scale;
        *b = (-l) as f32 * si * scale;
    }
    let (lt, gx, gy) = (e.lt.data(), e.lx.data(), e.ly.data());
    let (w, h) = (e.width as i32, e.height as i32);
    for ki in 0..SAMPLE_SPAN {
        let kf = (ki as i32 - PATTERN_SIZE) as f32;
        let (ky, kx) = (kf * si * scale, kf * co * scale);
        for li in 0..SAMPLE_SPAN {
            let (x1, y1) = (
                cv_round(f.xf + (lx[li] + kx)),
                cv_round(f.yf + (ly[li] + ky)),
            );
            if y1 < 0 || y1 >= h || x1 < 0 || x1 >= w {
                inside[ki][li] = false;
                all_inside = false;
                continue;
            }
            let i = y1 as usize * e.width + x1 as usize;
            let (rx, ry) = (gx[i], gy[i]);
            samples[0][ki][li] = lt[i];
            samples[1][ki][li] = -rx * si + ry * co;
            samples[2][ki][li] = rx * co + ry * si;
        }
    }
    desc.fill(0);
    // values[channel][cell] as CV_TOGGLE_FLT integers.
    let mut values = [[0i32; 16]; CHANNELS];
    let mut dpos = 0usize;
    for (lvl, &step) in SAMPLE_STEP.iter().enumerate() {
        let cells = lvl + 2;
        let st = step as usize;
        for ci in 0..cells {
            let k0 = ci * st;
            let mut acc = [[0.0f32; 4]; CHANNELS];
            for (ch, acc) in acc.iter_mut().enumerate() {
                for row in &samples[ch][k0..k0 + st] {
                    for lo in 0..st {
                        for (cj, a) in acc[..cells].iter_mut().enumerate() {
                            *a += row[cj * st + lo];
                        }
                    }
                }
            }
            for cj in 0..cells {
                let n = if all_inside {
                    st * st
                } else {
                    inside[k0..k0 + st]
                        .iter()
                        .map(|r| r[cj * st..cj * st + st].iter().filter(|&&v| v).count())
                        .sum()
                };
                let inv = 1.0f32 / n as f32;
                for ch in 0..CHANNELS {
                    let v = if n > 0 {
                        acc[ch][cj] * inv
                    } else {
                        acc[ch][cj]
                    };
                    values[ch][ci * cells + cj] = toggle(v);
                }
            }
        }
        let count = cells * cells;
        for v in &values {
            for a in 0..count {
                let ival = v[a];
                for &vb in &v[a + 1..count] {
                    desc[dpos >> 3] |= u8::from(ival > vb) << (dpos & 7);
                    dpos += 1;
                }
            }
        }
    }
}

/// `Get_Upright_MLDB_Full_Descriptor` (three channels).
pub(crate) fn mldb_upright_full(kpt: &KeyPoint, e: &Level, desc: &mut [u8]) {
    let (f, scale) = frame(kpt, e);
    desc.fill(0);
    let mut values = [[0.0f32; 3]; 16];
    let mut dcount1 = 0usize;
    for (z, &step) in SAMPLE_STEP.iter().enumerate() {
        let mut dcount2 = 0;
        let mut i = -PATTERN_SIZE;
        while i < PATTERN_SIZE {
            let mut j = -PATTERN_SIZE;
            while j < PATTERN_SIZE {
                let (mut di, mut dx, mut dy) = (0.0f32, 0.0f32, 0.0f32);
                let mut n = 0;
                for k in 0..step {
                    for l in 0..step {
                        let sy = f.yf + ((l + j) * scale) as f32;
                        let sx = f.xf + ((k + i) * scale) as f32;
                        let Some((ri, rx, ry)) = f.sample(sx, sy) else {
                            continue;
                        };
                        di += ri;
                        dx += rx;
                        dy += ry;
                        n += 1;
                    }
                }
                if n > 0 {
                    let inv = 1.0f32 / n as f32;
                    di *= inv;
                    dx *= inv;
                    dy *= inv;
                }
                values[dcount2] = [di, dx, dy];
                dcount2 += 1;
                j += step;
            }
            i += step;
        }
        let num = (z + 2) * (z + 2);
        for a in 0..num {
            for b in a + 1..num {
                for (va, vb) in values[a].iter().zip(&values[b]) {
                    if va > vb {
                        set_bit(desc, dcount1);
                    }
                    dcount1 += 1;
                }
            }
        }
    }
}

/// OpenCV's `cv::RNG`: multiply-with-carry, `state = (u32)state·C + (state >> 32)`.
struct CvRng(u64);

impl CvRng {
    fn next(&mut self) -> u32 {
        self.0 = (self.0 & 0xffff_ffff) * CV_RNG_COEFF + (self.0 >> 32);
        self.0 as u32
    }

    /// `rng(n)`: `next() % n`.
    fn below(&mut self, n: u32) -> u32 {
        self.next() % n
    }
}

/// A cell of the subsampled descriptor: grid level and its top-left sample
/// offsets `(x, y)` (OpenCV's `descriptorSamples_` row).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Cell {
    pub grid: usize,
    pub x: i32,
    pub y: i32,
}

/// The cells and comparisons of the random bit selection
/// (`generateDescriptorSubsample`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Subsample {
    /// Distinct cells sampled, in order of first use.
    pub cells: Vec<Cell>,
    /// Per bit, the two indices into the `channels`-interleaved cell values.
    pub comparisons: Vec<[usize; 2]>,
}

/// `generateDescriptorSubsample(samples, comps, nbits, 10, channels)`.
///
/// `nbits` must be in `1..=162·channels`.
pub(crate) fn generate_subsample(nbits: usize, channels: usize) -> Subsample {
    // fullM: every pair of every grid, (grid, x1, y1, x2, y2).
    let mut full: Vec<[i32; 5]> = Vec::with_capacity(FULL_BITS_PER_CHANNEL);
    for i in 0..3usize {
        let gdiv = (i + 2) as i32;
        let gsz = gdiv * gdiv;
        let psz = (2 * PATTERN_SIZE + gdiv - 1) / gdiv;
        for j in 0..gsz {
            for k in j + 1..gsz {
                full.push([
                    i as i32,
                    psz * (j % gdiv) - PATTERN_SIZE,
                    psz * (j / gdiv) - PATTERN_SIZE,
                    psz * (k % gdiv) - PATTERN_SIZE,
                    psz * (k / gdiv) - PATTERN_SIZE,
                ]);
            }
        }
    }
    let rows = full.len();
    let mut rng = CvRng(SUBSAMPLE_SEED);
    let npicks = nbits.div_ceil(channels);
    let mut comps = vec![[0usize; 2]; channels * npicks];
    let mut cells: Vec<Cell> = Vec::new();
    let mut copy = full.clone();
    for i in 0..npicks {
        let mut k = rng.below((rows - i) as u32) as usize;
        if i < 6 {
            k = i;
        }
        for (side, (cx, cy)) in [(1usize, 2usize), (3, 4)].into_iter().enumerate() {
            let cell = Cell {
                grid: copy[k][0] as usize,
                x: copy[k][cx],
                y: copy[k][cy],
            };
            let idx = match cells.iter().position(|c| *c == cell) {
                Some(p) => p,
                None => {
                    cells.push(cell);
                    cells.len() - 1
                }
            };
            // OpenCV writes three rows per pick whatever the channel count;
            // with fewer channels the next pick overwrites the extra rows,
            // so row i·channels + c ends up as written by pick i.
            for c in 0..channels {
                comps[i * channels + c][side] = channels * idx + c;
            }
        }
        copy[k] = copy[rows - i - 1];
    }
    comps.truncate(nbits);
    Subsample {
        cells,
        comparisons: comps,
    }
}

/// `Get_MLDB_Descriptor_Subset` (`upright = false`) and
/// `Get_Upright_MLDB_Descriptor_Subset` (`upright = true`).
pub(crate) fn mldb_subset(
    kpt: &KeyPoint,
    e: &Level,
    channels: usize,
    upright: bool,
    sub: &Subsample,
    desc: &mut [u8],
) {
    let (f, scale) = frame(kpt, e);
    let (co, si) = if upright { (1.0, 0.0) } else { rotation(kpt) };
    let mut values = [0.0f32; 29 * 3];
    for (i, cell) in sub.cells.iter().enumerate() {
        let step = SAMPLE_STEP[cell.grid];
        let (mut di, mut dx, mut dy) = (0.0f32, 0.0f32, 0.0f32);
        for k in cell.x..cell.x + step {
            for l in cell.y..cell.y + step {
                let (sx, sy) = if upright {
                    (f.xf + (k * scale) as f32, f.yf + (l * scale) as f32)
                } else {
                    (
                        f.xf + ((-l * scale) as f32 * si + (k * scale) as f32 * co),
                        f.yf + ((l * scale) as f32 * co + (k * scale) as f32 * si),
                    )
                };
                let Some((ri, rx, ry)) = f.sample(sx, sy) else {
                    continue;
                };
                di += ri;
                if channels == 2 {
                    dx += (rx * rx + ry * ry).sqrt();
                } else if channels == 3 {
                    if upright {
                        dx += rx;
                        dy += ry;
                    } else {
                        dx += rx * co + ry * si;
                        dy += -rx * si + ry * co;
                    }
                }
            }
        }
        let v = &mut values[channels * i..channels * (i + 1)];
        v[0] = di;
        if channels >= 2 {
            v[1] = dx;
        }
        if channels == 3 {
            v[2] = dy;
        }
    }
    desc.fill(0);
    for (i, &[a, b]) in sub.comparisons.iter().enumerate() {
        if values[a] > values[b] {
            set_bit(desc, i);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_steps() {
        assert_eq!(SAMPLE_STEP, [10, 7, 5]);
    }

    #[test]
    fn toggle_orders_like_floats() {
        let v = [-3.0f32, -1.0, -0.0, 0.0, 1e-30, 2.0];
        for w in v.windows(2) {
            assert!(toggle(w[0]) < toggle(w[1]), "{w:?}");
        }
    }

    #[test]
    fn subsample_keeps_the_coarse_grid_first() {
        let s = generate_subsample(486, 3);
        assert_eq!(s.comparisons.len(), 486);
        // The six forced picks use the four 2×2 cells only.
        assert_eq!(s.cells[..4].iter().filter(|c| c.grid == 0).count(), 4);
        assert!(s.cells.len() <= 29);
    }
}
