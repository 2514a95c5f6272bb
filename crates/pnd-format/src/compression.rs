//! Decompression of zstd array sections into typed, aligned vectors.

use std::io::Read;
use std::path::Path;

use crate::error::{FormatError, Result, invalid};
use crate::header::{Compression, SectionEntry};

/// Output grows in steps of at most this many bytes, so a section that declares a huge `raw_len`
/// but holds little data allocates only about twice what it actually decompresses to.
const GROW_STEP: usize = 16 << 20;

/// Decodes the stored bytes of section `e` into exactly `e.raw_len / size_of::<T>()` values.
pub(crate) fn decompress<T: bytemuck::Pod>(path: &Path, section: &str, stored: &[u8], e: &SectionEntry) -> Result<Vec<T>> {
    let size = core::mem::size_of::<T>();
    let n = (e.raw_len / size as u64) as usize;
    if e.compression == Compression::None as u32 {
        let mut out = vec![T::zeroed(); n];
        bytemuck::cast_slice_mut::<T, u8>(&mut out).copy_from_slice(stored);
        return Ok(out);
    }
    let bad = |why: String| invalid(path, section, "zstd", why);
    let undecodable =
        |source: std::io::Error| FormatError::Decompress { path: path.to_path_buf(), section: section.to_string(), source };
    let mut dec = zstd::stream::read::Decoder::with_buffer(stored).map_err(undecodable)?;
    let raw_len = n * size;
    let mut out: Vec<T> = Vec::new();
    let mut filled = 0usize;
    while filled < raw_len {
        if filled == out.len() * size {
            let grow = (out.len() * size).clamp(1 << 16, GROW_STEP) / size + 1;
            out.resize((out.len() + grow).min(n), T::zeroed());
        }
        let buf = &mut bytemuck::cast_slice_mut::<T, u8>(&mut out)[filled..];
        match dec.read(buf) {
            Ok(0) => return Err(bad(format!("decompresses to {filled} bytes, fewer than raw_len {raw_len}"))),
            Ok(k) => filled += k,
            Err(err) if err.kind() == std::io::ErrorKind::Interrupted => {}
            Err(err) => return Err(undecodable(err)),
        }
    }
    let mut extra = [0u8; 1];
    match dec.read(&mut extra) {
        Ok(0) => Ok(out),
        Ok(_) => Err(bad(format!("decompresses to more than raw_len {raw_len}"))),
        Err(err) => Err(undecodable(err)),
    }
}
