//! End-to-end tests of the `vpr eval` command: the built binary run on a
//! small synthetic dataset (as an ad-hoc folder pair and as a datasets.toml
//! entry), and on bad inputs, which must exit non-zero with a message naming
//! the file and never panic.

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;
use vpr::dataset::ground_truth::to_csv;
use vpr::dataset::synthetic::{self, SyntheticParams};
use vpr::dataset::ImageSource;

fn vpr(args: &[&str], dir: &Path) -> Output {
    common::vpr_command()
        .args(args)
        .current_dir(dir)
        .env_remove("VPR_DATA_ROOT")
        .output()
        .expect("run vpr")
}

/// `vpr eval` on an ad-hoc folder pair, followed by `extra` arguments.
fn adhoc_eval<'a>(r: &'a Path, q: &'a Path, gt: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![
        "eval",
        "--reference",
        r.to_str().unwrap(),
        "--query",
        q.to_str().unwrap(),
        "--ground-truth",
        gt.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    args
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Asserts a clean failure whose message contains every one of `needles`.
fn assert_fails(out: &Output, needles: &[&str]) {
    let err = stderr(out);
    assert!(!out.status.success(), "expected failure, stderr: {err}");
    assert!(!err.contains("panicked"), "panic: {err}");
    assert!(err.contains("vpr: error:"), "{err}");
    for n in needles {
        assert!(err.contains(n), "stderr lacks `{n}`: {err}");
    }
}

fn names(source: &dyn ImageSource) -> Vec<String> {
    (0..source.len()).map(|i| source.name(i)).collect()
}

/// Writes a 12-frame map, a 12-frame 15° query pass and their ground truth.
fn write_folder_pair(dir: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let params = SyntheticParams {
        frames: 12,
        query_angles_deg: vec![15.0],
        match_radius_px: 250.0,
        half_size: true,
        ..SyntheticParams::default()
    };
    let data = synthetic::dataset("tiny", &params).unwrap();
    let (r, q) = (dir.join("reference"), dir.join("query"));
    std::fs::create_dir_all(&r).unwrap();
    std::fs::create_dir_all(&q).unwrap();
    for i in 0..data.reference.len() {
        let img = data.reference.load(i).unwrap();
        vpr::image::save_png(&img, r.join(data.reference.name(i))).unwrap();
    }
    let seq = &data.queries[0];
    for i in 0..seq.images.len() {
        let img = seq.images.load(i).unwrap();
        vpr::image::save_png(&img, q.join(seq.images.name(i))).unwrap();
    }
    let gt = dir.join("truth.csv");
    let text = to_csv(
        &seq.ground_truth,
        &names(&*seq.images),
        &names(&*data.reference),
    );
    std::fs::write(&gt, text).unwrap();
    (r, q, gt)
}

fn parse_json(out: &Output) -> serde_json::Value {
    assert!(out.status.success(), "vpr failed: {}", stderr(out));
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

fn check_row(row: &serde_json::Value, queries: u64, references: u64) {
    assert_eq!(row["detector"], "orb");
    assert_eq!(row["words"], 16);
    assert_eq!(row["queries"], queries);
    assert_eq!(row["references"], references);
    let auc = row["auc_pr"].as_f64().expect("auc_pr is a number");
    assert!((0.0..=1.0).contains(&auc), "{auc}");
    for n in ["1", "5", "10"] {
        let r = row["recall_at"][n].as_f64().expect("recall is a number");
        assert!((0.0..=1.0).contains(&r), "{r}");
    }
    for k in [
        "extract_median",
        "vlad_median",
        "search_median",
        "query_median",
    ] {
        assert!(row["timing_ms"][k].as_f64().expect("timing is a number") >= 0.0);
    }
}

#[test]
fn adhoc_folder_pair_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let (r, q, gt) = write_folder_pair(dir.path());
    let out_dir = dir.path().join("report");
    let args = adhoc_eval(
        &r,
        &q,
        &gt,
        // The `small` preset gives ORB 16 words, which `check_row` asserts.
        &[
            "--detector",
            "orb",
            "--preset",
            "small",
            "--json",
            "--out",
            out_dir.to_str().unwrap(),
        ],
    );
    let json = parse_json(&vpr(&args, dir.path()));
    assert_eq!(json["dataset"], "adhoc");
    let rows = json["results"].as_array().unwrap();
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0]["query"], "query");
    check_row(&rows[0], 12, 12);
    let csv = std::fs::read_to_string(out_dir.join("queries.csv")).unwrap();
    assert_eq!(csv.lines().count(), 13);
    assert!(std::fs::read_to_string(out_dir.join("pr.svg"))
        .unwrap()
        .contains("<polyline"));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["results"][0]["auc_pr"], rows[0]["auc_pr"]);
}

