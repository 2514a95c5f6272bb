//! The coarse levels' cost against their accuracy at a large footprint (docs/results.md §2): for
//! each `gen` kind and σr of the query group, the elements evaluated per query and the relative
//! L1 error against the brute-force reference at σ = `SIGMA` texels, for every level from 3 up
//! forced and for the automatic choice, on bakes with different lobe limits and tolerances.
//! Element counts and errors are machine-independent (fixed seeds).
//!
//!     cargo run --release -p pnd-bench --example level_frontier [-- SIZE SIGMA]
//!
//! Defaults: 512² maps (the `--quick` query group's) and σ = 64 texels; the footprints, the
//! comparison grids and the references are those of `pnd-bench queries --quick` (2 error
//! footprints, 28 points per axis at σr 0.02, scaled up at smaller σr).

use pnd_bake::generate::Kind;
use pnd_bake::{BakeParams, NoProgress, bake};
use pnd_bench::queries::{
    Prepared, QUERY_SIGMA_RS, QueryMethod, eval_on_grid, kind_name, normal_map, reference_at, time_method, workload,
};
use pnd_query::{LevelChoice, QueryOptions};
use render::metrics::relative_l1;

/// `(max_lobes, lobe_tolerance)` of the bakes compared; the first is the default.
const VARIANTS: [(u32, f32); 4] = [(16, 0.03), (8, 0.03), (4, 0.03), (16, 0.1)];
const ERROR_FOOTPRINTS: usize = 2;
const COUNT_QUERIES: usize = 24;
const S_SIDE: usize = 28;
const LEVEL_NAMES: [&str; 8] = ["level 0", "level 1", "level 2", "level 3", "level 4", "level 5", "level 6", "level 7"];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let size: u32 = args.get(1).map_or(Ok(512), |s| s.parse())?;
    let sigma: f32 = args.get(2).map_or(Ok(64.0), |s| s.parse())?;
    println!("kind,sigma_r,max_lobes,lobe_tolerance,method,level,elements_per_query,rel_l1,elements_at_sigma1");
    for kind in [Kind::Scratches, Kind::Brushed, Kind::Flakes, Kind::Bumps] {
        let map = normal_map(kind, size, 1);
        for &sigma_r in &QUERY_SIGMA_RS {
            // The footprints and references come from the default bake, shared by the variants.
            let mut refs = Vec::new();
            let mut work = Vec::new();
            for (vi, &(max_lobes, lobe_tolerance)) in VARIANTS.iter().enumerate() {
                let params = BakeParams { sigma_r, max_lobes, lobe_tolerance, ..BakeParams::default() };
                let baked = bake(&map, &format!("{}.png", kind_name(kind)), 0, &params, &NoProgress)?;
                let prep = Prepared { kind, map: map.clone(), baked, bake_seconds: 0.0, sigma_r };
                let view = prep.view()?;
                let lattice = prep.lattice(&view)?;
                if vi == 0 {
                    work = workload(&view, [sigma, sigma, 0.0], COUNT_QUERIES.max(ERROR_FOOTPRINTS), sigma.to_bits() as u64)?;
                    refs = work
                        .iter()
                        .take(ERROR_FOOTPRINTS)
                        .map(|(f, _)| (*f, reference_at(&prep.map, f, S_SIDE, sigma_r)))
                        .collect();
                }
                let small = workload(&view, [1.0, 1.0, 0.0], COUNT_QUERIES, 1)?;
                let auto = QueryMethod::Bvh("automatic", QueryOptions::default());
                let at_one = time_method(&view, &lattice, &auto, &small, f64::INFINITY)?.elements_per_query;
                let levels = view.levels().len().min(LEVEL_NAMES.len());
                let mut methods = vec![auto];
                for (k, &name) in LEVEL_NAMES.iter().enumerate().take(levels).skip(3) {
                    let options = QueryOptions { level: LevelChoice::Forced(k as u32), ..QueryOptions::default() };
                    methods.push(QueryMethod::Bvh(name, options));
                }
                for m in &methods {
                    let counted = time_method(&view, &lattice, m, &work[..COUNT_QUERIES.min(work.len())], f64::INFINITY)?;
                    let mut err = 0.0;
                    for (f, (_, grid, d_ref)) in &refs {
                        err += relative_l1(&eval_on_grid(&view, &lattice, m, f, grid)?, d_ref);
                    }
                    println!(
                        "{},{sigma_r},{max_lobes},{lobe_tolerance},{},{:.2},{:.1},{:.4},{at_one:.1}",
                        kind_name(kind),
                        m.name(),
                        counted.level,
                        counted.elements_per_query,
                        err / refs.len().max(1) as f64
                    );
                }
            }
        }
    }
    Ok(())
}
