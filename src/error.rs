//! The one error type of the `vpr` crate.
//!
//! Every fallible public function returns [`Result`]. Messages name the file
//! (when there is one) and the problem, so that the CLI can print them as they
//! are and exit with a non-zero status.

use std::path::{Path, PathBuf};

/// Errors reported by `vpr`.
///
/// Each variant keeps what caused it ([`std::error::Error::source`]): an
/// I/O error stays an I/O error (a missing file is `Io` with
/// [`std::io::ErrorKind::NotFound`], never confused with a malformed one),
/// and [`Error::Context`] wraps an error with what was being done without
/// flattening it. New variants may be added.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// An image could not be decoded or encoded (unreadable, truncated,
    /// unsupported, empty).
    #[error("{path}: cannot decode image: {message}")]
    Image {
        /// The image file.
        path: PathBuf,
        /// What is wrong.
        message: String,
        /// The codec's error, when the codec reported one.
        #[source]
        source: Option<image::ImageError>,
    },
    /// A file had the wrong format or content (JSON, TOML, CSV, map file).
    #[error("{path}: {message}")]
    Format {
        /// The file concerned.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// An argument or an input value is not acceptable.
    #[error("{0}")]
    Invalid(String),
    /// `source`, met while doing `context` (e.g. "dataset `lagout`, reference").
    #[error("{context}: {source}")]
    Context {
        /// What was being done.
        context: String,
        /// The error itself.
        #[source]
        source: Box<Error>,
    },
}

impl Error {
    /// An [`Error::Io`] for `path`.
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().to_path_buf(),
            source,
        }
    }

    /// An [`Error::Format`] for `path`.
    pub fn format(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Error::Format {
            path: path.as_ref().to_path_buf(),
            message: message.into(),
        }
    }

    /// An [`Error::Invalid`] with `message`.
    pub fn invalid(message: impl Into<String>) -> Self {
        Error::Invalid(message.into())
    }

    /// This error wrapped in an [`Error::Context`].
    pub fn context(self, context: impl Into<String>) -> Self {
        Error::Context {
            context: context.into(),
            source: Box::new(self),
        }
    }

    /// The innermost error, below every [`Error::Context`].
    pub fn root(&self) -> &Error {
        match self {
            Error::Context { source, .. } => source.root(),
            other => other,
        }
    }
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn context_keeps_the_cause() {
        let missing = std::io::Error::from(std::io::ErrorKind::NotFound);
        let e = Error::io("a.png", missing).context("dataset `x`, reference");
        assert_eq!(
            e.to_string(),
            "dataset `x`, reference: a.png: entity not found"
        );
        assert!(
            matches!(e.root(), Error::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound)
        );
        assert!(std::error::Error::source(&e).is_some());
    }
}
