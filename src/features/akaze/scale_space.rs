//! The evolution levels and their construction (`Allocate_Memory_Evolution`
//! and `create_nonlinear_scale_space`, `kaze/AKAZEFeatures.cpp:46-466`).
//!
//! # Level schedule
//! Octave `o` (from 0) has size `(int)(W/2ᵒ) × (int)(H/2ᵒ)`; octaves stop
//! before the first that is narrower than 80 or lower than 40 (octave 0 is
//! always kept). Each has `n_octave_layers` sublevels `j`, with
//!
//! - `esigma = 1.6·2^(j/layers + o)` (`powf` in `f32`), `etime = esigma²/2`;
//! - `sigma_size = cvRound(1.5·esigma/2ᵒ)`, the integer derivative scale;
//! - `border = cvRound(10√2·sigma_size) + 1` (MLDB; `12√2` for KAZE).
//!
//! For 4 layers: σ = 1.6, 1.90, 2.26, 2.69, 3.2, …; `sigma_size` 2, 3, 3, 4.
//!
//! # Construction
//! 1. `L₀ = GaussianBlur(I/255, 9×9, σ = 1.6, BORDER_REPLICATE)`;
//! 2. the contrast factor `k` from the 5×5, σ = 1 blur of `I/255`
//!    ([`contrast`](super::contrast));
//! 3. for each further level: start from the previous level's `L` (halved
//!    with `INTER_AREA` at a new octave, where `k` is multiplied by 0.75);
//!    `L_σ` = its 5×5, σ = 1 blur (`BORDER_REPLICATE`); the conductivity from
//!    the Scharr gradient of `L_σ`; then the FED cycle reaching
//!    `etime − etime_prev` ([`fed`](super::fed), [`diffusion`](super::diffusion));
//! 4. every level's response from its `L_σ` ([`hessian`](super::hessian)).

use super::contrast::{compute_kcontrast_smoothed, KCONTRAST_NBINS, KCONTRAST_PERCENTILE};
use super::diffusion::Diffusivity;
use super::diffusion::{conductivity_into, diffusion_step_into};
use super::evolution::{BufferPool, Level};
use super::fed::{fed_tau_by_process_time, TAU_MAX};
use super::hessian::hessian_response;
use crate::image::border::BorderMode;
use crate::image::float::FloatImage;
use crate::image::kernel::gaussian_kernel_f32;
use crate::image::resize_area::resize_area_f32;
use crate::image::sep_filter_sparse::sep_filter2d_sparse_into;
use crate::image::GrayImage;

/// `soffset`: the base scale of level 0, σ in pixels (`1.6f`).
pub(crate) const SOFFSET: f32 = 1.6;
/// `sderivatives`: σ of the 5×5 blur before derivatives.
const SDERIVATIVES: f32 = 1.0;
/// The 5×5 derivative blur size (`Size(5, 5)`).
const DERIVATIVE_BLUR_KSIZE: usize = 5;
/// Smallest width of an octave beyond the first.
const MIN_OCTAVE_WIDTH: usize = 80;
/// Smallest height of an octave beyond the first.
const MIN_OCTAVE_HEIGHT: usize = 40;
/// `kcontrast *= 0.75f` at each new octave.
const KCONTRAST_OCTAVE_FACTOR: f32 = 0.75;

/// The reach of the M-LDB pattern in units of `sigma_size`: `10·√2`
/// (`smax = 10.0f*sqrtf(2.0f)`).
pub(crate) fn smax_mldb() -> f32 {
    10.0f32 * 2.0f32.sqrt()
}

/// One evolution level's schedule (`MEvolution` without the images).
#[derive(Clone, Debug, PartialEq)]
pub struct LevelSpec {
    /// Level width, pixels.
    pub width: usize,
    /// Level height, pixels.
    pub height: usize,
    /// `esigma`: the level's scale σ in input pixels.
    pub esigma: f32,
    /// `etime = esigma²/2`: the diffusion time reached at this level.
    pub etime: f32,
    /// `sigma_size = cvRound(1.5·esigma/2ᵒ)`: the derivative scale in level pixels.
    pub sigma_size: usize,
    /// Octave index `o`.
    pub octave: usize,
    /// `2ᵒ`, input pixels per level pixel.
    pub octave_ratio: f32,
    /// Rows and columns skipped by the detector at each edge.
    pub border: usize,
}

