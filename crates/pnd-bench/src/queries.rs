//! The query group: relative L1 error against the brute-force `D_ref` versus ns per query, and
//! elements evaluated per query, for every method and footprint on one generated map per `gen`
//! kind, at each intrinsic roughness of [`QUERY_SIGMA_RS`].
//!
//! Each kind × σr is baked twice: with the default multi-lobe coarse levels (up to
//! [`DEFAULT_MAX_LOBES`] lobes per cell, read by every method but one) and with `max_lobes: 1`,
//! the single moment-matched Gaussian per cell of format 1, read by [`SINGLE_LOBE`] for the
//! comparison with the old levels. Level 0 is the same in both bakes.

use std::time::Instant;

use glam::Vec2;
use pnd_bake::generate::Kind;
use pnd_bake::{BakeParams, DEFAULT_MAX_LOBES, NoProgress, NormalMap, bake};
use pnd_query::{Footprint, FootprintNdf, LevelChoice, MixtureView, QueryOptions, QueryStats};
use rand_core::{RngCore, SeedableRng};
use rayon::prelude::*;
use serde::Serialize;

use crate::config::Config;
use crate::error::BenchError;
use crate::lattice::{Fp, Lattice, LatticeStats, Method};
use render::metrics::relative_l1;

use crate::reference::{Reference, SGrid, reference};

/// Intrinsic roughness of the mixtures of the bake and stability groups, and the first of the
/// query group's ([`QUERY_SIGMA_RS`]): wide enough that the comparison grid of `cfg.s_side`
/// points per axis (1–3σr apart with the `--quick` side, see [`compare_side`]) resolves each
/// lobe.
pub const SIGMA_R: f32 = 0.02;

/// The renderer's intrinsic roughness (`BakeParams::default().sigma_r`), the second σr of the
/// query group.
pub const RENDER_SIGMA_R: f32 = 0.005;

/// The intrinsic roughnesses the query group bakes and measures each kind at.
pub const QUERY_SIGMA_RS: [f32; 2] = [SIGMA_R, RENDER_SIGMA_R];

/// Most the comparison grid's side grows for σr below [`SIGMA_R`] ([`compare_side`]): at most
/// 16× the comparison points (and evaluations per method) of σr = [`SIGMA_R`].
pub const MAX_SIDE_SCALE: f32 = 4.0;

/// Name of the level-0 BVH method (the accuracy floor of the automatic levels).
pub const LEVEL0: &str = "level 0 + BVH";
/// Name of the default automatic choice on the multi-lobe levels.
pub const AUTO: &str = "auto level bias 0";
/// Name of the automatic choice on the single-lobe levels (format 1's).
pub const SINGLE_LOBE: &str = "single-lobe auto level";

/// Which of a kind's two bakes a method reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lobes {
    /// The default bake: up to [`DEFAULT_MAX_LOBES`] lobes per coarse cell.
    Multi,
    /// The `max_lobes: 1` bake: one moment-matched Gaussian per coarse cell.
    Single,
}

