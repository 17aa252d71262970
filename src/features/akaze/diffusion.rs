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

use super::evolution::scharr_rows;
use crate::image::fastmath_hal::exp32f;
use crate::image::sep_filter_sparse::for_row_bands;

/// `KAZE::DiffusivityType`: the conductivity `g(s)`, `s = |∇L_σ|²/k²`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Diffusivity {
    /// `DIFF_PM_G1` (0): `exp(−s)`, favours high-contrast edges.
    PmG1,
    /// `DIFF_PM_G2` (1): `1/(1 + s)`, favours wide regions.
    PmG2,
    /// `DIFF_WEICKERT` (2): `1 − exp(−3.315/s⁴)`, smooths inside regions.
    Weickert,
    /// `DIFF_CHARBONNIER` (3): `1/√(1 + s)`.
    Charbonnier,
}

/// Weickert's constant `3.315` (`weickert_diffusivity`), which makes the
/// flux `g(s)·√s` peak at `s = 1`.
const WEICKERT_CM: f32 = 3.315;

/// `compute_diffusivity` on one row: `out = g(gx² + gy²)` with the contrast
/// factor `k`.
#[inline(always)]
fn conductivity_row_body(
    gx: &[f32],
    gy: &[f32],
    k: f32,
    diffusivity: Diffusivity,
    out: &mut [f32],
) {
    let inv = 1.0f32 / (k * k);
    // One loop per diffusivity, so that each compiles to a straight
    // (vectorised where the formula allows) loop.
    #[inline(always)]
    fn map(gx: &[f32], gy: &[f32], out: &mut [f32], g: impl Fn(f32) -> f32) {
        for ((o, &x), &y) in out.iter_mut().zip(gx).zip(gy) {
            *o = g(x * x + y * y);
        }
    }
    match diffusivity {
        Diffusivity::PmG1 => map(gx, gy, out, |m| exp32f(-inv * m)),
        Diffusivity::PmG2 => map(gx, gy, out, |m| 1.0f32 / (1.0f32 + m * inv)),
        Diffusivity::Weickert => map(gx, gy, out, |m| {
            let dl = inv * m;
            1.0f32 - exp32f(-WEICKERT_CM / (dl * dl * dl * dl))
        }),
        Diffusivity::Charbonnier => map(gx, gy, out, |m| 1.0f32 / (1.0f32 + inv * m).sqrt()),
    }
}

/// [`conductivity_row_body`] compiled for AVX2 (the same IEEE operations).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn conductivity_row_avx2(gx: &[f32], gy: &[f32], k: f32, d: Diffusivity, out: &mut [f32]) {
    conductivity_row_body(gx, gy, k, d, out)
}

/// [`conductivity_row_body`] on the widest vector unit available.
pub(crate) fn conductivity_row(gx: &[f32], gy: &[f32], k: f32, d: Diffusivity, out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if crate::image::simd::avx2() {
        // SAFETY: `avx2()` checked that the CPU supports AVX2.
        return unsafe { conductivity_row_avx2(gx, gy, k, d, out) };
    }
    conductivity_row_body(gx, gy, k, d, out)
}

/// `Scharr` of the row-major `(data, w, h)` image `lsmooth` (x and y) and
/// `compute_diffusivity` on them, into `out`, row by row: the derivatives
/// are never stored whole. In bands over the pool; no bit depends on them.
pub(crate) fn conductivity_into(
    lsmooth: (&[f32], usize, usize),
    k: f32,
    diffusivity: Diffusivity,
    out: &mut [f32],
) {
    let w = lsmooth.1;
    for_row_bands(w, lsmooth.2, 1, [out], |rows, [band]| {
        let (mut sx, mut sy) = scharr_rows(lsmooth, rows.start);
        let (mut gx, mut gy) = (vec![0.0f32; w], vec![0.0f32; w]);
        for row in band.chunks_exact_mut(w) {
            sx.next_row(&mut gx);
            sy.next_row(&mut gy);
            conductivity_row(&gx, &gy, k, diffusivity, row);
        }
    });
}