/// `Allocate_Memory_Evolution`: the level schedule for a `w × h` image,
/// `n_octaves` octaves at most of `layers` levels each.
pub fn level_specs(w: usize, h: usize, n_octaves: usize, layers: usize) -> Vec<LevelSpec> {
    let mut specs = Vec::new();
    let smax = smax_mldb();
    for i in 0..n_octaves {
        let power = 1usize << i;
        let rfactor = 1.0f32 / power as f32;
        let lh = (h as f32 * rfactor) as usize;
        let lw = (w as f32 * rfactor) as usize;
        if (lw < MIN_OCTAVE_WIDTH || lh < MIN_OCTAVE_HEIGHT) && i != 0 {
            break;
        }
        for j in 0..layers {
            let esigma = SOFFSET * libm::powf(2.0f32, j as f32 / layers as f32 + i as f32);
            let sigma_size = crate::image::fastmath::cv_round(
                esigma * super::detect::DERIVATIVE_FACTOR / power as f32,
            )
            .max(0) as usize;
            specs.push(LevelSpec {
                width: lw,
                height: lh,
                esigma,
                etime: 0.5f32 * (esigma * esigma),
                sigma_size,
                octave: i,
                octave_ratio: power as f32,
                border: (crate::image::fastmath::cv_round(smax * sigma_size as f32) + 1) as usize,
            });
        }
    }
    specs
}

/// The FED step list of every level after the first.
pub fn fed_steps(specs: &[LevelSpec]) -> Vec<Vec<f32>> {
    specs
        .windows(2)
        .map(|p| fed_tau_by_process_time(p[1].etime - p[0].etime, TAU_MAX))
        .collect()
}

/// `GaussianBlur(src, Size(n, n), σ, σ, BORDER_REPLICATE)` on `f32`, of
/// the row-major `(data, w, h)` image `src`, into `dst`.
fn blur_replicate_into(src: (&[f32], usize, usize), n: usize, sigma: f32, dst: &mut [f32]) {
    let k = gaussian_kernel_f32(n, f64::from(sigma)).expect("valid Gaussian kernel");
    sep_filter2d_sparse_into(src, &k, &k, BorderMode::Replicate, dst).expect("a non-empty image");
}

/// `getGaussianKernelSize(soffset)`: `ceil(2(1 + (σ − 0.8)/0.3)) | 1`.
fn gaussian_kernel_size(sigma: f32) -> usize {
    let v = 2.0f32 * (1.0f32 + (sigma - 0.8f32) / 0.3f32);
    (libm::ceilf(v) as usize) | 1
}

/// `prepareInputImage`: `I·(1/255)` as `convertTo(CV_32F, 1.0/255.0)`.
pub fn input_image(image: &GrayImage) -> FloatImage {
    let mut data = vec![0.0f32; image.data().len()];
    input_into(image, &mut data);
    FloatImage::from_vec(image.width(), image.height(), data).expect("same size")
}

/// [`input_image`] into `dst`.
fn input_into(image: &GrayImage, dst: &mut [f32]) {
    let a = (1.0f64 / 255.0) as f32;
    for (d, &v) in dst.iter_mut().zip(image.data()) {
        *d = f32::from(v) * a + 0.0;
    }
}

/// What the construction observed, for the stage tests.
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    /// The contrast factor of the input image (before octave scaling).
    pub kcontrast: f32,
}

/// `create_nonlinear_scale_space` followed by
/// `Compute_Determinant_Hessian_Response`.
///
/// Each level is finished before the next starts: `L_σ` (the 5×5 blur of
/// the level's starting image), the conductivity from its Scharr gradient
/// (fused, no derivative images), then the level's response from `L_σ`
/// alongside its FED cycle (independent work, `rayon::join`). The FED
/// steps run out of place, the first from the previous level's `Lt` (or
/// its `INTER_AREA` half) and then back and forth between the level's `Lt`
/// and one scratch image, starting on the side that makes the last step
/// land in `Lt`; so no level is copied. `L_σ`, the conductivity and that
/// scratch are three images of the input's size, reused by every level.
pub fn build(
    image: &GrayImage,
    specs: &[LevelSpec],
    diffusivity: Diffusivity,
) -> (Vec<Level>, Trace) {
    build_with(image, specs, diffusivity, &BufferPool::default())
}