/// One of the compared methods.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum QueryMethod {
    /// pnd-query with these options (BVH traversal) on the default (multi-lobe) bake.
    Bvh(&'static str, QueryOptions),
    /// pnd-query with these options on the single-lobe bake.
    SingleLobe(&'static str, QueryOptions),
    /// A BVH-free method over the level-0 lattice.
    Lattice(&'static str, Method),
}

impl QueryMethod {
    /// The legend name, also the `method` column of the CSV.
    pub fn name(&self) -> &'static str {
        match self {
            QueryMethod::Bvh(n, _) | QueryMethod::SingleLobe(n, _) | QueryMethod::Lattice(n, _) => n,
        }
    }

    /// The bake the method reads (the lattice methods read level 0, the same in both).
    pub fn lobes(&self) -> Lobes {
        match self {
            QueryMethod::SingleLobe(..) => Lobes::Single,
            QueryMethod::Bvh(..) | QueryMethod::Lattice(..) => Lobes::Multi,
        }
    }

    /// The pnd-query options of a BVH method (none for the lattice methods).
    pub fn options(&self) -> Option<&QueryOptions> {
        match self {
            QueryMethod::Bvh(_, o) | QueryMethod::SingleLobe(_, o) => Some(o),
            QueryMethod::Lattice(..) => None,
        }
    }
}

/// The methods of the query charts, in legend order.
///
/// The automatic multi-lobe methods choose by spacing and the stored error (the default
/// `max_error`); [`SINGLE_LOBE`] chooses as format 1 did, by spacing alone (`max_error` = ∞), so
/// it reads the old single-lobe levels wherever their spacing fits the footprint.
pub fn methods() -> Vec<QueryMethod> {
    let auto = |b: f32| QueryOptions { level: LevelChoice::Auto, level_bias: b, ..QueryOptions::default() };
    vec![
        QueryMethod::Bvh(LEVEL0, QueryOptions { level: LevelChoice::Forced(0), ..QueryOptions::default() }),
        QueryMethod::Bvh("auto level bias -1", auto(-1.0)),
        QueryMethod::Bvh(AUTO, auto(0.0)),
        QueryMethod::Bvh("auto level bias +1", auto(1.0)),
        QueryMethod::SingleLobe(SINGLE_LOBE, QueryOptions { max_error: f32::INFINITY, ..auto(0.0) }),
        QueryMethod::Lattice("grid pruning (no BVH)", Method::Grid),
        QueryMethod::Lattice("min-max pyramid", Method::Pyramid),
        QueryMethod::Lattice("exhaustive", Method::Exhaustive),
    ]
}

/// A gen-kind map as a [`NormalMap`] (Repeat wrap).
pub fn normal_map(kind: Kind, size: u32, seed: u64) -> NormalMap {
    let g = pnd_bake::generate::generate(kind, size, seed);
    NormalMap::from_fn(size, size, |c, r| g.normals[(r * size + c) as usize])
}

/// Lower-case name of a kind, as on the `pnd-build gen` command line.
pub fn kind_name(kind: Kind) -> String {
    format!("{kind:?}").to_lowercase()
}

/// A baked map (its source kept for the reference).
#[derive(Debug)]
pub struct Prepared {
    pub kind: Kind,
    pub map: NormalMap,
    pub baked: pnd_bake::Baked,
    pub bake_seconds: f64,
    /// The intrinsic roughness baked in.
    pub sigma_r: f32,
}

impl Prepared {
    /// Generates and bakes `kind` at `size²` (all levels, σr = [`SIGMA_R`], default lobes).
    pub fn new(kind: Kind, size: u32, seed: u64) -> Result<Prepared, BenchError> {
        Prepared::bake(kind, normal_map(kind, size, seed), SIGMA_R, DEFAULT_MAX_LOBES)
    }

    /// Bakes `map` (all levels) with intrinsic roughness `sigma_r` and at most `max_lobes` lobes
    /// per coarse cell (1: the single-lobe levels of format 1).
    pub fn bake(kind: Kind, map: NormalMap, sigma_r: f32, max_lobes: u32) -> Result<Prepared, BenchError> {
        let t = Instant::now();
        let params = BakeParams { sigma_r, max_lobes, ..BakeParams::default() };
        let baked = bake(&map, &format!("{}.png", kind_name(kind)), 0, &params, &NoProgress)?;
        Ok(Prepared { kind, map, baked, bake_seconds: t.elapsed().as_secs_f64(), sigma_r })
    }

    /// Mean lobes per cell and stored median error of every level, finest first, as
    /// `"1/0.000 1.4/0.021 …"` (for the log).
    pub fn level_summary(&self) -> String {
        let l = &self.baked.metadata.levels;
        l.iter().map(|l| format!("{:.1}/{:.3}", l.lobes_mean(), l.error_p50)).collect::<Vec<_>>().join(" ")
    }

    pub fn view(&self) -> Result<MixtureView<'_>, BenchError> {
        Ok(MixtureView::from_parts(&self.baked.metadata, &self.baked.elements, &self.baked.nodes)?)
    }

    pub fn lattice(&self, view: &MixtureView<'_>) -> Result<Lattice, BenchError> {
        let info = &self.baked.metadata.levels[0];
        Ok(Lattice::new(view.levels()[0].elements(), info.grid[0], info.grid[1], view.wrap)?)
    }
}

/// One cell of the query table.
#[derive(Clone, Debug, Serialize)]
pub struct QueryRow {
    pub kind: String,
    /// Intrinsic roughness of the bakes and of the reference.
    pub sigma_r: f32,
    /// Footprint standard deviation in level-0 texels.
    pub footprint: f32,
    pub method: String,
    /// Mean level read (0 for the lattice methods).
    pub level: f64,
    pub ns_per_query: f64,
    pub elements_per_query: f64,
    pub nodes_per_query: f64,
    /// Mean relative L1 error against `D_ref` over the error footprints.
    pub rel_l1: f64,
    pub timed_queries: u64,
    pub error_footprints: usize,
}

