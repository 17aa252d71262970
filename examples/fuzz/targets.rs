//! The targets: what each one feeds its loader, how a mutated input is
//! repaired so that it gets past the outer checksum, and the bounds an
//! iteration must stay under.
//!
//! # Bounds
//! | target | peak allocation | time |
//! |---|---|---|
//! | map, vocab, datasets-toml, ground-truth-csv | 8 MiB + 16 × input bytes | 1 s |
//! | features-json | 8 MiB + 48 × input bytes (serde's `Number` is 16 bytes per 2-byte `0,`) | 1 s |
//! | features-json-gz | 8 MiB + 48 × 1032 × input bytes (deflate expands at most 1032:1) | 1 s |
//! | bag | 16 MiB + 64 × input bytes | 1 s |
//! | image (decoded) | 64 MiB + 16 × input bytes + 8 × pixels (decoder) + 600 × pixels (detectors, one at a time; see [`image_mem_bound`]) | 2 s + 10 µs × pixels per detector, process CPU time (SIFT on a 1-megapixel JPEG of fine texture: 263 064 keypoints, 6.6 s) |
//! | image (refused) | as decoded, for the pixels the header declares when ≤ [`IMAGE_MAX_PIXELS`] (the decoder allocates its output before finding the data short), else 64 MiB + 16 × input bytes: refused from the header | 2 s |

use crate::mutate::{self, Seed};
use crate::seeds;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::io::{Read, Write};
use std::path::Path;
use std::sync::OnceLock;
use std::time::Duration;
use vpr::features::Detector;
use vpr::image::GrayImage;

/// The pixel limit the image and bag targets decode under: the largest
/// image the image target generates, 4096 × 4096.
pub const IMAGE_MAX_PIXELS: u64 = 4096 * 4096;

/// What an iteration did, for its bounds.
#[derive(Clone, Copy, Debug, Default)]
pub struct Work {
    /// Pixels of the decoded image (0 when it was refused).
    pub pixels: usize,
    /// Detectors run on it.
    pub detectors: usize,
}

/// How a target makes its inputs.
pub enum Inputs {
    /// Mutations of seed files.
    Mutate {
        /// The valid files mutations start from.
        seeds: Vec<Seed>,
        /// Tokens spliced into the input (text formats).
        dict: &'static [&'static [u8]],
        /// Repairs a mutated input's outer framing (checksums, lengths).
        fixup: fn(&mut ChaCha8Rng, &mut [u8]),
    },
    /// Generated images, encoded, sometimes mutated.
    Images {
        /// Which detectors run on each decoded image.
        detectors: Vec<&'static str>,
    },
}

/// A target's loader: runs the file at the path, records its [`Work`].
pub type RunFn = fn(&Target, &Path, &mut Work) -> Result<(), String>;

/// One target.
pub struct Target {
    /// Its name on the command line.
    pub name: String,
    /// The name of the file the loader reads (its extension matters).
    pub file_name: &'static str,
    /// Its inputs.
    pub inputs: Inputs,
    /// Loads the file; `Err` carries the loader's message.
    pub run: RunFn,
}

impl Target {
    /// Peak allocation allowed for an input of `len` bytes that did `work`.
    pub fn mem_bound(&self, len: usize, work: Work) -> usize {
        const MIB: usize = 1 << 20;
        match self.name.as_str() {
            "features-json" => 8 * MIB + 48 * len,
            "features-json-gz" => 8 * MIB + 48 * 1032 * len,
            "bag" => 16 * MIB + 64 * len,
            n if n.starts_with("image") => image_mem_bound(len, work),
            _ => 8 * MIB + 16 * len,
        }
    }

    /// Time allowed for an input that did `work`.
    pub fn time_bound(&self, work: Work) -> Duration {
        if self.name.starts_with("image") {
            Duration::from_secs(2)
                + Duration::from_micros(10 * (work.pixels * work.detectors.max(1)) as u64)
        } else {
            Duration::from_secs(1)
        }
    }
}

