//! OpenCV's array math helpers `cv::hal::exp32f`, `cv::hal::magnitude32f`
//! and `cv::hal::fastAtan2`, as its portable code computes them.
//!
//! # Algorithm (`core/src/mathfuncs_core.simd.hpp`, OpenCV 4.10)
//! **`exp32f`** is not libm's `expf`. With `p = 64/ln 2` (`exp_prescale`):
//! 1. clamp `x` to `±3000·64/p` and scale: `t = x·(float)p`;
//! 2. `n = cvRound(t)` (half to even), `f = (t − n)·(1/64)`, so `f ∈ [−1/128, 1/128]`;
//! 3. `2^(n >> 6)` is built from the exponent bits `((n >> 6) + 127) << 23`
//!    (clamped to 0..255, so results below 2⁻¹²⁶ flush to zero or saturate);
//! 4. `2^((n & 63)/64)·A₀` comes from a 64-entry table and the remaining
//!    `e^(f·64/p…)` from the cubic `(((f + A₁)f + A₂)f + A₃)f + A₄`, whose
//!    coefficients are divided by `A₀` so the table absorbs it;
//! 5. `exp(x) ≈ 2^(n>>6) · table[n & 63] · poly(f)`, in that order, in `f32`.
//!
//! It differs from a correctly rounded `expf` by an ulp or so (`exp32f(1)`
//! is 1 ulp below `expf(1)`, `exp32f(−1)` is 1 ulp below `expf(−1)`) and
//! flushes to 0 below about −87.3, where `expf` returns subnormals. The SIMD and scalar branches of OpenCV perform the same
//! operations (no FMA in the baseline build), so one function reproduces both.
//!
//! **`magnitude32f`**: `sqrt(x·x + y·y)` in `f32`, multiply, multiply, add,
//! correctly rounded square root: identical to the obvious formula.
//!
//! **`fastAtan2`** (array form): the scalar [`fast_atan2`](super::fastmath::fast_atan2) on each
//! element; OpenCV's vector code evaluates the same polynomial in the same
//! order and selects the same octant corrections.

// The polynomial constants keep OpenCV's literal digits so that they can be
// checked against the source; Rust rounds them to the same doubles as C++.
#![allow(clippy::excessive_precision)]

/// `EXPTAB_SCALE`: the table resolves `2^(k/64)`.
const EXPTAB_SCALE: u32 = 6;
/// `EXPTAB_MASK`.
const EXPTAB_MASK: i32 = (1 << EXPTAB_SCALE) - 1;
/// `EXPPOLY_32F_A0`, folded into the table and divided out of the cubic.
const EXPPOLY_32F_A0: f64 = 0.967_037_113_957_233_771_912_584_041_367_200_440_928_8e-2;
/// `exp_prescale = 1.4426950408889634073599246810019·64` (`log₂e·64`; the
/// literal rounds to `LOG2_E`).
const EXP_PRESCALE: f64 = std::f64::consts::LOG2_E * 64.0;
/// `exp_postscale = 1/64`.
const EXP_POSTSCALE: f64 = 1.0 / 64.0;
/// `exp_max_val = 3000·64` (`log10(DBL_MAX) < 3000`).
const EXP_MAX_VAL: f64 = 3000.0 * 64.0;

/// `A4 = (float)(1.000000000000002438532970795181890933776 / A0)`.
const EXP_A4: f32 = (1.000_000_000_000_002_438_532_970_795_181_890_933_776 / EXPPOLY_32F_A0) as f32;
/// `A3 = (float)(.6931471805521448196800669615864773144641 / A0)`.
const EXP_A3: f32 =
    (0.693_147_180_552_144_819_680_066_961_586_477_314_464_1 / EXPPOLY_32F_A0) as f32;
/// `A2 = (float)(.2402265109513301490103372422686535526573 / A0)`.
const EXP_A2: f32 =
    (0.240_226_510_951_330_149_010_337_242_268_653_552_657_3 / EXPPOLY_32F_A0) as f32;
