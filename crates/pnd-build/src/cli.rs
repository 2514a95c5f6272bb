//! The `pnd-build` command line (clap derive); usage in `docs/pnd-build.md`.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use pnd_format::{GreenAxis, Mixture, WrapMode, WriteOptions};

use crate::bake::{BakeParams, LevelSelection, Progress, bake_file};
use crate::error::BakeError;
use crate::generate::{GEN_SIDES, Kind, generate, to_rgb16};
use crate::{cli_query, inspect};

/// Bake normal maps into multi-resolution position-normal mixtures (.pnd), generate test maps,
/// inspect and query .pnd files.
#[derive(Debug, Parser)]
#[command(name = "pnd-build", version)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Bake a normal map (PNG 8/16-bit or palette, float32 EXR) into a .pnd mixture.
    Bake(BakeArgs),
    /// Generate a deterministic, tileable 16-bit normal map.
    Gen(GenArgs),
    /// Describe a .pnd file (text or --json), or picture one level with --dump-level.
    Inspect(InspectArgs),
    /// Evaluate the P-NDF of a footprint.
    Ndf(cli_query::NdfArgs),
    /// Benchmark P-NDF queries.
    Bench(cli_query::BenchArgs),
}

/// Edge behaviour of the normal field.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum WrapArg {
    /// The texture tiles: the field continues from the opposite edge.
    Repeat,
    /// The edge texels extend outwards.
    Clamp,
}

/// Arguments of `pnd-build bake`.
#[derive(Debug, clap::Args)]
pub struct BakeArgs {
    /// Input normal map: PNG (RGB/RGBA, 8 or 16 bit, 1/2/4/8-bit palette) or float32 EXR storing 0.5·(n+1).
    pub input: PathBuf,
    /// Output .pnd file (written atomically; nothing is left behind on error).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Sampling step h of level 0 in texels (> 0; 0.5 places 2×2 elements per texel).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub step: f32,
    /// Intrinsic roughness σr: standard deviation of each element in projected-normal units.
    #[arg(long, default_value_t = 0.005, allow_negative_numbers = true)]
    pub sigma_r: f32,
    /// Levels to build: `auto` (stop before a level with fewer than 64 elements) or a count N (levels 0..N-1).
    #[arg(long, default_value = "auto", conflicts_with_all = ["min_level", "max_level"])]
    pub levels: String,
    /// Store only levels ≥ K (finer levels are computed but not stored).
    #[arg(long, value_name = "K")]
    pub min_level: Option<u32>,
    /// Store only levels ≤ K (clamped to the coarsest level the map allows).
    #[arg(long, value_name = "K")]
    pub max_level: Option<u32>,
    /// Maximum elements per BVH leaf.
    #[arg(long, default_value_t = 8)]
    pub leaf_size: usize,
    /// Compress the element and node sections with zstd (the file can then not be memory-mapped).
    #[arg(long)]
    pub compress: bool,
    /// zstd level used with --compress.
    #[arg(long, default_value_t = 3, requires = "compress")]
    pub zstd_level: i32,
    /// Worker threads (default: all cores). The output is identical for any count.
    #[arg(long)]
    pub threads: Option<usize>,
    /// The map is DirectX-style (green = −y): flip green on load.
    #[arg(long)]
    pub green_down: bool,
    /// How the normal field continues past the texture edges.
    #[arg(long, value_enum, default_value_t = WrapArg::Repeat)]
    pub wrap: WrapArg,
    /// Refuse maps with NaN or zero-length normals instead of replacing them by +z.
    #[arg(long)]
    pub no_repair: bool,
    /// No progress bars and no summary.
    #[arg(short, long)]
    pub quiet: bool,
}

/// Arguments of `pnd-build gen`.
#[derive(Debug, clap::Args)]
pub struct GenArgs {
    /// Kind of surface (parameters in docs/generators.md).
    #[arg(value_enum)]
    pub kind: Kind,
    /// Output 16-bit RGB PNG (written atomically).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Side length in texels (8 to 16384); the map is square and tiles.
    #[arg(long, default_value_t = 512)]
    pub size: u32,
    /// Random seed: the same kind, size and seed give the same file.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print nothing on success.
    #[arg(short, long)]
    pub quiet: bool,
}

