//! Variable metadata, serialised with postcard into the file's metadata section.

use serde::{Deserialize, Serialize};

/// Everything about a mixture that is not an array: where it came from, how it was baked,
/// and where each level's elements and nodes sit in the array sections.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Metadata {
    pub source: SourceInfo,
    /// Sampling step `h` of level 0, in texels.
    pub step: f32,
    /// Intrinsic roughness `σr` (projected-normal units).
    pub sigma_r: f32,
    /// Spatial standard deviation `σh` of level 0, in texels.
    pub sigma_h: f32,
    pub green: GreenAxis,
    pub wrap: WrapMode,
    pub builder: BuilderInfo,
    /// One entry per level the bake built, strictly increasing in `level`; levels that are
    /// not stored have no elements and no nodes but keep their grid and measured error.
    pub levels: Vec<LevelInfo>,
}

/// The normal map the mixture was baked from.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SourceInfo {
    /// File name (no directories) of the source image.
    pub name: String,
    /// xxh3-64 of the source file's bytes.
    pub hash: u64,
    pub width: u32,
    pub height: u32,
}

/// Which way the green channel of the source normal map points.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum GreenAxis {
    /// OpenGL convention: green = +y.
    Up,
    /// DirectX convention: green = −y (flipped on load).
    Down,
}

impl GreenAxis {
    /// `up` or `down`, as `pnd-build inspect` prints it.
    pub fn name(self) -> &'static str {
        match self {
            GreenAxis::Up => "up",
            GreenAxis::Down => "down",
        }
    }
}

/// How the normal field continues past the texture's edges.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum WrapMode {
    Repeat,
    Clamp,
}

impl WrapMode {
    /// Every mode.
    pub const ALL: [WrapMode; 2] = [WrapMode::Repeat, WrapMode::Clamp];

    /// `repeat` or `clamp`, as the command line and `pnd-build inspect` write it.
    pub fn name(self) -> &'static str {
        match self {
            WrapMode::Repeat => "repeat",
            WrapMode::Clamp => "clamp",
        }
    }

    /// One line describing the mode.
    pub fn about(self) -> &'static str {
        match self {
            WrapMode::Repeat => "The texture tiles: the field continues from the opposite edge",
            WrapMode::Clamp => "The edge texels extend outwards",
        }
    }
}

/// A name that is no [`WrapMode`].
#[derive(Debug, thiserror::Error)]
#[error("unknown wrap mode {0:?} (expected repeat or clamp)")]
pub struct UnknownWrapMode(pub String);

impl std::str::FromStr for WrapMode {
    type Err = UnknownWrapMode;
    fn from_str(s: &str) -> Result<WrapMode, UnknownWrapMode> {
        WrapMode::ALL.into_iter().find(|m| m.name() == s).ok_or_else(|| UnknownWrapMode(s.to_string()))
    }
}

/// The tool and parameters that wrote the file.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct BuilderInfo {
    pub name: String,
    pub version: String,
    /// Parameters as given, `(name, value)` in a fixed order.
    pub params: Vec<(String, String)>,
}

/// A contiguous range of array indices.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct IndexRange {
    pub first: u64,
    pub count: u64,
}

impl IndexRange {
    pub fn end(&self) -> Option<u64> {
        self.first.checked_add(self.count)
    }
}

/// The element spacing in texels of level `level` for a level-0 step of `step` texels,
/// `step · 2^level`, as the baker records it in [`LevelInfo::spacing`] (levels up to 63).
pub fn level_spacing(step: f32, level: u32) -> f32 {
    step * (1u64 << level.min(63)) as f32
}

/// One mip level of the mixture.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LevelInfo {
    /// Absolute level index k (spacing `step · 2^k` texels); a file may hold a subset of levels.
    pub level: u32,
    /// Element spacing in texels.
    pub spacing: f32,
    /// Cell grid dimensions (columns, rows): level 0 has one element per cell, a coarser level
    /// 1 to `lobes_max` lobes per cell.
    pub grid: [u32; 2],
    /// The level's elements within the element section (cells × mean lobes).
    pub elements: IndexRange,
    /// The level's BVH nodes within the node section.
    pub nodes: IndexRange,
    /// Depth of the level's BVH (a single leaf has depth 1).
    pub depth: u32,
    /// Most lobes any cell holds (1 at level 0).
    pub lobes_max: u32,
    /// Measured relative L1 distance of a cell's normal distribution (its lobes' s-marginals,
    /// σr included) from that of the level-0 elements it replaces, over sampled cells: median
    /// and 95th percentile (0 at level 0; docs/algorithms.md §2).
    pub error_p50: f32,
    pub error_p95: f32,
}

impl LevelInfo {
    /// Mean lobes per cell (elements over cells).
    pub fn lobes_mean(&self) -> f64 {
        let cells = self.grid[0] as u64 * self.grid[1] as u64;
        if cells == 0 { 0.0 } else { self.elements.count as f64 / cells as f64 }
    }
}
