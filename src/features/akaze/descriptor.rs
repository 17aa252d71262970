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

/// The l-only and k-only products of the sample positions (`N ≥ 21`
/// offsets `l = −10, −9, …`), as OpenCV groups them:
/// `y = yf + (l·co·s + k·si·s)`, `x = xf + (−l·si·s + k·co·s)`; returns
/// `(l·co·s, −l·si·s)` per `l`.
#[inline(always)]
fn sample_offsets<const N: usize>(co: f32, si: f32, scale: f32) -> ([f32; N], [f32; N]) {
    let mut ly = [0.0f32; N];
    let mut lx = [0.0f32; N];
    for (li, (a, b)) in ly.iter_mut().zip(lx.iter_mut()).enumerate() {
        let l = li as i32 - PATTERN_SIZE;
        *a = l as f32 * co * scale;
        *b = (-l) as f32 * si * scale;
    }
    (ly, lx)
}

/// The bits of one grid of `count` cells: for each channel, every pair
/// `a < b` of cells sets bit `dpos` (then the next) when `values[ch][a] >
/// values[ch][b]` (`CV_TOGGLE_FLT` integers).
#[inline(always)]
fn compare_cells(values: &[[i32; 16]; 3], count: usize, desc: &mut [u8], dpos: &mut usize) {
    for v in values {
        for a in 0..count {
            let ival = v[a];
            for &vb in &v[a + 1..count] {
                desc[*dpos >> 3] |= u8::from(ival > vb) << (*dpos & 7);
                *dpos += 1;
            }
        }
    }
}

/// `Get_MLDB_Full_Descriptor` with `MLDB_Fill_Values` and
/// `MLDB_Binary_Comparisons` (three channels: the only count OpenCV 4.10's
/// full descriptor supports); on aarch64 the NEON build of `neon` (the same
/// bits) unless `VPR_FORCE_SCALAR=1`.
pub(crate) fn mldb_full(kpt: &KeyPoint, e: &Level, desc: &mut [u8]) {
    #[cfg(target_arch = "aarch64")]
    if crate::image::simd::neon() && neon::serves(e) {
        return neon::mldb_full(kpt, e, desc);
    }
    mldb_full_portable(kpt, e, desc)
}

