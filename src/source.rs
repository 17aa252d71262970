//! Where images come from: a folder on disk, frames in memory, or a generator.
//!
//! The pipeline reads images through [`ImageSource`] so that a map can be
//! built from a folder of photographs or from the synthetic generator without
//! writing frames to disk, and so that images are decoded one at a time inside
//! the parallel extraction loop instead of all being held in memory.

use crate::error::{Error, Result};
use crate::image::{GrayImage, Loader};
use std::path::{Path, PathBuf};

/// An indexed, thread-safe collection of gray images.
pub trait ImageSource: Sync {
    /// Number of images.
    fn len(&self) -> usize;

    /// `true` when there are no images.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// A stable name for image `i` (a file name, or a frame name).
    fn name(&self, i: usize) -> String;

    /// Loads (or renders) image `i`.
    fn load(&self, i: usize) -> Result<GrayImage>;
}

/// File extensions (lower case) that [`FolderSource`] picks up.
#[doc(hidden)]
pub const IMAGE_EXTENSIONS: [&str; 3] = ["png", "jpg", "jpeg"];

/// The image files of one folder (not recursive), sorted by file name.
#[derive(Clone, Debug)]
pub struct FolderSource {
    dir: PathBuf,
    files: Vec<PathBuf>,
    loader: Loader,
}

impl FolderSource {
    /// Lists the images of `dir`. Fails if `dir` is not a readable folder or
    /// holds no image file.
    pub fn open(dir: impl AsRef<Path>) -> Result<FolderSource> {
        let dir = dir.as_ref();
        let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
        let mut files = Vec::new();
        for entry in entries {
            let path = entry.map_err(|e| Error::io(dir, e))?.path();
            let is_image = path
                .extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()));
            if is_image && path.is_file() {
                files.push(path);
            }
        }
        if files.is_empty() {
            return Err(Error::format(
                dir,
                format!(
                    "folder holds no image ({} files)",
                    IMAGE_EXTENSIONS.join(", ")
                ),
            ));
        }
        files.sort();
        Ok(FolderSource {
            dir: dir.to_path_buf(),
            files,
            loader: Loader::default(),
        })
    }

    /// The same folder, its images decoded by `loader` (by default
    /// [`Loader::default`]).
    pub fn with_loader(self, loader: Loader) -> FolderSource {
        FolderSource { loader, ..self }
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The image paths, in index order.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }
}

impl ImageSource for FolderSource {
    fn len(&self) -> usize {
        self.files.len()
    }

    fn name(&self, i: usize) -> String {
        self.files[i]
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    }

    fn load(&self, i: usize) -> Result<GrayImage> {
        self.loader.load(&self.files[i])
    }
}

/// Images already in memory, with their names.
#[derive(Clone, Debug, Default)]
pub struct MemorySource {
    /// (name, image) pairs in index order.
    pub images: Vec<(String, GrayImage)>,
}

impl ImageSource for MemorySource {
    fn len(&self) -> usize {
        self.images.len()
    }

    fn name(&self, i: usize) -> String {
        self.images[i].0.clone()
    }

    fn load(&self, i: usize) -> Result<GrayImage> {
        Ok(self.images[i].1.clone())
    }
}

/// One of `count` deterministic shares of a source's images, for a job
/// array of `count` workers (`--shard INDEX/COUNT`): worker `index` takes
/// the images `⌊index·n/count⌋ … ⌊(index+1)·n/count⌋ − 1` of the `n`, so
/// the shares are contiguous, in source order, differ in size by at most
/// one, and put end to end in index order are the whole source.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// This worker's share, `0 … count − 1`.
    pub index: usize,
    /// Number of shares (≥ 1).
    pub count: usize,
}

