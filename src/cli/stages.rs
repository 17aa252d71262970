//! `vpr stages IMAGE --detector SPEC --out DIR [--html]`: a detector's
//! intermediate buffers ([`vpr::features::stages`]) as PNG pictures with a
//! JSON index, and with `--html` a walk-through page.
//!
//! Layout: `DIR/<detector>/<picture>.png`, `DIR/<detector>/index.json`
//! (what each file is, and how float values were mapped to 8 bits) and
//! `DIR/<detector>.html` (the module doc step by step, each stage's doc,
//! pictures, numbers, OpenCV source lines and parity test).
//!
//! Mapping: an unsigned float buffer is stretched linearly from its
//! minimum (0) to its maximum (255); a signed one gets a diverging map,
//! blue (−m) through white (0) to red (+m), `m` the 99.5th percentile of
//! its magnitudes (larger ones saturate; the index gives `m` and the peak).
//! Small pictures (longer side under [`SMALL`] pixels: crops, the last
//! octaves) are enlarged by an integer factor (nearest neighbour) so that
//! their longer side reaches [`MIN_SIDE`]; the factor is in the index.

use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_rect_mut, draw_hollow_circle_mut, draw_line_segment_mut};
use imageproc::rect::Rect;
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use vpr::eval::draw::to_rgb;
use vpr::features::akaze::{Akaze, AkazeParams};
use vpr::features::brisk::{Brisk, BriskParams};
use vpr::features::orb::{Orb, OrbParams};
use vpr::features::registry::DetectorSpec;
use vpr::features::sift::{Sift, SiftParams};
use vpr::features::stages::{Content, Mark, Picture, Stages, Tone};
use vpr::features::surf::{Surf, SurfParams};
use vpr::util::{escape_markup as escape, write_atomic};
use vpr::{Error, Result};

mod markdown;
use markdown::to_html as markdown;

/// Levels of each half of the diverging map: 2·120 + 1 colours, leaving
/// room in a 256-colour palette for the marks.
const DIVERGING_STEPS: usize = 40;
/// Pictures whose longer side is below this many pixels are enlarged ...
const SMALL: usize = 128;
/// ... to about this many pixels.
const MIN_SIDE: usize = 384;

/// Arguments of `vpr stages`.
#[derive(clap::Args, Debug)]
pub struct StagesArgs {
    /// The image (any format the loader reads; converted to gray).
    pub image: PathBuf,
    /// The detector spec, such as `sift` or `orb:nfeatures=200`.
    #[arg(long)]
    pub detector: String,
    /// Output folder (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write `<detector>.html`, the walk-through page.
    #[arg(long)]
    pub html: bool,
}

/// Runs `vpr stages`.
pub fn run(args: StagesArgs, loader: vpr::image::Loader) -> Result<()> {
    let image = loader.load(&args.image)?;
    let spec = DetectorSpec::parse(&args.detector)?;
    let stages = capture(&spec, &image)?;
    let written = write(&stages, &args.image, &args.out, args.html)?;
    println!("{}", written.display());
    Ok(())
}

/// The stages of the detector `spec` names on `image`.
pub fn capture(spec: &DetectorSpec, image: &vpr::image::GrayImage) -> Result<Stages> {
    match spec.name() {
        "orb" => Orb::new(spec.params::<OrbParams>()?)?.stages(image),
        "sift" => Sift::new(spec.params::<SiftParams>()?)?.stages(image),
        "akaze" => Akaze::new(spec.params::<AkazeParams>()?)?.stages(image),
        "surf" => Surf::new(spec.params::<SurfParams>()?)?.stages(image),
        "brisk" => Brisk::new(spec.params::<BriskParams>()?)?.stages(image),
        other => Err(Error::invalid(format!(
            "vpr stages: no stage pictures for `{other}` (orb, brisk, sift, akaze, surf)"
        ))),
    }
}

