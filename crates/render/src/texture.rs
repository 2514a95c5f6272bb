//! Image textures: loading (PNG, JPEG, TGA, BMP; 8 or 16 bits), bilinear lookup with repeat
//! wrap, 3ds Max's UV transform, and a cache shared by render threads.
//!
//! Conventions: ASE texture coordinates have v pointing UP the image (v = 0 is the bottom row,
//! as the corner labels of assimp's `UVTransformTestImg.png` show), and a texel's value sits at
//! its centre. Colour textures are sRGB-encoded and decoded to linear on load; data textures
//! (bump, normal, and the like) are used as stored. Alpha is always linear.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, RwLock};

use glam::{Vec2, Vec4};

use crate::scene::TextureMap;

/// How a texture's stored values map to the values the renderer uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TextureEncoding {
    /// Colour: RGB decoded from sRGB to linear.
    Srgb,
    /// Data (bump/normal maps, masks): values kept as stored, scaled to [0, 1].
    Linear,
}

/// Why a texture could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum TextureError {
    #[error("{}: cannot read texture: {source}", path.display())]
    Image { path: PathBuf, source: image::ImageError },
    #[error("{}: texture has no pixels", path.display())]
    Empty { path: PathBuf },
}

/// A texture in linear RGBA floats, rows stored top to bottom as in the file.
#[derive(Clone, Debug)]
pub struct Texture {
    pub width: u32,
    pub height: u32,
    texels: Vec<Vec4>,
}

/// sRGB electro-optical transfer function (IEC 61966-2-1).
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
}

impl Texture {
    /// Loads an image file; the format is taken from its content.
    pub fn load(path: &Path, encoding: TextureEncoding) -> Result<Texture, TextureError> {
        let img = image::ImageReader::open(path)
            .map_err(|e| TextureError::Image { path: path.to_path_buf(), source: image::ImageError::IoError(e) })?
            .with_guessed_format()
            .map_err(|e| TextureError::Image { path: path.to_path_buf(), source: image::ImageError::IoError(e) })?
            .decode()
            .map_err(|source| TextureError::Image { path: path.to_path_buf(), source })?;
        let rgba = img.to_rgba32f();
        let (width, height) = rgba.dimensions();
        if width == 0 || height == 0 {
            return Err(TextureError::Empty { path: path.to_path_buf() });
        }
        let texels = rgba.pixels().map(|p| Vec4::from(p.0)).collect();
        Ok(Texture::from_texels(width, height, texels, encoding))
    }

    /// A texture from texels stored top row first; `encoding` says whether RGB is sRGB-encoded.
    /// Panics unless there are `width × height ≥ 1` texels (a programming error, not input).
    pub fn from_texels(width: u32, height: u32, mut texels: Vec<Vec4>, encoding: TextureEncoding) -> Texture {
        assert!(width > 0 && height > 0, "a texture needs at least one texel");
        assert_eq!(texels.len(), width as usize * height as usize, "texel count must be width × height");
        if encoding == TextureEncoding::Srgb {
            for t in &mut texels {
                *t = Vec4::new(srgb_to_linear(t.x), srgb_to_linear(t.y), srgb_to_linear(t.z), t.w);
            }
        }
        Texture { width, height, texels }
    }

    /// The texel in column `x`, row `y` counted from the top.
    pub fn texel(&self, x: u32, y: u32) -> Vec4 {
        self.texels[(y.min(self.height - 1) as usize) * self.width as usize + x.min(self.width - 1) as usize]
    }

    /// Bilinear lookup with repeat wrap; v = 0 is the bottom of the image. Non-finite
    /// coordinates read texel (0, 0) instead of failing.
    pub fn sample(&self, uv: Vec2) -> Vec4 {
        let uv = if uv.is_finite() { uv } else { Vec2::ZERO };
        let (w, h) = (self.width as f32, self.height as f32);
        let x = (uv.x.rem_euclid(1.0)) * w - 0.5;
        let y = (1.0 - uv.y.rem_euclid(1.0)) * h - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let wrap = |i: f32, n: u32| (i as i64).rem_euclid(i64::from(n)) as u32;
        let (xa, xb) = (wrap(x0, self.width), wrap(x0 + 1.0, self.width));
        let (ya, yb) = (wrap(y0, self.height), wrap(y0 + 1.0, self.height));
        let top = self.texel(xa, ya).lerp(self.texel(xb, ya), fx);
        let bottom = self.texel(xa, yb).lerp(self.texel(xb, yb), fx);
        top.lerp(bottom, fy)
    }
}

/// Cache entries: `None` records a file that failed to load, so it is tried (and warned about) once.
type Entries = HashMap<(PathBuf, TextureEncoding), Option<Arc<Texture>>>;

