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
    fn missing_folder_is_an_error() {
        assert!(FolderSource::open("/definitely/not/here").is_err());
    }
}
