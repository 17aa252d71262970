//! End-to-end test of `vpr vocab`, `vpr map` and `vpr query` with ORB on
//! the fixture photographs.

mod common;

use std::path::Path;

use common::{vpr, vpr_ok as ok};

fn copy_fixtures(dir: &Path, names: &[&str]) {
    std::fs::create_dir_all(dir).unwrap();
    for n in names {
        let from = format!("{}/fixtures/images/{n}.png", env!("CARGO_MANIFEST_DIR"));
        std::fs::copy(&from, dir.join(format!("{n}.png")))
            .unwrap_or_else(|e| panic!("{from}: {e}"));
    }
}

#[test]
fn vocab_map_query_with_orb() {
    let tmp = tempfile::tempdir().unwrap();
    let train = tmp.path().join("train");
    let refs = tmp.path().join("refs");
    copy_fixtures(
        &train,
        &[
            "baboon",
            "building",
            "graf1",
            "graf3",
            "leuvenA",
            "box_in_scene",
        ],
    );
    copy_fixtures(&refs, &["aero1", "aero3", "box", "blank"]);
    let p = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    let (train, refs) = (train.to_str().unwrap(), refs.to_str().unwrap());

    ok(&[
        "vocab",
        "--detector",
        "orb",
        "--images",
        train,
        "--out",
        &p("v.vprvoc"),
        "--words",
        "64",
    ]);
    ok(&[
        "--threads",
        "1",
        "map",
        "--vocab",
        &p("v.vprvoc"),
        "--images",
        refs,
        "--out",
        &p("m1.vprmap"),
    ]);
    ok(&[
        "--threads",
        "2",
        "map",
        "--vocab",
        &p("v.vprvoc"),
        "--images",
        refs,
        "--out",
        &p("m2.vprmap"),
    ]);
    ok(&[
        "map",
        "--detector",
        "orb",
        "--training",
        train,
        "--words",
        "64",
        "--images",
        refs,
        "--out",
        &p("m3.vprmap"),
    ]);
    let m1 = std::fs::read(p("m1.vprmap")).unwrap();
    assert_eq!(
        m1,
        std::fs::read(p("m2.vprmap")).unwrap(),
        "map depends on the thread count"
    );
    assert_eq!(
        m1,
        std::fs::read(p("m3.vprmap")).unwrap(),
        "--vocab and --training maps differ"
    );

    let query = format!("{refs}/aero3.png");
    let blank = format!("{refs}/blank.png");
    let json = ok(&[
        "query",
        &p("m1.vprmap"),
        &query,
        &blank,
        "--top",
        "3",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let first = &v[0];
    assert_eq!(first["empty"], false);
    assert!(first["keypoints"].as_u64().unwrap() > 100);
    assert_eq!(first["ranked"][0]["name"], "aero3.png");
    assert_eq!(first["ranked"][0]["distance"], 0.0);
    // The blank reference has no descriptor and is never ranked.
    assert_eq!(first["ranked"].as_array().unwrap().len(), 3);
    assert!(first["ranked"]
        .as_array()
        .unwrap()
        .iter()
        .all(|r| r["name"] != "blank.png"));
    assert_eq!(v[1]["empty"], true);
    let text = ok(&["query", &p("m1.vprmap"), &query]);
    assert!(
        text.contains("aero3.png") && text.contains("extract"),
        "{text}"
    );

    let (code, _, err) = vpr(&[
        "map",
        "--detector",
        "sift",
        "--vocab",
        &p("v.vprvoc"),
        "--images",
        refs,
        "--out",
        &p("x"),
    ]);
    assert_eq!(code, 1);
    assert!(
        err.contains("trained for `orb`") || err.contains("sift"),
        "{err}"
    );
}
