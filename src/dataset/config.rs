//! datasets.toml: the catalogue of datasets, and turning an entry (or an
//! ad-hoc folder pair) into a checked [`Dataset`].
//!
//! The schema is documented in the [module docs of `dataset`](super); this
//! module parses it with serde (unknown keys are errors, so a typo cannot be
//! silently ignored), checks it, and resolves paths against the data root.
//!
//! Alternatives are serde enums, so a parsed entry cannot hold two of them
//! or none: a ground truth is a [`GroundTruthSpec`] (`csv` or `tolerance`),
//! a training set a [`Training`] (`path` or `dataset`), and where a
//! sequence's images come from a [`SequenceSource`] (`path`, or `bag` and
//! `topic`). A new kind of
//! source is one variant of [`SequenceSource`] (with its table's keys) and
//! its arm where a sequence is opened (`open_sequence`, in
//! [`DatasetsFile::open`]). Errors while parsing name the file, the line
//! and, when the entry has a name, the dataset.

use super::ground_truth::{from_tolerance, read_csv};
use super::synthetic::{self, SyntheticParams};
use super::{Dataset, FolderSource, GroundTruth, ImageSource, QuerySequence};
use crate::bag::{BagSource, FrameOptions};
use crate::error::{Error, Result};
use crate::image::Loader;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Environment variable naming the data root when `--data-root` is not given.
pub const DATA_ROOT_ENV: &str = "VPR_DATA_ROOT";

/// The repository's datasets.toml, embedded so the binary runs anywhere.
pub const EMBEDDED_DATASETS: &str = include_str!("../../datasets.toml");

/// Name the embedded datasets.toml is reported under in messages.
pub const EMBEDDED_NAME: &str = "<embedded datasets.toml>";

/// Name of the entry `vpr eval` runs without arguments.
pub const DEFAULT_DATASET: &str = "synthetic";

/// Name of a dataset assembled from `--reference/--query/--ground-truth`.
pub const ADHOC_NAME: &str = "adhoc";

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Document {
    #[serde(default, rename = "dataset")]
    datasets: Vec<Entry>,
}

/// The same document, untyped, with where each entry is defined: names the
/// entry a typed parse error falls in.
#[derive(Deserialize)]
struct Spans {
    #[serde(default, rename = "dataset")]
    datasets: Vec<toml::Spanned<toml::Table>>,
}

/// Whether a dataset is read from image folders or generated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    /// Folders of images under the data root.
    Folder,
    /// Rendered by [`synthetic`] from the embedded photographs.
    Synthetic,
}

/// Where the dictionary's training images come from: `{ path = "DIR" }`
/// or `{ dataset = "NAME" }`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Training {
    /// A folder, relative to the data root (or absolute).
    Path(String),
    /// The training folder of another entry (e.g. `vase-jbl`), whose
    /// `training` must be a `path`.
    Dataset(String),
}

/// A ground-truth rule: `{ csv = "FILE" }` or `{ tolerance = n }`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GroundTruthSpec {
    /// A `query,refs` CSV file, relative to the data root (or absolute).
    Csv(String),
    /// Frame-index tolerance `n`: query `q` matches references `|q − r| ≤ n`.
    Tolerance(#[serde(deserialize_with = "saturating_size")] usize),
}

/// Reads a count as a u64 and saturates it to a usize: `tolerance` and
/// `every` beyond a 32-bit usize mean the same as `usize::MAX` there (every
/// frame matches; only the first message is kept), where serde's own usize
/// would refuse them as "expected usize" on 32 bits only.
fn saturating_size<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<usize, D::Error> {
    Ok(usize::try_from(u64::deserialize(d)?).unwrap_or(usize::MAX))
}

fn saturating_every<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<Option<usize>, D::Error> {
    saturating_size(d).map(Some)
}