/// Writes the pictures, the index and (with `html`) the page; returns the
/// page's path, or the index's without `html`.
fn write(stages: &Stages, source: &Path, out: &Path, html: bool) -> Result<PathBuf> {
    let dir = out.join(stages.detector);
    std::fs::create_dir_all(&dir)
        .map_err(|e| Error::caused(format!("cannot create {}", dir.display()), e))?;
    let mut entries = Vec::new();
    let mut rendered = Vec::new();
    for (s, stage) in stages.stages.iter().enumerate() {
        let mut files = Vec::new();
        for pic in &stage.pictures {
            let (rgb, mapping) = render(pic);
            let file = format!("{}.png", pic.name);
            write_atomic(&dir.join(&file), &encode_png(&rgb)?)?;
            files.push(json!({
                "file": file,
                "caption": pic.caption,
                "width": rgb.width(),
                "height": rgb.height(),
                "mapping": mapping,
            }));
        }
        rendered.push(files.clone());
        entries.push(json!({
            "stage": s,
            "step": stage.step,
            "title": stage.title,
            "opencv": stage.opencv,
            "parity": stage.parity,
            "numbers": stage.numbers,
            "pictures": files,
        }));
    }
    let index = json!({
        "detector": stages.detector,
        "spec": stages.spec,
        "image": source.display().to_string(),
        "numbers": stages.numbers,
        "stages": entries,
    });
    let index_path = dir.join("index.json");
    let text = serde_json::to_string_pretty(&index).expect("JSON values serialise");
    write_atomic(&index_path, text.as_bytes())?;
    if !html {
        return Ok(index_path);
    }
    let page = out.join(format!("{}.html", stages.detector));
    write_atomic(&page, page_html(stages, source, &rendered).as_bytes())?;
    Ok(page)
}

/// The walk-through page (XHTML-compatible: every element closed).
fn page_html(stages: &Stages, source: &Path, rendered: &[Vec<Value>]) -> String {
    let mut h = String::new();
    let name = stages.detector.to_uppercase();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\"/>\n<title>{name}, stage by stage</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>{name}, stage by stage</h1>\n"
    );
    let _ = writeln!(
        h,
        "<p>Image <code>{}</code>, detector <code>{}</code>. Every picture is a buffer the detector computed (<code>vpr stages</code>).</p>",
        escape(&source.display().to_string()),
        escape(&stages.spec)
    );
    h.push_str(&numbers_table(&stages.numbers));
    let params: Vec<(String, String)> = stages
        .spec
        .split_once(':')
        .map(|(_, r)| {
            r.split(',')
                .filter_map(|kv| kv.split_once('='))
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect()
        })
        .unwrap_or_default();
    if !params.is_empty() {
        h.push_str("<h2>Parameters</h2>\n");
        h.push_str(&numbers_table(&params));
    }
    h.push_str("<h2>The algorithm</h2>\n<div class=\"doc\">\n");
    h.push_str(&markdown(&stages.doc));
    h.push_str("</div>\n");
    let mut previous_doc: Option<&String> = None;
    for (stage, files) in stages.stages.iter().zip(rendered) {
        let _ = writeln!(
            h,
            "<section>\n<h2>Step {}: {}</h2>",
            stage.step,
            escape(stage.title)
        );
        let _ = writeln!(
            h,
            "<p class=\"meta\"><b>OpenCV 4.10.0:</b> <code>modules/{}</code><br/><b>Parity:</b> {}</p>",
            escape(stage.opencv),
            escape(stage.parity)
        );
        if previous_doc == Some(&stage.doc) {
            h.push_str("<p>(Explained by the same module as the step above.)</p>\n");
        } else {
            let _ = writeln!(
                h,
                "<details open=\"open\"><summary>How this step works (module doc)</summary>\n<div class=\"doc\">\n{}</div>\n</details>",
                markdown(&stage.doc)
            );
        }
        previous_doc = Some(&stage.doc);
        h.push_str(&numbers_table(&stage.numbers));
        // Stages with many pictures (levels, octaves) show thumbnails,
        // each linked to its full-size picture: two a row when they come in
        // pairs (AKAZE's Lt beside its Gaussian), three otherwise.
        let class = match files.len() {
            0..=4 => "full",
            n if n % 2 == 0 => "pair",
            _ => "thumb",
        };
        for f in files {
            let file = f["file"].as_str().unwrap_or_default();
            let caption = f["caption"].as_str().unwrap_or_default();
            let _ = writeln!(
                h,
                "<figure class=\"{class}\"><a href=\"{0}/{1}\"><img src=\"{0}/{1}\" alt=\"{2}\"/></a><figcaption>{2} <span class=\"map\">{3}</span></figcaption></figure>",
                stages.detector,
                escape(file),
                escape(caption),
                escape(&mapping_text(&f["mapping"]))
            );
        }
        h.push_str("</section>\n");
    }
    h.push_str("</body>\n</html>\n");
    h
}

