//! Queries on mixtures baked by `pnd-build` from `gen` maps: normalization at every level and
//! agreement with the brute-force P-NDF of the bilinear normal field.

mod common;

use common::brute::brute_force;
use common::integral;
use glam::Vec2;
use pnd_bake::generate::{Kind, generate};
use pnd_bake::{BakeParams, Baked, LevelSelection, NoProgress, NormalMap, bake};
use pnd_query::{Footprint, LevelChoice, MixtureView, QueryOptions};

const W: u32 = 64;

fn map(kind: Kind) -> NormalMap {
    let g = generate(kind, W, 3);
    NormalMap::from_fn(W, W, |c, r| g.normals[(r * W + c) as usize])
}

fn baked(m: &NormalMap, sigma_r: f32, step: f32) -> Baked {
    let params = BakeParams { sigma_r, step, levels: LevelSelection::Auto, ..BakeParams::default() };
    bake(m, "gen.png", 0, &params, &NoProgress).expect("bake")
}

#[test]
fn pndf_integrates_to_one_at_every_level_including_edges() {
    let m = map(Kind::Bumps);
    let b = baked(&m, 0.02, 1.0);
    let v = MixtureView::from_parts(&b.metadata, &b.elements, &b.nodes).expect("view");
    assert!(v.levels().len() >= 3, "expected several levels, got {}", v.levels().len());
    for level in v.levels() {
        for sigma in [0.25f32, 2.0, 16.0, 256.0] {
            for c in [[0.5f32, 0.5], [0.0, 0.999]] {
                let fp = Footprint::isotropic_texels(Vec2::from(c), sigma, W, W);
                let q = v.query(&fp, &QueryOptions { level: LevelChoice::Forced(level.level), ..Default::default() }).expect("q");
                for (name, d) in [("tree", &q as &dyn pnd_query::FootprintPndf), ("list", &q.footprint_ndf())] {
                    let integral = integral(d, 0.9, 100);
                    assert!((integral - 1.0).abs() < 0.02, "{name}: level {} σ = {sigma} at {c:?}: ∫D = {integral}", level.level);
                }
            }
        }
    }
}

/// Relative L1 error Σ|D_P − D_ref| / Σ D_ref over the s-grid.
fn l1_error(v: &MixtureView<'_>, level: u32, reference: &[f64], center: [f32; 2], sigma: f32, r: f32, n: usize) -> f64 {
    let fp = Footprint::isotropic_texels(Vec2::from(center), sigma, W, W);
    let q = v.query(&fp, &QueryOptions { level: LevelChoice::Forced(level), ..Default::default() }).expect("q");
    common::brute::relative_l1_error(|s| q.eval(s), reference, r, n)
}

#[test]
fn level0_pndf_matches_brute_force_within_ten_percent() {
    // Measured (64² maps, σr = 0.02, relative L1 per level 0, 1, 2, 3; docs/algorithms.md §4):
    // bumps at step 1 stay under 3% at level 0; scratches need step 0.5 (26% at step 1, σ = 2).
    let (r, n, sigma_r) = (0.6f32, 120usize, 0.02f32);
    for (kind, step) in [(Kind::Bumps, 1.0), (Kind::Scratches, 0.5)] {
        let m = map(kind);
        let b = baked(&m, sigma_r, step);
        let v = MixtureView::from_parts(&b.metadata, &b.elements, &b.nodes).expect("view");
        for (sigma, c) in [(2.0f32, [0.3f32, 0.6f32]), (8.0, [0.02, 0.5]), (32.0, [0.7, 0.1])] {
            let reference = brute_force(&m, W, c, sigma, sigma_r, r, n);
            let fp = Footprint::isotropic_texels(Vec2::from(c), sigma, W, W);
            let auto = v.query(&fp, &QueryOptions::default()).expect("q").level();
            let e0 = l1_error(&v, 0, &reference, c, sigma, r, n);
            let ea = l1_error(&v, auto, &reference, c, sigma, r, n);
            println!("{kind:?} step {step} σ = {sigma} texels: L1 error level 0 {e0:.3}, auto level {auto} {ea:.3}");
            assert!(e0 < 0.10, "{kind:?} σ = {sigma}: level-0 error {e0:.3}");
            if kind == Kind::Bumps {
                assert!(ea < 0.10, "bumps σ = {sigma}: auto level {auto} error {ea:.3}");
            }
        }
    }
}

