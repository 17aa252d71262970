//! `cosf` and `sinf` as glibc (2.28 and later) computes them, for the
//! detectors that reproduce OpenCV calls to the C library's `cosf`/`sinf`
//! (AKAZE's FED step sizes and M-LDB rotation).
//!
//! # Why not `libm::cosf`
//! Neither is correctly rounded, and they round differently: on the FED
//! arguments `π(2k+1)/(4n+2)` of cycles up to 199 steps, glibc's `cosf`
//! differs from the correctly rounded value on 286 of 19 900, and the
//! `libm` crate's `cosf` gives different FED step sizes from glibc's on 3 of
//! the 15 level transitions of a 640×480 image (`tests/akaze_stages.rs`),
//! which moves every later evolution level by a few ulps. This module
//! agrees with x86_64 glibc 2.36 (Debian 12) on all 419 900 arguments checked
//! (those 19 900 and 200 000 uniform in [−7, 7] for each function).
//!
//! # Algorithm (Arm optimized-routines `math/cosf.c`, `sinf.c`, `sincosf.h`,
//! which glibc's `sysdeps/ieee754/flt-32` builds from)
//! The argument is widened to `f64`. Below π/4 a polynomial in `x²` is
//! evaluated directly; below 120 the argument is reduced once,
//! `n = round(x·2/π)` (via `x·(2/π)·2²⁴` truncated to `i32`, plus `2²³`,
//! shifted by 24), `r = x − n·π/2`, and the sine or cosine polynomial of
//! `r` chosen by the quadrant `n`, with the signs of the quadrant table.
//! Each polynomial step is a multiply then an add (no fused multiply-add),
//! in the order written below; the result is rounded to `f32` once.
//! Arguments of magnitude ≥ 120 (never used by the callers) fall back to
//! `libm`.

/// The polynomial coefficients of one table entry.
struct SinCos {
    c0: f64,
    c1: f64,
    c2: f64,
    c3: f64,
    c4: f64,
    s1: f64,
    s2: f64,
    s3: f64,
}

/// Entry 0: `cos` and `sin` (`-0x1.ffffffd0c621cp-2`, … as bit patterns).
const TABLE0: SinCos = SinCos {
    c0: 1.0,
    c1: f64::from_bits(0xBFDF_FFFF_FD0C_621C),
    c2: f64::from_bits(0x3FA5_5553_E106_8F19),
    c3: f64::from_bits(0xBF56_C087_E89A_359D),
    c4: f64::from_bits(0x3EF9_9343_027B_F8C3),
    s1: f64::from_bits(0xBFC5_5554_5995_A603),
    s2: f64::from_bits(0x3F81_1076_0523_0BC4),
    s3: f64::from_bits(0xBF29_94EB_3774_CF24),
};

/// Entry 1: `−cos` (used in quadrants 2 and 3), same sine polynomial.
const TABLE1: SinCos = SinCos {
    c0: -1.0,
    c1: f64::from_bits(0x3FDF_FFFF_FD0C_621C),
    c2: f64::from_bits(0xBFA5_5553_E106_8F19),
    c3: f64::from_bits(0x3F56_C087_E89A_359D),
    c4: f64::from_bits(0xBEF9_9343_027B_F8C3),
    ..TABLE0
};

/// `sign[4]`: the sign of the reduced argument per quadrant.
const SIGN: [f64; 4] = [1.0, -1.0, -1.0, 1.0];
/// `hpi_inv = 2/π·2²⁴`.
const HPI_INV: f64 = f64::from_bits(0x4164_5F30_6DC9_C883);
/// `hpi = π/2`.
const HPI: f64 = f64::from_bits(0x3FF9_21FB_5444_2D18);
/// `pio4f = (float)π/4` as bits `0x3F490FDB`.
const PIO4F: f32 = f32::from_bits(0x3F49_0FDB);
/// Below this |x| the routines return 1 (cos) and x (sin).
const TINY: f32 = f32::from_bits(0x3980_0000); // 2⁻¹²
/// Above this |x| the single-step reduction is not accurate.
const REDUCE_LIMIT: f32 = 120.0;

/// Top 12 bits of the float with the sign cleared, as the routines compare.
#[inline]
fn abstop12(x: f32) -> u32 {
    (x.to_bits() >> 20) & 0x7ff
}

