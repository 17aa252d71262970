//! SIFT against OpenCV 4.10, stage by stage.
//!
//! References: `fixtures/opencv/sift/*.vprf.gz` (`cv2.SIFT_create()` with
//! `setNumThreads(1)`, `setUseOptimized(False)`), and for the early stages
//! CRC-32s of OpenCV's own intermediate images on `box.png`, computed with
//! the same settings:
//!
//! ```python
//! f = cv2.imread("box.png", 0).astype(np.float32)
//! dbl = cv2.resize(f, (2*w, 2*h), interpolation=cv2.INTER_LINEAR)
//! base = cv2.GaussianBlur(dbl, (0, 0), float(np.sqrt(np.float32(1.6)**2 - np.float32(1))))
//! pyr = [base]; pyr += [cv2.GaussianBlur(pyr[-1], (0, 0), sig[i]) for i in 1..6]
//! zlib.crc32(img.tobytes())
//! ```
//!
//! # Exactness
//! Stage images and kernels must match bit for bit. Detection and
//! `compute` on OpenCV's own keypoints (so that a detector difference cannot
//! hide a descriptor bug) are asserted bit-exact on every fixture image in
//! `tests/opencv_parity.rs`.

mod common;

use vpr::features::sift::Sift;
use vpr::features::Detector;
use vpr::image::filter_f32::gaussian_blur_f32;
use vpr::image::float::FloatImage;
use vpr::image::kernel::{gaussian_kernel_f32, gaussian_ksize};
use vpr::image::resize_f32::{resize_linear_f32, resize_nearest_f32};

fn root() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn load(name: &str) -> vpr::image::GrayImage {
    vpr::image::load_gray(root().join(format!("fixtures/images/{name}.png")))
        .unwrap_or_else(|e| panic!("fixture image {name}: {e}"))
}

fn crc(img: &FloatImage) -> u32 {
    common::stage_crcs::crc_f32(img.data())
}

/// The incremental σ of image `i` of an octave (σ = 1.6, 3 layers).
fn layer_sigma(i: usize) -> f64 {
    let k = 2f64.powf(1.0 / 3.0);
    let prev = k.powf((i - 1) as f64) * 1.6;
    let total = prev * k;
    (total * total - prev * prev).sqrt()
}

#[test]
fn gaussian_kernels_match_get_gaussian_kernel() {
    // First half (incl. centre) of cv2.getGaussianKernel(n, σ, CV_32F), as bits.
    let expect: [(usize, &[u32]); 2] = [
        (
            11,
            &[
                0x38a76fd6, 0x3ad0a03d, 0x3c85aeef, 0x3db03687, 0x3e6ee6fe, 0x3ea691b2,
            ],
        ),
        (
            27,
            &[
                0x379b5026, 0x388fc81f, 0x396fbe10, 0x3a33ffe9, 0x3af369c2, 0x3b9437e2, 0x3c228e8c,
                0x3ca08e1d, 0x3d0ecf5d, 0x3d64ca77, 0x3da50bb5, 0x3dd671db, 0x3dfaec87, 0x3e0434fb,
            ],
        ),
    ];
    for ((n, bits), i) in expect.iter().zip([1usize, 5]) {
        let s = layer_sigma(i);
        assert_eq!(gaussian_ksize(s, false), *n);
        let k = gaussian_kernel_f32(*n, s).unwrap();
        let got: Vec<u32> = k[..bits.len()].iter().map(|v| v.to_bits()).collect();
        assert_eq!(&got, bits, "kernel n={n} σ={s}");
    }
    let base_sigma = f64::from((1.6f32 * 1.6 - 1.0).sqrt());
    let k = gaussian_kernel_f32(11, base_sigma).unwrap();
    assert_eq!(k[5].to_bits(), 0x3ea389e6);
    assert_eq!(k[0].to_bits(), 0x38ddd952);
}

#[test]
fn base_image_and_first_octave_match_opencv_bit_for_bit() {
    let img = FloatImage::from_gray(&load("box"));
    let (w, h) = (img.width(), img.height());
    let dbl = resize_linear_f32(&img, 2 * w, 2 * h);
    assert_eq!(crc(&dbl), 0x5fb2_18e7, "INTER_LINEAR 2x upscale");
    let base = gaussian_blur_f32(&dbl, f64::from((1.6f32 * 1.6 - 1.0).sqrt()));
    let mut pyr = vec![base];
    for i in 1..6 {
        let next = gaussian_blur_f32(pyr.last().unwrap(), layer_sigma(i));
        pyr.push(next);
    }
    let expect = common::stage_crcs::SIFT_BOX_OCTAVE0;
    for (i, (p, e)) in pyr.iter().zip(expect).enumerate() {
        assert_eq!(crc(p), e, "octave 0 image {i}");
    }
    let next = resize_nearest_f32(&pyr[3], pyr[3].width() / 2, pyr[3].height() / 2);
    assert_eq!((next.width(), next.height()), (324, 223));
    assert_eq!(
        crc(&next),
        common::stage_crcs::SIFT_BOX_OCTAVE1_FIRST,
        "INTER_NEAREST halving"
    );
    // An odd width: 323 → 161 columns, 223 → 111 rows.
    let cols: Vec<f32> = (0..h).flat_map(|y| img.row(y)[..323].to_vec()).collect();
    let odd = FloatImage::from_vec(323, h, cols).unwrap();
    assert_eq!(crc(&resize_nearest_f32(&odd, 161, 111)), 0x7f0f_ba90);
}

/// The output does not depend on the number of threads.
#[test]
fn output_is_independent_of_thread_count() {
    let sift = Sift::default();
    let img = load("graf1");
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool")
            .install(|| sift.detect_and_compute(&img).expect("SIFT runs"))
    };
    let one = run(1);
    assert_eq!(one, run(3));
    assert_eq!(one, run(2));
}
