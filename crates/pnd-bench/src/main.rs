//! `pnd-bench`: the speed-against-accuracy suite (see docs/results.md).

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use pnd_bench::{BenchError, Config, Group, run_group};

/// Speed-against-accuracy benchmarks: CSV files and SVG charts for docs/results.md.
#[derive(Debug, Parser)]
#[command(name = "pnd-bench")]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
    /// Smaller inputs and budgets (under 5 minutes on 2 cores).
    #[arg(long, global = true)]
    quick: bool,
    /// The tiny inputs of the CI test (seconds).
    #[arg(long, global = true, conflicts_with = "quick")]
    tiny: bool,
    /// Output directory for CSV and SVG files (and machine.txt, appended to). The committed
    /// figures of docs/results.md are in docs/results/: pass `--out docs/results` to replace them.
    #[arg(long, global = true, default_value = "out/bench")]
    out: PathBuf,
    /// Override the map side of the query and stability groups.
    #[arg(long, global = true)]
    map_size: Option<u32>,
    /// Override the footprints (σ in texels, comma separated) of the query group.
    #[arg(long, global = true, value_delimiter = ',')]
    footprints: Option<Vec<f32>>,
    /// Override the map sides of the bake group (comma separated).
    #[arg(long, global = true, value_delimiter = ',')]
    bake_sizes: Option<Vec<u32>>,
    /// Image group: also write each scene's reference and the longest render of each glinty model
    /// (classic, pndf, pndf-h1) as PNG files into this directory (to check the scenes by eye).
    #[arg(long, global = true, value_name = "DIR")]
    png: Option<PathBuf>,
    /// Override the image size of the image group (WIDTHxHEIGHT, e.g. 128x96).
    #[arg(long, global = true, value_name = "WxH", value_parser = parse_size)]
    image_size: Option<(u32, u32)>,
    /// Glint group: only these scenes (comma separated names such as `scratches-32tpp-r0.2`, as
    /// glints_summary.csv lists them); an unknown name is an error.
    #[arg(long, global = true, value_delimiter = ',', value_name = "NAMES")]
    scenes: Option<Vec<String>>,
    /// Glint group: samples per pixel of the classic reference (rendered as two halves), e.g. to
    /// bring its own noise below an error that the default cannot resolve.
    #[arg(long, global = true, value_parser = clap::value_parser!(u32).range(2..=1_048_576))]
    ref_spp: Option<u32>,
    /// Glint group: bake the mixtures at this element step in texels instead of the renderer's
    /// default (0.5), e.g. 0.25 to see what the element model's resolution changes.
    #[arg(long, global = true, value_parser = parse_step)]
    step: Option<f32>,
    /// Glint group: the P-NDF's level tolerance (relative L1, as `render --pndf-max-error`)
    /// instead of the renderer's default, e.g. 0 to read level 0 only.
    #[arg(long, global = true, value_name = "E", value_parser = render::cli::parse_max_error)]
    max_error: Option<f32>,
}

/// An element step in (0, 4] texels.
fn parse_step(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v > 0.0 && v <= 4.0 => Ok(v),
        _ => Err(format!("expected a step in texels in (0, 4], got {s:?}")),
    }
}

/// `WIDTHxHEIGHT` with both sides positive.
fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("expected WIDTHxHEIGHT with positive sides (e.g. 128x96), got {s:?}");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (u32, u32) = (w.trim().parse().map_err(|_| bad())?, h.trim().parse().map_err(|_| bad())?);
    if w == 0 || h == 0 {
        return Err(bad());
    }
    Ok((w, h))
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// P-NDF query error vs time and elements per query.
    Queries,
    /// Bake time, peak memory and file size vs map size.
    Bake,
    /// Sub-texel and grazing-angle query error; non-finite counts.
    Stability,
    /// Render RMSE vs time (classic, pndf, pndf-h1, smooth) on the demo and one quad per `gen`
    /// kind; grazing and sub-texel images.
    ///
    /// Every scene (the demo, and one generated quad per `gen` kind, see `pnd_bench::scenes`) is
    /// rendered with classic, pndf (mixtures baked at the renderer's default step 0.5), pndf-h1
    /// (step 1) and smooth at each spp and compared with a high-spp classic render (another
    /// seed), which converges to the pixel footprint's P-NDF image. The summary gives the seconds
    /// each model needs to reach 1.5× the best glinty RMSE and the
    /// pndf/smooth time ratio at equal spp. The stability cases render the bumps quad at 80°, 85°
    /// and 89° from the normal and at 0.25 texel per pixel, classic and pndf at equal spp and
    /// classic at about pndf's time. Writes images.csv, images_summary.csv, images_stability.csv,
    /// images.svg and images_stability.svg. Full: 128×96, 1–64 spp, references 1024 spp; --quick:
    /// 64×48, 1–16 spp, references 256 spp; --tiny: 24×18, 1–2 spp.
    Images,
    /// The glint regime: far plates at several texels per pixel under small and point lights.
    ///
    /// For every `gen` kind, texels per pixel (4, 16, 32) and light radius (0.2, 0.05, 0 = a point
    /// light), a quad seen from 30° at that many texels per pixel (direct light only) is rendered
    /// with classic and pndf at increasing spp against a long classic reference (two halves of
    /// other seeds, whose difference gives the reference's own noise). The summary gives the
    /// seconds each method needs to reach pndf's final error (classic extrapolated at the Monte
    /// Carlo rate beyond its largest spp), image means, and the largest per-pixel difference
    /// between two seeds. Writes glints.csv, glints_summary.csv and glints.svg; with --png the
    /// reference, pndf and classic at about pndf's time per scene. Full: 96×72, references 8192
    /// spp; --quick: 48×36, 2048 spp; --tiny: 16×12.
    Glints,
    /// Every group.
    All,
    /// Single-threaded BVH ray throughput on fixed ray sets, written for scripts/compare_embree.py.
    Raytrace(pnd_bench::raytrace::RaytraceArgs),
    /// Internal: one bake in this process, reporting JSON (used by `bake`).
    #[command(hide = true)]
    BakeChild {
        #[arg(long)]
        input: PathBuf,
        #[arg(long)]
        output: PathBuf,
        #[arg(long)]
        compress: bool,
        #[arg(long)]
        min_level: Option<u32>,
        #[arg(long)]
        max_level: Option<u32>,
    },
}

