//! Memory-mapped reader that validates everything before handing out slices.
//!
//! Mapping rule: a `.pnd` file is never modified in place while mapped. Writers replace files by
//! rename ([`crate::write_mixture`]), which leaves existing mappings on the old inode intact.

use std::fs::File;
use std::io::Read;
use std::ops::Range;
use std::path::{Path, PathBuf};

use memmap2::Mmap;

use crate::error::{FormatError, Result};
use crate::header::{Compression, Header, MAGIC, SECTION_ALIGN, SectionEntry, SectionKind, VERSION_MAJOR, VERSION_MINOR};
use crate::writer::table_checksum;
use crate::{Element, LevelInfo, Metadata, Node};

/// Largest number of sections a reader accepts.
pub const MAX_SECTIONS: u32 = 16;
/// Largest decompressed array section accepted (256 GiB), and the largest ratio raw/stored.
pub const MAX_RAW_LEN: u64 = 1 << 38;
pub const MAX_ZSTD_RATIO: u64 = 4096;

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

#[derive(Debug)]
enum Storage {
    Mapped { map: Mmap, elements: Range<usize>, nodes: Range<usize> },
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

    /// Opens and validates `path`.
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
        // SAFETY: the map is read-only and the file is not modified in place while mapped (module
        // docs: writers replace files by rename). Every byte read from it is validated first, so a
        // concurrent writer violating that rule can cause wrong values but no out-of-bounds access
        // from this crate; a truncation by another process could still raise SIGBUS, as for any mmap.
        let map = unsafe { Mmap::map(&file) }.map_err(io_err("mmap"))?;
        Self::from_map(path, map, options)
    }

    fn from_map(path: &Path, map: Mmap, options: &OpenOptions) -> Result<Self> {
        let bytes: &[u8] = &map;
        let len = bytes.len() as u64;
        let header: Header = bytemuck::pod_read_unaligned(&bytes[..64]);
        if header.magic != MAGIC {
            return Err(FormatError::BadMagic { path: path.to_path_buf() });
        }
        if header.version_major != VERSION_MAJOR {
            return Err(FormatError::UnsupportedVersion {
                path: path.to_path_buf(),
                found_major: header.version_major,
                found_minor: header.version_minor,
                supported_major: VERSION_MAJOR,
                supported_minor: VERSION_MINOR,
            });
        }
        if header.flags != 0 {
            return Err(invalid(path, "header", "flags", format!("unknown flag bits {:#x}", header.flags)));
        }
        if header.section_count == 0 || header.section_count > MAX_SECTIONS {
            return Err(invalid(
                path,
                "header",
                "section_count",
                format!("{} sections (expected 1 to {MAX_SECTIONS})", header.section_count),
            ));
        }
        let table_end = 64 + 48 * header.section_count as u64;
        if header.table_end as u64 != table_end {
            return Err(invalid(
                path,
                "header",
                "table_end",
                format!("{} (expected {table_end} for {} sections)", header.table_end, header.section_count),
            ));
        }
        if table_end > len {
            return Err(invalid(
                path,
                "header",
                "section_count",
                format!("the section table ends at byte {table_end}, past the end of the {len}-byte file"),
            ));
        }
        if header.file_len != len {
            return Err(invalid(
                path,
                "header",
                "file_len",
                format!("header says {} bytes, the file has {len} (truncated or extended)", header.file_len),
            ));
        }
        let entries: Vec<SectionEntry> =
            bytes[64..table_end as usize].chunks_exact(48).map(bytemuck::pod_read_unaligned).collect();
        let found = table_checksum(&header, &entries);
        if found != header.table_checksum {
            return Err(FormatError::Checksum {
                path: path.to_path_buf(),
                section: "header and section table".into(),
                expected: header.table_checksum,
                found,
            });
        }

        let mut slots: [Option<(usize, SectionEntry)>; 3] = [None; 3];
        let mut spans: Vec<(u64, u64)> = Vec::new();
        for (i, e) in entries.iter().enumerate() {
            let sec = format!("section table entry {i}");
            let kind = SectionKind::from_u32(e.kind)
                .ok_or_else(|| invalid(path, &sec, "kind", format!("unknown section kind {}", e.kind)))?;
            let sec = format!("{} section", kind.name());
            let comp = Compression::from_u32(e.compression)
                .ok_or_else(|| invalid(path, &sec, "compression", format!("unknown compression {}", e.compression)))?;
            if e.offset % SECTION_ALIGN != 0 {
                return Err(invalid(path, &sec, "offset", format!("{} is not a multiple of {SECTION_ALIGN}", e.offset)));
            }
            let end = e.offset.checked_add(e.stored_len).filter(|&end| e.offset >= table_end && end <= len).ok_or_else(|| {
                invalid(
                    path,
                    &sec,
                    "offset",
                    format!("bytes {}..+{} lie outside the file's data area {table_end}..{len}", e.offset, e.stored_len),
                )
            })?;
            if spans.iter().any(|&(a, b)| e.offset < b && a < end) {
                return Err(invalid(path, &sec, "offset", "overlaps another section".into()));
            }
            spans.push((e.offset, end));
            match comp {
                Compression::None if e.raw_len != e.stored_len => {
                    return Err(invalid(
                        path,
                        &sec,
                        "raw_len",
                        format!("{} differs from stored_len {} in an uncompressed section", e.raw_len, e.stored_len),
                    ));
                }
                Compression::Zstd if kind == SectionKind::Metadata => {
                    return Err(invalid(path, &sec, "compression", "the metadata section is never compressed".into()));
                }
                Compression::Zstd
                    if e.raw_len > MAX_RAW_LEN || e.raw_len > e.stored_len.saturating_mul(MAX_ZSTD_RATIO).max(1 << 20) =>
                {
                    return Err(invalid(
                        path,
                        &sec,
                        "raw_len",
                        format!("{} bytes is implausible for {} compressed bytes", e.raw_len, e.stored_len),
                    ));
                }
                _ => {}
            }
            let (size, what) = match kind {
                SectionKind::Metadata => (1, "bytes"),
                SectionKind::Elements => (core::mem::size_of::<Element>() as u64, "52-byte elements"),
                SectionKind::Nodes => (core::mem::size_of::<Node>() as u64, "40-byte nodes"),
            };
            if e.raw_len % size != 0 {
                return Err(invalid(path, &sec, "raw_len", format!("{} is not a whole number of {what}", e.raw_len)));
            }
            let slot = &mut slots[kind as usize - 1];
            if slot.is_some() {
                return Err(invalid(path, &sec, "kind", "appears twice in the section table".into()));
            }
            *slot = Some((i, *e));
        }
        let take = |k: SectionKind| {
            slots[k as usize - 1]
                .map(|(_, e)| e)
                .ok_or_else(|| invalid(path, &format!("{} section", k.name()), "kind", "missing from the section table".into()))
        };
        let meta_e = take(SectionKind::Metadata)?;
        let elem_e = take(SectionKind::Elements)?;
        let node_e = take(SectionKind::Nodes)?;

        let stored = |e: &SectionEntry| e.offset as usize..(e.offset + e.stored_len) as usize;
        let meta_bytes = &bytes[stored(&meta_e)];
        check_sum(path, "metadata section", meta_bytes, meta_e.checksum)?;
        let metadata: Metadata = postcard::from_bytes(meta_bytes)
            .map_err(|e| invalid(path, "metadata section", "postcard", format!("cannot decode: {e}")))?;

        let verify = options.verify_checksums;
        let compressed = elem_e.compression == Compression::Zstd as u32 || node_e.compression == Compression::Zstd as u32;
        if verify {
            check_sum(path, "elements section", &bytes[stored(&elem_e)], elem_e.checksum)?;
            check_sum(path, "nodes section", &bytes[stored(&node_e)], node_e.checksum)?;
        }
        let storage = if compressed {
            let elements: Vec<Element> = decompress(path, "elements section", &bytes[stored(&elem_e)], &elem_e)?;
            let nodes: Vec<Node> = decompress(path, "nodes section", &bytes[stored(&node_e)], &node_e)?;
            Storage::Owned { elements, nodes }
        } else {
            let elements = stored(&elem_e);
            let nodes = stored(&node_e);
            Storage::Mapped { map, elements, nodes }
        };
        let mixture = Mixture {
            path: path.to_path_buf(),
            metadata,
            storage,
            file_len: len,
            version: (header.version_major, header.version_minor),
            checksums_verified: verify,
        };
        crate::validate::validate(&mixture)?;
        Ok(mixture)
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
            // Alignment and length were checked when the file was opened (offsets are multiples of
            // 64 in a page-aligned map, lengths whole numbers of elements), so this cast cannot fail.
            Storage::Mapped { map, elements, .. } => bytemuck::cast_slice(&map[elements.clone()]),
            Storage::Owned { elements, .. } => elements,
        }
    }
    /// All BVH nodes of all levels, in level order.
    pub fn nodes(&self) -> &[Node] {
        match &self.storage {
            Storage::Mapped { map, nodes, .. } => bytemuck::cast_slice(&map[nodes.clone()]),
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
        matches!(self.storage, Storage::Mapped { .. })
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

pub(crate) fn invalid(path: &Path, section: &str, field: &str, reason: String) -> FormatError {
    FormatError::Invalid { path: path.to_path_buf(), section: section.to_string(), field: field.to_string(), reason }
}

fn check_sum(path: &Path, section: &str, bytes: &[u8], expected: u64) -> Result<()> {
    let found = xxhash_rust::xxh3::xxh3_64(bytes);
    if found != expected {
        return Err(FormatError::Checksum { path: path.to_path_buf(), section: section.into(), expected, found });
    }
    Ok(())
}

fn decompress<T: bytemuck::Pod>(path: &Path, section: &str, stored: &[u8], e: &SectionEntry) -> Result<Vec<T>> {
    let n = (e.raw_len / core::mem::size_of::<T>() as u64) as usize;
    let mut out = vec![T::zeroed(); n];
    if e.compression == Compression::None as u32 {
        bytemuck::cast_slice_mut::<T, u8>(&mut out).copy_from_slice(stored);
        return Ok(out);
    }
    let bad = |why: String| invalid(path, section, "zstd", why);
    let mut dec = zstd::stream::read::Decoder::with_buffer(stored).map_err(|e| bad(e.to_string()))?;
    dec.read_exact(bytemuck::cast_slice_mut(&mut out))
        .map_err(|err| bad(format!("decompressed data shorter than raw_len {}: {err}", e.raw_len)))?;
    let mut extra = [0u8; 1];
    match dec.read(&mut extra) {
        Ok(0) => Ok(out),
        Ok(_) => Err(bad(format!("decompresses to more than raw_len {}", e.raw_len))),
        Err(err) => Err(bad(err.to_string())),
    }
}
