//! AKAZE's intermediate buffers (feature `stages`; see [`crate::features::stages`]).

use super::{detect, scale_space, Akaze};
use crate::error::Result;
use crate::features::stages::{
    crop_float, descriptor_number, keypoint_number, keypoints_picture, module_doc, number,
    orientation_picture, strongest, Content, Mark, Picture, Stage, Stages, Tone,
};
use crate::features::{Descriptors, Detector};
use crate::image::filter_f32::gaussian_blur_f32;
use crate::image::float::FloatImage;
use crate::image::resize_area::resize_area_f32;
use crate::image::GrayImage;

/// Keypoints whose orientation is drawn.
const ORIENTED: usize = 24;

impl Akaze {
    /// Every stage of [`Detector::detect_and_compute`] on `image`, with its
    /// buffers: the contrast factor and FED schedule, each evolution level
    /// `Lt` beside a Gaussian blur of the same σ, each Hessian response
    /// `Ldet`, the keypoints, the orientation of the strongest ones and the
    /// M-LDB grids of the strongest.
    pub fn stages(&self, image: &GrayImage) -> Result<Stages> {
        let p = self.params();
        let mut contrast = Stage::new(
            1,
            "Contrast factor",
            include_str!("contrast.rs"),
            "features2d/src/kaze/nldiffusion_functions.cpp:229-302 (compute_k_percentile)",
            "bits equal OpenCV's on six fixtures: tests/akaze_stages.rs schedule_contrast_fed_and_evolution_match_opencv",
        );
        let Some(specs) = self.specs(image) else {
            contrast.numbers.push(number(
                "image",
                "smaller than AKAZE's minimum side: no scale space",
            ));
            return Ok(Stages {
                detector: self.name(),
                spec: self.spec(),
                doc: module_doc(include_str!("mod.rs")),
                numbers: vec![number("keypoints", 0)],
                stages: vec![contrast],
            });
        };
        // The steps of `detect_and_compute_masked` (without a mask).
        let (levels, trace) = scale_space::build_with(image, &specs, p.diffusivity, &self.pool);
        let keypoints = self.find(&levels, None);
        let data = self.describe(&levels, &keypoints);
        let maxima: Vec<usize> = detect::find_scale_space_extrema(&levels, p.threshold)
            .iter()
            .map(detect::Mask::count)
            .collect();

        contrast
            .numbers
            .push(number("k (70th percentile of |∇L_σ|)", trace.kcontrast));
        contrast.numbers.push(number(
            "k bits",
            format!("{:#010x}", trace.kcontrast.to_bits()),
        ));

        let mut fed = Stage::new(
            2,
            "FED schedule",
            include_str!("fed.rs"),
            "features2d/src/kaze/fed.cpp:69-80 (fed_tau_by_cycle_time) and its callers",
            "every step's bits equal OpenCV's: tests/akaze_stages.rs schedule_contrast_fed_and_evolution_match_opencv",
        );
        for (i, (steps, s)) in scale_space::fed_steps(&specs)
            .iter()
            .zip(&specs[1..])
            .enumerate()
        {
            fed.numbers.push(number(
                &format!("level {}: σ {}, t {}", i + 1, s.esigma, s.etime),
                format!(
                    "{} steps, τ = {}",
                    steps.len(),
                    steps
                        .iter()
                        .map(|t| format!("{t:.4}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ));
        }

        let mut evolution = Stage::new(
            3,
            "Nonlinear diffusion beside a Gaussian of the same σ",
            include_str!("diffusion.rs"),
            "features2d/src/kaze/AKAZEFeatures.cpp:431-498 (create_nonlinear_scale_space), nldiffusion_functions.cpp:125-145 (pm_g2), :426-488 (nld_step_scalar)",
            "CRC-32 of every Lt equals OpenCV's on six fixtures: tests/akaze_stages.rs schedule_contrast_fed_and_evolution_match_opencv (and tests/stages.rs checks these pictures against the same CRCs)",
        );
        let mut hessian = Stage::new(
            4,
            "Hessian determinant",
            include_str!("hessian.rs"),
            "features2d/src/kaze/AKAZEFeatures.cpp:575-595 (compute_determinant), :661-666 (Compute_Determinant_Hessian_Response)",
            "CRC-32 of every Ldet equals OpenCV's on six fixtures: tests/akaze_stages.rs schedule_contrast_fed_and_evolution_match_opencv (and tests/stages.rs)",
        );
        let input = FloatImage::from_vec(
            image.width(),
            image.height(),
            image.data().iter().map(|&v| f32::from(v) / 255.0).collect(),
        )
        .expect("the image's own size");
        for (i, lv) in levels.iter().enumerate() {
            let what = format!(
                "level {i} (octave {}, σ {}, {}×{})",
                lv.octave, lv.esigma, lv.width, lv.height
            );
            evolution.pictures.push(Picture::new(
                format!("lt{i}"),
                format!("Lt of {what}"),
                Content::Float {
                    image: lv.lt.clone(),
                    signed: false,
                },
            ));
            // For comparison only (not a detector buffer): the input blurred
            // with the level's σ, reduced to the level's size.
            let blurred = gaussian_blur_f32(&input, f64::from(lv.esigma));
            let gauss = if (lv.width, lv.height) == (image.width(), image.height()) {
                blurred
            } else {
                resize_area_f32(&blurred, lv.width, lv.height)
            };
            evolution.pictures.push(Picture::new(
                format!("gauss{i}"),
                format!(
                    "for comparison: Gaussian blur of the input with σ {} (not a detector buffer)",
                    lv.esigma
                ),
                Content::Float {
                    image: gauss,
                    signed: false,
                },
            ));
            hessian.pictures.push(Picture::new(
                format!("ldet{i}"),
                format!("Ldet of {what}"),
                Content::Float {
                    image: lv.ldet.clone(),
                    signed: true,
                },
            ));
        }

        let mut detection = Stage::new(
            5,
            "Maxima and sub-pixel refinement",
            include_str!("detect.rs"),
            "features2d/src/kaze/AKAZEFeatures.cpp:792-864 (Find_Scale_Space_Extrema), :872-937 (Do_Subpixel_Refinement)",
            "keypoints (every field, in order) bit-exact on every fixture: tests/akaze_parity.rs akaze_is_bit_exact_on_every_fixture",
        );
        for (i, m) in maxima.iter().enumerate() {
            detection.numbers.push(number(
                &format!(
                    "level {i}: maxima above threshold {} after suppression",
                    p.threshold
                ),
                m,
            ));
        }
        detection.numbers.push(number(
            "keypoints after refinement and the max_points cut",
            keypoints.len(),
        ));
        detection
            .pictures
            .push(keypoints_picture(image, &keypoints));

        let mut orientation = Stage::new(
            6,
            "Orientation",
            include_str!("orientation.rs"),
            "features2d/src/kaze/AKAZEFeatures.cpp:1362-1440 (Compute_Main_Orientation)",
            "angles bit-exact on every fixture: tests/akaze_parity.rs akaze_is_bit_exact_on_every_fixture",
        );
        let chosen = strongest(&keypoints, ORIENTED);
        let pic = orientation_picture(
            image,
            &keypoints,
            &chosen,
            format!(
                "the {} strongest keypoints and their dominant direction",
                chosen.len()
            ),
        );
        orientation.pictures.push(pic);

        let mut mldb = Stage::new(
            7,
            "M-LDB grids",
            include_str!("descriptor.rs"),
            "features2d/src/kaze/AKAZEFeatures.cpp:1854-1988 (MLDB_Fill_Values, MLDB_Binary_Comparisons, Get_MLDB_Full_Descriptor)",
            "descriptors bit-exact on every fixture: tests/akaze_parity.rs akaze_is_bit_exact_on_every_fixture",
        );
        let cols = self.descriptor_bytes();
        if let Some(&i) = chosen.first() {
            let k = &keypoints[i];
            let lv = &levels[k.class_id as usize];
            let ratio = lv.octave_ratio;
            let (xf, yf) = (k.x / ratio, k.y / ratio);
            let s = (k.size / 2.0 / ratio).round();
            let half = (10.0 * s * std::f32::consts::SQRT_2).ceil() as usize + 2;
            let x0 = (xf as usize).saturating_sub(half);
            let y0 = (yf as usize).saturating_sub(half);
            let w = (2 * half + 1).min(lv.width - x0);
            let h = (2 * half + 1).min(lv.height - y0);
            let mut pic = Picture::new(
                "mldb_grid",
                format!(
                    "keypoint {i} on Lt of level {}: the 2×2, 3×3 and 4×4 grids over the square of side 2·10·s (s = {s}), rotated by {}°",
                    k.class_id, k.angle
                ),
                Content::Float {
                    image: crop_float(&lv.lt, x0, y0, w, h),
                    signed: false,
                },
            );
            let (c, sn) = (k.angle.to_radians().cos(), k.angle.to_radians().sin());
            let (px, py) = (xf - x0 as f32, yf - y0 as f32);
            let at = |u: f32, v: f32| (px + u * c - v * sn, py + u * sn + v * c);
            let side = 20.0 * s;
            for (n, tone) in [(2, Tone::Kept), (3, Tone::Note), (4, Tone::Rejected)] {
                for t in 0..=n {
                    let t = t as f32 / n as f32 * side - side / 2.0;
                    let h2 = side / 2.0;
                    for (a, b) in [(at(t, -h2), at(t, h2)), (at(-h2, t), at(h2, t))] {
                        pic.marks.push(Mark::Line {
                            x0: a.0,
                            y0: a.1,
                            x1: b.0,
                            y1: b.1,
                            tone,
                        });
                    }
                }
            }
            mldb.pictures.push(pic);
            mldb.numbers.push(keypoint_number(i, k));
            mldb.numbers
                .push(descriptor_number(i, &data[i * cols..(i + 1) * cols]));
        }
        let descriptors = Descriptors::Binary { cols, data };
        let stages = Stages {
            detector: self.name(),
            spec: self.spec(),
            doc: module_doc(include_str!("mod.rs")),
            numbers: vec![
                number("image", format!("{}×{}", image.width(), image.height())),
                number("levels", levels.len()),
                number("keypoints", keypoints.len()),
                number("descriptor rows", descriptors.rows()),
            ],
            stages: vec![
                contrast,
                fed,
                evolution,
                hessian,
                detection,
                orientation,
                mldb,
            ],
        };
        self.pool.recycle(levels);
        Ok(stages)
    }
}
