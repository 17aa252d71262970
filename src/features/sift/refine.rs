//! SIFT step 4: sub-pixel refinement of a DoG extremum, contrast and edge
//! rejection, and the keypoint's fields.
//!
//! # Algorithm (`adjustLocalExtrema`, `features2d/src/sift.simd.hpp`; Lowe 2004 §4)
//! Around sample `(c, r)` of DoG layer `l`, with `D` scaled by `1/255`:
//! 1. gradient `g = (∂D/∂x, ∂D/∂y, ∂D/∂σ)` by central differences (×½) and
//!    Hessian `H` (second differences, cross terms ×¼);
//! 2. offset `x̂ = −H⁻¹g`, solved by Cramer's rule in `f32` exactly as
//!    `Matx33f::solve(DECOMP_LU)` does ([`matx33f_solve`]; a singular `H`
//!    gives `x̂ = 0`);
//! 3. if every |x̂ᵢ| < ½ the extremum is refined; otherwise the sample moves
//!    by `cvRound(x̂)` and the step repeats, at most `SIFT_MAX_INTERP_STEPS`
//!    times, failing if it leaves layers 1..s or the 5-pixel border;
//! 4. contrast `D̂ = D + ½ gᵀx̂`; reject if `|D̂|·s < contrast_threshold`;
//! 5. edge test on the 2×2 spatial Hessian: reject if `det ≤ 0` or
//!    `tr²·e ≥ (e + 1)²·det` (`e` = edge threshold).
//!
//! # Conventions (OpenCV's keypoint fields, before the final halving)
//! - `pt = (c + x̂_c, r + x̂_r)·2ᵒ`;
//! - `octave = o | l << 8 | cvRound((x̂_σ + 0.5)·255) << 16` (the sub-layer
//!   offset packed into bits 16..23, evaluated in double as in C++);
//! - `size = σ·2^((l + x̂_σ)/s)·2ᵒ·2` (`powf`, the platform's `f32` pow);
//! - `response = |D̂|`.

use crate::features::KeyPoint;
use crate::image::fastmath::{cv_round, cv_round_f64};
use crate::image::float::FloatImage;
use crate::image::solve::matx33f_solve;

/// `SIFT_IMG_BORDER`: extrema closer than this to the image edge are ignored.
pub(crate) const SIFT_IMG_BORDER: usize = 5;
/// `SIFT_MAX_INTERP_STEPS`.
const SIFT_MAX_INTERP_STEPS: usize = 5;
/// `1/(255·SIFT_FIXPT_SCALE)`: DoG values to the 0..1 intensity scale.
const IMG_SCALE: f32 = 1.0 / 255.0;

/// Thresholds of the refinement, as the `f32` values OpenCV passes.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RefineParams {
    /// `nOctaveLayers`.
    pub n_layers: usize,
    /// `(float)contrastThreshold`.
    pub contrast_threshold: f32,
    /// `(float)edgeThreshold`.
    pub edge_threshold: f32,
    /// `(float)sigma`.
    pub sigma: f32,
}

/// A refined extremum: its keypoint and the sample it converged to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Refined {
    /// The keypoint (angle not yet assigned: 0).
    pub kpt: KeyPoint,
    /// Final DoG layer.
    pub layer: usize,
    /// Final row.
    pub r: usize,
    /// Final column.
    pub c: usize,
}

/// Why [`adjust_local_extremum`] rejects an extremum.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Rejection {
    /// The interpolation left the layers or the border, diverged, or did not
    /// converge in `SIFT_MAX_INTERP_STEPS` steps.
    Unstable,
    /// `|D(x̂)|·s` below `contrastThreshold`.
    Contrast,
    /// The principal-curvature ratio test (`edgeThreshold`).
    Edge,
}

