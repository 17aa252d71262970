//! The flight core alone: build a map from folders, then localise a folder
//! of frames, with nothing but `vpr` built without default features.
//!
//! `cargo run --release --no-default-features --example flight -- DETECTOR TRAIN REF FRAMES [MAP]`
//!
//! 1. trains the dictionary on the images of `TRAIN` and builds the map of
//!    the images of `REF` (OpenCV's default parameters for `DETECTOR`,
//!    the study's vocabulary size), saving it to `MAP` when given;
//! 2. localises every image of `FRAMES` in file-name order, one at a time,
//!    and prints one line per frame: its name, the best reference and its
//!    VLAD distance, and the time of each stage.
//!
//! This is the binary whose size README quotes for a flight computer: built
//! statically for aarch64, it holds the detectors, the dictionary, VLAD,
//! the index and the map, and no dataset, report or parity code.

use vpr::map::{train_vocabulary, Map, MapParams};
use vpr::source::{FolderSource, ImageSource};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [detector, train, reference, frames, rest @ ..] = args.as_slice() else {
        return Err("usage: flight DETECTOR TRAIN REF FRAMES [MAP]".into());
    };
    let detector = vpr::features::detector(detector)?;
    let params = MapParams::for_detector(&detector.spec())?;
    let vocab = train_vocabulary(&params, detector.as_ref(), &FolderSource::open(train)?)?;
    let map = Map::build(
        &params,
        vocab,
        detector.as_ref(),
        &FolderSource::open(reference)?,
    )?;
    if let Some(path) = rest.first() {
        map.save(path)?;
    }
    let frames = FolderSource::open(frames)?;
    for i in 0..frames.len() {
        let loc = map.query(detector.as_ref(), &frames.load(i)?, 1)?;
        let t = loc.timing;
        match loc.ranked.first().filter(|_| !loc.empty) {
            Some(best) => println!(
                "{} {} {:.4} extract {:.1} ms vlad {:.1} ms search {:.2} ms",
                frames.name(i),
                best.name,
                best.distance,
                t.extract_ms,
                t.vlad_ms,
                t.search_ms
            ),
            None => println!("{} no descriptors", frames.name(i)),
        }
    }
    Ok(())
}
