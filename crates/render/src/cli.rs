//! The `render` command line: argument structs (clap derive, with value parsers so that a bad
//! flag exits with status 2 before any work), their resolution into [`RenderSettings`], and the
//! render/info commands, which run frames through [`crate::pipeline`].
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

use crate::film::ImageFile;
use crate::filter::PixelFilter;
use crate::light::{EnvMap, EnvMapError, Environment};
use crate::microstructure::{CacheOptions, MicroError, NdfMethod, ShadingNormal};
use crate::pipeline::PreparedScene;
use crate::sampler::PixelPattern;
use crate::scene::Scene;
use crate::settings::{CameraChoice, GlintSettings, Lighting, RenderSettings, Strategy};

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

/// `A..B` (inclusive, A ≤ B) or `A`.
pub fn parse_frames(s: &str) -> Result<(u32, u32), BadValue> {
    let err = || BadValue { expected: "A..B or A with A <= B", got: s.to_string() };
    let num = |t: &str| t.trim().parse::<u32>().map_err(|_| err());
    let (a, b) = match s.split_once("..") {
        Some((a, b)) => (num(a)?, num(b)?),
        None => (num(s)?, num(s)?),
    };
    if a > b { Err(err()) } else { Ok((a, b)) }
}

/// Parses `--pnd-step`: a number of texels in [1/8, 8] (below 1/8 level 0 alone would hold 64
/// elements per texel).
pub fn parse_step(s: &str) -> Result<f32, BadValue> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() && (0.125..=8.0).contains(&v) => Ok(v),
        _ => Err(BadValue { expected: "a number of texels between 0.125 and 8", got: s.to_string() }),
    }
}

/// Options of the render command.
#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    /// The ASE scene.
    #[arg(required = true)]
    pub scene: Option<PathBuf>,
    /// Output PNG (sRGB, tone-mapped by --exposure). With --frames, frame numbers are inserted
    /// before the extension (`out_0003.png`). Written atomically; never the scene, one of its
    /// textures, the --exr file or an existing non-regular file.
    #[arg(short = 'o', long, required_unless_present = "bake_only")]
    pub output: Option<PathBuf>,
    /// Also write linear float EXR here.
    #[arg(long)]
    pub exr: Option<PathBuf>,
    /// Image width in pixels (at least 1).
    #[arg(long, default_value_t = 640, value_parser = clap::value_parser!(u32).range(1..))]
    pub width: u32,
    /// Image height in pixels (at least 1).
    #[arg(long, default_value_t = 480, value_parser = clap::value_parser!(u32).range(1..))]
    pub height: u32,
    /// Samples per pixel (at least 1; the default keeps the bundled demo, glints included, under
    /// two minutes on two cores).
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..))]
    pub spp: u32,
    /// Sub-pixel sample placement.
    #[arg(long, value_enum, default_value_t = PixelPattern::Jitter)]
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
    /// Worker threads (at least 1) [default: all cores].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub threads: Option<u32>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Exposure in stops applied before sRGB encoding of the PNG.
    #[arg(long, default_value_t = 0.0)]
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
    /// Gather the P-NDF's candidate list at every camera sample instead of once per pixel (the
    /// camera samples of a pixel share the pixel's footprint, so by default they share its list;
    /// this flag is for comparison and costs one BVH traversal per sample).
    #[arg(long)]
    pub no_pndf_pixel_reuse: bool,
    /// Bake (or find) the mixtures of the microstructure materials, report them and exit.
    #[arg(long)]
    pub bake_only: bool,
}

