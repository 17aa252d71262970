//! `vpr study --quick` end to end: every file it writes is checked — the
//! SVGs parse as XML, the CSV and JSON files have the documented columns,
//! the reports hold the figures, pictures and the claims table — and the
//! feature cache refuses damaged and foreign entries without changing any
//! result.
//!
//! The localiser's step rows (`--verify K --sequence L`) are checked on ORB
//! alone: they appear, `single` equals the single-image figures, and a run
//! with other settings rewrites them.
//!
//! Cost: two quick runs of every detector with the steps off (≈ 30 s of CPU
//! in release on the 2-core VM) and three of ORB with them. Under
//! `VPR_REDUCED=1` (the emulated ARM run of scripts/cross-test.sh) only ORB
//! runs, which keeps the test to a few minutes under qemu.

mod common;

use std::path::Path;
use vpr::study::results::COLUMNS;
use vpr::study::steps::COLUMNS as STEP_COLUMNS;

fn reduced() -> bool {
    std::env::var("VPR_REDUCED").is_ok_and(|v| v == "1")
}

fn study(out: &Path, detectors: &str) -> String {
    study_with(out, detectors, &["--verify", "0", "--sequence", "0"])
}

fn study_with(out: &Path, detectors: &str, extra: &[&str]) -> String {
    let output = common::vpr_command()
        .args(["study", "--quick", "--detector", detectors, "--out"])
        .arg(out)
        .args(extra)
        .env_remove("VPR_DATA_ROOT")
        .output()
        .expect("vpr runs");
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    assert!(
        output.status.success(),
        "vpr study failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    stdout
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn csv_rows(text: &str) -> Vec<Vec<String>> {
    // The study's CSV fields hold no quotes or commas except quoted names; none here.
    text.lines()
        .map(|l| l.split(',').map(String::from).collect())
        .collect()
}

/// The non-timing columns of a results row, for comparing two runs.
fn stable(row: &[String]) -> Vec<String> {
    COLUMNS
        .iter()
        .zip(row)
        .filter(|(c, _)| !c.ends_with("_ms"))
        .map(|(_, v)| v.clone())
        .collect()
}

#[test]
fn quick_study_writes_every_documented_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("study");
    let detectors: Vec<&str> = if reduced() {
        vec!["orb"]
    } else {
        vec!["orb", "brisk", "akaze", "sift", "surf"]
    };
    let stdout = study(&out, &detectors.join(","));
    for name in ["lagout", "corvin", "oldcity"] {
        assert!(
            stdout.contains(&format!("skipped {name}:")),
            "missing dataset not reported: {stdout}"
        );
    }
    let queries = ["15deg", "30deg", "45deg"];

    for fig in ["pr", "timing", "training"] {
        let text = read(&out.join(format!("{fig}_synthetic.svg")));
        let doc = roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{fig}: {e}"));
        assert_eq!(doc.root_element().tag_name().name(), "svg");
        let texts: Vec<&str> = doc
            .descendants()
            .filter(|n| n.has_tag_name("text"))
            .filter_map(|n| n.text())
            .collect();
        for d in &detectors {
            assert!(
                texts.iter().any(|t| t.contains(d)),
                "{fig}: no label names {d}"
            );
        }
    }

    let csv = read(&out.join("results.csv"));
    let rows = csv_rows(&csv);
    assert_eq!(rows[0], COLUMNS.to_vec(), "results.csv header");
    let seeds = 2;
    assert_eq!(rows.len() - 1, detectors.len() * queries.len() * 2 * seeds);
    for r in &rows[1..] {
        assert_eq!(r.len(), COLUMNS.len(), "{r:?}");
        let auc: f64 = r[8]
            .parse()
            .expect("auc_pr is defined on the quick dataset");
        assert!((0.0..=1.0).contains(&auc), "{r:?}");
        assert!(["unrelated", "reference"].contains(&r[3].as_str()));
        assert!(r[23].parse::<u64>().unwrap() > 0, "map_bytes");
    }

    let json: serde_json::Value = serde_json::from_str(&read(&out.join("results.json"))).unwrap();
    let columns: Vec<&str> = json["columns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    assert_eq!(columns, COLUMNS.to_vec());
    let json_rows = json["rows"].as_array().unwrap();
    assert_eq!(json_rows.len(), rows.len() - 1);
    for row in json_rows {
        let keys: Vec<&String> = row.as_object().unwrap().keys().collect();
        assert_eq!(keys.len(), COLUMNS.len());
        assert!(COLUMNS.iter().all(|c| row.get(*c).is_some()), "{row}");
    }

    let corr = csv_rows(&read(&out.join("correlation.csv")));
    assert_eq!(
        corr[0],
        [
            "dataset",
            "definition",
            "training",
            "mapping",
            "baseline",
            "orb",
            "brisk",
            "akaze",
            "sift",
            "surf"
        ]
    );
    // Per definition (three): the three query passes and the training set
    // against the reference, and two same-set baselines.
    assert_eq!(corr.len() - 1, 3 * 6);
    for r in &corr[1..] {
        assert!(["bow_pearson", "vlad_cosine", "set_vlad_cosine"].contains(&r[1].as_str()));
        for (i, d) in ["orb", "brisk", "akaze", "sift", "surf"].iter().enumerate() {
            let v = &r[5 + i];
            if detectors.contains(d) {
                let x: f64 = v.parse().unwrap();
                assert!((-1.0..=1.0).contains(&x), "{r:?}");
            } else {
                assert!(v.is_empty());
            }
        }
    }

    let md = read(&out.join("report.md"));
    let html = read(&out.join("report.html"));
    // Steps off: none of their outputs.
    assert!(json.get("steps").is_none() && !out.join("steps.csv").exists());
    assert!(!md.contains("Localiser steps"));
    let claims = [
        "SURF is the most accurate",
        "ORB is 10 to 20 times faster",
        "SURF takes about 60%",
        "Environment-related training",
        "correlation coefficients are low",
    ];
    let tail = &md[md.rfind("## Claims").expect("claims section")..];
    for c in claims {
        assert!(tail.contains(c), "claims table lacks `{c}`");
        assert!(html.contains(c));
    }
    assert!(
        tail.lines().filter(|l| l.starts_with("| ")).count() == claims.len() + 1,
        "{tail}"
    );
    assert_eq!(
        html.matches("<svg").count(),
        3,
        "the HTML inlines the three figures"
    );
    for d in &detectors {
        let png = format!("features_synthetic_{d}.png");
        assert!(std::fs::read(out.join(&png))
            .unwrap()
            .starts_with(b"\x89PNG"));
        assert!(md.contains(&png));
    }
    for q in queries {
        let png = format!("match_synthetic_{q}.png");
        assert!(std::fs::read(out.join(&png))
            .unwrap()
            .starts_with(b"\x89PNG"));
    }
    assert_eq!(
        html.matches("data:image/png;base64,").count(),
        detectors.len() + queries.len()
    );
    assert!(html.trim_end().ends_with("</html>"));

    // The cache: damage one ORB entry and replace another by an entry of
    // another image; both must be refused and recomputed, with the same results.
    let spec = vpr::features::registry::canonical("orb").unwrap();
    let orb_dir = vpr::study::cache::config_dir(&out.join("cache"), &spec);
    let mut entries: Vec<_> = std::fs::read_dir(&orb_dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    assert!(entries.len() >= 3);
    let mut damaged = std::fs::read(&entries[0]).unwrap();
    let mid = damaged.len() / 2;
    damaged[mid] ^= 0x55;
    std::fs::write(&entries[0], damaged).unwrap();
    std::fs::copy(&entries[2], &entries[1]).unwrap();
    let again = study(&out, "orb");
    assert!(
        again.contains("2 rejected"),
        "the damaged and the foreign entry are refused: {again}"
    );
    let rows_again = csv_rows(&read(&out.join("results.csv")));
    let orb_before: Vec<Vec<String>> = rows[1..]
        .iter()
        .filter(|r| r[1] == "orb")
        .map(|r| stable(r))
        .collect();
    let orb_after: Vec<Vec<String>> = rows_again[1..].iter().map(|r| stable(r)).collect();
    assert_eq!(orb_before, orb_after);
}

#[test]
fn features_draw_writes_a_png_of_the_image_size() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("orb.png");
    let image = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/images/graf1.png");
    let status = common::vpr_command()
        .args(["features", "--detector", "orb", "--draw"])
        .arg(&out)
        .arg(&image)
        .output()
        .expect("vpr runs");
    assert!(status.status.success(), "{status:?}");
    let drawn = image::open(&out).unwrap().to_rgb8();
    let gray = image::open(&image).unwrap();
    assert_eq!(drawn.dimensions(), (gray.width(), gray.height()));
    // Keypoints are drawn in ORB's colour (#0072B2) over a gray image.
    assert!(drawn.pixels().any(|p| p.0 == [0x00, 0x72, 0xB2]));
}

/// Column `name` of a CSV row under `header`.
fn field<'a>(header: &[String], row: &'a [String], name: &str) -> &'a str {
    let i = header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    &row[i]
}