/// Uniform in [0, 1) from 24 bits.
pub fn uniform(rng: &mut rand_pcg::Pcg64) -> f32 {
    (rng.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// `(footprint, s)` pairs: centres uniform over the texture, `s` drawn from the footprint's
/// P-NDF by pnd-query's exact sampler at the automatic level (so queries land where D is large,
/// as they do when shading).
pub fn workload(view: &MixtureView<'_>, sigma: [f32; 3], n: usize, seed: u64) -> Result<Vec<(Footprint, Vec2)>, BenchError> {
    workload_within(view, sigma, n, n, f64::INFINITY, seed)
}

/// [`workload`], stopping before `n` pairs once it holds at least `min_n` and `budget` seconds
/// have passed: where a query is slow (large footprints on fine levels) the timing reads only
/// the first few of a long list, so drawing the rest would only cost time. The pairs drawn are
/// the first of [`workload`]'s with the same arguments.
pub fn workload_within(
    view: &MixtureView<'_>,
    sigma: [f32; 3],
    n: usize,
    min_n: usize,
    budget: f64,
    seed: u64,
) -> Result<Vec<(Footprint, Vec2)>, BenchError> {
    let start = Instant::now();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let mut out = Vec::with_capacity(n);
    let mut tries = 0usize;
    while out.len() < n {
        if out.len() >= min_n && start.elapsed().as_secs_f64() > budget {
            break;
        }
        tries += 1;
        if tries > 100 * n + 1000 {
            return Err(BenchError::SamplerFails);
        }
        let c = Vec2::new(uniform(&mut rng), uniform(&mut rng));
        let f = Footprint::anisotropic_texels(c, sigma[0], sigma[1], sigma[2], view.width, view.height);
        let q = view.query(&f, &QueryOptions::default())?;
        if let Some((s, _)) = q.sample(uniform(&mut rng), uniform(&mut rng), uniform(&mut rng)) {
            out.push((f, s));
        }
    }
    Ok(out)
}

/// Seconds a query list may take to draw, in units of `cfg.time_budget`, once it holds the
/// queries that are counted and those whose error is measured ([`workload_within`]).
pub const WORKLOAD_BUDGET: f64 = 4.0;

/// Timing and counts of one method over a workload.
#[derive(Clone, Copy, Debug, Default)]
pub struct Timing {
    pub ns_per_query: f64,
    pub elements_per_query: f64,
    pub nodes_per_query: f64,
    pub level: f64,
    pub queries: u64,
}

/// Runs `method` over `work` (query + one eval each) until the list ends or `budget` seconds
/// have passed (at least 3 queries). `view` is the bake the method reads ([`QueryMethod::lobes`]).
pub fn time_method(
    view: &MixtureView<'_>,
    lattice: &Lattice,
    method: &QueryMethod,
    work: &[(Footprint, Vec2)],
    budget: f64,
) -> Result<Timing, BenchError> {
    let l0 = QueryOptions { level: LevelChoice::Forced(0), ..QueryOptions::default() };
    let (mut stats, mut lstats) = (QueryStats::default(), LatticeStats::default());
    let mut sink = 0.0f32;
    let mut levels = 0u64;
    let mut n = 0u64;
    let start = Instant::now();
    for (f, s) in work {
        match method {
            QueryMethod::Bvh(_, opts) | QueryMethod::SingleLobe(_, opts) => {
                let q = view.query(f, opts)?;
                levels += q.level() as u64;
                sink += q.eval_with_stats(*s, &mut stats);
            }
            QueryMethod::Lattice(_, m) => {
                let q = view.query(f, &l0)?;
                let fp = Fp::from_query(&q, f, view.wrap);
                sink += lattice.eval(*m, &fp, [s.x, s.y], &mut lstats);
            }
        }
        n += 1;
        if n >= 3 && n.is_multiple_of(8) && start.elapsed().as_secs_f64() > budget {
            break;
        }
    }
    let ns = start.elapsed().as_nanos() as f64;
    std::hint::black_box(sink);
    let nq = n.max(1) as f64;
    Ok(Timing {
        ns_per_query: ns / nq,
        elements_per_query: (stats.elements_evaluated + lstats.elements_evaluated) as f64 / nq,
        nodes_per_query: (stats.nodes_visited + lstats.nodes_visited) as f64 / nq,
        level: levels as f64 / nq,
        queries: n,
    })
}

/// The reference at σr = [`SIGMA_R`] for footprint `f` and the comparison grid: every
/// `stride`-th fine-grid point, at most `side` per axis.
pub fn reference_for(map: &NormalMap, f: &Footprint, side: usize) -> (Reference, SGrid, Vec<f64>) {
    reference_at(map, f, side, SIGMA_R)
}

/// Points per axis of the comparison grid at intrinsic roughness `sigma_r` for a configured side
/// `side` (chosen for σr = [`SIGMA_R`]).
///
/// The fine reference grid already scales with σr (spacing σr/4 up to 1024 points per axis, see
/// [`reference`]; at σr = 0.005 the widest s-ranges, scratches and brushed, reach that cap and
/// get 0.27–0.29σr). The comparison grid, though, takes a fixed number of points per axis over
/// the footprint's s-range: with the `--quick` side of 28 they are 1–3σr apart at σr = 0.02, and
/// would be 4–12σr apart at the renderer's σr = 0.005, sampling narrow lobes (flakes, groove
/// walls) at a few arbitrary points each. So the side grows as `SIGMA_R / sigma_r`, keeping the
/// spacing in σr units (1–3σr at 0.005 too), capped at [`MAX_SIDE_SCALE`] to bound the cost: at
/// most 16× the points, and so 16× the per-point evaluations, of σr = 0.02. (Per point the
/// evaluations are not cheaper at the smaller σr where the elements' s-extent comes from the
/// normals' variation rather than σr, e.g. level 0 at σ = 256 texels; [`eval_on_grid`] picks
/// the faster of two evaluation paths there.)
pub fn compare_side(side: usize, sigma_r: f32) -> usize {
    let scale = (SIGMA_R / sigma_r).clamp(1.0, MAX_SIDE_SCALE);
    (side as f32 * scale).ceil() as usize
}

/// The reference at intrinsic roughness `sigma_r` for footprint `f` and the comparison grid:
/// every `stride`-th fine-grid point, at most [`compare_side`]`(side, sigma_r)` per axis.
pub fn reference_at(map: &NormalMap, f: &Footprint, side: usize, sigma_r: f32) -> (Reference, SGrid, Vec<f64>) {
    let (w, h) = (map.width as f64, map.height as f64);
    let cov = [f.cov[0] as f64 * w * w, f.cov[1] as f64 * w * h, f.cov[2] as f64 * h * h];
    let r = reference(map, [f.center.x, f.center.y], cov, sigma_r);
    let side = compare_side(side, sigma_r);
    let stride = r.grid.nx.max(r.grid.ny).div_ceil(side.max(2)).max(1);
    let (g, d) = r.subsampled(stride);
    (r, g, d)
}

/// Grid points probed by [`eval_on_grid`] to choose how a BVH method evaluates a grid (the
/// candidate list builds its s-index within the first pass over them).
pub const PROBE_POINTS: usize = 32;

/// `D_P` of `method` for footprint `f` at every point of `grid`; `view` is the bake the method
/// reads ([`QueryMethod::lobes`]).
///
/// A BVH method is evaluated either by a query per point ([`pnd_query::Query::eval`]) or through
/// the footprint's candidate list ([`FootprintNdf`]: one u-only traversal, then an s-indexed sum
/// per point), which equals it up to rounding; whichever is faster over [`PROBE_POINTS`] points
/// of the grid (the list's build included). The choice changes the time only: a traversal per
/// point costs about a whole query where the nodes' s-boxes span many lobes (flakes), the list
/// scans every term per point where the terms' s-boxes are too wide to index (scratches), and
/// at σ = 256 texels and σr = 0.005 either one alone took minutes per error grid on some kind.
pub fn eval_on_grid(
    view: &MixtureView<'_>,
    lattice: &Lattice,
    method: &QueryMethod,
    f: &Footprint,
    grid: &SGrid,
) -> Result<Vec<f64>, BenchError> {
    match method {
        QueryMethod::Bvh(_, opts) | QueryMethod::SingleLobe(_, opts) => {
            let q = view.query(f, opts)?;
            let n = grid.nx * grid.ny;
            let probes = PROBE_POINTS.min(n);
            let probe: Vec<Vec2> = (0..probes).map(|i| grid_point(grid, i * n / probes)).collect();
            let seconds = |f: &mut dyn FnMut()| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64()
            };
            let mut sink = 0.0f32;
            let by_query = seconds(&mut || probe.iter().for_each(|&s| sink += q.eval(s)));
            let mut ndf = FootprintNdf::new();
            // The first pass over the probe builds the list's s-index (lazily, within its first
            // evaluations), so the second one times evaluations as the grid will see them.
            let build = seconds(&mut || {
                ndf = q.footprint_ndf();
                probe.iter().for_each(|&s| sink += ndf.eval(s));
            });
            let by_list = seconds(&mut || probe.iter().for_each(|&s| sink += ndf.eval(s)));
            std::hint::black_box(sink);
            let per_probe = n as f64 / probes.max(1) as f64;
            if build + per_probe * by_list <= per_probe * by_query {
                Ok(eval_list_on_grid(ndf, grid))
            } else {
                Ok((0..n).into_par_iter().map(|k| q.eval(grid_point(grid, k)) as f64).collect())
            }
        }
        QueryMethod::Lattice(_, m) => {
            let l0 = QueryOptions { level: LevelChoice::Forced(0), ..QueryOptions::default() };
            let q = view.query(f, &l0)?;
            Ok(lattice.eval_grid(*m, &Fp::from_query(&q, f, view.wrap), grid))
        }
    }
}

/// Point `k` (row-major) of `grid`.
fn grid_point(grid: &SGrid, k: usize) -> Vec2 {
    let p = grid.point(k % grid.nx, k / grid.nx);
    Vec2::new(p[0], p[1])
}

/// `ndf` at every point of `grid`. The list is not `Sync` (its s-index is built lazily), so each
/// worker thread evaluates a contiguous part of the grid with its own copy.
fn eval_list_on_grid(ndf: FootprintNdf, grid: &SGrid) -> Vec<f64> {
    let n = grid.nx * grid.ny;
    let parts = rayon::current_num_threads().clamp(1, n.max(1));
    let part = n.div_ceil(parts).max(1);
    let mut copies: Vec<FootprintNdf> = (1..parts).map(|_| ndf.clone()).collect();
    copies.push(ndf);
    let values: Vec<Vec<f64>> = copies
        .into_par_iter()
        .enumerate()
        .map(|(i, ndf)| (i * part..((i + 1) * part).min(n)).map(|k| ndf.eval(grid_point(grid, k)) as f64).collect())
        .collect();
    values.concat()
}

/// A kind's two bakes at one σr as views, with the level-0 lattice the lattice methods read.
struct Views<'a> {
    multi: MixtureView<'a>,
    single: MixtureView<'a>,
    lattice: Lattice,
}

