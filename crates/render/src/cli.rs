//! The `render` command line: argument structs (clap derive, with value parsers so that a bad
//! flag exits with status 2 before any work), their resolution into [`RenderSettings`], and the
//! render/info/merge/farm commands, which run frames through [`crate::pipeline`], parts through
//! [`crate::merge`] and job arrays through [`crate::farm`].
//!
//! To add a flag: add a field to [`RenderArgs`] and map it in [`RenderArgs::settings`] (or read
//! it in [`run_render`]).

use std::collections::HashSet;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use clap::builder::PossibleValue;
use clap::{Args, Parser, Subcommand, ValueEnum};
use glam::Vec3;
use pnd_format::atomic::{TargetError, check_target, same_file};

use crate::farm::{FarmError, FarmRequest, SlurmArgs};
use crate::film::ImageFile;
use crate::filter::PixelFilter;
use crate::light::{EnvMap, EnvMapError, Environment};
use crate::limits::{check_image, check_scene};
use crate::merge::{MergeError, MergeOptions};
use crate::microstructure::{CacheOptions, MicroError, NdfMethod, ShadingNormal, is_microstructure_map};
use crate::part::{Part, PartError, PartInfo};
use crate::pipeline::PreparedScene;
use crate::sampler::PixelPattern;
use crate::scene::Scene;
use crate::settings::{CameraChoice, GlintSettings, Lighting, RenderSettings, Strategy};
use crate::tiles::{SampleRange, Tile, WorkError};

/// `render SCENE.ase -o OUT.png [options]` or `render info SCENE.ase [--json]`.
#[derive(Parser, Debug)]
#[command(name = "render", version, about = "Path-traced images of ASE scenes")]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    #[command(flatten)]
    pub render: RenderArgs,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Print a summary of the scene.
    Info {
        scene: PathBuf,
        /// One JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Assemble parts (`render --tile`, `--spp-offset`) into frames, bit-identical to one
    /// process; refuses a missing, overlapping or mismatched part, naming it (docs/farm.md).
    Merge(MergeArgs),
    /// Render frames as a Slurm job array (one task per frame and tile) and a dependent merge
    /// job (docs/farm.md). Takes every option of `render` that changes the image.
    Farm(Box<FarmArgs>),
}

/// Options of `render merge`.
#[derive(Args, Debug, Clone)]
pub struct MergeArgs {
    /// The part files (EXR files written by `render --tile` or `--spp-offset`).
    #[arg(required_unless_present = "parts_from")]
    pub parts: Vec<PathBuf>,
    /// Also merge the part files listed in FILE, one path per line (empty lines skipped;
    /// relative paths from the current directory), for more parts than one command line holds
    /// (`render farm`'s merge job reads its `parts.list` so).
    #[arg(long, value_name = "FILE")]
    pub parts_from: Option<PathBuf>,
    /// Output PNG. With --frames, frame numbers are inserted before the extension, as `render`
    /// does.
    #[arg(short = 'o', long)]
    pub output: PathBuf,
    /// Also write linear float EXR here.
    #[arg(long)]
    pub exr: Option<PathBuf>,
    /// Exposure in stops applied before sRGB encoding of the PNG.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub exposure: f32,
    /// Frames to assemble, `A..B` or `A` (every one must be complete; outputs are numbered)
    /// [default: the parts' one frame, output not numbered].
    #[arg(long, value_parser = parse_frames)]
    pub frames: Option<(u32, u32)>,
    /// Refuse parts whose identity (scene contents, settings, seed, size) is not this one
    /// (`render farm` passes the identity of the image it submitted).
    #[arg(long)]
    pub expect_identity: Option<String>,
}

/// Options of `render farm`: the image options of `render` and the Slurm options (the options
/// the farm sets per task are hidden from its help, and refused).
#[derive(Args, Debug, Clone)]
#[command(
    mut_arg("tile", |a| a.hide(true)),
    mut_arg("spp_offset", |a| a.hide(true)),
    mut_arg("spp_total", |a| a.hide(true)),
    mut_arg("footprint_frame", |a| a.hide(true)),
    mut_arg("bake_only", |a| a.hide(true))
)]
pub struct FarmArgs {
    #[command(flatten)]
    pub render: RenderArgs,
    #[command(flatten)]
    pub slurm: SlurmArgs,
}

/// The standard deviation, in pixels, of `--filter gaussian`.
pub const GAUSSIAN_FILTER_SIGMA: f32 = 0.3;

/// The command line's filters: `gaussian` (σ = [`GAUSSIAN_FILTER_SIGMA`]) and `box`.
impl ValueEnum for PixelFilter {
    fn value_variants<'a>() -> &'a [Self] {
        &[PixelFilter::Gaussian { sigma: GAUSSIAN_FILTER_SIGMA }, PixelFilter::Box]
    }
    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(match self {
            PixelFilter::Gaussian { .. } => PossibleValue::new("gaussian").help("Gaussian of standard deviation 0.3 pixel"),
            PixelFilter::Box => PossibleValue::new("box").help("Uniform over the pixel"),
        })
    }
}

/// A flag value its parser refused (clap prints it and exits with status 2).
#[derive(Debug, PartialEq, Eq, thiserror::Error)]
#[error("expected {expected}, got {got:?}")]
pub struct BadValue {
    pub expected: &'static str,
    pub got: String,
}

/// A finite number greater than 0.
fn positive(text: &str) -> Result<f32, BadValue> {
    match text.trim().parse::<f32>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(BadValue { expected: "a positive number", got: text.to_string() }),
    }
}

/// A finite number ≥ 0.
fn non_negative(text: &str) -> Result<f32, BadValue> {
    match text.trim().parse::<f32>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(BadValue { expected: "a number >= 0", got: text.to_string() }),
    }
}

/// `R,G,B`: three finite numbers ≥ 0 (linear RGB).
pub fn parse_rgb(text: &str) -> Result<Vec3, BadValue> {
    let err = || BadValue { expected: "R,G,B (three numbers >= 0)", got: text.to_string() };
    let v: Vec<f32> = text.split(',').map(|t| t.trim().parse::<f32>().map_err(|_| err())).collect::<Result<_, _>>()?;
    match v[..] {
        [r, g, b] if v.iter().all(|c| c.is_finite() && *c >= 0.0) => Ok(Vec3::new(r, g, b)),
        _ => Err(err()),
    }
}

