//! Decoding normal maps (PNG 8/16-bit and palette, float32 EXR) into a projected-normal field.

use std::io::Cursor;
use std::path::Path;

use image::{DynamicImage, ImageReader};
use pnd_format::{GreenAxis, WrapMode};

use crate::error::BakeError;

/// Largest accepted width or height in texels (so at most 2^28 texels, 2 GiB of decoded
/// float RGB). Larger images are refused before they are decoded.
pub const MAX_SIDE: u32 = 16384;
/// Smallest accepted width or height: the derivative kernel needs two texels per axis.
pub const MIN_SIDE: u32 = 2;
/// Largest normal-map file read (5 GiB: a 16384² float RGBA EXR stored uncompressed is 4 GiB).
/// Larger files, and streams (a fifo, `/dev/zero`) that go on past it, are refused.
pub const MAX_FILE_BYTES: u64 = 5 << 30;
/// A map whose mean normal is further than this from +z (degrees) gets a warning: such maps are
/// usually stored in another encoding than `0.5·(n + 1)` (a height map, signed or swapped
/// channels), or the wrong way up.
pub const MEAN_NORMAL_WARNING_DEGREES: f32 = 30.0;

/// How to decode a normal map.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LoadOptions {
    /// Green channel convention; [`GreenAxis::Down`] flips `n.y` (DirectX maps).
    pub green: GreenAxis,
    /// Replace NaN, infinite and zero-length normals by +z and mirror normals pointing into the
    /// surface (z < 0) to z > 0, counting both in the report; when false such texels are an
    /// error.
    pub repair: bool,
}

impl Default for LoadOptions {
    fn default() -> Self {
        LoadOptions { green: GreenAxis::Up, repair: true }
    }
}

/// What [`NormalMap::load`] found in the file.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadReport {
    /// Decoded pixel format, e.g. `"RGB 8-bit"`.
    pub encoding: String,
    /// File length in bytes.
    pub file_bytes: u64,
    /// xxh3-64 of the file's bytes (how the renderer matches `.pnd` files to textures).
    pub hash: u64,
    /// Number of texels repaired: NaN, infinite or zero-length normals set to +z, plus the
    /// [`LoadReport::inward`] ones.
    pub repaired: u64,
    /// Number of texels whose normal points into the surface (z < 0), mirrored to the outside
    /// (z → −z, which keeps the projected normal).
    pub inward: u64,
    /// Mean of the texels' unit normals as stored (before any repair), normalised; `[0, 0, 1]`
    /// for a map without a valid texel.
    pub mean_normal: [f32; 3],
}

impl LoadReport {
    /// Angle in degrees between [`LoadReport::mean_normal`] and +z.
    pub fn mean_normal_degrees(&self) -> f32 {
        self.mean_normal[2].clamp(-1.0, 1.0).acos().to_degrees()
    }

    /// Warnings about the map read from `path`, one line each naming it: normals pointing into
    /// the surface were mirrored, and the mean normal is far from +z (a likely wrong encoding).
    pub fn warnings(&self, path: &Path) -> Vec<String> {
        let mut w = Vec::new();
        if self.inward > 0 {
            w.push(format!(
                "{}: {} texels have normals pointing into the surface (z < 0); mirrored to z > 0 (--no-repair refuses them)",
                path.display(),
                self.inward
            ));
        }
        let deg = self.mean_normal_degrees();
        if deg > MEAN_NORMAL_WARNING_DEGREES {
            let [x, y, z] = self.mean_normal;
            w.push(format!(
                "{}: the mean normal ({x:.2}, {y:.2}, {z:.2}) is {deg:.0}° from +z: is the map stored as 0.5·(n+1) with blue ≈ 1 where flat?",
                path.display()
            ));
        }
        w
    }
}

