//! The one error type of daelstm-core: every variant names the file, line or field at fault.

use std::path::PathBuf;

/// Result alias of daelstm-core.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong while reading, converting or checking motion data.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The file's text is not what its format requires.
    #[error("{path}:{line}{}: {message}", column.map(|c| format!(":{c}")).unwrap_or_default())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// 1-based column (field number for comma-separated text), where known.
        column: Option<usize>,
        /// What is wrong, and what was expected.
        message: String,
    },
    /// Data that parsed but is inconsistent (a frame matrix of the wrong width, a bad skeleton...).
    #[error("{context}: {message}")]
    Invalid {
        /// The file or object at fault.
        context: String,
        /// What is wrong.
        message: String,
    },
    /// Files a dataset index expected but did not find.
    #[error("{root}: {} expected file(s) missing: {}", missing.len(), missing.join(", "))]
    Missing {
        /// The dataset folder.
        root: PathBuf,
        /// The missing files, relative to the root.
        missing: Vec<String>,
    },
}

impl Error {
    /// An [`Error::Invalid`] about `context`.
    pub fn invalid(context: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Invalid {
            context: context.into(),
            message: message.into(),
        }
    }

    /// An [`Error::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}
