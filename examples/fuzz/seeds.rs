//! Valid seed files, made by the library itself (maps, vocabularies,
//! feature JSON, ground-truth CSV), by a tiny ROS bag writer below, or
//! written out (datasets.toml); with the offsets of their integer fields,
//! found by walking each format as its reader does.

use crate::mutate::{Field, Seed};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use vpr::dataset::{ground_truth, GroundTruth, MemorySource};
use vpr::features::json::FeatureFile;
use vpr::image::GrayImage;
use vpr::index::SearchKind;
use vpr::map::{save_vocabulary, Map, MapParams};
use vpr::vocab::{descriptor_matrix, Vocabulary};

/// A textured test image: random gray rectangles on a gray background,
/// which gives every detector corners and blobs.
pub fn texture(w: usize, h: usize, seed: u64) -> GrayImage {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut data = vec![rng.gen::<u8>(); w * h];
    for _ in 0..(w * h / 300).max(4) {
        let (x0, y0) = (rng.gen_range(0..w), rng.gen_range(0..h));
        let (rw, rh) = (rng.gen_range(2..24), rng.gen_range(2..24));
        let v = rng.gen::<u8>();
        for y in y0..(y0 + rh).min(h) {
            data[y * w + x0..y * w + (x0 + rw).min(w)].fill(v);
        }
    }
    GrayImage::from_vec(w, h, data).expect("w·h pixels")
}

/// Seeds of the `map` and `vocab` targets: small maps and vocabularies of
/// binary (ORB) and float (SIFT, AKAZE) descriptors, written by `Map::save`
/// and `save_vocabulary`, read back as bytes. The last SIFT map has more
/// words than its images use, so it is stored block-sparse (`Search::Sparse`).
/// The second ORB map and the first SIFT map keep verification keypoints, so the
/// verification part is fuzzed with binary and float rows.
pub fn maps_and_vocabs(dir: &Path) -> vpr::Result<(Vec<Seed>, Vec<Seed>)> {
    let mut maps = Vec::new();
    let mut vocabs = Vec::new();
    for (k, (spec, words, images, leaf, verify)) in [
        ("orb", 4, 3, 1, 0),
        ("orb", 8, 5, 2, 6),
        ("sift", 3, 2, 40, 5),
        ("akaze", 2, 4, 3, 0),
        ("sift", 96, 3, 40, 0),
    ]
    .into_iter()
    .enumerate()
    {
        let det = vpr::features::detector(spec)?;
        let images: Vec<(String, GrayImage)> = (0..images)
            .map(|i| {
                (
                    format!("ref{i}.png"),
                    texture(200, 160, (k * 10 + i) as u64),
                )
            })
            .collect();
        let mut params = MapParams::for_detector(spec)?;
        params.words = words;
        params.leaf_size = leaf;
        let mut data = Vec::new();
        let mut dim = 0;
        for (_, img) in &images {
            let f = det.detect_and_compute(img)?;
            let (m, d) = descriptor_matrix(&f.descriptors, params.binary_mode);
            data.extend(m);
            dim = d;
        }
        let vocab = Vocabulary::train(&data, dim, &params.kmeans())?;
        let map = Map::build_verified(
            &params,
            vocab.clone(),
            &*det,
            &MemorySource { images },
            verify,
        )?;
        if words == 96 && map.search().kind() != SearchKind::Sparse {
            return Err(vpr::Error::invalid(format!(
                "the sparse seed map was stored as {:?}",
                map.search().kind()
            )));
        }
        let (mp, vp) = (dir.join("seed.vprmap"), dir.join("seed.vprvoc"));
        map.save(&mp)?;
        save_vocabulary(&vp, &params, &vocab)?;
        let read = |p: &Path| std::fs::read(p).map_err(|e| vpr::Error::io(p, e));
        let (m, v) = (read(&mp)?, read(&vp)?);
        maps.push(Seed {
            fields: container_fields(&m, true)?,
            bytes: m,
        });
        vocabs.push(Seed {
            fields: container_fields(&v, false)?,
            bytes: v,
        });
    }
    Ok((maps, vocabs))
}

