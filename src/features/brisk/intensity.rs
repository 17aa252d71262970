//! The smoothed intensity at a pattern point (`BRISK_Impl::smoothedIntensity`,
//! `brisk.cpp:547–720`).
//!
//! # Algorithm
//! A pattern point at `(xf, yf)` with smoothing `σ` is the mean of the image
//! over the square `[xf − σ, xf + σ] × [yf − σ, yf + σ]`, with the partly
//! covered border pixels weighted by their covered fraction. The weights are
//! fixed point with `scaling = int(2²²/area)` (`area = 4σ²`) per whole
//! pixel; the four corner pixels and the four edge strips get their
//! fractional weights and the interior full weight. When the square spans
//! more than a few pixels (`dx + dy > 2`) the edge strips and the interior
//! are box sums of the integral image, otherwise every pixel is visited.
//! The result is `(Σ + scaling2/2) / scaling2` with
//! `scaling2 = int(float(scaling)·area/1024)`: since the weights add up to
//! about 2²², this is the box mean ×1024, in integers (only comparisons and
//! differences of intensities are used). Two quirks of OpenCV are kept: in
//! the integral-image path the two bottom corner pixels are read one row
//! up and one column right of the box corners (its pointer walk), and for
//! `σ < 0.5` (never reached by the standard pattern, whose smallest σ is
//! 0.65) the bilinear interpolation gives the `(x, y+1)` pixel the weight
//! of `(x+1, y+1)` and vice versa.

/// `4194304.0` = 2²²: fixed-point weight of the whole box.
const SCALING_NUMERATOR: f64 = 4194304.0;

/// The fixed-point weights of a smoothing box of half-size `sigma`, which
/// depend on the pattern scale and ring only.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Smoothing {
    /// `sigma_half`.
    pub sigma: f32,
    /// `area = 4·σ²`.
    area: f32,
    /// `scaling = int(2²²/area)`: the weight of a whole pixel.
    scaling: i32,
    /// `scaling2 = int(float(scaling)·area/1024)`: the divisor of the sum.
    scaling2: i32,
}

impl Smoothing {
    /// The weights of `smoothedIntensity` for `sigma_half = sigma`.
    pub(crate) fn new(sigma: f32) -> Smoothing {
        let area = 4.0 * sigma * sigma;
        let scaling = (SCALING_NUMERATOR / area as f64) as i32;
        let scaling2 = ((scaling as f32 * area) as f64 / 1024.0) as i32;
        Smoothing {
            sigma,
            area,
            scaling,
            scaling2,
        }
    }
}

/// A pattern point: position relative to the keypoint and its smoothing box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct PatternPoint {
    pub x: f32,
    pub y: f32,
    pub smoothing: Smoothing,
}

/// The image and its integral image (`(w+1) × (h+1)` sums, `cv::integral`).
pub(crate) struct Sampler<'a> {
    pub img: &'a [u8],
    pub cols: usize,
    pub integral: &'a [i32],
}