/// Arguments of `pnd-build inspect`.
#[derive(Debug, clap::Args)]
pub struct InspectArgs {
    /// The .pnd file.
    pub file: PathBuf,
    /// Print one JSON object (fields documented in docs/pnd-build.md) instead of text.
    #[arg(long)]
    pub json: bool,
    /// Write a picture of level K (element normals as colours) to the -o file instead.
    #[arg(long, value_name = "K", requires = "output")]
    pub dump_level: Option<u32>,
    /// Output PNG for --dump-level.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

/// Progress bars on stderr, one per stage, drawn only when enabled.
#[derive(Debug)]
struct Bars {
    enabled: bool,
    bar: Mutex<Option<ProgressBar>>,
}

impl Progress for Bars {
    fn start(&self, name: &str, total: u64) {
        if !self.enabled {
            return;
        }
        let style = ProgressStyle::with_template("{msg:>18} [{bar:40}] {pos}/{len} {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
        let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr())
            .with_style(style)
            .with_message(name.to_string());
        if let Ok(mut b) = self.bar.lock() {
            *b = Some(bar);
        }
    }
    fn advance(&self, n: u64) {
        if let Ok(b) = self.bar.lock()
            && let Some(b) = b.as_ref()
        {
            b.inc(n);
        }
    }
    fn finish(&self) {
        if let Ok(mut b) = self.bar.lock()
            && let Some(b) = b.take()
        {
            b.finish();
        }
    }
}

fn parse_levels(a: &BakeArgs) -> Result<LevelSelection, String> {
    if a.min_level.is_some() || a.max_level.is_some() {
        return Ok(LevelSelection::Range { min: a.min_level.unwrap_or(0), max: a.max_level.unwrap_or(u32::MAX) });
    }
    match a.levels.as_str() {
        "auto" => Ok(LevelSelection::Auto),
        s => {
            s.parse::<u32>().map(LevelSelection::Count).map_err(|_| format!("--levels {s}: expected `auto` or a positive count"))
        }
    }
}

fn run_bake(a: &BakeArgs) -> Result<(), String> {
    let params = BakeParams {
        step: a.step,
        sigma_r: a.sigma_r,
        levels: parse_levels(a)?,
        leaf_size: a.leaf_size,
        wrap: match a.wrap {
            WrapArg::Repeat => WrapMode::Repeat,
            WrapArg::Clamp => WrapMode::Clamp,
        },
        green: if a.green_down { GreenAxis::Down } else { GreenAxis::Up },
        threads: a.threads,
        repair: !a.no_repair,
    };
    let write = WriteOptions { zstd_level: a.compress.then_some(a.zstd_level) };
    let bars = Bars { enabled: !a.quiet && std::io::stderr().is_terminal(), bar: Mutex::new(None) };
    let summary = bake_file(&a.input, &a.output, &params, &write, &bars).map_err(|e| match e {
        BakeError::Param { .. } => format!("{}: {e}", a.input.display()),
        other => other.to_string(),
    })?;
    if !a.quiet {
        println!("{}", summary.paragraph(&a.input, &a.output));
    }
    Ok(())
}

fn run_gen(a: &GenArgs) -> Result<(), String> {
    if !GEN_SIDES.contains(&a.size) {
        return Err(format!("{}: --size {} is outside {}..={}", a.output.display(), a.size, GEN_SIDES.start(), GEN_SIDES.end()));
    }
    crate::bake::check_output_dir(&a.output).map_err(|e| e.to_string())?;
    let g = generate(a.kind, a.size, a.seed);
    crate::atomic::write_png(&a.output, &to_rgb16(&g)).map_err(|e| e.to_string())?;
    if !a.quiet {
        println!("Wrote {} ({:?}, {}x{}, seed {}, 16-bit RGB PNG).", a.output.display(), a.kind, a.size, a.size, a.seed);
    }
    Ok(())
}

fn run_inspect(a: &InspectArgs) -> Result<(), String> {
    let m = Mixture::open(&a.file).map_err(|e| e.to_string())?;
    if let Some(k) = a.dump_level {
        let out: &Path = a.output.as_deref().ok_or("--dump-level needs -o IMG.png")?;
        inspect::dump_level(&m, k, out).map_err(|e| e.to_string())?;
        return Ok(());
    }
    let v = inspect::report(&m);
    if a.json {
        println!("{v}");
    } else {
        print!("{}", inspect::text(&v));
    }
    Ok(())
}

/// Runs a parsed command line; the error is the one-line message to print.
pub fn run(cli: &Cli) -> Result<(), String> {
    match &cli.command {
        Command::Bake(a) => run_bake(a),
        Command::Gen(a) => run_gen(a),
        Command::Inspect(a) => run_inspect(a),
        Command::Ndf(a) => cli_query::run_ndf(a),
        Command::Bench(a) => cli_query::run_bench(a),
    }
}
