//! Errors of the ASE loader. Every parse error names the file, the line and the column.

use std::path::PathBuf;

/// Longest piece of the file's text an error message quotes; longer tokens are cut (a 50 MB
/// token is not echoed to the terminal).
pub const MAX_QUOTED_CHARS: usize = 60;

/// `text` cut to [`MAX_QUOTED_CHARS`] characters, with how long it was when cut.
pub fn excerpt(text: &str) -> std::borrow::Cow<'_, str> {
    match text.char_indices().nth(MAX_QUOTED_CHARS) {
        Some((i, _)) => format!("{}… ({} bytes)", &text[..i], text.len()).into(),
        None => text.into(),
    }
}

/// Why an ASE file could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum AseError {
    #[error("{}: cannot read: {source}", file.display())]
    Io { file: PathBuf, source: std::io::Error },
    #[error("{}: larger than {limit} bytes, the largest scene file read", file.display())]
    TooLarge { file: PathBuf, limit: u64 },
    #[error("{}:{line}:{column}: {kind}", file.display())]
    Parse { file: PathBuf, line: u32, column: u32, kind: ErrorKind },
    /// Memory for the file's bytes could not be allocated (e.g. under `ulimit -v`).
    #[error("{}: cannot read: no memory for its {bytes} bytes", file.display())]
    NoMemory { file: PathBuf, bytes: u64 },
}

impl AseError {
    /// The kind of a parse error (`None` for I/O errors).
    pub fn kind(&self) -> Option<&ErrorKind> {
        match self {
            AseError::Parse { kind, .. } => Some(kind),
            AseError::Io { .. } | AseError::TooLarge { .. } | AseError::NoMemory { .. } => None,
        }
    }

    /// Line and column of a parse error.
    pub fn position(&self) -> Option<(u32, u32)> {
        match self {
            AseError::Parse { line, column, .. } => Some((*line, *column)),
            AseError::Io { .. } | AseError::TooLarge { .. } | AseError::NoMemory { .. } => None,
        }
    }
}

/// What went wrong, at the position carried by [`AseError::Parse`]. Messages quote at most
/// [`MAX_QUOTED_CHARS`] characters of any text taken from the file.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ErrorKind {
    #[error("cannot decode text: {}", excerpt(.0))]
    Encoding(String),
    #[error("not an ASE file: {0}")]
    NotAse(String),
    #[error("string not closed by a '\"' before the end of the file")]
    UnterminatedString,
    #[error("the file ends inside the block opened at line {open_line}")]
    UnclosedBlock { open_line: u32 },
    #[error("'}}' without a matching '{{'")]
    UnbalancedClose,
    #[error("the file ends where {} was expected", excerpt(expected))]
    UnexpectedEof { expected: String },
    #[error("expected {}, found {}", excerpt(expected), excerpt(found))]
    Expected { expected: String, found: String },
    #[error("'{}' is not a valid {what}", excerpt(text))]
    BadNumber { text: String, what: &'static str },
    #[error("'{}' is not a finite number ({what})", excerpt(text))]
    NonFinite { text: String, what: &'static str },
    #[error("*{} declares {count} entries, more than the rest of the file can hold", excerpt(keyword))]
    CountTooLarge { keyword: String, count: u64 },
    #[error("*{} index {index} is out of range (the declared count is {count})", excerpt(keyword))]
    IndexOutOfRange { keyword: String, index: u64, count: u64 },
    #[error("*{} has {found} entries but *{} declares {declared}", excerpt(list), excerpt(count_keyword))]
    WrongCount { list: String, count_keyword: String, declared: u64, found: u64 },
    #[error("*{} appears before its count *{}", excerpt(list), excerpt(count_keyword))]
    MissingCount { list: String, count_keyword: String },
    #[error("face {face} refers to vertex {vertex}, but the mesh has {count} vertices")]
    FaceIndexOutOfRange { face: u32, vertex: u64, count: u64 },
}