/// The portable [`mldb_full`].
///
/// The three grids sample the same positions `(k, l) ∈ [−10, 10]²`, and a
/// sample's value does not depend on the grid, so each position is sampled
/// once; each cell then sums its samples in OpenCV's order (`k` outer, `l`
/// inner), which keeps the bits. A sample outside the level is stored as
/// `+0.0` and not counted: adding `+0.0` to a sum that starts at `+0.0`
/// never changes it (such a sum is never `−0.0`), so every sum is OpenCV's,
/// without a branch per sample. The cells of one row of a grid are summed
/// side by side (independent chains, each in its own order).
fn mldb_full_portable(kpt: &KeyPoint, e: &Level, desc: &mut [u8]) {
    const CHANNELS: usize = 3;
    let (f, iscale) = frame(kpt, e);
    let scale = iscale as f32;
    let (co, si) = rotation(kpt);
    // Per channel (Lt, rotated x gradient, rotated y gradient), row k, column l.
    let mut samples = [[[0.0f32; SAMPLE_SPAN]; SAMPLE_SPAN]; CHANNELS];
    let mut inside = [[true; SAMPLE_SPAN]; SAMPLE_SPAN];
    let mut all_inside = true;
    let (ly, lx) = sample_offsets::<SAMPLE_SPAN>(co, si, scale);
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
        compare_cells(&values, cells * cells, desc, &mut dpos);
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

/// The NEON build of [`mldb_full`] (aarch64): the same bits as
/// [`mldb_full_portable`], checked by the property test below; chosen by
/// `crate::image::simd::neon()`, so `VPR_FORCE_SCALAR=1` runs the portable
/// loops.
///
/// For aarch64 LLVM compiles the portable sampling loop one sample at a
/// time (two roundings, four bounds checks and three loads each) and the
/// cell sums as a loop over a run-time cell count, one scalar add per
/// sample, cell and channel. Here:
/// - four samples of a row at once: their positions with the portable
///   expression (`vaddq_f32`, no fused operation), rounded by `fcvtns`
///   (`vcvtnq_s32_f32`: to nearest, ties to even, as `cv_round`), the bounds
///   as one unsigned compare per axis, the loads lane by lane (NEON has no
///   gather), the rotated gradient with `vmulq_f32` and `vaddq_f32` in the
///   portable order; the three channels and a fourth, `1.0` inside the level
///   and `+0.0` outside, interleaved by one `st4` per four samples, so a
///   sample is one vector `(Lt, x, y, 1)`;
/// - each cell sums its samples' vectors in the portable order (`k` outer,
///   `l` inner): every lane is the portable sum of its channel, and the
///   fourth lane counts the samples inside (exact in `f32`), which replaces
///   the portable loop's mask count; then the mean and `CV_TOGGLE_FLT` of
///   the three lanes together.
///
/// The comparisons are the portable loop's (`compare_cells`).
#[cfg(target_arch = "aarch64")]
mod neon {
    use std::arch::aarch64::*;

    use super::{
        compare_cells, frame, rotation, sample_offsets, KeyPoint, Level, PATTERN_SIZE, SAMPLE_SPAN,
    };

    /// Sample columns rounded up to whole vectors: the last vector's extra
    /// positions (`l = 11, 12, 13`) are sampled and stored, never summed.
    const SPAN_PAD: usize = SAMPLE_SPAN.div_ceil(4) * 4;

    /// Whether the build serves level `e`: every sample index `y·w + x`
    /// (`x < w`, `y < h`) fits a `u32` lane and each image holds `w·h` values.
    pub(super) fn serves(e: &Level) -> bool {
        let n = e.width.checked_mul(e.height);
        n.is_some_and(|n| {
            u32::try_from(n).is_ok() && [&e.lt, &e.lx, &e.ly].iter().all(|i| i.data().len() >= n)
        })
    }

    /// [`super::mldb_full`] with NEON (module docs).
    ///
    /// # Panics
    /// If `serves(e)` is false.
    pub(super) fn mldb_full(kpt: &KeyPoint, e: &Level, desc: &mut [u8]) {
        assert!(serves(e), "the level's sample indices fit u32 lanes");
        let (f, iscale) = frame(kpt, e);
        let scale = iscale as f32;
        let (co, si) = rotation(kpt);
        let (ly, lx) = sample_offsets::<SPAN_PAD>(co, si, scale);
        // (Lt, rotated x gradient, rotated y gradient, 1 inside / 0 outside)
        // per row k and column l.
        let mut samples = [[[0.0f32; 4]; SPAN_PAD]; SAMPLE_SPAN];
        for (ki, row) in samples.iter_mut().enumerate() {
            let kf = (ki as i32 - PATTERN_SIZE) as f32;
            let (ky, kx) = (kf * si * scale, kf * co * scale);
            for c in 0..SPAN_PAD / 4 {
                let l = 4 * c;
                // SAFETY: NEON is in the aarch64 base architecture; `l + 4 ≤
                // SPAN_PAD` bounds the offset loads and the 16 values stored
                // from `row[l]` on; `serves(e)` (asserted) bounds the gather.
                unsafe {
                    sample4(
                        e,
                        (f.xf, f.yf),
                        (lx.as_ptr().add(l), ly.as_ptr().add(l)),
                        (kx, ky),
                        (co, si),
                        row[l..].as_mut_ptr().cast(),
                    )
                };
            }
        }
        desc.fill(0);
        let mut dpos = 0usize;
        grid::<2, 10>(&samples, desc, &mut dpos);
        grid::<3, 7>(&samples, desc, &mut dpos);
        grid::<4, 5>(&samples, desc, &mut dpos);
    }

    /// Four samples `(k, l..l + 4)` of the portable loop into the 16 values
    /// at `out`, interleaved per sample (module docs).
    ///
    /// # Safety
    /// `lx`, `ly` must be valid for 4 reads, `out` for 16 writes, and
    /// `serves(e)` must hold.
    #[inline(always)]
    unsafe fn sample4(
        e: &Level,
        (xf, yf): (f32, f32),
        (lx, ly): (*const f32, *const f32),
        (kx, ky): (f32, f32),
        (co, si): (f32, f32),
        out: *mut f32,
    ) {
        let xs = vaddq_f32(vdupq_n_f32(xf), vaddq_f32(vld1q_f32(lx), vdupq_n_f32(kx)));
        let ys = vaddq_f32(vdupq_n_f32(yf), vaddq_f32(vld1q_f32(ly), vdupq_n_f32(ky)));
        let x1 = vreinterpretq_u32_s32(vcvtnq_s32_f32(xs));
        let y1 = vreinterpretq_u32_s32(vcvtnq_s32_f32(ys));
        // Negative coordinates are large as u32: one compare per axis.
        let inside = vandq_u32(
            vcltq_u32(x1, vdupq_n_u32(e.width as u32)),
            vcltq_u32(y1, vdupq_n_u32(e.height as u32)),
        );
        // y·w + x < w·h ≤ u32::MAX inside; index 0 outside (masked below).
        let idx = vandq_u32(vmlaq_u32(x1, y1, vdupq_n_u32(e.width as u32)), inside);
        let mut at = [0u32; 4];
        vst1q_u32(at.as_mut_ptr(), idx);
        let (lt, gx, gy) = (e.lt.data(), e.lx.data(), e.ly.data());
        let gather = |img: &[f32]| {
            let v: [f32; 4] = at.map(|i| *img.get_unchecked(i as usize));
            vreinterpretq_u32_f32(vld1q_f32(v.as_ptr()))
        };
        let zero_outside = |v: uint32x4_t| vreinterpretq_f32_u32(vandq_u32(v, inside));
        let t = zero_outside(gather(lt));
        let rx = zero_outside(gather(gx));
        let ry = zero_outside(gather(gy));
        let (cov, siv) = (vdupq_n_f32(co), vdupq_n_f32(si));
        // -rx·si + ry·co and rx·co + ry·si, as the portable loop writes them.
        let ch1 = vaddq_f32(vmulq_f32(vnegq_f32(rx), siv), vmulq_f32(ry, cov));
        let ch2 = vaddq_f32(vmulq_f32(rx, cov), vmulq_f32(ry, siv));
        let one = vreinterpretq_f32_u32(vandq_u32(inside, vdupq_n_u32(1.0f32.to_bits())));
        // Outside, rx = ry = +0 make ch1, ch2 ±0: masked to +0 as the
        // portable loop stores them (a sum from +0 is unchanged by either).
        vst4q_f32(
            out,
            float32x4x4_t(
                t,
                zero_outside(vreinterpretq_u32_f32(ch1)),
                zero_outside(vreinterpretq_u32_f32(ch2)),
                one,
            ),
        );
    }

    /// The `CELLS × CELLS` grid of cells of `ST × ST` samples: each cell's
    /// sample vectors summed in the portable order, the mean over the
    /// samples inside (the fourth lane), `CV_TOGGLE_FLT`, then the bits.
    #[inline(always)]
    fn grid<const CELLS: usize, const ST: usize>(
        samples: &[[[f32; 4]; SPAN_PAD]; SAMPLE_SPAN],
        desc: &mut [u8],
        dpos: &mut usize,
    ) {
        let mut values = [[0i32; 16]; 3];
        for ci in 0..CELLS {
            for cj in 0..CELLS {
                // SAFETY: NEON is in the aarch64 base architecture; every
                // load reads one in-bounds `[f32; 4]`.
                let toggled = unsafe {
                    let mut acc = vdupq_n_f32(0.0);
                    for row in &samples[ci * ST..ci * ST + ST] {
                        for s in &row[cj * ST..cj * ST + ST] {
                            acc = vaddq_f32(acc, vld1q_f32(s.as_ptr()));
                        }
                    }
                    let n = vgetq_lane_f32::<3>(acc);
                    let v = if n > 0.0 {
                        vmulq_n_f32(acc, 1.0f32 / n)
                    } else {
                        acc
                    };
                    // CV_TOGGLE_FLT: negative patterns get their 31 low bits flipped.
                    let i = vreinterpretq_s32_f32(v);
                    let neg = vshrq_n_s32::<31>(i);
                    let t = veorq_s32(i, vandq_s32(neg, vdupq_n_s32(0x7fff_ffff)));
                    let mut out = [0i32; 4];
                    vst1q_s32(out.as_mut_ptr(), t);
                    out
                };
                for (ch, v) in values.iter_mut().enumerate() {
                    v[ci * CELLS + cj] = toggled[ch];
                }
            }
        }
        compare_cells(&values, CELLS * CELLS, desc, dpos);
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

    /// A level of `w × h` random values (a sixteenth of them `±0.0`, half
    /// negative) at octave `o`.
    #[cfg(target_arch = "aarch64")]
    fn random_level(w: usize, h: usize, o: usize, seed: u64) -> Level {
        use crate::image::float::FloatImage;
        let img = |s: u64| {
            crate::image::test_float_image(w, h, seed ^ s, |v| match (v >> 36) % 16 {
                0 => 0.0,
                1 => -0.0,
                r => ((v >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * r as f32,
            })
        };
        Level {
            width: w,
            height: h,
            esigma: 1.6,
            sigma_size: 2,
            octave: o,
            octave_ratio: (1usize << o) as f32,
            border: 0,
            lt: img(1),
            lx: img(2),
            ly: img(3),
            ldet: FloatImage::from_vec(w, h, vec![0.0; w * h]).unwrap(),
        }
    }

    #[cfg(target_arch = "aarch64")]
    proptest::proptest! {
        /// The NEON build gives the portable build's bytes: keypoints
        /// anywhere in and around the level (samples outside it, cells with
        /// no sample inside), scales from 0 (every sample on one pixel) to
        /// wider than the level, every angle and octave.
        #[test]
        fn neon_full_descriptor_equals_portable(w in 1usize..90, h in 1usize..90, o in 0usize..3,
                                                fx in -0.3f32..1.3, fy in -0.3f32..1.3,
                                                size in 0.0f32..80.0, angle in 0.0f32..360.0,
                                                seed in proptest::prelude::any::<u64>()) {
            let e = random_level(w, h, o, seed);
            let ratio = (1usize << o) as f32;
            let kpt = KeyPoint {
                x: fx * w as f32 * ratio,
                y: fy * h as f32 * ratio,
                size: size * ratio,
                angle,
                response: 0.0,
                octave: o as i32,
                class_id: 0,
            };
            proptest::prop_assert!(neon::serves(&e));
            let mut want = [0u8; 61];
            mldb_full_portable(&kpt, &e, &mut want);
            let mut got = [0xa5u8; 61];
            neon::mldb_full(&kpt, &e, &mut got);
            proptest::prop_assert_eq!(got, want);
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
