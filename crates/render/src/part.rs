//! Partial images (`render --tile I/N`, `--spp-offset K`): one EXR per part holding, for every
//! pixel of its rows, the exact sum of its samples ([`crate::sum`]) and their count, with
//! metadata naming the image it belongs to ([`PartInfo`]). `render merge` (the `merge` module)
//! adds the parts of a frame into the image one process would have rendered.
//!
//! File layout (docs/farm.md, "Part files"): a scan-line EXR (ZIP) whose display window is the
//! whole image and whose data window is the part's rows; channels `R`, `G`, `B` (f32, the part's
//! own pixel means, for viewing), `spp` (u32, samples per pixel) and `sum.<C>.<d>` (u32): digit
//! `d` of the exact sum of channel `C` ([`ExactSum::to_digits`]), stored only for digits that
//! are not zero in every pixel; the header attribute `pnd.part` holds [`PartInfo`] as JSON.

use std::io::{BufReader, BufWriter, Read, Seek, Write};
use std::path::{Path, PathBuf};

use exr::prelude::{
    AnyChannel, AnyChannels, AttributeValue, Encoding, FlatSamples, Image, Layer, LayerAttributes, ReadChannels, ReadLayers,
    SmallVec, Text, Vec2, WritableImage,
};
use glam::Vec3;
use pnd_format::atomic::{AtomicError, write_atomic};

use crate::sampler::PixelPattern;
use crate::settings::RenderSettings;
use crate::sum::{DIGITS, RgbSum};
use crate::tiles::{SampleRange, Tile};

/// Version of the part format written (the `version` of [`PartInfo`]).
pub const PART_VERSION: u32 = 1;

/// Name of the EXR header attribute holding [`PartInfo`].
pub const PART_ATTRIBUTE: &str = "pnd.part";

/// What a part is a part of, and which part it is.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PartInfo {
    pub version: u32,
    /// The scene file as given on the command line (for messages).
    pub scene: String,
    /// xxh3-64 of the scene file and of every texture it references, in order ([`content_hash`]),
    /// hex.
    pub scene_hash: String,
    /// Every setting that changes a pixel, as text (`RenderSettings` with the sample counts
    /// and the scheduling tile size taken out, then the frame whose footprints chose the
    /// microstructure levels, and the mixture files used).
    pub settings: String,
    pub seed: u64,
    pub width: u32,
    pub height: u32,
    pub frame: u32,
    pub tile: Tile,
    /// The rows this part holds (`tile.rows(height)`).
    pub rows: [u32; 2],
    pub samples: SampleRange,
    /// Whether the pixel pattern's strata depend on `samples.total` (`--sampler stratified`, the
    /// default, and `jitter`; not `uniform`).
    pub stratified: bool,
    /// File names of the microstructure mixtures the render mapped.
    pub mixtures: Vec<String>,
}

/// The `settings` of a part: every field of `settings` but the sample count and the scheduling
/// tile size (`RenderSettings` as Rust prints it, so a new setting is included by itself), and
/// for a scene with microstructure materials the frame whose footprints chose their levels and
/// the element step of the cache's bakes.
pub fn settings_text(settings: &RenderSettings, microstructure: Option<(u32, f32)>) -> String {
    let s = RenderSettings { spp: 0, tile_size: 0, ..settings.clone() };
    match microstructure {
        Some((frame, step)) => format!("{s:?}, footprint_frame: {frame}, pnd_step: {step}"),
        None => format!("{s:?}"),
    }
}

