//! `vpr query`: rank the reference images of a map for query images.

use serde_json::json;
use std::path::{Path, PathBuf};
use vpr::image::Loader;
use vpr::map::{Localisation, Map};

/// Arguments of `vpr query`.
#[derive(clap::Args, Debug)]
pub struct QueryArgs {
    /// Map file (from `vpr map`).
    pub map: PathBuf,
    /// Query images. One that cannot be read or localised is reported (on
    /// stderr, and in its table row or JSON object) and the others still
    /// run; the exit status is then 1.
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// Number of reference images to list per query.
    #[arg(long, default_value_t = 5)]
    pub top: usize,
    /// Print JSON (one array, an object per query) instead of a table.
    #[arg(long)]
    pub json: bool,
}

fn to_json(image: &std::path::Path, loc: &Localisation) -> serde_json::Value {
    json!({
        "query": image.display().to_string(),
        "keypoints": loc.keypoints,
        "empty": loc.empty,
        "timing_ms": {
            "extract": loc.timing.extract_ms,
            "vlad": loc.timing.vlad_ms,
            "search": loc.timing.search_ms,
            "total": loc.timing.total_ms(),
        },
        "ranked": loc.ranked.iter().enumerate().map(|(i, r)| json!({
            "rank": i + 1,
            "index": r.index,
            "name": r.name,
            "distance": r.distance,
        })).collect::<Vec<_>>(),
    })
}

/// Loads and localises one query image; a folder is refused with a hint.
fn localise(
    map: &Map,
    detector: &dyn vpr::features::Detector,
    loader: Loader,
    path: &Path,
    top: usize,
) -> vpr::Result<Localisation> {
    if path.is_dir() {
        return Err(vpr::Error::invalid(format!(
            "{}: is a folder; pass its images instead (e.g. `{}/*.png`)",
            path.display(),
            path.display()
        )));
    }
    let image = loader.load(path)?;
    map.query(detector, &image, top)
        .map_err(|e| e.context(path.display().to_string()))
}

/// Runs `vpr query`.
pub fn run(args: QueryArgs, loader: Loader) -> vpr::Result<()> {
    let map = Map::load(&args.map)?;
    let detector = map.detector()?;
    let mut out = Vec::new();
    let mut failed = 0;
    for path in &args.images {
        let loc = match localise(&map, detector.as_ref(), loader, path, args.top) {
            Ok(loc) => loc,
            Err(e) => {
                failed += 1;
                eprintln!("vpr: error: {e}");
                if args.json {
                    out.push(json!({
                        "query": path.display().to_string(),
                        "error": e.to_string(),
                    }));
                } else {
                    println!("{}: error: {e}", path.display());
                }
                continue;
            }
        };
        if args.json {
            out.push(to_json(path, &loc));
            continue;
        }
        let t = &loc.timing;
        println!(
            "{}: {} keypoints{}; extract {:.2} ms, vlad {:.2} ms, search {:.3} ms, total {:.2} ms",
            path.display(),
            loc.keypoints,
            if loc.empty {
                " (no descriptor: ranking is arbitrary)"
            } else {
                ""
            },
            t.extract_ms,
            t.vlad_ms,
            t.search_ms,
            t.total_ms()
        );
        for (i, r) in loc.ranked.iter().enumerate() {
            println!("  {:>3}  {:<40} {:.4}", i + 1, r.name, r.distance);
        }
    }
    if args.json {
        let text = serde_json::to_string_pretty(&out)
            .map_err(|e| vpr::Error::caused("cannot print JSON", e))?;
        println!("{text}");
    }
    if failed > 0 {
        return Err(vpr::Error::invalid(format!(
            "{failed} of {} query images failed (named above)",
            args.images.len()
        )));
    }
    Ok(())
}
