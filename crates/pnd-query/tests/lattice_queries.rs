//! Normalization, pruning, and sampling consistency on a hand-built lattice of curved elements
//! (64² texture, elements every ½ texel, σr = 0.02 or 0.05).

mod common;

use common::{Lattice, Uniforms, check_sample_reports_its_pdf, chi2, integral, sampler_p_value, view};
use glam::Vec2;
use pnd_format::WrapMode;
use pnd_query::{Footprint, FootprintPndf, QueryOptions};

const W: u32 = 64;

#[test]
fn pndf_integrates_to_one_from_quarter_texel_to_256_texels_including_edges() {
    // Large footprints cover the whole texture at level 0 (every element in reach), so they run
    // on a 16² lattice; the baked multi-level maps are covered in `baked_queries.rs`.
    let fine = Lattice::new(W, 0.5, 0.02);
    let coarse = Lattice::new(16, 1.0, 0.02);
    for (lat, sigmas) in [(&fine, &[0.25f32, 1.0, 4.0][..]), (&coarse, &[0.25, 16.0, 64.0, 256.0][..])] {
        let v = view(lat, WrapMode::Repeat);
        for &sigma in sigmas {
            for c in [[0.5f32, 0.5], [0.0, 0.0], [0.999, 0.3], [-3.2, 7.01]] {
                let fp = Footprint::isotropic_texels(Vec2::from(c), sigma, lat.width, lat.width);
                let q = v.query(&fp, &QueryOptions::default()).expect("query");
                // The tree and the candidate list of the same footprint, by the same check.
                let list = q.footprint_ndf();
                for (name, d) in [("tree", &q as &dyn FootprintPndf), ("list", &list)] {
                    let integral = integral(d, 0.45, 100);
                    // 1 − e^{−R_U²/2} = 1.1% of the weight lies beyond the u-pruning radius:
                    // without its renormalisation (KAPPA_U) this reads 0.990. Below a texel the
                    // lattice's own ripple (σh = 0.42 h: ±5% for a point) dominates.
                    assert!(
                        (integral - 1.0).abs() < if sigma >= 1.0 { 0.004 } else { 0.02 },
                        "{name}: σ = {sigma} texels on {}² at {c:?}: ∫D = {integral}",
                        lat.width
                    );
                }
            }
        }
    }
}

#[test]
fn bvh_pruning_drops_no_element_contribution() {
    let lat = Lattice::new(W, 0.5, 0.02);
    let v = view(&lat, WrapMode::Repeat);
    let mut rng = Uniforms::new(7);
    for _ in 0..40 {
        let c = Vec2::new(rng.next() * 1.2 - 0.1, rng.next() * 1.2 - 0.1);
        let fp = Footprint::anisotropic_texels(c, 0.5 + 6.0 * rng.next(), 0.5 + 3.0 * rng.next(), 3.0 * rng.next(), W, W);
        let q = v.query(&fp, &QueryOptions::default()).expect("query");
        for _ in 0..10 {
            let s = match q.sample(rng.next(), rng.next(), rng.next()) {
                Some((s, _)) => s,
                None => continue,
            };
            let (fast, full) = (q.eval(s), q.eval_exhaustive(s));
            assert!((fast - full).abs() <= 1e-5 * full, "BVH {fast} vs exhaustive {full}");
        }
    }
}

#[test]
fn sample_reports_pdf_equal_to_pdf_of_its_sample() {
    let lat = Lattice::new(W, 0.5, 0.02);
    let v = view(&lat, WrapMode::Repeat);
    let mut rng = Uniforms::new(11);
    let mut list_rng = Uniforms::new(12);
    let (mut n, mut n_list) = (0, 0);
    for sigma in [0.3f32, 2.0, 9.0] {
        let fp = Footprint::isotropic_texels(Vec2::new(0.02, 0.97), sigma, W, W);
        let q = v.query(&fp, &QueryOptions::default()).expect("query");
        n += check_sample_reports_its_pdf(&q, &mut rng, 200, 1e-4);
        n_list += check_sample_reports_its_pdf(&q.footprint_ndf(), &mut list_rng, 200, 1e-4);
    }
    assert!(n > 550 && n_list > 550, "{n}, {n_list}");
}

