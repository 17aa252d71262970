//! End-to-end tests of `vpr localise` (a folder stream, its JSON lines, the
//! summary, bad frames) and `vpr map add` (a grown map equals the map built
//! at once; the save is atomic), with ORB on fixture photographs.

mod common;

use std::path::Path;

use common::{vpr, vpr_ok as ok};

/// Copies fixture images into `dir`, `(fixture, file name)`.
fn copy_as(dir: &Path, files: &[(&str, &str)]) {
    std::fs::create_dir_all(dir).unwrap();
    for (fixture, name) in files {
        let from = format!(
            "{}/fixtures/images/{fixture}.png",
            env!("CARGO_MANIFEST_DIR")
        );
        std::fs::copy(&from, dir.join(name)).unwrap_or_else(|e| panic!("{from}: {e}"));
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Trains a 32-word ORB dictionary on four fixtures into `dir/v.vprvoc`.
fn vocab(dir: &Path) -> String {
    let train = dir.join("train");
    copy_as(
        &train,
        &[
            ("baboon", "baboon.png"),
            ("building", "building.png"),
            ("graf1", "graf1.png"),
            ("leuvenA", "leuvenA.png"),
        ],
    );
    let out = dir.join("v.vprvoc");
    ok(&[
        "vocab",
        "--detector",
        "orb:nfeatures=300",
        "--images",
        s(&train),
        "--out",
        s(&out),
        "--words",
        "32",
    ]);
    out.to_str().unwrap().to_string()
}

#[test]
fn localise_a_folder_stream_with_a_bad_frame() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let v = vocab(dir);
    let refs = dir.join("refs");
    copy_as(
        &refs,
        &[
            ("aero1", "aero1.png"),
            ("aero3", "aero3.png"),
            ("basketball1", "basketball1.png"),
            ("box_in_scene", "box_in_scene.png"),
        ],
    );
    let map = dir.join("m.vprmap");
    ok(&[
        "map",
        "--vocab",
        &v,
        "--images",
        s(&refs),
        "--out",
        s(&map),
        "--verify-keypoints",
        "150",
    ]);
    // The stream: 640×480 frames, one undecodable file and one of another size.
    let frames = dir.join("frames");
    copy_as(
        &frames,
        &[
            ("aero3", "f0.png"),
            ("basketball1", "f1.png"),
            ("box", "f3.png"),
            ("aero1", "f4.png"),
        ],
    );
    std::fs::write(frames.join("f2.png"), b"\x89PNG\r\n\x1a\n not an image").unwrap();
    let jsonl = dir.join("fixes.jsonl");
    let summary = ok(&[
        "localise",
        s(&map),
        "--images",
        s(&frames),
        "--verify",
        "2",
        "--sequence",
        "2",
        "--jsonl",
        s(&jsonl),
    ]);
    let text = std::fs::read_to_string(&jsonl).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 5, "{text}");
    for (i, l) in lines.iter().enumerate() {
        assert_eq!(l["frame"], i, "{l}");
        assert_eq!(l["name"], format!("f{i}.png"), "{l}");
    }
    for &i in &[2usize, 3] {
        assert!(lines[i]["error"].is_string(), "frame {i}: {}", lines[i]);
        assert!(lines[i].get("place").is_none(), "{}", lines[i]);
    }
    assert!(
        lines[3]["error"].as_str().unwrap().contains("324×223"),
        "{}",
        lines[3]
    );
    for (i, reference) in [
        (0usize, "aero3.png"),
        (1, "basketball1.png"),
        (4, "aero1.png"),
    ] {
        let l = &lines[i];
        assert!(l.get("error").is_none(), "{l}");
        assert_eq!(l["reference"], reference, "{l}");
        assert!(l["place"].is_u64() && l["distance"].is_number(), "{l}");
        // Each frame is one of the references: hundreds of exact matches.
        assert!(l["inliers"].as_u64().unwrap() >= 50, "{l}");
        assert!(l["confidence"].as_f64().unwrap() >= 0.99, "{l}");
        assert_eq!(l["confident"], true, "{l}");
        assert!(l["sequence_score"].is_number(), "{l}");
        assert!(l["keypoints"].as_u64().unwrap() > 100, "{l}");
        for stage in ["extract", "vlad", "search", "verify", "sequence", "total"] {
            assert!(
                l["timing_ms"][stage].as_f64().unwrap() >= 0.0,
                "{stage}: {l}"
            );
        }
    }
    assert!(
        summary.contains("3 frames localised, 2 bad frames skipped, 3 confident"),
        "{summary}"
    );
    for stage in ["extract", "vlad", "search", "verify", "sequence", "total"] {
        assert!(
            summary.lines().any(|l| l.starts_with(stage)),
            "{stage}: {summary}"
        );
    }

    // `--jsonl -`: the lines on standard output, the summary on standard error.
    let (code, out, err) = vpr(&[
        "localise",
        s(&map),
        "--images",
        s(&frames),
        "--every",
        "2",
        "--jsonl",
        "-",
    ]);
    assert_eq!(code, 0, "{err}");
    let names: Vec<String> = out
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["name"].to_string())
        .collect();
    assert_eq!(names, ["\"f0.png\"", "\"f2.png\"", "\"f4.png\""], "{out}");
    assert!(
        err.contains("2 frames localised, 1 bad frames skipped"),
        "{err}"
    );

    // --first-confident: each frame's first candidate is itself, confident,
    // so it is the place, as the most inliers were.
    let (code, out, err) = vpr(&[
        "localise",
        s(&map),
        "--images",
        s(&frames),
        "--verify",
        "2",
        "--first-confident",
        "--jsonl",
        "-",
    ]);
    assert_eq!(code, 0, "{err}");
    let firsts: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    for i in [0usize, 1, 4] {
        assert_eq!(firsts[i]["reference"], lines[i]["reference"], "{out}");
        assert_eq!(firsts[i]["confident"], true, "{out}");
    }

    // A map without verification data refuses --verify and says how to rebuild.
    let plain = dir.join("plain.vprmap");
    ok(&[
        "map",
        "--vocab",
        &v,
        "--images",
        s(&refs),
        "--out",
        s(&plain),
    ]);
    let (code, _, err) = vpr(&[
        "localise",
        s(&plain),
        "--images",
        s(&frames),
        "--verify",
        "2",
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("--verify-keypoints"), "{err}");
}

