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
    let data: Vec<f32> = lx
        .data()
        .iter()
        .zip(ly.data())
        .map(|(&gx, &gy)| {
            let m = gx * gx + gy * gy;
            match diffusivity {
                Diffusivity::PmG1 => exp32f(-inv * m),
                Diffusivity::PmG2 => 1.0f32 / (1.0f32 + m * inv),
                Diffusivity::Weickert => {
                    let dl = inv * m;
                    1.0f32 - exp32f(-WEICKERT_CM / (dl * dl * dl * dl))
                }
                Diffusivity::Charbonnier => 1.0f32 / (1.0f32 + inv * m).sqrt(),
            }
        })
        .collect();
    FloatImage::from_vec(lx.width(), lx.height(), data).expect("same size as Lx")
}

/// One explicit step in place: `Lt += step(Lt, Lf)·step_size`, where
/// `step_size` is `τ/2` (`non_linear_diffusion_step` then `add`).
///
/// Each output row needs input rows `y − 1..=y + 1`, so the step is computed
/// into `scratch` (one row pass, cache-friendly) before `lt` is updated.
pub(crate) fn diffusion_step(
    lt: &mut FloatImage,
    lf: &FloatImage,
    step_size: f32,
    scratch: &mut Vec<f32>,
) {
    let (w, h) = (lt.width(), lt.height());
    if w < 2 || h < 2 {
        // OpenCV's stencil needs two rows and two columns; such levels do not
        // occur (AKAZE's smallest level is 80×40 beyond octave 0 and images
        // below 3×3 are rejected earlier).
        return;
    }
    scratch.clear();
    scratch.resize(w * h, 0.0);
    let t = lt.data();
    let f = lf.data();
    for y in 0..h {
        let dst = &mut scratch[y * w..(y + 1) * w];
        let c = y * w;
        if y == 0 || y == h - 1 {
            // First and last rows: no neighbour outside, corners stay 0.
            let n = if y == 0 { c + w } else { c - w };
            for (x, d) in dst.iter_mut().enumerate().take(w - 1).skip(1) {
                let (i, j) = (c + x, n + x);
                let s = (f[i] + f[i + 1]) * (t[i + 1] - t[i])
                    + (f[i] + f[i - 1]) * (t[i - 1] - t[i])
                    + (f[i] + f[j]) * (t[j] - t[i]);
                *d = s * step_size;
            }
            continue;
        }
        let (a, b) = (c - w, c + w);
        // The first column: right, below, above.
        let s = (f[c] + f[c + 1]) * (t[c + 1] - t[c])
            + (f[c] + f[b]) * (t[b] - t[c])
            + (f[c] + f[a]) * (t[a] - t[c]);
        dst[0] = s * step_size;
        interior_row(t, f, c, w, step_size, dst);
        // The last column: left, below, above.
        let e = c + w - 1;
        let (ea, eb) = (e - w, e + w);
        let s = (f[e] + f[e - 1]) * (t[e - 1] - t[e])
            + (f[e] + f[eb]) * (t[eb] - t[e])
            + (f[e] + f[ea]) * (t[ea] - t[e]);
        dst[w - 1] = s * step_size;
    }
    for (v, &d) in lt.data_mut().iter_mut().zip(scratch.iter()) {
        *v += d;
    }
}

/// Columns `1..w−1` of row starting at `c` (not the first or last row).
#[inline]
fn interior_row(t: &[f32], f: &[f32], c: usize, w: usize, step_size: f32, dst: &mut [f32]) {
    let tc = &t[c..c + w];
    let ta = &t[c - w..c];
    let tb = &t[c + w..c + 2 * w];
    let fc = &f[c..c + w];
    let fa = &f[c - w..c];
    let fb = &f[c + w..c + 2 * w];
    for x in 1..w - 1 {
        let s = (fc[x] + fc[x + 1]) * (tc[x + 1] - tc[x])
            + (fc[x] + fc[x - 1]) * (tc[x - 1] - tc[x])
            + (fc[x] + fb[x]) * (tb[x] - tc[x])
            + (fc[x] + fa[x]) * (ta[x] - tc[x]);
        dst[x] = s * step_size;
    }
}
