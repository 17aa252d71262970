//! The nonlinear scale space: conductivities and the explicit diffusion
//! step (`create_nonlinear_scale_space`, `nld_step_scalar_one_lane` in
//! `kaze/AKAZEFeatures.cpp:127-466`; the diffusivities of
//! `kaze/nldiffusion_functions.cpp`).
//!
//! # Equation
//! Perona–Malik diffusion `∂L/∂t = div(g(|∇L_σ|)·∇L)`: a conductivity `g`
//! near 1 in flat regions (smoothing as a Gaussian would) and near 0 across
//! edges (which are kept), computed once per level from the Scharr gradient
//! of `L_σ`, the level's 5×5, σ = 1 blur. With `s = |∇L_σ|²/k²`:
//!
//! | `diffusivity` | `g` | OpenCV |
//! |---|---|---|
//! | `PM_G1` | `exp(−s)` | `pm_g1` (OpenCV's table `cv::exp`) |
//! | `PM_G2` | `1/(1 + s)` | `pm_g2` |
//! | `WEICKERT` | `1 − exp(−3.315/s⁴)` | `weickert_diffusivity` |
//! | `CHARBONNIER` | `1/√(1 + s)` | `charbonnier_diffusivity` |
//!
//! # Explicit step
//! Each FED step of size `τ` adds `ΔL = (τ/2)·Σₙ (g_c + g_n)(L_n − L_c)` over
//! the 4-neighbours `n` of each pixel (a conservative five-point stencil).
//! At the image border OpenCV simply leaves out the neighbours that do not
//! exist (no flux through the border), and the four corner pixels get
//! `ΔL = 0`. The sum is taken in OpenCV's order: right, left, below, above
//! in the interior; right, below, above in the first column; left, below,
//! above in the last; right, left, below in the first row; right, left,
//! above in the last.

use super::Diffusivity;
use crate::image::fastmath_hal::exp32f;
use crate::image::float::FloatImage;
use rayon::prelude::*;

/// Weickert's constant `3.315` (`weickert_diffusivity`), which makes the
/// flux `g(s)·√s` peak at `s = 1`.
const WEICKERT_CM: f32 = 3.315;

/// `compute_diffusivity(Lx, Ly, Lflow, k, diffusivity)`.
pub(crate) fn conductivity(
    lx: &FloatImage,
    ly: &FloatImage,
    k: f32,
    diffusivity: Diffusivity,
) -> FloatImage {
    let inv = 1.0f32 / (k * k);
    // One loop per diffusivity, so that each compiles to a straight
    // (vectorised where the formula allows) loop.
    fn map(lx: &FloatImage, ly: &FloatImage, g: impl Fn(f32) -> f32) -> Vec<f32> {
        lx.data()
            .iter()
            .zip(ly.data())
            .map(|(&gx, &gy)| g(gx * gx + gy * gy))
            .collect()
    }
    let data: Vec<f32> = match diffusivity {
        Diffusivity::PmG1 => map(lx, ly, |m| exp32f(-inv * m)),
        Diffusivity::PmG2 => map(lx, ly, |m| 1.0f32 / (1.0f32 + m * inv)),
        Diffusivity::Weickert => map(lx, ly, |m| {
            let dl = inv * m;
            1.0f32 - exp32f(-WEICKERT_CM / (dl * dl * dl * dl))
        }),
        Diffusivity::Charbonnier => map(lx, ly, |m| 1.0f32 / (1.0f32 + inv * m).sqrt()),
    };
    FloatImage::from_vec(lx.width(), lx.height(), data).expect("same size as Lx")
}

/// Rows per band of the diffusion step (bands run in parallel).
const BAND_ROWS: usize = 32;

/// The original rows above and below a band (`None` at the image's edge).
type BandEdges = (Option<Vec<f32>>, Option<Vec<f32>>);