/// The keys of the tables that hold one of several alternatives, for the
/// message when a table gives none or several of them.
const ALTERNATIVES: [(&str, &str); 2] = [
    ("ground_truth", "`csv = \"FILE\"`, `tolerance = n`"),
    ("training", "`path = \"DIR\"`, `dataset = \"NAME\"`"),
];

/// Where the images of a sequence come from, told apart by the keys of its
/// `[[dataset.sequence]]` table besides `name`, `angle_deg` and
/// `ground_truth`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(
    untagged,
    expecting = "a sequence needs `path = \"DIR\"` (its image folder) or `bag = \"FILE\"` and `topic = \"NAME\"` (an image topic of a ROS bag; optional `every = n`); its other keys are `name`, `angle_deg`, `ground_truth`"
)]
pub enum SequenceSource {
    /// A folder of images.
    Folder(FolderSequence),
    /// An image topic of a ROS bag.
    Bag(BagSequence),
}

/// `path = "DIR"`: a sequence read from a folder of images in file-name
/// order ([`FolderSource`]).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FolderSequence {
    /// Image folder, relative to the data root (or absolute).
    pub path: String,
}

/// `bag = "FILE"`, `topic = "NAME"`, optional `every = n`: a sequence read
/// straight from an image topic of a ROS bag ([`crate::bag::BagSource`]),
/// frames named `frame_000000`, … in message order.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BagSequence {
    /// The bag (format 2.0), relative to the data root (or absolute).
    pub bag: String,
    /// Its image topic (`sensor_msgs/Image` or `sensor_msgs/CompressedImage`).
    pub topic: String,
    /// Keep every n-th message of the topic (≥ 1; default 1).
    #[serde(default, deserialize_with = "saturating_every")]
    pub every: Option<usize>,
}

/// One image sequence of a folder dataset.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct Sequence {
    /// Sequence name, unique in the entry (e.g. `15deg`).
    pub name: String,
    /// Camera angle, degrees, if the dataset records one.
    pub angle_deg: Option<f64>,
    /// Ground truth of this sequence as a query (overrides the entry's).
    pub ground_truth: Option<GroundTruthSpec>,
    /// Where its images come from. Unknown keys of the table are refused
    /// here, as no source takes them.
    #[serde(flatten)]
    pub source: SequenceSource,
}

/// One `[[dataset]]` entry of datasets.toml.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Entry {
    /// Unique name, used by `--dataset`.
    pub name: String,
    /// How to cite the dataset.
    pub citation: String,
    /// Licence or terms of use.
    pub licence: Option<String>,
    /// Where to obtain it.
    pub url: Option<String>,
    /// `folder` or `synthetic`.
    pub kind: Kind,
    /// Dictionary training images (folder datasets; default: the reference folder).
    pub training: Option<Training>,
    /// Name of the sequence the map is built from.
    pub reference: Option<String>,
    /// Names of the query sequences (default: every sequence but the reference).
    pub queries: Option<Vec<String>>,
    /// The sequences (folder datasets).
    #[serde(default, rename = "sequence")]
    pub sequences: Vec<Sequence>,
    /// Ground truth for queries that state none of their own.
    pub ground_truth: Option<GroundTruthSpec>,
    /// Generation parameters (synthetic datasets).
    pub synthetic: Option<SyntheticParams>,
}

/// Options applied when a datasets.toml entry is opened.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OpenOptions {
    /// The data root (`--data-root`, else `VPR_DATA_ROOT`); relative paths
    /// of folder datasets are resolved against it.
    pub data_root: Option<PathBuf>,
    /// Overrides the synthetic entry's `half_size` (`--half-size`/`--full-size`).
    pub half_size: Option<bool>,
    /// How folder and bag images are decoded (the CLI's `--max-pixels`).
    pub loader: Loader,
}

impl OpenOptions {
    /// Options with the data root taken from `cli`, else from [`DATA_ROOT_ENV`].
    pub fn with_data_root(cli: Option<PathBuf>) -> OpenOptions {
        let data_root = cli.or_else(|| std::env::var_os(DATA_ROOT_ENV).map(PathBuf::from));
        OpenOptions {
            data_root,
            half_size: None,
            loader: Loader::default(),
        }
    }
}