/// One explicit step from the row-major `w × h` image `src` into `dst`:
/// `dst = src + step(src, lf)·step_size`, where `step_size` is `τ/2`
/// (`non_linear_diffusion_step` then `add`).
///
/// Out of place, so every row reads the original rows around it directly;
/// rows run in bands over the pool, each pixel computed by the same
/// expression in any band, so the result does not depend on the thread count.
pub(crate) fn diffusion_step_into(
    src: &[f32],
    lf: &[f32],
    (w, h): (usize, usize),
    step_size: f32,
    dst: &mut [f32],
) {
    if w < 2 || h < 2 {
        // OpenCV's stencil needs two rows and two columns; such levels do not
        // occur (AKAZE's smallest level is 80×40 beyond octave 0 and images
        // below 3×3 are rejected earlier).
        dst[..w * h].copy_from_slice(&src[..w * h]);
        return;
    }
    for_row_bands(w, h, 1, [dst], |rows, [band]| {
        for (y, out) in rows.zip(band.chunks_exact_mut(w)) {
            step_row(y, w, h, src, lf, step_size, out);
        }
    });
}

/// Row `y` of the step: `out = Lt + ΔL` from the rows above, at and below
/// it, in OpenCV's order (module docs); the corners get `ΔL = 0`.
fn step_row(y: usize, w: usize, h: usize, t: &[f32], f: &[f32], step_size: f32, out: &mut [f32]) {
    let row = |v: usize| v * w..(v + 1) * w;
    let (tc, fc) = (&t[row(y)], &f[row(y)]);
    if y == 0 || y == h - 1 {
        // First and last rows: no neighbour outside, corners stay.
        let n = if y == 0 { 1 } else { h - 2 };
        let (tn, fnb) = (&t[row(n)], &f[row(n)]);
        out[0] = tc[0] + 0.0;
        out[w - 1] = tc[w - 1] + 0.0;
        for x in 1..w - 1 {
            let s = (fc[x] + fc[x + 1]) * (tc[x + 1] - tc[x])
                + (fc[x] + fc[x - 1]) * (tc[x - 1] - tc[x])
                + (fc[x] + fnb[x]) * (tn[x] - tc[x]);
            out[x] = tc[x] + s * step_size;
        }
        return;
    }
    let (ta, tb) = (&t[row(y - 1)], &t[row(y + 1)]);
    let (fa, fb) = (&f[row(y - 1)], &f[row(y + 1)]);
    // The first column: right, below, above.
    let s = (fc[0] + fc[1]) * (tc[1] - tc[0])
        + (fc[0] + fb[0]) * (tb[0] - tc[0])
        + (fc[0] + fa[0]) * (ta[0] - tc[0]);
    out[0] = tc[0] + s * step_size;
    interior_row([ta, tc, tb], [fa, fc, fb], step_size, out);
    // The last column: left, below, above.
    let e = w - 1;
    let s = (fc[e] + fc[e - 1]) * (tc[e - 1] - tc[e])
        + (fc[e] + fb[e]) * (tb[e] - tc[e])
        + (fc[e] + fa[e]) * (ta[e] - tc[e]);
    out[e] = tc[e] + s * step_size;
}

/// Columns `1..w−1` of an interior row (rows above, at and below it).
#[inline(always)]
fn interior_row_body(t: [&[f32]; 3], f: [&[f32]; 3], step_size: f32, out: &mut [f32]) {
    let w = out.len();
    let [ta, tc, tb] = t.map(|r| &r[..w]);
    let [fa, fc, fb] = f.map(|r| &r[..w]);
    for x in 1..w - 1 {
        let s = (fc[x] + fc[x + 1]) * (tc[x + 1] - tc[x])
            + (fc[x] + fc[x - 1]) * (tc[x - 1] - tc[x])
            + (fc[x] + fb[x]) * (tb[x] - tc[x])
            + (fc[x] + fa[x]) * (ta[x] - tc[x]);
        out[x] = tc[x] + s * step_size;
    }
}

