//! `vpr export` and `vpr vlad`: a map's reference vectors, and query
//! vectors in the same space, for vector engines ([`vpr::export`]).

use std::path::PathBuf;
use vpr::export::{self, Engine, Format};
use vpr::image::Loader;
use vpr::map::Map;

/// Arguments of `vpr export`.
#[derive(clap::Args, Debug)]
pub struct ExportArgs {
    /// Map file (from `vpr map`).
    pub map: PathBuf,
    /// Folder to write `vectors.npy` (or `.fvecs`), `names.txt` and `meta.json` to.
    #[arg(long)]
    pub out: PathBuf,
    /// Format and engine.
    #[command(flatten)]
    pub vectors: VectorArgs,
}

/// The vector options of `vpr export` and `vpr vlad`.
#[derive(clap::Args, Debug)]
pub struct VectorArgs {
    /// Vector file format: `npy` (NumPy) or `fvecs`.
    #[arg(long, default_value = "npy")]
    pub format: String,
    /// Refuse, with the reason, vectors the engine cannot take:
    /// `milvus` (≤ 32,768 dimensions), `qdrant` (≤ 65,535) or `faiss`.
    #[arg(long = "for", value_name = "ENGINE")]
    pub engine: Option<String>,
}

/// Arguments of `vpr vlad`.
#[derive(clap::Args, Debug)]
pub struct VladArgs {
    /// Map file (from `vpr map`).
    pub map: PathBuf,
    /// Query images; one row each, in this order.
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// Vector file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Format and engine.
    #[command(flatten)]
    pub vectors: VectorArgs,
}

/// The map and the format, checked against `--for`.
fn open(map: &PathBuf, v: &VectorArgs) -> vpr::Result<(Map, Format)> {
    let format = Format::parse(&v.format)?;
    let engine = v.engine.as_deref().map(Engine::parse).transpose()?;
    let map = Map::load(map)?;
    if let Some(e) = engine {
        e.check(map.index_dim())?;
    }
    Ok((map, format))
}

/// Runs `vpr export`.
pub fn run(args: ExportArgs) -> vpr::Result<()> {
    let start = std::time::Instant::now();
    let (map, format) = open(&args.map, &args.vectors)?;
    let out = export::export_map(&map, &args.out, format)?;
    println!(
        "{}: {} vectors of {} dimensions ({}), names.txt, meta.json; {} without descriptors \
         (zero rows, listed in meta.json `empty`: leave them out of an index); {:.2} s",
        out.vectors.display(),
        out.rows,
        out.dim,
        map.params().compact.spec(),
        out.empty.len(),
        start.elapsed().as_secs_f64()
    );
    let note = export::cap_note(out.dim);
    if !note.is_empty() {
        println!("{note}");
    }
    Ok(())
}

/// Runs `vpr vlad`.
pub fn run_vlad(args: VladArgs, loader: Loader) -> vpr::Result<()> {
    let (map, format) = open(&args.map, &args.vectors)?;
    let detector = map.detector()?;
    let dim = map.index_dim();
    use rayon::prelude::*;
    let rows: Vec<vpr::Result<Vec<f32>>> = args
        .images
        .par_iter()
        .map(|path| {
            let image = loader.load(path)?;
            let f = detector.detect_and_compute(&image)?;
            let (v, empty) = map
                .query_vector(&f.descriptors)
                .map_err(|e| e.context(path.display().to_string()))?;
            if empty {
                eprintln!("vpr: warning: {}: no descriptor (zero row)", path.display());
            }
            Ok(v)
        })
        .collect();
    // The first failing image's error, whatever the thread count.
    let rows = rows.into_iter().collect::<vpr::Result<Vec<_>>>()?.concat();
    export::write_vectors(&args.out, &rows, dim, format)?;
    println!(
        "{}: {} query vectors of {dim} dimensions",
        args.out.display(),
        args.images.len()
    );
    Ok(())
}