/// The integer fields of a map or vocabulary file (the current format's
/// layout, in `src/map/file.rs`, `src/map/codec.rs` and
/// `src/map/compact_part.rs`): the header's version and length, every
/// count, tag and index of the payload, and the first values of each `f32`
/// array. Fails when the walk does not end at the file's checksum, that is
/// when this walker no longer follows the format.
pub fn container_fields(b: &[u8], is_map: bool) -> vpr::Result<Vec<Field>> {
    let mut w = Walker {
        b,
        pos: 20,
        fields: vec![le(8, 4), le(12, 8)],
    };
    match w.walk(is_map) {
        Some(()) if w.pos + 4 == b.len() => Ok(w.fields),
        _ => Err(vpr::Error::invalid(format!(
            "the fuzz seed walker lost step with the {} format at byte {} of {}",
            if is_map { "map" } else { "vocabulary" },
            w.pos,
            b.len()
        ))),
    }
}

fn le(offset: usize, width: usize) -> Field {
    Field {
        offset,
        width,
        big_endian: false,
    }
}

struct Walker<'a> {
    b: &'a [u8],
    pos: usize,
    fields: Vec<Field>,
}

impl Walker<'_> {
    fn u64(&mut self) -> Option<usize> {
        let v = self.b.get(self.pos..self.pos + 8)?;
        self.fields.push(le(self.pos, 8));
        self.pos += 8;
        usize::try_from(u64::from_le_bytes(v.try_into().ok()?)).ok()
    }

    /// A length-prefixed array of `item`-byte values; returns its length.
    fn bytes(&mut self, item: usize) -> Option<usize> {
        let n = self.u64()?;
        let at = self.pos;
        self.pos = self.pos.checked_add(n.checked_mul(item)?)?;
        if item == 4 {
            for i in 0..n.min(16) {
                self.fields.push(le(at + 4 * i, 4));
            }
        }
        (self.pos <= self.b.len()).then_some(n)
    }

    /// A length-prefixed array of `u64`s, every one a field.
    fn u64s(&mut self) -> Option<()> {
        for _ in 0..self.u64()? {
            self.u64()?;
        }
        Some(())
    }

    /// A one-element `bools` array; returns the flag.
    fn flag(&mut self) -> Option<bool> {
        (self.bytes(1)? == 1).then_some(())?;
        Some(*self.b.get(self.pos - 1)? != 0)
    }

    fn walk(&mut self, is_map: bool) -> Option<()> {
        self.bytes(1)?;
        self.u64()?;
        self.bytes(4)?;
        if !is_map {
            return Some(());
        }
        for _ in 0..self.u64()? {
            self.bytes(1)?;
        }
        self.compact_part()?;
        match self.u64()? {
            ROWS_SPARSE => {
                self.u64()?;
                self.u64s()?;
                self.u64s()?;
                self.bytes(4)?;
            }
            _ => {
                self.bytes(4)?;
            }
        }
        self.bytes(1)?;
        if self.u64()? == SEARCH_TREE {
            self.u64()?;
            self.u64s()?;
            for _ in 0..self.u64()? {
                for _ in 0..4 {
                    self.u64()?;
                }
                self.bytes(4)?;
            }
            self.bytes(4)?;
        }
        self.verify_part()
    }

    /// The verification part (`src/map/verify_part.rs`): tag, then when
    /// present the keypoint cap, descriptor kind and width, the counts per
    /// reference, the positions and the descriptor rows.
    fn verify_part(&mut self) -> Option<()> {
        if self.u64()? == 0 {
            return Some(());
        }
        self.u64()?;
        let kind = self.u64()?;
        self.u64()?;
        self.u64s()?;
        self.bytes(4)?;
        self.bytes(if kind == 0 { 1 } else { 4 })?;
        Some(())
    }

    /// The compact part: version, length, then the projection (if its flag
    /// is set) and the codes' tag and arrays.
    fn compact_part(&mut self) -> Option<()> {
        self.u64()?;
        let end = self.u64()?.checked_add(self.pos)?;
        if self.flag()? {
            self.u64()?;
            for _ in 0..3 {
                self.bytes(4)?;
            }
            self.flag()?;
        }
        match self.u64()? {
            0 => {}
            tag => {
                self.u64()?;
                self.bytes(1)?;
                if tag == 2 {
                    self.bytes(4)?;
                }
            }
        }
        self.pos = end.checked_add(8)?;
        Some(())
    }
}

/// Row-layout tag of block-sparse rows (`ROWS_SPARSE` in `src/map/codec.rs`).
const ROWS_SPARSE: usize = 1;
/// Search tag of a ball tree (`SEARCH_TREE` in `src/map/codec.rs`).
const SEARCH_TREE: usize = 0;

