//! `vpr bench-map --json` at a small N, and the compact options through
//! `vpr map` + `vpr query`.

mod common;

fn vpr(args: &[&str]) -> String {
    let out = common::vpr_command().args(args).output().expect("runs vpr");
    assert!(
        out.status.success(),
        "vpr {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// 30 half-size ORB frames, 8 queries: a few seconds in release. The
/// figures are not asserted (they are measurements), only their presence,
/// types and the sizes that follow from the options.
#[test]
fn bench_map_json_has_every_field() {
    for (compact, index_dim) in [("none", 64 * 32), ("pca:dims=8", 8)] {
        let out = vpr(&[
            "bench-map",
            "--detector",
            "orb:nfeatures=200",
            "--references",
            "30",
            "--queries",
            "8",
            "--words",
            "64",
            "--half-size",
            "--compact",
            compact,
            "--json",
        ]);
        let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
        for key in [
            "detector",
            "references",
            "dim",
            "compact",
            "map_bytes",
            "build_s",
            "query_ms_median",
            "search_ms_median",
            "recall_at_1",
            "auc_pr",
        ] {
            assert!(v.get(key).is_some(), "{key} missing: {out}");
        }
        assert_eq!(v["references"], 30);
        assert_eq!(v["dim"], 64 * 32);
        assert_eq!(v["index_dim"], index_dim);
        assert_eq!(v["queries"], 8);
        let r1 = v["recall_at_1"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&r1));
        assert!(v["map_bytes"].as_u64().unwrap() > 0);
    }
    let out = common::vpr_command()
        .args([
            "bench-map",
            "--detector",
            "orb",
            "--references",
            "20",
            "--compact",
            "pq",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown option `pq`"));
}
