//! `pnd-build ndf` and `pnd-build bench`: P-NDF queries from the command line.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::Vec2;
use pnd_format::Mixture;
use pnd_query::{Footprint, LevelChoice, MixtureView, QueryOptions, QueryStats};
use rand_core::{RngCore, SeedableRng};

use crate::cli::{CliError, number_in};

fn parse_sigma(text: &str) -> Result<f32, String> {
    number_in(text, 0.0, false, 1e6, "a standard deviation in texels from 0 to 1e6")
}

fn parse_range(text: &str) -> Result<f32, String> {
    number_in(text, 0.0, true, 1e3, "a half-width greater than 0 (and at most 1000)")
}

/// Arguments of `pnd-build ndf`.
#[derive(Debug, clap::Args)]
pub struct NdfArgs {
    /// The .pnd file to query.
    pub file: PathBuf,
    /// Footprint centre in UV, as `U,V`.
    #[arg(long, value_parser = parse_pair, allow_hyphen_values = true)]
    pub at: (f32, f32),
    /// Isotropic footprint standard deviation in level-0 texels (σ_u = S/width, σ_v = S/height).
    #[arg(long, default_value_t = 1.0, value_parser = parse_sigma)]
    pub sigma: f32,
    /// Anisotropic footprint `SX,SY,ANGLE`: standard deviations in texels along axes rotated by
    /// ANGLE degrees from the texture's x axis (overrides --sigma).
    #[arg(long, value_parser = parse_aniso, allow_hyphen_values = true)]
    pub aniso: Option<(f32, f32, f32)>,
    /// Which level the query reads: `auto` (the coarsest level whose spacing is at most the
    /// footprint's σ_min/2 and whose measured error is at most --max-error) or an absolute level
    /// index.
    #[arg(long, default_value = "auto", value_parser = parse_level)]
    pub level: LevelChoice,
    /// With `--level auto`: read no level whose measured error (median over blocks of 4×4 cells,
    /// `inspect` shows it) exceeds this relative L1 distance; `inf` chooses by spacing alone.
    #[arg(long, default_value_t = pnd_query::DEFAULT_MAX_ERROR, value_parser = parse_max_error)]
    pub max_error: f32,
    /// Output image size N (N×N pixels, 1 to 8192).
    #[arg(long, default_value_t = 128, value_parser = clap::value_parser!(u32).range(1..=8192))]
    pub size: u32,
    /// Half-width R of the s-plane square [−R, R]² shown.
    #[arg(long, default_value_t = 1.0, value_parser = parse_range)]
    pub range: f32,
    /// Print the query statistics.
    #[arg(long)]
    pub stats: bool,
    /// Output single-channel 32-bit float EXR.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
}

/// Where `bench` draws its query normals from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum QueryNormals {
    /// Drawn by `sample` at the query's footprint.
    Sampled,
    /// Uniform in the unit disk.
    Uniform,
}

/// Arguments of `pnd-build bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// The .pnd file to query.
    pub file: PathBuf,
    /// Isotropic footprint standard deviation in level-0 texels.
    #[arg(long, value_parser = parse_sigma)]
    pub sigma: f32,
    /// Number of queries (at least 1).
    #[arg(long, default_value_t = 100_000, value_parser = clap::value_parser!(u32).range(1..))]
    pub queries: u32,
    /// Which level the query reads: `auto` (the coarsest level whose spacing is at most the
    /// footprint's σ_min/2 and whose measured error is at most --max-error) or an absolute level
    /// index.
    #[arg(long, default_value = "auto", value_parser = parse_level)]
    pub level: LevelChoice,
    /// With `--level auto`: read no level whose measured error (median over blocks of 4×4 cells,
    /// `inspect` shows it) exceeds this relative L1 distance; `inf` chooses by spacing alone.
    #[arg(long, default_value_t = pnd_query::DEFAULT_MAX_ERROR, value_parser = parse_max_error)]
    pub max_error: f32,
    /// How the normal s at which each query is evaluated is drawn.
    #[arg(long, value_enum, default_value_t = QueryNormals::Sampled)]
    pub query_normals: QueryNormals,
    /// Seed of the query generator.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print one JSON object (the only output format).
    #[arg(long)]
    pub json: bool,
}