/// Seeds of the feature JSON targets: the output of a binary, a float and a
/// keypoint-only detector, written by `FeatureFile::write` as `.json` or
/// `.json.gz` (`gz`).
pub fn feature_json(dir: &Path, gz: bool) -> vpr::Result<Vec<Seed>> {
    let mut seeds = Vec::new();
    for (i, (spec, w, h)) in [
        ("orb:nfeatures=12", 160, 120),
        ("sift:nfeatures=6", 96, 80),
        ("fast", 64, 48),
        ("brisk", 8, 8),
    ]
    .into_iter()
    .enumerate()
    {
        let det = vpr::features::detector(spec)?;
        let f = FeatureFile::extract(&*det, &texture(w, h, 100 + i as u64))?;
        let p = dir.join(if gz { "seed.json.gz" } else { "seed.json" });
        f.write(&p)?;
        seeds.push(Seed {
            bytes: std::fs::read(&p).map_err(|e| vpr::Error::io(&p, e))?,
            fields: Vec::new(),
        });
    }
    Ok(seeds)
}

/// Query and reference names the ground-truth target resolves against.
pub fn truth_names() -> (Vec<String>, Vec<String>) {
    (
        (0..12).map(|i| format!("q{i:03}.png")).collect(),
        (0..20).map(|i| format!("frame_{i:04}.png")).collect(),
    )
}

/// Seeds of the ground-truth target: `to_csv` of a tolerance truth and of
/// a sparse one, plus hand-written forms the reader accepts (indices,
/// header, comments, BOM, CRLF).
pub fn ground_truth_csv() -> Vec<Seed> {
    let (q, r) = truth_names();
    let mut texts = vec![
        ground_truth::to_csv(&ground_truth::from_tolerance(q.len(), r.len(), 2), &q, &r),
        ground_truth::to_csv(
            &GroundTruth {
                matches: (0..q.len())
                    .map(|i| if i % 3 == 0 { vec![] } else { vec![i, 19 - i] })
                    .collect(),
            },
            &q,
            &r,
        ),
    ];
    texts.push(
        "\u{feff}query,refs\r\n# comment\r\n\r\n0,1;2\r\nq001.png,frame_0003.png\r\n5,\r\n".into(),
    );
    texts
        .into_iter()
        .map(|t| Seed {
            bytes: t.into_bytes(),
            fields: Vec::new(),
        })
        .collect()
}

/// The data root the datasets.toml target opens folder datasets under:
/// the folders, images and ground truth of the `mine` seed entry.
pub fn data_root(dir: &Path) -> vpr::Result<std::path::PathBuf> {
    let root = dir.join("root");
    for (folder, n) in [("mine/ref", 3), ("mine/q1", 2), ("train", 2)] {
        let d = root.join(folder);
        std::fs::create_dir_all(&d).map_err(|e| vpr::Error::io(&d, e))?;
        for i in 0..n {
            vpr::image::save_png(&texture(8, 8, i), d.join(format!("f{i}.png")))?;
        }
    }
    let csv = root.join("mine/q1.csv");
    std::fs::write(&csv, "f0.png,f1.png\n1,0;2\n").map_err(|e| vpr::Error::io(&csv, e))?;
    let bag = root.join("mine/q2.bag");
    std::fs::write(&bag, bags()[0].bytes.as_slice()).map_err(|e| vpr::Error::io(&bag, e))?;
    Ok(root)
}

/// Seeds of the datasets.toml target: the repository's catalogue and two
/// small ones using every key of the schema.
pub fn datasets_toml() -> Vec<Seed> {
    let small = r#"
[[dataset]]
name = "mine"
citation = "me"
kind = "folder"
reference = "ref"
queries = ["q1"]
training = { path = "train" }
ground_truth = { tolerance = 3 }

[[dataset.sequence]]
name = "ref"
path = "mine/ref"

[[dataset.sequence]]
name = "q1"
path = "mine/q1"
angle_deg = 15.5
ground_truth = { csv = "mine/q1.csv" }

[[dataset.sequence]]
name = "q2"
bag = "mine/q2.bag"
topic = "/cam0/image_raw"
every = 2

[[dataset]]
name = "train2"
citation = "x"
kind = "folder"
training = { dataset = "mine" }
"#;
    let synthetic = r#"
[[dataset]]
name = "syn"
citation = "generated"
licence = "CC0"
url = "https://example.org"
kind = "synthetic"

[dataset.synthetic]
frames = 12
reference_angle_deg = 0.0
query_angles_deg = [15.0, 30.0]
distance_px = 8.0
half_size = true
"#;
    [include_str!("../../datasets.toml"), small, synthetic]
        .into_iter()
        .map(|t| Seed {
            bytes: t.as_bytes().to_vec(),
            fields: Vec::new(),
        })
        .collect()
}