impl PartInfo {
    /// The metadata of samples `samples` of `tile` of `frame` of the scene at `scene` (whose
    /// [`content_hash`] is `scene_hash`) rendered with `settings`; `microstructure` and
    /// `mixtures` as in [`settings_text`] and [`PartInfo::mixtures`].
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        scene: &Path,
        scene_hash: u64,
        settings: &RenderSettings,
        microstructure: Option<(u32, f32)>,
        mixtures: Vec<String>,
        frame: u32,
        tile: Tile,
        samples: SampleRange,
    ) -> PartInfo {
        let rows = tile.rows(settings.height);
        PartInfo {
            version: PART_VERSION,
            scene: scene.display().to_string(),
            scene_hash: format!("{scene_hash:016x}"),
            settings: settings_text(settings, microstructure),
            seed: settings.seed,
            width: settings.width,
            height: settings.height,
            frame,
            tile,
            rows: [rows.start, rows.end],
            samples,
            // Both patterns that stratify lay their strata out for the image's total.
            stratified: settings.pattern != PixelPattern::Uniform,
            mixtures,
        }
    }

    /// xxh3-64 of everything that must agree between the parts of one image: the scene's
    /// contents, the settings, the seed and the size (not the frame, tile or samples).
    pub fn identity(&self) -> String {
        let key =
            format!("{}\n{}\n{}\n{}x{}\n{}", self.scene_hash, self.settings, self.seed, self.width, self.height, self.stratified);
        format!("{:016x}", xxhash_rust::xxh3::xxh3_64(key.as_bytes()))
    }

    /// A short description: `frame 3, tile 1/4 (rows 6..12), samples 0..16 of 16`.
    pub fn describe(&self) -> String {
        let s = self.samples;
        format!(
            "frame {}, tile {} (rows {}..{}), samples {}..{} of {}",
            self.frame,
            self.tile,
            self.rows[0],
            self.rows[1],
            s.first,
            s.end(),
            s.total
        )
    }
}

/// Why a part cannot be written or read. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum PartError {
    #[error(transparent)]
    Write(#[from] AtomicError<exr::error::Error>),
    #[error("{}: cannot read the part: {source}", path.display())]
    Read { path: PathBuf, source: exr::error::Error },
    #[error("{}: not a render part (no {PART_ATTRIBUTE} attribute; parts are written by render --tile or --spp-offset)", path.display())]
    NotAPart { path: PathBuf },
    #[error("{}: the {PART_ATTRIBUTE} attribute does not parse: {source}", path.display())]
    Metadata { path: PathBuf, source: serde_json::Error },
    #[error("{}: part format version {found}, this render reads version {PART_VERSION}", path.display())]
    Version { path: PathBuf, found: u32 },
    #[error("{}: {what}", path.display())]
    Layout { path: PathBuf, what: String },
    #[error("rows {}..{} of width {width} are not the {sums} pixel sums given", rows[0], rows[1])]
    Sums { rows: [u32; 2], width: u32, sums: usize },
}

/// A part in memory: its metadata and, per channel, the stored digit planes of its sums.
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    pub info: PartInfo,
    /// `(channel 0–2, digit, one value per pixel of the part's rows)`.
    planes: Vec<(usize, usize, Vec<u32>)>,
}

/// xxh3-64 over the contents of `files` in order, each preceded by its length (the scene and
/// its textures).
pub fn content_hash(files: &[&Path]) -> Result<u64, std::io::Error> {
    let mut h = xxhash_rust::xxh3::Xxh3::new();
    for f in files {
        let bytes = std::fs::read(f).map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", f.display())))?;
        h.update(&(bytes.len() as u64).to_le_bytes());
        h.update(&bytes);
    }
    Ok(h.digest())
}

const CHANNELS: [&str; 3] = ["R", "G", "B"];

/// JSON with every non-ASCII character escaped, so that it is a valid EXR text attribute.
fn ascii_json(info: &PartInfo) -> Result<String, serde_json::Error> {
    let text = serde_json::to_string(info)?;
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        if c.is_ascii() {
            out.push(c);
        } else {
            let mut units = [0u16; 2];
            for u in c.encode_utf16(&mut units) {
                out.push_str(&format!("\\u{u:04x}"));
            }
        }
    }
    Ok(out)
}

