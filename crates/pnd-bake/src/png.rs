//! PNG files written atomically (generated normal maps, pictures of a level), encoded straight
//! into the temporary file of [`pnd_format::atomic::write_atomic`].

use std::io::{BufWriter, Write};
use std::path::Path;

use image::{EncodableLayout, ImageBuffer, ImageError, ImageFormat, Pixel, PixelWithColorType};
use pnd_format::atomic::{AtomicError, write_atomic};

/// Encodes `img` as PNG into `path` atomically; `inputs` (files the command read) are refused as
/// targets.
pub fn write_png<P, C>(path: &Path, inputs: &[&Path], img: &ImageBuffer<P, C>) -> Result<(), AtomicError<ImageError>>
where
    P: Pixel + PixelWithColorType,
    [P::Subpixel]: EncodableLayout,
    C: std::ops::Deref<Target = [P::Subpixel]>,
{
    write_atomic(path, inputs, |file| {
        let mut w = BufWriter::new(file);
        img.write_to(&mut w, ImageFormat::Png)?;
        w.flush().map_err(ImageError::IoError)
    })
}