impl Shard {
    /// The whole source: `0/1`.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Parses `INDEX/COUNT` (`0 ≤ INDEX < COUNT`).
    pub fn parse(s: &str) -> Result<Shard> {
        let bad = || {
            Error::invalid(format!(
                "shard `{s}`: expected INDEX/COUNT with 0 ≤ INDEX < COUNT (e.g. 0/4)"
            ))
        };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index = i.trim().parse().map_err(|_| bad())?;
        let count = n.trim().parse().map_err(|_| bad())?;
        if index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// The indices of this share of `n` images.
    pub fn range(self, n: usize) -> std::ops::Range<usize> {
        let at = |i: usize| (i as u128 * n as u128 / self.count.max(1) as u128) as usize;
        at(self.index)..at(self.index + 1)
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// An image left out of a batch because it could not be read
/// (`--skip-bad`), with the reason.
#[doc(hidden)]
#[derive(Debug)]
pub struct Skipped {
    /// The image's name in its source ([`ImageSource::name`]).
    pub name: String,
    /// Why it could not be loaded.
    pub error: Error,
}

/// The images of another source that load: what a batch run with
/// `--skip-bad` extracts. Indices are renumbered `0 … len − 1` in the inner
/// order, so a map or ground truth built on the subset refers to its own
/// images only; [`Subset::kept`] maps them back.
#[doc(hidden)]
pub struct Subset {
    inner: Box<dyn ImageSource + Send>,
    kept: Vec<usize>,
}

impl Subset {
    /// Decodes every image of `inner` once, in parallel, and keeps those
    /// that load; returns the others, in index order, with their errors.
    /// Fails, naming `what`, if none loads.
    pub fn readable(
        inner: Box<dyn ImageSource + Send>,
        what: &str,
    ) -> Result<(Subset, Vec<Skipped>)> {
        let errors = crate::util::par_indexed(inner.len(), what, |i| Ok(inner.load(i).err()))?;
        let mut kept = Vec::new();
        let mut skipped = Vec::new();
        for (i, error) in errors.into_iter().enumerate() {
            match error {
                None => kept.push(i),
                Some(error) => skipped.push(Skipped {
                    name: inner.name(i),
                    error,
                }),
            }
        }
        if kept.is_empty() && !skipped.is_empty() {
            return Err(Error::invalid(format!(
                "{what}: none of its {} images can be read",
                skipped.len()
            )));
        }
        Ok((Subset { inner, kept }, skipped))
    }

    /// The share `shard` of `inner`'s images ([`Shard::range`]).
    pub fn shard(inner: Box<dyn ImageSource + Send>, shard: Shard) -> Subset {
        let kept = shard.range(inner.len()).collect();
        Subset { inner, kept }
    }

    /// The inner index of each image of the subset, ascending.
    pub fn kept(&self) -> &[usize] {
        &self.kept
    }
}

impl ImageSource for Subset {
    fn len(&self) -> usize {
        self.kept.len()
    }

    fn name(&self, i: usize) -> String {
        self.inner.name(self.kept[i])
    }

    fn load(&self, i: usize) -> Result<GrayImage> {
        self.inner.load(self.kept[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_folder_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let err = FolderSource::open(dir.path()).unwrap_err();
        assert!(err.to_string().contains("no image"), "{err}");
    }

    #[test]
    fn subset_keeps_the_readable_images_in_order_and_names_the_others() {
        let dir = tempfile::tempdir().unwrap();
        for name in ["a.png", "c.png"] {
            crate::image::save_png(&GrayImage::filled(8, 8, 7), dir.path().join(name)).unwrap();
        }
        std::fs::write(dir.path().join("b.png"), b"not a png").unwrap();
        let folder = FolderSource::open(dir.path()).unwrap();
        let (subset, skipped) = Subset::readable(Box::new(folder), "t").unwrap();
        assert_eq!(subset.kept(), &[0, 2]);
        assert_eq!(
            (subset.name(0), subset.name(1)),
            ("a.png".into(), "c.png".into())
        );
        assert_eq!(skipped.len(), 1);
        assert_eq!(skipped[0].name, "b.png");
        assert!(
            skipped[0].error.to_string().contains("b.png"),
            "{}",
            skipped[0].error
        );
        std::fs::write(dir.path().join("a.png"), b"").unwrap();
        std::fs::write(dir.path().join("c.png"), b"").unwrap();
        let folder = FolderSource::open(dir.path()).unwrap();
        let err = Subset::readable(Box::new(folder), "refs").err().unwrap();
        assert!(err.to_string().contains("none of its 3 images"), "{err}");
    }

    #[test]
    fn shards_are_contiguous_balanced_and_cover_the_source() {
        for n in [0, 1, 5, 7, 100] {
            for count in 1..=8 {
                let mut next = 0;
                for index in 0..count {
                    let r = Shard { index, count }.range(n);
                    assert_eq!(r.start, next);
                    assert!(r.len() == n / count || r.len() == n / count + 1);
                    next = r.end;
                }
                assert_eq!(next, n);
            }
        }
        assert_eq!(Shard::parse("2/4").unwrap(), Shard { index: 2, count: 4 });
        assert_eq!(Shard::parse("2/4").unwrap().to_string(), "2/4");
        for bad in ["4/4", "1", "a/2", "0/0", "-1/3"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn missing_folder_is_an_error() {
        assert!(FolderSource::open("/definitely/not/here").is_err());
    }
}