/// Loads each texture file once and shares it between threads.
#[derive(Debug, Default)]
pub struct TextureCache {
    entries: RwLock<Entries>,
    warnings: RwLock<Vec<String>>,
}

impl TextureCache {
    pub fn new() -> Self {
        Self::default()
    }

    /// The texture of a material map, loading it on first use. A map whose file was not
    /// resolved, or cannot be decoded, gives `None` (once with a warning), and the renderer then
    /// uses a neutral value.
    pub fn get(&self, map: &TextureMap, encoding: TextureEncoding) -> Option<Arc<Texture>> {
        let path = map.path.as_ref()?;
        self.get_path(path, encoding)
    }

    /// The texture at `path`, loading it on first use.
    pub fn get_path(&self, path: &Path, encoding: TextureEncoding) -> Option<Arc<Texture>> {
        let key = (path.to_path_buf(), encoding);
        if let Ok(entries) = self.entries.read()
            && let Some(e) = entries.get(&key)
        {
            return e.clone();
        }
        let mut entries = self.entries.write().unwrap_or_else(|e| e.into_inner());
        if let Some(e) = entries.get(&key) {
            return e.clone();
        }
        let loaded = match Texture::load(path, encoding) {
            Ok(t) => Some(Arc::new(t)),
            Err(e) => {
                self.warnings.write().unwrap_or_else(|e| e.into_inner()).push(format!("{e}; using a neutral value"));
                None
            }
        };
        entries.insert(key, loaded.clone());
        loaded
    }

    /// Problems met while loading, one line each.
    pub fn warnings(&self) -> Vec<String> {
        self.warnings.read().map(|w| w.clone()).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn checker() -> Texture {
        // 2×2, top row black/white, bottom row red/green.
        let t = vec![Vec4::new(0.0, 0.0, 0.0, 1.0), Vec4::ONE, Vec4::new(1.0, 0.0, 0.0, 1.0), Vec4::new(0.0, 1.0, 0.0, 1.0)];
        Texture::from_texels(2, 2, t, TextureEncoding::Linear)
    }

    #[test]
    fn v_zero_is_the_bottom_row_and_texel_centres_are_exact() {
        let t = checker();
        assert_eq!(t.sample(Vec2::new(0.25, 0.25)), Vec4::new(1.0, 0.0, 0.0, 1.0));
        assert_eq!(t.sample(Vec2::new(0.75, 0.75)), Vec4::ONE);
    }

    #[test]
    fn bilinear_blends_neighbours_and_wraps_around_the_edges() {
        let t = checker();
        let mid = t.sample(Vec2::new(0.5, 0.25));
        assert!((mid - Vec4::new(0.5, 0.5, 0.0, 1.0)).length() < 1e-6, "{mid}");
        // u = 0 lies halfway between the last and the first column.
        let edge = t.sample(Vec2::new(0.0, 0.25));
        assert!((edge - Vec4::new(0.5, 0.5, 0.0, 1.0)).length() < 1e-6, "{edge}");
        assert_eq!(t.sample(Vec2::new(-0.75, 2.25)), t.sample(Vec2::new(0.25, 0.25)));
        assert!(t.sample(Vec2::new(f32::NAN, 0.5)).is_finite());
    }

    #[test]
    fn srgb_textures_are_decoded_to_linear_and_data_textures_are_not() {
        let mid = vec![Vec4::new(0.5, 0.5, 0.5, 0.5)];
        let c = Texture::from_texels(1, 1, mid.clone(), TextureEncoding::Srgb).sample(Vec2::ZERO);
        assert!((c.x - 0.21404).abs() < 1e-4 && c.w == 0.5, "{c}");
        let d = Texture::from_texels(1, 1, mid, TextureEncoding::Linear).sample(Vec2::ZERO);
        assert_eq!(d, Vec4::splat(0.5));
    }

    #[test]
    fn cache_loads_a_file_once_and_reports_missing_files_as_none() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("t.png");
        image::RgbaImage::from_pixel(2, 1, image::Rgba([255, 0, 0, 255])).save(&path).expect("save");
        let cache = TextureCache::new();
        let a = cache.get_path(&path, TextureEncoding::Srgb).expect("loads");
        let b = cache.get_path(&path, TextureEncoding::Srgb).expect("cached");
        assert!(Arc::ptr_eq(&a, &b));
        assert_eq!(a.sample(Vec2::new(0.25, 0.5)), Vec4::new(1.0, 0.0, 0.0, 1.0));
        assert!(cache.get_path(&dir.path().join("missing.png"), TextureEncoding::Srgb).is_none());
        assert_eq!(cache.warnings().len(), 1);
    }
}