/// Peak allocation allowed for an image iteration: the encoded input, the
/// decoder's budget for the image it decoded, and per detector run at most
/// 600 bytes per pixel. Measured (README, "Hostile input"): SIFT's pyramid
/// takes 251 bytes per pixel (its doubled base image makes 4 × the pixels
/// as `f32`, 6 Gaussian and 5 difference levels per octave), and on fine
/// texture its keypoints and descriptors up to 140 more (263 064 keypoints
/// of 512-byte descriptors on a 1-megapixel image); AKAZE takes 110, the
/// others under 20. Detectors run one after another, so their peaks do not
/// add.
pub fn image_mem_bound(len: usize, work: Work) -> usize {
    let decode = 8 * work.pixels;
    let detect = if work.detectors > 0 {
        600 * work.pixels
    } else {
        0
    };
    (64 << 20) + 16 * len + decode + detect
}

const JSON_DICT: &[&[u8]] = &[
    b"{",
    b"}",
    b"[",
    b"]",
    b"\"",
    b",",
    b":",
    b"null",
    b"true",
    b"-",
    b"1e999",
    b"-1",
    b"18446744073709551616",
    b"\"descriptors\"",
    b"\"rows\"",
    b"\"cols\"",
    b"\"data\"",
    b"\"type\"",
    b"\"u8\"",
    b"\"f32\"",
    b"\"keypoints\"",
    b"\"width\"",
    b"\"height\"",
    b"\"octave\"",
    b"\"size\"",
    b"\"angle\"",
    b"\\u0000",
    b"\\ud800",
    b"[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[",
];

const TOML_DICT: &[&[u8]] = &[
    b"[[dataset]]\n",
    b"[[dataset.sequence]]\n",
    b"[dataset.synthetic]\n",
    b"name = \"x\"\n",
    b"kind = \"folder\"\n",
    b"kind = \"synthetic\"\n",
    b"every = 0\n",
    b"frames = 0\n",
    b"frames = 99999999999\n",
    b"supersample = 1000000\n",
    b"strip_height = 1000000000\n",
    b"half_size = false\n",
    b"distance_px = -1e308\n",
    b"query_angles_deg = [1e999, nan]\n",
    b"ground_truth = { tolerance = 18446744073709551615 }\n",
    b"training = { path = \"\" }\n",
    b"training = { dataset = \"mine\" }\n",
    b"reference = \"ref\"\n",
    b"\"",
    b"'''",
    b"=",
    b"{",
    b"}",
    b"[",
    b"]",
    b"\n",
    b"#",
    b"inf",
    b"nan",
    b"-0",
    b"\\u0000",
];

const CSV_DICT: &[&[u8]] = &[
    b",",
    b";",
    b"\n",
    b"\r\n",
    b"#",
    b"query,refs\n",
    b"\xef\xbb\xbf",
    b"q001.png",
    b"frame_0019.png",
    b"19",
    b"20",
    b"18446744073709551616",
    b"-1",
    b" ",
    b";;;",
    b",,",
];

fn no_fixup(_: &mut ChaCha8Rng, _: &mut [u8]) {}

/// Repairs a mutated map or vocabulary file's container: most of the time
/// its payload length and CRC are recomputed (so the mutation reaches the
/// payload decoder), sometimes only the CRC, sometimes nothing.
fn container_fixup(rng: &mut ChaCha8Rng, b: &mut [u8]) {
    if b.len() < 24 {
        return;
    }
    let r: f64 = rng.gen();
    if r < 0.8 {
        let len = (b.len() - 24) as u64;
        b[12..20].copy_from_slice(&len.to_le_bytes());
    }
    if r < 0.95 {
        let end = b.len() - 4;
        let crc = crc32fast::hash(&b[..end]);
        b[end..].copy_from_slice(&crc.to_le_bytes());
    }
}