/// Reads the file at `path` whole, refusing before reading it a regular file larger than
/// [`MAX_FILE_BYTES`] or one whose first bytes are no image format, and a stream that goes on
/// past [`MAX_FILE_BYTES`]. Memory for the rest is reserved only after the header passed, and
/// fallibly: a file that does not fit in what the process may allocate (`ulimit -v`) is refused
/// ([`BakeError::NoMemory`]) rather than aborting the process.
fn read_image_file(path: &Path) -> Result<Vec<u8>, BakeError> {
    use std::io::Read;
    let read_err = |source| BakeError::Read { path: path.to_path_buf(), source };
    let file = std::fs::File::open(path).map_err(read_err)?;
    let meta = file.metadata().map_err(read_err)?;
    let too_large = || BakeError::input(path, format!("more than {} bytes, the limit of a normal-map file", MAX_FILE_BYTES));
    if meta.is_file() && meta.len() > MAX_FILE_BYTES {
        return Err(too_large());
    }
    let cap = MAX_FILE_BYTES + 1;
    let mut reader = file.take(cap);
    let mut head = [0u8; 64];
    let mut n = 0;
    while n < head.len() {
        match reader.read(&mut head[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(read_err(e)),
        }
    }
    if image::guess_format(&head[..n]).is_err() {
        return Err(BakeError::input(path, "not a recognised image file (expected PNG or EXR)"));
    }
    let mut bytes = head[..n].to_vec();
    // What a regular file says is left; a stream grows as it comes.
    let expected = if meta.is_file() { meta.len().saturating_sub(n as u64) } else { 1 << 20 };
    read_rest(&mut reader, &mut bytes, expected, cap).map_err(|e| match e {
        ReadFault::Io(source) => read_err(source),
        ReadFault::NoMemory(bytes) => BakeError::NoMemory { path: path.to_path_buf(), bytes },
    })?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(too_large());
    }
    Ok(bytes)
}

/// Why [`read_rest`] stopped.
enum ReadFault {
    Io(std::io::Error),
    /// Room for this many bytes in all could not be allocated.
    NoMemory(u64),
}

/// Reads `reader` to its end onto `bytes`, reserving with `try_reserve` (a failed allocation is an
/// error, not an abort): first `expected` more bytes, then as the data comes, at most doubling
/// and never past `cap` bytes in all (what `reader` can deliver at most).
fn read_rest(reader: &mut impl std::io::Read, bytes: &mut Vec<u8>, expected: u64, cap: u64) -> Result<(), ReadFault> {
    let room = |bytes: &mut Vec<u8>, more: u64| {
        let more = usize::try_from(more).map_err(|_| ReadFault::NoMemory(u64::MAX))?;
        bytes.try_reserve_exact(more).map_err(|_| ReadFault::NoMemory(bytes.len() as u64 + more as u64))
    };
    room(bytes, expected.min(cap.saturating_sub(bytes.len() as u64)))?;
    let mut chunk = vec![0u8; 1 << 16];
    loop {
        let n = match reader.read(&mut chunk) {
            Ok(0) => return Ok(()),
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(ReadFault::Io(e)),
        };
        if bytes.capacity() - bytes.len() < n {
            let len = bytes.len() as u64;
            room(bytes, (n as u64).max(len.min(cap.saturating_sub(len))))?;
        }
        bytes.extend_from_slice(&chunk[..n]);
    }
}

/// "half (float16)" or "float32" for an EXR whose first colour channel is stored that way.
fn exr_sample_type(bytes: &[u8]) -> Option<&'static str> {
    let meta = exr::meta::MetaData::read_from_buffered(Cursor::new(bytes), false).ok()?;
    let channel = meta.headers.first()?.channels.list.first()?;
    Some(match channel.sample_type {
        exr::meta::attribute::SampleType::F16 => "float16 (half)",
        exr::meta::attribute::SampleType::F32 => "float32",
        exr::meta::attribute::SampleType::U32 => "uint32",
    })
}

/// A normal map as its projected normals `s = (n.x, n.y)`, row-major, row 0 = top row.
///
/// Texel `(i, j)` has its centre at `u = ((i + 0.5)/width, (j + 0.5)/height)`; between centres
/// the field is bilinear in `s` ([`NormalMap::s_at`]).
#[derive(Clone, Debug, PartialEq)]
pub struct NormalMap {
    pub width: u32,
    pub height: u32,
    /// How the field continues past the edges.
    pub wrap: WrapMode,
    s: Vec<[f32; 2]>,
}

/// Normalises `n`, or returns `None` when it is not finite or has zero length.
fn normalize(n: [f32; 3]) -> Option<[f32; 3]> {
    let len2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
    if !len2.is_finite() || len2 < 1e-12 {
        return None;
    }
    let inv = 1.0 / len2.sqrt();
    Some([n[0] * inv, n[1] * inv, n[2] * inv])
}