/// `A1 = (float)(.5550339366753125211915322047004666939128e-1 / A0)`.
const EXP_A1: f32 =
    (0.555_033_936_675_312_521_191_532_204_700_466_693_912_8e-1 / EXPPOLY_32F_A0) as f32;

/// `2^(j/64)` for j = 0..63, each the correctly rounded double (computed
/// with 50-digit decimal arithmetic).
const POW2_64THS: [f64; 64] = [
    1.0,
    1.0108892860517005,
    1.0218971486541166,
    1.0330248790212284,
    1.0442737824274138,
    1.0556451783605572,
    1.0671404006768237,
    1.0787607977571199,
    1.0905077326652577,
    1.102382583307841,
    1.1143867425958924,
    1.1265216186082418,
    1.1387886347566916,
    1.1511892299529827,
    1.1637248587775775,
    1.1763969916502812,
    1.189207115002721,
    1.202156731452703,
    1.215247359980469,
    1.22848053610687,
    1.241857812073484,
    1.255380757024691,
    1.2690509571917332,
    1.2828700160787783,
    1.2968395546510096,
    1.3109612115247644,
    1.3252366431597413,
    1.339667524053303,
    1.3542555469368927,
    1.3690024229745905,
    1.383909881963832,
    1.3989796725383112,
    std::f64::consts::SQRT_2,
    1.42961333839197,
    1.4451808069770467,
    1.460917794180647,
    1.4768261459394993,
    1.4929077282912648,
    1.5091644275934228,
    1.5255981507445384,
    1.5422108254079407,
    1.559004400237837,
    1.5759808451078865,
    1.593142151342267,
    1.6104903319492543,
    1.6280274218573478,
    1.645755478153965,
    1.6636765803267364,
    1.681792830507429,
    1.7001063537185235,
    1.718619298122478,
    1.7373338352737062,
    1.7562521603732995,
    1.7753764925265212,
    1.7947090750031072,
    1.8142521755003989,
    1.8340080864093424,
    1.8539791250833855,
    1.8741676341103,
    1.8945759815869656,
    1.9152065613971474,
    1.9360617934922943,
    1.9571441241754002,
    1.978456026387951,
];

/// `getExpTab32f()`: `(float)(2^(j/64)·A0)`, the product taken in double.
const EXP_TAB_F32: [f32; 64] = {
    let mut t = [0.0f32; 64];
    let mut j = 0;
    while j < 64 {
        t[j] = (POW2_64THS[j] * EXPPOLY_32F_A0) as f32;
        j += 1;
    }
    t
};

/// `cvRound(v)` (half to even) for |v| < 2²², without a libm call: the
/// integer is read from the bits of `v + 1.5·2²³`
/// ([`round_small_to_i32`](super::fastmath::round_small_to_i32)), not by a
/// float-to-int conversion, so loops using it vectorise (Rust's saturating
/// `as i32` is compiled lane by lane).
#[inline(always)]
pub fn cv_round_small(v: f32) -> i32 {
    super::fastmath::round_small_to_i32(v)
}

/// `cvFloor(v)` for |v| < 2²², without a libm call: the nearest integer,
/// minus one where it lies above `v` (an int-to-float conversion, exact
/// below 2²⁴, which vectorises).
#[inline(always)]
pub fn cv_floor_small(v: f32) -> i32 {
    let t = cv_round_small(v);
    t - i32::from((t as f32) > v)
}

