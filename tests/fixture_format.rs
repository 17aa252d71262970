//! The reference feature files (`.vprf.gz`, `tests/common/vprf.rs`):
//! every committed one is well-formed and describes its own image, and the
//! reader rejects every kind of damage with an error, never a panic or a
//! wrong answer.

mod common;

use common::vprf::{decode, read, HEADER, MAGIC};
use flate2::read::GzDecoder;
use std::io::Read;
use std::path::{Path, PathBuf};
use vpr::features::Descriptors;

/// Every `.vprf.gz` under `fixtures/opencv/`, sorted.
fn every_reference() -> Vec<PathBuf> {
    let mut found = Vec::new();
    let mut stack = vec![common::fixtures().join("opencv")];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let p = entry.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.to_string_lossy().ends_with(".vprf.gz") {
                found.push(p);
            }
        }
    }
    found.sort();
    found
}

fn decompressed(path: &Path) -> Vec<u8> {
    let mut bytes = Vec::new();
    GzDecoder::new(std::fs::File::open(path).unwrap())
        .read_to_end(&mut bytes)
        .unwrap();
    bytes
}

/// `bytes` with the CRC-32 field recomputed, so that a damage past the
/// checksum reaches the later checks.
fn resealed(mut bytes: Vec<u8>) -> Vec<u8> {
    let crc = crc32fast::hash(&bytes[16..]);
    bytes[12..16].copy_from_slice(&crc.to_le_bytes());
    bytes
}

#[test]
fn every_reference_reads_and_matches_its_image_and_folder() {
    let files = every_reference();
    // 13 images × 7 detectors, the compute and params folders, ORB's variants.
    assert!(files.len() >= 170, "only {} references found", files.len());
    let mut failures = Vec::new();
    for path in &files {
        let r = match read(path) {
            Ok(r) => r,
            Err(e) => {
                failures.push(e);
                continue;
            }
        };
        let name = path.file_name().unwrap().to_str().unwrap();
        let stem = name.trim_end_matches(".vprf.gz");
        let image = stem
            .strip_prefix("orb_")
            .and_then(|s| s.rsplit('_').next())
            .unwrap_or(stem);
        let img = common::fixture_image(image);
        if (r.width, r.height) != (img.width(), img.height()) {
            failures.push(format!(
                "{}: a {}×{} image, {image}.png is {}×{}",
                path.display(),
                r.width,
                r.height,
                img.width(),
                img.height()
            ));
        }
        // The folder names the detector: `orb/`, `compute/orb/`, `params/orb_…/`.
        let folder = path
            .parent()
            .unwrap()
            .file_name()
            .unwrap()
            .to_str()
            .unwrap();
        let detector = if folder == "primitives" {
            "orb"
        } else {
            folder.split('_').next().unwrap()
        };
        if r.detector != detector {
            failures.push(format!(
                "{}: written by `{}`, its folder says `{detector}`",
                path.display(),
                r.detector
            ));
        }
        let keypoint_only = matches!(detector, "fast" | "agast");
        match (&r.descriptors, keypoint_only) {
            (None, true) => {}
            (Some(d), false) if d.rows() == r.keypoints.len() => {
                let float = matches!(d, Descriptors::Float { .. });
                if float != matches!(detector, "sift" | "surf") {
                    failures.push(format!("{}: descriptor type", path.display()));
                }
            }
            _ => failures.push(format!("{}: descriptor block", path.display())),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn damaged_files_are_errors_naming_the_fault() {
    let good = decompressed(&common::fixtures().join("opencv/surf/box.vprf.gz"));
    let r = decode(&good).expect("the committed file reads");
    assert_eq!(r.keypoints.len(), 997);
    let fault = |bytes: &[u8]| decode(bytes).expect_err("damage must be an error");

    assert!(fault(&good[..HEADER - 1]).contains("VPRFEAT"));
    let mut magic = good.clone();
    magic[..8].copy_from_slice(b"VPRFEAT1");
    assert!(fault(&magic).contains("VPRFEAT"));
    assert_eq!(&good[..8], MAGIC);

    let mut version = good.clone();
    version[8] = 2;
    assert!(fault(&version).contains("version 2"));

    // One flipped bit anywhere the checksum covers: header fields, name,
    // keypoints, descriptors.
    for at in [16, 24, 40, HEADER + 10, good.len() / 2, good.len() - 1] {
        let mut flipped = good.clone();
        flipped[at] ^= 0x10;
        assert!(fault(&flipped).contains("checksum"), "byte {at}");
    }

    let mut short = good.clone();
    short.pop();
    assert!(fault(&resealed(short)).contains("bytes"));
    let mut long = good.clone();
    long.push(0);
    assert!(fault(&resealed(long)).contains("bytes"));

    // Counts that would overflow or ask for more than the file holds.
    for (offset, value) in [(24, u32::MAX), (32, u32::MAX), (36, u32::MAX)] {
        let mut huge = good.clone();
        huge[offset..offset + 4].copy_from_slice(&value.to_le_bytes());
        assert!(fault(&resealed(huge)).contains("bytes"), "offset {offset}");
    }
    for (kind, cols) in [(3u32, 64u32), (0, 64), (2, 0)] {
        let mut bad = good.clone();
        bad[28..32].copy_from_slice(&kind.to_le_bytes());
        bad[32..36].copy_from_slice(&cols.to_le_bytes());
        assert!(
            fault(&resealed(bad)).contains("descriptor type"),
            "type {kind}, width {cols}"
        );
    }

    let dir = tempfile::tempdir().unwrap();
    let not_gzip = dir.path().join("plain.vprf.gz");
    std::fs::write(&not_gzip, &good).unwrap();
    let e = read(&not_gzip).expect_err("an uncompressed file is an error");
    assert!(e.contains("plain.vprf.gz") && e.contains("gzip"), "{e}");
}
