//! # vpr — visual place recognition for small drones, in pure Rust
//!
//! A drone flying a route must recognise places it has seen before. `vpr`
//! reproduces the pipeline of the study of local image descriptors for aerial
//! VPR: a local feature (ORB, BRISK, AKAZE, SIFT or SURF, each reproducing
//! OpenCV 4.10), a k-means visual dictionary, VLAD image descriptors and a
//! ball tree over the reference map; queries are ranked against the map and
//! judged by precision-recall and time per query.
//!
//! Modules, in pipeline order: [`bag`] (ROS bags as frame streams), [`image`] (gray images and OpenCV-compatible
//! primitives), [`features`] (detectors), [`vocab`] (k-means), [`vlad`],
//! [`index`] (ball tree), [`map`] (build, save, load, query), [`preset`]
//! (measured settings per frame size), [`dataset`]
//! (datasets.toml, loaders, the synthetic generator), [`eval`]
//! (precision-recall, recall@N, timing, reports), [`parity`] (comparison
//! against OpenCV reference outputs). The `vpr` command is a thin binary
//! over these; its argument types are not part of the library.
//!
//! # Cargo features
//! - `cli` (default): the `vpr` binary (clap) and progress bars (indicatif).
//! - `synthetic` (default): the embedded default dataset (its photographs,
//!   about 4 MB, are compiled in).
//!
//! A flight computer embedding the library builds it with
//! `--no-default-features`, with neither.
#![deny(missing_docs)]

pub mod bag;
pub mod compact;
pub mod dataset;
mod distance;
pub mod error;
pub mod eval;
pub mod features;
pub mod geometry;
pub mod image;
pub mod index;
pub mod localise;
pub mod map;
pub mod parity;
pub mod preset;
pub mod source;
#[cfg(feature = "study")]
pub mod study;
pub mod util;
pub mod vlad;
pub mod vocab;

pub use error::{Error, Result};
