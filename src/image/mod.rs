//! Gray images and the OpenCV-compatible primitives every detector shares.
//!
//! Detectors never re-implement these: resizing, borders, blurs, integral
//! images and derivatives live here once, each reproducing the OpenCV 4.10
//! code path that the reference detector actually runs (which is not always
//! the one its documentation suggests; each function says which one it is).
//!
//! # Modules
//! | module | OpenCV function(s) reproduced |
//! |---|---|
//! | [`border`] | `borderInterpolate`, `copyMakeBorder` |
//! | [`filter`] | `sepFilter2D` / `GaussianBlur` of 8-bit images on the float path |
//! | [`filter_f32`] | `GaussianBlur` of `f32` images (symmetric fast path) |
//! | [`sep_filter`] | `sepFilter2D` of `f32` images, any kernels; 8-bit → 16-bit integer path (re-exported by [`filter_f32`]) |
//! | [`deriv`] | `Sobel`, `Scharr` (8-bit → `i16`, `f32` → `f32`) |
//! | [`kernel`] | `getGaussianKernel` |
//! | [`integral`] | `integral` (sums and squared sums) |
//! | [`resize`] | `resize` of 8-bit images: `INTER_LINEAR_EXACT`, `INTER_AREA` |
//! | [`resize_f32`] | `resize` of `f32` images: `INTER_LINEAR`, `INTER_NEAREST` |
//! | [`resize_area`] | `resize` with `INTER_AREA` at any ratio, 8-bit and `f32` (re-exported by both) |
//! | [`solve`] | `Matx22f/33f::solve(DECOMP_LU)`, `cv::solve` 2×2 and 3×3 |
//! | [`fastmath`], [`fastmath_hal`] | `cvRound`, `cvFloor`, `fastAtan2`, `exp32f`, … |
//! | [`float`] | the `f32` image type (`CV_32F` Mat) |
//! | [`view`] | [`View`] and [`Rect`]: windows into a buffer (a `Mat` ROI) |
//!
//! Each is checked bit for bit against cv2 in `tests/primitives.rs` (or,
//! for the older ones, `tests/orb_stages.rs`), on fixtures written by
//! `tools/gen_primitives.py`.
//!
//! # Conventions
//! - Images are row-major, `data[y * width + x]`, x to the right, y down.
//! - Gray conversion uses OpenCV's fixed-point `BGR2GRAY` weights
//!   (`color.simd_helpers.hpp`): `(3735·B + 19235·G + 9798·R + 2¹⁴) >> 15`.
//!   For PNG this reproduces `cv2.imread(path, cv2.IMREAD_GRAYSCALE)` exactly.
//!   JPEG decoders (here `zune-jpeg`, in OpenCV libjpeg-turbo) may differ by
//!   ±1 gray level on some pixels, which is why the parity fixtures are PNG.
//!
//! # Determinism
//! The rule that keeps x86_64, aarch64 and armv7 bit-identical, for every
//! module of the crate:
//! 1. Results are built from IEEE basic operations (`+ − × ÷`, `sqrt`,
//!    comparisons, rounding, conversions), which are correctly rounded on
//!    every target. Rust never contracts `a * b + c` into a fused
//!    multiply-add by itself; no code calls `mul_add`. Explicit SIMD
//!    variants (AVX2, chosen at run time) perform the same operations in the
//!    same order as the portable code, and property tests compare them.
//! 2. Elementary functions (`exp`, `pow`, `sin`, `cos`, `atan`, `log`) come
//!    from the `libm` crate (musl's libm in plain Rust), not from the
//!    platform's C library, whose last bit differs between builds (glibc
//!    picks FMA variants at run time on x86_64). One exception, measured:
//!    SIFT's keypoint size uses the platform `powf`, because OpenCV calls
//!    glibc's and musl's differs from it in the last bit on ~10% of
//!    keypoints; `scripts/cross-test.sh` checks that the ARM build still
//!    gives the same bytes. Where OpenCV's result depends on glibc's
//!    `sinf`/`cosf` (AKAZE, SURF's descriptor rotation), [`sincosf`]
//!    reproduces glibc's in plain Rust. OpenCV's own approximations (`fastAtan2`,
//!    `exp32f`, the table `exp` of kernel taps) are reimplemented exactly.
//! 3. Sums never depend on the thread count: parallel work is split into
//!    fixed-size blocks whose results are combined in index order.
//! 4. No hash-map iteration order reaches an output; ties are broken by index.
//! 5. Randomness is a seeded `ChaCha8Rng`, specified bit for bit.

