//! Errors of the albedo library.
//!
//! File errors carry the path and what is wrong with the file; the format
//! parsers themselves report a [`FormatError`] without a path, and `io` adds
//! it, so a message reads `scan.pcd: header says 240000 points, data holds 12003`.

use std::path::PathBuf;

/// What is wrong with the bytes of a file, without the file's name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct FormatError(pub String);

impl FormatError {
    pub fn new(message: impl Into<String>) -> Self {
        FormatError(message.into())
    }
}

/// Shorthand for `Err(FormatError::new(format!(...)))`.
#[macro_export]
macro_rules! bail_format {
    ($($arg:tt)*) => {
        return Err($crate::error::FormatError::new(format!($($arg)*)))
    };
}

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The file is not a valid point cloud of its format.
    #[error("{path}: {message}")]
    BadInput { path: PathBuf, message: String },
    /// The operating system could not read or write the file.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The request cannot be met (an unknown format, a missing field, ...).
    #[error("{0}")]
    Usage(String),
    /// The geometry stage could not run (no origin, too few points, ...).
    #[error(transparent)]
    Geometry(#[from] crate::geometry::GeometryError),
    /// An error with what was being done when it happened (usually a
    /// file's name): `scan.ply: ` before the cause.
    #[error("{context}")]
    Context {
        context: String,
        #[source]
        source: Box<Error>,
    },
}

impl Error {
    pub fn bad_input(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::BadInput {
            path: path.into(),
            message: message.into(),
        }
    }

    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Shorthand for `Err(Error::Usage(format!(...)))`: a request that cannot
/// be met, with the message the user reads.
#[macro_export]
macro_rules! bail_usage {
    ($($arg:tt)*) => {
        return Err($crate::error::Error::Usage(format!($($arg)*)))
    };
}

/// Adds what was being done (a file's name) to an error, as `anyhow`'s
/// `with_context` does.
pub trait ResultExt<T> {
    fn context_with(self, context: impl FnOnce() -> String) -> Result<T>;
}

impl<T> ResultExt<T> for Result<T> {
    fn context_with(self, context: impl FnOnce() -> String) -> Result<T> {
        self.map_err(|e| Error::Context {
            context: context(),
            source: Box::new(e),
        })
    }
}