/// Errors of the command line tool.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    #[error(transparent)]
    Ase(#[from] crate::ase::AseError),
    #[error(transparent)]
    Film(#[from] crate::film::FilmError),
    #[error(transparent)]
    Target(#[from] TargetError),
    #[error("{}: given as both -o and --exr; refusing to write one over the other", path.display())]
    SameOutput { path: PathBuf },
    #[error("cannot start the thread pool: {0}")]
    Threads(#[from] rayon::ThreadPoolBuildError),
    #[error("cannot print JSON: {0}")]
    Json(#[from] serde_json::Error),
    #[error("{0}")]
    Usage(&'static str),
    #[error(transparent)]
    Micro(#[from] MicroError),
    #[error(transparent)]
    EnvMap(#[from] EnvMapError),
    #[error("--camera {asked}: the scene's cameras are {known}")]
    NoSuchCamera { asked: String, known: String },
}

/// `out.png` → `out_0007.png`.
pub fn numbered(path: &Path, frame: u32) -> PathBuf {
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let name = match path.extension() {
        Some(e) => format!("{stem}_{frame:04}.{}", e.to_string_lossy()),
        None => format!("{stem}_{frame:04}"),
    };
    path.with_file_name(name)
}

impl RenderArgs {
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
                pixel_reuse: !self.no_pndf_pixel_reuse,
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

/// Progress of one frame without a terminal: a line at every 10% of the pixels and at least
/// every 10 s.
struct ProgressLines {
    frame: u32,
    total: u64,
    done: AtomicU64,
    start: Instant,
    /// The last tenth reported and when a line was last printed.
    last: Mutex<(u64, Instant)>,
}

impl ProgressLines {
    fn new(frame: u32, total: u64) -> Self {
        let now = Instant::now();
        ProgressLines { frame, total: total.max(1), done: AtomicU64::new(0), start: now, last: Mutex::new((0, now)) }
    }

    fn add(&self, pixels: u64) {
        let done = self.done.fetch_add(pixels, Ordering::Relaxed) + pixels;
        let tenth = done * 10 / self.total;
        let Ok(mut last) = self.last.lock() else { return };
        if done < self.total && (tenth > last.0 || last.1.elapsed().as_secs_f64() >= 10.0) {
            *last = (tenth.max(last.0), Instant::now());
            let secs = self.start.elapsed().as_secs_f64();
            let eta = secs * (self.total - done) as f64 / done.max(1) as f64;
            eprintln!("frame {}: {}% of the pixels in {secs:.1} s (about {eta:.0} s left)", self.frame, done * 100 / self.total);
        }
    }
}

/// Loads the scene and renders the requested frames.
pub fn run_render(args: &RenderArgs) -> Result<(), CliError> {
    let Some(scene_path) = &args.scene else {
        return Err(CliError::Usage("a scene is required"));
    };
    let output = match &args.output {
        Some(o) => o.clone(),
        None if args.bake_only => PathBuf::new(),
        None => return Err(CliError::Usage("-o OUT.png is required")),
    };
    let scene = crate::ase::load(scene_path)?;
    let mut messages = Messages::default();
    for w in &scene.warnings {
        messages.warn(w);
    }
    let settings = args.resolve(&scene)?;
    let ((first, last), numbered_out) = match args.frames {
        Some(range) => (range, true),
        None => ((scene.frames.first, scene.frames.first), false),
    };
    // The files the render reads: the scene and every texture it found.
    let maps = scene
        .materials
        .iter()
        .flat_map(|m| [&m.diffuse_map, &m.specular_map, &m.shine_map, &m.opacity_map, &m.bump_map].into_iter().flatten());
    let mut inputs: Vec<&Path> = vec![scene_path.as_path()];
    inputs.extend(maps.filter_map(|t| t.path.as_deref()));
    if let Some(EnvArg::File(env)) = &args.env {
        inputs.push(env.as_path());
    }
    if !args.bake_only {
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
    }
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = args.threads {
        pool = pool.num_threads(n as usize);
    }
    let pool = pool.build()?;
    let mut cache = CacheOptions::for_scene(scene_path);
    if let Some(dir) = &args.pnd_cache {
        cache.dir = dir.clone();
    }
    cache.step = args.pnd_step;
    // Materials: textures loaded, microstructure mixtures found or baked for the footprints of
    // the first rendered frame, before any rendering.
    let start = Instant::now();
    let prepared = pool.install(|| PreparedScene::new(&scene, first, &settings, &cache))?;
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
    let terminal = std::io::stderr().is_terminal();
    for frame in first..=last {
        let start = Instant::now();
        let fs = prepared.pose(frame, &settings);
        for n in &fs.notes {
            messages.note(n);
        }
        for w in &fs.warnings {
            messages.warn(w);
        }
        let pixels = settings.width as u64 * settings.height as u64;
        let bar = if terminal {
            let b = indicatif::ProgressBar::new(pixels);
            if let Ok(style) =
                indicatif::ProgressStyle::with_template("{msg} [{elapsed_precise}] {wide_bar} {percent}% (ETA {eta})")
            {
                b.set_style(style);
            }
            b.set_message(format!("frame {frame}"));
            Some(b)
        } else {
            None
        };
        let lines = ProgressLines::new(frame, pixels);
        let (film, stats) = pool.install(|| {
            prepared.render(&fs, &settings, &|n| match &bar {
                Some(b) => b.inc(n),
                None => lines.add(n),
            })
        });
        if let Some(b) = &bar {
            b.finish_and_clear();
        }
        let (png, exr) = outputs(args, &output, frame, numbered_out);
        film.write(&png, ImageFile::Png { exposure: args.exposure }, &inputs)?;
        let mut written = png.display().to_string();
        if let Some(exr) = &exr {
            film.write(exr, ImageFile::Exr, &inputs)?;
            written = format!("{written} and {}", exr.display());
        }
        let secs = start.elapsed().as_secs_f64();
        if stats.nonfinite_samples > 0 {
            eprintln!("warning: {} samples had non-finite radiance and were dropped", stats.nonfinite_samples);
        }
        eprintln!(
            "frame {frame}: wrote {written} in {secs:.2} s ({}×{} pixels, {} samples, {} rays, {:.2} million rays/s)",
            settings.width,
            settings.height,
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
    }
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
