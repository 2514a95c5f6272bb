//! The image being rendered and its output: linear RGB pixels, sRGB-encoded PNG or JPEG with an
//! exposure, linear float EXR, each written atomically ([`pnd_format::atomic`]: temporary file in the
//! target folder, then rename; the command's inputs are never replaced).

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use glam::Vec3;
use image::{ImageError, ImageFormat, Rgb32FImage, RgbImage};
use pnd_format::atomic::{AtomicError, write_atomic};

/// A linear RGB image, row-major from the top-left pixel.
#[derive(Clone, Debug, PartialEq)]
pub struct Film {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<Vec3>,
}

/// Errors writing an image: the target refused, an I/O failure or the encoder's error, each
/// naming the file.
pub type FilmError = AtomicError<ImageError>;

/// The file formats a film is written as.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ImageFile {
    /// 8-bit sRGB PNG, each channel multiplied by 2^exposure first.
    Png { exposure: f32 },
    /// Linear 32-bit float EXR (no exposure: the values are the radiance).
    Exr,
    /// 8-bit sRGB JPEG (quality 95), each channel multiplied by 2^exposure first.
    Jpeg { exposure: f32 },
}

impl ImageFile {
    /// The format the extension of `path` names, case-insensitively: `.png`, `.exr`, `.jpg` or
    /// `.jpeg`; `None` for any other extension or none.
    pub fn for_path(path: &Path, exposure: f32) -> Option<ImageFile> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "png" => Some(ImageFile::Png { exposure }),
            "exr" => Some(ImageFile::Exr),
            "jpg" | "jpeg" => Some(ImageFile::Jpeg { exposure }),
            _ => None,
        }
    }
}

/// `out.png` → `out_0007.png`: the file of frame 7 when `render --frames` writes several.
pub fn numbered(path: &Path, frame: u32) -> PathBuf {
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let name = match path.extension() {
        Some(e) => format!("{stem}_{frame:04}.{}", e.to_string_lossy()),
        None => format!("{stem}_{frame:04}"),
    };
    path.with_file_name(name)
}

/// The sRGB transfer function (IEC 61966-2-1).
pub fn linear_to_srgb(x: f32) -> f32 {
    if x <= 0.003_130_8 { 12.92 * x } else { 1.055 * x.powf(1.0 / 2.4) - 0.055 }
}

impl Film {
    pub fn new(width: u32, height: u32) -> Self {
        Film { width, height, pixels: vec![Vec3::ZERO; width as usize * height as usize] }
    }

    pub fn get(&self, x: u32, y: u32) -> Vec3 {
        self.pixels[(y * self.width + x) as usize]
    }

    /// Mean of all pixel values (per channel).
    pub fn mean(&self) -> Vec3 {
        self.pixels.iter().copied().sum::<Vec3>() / self.pixels.len().max(1) as f32
    }

    /// 8-bit sRGB: each channel multiplied by 2^exposure, clamped to [0, 1] (+∞, a value the
    /// exposure scaled past the largest float, is white; NaN is black), sRGB-encoded.
    pub fn to_srgb8(&self, exposure: f32) -> RgbImage {
        let scale = 2f32.powf(exposure);
        let mut img = RgbImage::new(self.width, self.height);
        for (i, p) in img.pixels_mut().enumerate() {
            let c = self.pixels[i] * scale;
            let enc = |v: f32| (linear_to_srgb(if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) }) * 255.0 + 0.5) as u8;
            p.0 = [enc(c.x), enc(c.y), enc(c.z)];
        }
        img
    }

    pub fn to_rgb32f(&self) -> Rgb32FImage {
        let mut img = Rgb32FImage::new(self.width, self.height);
        for (i, p) in img.pixels_mut().enumerate() {
            p.0 = self.pixels[i].to_array();
        }
        img
    }

    /// Writes the film as `file` to `path` atomically, refusing to replace any of `inputs` (the
    /// files the command read).
    pub fn write(&self, path: &Path, file: ImageFile, inputs: &[&Path]) -> Result<(), FilmError> {
        write_atomic(path, inputs, |f| {
            let mut w = BufWriter::new(f);
            match file {
                ImageFile::Png { exposure } => self.to_srgb8(exposure).write_to(&mut w, ImageFormat::Png)?,
                ImageFile::Exr => self.to_rgb32f().write_to(&mut w, ImageFormat::OpenExr)?,
                ImageFile::Jpeg { exposure } => {
                    self.to_srgb8(exposure).write_with_encoder(image::codecs::jpeg::JpegEncoder::new_with_quality(&mut w, 95))?
                }
            }
            w.flush().map_err(ImageError::IoError)
        })
    }

    /// Writes the sRGB PNG atomically.
    pub fn write_png(&self, path: &Path, exposure: f32) -> Result<(), FilmError> {
        self.write(path, ImageFile::Png { exposure }, &[])
    }

    /// Writes the linear float EXR atomically.
    pub fn write_exr(&self, path: &Path) -> Result<(), FilmError> {
        self.write(path, ImageFile::Exr, &[])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_and_exr_round_trip_through_the_image_crate() {
        let dir = tempfile::tempdir().unwrap();
        let mut film = Film::new(3, 2);
        film.pixels[1] = Vec3::new(0.5, 2.0, 0.0);
        let png = dir.path().join("a.png");
        let exr = dir.path().join("a.exr");
        film.write_png(&png, 0.0).unwrap();
        film.write_exr(&exr).unwrap();
        let back = image::open(&png).unwrap().to_rgb8();
        assert_eq!(back.get_pixel(1, 0).0, [188, 255, 0]);
        let back = image::open(&exr).unwrap().to_rgb32f();
        assert_eq!(back.get_pixel(1, 0).0, [0.5, 2.0, 0.0]);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2, "no temporary files left");
    }

    #[test]
    fn w1_the_extension_names_the_format() {
        for (name, want) in [
            ("a.png", Some(ImageFile::Png { exposure: 1.0 })),
            ("a.PNG", Some(ImageFile::Png { exposure: 1.0 })),
            ("a.exr", Some(ImageFile::Exr)),
            ("a.jpg", Some(ImageFile::Jpeg { exposure: 1.0 })),
            ("a.JPEG", Some(ImageFile::Jpeg { exposure: 1.0 })),
            ("a.tiff", None),
            ("a", None),
            ("dir.png/a", None),
        ] {
            assert_eq!(ImageFile::for_path(Path::new(name), 1.0), want, "{name}");
        }
    }

    #[test]
    fn w2_values_scaled_past_the_largest_float_are_white_and_nan_is_black() {
        let mut film = Film::new(3, 1);
        film.pixels = vec![Vec3::splat(1e30), Vec3::splat(f32::NAN), Vec3::splat(0.5)];
        let img = film.to_srgb8(64.0);
        assert_eq!((img.get_pixel(0, 0).0, img.get_pixel(1, 0).0, img.get_pixel(2, 0).0), ([255; 3], [0; 3], [255; 3]));
    }
}