const STYLE: &str = "body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.45}\
img{max-width:100%;image-rendering:pixelated;border:1px solid #ccc}\
figure{display:inline-block;margin:.5em;vertical-align:top;max-width:100%}\
figure.thumb{width:31%}figure.pair{width:47%}figure.thumb img,figure.pair img{width:100%}\
figcaption{font-size:.85em;max-width:640px}.map{color:#777}\
table{border-collapse:collapse;font-size:.9em}td{border:1px solid #ddd;padding:2px 6px;overflow-wrap:anywhere}\
.meta{background:#f4f4f4;padding:.5em}.doc{background:#fbfbf4;padding:.2em 1em}\
pre{background:#eee;padding:.5em;overflow:auto}\
table.md{margin:.5em 0}table.md th,table.md td{border:1px solid #ccc;padding:2px 8px;word-break:normal}\
table.md th{background:#eee}";

/// A two-column table of `numbers` (nothing if empty).
fn numbers_table(numbers: &[(String, String)]) -> String {
    if numbers.is_empty() {
        return String::new();
    }
    let mut h = String::from("<table>\n");
    for (k, v) in numbers {
        let _ = writeln!(h, "<tr><td>{}</td><td>{}</td></tr>", escape(k), escape(v));
    }
    h.push_str("</table>\n");
    h
}

/// How the mapping of an index entry reads in a caption.
fn mapping_text(m: &Value) -> String {
    let scale = m["scale"].as_u64().unwrap_or(1);
    let enlarged = if scale > 1 {
        format!(", enlarged ×{scale}")
    } else {
        String::new()
    };
    match m["kind"].as_str() {
        Some("linear") => format!("(0 = {}, 255 = {}{enlarged})", m["min"], m["max"]),
        Some("diverging") => format!(
            "(blue = {}, white = 0, red = {}{enlarged})",
            m["min"], m["max"]
        ),
        _ => format!("({}{enlarged})", m["kind"].as_str().unwrap_or("8-bit")),
    }
}

/// `img` as the smallest lossless PNG of three kinds: 8-bit grayscale when
/// every pixel is gray, indexed when it has at most 256 colours (palette in
/// order of first appearance), RGB otherwise; deflate at its high level.
/// The bytes depend only on the pixels, so pages regenerate identically.
fn encode_png(img: &RgbImage) -> Result<Vec<u8>> {
    let raw = img.as_raw();
    let (color, data, palette) = if raw.chunks_exact(3).all(|p| p[0] == p[1] && p[1] == p[2]) {
        let gray: Vec<u8> = raw.chunks_exact(3).map(|p| p[0]).collect();
        (png::ColorType::Grayscale, gray, None)
    } else {
        let mut index = std::collections::HashMap::new();
        let mut palette: Vec<u8> = Vec::new();
        let mut data = Vec::with_capacity(raw.len() / 3);
        for p in raw.chunks_exact(3) {
            let next = index.len();
            let i = *index.entry([p[0], p[1], p[2]]).or_insert(next);
            if i == next {
                palette.extend_from_slice(p);
            }
            data.push(i);
        }
        if index.len() <= 256 {
            let data = data.into_iter().map(|i| i as u8).collect();
            (png::ColorType::Indexed, data, Some(palette))
        } else {
            (png::ColorType::Rgb, raw.clone(), None)
        }
    };
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, img.width(), img.height());
    encoder.set_color(color);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::High);
    if let Some(p) = palette {
        encoder.set_palette(p);
    }
    let fail = |e: png::EncodingError| Error::caused("cannot encode PNG", e);
    let mut writer = encoder.write_header().map_err(fail)?;
    writer.write_image_data(&data).map_err(fail)?;
    writer.finish().map_err(fail)?;
    Ok(out)
}

