//! The `render` command line: argument structs (clap derive), their resolution into
//! [`RenderSettings`], and the render/info commands.
//!
//! To add a flag: add a field to [`RenderArgs`] and map it in [`RenderArgs::settings`] (or read
//! it in [`run_render`]).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::{Args, Parser, Subcommand, ValueEnum};

use crate::integrator::{FrameScene, Integrator, PixelFilter, RenderSettings, Strategy};
use crate::microstructure::{CacheOptions, MicroError, NdfMethod, ShadingNormal};
use crate::sampler::PixelPattern;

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

/// Specular model of microstructure materials.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum NdfArg {
    /// Footprint P-NDF from the baked mixture (glints).
    Pndf,
    /// The normal-map normal at each hit with a Gaussian lobe of σr.
    Classic,
    /// A plain Beckmann lobe of the map's overall roughness.
    Smooth,
}

/// Normal of the cosine terms of microstructure materials.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ShadingNormalArg {
    Mixture,
    Geometric,
}

/// Pixel reconstruction filter.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum FilterArg {
    /// Gaussian of standard deviation 0.3 pixel.
    Gaussian,
    /// Uniform over the pixel.
    Box,
}

/// Sub-pixel sample placement.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SamplerArg {
    Jitter,
    Uniform,
}

/// Options of the render command.
#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    /// The ASE scene.
    #[arg(required = true)]
    pub scene: Option<PathBuf>,
    /// Output PNG (sRGB, tone-mapped by --exposure). With --frames, frame numbers are inserted
    /// before the extension (`out_0003.png`).
    #[arg(short = 'o', long, required_unless_present = "bake_only")]
    pub output: Option<PathBuf>,
    /// Also write linear float EXR here.
    #[arg(long)]
    pub exr: Option<PathBuf>,
    #[arg(long, default_value_t = 640)]
    pub width: u32,
    #[arg(long, default_value_t = 480)]
    pub height: u32,
    /// Samples per pixel (the default keeps the bundled demo, glints included, under two
    /// minutes on two cores).
    #[arg(long, default_value_t = 8)]
    pub spp: u32,
    #[arg(long, value_enum, default_value_t = SamplerArg::Jitter)]
    pub sampler: SamplerArg,
    /// Maximum number of bounces on a path (1 = direct lighting).
    #[arg(long, default_value_t = 8)]
    pub max_depth: u32,
    /// Direct lighting only.
    #[arg(long)]
    pub direct_only: bool,
    /// Light sampling only (no MIS with BSDF sampling).
    #[arg(long)]
    pub no_mis: bool,
    /// Radius of the spherical area lights replacing omni lights [default: 1% of the scene's
    /// bounding-box diagonal].
    #[arg(long)]
    pub light_radius: Option<f32>,
    /// Index of refraction of transparent materials.
    #[arg(long, default_value_t = 1.5)]
    pub ior: f32,
    /// Clamp each sample's radiance to this maximum channel value (biased; off by default).
    #[arg(long)]
    pub clamp: Option<f32>,
    /// Frame range `A..B` (inclusive) or a single frame `A` [default: the scene's first frame].
    #[arg(long)]
    pub frames: Option<String>,
    /// Worker threads [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Exposure in stops applied before sRGB encoding of the PNG.
    #[arg(long, default_value_t = 0.0)]
    pub exposure: f32,
    /// Specular model of microstructure materials (bump maps whose file stem ends in `micro`).
    #[arg(long, value_enum, default_value_t = NdfArg::Pndf)]
    pub ndf: NdfArg,
    /// Normal used by the cosine terms of microstructure materials. `geometric` (the macro normal)
    /// is the microfacet model the P-NDF and classic methods share, and the two converge to the
    /// same image; `mixture` (the footprint's mean normal for pndf, the map normal at the hit for
    /// classic) makes them differ at grazing views (docs/glints.md).
    #[arg(long, value_enum, default_value_t = ShadingNormalArg::Geometric)]
    pub shading_normal: ShadingNormalArg,
    /// Pixel filter (its spread is also the footprint of microstructure materials).
    #[arg(long, value_enum, default_value_t = FilterArg::Gaussian)]
    pub filter: FilterArg,
    /// Directory for baked mixtures [default: .pnd-cache/ beside the scene].
    #[arg(long)]
    pub pnd_cache: Option<PathBuf>,
    /// Level-0 element step, in texels, of the mixtures the renderer bakes into --pnd-cache
    /// (0.5: four elements per texel, accurate on grooved maps; 1: a quarter of the elements and
    /// bake memory, blurrier grooves). A `<stem>.pnd` beside the texture is used as it was baked.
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
    #[error("invalid --frames {0:?}: expected A..B or A with A <= B")]
    Frames(String),
    #[error("invalid argument: {0}")]
    Invalid(String),
    #[error("cannot start the thread pool: {0}")]
    Threads(String),
    #[error(transparent)]
    Micro(#[from] MicroError),
}

