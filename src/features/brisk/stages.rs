//! BRISK's intermediate buffers (feature `stages`; see [`crate::features::stages`]).

use super::descriptor::{drop_border_keypoints, rotation_index};
use super::pattern::Pattern;
use super::refine::{self, Neighbourhood, Refinement, Tap};
use super::{scale_space, Brisk};
use crate::error::Result;
use crate::features::stages::{
    crop_around, descriptor_number, float, keypoint_number, keypoints_picture, module_doc, number,
    orientation_picture, strongest, Content, Mark, Picture, Stage, Stages, Tone,
};
use crate::features::{Detector, KeyPoint};
use crate::image::GrayImage;

/// Keypoints whose orientation is drawn.
const ORIENTED: usize = 24;
/// Side of the canvas the pattern's pairs are drawn on, pixels.
const CANVAS: usize = 481;
/// Width and height of the scale-parabola plot, pixels.
const PLOT: (usize, usize) = (321, 201);

impl Brisk {
    /// Every stage of [`Detector::detect_and_compute`] on `image`, with its
    /// buffers: the octaves and intra-octaves, their OAST-9/16 scores, the
    /// score cache the 2-D maximum test read, the 3×3 neighbourhoods and
    /// scale parabola that refined one keypoint, and the sampling pattern
    /// with its long pairs (orientation) and short pairs (descriptor bits)
    /// on that keypoint.
    pub fn stages(&self, image: &GrayImage) -> Result<Stages> {
        let p = self.params();
        // The steps of `detect_and_compute_masked` (without a mask).
        let layers = if p.octaves == 0 {
            1
        } else {
            2 * p.octaves as usize
        };
        let mut pyr = scale_space::build_pyramid(image, layers);
        let mut tap = Tap::default();
        let found = refine::get_keypoints_tapped::<true>(&mut pyr, p.thresh, &mut tap);
        let mut kept = found.clone();
        let scales = drop_border_keypoints(&self.pattern, &mut kept, image.width(), image.height());
        let mut keypoints = found.clone();
        let data = self.run(image, &mut keypoints, true);
        let bytes = self.pattern.bytes();

        let mut space = Stage::new(
            1,
            "Octaves and intra-octaves",
            include_str!("scale_space.rs"),
            "features2d/src/brisk.cpp:2169-2406 (BriskLayer), :943-962 (BriskScaleSpace::constructPyramid)",
            "layer sizes as OpenCV's: brisk::scale_space layer_sizes_follow_opencv; INTER_AREA bit-exact: tests/primitives.rs resize_area_matches_opencv; every keypoint of every layer: tests/brisk_parity.rs brisk_is_bit_exact_on_every_fixture",
        );
        let mut scores = Stage::new(
            2,
            "OAST-9/16 scores",
            include_str!("../agast.rs"),
            "features2d/src/brisk.cpp:2262-2330 (BriskLayer::getAgastPoints, getAgastScore), agast.cpp, agast_score.cpp",
            "scores equal the searched AGAST scores: brisk::scale_space cached_scores_equal_the_searched_scores; AGAST corners bit-exact: tests/agast_parity.rs",
        );
        for (i, l) in pyr.iter_mut().enumerate() {
            let kind = if i % 2 == 0 {
                "octave c"
            } else {
                "intra-octave d"
            };
            let (w, h) = (l.img.width(), l.img.height());
            let label = format!("layer {i} ({kind}{}): {w}×{h}, scale {}", i / 2, l.scale);
            space.numbers.push(number(
                &format!("layer {i}"),
                format!("{w}×{h}, scale t = {}, offset {}", l.scale, l.offset),
            ));
            let mut pic = Picture::new(
                format!("layer{i}"),
                format!("{label}; its keypoints, radius size/2 in layer pixels"),
                Content::Gray((*l.img).clone()),
            );
            pic.marks = found
                .iter()
                .filter(|k| k.octave == i as i32)
                .map(|k| Mark::Circle {
                    x: (k.x - l.offset) / l.scale,
                    y: (k.y - l.offset) / l.scale,
                    radius: k.size / 2.0 / l.scale,
                    tone: Tone::Kept,
                })
                .collect();
            space.pictures.push(pic);
            let map = l.score_map();
            scores.pictures.push(Picture::new(
                format!("score{i}"),
                format!("layer {i}: each pixel's score, the largest threshold at which it is an OAST-9/16 corner"),
                Content::Float {
                    image: float(w, h, map.iter().map(|&v| f32::from(v)).collect()),
                    signed: false,
                },
            ));
        }
        scores.numbers.push(number("thresh", p.thresh));

        let mut maxima = Stage::new(
            3,
            "2-D maxima",
            include_str!("nonmax.rs"),
            "features2d/src/brisk.cpp:1231-1347 (BriskScaleSpace::isMax2D)",
            "the keypoints left after the 2-D and 3-D tests, every field in order: tests/brisk_parity.rs brisk_is_bit_exact_on_every_fixture",
        );
        for (i, c) in tap.counts.iter().enumerate() {
            maxima.numbers.push(number(
                &format!("layer {i}: corners → 2-D maxima → 3-D maxima → kept"),
                format!("{} → {} → {} → {}", c[0], c[1], c[2], c[3]),
            ));
        }
        if let Some(l) = pyr.first() {
            maxima.pictures.push(Picture::new(
                "cache0",
                "layer 0: OpenCV's score cache as isMax2D read it (the corners' scores and the values refinement filled in; 0 elsewhere)",
                Content::Float {
                    image: float(
                        l.img.width(),
                        l.img.height(),
                        l.scores.iter().map(|&v| f32::from(v)).collect(),
                    ),
                    signed: false,
                },
            ));
        }

        let mut refinement = Stage::new(
            4,
            "Sub-pixel and scale refinement",
            include_str!("refine.rs"),
            "features2d/src/brisk.cpp:965-1085 (getKeypoints), :1349-1928 (refine3D, getScoreMaxAbove/Below, subpixel2D, refine1D*)",
            "position, size and response of every keypoint bit-exact: tests/brisk_parity.rs brisk_is_bit_exact_on_every_fixture (and tests/stages.rs ties this record to a returned keypoint)",
        );
        refinement.numbers.push(number(
            "keypoints refined (before the border cut)",
            found.len(),
        ));
        // The refinement shown: the strongest kept keypoint with a layer on
        // both sides (any kept one when none has).
        let kept_records: Vec<(usize, &Refinement)> = kept
            .iter()
            .enumerate()
            .filter_map(|(i, k)| {
                tap.refined
                    .iter()
                    .find(|r| same_keypoint(&r.keypoint, k))
                    .map(|r| (i, r))
            })
            .collect();
        let key = |(_, r): &(usize, &Refinement)| {
            (r.above.is_some() && r.below.is_some(), r.keypoint.response)
        };
        // On ties the earliest: `max_by` keeps the last of equal elements.
        let chosen = kept_records.iter().copied().max_by(|a, b| {
            key(a)
                .partial_cmp(&key(b))
                .expect("finite responses")
                .then(b.0.cmp(&a.0))
        });
        if let Some((i, r)) = chosen {
            refinement_pictures(&mut refinement, image, &pyr, i, r);
        }

        let mut pattern = Stage::new(
            5,
            "Sampling pattern and orientation",
            include_str!("pattern.rs"),
            "features2d/src/brisk.cpp:383-545 (generateKernel), :747-880 (computeDescriptorsAndOrOrientation: the long-pair gradient)",
            "pair counts as OpenCV's: brisk::pattern default_pattern_has_opencvs_pair_counts; angles bit-exact: tests/brisk_parity.rs brisk_is_bit_exact_on_every_fixture",
        );
        pattern.numbers.extend([
            number("points", self.pattern.points()),
            number(
                "short pairs (descriptor bits)",
                self.pattern.short_pairs.len(),
            ),
            number("long pairs (orientation)", self.pattern.long_pairs.len()),
        ]);
        let mut description = Stage::new(
            6,
            "Border cut, rotation and the binary descriptor",
            include_str!("descriptor.rs"),
            "features2d/src/brisk.cpp:747-915 (computeDescriptorsAndOrOrientation)",
            "every descriptor byte bit-exact: tests/brisk_parity.rs brisk_is_bit_exact_on_every_fixture",
        );
        description.numbers.push(number(
            "keypoints kept by the border cut",
            format!("{} of {}", keypoints.len(), found.len()),
        ));
        description
            .pictures
            .push(keypoints_picture(image, &keypoints));
        let top = strongest(&keypoints, ORIENTED);
        description.pictures.push(orientation_picture(
            image,
            &keypoints,
            &top,
            format!("the {} strongest keypoints and their angles", top.len()),
        ));
        if let Some((i, _)) = chosen {
            let k = keypoints[i];
            let s = scales[i];
            pattern.numbers.extend([
                keypoint_number(i, &k),
                number("pattern scale index s (0..64)", s),
                number("border the scale needs (pixels)", self.pattern.size_list(s)),
            ]);
            pattern.pictures.push(pattern_picture(
                &self.pattern,
                image,
                &k,
                s,
                0,
                None,
                format!(
                    "keypoint {i}: the 60 points of its scale, unrotated, on the input (circles: smoothing σ; red: the angle {}°)",
                    k.angle
                ),
            ));
            pattern.pictures.push(pattern_picture(
                &self.pattern,
                image,
                &k,
                s,
                0,
                Some(Pairs::Long),
                format!(
                    "the {} long pairs on the unrotated points: their intensity differences, weighted by the pair vectors, sum to the gradient whose direction is the angle (red)",
                    self.pattern.long_pairs.len(),
                ),
            ));
            let theta = rotation_index(k.angle);
            description.numbers.push(number(
                "rotation index of keypoint's angle (of 1024)",
                theta,
            ));
            description.pictures.push(pattern_picture(
                &self.pattern,
                image,
                &k,
                s,
                theta,
                Some(Pairs::Short),
                format!(
                    "the pattern rotated by {}° (red) and its {} short pairs, one bit each",
                    k.angle,
                    self.pattern.short_pairs.len()
                ),
            ));
            description
                .numbers
                .push(descriptor_number(i, &data[i * bytes..(i + 1) * bytes]));
        }
        Ok(Stages {
            detector: self.name(),
            spec: self.spec(),
            doc: module_doc(include_str!("mod.rs")),
            numbers: vec![
                number("image", format!("{}×{}", image.width(), image.height())),
                number("layers", pyr.len()),
                number("keypoints", keypoints.len()),
            ],
            stages: vec![space, scores, maxima, refinement, pattern, description],
        })
    }
}

