//! The query group: relative L1 error against the brute-force `D_ref` versus ns per query, and
//! elements evaluated per query, for every method and footprint on one baked map per `gen` kind.

use std::time::Instant;

use glam::Vec2;
use pnd_bake::generate::Kind;
use pnd_bake::{BakeParams, NoProgress, NormalMap, bake};
use pnd_query::{Footprint, LevelChoice, MixtureView, QueryOptions, QueryStats};
use rand_core::{RngCore, SeedableRng};
use rayon::prelude::*;
use serde::Serialize;

use crate::config::Config;
use crate::error::BenchError;
use crate::lattice::{Fp, Lattice, LatticeStats, Method};
use render::metrics::relative_l1;

use crate::reference::{Reference, SGrid, reference};

/// Intrinsic roughness of every mixture baked by the suite: wide enough that the comparison grid
/// (spacing ≤ σr at the footprints where lobes are distinct) resolves each lobe.
pub const SIGMA_R: f32 = 0.02;

/// One of the compared methods.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum QueryMethod {
    /// pnd-query with these options (BVH traversal).
    Bvh(&'static str, QueryOptions),
    /// A BVH-free method over the level-0 lattice.
    Lattice(&'static str, Method),
}

impl QueryMethod {
    pub fn name(&self) -> &'static str {
        match self {
            QueryMethod::Bvh(n, _) | QueryMethod::Lattice(n, _) => n,
        }
    }
}