/// Parses `A..B` (inclusive) or `A`.
pub fn parse_frames(s: &str) -> Result<(u32, u32), CliError> {
    let err = || CliError::Frames(s.to_string());
    let (a, b) = match s.split_once("..") {
        Some((a, b)) => (a.trim().parse().map_err(|_| err())?, b.trim().parse().map_err(|_| err())?),
        None => {
            let a = s.trim().parse().map_err(|_| err())?;
            (a, a)
        }
    };
    if a > b { Err(err()) } else { Ok((a, b)) }
}

/// Parses `--pnd-step`: a number of texels in [1/8, 8] (below 1/8 level 0 alone would hold 64
/// elements per texel).
pub fn parse_step(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() && (0.125..=8.0).contains(&v) => Ok(v),
        _ => Err(format!("--pnd-step must be a number of texels between 0.125 and 8, got {s:?}")),
    }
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
    /// The integrator settings these arguments ask for.
    pub fn settings(&self) -> Result<RenderSettings, CliError> {
        if self.width == 0 || self.height == 0 || self.spp == 0 {
            return Err(CliError::Invalid("--width, --height and --spp must be positive".into()));
        }
        if !(self.ior.is_finite() && self.ior > 0.0) {
            return Err(CliError::Invalid("--ior must be a positive number".into()));
        }
        if let Some(r) = self.light_radius
            && !(r.is_finite() && r > 0.0)
        {
            return Err(CliError::Invalid("--light-radius must be a positive number".into()));
        }
        if let Some(c) = self.clamp
            && (c.is_nan() || c <= 0.0)
        {
            return Err(CliError::Invalid("--clamp must be positive".into()));
        }
        Ok(RenderSettings {
            width: self.width,
            height: self.height,
            spp: self.spp,
            pattern: match self.sampler {
                SamplerArg::Jitter => PixelPattern::Jitter,
                SamplerArg::Uniform => PixelPattern::Uniform,
            },
            max_depth: self.max_depth,
            direct_only: self.direct_only,
            strategy: if self.no_mis { Strategy::LightOnly } else { Strategy::Mis },
            light_radius: self.light_radius,
            ior: self.ior,
            clamp: self.clamp,
            seed: self.seed,
            tile_size: 16,
            filter: match self.filter {
                FilterArg::Gaussian => PixelFilter::Gaussian { sigma: 0.3 },
                FilterArg::Box => PixelFilter::Box,
            },
            ndf: match self.ndf {
                NdfArg::Pndf => NdfMethod::Pndf,
                NdfArg::Classic => NdfMethod::Classic,
                NdfArg::Smooth => NdfMethod::Smooth,
            },
            shading_normal: match self.shading_normal {
                ShadingNormalArg::Mixture => ShadingNormal::Mixture,
                ShadingNormalArg::Geometric => ShadingNormal::Geometric,
            },
            pndf_level_bias: self.pndf_level_bias,
            pndf_pixel_reuse: !self.no_pndf_pixel_reuse,
        })
    }
}

/// Runs the parsed command line.
pub fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Some(Command::Info { scene, json }) => {
            let s = crate::ase::load(&scene)?;
            let summary = crate::ase::summary(&s);
            if json {
                println!("{}", serde_json::to_string(&summary).map_err(|e| CliError::Invalid(e.to_string()))?);
            } else {
                println!("{summary}");
            }
            for w in &s.warnings {
                eprintln!("warning: {w}");
            }
            Ok(())
        }
        None => run_render(&cli.render),
    }
}

