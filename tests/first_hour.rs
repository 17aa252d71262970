//! A new user's first hour (issue 26), run on the built binary and the
//! folder dataset `fixtures/folder/` (`scripts/make_folder_fixture.sh`):
//! every command that writes to stdout stops quietly when the reader of a
//! pipe has gone; `vpr query` goes on past a bad image; `--skip-bad` skips
//! unreadable images in `vpr map`, `vpr vocab` and `vpr eval`.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};
fn fixture(rel: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/folder")
        .join(rel)
        .to_str()
        .unwrap()
        .to_string()
}

fn vpr(args: &[&str]) -> Output {
    common::vpr_command()
        .args(args)
        .env_remove("VPR_DATA_ROOT")
        .output()
        .expect("run vpr")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Asserts that `text` contains `needle`, showing `text` if not.
fn assert_contains(text: &str, needle: &str) {
    assert!(text.contains(needle), "no `{needle}` in: {text}");
}

/// `vpr args`, followed by `--skip-bad` when `skip`.
fn vpr_skipping(args: &[&str], skip: bool) -> Output {
    let mut args = args.to_vec();
    if skip {
        args.push("--skip-bad");
    }
    vpr(&args)
}

/// A map of the fixture's references, its vocabulary trained on them.
fn build_map(dir: &Path) -> PathBuf {
    let map = dir.join("m.vprmap");
    let out = vpr(&[
        "map",
        "-d",
        "orb",
        "--images",
        &fixture("ref"),
        "--training",
        &fixture("ref"),
        "--words",
        "16",
        "--out",
        map.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    map
}

/// Runs `args` with stdout a pipe whose reader is closed before the
/// command starts, and asserts a quiet end by SIGPIPE (the shell's 141).
#[cfg(unix)]
fn assert_quiet_on_closed_pipe(args: &[&str]) {
    use std::os::unix::process::ExitStatusExt;
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let child = common::vpr_command()
        .args(args)
        .env("RUST_BACKTRACE", "1")
        .env_remove("VPR_DATA_ROOT")
        .stdin(Stdio::null())
        .stdout(writer)
        .stderr(Stdio::piped())
        .spawn()
        .expect("run vpr");
    let out = child.wait_with_output().unwrap();
    let err = stderr(&out);
    assert_eq!(
        out.status.signal(),
        Some(13),
        "{args:?}: {:?} {err}",
        out.status
    );
    for bad in ["panicked", "Broken pipe", "backtrace", "error"] {
        assert!(!err.contains(bad), "{args:?}: stderr has `{bad}`: {err}");
    }
}

#[cfg(unix)]
#[test]
fn every_command_writing_to_stdout_stops_quietly_on_a_closed_pipe() {
    let dir = tempfile::tempdir().unwrap();
    let map = build_map(dir.path());
    let map = map.to_str().unwrap();
    let vocab = dir.path().join("v.vpvoc");
    let report = dir.path().join("report");
    let query = fixture("15deg/000.png");
    let bag = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/bags/none_mono8.bag");
    let (refs, queries, truth) = (fixture("ref"), fixture("15deg"), fixture("15deg.csv"));
    let commands: Vec<Vec<&str>> = vec![
        vec!["--help"],
        vec!["query", map, &query],
        vec!["query", "--json", map, &query],
        vec!["features", &query, "-d", "orb"],
        vec!["features", &query, "-d", "orb", "--json", "-"],
        vec!["bench", "-d", "orb", "--repeat", "1", &query],
        vec![
            "vocab",
            "-d",
            "orb",
            "--words",
            "16",
            "--images",
            &refs,
            "--out",
            vocab.to_str().unwrap(),
        ],
        vec!["bag", "info", bag.to_str().unwrap()],
        // Its progress lines on stderr come before the table.
        vec![
            "eval",
            "-d",
            "orb",
            "--words",
            "16",
            "--reference",
            &refs,
            "--query",
            &queries,
            "--ground-truth",
            &truth,
            "--out",
            report.to_str().unwrap(),
        ],
    ];
    for args in &commands {
        assert_quiet_on_closed_pipe(args);
    }
}

/// A folder holding the fixture's references with `bad` damaged in place.
fn references_with_a_damaged(dir: &Path, bad: &str) -> PathBuf {
    let refs = dir.join("ref");
    std::fs::create_dir_all(&refs).unwrap();
    for entry in std::fs::read_dir(fixture("ref")).unwrap() {
        let path = entry.unwrap().path();
        std::fs::copy(&path, refs.join(path.file_name().unwrap())).unwrap();
    }
    std::fs::write(refs.join(bad), b"\x89PNG\r\n\x1a\n truncated").unwrap();
    refs
}

#[test]
fn query_reports_a_bad_image_and_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let map = build_map(dir.path());
    let map = map.to_str().unwrap();
    let bad = dir.path().join("bad.png");
    std::fs::write(&bad, b"not an image").unwrap();
    let (good, good2) = (fixture("15deg/000.png"), fixture("15deg/001.png"));
    let bad = bad.to_str().unwrap();
    let out = vpr(&["query", map, &good, bad, &good2, "--top", "1"]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let text = stdout(&out);
    assert!(text.contains(&format!("{bad}: error:")), "{text}");
    assert!(text.contains(&good) && text.contains(&good2), "{text}");
    let err = stderr(&out);
    assert!(
        err.contains(bad) && err.contains("1 of 3 query images failed"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");

    let out = vpr(&["query", "--json", map, bad, &good]);
    assert_eq!(out.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v[0]["query"], bad);
    assert!(v[0]["error"].as_str().unwrap().contains(bad), "{v}");
    assert_eq!(v[1]["ranked"].as_array().unwrap().len(), 5);

    let folder = fixture("15deg");
    let out = vpr(&["query", map, &folder]);
    assert!(
        stderr(&out).contains("is a folder; pass its images"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn skip_bad_skips_and_records_unreadable_images_and_without_it_the_first_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let refs = references_with_a_damaged(dir.path(), "003.png");
    let refs = refs.to_str().unwrap();
    let map = dir.path().join("m.vprmap");
    let map_args = |skip: bool| {
        vpr_skipping(
            &[
                "map",
                "-d",
                "orb",
                "--images",
                refs,
                "--training",
                refs,
                "--words",
                "16",
                "--out",
                map.to_str().unwrap(),
            ],
            skip,
        )
    };
    let out = map_args(false);
    assert!(!out.status.success());
    assert_contains(&stderr(&out), "003.png");
    let out = map_args(true);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_contains(&stdout(&out), "11 reference images");
    assert_contains(&stdout(&out), "skipped 1 unreadable: 003.png");
    assert_contains(&stderr(&out), "vpr: skipped 003.png");
    let loaded = vpr::map::Map::load(&map).unwrap();
    assert_eq!(loaded.params().skipped, ["003.png"]);
    assert!(!loaded.names().iter().any(|n| n == "003.png"));

    let vocab = dir.path().join("v.vpvoc");
    let vocab_args = |skip: bool| {
        vpr_skipping(
            &[
                "vocab",
                "-d",
                "orb",
                "--images",
                refs,
                "--words",
                "16",
                "--out",
                vocab.to_str().unwrap(),
            ],
            skip,
        )
    };
    assert!(stderr(&vocab_args(false)).contains("003.png"));
    let out = vocab_args(true);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        stdout(&out).contains("from 11 images; skipped 1 unreadable: 003.png"),
        "{}",
        stdout(&out)
    );
    let (params, _) = vpr::map::load_vocabulary(&vocab).unwrap();
    assert_eq!(params.skipped, ["003.png"]);

    let (q, gt) = (fixture("15deg"), fixture("15deg.csv"));
    let report = dir.path().join("report");
    let eval_args = |skip: bool| {
        vpr_skipping(
            &[
                "eval",
                "-d",
                "orb",
                "--words",
                "16",
                "--reference",
                refs,
                "--query",
                &q,
                "--ground-truth",
                &gt,
                "--out",
                report.to_str().unwrap(),
                "--json",
            ],
            skip,
        )
    };
    let out = eval_args(false);
    assert!(
        !out.status.success() && stderr(&out).contains("003.png"),
        "{}",
        stderr(&out)
    );
    let out = eval_args(true);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_contains(&stderr(&out), "vpr: skipped reference/003.png");
    // The dictionary is trained on the references here, so the damaged
    // image is skipped from both sets, and the summary says so.
    let summary: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(
        summary["skipped"],
        serde_json::json!(["training/003.png", "reference/003.png"])
    );
    let written = std::fs::read_to_string(report.join("summary.json")).unwrap();
    let written: serde_json::Value = serde_json::from_str(&written).unwrap();
    assert_eq!(written["skipped"], summary["skipped"]);
}

#[test]
fn a_users_own_catalogue_resolves_its_paths_beside_itself() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report");
    // From another working directory, without --data-root.
    let out = common::vpr_command()
        .args([
            "eval",
            "-d",
            "orb",
            "--words",
            "16",
            "--json",
            "--dataset",
            "exported",
            "--datasets",
            &fixture("datasets.toml"),
            "--out",
            report.to_str().unwrap(),
        ])
        .current_dir(dir.path())
        .env_remove("VPR_DATA_ROOT")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["dataset"], "exported", "{v}");
}

#[test]
fn study_runs_on_the_users_folders() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("study");
    let out = vpr(&[
        "study",
        "--quick",
        "-d",
        "orb,surf",
        "--seeds",
        "0",
        "--reference",
        &fixture("ref"),
        "--query",
        &fixture("15deg"),
        "--ground-truth",
        &fixture("15deg.csv"),
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    assert!(text.contains("vpr study: adhoc in"), "{text}");
    // The accuracy claim names the expected detector once when it is the
    // best ("surf 1.000 ± 0.000, surf 1.000 ± 0.000" before).
    let accuracy = text
        .lines()
        .find(|l| l.contains("SURF is the most accurate"))
        .unwrap();
    let overall = accuracy.split("; per sequence").next().unwrap();
    assert!(overall.contains("best mean AUC-PR"), "{accuracy}");
    assert_eq!(overall.matches("surf").count(), 1, "{accuracy}");
    let html = std::fs::read_to_string(out_dir.join("report.html")).unwrap();
    assert!(html.contains("<code>"), "backticks are rendered as code");
    assert!(
        !html.contains('`'),
        "no literal backtick is left in report.html"
    );
}

#[test]
fn features_skip_bad_skips_its_unreadable_image() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.png");
    std::fs::write(&bad, b"").unwrap();
    let bad = bad.to_str().unwrap();
    let out = vpr(&["features", bad, "-d", "orb"]);
    assert!(
        !out.status.success() && stderr(&out).contains(bad),
        "{}",
        stderr(&out)
    );
    let out = vpr(&["features", bad, "-d", "orb", "--skip-bad"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_contains(&stdout(&out), "skipped 1 unreadable");
    assert_contains(&stderr(&out), &format!("vpr: skipped {bad}"));
}
