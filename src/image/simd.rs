//! The run-time choice between the portable code and its AVX2 and AVX-512
//! builds.
//!
//! Hot loops are written once, as portable Rust, and compiled again with
//! `#[target_feature(enable = "avx2")]` and, where OpenCV's wheel dispatches
//! AVX-512 kernels too, `#[target_feature(enable = "avx512f")]` on x86_64;
//! [`avx2`] and [`avx512`] pick the build. All perform the same IEEE
//! operations in the same order (never a fused multiply-add: Rust does not
//! contract `a * b + c`, whatever the target features), so they give the
//! same bits: the wider builds only have wider registers to vectorise into.
//! The portable loops are plain fixed-width blocks, which LLVM vectorises
//! for NEON on aarch64 as well; where it does so badly, `super::neon` has a
//! NEON build with the same bits, chosen by `neon()`.
//!
//! Set `VPR_FORCE_SCALAR=1` to run the portable build on an AVX2 (or ARM) machine:
//! CI runs the OpenCV parity tests both ways, so the build that ARM and
//! older x86 machines run is checked on x86 too. `VPR_FORCE_AVX2=1` caps the
//! choice at the AVX2 builds (to compare them with the AVX-512 builds on one
//! machine). Property tests also call the builds directly and compare them.

/// Whether the environment variable `name` was set to `1` at the first call.
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
fn env_flag(name: &str, cell: &'static std::sync::OnceLock<bool>) -> bool {
    *cell.get_or_init(|| std::env::var(name).is_ok_and(|v| v == "1"))
}

/// `true` when `VPR_FORCE_SCALAR=1` was set at the first call (only x86_64
/// and aarch64 have builds to choose between).
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
fn scalar_forced() -> bool {
    static FORCED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    env_flag("VPR_FORCE_SCALAR", &FORCED)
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

/// Whether to run the AVX-512 builds: the CPU has AVX-512F (and AVX2), and
/// neither `VPR_FORCE_SCALAR=1` nor `VPR_FORCE_AVX2=1` is set. Only x86_64
/// has AVX-512 builds, so only x86_64 asks.
#[cfg(target_arch = "x86_64")]
#[inline]
pub fn avx512() -> bool {
    static CAPPED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    avx2() && !env_flag("VPR_FORCE_AVX2", &CAPPED) && std::arch::is_x86_feature_detected!("avx512f")
}

/// Whether to run the NEON builds of `super::neon`: always on aarch64 (NEON
/// is in its base architecture), unless `VPR_FORCE_SCALAR=1` is set.
#[cfg(target_arch = "aarch64")]
#[inline]
pub fn neon() -> bool {
    !scalar_forced()
}

/// A build of a hot loop: the portable one or one of its x86_64 builds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Build {
    /// The portable code (every target; what ARM runs).
    Portable,
    /// The AVX2 build.
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// The AVX-512 build.
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Build {
    /// The widest build this CPU runs, as [`avx512`] and [`avx2`] choose.
    pub fn pick() -> Build {
        #[cfg(target_arch = "x86_64")]
        if avx512() {
            return Build::Avx512;
        } else if avx2() {
            return Build::Avx2;
        }
        Build::Portable
    }
}