/// Seeds of the bag target: bags from the tiny writer below (uncompressed
/// and bz2 chunks, indexed or not, raw and PNG-compressed images) and the
/// reader's fixtures (written by rosbags: bz2, lz4, roslz4, mixed topics),
/// each with the integer fields found by [`bag_fields`].
pub fn bags() -> Vec<Seed> {
    let mut out = Vec::new();
    for (i, (compression, indexed, compressed_image)) in [
        ("none", true, false),
        ("none", false, false),
        ("bz2", true, false),
        ("none", true, true),
    ]
    .into_iter()
    .enumerate()
    {
        let frames: Vec<GrayImage> = (0..3)
            .map(|k| texture(24 + 8 * k, 16 + 4 * i, (i * 7 + k) as u64))
            .collect();
        out.push(mini_bag::bag(
            &frames,
            compression,
            indexed,
            compressed_image,
        ));
    }
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/bags");
    let mut fixtures: Vec<_> = std::fs::read_dir(&dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "bag"))
        .collect();
    fixtures.sort();
    out.extend(fixtures.iter().filter_map(|p| std::fs::read(p).ok()));
    out.into_iter()
        .map(|b| Seed {
            fields: bag_fields(&b),
            bytes: b,
        })
        .collect()
}

/// The integer fields of a bag (layout in `src/bag/mod.rs`): every record's
/// header and data lengths, every header field's length and 1-, 4- or
/// 8-byte value, and inside uncompressed chunks the same for the inner
/// records plus the leading words of each message (image height, width,
/// step, data length).
pub fn bag_fields(b: &[u8]) -> Vec<Field> {
    let mut fields = Vec::new();
    records(b, 13, b.len(), &mut fields, 0);
    fields
}

fn u32_at(b: &[u8], p: usize) -> Option<usize> {
    Some(u32::from_le_bytes(b.get(p..p + 4)?.try_into().ok()?) as usize)
}

fn records(b: &[u8], mut p: usize, end: usize, fields: &mut Vec<Field>, depth: usize) {
    while p + 4 <= end && fields.len() < 4096 {
        let Some(hl) = u32_at(b, p) else { return };
        fields.push(le(p, 4));
        let h0 = p + 4;
        let Some(h1) = h0.checked_add(hl).filter(|&e| e + 4 <= end) else {
            return;
        };
        let mut q = h0;
        let mut uncompressed = false;
        let mut op = 0;
        while q + 4 <= h1 {
            let Some(fl) = u32_at(b, q) else { return };
            fields.push(le(q, 4));
            let f = &b[q + 4..(q + 4 + fl).min(h1)];
            if let Some(eq) = f.iter().position(|&c| c == b'=') {
                let (name, value) = (&f[..eq], &f[eq + 1..]);
                let at = q + 4 + eq + 1;
                if matches!(value.len(), 1 | 4 | 8) {
                    fields.push(le(at, value.len()));
                }
                if name == b"op" && value.len() == 1 {
                    op = value[0];
                }
                if name == b"compression" && value == b"none" {
                    uncompressed = true;
                }
            }
            q += 4 + fl;
        }
        let Some(dl) = u32_at(b, h1) else { return };
        fields.push(le(h1, 4));
        let d0 = h1 + 4;
        let d1 = (d0 + dl).min(end);
        match op {
            5 if uncompressed && depth == 0 => records(b, d0, d1, fields, 1),
            2 => message_fields(b, d0, d1, fields),
            4 | 6 => {
                for k in (d0..d1).step_by(4).take(24) {
                    fields.push(le(k, 4));
                }
            }
            _ => {}
        }
        p = d0 + dl;
    }
}

/// `sensor_msgs/Image`: seq, stamp, frame_id, height, width, encoding,
/// is_bigendian, step, data; `CompressedImage`: header, format, data.
fn message_fields(b: &[u8], d0: usize, d1: usize, fields: &mut Vec<Field>) {
    let mut p = d0 + 12;
    let Some(id) = u32_at(b, p) else { return };
    fields.push(le(p, 4));
    p += 4 + id;
    for _ in 0..4 {
        if p + 4 > d1 {
            return;
        }
        fields.push(le(p, 4));
        p += 4;
    }
}

#[path = "../../tests/common/mini_bag.rs"]
mod mini_bag;
