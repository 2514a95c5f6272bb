//! A reader for ASE ("3ds Max ASCII Scene Export") files: `*KEYWORD value... { ... }` text to a
//! [`Scene`] of plain data, with no opinion on how it is rendered.
//!
//! Principal items:
//! - [`load`], [`parse_bytes`], [`parse_str`]: a file, its bytes (UTF-8, Latin-1, or UTF-16 with a
//!   byte-order mark) or its text to a [`Scene`], or an [`AseError`] naming file, line and column.
//! - [`Scene`] and its parts ([`scene`]): world-space triangle [`Mesh`]es with UVs and per-corner
//!   normals (from `*MESH_NORMALS` or smoothing groups), 3ds Max Standard [`Material`]s as parsed
//!   (colours, shine, transparency, bitmaps resolved beside the file), [`Light`]s of every type,
//!   [`Camera`]s and the [`Motion`] tracks of animated nodes.
//! - [`summary`]: counts of a loaded scene (text or JSON through serde).
//!
//! What is supported, the conventions and how each exporter quirk is handled are documented in
//! `docs/ase.md`.
//!
//! ```
//! let text = r#"*3DSMAX_ASCIIEXPORT 200
//! *MATERIAL_LIST { *MATERIAL_COUNT 1 *MATERIAL 0 { *MATERIAL_NAME "steel" *MATERIAL_DIFFUSE 0.5 0.5 0.5 } }
//! *GEOMOBJECT { *NODE_NAME "floor" *MESH { *MESH_NUMVERTEX 3 *MESH_NUMFACES 1
//!     *MESH_VERTEX_LIST { *MESH_VERTEX 0 0 0 0 *MESH_VERTEX 1 1 0 0 *MESH_VERTEX 2 0 1 0 }
//!     *MESH_FACE_LIST { *MESH_FACE 0: A: 0 B: 1 C: 2 *MESH_MTLID 0 } } *MATERIAL_REF 0 }"#;
//! let scene = ase_scene::parse_str(text, std::path::Path::new("floor.ase"))?;
//! assert_eq!(scene.meshes[0].triangles.len(), 1);
//! assert_eq!(scene.materials[scene.meshes[0].triangles[0].material as usize].name, "steel");
//! println!("{}", ase_scene::summary(&scene));
//! # Ok::<(), ase_scene::AseError>(())
//! ```

mod assemble;
mod error;
mod lexer;
mod normals;
mod parser;
mod paths;
pub mod scene;
mod summary;

use std::path::Path;

pub use assemble::orthonormal_frame;
pub use error::{AseError, ErrorKind, MAX_QUOTED_CHARS, excerpt};
pub use paths::resolve as resolve_bitmap;
pub use scene::{
    Camera, FrameInfo, Key, Light, LightKind, Material, Mesh, Motion, NodeMotion, RotationInterpolation, RotationKey,
    RotationTrack, Scene, TextureMap, Triangle, UvTransform,
};
pub use summary::{CameraSummary, LightSummary, SceneSummary, summary};

/// Largest scene file [`load`] reads (1 GiB): larger files are refused before they are read,
/// and a stream (a fifo, `/dev/zero`) that goes on past it is refused once it has.
pub const MAX_FILE_BYTES: u64 = 1 << 30;

/// How much of a file [`load`] reads before it looks for NUL bytes: a binary file or a device
/// such as `/dev/zero` is refused after this much instead of after [`MAX_FILE_BYTES`].
const SNIFF_BYTES: usize = 1 << 16;

/// Reads and parses an ASE file (UTF-8, Latin-1, or UTF-16 with a byte-order mark) of at most
/// [`MAX_FILE_BYTES`].
pub fn load(path: &Path) -> Result<Scene, AseError> {
    let bytes = read_bounded(path, MAX_FILE_BYTES)?;
    parse_bytes(&bytes, path)
}