/// `cv::hal::exp32f` of one value (see the module docs for how it differs
/// from `expf`).
#[inline]
pub fn exp32f(x: f32) -> f32 {
    let minval = (-EXP_MAX_VAL / EXP_PRESCALE) as f32;
    let maxval = (EXP_MAX_VAL / EXP_PRESCALE) as f32;
    let x0 = x.max(minval).min(maxval) * EXP_PRESCALE as f32;
    // |x0| ≤ 3000·64 < 2²² after the clamp.
    let xi = cv_round_small(x0);
    let f = (x0 - xi as f32) * EXP_POSTSCALE as f32;
    let t = ((xi >> EXPTAB_SCALE) + 127).clamp(0, 255);
    let scale = f32::from_bits((t as u32) << 23);
    let poly = (((f + EXP_A1) * f + EXP_A2) * f + EXP_A3) * f + EXP_A4;
    scale * EXP_TAB_F32[(xi & EXPTAB_MASK) as usize] * poly
}

/// `cv::hal::exp32f(src, dst, n)` in place.
#[inline]
pub fn exp32f_slice(v: &mut [f32]) {
    for x in v {
        *x = exp32f(*x);
    }
}

/// `cv::hal::magnitude32f`: `mag[i] = sqrt(x[i]² + y[i]²)`.
///
/// # Panics
/// If the slices differ in length.
#[inline]
pub fn magnitude32f(x: &[f32], y: &[f32], mag: &mut [f32]) {
    assert!(
        x.len() == y.len() && x.len() == mag.len(),
        "length mismatch"
    );
    for ((m, &a), &b) in mag.iter_mut().zip(x).zip(y) {
        *m = (a * a + b * b).sqrt();
    }
}

/// `(float)DBL_EPSILON`, added to the denominator so that (0, 0) gives 0.
const ATAN2_EPS: f32 = f64::EPSILON as f32;
/// `atan2_p1..p7` of `mathfuncs_core.simd.hpp`, each times `(float)(180/π)`.
const DEG_PER_RAD: f32 = (180.0 / std::f64::consts::PI) as f32;
#[allow(clippy::excessive_precision)]
const ATAN2_P: [f32; 4] = [
    0.999_787_841_279_480_7_f32 * DEG_PER_RAD,
    -0.325_808_397_464_097_5_f32 * DEG_PER_RAD,
    0.155_578_651_846_328_1_f32 * DEG_PER_RAD,
    -0.044_326_555_547_921_28_f32 * DEG_PER_RAD,
];

