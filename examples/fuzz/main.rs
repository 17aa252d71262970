//! A deterministic, structure-aware fuzz driver for every parser and
//! detector of vpr, on stable Rust (no libFuzzer):
//!
//! ```text
//! cargo run --release --example fuzz -- TARGET --iterations N --seed S
//!     [--image-iterations M] [--max-side PX] [--crash-dir DIR] [--replay FILE] [--quiet]
//! ```
//!
//! TARGET is one of `map`, `vocab`, `features-json`, `features-json-gz`,
//! `datasets-toml`, `ground-truth-csv`, `bag`, `image` (every implemented
//! detector), `image:NAME` (one detector), or `all` (each in turn but
//! `image:NAME`; the image target runs `--image-iterations`). Generated
//! images have sides log-uniform in 1 … `--max-side` (default 4096).
//!
//! Each target starts from valid files the driver makes itself
//! ([`seeds`]), mutates them ([`mutate`]: bit flips, byte insertions and
//! deletions, truncation, integer fields set to extremes, splices, text
//! tokens) and repairs the outer framing so that mutations reach the inner
//! decoders ([`targets`]). Every iteration must end in `Ok` or `Err`, never
//! a panic, and stay under the target's allocation and time bounds (the
//! table in [`targets`]); allocation is counted by a global allocator
//! wrapper ([`alloc`]). A failing input is saved under `--crash-dir`
//! (default `target/fuzz-crashes/`) and can be re-run with `--replay`.
//! Iteration `i` of seed `S` uses ChaCha8 stream `i` of `S`: runs are the
//! same on every machine. The exit status is 1 if any input failed.

mod alloc;
mod mutate;
mod runner;
mod seeds;
mod targets;

use std::path::PathBuf;
use std::time::Instant;

#[global_allocator]
static ALLOC: alloc::Counting = alloc::Counting;

fn usage() -> ! {
    eprintln!(
        "usage: fuzz TARGET --iterations N --seed S [--image-iterations M] [--max-side PX] [--crash-dir DIR] [--replay FILE] [--quiet]\n  targets: all, {}",
        targets::names().join(", ")
    );
    std::process::exit(2);
}

fn main() {
    let mut args = std::env::args().skip(1);
    let mut target = None;
    let mut o = runner::Options {
        iterations: 1000,
        image_iterations: None,
        seed: 0,
        crash_dir: PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/target/fuzz-crashes")),
        max_side: 4096,
        verbose: true,
    };
    let mut replay = None;
    while let Some(a) = args.next() {
        let mut value = || args.next().unwrap_or_else(|| usage());
        let number = |v: String| v.parse::<u64>().unwrap_or_else(|_| usage());
        match a.as_str() {
            "--iterations" => o.iterations = number(value()),
            "--image-iterations" => o.image_iterations = Some(number(value())),
            "--seed" => o.seed = number(value()),
            "--max-side" => o.max_side = (number(value()) as usize).clamp(1, 4096),
            "--crash-dir" => o.crash_dir = PathBuf::from(value()),
            "--replay" => replay = Some(PathBuf::from(value())),
            "--quiet" => o.verbose = false,
            "-h" | "--help" => usage(),
            t if target.is_none() && !t.starts_with('-') => target = Some(t.to_string()),
            _ => usage(),
        }
    }
    let Some(target) = target else { usage() };
    let names = if target == "all" {
        targets::names()
    } else {
        vec![target]
    };
    let shm = PathBuf::from("/dev/shm");
    let base = if shm.is_dir() {
        shm
    } else {
        std::env::temp_dir()
    };
    let work = base.join(format!("vpr-fuzz-{}", std::process::id()));
    if let Err(e) = std::fs::create_dir_all(&work) {
        eprintln!("fuzz: cannot create {}: {e}", work.display());
        std::process::exit(2);
    }
    let start = Instant::now();
    runner::install(start);
    let mut clean = true;
    for name in &names {
        let t = match targets::build(name, &work) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("fuzz: {name}: {e}");
                let _ = std::fs::remove_dir_all(&work);
                std::process::exit(2);
            }
        };
        clean &= match &replay {
            Some(file) => runner::replay(&t, &work, file, start),
            None => runner::run(&t, &work, &o, start).clean(),
        };
    }
    let _ = std::fs::remove_dir_all(&work);
    println!(
        "fuzz: {} in {:.1} s",
        if clean {
            "all clean"
        } else {
            "FAILURES (see above)"
        },
        start.elapsed().as_secs_f64()
    );
    std::process::exit(if clean { 0 } else { 1 });
}
