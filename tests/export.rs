//! `vpr export` and `vpr vlad` read back without Python: a small reader of
//! `.npy` and `.fvecs` here, and an exact L2 search over the exported rows
//! that must rank as `vpr query` does.

mod common;

use std::path::Path;

use common::{vpr, vpr_ok as ok};

fn f32s(b: &[u8]) -> Vec<f32> {
    b.chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

/// Reads a NumPy 1.0 `<f4` 2-d array: (rows, dim, values).
fn read_npy(path: &Path) -> (usize, usize, Vec<f32>) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..8], b"\x93NUMPY\x01\x00");
    let hlen = u16::from_le_bytes([b[8], b[9]]) as usize;
    let header = std::str::from_utf8(&b[10..10 + hlen]).unwrap();
    assert!(header.contains("'descr': '<f4'"), "{header}");
    assert!(header.contains("'fortran_order': False"), "{header}");
    assert!(header.ends_with('\n') && (10 + hlen).is_multiple_of(64));
    let shape = header.split("'shape': (").nth(1).unwrap();
    let shape = &shape[..shape.find(')').unwrap()];
    let dims: Vec<usize> = shape
        .split(',')
        .map(|s| s.trim().parse().unwrap())
        .collect();
    let values = f32s(&b[10 + hlen..]);
    assert_eq!(values.len(), dims[0] * dims[1]);
    (dims[0], dims[1], values)
}

/// Reads `.fvecs`: (rows, dim, values); every row must carry the same dim.
fn read_fvecs(path: &Path) -> (usize, usize, Vec<f32>) {
    let b = std::fs::read(path).unwrap();
    let dim = i32::from_le_bytes(b[..4].try_into().unwrap()) as usize;
    let row = 4 + 4 * dim;
    assert_eq!(b.len() % row, 0);
    let mut values = Vec::new();
    for r in b.chunks_exact(row) {
        assert_eq!(i32::from_le_bytes(r[..4].try_into().unwrap()) as usize, dim);
        values.extend(f32s(&r[4..]));
    }
    (b.len() / row, dim, values)
}

/// The exact nearest row to `q` among the non-empty rows (ties: lower index).
fn nearest(rows: &[f32], dim: usize, empty: &[usize], q: &[f32]) -> usize {
    let mut best = (f64::INFINITY, 0);
    for (i, r) in rows.chunks_exact(dim).enumerate() {
        if empty.contains(&i) {
            continue;
        }
        let d: f64 = r.iter().zip(q).map(|(a, b)| f64::from(a - b).powi(2)).sum();
        if d < best.0 {
            best = (d, i);
        }
    }
    best.1
}

#[test]
fn exported_vectors_rank_as_vpr_query_does() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    let refs = format!("{}/fixtures/folder/ref", env!("CARGO_MANIFEST_DIR"));
    let queries = format!("{}/fixtures/folder/15deg", env!("CARGO_MANIFEST_DIR"));
    let mut images: Vec<String> = std::fs::read_dir(&queries)
        .unwrap()
        .map(|e| e.unwrap().path().to_str().unwrap().to_string())
        .collect();
    images.sort();
    let vocab = p("v.vprvoc");
    ok(&[
        "vocab", "-d", "orb", "--images", &refs, "--words", "16", "--out", &vocab,
    ]);
    for compact in ["none", "pca:dims=8", "int8"] {
        let map = p(&format!("{compact}.vprmap"));
        ok(&[
            "map",
            "--vocab",
            &vocab,
            "--images",
            &refs,
            "--compact",
            compact,
            "--out",
            &map,
        ]);
        let dir = tmp.path().join(compact);
        let out = ok(&[
            "export",
            &map,
            "--format",
            "npy",
            "--out",
            dir.to_str().unwrap(),
            "--for",
            "milvus",
        ]);
        assert!(out.contains("12 vectors"), "{out}");
        ok(&[
            "export",
            &map,
            "--format",
            "fvecs",
            "--out",
            dir.to_str().unwrap(),
        ]);
        let (n, dim, rows) = read_npy(&dir.join("vectors.npy"));
        assert_eq!(
            read_fvecs(&dir.join("vectors.fvecs")),
            (n, dim, rows.clone())
        );
        let meta: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("meta.json")).unwrap()).unwrap();
        assert_eq!(meta["dim"].as_u64(), Some(dim as u64));
        assert_eq!(meta["rows"].as_u64(), Some(12));
        let empty: Vec<usize> = meta["empty"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as usize)
            .collect();
        let names: Vec<String> = std::fs::read_to_string(dir.join("names.txt"))
            .unwrap()
            .lines()
            .map(String::from)
            .collect();
        assert_eq!(names.len(), 12);
        assert_eq!(names[0], "000.png");

        let qfile = p(&format!("{compact}-q.npy"));
        let mut args = vec!["vlad", map.as_str()];
        args.extend(images.iter().map(String::as_str));
        args.extend(["--out", &qfile]);
        ok(&args);
        let (nq, qdim, qs) = read_npy(Path::new(&qfile));
        assert_eq!((nq, qdim), (images.len(), dim));
        let mut args = vec!["query", map.as_str(), "--json", "--top", "1"];
        args.extend(images.iter().map(String::as_str));
        let answers: serde_json::Value = serde_json::from_str(&ok(&args)).unwrap();
        for (j, q) in qs.chunks_exact(dim).enumerate() {
            let want = answers[j]["ranked"][0]["name"].as_str().unwrap();
            assert_eq!(
                names[nearest(&rows, dim, &empty, q)],
                want,
                "{compact}: query {j}"
            );
        }
    }
}

#[test]
fn an_engine_refuses_a_dimension_beyond_its_cap_naming_the_remedy() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    let refs = format!("{}/fixtures/folder/ref", env!("CARGO_MANIFEST_DIR"));
    // Bit by bit, ORB's words are 256 dimensions: 130 words are 33,280.
    let (vocab, map) = (p("v.vprvoc"), p("m.vprmap"));
    ok(&[
        "vocab",
        "-d",
        "orb",
        "--images",
        &refs,
        "--bits",
        "--words",
        "130",
        "--max-iter",
        "3",
        "--out",
        &vocab,
    ]);
    ok(&["map", "--vocab", &vocab, "--images", &refs, "--out", &map]);
    let (code, _, err) = vpr(&["export", &map, "--out", &p("x"), "--for", "milvus"]);
    assert_eq!(code, 1);
    assert!(
        err.contains("at most 32768") && err.contains("33280") && err.contains("--compact flight"),
        "{err}"
    );
    let out = ok(&["export", &map, "--out", &p("x"), "--for", "qdrant"]);
    assert!(out.contains("exceed the cap of Milvus"), "{out}");
}
