//! SURF's intermediate buffers (feature `stages`; see [`crate::features::stages`]).

use super::haar::Integral;
use super::orientation::{self, OriScratch};
use super::{Surf, SCALE_PER_SIZE};
use crate::error::Result;
use crate::features::stages::{
    crop, float, keypoint_number, keypoints_picture, module_doc, number, strongest, Content, Mark,
    Picture, Stage, Stages, Tone,
};
use crate::features::Detector;
use crate::image::GrayImage;

/// Side of the Haar-response plot, pixels.
const PLOT: usize = 241;

impl Surf {
    /// Every stage of [`Detector::detect_and_compute`] on `image`, with its
    /// buffers: the integral image, every box-filter Hessian layer of every
    /// octave, the maxima, and the Gaussian-weighted Haar responses of the
    /// strongest keypoint's orientation window.
    pub fn stages(&self, image: &GrayImage) -> Result<Stages> {
        let p = self.params();
        // The steps of `detect_and_compute_masked` (without a mask).
        let sum = Integral::new(image);
        let mut layers = Vec::new();
        let maxima = self.fast_hessian_tapped::<true>(&sum, None, &mut layers);
        let found = maxima.len();
        let (keypoints, data) = self.orient_and_describe(image, &sum, maxima, true)?;

        let mut integral = Stage::new(
            1,
            "Integral image",
            include_str!("haar.rs"),
            "core/src/sum.dispatch.cpp (cv::integral, CV_32S), called from opencv_contrib xfeatures2d/src/surf.cpp:886-1016 (detectAndCompute)",
            "bit-exact: tests/primitives.rs integral_matches_opencv",
        );
        let sums = sum.data();
        let (w1, h1) = (image.width() + 1, image.height() + 1);
        integral.numbers.push(number("size", format!("{w1}×{h1}")));
        integral.numbers.push(number(
            "total (last entry)",
            sums.last().copied().unwrap_or(0),
        ));
        integral.pictures.push(Picture::new(
            "integral",
            "S(x, y) = Σ of the pixels above and left of (x, y), in i32",
            Content::Float {
                image: float(w1, h1, sums.iter().map(|&v| v as f32).collect()),
                signed: false,
            },
        ));

        let mut hessian = Stage::new(
            2,
            "Box-filter Hessian responses",
            include_str!("hessian.rs"),
            "opencv_contrib xfeatures2d/src/surf.cpp:172-211 (calcLayerDetAndTrace)",
            "maxima of these layers give OpenCV's keypoints bit for bit: tests/surf_stages.rs detection_matches_opencv_keypoints, tests/surf_parity.rs surf_is_bit_exact_on_every_fixture",
        );
        for (o, l) in &layers {
            hessian.pictures.push(Picture::new(
                format!("det_o{o}_s{}", l.size),
                format!(
                    "octave {o}, filter {}×{}, every {} pixels: det = Dxx·Dyy − 0.81·Dxy²",
                    l.size, l.size, l.step
                ),
                Content::Float {
                    image: float(l.cols, l.rows, l.det.clone()),
                    signed: true,
                },
            ));
        }

        let mut extrema = Stage::new(
            3,
            "Maxima and interpolation",
            include_str!("extrema.rs"),
            "opencv_contrib xfeatures2d/src/surf.cpp:233-275 (interpolateKeypoint), :351-448 (findMaximaInLayer), :450 (KeypointGreater)",
            "keypoints (every field, in order) bit-exact: tests/surf_stages.rs detection_matches_opencv_keypoints",
        );
        extrema.numbers.extend([
            number("hessian_threshold", p.hessian_threshold),
            number("interpolated maxima", found),
            number("kept after orientation (inside the image)", keypoints.len()),
        ]);
        extrema.pictures.push(keypoints_picture(image, &keypoints));

        let mut haar = Stage::new(
            4,
            "Haar responses of the orientation window",
            include_str!("orientation.rs"),
            "opencv_contrib xfeatures2d/src/surf.cpp:598-676 (SURFInvoker::operator(), the orientation part)",
            "angles bit-exact, also on OpenCV's keypoints: tests/surf_stages.rs orientation_of_opencv_keypoints",
        );
        if let Some(&i) = strongest(&keypoints, 1).first() {
            let k = keypoints[i];
            let s = k.size * SCALE_PER_SIZE.0 / SCALE_PER_SIZE.1;
            let gws = orientation::grad_wav_size(s);
            let mut scratch = OriScratch::default();
            // The call `orient_and_describe` made for this keypoint.
            let angle = orientation::dominant_orientation(
                &sum,
                &self.ori_samples,
                (k.x, k.y),
                s,
                gws,
                &mut scratch,
            );
            let (xs, ys) = scratch.responses();
            let m = xs
                .iter()
                .chain(ys)
                .fold(0.0f32, |a, &v| a.max(v.abs()))
                .max(f32::MIN_POSITIVE);
            let c = (PLOT / 2) as f32;
            let r = c - 4.0;
            let mut plot = Picture::new(
                "haar_responses",
                format!(
                    "keypoint {i}: the {} weighted responses (dx right, dy up), the chosen direction {}° (line)",
                    xs.len(),
                    k.angle
                ),
                Content::Gray(GrayImage::filled(PLOT, PLOT, 255)),
            );
            plot.marks.push(Mark::Line {
                x0: 0.0,
                y0: c,
                x1: PLOT as f32,
                y1: c,
                tone: Tone::Note,
            });
            plot.marks.push(Mark::Line {
                x0: c,
                y0: 0.0,
                x1: c,
                y1: PLOT as f32,
                tone: Tone::Note,
            });
            for (&x, &y) in xs.iter().zip(ys) {
                plot.marks.push(Mark::Circle {
                    x: c + x / m * r,
                    y: c - y / m * r,
                    radius: 1.5,
                    tone: Tone::Rejected,
                });
            }
            // SURF's angle is measured with y down (`fastAtan2(−Σy, Σx)`).
            let a = k.angle.to_radians();
            plot.marks.push(Mark::Line {
                x0: c,
                y0: c,
                x1: c + r * a.cos(),
                y1: c + r * a.sin(),
                tone: Tone::Kept,
            });
            haar.pictures.push(plot);
            let radius = 6.0 * s;
            let half = radius.ceil() as usize + 2;
            let (x0, y0) = (
                (k.x as usize).saturating_sub(half),
                (k.y as usize).saturating_sub(half),
            );
            let (w, h) = (
                (2 * half + 1).min(image.width() - x0),
                (2 * half + 1).min(image.height() - y0),
            );
            let (px, py) = (k.x - x0 as f32, k.y - y0 as f32);
            let mut window = Picture::new(
                "orientation_window",
                format!("keypoint {i}: the disc of radius 6s = {radius:.1} sampled every s = {s:.2} pixels, and the angle"),
                Content::Gray(crop(image, x0, y0, w, h)),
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
                    x1: px + radius * a.cos(),
                    y1: py + radius * a.sin(),
                    tone: Tone::Note,
                },
            ];
            haar.pictures.push(window);
            haar.numbers.extend([
                keypoint_number(i, &k),
                number("s = 1.2·size/9", s),
                number("wavelet side 2·cvRound(2s)", gws),
                number(
                    "angle recomputed from these responses",
                    angle.map_or("none".into(), |a| a.to_string()),
                ),
            ]);
            let len = self.descriptor_len();
            haar.numbers.push(number(
                "descriptor",
                data[i * len..(i + 1) * len]
                    .iter()
                    .map(|v| format!("{v:.4}"))
                    .collect::<Vec<_>>()
                    .join(" "),
            ));
        }
        Ok(Stages {
            detector: self.name(),
            spec: self.spec(),
            doc: module_doc(include_str!("mod.rs")),
            numbers: vec![
                number("image", format!("{}×{}", image.width(), image.height())),
                number("keypoints", keypoints.len()),
            ],
            stages: vec![integral, hessian, extrema, haar],
        })
    }
}
