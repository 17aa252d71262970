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
        /// The parser's or decoder's error, when one reported it.
        #[source]
        source: Option<Cause>,
    },
    /// An argument or an input value is not acceptable.
    #[error("{0}")]
    Invalid(String),
    /// `source`, met while doing `context` (e.g. "dataset `lagout`,
    /// reference"): an [`Error`] of this crate, or the error of a library it
    /// calls (a thread pool, a serialiser).
    #[error("{context}: {source}")]
    Context {
        /// What was being done.
        context: String,
        /// The error itself.
        #[source]
        source: Cause,
    },
}

/// The cause an [`Error`] keeps: any error, this crate's or another's.
pub type Cause = Box<dyn std::error::Error + Send + Sync + 'static>;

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
            source: None,
        }
    }

    /// An [`Error::Format`] for `path` whose cause is `source`; the message
    /// is `what`, then the cause's.
    pub fn format_caused(path: impl AsRef<Path>, what: &str, source: impl Into<Cause>) -> Self {
        let source = source.into();
        Error::Format {
            path: path.as_ref().to_path_buf(),
            message: format!("{what}: {source}"),
            source: Some(source),
        }
    }

    /// An [`Error::Context`]: `source` (another library's error) met while
    /// doing `context`.
    pub fn caused(context: impl Into<String>, source: impl Into<Cause>) -> Self {
        Error::Context {
            context: context.into(),
            source: source.into(),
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

    /// The innermost error of this crate, below every [`Error::Context`]
    /// (an error of another library is not one: the context holding it is
    /// returned).
    pub fn root(&self) -> &Error {
        match self {
            Error::Context { source, .. } => {
                source.downcast_ref::<Error>().map_or(self, Error::root)
            }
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
    fn a_foreign_cause_is_kept_and_reachable() {
        let bad: serde_json::Error = serde_json::from_str::<u32>("x").unwrap_err();
        let e = Error::format_caused("m.vprmap", "bad parameters", bad).context("loading");
        let format = std::error::Error::source(&e).unwrap();
        let json = format.source().unwrap();
        assert!(json.downcast_ref::<serde_json::Error>().is_some());
        assert!(e
            .to_string()
            .starts_with("loading: m.vprmap: bad parameters: expected"));
        assert!(matches!(e.root(), Error::Format { .. }));
        let pool = Error::caused("cannot start 2 threads", std::io::Error::other("no"));
        assert!(std::error::Error::source(&pool).is_some());
        assert!(std::ptr::eq(pool.root(), &pool));
    }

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