/// Whether `a` is `b` before orientation (same position, size, response).
fn same_keypoint(a: &KeyPoint, b: &KeyPoint) -> bool {
    (a.x, a.y, a.size, a.response, a.octave) == (b.x, b.y, b.size, b.response, b.octave)
}

/// The pictures and numbers of refinement record `r` (kept keypoint `i`).
fn refinement_pictures(
    stage: &mut Stage,
    image: &GrayImage,
    pyr: &[scale_space::Layer],
    i: usize,
    r: &Refinement,
) {
    let k = r.keypoint;
    let l = &pyr[r.layer];
    stage.numbers.push(number(
        &format!("keypoint {i}: corner"),
        format!(
            "layer {} pixel ({}, {}), score {}",
            r.layer, r.x, r.y, r.center
        ),
    ));
    let sides = [
        ("below", r.below),
        ("here", Some(r.here)),
        ("above", r.above),
    ];
    for (name, side) in sides {
        let Some(n) = side else { continue };
        stage.numbers.push(number(
            &format!("{name}: {}", layer_name(n.layer)),
            neighbourhood_text(&n),
        ));
        stage.pictures.push(patch_picture(name, &n));
    }
    if r.below.is_some() && r.above.is_some() {
        let bounds = refine::parabola_abscissae(r.layer);
        stage.numbers.push(number(
            "scale parabola samples (relative scale: score)",
            bounds
                .iter()
                .zip(r.samples)
                .map(|(s, v)| format!("{s}: {v}"))
                .collect::<Vec<_>>()
                .join(", "),
        ));
        stage.pictures.push(parabola_picture(bounds, r));
    }
    stage.numbers.extend([
        number("refined relative scale", r.relative_scale),
        number(
            "refined keypoint",
            format!(
                "x {} y {} size {} response {}",
                k.x, k.y, k.size, k.response
            ),
        ),
    ]);
    // The corner before refinement (red) and the keypoint (green), on the
    // input around it.
    let (cx, cy) = (
        r.x as f32 * l.scale + l.offset,
        r.y as f32 * l.scale + l.offset,
    );
    let half = (k.size.max(12.0 * l.scale) * 0.75).ceil() as usize + 2;
    let (crop, x0, y0) = crop_around(image, k.x, k.y, half);
    let mut pic = Picture::new(
        "refined_position",
        format!(
            "the corner at its layer pixel (red, size 12·t = {}) and the refined keypoint (green, size {})",
            12.0 * l.scale,
            k.size
        ),
        Content::Gray(crop),
    );
    pic.marks = vec![
        Mark::Circle {
            x: cx - x0,
            y: cy - y0,
            radius: 6.0 * l.scale,
            tone: Tone::Rejected,
        },
        Mark::Circle {
            x: cx - x0,
            y: cy - y0,
            radius: 0.5,
            tone: Tone::Rejected,
        },
        Mark::Circle {
            x: k.x - x0,
            y: k.y - y0,
            radius: k.size / 2.0,
            tone: Tone::Kept,
        },
        Mark::Circle {
            x: k.x - x0,
            y: k.y - y0,
            radius: 0.5,
            tone: Tone::Kept,
        },
    ];
    stage.pictures.push(pic);
}

