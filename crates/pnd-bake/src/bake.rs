//! The bake pipeline: level 0, coarser levels, one BVH per level, metadata; and `bake_file`.

use std::path::Path;
use std::time::Instant;

use pnd_format::{BuilderInfo, Element, GreenAxis, IndexRange, LevelInfo, Metadata, Node, SourceInfo, WrapMode, WriteOptions};

use rayon::prelude::*;

use crate::bvh::{self, BvhParams};
use crate::element::{self, FWHM_PER_SIGMA, Grid};
use crate::error::BakeError;
use crate::normal_map::{LoadOptions, LoadReport, NormalMap};
use crate::{levels, lobes};

/// Which mip levels to build and store.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LevelSelection {
    /// Levels 0, 1, … stopping before the first level that would have fewer than
    /// [`AUTO_MIN_ELEMENTS`] elements (level 0 is always built).
    Auto,
    /// Exactly levels `0..n`; an error when the map cannot be halved that often.
    Count(u32),
    /// Store levels `min..=max` (finer levels are computed but not stored); `max` is clamped
    /// to the coarsest level the map allows, `min` beyond it is an error. This is what the
    /// renderer passes for the footprints of a scene.
    Range { min: u32, max: u32 },
}

/// The tool name recorded in `builder.name` of every bake (the name of the baker since format
/// 1.0, kept when the baker became this library so that bakes stay byte-identical).
pub const BUILDER_NAME: &str = "pnd-build";

/// The revision of the bake rule, recorded as the `bake_revision` builder parameter of every
/// bake. It is raised whenever a change to the baker changes what it writes for the same map and
/// parameters (the lobes a coarse cell keeps, the errors a level stores, the levels it makes), so
/// that the renderer's cache (`cache::resolve`) re-bakes a file of an older rule instead of
/// serving it: a cache file's name and the parameters it records do not show the rule. Files
/// baked before the parameter existed record none and count as older.
pub const BAKE_REVISION: u32 = 1;

/// `--levels auto` stops where one more level would have fewer elements than this.
pub const AUTO_MIN_ELEMENTS: usize = 64;

/// Most elements a bake may compute (all levels up to the coarsest stored one, stored or
/// not): 2^28 elements are 14 GB, and a bake peaks at about twice its output, so larger bakes
/// would not fit a 24 GiB machine. Checked before anything is allocated.
pub const MAX_ELEMENTS: u64 = 1 << 28;

/// Smallest intrinsic roughness σr a bake accepts. Elements much sharper than this overflow
/// `f32` (their precision 1/σr² and normalisation; bakes fail near 1e-20), and no surface is that
/// smooth: σr = 1e-6 is a lobe of 0.00006°.
pub const MIN_SIGMA_R: f32 = 1e-6;

/// Most worker threads a bake (or a render) starts when asked for a count: more threads than
/// this on a machine with fewer cores only contend (1024 threads take 40× longer on two cores
/// for a small bake, thousands never finish). [`thread_limit`] raises it to the number of cores
/// on larger machines.
pub const MAX_THREADS: usize = 256;