/// One explicit step in place: `Lt += step(Lt, Lf)·step_size`, where
/// `step_size` is `τ/2` (`non_linear_diffusion_step` then `add`).
///
/// Each output row needs the input rows `y − 1..=y + 1`, so the image is
/// updated row by row with the original of the row above kept aside (one
/// pass, no full-size scratch); bands of [`BAND_ROWS`] rows run in
/// parallel from copies of the original rows around them. Every pixel is
/// computed from the original values by the same expression, so the result
/// does not depend on the bands or the thread count.
pub(crate) fn diffusion_step(lt: &mut FloatImage, lf: &FloatImage, step_size: f32) {
    let (w, h) = (lt.width(), lt.height());
    if w < 2 || h < 2 {
        // OpenCV's stencil needs two rows and two columns; such levels do not
        // occur (AKAZE's smallest level is 80×40 beyond octave 0 and images
        // below 3×3 are rejected earlier).
        return;
    }
    let f = lf.data();
    let bands = h.div_ceil(BAND_ROWS);
    // The original rows just outside each band: above its first row, below its last.
    let edges: Vec<BandEdges> = (0..bands)
        .map(|b| {
            let (y0, y1) = (b * BAND_ROWS, ((b + 1) * BAND_ROWS).min(h));
            let above = (y0 > 0).then(|| lt.row(y0 - 1).to_vec());
            let below = (y1 < h).then(|| lt.row(y1).to_vec());
            (above, below)
        })
        .collect();
    lt.data_mut()
        .par_chunks_mut(BAND_ROWS * w)
        .zip(edges.par_iter())
        .enumerate()
        .for_each(|(b, (band, (above, below)))| {
            step_band(
                band,
                b * BAND_ROWS,
                w,
                h,
                f,
                above.as_deref(),
                below.as_deref(),
                step_size,
            );
        });
}

/// Updates the rows `y0..` held in `band`; `above` and `below` are the
/// original rows next to the band (`None` at the image's edge).
#[allow(clippy::too_many_arguments)]
fn step_band(
    band: &mut [f32],
    y0: usize,
    w: usize,
    h: usize,
    f: &[f32],
    above: Option<&[f32]>,
    below: Option<&[f32]>,
    step_size: f32,
) {
    let rows = band.len() / w;
    let mut prev = above.map(<[f32]>::to_vec).unwrap_or_else(|| vec![0.0; w]);
    let mut delta = vec![0.0f32; w];
    for r in 0..rows {
        let y = y0 + r;
        {
            let tc = &band[r * w..(r + 1) * w];
            let ta = (y > 0).then_some(&prev[..]);
            let tb = if y + 1 >= h {
                None
            } else if r + 1 < rows {
                Some(&band[(r + 1) * w..(r + 2) * w])
            } else {
                below
            };
            row_delta(y, w, h, ta, tc, tb, f, step_size, &mut delta);
        }
        let row = &mut band[r * w..(r + 1) * w];
        prev.copy_from_slice(row);
        for (v, &d) in row.iter_mut().zip(&delta) {
            *v += d;
        }
    }
}

/// `ΔL` of row `y` from the original rows above (`ta`), at (`tc`) and
/// below (`tb`) it, in OpenCV's order (module docs); the corners get 0.
#[allow(clippy::too_many_arguments)]
#[inline]
fn row_delta(
    y: usize,
    w: usize,
    h: usize,
    ta: Option<&[f32]>,
    tc: &[f32],
    tb: Option<&[f32]>,
    f: &[f32],
    step_size: f32,
    dst: &mut [f32],
) {
    let fc = &f[y * w..(y + 1) * w];
    if y == 0 || y == h - 1 {
        // First and last rows: no neighbour outside, corners stay 0.
        let (tn, fnb) = if y == 0 {
            (tb.expect("a row below"), &f[w..2 * w])
        } else {
            (ta.expect("a row above"), &f[(y - 1) * w..y * w])
        };
        dst[0] = 0.0;
        dst[w - 1] = 0.0;
        for x in 1..w - 1 {
            let s = (fc[x] + fc[x + 1]) * (tc[x + 1] - tc[x])
                + (fc[x] + fc[x - 1]) * (tc[x - 1] - tc[x])
                + (fc[x] + fnb[x]) * (tn[x] - tc[x]);
            dst[x] = s * step_size;
        }
        return;
    }
    let (ta, tb) = (ta.expect("a row above"), tb.expect("a row below"));
    let fa = &f[(y - 1) * w..y * w];
    let fb = &f[(y + 1) * w..(y + 2) * w];
    // The first column: right, below, above.
    let s = (fc[0] + fc[1]) * (tc[1] - tc[0])
        + (fc[0] + fb[0]) * (tb[0] - tc[0])
        + (fc[0] + fa[0]) * (ta[0] - tc[0]);
    dst[0] = s * step_size;
    interior_row(ta, tc, tb, fa, fc, fb, step_size, dst);
    // The last column: left, below, above.
    let e = w - 1;
    let s = (fc[e] + fc[e - 1]) * (tc[e - 1] - tc[e])
        + (fc[e] + fb[e]) * (tb[e] - tc[e])
        + (fc[e] + fa[e]) * (ta[e] - tc[e]);
    dst[e] = s * step_size;
}