impl Sampler<'_> {
    /// `smoothedIntensity` of the pattern point `p` around `(key_x, key_y)`.
    ///
    /// The caller guarantees that the square lies inside the image (the
    /// border test of `computeDescriptorsAndOrOrientation`).
    #[inline(always)]
    pub(crate) fn intensity(&self, key_x: f32, key_y: f32, p: PatternPoint) -> i32 {
        let xf = p.x + key_x;
        let yf = p.y + key_y;
        let cols = self.cols;
        let px = |x: i32, y: i32| self.img[y as usize * cols + x as usize] as i32;
        let sigma_half = p.smoothing.sigma;
        if sigma_half < 0.5 {
            let x = xf as i32;
            let y = yf as i32;
            let r_x = ((xf - x as f32) * 1024.0) as i32;
            let r_y = ((yf - y as f32) * 1024.0) as i32;
            let r_x_1 = 1024 - r_x;
            let r_y_1 = 1024 - r_y;
            let v = r_x_1 * r_y_1 * px(x, y)
                + r_x * r_y_1 * px(x + 1, y)
                + r_x * r_y * px(x, y + 1)
                + r_x_1 * r_y * px(x + 1, y + 1);
            return (v + 512) / 1024;
        }
        let (scaling, scaling2) = (p.smoothing.scaling, p.smoothing.scaling2);

        let x_1 = xf - sigma_half;
        let x1 = xf + sigma_half;
        let y_1 = yf - sigma_half;
        let y1 = yf + sigma_half;
        let x_left = (x_1 + 0.5) as i32;
        let y_top = (y_1 + 0.5) as i32;
        let x_right = (x1 + 0.5) as i32;
        let y_bottom = (y1 + 0.5) as i32;

        let r_x_1 = x_left as f32 - x_1 + 0.5;
        let r_y_1 = y_top as f32 - y_1 + 0.5;
        let r_x1 = x1 - x_right as f32 + 0.5;
        let r_y1 = y1 - y_bottom as f32 + 0.5;
        let dx = x_right - x_left - 1;
        let dy = y_bottom - y_top - 1;
        let sc = scaling as f32;
        let a = (r_x_1 * r_y_1 * sc) as i32;
        let b = (r_x1 * r_y_1 * sc) as i32;
        let c = (r_x1 * r_y1 * sc) as i32;
        let d = (r_x_1 * r_y1 * sc) as i32;
        let r_x_1_i = (r_x_1 * sc) as i32;
        let r_y_1_i = (r_y_1 * sc) as i32;
        let r_x1_i = (r_x1 * sc) as i32;
        let r_y1_i = (r_y1 * sc) as i32;

        if dx + dy > 2 {
            // OpenCV walks a pointer to the four corners and steps one row
            // short and one column too far (`ptr += dy·cols + 1`): the
            // bottom corner weights land on row `y_top + dy`, at columns
            // `x_left + dx + 2` and `x_left + 1`. Reproduced as is.
            let mut v = a * px(x_left, y_top);
            v += b * px(x_left + dx + 1, y_top);
            v += c * px(x_left + dx + 2, y_top + dy);
            v += d * px(x_left + 1, y_top + dy);
            let ic = cols + 1;
            let s = |row: i32, col: i32| self.integral[row as usize * ic + col as usize];
            let tmp1 = s(y_top, x_left + 1);
            let tmp2 = s(y_top, x_left + dx + 1);
            let tmp3 = s(y_top + 1, x_left + dx + 1);
            let tmp4 = s(y_top + 1, x_left + dx + 2);
            let tmp5 = s(y_top + dy + 1, x_left + dx + 2);
            let tmp6 = s(y_top + dy + 1, x_left + dx + 1);
            let tmp7 = s(y_top + dy + 2, x_left + dx + 1);
            let tmp8 = s(y_top + dy + 2, x_left + 1);
            let tmp9 = s(y_top + dy + 1, x_left + 1);
            let tmp10 = s(y_top + dy + 1, x_left);
            let tmp11 = s(y_top + 1, x_left);
            let tmp12 = s(y_top + 1, x_left + 1);
            // Box sums of a wrapping i32 table: exact modulo 2³², and every
            // box is small enough to be exact.
            let area4 =
                |p: i32, q: i32, r: i32, s: i32| p.wrapping_sub(q).wrapping_add(r).wrapping_sub(s);
            let upper = area4(tmp3, tmp2, tmp1, tmp12) * r_y_1_i;
            let middle = area4(tmp6, tmp3, tmp12, tmp9) * scaling;
            let left = area4(tmp9, tmp12, tmp11, tmp10) * r_x_1_i;
            let right = area4(tmp5, tmp4, tmp3, tmp6) * r_x1_i;
            let bottom = area4(tmp7, tmp6, tmp9, tmp8) * r_y1_i;
            return (v + upper + middle + left + right + bottom + scaling2 / 2) / scaling2;
        }

        // Small squares: every pixel, row by row.
        let mut v = a * px(x_left, y_top);
        for x in x_left + 1..=x_left + dx {
            v += r_y_1_i * px(x, y_top);
        }
        v += b * px(x_left + dx + 1, y_top);
        for y in y_top + 1..=y_top + dy {
            v += r_x_1_i * px(x_left, y);
            for x in x_left + 1..=x_left + dx {
                v += px(x, y) * scaling;
            }
            v += r_x1_i * px(x_left + dx + 1, y);
        }
        v += d * px(x_left, y_top + dy + 1);
        for x in x_left + 1..=x_left + dx {
            v += r_y1_i * px(x, y_top + dy + 1);
        }
        v += c * px(x_left + dx + 1, y_top + dy + 1);
        (v + scaling2 / 2) / scaling2
    }
}