#[test]
fn bvh_pruning_drops_no_element_contribution_at_coarse_levels() {
    // The node disc test in u and the footprint-dependent s-test must keep every element whose
    // truncated conditional reaches s, at every level (merged elements have full Pu and J).
    let m = map(Kind::Scratches);
    let b = baked(&m, 0.02, 1.0);
    let v = MixtureView::from_parts(&b.metadata, &b.elements, &b.nodes).expect("view");
    let mut rng = common::Uniforms::new(17);
    let mut checked = 0;
    for level in v.levels() {
        let opts = QueryOptions { level: LevelChoice::Forced(level.level), ..Default::default() };
        for _ in 0..12 {
            let c = Vec2::new(rng.next() * 1.2 - 0.1, rng.next() * 1.2 - 0.1);
            let sx = level.spacing * (0.3 + 4.0 * rng.next());
            let fp = Footprint::anisotropic_texels(c, sx, 0.4 * sx, 3.0 * rng.next(), W, W);
            let q = v.query(&fp, &opts).expect("q");
            for _ in 0..8 {
                let Some((s, _)) = q.sample(rng.next(), rng.next(), rng.next()) else { continue };
                let (fast, full) = (q.eval(s), q.eval_exhaustive(s));
                assert!((fast - full).abs() <= 1e-5 * full, "level {}: BVH {fast} vs exhaustive {full}", level.level);
                checked += 1;
            }
        }
    }
    assert!(checked > 200, "{checked}");
}

/// Elements evaluated per `eval` at normals drawn by `sample`, footprints of `sigma` texels
/// centred uniformly.
fn elements_per_query(v: &MixtureView<'_>, w: u32, sigma: f32, level: LevelChoice, max_error: f32) -> (u32, f64) {
    let mut rng = common::Uniforms::new(5);
    let mut stats = pnd_query::QueryStats::default();
    let (mut n, mut lvl) = (0u32, 0u32);
    while n < 300 {
        let fp = Footprint::isotropic_texels(Vec2::new(rng.next(), rng.next()), sigma, w, w);
        let q = v.query(&fp, &QueryOptions { level, max_error, ..Default::default() }).expect("q");
        lvl = q.level();
        if let Some((s, _)) = q.sample(rng.next(), rng.next(), rng.next()) {
            q.eval_with_stats(s, &mut stats);
            n += 1;
        }
    }
    (lvl, stats.elements_evaluated as f64 / n as f64)
}