fn main() {
    let cli = Cli::parse();
    // Temporary files of unfinished writes (CSV, SVG, cache bakes) are removed on SIGTERM,
    // SIGHUP and SIGINT.
    if let Err(e) = pnd_format::atomic::remove_temporaries_on_signals() {
        eprintln!("warning: cannot install the signal handler: {e}");
    }
    if let Err(e) = run(&cli) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

/// The three load averages of `/proc/loadavg`.
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg").unwrap_or_default().split_whitespace().take(3).collect::<Vec<_>>().join(" ")
}

fn run(cli: &Cli) -> Result<(), BenchError> {
    if let Cmd::Raytrace(a) = &cli.command {
        return pnd_bench::raytrace::run(a);
    }
    if let Cmd::BakeChild { input, output, compress, min_level, max_level } = &cli.command {
        let levels =
            (min_level.is_some() || max_level.is_some()).then(|| (min_level.unwrap_or(0), max_level.unwrap_or(u32::MAX)));
        let r = pnd_bench::bakebench::child(input, output, *compress, levels)?;
        println!("{}", serde_json::to_string(&r)?);
        return Ok(());
    }
    let mut cfg = if cli.tiny {
        Config::tiny()
    } else if cli.quick {
        Config::quick()
    } else {
        Config::full()
    };
    if let Some(n) = cli.map_size {
        cfg.map_size = n;
    }
    if let Some(f) = &cli.footprints {
        cfg.footprints = f.clone();
    }
    if let Some(b) = &cli.bake_sizes {
        cfg.bake_sizes = b.clone();
    }
    cfg.image_png_dir.clone_from(&cli.png);
    if let Some(s) = cli.image_size {
        cfg.image_size = s;
    }
    if let Some(n) = cli.ref_spp {
        cfg.glint_ref_spp = n;
    }
    cfg.glint_step = cli.step;
    cfg.glint_max_error = cli.max_error;
    if let Some(names) = &cli.scenes {
        let known: Vec<String> = pnd_bench::glints::cases(&cfg).iter().map(|c| c.name()).collect();
        if let Some(bad) = names.iter().find(|n| !known.contains(n)) {
            return Err(BenchError::UnknownScene { name: bad.clone(), known: known.join(", ") });
        }
        cfg.glint_scenes = Some(names.clone());
    }
    let groups = match cli.command {
        Cmd::Queries => vec![Group::Queries],
        Cmd::Bake => vec![Group::Bake],
        Cmd::Stability => vec![Group::Stability],
        Cmd::Images => vec![Group::Images],
        Cmd::Glints => vec![Group::Glints],
        _ => vec![Group::Queries, Group::Bake, Group::Stability, Group::Images, Group::Glints],
    };
    let exe = std::env::current_exe().map_err(|source| BenchError::Io { path: "pnd-bench".into(), source })?;
    let start = std::time::Instant::now();
    let load_start = load_average();
    for g in groups {
        let t = std::time::Instant::now();
        let table = run_group(g, &cfg, &cli.out, &exe, &mut |l| eprintln!("{l}"))?;
        println!("== {g:?} ({:.1} s)\n{table}", t.elapsed().as_secs_f64());
    }
    let load_end = load_average();
    let total = start.elapsed().as_secs_f64();
    println!("total {total:.1} s; load average {load_start} at the start, {load_end} at the end");
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .unwrap_or_default()
        .lines()
        .find_map(|l| l.strip_prefix("model name").map(|v| v.trim_start_matches([' ', '\t', ':']).to_string()))
        .unwrap_or_else(|| "unknown".into());
    let threads = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0);
    let args: Vec<String> = std::env::args().skip(1).collect();
    let machine = format!(
        "command: pnd-bench {}\ncpu: {cpu}\nthreads: {threads}\nload average (1, 5, 15 min): {load_start} at the start, {load_end} at the end\n\
         seconds: {total:.1}\npnd-query LEVEL_C = {}, R_U = {}, R_S = {}; baked with sigma_r = {} (the query group at {:?})\n",
        args.join(" "),
        pnd_query::LEVEL_C,
        pnd_query::contribution::R_U,
        pnd_query::contribution::R_S,
        pnd_bench::queries::SIGMA_R,
        pnd_bench::queries::QUERY_SIGMA_RS,
    );
    let path = cli.out.join("machine.txt");
    // One record per run, appended, so a run of one group keeps the record of the others.
    let io = |source| BenchError::Io { path: path.clone(), source };
    let mut f = std::fs::OpenOptions::new().create(true).append(true).open(&path).map_err(io)?;
    std::io::Write::write_all(&mut f, format!("{machine}\n").as_bytes()).map_err(io)?;
    eprintln!("appended this run's machine record to {}", path.display());
    Ok(())
}
