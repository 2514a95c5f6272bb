//! The stability group, at the query level: error against `D_ref` at footprints below one texel
//! and at grazing incidence (footprint stretched by `1/cos θ` along one axis), the elements each
//! query evaluates there, and the count of non-finite values returned by `eval`, `pdf` and
//! `sample`.

use glam::Vec2;
use pnd_query::QueryOptions;
use serde::Serialize;

use crate::config::Config;
use crate::error::BenchError;
use crate::queries::{Prepared, QueryMethod, eval_on_grid, kind_name, methods, reference_for, time_method, uniform, workload};
use rand_core::SeedableRng;

/// One row of the stability table.
#[derive(Clone, Debug, Serialize)]
pub struct StabilityRow {
    pub kind: String,
    /// `subtexel` (param = footprint σ in texels) or `grazing` (param = incidence angle, degrees).
    pub test: String,
    pub param: f32,
    pub method: String,
    pub rel_l1: f64,
    pub elements_per_query: f64,
    /// Non-finite values among every eval, pdf and sample of this cell (must be 0).
    pub nonfinite: u64,
    /// Values checked for finiteness.
    pub checked: u64,
}

/// Counts non-finite results of `samples` draws (s and pdf) and of eval/pdf at the drawn points.
fn nonfinite_samples(
    view: &pnd_query::MixtureView<'_>,
    f: &pnd_query::Footprint,
    opts: &QueryOptions,
    seed: u64,
    samples: usize,
) -> Result<(u64, u64), BenchError> {
    let q = view.query(f, opts)?;
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let (mut bad, mut checked) = (0u64, 0u64);
    for _ in 0..samples {
        if let Some((s, pdf)) = q.sample(uniform(&mut rng), uniform(&mut rng), uniform(&mut rng)) {
            for v in [s.x, s.y, pdf, q.eval(s), q.pdf(s)] {
                checked += 1;
                bad += u64::from(!v.is_finite());
            }
        }
    }
    let z = q.total_weight();
    checked += 1;
    bad += u64::from(!z.is_finite());
    Ok((bad, checked))
}

pub fn run(cfg: &Config, log: &mut dyn FnMut(&str)) -> Result<Vec<StabilityRow>, BenchError> {
    let chosen: Vec<QueryMethod> = methods()
        .into_iter()
        .filter(|m| matches!(m, QueryMethod::Bvh(n, _) if *n == "level 0 + BVH" || *n == "auto level bias +1"))
        .collect();
    let mut rows = Vec::new();
    for &kind in &cfg.kinds {
        let prep = Prepared::new(kind, cfg.map_size, cfg.seed)?;
        let view = prep.view()?;
        let lattice = prep.lattice(&view)?;
        let mut cases: Vec<(&str, f32, [f32; 3])> = cfg.subtexel.iter().map(|&s| ("subtexel", s, [s, s, 0.0])).collect();
        for &deg in &cfg.grazing {
            let stretch = 1.0 / deg.to_radians().cos();
            cases.push(("grazing", deg, [cfg.grazing_sigma, cfg.grazing_sigma * stretch, 0.3]));
        }
        for (test, param, sigma) in cases {
            let work = workload(&view, sigma, 200, cfg.seed ^ param.to_bits() as u64)?;
            let refs: Vec<_> = work
                .iter()
                .take(if test == "subtexel" { cfg.stability_footprints } else { cfg.error_footprints })
                .map(|(f, _)| (f, reference_for(&prep.map, f, cfg.s_side)))
                .collect();
            for m in &chosen {
                let QueryMethod::Bvh(_, opts) = m else { continue };
                let t = time_method(&view, &lattice, m, &work, f64::INFINITY)?;
                let (mut err, mut bad, mut checked) = (0.0, 0u64, 0u64);
                for (k, (f, (_, g, d_ref))) in refs.iter().enumerate() {
                    let d = eval_on_grid(&view, &lattice, m, f, g)?;
                    checked += d.len() as u64;
                    bad += d.iter().filter(|v| !v.is_finite()).count() as u64;
                    err += render::metrics::relative_l1(&d, d_ref);
                    let (b, c) = nonfinite_samples(&view, f, opts, cfg.seed + k as u64, 256)?;
                    bad += b;
                    checked += c;
                }
                for (f, s) in &work {
                    let q = view.query(f, opts)?;
                    let v = q.eval(Vec2::new(s.x, s.y));
                    checked += 1;
                    bad += u64::from(!v.is_finite());
                }
                rows.push(StabilityRow {
                    kind: kind_name(kind),
                    test: test.to_string(),
                    param,
                    method: m.name().to_string(),
                    rel_l1: err / refs.len().max(1) as f64,
                    elements_per_query: t.elements_per_query,
                    nonfinite: bad,
                    checked,
                });
            }
        }
        log(&format!("stability: {} done", kind_name(kind)));
    }
    Ok(rows)
}
