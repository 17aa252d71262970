//! Crash-safe map saves (issue 17). A `vpr map` is killed in the middle of
//! writing its map, over a previous map at the same path: the kill comes
//! from the kernel after exactly K KiB (`ulimit -f K`: the write past the
//! limit raises SIGXFSZ, whose default action ends the process), so the
//! test is deterministic and needs no hook in the code. Then:
//!
//! - the previous map still loads, checksum verified, byte for byte the
//!   same, although the killed process had written K KiB of the new one;
//! - the killed save's temporary file is there (proof that the kill came
//!   mid-write), and the next successful save removes it: no temporary
//!   file is left behind.
#![cfg(unix)]

mod common;

use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::process::Command;
use vpr::map::Map;

/// `vpr map` of the images in `images` (ORB, 64 words) to `out`, run with
/// files limited to `limit_kib` KiB when given.
fn vpr_map(images: &Path, out: &Path, limit_kib: Option<u64>) -> std::process::Output {
    let mut map = common::vpr_command();
    map.args([
        "--threads",
        "1",
        "map",
        "--detector",
        "orb",
        "--words",
        "64",
        "--training",
    ])
    .arg(images)
    .arg("--images")
    .arg(images)
    .arg("--out")
    .arg(out);
    let mut c = match limit_kib {
        None => map,
        Some(k) => {
            // bash's `ulimit -f` counts 1024-byte blocks.
            let mut c = Command::new("bash");
            c.arg("-c")
                .arg("ulimit -f \"$0\" && exec \"$@\"")
                .arg(k.to_string())
                .arg(map.get_program())
                .args(map.get_args());
            c
        }
    };
    c.output().unwrap()
}

fn temporaries(dir: &Path) -> Vec<(String, u64)> {
    let mut v: Vec<(String, u64)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                e.metadata().unwrap().len(),
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn a_map_save_killed_mid_write_leaves_the_previous_map_and_no_temporary_after_the_next_save() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    common::texture_pngs(&a, "a", 3, 1);
    common::texture_pngs(&b, "b", 4, 2);
    let out_dir = dir.path().join("maps");
    std::fs::create_dir(&out_dir).unwrap();
    let out = out_dir.join("m.vprmap");

    let first = vpr_map(&a, &out, None);
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let old = std::fs::read(&out).unwrap();
    assert_eq!(Map::load(&out).unwrap().len(), 3);
    // The new map is larger than every limit below: each save is cut short.
    assert!(old.len() > 32 * 1024, "map of {} bytes", old.len());

    for (n, k) in [1, 8, 32].into_iter().enumerate() {
        let killed = vpr_map(&b, &out, Some(k));
        assert!(
            !killed.status.success(),
            "the save under a {k} KiB limit completed"
        );
        assert_eq!(
            killed.status.signal(),
            Some(libc_sigxfsz()),
            "{:?}",
            killed.status
        );
        // The previous map is intact: same bytes, and it loads (which checks
        // its length and CRC-32).
        assert_eq!(std::fs::read(&out).unwrap(), old, "limit {k} KiB");
        let map = Map::load(&out).unwrap();
        assert_eq!(map.names()[0], "a00.png");
        // Each killed process left its temporary file, this one with
        // exactly k KiB of the new map in it.
        let left = temporaries(&out_dir);
        assert_eq!(left.len(), n + 1, "{left:?}");
        assert!(
            left.iter()
                .all(|(name, _)| name.starts_with(".m.vprmap.tmp")),
            "{left:?}"
        );
        assert!(left.iter().any(|&(_, len)| len == k * 1024), "{left:?}");
    }

    let next = vpr_map(&b, &out, None);
    assert!(
        next.status.success(),
        "{}",
        String::from_utf8_lossy(&next.stderr)
    );
    let map = Map::load(&out).unwrap();
    assert_eq!(map.len(), 4);
    assert_eq!(map.names()[0], "b00.png");
    assert_eq!(temporaries(&out_dir), Vec::<(String, u64)>::new());
}

/// SIGXFSZ, "file size limit exceeded", on Linux and the BSDs.
fn libc_sigxfsz() -> i32 {
    25
}
