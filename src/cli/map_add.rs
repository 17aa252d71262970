//! `vpr map add`: append reference images to a map without retraining.

use std::path::PathBuf;
use std::time::Instant;
use vpr::dataset::{FolderSource, ImageSource, MemorySource};
use vpr::image::Loader;
use vpr::map::Map;

/// Subcommands of `vpr map`.
#[derive(clap::Subcommand, Debug)]
pub enum MapAction {
    /// Append reference images (files, or folders in file-name order) to a
    /// map with its own dictionary; the map file is replaced atomically.
    Add(MapAddArgs),
}

/// Arguments of `vpr map add`.
#[derive(clap::Args, Debug)]
pub struct MapAddArgs {
    /// Map file to grow.
    pub map: PathBuf,
    /// Images to append, in order (a folder stands for its images).
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// Write the grown map here instead of replacing MAP.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Runs `vpr map add`.
pub fn run(args: MapAddArgs, loader: Loader) -> vpr::Result<()> {
    let mut map = Map::load(&args.map)?;
    let detector = map.detector()?;
    let mut images = Vec::new();
    for path in &args.images {
        if path.is_dir() {
            let folder = FolderSource::open(path)?.with_loader(loader);
            for i in 0..folder.len() {
                images.push((folder.name(i), folder.load(i)?));
            }
        } else {
            let name = path.file_name().map_or_else(
                || path.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            );
            images.push((name, loader.load(path)?));
        }
    }
    let added = images.len();
    let t = Instant::now();
    map.add(detector.as_ref(), &MemorySource { images })?;
    let ms = t.elapsed().as_secs_f64() * 1e3;
    let out = args.out.as_ref().unwrap_or(&args.map);
    map.save(out)?;
    println!(
        "{}: {added} references added ({:.2} ms each, index rebuilt once), {} in all",
        out.display(),
        ms / added.max(1) as f64,
        map.len()
    );
    Ok(())
}