/// A parsed datasets.toml.
#[derive(Clone, Debug)]
pub struct DatasetsFile {
    path: PathBuf,
    entries: Vec<Entry>,
}

/// 1-based line of byte `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// The name of the `[[dataset]]` entry that byte `offset` of `text` falls
/// in, if the text is valid TOML and that entry has a string name. An
/// entry's span may cover its own keys only, not its sub-tables (sequences,
/// synthetic parameters), which TOML places after it and before the next
/// entry: the entry is the last one starting at or before `offset`.
fn entry_at(text: &str, offset: usize) -> Option<String> {
    let spans: Spans = toml::from_str(text).ok()?;
    let entry = spans
        .datasets
        .iter()
        .take_while(|e| e.span().start <= offset)
        .last()?;
    entry.get_ref().get("name")?.as_str().map(str::to_string)
}

/// The message for a table of alternatives (see [`ALTERNATIVES`]) on
/// 1-based `line` of `text` that gives none or several of them.
fn one_of(text: &str, line: usize) -> Option<String> {
    let (key, _) = text.lines().nth(line - 1)?.split_once('=')?;
    let key = key.trim();
    let (_, keys) = ALTERNATIVES.iter().find(|(k, _)| *k == key)?;
    Some(format!("`{key}` needs exactly one of {keys}"))
}