#[test]
fn quick_study_reports_the_localiser_steps() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("study");
    study_with(&out, "orb", &[]);
    let steps = csv_rows(&read(&out.join("steps.csv")));
    assert_eq!(steps[0], STEP_COLUMNS.to_vec(), "steps.csv header");
    let queries = ["15deg", "30deg", "45deg"];
    let ladder = ["single", "+verify", "+sequence", "+both"];
    assert_eq!(steps.len() - 1, queries.len() * ladder.len());
    let results = csv_rows(&read(&out.join("results.csv")));
    let (h, rh) = (&steps[0], &results[0]);
    for (i, r) in steps[1..].iter().enumerate() {
        assert_eq!(field(h, r, "query"), queries[i / 4], "{r:?}");
        assert_eq!(field(h, r, "step"), ladder[i % 4], "{r:?}");
        assert_eq!((field(h, r, "verify"), field(h, r, "sequence")), ("5", "5"));
        for c in [
            "recall_at_1",
            "auc_pr",
            "geometric_recall_at_1",
            "geometric_auc_pr",
        ] {
            let x: f64 = field(h, r, c)
                .parse()
                .unwrap_or_else(|_| panic!("{c}: {r:?}"));
            assert!((0.0..=1.0).contains(&x), "{c}: {r:?}");
        }
        let confident: usize = field(h, r, "confident").parse().unwrap();
        if field(h, r, "step").contains("verify") || field(h, r, "step") == "+both" {
            assert!(
                confident > 0,
                "verified fixes on the quick 15-45° passes: {r:?}"
            );
        } else {
            assert_eq!(
                confident, 0,
                "no fix is confident without verification: {r:?}"
            );
            assert!(field(h, r, "confident_precision").is_empty());
        }
        if field(h, r, "step") == "single" {
            // The single step is the study's single-image query with the
            // first seed's unrelated dictionary: the same figures, exactly.
            let same = results[1..]
                .iter()
                .find(|x| {
                    field(rh, x, "query") == queries[i / 4]
                        && field(rh, x, "training") == "unrelated"
                        && field(rh, x, "seed") == "0"
                })
                .expect("the single-image row");
            assert_eq!(field(h, r, "recall_at_1"), field(rh, same, "recall_at_1"));
            assert_eq!(field(h, r, "auc_pr"), field(rh, same, "auc_pr"));
            assert_eq!(field(h, r, "ratio_to_single"), "1.0");
        }
    }
    let json: serde_json::Value = serde_json::from_str(&read(&out.join("results.json"))).unwrap();
    assert_eq!(
        json["steps"]["columns"].as_array().unwrap().len(),
        STEP_COLUMNS.len()
    );
    assert_eq!(
        json["steps"]["rows"].as_array().unwrap().len(),
        steps.len() - 1
    );
    assert_eq!(json["steps"]["rows"][1]["step"], "+verify");
    let md = read(&out.join("report.md"));
    let html = read(&out.join("report.html"));
    let section = md
        .split("### Localiser steps (K = 5, L = 5, 200 kept keypoints)")
        .nth(1)
        .expect("the steps section")
        .split("## Claims")
        .next()
        .unwrap();
    assert_eq!(
        section.lines().filter(|l| l.starts_with("| orb |")).count(),
        12
    );
    for q in queries {
        let sentence = section
            .lines()
            .find(|l| l.starts_with(&format!("orb {q}: +verify ")))
            .unwrap_or_else(|| panic!("no sentence for {q}: {section}"));
        assert!(sentence.contains("the best step under the study's truth is "));
    }
    assert!(html.contains("Localiser steps (K = 5, L = 5"));

    // Other settings: the feature cache (features do not depend on K or L)
    // answers every image, and every step row is recomputed with them.
    let again = study_with(&out, "orb", &["--verify", "2", "--sequence", "3"]);
    assert!(again.contains("0 misses, 0 rejected"), "{again}");
    let steps2 = csv_rows(&read(&out.join("steps.csv")));
    assert_eq!(steps2.len(), steps.len());
    for r in &steps2[1..] {
        assert_eq!((field(h, r, "verify"), field(h, r, "sequence")), ("2", "3"));
    }
    assert!(read(&out.join("report.md")).contains("### Localiser steps (K = 2, L = 3,"));
    // Verification without kept keypoints is refused before any work.
    let refused = common::vpr_command()
        .args([
            "study",
            "--quick",
            "--detector",
            "orb",
            "--verify-keypoints",
            "0",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("vpr runs");
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("--verify-keypoints N ≥ 1"));
    // Steps off: the rows of the earlier run are not left behind.
    study(&out, "orb");
    assert!(!out.join("steps.csv").exists());
    let json: serde_json::Value = serde_json::from_str(&read(&out.join("results.json"))).unwrap();
    assert!(json.get("steps").is_none());
    assert!(!read(&out.join("report.md")).contains("Localiser steps"));
}