/// Mutates the parameters JSON of a map or vocabulary file as text, keeping
/// its length prefix right (a structure-aware mutation of the payload's
/// first field).
pub fn mutate_params_json(rng: &mut ChaCha8Rng, b: &mut Vec<u8>) {
    let Some(len) = b
        .get(20..28)
        .map(|s| u64::from_le_bytes(s.try_into().expect("8")))
    else {
        return;
    };
    let Some(end) = usize::try_from(len).ok().and_then(|l| l.checked_add(28)) else {
        return;
    };
    if end > b.len() {
        return;
    }
    let mut json = b[28..end].to_vec();
    for _ in 0..rng.gen_range(1..4) {
        mutate::mutate_once(rng, &mut json, &[], JSON_DICT);
    }
    b.splice(28..end, json.iter().copied());
    b[20..28].copy_from_slice(&(json.len() as u64).to_le_bytes());
}

fn map_run(_: &Target, p: &Path, _: &mut Work) -> Result<(), String> {
    let map = vpr::map::Map::load(p).map_err(|e| e.to_string())?;
    // A loaded map must answer a query without panicking.
    let dim = map.vocabulary().dim();
    let probe = vpr::features::Descriptors::Float {
        data: vec![0.5; dim * 2],
        cols: dim,
    };
    let _ = map.query_descriptors(&probe, 3);
    Ok(())
}

fn vocab_run(_: &Target, p: &Path, _: &mut Work) -> Result<(), String> {
    vpr::map::load_vocabulary(p).map_err(|e| e.to_string())?;
    Ok(())
}

fn json_run(_: &Target, p: &Path, _: &mut Work) -> Result<(), String> {
    vpr::features::json::FeatureFile::read(p).map_err(|e| e.to_string())?;
    Ok(())
}

/// Parses the file, then opens its folder datasets under the seeds' data
/// root (synthetic ones are generated, too slow for a fuzz loop: their
/// parameters are checked at parse).
fn toml_run(_: &Target, p: &Path, _: &mut Work) -> Result<(), String> {
    let f = vpr::dataset::DatasetsFile::read(p).map_err(|e| e.to_string())?;
    let root = p.with_file_name("root");
    let options = vpr::dataset::OpenOptions::with_data_root(Some(root));
    let mut last = Ok(());
    for e in f.entries() {
        if e.kind == vpr::dataset::config::Kind::Folder {
            if let Err(err) = f.open(&e.name, &options) {
                last = Err(err.to_string());
            }
        }
    }
    last
}

fn csv_run(_: &Target, p: &Path, _: &mut Work) -> Result<(), String> {
    static NAMES: OnceLock<(Vec<String>, Vec<String>)> = OnceLock::new();
    let (q, r) = NAMES.get_or_init(seeds::truth_names);
    vpr::dataset::ground_truth::read_csv(p, q, r).map_err(|e| e.to_string())?;
    Ok(())
}

fn bag_run(_: &Target, p: &Path, _: &mut Work) -> Result<(), String> {
    let bag = vpr::bag::Bag::open(p).map_err(|e| e.to_string())?;
    let info = bag.info().map_err(|e| e.to_string())?;
    let mut last = Ok(());
    for t in &info.topics {
        // Bags decode their compressed frames under the same limit as images.
        let options = vpr::bag::FrameOptions {
            loader: vpr::image::Loader {
                max_pixels: IMAGE_MAX_PIXELS,
            },
            ..vpr::bag::FrameOptions::default()
        };
        match bag.frames(&t.topic, &options) {
            Ok(frames) => {
                for f in frames {
                    if let Err(e) = f {
                        last = Err(e.to_string());
                    }
                }
            }
            Err(e) => last = Err(e.to_string()),
        }
    }
    last
}

/// The detectors of the registry this build implements, with their
/// defaults, built once.
fn detectors() -> &'static [(&'static str, Box<dyn Detector>)] {
    static ALL: OnceLock<Vec<(&'static str, Box<dyn Detector>)>> = OnceLock::new();
    ALL.get_or_init(|| {
        vpr::features::registry::REGISTRY
            .iter()
            .filter_map(|i| vpr::features::detector(i.name).ok().map(|d| (i.name, d)))
            .collect()
    })
}

/// Names of every implemented detector in the registry.
pub fn detector_names() -> Vec<&'static str> {
    detectors().iter().map(|(n, _)| *n).collect()
}

