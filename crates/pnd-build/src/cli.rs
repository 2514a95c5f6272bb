//! The `pnd-build` command line (clap derive): arguments, their validation by value parsers (a
//! bad flag exits with status 2 before any work), and the commands; usage in `docs/pnd-build.md`.

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use clap::{Parser, Subcommand};
use pnd_bake::generate::{Kind, generate, to_rgb16};
use pnd_bake::{BakeError, BakeParams, LevelSelection, bake_file};
use pnd_format::{GreenAxis, Mixture, WrapMode, WriteOptions};

use crate::progress::{Bars, Mode};
use crate::{inspect, query};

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
    Ndf(query::NdfArgs),
    /// Benchmark P-NDF queries.
    Bench(query::BenchArgs),
}

/// Why a command failed: the one line `main` prints after `error: `.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    #[error(transparent)]
    Bake(#[from] BakeError),
    #[error(transparent)]
    Format(#[from] pnd_format::FormatError),
    #[error(transparent)]
    Target(#[from] pnd_format::atomic::TargetError),
    #[error(transparent)]
    WriteImage(#[from] pnd_format::atomic::AtomicError<image::ImageError>),
    #[error(transparent)]
    WriteExr(#[from] pnd_format::atomic::AtomicError<exr::error::Error>),
    #[error("{}: {source}", path.display())]
    Query { path: PathBuf, source: pnd_query::QueryError },
    #[error("{}: has no level {level} (levels: {levels})", path.display())]
    NoLevel { path: PathBuf, level: u32, levels: String },
    #[error("cannot print JSON: {0}")]
    Json(#[from] serde_json::Error),
}

/// The value parser of an enum of a library crate (which has no clap): its names with their help
/// lines, turned into the value by its `FromStr`.
pub fn library_enum<T>(values: impl IntoIterator<Item = (&'static str, &'static str)>) -> impl TypedValueParser<Value = T>
where
    T: std::str::FromStr + Clone + Send + Sync + 'static,
    T::Err: std::error::Error + Send + Sync + 'static,
{
    PossibleValuesParser::new(values.into_iter().map(|(name, help)| PossibleValue::new(name).help(help)))
        .try_map(|s: String| s.parse::<T>())
}

/// A finite number in `lo..=hi` (`lo` excluded when `open`), for value parsers.
pub fn number_in(text: &str, lo: f32, open: bool, hi: f32, what: &str) -> Result<f32, String> {
    match text.trim().parse::<f32>() {
        Ok(v) if v.is_finite() && (v > lo || (!open && v == lo)) && v <= hi => Ok(v),
        _ => Err(format!("expected {what}, got {text:?}")),
    }
}

fn parse_step(text: &str) -> Result<f32, String> {
    number_in(text, 0.0, true, 1024.0, "a number of texels greater than 0 and at most 1024")
}

fn parse_sigma_r(text: &str) -> Result<f32, String> {
    number_in(text, pnd_bake::MIN_SIGMA_R, false, 1.0, "a roughness from 1e-6 to 1")
}

/// A thread count from 1 to [`pnd_bake::thread_limit`].
pub fn parse_threads(text: &str) -> Result<u32, String> {
    let limit = pnd_bake::thread_limit();
    match text.trim().parse::<u64>() {
        Ok(n) if n >= 1 && n <= limit as u64 => Ok(n as u32),
        _ => Err(format!("expected a thread count from 1 to {limit} (more threads than cores only contend), got {text:?}")),
    }
}

/// `auto` or a positive count of levels.
fn parse_levels(text: &str) -> Result<LevelSelection, String> {
    match text.trim() {
        "auto" => Ok(LevelSelection::Auto),
        s => match s.parse::<u32>() {
            Ok(n) if n > 0 => Ok(LevelSelection::Count(n)),
            _ => Err(format!("expected `auto` or a positive count, got {s:?}")),
        },
    }
}

/// Arguments of `pnd-build bake`.
#[derive(Debug, clap::Args)]
pub struct BakeArgs {
    /// Input normal map: PNG (RGB/RGBA, 8 or 16 bit, 1/2/4/8-bit palette) or float32 EXR storing 0.5·(n+1).
    pub input: PathBuf,
    /// Output .pnd file (written atomically; nothing is left behind on error; never the input).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Sampling step h of level 0 in texels (> 0, ≤ 1024; 0.5 places 2×2 elements per texel). The
    /// default 1 is the paper's one element per texel; `render` bakes its cache at 0.5 instead
    /// (`render --pnd-step`), which grooved maps need, for four times the elements.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true, value_parser = parse_step)]
    pub step: f32,
    /// Intrinsic roughness σr in [1e-6, 1]: standard deviation of each element in projected-normal
    /// units (the renderer bakes with the same default).
    #[arg(long, default_value_t = 0.005, allow_negative_numbers = true, value_parser = parse_sigma_r)]
    pub sigma_r: f32,
    /// Levels to build: `auto` (stop before a level with fewer than 64 elements) or a count N (levels 0..N-1).
    #[arg(long, default_value = "auto", value_parser = parse_levels, conflicts_with_all = ["min_level", "max_level"])]
    pub levels: LevelSelection,
    /// Store only levels ≥ K (finer levels are computed but not stored).
    #[arg(long, value_name = "K")]
    pub min_level: Option<u32>,
    /// Store only levels ≤ K (clamped to the coarsest level the map allows).
    #[arg(long, value_name = "K")]
    pub max_level: Option<u32>,
    /// Maximum elements per BVH leaf (1 to 65536).
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub leaf_size: u32,
    /// Most lobes a cell of a coarse level keeps (1 to 64; level k keeps at most 2^k). 1 gives
    /// the single moment-matched Gaussian per cell of format 1, for comparison.
    #[arg(long, default_value_t = pnd_bake::DEFAULT_MAX_LOBES, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub lobes: u32,
    /// L1 error (relative to a cell's weight) the merges of one cell may add to its normal
    /// distribution; smaller keeps more lobes (0 to 2).
    #[arg(long, default_value_t = pnd_bake::DEFAULT_LOBE_TOLERANCE, value_parser = parse_tolerance)]
    pub lobe_tolerance: f32,
    /// Compress the element and node sections with zstd (the file can then not be memory-mapped).
    #[arg(long)]
    pub compress: bool,
    /// zstd level used with --compress (1 to 19; zstd's levels 20 to 22 need up to 1 GB of
    /// compression memory).
    #[arg(long, default_value_t = 3, requires = "compress", value_parser = clap::value_parser!(i32).range(1..=19))]
    pub zstd_level: i32,
    /// Worker threads (1 to 256, or to the number of cores when there are more; default: all
    /// cores). The output is identical for any count.
    #[arg(long, value_parser = parse_threads)]
    pub threads: Option<u32>,
    /// The map is DirectX-style (green = −y): flip green on load.
    #[arg(long)]
    pub green_down: bool,
    /// How the normal field continues past the texture edges.
    #[arg(long, default_value = "repeat", value_parser = library_enum::<WrapMode>(WrapMode::ALL.map(|m| (m.name(), m.about()))))]
    pub wrap: WrapMode,
    /// Refuse maps with NaN, zero-length or inward (z < 0) normals instead of repairing them
    /// (+z for the first two, mirrored to z > 0 for the last).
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
    #[arg(value_parser = library_enum::<Kind>(Kind::ALL.map(|k| (k.name(), k.about()))))]
    pub kind: Kind,
    /// Output 16-bit RGB PNG (written atomically).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Side length in texels (8 to 16384); the map is square and tiles.
    #[arg(long, default_value_t = 512, value_parser = clap::value_parser!(u32).range(8..=16384))]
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
    /// Output PNG for --dump-level (never the .pnd file itself).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

/// A relative L1 tolerance in [0, 2].
fn parse_tolerance(text: &str) -> Result<f32, String> {
    match text.trim().parse::<f32>() {
        Ok(v) if (0.0..=2.0).contains(&v) => Ok(v),
        _ => Err(format!("expected a relative L1 error in [0, 2], got {text:?}")),
    }
}

impl BakeArgs {
    /// The bake parameters these arguments ask for.
    fn params(&self) -> BakeParams {
        let levels = if self.min_level.is_some() || self.max_level.is_some() {
            LevelSelection::Range { min: self.min_level.unwrap_or(0), max: self.max_level.unwrap_or(u32::MAX) }
        } else {
            self.levels
        };
        BakeParams {
            step: self.step,
            sigma_r: self.sigma_r,
            levels,
            leaf_size: self.leaf_size as usize,
            wrap: self.wrap,
            green: if self.green_down { GreenAxis::Down } else { GreenAxis::Up },
            threads: self.threads.map(|t| t as usize),
            repair: !self.no_repair,
            max_lobes: self.lobes,
            lobe_tolerance: self.lobe_tolerance,
        }
    }
}

fn run_bake(a: &BakeArgs) -> Result<(), CliError> {
    let write = WriteOptions { zstd_level: a.compress.then_some(a.zstd_level) };
    let mode = match (a.quiet, std::io::stderr().is_terminal()) {
        (true, _) => Mode::Off,
        (false, true) => Mode::Bars,
        (false, false) => Mode::Lines,
    };
    let bars = Bars::new(mode);
    let summary = bake_file(&a.input, &a.output, &a.params(), &write, &bars).map_err(|e| match e {
        // A parameter the command line let through but the map does not allow: name the map.
        BakeError::Param { name, reason } => BakeError::ParamFor { path: a.input.clone(), name, reason },
        other => other,
    })?;
    for w in summary.load.warnings(&a.input) {
        eprintln!("warning: {w}");
    }
    if !a.quiet {
        println!("{}", summary.paragraph(&a.input, &a.output));
    }
    Ok(())
}

fn run_gen(a: &GenArgs) -> Result<(), CliError> {
    pnd_format::atomic::check_target(&a.output, &[])?;
    let g = generate(a.kind, a.size, a.seed);
    pnd_bake::png::write_png(&a.output, &[], &to_rgb16(&g))?;
    if !a.quiet {
        println!("Wrote {} ({:?}, {}x{}, seed {}, 16-bit RGB PNG).", a.output.display(), a.kind, a.size, a.size, a.seed);
    }
    Ok(())
}

fn run_inspect(a: &InspectArgs) -> Result<(), CliError> {
    let m = Mixture::open(&a.file)?;
    if let (Some(k), Some(out)) = (a.dump_level, a.output.as_deref()) {
        return inspect::dump_level(&m, k, out);
    }
    let v = inspect::report(&m);
    if a.json {
        println!("{v}");
    } else {
        print!("{}", inspect::text(&v));
    }
    Ok(())
}

/// Runs a parsed command line.
pub fn run(cli: &Cli) -> Result<(), CliError> {
    match &cli.command {
        Command::Bake(a) => run_bake(a),
        Command::Gen(a) => run_gen(a),
        Command::Inspect(a) => run_inspect(a),
        Command::Ndf(a) => query::run_ndf(a),
        Command::Bench(a) => query::run_bench(a),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_flag_values_are_refused_by_the_parser() {
        let parse = |args: &[&str]| Cli::try_parse_from([&["pnd-build"], args].concat());
        assert!(parse(&["bake", "a.png", "-o", "a.pnd"]).is_ok());
        for bad in [
            &["bake", "a.png", "-o", "a.pnd", "--step", "0"][..],
            &["bake", "a.png", "-o", "a.pnd", "--step", "nan"],
            &["bake", "a.png", "-o", "a.pnd", "--sigma-r", "2"],
            &["bake", "a.png", "-o", "a.pnd", "--levels", "0"],
            &["bake", "a.png", "-o", "a.pnd", "--leaf-size", "0"],
            &["bake", "a.png", "-o", "a.pnd", "--threads", "0"],
            &["bake", "a.png", "-o", "a.pnd", "--threads", "100000"],
            &["bake", "a.png", "-o", "a.pnd", "--sigma-r", "1e-30"],
            &["bake", "a.png", "-o", "a.pnd", "--compress", "--zstd-level", "22"],
            &["bake", "a.png", "-o", "a.pnd", "--wrap", "mirror"],
            &["gen", "waves", "-o", "a.png"],
            &["gen", "bumps", "-o", "a.png", "--size", "4"],
        ] {
            let e = parse(bad).expect_err("refused");
            assert_eq!(e.exit_code(), 2, "{bad:?}");
        }
        let Command::Bake(b) = parse(&["bake", "a.png", "-o", "a.pnd", "--wrap", "clamp", "--levels", "3"]).unwrap().command
        else {
            panic!("bake")
        };
        assert_eq!((b.wrap, b.params().levels), (WrapMode::Clamp, LevelSelection::Count(3)));
    }
}
