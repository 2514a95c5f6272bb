//! Memory-mapped reader that validates everything before handing out slices.
//!
//! Mapping rule: a `.pnd` file is never modified in place while mapped. Writers replace files by
//! rename ([`crate::atomic`]), which leaves existing mappings on the old inode intact.

use std::fs::File;
use std::io::Read;
use std::ops::Range;
use std::path::{Path, PathBuf};

use memmap2::{Mmap, MmapOptions};

use crate::compression::decompress;
use crate::element::Element;
use crate::error::{FormatError, Result, invalid};
use crate::header::Header;
use crate::metadata::{LevelInfo, Metadata};
use crate::node::Node;
use crate::table::{MAX_TABLE_END, parse_header, stored};
use crate::validate::{Checksum, join_if_large, validate, verify_checksum};

/// Options for [`Mixture::open_with`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OpenOptions {
    /// Verify the xxh3 checksums of the array sections (the header, table and metadata are always
    /// verified). Skip only for trusted files.
    pub verify_checksums: bool,
}

impl Default for OpenOptions {
    fn default() -> Self {
        OpenOptions { verify_checksums: true }
    }
}

/// The whole file's bytes, held where the arrays can be used in place.
#[derive(Debug)]
enum Backing {
    Map(Mmap),
    /// An owned copy in `u64` words (so 4-byte-aligned casts succeed) and its length in bytes.
    Buffer(Vec<u64>, usize),
}

impl Backing {
    fn bytes(&self) -> &[u8] {
        match self {
            Backing::Map(m) => m,
            Backing::Buffer(words, len) => &bytemuck::cast_slice(words)[..*len],
        }
    }
}

#[derive(Debug)]
enum Storage {
    InPlace { backing: Backing, elements: Range<usize>, nodes: Range<usize> },
    Owned { elements: Vec<Element>, nodes: Vec<Node> },
}

/// A validated mixture: metadata plus element and node arrays (in place in the mapping when the
/// file is uncompressed).
#[derive(Debug)]
pub struct Mixture {
    path: PathBuf,
    metadata: Metadata,
    storage: Storage,
    file_len: u64,
    version: (u16, u16),
    checksums_verified: bool,
}

// Renderers share one mixture across threads.
const _: fn() = || {
    fn shareable<T: Send + Sync>() {}
    shareable::<Mixture>();
};

/// One level's view: its table entry, elements and nodes (node indices and leaf element indices
/// are relative to these slices).
#[derive(Clone, Copy, Debug)]
pub struct Level<'a> {
    pub info: &'a LevelInfo,
    pub elements: &'a [Element],
    pub nodes: &'a [Node],
}