fn parse_floats<const N: usize>(text: &str) -> Result<[f32; N], String> {
    let parts: Vec<&str> = text.split(',').collect();
    if parts.len() != N {
        return Err(format!("expected {N} comma-separated numbers, got {text:?}"));
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(parts) {
        *o = p.trim().parse::<f32>().map_err(|e| format!("{p:?}: {e}"))?;
        if !o.is_finite() {
            return Err(format!("{p:?} is not finite"));
        }
    }
    Ok(out)
}

fn parse_pair(text: &str) -> Result<(f32, f32), String> {
    parse_floats::<2>(text).map(|[a, b]| (a, b))
}

/// `SX,SY,ANGLE` with standard deviations from 0 to 1e6 texels (as `--sigma`).
fn parse_aniso(text: &str) -> Result<(f32, f32, f32), String> {
    match parse_floats::<3>(text)? {
        [a, b, c] if (0.0..=1e6).contains(&a) && (0.0..=1e6).contains(&b) => Ok((a, b, c)),
        _ => Err(format!("standard deviations must be from 0 to 1e6 texels, got {text:?}")),
    }
}

/// Parses `auto` or a level index.
pub fn parse_level(text: &str) -> Result<LevelChoice, String> {
    let text = text.trim();
    if text.eq_ignore_ascii_case("auto") {
        return Ok(LevelChoice::Auto);
    }
    text.parse::<u32>().map(LevelChoice::Forced).map_err(|_| format!("level must be `auto` or a level index, got {text:?}"))
}

/// A relative L1 distance ≥ 0, or `inf`.
fn parse_max_error(text: &str) -> Result<f32, String> {
    match text.trim().parse::<f32>() {
        Ok(v) if v >= 0.0 && !v.is_nan() => Ok(v),
        _ => Err(format!("expected a relative L1 error ≥ 0 (or inf), got {text:?}")),
    }
}

/// The query error of the file at `path`.
fn query_err(path: &Path) -> impl Fn(pnd_query::QueryError) -> CliError + '_ {
    move |source| CliError::Query { path: path.to_path_buf(), source }
}

/// The s-plane point at pixel `(col, row)` of an N×N image of [−R, R]²: s.x grows to the right,
/// s.y upwards.
pub fn pixel_to_s(col: u32, row: u32, n: u32, r: f32) -> Vec2 {
    let n = n as f32;
    Vec2::new(-r + 2.0 * r * (col as f32 + 0.5) / n, r - 2.0 * r * (row as f32 + 0.5) / n)
}

/// Runs `pnd-build ndf`.
pub fn run_ndf(args: &NdfArgs) -> Result<(), CliError> {
    pnd_format::atomic::check_target(&args.output, &[&args.file])?;
    let m = Mixture::open(&args.file)?;
    let (w, h) = (m.metadata().source.width, m.metadata().source.height);
    let view = MixtureView::from_mixture(&m).map_err(query_err(&args.file))?;
    let center = Vec2::new(args.at.0, args.at.1);
    let fp = match args.aniso {
        Some((sx, sy, deg)) => Footprint::anisotropic_texels(center, sx, sy, deg.to_radians(), w, h),
        None => Footprint::isotropic_texels(center, args.sigma, w, h),
    };
    let q = view
        .query(&fp, &QueryOptions { level: args.level, max_error: args.max_error, ..Default::default() })
        .map_err(query_err(&args.file))?;
    let n = args.size;
    let mut stats = QueryStats::default();
    let mut data = vec![0.0f32; (n * n) as usize];
    for row in 0..n {
        for col in 0..n {
            data[(row * n + col) as usize] = q.eval_with_stats(pixel_to_s(col, row, n, args.range), &mut stats);
        }
    }
    write_exr(&args.output, &[&args.file], n, &data)?;
    println!(
        "Wrote {} ({n}x{n} single-channel EXR of the P-NDF D_P over s in [-{r}, {r}]^2 at level {}).",
        args.output.display(),
        q.level(),
        r = args.range
    );
    if args.stats {
        let px = (n * n) as f64;
        println!(
            "level {}  total weight {:.6}  elements/query {:.2}  nodes/query {:.2}",
            q.level(),
            q.total_weight(),
            stats.elements_evaluated as f64 / px,
            stats.nodes_visited as f64 / px
        );
    }
    Ok(())
}