impl Part {
    /// The part of `info` from the exact sums of its pixels, row by row over `info.rows`.
    pub fn new(info: PartInfo, sums: &[[[u32; DIGITS]; 3]]) -> Result<Part, PartError> {
        let pixels = info.width as usize * info.rows[1].saturating_sub(info.rows[0]) as usize;
        if info.rows[0] > info.rows[1] || sums.len() != pixels {
            return Err(PartError::Sums { rows: info.rows, width: info.width, sums: sums.len() });
        }
        let mut planes = Vec::new();
        for c in 0..3 {
            for d in 0..DIGITS {
                if sums.iter().any(|p| p[c][d] != 0) {
                    planes.push((c, d, sums.iter().map(|p| p[c][d]).collect()));
                }
            }
        }
        Ok(Part { info, planes })
    }

    /// Pixels held (width × rows).
    pub fn len(&self) -> usize {
        self.info.width as usize * (self.info.rows[1] - self.info.rows[0]) as usize
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The exact sums of pixel `i` of the part (row-major over its rows).
    pub fn sum(&self, i: usize) -> RgbSum {
        let mut digits = [[0u32; DIGITS]; 3];
        for (c, d, v) in &self.planes {
            digits[*c][*d] = v[i];
        }
        RgbSum::from_digits(digits)
    }

    /// Writes the part to `path` atomically (refusing any of `inputs`).
    pub fn write(&self, path: &Path, inputs: &[&Path]) -> Result<(), PartError> {
        let info = &self.info;
        let n = self.len();
        let json = ascii_json(info).map_err(|source| PartError::Metadata { path: path.to_path_buf(), source })?;
        let count = info.samples.count;
        let mut channels: Vec<AnyChannel<FlatSamples>> = Vec::new();
        let means: Vec<Vec3> = (0..n).map(|i| self.sum(i).mean(count)).collect();
        for (c, name) in CHANNELS.iter().enumerate() {
            channels.push(AnyChannel::new(*name, FlatSamples::F32(means.iter().map(|m| m[c]).collect())));
        }
        channels.push(AnyChannel::new("spp", FlatSamples::U32(vec![count; n])));
        for (c, d, v) in &self.planes {
            channels.push(AnyChannel::new(format!("sum.{}.{d}", CHANNELS[*c]).as_str(), FlatSamples::U32(v.clone())));
        }
        let mut attributes = LayerAttributes::named("pnd part");
        attributes.layer_position = Vec2(0, info.rows[0] as i32);
        attributes.other.insert(Text::from(PART_ATTRIBUTE), AttributeValue::Text(Text::from(json.as_str())));
        let size = (info.width as usize, (info.rows[1] - info.rows[0]) as usize);
        let layer = Layer::new(size, attributes, Encoding::SMALL_LOSSLESS, AnyChannels::sort(SmallVec::from_vec(channels)));
        let mut image = Image::from_layer(layer);
        image.attributes.display_window.position = Vec2(0, 0);
        image.attributes.display_window.size = Vec2(info.width as usize, info.height as usize);
        write_atomic(path, inputs, |f| {
            let mut w = BufWriter::new(f);
            image.write().to_buffered(&mut w)?;
            w.flush().map_err(exr::error::Error::from)
        })?;
        Ok(())
    }

    /// Reads only the metadata of the part at `path` (the header).
    pub fn read_info(path: &Path) -> Result<PartInfo, PartError> {
        let read_err = |source| PartError::Read { path: path.to_path_buf(), source };
        let file = std::fs::File::open(path).map_err(|e| read_err(e.into()))?;
        let meta = exr::meta::MetaData::read_from_buffered(BufReader::new(file), false).map_err(read_err)?;
        let header = meta.headers.first().ok_or_else(|| PartError::NotAPart { path: path.to_path_buf() })?;
        info_of(path, &header.own_attributes)
    }

    /// Reads the part at `path`, checking that its channels are those its metadata describes.
    pub fn read(path: &Path) -> Result<Part, PartError> {
        let file = std::fs::File::open(path).map_err(|e| PartError::Read { path: path.to_path_buf(), source: e.into() })?;
        Self::read_from(path, BufReader::new(file))
    }

    fn read_from(path: &Path, reader: impl Read + Seek + Send) -> Result<Part, PartError> {
        let layout = |what: String| PartError::Layout { path: path.to_path_buf(), what };
        let image = exr::prelude::read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .first_valid_layer()
            .all_attributes()
            .non_parallel()
            .from_buffered(reader)
            .map_err(|source| PartError::Read { path: path.to_path_buf(), source })?;
        let layer = image.layer_data;
        let info = info_of(path, &layer.attributes)?;
        let rows = info.rows;
        let size = (info.width as usize, (rows[1] - rows[0]) as usize);
        if (layer.size.0, layer.size.1) != size || layer.attributes.layer_position != Vec2(0, rows[0] as i32) {
            return Err(layout(format!(
                "holds {}x{} pixels at row {}, its metadata says rows {}..{} of width {}",
                layer.size.0, layer.size.1, layer.attributes.layer_position.1, rows[0], rows[1], info.width
            )));
        }
        let n = size.0 * size.1;
        let mut planes = Vec::new();
        let mut spp_seen = false;
        for ch in &layer.channel_data.list {
            let name = ch.name.to_string();
            let u32s = |what: &str| match &ch.sample_data {
                FlatSamples::U32(v) if v.len() == n => Ok(v),
                _ => Err(layout(format!("channel {name:?} is not {n} u32 {what}"))),
            };
            if name == "spp" {
                if u32s("sample counts")?.iter().any(|&c| c != info.samples.count) {
                    return Err(layout(format!("channel \"spp\" differs from the metadata's {} samples", info.samples.count)));
                }
                spp_seen = true;
            } else if let Some(rest) = name.strip_prefix("sum.") {
                let parsed = rest.split_once('.').and_then(|(c, d)| {
                    let c = CHANNELS.iter().position(|x| *x == c)?;
                    let d: usize = d.parse().ok().filter(|&d| d < DIGITS)?;
                    Some((c, d))
                });
                let Some((c, d)) = parsed else { return Err(layout(format!("unknown channel {name:?}"))) };
                planes.push((c, d, u32s("sum digits")?.clone()));
            }
        }
        planes.sort_by_key(|p| (p.0, p.1));
        if !spp_seen {
            return Err(layout("no \"spp\" channel".into()));
        }
        Ok(Part { info, planes })
    }

    /// The mean of each pixel (`ExactSum::mean` over its samples), for tests and previews.
    pub fn means(&self) -> Vec<Vec3> {
        (0..self.len()).map(|i| self.sum(i).mean(self.info.samples.count)).collect()
    }
}

/// The [`PartInfo`] in a header's attributes.
fn info_of(path: &Path, attributes: &LayerAttributes) -> Result<PartInfo, PartError> {
    let Some(AttributeValue::Text(text)) = attributes.other.get(&Text::from(PART_ATTRIBUTE)) else {
        return Err(PartError::NotAPart { path: path.to_path_buf() });
    };
    let text = text.to_string();
    // The version first, so that a newer layout is named as such rather than as bad JSON.
    if let Ok(v) = serde_json::from_str::<serde_json::Value>(&text)
        && let Some(found) = v.get("version").and_then(|v| v.as_u64())
        && found != PART_VERSION as u64
    {
        return Err(PartError::Version { path: path.to_path_buf(), found: found.min(u32::MAX as u64) as u32 });
    }
    let info: PartInfo =
        serde_json::from_str(&text).map_err(|source| PartError::Metadata { path: path.to_path_buf(), source })?;
    let (rows, s) = (info.rows, info.samples);
    let consistent = Tile::new(info.tile.index, info.tile.count, info.height)
        .is_ok_and(|t| t.rows(info.height) == (rows[0]..rows[1]))
        && s.first.checked_add(s.count).is_some_and(|end| end <= s.total);
    if !consistent {
        let what = format!("inconsistent metadata: {} of a {}x{} image", info.describe(), info.width, info.height);
        return Err(PartError::Layout { path: path.to_path_buf(), what });
    }
    Ok(info)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info(frame: u32, tile: Tile, samples: SampleRange) -> PartInfo {
        let (width, height) = (5, 7);
        let r = tile.rows(height);
        PartInfo {
            version: PART_VERSION,
            scene: "scène.ase".into(),
            scene_hash: "0123456789abcdef".into(),
            settings: "settings".into(),
            seed: 3,
            width,
            height,
            frame,
            tile,
            rows: [r.start, r.end],
            samples,
            stratified: true,
            mixtures: vec!["a.pnd".into()],
        }
    }

    #[test]
    fn a_part_round_trips_through_its_exr_file_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let tile = Tile { index: 1, count: 3 };
        let info = info(2, tile, SampleRange { first: 4, count: 4, total: 8 });
        let n = 5 * tile.rows(7).len();
        let sums: Vec<[[u32; DIGITS]; 3]> = (0..n)
            .map(|i| {
                let mut s = RgbSum::default();
                s.add(Vec3::new(i as f32 * 0.37, 1e-30, -2.5));
                s.add(Vec3::new(1e20, 0.0, 0.125));
                s.to_digits()
            })
            .collect();
        let part = Part::new(info.clone(), &sums).unwrap();
        assert!(Part::new(info.clone(), &sums[1..]).is_err());
        let path = dir.path().join("p.exr");
        part.write(&path, &[]).unwrap();
        assert_eq!(Part::read_info(&path).unwrap(), info);
        let back = Part::read(&path).unwrap();
        assert_eq!(back, part);
        assert_eq!(back.sum(3).to_digits(), sums[3]);
        // The preview channels are the means, and other readers see the band in place in the
        // whole image.
        let img = image::open(&path).unwrap().to_rgb32f();
        assert_eq!(img.dimensions(), (5, 7));
        assert_eq!(img.get_pixel(3, 2).0, back.means()[3].to_array());
    }