#[test]
fn map_add_grows_a_map_to_the_map_built_at_once() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let v = vocab(dir);
    let all = [
        ("aero1", "a.png"),
        ("aero3", "b.png"),
        ("basketball1", "c.png"),
        ("box_in_scene", "d.png"),
        ("graf3", "e.png"),
        ("box", "f.png"),
    ];
    let (whole_dir, first, later) = (dir.join("all"), dir.join("first"), dir.join("later"));
    copy_as(&whole_dir, &all);
    copy_as(&first, &all[..2]);
    copy_as(&later, &all[3..5]);
    let whole = dir.join("whole.vprmap");
    let grown = dir.join("grown.vprmap");
    for (images, out) in [(&whole_dir, &whole), (&first, &grown)] {
        ok(&[
            "map",
            "--vocab",
            &v,
            "--images",
            s(images),
            "--out",
            s(out),
            "--verify-keypoints",
            "100",
        ]);
    }
    // One file, then a folder, then a file: in that order.
    let c = whole_dir.join("c.png");
    let f = whole_dir.join("f.png");
    let said = ok(&["map", "add", s(&grown), s(&c)]);
    assert!(
        said.contains("1 references added") && said.contains("3 in all"),
        "{said}"
    );
    let said = ok(&["map", "add", s(&grown), s(&later), s(&f)]);
    assert!(
        said.contains("3 references added") && said.contains("6 in all"),
        "{said}"
    );
    assert_eq!(
        std::fs::read(&grown).unwrap(),
        std::fs::read(&whole).unwrap(),
        "the grown map differs from the map built at once"
    );
    let queries: Vec<String> = all
        .iter()
        .map(|(_, n)| s(&whole_dir.join(n)).to_string())
        .collect();
    let ranks = |map: &Path| {
        let mut args = vec!["query", s(map), "--top", "6", "--json"];
        args.extend(queries.iter().map(String::as_str));
        let v: serde_json::Value = serde_json::from_str(&ok(&args)).unwrap();
        let ranked: Vec<serde_json::Value> = v
            .as_array()
            .unwrap()
            .iter()
            .map(|q| q["ranked"].clone())
            .collect();
        ranked
    };
    let r = ranks(&grown);
    assert_eq!(r, ranks(&whole));
    assert_eq!(r[2][0]["name"], "c.png");

    // A failed add (an undecodable image) leaves the map file as it was and
    // no temporary file behind; --out writes elsewhere and keeps MAP.
    let before = std::fs::read(&grown).unwrap();
    let bad = dir.join("bad.png");
    std::fs::write(&bad, b"not an image").unwrap();
    let (code, _, err) = vpr(&["map", "add", s(&grown), s(&c), s(&bad)]);
    assert_eq!(code, 1);
    assert!(err.contains("bad.png"), "{err}");
    assert_eq!(std::fs::read(&grown).unwrap(), before);
    let other = dir.join("other.vprmap");
    let said = ok(&["map", "add", s(&grown), s(&c), "--out", s(&other)]);
    assert!(said.contains("7 in all"), "{said}");
    assert_eq!(std::fs::read(&grown).unwrap(), before);
    let leftovers: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn eval_compares_the_localiser_steps_side_by_side() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let toml = r#"