/// `sinf_poly(x, x2, p, n)`: the sine polynomial for even `n`, the cosine
/// polynomial for odd `n`.
#[inline]
fn poly(x: f64, x2: f64, p: &SinCos, n: i32) -> f32 {
    if n & 1 == 0 {
        let x3 = x * x2;
        let s1 = p.s2 + x2 * p.s3;
        let x7 = x3 * x2;
        let s = x + x3 * p.s1;
        (s + x7 * s1) as f32
    } else {
        let x4 = x2 * x2;
        let c2 = p.c3 + x2 * p.c4;
        let c1 = p.c0 + x2 * p.c1;
        let x6 = x4 * x2;
        let c = c1 + x4 * p.c2;
        (c + x6 * c2) as f32
    }
}

/// `reduce_fast`: `(x − n·π/2, n)`.
#[inline]
fn reduce_fast(x: f64) -> (f64, i32) {
    let r = x * HPI_INV;
    let n = ((r as i32).wrapping_add(0x80_0000)) >> 24;
    (x - f64::from(n) * HPI, n)
}

/// glibc's `cosf`.
pub fn cosf(y: f32) -> f32 {
    let x = f64::from(y);
    if abstop12(y) < abstop12(PIO4F) {
        if abstop12(y) < abstop12(TINY) {
            return 1.0;
        }
        return poly(x, x * x, &TABLE0, 1);
    }
    if abstop12(y) < abstop12(REDUCE_LIMIT) {
        let (r, n) = reduce_fast(x);
        let s = SIGN[(n & 3) as usize];
        let p = if n & 2 != 0 { &TABLE1 } else { &TABLE0 };
        return poly(r * s, r * r, p, n ^ 1);
    }
    libm::cosf(y)
}

/// glibc's `sinf`.
pub fn sinf(y: f32) -> f32 {
    let x = f64::from(y);
    if abstop12(y) < abstop12(PIO4F) {
        if abstop12(y) < abstop12(TINY) {
            return y;
        }
        return poly(x, x * x, &TABLE0, 0);
    }
    if abstop12(y) < abstop12(REDUCE_LIMIT) {
        let (r, n) = reduce_fast(x);
        let s = SIGN[(n & 3) as usize];
        let p = if n & 2 != 0 { &TABLE1 } else { &TABLE0 };
        return poly(r * s, r * r, p, n);
    }
    libm::sinf(y)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `(x, cosf(x), sinf(x))` bit patterns from glibc (ctypes on x86_64);
    /// the first four are FED arguments where glibc is not correctly rounded.
    const GLIBC: [(u32, u32, u32); 7] = [
        (0x3F54E39C, 0x3F2C7752, 0x3F3D2FB0),
        (0x3FB16858, 0x3E3C28D2, 0x3F7BA420),
        (0x3F9F7681, 0x3EA37B7F, 0x3F729966),
        (0x3F5A4BBB, 0x3F286EAC, 0x3F40C94B),
        (0x40200000, 0xBF4D17BF, 0x3F193578),
        (0xC0800000, 0xBF275530, 0x3F41BDCF),
        (0x40C66666, 0x3F7F1D62, 0xBDAA2AE0),
    ];

    #[test]
    fn matches_glibc() {
        for (x, c, s) in GLIBC {
            let x = f32::from_bits(x);
            assert_eq!(cosf(x).to_bits(), c, "cosf({x})");
            assert_eq!(sinf(x).to_bits(), s, "sinf({x})");
        }
    }

    #[test]
    fn close_to_the_true_values() {
        let mut x = -7.0f32;
        while x < 7.0 {
            let (c, s) = (f64::from(x).cos(), f64::from(x).sin());
            assert!(
                (f64::from(cosf(x)) - c).abs() <= 1.2e-7 * c.abs().max(1e-3),
                "cos {x}"
            );
            assert!(
                (f64::from(sinf(x)) - s).abs() <= 1.2e-7 * s.abs().max(1e-3),
                "sin {x}"
            );
            x += 0.001;
        }
        assert_eq!(cosf(0.0), 1.0);
        assert_eq!(sinf(1e-5), 1e-5);
    }
}
