//! `vpr query`: rank the reference images of a map for query images.

use serde_json::json;
use std::path::PathBuf;
use vpr::image::Loader;
use vpr::map::{Localisation, Map};

/// Arguments of `vpr query`.
#[derive(clap::Args, Debug)]
pub struct QueryArgs {
    /// Map file (from `vpr map`).
    pub map: PathBuf,
    /// Query images.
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

/// Runs `vpr query`.
pub fn run(args: QueryArgs, loader: Loader) -> vpr::Result<()> {
    let map = Map::load(&args.map)?;
    let detector = map.detector()?;
    let mut out = Vec::new();
    for path in &args.images {
        let image = loader.load(path)?;
        let loc = map.query(detector.as_ref(), &image, args.top)?;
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
    Ok(())
}