/// `adjustLocalExtrema`: refines the extremum at (`c`, `r`) of DoG layer
/// `layer` of octave `octave`, or says why it is rejected.
///
/// `gauss` holds the `n_layers + 3` Gaussian images of that octave; DoG
/// sample `l` at (x, y) is read as `gauss[l + 1] − gauss[l]` there, the one
/// IEEE subtraction OpenCV's `buildDoGPyramid` stores, so the values are
/// those of its DoG images without the images being built.
pub(crate) fn adjust_local_extremum(
    gauss: &[FloatImage],
    octave: usize,
    layer: usize,
    r: usize,
    c: usize,
    p: &RefineParams,
) -> Result<Refined, Rejection> {
    let deriv_scale = IMG_SCALE * 0.5;
    let second_deriv_scale = IMG_SCALE;
    let cross_deriv_scale = IMG_SCALE * 0.25;
    let (mut layer, mut r, mut c) = (layer as i64, r as i64, c as i64);
    let (mut xi, mut xr, mut xc) = (0.0f32, 0.0f32, 0.0f32);
    let (w, h) = (gauss[0].width() as i64, gauss[0].height() as i64);
    let border = SIFT_IMG_BORDER as i64;
    let at = |l: i64, y: i64, x: i64| {
        let (l, x, y) = (l as usize, x as usize, y as usize);
        gauss[l + 1].get(x, y) - gauss[l].get(x, y)
    };
    // First derivatives (x, y, σ) by central differences, as OpenCV's `dD`.
    let gradient = |l: i64, r: i64, c: i64| {
        [
            (at(l, r, c + 1) - at(l, r, c - 1)) * deriv_scale,
            (at(l, r + 1, c) - at(l, r - 1, c)) * deriv_scale,
            (at(l + 1, r, c) - at(l - 1, r, c)) * deriv_scale,
        ]
    };
    // The in-layer second derivatives (dxx, dyy, dxy) of the Hessian.
    let hessian_xy = |l: i64, r: i64, c: i64| {
        let v2 = at(l, r, c) * 2.0;
        let dxx = (at(l, r, c + 1) + at(l, r, c - 1) - v2) * second_deriv_scale;
        let dyy = (at(l, r + 1, c) + at(l, r - 1, c) - v2) * second_deriv_scale;
        let dxy = (at(l, r + 1, c + 1) - at(l, r + 1, c - 1) - at(l, r - 1, c + 1)
            + at(l, r - 1, c - 1))
            * cross_deriv_scale;
        (dxx, dyy, dxy)
    };

    let mut converged = false;
    for _ in 0..SIFT_MAX_INTERP_STEPS {
        let (l, prev, next) = (layer, layer - 1, layer + 1);
        let g = gradient(l, r, c);
        let (dxx, dyy, dxy) = hessian_xy(l, r, c);
        let v2 = at(l, r, c) * 2.0;
        let dss = (at(next, r, c) + at(prev, r, c) - v2) * second_deriv_scale;
        let dxs = (at(next, r, c + 1) - at(next, r, c - 1) - at(prev, r, c + 1)
            + at(prev, r, c - 1))
            * cross_deriv_scale;
        let dys = (at(next, r + 1, c) - at(next, r - 1, c) - at(prev, r + 1, c)
            + at(prev, r - 1, c))
            * cross_deriv_scale;
        let x = matx33f_solve([[dxx, dxy, dxs], [dxy, dyy, dys], [dxs, dys, dss]], g);
        xi = -x[2];
        xr = -x[1];
        xc = -x[0];
        if xi.abs() < 0.5 && xr.abs() < 0.5 && xc.abs() < 0.5 {
            converged = true;
            break;
        }
        let lim = (i32::MAX / 3) as f32;
        if xi.abs() > lim || xr.abs() > lim || xc.abs() > lim {
            return Err(Rejection::Unstable);
        }
        c += i64::from(cv_round(xc));
        r += i64::from(cv_round(xr));
        layer += i64::from(cv_round(xi));
        if layer < 1
            || layer > p.n_layers as i64
            || c < border
            || c >= w - border
            || r < border
            || r >= h - border
        {
            return Err(Rejection::Unstable);
        }
    }
    if !converged {
        return Err(Rejection::Unstable);
    }

    let g = gradient(layer, r, c);
    // Matx::dot starts from 0 and adds in index order.
    let t = g[0] * xc + g[1] * xr + g[2] * xi;
    let contr = at(layer, r, c) * IMG_SCALE + t * 0.5;
    if contr.abs() * (p.n_layers as f32) < p.contrast_threshold {
        return Err(Rejection::Contrast);
    }
    let (dxx, dyy, dxy) = hessian_xy(layer, r, c);
    let tr = dxx + dyy;
    let det = dxx * dyy - dxy * dxy;
    let e = p.edge_threshold;
    if det <= 0.0 || tr * tr * e >= (e + 1.0) * (e + 1.0) * det {
        return Err(Rejection::Edge);
    }

    let scale = (1u32 << octave) as f32;
    let sub_layer = cv_round_f64((f64::from(xi) + 0.5) * 255.0);
    let kpt = KeyPoint {
        x: (c as f32 + xc) * scale,
        y: (r as f32 + xr) * scale,
        // The platform's powf, not `libm`'s: OpenCV calls glibc's `powf`, and
        // musl's (the `libm` crate) differs from it in the last bit on ~10% of
        // keypoints (measured on aero1). See the image module's determinism notes.
        size: p.sigma * 2f32.powf((layer as f32 + xi) / p.n_layers as f32) * scale * 2.0,
        angle: 0.0,
        response: contr.abs(),
        octave: octave as i32 + ((layer as i32) << 8) + (sub_layer << 16),
        class_id: -1,
    };
    Ok(Refined {
        kpt,
        layer: layer as usize,
        r: r as usize,
        c: c as usize,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Gaussian images whose DoG stack has a single isotropic blob at
    /// (cx, cy) in layer 2 (each image the previous plus its DoG layer).
    fn blob_stack(cx: f32, cy: f32) -> Vec<FloatImage> {
        let dog: Vec<FloatImage> = (0..5)
            .map(|l| {
                let amp = [2.0f32, 6.0, 10.0, 6.0, 2.0][l];
                let data = (0..32 * 32)
                    .map(|i| {
                        let (x, y) = ((i % 32) as f32, (i / 32) as f32);
                        let d2 = (x - cx).powi(2) + (y - cy).powi(2);
                        amp * (-d2 / 8.0).exp()
                    })
                    .collect();
                FloatImage::from_vec(32, 32, data).unwrap()
            })
            .collect();
        let mut gauss = vec![FloatImage::filled(32, 32, 0.0)];
        for d in &dog {
            let last = gauss.last().unwrap();
            let data = last
                .data()
                .iter()
                .zip(d.data())
                .map(|(a, b)| a + b)
                .collect();
            gauss.push(FloatImage::from_vec(32, 32, data).unwrap());
        }
        gauss
    }

    #[test]
    fn blob_refines_to_its_centre() {
        let gauss = blob_stack(15.3, 16.2);
        let p = RefineParams {
            n_layers: 3,
            contrast_threshold: 0.04,
            edge_threshold: 10.0,
            sigma: 1.6,
        };
        let k = adjust_local_extremum(&gauss, 0, 2, 16, 15, &p).unwrap();
        assert!((k.kpt.x - 15.3).abs() < 0.05 && (k.kpt.y - 16.2).abs() < 0.05);
        assert_eq!(k.kpt.octave & 0xffff, 2 << 8);
        assert!((k.kpt.response - 10.0 / 255.0).abs() < 1e-3);
        // Too weak for a high contrast threshold.
        let strict = RefineParams {
            contrast_threshold: 0.2,
            ..p
        };
        assert!(adjust_local_extremum(&gauss, 0, 2, 16, 15, &strict).is_err());
    }
}
