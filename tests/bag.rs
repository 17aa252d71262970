//! The ROS bag reader against bags written by an independent writer.
//!
//! `fixtures/bags/` is written by `scripts/make_bag_fixtures.py` with the
//! pure-Python `rosbags` package; the expected gray frames beside the bags
//! are OpenCV's conversions of the messages' pixels (see the script). Every
//! frame of every bag must come out identical, pixel for pixel, with the
//! expected header stamp, through the library and through `vpr bag extract`.
//! Bad input (truncation, wrong magic, format 1.2, unknown topic, unsupported
//! encoding, corrupt chunks, absurd lengths) is made here by editing fixture
//! bytes.

mod common;

use common::vpr_command;
use std::path::{Path, PathBuf};
use vpr::bag::{Bag, BagSource, FrameOptions};
use vpr::dataset::ImageSource;
use vpr::image::{load_gray, GrayImage};

const FIXTURES: &str = "fixtures/bags";
/// The first chunk record: after the 13-byte magic and the bag header
/// record, which writers pad to 4096 bytes.
const FIRST_CHUNK: usize = 13 + 4096;

#[derive(serde::Deserialize)]
struct Topic {
    topic: String,
    #[serde(rename = "type")]
    msg_type: String,
    encoding: Option<String>,
    frames: usize,
    stamps_ns: Vec<u64>,
    expected: Vec<String>,
}

#[derive(serde::Deserialize)]
struct Fixture {
    bag: String,
    compression: String,
    lz4_style: Option<String>,
    indexed: bool,
    topics: Vec<Topic>,
}

fn manifest() -> Vec<Fixture> {
    let text = std::fs::read_to_string(Path::new(FIXTURES).join("manifest.json"))
        .expect("fixtures/bags/manifest.json (run scripts/make_bag_fixtures.py)");
    serde_json::from_str(&text).unwrap()
}

fn fixture(name: &str) -> PathBuf {
    Path::new(FIXTURES).join(name)
}

fn image_topics(f: &Fixture) -> impl Iterator<Item = &Topic> {
    f.topics.iter().filter(|t| t.msg_type.ends_with("Image"))
}

fn frames(path: &Path, topic: &str, options: &FrameOptions) -> (Vec<vpr::bag::Frame>, Vec<String>) {
    let bag = Bag::open(path).unwrap();
    let mut stream = bag.frames(topic, options).unwrap();
    let frames: Vec<_> = stream.by_ref().collect::<vpr::Result<_>>().unwrap();
    let mut warnings = bag.warnings().to_vec();
    warnings.extend_from_slice(stream.warnings());
    (frames, warnings)
}

