//! The fixed little-endian file header and section table, read in place, and the table checksum
//! that covers both.

use bytemuck::{Pod, Zeroable};
use xxhash_rust::xxh3::Xxh3;

/// File magic: PNG-style, so text-mode transfers and truncations to 7 bits are detected.
pub const MAGIC: [u8; 8] = *b"\x89PND\r\n\x1a\n";
/// The format version this crate writes. Readers accept any minor of the same major.
pub const VERSION_MAJOR: u16 = 2;
pub const VERSION_MINOR: u16 = 0;
/// Array sections start at offsets that are multiples of this.
pub const SECTION_ALIGN: u64 = 64;

/// The 64-byte header at offset 0.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct Header {
    pub magic: [u8; 8],
    pub version_major: u16,
    pub version_minor: u16,
    /// Must be zero in version 1.x; readers reject unknown bits.
    pub flags: u32,
    /// Bytes of header plus section table.
    pub table_end: u32,
    /// Number of entries in the section table that follows the header.
    pub section_count: u32,
    /// Total file length in bytes.
    pub file_len: u64,
    /// xxh3-64 of the header (with this field zero) followed by the section table.
    pub table_checksum: u64,
    pub reserved: [u8; 24],
}

const _: () = assert!(core::mem::size_of::<Header>() == 64);

/// What a section holds.
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SectionKind {
    Metadata = 1,
    Elements = 2,
    Nodes = 3,
}

impl SectionKind {
    pub fn from_u32(v: u32) -> Option<Self> {
        match v {
            1 => Some(Self::Metadata),
            2 => Some(Self::Elements),
            3 => Some(Self::Nodes),
            _ => None,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Self::Metadata => "metadata",
            Self::Elements => "elements",
            Self::Nodes => "nodes",
        }
    }
}

/// How a section's bytes are stored.
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Compression {
    None = 0,
    Zstd = 1,
}

impl Compression {
    pub fn from_u32(v: u32) -> Option<Self> {
        match v {
            0 => Some(Self::None),
            1 => Some(Self::Zstd),
            _ => None,
        }
    }
}

/// One 48-byte entry of the section table.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct SectionEntry {
    /// A [`SectionKind`] value.
    pub kind: u32,
    /// A [`Compression`] value.
    pub compression: u32,
    /// Offset of the stored bytes from the start of the file (a multiple of 64).
    pub offset: u64,
    /// Stored (possibly compressed) length in bytes.
    pub stored_len: u64,
    /// Length after decompression (equal to `stored_len` when uncompressed).
    pub raw_len: u64,
    /// xxh3-64 of the stored bytes.
    pub checksum: u64,
    pub reserved: u64,
}

const _: () = assert!(core::mem::size_of::<SectionEntry>() == 48);

/// xxh3-64 of the header with `table_checksum` zeroed, followed by the section table: the value
/// [`Header::table_checksum`] stores.
pub fn table_checksum(header: &Header, entries: &[SectionEntry]) -> u64 {
    let mut h = *header;
    h.table_checksum = 0;
    let mut x = Xxh3::new();
    x.update(bytemuck::bytes_of(&h));
    x.update(bytemuck::cast_slice(entries));
    x.digest()
}
