//! Typed errors that name the file, the section and the field.

use std::path::{Path, PathBuf};

use crate::atomic::TargetError;

/// Everything that can go wrong reading or writing a `.pnd` file.
#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    #[error("{path}: {op}: {source}")]
    Io { path: PathBuf, op: &'static str, source: std::io::Error },
    #[error("{path}: not a regular file")]
    NotAFile { path: PathBuf },
    #[error("{path}: not a .pnd file (bad magic bytes)")]
    BadMagic { path: PathBuf },
    #[error(
        "{path}: format version {found_major}.{found_minor} is not supported (this reader supports {supported_major}.x, up to {supported_major}.{supported_minor}){}",
        if *found_major < *supported_major { "; re-bake it with this version (pnd-build bake)" } else { "" }
    )]
    UnsupportedVersion { path: PathBuf, found_major: u16, found_minor: u16, supported_major: u16, supported_minor: u16 },
    #[error("{path}: {section}: {field}: {reason}")]
    Invalid { path: PathBuf, section: String, field: String, reason: String },
    #[error("{path}: {section}: checksum mismatch (stored {expected:#018x}, computed {found:#018x})")]
    Checksum { path: PathBuf, section: String, expected: u64, found: u64 },
    /// The metadata section does not decode.
    #[error("{path}: metadata section: postcard: cannot decode: {source}")]
    Metadata { path: PathBuf, source: postcard::Error },
    /// A zstd section does not decompress.
    #[error("{path}: {section}: zstd: {source}")]
    Decompress { path: PathBuf, section: String, source: std::io::Error },
    /// The metadata could not be encoded.
    #[error("{path}: cannot encode the metadata: {source}")]
    Encode { path: PathBuf, source: postcard::Error },
    /// The target of a write is refused (missing directory, one of the inputs, not a regular file).
    #[error(transparent)]
    Target(#[from] TargetError),
}

pub type Result<T, E = FormatError> = std::result::Result<T, E>;

/// The [`FormatError::Invalid`] of `field` in `section` of the file at `path`.
pub(crate) fn invalid(path: &Path, section: &str, field: &str, reason: String) -> FormatError {
    FormatError::Invalid { path: path.to_path_buf(), section: section.to_string(), field: field.to_string(), reason }
}