/// Loads the scene and renders the requested frames.
pub fn run_render(args: &RenderArgs) -> Result<(), CliError> {
    let settings = args.settings()?;
    let Some(scene_path) = &args.scene else {
        return Err(CliError::Invalid("a scene is required".into()));
    };
    let output = match &args.output {
        Some(o) => o.clone(),
        None if args.bake_only => PathBuf::new(),
        None => return Err(CliError::Invalid("-o OUT.png is required".into())),
    };
    let scene = crate::ase::load(scene_path)?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    let (first, last, numbered_out) = match &args.frames {
        Some(f) => {
            let (a, b) = parse_frames(f)?;
            (a, b, true)
        }
        None => (scene.frames.first, scene.frames.first, false),
    };
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = args.threads {
        pool = pool.num_threads(n.max(1));
    }
    let pool = pool.build().map_err(|e| CliError::Threads(e.to_string()))?;
    let (materials, texture_warnings) = FrameScene::load_materials(&scene);
    for w in &texture_warnings {
        eprintln!("warning: {w}");
    }
    // Microstructure materials: footprints estimated at the first rendered frame, mixtures found
    // or baked before any rendering.
    let mut micro = Vec::new();
    if scene.materials.iter().any(|m| m.bump_map.as_ref().is_some_and(crate::microstructure::is_microstructure_map)) {
        let start = Instant::now();
        let fs = FrameScene::with_materials(&scene, first, &settings, materials.clone());
        let mut opts = CacheOptions::for_scene(scene_path);
        if let Some(dir) = &args.pnd_cache {
            opts.dir = dir.clone();
        }
        opts.step = args.pnd_step;
        let (m, notes) = pool.install(|| crate::microstructure::prepare(&scene, &fs, &settings, &opts))?;
        for n in &notes {
            eprintln!("{n}");
        }
        eprintln!("microstructure ready in {:.2} s", start.elapsed().as_secs_f64());
        micro = m;
    }
    if args.bake_only {
        return Ok(());
    }
    for frame in first..=last {
        let start = Instant::now();
        let mut fs = FrameScene::with_materials(&scene, frame, &settings, materials.clone());
        fs.microstructure = micro.clone();
        for w in &fs.warnings {
            eprintln!("warning: {w}");
        }
        let bar = if std::io::stderr().is_terminal() {
            let b = indicatif::ProgressBar::new(settings.width as u64 * settings.height as u64);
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
        let integrator = Integrator::new(&fs, &settings);
        let (film, stats) = pool.install(|| {
            integrator.render(&|n| {
                if let Some(b) = &bar {
                    b.inc(n);
                }
            })
        });
        if let Some(b) = &bar {
            b.finish_and_clear();
        }
        let png = if numbered_out { numbered(&output, frame) } else { output.clone() };
        film.write_png(&png, args.exposure)?;
        if let Some(exr) = &args.exr {
            film.write_exr(&if numbered_out { numbered(exr, frame) } else { exr.clone() })?;
        }
        let secs = start.elapsed().as_secs_f64();
        if stats.nonfinite_samples > 0 {
            eprintln!("warning: {} samples had non-finite radiance and were dropped", stats.nonfinite_samples);
        }
        eprintln!(
            "frame {frame}: {} in {secs:.2} s, {} samples, {} rays, {:.2} Mrays/s",
            png.display(),
            stats.samples,
            stats.rays,
            stats.rays as f64 / secs.max(1e-9) / 1e6
        );
        let lookups = stats.pndf_camera_gathers + stats.pndf_camera_reuses;
        if lookups > 0 {
            eprintln!(
                "frame {frame}: camera-vertex P-NDF candidate lists: {} gathered, {} reused from the pixel's first sample ({:.1}%)",
                stats.pndf_camera_gathers,
                stats.pndf_camera_reuses,
                100.0 * stats.pndf_camera_reuses as f64 / lookups as f64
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
        assert_eq!(parse_frames("3..7").unwrap(), (3, 7));
        assert_eq!(parse_frames("5").unwrap(), (5, 5));
        assert!(parse_frames("7..3").is_err());
        assert!(parse_frames("a..b").is_err());
        assert_eq!(numbered(Path::new("dir/out.png"), 7), PathBuf::from("dir/out_0007.png"));
    }

    #[test]
    fn command_line_parses_render_and_info_forms() {
        let cli = Cli::try_parse_from(["render", "s.ase", "-o", "o.png", "--spp", "4", "--no-mis", "--frames", "1..2"]).unwrap();
        let s = cli.render.settings().unwrap();
        assert_eq!((s.spp, s.strategy), (4, Strategy::LightOnly));
        let cli = Cli::try_parse_from(["render", "info", "s.ase", "--json"]).unwrap();
        assert!(matches!(cli.command, Some(Command::Info { json: true, .. })));
        assert!(Cli::try_parse_from(["render", "s.ase"]).is_err(), "-o is required");
    }

    #[test]
    fn pnd_step_defaults_to_half_a_texel_and_rejects_out_of_range_values() {
        let cli = Cli::try_parse_from(["render", "s.ase", "-o", "o.png"]).unwrap();
        assert_eq!(cli.render.pnd_step, crate::microstructure::DEFAULT_STEP);
        assert_eq!(cli.render.settings().unwrap().shading_normal, ShadingNormal::Geometric);
        let cli = Cli::try_parse_from(["render", "s.ase", "-o", "o.png", "--pnd-step", "1"]).unwrap();
        assert_eq!(cli.render.pnd_step, 1.0);
        for bad in ["0", "-1", "0.1", "9", "nan", "inf", "x"] {
            assert!(Cli::try_parse_from(["render", "s.ase", "-o", "o.png", "--pnd-step", bad]).is_err(), "{bad:?}");
        }
    }
}