impl DatasetsFile {
    /// Reads and checks the datasets.toml at `path`.
    pub fn read(path: &Path) -> Result<DatasetsFile> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        DatasetsFile::parse(&text, path)
    }

    /// The embedded copy of the repository's datasets.toml.
    pub fn embedded() -> Result<DatasetsFile> {
        DatasetsFile::parse(EMBEDDED_DATASETS, Path::new(EMBEDDED_NAME))
    }

    /// Parses and checks datasets.toml `text`; `path` names it in messages.
    pub fn parse(text: &str, path: &Path) -> Result<DatasetsFile> {
        let doc: Document = toml::from_str(text).map_err(|e| {
            let mut message = e.message().trim().to_string();
            if let Some(span) = e.span() {
                let line = line_of(text, span.start);
                if message.starts_with("wanted exactly 1 element") {
                    message = one_of(text, line).unwrap_or(message);
                }
                message = match entry_at(text, span.start) {
                    Some(name) => format!("line {line}: dataset `{name}`: {message}"),
                    None => format!("line {line}: {message}"),
                };
            }
            Error::Format {
                path: path.to_path_buf(),
                message,
                source: Some(Box::new(e)),
            }
        })?;
        let file = DatasetsFile {
            path: path.to_path_buf(),
            entries: doc.datasets,
        };
        file.check()?;
        Ok(file)
    }

    /// The file's path (or [`EMBEDDED_NAME`]).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The entries, in file order.
    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    /// The entry called `name`.
    pub fn get(&self, name: &str) -> Result<&Entry> {
        self.entries.iter().find(|e| e.name == name).ok_or_else(|| {
            let known: Vec<&str> = self.entries.iter().map(|e| e.name.as_str()).collect();
            Error::format(
                &self.path,
                format!("no dataset named `{name}` (known: {})", known.join(", ")),
            )
        })
    }

    fn fail(&self, entry: &str, message: impl std::fmt::Display) -> Error {
        Error::format(&self.path, format!("dataset `{entry}`: {message}"))
    }

    /// Structural checks that need no file system.
    fn check(&self) -> Result<()> {
        for (i, e) in self.entries.iter().enumerate() {
            if e.name.is_empty() {
                return Err(Error::format(
                    &self.path,
                    format!("dataset #{} has an empty name", i + 1),
                ));
            }
            if self.entries[..i].iter().any(|o| o.name == e.name) {
                return Err(self.fail(&e.name, "name used twice"));
            }
            match e.kind {
                Kind::Synthetic => {
                    if !e.sequences.is_empty() || e.reference.is_some() || e.training.is_some() {
                        return Err(self.fail(
                            &e.name,
                            "a synthetic dataset takes its sequences and training images from \
                             [dataset.synthetic], not `sequence`, `reference` or `training`",
                        ));
                    }
                    // Checked here too, not only when the dataset is
                    // generated: a bad value is reported with the file.
                    if let Some(p) = &e.synthetic {
                        p.validate().map_err(|err| self.fail(&e.name, err))?;
                    }
                }
                Kind::Folder => self.check_folder(e)?,
            }
        }
        Ok(())
    }

    fn check_folder(&self, e: &Entry) -> Result<()> {
        if e.synthetic.is_some() {
            return Err(self.fail(&e.name, "[dataset.synthetic] needs kind = \"synthetic\""));
        }
        for (i, s) in e.sequences.iter().enumerate() {
            if e.sequences[..i].iter().any(|o| o.name == s.name) {
                return Err(self.fail(&e.name, format!("sequence `{}` defined twice", s.name)));
            }
        }
        let Some(reference) = &e.reference else {
            if e.queries.is_some() {
                return Err(self.fail(&e.name, "`queries` without a `reference`"));
            }
            return Ok(());
        };
        self.sequence(e, reference, "reference")?;
        if self.query_names(e).is_empty() {
            return Err(self.fail(&e.name, "has no query sequence"));
        }
        for q in self.query_names(e) {
            let seq = self.sequence(e, q, "query")?;
            if q == reference {
                return Err(self.fail(&e.name, format!("`{q}` is both reference and query")));
            }
            self.ground_truth(e, seq)?;
        }
        self.training_path(e)?;
        Ok(())
    }

    /// The sequence of `e` called `name`, the entry's `role` (reference or query).
    fn sequence<'a>(&self, e: &'a Entry, name: &str, role: &str) -> Result<&'a Sequence> {
        e.sequences
            .iter()
            .find(|s| s.name == name)
            .ok_or_else(|| self.fail(&e.name, format!("{role} `{name}` is not a sequence")))
    }

    /// The ground truth of query sequence `seq` of `e`: its own, else the entry's.
    fn ground_truth<'a>(&self, e: &'a Entry, seq: &'a Sequence) -> Result<&'a GroundTruthSpec> {
        seq.ground_truth
            .as_ref()
            .or(e.ground_truth.as_ref())
            .ok_or_else(|| self.fail(&e.name, format!("query `{}` has no ground truth", seq.name)))
    }

    /// The training folder of `e` and how to describe it, or `None` for the
    /// default (the reference folder). `training = { dataset = … }` takes the
    /// other entry's, which must be a `path`.
    fn training_path<'a>(&'a self, e: &'a Entry) -> Result<Option<(&'a str, String)>> {
        match &e.training {
            None => Ok(None),
            Some(Training::Path(path)) => Ok(Some((path, "training set".to_string()))),
            Some(Training::Dataset(other)) => match &self.get(other)?.training {
                Some(Training::Path(path)) => {
                    Ok(Some((path, format!("training set (from `{other}`)"))))
                }
                _ => Err(self.fail(
                    &e.name,
                    format!("training dataset `{other}` has no `training.path`"),
                )),
            },
        }
    }

    fn query_names<'a>(&self, e: &'a Entry) -> Vec<&'a str> {
        match &e.queries {
            Some(q) => q.iter().map(String::as_str).collect(),
            None => e
                .sequences
                .iter()
                .map(|s| s.name.as_str())
                .filter(|n| Some(*n) != e.reference.as_deref())
                .collect(),
        }
    }

    /// Opens the entry called `name` as a [`Dataset`]: generates it
    /// (synthetic) or lists and checks its folders and ground truth (folder).
    pub fn open(&self, name: &str, options: &OpenOptions) -> Result<Dataset> {
        let e = self.get(name)?;
        match e.kind {
            Kind::Synthetic => {
                let mut params = e.synthetic.clone().unwrap_or_default();
                if let Some(half) = options.half_size {
                    params.half_size = half;
                }
                synthetic::dataset(&e.name, &params)
                    .map_err(|err| Error::format(&self.path, format!("dataset `{name}`: {err}")))
            }
            Kind::Folder if options.half_size.is_some() => Err(Error::invalid(format!(
                "dataset `{name}` is a folder dataset: --half-size and --full-size apply to synthetic datasets only"
            ))),
            Kind::Folder => self.open_folder(e, options),
        }
    }

    fn open_folder(&self, e: &Entry, options: &OpenOptions) -> Result<Dataset> {
        let Some(reference) = &e.reference else {
            return Err(self.fail(
                &e.name,
                "has no reference sequence (it is a training set only; use it as \
                 `training = { dataset = \"...\" }` of another entry)",
            ));
        };
        let resolve = |p: &str, what: &str| -> Result<PathBuf> {
            let p = Path::new(p);
            if p.is_absolute() {
                return Ok(p.to_path_buf());
            }
            let root = options.data_root.as_ref().ok_or_else(|| {
                Error::invalid(format!(
                    "dataset `{}` ({what}) needs the data root: pass --data-root DIR or set {DATA_ROOT_ENV}",
                    e.name
                ))
            })?;
            if !root.is_dir() {
                return Err(Error::format(
                    root,
                    format!("data root of dataset `{}` is not a folder", e.name),
                ));
            }
            Ok(root.join(p))
        };
        let open_folder = |path: &str, what: String| -> Result<FolderSource> {
            let dir = resolve(path, &what)?;
            FolderSource::open(&dir)
                .map(|f| f.with_loader(options.loader))
                .map_err(|err| in_context(err, &format!("dataset `{}`, {what}", e.name)))
        };
        let open_sequence = |seq: &Sequence| -> Result<Box<dyn ImageSource + Send>> {
            let what = format!("sequence `{}`", seq.name);
            match &seq.source {
                SequenceSource::Folder(FolderSequence { path }) => {
                    Ok(Box::new(open_folder(path, what)?))
                }
                SequenceSource::Bag(BagSequence { bag, topic, every }) => {
                    let context = format!("dataset `{}`, {what}", e.name);
                    let file = resolve(bag, &what)?;
                    let frames = FrameOptions {
                        every: every.unwrap_or(1),
                        loader: options.loader,
                        ..FrameOptions::default()
                    };
                    let source = BagSource::open(&file, topic, &frames)
                        .map_err(|err| in_context(err, &context))?;
                    // An evaluation on the intact part of a truncated bag
                    // would silently mismatch its ground truth.
                    if source.truncated() {
                        return Err(in_context(
                            Error::format(
                                &file,
                                format!("truncated: {}", source.warnings().join("; ")),
                            ),
                            &context,
                        ));
                    }
                    Ok(Box::new(source))
                }
            }
        };
        let ref_seq = self.sequence(e, reference, "reference")?;
        let reference_source = open_sequence(ref_seq)?;
        let reference_names = names(reference_source.as_ref());
        let mut queries = Vec::new();
        for q in self.query_names(e) {
            let seq = self.sequence(e, q, "query")?;
            let images = open_sequence(seq)?;
            let ground_truth = match self.ground_truth(e, seq)? {
                GroundTruthSpec::Csv(csv) => {
                    let path = resolve(csv, &format!("ground truth of `{q}`"))?;
                    read_csv(&path, &names(images.as_ref()), &reference_names).map_err(|err| {
                        in_context(err, &format!("dataset `{}`, ground truth of `{q}`", e.name))
                    })?
                }
                GroundTruthSpec::Tolerance(n) => {
                    from_tolerance(images.len(), reference_source.len(), *n)
                }
            };
            queries.push(QuerySequence {
                name: q.to_string(),
                angle_deg: seq.angle_deg,
                images,
                ground_truth,
            });
        }
        let training: Box<dyn ImageSource + Send> = match self.training_path(e)? {
            None => open_sequence(ref_seq)?,
            Some((path, what)) => Box::new(open_folder(path, what)?),
        };
        Ok(Dataset {
            name: e.name.clone(),
            training,
            reference: reference_source,
            queries,
        })
    }
}