/// The largest thread count accepted: [`MAX_THREADS`], or the number of cores when that is more.
pub fn thread_limit() -> usize {
    MAX_THREADS.max(std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// Bytes of memory a bake holds at its peak (measured: within about 30% above the peak RSS for
/// steps 1 to 0.01): every stored element (52 bytes) with its share of BVH nodes (about 10 bytes
/// at leaf size 8), plus, for level 0, either its tree-building arrays (40 bytes per element,
/// when it is stored) or the whole unstored level (52 bytes per element), plus one temporary
/// coarser level (a quarter of level 0).
pub fn bake_memory(level0: u64, stored: u64, level0_stored: bool) -> u64 {
    let per_level0: u64 = if level0_stored { 40 } else { 52 };
    stored.saturating_mul(62).saturating_add(level0.saturating_mul(per_level0)).saturating_add(level0 / 4 * 52)
}

/// Bake parameters; [`Default`] gives the CLI defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct BakeParams {
    /// Sampling step `h` of level 0, in texels (default 1; 0.5 doubles the density per axis).
    pub step: f32,
    /// Intrinsic roughness σr in projected-normal units (default 0.005).
    pub sigma_r: f32,
    pub levels: LevelSelection,
    /// Maximum elements per BVH leaf (default 8, see `docs/pnd-build.md` for the measurement).
    pub leaf_size: usize,
    /// Edge behaviour of the normal field (default repeat).
    pub wrap: WrapMode,
    /// Green channel convention of the source (default up = OpenGL).
    pub green: GreenAxis,
    /// Worker threads; `None` uses rayon's global pool. The output does not depend on it.
    pub threads: Option<usize>,
    /// Replace NaN/zero normals by +z instead of failing (default true).
    pub repair: bool,
    /// Most lobes a cell of a coarse level keeps (default [`DEFAULT_MAX_LOBES`]); level k
    /// keeps at most `min(max_lobes, 2^k)`. 1 selects the single moment-matched Gaussian per
    /// cell of format 1 (for comparison).
    pub max_lobes: u32,
    /// The L1 error a cell's merges may add to its normal distribution, relative to its weight
    /// (default [`DEFAULT_LOBE_TOLERANCE`]); smaller keeps more lobes.
    pub lobe_tolerance: f32,
}

/// Default [`BakeParams::max_lobes`], chosen by measurement (docs/algorithms.md §2).
pub const DEFAULT_MAX_LOBES: u32 = 16;
/// Default [`BakeParams::lobe_tolerance`], chosen by measurement (docs/algorithms.md §2).
pub const DEFAULT_LOBE_TOLERANCE: f32 = 0.03;
/// Level k's measured error is taken against level `max(0, k − ERROR_STRIDE)` plus that level's
/// own (docs/algorithms.md §2): the reference cells stay small enough to measure.
pub const ERROR_STRIDE: usize = 2;
/// Cells per level whose error is measured, and sample points per cell.
pub const ERROR_CELLS: usize = 48;
pub const ERROR_POINTS: usize = 48;
/// Side, in cells, of the blocks whose normal distributions are compared: the central region of
/// the smallest footprint a level serves under the automatic rule (σ = 2 cells).
pub const ERROR_BLOCK: u32 = 4;

impl Default for BakeParams {
    fn default() -> Self {
        BakeParams {
            step: 1.0,
            sigma_r: 0.005,
            levels: LevelSelection::Auto,
            leaf_size: 8,
            wrap: WrapMode::Repeat,
            green: GreenAxis::Up,
            threads: None,
            repair: true,
            max_lobes: DEFAULT_MAX_LOBES,
            lobe_tolerance: DEFAULT_LOBE_TOLERANCE,
        }
    }
}

/// Receives progress of the bake stages (the CLI draws bars; the library default is silent).
pub trait Progress: Sync {
    /// A stage named `name` starts with `total` units of work.
    fn start(&self, name: &str, total: u64);
    /// `n` more units of the current stage are done.
    fn advance(&self, n: u64);
    /// The current stage is complete.
    fn finish(&self);
}

/// A [`Progress`] that reports nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoProgress;

impl Progress for NoProgress {
    fn start(&self, _: &str, _: u64) {}
    fn advance(&self, _: u64) {}
    fn finish(&self) {}
}

/// Time and counts of a bake.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BakeStats {
    /// Seconds spent building level-0 elements.
    pub element_seconds: f64,
    /// Seconds spent moment matching coarser levels.
    pub level_seconds: f64,
    /// Seconds spent building BVHs and reordering elements.
    pub bvh_seconds: f64,
    /// Elements stored per level, in stored order.
    pub elements_per_level: Vec<u64>,
    /// Elements computed in total (including unstored finer levels).
    pub elements_built: u64,
}

/// A baked mixture, ready for [`pnd_format::write_mixture`].
#[derive(Clone, Debug)]
pub struct Baked {
    pub metadata: Metadata,
    pub elements: Vec<Element>,
    pub nodes: Vec<Node>,
    pub stats: BakeStats,
}

/// What [`bake_file`] did.
#[derive(Clone, Debug)]
pub struct BakeSummary {
    pub load: LoadReport,
    pub stats: BakeStats,
    pub levels: Vec<LevelInfo>,
    pub nodes: u64,
    pub bytes: u64,
    pub seconds: f64,
    pub width: u32,
    pub height: u32,
}

