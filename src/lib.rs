//! # vpr — visual place recognition for small drones, in pure Rust
//!
//! A drone flying a route must recognise places it has seen before. `vpr`
//! reproduces the pipeline of the study of local image descriptors for aerial
//! VPR: a local feature (ORB, BRISK, AKAZE, SIFT or SURF, each reproducing
//! OpenCV 4.10), a k-means visual dictionary, VLAD image descriptors and an
//! exact nearest-neighbour search over the reference map (a ball tree, a
//! flat scan or a block-sparse scan, whichever the map's vectors favour);
//! queries are ranked against the map and judged by precision-recall and
//! time per query.
//!
//! # The flight core
//! Built with `default-features = false`, the crate is what a flight
//! computer needs and nothing else, in pipeline order:
//! - [`source`]: where frames come from (a folder, memory);
//! - [`image`]: gray images and the OpenCV-compatible primitives every
//!   detector shares;
//! - [`features`]: the detectors and their registry;
//! - [`vocab`]: the k-means visual dictionary;
//! - [`vlad`]: VLAD image descriptors;
//! - [`index`]: the exact k-NN search;
//! - [`compact`]: PCA-projected and quantised map vectors;
//! - [`map`]: build, save, load, grow and query a map;
//! - [`geometry`]: descriptor matching and RANSAC (homography, fundamental
//!   matrix), to verify a candidate place;
//! - [`localise`]: the streaming localiser, frames in and verified places
//!   out, with sequence matching;
//! - [`error`]: the one error type.
//!
//! # Cargo features (tooling)
//! - `data`: ROS bags as frame streams (`bag`), datasets.toml, ground
//!   truth and the synthetic aerial generator (`dataset`);
//! - `synthetic`: the embedded default dataset's photographs (about 4 MB,
//!   compiled in); implies `data`;
//! - `report`: evaluation (`eval`: precision-recall, recall@N, timing,
//!   reports and charts), the pipeline runner (`pipeline`), `vpr study`
//!   (`study`) and the measured presets (`preset`); implies `data`;
//! - `json`: the feature JSON format (`features::json`);
//! - `parity`: the comparison against OpenCV reference outputs
//!   (`parity`); implies `json`;
//! - `cli`: the `vpr` binary (clap) and its progress bars (indicatif);
//!   implies all of the above but `synthetic`;
//! - `profile`: per-stage timing of SIFT and ORB (`examples/stages.rs`).
//!
//! The default features are `cli` and `synthetic`: the full binary. The
//! `vpr` command is a thin shell over this library; its argument types are
//! not part of it.
//!
//! # Stability
//! These pages are the public API. Items hidden from them (the image
//! primitives' modules, the stage modules of the detectors, the study's
//! internals, tuning constants) are reachable only so that the crate's own
//! parity tests, benches, examples and the `vpr` binary can check and drive
//! them: they are not a stable API and may change in any release.
#![deny(missing_docs)]

#[cfg(feature = "data")]
pub mod bag;
pub mod compact;
#[cfg(feature = "data")]
pub mod dataset;
mod distance;
pub mod error;
#[cfg(feature = "report")]
pub mod eval;
#[cfg(feature = "report")]
pub mod export;
pub mod features;
pub mod geometry;
pub mod image;
pub mod index;
pub mod localise;
pub mod map;
#[cfg(feature = "parity")]
pub mod parity;
#[cfg(feature = "report")]
pub mod pipeline;
#[cfg(feature = "report")]
pub mod preset;
pub mod source;
#[cfg(feature = "report")]
pub mod study;
pub mod util;
pub mod vlad;
pub mod vocab;

/// README's Rust example ("Localise in flight"), run by `cargo test --doc`.
#[cfg(all(doctest, feature = "data"))]
#[doc = include_str!("../README.md")]
struct ReadmeExamples;

pub use error::{Error, Result};
