//! Queries on mixtures baked by `pnd-build` from `gen` maps: normalization at every level and
//! agreement with the brute-force P-NDF of the bilinear normal field.

mod common;

use common::integrate;
use glam::Vec2;
use pnd_build::generate::{Kind, generate};
use pnd_build::{BakeParams, Baked, LevelSelection, NoProgress, NormalMap, bake};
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
                let integral = integrate([0.0, 0.0], 0.9, 100, |s| q.eval(Vec2::from(s)));
                assert!((integral - 1.0).abs() < 0.02, "level {} σ = {sigma} at {c:?}: ∫D = {integral}", level.level);
            }
        }
    }
}

/// Brute-force P-NDF `D_ref(s) = ∫ Gp(u) Gr(n(u) − s) du` on an n×n s-grid over [−r, r]²:
/// the bilinear field is sampled every ¼ texel over ±4σ of the footprint, each sample's normal
/// splatted (bilinearly) with weight Gp(u) du, and the histogram convolved with the Gaussian Gr.
fn brute_force(m: &NormalMap, center: [f32; 2], sigma_tex: f32, sigma_r: f32, r: f32, n: usize) -> Vec<f64> {
    let cell = 2.0 * r as f64 / n as f64;
    let mut hist = vec![0.0f64; n * n];
    let du = 0.25 / W as f64;
    let sig = sigma_tex as f64 / W as f64;
    let k = (4.0 * sig / du).ceil() as i64;
    let norm = 1.0 / (2.0 * std::f64::consts::PI * sig * sig);
    for iy in -k..=k {
        for ix in -k..=k {
            let (ox, oy) = (ix as f64 * du, iy as f64 * du);
            let w = norm * (-(ox * ox + oy * oy) / (2.0 * sig * sig)).exp() * du * du;
            let s = m.s_at([(center[0] as f64 + ox) as f32, (center[1] as f64 + oy) as f32]);
            let x = (s[0] as f64 + r as f64) / cell - 0.5;
            let y = (s[1] as f64 + r as f64) / cell - 0.5;
            let (x0, y0) = (x.floor(), y.floor());
            let (fx, fy) = (x - x0, y - y0);
            for (dx, dy, f) in
                [(0, 0, (1.0 - fx) * (1.0 - fy)), (1, 0, fx * (1.0 - fy)), (0, 1, (1.0 - fx) * fy), (1, 1, fx * fy)]
            {
                let (cx, cy) = (x0 as i64 + dx, y0 as i64 + dy);
                if (0..n as i64).contains(&cx) && (0..n as i64).contains(&cy) {
                    hist[cy as usize * n + cx as usize] += w * f;
                }
            }
        }
    }
    // Separable convolution with Gr = N(0, σr² I), normalised to a density per unit s-area.
    let sr = sigma_r as f64 / cell;
    let kr = (4.0 * sr).ceil() as i64;
    let kern: Vec<f64> = (-kr..=kr).map(|i| (-(i * i) as f64 / (2.0 * sr * sr)).exp()).collect();
    let ksum: f64 = kern.iter().sum();
    let mut tmp = vec![0.0f64; n * n];
    for y in 0..n {
        for x in 0..n {
            let mut acc = 0.0;
            for (t, kv) in kern.iter().enumerate() {
                let xx = x as i64 + t as i64 - kr;
                if (0..n as i64).contains(&xx) {
                    acc += kv * hist[y * n + xx as usize];
                }
            }
            tmp[y * n + x] = acc / ksum;
        }
    }
    let mut out = vec![0.0f64; n * n];
    for y in 0..n {
        for x in 0..n {
            let mut acc = 0.0;
            for (t, kv) in kern.iter().enumerate() {
                let yy = y as i64 + t as i64 - kr;
                if (0..n as i64).contains(&yy) {
                    acc += kv * tmp[yy as usize * n + x];
                }
            }
            out[y * n + x] = acc / ksum / (cell * cell);
        }
    }
    out
}

/// Relative L1 error Σ|D_P − D_ref| / Σ D_ref over the s-grid.
fn l1_error(v: &MixtureView<'_>, level: u32, reference: &[f64], center: [f32; 2], sigma: f32, r: f32, n: usize) -> f64 {
    let fp = Footprint::isotropic_texels(Vec2::from(center), sigma, W, W);
    let q = v.query(&fp, &QueryOptions { level: LevelChoice::Forced(level), ..Default::default() }).expect("q");
    let cell = 2.0 * r / n as f32;
    let (mut num, mut den) = (0.0f64, 0.0f64);
    for y in 0..n {
        for x in 0..n {
            let s = Vec2::new(-r + (x as f32 + 0.5) * cell, -r + (y as f32 + 0.5) * cell);
            let d = q.eval(s) as f64;
            num += (d - reference[y * n + x]).abs();
            den += reference[y * n + x];
        }
    }
    num / den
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
            let reference = brute_force(&m, c, sigma, sigma_r, r, n);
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
