//! The candidate list ([`pnd_query::FootprintNdf`]) against the tree queries it replaces on a
//! shading point: same eval, weight and mean normal, a sampler whose density is its eval / Z.

mod common;

use common::{Lattice, Uniforms, chi2, sampler_p_value, view};
use glam::Vec2;
use pnd_format::WrapMode;
use pnd_query::{Footprint, FootprintNdf, QueryOptions, QueryStats};

const W: u32 = 64;

#[test]
fn candidate_eval_equals_tree_eval_across_footprints_wraps_and_the_whole_period() {
    let lat = Lattice::new(W, 0.5, 0.02);
    let small = Lattice::new(16, 1.0, 0.02);
    let mut rng = Uniforms::new(91);
    let mut buf = FootprintNdf::new();
    let mut checked = 0;
    for (lat, wrap) in [(&lat, WrapMode::Repeat), (&lat, WrapMode::Clamp), (&small, WrapMode::Repeat)] {
        let v = view(lat, wrap);
        for k in 0..30 {
            // Centres near and beyond the edges (period shifts), sizes up to the whole period.
            let c = Vec2::new(rng.next() * 3.0 - 1.0, rng.next() * 3.0 - 1.0);
            let (a, b) = if k == 0 {
                (100.0, 100.0)
            } else if k == 1 {
                (30.0, 20.0)
            } else {
                (0.3 + 8.0 * rng.next(), 0.3 + 4.0 * rng.next())
            };
            let fp = Footprint::anisotropic_texels(c, a, b, 3.0 * rng.next(), lat.width, lat.width);
            let q = v.query(&fp, &QueryOptions::default()).expect("query");
            q.footprint_ndf_into(&mut buf, &mut QueryStats::default());
            let (z, mean) = q.total_weight_and_mean_normal();
            assert_eq!(buf.total_weight().to_bits(), z.to_bits());
            assert!((buf.mean_normal() - mean).length() < 1e-6, "{} vs {mean}", buf.mean_normal());
            for j in 0..40 {
                let s = if j % 2 == 0 {
                    match q.sample(rng.next(), rng.next(), rng.next()) {
                        Some((s, _)) => s,
                        None => continue,
                    }
                } else {
                    Vec2::new(rng.next() - 0.5, rng.next() - 0.5) * 0.8
                };
                let (list, tree) = (buf.eval(s), q.eval(s));
                assert!((list - tree).abs() <= 1e-5 * tree, "list {list} vs tree {tree} at {s} ({} terms)", buf.len());
                checked += usize::from(tree > 0.0);
            }
        }
    }
    assert!(checked > 1000, "{checked}");
}

#[test]
fn candidate_sampler_picks_the_tree_samplers_normal_and_reports_pdf_of_its_sample() {
    let lat = Lattice::new(W, 0.5, 0.02);
    let v = view(&lat, WrapMode::Repeat);
    let mut rng = Uniforms::new(13);
    let mut n = 0;
    for sigma in [0.3f32, 2.0, 9.0, 100.0] {
        let fp = Footprint::isotropic_texels(Vec2::new(0.02, 0.97), sigma, W, W);
        let q = v.query(&fp, &QueryOptions::default()).expect("query");
        let ndf = q.footprint_ndf();
        for _ in 0..200 {
            let u = [rng.next(), rng.next(), rng.next()];
            let (a, b) = (ndf.sample(u[0], u[1], u[2]), q.sample(u[0], u[1], u[2]));
            assert_eq!(a.map(|x| x.0), b.map(|x| x.0));
            if let Some((s, pdf)) = a {
                assert_eq!(pdf, ndf.pdf(s));
                assert!(pdf > 0.0);
                n += 1;
            }
        }
    }
    assert!(n > 750);
}

#[test]
fn candidate_sampler_matches_its_pdf_by_chi_square() {
    // As `sample_matches_pdf_by_chi_square` in lattice_queries.rs, for the candidate list.
    let lat = Lattice::new(W, 0.5, 0.05);
    let v = view(&lat, WrapMode::Repeat);
    let cases = [(0.3f32, [0.31f32, 0.62f32]), (1.5, [0.99, 0.01]), (3.0, [0.5, 0.25])];
    let alpha = chi2::sidak(0.01, cases.len());
    let (cells, r, samples) = (40usize, 0.45f32, 100_000usize);
    let mut rng = Uniforms::new(4048);
    for (sigma, c) in cases {
        let fp = Footprint::isotropic_texels(Vec2::from(c), sigma, W, W);
        let ndf = v.query(&fp, &QueryOptions::default()).expect("query").footprint_ndf();
        let p = sampler_p_value(&ndf, &mut rng, cells, r, samples);
        eprintln!("list sampler, σ = {sigma} at {c:?}: p = {p:.4}");
        assert!(p > alpha, "σ = {sigma} at {c:?}: chi-square p-value {p} < {alpha}");
    }
}

#[test]
fn empty_candidate_set_evaluates_to_zero_and_draws_nothing() {
    let ndf = FootprintNdf::new();
    assert!(ndf.is_empty());
    assert_eq!(ndf.eval(Vec2::ZERO), 0.0);
    assert_eq!(ndf.pdf(Vec2::ZERO), 0.0);
    assert_eq!(ndf.sample(0.5, 0.5, 0.5), None);
    assert_eq!(ndf.mean_normal(), glam::Vec3::Z);
}
