//! ORB's intermediate buffers (feature `stages`; see [`crate::features::stages`]).

use super::{describe, detect, Orb};
use crate::error::Result;
use crate::features::stages::{
    crop, descriptor_number, keypoint_number, module_doc, number, orientation_picture, strongest,
    Content, Mark, Picture, Stage, Stages, Tone,
};
use crate::features::{Descriptors, Detector, KeyPoint};
use crate::image::fastmath::cv_round;
use crate::image::GrayImage;

/// Keypoints whose orientation is drawn.
const ORIENTED: usize = 24;

impl Orb {
    /// Every stage of [`Detector::detect_and_compute`] on `image`, with its
    /// buffers: the pyramid levels, each level's FAST corners and the ones
    /// the Harris cut keeps, the orientation of the strongest keypoints and
    /// the rotated BRIEF pairs of the strongest one on its blurred level.
    pub fn stages(&self, image: &GrayImage) -> Result<Stages> {
        let p = self.params();
        let (mut levels, border) = self.pyramid(image);
        let (keypoints, cuts) = detect::compute_keypoints_tapped::<true>(&levels, None, border, p);
        let unpadded = |l: &super::pyramid::Level| -> GrayImage {
            crop(&l.padded, border, border, l.width, l.height)
        };
        let mut pyramid = Stage::new(
            1,
            "Pyramid",
            include_str!("pyramid.rs"),
            "features2d/src/orb.cpp:1012-1260 (detectAndCompute: level sizes, resize at :1128, copyMakeBorder at :1136-1147)",
            "level sizes and budget: tests/orb_stages.rs pyramid_sizes_and_budget_match_opencv; INTER_LINEAR_EXACT resize bit-exact: tests/orb_stages.rs linear_exact_resize_matches_opencv",
        );
        pyramid.numbers.push(number("border (pixels)", border));
        for (l, lv) in levels.iter().enumerate() {
            pyramid.numbers.push(number(
                &format!("level {l}"),
                format!("{}×{}, scale {}", lv.width, lv.height, lv.scale),
            ));
            pyramid.pictures.push(Picture::new(
                format!("level{l}"),
                format!("level {l}: {}×{}, scale {}", lv.width, lv.height, lv.scale),
                Content::Gray(unpadded(lv)),
            ));
        }
        if let Some(lv) = levels.first() {
            pyramid.pictures.push(Picture::new(
                "level0_padded",
                format!("level 0 with its {border}-pixel BORDER_REFLECT_101 padding"),
                Content::Gray(lv.padded.clone()),
            ));
        }

        let mut detection = Stage::new(
            2,
            "FAST and the Harris re-ranking",
            include_str!("detect.rs"),
            "features2d/src/orb.cpp:826-1001 (computeKeyPoints), :131-177 (HarrisResponses); fast.cpp, fast_score.cpp",
            "the keypoints left (every field, in order) bit-exact on every fixture: tests/opencv_parity.rs fast_orb_and_sift_are_bit_exact_on_every_fixture; FAST circles: tests/primitives.rs fast_circles_match_opencv",
        );
        let budget = self.level_budget();
        for (l, ((fast, kept), lv)) in cuts.iter().zip(&levels).enumerate() {
            detection.numbers.push(number(
                &format!("level {l}: FAST corners → kept by Harris (budget)"),
                format!("{} → {} ({})", fast.len(), kept.len(), budget[l]),
            ));
            let mut pic = Picture::new(
                format!("fast_harris{l}"),
                format!(
                    "level {l}: {} FAST corners (red), {} kept by the Harris cut (green)",
                    fast.len(),
                    kept.len()
                ),
                Content::Gray(unpadded(lv)),
            );
            let is_kept = |k: &KeyPoint| kept.iter().any(|c| c.x == k.x && c.y == k.y);
            pic.marks = fast
                .iter()
                .map(|k| Mark::Circle {
                    x: k.x,
                    y: k.y,
                    radius: 2.0,
                    tone: if is_kept(k) {
                        Tone::Kept
                    } else {
                        Tone::Rejected
                    },
                })
                .collect();
            detection.pictures.push(pic);
        }

        let mut orientation = Stage::new(
            2,
            "Orientation by intensity centroid",
            include_str!("detect.rs"),
            "features2d/src/orb.cpp:181-215 (ICAngles)",
            "angles bit-exact on every fixture: tests/opencv_parity.rs fast_orb_and_sift_are_bit_exact_on_every_fixture",
        );
        let chosen = strongest(&keypoints, ORIENTED);
        let pic = orientation_picture(
            image,
            &keypoints,
            &chosen,
            format!(
                "the {} strongest keypoints on the input image: circle of radius patchSize·scale/2, line towards the intensity centroid",
                chosen.len()
            ),
        );
        orientation.pictures.push(pic);
        for &i in chosen.iter().take(5) {
            let k = &keypoints[i];
            orientation.numbers.push(keypoint_number(i, k));
        }

        let mut brief = Stage::new(
            3,
            "Rotated BRIEF",
            include_str!("describe.rs"),
            "features2d/src/orb.cpp:220-350 (computeOrbDescriptors), :380-638 (bit_pattern_31_)",
            "descriptors bit-exact on every fixture: tests/opencv_parity.rs fast_orb_and_sift_are_bit_exact_on_every_fixture; on OpenCV's keypoints: tests/orb_stages.rs orb_parameter_variants_are_identical",
        );
        let data = if keypoints.is_empty() {
            Vec::new()
        } else {
            self.descriptors(&mut levels, border, &keypoints)
        };
        if let Some(&i) = chosen.first() {
            let k = &keypoints[i];
            let lv = &levels[k.octave as usize];
            let inv = 1.0f32 / lv.scale;
            let (cx, cy) = (
                cv_round(k.x * inv) + border as i32,
                cv_round(k.y * inv) + border as i32,
            );
            brief.pictures.push(Picture::new(
                format!("blurred_level{}", k.octave),
                format!(
                    "level {} after the 7×7 σ = 2 blur (only the tiles descriptors read are blurred), with its padding",
                    k.octave
                ),
                Content::Gray(lv.padded.clone()),
            ));
            let half = self.reach as i32 + 2;
            let (x0, y0) = ((cx - half).max(0) as usize, (cy - half).max(0) as usize);
            let side = (2 * half + 1) as usize;
            let w = side.min(lv.padded.width() - x0);
            let h = side.min(lv.padded.height() - y0);
            let mut pic = Picture::new(
                "brief_pairs",
                format!(
                    "keypoint {i} (angle {}°) on blurred level {}: its {} tests rotated by the angle, first point of each test marked",
                    k.angle,
                    k.octave,
                    describe::DESCRIPTOR_BYTES * 8
                ),
                Content::Gray(crop(&lv.padded, x0, y0, w, h)),
            );
            let (a, b) = describe::rotation(k.angle);
            let points = describe::pattern(p.patch_size, p.wta_k);
            let (ox, oy) = ((cx - x0 as i32) as f32, (cy - y0 as i32) as f32);
            let at = |&(x, y): &(i32, i32)| {
                let (dx, dy) = describe::rotate(x as f32, y as f32, a, b);
                (ox + dx as f32, oy + dy as f32)
            };
            for tuple in points.chunks_exact(p.wta_k) {
                let first = at(&tuple[0]);
                for q in &tuple[1..] {
                    let (x1, y1) = at(q);
                    pic.marks.push(Mark::Line {
                        x0: first.0,
                        y0: first.1,
                        x1,
                        y1,
                        tone: Tone::Note,
                    });
                }
                pic.marks.push(Mark::Circle {
                    x: first.0,
                    y: first.1,
                    radius: 0.5,
                    tone: Tone::Kept,
                });
            }
            brief.pictures.push(pic);
            let row = &data[i * describe::DESCRIPTOR_BYTES..(i + 1) * describe::DESCRIPTOR_BYTES];
            brief.numbers.push(keypoint_number(i, k));
            brief.numbers.push(descriptor_number(i, row));
        }
        let descriptors = Descriptors::Binary {
            cols: describe::DESCRIPTOR_BYTES,
            data,
        };
        Ok(Stages {
            detector: self.name(),
            spec: self.spec(),
            doc: module_doc(include_str!("mod.rs")),
            numbers: vec![
                number("image", format!("{}×{}", image.width(), image.height())),
                number("keypoints", keypoints.len()),
                number("descriptor rows", descriptors.rows()),
            ],
            stages: vec![pyramid, detection, orientation, brief],
        })
    }
}
