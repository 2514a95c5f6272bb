//! The `.pnd` writer: sections stream into a temporary file beside the target that replaces it
//! atomically ([`crate::atomic::write_atomic`]), so a crash leaves the old file or the new one,
//! never half a file.

use std::fs::File;
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::Path;

use xxhash_rust::xxh3::Xxh3;

use crate::atomic::{AtomicError, write_atomic};
use crate::element::Element;
use crate::error::{FormatError, Result};
use crate::header::{
    Compression, Header, MAGIC, SECTION_ALIGN, SectionEntry, SectionKind, VERSION_MAJOR, VERSION_MINOR, table_checksum,
};
use crate::metadata::Metadata;
use crate::node::Node;

/// How to write a mixture file.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WriteOptions {
    /// zstd level for the element and node sections; `None` stores them uncompressed (mappable).
    pub zstd_level: Option<i32>,
}

/// Counts and hashes the bytes written through it.
struct Tally<W: Write> {
    inner: W,
    len: u64,
    hash: Xxh3,
}

impl<W: Write> Write for Tally<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.hash.update(&buf[..n]);
        self.len += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

/// Writes `metadata`, `elements` and `nodes` to `path` atomically and returns the file length.
/// `inputs` are files the caller read (a bake's normal map): `path` may not be one of them.
///
/// The same inputs always produce the same bytes. Data the reader would reject (its validation
/// minus checksums) is refused before any file is created. On any error the temporary file is
/// removed and an existing file at `path` is left untouched.
pub fn write_mixture_protecting(
    path: &Path,
    inputs: &[&Path],
    metadata: &Metadata,
    elements: &[Element],
    nodes: &[Node],
    options: &WriteOptions,
) -> Result<u64> {
    crate::atomic::check_target(path, inputs)?;
    crate::validate::validate(path, metadata, elements, nodes, &[])?;
    let meta_bytes = postcard::to_stdvec(metadata).map_err(|source| FormatError::Encode { path: path.to_path_buf(), source })?;
    write_atomic(path, inputs, |file| write_sections(file, &meta_bytes, elements, nodes, options)).map_err(|e| match e {
        AtomicError::Target(t) => FormatError::Target(t),
        AtomicError::Io { path, op, source } => FormatError::Io { path, op, source },
        AtomicError::Encode { path, source: StepError { op, source } } => FormatError::Io { path, op, source },
    })
}

/// [`write_mixture_protecting`] with no inputs to protect.
pub fn write_mixture(
    path: &Path,
    metadata: &Metadata,
    elements: &[Element],
    nodes: &[Node],
    options: &WriteOptions,
) -> Result<u64> {
    write_mixture_protecting(path, &[], metadata, elements, nodes, options)
}

/// An I/O error of one step of [`write_sections`].
#[derive(Debug, thiserror::Error)]
#[error("{op}: {source}")]
struct StepError {
    op: &'static str,
    source: io::Error,
}

/// Streams the zeroed header, the three sections and then the real header into `file`; returns
/// the file length.
fn write_sections(
    file: &mut File,
    meta_bytes: &[u8],
    elements: &[Element],
    nodes: &[Node],
    options: &WriteOptions,
) -> std::result::Result<u64, StepError> {
    let step = |op: &'static str| move |source: io::Error| StepError { op, source };
    let table_end = (core::mem::size_of::<Header>() + 3 * core::mem::size_of::<SectionEntry>()) as u64;
    let mut out = BufWriter::with_capacity(1 << 20, &mut *file);
    out.write_all(&vec![0u8; table_end as usize]).map_err(step("write"))?;
    let mut pos = table_end;
    let mut entries = Vec::with_capacity(3);
    let sections: [(SectionKind, &[u8], bool); 3] = [
        (SectionKind::Metadata, meta_bytes, false),
        (SectionKind::Elements, bytemuck::cast_slice(elements), true),
        (SectionKind::Nodes, bytemuck::cast_slice(nodes), true),
    ];
    for (kind, raw, compressible) in sections {
        let pad = (SECTION_ALIGN - pos % SECTION_ALIGN) % SECTION_ALIGN;
        out.write_all(&[0u8; SECTION_ALIGN as usize][..pad as usize]).map_err(step("write"))?;
        pos += pad;
        let mut tally = Tally { inner: &mut out, len: 0, hash: Xxh3::new() };
        let compression = match options.zstd_level {
            Some(level) if compressible => {
                let mut enc = zstd::stream::write::Encoder::new(&mut tally, level).map_err(step("compress"))?;
                // Knowing the size lets zstd size its window to the section: level 22 on a small
                // map needs a few MB instead of ~700 MB.
                enc.set_pledged_src_size(Some(raw.len() as u64)).map_err(step("compress"))?;
                for chunk in raw.chunks(1 << 20) {
                    enc.write_all(chunk).map_err(step("compress"))?;
                }
                enc.finish().map_err(step("compress"))?;
                Compression::Zstd
            }
            _ => {
                tally.write_all(raw).map_err(step("write"))?;
                Compression::None
            }
        };
        entries.push(SectionEntry {
            kind: kind as u32,
            compression: compression as u32,
            offset: pos,
            stored_len: tally.len,
            raw_len: raw.len() as u64,
            checksum: tally.hash.digest(),
            reserved: 0,
        });
        pos += tally.len;
    }
    out.flush().map_err(step("write"))?;
    drop(out);

    let mut header = Header {
        magic: MAGIC,
        version_major: VERSION_MAJOR,
        version_minor: VERSION_MINOR,
        flags: 0,
        table_end: table_end as u32,
        section_count: entries.len() as u32,
        file_len: pos,
        table_checksum: 0,
        reserved: [0; 24],
    };
    header.table_checksum = table_checksum(&header, &entries);
    file.seek(SeekFrom::Start(0)).map_err(step("seek"))?;
    file.write_all(bytemuck::bytes_of(&header)).map_err(step("write"))?;
    file.write_all(bytemuck::cast_slice(&entries)).map_err(step("write"))?;
    Ok(pos)
}