fn run(args: &[&str]) -> (bool, String, String) {
    let out = vpr_command().args(args).output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Every frame of every fixture bag equals OpenCV's gray frame (or, for
/// JPEG, vpr's decoding of the same JPEG file), pixel for pixel, with the
/// header stamp; prints the fixtures table of README.
#[test]
fn every_fixture_frame_is_identical_to_its_expected_image() {
    println!("| bag | compression | encoding | frames | identical |");
    println!("|---|---|---|---|---|");
    for f in manifest() {
        let path = fixture(&f.bag);
        assert_eq!(Bag::open(&path).unwrap().indexed(), f.indexed, "{}", f.bag);
        for t in image_topics(&f) {
            let (got, _) = frames(&path, &t.topic, &FrameOptions::default());
            assert_eq!(got.len(), t.frames, "{} {}", f.bag, t.topic);
            assert_eq!(t.expected.len(), t.frames);
            for (i, frame) in got.iter().enumerate() {
                let expected = load_gray(Path::new(FIXTURES).join(&t.expected[i])).unwrap();
                assert_eq!(frame.index, i);
                assert_eq!(
                    frame.stamp_ns, t.stamps_ns[i],
                    "{} {} frame {i}",
                    f.bag, t.topic
                );
                assert_eq!(frame.image, expected, "{} {} frame {i}", f.bag, t.topic);
            }
            let compression = match &f.lz4_style {
                Some(style) => format!("{} ({style})", f.compression),
                None => f.compression.clone(),
            };
            let encoding = t
                .encoding
                .clone()
                .unwrap_or_else(|| "CompressedImage png/jpeg".into());
            println!(
                "| {} {} | {compression} | {encoding} | {} | yes |",
                f.bag, t.topic, t.frames
            );
        }
    }
}

/// `vpr bag extract` writes the same frames as PNGs, and frames.csv.
#[test]
fn extract_writes_every_frame_and_frames_csv() {
    let dir = tempfile::tempdir().unwrap();
    for f in manifest() {
        for t in image_topics(&f) {
            let out = dir
                .path()
                .join(format!("{}{}", f.bag, t.topic.replace('/', "_")));
            let path = fixture(&f.bag);
            let (ok, stdout, stderr) = run(&[
                "bag",
                "extract",
                path.to_str().unwrap(),
                "--topic",
                &t.topic,
                "--out",
                out.to_str().unwrap(),
            ]);
            assert!(ok, "{stderr}");
            assert!(stdout.contains(&format!("{} frames", t.frames)), "{stdout}");
            assert_eq!(stderr.contains("warning"), !f.indexed, "{stderr}");
            let mut csv = String::from("index,stamp_ns,file\n");
            for i in 0..t.frames {
                let name = format!("frame_{i:06}.png");
                let expected = load_gray(Path::new(FIXTURES).join(&t.expected[i])).unwrap();
                assert_eq!(
                    load_gray(out.join(&name)).unwrap(),
                    expected,
                    "{}",
                    out.display()
                );
                csv.push_str(&format!("{i},{},{name}\n", t.stamps_ns[i]));
            }
            assert_eq!(
                std::fs::read_to_string(out.join("frames.csv")).unwrap(),
                csv
            );
            let files = std::fs::read_dir(&out).unwrap().count();
            assert_eq!(files, t.frames + 1, "no temporary file is left");
        }
    }
}

#[test]
fn info_counts_topics_from_the_index_and_by_scan() {
    for f in manifest() {
        let bag = Bag::open(fixture(&f.bag)).unwrap();
        let info = bag.info().unwrap();
        assert_eq!(info.indexed, f.indexed);
        assert_eq!(info.topics.len(), f.topics.len(), "{}", f.bag);
        for t in &f.topics {
            let got = info.topics.iter().find(|i| i.topic == t.topic).unwrap();
            assert_eq!(got.messages as usize, t.frames, "{} {}", f.bag, t.topic);
            assert_eq!(got.msg_type, t.msg_type);
        }
        assert_eq!(info.compression.len(), 1);
        assert_eq!(info.compression[0].0.name(), f.compression);
        let (first, last) = info.time_range_ns.unwrap();
        assert!(first < last);
    }
    let (ok, stdout, _) = run(&["bag", "info", "fixtures/bags/mixed_topics.bag"]);
    assert!(ok);
    for line in [
        "index:       yes",
        "compression: none [3/3]",
        "messages:    26",
        "/imu0            20 msgs : sensor_msgs/Imu",
    ] {
        assert!(stdout.contains(line), "{line:?} missing from\n{stdout}");
    }
}

/// The scan of a bag without index gives what the index gives.
#[test]
fn scan_and_index_deliver_the_same_frames() {
    let bytes = std::fs::read(fixture("mixed_topics.bag")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let unindexed = dir.path().join("unindexed.bag");
    let mut b = bytes.clone();
    // index_pos := 0, as a recorder leaves it until the bag is closed.
    let at = find(&b, b"index_pos=").unwrap() + 10;
    b[at..at + 8].fill(0);
    std::fs::write(&unindexed, &b).unwrap();
    for topic in ["/cam0/image_raw", "/cam1/image_raw"] {
        let (a, wa) = frames(
            &fixture("mixed_topics.bag"),
            topic,
            &FrameOptions::default(),
        );
        let (s, ws) = frames(&unindexed, topic, &FrameOptions::default());
        assert!(wa.is_empty());
        assert_eq!(ws.len(), 1, "{ws:?}");
        assert_eq!(a.len(), s.len());
        for (x, y) in a.iter().zip(&s) {
            assert_eq!(
                (x.time_ns, x.stamp_ns, &x.image),
                (y.time_ns, y.stamp_ns, &y.image)
            );
        }
        assert!(
            a.windows(2).all(|w| w[0].time_ns < w[1].time_ns),
            "time order"
        );
    }
    assert_eq!(
        Bag::open(&unindexed).unwrap().info().unwrap().topics,
        Bag::open(fixture("mixed_topics.bag"))
            .unwrap()
            .info()
            .unwrap()
            .topics
    );
}

#[test]
fn every_start_and_end_select_frames() {
    let path = fixture("none_mono8.bag");
    let (all, _) = frames(&path, "/cam0/image_raw", &FrameOptions::default());
    let every2 = FrameOptions {
        every: 2,
        ..FrameOptions::default()
    };
    let (half, _) = frames(&path, "/cam0/image_raw", &every2);
    assert_eq!(half.len(), 2);
    assert_eq!(half[1].image, all[2].image);
    assert_eq!(half[1].index, 1);
    // Frames are 50 ms apart from the bag's start: [0.04, 0.11] s holds 1 and 2.
    let window = FrameOptions {
        start_sec: Some(0.04),
        end_sec: Some(0.11),
        ..FrameOptions::default()
    };
    let (mid, _) = frames(&path, "/cam0/image_raw", &window);
    assert_eq!(
        mid.iter().map(|f| f.time_ns).collect::<Vec<_>>(),
        [all[1].time_ns, all[2].time_ns]
    );
    let bag = Bag::open(&path).unwrap();
    let zero = FrameOptions {
        every: 0,
        ..FrameOptions::default()
    };
    assert!(bag.frames("/cam0/image_raw", &zero).is_err());
}

#[test]
fn bag_source_loads_frames_by_index() {
    for bag in ["bz2_bgr8.bag", "noindex_mono8.bag"] {
        let (all, _) = frames(&fixture(bag), "/cam0/image_raw", &FrameOptions::default());
        let source =
            BagSource::open(fixture(bag), "/cam0/image_raw", &FrameOptions::default()).unwrap();
        assert_eq!(source.len(), all.len());
        for i in (0..all.len()).rev() {
            assert_eq!(source.load(i).unwrap(), all[i].image);
            assert_eq!(source.name(i), format!("frame_{i:06}"));
        }
    }
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

fn write_temp(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn open_err(path: &Path) -> String {
    Bag::open(path).unwrap_err().to_string()
}

fn stream_err(path: &Path, topic: &str) -> String {
    let bag = Bag::open(path).unwrap();
    match bag.frames(topic, &FrameOptions::default()) {
        Err(e) => e.to_string(),
        Ok(mut s) => s
            .find_map(|f| f.err())
            .map(|e| e.to_string())
            .expect("the stream must end with an error"),
    }
}

/// A bag cut inside its third chunk: the frames of the first two chunks
/// come out, then a warning names the byte offset; the CLI succeeds.
#[test]
fn truncated_bag_delivers_the_intact_chunks_and_warns() {
    let bytes = std::fs::read(fixture("mixed_topics.bag")).unwrap();
    let (all, _) = frames(
        &fixture("mixed_topics.bag"),
        "/cam0/image_raw",
        &FrameOptions::default(),
    );
    let chunks: Vec<usize> = (0..bytes.len())
        .filter(|&i| bytes[i..].starts_with(b"compression=none"))
        .collect();
    assert_eq!(chunks.len(), 3);
    let dir = tempfile::tempdir().unwrap();
    let cut = write_temp(dir.path(), "cut.bag", &bytes[..chunks[2] + 1000]);
    let (got, warnings) = frames(&cut, "/cam0/image_raw", &FrameOptions::default());
    assert!(!got.is_empty() && got.len() < all.len());
    for (g, a) in got.iter().zip(&all) {
        assert_eq!(g.image, a.image);
    }
    // A chunk record opens with its header length and the field `op=\x05`
    // (4 + 4 bytes), then the field length of `compression`.
    assert_eq!(chunks[0] - 16, FIRST_CHUNK);
    let third = chunks[2] - 16;
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("truncated") && w.contains(&format!("byte {third}"))),
        "{warnings:?}"
    );
    let out = dir.path().join("out");
    let (ok, stdout, stderr) = run(&[
        "bag",
        "extract",
        cut.to_str().unwrap(),
        "--topic",
        "/cam0/image_raw",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    assert!(
        stdout.contains(&format!("{} frames", got.len())),
        "{stdout}"
    );
    assert!(
        stderr.contains(&format!("warning: {}", cut.display()))
            && stderr.contains(&format!("byte {third}")),
        "{stderr}"
    );
    let (ok, _, stderr) = run(&["bag", "info", cut.to_str().unwrap()]);
    assert!(ok && stderr.contains("truncated"), "{stderr}");
}

#[test]
fn wrong_magic_and_format_1_2_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let e = open_err(&write_temp(
        dir.path(),
        "a.bag",
        b"\x89PNG\r\n\x1a\n not a bag",
    ));
    assert!(e.contains("a.bag") && e.contains("not a ROS bag"), "{e}");
    let e = open_err(&write_temp(dir.path(), "b.bag", b"#ROSRECORD V1.2\nrest"));
    assert!(e.contains("format 1.2 is not supported"), "{e}");
    let e = open_err(&write_temp(dir.path(), "c.bag", b""));
    assert!(e.contains("not a ROS bag"), "{e}");
    assert!(Bag::open(dir.path().join("missing.bag")).is_err());
}

#[test]
fn unknown_and_non_image_topics_are_errors_naming_the_image_topics() {
    let e = stream_err(&fixture("mixed_topics.bag"), "/cam2/image_raw");
    assert!(
        e.contains("no topic /cam2/image_raw; image topics: /cam0/image_raw, /cam1/image_raw"),
        "{e}"
    );
    let e = stream_err(&fixture("noindex_mono8.bag"), "/nope");
    assert!(e.contains("image topics: /cam0/image_raw"), "{e}");
    let e = stream_err(&fixture("mixed_topics.bag"), "/imu0");
    assert!(e.contains("sensor_msgs/Imu, not sensor_msgs/Image"), "{e}");
    let (ok, _, stderr) = run(&[
        "bag",
        "extract",
        "fixtures/bags/mixed_topics.bag",
        "--topic",
        "/x",
        "--dry-run",
    ]);
    assert!(
        !ok && stderr.contains("image topics: /cam0/image_raw, /cam1/image_raw"),
        "{stderr}"
    );
}

#[test]
fn unsupported_encoding_is_named() {
    let mut b = std::fs::read(fixture("none_mono8.bag")).unwrap();
    // "mono8" -> "16UC1" (same length) in every message.
    while let Some(i) = find(&b, b"\x05\x00\x00\x00mono8") {
        b[i + 4..i + 9].copy_from_slice(b"16UC1");
    }
    let dir = tempfile::tempdir().unwrap();
    let e = stream_err(&write_temp(dir.path(), "enc.bag", &b), "/cam0/image_raw");
    assert!(e.contains("encoding '16UC1' is not supported"), "{e}");
}

#[test]
fn corrupt_compressed_chunks_name_their_offset() {
    let dir = tempfile::tempdir().unwrap();
    for bag in ["bz2_bgr8.bag", "roslz4_mono16.bag", "lz4_rgb8.bag"] {
        let mut b = std::fs::read(fixture(bag)).unwrap();
        let data = find(&b, b"size=").unwrap() + 13;
        for k in (200..2000).step_by(97) {
            b[data + k] ^= 0x5a;
        }
        let e = stream_err(&write_temp(dir.path(), bag, &b), "/cam0/image_raw");
        assert!(
            e.contains(&format!("chunk at byte {FIRST_CHUNK}")),
            "{bag}: {e}"
        );
    }
}

#[test]
fn absurd_lengths_are_errors_without_huge_allocation() {
    let bytes = std::fs::read(fixture("none_mono8.bag")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    // The first chunk's header length.
    let mut b = bytes.clone();
    b[FIRST_CHUNK..FIRST_CHUNK + 4].copy_from_slice(&0xffff_fff0u32.to_le_bytes());
    let e = stream_err(&write_temp(dir.path(), "h.bag", &b), "/cam0/image_raw");
    assert!(e.contains("absurd"), "{e}");
    // The chunk's uncompressed size.
    let mut b = bytes.clone();
    let at = find(&b, b"size=").unwrap() + 5;
    b[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    let e = stream_err(&write_temp(dir.path(), "s.bag", &b), "/cam0/image_raw");
    assert!(e.contains("absurd"), "{e}");
    // An image's data length, inside the chunk.
    let mut b = bytes;
    let data_len = find(&b[FIRST_CHUNK..], &(100u32 * 71).to_le_bytes()).unwrap() + FIRST_CHUNK;
    b[data_len..data_len + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    let e = stream_err(&write_temp(dir.path(), "d.bag", &b), "/cam0/image_raw");
    assert!(e.contains("ends inside") || e.contains("overruns"), "{e}");
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]
    /// Random byte edits anywhere in a bag give frames or errors, never a panic.
    #[test]
    fn corrupted_bags_never_panic(
        bag in proptest::sample::select(vec!["none_mono8.bag", "bz2_bgr8.bag", "roslz4_mono16.bag", "noindex_mono8.bag"]),
        edits in proptest::collection::vec((0usize..1 << 20, proptest::prelude::any::<u8>()), 1..8),
        cut in proptest::option::of(0usize..1 << 20),
    ) {
        let mut b = std::fs::read(fixture(bag)).unwrap();
        for (at, v) in edits {
            let n = b.len();
            b[at % n] = v;
        }
        if let Some(c) = cut {
            let n = b.len();
            b.truncate(c % n);
        }
        let dir = tempfile::tempdir().unwrap();
        let p = write_temp(dir.path(), "x.bag", &b);
        if let Ok(bag) = Bag::open(&p) {
            let _ = bag.info();
            if let Ok(s) = bag.frames("/cam0/image_raw", &FrameOptions::default()) {
                let images: Vec<GrayImage> = s.filter_map(|f| f.ok()).map(|f| f.image).collect();
                proptest::prop_assert!(images.len() <= 4);
            }
        }
    }
}

#[path = "common/mini_bag.rs"]
mod mini_bag;

/// Crops of a fixture photograph: a lateral flight, `step` px per frame.
fn flight(name: &str, frames: usize, step: usize, shift: usize, darken: bool) -> Vec<GrayImage> {
    let src = load_gray(format!("fixtures/images/{name}.png")).unwrap();
    let (w, h) = (320, 240);
    (0..frames)
        .map(|i| {
            let x0 = i * step + shift;
            let data = (0..h)
                .flat_map(|y| (0..w).map(move |x| (x, y)))
                .map(|(x, y)| {
                    let v = src.get(x0 + x, 100 + y);
                    if darken {
                        (v as u16 * 7 / 8) as u8
                    } else {
                        v
                    }
                })
                .collect();
            GrayImage::from_vec(w, h, data).unwrap()
        })
        .collect()
}

#[test]
fn mini_writer_bags_read_back() {
    let frames = flight("graf1", 3, 60, 0, false);
    let dir = tempfile::tempdir().unwrap();
    let p = write_temp(
        dir.path(),
        "w.bag",
        &mini_bag::bag(&frames, "none", true, false),
    );
    let (got, warnings) = self::frames(&p, "/cam0/image_raw", &FrameOptions::default());
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(
        got.iter().map(|f| f.image.clone()).collect::<Vec<_>>(),
        frames
    );
}

/// `vpr eval` on a dataset whose sequences are bags: the reference flight
/// and a darker, half-step-shifted query flight over graf1, each a bag
/// (`every = 1` and the default), ground truth by frame tolerance.
#[test]
fn eval_runs_from_a_bag_based_dataset() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    std::fs::create_dir_all(data.join("bags")).unwrap();
    let reference = flight("graf1", 8, 60, 0, false);
    let query = flight("graf1", 8, 60, 30, true);
    std::fs::write(
        data.join("bags/ref.bag"),
        mini_bag::bag(&reference, "none", true, false),
    )
    .unwrap();
    std::fs::write(
        data.join("bags/query.bag"),
        mini_bag::bag(&query, "none", true, false),
    )
    .unwrap();
    let toml = r#"
[[dataset]]
name = "bagged"
citation = "test"
kind = "folder"
reference = "ref"
ground_truth = { tolerance = 1 }

[[dataset.sequence]]
name = "ref"
bag = "bags/ref.bag"
topic = "/cam0/image_raw"
every = 1

[[dataset.sequence]]
name = "query"
bag = "bags/query.bag"
topic = "/cam0/image_raw"
"#;
    let cat = dir.path().join("cat.toml");
    std::fs::write(&cat, toml).unwrap();
    let out = dir.path().join("rep");
    let (ok, stdout, stderr) = run(&[
        "eval",
        "--dataset",
        "bagged",
        "--datasets",
        cat.to_str().unwrap(),
        "--data-root",
        data.to_str().unwrap(),
        "--detector",
        "orb",
        "--words",
        "16",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let doc: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let row = &doc["results"][0];
    assert_eq!(row["queries"], 8, "{stdout}");
    assert_eq!(row["references"], 8, "{stdout}");
    let csv = std::fs::read_to_string(out.join("queries.csv")).unwrap();
    assert!(csv.contains("frame_000007"), "{csv}");

    // A missing bag, an unknown topic, a truncated bag and a sequence with
    // both `path` and `bag` name the problem.
    let q = std::fs::read(data.join("bags/query.bag")).unwrap();
    std::fs::write(data.join("bags/cut.bag"), &q[..q.len() / 2]).unwrap();
    for (edit, needle, expected) in [
        ("bags/ref.bag", "bags/none.bag", "none.bag"),
        (
            "topic = \"/cam0/image_raw\"\nevery",
            "topic = \"/cam9\"\nevery",
            "image topics: /cam0/image_raw",
        ),
        ("bags/query.bag", "bags/cut.bag", "truncated"),
        (
            "every = 1",
            "path = \"x\"",
            "a sequence needs `path = \"DIR\"`",
        ),
    ] {
        let bad = dir.path().join("bad.toml");
        std::fs::write(&bad, toml.replacen(edit, needle, 1)).unwrap();
        let (ok, _, stderr) = run(&[
            "eval",
            "--dataset",
            "bagged",
            "--datasets",
            bad.to_str().unwrap(),
            "--data-root",
            data.to_str().unwrap(),
            "--detector",
            "orb",
            "--words",
            "16",
        ]);
        assert!(!ok);
        assert!(stderr.contains(expected), "{needle}: {stderr}");
    }
}
