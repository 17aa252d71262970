//! Helpers shared by the integration tests. Each test crate uses only some
//! of them, hence `allow(dead_code)`.

pub mod parity;
pub mod stage_crcs;
pub mod vprf;

use std::path::{Path, PathBuf};
use std::process::Command;

/// Every fixture image (`fixtures/images/<name>.png`); listed, not globbed,
/// so that a missing file fails.
///
/// Sizes: 324×223 (`box`), 320×240 (`noise`), 512×384, 512×512, 640×480,
/// 751×563, 800×640 and 868×600; odd widths (`box`, `leuvenA`) leave SIMD
/// tails. SIFT builds 5 (`tiny24`), 8 (`box`, `noise`) or 9 octaves (the
/// rest), and every detector has keypoints in its top octave on some image
/// (SIFT octave 5 on `basketball1`, AKAZE octave 3 on `graf1` and `graf3`,
/// SURF octave 3 and BRISK layer 5 on most photographs).
///
/// A 2048×1536 upscale of `aero1` (`large`) was dropped from the set with
/// its references (issue 23 §6: 9 MB of the fixtures, most of it SURF's).
/// It exercised no code the kept images miss: no detector branches on the
/// image size (the bands, tiles and pools are size-independent, and
/// tested across the sizes above), its integral-image sums (≤ 8·10⁸) were
/// in the range the 640×480 sums (≤ 7.8·10⁷, already past f32's exact
/// 2²⁴) share, and its extra SIFT octaves (11; keypoints up to octave 6)
/// run the octave loop the other images run. `tools/bench_bag.py` builds
/// the same upscale itself when it needs large frames.
#[allow(dead_code)]
pub const FIXTURE_IMAGES: [&str; 13] = [
    "aero1",
    "aero3",
    "graf1",
    "graf3",
    "box",
    "box_in_scene",
    "building",
    "basketball1",
    "baboon",
    "leuvenA",
    "blank",
    "tiny24",
    "noise",
];

/// The images of the reduced mode (`VPR_REDUCED=1`, set by
/// `scripts/cross-test.sh` under emulation, where the full set is slow): one
/// textured photograph per size class and every edge case.
#[allow(dead_code)]
pub const REDUCED_IMAGES: [&str; 5] = ["aero1", "box", "blank", "tiny24", "noise"];

/// The fixture images a test should run on: every one, or the reduced set
/// when `VPR_REDUCED=1`. Every test that loops over fixture images uses this.
#[allow(dead_code)]
pub fn fixture_images() -> &'static [&'static str] {
    if std::env::var("VPR_REDUCED").is_ok_and(|v| v == "1") {
        &REDUCED_IMAGES
    } else {
        &FIXTURE_IMAGES
    }
}

/// `fixtures/` of the crate.
#[allow(dead_code)]
pub fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures")
}

/// A fixture image, `fixtures/images/<name>.png`.
#[allow(dead_code)]
pub fn fixture_image(name: &str) -> vpr::image::GrayImage {
    let path = fixtures().join("images").join(format!("{name}.png"));
    vpr::image::load_gray(&path).unwrap_or_else(|e| panic!("fixture image missing: {e}"))
}

/// An OpenCV reference, `fixtures/opencv/<dir>/<image>.vprf.gz` (format:
/// [`vprf`]); missing or damaged is a failure.
#[allow(dead_code)]
pub fn reference(dir: &str, image: &str) -> vprf::Reference {
    let path = fixtures()
        .join("opencv")
        .join(dir)
        .join(format!("{image}.vprf.gz"));
    vprf::read(&path).unwrap_or_else(|e| {
        panic!("reference missing or unreadable (run tools/opencv_reference.py): {e}")
    })
}

/// A command that runs the `vpr` binary under test.
///
/// Under emulation (`scripts/cross-test.sh`) the test process cannot start
/// an ARM binary by itself (there is no binfmt_misc), so the script names
/// the emulator in `VPR_TEST_RUNNER` and the binary is run through it.
#[allow(dead_code)]
pub fn vpr_command() -> Command {
    let exe = env!("CARGO_BIN_EXE_vpr");
    match std::env::var_os("VPR_TEST_RUNNER").filter(|r| !r.is_empty()) {
        Some(runner) => {
            let mut c = Command::new(runner);
            c.arg(exe);
            c
        }
        None => Command::new(exe),
    }
}

/// Runs `vpr args…`: (exit status, stdout, stderr).
#[allow(dead_code)]
pub fn vpr(args: &[&str]) -> (i32, String, String) {
    let out = vpr_command().args(args).output().expect("runs vpr");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Runs `vpr args…`, which must succeed; its stdout.
#[allow(dead_code)]
pub fn vpr_ok(args: &[&str]) -> String {
    let (code, out, err) = vpr(args);
    assert_eq!(code, 0, "vpr {args:?} failed: {err}");
    out
}

/// Writes `n` textured 320×240 PNGs (random gray rectangles, from a seeded
/// LCG) to `dir` as `{prefix}{i:02}.png`, and returns their paths.
#[allow(dead_code)]
pub fn texture_pngs(dir: &Path, prefix: &str, n: usize, seed: u64) -> Vec<PathBuf> {
    std::fs::create_dir_all(dir).unwrap();
    let mut s = seed;
    let mut next = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 33) as usize
    };
    (0..n)
        .map(|i| {
            let (w, h) = (320, 240);
            let mut data = vec![(next() % 256) as u8; w * h];
            for _ in 0..400 {
                let (x0, y0) = (next() % w, next() % h);
                let (rw, rh, v) = (3 + next() % 30, 3 + next() % 30, next() % 256);
                for y in y0..(y0 + rh).min(h) {
                    data[y * w + x0..y * w + (x0 + rw).min(w)].fill(v as u8);
                }
            }
            let p = dir.join(format!("{prefix}{i:02}.png"));
            vpr::image::save_png(&vpr::image::GrayImage::from_vec(w, h, data).unwrap(), &p)
                .unwrap();
            p
        })
        .collect()
}