#[doc(hidden)]
pub mod border;
#[doc(hidden)]
pub mod deriv;
#[doc(hidden)]
pub mod fastmath;
#[doc(hidden)]
pub mod fastmath_hal;
#[doc(hidden)]
pub mod filter;
#[doc(hidden)]
pub mod filter_f32;
#[doc(hidden)]
pub mod float;
#[doc(hidden)]
pub mod integral;
#[doc(hidden)]
pub mod kernel;
#[cfg(target_arch = "aarch64")]
pub(crate) mod neon;
#[doc(hidden)]
pub mod resize;
#[doc(hidden)]
pub mod resize_area;
#[doc(hidden)]
pub mod resize_f32;
#[doc(hidden)]
pub mod sep_filter;
#[doc(hidden)]
pub mod sep_filter_sparse;
pub(crate) mod simd;
#[doc(hidden)]
pub mod sincosf;
#[doc(hidden)]
pub mod solve;
#[doc(hidden)]
pub mod view;

#[doc(hidden)]
pub use view::{Rect, View};

use crate::error::{Error, Result};
use std::path::Path;

/// An 8-bit single-channel image.
#[derive(Clone, PartialEq, Eq)]
pub struct GrayImage {
    width: usize,
    height: usize,
    data: Vec<u8>,
}

impl std::fmt::Debug for GrayImage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "GrayImage({}x{})", self.width, self.height)
    }
}

impl GrayImage {
    /// An image of the given size filled with `value`.
    pub fn filled(width: usize, height: usize, value: u8) -> Self {
        GrayImage {
            width,
            height,
            data: vec![value; width * height],
        }
    }

    /// Wraps row-major pixels.
    ///
    /// Fails if `data.len() != width * height`.
    pub fn from_vec(width: usize, height: usize, data: Vec<u8>) -> Result<Self> {
        // Checked: on 32 bits 65536 × 65536 wraps to 0 and would accept no
        // pixels at all.
        if width.checked_mul(height) != Some(data.len()) {
            return Err(Error::invalid(format!(
                "image buffer has {} bytes, expected {}x{} = {}",
                data.len(),
                width,
                height,
                width as u64 * height as u64
            )));
        }
        Ok(GrayImage {
            width,
            height,
            data,
        })
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Row-major pixels.
    pub fn data(&self) -> &[u8] {
        &self.data
    }

    /// Mutable row-major pixels.
    pub fn data_mut(&mut self) -> &mut [u8] {
        &mut self.data
    }

    /// Row `y`.
    pub fn row(&self, y: usize) -> &[u8] {
        &self.data[y * self.width..(y + 1) * self.width]
    }

    /// Pixel at (x, y).
    ///
    /// # Panics
    /// If (x, y) is outside the image.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> u8 {
        self.data[y * self.width + x]
    }

    /// Consumes the image and returns its pixels.
    pub fn into_vec(self) -> Vec<u8> {
        self.data
    }
}

/// OpenCV's fixed-point BGR→gray of one pixel (`CV_BGR2GRAY`, 8-bit).
#[inline]
pub fn rgb_to_gray(r: u8, g: u8, b: u8) -> u8 {
    const B2Y: u32 = 3735;
    const G2Y: u32 = 19235;
    const R2Y: u32 = 9798;
    const SHIFT: u32 = 15;
    ((B2Y * b as u32 + G2Y * g as u32 + R2Y * r as u32 + (1 << (SHIFT - 1))) >> SHIFT) as u8
}