fn image_run(t: &Target, p: &Path, work: &mut Work) -> Result<(), String> {
    let Inputs::Images { detectors: wanted } = &t.inputs else {
        unreachable!("image target")
    };
    let bytes = std::fs::read(p).map_err(|e| e.to_string())?;
    // The dimensions the header declares bound the decoder's buffer, even
    // when decoding then fails.
    if let Ok((w, h)) = image::ImageReader::new(std::io::Cursor::new(&bytes))
        .with_guessed_format()
        .map_err(|_| ())
        .and_then(|r| r.into_dimensions().map_err(|_| ()))
    {
        let declared = u64::from(w) * u64::from(h);
        if declared <= IMAGE_MAX_PIXELS {
            work.pixels = declared as usize;
        }
    }
    let img = vpr::image::Loader {
        max_pixels: IMAGE_MAX_PIXELS,
    }
    .decode(&bytes, p)
    .map_err(|e| e.to_string())?;
    work.pixels = img.width() * img.height();
    for (name, d) in detectors() {
        if !wanted.contains(name) {
            continue;
        }
        work.detectors += 1;
        let r = if d.descriptor().is_some() {
            d.detect_and_compute(&img).map(|f| {
                assert_eq!(f.keypoints.len(), f.descriptors.rows(), "{name}: rows");
            })
        } else {
            d.detect(&img).map(|_| ())
        };
        r.map_err(|e| format!("{name}: {e}"))?;
    }
    Ok(())
}

/// Every target name `all` runs, in order (`image` runs every detector).
pub fn names() -> Vec<String> {
    [
        "map",
        "vocab",
        "features-json",
        "features-json-gz",
        "datasets-toml",
        "ground-truth-csv",
        "bag",
        "image",
    ]
    .map(String::from)
    .to_vec()
}

/// Builds the target called `name`, generating its seeds in `dir`.
pub fn build(name: &str, dir: &Path) -> Result<Target, String> {
    let e = |e: vpr::Error| e.to_string();
    let mutate = |seeds, dict, fixup| Inputs::Mutate { seeds, dict, fixup };
    let (file_name, inputs, run): (_, _, RunFn) = match name {
        "map" => (
            "fuzz.vprmap",
            mutate(
                seeds::maps_and_vocabs(dir).map_err(e)?.0,
                JSON_DICT,
                container_fixup,
            ),
            map_run,
        ),
        "vocab" => (
            "fuzz.vprvoc",
            mutate(
                seeds::maps_and_vocabs(dir).map_err(e)?.1,
                JSON_DICT,
                container_fixup,
            ),
            vocab_run,
        ),
        "features-json" => (
            "fuzz.json",
            mutate(
                seeds::feature_json(dir, false).map_err(e)?,
                JSON_DICT,
                no_fixup,
            ),
            json_run,
        ),
        "features-json-gz" => (
            "fuzz.json.gz",
            mutate(
                seeds::feature_json(dir, true).map_err(e)?,
                JSON_DICT,
                no_fixup,
            ),
            json_run,
        ),
        "datasets-toml" => (
            {
                seeds::data_root(dir).map_err(e)?;
                "datasets.toml"
            },
            mutate(seeds::datasets_toml(), TOML_DICT, no_fixup),
            toml_run,
        ),
        "ground-truth-csv" => (
            "truth.csv",
            mutate(seeds::ground_truth_csv(), CSV_DICT, no_fixup),
            csv_run,
        ),
        "bag" => ("fuzz.bag", mutate(seeds::bags(), &[], no_fixup), bag_run),
        "image" => (
            "fuzz.img",
            Inputs::Images {
                detectors: detector_names(),
            },
            image_run,
        ),
        n => match n.strip_prefix("image:") {
            Some(d) if detector_names().contains(&d) => (
                "fuzz.img",
                Inputs::Images {
                    detectors: detector_names().into_iter().filter(|x| *x == d).collect(),
                },
                image_run,
            ),
            _ => {
                return Err(format!(
                    "unknown target `{n}`; targets: all, {}",
                    names().join(", ")
                ))
            }
        },
    };
    Ok(Target {
        name: name.to_string(),
        file_name,
        inputs,
        run,
    })
}

