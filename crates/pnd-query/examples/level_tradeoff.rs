//! Accuracy against cost of the mip levels: for 64² `gen` maps (σr = 0.02) prints, per level,
//! the mean conditional s-variance relative to σr², and for footprints of 2, 8 and 32 texels the
//! relative L1 error against the brute-force P-NDF of every level and of the automatic level,
//! with the elements evaluated per `eval` at normals drawn by `sample`.
//!
//! `cargo run --release -p pnd-query --example level_tradeoff`

#[path = "../tests/common/brute.rs"]
mod brute;

use glam::Vec2;
use pnd_bake::generate::{Kind, generate};
use pnd_bake::{BakeParams, LevelSelection, NoProgress, NormalMap, bake};
use pnd_query::{Footprint, LevelChoice, MixtureView, QueryOptions, QueryStats};

const W: u32 = 64;

fn main() {
    if std::env::args().nth(1).as_deref() == Some("big") {
        big();
        return;
    }
    if let Some(path) = std::env::args().nth(1) {
        // With a .pnd argument: only its per-level mean conditional variance.
        let m = pnd_format::Mixture::open(&path).expect("open");
        let v = MixtureView::from_mixture(&m).expect("view");
        let sr2 = (m.metadata().sigma_r as f64).powi(2);
        for l in v.levels() {
            println!("L{} spacing {}: mean 1/τ / σr² {:.2}", l.level, l.spacing, l.mean_conditional_variance() / sr2);
        }
        return;
    }
    let (r, n, sigma_r) = (0.6f32, 120usize, 0.02f32);
    for (kind, step) in [(Kind::Bumps, 1.0f32), (Kind::Scratches, 1.0), (Kind::Scratches, 0.5)] {
        let g = generate(kind, W, 3);
        let m = NormalMap::from_fn(W, W, |c, r| g.normals[(r * W + c) as usize]);
        let params = BakeParams { sigma_r, step, levels: LevelSelection::Auto, ..BakeParams::default() };
        let b = bake(&m, "gen.png", 0, &params, &NoProgress).expect("bake");
        let v = MixtureView::from_parts(&b.metadata, &b.elements, &b.nodes).expect("view");
        let stats: Vec<String> = v
            .levels()
            .iter()
            .map(|l| format!("L{} {:.2}", l.level, l.mean_conditional_variance() / (sigma_r as f64).powi(2)))
            .collect();
        println!("{kind:?} step {step}: mean 1/τ / σr² per level: {}", stats.join(", "));
        for (sigma, c) in [(2.0f32, [0.3f32, 0.6f32]), (8.0, [0.02, 0.5]), (32.0, [0.7, 0.1])] {
            let reference = brute::brute_force(&m, W, c, sigma, sigma_r, r, n);
            let fp = Footprint::isotropic_texels(Vec2::from(c), sigma, W, W);
            let mut errs = Vec::new();
            for l in v.levels() {
                let (_, e) = l1(&v, &fp, LevelChoice::Forced(l.level), &reference, r, n);
                errs.push(format!("{e:.3}"));
            }
            let mut rules = Vec::new();
            for (name, level) in [
                ("auto", LevelChoice::Auto),
                ("blur≤1", LevelChoice::AutoMaxBlur(1.0)),
                ("blur≤2", LevelChoice::AutoMaxBlur(2.0)),
                ("blur≤4", LevelChoice::AutoMaxBlur(4.0)),
            ] {
                let (k, e) = l1(&v, &fp, level, &reference, r, n);
                rules.push(format!("{name} L{k} {e:.3} ({:.0} el)", elements_per_eval(&v, &fp, level)));
            }
            println!("  σ = {sigma:>4}: L1 error per level [{}]; {}", errs.join(" "), rules.join(", "));
        }
    }
}

/// Relative L1 error of `level` against `reference` on the n×n s-grid over [−r, r]².
fn l1(v: &MixtureView<'_>, fp: &Footprint, level: LevelChoice, reference: &[f64], r: f32, n: usize) -> (u32, f64) {
    let q = v.query(fp, &QueryOptions { level, ..Default::default() }).expect("q");
    (q.level(), brute::relative_l1_error(|s| q.eval(s), reference, r, n))
}

/// The same errors on a 2048² map at the default σr = 0.005 (the cost benchmark's map), per
/// `gen` kind given as the second argument (bumps by default), for S = 16 and 64 texels.
fn big() {
    const BW: u32 = 2048;
    let kind = match std::env::args().nth(2).as_deref() {
        Some("scratches") => Kind::Scratches,
        _ => Kind::Bumps,
    };
    let g = generate(kind, BW, 1);
    let m = NormalMap::from_fn(BW, BW, |c, r| g.normals[(r * BW + c) as usize]);
    let b = bake(&m, "gen.png", 0, &BakeParams::default(), &NoProgress).expect("bake");
    let v = MixtureView::from_parts(&b.metadata, &b.elements, &b.nodes).expect("view");
    let (r, n) = (0.6f32, 240usize);
    for (sigma, c, levels) in [(16.0f32, [0.3f32, 0.6f32], 0..6u32), (64.0, [0.7, 0.1], 1..8)] {
        let reference = brute::brute_force(&m, BW, c, sigma, 0.005, r, n);
        let fp = Footprint::isotropic_texels(Vec2::from(c), sigma, BW, BW);
        let errs: Vec<String> = levels
            .map(|k| {
                let (_, e) = l1(&v, &fp, LevelChoice::Forced(k), &reference, r, n);
                format!("L{k} {e:.3}")
            })
            .collect();
        let rules: Vec<String> =
            [("auto", LevelChoice::Auto), ("blur≤2", LevelChoice::AutoMaxBlur(2.0)), ("blur≤4", LevelChoice::AutoMaxBlur(4.0))]
                .iter()
                .map(|&(name, level)| {
                    let (k, e) = l1(&v, &fp, level, &reference, r, n);
                    format!("{name} L{k} {e:.3} ({:.0} el)", elements_per_eval(&v, &fp, level))
                })
                .collect();
        println!("{kind:?} 2048² S = {sigma}: {}; {}", errs.join(", "), rules.join(", "));
    }
}

/// Elements evaluated per `eval` at 400 normals drawn by `sample` under `fp`.
fn elements_per_eval(v: &MixtureView<'_>, fp: &Footprint, level: LevelChoice) -> f64 {
    let q = v.query(fp, &QueryOptions { level, ..Default::default() }).expect("q");
    let mut st = QueryStats::default();
    let mut k = 0u32;
    for i in 0..400u32 {
        let u = |a: u32| ((a.wrapping_mul(2_654_435_761) >> 8) as f32) / 16_777_216.0;
        if let Some((s, _)) = q.sample(u(3 * i + 1), u(3 * i + 2), u(3 * i + 3)) {
            q.eval_with_stats(s, &mut st);
            k += 1;
        }
    }
    st.elements_evaluated as f64 / k.max(1) as f64
}
