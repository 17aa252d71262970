//! Gaussian kernels exactly as OpenCV builds them.
//!
//! # Algorithm (`imgproc/src/smooth.dispatch.cpp`, `getGaussianKernelBitExact`)
//! For an odd or even length `n` and `σ > 0`, with `X = 2i − (n − 1)`
//! (OpenCV steps `X` by 2 from `1 − n`):
//! 1. `tᵢ = exp(X²·(−0.125/σ²))`, i.e. `exp(−x²/(2σ²))` at `x = X/2`, for
//!    the `⌊(n−1)/2⌋` outer taps;
//! 2. `sum = 2·Σtᵢ + 1` (+1 again for even `n`: both middle taps are 1);
//! 3. every tap is `tᵢ · (1/sum)`; the middle tap is `1/sum`.
//!
//! All of it is IEEE double arithmetic (OpenCV's `softdouble`, whose
//! operations are correctly rounded like hardware `f64`); `exp` is OpenCV's
//! own table-driven exponential (`soft_exp` here), which is not libm's and
//! differs from it in the last bits. [`gaussian_kernel_f32`] casts each tap
//! to `f32`, which is what `GaussianBlur` filters with on its floating-point
//! path (`createGaussianKernels` with `CV_32F`). Both are checked bit for bit
//! against `cv2.getGaussianKernel` in `tests/orb_stages.rs`.
//!
//! For `σ ≤ 0` OpenCV uses fixed binomial tables for `n ≤ 9`; those are
//! reproduced. Larger `n` with `σ ≤ 0` derive σ with a fused multiply-add in
//! soft float, which this module does not offer (it returns `None`).

/// `getGaussianKernelBitExact(n, σ)` as doubles, or `None` for `n == 0` or
/// an unsupported `σ ≤ 0` length (see the module docs).
pub fn gaussian_kernel_f64(n: usize, sigma: f64) -> Option<Vec<f64>> {
    if n == 0 {
        return None;
    }
    if sigma <= 0.0 {
        let table: &[f64] = match n {
            1 => &[1.0],
            3 => &[0.25, 0.5, 0.25],
            5 => &[0.0625, 0.25, 0.375, 0.25, 0.0625],
            7 => &[
                0.03125, 0.109375, 0.21875, 0.28125, 0.21875, 0.109375, 0.03125,
            ],
            9 => &[
                4.0 / 256.0,
                13.0 / 256.0,
                30.0 / 256.0,
                51.0 / 256.0,
                60.0 / 256.0,
                51.0 / 256.0,
                30.0 / 256.0,
                13.0 / 256.0,
                4.0 / 256.0,
            ],
            _ => return None,
        };
        return Some(table.to_vec());
    }
    let scale2x = -0.125 / (sigma * sigma);
    let half = (n - 1) / 2;
    let mut values = Vec::with_capacity(half);
    let mut sum = 0.0f64;
    let mut x = 1 - n as i64;
    for _ in 0..half {
        let t = soft_exp((x * x) as f64 * scale2x);
        values.push(t);
        sum += t;
        x += 2;
    }
    sum *= 2.0;
    sum += 1.0;
    if n.is_multiple_of(2) {
        sum += 1.0;
    }
    let mul1 = 1.0 / sum;
    let mut k = vec![0.0f64; n];
    for (i, t) in values.iter().enumerate() {
        k[i] = t * mul1;
        k[n - 1 - i] = k[i];
    }
    k[half] = mul1;
    if n.is_multiple_of(2) {
        k[half + 1] = mul1;
    }
    Some(k)
}

/// Fractional bits of the exponent table of [`soft_exp`] (`EXPTAB_SCALE`).
const EXPTAB_SCALE: u32 = 6;
/// `EXPPOLY_32F_A0`, a scale folded into the polynomial (≈ 0.00967).
const EXPPOLY_A0: f64 = f64::from_bits(0x3f83_ce0f_3e46_f431);
/// `1/ln 2` as OpenCV spells it (`0x3ff71547652b82fe`).
const INV_LN2: f64 = f64::from_bits(0x3ff7_1547_652b_82fe);
/// Polynomial coefficients of `2^x` on [−1/128, 1/128], highest first,
/// before division by [`EXPPOLY_A0`] (OpenCV's `f64_exp` raw constants).
const EXP_POLY: [u64; 5] = [
    0x3f55_e7aa_1566_c2a4,
    0x3f83_b2a7_2b4f_3cd3,
    0x3fac_6b08_d81f_ec75,
    0x3fce_bfbd_ff82_a45a,
    0x3fe6_2e42_fefa_39f1,
];
/// Exponents beyond which OpenCV clamps the scaled argument (`exp_max_val`).
const EXP_MAX_SCALED: f64 = 3000.0 * (1 << EXPTAB_SCALE) as f64;

