//! Atomic writer: sections stream into `NAME.tmp-XXXXXX` beside the target, which is fsynced and
//! renamed over the target, so a crash leaves the old file or the new one, never half a file.

use std::fs::File;
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use xxhash_rust::xxh3::Xxh3;

use crate::error::{FormatError, Result};
use crate::header::{Compression, Header, MAGIC, SECTION_ALIGN, SectionEntry, SectionKind, VERSION_MAJOR, VERSION_MINOR};
use crate::{Element, Metadata, Node};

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
///
/// The same inputs always produce the same bytes. Data the reader would reject (the validation of
/// [`crate::Mixture::open`] minus checksums) is refused before any file is created. On any error
/// the temporary file is removed and an existing file at `path` is left untouched.
pub fn write_mixture(
    path: &Path,
    metadata: &Metadata,
    elements: &[Element],
    nodes: &[Node],
    options: &WriteOptions,
) -> Result<u64> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| FormatError::Write { path: path.to_path_buf(), reason: "the path has no file name".into() })?;
    if !dir.is_dir() {
        return Err(FormatError::Write {
            path: path.to_path_buf(),
            reason: format!("directory {} does not exist", dir.display()),
        });
    }
    crate::validate::validate(path, metadata, elements, nodes, &[])?;
    let io_err = |op: &'static str| move |source: io::Error| FormatError::Io { path: path.to_path_buf(), op, source };
    let tmp = tempfile::Builder::new()
        .prefix(&format!("{}.tmp-", name.to_string_lossy()))
        .rand_bytes(6)
        .tempfile_in(&dir)
        .map_err(io_err("create temporary file"))?;
    let meta_bytes = postcard::to_stdvec(metadata)
        .map_err(|e| FormatError::Write { path: path.to_path_buf(), reason: format!("metadata: {e}") })?;

    let mut file = tmp.as_file().try_clone().map_err(io_err("clone handle"))?;
    let table_end = (core::mem::size_of::<Header>() + 3 * core::mem::size_of::<SectionEntry>()) as u64;
    let mut out = BufWriter::with_capacity(1 << 20, &mut file);
    out.write_all(&vec![0u8; table_end as usize]).map_err(io_err("write"))?;
    let mut pos = table_end;
    let mut entries = Vec::with_capacity(3);
    let sections: [(SectionKind, &[u8], bool); 3] = [
        (SectionKind::Metadata, &meta_bytes, false),
        (SectionKind::Elements, bytemuck::cast_slice(elements), true),
        (SectionKind::Nodes, bytemuck::cast_slice(nodes), true),
    ];
    for (kind, raw, compressible) in sections {
        let pad = (SECTION_ALIGN - pos % SECTION_ALIGN) % SECTION_ALIGN;
        out.write_all(&[0u8; SECTION_ALIGN as usize][..pad as usize]).map_err(io_err("write"))?;
        pos += pad;
        let mut tally = Tally { inner: &mut out, len: 0, hash: Xxh3::new() };
        let compression = match options.zstd_level {
            Some(level) if compressible => {
                let mut enc = zstd::stream::write::Encoder::new(&mut tally, level).map_err(io_err("compress"))?;
                for chunk in raw.chunks(1 << 20) {
                    enc.write_all(chunk).map_err(io_err("compress"))?;
                }
                enc.finish().map_err(io_err("compress"))?;
                Compression::Zstd
            }
            _ => {
                tally.write_all(raw).map_err(io_err("write"))?;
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
    out.flush().map_err(io_err("write"))?;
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
    file.seek(SeekFrom::Start(0)).map_err(io_err("seek"))?;
    file.write_all(bytemuck::bytes_of(&header)).map_err(io_err("write"))?;
    file.write_all(bytemuck::cast_slice(&entries)).map_err(io_err("write"))?;
    file.sync_all().map_err(io_err("fsync"))?;
    tmp.persist(path).map_err(|e| FormatError::Io { path: path.to_path_buf(), op: "rename temporary file", source: e.error })?;
    // Persist the rename itself.
    if let Ok(d) = File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(pos)
}

/// xxh3-64 of the header with `table_checksum` zeroed, followed by the section table.
pub(crate) fn table_checksum(header: &Header, entries: &[SectionEntry]) -> u64 {
    let mut h = *header;
    h.table_checksum = 0;
    let mut x = Xxh3::new();
    x.update(bytemuck::bytes_of(&h));
    x.update(bytemuck::cast_slice(entries));
    x.digest()
}