impl BakeSummary {
    /// The one-paragraph summary the CLI prints.
    pub fn paragraph(&self, input: &Path, output: &Path) -> String {
        let per_level: Vec<String> = self.levels.iter().map(|l| format!("L{} {}", l.level, l.elements.count)).collect();
        let total: u64 = self.levels.iter().map(|l| l.elements.count).sum();
        format!(
            "Baked {} ({}x{}, {}) into {}: {} levels ({}), {} elements, {} nodes, {} bytes in {:.2} s \
             ({:.0} elements/s; elements {:.2} s, levels {:.2} s, BVH {:.2} s); {} texels repaired{}.",
            input.display(),
            self.width,
            self.height,
            self.load.encoding,
            output.display(),
            self.levels.len(),
            per_level.join(", "),
            total,
            self.nodes,
            self.bytes,
            self.seconds,
            self.stats.elements_built as f64 / self.seconds.max(1e-9),
            self.stats.element_seconds,
            self.stats.level_seconds,
            self.stats.bvh_seconds,
            self.load.repaired,
            if self.load.inward > 0 { format!(" ({} pointing into the surface)", self.load.inward) } else { String::new() },
        )
    }
}

/// Checks parameters that do not depend on the map.
fn check_params(p: &BakeParams) -> Result<(), BakeError> {
    if !(p.step.is_finite() && p.step > 0.0) {
        return Err(BakeError::param("step", format!("{} must be a positive number of texels", p.step)));
    }
    if p.step > 1024.0 {
        return Err(BakeError::param("step", format!("{} texels exceeds the limit of 1024", p.step)));
    }
    if !(p.sigma_r.is_finite() && p.sigma_r >= MIN_SIGMA_R && p.sigma_r <= 1.0) {
        return Err(BakeError::param("sigma_r", format!("{} must be in [{MIN_SIGMA_R:e}, 1]", p.sigma_r)));
    }
    if p.max_lobes == 0 || p.max_lobes > pnd_format::MAX_LOBES {
        return Err(BakeError::param("max_lobes", format!("{} must be in 1..={}", p.max_lobes, pnd_format::MAX_LOBES)));
    }
    if !(p.lobe_tolerance.is_finite() && p.lobe_tolerance >= 0.0 && p.lobe_tolerance <= 2.0) {
        return Err(BakeError::param("lobe_tolerance", format!("{} must be in [0, 2]", p.lobe_tolerance)));
    }
    if p.leaf_size == 0 || p.leaf_size > 1 << 16 {
        return Err(BakeError::param("leaf_size", format!("{} must be in 1..=65536", p.leaf_size)));
    }
    if p.threads == Some(0) {
        return Err(BakeError::param("threads", "must be at least 1".to_string()));
    }
    if let Some(t) = p.threads
        && t > thread_limit()
    {
        return Err(BakeError::param("threads", format!("{t} is more than the limit of {}", thread_limit())));
    }
    if let LevelSelection::Range { min, max } = p.levels
        && min > max
    {
        return Err(BakeError::param("levels", format!("range {min}..={max} is empty")));
    }
    Ok(())
}

/// Element grids `(cols, rows)` of levels 0, 1, … of a `width × height` map at level-0 step
/// `step` texels, as far as a bake can build them (the last entry is the coarsest level).
pub fn level_grids(width: u32, height: u32, step: f32) -> Vec<(u32, u32)> {
    let g = Grid::for_step(width, height, step);
    grids_from((g.cols, g.rows))
}

/// Grid sizes of levels 0, 1, … as far as the map can be halved (both sides ≥ 2).
fn grids_from(g0: (u32, u32)) -> Vec<(u32, u32)> {
    let mut v = vec![g0];
    while let Some(&(c, r)) = v.last() {
        if c < 2 || r < 2 {
            break;
        }
        v.push(levels::coarser_grid(c, r));
    }
    v
}

