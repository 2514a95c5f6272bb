//! The error type of every bake, gen and inspect operation.

use std::path::PathBuf;

/// An error that names the file involved and what is wrong with it, printable as one line.
#[derive(Debug, thiserror::Error)]
pub enum BakeError {
    /// The input file could not be read or decoded, or its contents are unusable.
    #[error("{}: {reason}", path.display())]
    Input { path: PathBuf, reason: String },
    /// A bake parameter is out of range.
    #[error("invalid parameter {name}: {reason}")]
    Param { name: &'static str, reason: String },
    /// The output file could not be written.
    #[error("{}: {reason}", path.display())]
    Output { path: PathBuf, reason: String },
    /// The `.pnd` reader or writer failed.
    #[error(transparent)]
    Format(#[from] pnd_format::FormatError),
}

impl BakeError {
    pub(crate) fn input(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        BakeError::Input { path: path.into(), reason: reason.into() }
    }
    pub(crate) fn output(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        BakeError::Output { path: path.into(), reason: reason.into() }
    }
    pub(crate) fn param(name: &'static str, reason: impl Into<String>) -> Self {
        BakeError::Param { name, reason: reason.into() }
    }
}