impl NormalMap {
    /// A map whose texel `(col, row)` has normal `f(col, row)` (normalised here; NaN or zero
    /// vectors become +z). Wrap mode [`WrapMode::Repeat`]. Mostly for tests.
    ///
    /// # Panics
    /// When `width` or `height` is 0.
    pub fn from_fn(width: u32, height: u32, f: impl Fn(u32, u32) -> [f32; 3]) -> NormalMap {
        assert!(width > 0 && height > 0, "NormalMap::from_fn needs a non-empty size");
        let mut s = Vec::with_capacity(width as usize * height as usize);
        for row in 0..height {
            for col in 0..width {
                let n = normalize(f(col, row)).unwrap_or([0.0, 0.0, 1.0]);
                s.push([n[0], n[1]]);
            }
        }
        NormalMap { width, height, wrap: WrapMode::Repeat, s }
    }

    /// Decodes `path` (PNG RGB/RGBA 8 or 16 bit, palette PNG, float32 EXR storing
    /// `0.5·(n + 1)`): `n = normalize(2·rgb − 1)`, red = +x, green = +y (flipped for
    /// [`GreenAxis::Down`]), blue = +z. Grey images, images smaller than
    /// [`MIN_SIDE`]² or larger than [`MAX_SIDE`] per side are refused.
    pub fn load(path: &Path, opts: &LoadOptions) -> Result<(NormalMap, LoadReport), BakeError> {
        let bytes = read_image_file(path)?;
        let hash = xxhash_rust::xxh3::xxh3_64(&bytes);
        let reader = || {
            ImageReader::new(Cursor::new(&bytes[..]))
                .with_guessed_format()
                .map_err(|source| BakeError::Read { path: path.to_path_buf(), source })
        };
        let probe = reader()?;
        let probe_format = probe.format();
        if probe_format.is_none() {
            return Err(BakeError::input(path, "not a recognised image file (expected PNG or EXR)"));
        }
        let decode = |source| BakeError::Decode { path: path.to_path_buf(), source };
        let (w, h) = probe.into_dimensions().map_err(decode)?;
        check_size(path, w, h)?;
        let mut reader = reader()?;
        let mut limits = image::Limits::default();
        limits.max_image_width = Some(MAX_SIDE);
        limits.max_image_height = Some(MAX_SIDE);
        limits.max_alloc = Some(1u64 << 33);
        reader.limits(limits);
        let img = reader.decode().map_err(decode)?;
        let file_bytes = bytes.len() as u64;
        let exr = (probe_format == Some(image::ImageFormat::OpenExr)).then(|| exr_sample_type(&bytes)).flatten();
        drop(bytes);
        let (mut encoding, rgb) = to_rgb_f32(path, img)?;
        if let Some(t) = exr {
            // The decoder widens every EXR to float32; say how the file stores it.
            encoding = encoding.replace("float32", t);
        }
        let (mut repaired, mut inward) = (0u64, 0u64);
        let mut sum = [0f64; 3];
        let flip = if opts.green == GreenAxis::Down { -1.0 } else { 1.0 };
        let mut s = Vec::with_capacity(w as usize * h as usize);
        let at = |k: usize| (k as u32 % w, k as u32 / w);
        for (k, c) in rgb.chunks_exact(3).enumerate() {
            let n = [2.0 * c[0] - 1.0, flip * (2.0 * c[1] - 1.0), 2.0 * c[2] - 1.0];
            match normalize(n) {
                Some(n) => {
                    for (a, v) in sum.iter_mut().zip(n) {
                        *a += v as f64;
                    }
                    if n[2] < 0.0 {
                        if !opts.repair {
                            let (col, row) = at(k);
                            return Err(BakeError::input(
                                path,
                                format!(
                                    "texel ({col}, {row}) has a normal pointing into the surface (z = {:.3}); allow repair to mirror such normals to z > 0",
                                    n[2]
                                ),
                            ));
                        }
                        inward += 1;
                        repaired += 1;
                    }
                    s.push([n[0], n[1]]);
                }
                None if opts.repair => {
                    repaired += 1;
                    s.push([0.0, 0.0]);
                }
                None => {
                    let (col, row) = at(k);
                    return Err(BakeError::input(
                        path,
                        format!(
                            "texel ({col}, {row}) has a NaN or zero-length normal (allow repair to replace such normals by +z)"
                        ),
                    ));
                }
            }
        }
        let len = (sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2]).sqrt();
        let mean_normal =
            if len > 0.0 { [(sum[0] / len) as f32, (sum[1] / len) as f32, (sum[2] / len) as f32] } else { [0.0, 0.0, 1.0] };
        let report = LoadReport { encoding, file_bytes, hash, repaired, inward, mean_normal };
        Ok((NormalMap { width: w, height: h, wrap: WrapMode::Repeat, s }, report))
    }

    /// The map with another wrap mode.
    pub fn with_wrap(mut self, wrap: WrapMode) -> NormalMap {
        self.wrap = wrap;
        self
    }

    /// Projected normal of texel `(col, row)`.
    pub fn texel(&self, col: u32, row: u32) -> [f32; 2] {
        self.s[row as usize * self.width as usize + col as usize]
    }

    /// All texels' projected normals, row-major.
    pub fn texels(&self) -> &[[f32; 2]] {
        &self.s
    }

    /// Texel index along an axis of `n` texels, continued past the edges by the wrap mode.
    fn fold(&self, i: i64, n: u32) -> u32 {
        match self.wrap {
            WrapMode::Repeat => i.rem_euclid(n as i64) as u32,
            WrapMode::Clamp => i.clamp(0, n as i64 - 1) as u32,
        }
    }

    /// Bilinear projected normal at UV `u` (texel centres at `(i + 0.5)/width`), continued past
    /// the edges by the map's wrap mode.
    pub fn s_at(&self, u: [f32; 2]) -> [f32; 2] {
        let x = u[0] as f64 * self.width as f64 - 0.5;
        let y = u[1] as f64 * self.height as f64 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let (c0, c1) = (self.fold(x0, self.width), self.fold(x0 + 1, self.width));
        let (r0, r1) = (self.fold(y0, self.height), self.fold(y0 + 1, self.height));
        let (a, b, c, d) = (self.texel(c0, r0), self.texel(c1, r0), self.texel(c0, r1), self.texel(c1, r1));
        let mut out = [0.0; 2];
        for k in 0..2 {
            let top = a[k] + fx * (b[k] - a[k]);
            let bottom = c[k] + fx * (d[k] - c[k]);
            out[k] = top + fy * (bottom - top);
        }
        out
    }
}