/// Colours of the mark tones.
fn tone(t: Tone) -> Rgb<u8> {
    match t {
        Tone::Kept => Rgb([40, 200, 60]),
        Tone::Rejected => Rgb([230, 40, 40]),
        Tone::Note => Rgb([255, 200, 0]),
    }
}

/// A picture as RGB, and its mapping for the index.
fn render(pic: &Picture) -> (RgbImage, Value) {
    let (base, mut mapping) = match &pic.content {
        Content::Gray(g) => (to_rgb(g), json!({"kind": "gray"})),
        Content::Float { image, signed } => float_rgb(image, *signed),
        Content::Histogram(v) => (histogram(v), json!({"kind": "histogram", "max": max_of(v)})),
        Content::Grid {
            cells,
            bins,
            values,
        } => (
            grid(*cells, *bins, values),
            json!({"kind": "grid", "max": max_of(values)}),
        ),
    };
    let longer = base.width().max(base.height()) as usize;
    let drawn = matches!(pic.content, Content::Histogram(_) | Content::Grid { .. });
    let scale = if drawn || longer >= SMALL {
        1
    } else {
        MIN_SIDE.div_ceil(longer.max(1))
    };
    let mut img = enlarge(&base, scale as u32);
    let s = scale as f32;
    // Pixel centres: pixel (x, y) covers [x·s, (x+1)·s).
    let p = |v: f32| v * s + s * 0.5;
    for m in &pic.marks {
        match *m {
            Mark::Circle {
                x,
                y,
                radius,
                tone: t,
            } => {
                let r = ((radius * s).round() as i32).max(1);
                draw_hollow_circle_mut(&mut img, (p(x) as i32, p(y) as i32), r, tone(t));
            }
            Mark::Line {
                x0,
                y0,
                x1,
                y1,
                tone: t,
            } => draw_line_segment_mut(&mut img, (p(x0), p(y0)), (p(x1), p(y1)), tone(t)),
        }
    }
    mapping["scale"] = json!(scale);
    (img, mapping)
}

fn max_of(v: &[f32]) -> f32 {
    v.iter().fold(0.0f32, |m, &x| m.max(x))
}

/// Nearest-neighbour enlargement by `s`.
fn enlarge(img: &RgbImage, s: u32) -> RgbImage {
    if s == 1 {
        return img.clone();
    }
    RgbImage::from_fn(img.width() * s, img.height() * s, |x, y| {
        *img.get_pixel(x / s, y / s)
    })
}