/// Default of [`Loader::max_pixels`]: 100 megapixels, ten times a 4K
/// aerial frame.
pub const DEFAULT_MAX_PIXELS: u64 = 100_000_000;

/// Bytes per pixel of the widest layout a decoder may produce (RGBA, 16 bits
/// per channel), which bounds the decoder's output buffer.
const MAX_DECODED_BYTES_PER_PIXEL: u64 = 8;

/// Decoder working memory allowed beyond the output buffer (row buffers,
/// Huffman tables, the inflate window).
const DECODER_SCRATCH_BYTES: u64 = 64 << 20;

/// How encoded images (PNG, JPEG) are decoded to gray: the one loader that
/// folders, bags and the command line read images through.
///
/// 16-bit images are reduced to 8 bits as OpenCV's `imread` does (`>> 8`);
/// alpha is ignored; colour becomes gray by [`rgb_to_gray`]. The header is
/// read first: an image of more than [`Loader::max_pixels`] pixels, or a
/// decompression bomb declaring one, is an [`Error::Image`] before anything
/// is allocated for its pixels, and the decoder then runs under `image`'s
/// [`Limits`](image::Limits): the declared dimensions, and an allocation
/// budget of the output buffer at 8 bytes per pixel plus 64 MiB, so a file
/// whose header lies cannot make it allocate more.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Loader {
    /// Largest image accepted, in pixels (width × height); ≥ 1. Default
    /// [`DEFAULT_MAX_PIXELS`] (the CLI's global `--max-pixels`).
    pub max_pixels: u64,
}

impl Default for Loader {
    fn default() -> Self {
        Loader {
            max_pixels: DEFAULT_MAX_PIXELS,
        }
    }
}

impl Loader {
    /// Decodes an image held in memory; `name` names it in errors.
    pub fn decode(&self, bytes: &[u8], name: &Path) -> Result<GrayImage> {
        decode_limited(bytes, name, self.max_pixels.max(1))
    }

    /// Reads and decodes an image file.
    pub fn load(&self, path: impl AsRef<Path>) -> Result<GrayImage> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        self.decode(&bytes, path)
    }
}

/// Decodes an encoded image with the default [`Loader`].
#[doc(hidden)]
pub fn decode_gray(bytes: &[u8], name: &Path) -> Result<GrayImage> {
    Loader::default().decode(bytes, name)
}

fn decode_limited(bytes: &[u8], name: &Path, max_pixels: u64) -> Result<GrayImage> {
    let image_err = |e: image::ImageError| Error::Image {
        path: name.to_path_buf(),
        message: e.to_string(),
        source: Some(e),
    };
    let reader = || {
        image::ImageReader::new(std::io::Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| Error::io(name, e))
    };
    let (w, h) = match png_dimensions(bytes) {
        Some(dims) => dims,
        None => reader()?.into_dimensions().map_err(image_err)?,
    };
    let pixels = u64::from(w) * u64::from(h);
    if pixels > max_pixels {
        return Err(Error::Image {
            path: name.to_path_buf(),
            message: format!(
                "image of {w}×{h} = {pixels} pixels exceeds the limit of {max_pixels} pixels \
                 (--max-pixels)"
            ),
            source: None,
        });
    }
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(w);
    limits.max_image_height = Some(h);
    limits.max_alloc = Some(
        pixels
            .saturating_mul(MAX_DECODED_BYTES_PER_PIXEL)
            .saturating_add(DECODER_SCRATCH_BYTES),
    );
    let mut r = reader()?;
    r.limits(limits);
    let img = r.decode().map_err(image_err)?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    if w == 0 || h == 0 {
        return Err(Error::Image {
            path: name.to_path_buf(),
            message: "image has no pixels".into(),
            source: None,
        });
    }
    let data = match img {
        image::DynamicImage::ImageLuma8(g) => g.into_raw(),
        image::DynamicImage::ImageLumaA8(g) => g.pixels().map(|p| p.0[0]).collect(),
        image::DynamicImage::ImageLuma16(g) => g.pixels().map(|p| (p.0[0] >> 8) as u8).collect(),
        image::DynamicImage::ImageLumaA16(g) => g.pixels().map(|p| (p.0[0] >> 8) as u8).collect(),
        other => {
            let rgb = other.to_rgb8();
            rgb.pixels()
                .map(|p| rgb_to_gray(p.0[0], p.0[1], p.0[2]))
                .collect()
        }
    };
    GrayImage::from_vec(w, h, data)
}