impl<'a> Views<'a> {
    /// The view `method` reads.
    fn of(&self, method: &QueryMethod) -> &MixtureView<'a> {
        match method.lobes() {
            Lobes::Multi => &self.multi,
            Lobes::Single => &self.single,
        }
    }
}

/// The query table for every kind × σr of [`QUERY_SIGMA_RS`] × footprint × method of `cfg`.
pub fn run(cfg: &Config, log: &mut dyn FnMut(&str)) -> Result<Vec<QueryRow>, BenchError> {
    let mut rows = Vec::new();
    let methods = methods();
    for &kind in &cfg.kinds {
        let map = normal_map(kind, cfg.map_size, cfg.seed);
        for &sigma_r in &QUERY_SIGMA_RS {
            let multi = Prepared::bake(kind, map.clone(), sigma_r, DEFAULT_MAX_LOBES)?;
            let single = Prepared::bake(kind, map.clone(), sigma_r, 1)?;
            log(&format!(
                "queries: {} {}² σr {sigma_r}: baked in {:.1} s (≤ {DEFAULT_MAX_LOBES} lobes) and {:.1} s (1 lobe); \
                 lobes per cell / stored error p50 by level: {} (multi-lobe), {} (single-lobe)",
                kind_name(kind),
                cfg.map_size,
                multi.bake_seconds,
                single.bake_seconds,
                multi.level_summary(),
                single.level_summary(),
            ));
            let (mv, sv) = (multi.view()?, single.view()?);
            let lattice = multi.lattice(&mv)?;
            let views = Views { multi: mv, single: sv, lattice };
            for &sigma in &cfg.footprints {
                rows.extend(measure_footprint(cfg, &multi, &views, &methods, sigma, log)?);
            }
        }
    }
    Ok(rows)
}