/// Makes one input of a mutation target: a seed (or two spliced), then one
/// to eight mutations, then the framing repair.
pub fn mutated_input(rng: &mut ChaCha8Rng, target: &Target) -> Vec<u8> {
    let Inputs::Mutate { seeds, dict, fixup } = &target.inputs else {
        unreachable!("mutation target")
    };
    let seed = &seeds[rng.gen_range(0..seeds.len())];
    let mut b = if rng.gen_bool(0.05) {
        let other = &seeds[rng.gen_range(0..seeds.len())];
        mutate::splice(rng, &seed.bytes, &other.bytes)
    } else {
        seed.bytes.clone()
    };
    let name = target.name.as_str();
    if matches!(name, "map" | "vocab") && rng.gen_bool(0.15) {
        mutate_params_json(rng, &mut b);
    } else if name == "features-json-gz" && rng.gen_bool(0.7) {
        // Mutate the JSON inside, then compress it again: most mutations of
        // the compressed bytes only reach the inflater's checks.
        let mut text = Vec::new();
        if flate2::read::GzDecoder::new(&b[..])
            .read_to_end(&mut text)
            .is_ok()
        {
            mutate_text(rng, &mut text, dict);
            let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
            if enc.write_all(&text).is_ok() {
                b = enc.finish().unwrap_or(b);
            }
        }
    } else if !dict.is_empty() && !matches!(name, "map" | "vocab" | "features-json-gz") {
        mutate_text(rng, &mut b, dict);
    } else {
        let n = 1 << rng.gen_range(0..4);
        for _ in 0..n {
            mutate::mutate_once(rng, &mut b, &seed.fields, dict);
        }
    }
    fixup(rng, &mut b);
    b
}

/// Mutations of a text file; most results are made valid UTF-8 again (as
/// `from_utf8_lossy` does), so that they reach the parser.
fn mutate_text(rng: &mut ChaCha8Rng, b: &mut Vec<u8>, dict: &[&[u8]]) {
    for _ in 0..1 << rng.gen_range(0..4) {
        mutate::mutate_once(rng, b, &[], dict);
    }
    if std::str::from_utf8(b).is_err() && rng.gen_bool(0.8) {
        *b = String::from_utf8_lossy(b).into_owned().into_bytes();
    }
}

/// Side lengths log-uniform in 1 … `max`, so most images are small.
fn side(rng: &mut ChaCha8Rng, max: usize) -> usize {
    let l: f64 = rng.gen_range(0.0..((max + 1) as f64).ln());
    (l.exp() as usize).clamp(1, max)
}

/// A generated image: a random size and one of the content kinds
/// (constant, stripes, checkerboard, noise, extreme gradients, texture).
pub fn generated_image(rng: &mut ChaCha8Rng, max_side: usize) -> GrayImage {
    let (w, h) = (side(rng, max_side), side(rng, max_side));
    let mut data = vec![0u8; w * h];
    let kind = rng.gen_range(0..7);
    let a: u8 = rng.gen();
    let b: u8 = if rng.gen_bool(0.5) {
        255 - a
    } else {
        rng.gen()
    };
    let period = 1usize << rng.gen_range(0..7);
    let orient = rng.gen_range(0..3);
    let mut noise = ChaCha8Rng::seed_from_u64(rng.gen());
    for y in 0..h {
        for x in 0..w {
            data[y * w + x] = match kind {
                0 => a,
                1 => {
                    let t = [x, y, x + y][orient];
                    if (t / period).is_multiple_of(2) {
                        a
                    } else {
                        b
                    }
                }
                2 => {
                    if (x / period + y / period).is_multiple_of(2) {
                        a
                    } else {
                        b
                    }
                }
                3 => noise.gen(),
                4 => (x * 255 / w.max(2).saturating_sub(1).max(1)).min(255) as u8,
                5 => {
                    if x < w / 2 {
                        0
                    } else {
                        255
                    }
                }
                _ => ((x ^ y) as u8).wrapping_mul(a | 1),
            };
        }
    }
    GrayImage::from_vec(w, h, data).expect("w·h pixels")
}

