//! The `.pnd` position-normal mixture file.
//!
//! A `.pnd` file holds the 4D Gaussian mixture over (texture position `u`, projected normal `s`)
//! that `pnd-build` bakes from a normal map (Yan et al. 2016), in several mip levels, each with a
//! 4D BVH. Principal types:
//! - [`Element`]: one 52-byte Gaussian, [`Node`]: one 40-byte BVH node, [`Metadata`]: the rest.
//! - [`Mixture`]: a validated, memory-mapped file; [`Mixture::open`] checks every byte it will
//!   hand out (header, section table, layout, checksums, metadata, level table, BVHs, elements),
//!   so hostile input gives a [`FormatError`] naming file, section and field, never a panic.
//!   Uncompressed arrays are used in place from the mapping; [`OpenOptions::verify_checksums`]
//!   skips the array checksums for trusted files; [`Mixture::from_bytes`] runs the same
//!   validation on bytes already in memory.
//! - [`write_mixture`]: the writer, which refuses invalid data and writes byte-identical files for
//!   identical input, through [`atomic::write_atomic`], the one atomic file writer of the pnd
//!   tools (temporary file, fsync, rename; refuses to replace an input or a non-regular file).
//! - [`Sym2`]: the symmetric 2×2 matrix of every covariance and precision of the mixture.
//!
//! The byte-exact layout is specified in `docs/format.md`.
//!
//! ```no_run
//! let m = pnd_format::Mixture::open("scratches.pnd")?;
//! for level in m.level_views() {
//!     println!("level {}: {} elements", level.info.level, level.elements.len());
//! }
//! # Ok::<(), pnd_format::FormatError>(())
//! ```

pub mod atomic;
mod compression;
pub mod cpu;
mod element;
mod error;
mod exp;
pub mod header;
mod metadata;
mod node;
mod reader;
mod sym2;
mod table;
mod validate;
mod writer;

pub use element::Element;
pub use error::{FormatError, Result};
pub use exp::exp_neg_half;
pub use metadata::{
    BuilderInfo, GreenAxis, IndexRange, LevelInfo, Metadata, SourceInfo, UnknownWrapMode, WrapMode, level_spacing,
};
pub use node::Node;
pub use reader::{Level, Mixture, OpenOptions};
pub use sym2::{Real, Sym2};
pub use table::{MAX_RAW_LEN, MAX_SECTIONS, MAX_ZSTD_RATIO};
pub use validate::MAX_LOBES;
pub use writer::{WriteOptions, write_mixture, write_mixture_protecting};