/// The bytes of the file at `path`, refusing a regular file larger than `limit` before reading
/// it, a stream that goes on past `limit`, and a file whose first 64 KiB hold a NUL byte outside
/// UTF-16 text. Memory for the rest of the file is reserved only once those 64 KiB passed, and
/// fallibly: a file that does not fit in what the process may allocate (`ulimit -v`) is refused
/// ([`AseError::NoMemory`]) rather than aborting the process.
pub fn read_bounded(path: &Path, limit: u64) -> Result<Vec<u8>, AseError> {
    use std::io::Read;
    let io = |source| AseError::Io { file: path.to_path_buf(), source };
    let file = std::fs::File::open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    let too_large = || AseError::TooLarge { file: path.to_path_buf(), limit };
    if meta.is_file() && meta.len() > limit {
        return Err(too_large());
    }
    let cap = limit.saturating_add(1);
    let mut reader = file.take(cap);
    let mut bytes = Vec::new();
    (&mut reader).take(SNIFF_BYTES as u64).read_to_end(&mut bytes).map_err(io)?;
    lexer::check_text(&bytes).map_err(|(kind, line)| AseError::Parse { file: path.to_path_buf(), line, column: 1, kind })?;
    // What a regular file says is left; a stream grows as it comes.
    let expected = if meta.is_file() { meta.len().saturating_sub(bytes.len() as u64) } else { 0 };
    read_rest(&mut reader, &mut bytes, expected, cap).map_err(|e| match e {
        ReadFault::Io(source) => io(source),
        ReadFault::NoMemory(bytes) => AseError::NoMemory { file: path.to_path_buf(), bytes },
    })?;
    if bytes.len() as u64 > limit {
        return Err(too_large());
    }
    Ok(bytes)
}

/// Why [`read_rest`] stopped.
enum ReadFault {
    Io(std::io::Error),
    /// Room for this many bytes in all could not be allocated.
    NoMemory(u64),
}

/// Reads `reader` to its end onto `bytes`, reserving with `try_reserve` (a failed allocation is an
/// error, not an abort): first `expected` more bytes, then as the data comes, at most doubling
/// and never past `cap` bytes in all (what `reader` can deliver at most).
fn read_rest(reader: &mut impl std::io::Read, bytes: &mut Vec<u8>, expected: u64, cap: u64) -> Result<(), ReadFault> {
    let room = |bytes: &mut Vec<u8>, more: u64| {
        let more = usize::try_from(more).map_err(|_| ReadFault::NoMemory(u64::MAX))?;
        bytes.try_reserve_exact(more).map_err(|_| ReadFault::NoMemory(bytes.len() as u64 + more as u64))
    };
    room(bytes, expected.min(cap.saturating_sub(bytes.len() as u64)))?;
    let mut chunk = vec![0u8; SNIFF_BYTES];
    loop {
        let n = match reader.read(&mut chunk) {
            Ok(0) => return Ok(()),
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(ReadFault::Io(e)),
        };
        if bytes.capacity() - bytes.len() < n {
            let len = bytes.len() as u64;
            room(bytes, (n as u64).max(len.min(cap.saturating_sub(len))))?;
        }
        bytes.extend_from_slice(&chunk[..n]);
    }
}

/// Parses ASE bytes; `path` names the file in messages and anchors relative texture paths.
pub fn parse_bytes(bytes: &[u8], path: &Path) -> Result<Scene, AseError> {
    lexer::check_text(bytes).map_err(|(kind, line)| AseError::Parse { file: path.to_path_buf(), line, column: 1, kind })?;
    let text = lexer::decode(bytes).map_err(|kind| AseError::Parse { file: path.to_path_buf(), line: 1, column: 1, kind })?;
    parse_str(&text, path)
}

/// Parses ASE text; `path` names the file in messages and anchors relative texture paths.
pub fn parse_str(text: &str, path: &Path) -> Result<Scene, AseError> {
    let raw = parser::Parser::new(text, path).parse()?;
    assemble::assemble(raw, path)
}
