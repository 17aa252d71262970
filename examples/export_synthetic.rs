//! Writes the embedded synthetic default to disk as a folder dataset, so
//! that it can be evaluated at other image sizes or read by other tools.
//!
//! `cargo run --release --example export_synthetic -- OUT [--half-size] [--shrink K]
//! [--frames N] [--angle DEG] [--match-radius PX] [--no-training]`
//! renders the default flight (752×480, or 376×240 with `--half-size`) and
//! writes `OUT/ref/`, one folder per query pass (`OUT/15deg/`, …) with its
//! ground truth `OUT/15deg.csv`, the dictionary's training photographs
//! `OUT/train/` (not shrunk: they are the same for every frame size), and
//! `OUT/datasets.toml` naming it all as the dataset `exported`. With
//! `--shrink K` every frame is area-resized to ⌊w/K⌋×⌊h/K⌋ (the same
//! resize as OpenCV's `INTER_AREA`), e.g. `--half-size --shrink 2` gives
//! 188×120 frames. `--frames N` flies N frames instead of the default's,
//! `--angle DEG` renders only that query pass, `--match-radius PX` sets
//! the ground truth's radius (strip pixels; fewer frames lie further
//! apart), and `--no-training` leaves
//! the training photographs out (the dictionary is then trained on `ref/`);
//! `scripts/make_folder_fixture.sh` makes `fixtures/folder/` so. Then:
//!
//! `vpr eval --datasets OUT/datasets.toml --data-root OUT --dataset exported`

use std::fmt::Write as _;
use std::path::Path;
use vpr::dataset::synthetic::{dataset, SyntheticParams};
use vpr::dataset::ImageSource;
use vpr::image::{resize_area::resize_area, save_png};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: export_synthetic OUT [--half-size] [--shrink K] [--frames N] \
                 [--angle DEG] [--match-radius PX] [--no-training]";
    let out = Path::new(args.first().ok_or(usage)?);
    let mut params = SyntheticParams::default();
    let mut shrink = 1;
    let mut training = true;
    let mut rest = args[1..].iter();
    while let Some(a) = rest.next() {
        match a.as_str() {
            "--half-size" => params.half_size = true,
            "--shrink" => shrink = rest.next().ok_or(usage)?.parse()?,
            "--frames" => params.frames = rest.next().ok_or(usage)?.parse()?,
            "--angle" => params.query_angles_deg = vec![rest.next().ok_or(usage)?.parse()?],
            "--match-radius" => params.match_radius_px = rest.next().ok_or(usage)?.parse()?,
            "--no-training" => training = false,
            _ => return Err(usage.into()),
        }
    }
    if shrink == 0 {
        return Err("--shrink must be at least 1".into());
    }
    let ds = dataset("exported", &params)?;
    let write =
        |src: &dyn ImageSource, dir: &str, k: usize| -> Result<(), Box<dyn std::error::Error>> {
            std::fs::create_dir_all(out.join(dir))?;
            for i in 0..src.len() {
                let img = src.load(i)?;
                let img = if k > 1 {
                    resize_area(&img, img.width() / k, img.height() / k)
                } else {
                    img
                };
                save_png(&img, out.join(dir).join(format!("{i:03}.png")))?;
            }
            Ok(())
        };
    if training {
        write(ds.training.as_ref(), "train", 1)?;
    }
    write(ds.reference.as_ref(), "ref", shrink)?;
    let mut toml = String::from(
        "[[dataset]]\nname = \"exported\"\ncitation = \"vpr's embedded synthetic default\"\n\
         kind = \"folder\"\nreference = \"ref\"\n",
    );
    if training {
        toml.push_str("training = { path = \"train\" }\n");
    }
    toml.push_str("\n[[dataset.sequence]]\nname = \"ref\"\npath = \"ref\"\n");
    for q in &ds.queries {
        write(q.images.as_ref(), &q.name, shrink)?;
        let mut csv = String::from("query,refs\n");
        for (i, refs) in q.ground_truth.matches.iter().enumerate() {
            let refs: Vec<String> = refs.iter().map(|r| format!("{r:03}.png")).collect();
            writeln!(csv, "{i:03}.png,{}", refs.join(";"))?;
        }
        std::fs::write(out.join(format!("{}.csv", q.name)), csv)?;
        write!(
            toml,
            "\n[[dataset.sequence]]\nname = \"{0}\"\npath = \"{0}\"\nground_truth = {{ csv = \"{0}.csv\" }}\n",
            q.name
        )?;
    }
    std::fs::write(out.join("datasets.toml"), toml)?;
    eprintln!("export_synthetic: wrote {}", out.display());
    Ok(())
}