/// One row per method for the footprints of σ = `sigma` texels on the bakes of `prep`'s kind
/// and σr (`prep` is the default bake, whose source map gives the reference).
fn measure_footprint(
    cfg: &Config,
    prep: &Prepared,
    views: &Views<'_>,
    methods: &[QueryMethod],
    sigma: f32,
    log: &mut dyn FnMut(&str),
) -> Result<Vec<QueryRow>, BenchError> {
    let sigma_r = prep.sigma_r;
    let t_cell = Instant::now();
    // Small footprints see few features, so their error varies more between footprints;
    // they are also cheap: up to 8× more error footprints below 16 texels.
    let n_err = cfg.error_footprints * (16.0 / sigma).clamp(1.0, 8.0) as usize;
    let work = workload_within(
        &views.multi,
        [sigma, sigma, 0.0],
        cfg.max_queries,
        n_err.max(cfg.count_queries),
        WORKLOAD_BUDGET * cfg.time_budget,
        cfg.seed ^ sigma.to_bits() as u64,
    )?;
    let t_ref = Instant::now();
    let refs: Vec<_> = work.iter().take(n_err).map(|(f, _)| (f, reference_at(&prep.map, f, cfg.s_side, sigma_r))).collect();
    let ref_seconds = t_ref.elapsed().as_secs_f64();
    // Three interleaved rounds per method, keeping the fastest: other processes on the
    // machine slow single rounds down, never speed them up.
    let t_timing = Instant::now();
    let mut best: Vec<Option<Timing>> = vec![None; methods.len()];
    for _ in 0..3 {
        for (m, b) in methods.iter().zip(best.iter_mut()) {
            let t = time_method(views.of(m), &views.lattice, m, &work, cfg.time_budget / 3.0)?;
            if b.is_none_or(|b| t.ns_per_query < b.ns_per_query) {
                *b = Some(t);
            }
        }
    }
    let timing_seconds = t_timing.elapsed().as_secs_f64();
    let (mut count_seconds, mut error_seconds) = (0.0, vec![0.0f64; methods.len()]);
    let mut rows = Vec::with_capacity(methods.len());
    for ((m, t), err_s) in methods.iter().zip(best).zip(error_seconds.iter_mut()) {
        let t = t.unwrap_or_default();
        let view = views.of(m);
        // Work counts over the same first queries for every method (the timed prefix
        // differs between methods, so its counts would not compare).
        let t_count = Instant::now();
        let counted = time_method(view, &views.lattice, m, &work[..cfg.count_queries.min(work.len())], f64::INFINITY)?;
        count_seconds += t_count.elapsed().as_secs_f64();
        let t_err = Instant::now();
        let mut err = 0.0;
        for (f, (_, g, d_ref)) in &refs {
            let d = eval_on_grid(view, &views.lattice, m, f, g)?;
            err += relative_l1(&d, d_ref);
        }
        *err_s = t_err.elapsed().as_secs_f64();
        rows.push(QueryRow {
            kind: kind_name(prep.kind),
            sigma_r,
            footprint: sigma,
            method: m.name().to_string(),
            level: counted.level,
            ns_per_query: t.ns_per_query,
            elements_per_query: counted.elements_per_query,
            nodes_per_query: counted.nodes_per_query,
            rel_l1: err / refs.len().max(1) as f64,
            timed_queries: t.queries,
            error_footprints: refs.len(),
        });
    }
    // How finely the references resolve σr: the largest fine and comparison grids, and the
    // widest comparison spacing in σr units.
    let fine = refs.iter().map(|(_, (r, _, _))| r.grid.nx.max(r.grid.ny)).max().unwrap_or(0);
    let fine_dx = refs.iter().map(|(_, (r, _, _))| r.grid.dx).fold(0.0f32, f32::max) / sigma_r;
    let compared = refs.iter().map(|(_, (_, g, _))| g.nx.max(g.ny)).max().unwrap_or(0);
    let spacing = refs.iter().map(|(_, (_, g, _))| g.dx).fold(0.0f32, f32::max) / sigma_r;
    let (slowest, slowest_s) =
        methods.iter().zip(&error_seconds).max_by(|a, b| a.1.total_cmp(b.1)).map_or(("-", 0.0), |(m, s)| (m.name(), *s));
    log(&format!(
        "  σ = {sigma} texels: reference {ref_seconds:.1} s for {} footprints (fine grid ≤ {fine} per axis, \
         dx ≤ {fine_dx:.2} σr; compared on ≤ {compared} per axis, ≤ {spacing:.2} σr apart); {} methods in {:.1} s \
         (timing {timing_seconds:.1} s over ≤ {} queries, counts {count_seconds:.1} s, errors {:.1} s, the slowest \
         {slowest} {slowest_s:.1} s)",
        refs.len(),
        methods.len(),
        t_cell.elapsed().as_secs_f64(),
        work.len(),
        error_seconds.iter().sum::<f64>(),
    ));
    Ok(rows)
}