    #[test]
    fn files_that_are_not_parts_are_refused_with_their_name() {
        let dir = tempfile::tempdir().unwrap();
        let plain = dir.path().join("plain.exr");
        crate::film::Film::new(2, 2).write_exr(&plain).unwrap();
        let e = Part::read(&plain).unwrap_err();
        assert!(matches!(e, PartError::NotAPart { .. }) && e.to_string().contains("plain.exr"), "{e}");
        let junk = dir.path().join("junk.exr");
        std::fs::write(&junk, b"not an exr at all").unwrap();
        let e = Part::read_info(&junk).unwrap_err();
        assert!(e.to_string().starts_with(&junk.display().to_string()), "{e}");
        // A truncated part.
        let path = dir.path().join("cut.exr");
        let t = Tile { index: 0, count: 1 };
        Part::new(info(0, t, SampleRange::all(2)), &vec![[[7; DIGITS]; 3]; 35]).unwrap().write(&path, &[]).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 20]).unwrap();
        let e = Part::read(&path).unwrap_err();
        assert!(e.to_string().contains("cut.exr"), "{e}");
        // Metadata that contradicts itself: rows that are not its tile's, samples past u32.
        let mut bad = info(0, Tile { index: 1, count: 3 }, SampleRange::all(2));
        bad.rows = [0, 2];
        let lying = dir.path().join("lying.exr");
        Part::new(bad, &vec![[[0; DIGITS]; 3]; 10]).unwrap().write(&lying, &[]).unwrap();
        let e = Part::read_info(&lying).unwrap_err();
        assert!(matches!(e, PartError::Layout { .. }) && e.to_string().contains("inconsistent"), "{e}");
        let huge = info(0, Tile::WHOLE, SampleRange { first: u32::MAX, count: 5, total: 7 });
        Part::new(huge, &vec![[[0; DIGITS]; 3]; 35]).unwrap().write(&lying, &[]).unwrap();
        assert!(matches!(Part::read(&lying), Err(PartError::Layout { .. })));
    }
}