/// The width and height a PNG declares in its IHDR chunk, which the format
/// requires first: read here rather than through the `png` decoder, which
/// refuses an image whose buffer would not fit a usize before telling its
/// size ("Memory limit exceeded" on 32-bit targets), so that the pixel limit
/// and its message are the same on every target. `None` if `bytes` is not a
/// PNG (or is cut short; the decoder then reports it).
fn png_dimensions(bytes: &[u8]) -> Option<(u32, u32)> {
    const SIGNATURE: &[u8] = b"\x89PNG\r\n\x1a\n";
    let ihdr = bytes.strip_prefix(SIGNATURE)?.get(4..16)?;
    if &ihdr[..4] != b"IHDR" {
        return None;
    }
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    Some((be(&ihdr[4..8]), be(&ihdr[8..12])))
}

/// Reads an image file and converts it to gray, with the default [`Loader`].
pub fn load_gray(path: impl AsRef<Path>) -> Result<GrayImage> {
    Loader::default().load(path)
}

/// Writes `img` as an 8-bit gray PNG, atomically ([`crate::util::write_atomic`]).
pub fn save_png(img: &GrayImage, path: impl AsRef<Path>) -> Result<()> {
    use image::ImageEncoder;
    let path = path.as_ref();
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png)
        .write_image(
            img.data(),
            img.width() as u32,
            img.height() as u32,
            image::ExtendedColorType::L8,
        )
        .map_err(|e| Error::Image {
            path: path.to_path_buf(),
            message: e.to_string(),
            source: Some(e),
        })?;
    crate::util::write_atomic(path, &png)
}

/// A seeded pseudo-random 8-bit image for unit tests (a 64-bit LCG, top
/// byte), shared so that tests do not each carry a generator.
#[cfg(test)]
pub(crate) fn test_noise(w: usize, h: usize, seed: u64) -> GrayImage {
    test_pixels(w, h, seed, |v| v)
}

/// [`test_noise`] quantised to `levels` gray levels spread over 0..=255
/// (few levels make ties, which suppression tests need).
#[cfg(test)]
pub(crate) fn test_levels(w: usize, h: usize, seed: u64, levels: u8) -> GrayImage {
    test_pixels(w, h, seed, |v| (v % levels) * (255 / (levels - 1).max(1)))
}

/// A seeded pseudo-random float image for unit tests: the same LCG, each
/// state mapped by `map` (e.g. `|s| (s >> 40) as f32 / (1u64 << 24) as f32`
/// for values in `[0, 1)`).
#[cfg(test)]
pub(crate) fn test_float_image(
    w: usize,
    h: usize,
    seed: u64,
    map: impl Fn(u64) -> f32,
) -> float::FloatImage {
    let data = test_lcg(seed).take(w * h).map(map).collect();
    float::FloatImage::from_vec(w, h, data).expect("w·h samples")
}

/// The states of the test images' 64-bit LCG after `seed`.
#[cfg(test)]
fn test_lcg(seed: u64) -> impl Iterator<Item = u64> {
    std::iter::successors(Some(seed), |s| {
        Some(
            s.wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407),
        )
    })
    .skip(1)
}

