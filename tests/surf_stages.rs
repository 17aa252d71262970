//! SURF against OpenCV 4.10, stage by stage.
//!
//! - **Kernels**: the orientation and descriptor weights come from
//!   `getGaussianKernel(13, 2.5, CV_32F)` and `getGaussianKernel(20, 3.3,
//!   CV_32F)`; their bits here were printed by `cv2.getGaussianKernel`.
//! - **Detection** alone: [`Surf::detect`] (keypoints with orientation, no
//!   descriptor) against the reference keypoints, field by field.
//! - **Orientation** alone: `compute` on OpenCV's keypoints recomputes only
//!   the angle; with `upright` every angle is 270°, the rest unchanged.
//! - **Robustness**: every fixture, including blank, 24×24 and noise, runs
//!   without error, and rejected input is an `Err`.
//!
//! Every comparison here is exact: the measured output is bit-identical.

mod common;

use vpr::features::surf::{Surf, SurfParams};
use vpr::features::{Detector, KeyPoint};
use vpr::image::kernel::gaussian_kernel_f32;
use vpr::image::GrayImage;

use common::fixture_images;

fn image(name: &str) -> GrayImage {
    common::fixture_image(name)
}

fn reference_keypoints(name: &str) -> Vec<KeyPoint> {
    common::reference("surf", name).keypoints
}

use common::parity::keypoint_bits as bits;

#[test]
fn gaussian_weights_are_opencvs() {
    // First half of each symmetric kernel (cv2.getGaussianKernel(n, σ, ktype=cv2.CV_32F)).
    let k13: [u32; 7] = [
        0x3c1413a4, 0x3cb27fc3, 0x3d375b72, 0x3da07fcc, 0x3def6fcb, 0x3e18311d, 0x3e24de12,
    ];
    let k20: [u32; 10] = [
        0x3afb44c7, 0x3b8f8c7b, 0x3c15a08c, 0x3c8e4774, 0x3cf6d7f6, 0x3d435730, 0x3d8d054e,
        0x3db9bf65, 0x3ddf31cc, 0x3df77c21,
    ];
    let g13: Vec<u32> = gaussian_kernel_f32(13, 2.5)
        .unwrap()
        .iter()
        .map(|v| v.to_bits())
        .collect();
    let g20: Vec<u32> = gaussian_kernel_f32(20, 3.3)
        .unwrap()
        .iter()
        .map(|v| v.to_bits())
        .collect();
    assert_eq!(g13[..7], k13);
    assert_eq!(g20[..10], k20);
}

/// `detect` gives the reference keypoints, in order, every field equal.
#[test]
fn detection_matches_opencv_keypoints() {
    let surf = Surf::default();
    for &name in fixture_images() {
        let want = reference_keypoints(name);
        let got = surf.detect(&image(name)).unwrap();
        assert_eq!(got.len(), want.len(), "{name}: keypoint count");
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            assert_eq!(bits(g), bits(w), "{name}: keypoint {i}: {g:?} vs {w:?}");
        }
    }
}

/// `compute` on OpenCV's keypoints with their angles erased recomputes
/// exactly OpenCV's angles; with `upright` the angles are 270° and
/// nothing else changes.
#[test]
fn orientation_of_opencv_keypoints() {
    let surf = Surf::default();
    let upright = Surf::new(SurfParams {
        upright: true,
        ..SurfParams::default()
    })
    .unwrap();
    for name in ["aero1", "graf1", "box", "noise"] {
        let img = image(name);
        let want = reference_keypoints(name);
        let erased: Vec<KeyPoint> = want
            .iter()
            .map(|k| KeyPoint { angle: -1.0, ..*k })
            .collect();
        let got = surf.compute(&img, &erased).unwrap();
        assert_eq!(got.keypoints.len(), want.len(), "{name}");
        for (g, w) in got.keypoints.iter().zip(&want) {
            assert_eq!(bits(g), bits(w), "{name}: {g:?} vs {w:?}");
        }
        let up = upright.compute(&img, &erased).unwrap();
        assert_eq!(up.keypoints.len(), want.len(), "{name}: upright");
        for (g, w) in up.keypoints.iter().zip(&want) {
            assert_eq!(g.angle, 270.0);
            assert_eq!(
                bits(&KeyPoint {
                    angle: w.angle,
                    ..*g
                }),
                bits(w)
            );
        }
    }
}

#[test]
fn every_fixture_runs_and_bad_input_is_an_error() {
    let surf = Surf::default();
    for &name in fixture_images() {
        let f = surf.detect_and_compute(&image(name)).unwrap();
        assert_eq!(f.descriptors.rows(), f.keypoints.len(), "{name}");
        assert_eq!(f.descriptors.cols(), 64);
    }
    for name in ["blank", "tiny24"] {
        assert!(surf
            .detect_and_compute(&image(name))
            .unwrap()
            .keypoints
            .is_empty());
    }
    assert!(Surf::new(SurfParams {
        hessian_threshold: f64::NAN,
        ..SurfParams::default()
    })
    .is_err());
    let k = KeyPoint {
        x: f32::INFINITY,
        y: 3.0,
        size: 20.0,
        angle: 0.0,
        response: 0.0,
        octave: 0,
        class_id: 0,
    };
    assert!(surf.compute(&image("box"), &[k]).is_err());
}
