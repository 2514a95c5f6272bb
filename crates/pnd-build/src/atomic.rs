//! Atomic file writes: a temporary file beside the target, fsynced, then renamed over it.

use std::io::Write;
use std::path::Path;

use crate::error::BakeError;

/// Writes `bytes` to `path` atomically: on any error nothing is left at `path` (or the old
/// file stays) and the temporary file is removed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), BakeError> {
    crate::bake::check_output_dir(path)?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let err = |what: &str, e: std::io::Error| BakeError::output(path, format!("{what}: {e}"));
    let mut tmp = tempfile::Builder::new()
        .prefix(&format!("{name}.tmp-"))
        .tempfile_in(dir)
        .map_err(|e| err("cannot create temporary file", e))?;
    tmp.write_all(bytes).map_err(|e| err("cannot write", e))?;
    tmp.as_file().sync_all().map_err(|e| err("cannot fsync", e))?;
    tmp.persist(path).map_err(|e| err("cannot rename temporary file", e.error))?;
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// Encodes an image as PNG into memory and writes it atomically.
pub fn write_png<P, C>(path: &Path, img: &image::ImageBuffer<P, C>) -> Result<(), BakeError>
where
    P: image::Pixel + image::PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
    C: std::ops::Deref<Target = [P::Subpixel]>,
{
    let mut buf = std::io::Cursor::new(Vec::new());
    img.write_to(&mut buf, image::ImageFormat::Png).map_err(|e| BakeError::output(path, format!("cannot encode PNG: {e}")))?;
    write_atomic(path, buf.get_ref())
}
