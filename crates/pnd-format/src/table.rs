//! Parsing and checking the header and section table of a whole file held in memory.
//!
//! Everything here works on a `&[u8]` of the complete file, so the memory-mapped and the in-memory
//! entry points share it. Every offset and length is checked with overflow-free arithmetic before
//! it is used to slice, so no byte sequence can cause a panic or an out-of-bounds read.

use std::path::Path;

use crate::element::Element;
use crate::error::{FormatError, Result, invalid};
use crate::header::{
    Compression, Header, MAGIC, SECTION_ALIGN, SectionEntry, SectionKind, VERSION_MAJOR, VERSION_MINOR, table_checksum,
};
use crate::node::Node;

/// Largest number of sections a reader accepts.
pub const MAX_SECTIONS: u32 = 16;
/// Largest decompressed array section accepted (256 GiB).
pub const MAX_RAW_LEN: u64 = 1 << 38;
/// Largest accepted ratio of decompressed to stored length of a zstd section (sections of up to
/// 1 MiB decompressed are always accepted).
pub const MAX_ZSTD_RATIO: u64 = 4096;

const HEADER_LEN: u64 = core::mem::size_of::<Header>() as u64;
const ENTRY_LEN: u64 = core::mem::size_of::<SectionEntry>() as u64;

/// The three required sections of a checked table.
#[derive(Debug)]
pub(crate) struct Sections {
    pub header: Header,
    pub metadata: SectionEntry,
    pub elements: SectionEntry,
    pub nodes: SectionEntry,
}

impl Sections {
    /// True when an array section is zstd-compressed.
    pub fn compressed(&self) -> bool {
        self.elements.compression == Compression::Zstd as u32 || self.nodes.compression == Compression::Zstd as u32
    }
}

/// The stored bytes of a section whose bounds [`parse`] has checked.
pub(crate) fn stored(e: &SectionEntry) -> core::ops::Range<usize> {
    e.offset as usize..(e.offset + e.stored_len) as usize
}

/// Longest header plus section table a reader accepts: what [`parse_header`] needs of a file.
pub(crate) const MAX_TABLE_END: u64 = HEADER_LEN + ENTRY_LEN * MAX_SECTIONS as u64;

/// Checks the header and the table checksum of a file of `len` bytes from its first bytes
/// `prefix` (at least its first [`MAX_TABLE_END`] bytes, or all of a shorter file): magic,
/// version, flags, section count, table end, file length. A reader runs it before it maps or
/// reads the rest of a file, so a file that is no `.pnd` costs 832 bytes of reading, however
/// large it is.
pub(crate) fn parse_header(path: &Path, prefix: &[u8], len: u64) -> Result<(Header, Vec<SectionEntry>)> {
    let Some(head) = prefix.get(..HEADER_LEN as usize) else {
        return Err(invalid(path, "header", "file_len", format!("the file is {len} bytes, shorter than the 64-byte header")));
    };
    let header: Header = bytemuck::pod_read_unaligned(head);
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
    let table_end = HEADER_LEN + ENTRY_LEN * header.section_count as u64;
    if header.table_end as u64 != table_end {
        return Err(invalid(
            path,
            "header",
            "table_end",
            format!("{} (expected {table_end} for {} sections)", header.table_end, header.section_count),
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
    let Some(table) = prefix.get(HEADER_LEN as usize..table_end as usize) else {
        return Err(invalid(
            path,
            "header",
            "section_count",
            format!("the section table ends at byte {table_end}, past the end of the {len}-byte file"),
        ));
    };
    let entries: Vec<SectionEntry> = table.chunks_exact(ENTRY_LEN as usize).map(bytemuck::pod_read_unaligned).collect();
    let found = table_checksum(&header, &entries);
    if found != header.table_checksum {
        return Err(FormatError::Checksum {
            path: path.to_path_buf(),
            section: "header and section table".into(),
            expected: header.table_checksum,
            found,
        });
    }
    Ok((header, entries))
}

/// Checks the header, the table checksum, every table entry and the file's layout: sections lie
/// inside the file without overlap, each starts at the first 64-byte boundary after the previous
/// one, the padding between them is zero, and the last one ends the file.
pub(crate) fn parse(path: &Path, bytes: &[u8]) -> Result<Sections> {
    let len = bytes.len() as u64;
    let (header, entries) = parse_header(path, bytes, len)?;
    let table_end = header.table_end as u64;

    let newer_minor = header.version_minor > VERSION_MINOR;
    let mut slots: [Option<SectionEntry>; 3] = [None; 3];
    let mut spans: Vec<(u64, u64, String)> = Vec::with_capacity(entries.len());
    for (i, e) in entries.iter().enumerate() {
        let sec = format!("section table entry {i}");
        let kind = SectionKind::from_u32(e.kind);
        // A newer minor version may add section kinds; an older reader skips them (after the
        // bounds checks below). Within the versions it knows, an unknown kind is corruption.
        if kind.is_none() && !newer_minor {
            return Err(invalid(path, &sec, "kind", format!("unknown section kind {}", e.kind)));
        }
        let sec = kind.map_or(sec, |k| format!("{} section", k.name()));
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
        spans.push((e.offset, end, sec.clone()));
        let Some(kind) = kind else { continue };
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
        *slot = Some(*e);
    }
    check_layout(path, bytes, table_end, &mut spans)?;
    let take = |k: SectionKind| {
        slots[k as usize - 1]
            .ok_or_else(|| invalid(path, &format!("{} section", k.name()), "kind", "missing from the section table".into()))
    };
    Ok(Sections {
        header,
        metadata: take(SectionKind::Metadata)?,
        elements: take(SectionKind::Elements)?,
        nodes: take(SectionKind::Nodes)?,
    })
}

/// Sections sorted by offset must tile the file after the table: each starts at the first 64-byte
/// boundary at or after the previous end, the padding is zero and the last section ends the file.
/// So every byte of a valid file is covered by a checksum or required to be zero.
fn check_layout(path: &Path, bytes: &[u8], table_end: u64, spans: &mut [(u64, u64, String)]) -> Result<()> {
    spans.sort_by_key(|s| (s.0, s.1));
    let mut cursor = table_end;
    for (offset, end, sec) in spans.iter() {
        if *offset < cursor {
            return Err(invalid(path, sec, "offset", format!("{offset} overlaps the bytes before {cursor}")));
        }
        let expected = cursor.div_ceil(SECTION_ALIGN) * SECTION_ALIGN;
        if *offset != expected {
            return Err(invalid(
                path,
                sec,
                "offset",
                format!("{offset} leaves a gap (expected {expected}, the first 64-byte boundary after byte {cursor})"),
            ));
        }
        if bytes[cursor as usize..*offset as usize].iter().any(|&b| b != 0) {
            return Err(invalid(path, sec, "padding", format!("non-zero padding bytes in {cursor}..{offset}")));
        }
        cursor = *end;
    }
    if cursor != bytes.len() as u64 {
        return Err(invalid(
            path,
            "section table",
            "file_len",
            format!("{} bytes after the last section end at {cursor}", bytes.len() as u64 - cursor),
        ));
    }
    Ok(())
}
