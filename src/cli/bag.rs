//! `vpr bag`: inspect a ROS bag and extract an image topic (see `vpr::bag`).

use std::path::PathBuf;
use vpr::bag::{extract, Bag, BagInfo, FrameOptions};
use vpr::image::Loader;
use vpr::Result;

/// Arguments of `vpr bag`.
#[derive(clap::Args, Debug)]
pub struct BagArgs {
    /// What to do with the bag.
    #[command(subcommand)]
    pub command: BagCommand,
}

/// The subcommands of `vpr bag`.
#[derive(clap::Subcommand, Debug)]
pub enum BagCommand {
    /// List topics, message types, counts, time range, compression and index.
    Info {
        /// The bag file (ROS bag format 2.0).
        bag: PathBuf,
    },
    /// Write an image topic as gray PNGs (frame_000000.png, …) and frames.csv.
    Extract(ExtractArgs),
}

/// Arguments of `vpr bag extract`.
#[derive(clap::Args, Debug)]
pub struct ExtractArgs {
    /// The bag file (ROS bag format 2.0).
    pub bag: PathBuf,
    /// Image topic (sensor_msgs/Image or sensor_msgs/CompressedImage).
    #[arg(long)]
    pub topic: String,
    /// Output folder (created if missing). Not needed with --dry-run.
    #[arg(long, required_unless_present = "dry_run")]
    pub out: Option<PathBuf>,
    /// Keep every N-th message of the topic (≥ 1).
    #[arg(long, default_value_t = 1)]
    pub every: usize,
    /// Skip messages received before this many seconds after the bag's start.
    #[arg(long)]
    pub start: Option<f64>,
    /// Skip messages received after this many seconds after the bag's start.
    #[arg(long)]
    pub end: Option<f64>,
    /// Read and decode every frame, write nothing, report the throughput.
    #[arg(long)]
    pub dry_run: bool,
}

/// Runs `vpr bag`.
pub fn run(args: BagArgs, loader: Loader) -> Result<()> {
    match args.command {
        BagCommand::Info { bag } => {
            let bag = Bag::open(&bag)?;
            warn(bag.warnings());
            let (info, warnings) = bag.info_with_warnings()?;
            warn(&warnings);
            print!("{}", format_info(&bag, &info));
            Ok(())
        }
        BagCommand::Extract(a) => run_extract(a, loader),
    }
}

fn warn(warnings: &[String]) {
    for w in warnings {
        eprintln!("vpr: warning: {w}");
    }
}

fn run_extract(a: ExtractArgs, loader: Loader) -> Result<()> {
    let bag = Bag::open(&a.bag)?;
    let options = FrameOptions {
        every: a.every,
        start_sec: a.start,
        end_sec: a.end,
        loader,
    };
    // On a terminal only; its length is the topic's message count (from the
    // index, or from a scan of an unindexed bag), shortened by --every.
    let bar = {
        use std::io::IsTerminal;
        if std::io::stderr().is_terminal() {
            let n: u64 = bag.info().map_or(0, |info| {
                info.topics
                    .iter()
                    .filter(|t| t.topic == a.topic)
                    .map(|t| t.messages)
                    .sum()
            });
            let bar = indicatif::ProgressBar::new(n.div_ceil(a.every.max(1) as u64));
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{msg:>12} [{bar:30}] {pos}/{len} {elapsed}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            bar.set_message("frames");
            bar
        } else {
            indicatif::ProgressBar::hidden()
        }
    };
    let out = if a.dry_run { None } else { a.out.as_deref() };
    let summary = extract::extract(&bag, &a.topic, &options, out, &|n| {
        bar.set_position(n as u64)
    });
    bar.finish_and_clear();
    let summary = summary?;
    warn(&summary.warnings);
    let size = summary
        .frame_size
        .map_or(String::new(), |(w, h)| format!(" ({w}x{h})"));
    let mb = |b: u64| b as f64 / 1e6;
    let bag_bytes = std::fs::metadata(&a.bag).map(|m| m.len()).unwrap_or(0);
    match out {
        Some(dir) => println!(
            "{}: {} frames of {}{size}, frames.csv; {:.3} s",
            dir.display(),
            summary.frames,
            a.topic,
            summary.elapsed_s
        ),
        None => println!(
            "dry run: {} frames of {}{size}, {:.1} MB of gray pixels; bag {:.1} MB read in {:.4} s ({:.1} MB/s)",
            summary.frames,
            a.topic,
            mb(summary.pixel_bytes),
            mb(bag_bytes),
            summary.elapsed_s,
            mb(bag_bytes) / summary.elapsed_s.max(1e-9)
        ),
    }
    Ok(())
}

/// A ROS time in nanoseconds as `sec.nanosec`.
fn time(ns: u64) -> String {
    format!("{}.{:09}", ns / 1_000_000_000, ns % 1_000_000_000)
}

/// `vpr bag info`'s text, laid out like `rosbag info`.
fn format_info(bag: &Bag, info: &BagInfo) -> String {
    let mut s = String::new();
    let mut line = |k: &str, v: String| s.push_str(&format!("{k:<13}{v}\n"));
    line("path:", bag.path().display().to_string());
    line("version:", "2.0".into());
    line(
        "size:",
        format!(
            "{:.1} KiB ({} bytes)",
            info.size_bytes as f64 / 1024.0,
            info.size_bytes
        ),
    );
    line(
        "index:",
        if info.indexed {
            "yes".into()
        } else {
            "no (sequential scan)".into()
        },
    );
    let comp: Vec<String> = info
        .compression
        .iter()
        .map(|(c, n)| format!("{} [{n}/{}]", c.name(), info.chunks))
        .collect();
    line(
        "compression:",
        if comp.is_empty() {
            "-".into()
        } else {
            comp.join(", ")
        },
    );
    line("chunks:", info.chunks.to_string());
    if let Some((a, b)) = info.time_range_ns {
        line("duration:", format!("{:.3} s", (b - a) as f64 / 1e9));
        line("start:", time(a));
        line("end:", time(b));
    }
    line("messages:", info.messages.to_string());
    let width = info.topics.iter().map(|t| t.topic.len()).max().unwrap_or(0);
    let digits = info
        .topics
        .iter()
        .map(|t| t.messages.to_string().len())
        .max()
        .unwrap_or(1);
    for (i, t) in info.topics.iter().enumerate() {
        line(
            if i == 0 { "topics:" } else { "" },
            format!(
                "{:<width$}  {:>digits$} msgs : {}",
                t.topic, t.messages, t.msg_type
            ),
        );
    }
    s
}