/// The `(first stored, last stored)` levels for `sel`.
fn select_levels(sel: LevelSelection, grids: &[(u32, u32)]) -> Result<(u32, u32), BakeError> {
    let coarsest = grids.len() as u32 - 1;
    match sel {
        LevelSelection::Auto => {
            let mut last = 0;
            while last < coarsest
                && (grids[last as usize + 1].0 as usize * grids[last as usize + 1].1 as usize) >= AUTO_MIN_ELEMENTS
            {
                last += 1;
            }
            Ok((0, last))
        }
        LevelSelection::Count(n) => {
            if n == 0 || n > coarsest + 1 {
                return Err(BakeError::param(
                    "levels",
                    format!("{n} levels requested; this map allows 1 to {} at this step", coarsest + 1),
                ));
            }
            Ok((0, n - 1))
        }
        LevelSelection::Range { min, max } => {
            if min > coarsest {
                return Err(BakeError::param(
                    "levels",
                    format!("minimum level {min} exceeds the coarsest possible level {coarsest}"),
                ));
            }
            Ok((min, max.min(coarsest)))
        }
    }
}

/// Bakes `map` into a multi-level mixture with one BVH per level.
///
/// `source_name` and `source_hash` (xxh3-64 of the source file) go into the metadata. The
/// result is identical for any `params.threads`.
pub fn bake(
    map: &NormalMap,
    source_name: &str,
    source_hash: u64,
    params: &BakeParams,
    progress: &dyn Progress,
) -> Result<Baked, BakeError> {
    check_params(params)?;
    match params.threads {
        Some(t) => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .map_err(|source| BakeError::Threads { threads: t, source })?;
            pool.install(|| bake_inner(map, source_name, source_hash, params, progress))
        }
        None => bake_inner(map, source_name, source_hash, params, progress),
    }
}