/// Issue 11's bound on the automatic levels' error: [`AUTO`] within this relative L1 …
pub const MAX_REL_L1: f64 = 0.10;
/// … or within this factor of level 0's own error where that is larger.
pub const LEVEL0_FACTOR: f64 = 1.5;
/// Issue 11's bound on the cost: elements per query of [`AUTO`] grow at most this much …
pub const MAX_GROWTH: f64 = 4.0;
/// … from the smallest footprint to the largest one up to this σ (texels).
pub const GROWTH_UP_TO: f32 = 64.0;

/// Issue 11's check for one kind × σr, from the rows of [`run`].
#[derive(Clone, Debug, PartialEq)]
pub struct QuerySummary {
    pub kind: String,
    pub sigma_r: f32,
    /// Per footprint σ (texels), in row order: relative L1 of [`AUTO`], [`SINGLE_LOBE`] and
    /// [`LEVEL0`] (NaN where a row is missing).
    pub errors: Vec<(f32, [f64; 3])>,
    /// Footprints where [`AUTO`] exceeds `max(MAX_REL_L1, LEVEL0_FACTOR × level 0)`.
    pub failures: Vec<f32>,
    /// Elements per query of [`AUTO`] as `(σ, elements)` at the smallest footprint and at the
    /// largest footprint up to [`GROWTH_UP_TO`] (none without [`AUTO`] rows there).
    pub elements: Option<[(f32, f64); 2]>,
}

