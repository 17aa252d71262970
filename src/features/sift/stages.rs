//! SIFT's intermediate buffers (feature `stages`; see [`crate::features::stages`]).

use super::extrema::{find_scale_space_extrema_tapped, Extremum};
use super::keypoints::unpack_octave;
use super::refine::Rejection;
use super::{base, keypoints, pyramid, Sift};
use crate::error::Result;
use crate::features::stages::{
    crop_float, keypoint_number, module_doc, number, strongest, Content, Mark, Picture, Stage,
    Stages, Tone,
};
use crate::features::{Detector, KeyPoint};
use crate::image::float::FloatImage;
use crate::image::GrayImage;

/// The first octave: the doubled image (`firstOctave = −1`).
const FIRST_OCTAVE: i32 = -1;

impl Sift {
    /// Every stage of [`Detector::detect_and_compute`] on `image`, with its
    /// buffers: the base image, the Gaussian octaves, the differences of
    /// Gaussians, every 26-neighbour extremum and what refinement made of
    /// it, the orientation histogram and the descriptor of the strongest
    /// keypoint.
    pub fn stages(&self, image: &GrayImage) -> Result<Stages> {
        let p = self.params();
        let per = p.n_octave_layers + 3;
        // The steps of `detect_with_pyramid` (without a mask), in its order.
        let base = base::initial_image(image, true, p.sigma as f32);
        let mut base_stage = Stage::new(
            1,
            "Base image",
            include_str!("base.rs"),
            "features2d/src/sift.dispatch.cpp:176-221 (createInitialImage)",
            "CRC-32 bit-exact on box.png: tests/sift_stages.rs base_image_and_first_octave_match_opencv_bit_for_bit",
        );
        base_stage.numbers.push(number(
            "size",
            format!("{}×{}", base.width(), base.height()),
        ));
        base_stage.pictures.push(Picture::new(
            "base",
            "the input as f32, doubled (INTER_LINEAR) and blurred to σ = 1.6",
            Content::Float {
                image: base.clone(),
                signed: false,
            },
        ));
        let n_octaves = pyramid::octave_count(base.width(), base.height(), FIRST_OCTAVE);
        let gpyr = pyramid::gaussian_pyramid(base, n_octaves, p.n_octave_layers, p.sigma)?;
        let (mut kpts, extrema) = find_scale_space_extrema_tapped::<true>(
            &gpyr,
            &self.refine_params(),
            p.contrast_threshold,
        );
        let found = kpts.len();
        keypoints::remove_duplicated_sorted(&mut kpts);
        let unique = kpts.len();
        if p.n_features > 0 {
            crate::features::keypoint_filter::retain_best(&mut kpts, p.n_features);
        }
        keypoints::to_input_coordinates(&mut kpts, FIRST_OCTAVE);
        let data = self.describe(&gpyr, &kpts, FIRST_OCTAVE)?;

        let mut gauss = Stage::new(
            2,
            "Gaussian octaves",
            include_str!("pyramid.rs"),
            "features2d/src/sift.dispatch.cpp:224-263 (buildGaussianPyramid)",
            "octave 0 (six images) and the first image of octave 1, CRC-32 bit-exact on box.png: tests/sift_stages.rs base_image_and_first_octave_match_opencv_bit_for_bit",
        );
        let mut dog = Stage::new(
            2,
            "Differences of Gaussians",
            include_str!("extrema.rs"),
            "features2d/src/sift.dispatch.cpp:302-310 (buildDoGPyramid)",
            "not stored by the detector (its scan subtracts Gaussian rows as it goes); built here by the same single f32 subtraction G[l+1] − G[l]; every keypoint it yields is bit-exact: tests/opencv_parity.rs fast_orb_and_sift_are_bit_exact_on_every_fixture",
        );
        gauss.numbers.push(number("octaves", n_octaves));
        gauss.numbers.push(number(
            "σ per layer (incremental blur)",
            pyramid::layer_sigmas(p.n_octave_layers, p.sigma)
                .iter()
                .map(|s| format!("{s:.4}"))
                .collect::<Vec<_>>()
                .join(", "),
        ));
        for (o, octave) in gpyr.chunks_exact(per).enumerate() {
            for (l, g) in octave.iter().enumerate() {
                gauss.pictures.push(Picture::new(
                    format!("gauss_o{o}_l{l}"),
                    format!("octave {o}, image {l}: {}×{}", g.width(), g.height()),
                    Content::Float {
                        image: g.clone(),
                        signed: false,
                    },
                ));
            }
            for l in 0..per - 1 {
                dog.pictures.push(Picture::new(
                    format!("dog_o{o}_l{l}"),
                    format!("octave {o}, DoG {l} = G{} − G{l}", l + 1),
                    Content::Float {
                        image: FloatImage::sub(&octave[l + 1], &octave[l]),
                        signed: true,
                    },
                ));
            }
        }

        let mut tests = Stage::new(
            4,
            "Extrema before and after the contrast and edge tests",
            include_str!("refine.rs"),
            "features2d/src/sift.simd.hpp:434-677 (findScaleSpaceExtremaT::process), :292-396 (adjustLocalExtrema)",
            "the keypoints left (every field, in order) bit-exact on every fixture: tests/opencv_parity.rs fast_orb_and_sift_are_bit_exact_on_every_fixture",
        );
        let count = |f: &dyn Fn(&Extremum) -> bool| extrema.iter().filter(|e| f(e)).count();
        let rejected = |why: Rejection| move |e: &Extremum| e.outcome.as_ref().err() == Some(&why);
        tests.numbers.extend([
            number("26-neighbour extrema", extrema.len()),
            number(
                "rejected: unstable interpolation",
                count(&rejected(Rejection::Unstable)),
            ),
            number(
                "rejected: low contrast",
                count(&rejected(Rejection::Contrast)),
            ),
            number("rejected: edge response", count(&rejected(Rejection::Edge))),
            number("kept", count(&|e: &Extremum| e.outcome.is_ok())),
            number(
                "extrema per DoG layer (1..s)",
                (1..=p.n_octave_layers)
                    .map(|l| count(&|e: &Extremum| e.layer == l).to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
            ),
            number("keypoints (one per orientation peak)", found),
            number("after removeDuplicatedSorted", unique),
            number("after the nfeatures cut", kpts.len()),
        ]);
        // Input pixels per octave pixel: octave 0 is the doubled image.
        let to_input = |o: usize| (1u32 << o) as f32 * 0.5;
        let at = |e: &Extremum, tone| {
            let s = to_input(e.octave);
            Mark::Circle {
                x: e.c as f32 * s,
                y: e.r as f32 * s,
                radius: 1.5 * s.max(1.0),
                tone,
            }
        };
        let mut before = Picture::new(
            "extrema_before",
            format!(
                "all {} 26-neighbour extrema of every octave on the input",
                extrema.len()
            ),
            Content::Gray(image.clone()),
        );
        before.marks = extrema.iter().map(|e| at(e, Tone::Note)).collect();
        let mut after = Picture::new(
            "extrema_after",
            "after refinement: kept (green), rejected by the contrast, edge or stability tests (red)",
            Content::Gray(image.clone()),
        );
        after.marks = extrema
            .iter()
            .map(|e| {
                at(
                    e,
                    if e.outcome.is_ok() {
                        Tone::Kept
                    } else {
                        Tone::Rejected
                    },
                )
            })
            .collect();
        tests.pictures.extend([before, after]);

        let mut orientation = Stage::new(
            5,
            "Orientation histogram",
            include_str!("orientation.rs"),
            "features2d/src/sift.simd.hpp:161-284 (calcOrientationHist)",
            "angles bit-exact on every fixture: tests/opencv_parity.rs fast_orb_and_sift_are_bit_exact_on_every_fixture",
        );
        let mut descriptor = Stage::new(
            7,
            "The 4×4×8 descriptor",
            include_str!("descriptor.rs"),
            "features2d/src/sift.simd.hpp:709-975 (calcSIFTDescriptor)",
            "descriptors bit-exact on every fixture, also on OpenCV's keypoints: tests/opencv_parity.rs fast_orb_and_sift_are_bit_exact_on_every_fixture",
        );
        if let Some(&i) = strongest(&kpts, 1).first() {
            let k = kpts[i];
            let (octave, layer, scale) = unpack_octave(&k);
            let g = &gpyr[(octave - FIRST_OCTAVE) as usize * per + layer as usize];
            // The extremum this keypoint came from: its refined fields are
            // the keypoint's before the rescaling to input coordinates.
            let source = extrema.iter().find_map(|e| match &e.outcome {
                Ok((r, hist)) if same_keypoint(&r.kpt, &k) => Some(hist),
                _ => None,
            });
            let (cx, cy, scl) = (k.x * scale, k.y * scale, k.size * scale * 0.5);
            let half = (scl * 3.0 * 2.5 * std::f32::consts::SQRT_2).ceil() as usize + 2;
            let (x0, y0) = (
                (cx as usize).saturating_sub(half),
                (cy as usize).saturating_sub(half),
            );
            let (w, h) = (
                (2 * half + 1).min(g.width() - x0),
                (2 * half + 1).min(g.height() - y0),
            );
            let patch = crop_float(g, x0, y0, w, h);
            let (px, py) = (cx - x0 as f32, cy - y0 as f32);
            let numbers = [
                keypoint_number(i, &k),
                number("scale in octave pixels (scl)", scl),
            ];
            orientation.numbers.extend(numbers.clone());
            descriptor.numbers.extend(numbers);
            if let Some(hist) = source {
                orientation.pictures.push(Picture::new(
                    "orientation_histogram",
                    format!("the 36 smoothed bins of keypoint {i}; peaks ≥ 0.8·max give keypoints"),
                    Content::Histogram(hist.to_vec()),
                ));
                orientation.numbers.push(number(
                    "bins",
                    hist.iter()
                        .map(|v| format!("{v:.1}"))
                        .collect::<Vec<_>>()
                        .join(" "),
                ));
            }
            let radius = (super::orientation::SIFT_ORI_RADIUS * scl).round();
            let (c, s) = (k.angle.to_radians().cos(), -k.angle.to_radians().sin());
            let mut window = Picture::new(
                "orientation_window",
                format!(
                    "keypoint {i} on its Gaussian image (octave {octave}, layer {layer}): histogram radius {radius} and the angle"
                ),
                Content::Float {
                    image: patch.clone(),
                    signed: false,
                },
            );
            window.marks = vec![
                Mark::Circle {
                    x: px,
                    y: py,
                    radius,
                    tone: Tone::Kept,
                },
                Mark::Line {
                    x0: px,
                    y0: py,
                    x1: px + radius * c,
                    y1: py + radius * s,
                    tone: Tone::Note,
                },
            ];
            orientation.pictures.push(window);
            let mut grid = Picture::new(
                "descriptor_window",
                "the 4×4 cells of 3·scl pixels, rotated by the keypoint's angle",
                Content::Float {
                    image: patch,
                    signed: false,
                },
            );
            let cell = 3.0 * scl;
            let corner = |u: f32, v: f32| {
                // (u, v) in cells from the centre, along the keypoint's axes.
                (px + cell * (u * c - v * s), py + cell * (u * s + v * c))
            };
            for t in 0..=4 {
                let t = t as f32 - 2.0;
                for (a, b) in [
                    (corner(t, -2.0), corner(t, 2.0)),
                    (corner(-2.0, t), corner(2.0, t)),
                ] {
                    grid.marks.push(Mark::Line {
                        x0: a.0,
                        y0: a.1,
                        x1: b.0,
                        y1: b.1,
                        tone: Tone::Note,
                    });
                }
            }
            descriptor.pictures.push(grid);
            let row = data[i * 128..(i + 1) * 128].to_vec();
            descriptor.numbers.push(number(
                "descriptor",
                row.iter()
                    .map(|v| v.to_string())
                    .collect::<Vec<_>>()
                    .join(" "),
            ));
            descriptor.pictures.push(Picture::new(
                "descriptor",
                format!(
                    "descriptor of keypoint {i}: 16 cells × 8 directions (arrow length = value)"
                ),
                Content::Grid {
                    cells: 4,
                    bins: 8,
                    values: row,
                },
            ));
        }
        Ok(Stages {
            detector: self.name(),
            spec: self.spec(),
            doc: module_doc(include_str!("mod.rs")),
            numbers: vec![
                number("image", format!("{}×{}", image.width(), image.height())),
                number("keypoints", kpts.len()),
            ],
            stages: vec![base_stage, gauss, dog, tests, orientation, descriptor],
        })
    }
}

/// Whether refined keypoint `r` (doubled-image coordinates, angle unset)
/// is `k` before `to_input_coordinates`.
fn same_keypoint(r: &KeyPoint, k: &KeyPoint) -> bool {
    let mut moved = [*r];
    keypoints::to_input_coordinates(&mut moved, FIRST_OCTAVE);
    let m = moved[0];
    (m.x, m.y, m.size, m.response, m.octave) == (k.x, k.y, k.size, k.response, k.octave)
}