/// The methods of the query charts, in legend order.
pub fn methods() -> Vec<QueryMethod> {
    let auto = |b: f32| QueryOptions { level: LevelChoice::Auto, level_bias: b, ..QueryOptions::default() };
    vec![
        QueryMethod::Bvh("level 0 + BVH", QueryOptions { level: LevelChoice::Forced(0), ..QueryOptions::default() }),
        QueryMethod::Bvh("auto level bias -1", auto(-1.0)),
        QueryMethod::Bvh("auto level bias 0", auto(0.0)),
        QueryMethod::Bvh("auto level bias +1", auto(1.0)),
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

/// A baked map with its level-0 lattice.
#[derive(Debug)]
pub struct Prepared {
    pub kind: Kind,
    pub map: NormalMap,
    pub baked: pnd_bake::Baked,
    pub bake_seconds: f64,
}

impl Prepared {
    /// Generates and bakes `kind` at `size²` (all levels, σr = [`SIGMA_R`]).
    pub fn new(kind: Kind, size: u32, seed: u64) -> Result<Prepared, BenchError> {
        let map = normal_map(kind, size, seed);
        let t = Instant::now();
        let params = BakeParams { sigma_r: SIGMA_R, ..BakeParams::default() };
        let baked = bake(&map, &format!("{}.png", kind_name(kind)), 0, &params, &NoProgress)?;
        Ok(Prepared { kind, map, baked, bake_seconds: t.elapsed().as_secs_f64() })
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
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let mut out = Vec::with_capacity(n);
    let mut tries = 0usize;
    while out.len() < n {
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
/// have passed (at least 3 queries).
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
            QueryMethod::Bvh(_, opts) => {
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

/// The reference for footprint `f` and the comparison grid: every `stride`-th fine-grid point,
/// at most `side` per axis.
pub fn reference_for(map: &NormalMap, f: &Footprint, side: usize) -> (Reference, SGrid, Vec<f64>) {
    let (w, h) = (map.width as f64, map.height as f64);
    let cov = [f.cov[0] as f64 * w * w, f.cov[1] as f64 * w * h, f.cov[2] as f64 * h * h];
    let r = reference(map, [f.center.x, f.center.y], cov, SIGMA_R);
    let stride = r.grid.nx.max(r.grid.ny).div_ceil(side.max(2)).max(1);
    let (g, d) = r.subsampled(stride);
    (r, g, d)
}

/// `D_P` of `method` for footprint `f` at every point of `grid`.
pub fn eval_on_grid(
    view: &MixtureView<'_>,
    lattice: &Lattice,
    method: &QueryMethod,
    f: &Footprint,
    grid: &SGrid,
) -> Result<Vec<f64>, BenchError> {
    match method {
        QueryMethod::Bvh(_, opts) => {
            let q = view.query(f, opts)?;
            Ok((0..grid.nx * grid.ny)
                .into_par_iter()
                .map(|k| {
                    let p = grid.point(k % grid.nx, k / grid.nx);
                    q.eval(Vec2::new(p[0], p[1])) as f64
                })
                .collect())
        }
        QueryMethod::Lattice(_, m) => {
            let l0 = QueryOptions { level: LevelChoice::Forced(0), ..QueryOptions::default() };
            let q = view.query(f, &l0)?;
            Ok(lattice.eval_grid(*m, &Fp::from_query(&q, f, view.wrap), grid))
        }
    }
}

/// The query table for every kind × footprint × method of `cfg`.
pub fn run(cfg: &Config, log: &mut dyn FnMut(&str)) -> Result<Vec<QueryRow>, BenchError> {
    let mut rows = Vec::new();
    let methods = methods();
    for &kind in &cfg.kinds {
        let prep = Prepared::new(kind, cfg.map_size, cfg.seed)?;
        let view = prep.view()?;
        let lattice = prep.lattice(&view)?;
        log(&format!(
            "queries: {} {}² baked in {:.1} s ({} levels)",
            kind_name(kind),
            cfg.map_size,
            prep.bake_seconds,
            prep.baked.metadata.levels.len()
        ));
        for &sigma in &cfg.footprints {
            let work = workload(&view, [sigma, sigma, 0.0], cfg.max_queries, cfg.seed ^ sigma.to_bits() as u64)?;
            let t_ref = Instant::now();
            // Small footprints see few features, so their error varies more between footprints;
            // they are also cheap: up to 8× more error footprints below 16 texels.
            let n_err = cfg.error_footprints * (16.0 / sigma).clamp(1.0, 8.0) as usize;
            let refs: Vec<_> = work.iter().take(n_err).map(|(f, _)| (f, reference_for(&prep.map, f, cfg.s_side))).collect();
            let ref_seconds = t_ref.elapsed().as_secs_f64();
            // Three interleaved rounds per method, keeping the fastest: other processes on the
            // machine slow single rounds down, never speed them up.
            let mut best: Vec<Option<Timing>> = vec![None; methods.len()];
            for _ in 0..3 {
                for (m, b) in methods.iter().zip(best.iter_mut()) {
                    let t = time_method(&view, &lattice, m, &work, cfg.time_budget / 3.0)?;
                    if b.is_none_or(|b| t.ns_per_query < b.ns_per_query) {
                        *b = Some(t);
                    }
                }
            }
            for (m, t) in methods.iter().zip(best) {
                let t = t.unwrap_or_default();
                // Work counts over the same first queries for every method (the timed prefix
                // differs between methods, so its counts would not compare).
                let counted = time_method(&view, &lattice, m, &work[..cfg.count_queries.min(work.len())], f64::INFINITY)?;
                let mut err = 0.0;
                for (f, (_, g, d_ref)) in &refs {
                    let d = eval_on_grid(&view, &lattice, m, f, g)?;
                    err += relative_l1(&d, d_ref);
                }
                let row = QueryRow {
                    kind: kind_name(kind),
                    footprint: sigma,
                    method: m.name().to_string(),
                    level: counted.level,
                    ns_per_query: t.ns_per_query,
                    elements_per_query: counted.elements_per_query,
                    nodes_per_query: counted.nodes_per_query,
                    rel_l1: err / refs.len().max(1) as f64,
                    timed_queries: t.queries,
                    error_footprints: refs.len(),
                };
                rows.push(row);
            }
            log(&format!("  σ = {sigma} texels: reference {ref_seconds:.1} s, {} methods done", methods.len()));
        }
    }
    Ok(rows)
}