impl QuerySummary {
    /// Growth of [`AUTO`]'s elements per query over [`QuerySummary::elements`].
    pub fn growth(&self) -> Option<f64> {
        self.elements.map(|[(_, a), (_, b)]| b / a.max(1e-9))
    }

    /// The footprint with the largest error of method `i` (0 = [`AUTO`], 1 = [`SINGLE_LOBE`],
    /// 2 = [`LEVEL0`]) and that error.
    pub fn worst(&self, i: usize) -> Option<(f32, f64)> {
        self.errors.iter().map(|(s, e)| (*s, e[i])).filter(|(_, e)| !e.is_nan()).max_by(|a, b| a.1.total_cmp(&b.1))
    }
}

/// One [`QuerySummary`] per kind × σr of `rows`, in row order.
pub fn summarise(rows: &[QueryRow]) -> Vec<QuerySummary> {
    let mut keys: Vec<(&str, f32)> = Vec::new();
    for r in rows {
        if !keys.contains(&(r.kind.as_str(), r.sigma_r)) {
            keys.push((r.kind.as_str(), r.sigma_r));
        }
    }
    keys.into_iter()
        .map(|(kind, sigma_r)| {
            let sel: Vec<&QueryRow> = rows.iter().filter(|r| r.kind == kind && r.sigma_r == sigma_r).collect();
            let find = |sigma: f32, name: &str| sel.iter().find(|r| r.footprint == sigma && r.method == name);
            let mut footprints: Vec<f32> = Vec::new();
            for r in &sel {
                if !footprints.contains(&r.footprint) {
                    footprints.push(r.footprint);
                }
            }
            let errors: Vec<(f32, [f64; 3])> = footprints
                .iter()
                .map(|&s| (s, [AUTO, SINGLE_LOBE, LEVEL0].map(|m| find(s, m).map_or(f64::NAN, |r| r.rel_l1))))
                .collect();
            let failures =
                errors.iter().filter(|(_, [a, _, l0])| !(*a <= MAX_REL_L1.max(LEVEL0_FACTOR * l0))).map(|(s, _)| *s).collect();
            let auto: Vec<(f32, f64)> = footprints
                .iter()
                .filter(|&&s| s <= GROWTH_UP_TO)
                .filter_map(|&s| find(s, AUTO).map(|r| (s, r.elements_per_query)))
                .collect();
            let lo = auto.iter().copied().min_by(|a, b| a.0.total_cmp(&b.0));
            let hi = auto.iter().copied().max_by(|a, b| a.0.total_cmp(&b.0));
            QuerySummary { kind: kind.to_string(), sigma_r, errors, failures, elements: lo.zip(hi).map(|(lo, hi)| [lo, hi]) }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_second_sigma_r_is_the_renderers() {
        assert_eq!(RENDER_SIGMA_R, BakeParams::default().sigma_r);
    }

    #[test]
    fn the_comparison_grid_scales_with_sigma_r_up_to_the_cap() {
        assert_eq!(compare_side(28, SIGMA_R), 28);
        assert_eq!(compare_side(28, 0.01), 56);
        assert_eq!(compare_side(28, RENDER_SIGMA_R), 112);
        assert_eq!(compare_side(28, 0.001), 112);
        assert_eq!(compare_side(28, 0.1), 28);
    }

    #[test]
    fn every_method_has_a_distinct_name_and_single_lobe_reads_its_bake() {
        let m = methods();
        let names: std::collections::BTreeSet<&str> = m.iter().map(QueryMethod::name).collect();
        assert_eq!(names.len(), m.len());
        for n in [LEVEL0, AUTO, SINGLE_LOBE] {
            assert!(names.contains(n), "{n}");
        }
        for q in &m {
            assert_eq!(q.lobes() == Lobes::Single, q.name() == SINGLE_LOBE, "{}", q.name());
        }
    }

    #[test]
    fn the_grid_evaluation_matches_per_point_queries() {
        let prep =
            Prepared::bake(Kind::Scratches, normal_map(Kind::Scratches, 64, 3), RENDER_SIGMA_R, DEFAULT_MAX_LOBES).expect("bake");
        let view = prep.view().expect("view");
        let lattice = prep.lattice(&view).expect("lattice");
        for sigma in [1.0, 6.0] {
            let f = Footprint::anisotropic_texels(Vec2::new(0.3, 0.6), sigma, sigma, 0.0, view.width, view.height);
            let (_, grid, _) = reference_at(&prep.map, &f, 10, RENDER_SIGMA_R);
            for m in methods().iter().filter(|m| m.options().is_some()) {
                let q = view.query(&f, m.options().expect("a BVH method")).expect("query");
                let want: Vec<f64> = (0..grid.nx * grid.ny).map(|k| q.eval(grid_point(&grid, k)) as f64).collect();
                assert!(want.iter().sum::<f64>() > 0.0, "{} at σ {sigma}: D = 0 on the grid", m.name());
                // Whichever path eval_on_grid chooses, and the candidate list's path itself.
                let chosen = eval_on_grid(&view, &lattice, m, &f, &grid).expect("grid");
                let listed = eval_list_on_grid(q.footprint_ndf(), &grid);
                for (path, got) in [("chosen", chosen), ("list", listed)] {
                    assert_eq!(got.len(), want.len());
                    let l1 = relative_l1(&got, &want);
                    assert!(l1 < 1e-4, "{} at σ {sigma}, {path}: {l1}", m.name());
                }
            }
        }
    }

    fn row(sigma: f32, method: &str, rel_l1: f64, elements: f64) -> QueryRow {
        QueryRow {
            kind: "bumps".into(),
            sigma_r: 0.005,
            footprint: sigma,
            method: method.into(),
            level: 0.0,
            ns_per_query: 1.0,
            elements_per_query: elements,
            nodes_per_query: 0.0,
            rel_l1,
            timed_queries: 1,
            error_footprints: 1,
        }
    }

    #[test]
    fn the_summary_applies_both_bounds() {
        let rows = vec![
            row(1.0, LEVEL0, 0.02, 60.0),
            row(1.0, AUTO, 0.02, 60.0),
            row(1.0, SINGLE_LOBE, 0.02, 60.0),
            row(16.0, LEVEL0, 0.09, 2000.0),
            row(16.0, AUTO, 0.12, 200.0),
            row(16.0, SINGLE_LOBE, 0.5, 150.0),
            row(64.0, LEVEL0, 0.02, 30000.0),
            row(64.0, AUTO, 0.11, 240.0),
            row(256.0, AUTO, 0.01, 1e6),
        ];
        let s = summarise(&rows);
        assert_eq!(s.len(), 1);
        // 0.12 is within 1.5 × 0.09; 0.11 exceeds both 10 % and 1.5 × 0.02; level 0 is missing at 256.
        assert_eq!(s[0].failures, vec![64.0]);
        assert_eq!(s[0].elements, Some([(1.0, 60.0), (64.0, 240.0)]));
        assert_eq!(s[0].growth(), Some(4.0));
        assert_eq!(s[0].worst(1), Some((16.0, 0.5)));
        assert_eq!(s[0].worst(2), Some((16.0, 0.09)));
    }
}