/// [`interior_row_body`] compiled for AVX2 (the same IEEE operations).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn interior_row_avx2(t: [&[f32]; 3], f: [&[f32]; 3], step_size: f32, out: &mut [f32]) {
    interior_row_body(t, f, step_size, out)
}

/// [`interior_row_body`] on the widest vector unit available.
#[inline]
fn interior_row(t: [&[f32]; 3], f: [&[f32]; 3], step_size: f32, out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if crate::image::simd::avx2() {
        // SAFETY: `avx2()` checked that the CPU supports AVX2.
        return unsafe { interior_row_avx2(t, f, step_size, out) };
    }
    interior_row_body(t, f, step_size, out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::border::BorderMode;
    use crate::image::float::FloatImage;
    use crate::image::sep_filter::sep_filter2d;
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
        crate::image::test_float_image(w, h, seed, |s| (s >> 40) as f32 / (1u64 << 24) as f32)
    }

    fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|v| v.to_bits()).collect()
    }

    proptest! {
        /// The banded out-of-place step gives the naive step's bits, across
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
                let mut got = vec![0.0f32; w * h];
                pool.install(|| diffusion_step_into(lt.data(), lf.data(), (w, h), step, &mut got));
                prop_assert_eq!(bits(&got), bits(want.data()));
            }
        }

        /// The fused Scharr and conductivity gives the bits of whole
        /// Scharr images (the dense `sepFilter2D`) and the formula over
        /// them, for every diffusivity and thread count; the AVX2 row gives
        /// the portable row's bits.
        #[test]
        fn fused_conductivity_matches_whole_images(w in 1usize..90, h in 1usize..70, seed in any::<u64>(),
                                                   k in 0.001f32..0.2, which in 0usize..4) {
            let d = [Diffusivity::PmG1, Diffusivity::PmG2, Diffusivity::Weickert, Diffusivity::Charbonnier][which];
            let ls = image(w, h, seed);
            let b = BorderMode::Reflect101;
            let gx = sep_filter2d(&ls, &[-1.0, 0.0, 1.0], &[3.0, 10.0, 3.0], 0.0, b).unwrap();
            let gy = sep_filter2d(&ls, &[3.0, 10.0, 3.0], &[-1.0, 0.0, 1.0], 0.0, b).unwrap();
            let mut want = vec![0.0f32; w * h];
            conductivity_row_body(gx.data(), gy.data(), k, d, &mut want);
            for threads in [1, 2] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let mut got = vec![0.0f32; w * h];
                pool.install(|| conductivity_into((ls.data(), w, h), k, d, &mut got));
                prop_assert_eq!(bits(&got), bits(&want));
            }
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                let mut got = vec![0.0f32; w * h];
                // SAFETY: AVX2 was detected just above.
                unsafe { conductivity_row_avx2(gx.data(), gy.data(), k, d, &mut got) };
                prop_assert_eq!(bits(&got), bits(&want));
            }
        }

        /// The AVX2 interior row gives the portable row's bits.
        #[test]
        fn interior_row_builds_agree(w in 2usize..300, seed in any::<u64>(), step in 0.01f32..4.0) {
            let rows: Vec<FloatImage> = (0..6).map(|i| image(w, 1, seed + i)).collect();
            let t = [rows[0].data(), rows[1].data(), rows[2].data()];
            let f = [rows[3].data(), rows[4].data(), rows[5].data()];
            let mut want = vec![0.0f32; w];
            interior_row_body(t, f, step, &mut want);
            let mut got = vec![0.0f32; w];
            interior_row(t, f, step, &mut got);
            prop_assert_eq!(bits(&got), bits(&want));
        }
    }
}
