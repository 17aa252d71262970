//! Geometric verification: putative descriptor matches between two images
//! and the two-view model they agree on.
//!
//! # Overview
//! A VLAD ranking says which reference images *look* like the query; it
//! cannot say whether the same scene points are visible in both. Geometric
//! verification answers that: match the query's descriptors against a
//! candidate's ([`Matcher`]: Hamming by `popcount` for binary descriptors,
//! Euclidean for float ones, Lowe's ratio test, an optional mutual check),
//! then estimate the model the matches agree on by RANSAC ([`Ransac`]):
//! a homography by the normalised DLT (a downward or planar view) or a
//! fundamental matrix by the normalised 8-point algorithm (a general 3-D
//! scene). The inlier count measures how much of the scene the two views
//! share; [`crate::localise`] re-ranks the VLAD candidates by it.
//!
//! # Why our own solvers
//! The solvers need the eigenvector of the smallest eigenvalue of a 9 × 9
//! symmetric matrix, and a rank-2 projection that is a 3 × 3 symmetric
//! eigenproblem: cyclic Jacobi ([`linalg`](self) submodule, ≈ 100 lines)
//! does both, in `f64`, with a fixed order of operations and `libm::sqrt`,
//! so the results are the same bits on x86_64, aarch64 and armv7. nalgebra
//! would bring a large generic dependency into the core (today it arrives
//! only through the optional `study` feature's imageproc), and its SVD's
//! results across platforms are not specified bit for bit.
//!
//! # OpenCV parity
//! The kernels follow `modules/calib3d/src/fundam.cpp` (4.10):
//! normalisation, normal matrices, error measures and sample checks as in
//! `HomographyEstimatorCallback` and `run8Point`; RANSAC's iteration budget
//! is `RANSACUpdateNumIters`. The random samples differ (OpenCV's RNG, and
//! its 7-point samples for `FM_RANSAC`), and we refit on the inliers where
//! OpenCV refines by Levenberg–Marquardt, so the comparison with
//! `findHomography`/`findFundamentalMat` (`tests/geometry_opencv.rs`, the
//! fixtures from `tools/gen_geometry_fixtures.py`) asserts the same inlier
//! sets within RANSAC's tolerance, not bit-exactness.
//!
//! # Example
//! ```
//! use vpr::geometry::{Ransac, RansacParams};
//!
//! // Points shifted by (10, −5): a homography with every pair an inlier.
//! let src: Vec<[f64; 2]> = (0..20).map(|i| [(i * 37 % 100) as f64, (i * 53 % 90) as f64]).collect();
//! let dst: Vec<[f64; 2]> = src.iter().map(|p| [p[0] + 10.0, p[1] - 5.0]).collect();
//! let mut ransac = Ransac::new(RansacParams::default())?;
//! let fit = ransac.estimate(&src, &dst)?.expect("a model");
//! assert_eq!(fit.inliers, 20);
//! assert!((fit.model[2] - 10.0).abs() < 1e-9);
//! # Ok::<(), vpr::Error>(())
//! ```

mod fundamental;
mod homography;
mod linalg;
mod matching;
mod ransac;

#[doc(hidden)]
pub use matching::{DescriptorView, Match};
pub use matching::{MatchParams, Matcher};
#[doc(hidden)]
pub use ransac::Estimate;
pub use ransac::{Model, Ransac, RansacParams};
#[doc(hidden)]
pub use ransac::{MAX_ATTEMPTS, REFITS};