#[cfg(test)]
fn test_pixels(w: usize, h: usize, seed: u64, map: impl Fn(u8) -> u8) -> GrayImage {
    let data = test_lcg(seed)
        .take(w * h)
        .map(|s| map((s >> 56) as u8))
        .collect();
    GrayImage::from_vec(w, h, data).expect("w·h pixels")
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::ImageEncoder;

    #[test]
    fn gray_weights_match_opencv() {
        assert_eq!(rgb_to_gray(255, 255, 255), 255);
        assert_eq!(rgb_to_gray(0, 0, 0), 0);
        // (9798*255 + 16384) >> 15 = 76
        assert_eq!(rgb_to_gray(255, 0, 0), 76);
        assert_eq!(rgb_to_gray(0, 255, 0), 150);
        assert_eq!(rgb_to_gray(0, 0, 255), 29);
    }

    #[test]
    fn garbage_bytes_are_an_error() {
        let err = decode_gray(b"not an image", Path::new("x.png")).unwrap_err();
        assert!(err.to_string().contains("x.png"));
    }

    /// A PNG chunk: length, type, data, CRC-32 of type and data.
    fn png_chunk(kind: &[u8; 4], data: &[u8]) -> Vec<u8> {
        let mut c = (data.len() as u32).to_be_bytes().to_vec();
        c.extend_from_slice(kind);
        c.extend_from_slice(data);
        c.extend(crc32fast::hash(&c[4..]).to_be_bytes());
        c
    }

    /// A 57-byte PNG declaring a gray 100000×100000 image (10¹⁰ pixels) with
    /// almost no data: a decoder trusting its header would allocate 10 GB.
    fn png_bomb() -> Vec<u8> {
        let mut ihdr = 100_000u32.to_be_bytes().to_vec();
        ihdr.extend(100_000u32.to_be_bytes());
        ihdr.extend([8, 0, 0, 0, 0]);
        let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
        png.extend(png_chunk(b"IHDR", &ihdr));
        png.extend(png_chunk(
            b"IDAT",
            &[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01],
        ));
        png.extend(png_chunk(b"IEND", &[]));
        png
    }

    #[test]
    fn a_buffer_whose_size_wraps_32_bits_is_refused() {
        let e = GrayImage::from_vec(1 << 16, 1 << 16, Vec::new()).unwrap_err();
        assert!(
            e.to_string().contains("expected 65536x65536 = 4294967296"),
            "{e}"
        );
    }

    #[test]
    fn a_png_declaring_ten_gigapixels_is_refused_from_its_header() {
        let bomb = png_bomb();
        let err = decode_gray(&bomb, Path::new("bomb.png"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("100000×100000 = 10000000000 pixels exceeds the limit of 100000000"),
            "{err}"
        );
    }

    #[test]
    fn a_jpeg_declaring_65000_squared_is_refused_from_its_header() {
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new(&mut jpeg)
            .encode(&[128u8; 64], 8, 8, image::ExtendedColorType::L8)
            .unwrap();
        // SOF0: FF C0, length (2), precision (1), height (2), width (2).
        let sof = jpeg.windows(2).position(|w| w == [0xff, 0xc0]).unwrap();
        jpeg[sof + 5..sof + 9].copy_from_slice(&[0xfd, 0xe8, 0xfd, 0xe8]);
        let err = decode_gray(&jpeg, Path::new("bomb.jpg"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("65000×65000"), "{err}");
    }

    #[test]
    fn the_pixel_limit_is_inclusive() {
        let mut png = Vec::new();
        image::codecs::png::PngEncoder::new(&mut png)
            .write_image(&[7u8; 100], 10, 10, image::ExtendedColorType::L8)
            .unwrap();
        let name = Path::new("ten.png");
        assert_eq!(
            Loader { max_pixels: 100 }
                .decode(&png, name)
                .unwrap()
                .data(),
            &[7u8; 100]
        );
        let err = Loader { max_pixels: 99 }
            .decode(&png, name)
            .unwrap_err()
            .to_string();
        assert!(err.contains("exceeds the limit of 99 pixels"), "{err}");
    }
}