/// `--env`: a uniform colour or an image file.
#[derive(Clone, Debug, PartialEq)]
pub enum EnvArg {
    Color(Vec3),
    File(PathBuf),
}

/// `R,G,B` is a uniform environment; anything else names an equirectangular image (a value
/// of numbers and commas that is not three numbers ≥ 0 is refused).
pub fn parse_env(text: &str) -> Result<EnvArg, BadValue> {
    if text.chars().all(|c| c.is_ascii_digit() || ".,+-eE ".contains(c)) && text.contains(',') {
        return parse_rgb(text).map(EnvArg::Color);
    }
    if text.trim().is_empty() {
        return Err(BadValue { expected: "R,G,B or an equirectangular image file", got: text.to_string() });
    }
    Ok(EnvArg::File(PathBuf::from(text)))
}

/// `--camera`: a scene camera by index or name, or the automatic view.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CameraArg {
    Auto,
    Index(usize),
    Name(String),
}

/// `auto`, a number (an index in file order) or a camera name.
pub fn parse_camera(text: &str) -> Result<CameraArg, BadValue> {
    if text.is_empty() {
        return Err(BadValue { expected: "a camera name, an index or auto", got: text.to_string() });
    }
    Ok(if text.eq_ignore_ascii_case("auto") {
        CameraArg::Auto
    } else if let Ok(i) = text.parse::<usize>() {
        CameraArg::Index(i)
    } else {
        CameraArg::Name(text.to_string())
    })
}

/// Most frames one command renders (`--frames A..B`): every frame's outputs are checked before
/// the first is rendered.
pub const MAX_FRAMES: u32 = 100_000;

/// `A..B` (inclusive, A ≤ B, at most [`MAX_FRAMES`] frames) or `A`.
pub fn parse_frames(s: &str) -> Result<(u32, u32), BadValue> {
    let err = || BadValue { expected: "A..B or A with A <= B and at most 100000 frames", got: s.to_string() };
    let num = |t: &str| t.trim().parse::<u32>().map_err(|_| err());
    let (a, b) = match s.split_once("..") {
        Some((a, b)) => (num(a)?, num(b)?),
        None => (num(s)?, num(s)?),
    };
    if a > b || b - a >= MAX_FRAMES { Err(err()) } else { Ok((a, b)) }
}

/// A thread count from 1 to [`pnd_bake::thread_limit`] (256, or the number of cores when more).
pub fn parse_threads(s: &str) -> Result<u32, BadValue> {
    match s.trim().parse::<u64>() {
        Ok(n) if n >= 1 && n <= pnd_bake::thread_limit() as u64 => Ok(n as u32),
        _ => Err(BadValue { expected: "a thread count from 1 to 256 (or to the number of cores when more)", got: s.to_string() }),
    }
}

/// Largest `--exposure` magnitude in stops: 2^±64 keeps every scaled value a finite float.
pub const MAX_EXPOSURE: f32 = 64.0;

/// Parses `--exposure`: a finite number of stops from −64 to 64.
pub fn parse_exposure(s: &str) -> Result<f32, BadValue> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() && v.abs() <= MAX_EXPOSURE => Ok(v),
        _ => Err(BadValue { expected: "a number of stops from -64 to 64", got: s.to_string() }),
    }
}

/// `I/N` with 0 ≤ I < N (`--tile`; the image height is checked later, [`Tile::new`]).
pub fn parse_tile(s: &str) -> Result<Tile, BadValue> {
    let err = || BadValue { expected: "I/N with 0 <= I < N", got: s.to_string() };
    let (i, n) = s.split_once('/').ok_or_else(err)?;
    let (index, count) = (i.trim().parse::<u32>().map_err(|_| err())?, n.trim().parse::<u32>().map_err(|_| err())?);
    if index >= count { Err(err()) } else { Ok(Tile { index, count }) }
}

/// Parses `--pnd-step`: a number of texels in [1/8, 8] (below 1/8 level 0 alone would hold 64
/// elements per texel).
pub fn parse_step(s: &str) -> Result<f32, BadValue> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() && (0.125..=8.0).contains(&v) => Ok(v),
        _ => Err(BadValue { expected: "a number of texels between 0.125 and 8", got: s.to_string() }),
    }
}

/// `--pndf-max-error`: a relative L1 distance ≥ 0, or `inf`.
pub fn parse_max_error(s: &str) -> Result<f32, BadValue> {
    match s.trim().parse::<f32>() {
        Ok(v) if v >= 0.0 && !v.is_nan() => Ok(v),
        _ => Err(BadValue { expected: "a relative L1 error ≥ 0 (or inf)", got: s.to_string() }),
    }
}