/// `cv::hal::fastAtan2(y, x, angle, n, true)`: angles in degrees, [0, 360).
///
/// Written as OpenCV's vector code (`v_atan_f32`): `c = min/(max + ε)` and
/// selects instead of branches, which performs exactly the operations of
/// the scalar [`fast_atan2`](super::fastmath::fast_atan2) (at |x| = |y| both pick the same quotient) and
/// lets the compiler vectorise the loop.
///
/// # Panics
/// If the slices differ in length.
#[inline]
pub fn fast_atan2_slice(y: &[f32], x: &[f32], angle: &mut [f32]) {
    assert!(
        x.len() == y.len() && x.len() == angle.len(),
        "length mismatch"
    );
    for ((a, &yy), &xx) in angle.iter_mut().zip(y).zip(x) {
        let (ax, ay) = (xx.abs(), yy.abs());
        let c = ax.min(ay) / (ax.max(ay) + ATAN2_EPS);
        let c2 = c * c;
        let mut v = (((ATAN2_P[3] * c2 + ATAN2_P[2]) * c2 + ATAN2_P[1]) * c2 + ATAN2_P[0]) * c;
        v = if ax >= ay { v } else { 90.0 - v };
        v = if xx < 0.0 { 180.0 - v } else { v };
        v = if yy < 0.0 { 360.0 - v } else { v };
        *a = v;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp32f_matches_opencv_bits() {
        // Inputs and outputs of cv2.exp on OpenCV 4.10 (setUseOptimized(False)).
        let cases: [(u32, u32); 16] = [
            (0x8000_0000, 0x3f80_0000),
            (0xb22b_cc77, 0x3f80_0000),
            (0xbf00_0000, 0x3f1b_4598),
            (0xbf80_0000, 0x3ebc_5ab2),
            (0xc016_1e4f, 0x3dc4_2d67),
            (0xc0f8_a3d7, 0x39dd_5c7f),
            (0xc148_0000, 0x367a_176d),
            (0xc1a0_0000, 0x310d_a432),
            (0xc2ae_0000, 0x00b3_36ce),
            (0xc2c8_0000, 0x0000_0000),
            (0x3e80_0000, 0x3fa4_5af2),
            (0x3f80_0000, 0x402d_f854),
            (0x4053_3333, 0x41d8_e6ac),
            (0xbc49_85f0, 0x3f7c_ded7),
            (0xc0b1_c711, 0x3b7d_5bbf),
            (0xbf7f_be77, 0x3ebc_8af0),
        ];
        for (x, y) in cases {
            let got = exp32f(f32::from_bits(x));
            assert_eq!(got.to_bits(), y, "exp32f({})", f32::from_bits(x));
        }
    }

    #[test]
    fn table_is_powers_of_two() {
        for (j, &t) in EXP_TAB_F32.iter().enumerate() {
            let exact = (2f64).powf(j as f64 / 64.0) * EXPPOLY_32F_A0;
            assert!((t as f64 - exact).abs() <= exact * 1e-7);
        }
    }

    proptest::proptest! {
        #[test]
        fn exp32f_is_close_to_exp(x in -80f32..10.0) {
            // The argument is scaled by 64/ln 2 in f32, a relative rounding
            // of 2⁻²⁴ that becomes an absolute error of |x|·2⁻²⁴ in the
            // exponent; the table and cubic add about 1e-6.
            let e = (x as f64).exp();
            let bound = 1e-6 + x.abs() as f64 * 2f64.powi(-24) * 2.0;
            proptest::prop_assert!((exp32f(x) as f64 - e).abs() <= e * bound);
        }
    }

    proptest::proptest! {
        #[test]
        fn small_rounding_matches_cv_round_and_floor(v in -4_194_303f32..4_194_303.0) {
            proptest::prop_assert_eq!(cv_round_small(v), super::super::fastmath::cv_round(v));
            proptest::prop_assert_eq!(cv_floor_small(v), super::super::fastmath::cv_floor(v as f64));
        }

        /// Fine fractions near the bins' range, where the floor and the
        /// tie cases of every SIFT bin coordinate lie.
        #[test]
        fn small_rounding_matches_near_zero(v in -16f32..16.0) {
            proptest::prop_assert_eq!(cv_round_small(v), super::super::fastmath::cv_round(v));
            proptest::prop_assert_eq!(cv_floor_small(v), super::super::fastmath::cv_floor(v as f64));
        }

        #[test]
        fn small_rounding_of_halves(k in -100_000i32..100_000) {
            let v = k as f32 + 0.5;
            proptest::prop_assert_eq!(cv_round_small(v), super::super::fastmath::cv_round(v));
        }
    }

    proptest::proptest! {
        #[test]
        fn vector_atan_matches_scalar(y in -300f32..300.0, x in -300f32..300.0, k in 0u8..4) {
            // Exercise the |x| = |y| and zero cases too.
            let (y, x) = match k { 0 => (y, x), 1 => (x, x), 2 => (-x, x), _ => (0.0, x) };
            let mut a = [0.0f32];
            fast_atan2_slice(&[y], &[x], &mut a);
            proptest::prop_assert_eq!(a[0].to_bits(), super::super::fastmath::fast_atan2(y, x).to_bits());
        }
    }

    #[test]
    fn magnitude_and_angles() {
        let (x, y) = ([3.0f32, 0.0, -1.0], [4.0f32, 0.0, 0.0]);
        let mut m = [0.0f32; 3];
        magnitude32f(&x, &y, &mut m);
        assert_eq!(m, [5.0, 0.0, 1.0]);
        let mut a = [0.0f32; 3];
        fast_atan2_slice(&y, &x, &mut a);
        assert_eq!(a[1], 0.0);
        assert!((a[2] - 180.0).abs() < 1e-3);
    }
}