#[test]
fn sample_given_total_and_the_fused_weight_reproduce_sample_and_total_weight() {
    let lat = Lattice::new(W, 0.5, 0.02);
    let v = view(&lat, WrapMode::Repeat);
    let mut rng = Uniforms::new(23);
    let mut drawn = 0;
    for sigma in [0.3f32, 2.0, 9.0] {
        let fp = Footprint::isotropic_texels(Vec2::new(0.6, 0.01), sigma, W, W);
        let q = v.query(&fp, &QueryOptions::default()).expect("query");
        let z = q.total_weight();
        let (z_fused, mean) = q.total_weight_and_mean_normal();
        assert_eq!(z.to_bits(), z_fused.to_bits());
        assert_eq!(mean, q.mean_normal());
        for _ in 0..100 {
            let u = [rng.next(), rng.next(), rng.next()];
            let a = q.sample(u[0], u[1], u[2]);
            assert_eq!(a, q.sample_given_total(z, u[0], u[1], u[2]));
            drawn += usize::from(a.is_some());
        }
    }
    assert!(drawn > 250);
}

#[test]
fn sample_matches_pdf_by_chi_square() {
    // Chi-square goodness of fit (pnd_testkit::chi2, after Mitsuba 3's ChiSquareTest) of the
    // tree's sampler and of the candidate list's, each with its own stream: 40×40 cells over the
    // lobe region, expected counts from integrating pdf = eval/Z per cell (4×4 midpoints),
    // Šidák-corrected α = 0.01 per sampler. It sees a 5% wider σr (below).
    let lat = Lattice::new(W, 0.5, 0.05);
    let v = view(&lat, WrapMode::Repeat);
    let cases = [(0.3f32, [0.31f32, 0.62f32]), (1.5, [0.99, 0.01]), (3.0, [0.5, 0.25])];
    let alpha = chi2::sidak(0.01, cases.len());
    let (cells, r, samples) = (40usize, 0.45f32, 100_000usize);
    let (mut tree_rng, mut list_rng) = (Uniforms::new(2024), Uniforms::new(4048));
    for (sigma, c) in cases {
        let fp = Footprint::isotropic_texels(Vec2::from(c), sigma, W, W);
        let q = v.query(&fp, &QueryOptions::default()).expect("query");
        let list = q.footprint_ndf();
        for (name, d, rng) in [("tree", &q as &dyn FootprintPndf, &mut tree_rng), ("list", &list, &mut list_rng)] {
            let p = sampler_p_value(d, rng, cells, r, samples);
            eprintln!("{name} sampler, σ = {sigma} at {c:?}: p = {p:.4}");
            assert!(p > alpha, "{name}: σ = {sigma} at {c:?}: chi-square p-value {p} < {alpha}");
        }
    }
}

#[test]
fn the_sampler_test_rejects_a_sampler_of_a_five_percent_wider_roughness() {
    // Power of the suite above: the same cells, samples and footprints, the tree's and the
    // list's samplers of a lattice with σr 5% wider than the density's.
    let (lat, wide) = (Lattice::new(W, 0.5, 0.05), Lattice::new(W, 0.5, 0.0525));
    let (v, vw) = (view(&lat, WrapMode::Repeat), view(&wide, WrapMode::Repeat));
    let cases = [(0.3f32, [0.31f32, 0.62f32]), (1.5, [0.99, 0.01]), (3.0, [0.5, 0.25])];
    let alpha = chi2::sidak(0.01, cases.len());
    let mut rng = Uniforms::new(2025);
    for (sigma, c) in cases {
        let fp = Footprint::isotropic_texels(Vec2::from(c), sigma, W, W);
        let (q, qw) = (v.query(&fp, &QueryOptions::default()).expect("q"), vw.query(&fp, &QueryOptions::default()).expect("q"));
        let (list, wide_list) = (q.footprint_ndf(), qw.footprint_ndf());
        for (name, d, wider) in [("tree", &q as &dyn FootprintPndf, &qw as &dyn FootprintPndf), ("list", &list, &wide_list)] {
            let z = d.total_weight();
            let p = chi2::plane_p_value(
                &mut rng,
                [0.0, 0.0],
                0.45,
                40,
                100_000,
                |u| wider.sample(u[0], u[1], u[2]).map(|x| x.0),
                |s| d.eval(s) / z,
            );
            eprintln!("{name} sampler of σr × 1.05, σ = {sigma} at {c:?}: p = {p:.3e}");
            assert!(p < alpha, "{name}: σ = {sigma} at {c:?}: a 5% wider σr passes with p = {p}");
        }
    }
}