/// Options of the render command.
#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    /// The ASE scene.
    #[arg(required = true)]
    pub scene: Option<PathBuf>,
    /// Output image; the extension names the format: .png or .jpg/.jpeg (8-bit sRGB, tone-mapped
    /// by --exposure) or .exr (linear float); other names are refused. With --frames, frame
    /// numbers are inserted before the extension (`out_0003.png`). Written atomically; never the
    /// scene, one of its textures, the --exr file or an existing non-regular file.
    #[arg(short = 'o', long, required_unless_present = "bake_only")]
    pub output: Option<PathBuf>,
    /// Also write linear float EXR here (a name ending in .exr).
    #[arg(long)]
    pub exr: Option<PathBuf>,
    /// Image width in pixels (at least 1).
    #[arg(long, default_value_t = 640, value_parser = clap::value_parser!(u32).range(1..))]
    pub width: u32,
    /// Image height in pixels (at least 1).
    #[arg(long, default_value_t = 480, value_parser = clap::value_parser!(u32).range(1..))]
    pub height: u32,
    /// Samples per pixel (1 to 16777216; the default keeps the bundled demo, glints included,
    /// under two minutes on two cores).
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..=crate::limits::MAX_SPP as i64))]
    pub spp: u32,
    /// Sub-pixel sample placement.
    #[arg(long, value_enum, default_value_t = PixelPattern::Stratified)]
    pub sampler: PixelPattern,
    /// Maximum number of bounces on a path (1 = direct lighting).
    #[arg(long, default_value_t = 8)]
    pub max_depth: u32,
    /// Direct lighting only.
    #[arg(long)]
    pub direct_only: bool,
    /// Light sampling only (no MIS with BSDF sampling).
    #[arg(long)]
    pub no_mis: bool,
    /// Radius of the spherical area lights replacing omni lights; 0 makes them true point lights
    /// (found by light sampling only, hard shadows) [default: 1% of the scene's bounding-box
    /// diagonal].
    #[arg(long, value_parser = non_negative)]
    pub light_radius: Option<f32>,
    /// Environment light, replacing the scene's background colour as light from far away:
    /// `R,G,B` (uniform, linear) or an equirectangular image (EXR as linear radiance; PNG/JPEG
    /// decoded from sRGB) with +z up, the top row looking up and u = 0 towards +x, importance
    /// sampled. Given, it also replaces the default light.
    #[arg(long, value_name = "R,G,B|FILE", value_parser = parse_env)]
    pub env: Option<EnvArg>,
    /// What the camera sees where its rays leave the scene (linear `R,G,B`) [default: the
    /// environment; under the default light, the scene's *SCENE_BACKGROUND_STATIC].
    #[arg(long, value_name = "R,G,B", value_parser = parse_rgb)]
    pub background: Option<Vec3>,
    /// Do not light scenes without lights with the default light (a key light from above and
    /// behind the camera and a uniform environment of 0.3; docs/rendering.md).
    #[arg(long)]
    pub no_default_light: bool,
    /// The camera: a name or index (0 = the first) among the scene's cameras (`render info`
    /// lists them), or `auto` for the automatic three-quarter view of the scene's bounds
    /// [default: the first camera; auto when the scene has none].
    #[arg(long, value_name = "NAME|INDEX|auto", value_parser = parse_camera)]
    pub camera: Option<CameraArg>,
    /// Index of refraction of transparent materials (positive).
    #[arg(long, default_value_t = 1.5, value_parser = positive)]
    pub ior: f32,
    /// Clamp each sample's radiance to this maximum channel value (positive; biased; off by
    /// default).
    #[arg(long, value_parser = positive)]
    pub clamp: Option<f32>,
    /// Frame range `A..B` (inclusive) or a single frame `A` [default: the scene's first frame].
    #[arg(long, value_parser = parse_frames)]
    pub frames: Option<(u32, u32)>,
    /// Worker threads (1 to 256, or to the number of cores when more) [default: all cores].
    #[arg(long, value_parser = parse_threads)]
    pub threads: Option<u32>,
    /// Seed of the sample streams (an image is determined by its seed, frame and settings).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Exposure in stops (−64 to 64) applied before the sRGB encoding of PNG and JPEG outputs.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_parser = parse_exposure)]
    pub exposure: f32,
    /// Specular model of microstructure materials (bump maps whose file stem ends in `micro`).
    #[arg(long, value_enum, default_value_t = NdfMethod::Pndf)]
    pub ndf: NdfMethod,
    /// Normal used by the cosine terms of microstructure materials. `geometric` (the macro normal)
    /// is the microfacet model the P-NDF and classic methods share, and the two converge to the
    /// same image; `mixture` (the footprint's mean normal for pndf, the map normal at the hit for
    /// classic) makes them differ at grazing views (docs/glints.md).
    #[arg(long, value_enum, default_value_t = ShadingNormal::Geometric)]
    pub shading_normal: ShadingNormal,
    /// Pixel filter (its spread is also the footprint of microstructure materials). The library
    /// default is `box`; the command line's is the Gaussian the glint measurements use.
    #[arg(long, value_enum, default_value_t = PixelFilter::Gaussian { sigma: GAUSSIAN_FILTER_SIGMA })]
    pub filter: PixelFilter,
    /// Directory for baked mixtures [default: .pnd-cache/ beside the scene].
    #[arg(long)]
    pub pnd_cache: Option<PathBuf>,
    /// Level-0 element step, in texels, of the mixtures the renderer bakes into --pnd-cache
    /// (0.5: four elements per texel, accurate on grooved maps; 1: a quarter of the elements and
    /// bake memory, blurrier grooves; `pnd-build bake` defaults to 1, the paper's choice). A
    /// `<stem>.pnd` beside the texture is used as it was baked.
    #[arg(long, default_value_t = crate::microstructure::DEFAULT_STEP, value_parser = parse_step)]
    pub pnd_step: f32,
    /// Octaves added to the P-NDF level choice (positive = coarser levels: faster, blurrier
    /// glints under large footprints; 0 = pnd-query's rule).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub pndf_level_bias: f32,
    /// The P-NDF level choice reads no level whose measured error (the median relative L1
    /// distance of its 4×4-cell blocks' normal distributions from level 0's, shown by
    /// `pnd-build inspect`) exceeds this; finer levels are baked where needed. `inf` chooses by
    /// footprint size alone.
    #[arg(long, default_value_t = pnd_query::DEFAULT_MAX_ERROR, value_parser = parse_max_error)]
    pub pndf_max_error: f32,
    /// Gather the P-NDF's candidate list at every camera sample instead of once per pixel (the
    /// camera samples of a pixel share the pixel's footprint, so by default they share its list;
    /// this flag is for comparison and costs one BVH traversal per sample).
    #[arg(long)]
    pub no_pndf_pixel_reuse: bool,
    /// Sample small sphere lights at microstructure (pndf) vertices instead of integrating their
    /// specular light in closed form (by default a sphere light seen across less than
    /// asin 0.15 ≈ 8.6° is integrated over its ellipse of half vectors, with one shadow ray;
    /// docs/glints.md). For comparison: the sampled estimate is unbiased but noisy.
    #[arg(long)]
    pub no_pndf_sphere_closed_form: bool,
    /// Bake (or find) the mixtures of the microstructure materials, report them and exit.
    #[arg(long)]
    pub bake_only: bool,
    /// Render only tile I of N (0-based): the rows ⌊I·H/N⌋..⌊(I+1)·H/N⌋, full width, written to
    /// -o as a part (an EXR of exact sample sums, counts and metadata) for `render merge`.
    #[arg(long, value_parser = parse_tile)]
    pub tile: Option<Tile>,
    /// Render samples K..K+spp of each pixel (of --spp-total) as a part, so that passes rendered
    /// apart merge into one image of the total spp (docs/farm.md).
    #[arg(long)]
    pub spp_offset: Option<u32>,
    /// Samples per pixel of the image the parts of a pass merge into [default: --spp-offset +
    /// --spp]. The jittered pattern's strata depend on it: give every pass of an image the same
    /// total. Writes a part, as --tile does.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub spp_total: Option<u32>,
    /// Frame whose camera footprints choose the finest level of the microstructure mixtures
    /// [default: the first rendered frame]. `render farm` gives every task its first frame, so
    /// each renders as one process over the whole range does.
    #[arg(long)]
    pub footprint_frame: Option<u32>,
}