fn bake_inner(
    map: &NormalMap,
    source_name: &str,
    source_hash: u64,
    params: &BakeParams,
    progress: &dyn Progress,
) -> Result<Baked, BakeError> {
    let map_wrapped;
    let map = if map.wrap == params.wrap {
        map
    } else {
        map_wrapped = map.clone().with_wrap(params.wrap);
        &map_wrapped
    };
    let grid = Grid::for_step(map.width, map.height, params.step);
    if grid.cols < 2 || grid.rows < 2 {
        return Err(BakeError::param(
            "step",
            format!(
                "{} texels leaves a {}x{} grid on a {}x{} map; at least 2x2 is needed",
                params.step, grid.cols, grid.rows, map.width, map.height
            ),
        ));
    }
    let grids = grids_from((grid.cols, grid.rows));
    let (first, last) = select_levels(params.levels, &grids)?;
    // Level k holds at most `lobes_cap(k)` lobes per cell.
    let lobes_cap = |k: u32| if k == 0 { 1 } else { params.max_lobes.min(1u32 << k.min(16)) as u64 };
    let computed: u64 = (0..=last).map(|k| grids[k as usize].0 as u64 * grids[k as usize].1 as u64 * lobes_cap(k)).sum();
    if computed > MAX_ELEMENTS {
        return Err(BakeError::param(
            "step",
            format!(
                "{} texels on a {}x{} map needs {computed} elements; the limit is {MAX_ELEMENTS} (use a larger step)",
                params.step, map.width, map.height
            ),
        ));
    }
    let stored: usize =
        (first..=last).map(|k| (grids[k as usize].0 as u64 * grids[k as usize].1 as u64 * lobes_cap(k)) as usize).sum();
    let needed = bake_memory(grid.len() as u64, stored as u64, first == 0);
    if let Some(available) = crate::memory::available()
        && needed > available
    {
        return Err(BakeError::param(
            "step",
            format!(
                "{} texels on a {}x{} map needs {computed} elements and about {} of memory to bake; {} is available (use a larger step)",
                params.step,
                map.width,
                map.height,
                crate::memory::format_bytes(needed),
                crate::memory::format_bytes(available)
            ),
        ));
    }
    let mut stats = BakeStats::default();

    // Memory plan: stored levels go straight into `elements` (capacity reserved for the most
    // lobes the levels may hold, so no reallocation), already in BVH leaf order. Level 0's tree
    // is built from centroids (u, s(u)) before any element exists, then its elements are
    // constructed in leaf order and reached through the inverse permutation; coarser levels
    // are built in cell order into `window`, which keeps the last `ERROR_STRIDE` levels (the
    // next level is built from the newest, errors are measured against the oldest), and each is
    // gathered into `elements` in leaf order when stored.
    let mut elements: Vec<Element> = Vec::with_capacity(stored);
    let mut nodes: Vec<Node> = Vec::new();
    let mut infos: Vec<LevelInfo> = Vec::new();
    // The levels computed but not stored (all finer than the stored ones), recorded with their
    // grid and measured error and no elements.
    let mut infos_unstored: Vec<LevelInfo> = Vec::new();
    let record_unstored = |k: u32, lobes_max: u32, error: (f64, f64), infos_unstored: &mut Vec<LevelInfo>| {
        let (cols, rows) = grids[k as usize];
        infos_unstored.push(LevelInfo {
            level: k,
            spacing: pnd_format::level_spacing(params.step, k),
            grid: [cols, rows],
            elements: IndexRange { first: 0, count: 0 },
            nodes: IndexRange { first: 0, count: 0 },
            depth: 0,
            lobes_max,
            error_p50: error.0 as f32,
            error_p95: error.1.max(error.0) as f32,
        });
    };
    let bvh_params = |k: u32| {
        let spacing = [grid.spacing[0] * (1u64 << k) as f32, grid.spacing[1] * (1u64 << k) as f32];
        BvhParams {
            leaf_size: params.leaf_size,
            scale: [
                6.0 * spacing[0] / FWHM_PER_SIGMA,
                6.0 * spacing[1] / FWHM_PER_SIGMA,
                8.0 * params.sigma_r,
                8.0 * params.sigma_r,
            ],
        }
    };
    let mut push_level = |k: u32,
                          start: usize,
                          count: usize,
                          lobes_max: u32,
                          error: (f64, f64),
                          tree: &bvh::Bvh,
                          nodes: &mut Vec<Node>,
                          stats: &mut BakeStats| {
        let (cols, rows) = grids[k as usize];
        let node_first = nodes.len() as u64;
        nodes.extend_from_slice(&tree.nodes);
        infos.push(LevelInfo {
            level: k,
            spacing: pnd_format::level_spacing(params.step, k),
            grid: [cols, rows],
            elements: IndexRange { first: start as u64, count: count as u64 },
            nodes: IndexRange { first: node_first, count: tree.nodes.len() as u64 },
            depth: tree.depth,
            lobes_max,
            error_p50: error.0 as f32,
            error_p95: error.1.max(error.0) as f32,
        });
        stats.elements_per_level.push(count as u64);
    };

    let n0 = grid.len();
    stats.elements_built = n0 as u64;
    // Level 0 in grid order (when not stored) or its inverse leaf permutation (when stored).
    let mut prev: Option<Vec<Element>> = None;
    let mut inv0: Option<Vec<u32>> = None;
    if first == 0 {
        let t = Instant::now();
        progress.start("BVH level 0", 1);
        let centroids = (0..n0).into_par_iter().map(|g| {
            let u = grid.point((g % grid.cols as usize) as u32, (g / grid.cols as usize) as u32);
            let s = map.s_at(u);
            [u[0], u[1], s[0], s[1]]
        });
        let mut tree = bvh::build_topology(centroids.collect::<Vec<_>>(), bvh_params(0));
        progress.finish();
        let topo_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        progress.start("level-0 elements", n0 as u64);
        elements.resize(n0, Element::default());
        element::build_level0(map, &grid, params.sigma_r, Some(&tree.order), &mut elements, &|n| progress.advance(n));
        progress.finish();
        stats.element_seconds = t.elapsed().as_secs_f64();
        let t = Instant::now();
        bvh::refit(&mut tree.nodes, &|j| elements[j]);
        let mut inv = vec![0u32; n0];
        for (j, &g) in tree.order.iter().enumerate() {
            inv[g as usize] = j as u32;
        }
        inv0 = Some(inv);
        push_level(0, 0, n0, 1, (0.0, 0.0), &tree, &mut nodes, &mut stats);
        stats.bvh_seconds += topo_s + t.elapsed().as_secs_f64();
    } else {
        let t = Instant::now();
        progress.start("level-0 elements", n0 as u64);
        let mut v = vec![Element::default(); n0];
        element::build_level0(map, &grid, params.sigma_r, None, &mut v, &|n| progress.advance(n));
        progress.finish();
        stats.element_seconds = t.elapsed().as_secs_f64();
        prev = Some(v);
        record_unstored(0, 1, (0.0, 0.0), &mut infos_unstored);
    }

    // Cells per axis of every level, for mapping a coarse cell onto the finer cells it covers.
    let sizes_x: Vec<u32> = grids.iter().map(|g| g.0).collect();
    let sizes_y: Vec<u32> = grids.iter().map(|g| g.1).collect();
    // Levels 1.. kept for building and measuring (oldest first), with their measured
    // (median, 95th percentile) error against level 0.
    let mut window: std::collections::VecDeque<(u32, lobes::CellLobes)> = std::collections::VecDeque::new();
    let mut errors: Vec<(f64, f64)> = vec![(0.0, 0.0)];
    let rule = |k: u32| lobes::LobeRule {
        kmax: lobes_cap(k) as usize,
        eps: params.lobe_tolerance as f64,
        min_var: 2.0 * (params.sigma_r as f64).powi(2),
    };
    for k in 1..=last {
        let (cols, rows) = grids[k as usize - 1];
        let t = Instant::now();
        progress.start(&format!("level {k}"), 1);
        let level0 = match (&prev, &inv0) {
            (Some(v), _) => Some(levels::Fine::Grid(v)),
            (None, Some(inv)) => Some(levels::Fine::Permuted { elements: &elements[..n0], inv }),
            (None, None) => None,
        };
        let cells_of = |m: u32| -> lobes::FineCells<'_> {
            if m == 0 {
                lobes::FineCells::Level0(level0.expect("level 0 is kept while levels 1 to ERROR_STRIDE are built"))
            } else {
                let (_, c) = window.iter().find(|(l, _)| *l == m).expect("the window holds the last levels");
                lobes::FineCells::Lobes(c)
            }
        };
        let fine = cells_of(k - 1);
        let cl = if params.max_lobes == 1 {
            let single = match fine {
                lobes::FineCells::Level0(f) => levels::build_coarser(f, cols, rows),
                lobes::FineCells::Lobes(c) => levels::build_coarser(levels::Fine::Grid(&c.elements), cols, rows),
            };
            lobes::CellLobes::single(single)
        } else {
            lobes::build_coarser_lobes(fine, cols, rows, &rule(k))
        };
        // The measured error: cells of level k against the level-j cells they replace, plus
        // level j's own.
        let j = (k as usize).saturating_sub(ERROR_STRIDE) as u32;
        let reference = cells_of(j);
        let (ck, rk) = grids[k as usize];
        let cols_j = grids[j as usize].0 as usize;
        let block = ERROR_BLOCK.min(ck).min(rk);
        let mut errs: Vec<f64> = lobes::sampled_cells(ck - block + 1, rk - block + 1, ERROR_CELLS)
            .par_iter()
            .map(|&(bi, bj)| {
                let (mut refs, mut test) = (Vec::new(), Vec::new());
                for cy in bj..bj + block {
                    for cx in bi..bi + block {
                        test.extend_from_slice(cl.cell(cy as usize * ck as usize + cx as usize));
                        for y in lobes::covered(cy, k as usize, j as usize, &sizes_y) {
                            for x in lobes::covered(cx, k as usize, j as usize, &sizes_x) {
                                refs.extend_from_slice(reference.cell(y as usize * cols_j + x as usize));
                            }
                        }
                    }
                }
                lobes::mixture_l1(&refs, &test, ERROR_POINTS)
            })
            .collect();
        errs.sort_by(f64::total_cmp);
        let quantile = |p: f64| errs.get(((errs.len().max(1) - 1) as f64 * p).round() as usize).copied().unwrap_or(0.0);
        // The chain bound exceeds 2 on levels that lose most of their shape (single-lobe
        // levels of grooved maps); no relative L1 distance of two normalised mixtures does.
        let (e50, e95) = errors[j as usize];
        errors.push(((quantile(0.5) + e50).min(2.0), (quantile(0.95) + e95).min(2.0)));
        progress.advance(1);
        progress.finish();
        stats.level_seconds += t.elapsed().as_secs_f64();
        stats.elements_built += cl.elements.len() as u64;
        if k < first {
            record_unstored(k, cl.max_lobes(), errors[k as usize], &mut infos_unstored);
        } else {
            let t = Instant::now();
            progress.start(&format!("BVH level {k}"), 1);
            let v = &cl.elements;
            let tree = bvh::build(v, bvh_params(k));
            let start = elements.len();
            elements.resize(start + v.len(), Element::default());
            elements[start..].par_iter_mut().zip(tree.order.par_iter()).for_each(|(e, &g)| *e = v[g as usize]);
            push_level(k, start, v.len(), cl.max_lobes(), errors[k as usize], &tree, &mut nodes, &mut stats);
            progress.advance(1);
            progress.finish();
            stats.bvh_seconds += t.elapsed().as_secs_f64();
        }
        window.push_back((k, cl));
        while window.len() > ERROR_STRIDE {
            window.pop_front();
        }
        if k as usize >= ERROR_STRIDE {
            // Level 0 is no longer a reference nor a source.
            prev = None;
            inv0 = None;
        }
    }
    drop(prev);

    let metadata = Metadata {
        source: SourceInfo { name: source_name.to_string(), hash: source_hash, width: map.width, height: map.height },
        step: params.step,
        sigma_r: params.sigma_r,
        sigma_h: params.step / FWHM_PER_SIGMA,
        green: params.green,
        wrap: params.wrap,
        builder: BuilderInfo {
            name: BUILDER_NAME.to_string(),
            version: env!("CARGO_PKG_VERSION").to_string(),
            params: builder_params(params, first, last),
        },
        levels: infos_unstored.into_iter().chain(infos).collect(),
    };
    Ok(Baked { metadata, elements, nodes, stats })
}

