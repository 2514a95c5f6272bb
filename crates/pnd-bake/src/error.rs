//! The error type of every bake, generator and cache operation.

use std::path::PathBuf;

use pnd_format::FormatError;
use pnd_format::atomic::{AtomicError, TargetError};

/// An error that names the file or parameter involved and what is wrong with it, printable as
/// one line.
#[derive(Debug, thiserror::Error)]
pub enum BakeError {
    /// The input file could not be read.
    #[error("{}: cannot read: {source}", path.display())]
    Read { path: PathBuf, source: std::io::Error },
    /// Memory for the input file's bytes could not be allocated (e.g. under `ulimit -v`).
    #[error("{}: cannot read: no memory for its {bytes} bytes", path.display())]
    NoMemory { path: PathBuf, bytes: u64 },
    /// The input file is not an image the decoder can read.
    #[error("{}: cannot decode image: {source}", path.display())]
    Decode { path: PathBuf, source: image::ImageError },
    /// The input decodes but cannot be baked (size, channels, invalid normals).
    #[error("{}: {reason}", path.display())]
    Input { path: PathBuf, reason: String },
    /// A bake parameter is out of range.
    #[error("invalid parameter {name}: {reason}")]
    Param { name: &'static str, reason: String },
    /// A bake parameter is out of range for this input (e.g. a step that leaves too small a grid).
    #[error("{}: invalid {name}: {reason}", path.display())]
    ParamFor { path: PathBuf, name: &'static str, reason: String },
    /// The worker threads could not be started.
    #[error("cannot start {threads} threads: {source}")]
    Threads { threads: usize, source: rayon::ThreadPoolBuildError },
    /// The cache directory could not be created.
    #[error("{}: cannot create the cache directory: {source}", dir.display())]
    CacheDir { dir: PathBuf, source: std::io::Error },
    /// The lock file of a cache entry could not be created or locked.
    #[error("{}: cannot lock the cache entry: {source}", path.display())]
    CacheLock { path: PathBuf, source: std::io::Error },
    /// The `.pnd` reader or writer failed.
    #[error(transparent)]
    Format(#[from] FormatError),
    /// An output path is refused (missing directory, an input, not a regular file).
    #[error(transparent)]
    Target(#[from] TargetError),
    /// A PNG could not be encoded or written.
    #[error(transparent)]
    WriteImage(#[from] AtomicError<image::ImageError>),
}

impl BakeError {
    pub(crate) fn input(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        BakeError::Input { path: path.into(), reason: reason.into() }
    }
    pub(crate) fn param(name: &'static str, reason: impl Into<String>) -> Self {
        BakeError::Param { name, reason: reason.into() }
    }
}
