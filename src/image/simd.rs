//! The run-time choice between the portable code and its AVX2 builds.
//!
//! Hot loops are written once, as portable Rust, and compiled a second time
//! with `#[target_feature(enable = "avx2")]` on x86_64; [`avx2`] picks the
//! build. Both perform the same IEEE operations in the same order (never a
//! fused multiply-add), so they give the same bits: the AVX2 build only has
//! wider registers to vectorise into.
//!
//! Set `VPR_FORCE_SCALAR=1` to run the portable build on an AVX2 machine:
//! CI runs the OpenCV parity tests both ways, so the build that ARM and
//! older x86 machines run is checked on x86 too. Property tests also call
//! both builds directly and compare them.

/// `true` when `VPR_FORCE_SCALAR=1` was set at the first call (only x86_64
/// has builds to choose between).
#[cfg(target_arch = "x86_64")]
fn scalar_forced() -> bool {
    static FORCED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *FORCED.get_or_init(|| std::env::var("VPR_FORCE_SCALAR").is_ok_and(|v| v == "1"))
}

/// Whether to run the AVX2 builds: the CPU has AVX2 and the portable path
/// is not forced.
#[inline]
pub fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        !scalar_forced() && std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}
