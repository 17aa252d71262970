//! `vpr detectors [NAME] [--json]`: every detector of the registry with its
//! parameters, printed from the parameter tables (`vpr::features::params`).

use serde_json::{json, Value};
use vpr::features::params::{Kind, ParamInfo};
use vpr::features::registry::{self, DetectorInfo, DetectorSpec, REGISTRY};
use vpr::features::DescriptorKind;

/// Arguments of `vpr detectors`.
#[derive(clap::Args, Debug)]
pub struct DetectorsArgs {
    /// Only this detector (a registry name, such as `orb`).
    pub name: Option<String>,
    /// Print JSON instead of tables.
    #[arg(long)]
    pub json: bool,
}

/// One detector as the listing shows it.
struct Entry {
    info: &'static DetectorInfo,
    params: Vec<ParamInfo>,
    /// The descriptor of the default configuration.
    descriptor: Option<DescriptorKind>,
    /// The canonical spec of OpenCV's defaults.
    canonical: String,
}

fn entry(info: &'static DetectorInfo) -> vpr::Result<Entry> {
    let detector = DetectorSpec::parse(info.name)?.build()?;
    Ok(Entry {
        info,
        params: (info.params)(),
        descriptor: detector.descriptor(),
        canonical: detector.spec(),
    })
}

/// Runs `vpr detectors`.
pub fn run(args: DetectorsArgs) -> vpr::Result<()> {
    let infos: Vec<&'static DetectorInfo> = match &args.name {
        Some(name) => vec![registry::info(name)?],
        None => REGISTRY.iter().collect(),
    };
    let entries = infos
        .into_iter()
        .map(entry)
        .collect::<vpr::Result<Vec<_>>>()?;
    if args.json {
        let list: Vec<Value> = entries.iter().map(to_json).collect();
        println!("{}", json!({ "detectors": list }));
        return Ok(());
    }
    let (full, keypoints): (Vec<&Entry>, Vec<&Entry>) =
        entries.iter().partition(|e| e.descriptor.is_some());
    let mut first = true;
    for (title, group) in [
        ("Detectors (keypoints and descriptors)", full),
        ("Keypoint detectors (keypoints only)", keypoints),
    ] {
        if group.is_empty() {
            continue;
        }
        if !first {
            println!();
        }
        first = false;
        println!("{title}");
        for e in group {
            println!();
            print!("{}", table(e));
        }
    }
    Ok(())
}

/// `binary, 32 bytes` or `float, 128 values`.
fn descriptor_text(d: Option<DescriptorKind>) -> String {
    match d {
        Some(DescriptorKind::Binary { bytes }) => format!("binary, {bytes} bytes"),
        Some(DescriptorKind::Float { len }) => format!("float, {len} values"),
        None => "none (keypoints only)".to_string(),
    }
}

/// One detector's block of text.
fn table(e: &Entry) -> String {
    let i = e.info;
    let mut out = format!("{} - {}\n", i.name, i.summary);
    out.push_str(&format!("  reproduces {}\n", i.factory));
    out.push_str(&format!(
        "  descriptor (defaults): {}",
        descriptor_text(e.descriptor)
    ));
    if let Some(w) = i.default_words {
        out.push_str(&format!("; study vocabulary: {w} words"));
    }
    out.push('\n');
    let header = ["key", "type", "default", "range", "OpenCV", "what it does"];
    let rows: Vec<[String; 6]> = e
        .params
        .iter()
        .map(|p| {
            [
                p.key.to_string(),
                p.kind.type_name().to_string(),
                p.default.clone(),
                p.kind.range(),
                p.opencv.to_string(),
                p.doc.to_string(),
            ]
        })
        .collect();
    let width = |c: usize| {
        rows.iter()
            .map(|r| r[c].chars().count())
            .chain([header[c].len()])
            .max()
            .unwrap_or(0)
    };
    let widths: Vec<usize> = (0..5).map(width).collect();
    let line = |cells: [&str; 6]| {
        let mut l = String::from(" ");
        for (c, cell) in cells.iter().enumerate().take(5) {
            l.push_str(&format!(" {cell:<w$}", w = widths[c]));
        }
        l.push_str(&format!(" {}", cells[5]));
        l.push('\n');
        l
    };
    out.push_str(&line(header));
    for r in &rows {
        out.push_str(&line([&r[0], &r[1], &r[2], &r[3], &r[4], &r[5]]));
    }
    out.push_str(&format!("  canonical spec: {}\n", e.canonical));
    out
}

/// A bound as JSON: a number, or null when unbounded.
fn bound(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

fn to_json(e: &Entry) -> Value {
    let params: Vec<Value> = e
        .params
        .iter()
        .map(|p| {
            let mut v = json!({
                "key": p.key,
                "type": p.kind.type_name(),
                "default": p.default,
                "range": p.kind.range(),
                "opencv": p.opencv,
                "doc": p.doc,
            });
            let extra = match p.kind {
                Kind::Int { min, max } => json!({ "min": min, "max": max }),
                Kind::F32(b) | Kind::F64(b) => {
                    json!({ "min": bound(b.min), "min_open": b.min_open, "max": bound(b.max) })
                }
                Kind::Bool => json!({ "choices": ["true", "false"] }),
                Kind::Choice(c) => json!({ "choices": c }),
            };
            if let (Value::Object(o), Value::Object(x)) = (&mut v, extra) {
                o.extend(x);
            }
            v
        })
        .collect();
    let descriptor = match e.descriptor {
        Some(DescriptorKind::Binary { bytes }) => json!({ "type": "binary", "bytes": bytes }),
        Some(DescriptorKind::Float { len }) => json!({ "type": "float", "values": len }),
        None => Value::Null,
    };
    json!({
        "name": e.info.name,
        "kind": if e.descriptor.is_some() { "detector" } else { "keypoints" },
        "factory": e.info.factory,
        "summary": e.info.summary,
        "descriptor": descriptor,
        "default_words": e.info.default_words,
        "canonical": e.canonical,
        "params": params,
    })
}