#[test]
fn catalogue_entry_end_to_end_prints_a_table() {
    let dir = tempfile::tempdir().unwrap();
    let toml = r#"
[[dataset]]
name = "tiny"
citation = "test"
kind = "synthetic"

[dataset.synthetic]
frames = 8
query_angles_deg = [15.0, 45.0]
match_radius_px = 300.0
"#;
    std::fs::write(dir.path().join("cat.toml"), toml).unwrap();
    let args = [
        "eval",
        "--dataset",
        "tiny",
        "--datasets",
        "cat.toml",
        "--detector",
        "orb",
        "--words",
        "16",
        "--half-size",
        "--out",
        "rep",
    ];
    let out = vpr(&args, dir.path());
    assert!(out.status.success(), "{}", stderr(&out));
    let table = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = table.lines().collect();
    assert_eq!(lines.len(), 3, "{table}");
    assert!(
        lines[0].contains("AUC-PR") && lines[0].contains("R@5"),
        "{table}"
    );
    assert!(
        lines[1].starts_with("orb") && lines[1].contains("15deg"),
        "{table}"
    );
    assert!(lines[2].contains("45deg"), "{table}");
    assert!(dir.path().join("rep/summary.json").is_file());
}

#[test]
fn corrupt_image_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let (r, q, gt) = write_folder_pair(dir.path());
    let bad = q.join("query_bad.png");
    std::fs::write(&bad, b"\x89PNG\r\n\x1a\nthis is not a png").unwrap();
    let args = adhoc_eval(
        &r,
        &q,
        &gt,
        &["--detector", "orb", "--words", "16", "--out", "rep"],
    );
    assert_fails(&vpr(&args, dir.path()), &["query_bad.png"]);
}

#[test]
fn empty_folder_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let (r, _, gt) = write_folder_pair(dir.path());
    let empty = dir.path().join("nothing_here");
    std::fs::create_dir(&empty).unwrap();
    let args = adhoc_eval(&r, &empty, &gt, &[]);
    assert_fails(&vpr(&args, dir.path()), &["nothing_here", "no image"]);
}

#[test]
fn malformed_ground_truth_is_named_with_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let (r, q, gt) = write_folder_pair(dir.path());
    let mut text = std::fs::read_to_string(&gt).unwrap();
    text.push_str("15deg_003.png,no_such_frame.png\n");
    std::fs::write(&gt, text).unwrap();
    let args = adhoc_eval(&r, &q, &gt, &[]);
    assert_fails(
        &vpr(&args, dir.path()),
        &["truth.csv", "line 14", "no_such_frame.png"],
    );
}

#[test]
fn malformed_toml_is_named_with_its_line() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("bad.toml"),
        "[[dataset]]\nname = \"x\"\ncitation = 3\n",
    )
    .unwrap();
    let out = vpr(
        &["eval", "--dataset", "x", "--datasets", "bad.toml"],
        dir.path(),
    );
    assert_fails(&out, &["bad.toml", "line 3"]);
    let out = vpr(&["eval", "--datasets", "missing.toml"], dir.path());
    assert_fails(&out, &["missing.toml"]);
}

#[test]
fn missing_data_root_files_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let toml = r#"
[[dataset]]
name = "real"
citation = "test"
kind = "folder"
reference = "map"
ground_truth = { csv = "truth.csv" }

[[dataset.sequence]]
name = "map"
path = "flights/map"

[[dataset.sequence]]
name = "again"
path = "flights/again"
"#;
    std::fs::write(dir.path().join("cat.toml"), toml).unwrap();
    let out = vpr(
        &["eval", "--dataset", "real", "--datasets", "cat.toml"],
        dir.path(),
    );
    // Without a root, a catalogue given with --datasets resolves its
    // paths beside itself (issue 26): here `dir/flights/map`, missing.
    assert_fails(&out, &["dataset `real`", "sequence `map`", "flights/map"]);
    let root = dir.path().join("root");
    std::fs::create_dir(&root).unwrap();
    let args = [
        "eval",
        "--dataset",
        "real",
        "--datasets",
        "cat.toml",
        "--data-root",
        "root",
    ];
    assert_fails(
        &vpr(&args, dir.path()),
        &["dataset `real`", "sequence `map`", "flights/map"],
    );
    // The environment variable is the fallback root.
    let from_env = common::vpr_command()
        .args(["eval", "--dataset", "real", "--datasets", "cat.toml"])
        .current_dir(dir.path())
        .env("VPR_DATA_ROOT", &root)
        .output()
        .expect("run vpr");
    assert_fails(&from_env, &["sequence `map`", "flights/map"]);
    // With the map present, the next missing folder is named.
    std::fs::create_dir_all(root.join("flights/map")).unwrap();
    let img = vpr::image::GrayImage::filled(16, 16, 9);
    vpr::image::save_png(&img, root.join("flights/map/a.png")).unwrap();
    assert_fails(
        &vpr(&args, dir.path()),
        &["sequence `again`", "flights/again"],
    );
    let out = vpr(
        &["eval", "--dataset", "nope", "--datasets", "cat.toml"],
        dir.path(),
    );
    assert_fails(&out, &["cat.toml", "nope", "real"]);
}

#[test]
fn unknown_detector_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = vpr(
        &["eval", "--detector", "harris", "--out", "rep"],
        dir.path(),
    );
    assert_fails(&out, &["harris"]);
}

#[test]
fn unknown_preset_and_zero_words_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let (r, q, gt) = write_folder_pair(dir.path());
    let out = vpr(&adhoc_eval(&r, &q, &gt, &["--preset", "huge"]), dir.path());
    assert_fails(&out, &["huge", "study", "small"]);
    let out = vpr(&adhoc_eval(&r, &q, &gt, &["--words", "0"]), dir.path());
    assert_fails(&out, &["--words must be at least 1"]);
}
