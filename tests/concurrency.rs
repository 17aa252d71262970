//! Concurrent readers of one map file (issue 17):
//!
//! - several `vpr query` processes reading one map at the same time all
//!   succeed, with identical rankings;
//! - a map replaced (by `Map::save`, an atomic rename) while a `vpr query`
//!   is running on it: the query completes on the old map. The loader
//!   reads the whole file into memory before parsing it
//!   (`src/map/file.rs`), and a rename never changes the bytes of a file
//!   already opened. The test makes the overlap certain: the query's
//!   output is larger than a pipe's buffer, so the process is still
//!   running, map loaded, blocked on its stdout, when the map is replaced.
#![cfg(unix)]

mod common;

use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::Stdio;

fn build_map(images: &Path, out: &Path) {
    let o = common::vpr_command()
        .args([
            "--threads",
            "1",
            "map",
            "--detector",
            "orb",
            "--words",
            "16",
            "--training",
        ])
        .arg(images)
        .arg("--images")
        .arg(images)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// The ranking lines of `vpr query`'s table (rank, name, distance), without
/// the timing lines.
fn rankings(stdout: &str) -> Vec<String> {
    stdout
        .lines()
        .filter(|l| l.starts_with("  "))
        .map(str::to_string)
        .collect()
}

#[test]
fn simultaneous_queries_of_one_map_agree() {
    let dir = tempfile::tempdir().unwrap();
    let refs = dir.path().join("refs");
    common::texture_pngs(&refs, "r", 4, 3);
    let queries = common::texture_pngs(&dir.path().join("q"), "q", 3, 4);
    let map = dir.path().join("m.vprmap");
    build_map(&refs, &map);
    let children: Vec<_> = (0..6)
        .map(|_| {
            common::vpr_command()
                .args(["--threads", "1", "query"])
                .arg(&map)
                .args(&queries)
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    let outputs: Vec<_> = children
        .into_iter()
        .map(|c| c.wait_with_output().unwrap())
        .collect();
    for o in &outputs {
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let first = rankings(&String::from_utf8_lossy(&outputs[0].stdout));
    assert_eq!(first.len(), 3 * 4);
    for o in &outputs[1..] {
        assert_eq!(rankings(&String::from_utf8_lossy(&o.stdout)), first);
    }
}

#[test]
fn a_query_running_while_its_map_is_replaced_completes_on_the_old_map() {
    let dir = tempfile::tempdir().unwrap();
    let (old_refs, new_refs) = (dir.path().join("old"), dir.path().join("new"));
    common::texture_pngs(&old_refs, "old", 3, 5);
    common::texture_pngs(&new_refs, "new", 3, 6);
    let query = common::texture_pngs(&dir.path().join("q"), "q", 1, 7).remove(0);
    let map = dir.path().join("m.vprmap");
    let new_map = dir.path().join("new.vprmap");
    build_map(&old_refs, &map);
    build_map(&new_refs, &new_map);
    // ≈ 300 bytes of output per query: 400 queries overflow a 64 KiB pipe.
    let repeats = 400;
    let mut child = common::vpr_command()
        .args(["--threads", "1", "query"])
        .arg(&map)
        .args(std::iter::repeat_n(&query, repeats))
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut first = String::new();
    stdout.read_line(&mut first).unwrap();
    assert!(first.contains("keypoints"), "{first}");
    // The query has its map; replace the file as `vpr map` would.
    let replacement = vpr::map::Map::load(&new_map).unwrap();
    replacement.save(&map).unwrap();
    assert!(
        child.try_wait().unwrap().is_none(),
        "the query ended before the replacement"
    );
    let mut rest = String::new();
    stdout.read_to_string(&mut rest).unwrap();
    assert!(child.wait().unwrap().success());
    let ranked = rankings(&rest);
    assert_eq!(ranked.len(), repeats * 3);
    assert!(
        ranked.iter().all(|l| l.contains(" old0")),
        "{:?}",
        &ranked[..3]
    );
    // A query started now sees the new map.
    let after = common::vpr_command()
        .arg("query")
        .arg(&map)
        .arg(&query)
        .output()
        .unwrap();
    let after = rankings(&String::from_utf8_lossy(&after.stdout));
    assert!(after.iter().all(|l| l.contains(" new0")), "{after:?}");
}