/// Columns `1..w−1` of an interior row.
#[allow(clippy::too_many_arguments)]
#[inline]
fn interior_row(
    ta: &[f32],
    tc: &[f32],
    tb: &[f32],
    fa: &[f32],
    fc: &[f32],
    fb: &[f32],
    step_size: f32,
    dst: &mut [f32],
) {
    let w = tc.len();
    let (ta, tb, fa, fb, dst) = (&ta[..w], &tb[..w], &fa[..w], &fb[..w], &mut dst[..w]);
    for x in 1..w - 1 {
        let s = (fc[x] + fc[x + 1]) * (tc[x + 1] - tc[x])
            + (fc[x] + fc[x - 1]) * (tc[x - 1] - tc[x])
            + (fc[x] + fb[x]) * (tb[x] - tc[x])
            + (fc[x] + fa[x]) * (ta[x] - tc[x]);
        dst[x] = s * step_size;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Naive twin: the whole step into a zeroed scratch image, in OpenCV's
    /// term order, then added.
    fn naive_step(lt: &mut FloatImage, lf: &FloatImage, step_size: f32) {
        let (w, h) = (lt.width(), lt.height());
        let mut d = vec![0.0f32; w * h];
        let (t, f) = (lt.data(), lf.data());
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let term = |j: usize| (f[i] + f[j]) * (t[j] - t[i]);
                let corner = (x == 0 || x == w - 1) && (y == 0 || y == h - 1);
                if corner {
                    continue;
                }
                let s = if y == 0 {
                    term(i + 1) + term(i - 1) + term(i + w)
                } else if y == h - 1 {
                    term(i + 1) + term(i - 1) + term(i - w)
                } else if x == 0 {
                    term(i + 1) + term(i + w) + term(i - w)
                } else if x == w - 1 {
                    term(i - 1) + term(i + w) + term(i - w)
                } else {
                    term(i + 1) + term(i - 1) + term(i + w) + term(i - w)
                };
                d[i] = s * step_size;
            }
        }
        for (v, &d) in lt.data_mut().iter_mut().zip(&d) {
            *v += d;
        }
    }

    fn image(w: usize, h: usize, seed: u64) -> FloatImage {
        let mut s = seed;
        let data = (0..w * h)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (s >> 40) as f32 / (1u64 << 24) as f32
            })
            .collect();
        FloatImage::from_vec(w, h, data).unwrap()
    }

    proptest! {
        /// The banded in-place step gives the naive step's bits, across
        /// band boundaries and on any thread count.
        #[test]
        fn banded_step_matches_naive_step(w in 2usize..50, h in 2usize..100, seed in any::<u64>(),
                                          step in 0.01f32..4.0) {
            let lt = image(w, h, seed);
            let lf = image(w, h, seed ^ 0x5555);
            let mut want = lt.clone();
            naive_step(&mut want, &lf, step);
            for threads in [1, 2] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let mut got = lt.clone();
                pool.install(|| diffusion_step(&mut got, &lf, step));
                let bits = |im: &FloatImage| im.data().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                prop_assert_eq!(bits(&got), bits(&want));
            }
        }
    }
}
