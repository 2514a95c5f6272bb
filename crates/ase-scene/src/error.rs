//! Errors of the ASE loader. Every parse error names the file, the line and the column.

use std::path::PathBuf;

/// Why an ASE file could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum AseError {
    #[error("{}: cannot read: {source}", file.display())]
    Io { file: PathBuf, source: std::io::Error },
    #[error("{}:{line}:{column}: {kind}", file.display())]
    Parse { file: PathBuf, line: u32, column: u32, kind: ErrorKind },
}

impl AseError {
    /// The kind of a parse error (`None` for I/O errors).
    pub fn kind(&self) -> Option<&ErrorKind> {
        match self {
            AseError::Parse { kind, .. } => Some(kind),
            AseError::Io { .. } => None,
        }
    }

    /// Line and column of a parse error.
    pub fn position(&self) -> Option<(u32, u32)> {
        match self {
            AseError::Parse { line, column, .. } => Some((*line, *column)),
            AseError::Io { .. } => None,
        }
    }
}

/// What went wrong, at the position carried by [`AseError::Parse`].
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ErrorKind {
    #[error("cannot decode text: {0}")]
    Encoding(String),
    #[error("string not closed by a '\"' before the end of the file")]
    UnterminatedString,
    #[error("the file ends inside the block opened at line {open_line}")]
    UnclosedBlock { open_line: u32 },
    #[error("'}}' without a matching '{{'")]
    UnbalancedClose,
    #[error("the file ends where {expected} was expected")]
    UnexpectedEof { expected: String },
    #[error("expected {expected}, found {found}")]
    Expected { expected: String, found: String },
    #[error("'{text}' is not a valid {what}")]
    BadNumber { text: String, what: &'static str },
    #[error("'{text}' is not a finite number ({what})")]
    NonFinite { text: String, what: &'static str },
    #[error("*{keyword} declares {count} entries, more than the rest of the file can hold")]
    CountTooLarge { keyword: String, count: u64 },
    #[error("*{keyword} index {index} is out of range (the declared count is {count})")]
    IndexOutOfRange { keyword: String, index: u64, count: u64 },
    #[error("*{list} has {found} entries but *{count_keyword} declares {declared}")]
    WrongCount { list: String, count_keyword: String, declared: u64, found: u64 },
    #[error("*{list} appears before its count *{count_keyword}")]
    MissingCount { list: String, count_keyword: String },
    #[error("face {face} refers to vertex {vertex}, but the mesh has {count} vertices")]
    FaceIndexOutOfRange { face: u32, vertex: u64, count: u64 },
}