fn layer_name(layer: Option<usize>) -> String {
    layer.map_or("virtual layer below 0 (AGAST-5/8 on layer 0)".into(), |l| {
        format!("layer {l}")
    })
}

fn neighbourhood_text(n: &Neighbourhood) -> String {
    let rows: Vec<String> = (0..3)
        .map(|b| {
            (0..3)
                .map(|a| n.patch[a][b].to_string())
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect();
    format!(
        "3×3 at ({}, {}): [{}]; fit max {} at δ ({}, {}); used: max {}, offset in the keypoint's layer ({}, {})",
        n.x,
        n.y,
        rows.join(" / "),
        n.fit.0,
        n.fit.1,
        n.fit.2,
        n.max,
        n.dx,
        n.dy
    )
}

/// A 3×3 score neighbourhood, with the fitted maximum.
fn patch_picture(name: &str, n: &Neighbourhood) -> Picture {
    let data = (0..3)
        .flat_map(|b| (0..3).map(move |a| (a, b)))
        .map(|(a, b)| n.patch[a][b] as f32)
        .collect();
    let mut pic = Picture::new(
        format!("patch_{name}"),
        format!(
            "{}: the 3×3 scores around ({}, {}) and the quadratic fit's maximum {} at δ = ({}, {}) (circle)",
            layer_name(n.layer),
            n.x,
            n.y,
            n.fit.0,
            n.fit.1,
            n.fit.2
        ),
        Content::Float {
            image: float(3, 3, data),
            signed: false,
        },
    );
    pic.marks.push(Mark::Circle {
        x: 1.0 + n.fit.1,
        y: 1.0 + n.fit.2,
        radius: 0.12,
        tone: Tone::Kept,
    });
    pic
}

/// The three scale samples (red), the parabola through them (yellow,
/// drawn by Lagrange interpolation for display) and the detector's refined
/// maximum (green).
fn parabola_picture(bounds: [f32; 3], r: &Refinement) -> Picture {
    let (w, h) = (PLOT.0 as f32, PLOT.1 as f32);
    let [s0, s1, s2] = bounds;
    let [v0, v1, v2] = r.samples;
    let lagrange = |s: f32| {
        v0 * (s - s1) * (s - s2) / ((s0 - s1) * (s0 - s2))
            + v1 * (s - s0) * (s - s2) / ((s1 - s0) * (s1 - s2))
            + v2 * (s - s0) * (s - s1) / ((s2 - s0) * (s2 - s1))
    };
    let curve: Vec<(f32, f32)> = (0..=64)
        .map(|j| {
            let s = s0 + (s2 - s0) * j as f32 / 64.0;
            (s, lagrange(s))
        })
        .collect();
    let lo = curve
        .iter()
        .map(|c| c.1)
        .chain([r.keypoint.response])
        .fold(f32::INFINITY, f32::min);
    let hi = curve
        .iter()
        .map(|c| c.1)
        .chain([r.keypoint.response])
        .fold(f32::NEG_INFINITY, f32::max);
    let span = (hi - lo).max(1.0);
    let px = |s: f32| 16.0 + (s - s0) / (s2 - s0) * (w - 32.0);
    let py = |v: f32| h - 16.0 - (v - lo) / span * (h - 32.0);
    let mut pic = Picture::new(
        "scale_parabola",
        format!(
            "score against relative scale: samples below, here, above placed at {s0}, {s1}, {s2} (red), the parabola through them, the detector's refined maximum {} at {} (green)",
            r.keypoint.response, r.relative_scale
        ),
        Content::Gray(GrayImage::filled(PLOT.0, PLOT.1, 40)),
    );
    pic.marks.extend(curve.windows(2).map(|c| Mark::Line {
        x0: px(c[0].0),
        y0: py(c[0].1),
        x1: px(c[1].0),
        y1: py(c[1].1),
        tone: Tone::Note,
    }));
    pic.marks
        .extend(bounds.iter().zip(r.samples).map(|(&s, v)| Mark::Circle {
            x: px(s),
            y: py(v),
            radius: 4.0,
            tone: Tone::Rejected,
        }));
    pic.marks.push(Mark::Circle {
        x: px(r.relative_scale),
        y: py(r.keypoint.response),
        radius: 6.0,
        tone: Tone::Kept,
    });
    pic
}

/// Which pairs a pattern picture draws.
#[derive(Clone, Copy, PartialEq)]
enum Pairs {
    Long,
    Short,
}

/// The pattern of keypoint `k` at scale `s` and rotation `rot`, every
/// point with its smoothing radius: on the input around the keypoint
/// without pairs, or with `pairs` on a plain canvas of side [`CANVAS`]
/// (pattern pixels magnified to fill it; hundreds of segments would hide
/// the photograph).
fn pattern_picture(
    pattern: &Pattern,
    image: &GrayImage,
    k: &KeyPoint,
    s: usize,
    rot: usize,
    pairs: Option<Pairs>,
    caption: String,
) -> Picture {
    let half = pattern.size_list(s) as usize;
    let points: Vec<_> = (0..pattern.points())
        .map(|i| pattern.point(s, rot, i))
        .collect();
    let (content, cx, cy, f, name) = match pairs {
        None => {
            let (crop, x0, y0) = crop_around(image, k.x, k.y, half);
            (
                Content::Gray(crop),
                k.x - x0,
                k.y - y0,
                1.0,
                "pattern_points",
            )
        }
        Some(p) => {
            let c = (CANVAS / 2) as f32;
            let name = if p == Pairs::Long {
                "pattern_long_pairs"
            } else {
                "pattern_short_pairs"
            };
            let canvas = GrayImage::filled(CANVAS, CANVAS, 40);
            (Content::Gray(canvas), c, c, (c - 4.0) / half as f32, name)
        }
    };
    let mut pic = Picture::new(name, caption, content);
    let segment = |i: usize, j: usize| Mark::Line {
        x0: cx + f * points[i].x,
        y0: cy + f * points[i].y,
        x1: cx + f * points[j].x,
        y1: cy + f * points[j].y,
        tone: Tone::Note,
    };
    match pairs {
        Some(Pairs::Long) => pic
            .marks
            .extend(pattern.long_pairs.iter().map(|p| segment(p.i, p.j))),
        Some(Pairs::Short) => pic
            .marks
            .extend(pattern.short_pairs.iter().map(|p| segment(p.i, p.j))),
        None => {}
    }
    pic.marks.extend(points.iter().map(|q| Mark::Circle {
        x: cx + f * q.x,
        y: cy + f * q.y,
        radius: f * q.smoothing.sigma.max(0.5),
        tone: Tone::Kept,
    }));
    let r = f * half as f32;
    let a = k.angle.to_radians();
    let angle_line = Mark::Line {
        x0: cx,
        y0: cy,
        x1: cx + r * a.cos(),
        y1: cy + r * a.sin(),
        tone: Tone::Rejected,
    };
    pic.marks.push(angle_line);
    pic
}
