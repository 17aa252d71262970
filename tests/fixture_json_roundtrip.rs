//! Temporary: every converted reference reads as its JSON did, bit for bit.

mod common;

use common::parity::{first_difference, keypoint_bits};

#[test]
fn every_vprf_reads_as_its_json() {
    let mut n = 0;
    let mut bad = Vec::new();
    let mut stack = vec![common::fixtures().join("opencv")];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
                continue;
            }
            let name = p.file_name().unwrap().to_str().unwrap().to_string();
            let Some(stem) = name.strip_suffix(".json.gz") else {
                continue;
            };
            if name.starts_with("deriv") || name.starts_with("integral") || name.starts_with("resize") || name.starts_with("sep_") || name.starts_with("solve") || dir.ends_with("akaze_stages") {
                continue;
            }
            let vprf = dir.join(format!("{stem}.vprf.gz"));
            let j = vpr::features::json::FeatureFile::read(&p).unwrap();
            let v = common::vprf::read(&vprf).unwrap();
            let same = first_difference(&j, &v).is_none()
                && j.detector == v.detector
                && j.width == v.width
                && j.height == v.height
                && j.keypoints.len() == v.keypoints.len()
                && j.keypoints
                    .iter()
                    .zip(&v.keypoints)
                    .all(|(a, b)| keypoint_bits(a) == keypoint_bits(b))
                && j.descriptors.as_ref().map(|d| (d.is_binary(), d.rows(), d.cols()))
                    == v.descriptors.as_ref().map(|d| (d.is_binary(), d.rows(), d.cols()));
            if !same {
                bad.push(p.display().to_string());
            }
            n += 1;
        }
    }
    eprintln!("{n} JSON references compared with their .vprf.gz, value by value");
    assert_eq!(n, 182);
    assert!(bad.is_empty(), "{bad:?}");
}