/// Encodes `img` as PNG (gray, gray+alpha, 16-bit, RGB) or JPEG (gray, RGB,
/// random quality).
pub fn encode(rng: &mut ChaCha8Rng, img: &GrayImage) -> Vec<u8> {
    use image::ImageEncoder;
    let (w, h) = (img.width() as u32, img.height() as u32);
    let g = img.data();
    let rgb = || {
        g.iter()
            .flat_map(|&v| [v, v.wrapping_add(40), 255 - v])
            .collect::<Vec<u8>>()
    };
    let mut out = Vec::new();
    let kind = rng.gen_range(0..8);
    let r = if kind < 5 {
        let (buf, ct) = match kind {
            0 | 1 => (g.to_vec(), image::ExtendedColorType::L8),
            2 => (
                g.iter().flat_map(|&v| [v, 255]).collect(),
                image::ExtendedColorType::La8,
            ),
            3 => (
                g.iter().flat_map(|&v| [v, v ^ 0x5a]).collect(),
                image::ExtendedColorType::L16,
            ),
            _ => (rgb(), image::ExtendedColorType::Rgb8),
        };
        image::codecs::png::PngEncoder::new(&mut out).write_image(&buf, w, h, ct)
    } else {
        let q = rng.gen_range(1..=100);
        let enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, q);
        if kind == 5 {
            enc.write_image(g, w, h, image::ExtendedColorType::L8)
        } else {
            enc.write_image(&rgb(), w, h, image::ExtendedColorType::Rgb8)
        }
    };
    r.expect("encoding to memory");
    out
}

/// The header fields of an encoded image: PNG's IHDR width and height,
/// JPEG's frame height and width (big-endian).
pub fn image_fields(b: &[u8]) -> Vec<mutate::Field> {
    let be = |offset, width| mutate::Field {
        offset,
        width,
        big_endian: true,
    };
    if b.starts_with(b"\x89PNG") {
        return vec![be(16, 4), be(20, 4), be(8, 4)];
    }
    match b
        .windows(2)
        .position(|w| w == [0xff, 0xc0] || w == [0xff, 0xc2])
    {
        Some(s) => vec![be(s + 2, 2), be(s + 5, 2), be(s + 7, 2)],
        None => Vec::new(),
    }
}

/// Recomputes the CRC of every PNG chunk, so header mutations reach the
/// decoder instead of its checksum test.
pub fn png_fix_crcs(b: &mut [u8]) {
    let mut p = 8;
    while p + 12 <= b.len() {
        let len = u32::from_be_bytes(b[p..p + 4].try_into().expect("4")) as usize;
        let Some(end) = (p + 8).checked_add(len).filter(|&e| e + 4 <= b.len()) else {
            return;
        };
        let crc = crc32fast::hash(&b[p + 4..end]);
        b[end..end + 4].copy_from_slice(&crc.to_be_bytes());
        p = end + 4;
    }
}

/// Makes one input of the image target: sides log-uniform in 1 … `max_side`.
pub fn image_input(rng: &mut ChaCha8Rng, max_side: usize) -> Vec<u8> {
    let img = generated_image(rng, max_side);
    let mut b = encode(rng, &img);
    if rng.gen_bool(0.25) {
        let fields = image_fields(&b);
        for _ in 0..rng.gen_range(1..4) {
            mutate::mutate_once(rng, &mut b, &fields, &[]);
        }
        if b.starts_with(b"\x89PNG") && rng.gen_bool(0.8) {
            png_fix_crcs(&mut b);
        }
    }
    b
}
