//! ASE ("3ds Max ASCII Scene Export") loader: `*KEYWORD value... { ... }` text to a [`Scene`].
//!
//! What is supported, the conventions and how each exporter quirk is handled are documented in
//! `docs/ase.md`; the format facts come from `shared/reference/ase-format.md`.

mod assemble;
mod error;
mod lexer;
mod normals;
mod parser;
mod paths;
mod summary;

use std::path::Path;

pub use assemble::orthonormal_frame;
pub use error::{AseError, ErrorKind};
pub use paths::resolve as resolve_bitmap;
pub use summary::{SceneSummary, summary};

use crate::scene::Scene;

/// Reads and parses an ASE file (UTF-8, Latin-1, or UTF-16 with a byte-order mark).
pub fn load(path: &Path) -> Result<Scene, AseError> {
    let bytes = std::fs::read(path).map_err(|source| AseError::Io { file: path.to_path_buf(), source })?;
    parse_bytes(&bytes, path)
}

/// Parses ASE bytes; `path` names the file in messages and anchors relative texture paths.
pub fn parse_bytes(bytes: &[u8], path: &Path) -> Result<Scene, AseError> {
    let text = lexer::decode(bytes).map_err(|kind| AseError::Parse { file: path.to_path_buf(), line: 1, column: 1, kind })?;
    parse_str(&text, path)
}

/// Parses ASE text; `path` names the file in messages and anchors relative texture paths.
pub fn parse_str(text: &str, path: &Path) -> Result<Scene, AseError> {
    let raw = parser::Parser::new(text, path).parse()?;
    assemble::assemble(raw, path)
}
