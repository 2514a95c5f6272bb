//! Typed errors that name the file, the section and the field.

use std::path::PathBuf;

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
        "{path}: format version {found_major}.{found_minor} is not supported (this reader supports {supported_major}.x, up to {supported_major}.{supported_minor})"
    )]
    UnsupportedVersion { path: PathBuf, found_major: u16, found_minor: u16, supported_major: u16, supported_minor: u16 },
    #[error("{path}: {section}: {field}: {reason}")]
    Invalid { path: PathBuf, section: String, field: String, reason: String },
    #[error("{path}: {section}: checksum mismatch (stored {expected:#018x}, computed {found:#018x})")]
    Checksum { path: PathBuf, section: String, expected: u64, found: u64 },
    #[error("{path}: cannot write: {reason}")]
    Write { path: PathBuf, reason: String },
}

pub type Result<T, E = FormatError> = std::result::Result<T, E>;