#[test]
fn auto_level_elements_per_query_grow_at_most_4x_from_1_to_16_texels_with_single_lobe_cells() {
    // Issue 4's cost bound, on a 256² map (levels 0–5) at the default σr = 0.005. From S = 1
    // (level 0, σ = 1 spacing) to S = 16 (level 3, σ = 2 spacings) the u-disc of kept elements,
    // π R_U² (σ² + σh²)/h² in elements, grows 3.5×; node boxes that are not pruned add partial
    // leaves at the disc's rim, about as many at every level. Before the disc and β node tests
    // and the coarse-level BVH normalisation the 2048² map grew 4.1× to S = 16.
    const BW: u32 = 256;
    let g = generate(Kind::Bumps, BW, 1);
    let m = NormalMap::from_fn(BW, BW, |c, r| g.normals[(r * BW + c) as usize]);
    // Single-lobe levels (`max_lobes: 1`, format 1's): one element per cell, so the disc of
    // cells alone sets the cost.
    let b = bake(&m, "bumps.png", 0, &BakeParams { max_lobes: 1, ..BakeParams::default() }, &NoProgress).expect("bake");
    let v = MixtureView::from_parts(&b.metadata, &b.elements, &b.nodes).expect("view");
    // Format 1 chose its single-lobe levels by spacing alone (no measured errors).
    let inf = f32::INFINITY;
    let (l1, e1) = elements_per_query(&v, BW, 1.0, LevelChoice::Auto, inf);
    let (l16, e16) = elements_per_query(&v, BW, 16.0, LevelChoice::Auto, inf);
    let (_, e16_l0) = elements_per_query(&v, BW, 16.0, LevelChoice::Forced(0), inf);
    println!("single lobe: S = 1: level {l1}, {e1:.1} elements; S = 16: level {l16}, {e16:.1} (level 0: {e16_l0:.1})");
    assert_eq!((l1, l16), (0, 3));
    assert!(e16 <= 4.0 * e1, "elements/query grew {:.2}× from S = 1 to 16", e16 / e1);
    assert!(e16_l0 > 4.0 * e1, "level 0 forced should grow faster: {e16_l0:.1} vs {e1:.1}");
    // Multi-lobe cells hold more lobes the coarser the level (up to 2^k): they cost more than
    // one lobe per cell, still far less than level 0 (measured 301 against 534 here).
    let b = bake(&m, "bumps.png", 0, &BakeParams::default(), &NoProgress).expect("bake");
    let v = MixtureView::from_parts(&b.metadata, &b.elements, &b.nodes).expect("view");
    let (lm, em) = elements_per_query(&v, BW, 16.0, LevelChoice::Auto, pnd_query::DEFAULT_MAX_ERROR);
    println!("multi-lobe: S = 16: level {lm}, {em:.1} elements");
    assert!(lm >= 1 && em < 0.75 * e16_l0, "multi-lobe level {lm}: {em:.1} elements against level 0's {e16_l0:.1}");
}

#[test]
fn multi_lobe_levels_keep_a_grooved_map_accurate_where_single_lobe_levels_fail() {
    // Scratches: a single moment-matched Gaussian per coarse cell merges a groove's two walls
    // into one lobe between them. At σ = 8 texels the automatic rule reads level 3 (step 0.5,
    // spacing 4); with multi-lobe cells it stays near level 0's own error against brute force.
    let (r, n, sigma_r) = (0.6f32, 120usize, 0.02f32);
    let (sigma, c) = (8.0f32, [0.02f32, 0.5f32]);
    let fp = Footprint::isotropic_texels(Vec2::from(c), sigma, W, W);
    let m = map(Kind::Scratches);
    let reference = brute_force(&m, W, c, sigma, sigma_r, r, n);
    let by_spacing = QueryOptions { max_error: f32::INFINITY, ..QueryOptions::default() };
    let mut err = Vec::new();
    for lobes in [1u32, pnd_bake::DEFAULT_MAX_LOBES] {
        let params = BakeParams { sigma_r, step: 0.5, max_lobes: lobes, ..BakeParams::default() };
        let b = bake(&m, "gen.png", 0, &params, &NoProgress).expect("bake");
        let v = MixtureView::from_parts(&b.metadata, &b.elements, &b.nodes).expect("view");
        let level = v.query(&fp, &by_spacing).expect("q").level();
        assert_eq!(level, 3);
        err.push((l1_error(&v, level, &reference, c, sigma, r, n), l1_error(&v, 0, &reference, c, sigma, r, n)));
    }
    let ((single, _), (multi, level0)) = (err[0], err[1]);
    println!("scratches σ = 8, level 3: single lobe {single:.3}, multi-lobe {multi:.3}, level 0 {level0:.3}");
    assert!(multi < 0.10 && multi < 1.5 * level0.max(0.05), "multi-lobe error {multi:.3} (level 0 {level0:.3})");
    assert!(single > 2.0 * multi, "single-lobe {single:.3} vs multi-lobe {multi:.3}");
}