impl Mixture {
    /// Opens and fully validates `path` with checksums verified.
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        Self::open_with(path, &OpenOptions::default())
    }

    /// Opens and validates `path`. Uncompressed arrays stay in the read-only memory map.
    pub fn open_with(path: impl AsRef<Path>, options: &OpenOptions) -> Result<Self> {
        let path = path.as_ref();
        let io_err = |op: &'static str| move |source: std::io::Error| FormatError::Io { path: path.to_path_buf(), op, source };
        let file = File::open(path).map_err(io_err("open"))?;
        let fmeta = file.metadata().map_err(io_err("stat"))?;
        if !fmeta.is_file() {
            return Err(FormatError::NotAFile { path: path.to_path_buf() });
        }
        let len = fmeta.len();
        if len < core::mem::size_of::<Header>() as u64 {
            return Err(invalid(path, "header", "file_len", format!("the file is {len} bytes, shorter than the 64-byte header")));
        }
        // The header and table first, from a plain read: a file that is no `.pnd` (a 10 GB sparse
        // file, a renamed image) is refused before it is mapped and pre-faulted in full.
        let mut prefix = vec![0u8; len.min(MAX_TABLE_END) as usize];
        (&file).read_exact(&mut prefix).map_err(io_err("read"))?;
        parse_header(path, &prefix, len)?;
        // SAFETY: the map is read-only and the file is not modified in place while mapped (module
        // docs: writers replace files by rename). Every byte read from it is validated first, so a
        // concurrent writer violating that rule can cause wrong values but no out-of-bounds access
        // from this crate; a truncation by another process could still raise SIGBUS, as for any mmap.
        // `populate` pre-faults the pages, which validation reads in full anyway.
        let map = unsafe { MmapOptions::new().populate().map(&file) }.map_err(io_err("mmap"))?;
        Self::from_backing(path, Backing::Map(map), options)
    }

    /// Validates a whole file already in memory, exactly as [`Mixture::open_with`] would; `name`
    /// stands for the file's path in errors. The bytes are copied once into an aligned buffer that
    /// uncompressed arrays are then used from in place.
    pub fn from_bytes(name: impl Into<PathBuf>, bytes: &[u8], options: &OpenOptions) -> Result<Self> {
        let mut words = vec![0u64; bytes.len().div_ceil(8)];
        bytemuck::cast_slice_mut::<u64, u8>(&mut words)[..bytes.len()].copy_from_slice(bytes);
        Self::from_backing(&name.into(), Backing::Buffer(words, bytes.len()), options)
    }

    fn from_backing(path: &Path, backing: Backing, options: &OpenOptions) -> Result<Self> {
        let bytes = backing.bytes();
        let len = bytes.len() as u64;
        let table = crate::table::parse(path, bytes)?;
        let meta_bytes = &bytes[stored(&table.metadata)];
        verify_checksum(path, &Checksum { section: "metadata section", bytes: meta_bytes, expected: table.metadata.checksum })?;
        let metadata = match postcard::take_from_bytes::<Metadata>(meta_bytes) {
            Ok((m, [])) => m,
            Ok((_, rest)) => {
                return Err(invalid(path, "metadata section", "postcard", format!("{} bytes after the metadata", rest.len())));
            }
            Err(source) => return Err(FormatError::Metadata { path: path.to_path_buf(), source }),
        };
        let verify = options.verify_checksums;
        let sums = [
            Checksum { section: "elements section", bytes: &bytes[stored(&table.elements)], expected: table.elements.checksum },
            Checksum { section: "nodes section", bytes: &bytes[stored(&table.nodes)], expected: table.nodes.checksum },
        ];
        let storage = if table.compressed() {
            // Stored bytes are verified before they are decompressed.
            if verify {
                let (a, b) = join_if_large(
                    table.elements.stored_len as usize,
                    || verify_checksum(path, &sums[0]),
                    || verify_checksum(path, &sums[1]),
                );
                a.and(b)?;
            }
            let (elements, nodes) = join_if_large(
                table.elements.raw_len as usize,
                || decompress(path, "elements section", sums[0].bytes, &table.elements),
                || decompress(path, "nodes section", sums[1].bytes, &table.nodes),
            );
            let (elements, nodes) = (elements?, nodes?);
            validate(path, &metadata, &elements, &nodes, &[])?;
            Storage::Owned { elements, nodes }
        } else {
            let (elements, nodes) = (stored(&table.elements), stored(&table.nodes));
            validate(
                path,
                &metadata,
                cast_checked(path, "elements section", &bytes[elements.clone()])?,
                cast_checked(path, "nodes section", &bytes[nodes.clone()])?,
                if verify { &sums } else { &[] },
            )?;
            Storage::InPlace { backing, elements, nodes }
        };
        Ok(Mixture {
            path: path.to_path_buf(),
            metadata,
            storage,
            file_len: len,
            version: (table.header.version_major, table.header.version_minor),
            checksums_verified: verify,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
    pub fn metadata(&self) -> &Metadata {
        &self.metadata
    }
    pub fn levels(&self) -> &[LevelInfo] {
        &self.metadata.levels
    }
    /// All elements of all levels, in level order and within a level in leaf order.
    pub fn elements(&self) -> &[Element] {
        match &self.storage {
            // The same cast succeeded in `from_backing`, and the bytes have not moved since.
            Storage::InPlace { backing, elements, .. } => bytemuck::cast_slice(&backing.bytes()[elements.clone()]),
            Storage::Owned { elements, .. } => elements,
        }
    }
    /// All BVH nodes of all levels, in level order.
    pub fn nodes(&self) -> &[Node] {
        match &self.storage {
            Storage::InPlace { backing, nodes, .. } => bytemuck::cast_slice(&backing.bytes()[nodes.clone()]),
            Storage::Owned { nodes, .. } => nodes,
        }
    }
    /// The stored level with absolute index `level`, if the file has it.
    pub fn level(&self, level: u32) -> Option<Level<'_>> {
        let info = self.metadata.levels.iter().find(|l| l.level == level)?;
        Some(self.level_view(info))
    }
    /// Views of all stored levels, finest first.
    pub fn level_views(&self) -> impl Iterator<Item = Level<'_>> {
        self.metadata.levels.iter().map(|info| self.level_view(info))
    }
    fn level_view<'a>(&'a self, info: &'a LevelInfo) -> Level<'a> {
        // Ranges were validated against the array lengths in `validate`.
        let e = info.elements.first as usize..(info.elements.first + info.elements.count) as usize;
        let n = info.nodes.first as usize..(info.nodes.first + info.nodes.count) as usize;
        Level { info, elements: &self.elements()[e], nodes: &self.nodes()[n] }
    }
    /// True when the arrays were stored zstd-compressed (and are now decompressed in memory).
    pub fn is_compressed(&self) -> bool {
        matches!(self.storage, Storage::Owned { .. })
    }
    /// True when the arrays are used in place from the memory map.
    pub fn is_mapped(&self) -> bool {
        matches!(self.storage, Storage::InPlace { backing: Backing::Map(_), .. })
    }
    pub fn file_len(&self) -> u64 {
        self.file_len
    }
    /// Format version (major, minor) of the file.
    pub fn version(&self) -> (u16, u16) {
        self.version
    }
    /// False when the array checksums were skipped by [`OpenOptions::verify_checksums`].
    pub fn checksums_verified(&self) -> bool {
        self.checksums_verified
    }
}

/// Casts in-place bytes to records; alignment holds because sections start at multiples of 64 in
/// a page- or 8-byte-aligned buffer, and lengths are whole records, so failure is a reader bug
/// reported as an error rather than a panic.
fn cast_checked<'a, T: bytemuck::Pod>(path: &Path, section: &str, bytes: &'a [u8]) -> Result<&'a [T]> {
    bytemuck::try_cast_slice(bytes).map_err(|e| invalid(path, section, "offset", format!("cannot be used in place: {e}")))
}