/// Writes an N×N single-channel ("Y") f32 EXR atomically; `inputs` are refused as the target.
pub fn write_exr(
    path: &Path,
    inputs: &[&Path],
    n: u32,
    data: &[f32],
) -> Result<(), pnd_format::atomic::AtomicError<exr::error::Error>> {
    use exr::prelude::{Image, SpecificChannels, WritableImage};
    let nn = n as usize;
    pnd_format::atomic::write_atomic(path, inputs, |file| {
        let channels =
            SpecificChannels::build().with_channel("Y").with_pixel_fn(|p: exr::math::Vec2<usize>| (data[p.1 * nn + p.0],));
        let mut w = BufWriter::new(file);
        Image::from_channels((nn, nn), channels).write().to_buffered(&mut w)?;
        w.flush().map_err(exr::error::Error::from)
    })
}

/// Queries `bench` holds at once (28 bytes each); more are drawn and timed batch by batch.
pub const BENCH_BATCH: usize = 1 << 16;

/// The measured figures of one `bench` run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BenchReport {
    pub level: u32,
    pub queries: u32,
    pub ns_per_query: f64,
    pub elements_per_query: f64,
    pub nodes_per_query: f64,
}

/// Runs `bench` on a view: `queries` footprints centred uniformly over `[0, 1]²`, each evaluated at
/// one s (drawn as `s_mode` says; the draws are not timed). Timing covers `query` + `eval`.
pub fn bench_view(
    view: &MixtureView<'_>,
    sigma: f32,
    queries: u32,
    level: LevelChoice,
    max_error: f32,
    normals: QueryNormals,
    seed: u64,
) -> Result<BenchReport, pnd_query::QueryError> {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let mut uni = || (rng.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0);
    let opts = QueryOptions { level, max_error, ..Default::default() };
    // Queries are drawn (untimed) and timed in batches, so memory stays bounded whatever the count.
    let mut work = Vec::with_capacity((queries as usize).min(BENCH_BATCH));
    let mut used_level = 0;
    let mut stats = QueryStats::default();
    let mut sink = 0.0f32;
    let mut elapsed = std::time::Duration::ZERO;
    let mut done = 0u64;
    while done < queries as u64 {
        let batch = (queries as u64 - done).min(BENCH_BATCH as u64) as usize;
        work.clear();
        while work.len() < batch {
            let fp = Footprint::isotropic_texels(Vec2::new(uni(), uni()), sigma, view.width, view.height);
            let q = view.query(&fp, &opts)?;
            used_level = q.level();
            let s = match normals {
                QueryNormals::Uniform => {
                    let (r, phi) = (uni().sqrt(), std::f32::consts::TAU * uni());
                    Some(Vec2::new(r * phi.cos(), r * phi.sin()))
                }
                QueryNormals::Sampled => q.sample(uni(), uni(), uni()).map(|(s, _)| s),
            };
            if let Some(s) = s {
                work.push((fp, s));
            }
        }
        let start = Instant::now();
        for (fp, s) in &work {
            let q = view.query(fp, &opts)?;
            sink += q.eval_with_stats(*s, &mut stats);
        }
        elapsed += start.elapsed();
        done += batch as u64;
    }
    let ns = elapsed.as_nanos() as f64;
    std::hint::black_box(sink);
    let nq = queries as f64;
    Ok(BenchReport {
        level: used_level,
        queries,
        ns_per_query: ns / nq,
        elements_per_query: stats.elements_evaluated as f64 / nq,
        nodes_per_query: stats.nodes_visited as f64 / nq,
    })
}

/// Runs `pnd-build bench`.
pub fn run_bench(args: &BenchArgs) -> Result<(), CliError> {
    let m = Mixture::open(&args.file)?;
    let view = MixtureView::from_mixture(&m).map_err(query_err(&args.file))?;
    let report = bench_view(&view, args.sigma, args.queries, args.level, args.max_error, args.query_normals, args.seed)
        .map_err(query_err(&args.file))?;
    println!("{}", serde_json::to_string(&report)?);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn level_argument_accepts_auto_and_indices_and_rejects_the_rest() {
        assert_eq!(parse_level("auto"), Ok(LevelChoice::Auto));
        assert_eq!(parse_level("AUTO"), Ok(LevelChoice::Auto));
        assert_eq!(parse_level("3"), Ok(LevelChoice::Forced(3)));
        for bad in ["", "-1", "max-blur:2", "blur:2", "1.5"] {
            assert!(parse_level(bad).is_err(), "{bad:?} was accepted");
        }
        assert_eq!(parse_max_error("0.05"), Ok(0.05));
        assert_eq!(parse_max_error("inf"), Ok(f32::INFINITY));
        for bad in ["-1", "nan", "x"] {
            assert!(parse_max_error(bad).is_err(), "{bad:?} was accepted");
        }
    }
}