/// The parameters recorded in the file, in a fixed order; thread count is left out so the file
/// does not depend on it.
fn builder_params(p: &BakeParams, first: u32, last: u32) -> Vec<(String, String)> {
    let levels = match p.levels {
        LevelSelection::Auto => "auto".to_string(),
        LevelSelection::Count(n) => n.to_string(),
        LevelSelection::Range { min, max } => format!("{min}..={max}"),
    };
    vec![
        ("step".into(), p.step.to_string()),
        ("sigma_r".into(), p.sigma_r.to_string()),
        ("levels".into(), levels),
        ("stored_levels".into(), format!("{first}..={last}")),
        ("leaf_size".into(), p.leaf_size.to_string()),
        ("wrap".into(), p.wrap.name().to_string()),
        ("green".into(), p.green.name().to_string()),
        ("repair".into(), p.repair.to_string()),
        ("max_lobes".into(), p.max_lobes.to_string()),
        ("lobe_tolerance".into(), p.lobe_tolerance.to_string()),
        ("bake_revision".into(), BAKE_REVISION.to_string()),
    ]
}

/// Loads `input`, bakes it and writes `output` atomically (nothing is left behind on error). An
/// `output` that is `input` itself, or an existing non-regular file, is refused before any work.
pub fn bake_file(
    input: &Path,
    output: &Path,
    params: &BakeParams,
    write: &WriteOptions,
    progress: &dyn Progress,
) -> Result<BakeSummary, BakeError> {
    let t = Instant::now();
    check_params(params)?;
    pnd_format::atomic::check_target(output, &[input])?;
    let (map, load) = NormalMap::load(input, &LoadOptions { green: params.green, repair: params.repair })?;
    let name = input.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let baked = bake(&map, &name, load.hash, params, progress).map_err(|e| match e {
        BakeError::Param { name, reason } => BakeError::ParamFor { path: input.to_path_buf(), name, reason },
        other => other,
    })?;
    drop(map);
    progress.start("write", 1);
    let bytes = pnd_format::write_mixture_protecting(output, &[input], &baked.metadata, &baked.elements, &baked.nodes, write)?;
    progress.finish();
    Ok(BakeSummary {
        load,
        stats: baked.stats,
        nodes: baked.nodes.len() as u64,
        levels: baked.metadata.levels,
        bytes,
        seconds: t.elapsed().as_secs_f64(),
        width: baked.metadata.source.width,
        height: baked.metadata.source.height,
    })
}