fn names(source: &dyn ImageSource) -> Vec<String> {
    (0..source.len()).map(|i| source.name(i)).collect()
}

/// `err` with `context` (see [`Error::context`]).
pub(crate) fn in_context(err: Error, context: &str) -> Error {
    err.context(context)
}

/// An ad-hoc dataset: a reference folder, a query folder and its
/// ground-truth CSV; the dictionary is trained on `training`, or on the
/// reference folder when `None`. Images are decoded by `loader`.
pub fn adhoc(
    reference: &Path,
    query: &Path,
    ground_truth: &Path,
    training: Option<&Path>,
    loader: Loader,
) -> Result<Dataset> {
    let open = |dir: &Path, flag: &str| {
        FolderSource::open(dir)
            .map(|f| f.with_loader(loader))
            .map_err(|e| in_context(e, flag))
    };
    let reference_source = open(reference, "--reference")?;
    let images = open(query, "--query")?;
    let truth: GroundTruth = read_csv(ground_truth, &names(&images), &names(&reference_source))?;
    let training: Box<dyn ImageSource + Send> = match training {
        Some(dir) => Box::new(open(dir, "--training")?),
        None => Box::new(reference_source.clone()),
    };
    let name = query
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "query".to_string());
    Ok(Dataset {
        name: ADHOC_NAME.to_string(),
        training,
        reference: Box::new(reference_source),
        queries: vec![QuerySequence {
            name,
            angle_deg: None,
            images: Box::new(images),
            ground_truth: truth,
        }],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const FOLDER: &str = r#"
[[dataset]]
name = "tiny"
citation = "test"
kind = "folder"
reference = "ref"
ground_truth = { tolerance = 1 }

[[dataset.sequence]]
name = "ref"
path = "r"

[[dataset.sequence]]
name = "q"
path = "q"
angle_deg = 30.0
"#;

    fn write_png(dir: &Path, name: &str) {
        std::fs::create_dir_all(dir).unwrap();
        let img = crate::image::GrayImage::filled(8, 8, 7);
        crate::image::save_png(&img, dir.join(name)).unwrap();
    }

    #[test]
    fn embedded_file_parses_and_names_the_default() {
        let file = DatasetsFile::embedded().unwrap();
        let e = file.get(DEFAULT_DATASET).unwrap();
        assert_eq!(e.kind, Kind::Synthetic);
        for name in ["lagout", "corvin", "oldcity", "vase-jbl"] {
            assert!(file.get(name).is_ok(), "{name}");
        }
    }

    /// Found by `examples/fuzz` (issue 17): these 90-byte files parsed, and
    /// `vpr eval` on them then aborted allocating 16 TB of poses (frames =
    /// 10¹²) or a 14 PB strip (strip_height = 10⁸).
    #[test]
    fn synthetic_sizes_that_would_exhaust_memory_are_refused_at_parse() {
        for (key, message) in [
            ("frames = 1000000000000", "frames = 1000000000000 (at most 100000)"),
            ("frames = 100000\nquery_angles_deg = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0]", "100000 frames × 11 sequences"),
            ("strip_height = 100000000", "strip_height = 100000000 (at most 4096)"),
            ("supersample = 1000000000000", "supersample = 1000000000000 (at most 8)"),
            ("strip_variants = 1000000000000", "strip_variants = 1000000000000 (at most"),
        ] {
            let text = format!(
                "[[dataset]]\nname = \"syn\"\ncitation = \"x\"\nkind = \"synthetic\"\n[dataset.synthetic]\n{key}\n"
            );
            let e = DatasetsFile::parse(&text, Path::new("hostile.toml")).unwrap_err().to_string();
            assert!(e.contains("hostile.toml") && e.contains("dataset `syn`") && e.contains(message), "{e}");
        }
    }

    /// Counts beyond a 32-bit usize parse on every target (as `usize::MAX`
    /// there, which means the same), instead of serde's "expected usize"
    /// on 32 bits only.
    #[test]
    fn counts_beyond_32_bits_parse_on_every_target() {
        let huge = 10_000_000_000_000u64;
        let text = FOLDER
            .replace("{ tolerance = 1 }", &format!("{{ tolerance = {huge} }}"))
            .replace(
                "path = \"q\"",
                &format!("bag = \"q.bag\"\ntopic = \"/cam\"\nevery = {huge}"),
            );
        let file = DatasetsFile::parse(&text, Path::new("huge.toml")).unwrap();
        let e = file.get("tiny").unwrap();
        let expected = usize::try_from(huge).unwrap_or(usize::MAX);
        assert_eq!(e.ground_truth, Some(GroundTruthSpec::Tolerance(expected)));
        assert!(matches!(
            &e.sequences[1].source,
            SequenceSource::Bag(b) if b.every == Some(expected)
        ));
    }

    #[test]
    fn embedded_synthetic_entry_uses_the_documented_defaults() {
        let file = DatasetsFile::embedded().unwrap();
        let params = file
            .get(DEFAULT_DATASET)
            .unwrap()
            .synthetic
            .clone()
            .unwrap();
        assert_eq!(params, SyntheticParams::default());
    }

    #[test]
    fn folder_dataset_resolves_against_the_data_root() {
        let root = tempfile::tempdir().unwrap();
        for i in 0..3 {
            write_png(&root.path().join("r"), &format!("{i}.png"));
            write_png(&root.path().join("q"), &format!("{i}.png"));
        }
        let file = DatasetsFile::parse(FOLDER, Path::new("d.toml")).unwrap();
        let options = OpenOptions::with_data_root(Some(root.path().to_path_buf()));
        let data = file.open("tiny", &options).unwrap();
        assert_eq!(data.reference.len(), 3);
        assert_eq!(data.queries.len(), 1);
        assert_eq!(data.queries[0].angle_deg, Some(30.0));
        assert_eq!(data.queries[0].ground_truth.matches[0], vec![0, 1]);
        assert_eq!(data.training.len(), 3);
    }

    #[test]
    fn missing_root_and_folders_are_named() {
        let file = DatasetsFile::parse(FOLDER, Path::new("d.toml")).unwrap();
        let err = file
            .open("tiny", &OpenOptions::default())
            .unwrap_err()
            .to_string();
        assert!(err.contains("tiny") && err.contains(DATA_ROOT_ENV), "{err}");
        let root = tempfile::tempdir().unwrap();
        let options = OpenOptions::with_data_root(Some(root.path().to_path_buf()));
        let err = file.open("tiny", &options).unwrap_err().to_string();
        assert!(
            err.contains("sequence `ref`")
                && err.contains(&root.path().join("r").display().to_string()),
            "{err}"
        );
        let err = file.open("nope", &options).unwrap_err().to_string();
        assert!(
            err.contains("no dataset named `nope`") && err.contains("tiny"),
            "{err}"
        );
    }

    #[test]
    fn malformed_toml_names_file_and_line() {
        let err = DatasetsFile::parse(
            "[[dataset]]\nname = \"x\"\nkind = \"floder\"\n",
            Path::new("bad.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(err.starts_with("bad.toml: line 3:"), "{err}");
        let err = DatasetsFile::parse("[[dataset]\n", Path::new("bad.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("bad.toml: line 1:"), "{err}");
        let err = DatasetsFile::parse("[[dataset]]\nnmae = 1\n", Path::new("bad.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("line ") && err.contains("nmae"), "{err}");
    }

    #[test]
    fn semantic_errors_name_the_dataset() {
        let cases = [
            (
                FOLDER.replace("reference = \"ref\"", "reference = \"zzz\""),
                "reference `zzz`",
            ),
            (
                FOLDER.replace("ground_truth = { tolerance = 1 }", ""),
                "query `q` has no ground truth",
            ),
            (
                FOLDER.replace("{ tolerance = 1 }", "{ tolerance = 1, csv = \"a.csv\" }"),
                "exactly one of",
            ),
            (format!("{FOLDER}\n{FOLDER}"), "name used twice"),
            (
                FOLDER.replace("reference = \"ref\"", "reference = \"ref\"\nqueries = []"),
                "no query sequence",
            ),
        ];
        for (text, expected) in cases {
            let err = DatasetsFile::parse(&text, Path::new("d.toml"))
                .unwrap_err()
                .to_string();
            assert!(err.contains("dataset `") && err.contains(expected), "{err}");
        }
    }

    #[test]
    fn schema_errors_name_line_dataset_and_problem() {
        let cases = [
            (
                FOLDER.replace("{ tolerance = 1 }", "{ tolerance = 1, csv = \"a.csv\" }"),
                "line 7: dataset `tiny`: `ground_truth` needs exactly one of `csv",
            ),
            (
                FOLDER.replace("{ tolerance = 1 }", "{}"),
                "line 7: dataset `tiny`: `ground_truth` needs exactly one of `csv",
            ),
            (
                FOLDER.replace(
                    "{ tolerance = 1 }",
                    "{ tolerance = 1 }\ntraining = { path = \"t\", dataset = \"x\" }",
                ),
                "line 8: dataset `tiny`: `training` needs exactly one of `path",
            ),
            (
                FOLDER.replace("{ tolerance = 1 }", "{ csvv = \"a.csv\" }"),
                "line 7: dataset `tiny`: unknown variant `csvv`, expected `csv` or `tolerance`",
            ),
            (
                FOLDER.replace("path = \"q\"", "pth = \"q\""),
                "dataset `tiny`: a sequence needs `path = \"DIR\"`",
            ),
            (
                FOLDER.replace("path = \"q\"", "path = \"q\"\nframes = 3"),
                "dataset `tiny`: a sequence needs `path = \"DIR\"`",
            ),
        ];
        for (text, expected) in cases {
            let err = DatasetsFile::parse(&text, Path::new("d.toml"))
                .unwrap_err()
                .to_string();
            assert!(
                err.starts_with("d.toml: line ") && err.contains(expected),
                "{err}"
            );
        }
    }

    #[test]
    fn adhoc_checks_its_inputs() {
        let dir = tempfile::tempdir().unwrap();
        let (r, q) = (dir.path().join("ref"), dir.path().join("qry"));
        for i in 0..2 {
            write_png(&r, &format!("r{i}.png"));
            write_png(&q, &format!("q{i}.png"));
        }
        let gt = dir.path().join("gt.csv");
        std::fs::write(&gt, "query,refs\nq0.png,r0.png\nq1.png,r1.png;r0.png\n").unwrap();
        let data = adhoc(&r, &q, &gt, None, Loader::default()).unwrap();
        assert_eq!(data.name, ADHOC_NAME);
        assert_eq!(data.queries[0].name, "qry");
        assert_eq!(
            data.queries[0].ground_truth.matches,
            vec![vec![0], vec![0, 1]]
        );
        std::fs::write(&gt, "q0.png,r7.png\n").unwrap();
        let err = adhoc(&r, &q, &gt, None, Loader::default())
            .unwrap_err()
            .to_string();
        assert!(err.contains("gt.csv") && err.contains("line 1"), "{err}");
        let empty = dir.path().join("empty");
        std::fs::create_dir(&empty).unwrap();
        let err = adhoc(&r, &empty, &gt, None, Loader::default())
            .unwrap_err()
            .to_string();
        assert!(err.contains("--query") && err.contains("empty"), "{err}");
    }
}