[[dataset]]
name = "tiny"
citation = "test"
kind = "synthetic"

[dataset.synthetic]
frames = 8
query_angles_deg = [15.0, 45.0]
match_radius_px = 300.0
supersample = 1
"#;
    let catalogue = dir.join("cat.toml");
    std::fs::write(&catalogue, toml).unwrap();
    let eval = |extra: &[&str]| {
        let mut args = vec![
            "eval",
            "--dataset",
            "tiny",
            "--datasets",
            s(&catalogue),
            "--detector",
            "orb:nfeatures=300",
            "--words",
            "16",
            "--half-size",
            "--out",
        ];
        let out = dir.join(format!("rep{}", extra.len()));
        args.push(s(&out));
        args.extend(extra);
        ok(&args)
    };
    let plain = eval(&[]);
    let steps = eval(&["--verify", "2", "--sequence", "3"]);
    let rows = |table: &str| -> Vec<String> { table.lines().skip(1).map(String::from).collect() };
    let (plain, steps) = (rows(&plain), rows(&steps));
    assert_eq!(plain.len(), 2, "{plain:?}");
    assert_eq!(steps.len(), 8, "{steps:?}");
    let labels = ["single", "+verify", "+sequence", "+both"];
    for (i, row) in steps.iter().enumerate() {
        let pass = if i < 4 { "15deg" } else { "45deg" };
        assert!(
            row.starts_with(&format!("orb:nfeatures=300 {}", labels[i % 4])) && row.contains(pass),
            "{row}"
        );
    }
    // The single step is the study's query: the same accuracy columns.
    let accuracy = |row: &str| -> Vec<String> {
        row.split_whitespace()
            .skip_while(|w| !w.ends_with("deg"))
            .skip(1)
            .take(5)
            .map(String::from)
            .collect()
    };
    assert_eq!(
        accuracy(&steps[0]),
        accuracy(&plain[0]),
        "{steps:?} {plain:?}"
    );
    assert_eq!(
        accuracy(&steps[4]),
        accuracy(&plain[1]),
        "{steps:?} {plain:?}"
    );
}