#[test]
fn the_exported_level_rule_is_the_level_the_query_reads() {
    // A renderer bakes the levels `level_for_footprint` names; the query must then read exactly
    // that level (or the coarsest stored one), for every footprint size and level bias.
    const BW: u32 = 256;
    let g = generate(Kind::Bumps, BW, 2);
    let m = NormalMap::from_fn(BW, BW, |c, r| g.normals[(r * BW + c) as usize]);
    for step in [1.0f32, 0.5] {
        let params = BakeParams { step, ..BakeParams::default() };
        let b = bake(&m, "bumps.png", 0, &params, &NoProgress).expect("bake");
        let v = MixtureView::from_parts(&b.metadata, &b.elements, &b.nodes).expect("view");
        let coarsest = v.levels().last().expect("levels").level;
        let mut seen = std::collections::BTreeSet::new();
        for i in 0..160 {
            // Footprints from 0.05 to about 400 texels, some exactly on the rule's boundaries.
            let sigma = if i % 4 == 0 { step * 2.0f32.powi(i / 8) * pnd_query::LEVEL_C } else { 0.05 * 1.06f32.powi(i) };
            for bias in [-1.0f32, 0.0, 0.5, 1.0] {
                let fp = Footprint::isotropic_texels(Vec2::new(0.3, 0.6), sigma, BW, BW);
                // By spacing alone (no error bound): the rule a renderer bakes for.
                let opts = QueryOptions { level_bias: bias, max_error: f32::INFINITY, ..QueryOptions::default() };
                let read = v.query(&fp, &opts).expect("query").level();
                // The footprint's smaller standard deviation as the query computes it.
                let tex = pnd_format::Sym2::from_array(fp.cov).uv_to_texels(BW as f32, BW as f32);
                let sigma_min = tex.eigenvalues().0.max(0.0).sqrt();
                let rule = pnd_query::level_for_footprint(sigma_min, step, bias).min(coarsest);
                assert_eq!(rule, read, "step {step}, σ = {sigma} texels, bias {bias}");
                seen.insert(read);
            }
        }
        assert_eq!(seen.len() as u32, coarsest + 1, "every level read at step {step}");
    }
}

#[test]
fn a_shared_view_owns_its_mixture_and_answers_like_a_borrowed_one() {
    let m = map(Kind::Scratches);
    let b = baked(&m, 0.02, 1.0);
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("s.pnd");
    pnd_format::write_mixture(&path, &b.metadata, &b.elements, &b.nodes, &pnd_format::WriteOptions::default()).expect("write");
    let mixture = std::sync::Arc::new(pnd_format::Mixture::open(&path).expect("open"));
    let shared = MixtureView::shared(std::sync::Arc::clone(&mixture)).expect("shared view");
    let fps: Vec<Footprint> =
        (0..20).map(|i| Footprint::isotropic_texels(Vec2::new(0.05 * i as f32, 0.3), 0.5 + i as f32, W, W)).collect();
    let expected: Vec<(u32, f32, f32)> = {
        let borrowed = MixtureView::from_mixture(&mixture).expect("view");
        fps.iter()
            .map(|fp| {
                let q = borrowed.query(fp, &QueryOptions::default()).expect("q");
                (q.level(), q.total_weight(), q.eval(Vec2::new(0.01, -0.02)))
            })
            .collect()
    };
    drop(mixture);
    // The view is 'static and Send: it outlives every other handle of the mixture.
    let got = std::thread::spawn(move || {
        fps.iter()
            .map(|fp| {
                let q = shared.query(fp, &QueryOptions::default()).expect("q");
                (q.level(), q.total_weight(), q.eval(Vec2::new(0.01, -0.02)))
            })
            .collect::<Vec<_>>()
    })
    .join()
    .expect("thread");
    assert_eq!(got, expected);
}
