//! The job-array pattern end to end (`vpr features --shard I/N --out`,
//! `vpr vocab --features`, `vpr map --features`): a dictionary and a map
//! built from 4 shards are byte-identical to those built from the images.

mod common;

use std::path::{Path, PathBuf};

use common::{vpr, vpr_ok as ok};

fn fixture(rel: &str) -> String {
    format!("{}/fixtures/{rel}", env!("CARGO_MANIFEST_DIR"))
}

fn bytes(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Extracts `source` (`--images DIR` or `--bag FILE --topic T`) in `n`
/// shards, written in reverse order to show that the order does not matter.
fn shards(dir: &Path, source: &[&str], detector: &str, n: usize) -> Vec<PathBuf> {
    (0..n)
        .rev()
        .map(|i| {
            let out = dir.join(format!("part-{i}.vprfeat"));
            let shard = format!("{i}/{n}");
            let mut args = vec!["features", "-d", detector];
            args.extend_from_slice(source);
            args.extend(["--shard", &shard, "--out", out.to_str().unwrap()]);
            ok(&args);
            out
        })
        .collect()
}

#[test]
fn a_map_from_four_shards_is_byte_identical_to_the_direct_build() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    let refs = fixture("folder/ref");
    let detector = "orb:nfeatures=300";
    let parts = shards(tmp.path(), &["--images", &refs], detector, 4);
    let parts: Vec<&str> = parts.iter().map(|p| p.to_str().unwrap()).collect();

    let train = ["--words", "16", "--max-iter", "20"];
    let (vocab, sharded_vocab) = (p("direct.vprvoc"), p("sharded.vprvoc"));
    let mut args = vec!["vocab", "-d", detector, "--images", &refs];
    args.extend(train.iter().chain(&["--out", &vocab]));
    ok(&args);
    let mut args = vec!["vocab", "--features"];
    args.extend(&parts);
    args.extend(train.iter().chain(&["--out", &sharded_vocab]));
    ok(&args);
    assert_eq!(
        bytes(&tmp.path().join("direct.vprvoc")),
        bytes(&tmp.path().join("sharded.vprvoc"))
    );

    for (tag, extra) in [
        ("full", vec!["--verify-keypoints", "25"]),
        ("pca", vec!["--compact", "pca:dims=6,store=int8"]),
    ] {
        let direct = p(&format!("direct-{tag}.vprmap"));
        let sharded = p(&format!("sharded-{tag}.vprmap"));
        let mut args = vec!["map", "--vocab", &vocab, "--images", &refs];
        args.extend(extra.iter().chain(&["--out", direct.as_str()]));
        ok(&args);
        let mut args = vec!["map", "--vocab", &vocab, "--features"];
        args.extend(&parts);
        args.extend(extra.iter().chain(&["--out", sharded.as_str()]));
        ok(&args);
        assert_eq!(
            bytes(Path::new(&direct)),
            bytes(Path::new(&sharded)),
            "{tag}"
        );
    }

    // A missing shard and a second detector configuration are refused.
    let (code, _, err) = vpr(&[
        "map",
        "--vocab",
        &p("direct.vprvoc"),
        "--features",
        parts[0],
        parts[2],
        "--out",
        &p("x.vprmap"),
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("is missing"), "{err}");
    let other = p("other.vprfeat");
    ok(&["features", "-d", "orb", "--images", &refs, "--out", &other]);
    let (code, _, err) = vpr(&["vocab", "--features", parts[0], &other, "--out", &p("y")]);
    assert_eq!(code, 1);
    assert!(
        err.contains("nfeatures=300") && err.contains("nfeatures=500"),
        "{err}"
    );

    // `vpr map --shard` maps one share: 12 images, share 1 of 4 is 3..6.
    let out = ok(&[
        "map",
        "--vocab",
        &p("direct.vprvoc"),
        "--images",
        &refs,
        "--shard",
        "1/4",
        "--out",
        &p("part.vprmap"),
    ]);
    assert!(out.contains(": 3 reference images"), "{out}");
}

#[test]
fn bag_shards_merge_to_the_whole_bag() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    let bag = fixture("bags/none_mono8.bag");
    let source = ["--bag", &bag, "--topic", "/cam0/image_raw"];
    let detector = "orb:nfeatures=200,fast_threshold=5";
    let parts = shards(tmp.path(), &source, detector, 2);
    let mut args = vec!["features", "-d", detector];
    args.extend(&source);
    let all = p("all.vprfeat");
    args.extend(["--out", &all]);
    ok(&args);
    ok(&[
        "vocab",
        "--features",
        &p("all.vprfeat"),
        "--words",
        "4",
        "--out",
        &p("v.vprvoc"),
    ]);
    let mut maps = Vec::new();
    for (name, files) in [
        ("whole", vec![p("all.vprfeat")]),
        (
            "shards",
            parts.iter().map(|p| p.to_str().unwrap().into()).collect(),
        ),
    ] {
        let out = p(&format!("{name}.vprmap"));
        let vocab = p("v.vprvoc");
        let mut args = vec!["map", "--vocab", &vocab, "--out", &out];
        args.push("--features");
        args.extend(files.iter().map(String::as_str));
        ok(&args);
        maps.push(bytes(Path::new(&out)));
    }
    assert_eq!(maps[0], maps[1]);
}