/// A float buffer mapped to colour: linear gray from min to max, or the
/// diverging map for signed data.
fn float_rgb(img: &vpr::image::float::FloatImage, signed: bool) -> (RgbImage, Value) {
    let (lo, hi) = img
        .data()
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let (w, h) = (img.width() as u32, img.height() as u32);
    if signed {
        // A few strong responses would leave the rest white: the scale is
        // the 99.5th percentile of |v|, larger magnitudes saturate.
        let mut mags: Vec<f32> = img.data().iter().map(|v| v.abs()).collect();
        let k = (mags.len() * 995 / 1000).min(mags.len().saturating_sub(1));
        let m = if mags.is_empty() {
            0.0
        } else {
            *mags.select_nth_unstable_by(k, f32::total_cmp).1
        };
        let m = m.max(f32::MIN_POSITIVE);
        let out = RgbImage::from_fn(w, h, |x, y| diverging(img.get(x as usize, y as usize) / m));
        let peak = lo.abs().max(hi.abs());
        (
            out,
            json!({"kind": "diverging", "min": -m, "max": m, "peak": peak}),
        )
    } else {
        let span = (hi - lo).max(f32::MIN_POSITIVE);
        let out = RgbImage::from_fn(w, h, |x, y| {
            let v = ((img.get(x as usize, y as usize) - lo) / span * 255.0).round() as u8;
            Rgb([v, v, v])
        });
        (out, json!({"kind": "linear", "min": lo, "max": hi}))
    }
}

/// Blue (−1), white (0), red (+1), in steps of 1/[`DIVERGING_STEPS`] (so
/// that a picture fits a palette).
fn diverging(t: f32) -> Rgb<u8> {
    let steps = DIVERGING_STEPS as f32;
    let t = (t.clamp(-1.0, 1.0) * steps).round() / steps;
    let (end, a) = if t < 0.0 {
        ([40.0, 80.0, 200.0], -t)
    } else {
        ([200.0, 30.0, 40.0], t)
    };
    let mix = |i: usize| (255.0 + (end[i] - 255.0) * a).round() as u8;
    Rgb([mix(0), mix(1), mix(2)])
}

/// Bars of `v`, scaled to the largest.
fn histogram(v: &[f32]) -> RgbImage {
    let (bar, height) = (16u32, 200u32);
    let mut img = RgbImage::from_pixel(bar * v.len() as u32 + 2, height + 2, Rgb([255, 255, 255]));
    let max = max_of(v).max(f32::MIN_POSITIVE);
    for (i, &x) in v.iter().enumerate() {
        let hpx = ((x / max) * height as f32).round() as u32;
        if hpx > 0 {
            let colour = if x >= 0.8 * max {
                Rgb([200, 30, 40])
            } else {
                Rgb([60, 90, 200])
            };
            let r = Rect::at(1 + (i as u32 * bar) as i32, (height + 1 - hpx) as i32)
                .of_size(bar - 2, hpx);
            draw_filled_rect_mut(&mut img, r, colour);
        }
    }
    img
}

/// A `cells × cells` grid of `bins`-direction stars (direction `k` at
/// `k·360/bins` degrees), each arrow's length its value over the largest.
fn grid(cells: usize, bins: usize, values: &[f32]) -> RgbImage {
    let cell = 80u32;
    let side = cell * cells as u32;
    let mut img = RgbImage::from_pixel(side + 1, side + 1, Rgb([255, 255, 255]));
    for i in 0..=cells as u32 {
        let t = (i * cell) as f32;
        let grey = Rgb([180, 180, 180]);
        draw_line_segment_mut(&mut img, (t, 0.0), (t, side as f32), grey);
        draw_line_segment_mut(&mut img, (0.0, t), (side as f32, t), grey);
    }
    let max = max_of(values).max(f32::MIN_POSITIVE);
    for (c, chunk) in values.chunks_exact(bins).enumerate() {
        let (row, col) = ((c / cells) as f32, (c % cells) as f32);
        let (cx, cy) = ((col + 0.5) * cell as f32, (row + 0.5) * cell as f32);
        for (k, &v) in chunk.iter().enumerate() {
            let a = (k as f32 * 360.0 / bins as f32).to_radians();
            let len = v / max * cell as f32 * 0.48;
            draw_line_segment_mut(
                &mut img,
                (cx, cy),
                (cx + len * a.cos(), cy - len * a.sin()),
                Rgb([200, 30, 40]),
            );
        }
    }
    img
}