/// [`build`] with image buffers from `pool` (the scratch is given back to
/// it at the end; the levels' images by [`BufferPool::recycle`]).
pub(crate) fn build_with(
    image: &GrayImage,
    specs: &[LevelSpec],
    diffusivity: Diffusivity,
    pool: &BufferPool,
) -> (Vec<Level>, Trace) {
    let (w0, h0) = (image.width(), image.height());
    let n0 = w0 * h0;
    let mut img = pool.take(n0);
    input_into(image, &mut img);
    let tsteps = fed_steps(specs);
    let mut lt0 = pool.take(n0);
    blur_replicate_into(
        (&img, w0, h0),
        gaussian_kernel_size(SOFFSET),
        SOFFSET,
        &mut lt0,
    );
    let mut trace = Trace { kcontrast: 0.03 };
    let mut levels = Vec::with_capacity(specs.len());
    // OpenCV copies level 0's `Lsmooth` into its `Lt`: one image serves both.
    let (mut smooth, mut flow) = (Vec::new(), Vec::new());
    let (resp0, kcontrast) = rayon::join(
        || hessian_response((&lt0, w0, h0), specs[0].sigma_size, pool),
        || {
            (specs.len() > 1).then(|| {
                smooth = pool.take(n0);
                flow = pool.take(n0);
                let src = (&img[..], w0, h0);
                blur_replicate_into(src, DERIVATIVE_BLUR_KSIZE, SDERIVATIVES, &mut smooth);
                compute_kcontrast_smoothed(
                    (&smooth, w0, h0),
                    KCONTRAST_PERCENTILE,
                    KCONTRAST_NBINS,
                    &mut flow,
                )
            })
        },
    );
    levels.push(level(&specs[0], lt0, resp0));
    let Some(mut k) = kcontrast else {
        pool.give([img], usize::MAX);
        return (levels, trace);
    };
    trace.kcontrast = k;
    // The input image is no longer needed: its buffer is the FED scratch.
    let mut scratch = img;
    for i in 1..specs.len() {
        let spec = &specs[i];
        let (w, h) = (spec.width, spec.height);
        let n = w * h;
        let prev = &levels[i - 1];
        let resized = (spec.octave > specs[i - 1].octave).then(|| {
            k *= KCONTRAST_OCTAVE_FACTOR;
            resize_area_f32(&prev.lt, w, h)
        });
        let start = resized.as_ref().map_or(prev.lt.data(), FloatImage::data);
        let (smooth, flow) = (&mut smooth[..n], &mut flow[..n]);
        blur_replicate_into((start, w, h), DERIVATIVE_BLUR_KSIZE, SDERIVATIVES, smooth);
        conductivity_into((smooth, w, h), k, diffusivity, flow);
        let mut lt = pool.take(n);
        let steps = &tsteps[i - 1];
        let (resp, ()) = rayon::join(
            || hessian_response((smooth, w, h), spec.sigma_size, pool),
            || fed_cycle(start, flow, (w, h), steps, &mut lt, &mut scratch[..n]),
        );
        levels.push(level(spec, lt, resp));
    }
    pool.give([smooth, flow, scratch], usize::MAX);
    (levels, trace)
}

/// The FED cycle `steps` (sizes `τ`, each step `τ/2`) from `start` into `lt`,
/// with `scratch` for the steps in between (module docs of [`build`]).
fn fed_cycle(
    start: &[f32],
    flow: &[f32],
    size: (usize, usize),
    steps: &[f32],
    lt: &mut [f32],
    scratch: &mut [f32],
) {
    let Some((&first, rest)) = steps.split_first() else {
        lt.copy_from_slice(start);
        return;
    };
    // After the first step the image is in `lt` for an odd number of steps.
    let mut in_lt = steps.len() % 2 == 1;
    let dst = if in_lt { &mut *lt } else { &mut *scratch };
    diffusion_step_into(start, flow, size, first * 0.5f32, dst);
    for &tau in rest {
        if in_lt {
            diffusion_step_into(lt, flow, size, tau * 0.5f32, scratch);
        } else {
            diffusion_step_into(scratch, flow, size, tau * 0.5f32, lt);
        }
        in_lt = !in_lt;
    }
    debug_assert!(in_lt, "the last step lands in Lt");
}

/// The level of `spec` from its `Lt` and its response `(Lx, Ly, Ldet)`.
fn level(
    spec: &LevelSpec,
    lt: Vec<f32>,
    (lx, ly, ldet): (FloatImage, FloatImage, FloatImage),
) -> Level {
    Level {
        width: spec.width,
        height: spec.height,
        esigma: spec.esigma,
        sigma_size: spec.sigma_size,
        octave: spec.octave,
        octave_ratio: spec.octave_ratio,
        border: spec.border,
        lt: FloatImage::from_vec(spec.width, spec.height, lt).expect("w·h pixels"),
        lx,
        ly,
        ldet,
    }
}