/// Refuses sizes outside `[MIN_SIDE, MAX_SIDE]` per side.
pub(crate) fn check_size(path: &Path, w: u32, h: u32) -> Result<(), BakeError> {
    if w < MIN_SIDE || h < MIN_SIDE {
        return Err(BakeError::input(path, format!("image is {w}x{h}; at least {MIN_SIDE}x{MIN_SIDE} texels are needed")));
    }
    if w > MAX_SIDE || h > MAX_SIDE {
        return Err(BakeError::input(path, format!("image is {w}x{h}; the limit is {MAX_SIDE} texels per side")));
    }
    Ok(())
}

/// Converts a decoded image to interleaved RGB in `[0, 1]` (floats as stored), refusing grey.
fn to_rgb_f32(path: &Path, img: DynamicImage) -> Result<(String, Vec<f32>), BakeError> {
    use DynamicImage as D;
    let encoding = match &img {
        D::ImageRgb8(_) => "RGB 8-bit",
        D::ImageRgba8(_) => "RGBA 8-bit",
        D::ImageRgb16(_) => "RGB 16-bit",
        D::ImageRgba16(_) => "RGBA 16-bit",
        D::ImageRgb32F(_) => "RGB float32",
        D::ImageRgba32F(_) => "RGBA float32",
        D::ImageLuma8(_) | D::ImageLumaA8(_) | D::ImageLuma16(_) | D::ImageLumaA16(_) => {
            return Err(BakeError::input(path, "grey image: a normal map needs RGB channels"));
        }
        other => return Err(BakeError::input(path, format!("unsupported pixel format {:?}", other.color()))),
    };
    let rgb = match img {
        D::ImageRgb32F(b) => b.into_raw(),
        other => other.into_rgb32f().into_raw(),
    };
    Ok((encoding.to_string(), rgb))
}