/// OpenCV's soft-float `exp` (`core/src/softfloat.cpp`, `f64_exp`), from its
/// description: with `y = x·64/ln 2` and `k = cvRound(y)` (ties to even),
/// `exp(x) = 2^(k >> 6) · 2^((k & 63)/64) · P((y − k)/64)`, where the table
/// value `2^(j/64)` is the correctly rounded double (it equals libm's
/// `exp2`, checked for all 64 entries against OpenCV's table when this was
/// written) and `P` is a degree-5 polynomial scaled by `EXPPOLY_32F_A0`;
/// every operation is one IEEE double operation in OpenCV's order.
fn soft_exp(x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    if x.is_infinite() {
        return if x > 0.0 { x } else { 0.0 };
    }
    let prescale = INV_LN2 * (1 << EXPTAB_SCALE) as f64;
    let postscale = 1.0 / (1 << EXPTAB_SCALE) as f64;
    // OpenCV tests the biased exponent: |x| ≥ 2¹¹ is clamped.
    let biased_exp = ((x.to_bits() >> 52) & 0x7ff) as i32;
    let y = if biased_exp > 1023 + 10 {
        if x < 0.0 {
            -EXP_MAX_SCALED
        } else {
            EXP_MAX_SCALED
        }
    } else {
        x * prescale
    };
    let k = y.round_ties_even() as i32;
    let t = ((k >> EXPTAB_SCALE) + 1023).clamp(0, 2047) as u64;
    let pow2 = f64::from_bits(t << 52);
    let f = (y - y.round_ties_even()) * postscale;
    let c = EXP_POLY.map(|b| f64::from_bits(b) / EXPPOLY_A0);
    let a5 = 1.0 / EXPPOLY_A0;
    let poly = ((((c[0] * f + c[1]) * f + c[2]) * f + c[3]) * f + c[4]) * f + a5;
    let table = libm::exp2((k & ((1 << EXPTAB_SCALE) - 1)) as f64 / (1 << EXPTAB_SCALE) as f64);
    pow2 * EXPPOLY_A0 * table * poly
}

/// `getGaussianKernel(n, σ, CV_32F)`: [`gaussian_kernel_f64`] cast to `f32`.
pub fn gaussian_kernel_f32(n: usize, sigma: f64) -> Option<Vec<f32>> {
    gaussian_kernel_f64(n, sigma).map(|k| k.into_iter().map(|v| v as f32).collect())
}

/// `createGaussianKernels`' automatic size for an image of 8-bit depth
/// (`u8 == true`) or a floating-point depth:
/// `cvRound(σ·(u8 ? 3 : 4)·2 + 1) | 1`.
pub fn gaussian_ksize(sigma: f64, u8_depth: bool) -> usize {
    let m = if u8_depth { 3.0 } else { 4.0 };
    (super::fastmath::cv_round_f64(sigma * m * 2.0 + 1.0) | 1) as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_is_symmetric_and_normalised() {
        for (n, s) in [(7usize, 2.0f64), (9, 1.6), (20, 3.3), (13, 2.5)] {
            let k = gaussian_kernel_f64(n, s).unwrap();
            assert_eq!(k.len(), n);
            for i in 0..n {
                assert_eq!(k[i], k[n - 1 - i]);
            }
            assert!((k.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
        // Even length: both middle taps equal.
        let k = gaussian_kernel_f64(20, 3.3).unwrap();
        assert_eq!(k[9], k[10]);
    }

    #[test]
    fn soft_exp_is_close_to_exp() {
        for x in [-40.0, -3.3, -0.125, -1e-9, 0.0, 0.5, 2.0, 7.25] {
            let (a, b) = (soft_exp(x), f64::exp(x));
            assert!(((a - b) / b).abs() < 1e-14, "exp({x}): {a} vs {b}");
        }
        assert_eq!(soft_exp(f64::NEG_INFINITY), 0.0);
        assert!(soft_exp(f64::NAN).is_nan());
    }

    #[test]
    fn automatic_sizes() {
        assert_eq!(gaussian_ksize(2.0, true), 13);
        assert_eq!(gaussian_ksize(1.6, false), 15);
        assert_eq!(gaussian_kernel_f64(11, 0.0), None);
        assert_eq!(gaussian_kernel_f64(3, -1.0).unwrap(), vec![0.25, 0.5, 0.25]);
    }
}