/// The options of [`RenderArgs`] that `render farm` forwards to every task as they were given
/// (those that change the image); the others are set by the farm per task or job, or do not
/// apply ([`NOT_FORWARDED`]). A test checks that every option is in one of the two lists.
pub const FORWARDED: &[&str] = &[
    "width",
    "height",
    "spp",
    "sampler",
    "max_depth",
    "direct_only",
    "no_mis",
    "light_radius",
    "ior",
    "clamp",
    "seed",
    "ndf",
    "shading_normal",
    "filter",
    "pnd_step",
    "pndf_level_bias",
    "pndf_max_error",
    "no_pndf_pixel_reuse",
    "no_pndf_sphere_closed_form",
    "env",
    "background",
    "no_default_light",
    "camera",
];

/// The options of [`RenderArgs`] that `render farm` does not forward as given (see [`FORWARDED`]).
pub const NOT_FORWARDED: &[&str] = &[
    "scene",
    "output",
    "exr",
    "frames",
    "threads",
    "exposure",
    "pnd_cache",
    "bake_only",
    "tile",
    "spp_offset",
    "spp_total",
    "footprint_frame",
];

/// Errors of the command line tool.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    #[error(transparent)]
    Ase(#[from] crate::ase::AseError),
    #[error(transparent)]
    Film(#[from] crate::film::FilmError),
    #[error(transparent)]
    Target(#[from] TargetError),
    #[error("{}: cannot create the output directory: {source}", dir.display())]
    CreateDir { dir: PathBuf, source: std::io::Error },
    #[error("{}: given as both -o and --exr; refusing to write one over the other", path.display())]
    SameOutput { path: PathBuf },
    #[error("{}: -o: cannot tell the image format from the name; use .png, .jpg, .jpeg or .exr", path.display())]
    UnknownFormat { path: PathBuf },
    #[error("{}: --exr writes OpenEXR, but the name does not end in .exr", path.display())]
    ExrName { path: PathBuf },
    #[error(transparent)]
    Limit(#[from] crate::limits::LimitError),
    #[error("cannot start the thread pool: {0}")]
    Threads(#[from] rayon::ThreadPoolBuildError),
    #[error("cannot print JSON: {0}")]
    Json(#[from] serde_json::Error),
    #[error("{0}")]
    Usage(&'static str),
    #[error(transparent)]
    Micro(#[from] MicroError),
    #[error(transparent)]
    Work(#[from] WorkError),
    #[error(transparent)]
    Part(#[from] PartError),
    #[error(transparent)]
    Merge(#[from] MergeError),
    #[error(transparent)]
    Farm(#[from] FarmError),
    #[error("cannot hash the scene: {0}")]
    Hash(std::io::Error),
    #[error(transparent)]
    EnvMap(#[from] EnvMapError),
    #[error("--camera {asked}: the scene's cameras are {known}")]
    NoSuchCamera { asked: String, known: String },
}

pub use crate::film::numbered;

/// The command-line name of a value of a `ValueEnum`.
fn value_name<T: ValueEnum>(v: &T) -> String {
    v.to_possible_value().map(|p| p.get_name().to_string()).unwrap_or_default()
}

impl RenderArgs {
    /// The [`FORWARDED`] options as command-line arguments that parse back to the same settings
    /// (the arguments `render farm` gives every task).
    pub fn image_args(&self) -> Vec<String> {
        let mut a: Vec<String> = Vec::new();
        let mut push = |flag: &str, value: String| a.push(format!("--{flag}={value}"));
        push("width", self.width.to_string());
        push("height", self.height.to_string());
        push("spp", self.spp.to_string());
        push("sampler", value_name(&self.sampler));
        push("max-depth", self.max_depth.to_string());
        if let Some(r) = self.light_radius {
            push("light-radius", r.to_string());
        }
        push("ior", self.ior.to_string());
        if let Some(c) = self.clamp {
            push("clamp", c.to_string());
        }
        push("seed", self.seed.to_string());
        push("ndf", value_name(&self.ndf));
        push("shading-normal", value_name(&self.shading_normal));
        push("filter", value_name(&self.filter));
        push("pnd-step", self.pnd_step.to_string());
        push("pndf-level-bias", self.pndf_level_bias.to_string());
        push("pndf-max-error", self.pndf_max_error.to_string());
        match &self.env {
            Some(EnvArg::Color(c)) => push("env", format!("{},{},{}", c.x, c.y, c.z)),
            // Tasks may run in another directory: the file by its absolute path.
            Some(EnvArg::File(f)) => push("env", std::path::absolute(f).unwrap_or_else(|_| f.clone()).display().to_string()),
            None => {}
        }
        if let Some(c) = self.background {
            push("background", format!("{},{},{}", c.x, c.y, c.z));
        }
        match &self.camera {
            Some(CameraArg::Auto) => push("camera", "auto".into()),
            Some(CameraArg::Index(i)) => push("camera", i.to_string()),
            Some(CameraArg::Name(n)) => push("camera", n.clone()),
            None => {}
        }
        for (set, flag) in [
            (self.direct_only, "--direct-only"),
            (self.no_mis, "--no-mis"),
            (self.no_pndf_pixel_reuse, "--no-pndf-pixel-reuse"),
            (self.no_pndf_sphere_closed_form, "--no-pndf-sphere-closed-form"),
            (self.no_default_light, "--no-default-light"),
        ] {
            if set {
                a.push(flag.to_string());
            }
        }
        a
    }

    /// Whether the output is a part (`--tile`, `--spp-offset` or `--spp-total`).
    pub fn writes_part(&self) -> bool {
        self.tile.is_some() || self.spp_offset.is_some() || self.spp_total.is_some()
    }

    /// The samples each pixel renders: `--spp` of them from `--spp-offset` of `--spp-total`.
    pub fn samples(&self) -> Result<SampleRange, WorkError> {
        SampleRange::new(self.spp_offset.unwrap_or(0), self.spp, self.spp_total)
    }

    /// The settings these arguments ask for `scene`: [`RenderArgs::settings`] with the camera
    /// name or index looked up among the scene's cameras and an environment map loaded.
    pub fn resolve(&self, scene: &Scene) -> Result<RenderSettings, CliError> {
        let mut s = self.settings();
        let known = || {
            if scene.cameras.is_empty() {
                "none (use auto or no --camera)".to_string()
            } else {
                scene.cameras.iter().enumerate().map(|(i, c)| format!("{i}: {}", c.name)).collect::<Vec<_>>().join(", ")
            }
        };
        s.camera = match &self.camera {
            None => CameraChoice::First,
            Some(CameraArg::Auto) => CameraChoice::Auto,
            Some(CameraArg::Index(i)) if *i < scene.cameras.len() => CameraChoice::Index(*i),
            Some(CameraArg::Name(n)) if scene.cameras.iter().any(|c| &c.name == n) => {
                CameraChoice::Index(scene.cameras.iter().position(|c| &c.name == n).unwrap_or(0))
            }
            Some(CameraArg::Index(i)) => return Err(CliError::NoSuchCamera { asked: i.to_string(), known: known() }),
            Some(CameraArg::Name(n)) => return Err(CliError::NoSuchCamera { asked: format!("'{n}'"), known: known() }),
        };
        if let Some(EnvArg::File(path)) = &self.env {
            s.lighting.environment = Some(Environment::Map(Arc::new(EnvMap::load(path)?)));
        }
        Ok(s)
    }

    /// The integrator settings these arguments ask for (every value was validated by its parser),
    /// without what needs the scene or a file: the camera is the first, and `--env FILE` is not
    /// loaded ([`RenderArgs::resolve`] does both).
    pub fn settings(&self) -> RenderSettings {
        RenderSettings {
            width: self.width,
            height: self.height,
            spp: self.spp,
            pattern: self.sampler,
            max_depth: self.max_depth,
            direct_only: self.direct_only,
            strategy: if self.no_mis { Strategy::LightOnly } else { Strategy::Mis },
            light_radius: self.light_radius,
            lighting: Lighting {
                environment: match &self.env {
                    Some(EnvArg::Color(c)) => Some(Environment::Uniform(*c)),
                    _ => None,
                },
                background: self.background,
                default_light: !self.no_default_light,
            },
            camera: match self.camera {
                Some(CameraArg::Auto) => CameraChoice::Auto,
                _ => CameraChoice::First,
            },
            ior: self.ior,
            clamp: self.clamp,
            seed: self.seed,
            tile_size: 16,
            filter: self.filter,
            glints: GlintSettings {
                ndf: self.ndf,
                shading_normal: self.shading_normal,
                level_bias: self.pndf_level_bias,
                max_error: self.pndf_max_error,
                pixel_reuse: !self.no_pndf_pixel_reuse,
                sphere_closed_form: !self.no_pndf_sphere_closed_form,
            },
        }
    }
}

/// Runs the parsed command line.
pub fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Some(Command::Info { scene, json }) => {
            // The summary lists the loader's warnings itself (the JSON in its `warnings` field).
            let s = crate::ase::load(&scene)?;
            let summary = crate::ase::summary(&s);
            if json {
                println!("{}", serde_json::to_string(&summary)?);
            } else {
                println!("{summary}");
            }
            Ok(())
        }
        Some(Command::Merge(args)) => run_merge(&args),
        Some(Command::Farm(args)) => run_farm(&args),
        None => run_render(&cli.render),
    }
}

/// The image files of `frame`: the PNG and the EXR, if asked for.
fn outputs(args: &RenderArgs, output: &Path, frame: u32, numbered_out: bool) -> (PathBuf, Option<PathBuf>) {
    let name = |p: &Path| if numbered_out { numbered(p, frame) } else { p.to_path_buf() };
    (name(output), args.exr.as_deref().map(name))
}

/// Messages printed once per run however many frames repeat them.
#[derive(Default)]
struct Messages {
    seen: HashSet<String>,
}

impl Messages {
    fn warn(&mut self, w: &str) {
        if self.seen.insert(format!("w{w}")) {
            eprintln!("warning: {w}");
        }
    }

    fn note(&mut self, n: &str) {
        if self.seen.insert(format!("n{n}")) {
            eprintln!("{n}");
        }
    }
}

/// Progress of one frame on stderr: a bar with ETA on a terminal, otherwise (batch jobs, logs)
/// a line at every tenth of the pixels and at least every 10 s,
/// `frame 3: 40% of the pixels in 12.0 s (about 18 s left)`.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    label: String,
    total: u64,
    done: AtomicU64,
    start: Instant,
    /// The last tenth reported and when a line was last printed.
    last: Mutex<(u64, Instant)>,
}

impl Progress {
    fn new(label: String, total: u64) -> Progress {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(total);
            if let Ok(style) =
                indicatif::ProgressStyle::with_template("{msg} [{elapsed_precise}] {wide_bar} {percent}% (ETA {eta})")
            {
                b.set_style(style);
            }
            b.set_message(label.clone());
            b
        });
        let now = Instant::now();
        Progress { bar, label, total: total.max(1), done: AtomicU64::new(0), start: now, last: Mutex::new((0, now)) }
    }

    fn inc(&self, n: u64) {
        if let Some(b) = &self.bar {
            b.inc(n);
            return;
        }
        let done = self.done.fetch_add(n, Ordering::Relaxed) + n;
        let tenth = done * 10 / self.total;
        let Ok(mut last) = self.last.lock() else { return };
        if done < self.total && (tenth > last.0 || last.1.elapsed().as_secs_f64() >= 10.0) {
            *last = (tenth.max(last.0), Instant::now());
            let secs = self.start.elapsed().as_secs_f64();
            let eta = secs * (self.total - done) as f64 / done.max(1) as f64;
            eprintln!("{}: {}% of the pixels in {secs:.1} s (about {eta:.0} s left)", self.label, done * 100 / self.total);
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Creates the directory `path` is to be written into when it does not exist yet.
fn create_parent(path: &Path) -> Result<(), CliError> {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() && !dir.exists() => {
            std::fs::create_dir_all(dir).map_err(|source| CliError::CreateDir { dir: dir.to_path_buf(), source })?;
            eprintln!("created directory {}", dir.display());
            Ok(())
        }
        _ => Ok(()),
    }
}

/// The files a render of `scene` reads: the scene, every texture it found and the environment map.
fn scene_inputs<'a>(scene_path: &'a Path, scene: &'a crate::scene::Scene, env: Option<&'a EnvArg>) -> Vec<&'a Path> {
    let maps = scene
        .materials
        .iter()
        .flat_map(|m| [&m.diffuse_map, &m.specular_map, &m.shine_map, &m.opacity_map, &m.bump_map].into_iter().flatten());
    let mut inputs: Vec<&Path> = vec![scene_path];
    inputs.extend(maps.filter_map(|t| t.path.as_deref()));
    if let Some(EnvArg::File(env)) = env {
        inputs.push(env.as_path());
    }
    inputs
}

/// Whether `scene` has materials whose bump map makes them microstructure materials.
fn has_microstructure_maps(scene: &crate::scene::Scene) -> bool {
    scene.materials.iter().any(|m| m.bump_map.as_ref().is_some_and(is_microstructure_map))
}

/// The cache options of `args` for the scene at `scene_path`.
fn cache_options(args: &RenderArgs, scene_path: &Path) -> CacheOptions {
    let mut cache = CacheOptions::for_scene(scene_path);
    if let Some(dir) = &args.pnd_cache {
        cache.dir = dir.clone();
    }
    cache.step = args.pnd_step;
    cache
}

/// A thread pool of `--threads` threads (all cores without it).
fn thread_pool(threads: Option<u32>) -> Result<rayon::ThreadPool, CliError> {
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        pool = pool.num_threads(n as usize);
    }
    Ok(pool.build()?)
}

/// Loads the scene and renders the requested frames (whole images, or parts with `--tile`,
/// `--spp-offset` or `--spp-total`).
pub fn run_render(args: &RenderArgs) -> Result<(), CliError> {
    let mut settings = args.settings();
    let Some(scene_path) = &args.scene else {
        return Err(CliError::Usage("a scene is required"));
    };
    let output = match &args.output {
        Some(o) => o.clone(),
        None if args.bake_only => PathBuf::new(),
        None => return Err(CliError::Usage("-o OUT.png is required")),
    };
    let part = args.writes_part();
    let samples = args.samples()?;
    let tile = match args.tile {
        Some(t) => Tile::new(t.index, t.count, settings.height)?,
        None => Tile::WHOLE,
    };
    if part && args.exr.is_some() {
        return Err(CliError::Usage("--exr does not apply to a part (-o is the part's EXR); render merge writes it"));
    }
    // The pattern is stratified for the image's total.
    settings.spp = samples.total;
    // Refused before the scene is read: an image beyond the limits.
    let format = ImageFile::for_path(&output, args.exposure);
    if !args.bake_only {
        check_image(settings.width, settings.height, args.exr.is_some() || format == Some(ImageFile::Exr))?;
    }
    let scene = crate::ase::load(scene_path)?;
    check_scene(&scene)?;
    let mut messages = Messages::default();
    for w in &scene.warnings {
        messages.warn(w);
    }
    let mut settings = args.resolve(&scene)?;
    settings.spp = samples.total;
    let ((first, last), numbered_out) = match args.frames {
        Some(range) => (range, true),
        None => ((scene.frames.first, scene.frames.first), false),
    };
    let inputs = scene_inputs(scene_path, &scene, args.env.as_ref());
    if !args.bake_only {
        // The outputs' directories are made when missing (`-o out/a.png` on a fresh checkout).
        for path in std::iter::once(&output).chain(args.exr.as_ref()) {
            create_parent(path)?;
        }
        // Refused before any work: an output that is an input, or -o and --exr the same file.
        for frame in first..=last {
            let (png, exr) = outputs(args, &output, frame, numbered_out);
            check_target(&png, &inputs)?;
            if let Some(exr) = exr {
                check_target(&exr, &inputs)?;
                if same_file(&png, &exr) {
                    return Err(CliError::SameOutput { path: exr });
                }
            }
        }
        // And a name that says no format (the extension names it), or an --exr name that says
        // another.
        if format.is_none() {
            return Err(CliError::UnknownFormat { path: output });
        }
        if let Some(exr) = &args.exr
            && ImageFile::for_path(exr, args.exposure) != Some(ImageFile::Exr)
        {
            return Err(CliError::ExrName { path: exr.clone() });
        }
    }
    let pool = thread_pool(args.threads)?;
    let cache = cache_options(args, scene_path);
    let footprint_frame = args.footprint_frame.unwrap_or(first);
    // Materials: textures loaded, microstructure mixtures found or baked for the footprints of
    // the first rendered frame (or --footprint-frame), before any rendering.
    let start = Instant::now();
    let prepared = pool.install(|| PreparedScene::new(&scene, footprint_frame, &settings, &cache))?;
    for w in &prepared.texture_warnings {
        messages.warn(w);
    }
    for n in &prepared.notes {
        eprintln!("{n}");
    }
    if prepared.has_microstructure() {
        eprintln!(
            "(levels: the resolutions of the normal map's mixture in the file, 0 = full; primary footprints σ: the spread \
             of one pixel on the normal map, in texels, as the camera sees it; α: the roughness of the map's normals as a \
             whole)"
        );
        eprintln!("microstructure ready in {:.2} s", start.elapsed().as_secs_f64());
    }
    if args.bake_only {
        return Ok(());
    }
    let scene_hash = if part { crate::part::content_hash(&inputs).map_err(CliError::Hash)? } else { 0 };
    let micro = has_microstructure_maps(&scene).then_some((footprint_frame, args.pnd_step));
    let mixtures: Vec<String> = prepared
        .materials
        .microstructure()
        .map(|m| m.source.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default())
        .collect();
    for frame in first..=last {
        let start = Instant::now();
        let fs = prepared.pose(frame, &settings);
        for n in &fs.notes {
            messages.note(n);
        }
        for w in &fs.warnings {
            messages.warn(w);
        }
        let rows = tile.rows(settings.height);
        let label = if part { format!("frame {frame} tile {tile}") } else { format!("frame {frame}") };
        let progress = Progress::new(label.clone(), settings.width as u64 * rows.len() as u64);
        let (png, exr) = outputs(args, &output, frame, numbered_out);
        let mut written = png.display().to_string();
        let stats = if part {
            let (sums, stats) = pool.install(|| prepared.render_part(&fs, &settings, tile, samples, &|n| progress.inc(n)));
            progress.finish();
            let info = PartInfo::new(scene_path, scene_hash, &settings, micro, mixtures.clone(), frame, tile, samples);
            Part::new(info, &sums)?.write(&png, &inputs)?;
            stats
        } else {
            let (film, stats) = pool.install(|| prepared.render(&fs, &settings, &|n| progress.inc(n)));
            progress.finish();
            film.write(&png, format.unwrap_or(ImageFile::Png { exposure: args.exposure }), &inputs)?;
            if let Some(exr) = &exr {
                film.write(exr, ImageFile::Exr, &inputs)?;
                written = format!("{written} and {}", exr.display());
            }
            stats
        };
        let secs = start.elapsed().as_secs_f64();
        if stats.nonfinite_samples > 0 {
            eprintln!("warning: {} samples had non-finite radiance and were dropped", stats.nonfinite_samples);
        }
        let what = if part {
            format!(" (part: samples {}..{} of {})", samples.first, samples.end(), samples.total)
        } else {
            String::new()
        };
        eprintln!(
            "{label}: wrote {written}{what} in {secs:.2} s ({}×{} pixels, {} samples, {} rays, {:.2} million rays/s)",
            settings.width,
            rows.len(),
            stats.samples,
            stats.rays,
            stats.rays as f64 / secs.max(1e-9) / 1e6
        );
        let m = stats.materials;
        let lookups = m.pndf_camera_gathers + m.pndf_camera_reuses;
        if lookups > 0 {
            eprintln!(
                "frame {frame}: glints: camera samples that hit a microstructure material looked up the facets their pixel \
                 can reflect (the P-NDF candidate list) {} times and reused the pixel's first list {} times ({:.1}%)",
                m.pndf_camera_gathers,
                m.pndf_camera_reuses,
                100.0 * m.pndf_camera_reuses as f64 / lookups as f64
            );
        }
        let indirect = m.pndf_indirect_gathers + m.pndf_indirect_reuses;
        if indirect > 0 {
            eprintln!(
                "frame {frame}: indirect-vertex P-NDF candidate lists: {} gathered, {} reused from earlier vertices of the same snapped footprint ({:.1}%)",
                m.pndf_indirect_gathers,
                m.pndf_indirect_reuses,
                100.0 * m.pndf_indirect_reuses as f64 / indirect as f64
            );
        }
    }
    Ok(())
}

/// Checks the parts, then assembles and writes each frame.
pub fn run_merge(args: &MergeArgs) -> Result<(), CliError> {
    let opts = MergeOptions { frames: args.frames, expect_identity: args.expect_identity.clone() };
    let mut parts = args.parts.clone();
    if let Some(list) = &args.parts_from {
        parts.extend(crate::merge::read_part_list(list)?);
    }
    // The list is an input too: never written over.
    let inputs: Vec<&Path> = parts.iter().map(PathBuf::as_path).chain(args.parts_from.as_deref()).collect();
    let numbered_out = args.frames.is_some();
    let name = |p: &Path, frame: u32| if numbered_out { numbered(p, frame) } else { p.to_path_buf() };
    let start = Instant::now();
    let plan = crate::merge::plan(&parts, &opts)?;
    for frame in plan.frames() {
        let png = name(&args.output, frame);
        check_target(&png, &inputs)?;
        if let Some(exr) = &args.exr {
            let exr = name(exr, frame);
            check_target(&exr, &inputs)?;
            if same_file(&png, &exr) {
                return Err(CliError::SameOutput { path: exr });
            }
        }
    }
    for frame in plan.frames() {
        let film = plan.assemble(frame)?;
        let png = name(&args.output, frame);
        film.write(&png, ImageFile::Png { exposure: args.exposure }, &inputs)?;
        if let Some(exr) = &args.exr {
            film.write(&name(exr, frame), ImageFile::Exr, &inputs)?;
        }
        eprintln!(
            "frame {frame}: {} from {} parts, {} spp ({:.2} s)",
            png.display(),
            plan.parts(frame).count(),
            plan.spp(frame),
            start.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

/// Checks the farm's render options, then hands the image's description to [`crate::farm`].
pub fn run_farm(args: &FarmArgs) -> Result<(), CliError> {
    let r = &args.render;
    let Some(scene_path) = &r.scene else {
        return Err(CliError::Usage("a scene is required"));
    };
    if r.bake_only {
        return Err(CliError::Usage("render farm bakes before it submits; --bake-only does not apply"));
    }
    if r.writes_part() || r.footprint_frame.is_some() {
        return Err(CliError::Usage(
            "render farm chooses --tile and --footprint-frame per task and renders whole sample ranges (no --spp-offset or --spp-total)",
        ));
    }
    let Some(output) = &r.output else { return Err(CliError::Usage("-o OUT.png is required")) };
    Tile::new(0, args.slurm.tiles, r.settings().height)?;
    // Refused before the scene is read and before anything is checked per frame: more tasks
    // than a farm submits, and names that cannot go into the batch scripts.
    crate::farm::check_task_count(r.frames.unwrap_or((0, 0)), args.slurm.tiles)?;
    crate::farm::check_script_path("-o", output)?;
    if let Some(w) = &args.slurm.work_dir {
        crate::farm::check_script_path("--work-dir", w)?;
    }
    let scene = crate::ase::load(scene_path)?;
    check_scene(&scene)?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    let settings = r.resolve(&scene)?;
    let (frames, numbered_out) = match r.frames {
        Some(range) => (range, true),
        None => ((scene.frames.first, scene.frames.first), false),
    };
    let inputs = scene_inputs(scene_path, &scene, r.env.as_ref());
    // A dry run changes nothing; a submission makes the outputs' directories when missing.
    if !args.slurm.dry_run {
        for path in std::iter::once(output).chain(r.exr.as_ref()) {
            create_parent(path)?;
        }
    }
    for frame in frames.0..=frames.1 {
        let (png, exr) = outputs(r, output, frame, numbered_out);
        check_target(&png, &inputs)?;
        if let Some(exr) = exr {
            check_target(&exr, &inputs)?;
            if same_file(&png, &exr) {
                return Err(CliError::SameOutput { path: exr });
            }
        }
    }
    let scene_hash = crate::part::content_hash(&inputs).map_err(CliError::Hash)?;
    let micro = has_microstructure_maps(&scene).then_some((frames.0, r.pnd_step));
    let identity = PartInfo::new(
        scene_path,
        scene_hash,
        &settings,
        micro,
        Vec::new(),
        frames.0,
        Tile::WHOLE,
        SampleRange::all(settings.spp),
    )
    .identity();
    let request = FarmRequest {
        scene_path: scene_path.clone(),
        scene: &scene,
        settings: &settings,
        image_args: r.image_args(),
        frames,
        numbered: numbered_out,
        output: output.clone(),
        exr: r.exr.clone(),
        exposure: r.exposure,
        cache: cache_options(r, scene_path),
        identity,
    };
    let pool = thread_pool(r.threads)?;
    crate::farm::run(&request, &args.slurm, &pool)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_ranges_parse_inclusively_and_reject_reversed_ranges() {
        assert_eq!(parse_frames("3..7"), Ok((3, 7)));
        assert_eq!(parse_frames("5"), Ok((5, 5)));
        assert!(parse_frames("7..3").is_err());
        assert!(parse_frames("a..b").is_err());
        assert_eq!(numbered(Path::new("dir/out.png"), 7), PathBuf::from("dir/out_0007.png"));
    }

    #[test]
    fn command_line_parses_render_and_info_forms() {
        let cli = Cli::try_parse_from(["render", "s.ase", "-o", "o.png", "--spp", "4", "--no-mis", "--frames", "1..2"]).unwrap();
        let s = cli.render.settings();
        assert_eq!((s.spp, s.strategy), (4, Strategy::LightOnly));
        let cli = Cli::try_parse_from(["render", "info", "s.ase", "--json"]).unwrap();
        assert!(matches!(cli.command, Some(Command::Info { json: true, .. })));
        assert!(Cli::try_parse_from(["render", "s.ase"]).is_err(), "-o is required");
    }

    #[test]
    fn farm_forwards_every_image_option_and_the_forwarded_options_parse_back_to_the_same_settings() {
        use clap::CommandFactory;
        let cmd = Cli::command();
        for arg in cmd.get_arguments() {
            let id = arg.get_id().as_str();
            if id == "help" || id == "version" {
                continue;
            }
            assert!(
                FORWARDED.contains(&id) != NOT_FORWARDED.contains(&id),
                "{id}: put the new option in cli::FORWARDED (changes the image) or cli::NOT_FORWARDED"
            );
        }
        let full = [
            "render",
            "s.ase",
            "-o",
            "o.png",
            "--width",
            "33",
            "--height",
            "17",
            "--spp",
            "5",
            "--sampler",
            "uniform",
            "--max-depth",
            "3",
            "--direct-only",
            "--no-mis",
            "--light-radius",
            "0.25",
            "--ior",
            "1.33",
            "--clamp",
            "7.5",
            "--seed",
            "42",
            "--ndf",
            "classic",
            "--shading-normal",
            "mixture",
            "--filter",
            "box",
            "--pnd-step",
            "1",
            "--pndf-level-bias=-0.5",
            "--no-pndf-pixel-reuse",
        ];
        for argv in [&full[..], &full[..4]] {
            let a = Cli::try_parse_from(argv).unwrap().render;
            let mut again: Vec<String> = ["render", "s.ase", "-o", "o.png"].map(String::from).to_vec();
            again.extend(a.image_args());
            let b = Cli::try_parse_from(&again).unwrap().render;
            assert_eq!(a.settings(), b.settings(), "{again:?}");
            assert_eq!(a.pnd_step, b.pnd_step);
        }
    }

    #[test]
    fn tiles_parse_as_index_over_count() {
        assert_eq!(parse_tile("2/4"), Ok(Tile { index: 2, count: 4 }));
        for bad in ["4/4", "1", "a/b", "-1/4", "1/0", ""] {
            assert!(parse_tile(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn pnd_step_defaults_to_half_a_texel_and_rejects_out_of_range_values() {
        let cli = Cli::try_parse_from(["render", "s.ase", "-o", "o.png"]).unwrap();
        assert_eq!(cli.render.pnd_step, crate::microstructure::DEFAULT_STEP);
        assert_eq!(cli.render.settings().glints.shading_normal, ShadingNormal::Geometric);
        let cli = Cli::try_parse_from(["render", "s.ase", "-o", "o.png", "--pnd-step", "1"]).unwrap();
        assert_eq!(cli.render.pnd_step, 1.0);
        for bad in ["0", "-1", "0.1", "9", "nan", "inf", "x"] {
            assert!(Cli::try_parse_from(["render", "s.ase", "-o", "o.png", "--pnd-step", bad]).is_err(), "{bad:?}");
        }
    }
}
