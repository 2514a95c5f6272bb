//! The Beckmann NDF and the BSDFs: chi-square tests of sampling against the pdf, energy
//! conservation, agreement of two estimators of the albedo, and reciprocity.

use std::f64::consts::PI;

use glam::Vec3;
use pnd_testkit::stats::mean_and_stderr;
use pnd_testkit::{Uniforms, chi2};
use rand_pcg::Pcg32;
use render::bsdf::{Bsdf, ShadingContext};
use render::geometry::Frame;
use render::ndf::{Beckmann, Ndf};
use render::scene::Material;

/// Chi-square p-value of a direction sampler against its density (`pnd_testkit::chi2::sphere_p_value`,
/// 200 000 draws from one fixed stream), θ up to `theta_max`.
fn chi2_directions(
    n: usize,
    theta_max: f64,
    sample: impl FnMut(&mut Uniforms<Pcg32>) -> Option<Vec3>,
    pdf: impl Fn(Vec3) -> f64,
) -> f64 {
    chi2::sphere_p_value(&mut Uniforms::pcg32(0x5eed), n, theta_max, sample, pdf)
}

#[test]
fn beckmann_sampling_passes_chi_square() {
    let cases: Vec<(f32, f32)> = vec![(0.05, 0.2), (0.2, 0.7), (0.5, 1.3), (1.0, 0.0)];
    let level = chi2::sidak(0.01, cases.len());
    for (alpha, theta_o) in cases {
        let ndf = Ndf::Beckmann(Beckmann::new(alpha));
        let wo = Vec3::new(theta_o.sin(), 0.0, theta_o.cos());
        let p = chi2_directions(200_000, PI / 2.0, |rng| ndf.sample(wo, rng.next3()).map(|(h, _)| h), |h| ndf.pdf(wo, h) as f64);
        eprintln!("Beckmann α {alpha}, θo {theta_o}: p = {p:.4}");
        assert!(p > level, "alpha {alpha}, theta_o {theta_o}: p = {p:e} below {level:e}");
    }
}

fn materials() -> Vec<(&'static str, Material)> {
    vec![
        ("lambert", Material { diffuse: Vec3::new(0.9, 0.5, 0.2), ..Material::default() }),
        (
            "plastic",
            Material { diffuse: Vec3::splat(0.8), specular: Vec3::ONE, shine: 0.3, shine_strength: 0.2, ..Material::default() },
        ),
        (
            "glossy-metal",
            Material {
                diffuse: Vec3::ZERO,
                specular: Vec3::new(1.0, 0.8, 0.5),
                shine: 0.6,
                shine_strength: 1.0,
                ..Material::default()
            },
        ),
        (
            "white-everything",
            Material { diffuse: Vec3::ONE, specular: Vec3::ONE, shine: 0.2, shine_strength: 1.0, ..Material::default() },
        ),
        ("glass", Material { diffuse: Vec3::ZERO, transparency: 1.0, shine: 0.4, ..Material::default() }),
        ("half-glass", Material { diffuse: Vec3::splat(0.5), transparency: 0.5, shine: 0.1, ..Material::default() }),
    ]
}

fn frame() -> Frame {
    Frame::from_normal_tangent(Vec3::new(0.2, 0.3, 0.9).normalize(), Vec3::X)
}

#[test]
fn full_bsdf_sampling_passes_chi_square() {
    let ctx = ShadingContext { ior: 1.5 };
    let angles = [0.3f32, 1.2];
    let mats = materials();
    let level = chi2::sidak(0.01, mats.len() * angles.len());
    let fr = Frame::from_normal(Vec3::Z);
    for (name, m) in &mats {
        let bsdf = Bsdf::from_parameters(m, fr, &ctx);
        for &t in &angles {
            let wo = Vec3::new(t.sin(), 0.0, t.cos());
            let p = chi2_directions(
                200_000,
                PI,
                |rng| bsdf.sample_f(wo, rng.next(), rng.next3()).map(|s| s.wi),
                |wi| bsdf.pdf(wo, wi) as f64,
            );
            eprintln!("{name}, θo {t}: p = {p:.4}");
            assert!(p > level, "{name}, theta_o {t}: p = {p:e} below {level:e}");
        }
    }
}

/// The complete BSDF of a microstructure material (coupled diffuse plus the specular lobe with
/// its footprint P-NDF from a candidate list, as the renderer builds it) samples directions with
/// the density `pdf` reports, in (θ, φ) over the whole sphere: at normal, oblique and grazing
/// incidence, with the texture's v axis as is and mirrored. The lobe draws its normal without the
/// density (`Ndf::sample_normal`) and the density is taken where the BSDF evaluates it, so this
/// is what checks that the two agree. The lobes (σr 0.03) are narrower than a cell of the test's
/// grid at grazing incidence, so the expected counts take a 48 × 24 rule per cell.
#[test]
fn pndf_bsdf_sampling_from_a_candidate_list_passes_chi_square_at_normal_and_grazing_incidence() {
    use glam::Vec2;
    use pnd_bake::{BakeParams, NoProgress, NormalMap, bake};
    use pnd_query::{Footprint, MixtureView, QueryOptions};
    use render::ndf::Pndf;
    // Grooves every 7 texels and a smooth tilt: lobes apart in s, a list of a few hundred terms.
    let map = NormalMap::from_fn(64, 64, |c, r| {
        let groove = if c % 7 == 0 { 0.35 } else { 0.0 };
        [groove + 0.1 * (r as f32 * 0.3).sin(), 0.15 * (c as f32 * 0.2).cos(), 1.0]
    });
    let baked = bake(&map, "grooves", 0, &BakeParams { sigma_r: 0.03, ..BakeParams::default() }, &NoProgress).expect("bake");
    let view = MixtureView::from_parts(&baked.metadata, &baked.elements, &baked.nodes).expect("view");
    let fp = Footprint::isotropic_texels(Vec2::new(0.41, 0.57), 3.0, 64, 64);
    let q = view.query(&fp, &QueryOptions::default()).expect("query");
    let ctx = ShadingContext { ior: 1.5 };
    let metal = Material {
        diffuse: Vec3::splat(0.05),
        specular: Vec3::splat(0.9),
        shine: 0.9,
        shine_strength: 1.0,
        ..Material::default()
    };
    let cases = [(0.0f32, false), (0.7, false), (1.2, true), (1.4, false)];
    let level = chi2::sidak(0.01, cases.len());
    for (t, flip_y) in cases {
        let mut bsdf = Bsdf::from_parameters(&metal, Frame::from_normal(Vec3::Z), &ctx);
        let spec = bsdf.specular.as_mut().expect("a specular lobe");
        spec.ndf = Ndf::Pndf(Pndf::new(&q, flip_y, Beckmann::new(0.2)));
        let wo = Vec3::new(t.sin(), 0.0, t.cos());
        let p = chi2::sphere_p_value_with(
            &mut Uniforms::pcg32(0x5eed),
            200_000,
            PI,
            [48, 24],
            |rng| bsdf.sample_f(wo, rng.next(), rng.next3()).map(|s| s.wi),
            |wi| bsdf.pdf(wo, wi) as f64,
        );
        eprintln!("P-NDF BSDF, θo {t}, flip_y {flip_y}: p = {p:.4}");
        assert!(p > level, "theta_o {t}, flip_y {flip_y}: p = {p:e} below {level:e}");
    }
}

/// Albedo ∫ f |cos θi| dωi estimated twice: by importance sampling with `sample_f` and by
/// uniform sphere sampling. Both must agree within 5 standard errors (so `pdf` matches the
/// samples and `f`), and neither may significantly exceed 1 (energy conservation).
#[test]
fn bsdf_conserves_energy_and_two_albedo_estimators_agree() {
    let ctx = ShadingContext { ior: 1.5 };
    let fr = frame();
    let n = 100_000;
    for (name, m) in materials() {
        let bsdf = Bsdf::from_parameters(&m, fr, &ctx);
        for theta in [0.0f32, 0.7, 1.3, 1.55] {
            let wo = fr.to_world(Vec3::new(theta.sin(), 0.0, theta.cos()));
            let mut rng = Uniforms::pcg32(11);
            let mut is = Vec::with_capacity(n);
            let mut un = Vec::with_capacity(n);
            for _ in 0..n {
                let v = match bsdf.sample_f(wo, rng.next(), rng.next3()) {
                    Some(s) => {
                        assert!(s.f.is_finite() && s.pdf.is_finite() && s.pdf > 0.0);
                        (s.f.max_element() * s.wi.dot(fr.n).abs() / s.pdf) as f64
                    }
                    None => 0.0,
                };
                is.push(v);
                let z = 1.0 - 2.0 * rng.next();
                let r = (1.0 - z * z).max(0.0).sqrt();
                let phi = 2.0 * std::f32::consts::PI * rng.next();
                let wi = Vec3::new(r * phi.cos(), r * phi.sin(), z);
                let wi = fr.to_world(wi);
                un.push((bsdf.f(wo, wi).max_element() * wi.dot(fr.n).abs()) as f64 * 4.0 * PI);
            }
            let (mi, si) = mean_and_stderr(&is);
            let (mu, su) = mean_and_stderr(&un);
            assert!(mi <= 1.0 + 5.0 * si + 1e-3, "{name} θ={theta}: importance albedo {mi} ± {si}");
            assert!(mu <= 1.0 + 5.0 * su + 1e-3, "{name} θ={theta}: uniform albedo {mu} ± {su}");
            let tol = 5.0 * (si * si + su * su).sqrt() + 1e-3;
            assert!((mi - mu).abs() < tol, "{name} θ={theta}: {mi} ± {si} vs {mu} ± {su}");
        }
    }
}

#[test]
fn bsdf_is_reciprocal() {
    let ctx = ShadingContext { ior: 1.5 };
    let fr = Frame::from_normal(Vec3::Z);
    let mut rng = Uniforms::pcg32(3);
    for (name, m) in materials() {
        let bsdf = Bsdf::from_parameters(&m, fr, &ctx);
        for _ in 0..2000 {
            let mut d = || {
                let z = 1.0 - 2.0 * rng.next();
                let r = (1.0 - z * z).max(0.0).sqrt();
                let phi = 2.0 * std::f32::consts::PI * rng.next();
                Vec3::new(r * phi.cos(), r * phi.sin(), z)
            };
            let (a, b) = (d(), d());
            // Near-grazing refraction loses digits in f32 to cancellation in the generalised
            // half vector; reciprocity is checked away from it.
            if a.z * b.z < 0.0 && (a.z.abs() < 0.05 || b.z.abs() < 0.05) {
                continue;
            }
            let (fab, fba) = (bsdf.f(a, b), bsdf.f(b, a));
            // Radiance BTDFs obey f(a→b)·η_b² = f(b→a)·η_a² (Veach 1997, eq. 5.14), η = 1 above.
            let scale = if a.z * b.z < 0.0 {
                let eta2 = 1.5f32 * 1.5;
                if a.z > 0.0 { (eta2, 1.0) } else { (1.0, eta2) }
            } else {
                (1.0, 1.0)
            };
            let (l, r) = (fab * scale.0, fba * scale.1);
            let err = (l - r).abs().max_element();
            assert!(err <= 1e-3 * l.max_element().max(r.max_element()) + 1e-7, "{name}: f({a}, {b}) = {l} vs {r}");
        }
    }
}

#[test]
fn the_direction_test_rejects_a_sampler_of_a_five_percent_rougher_lobe() {
    // Power of the chi-square tests above: the same grid and sample count, the Beckmann lobes of
    // `beckmann_sampling_passes_chi_square` sampled with α 5% larger than the density's.
    let cases: Vec<(f32, f32)> = vec![(0.05, 0.2), (0.2, 0.7), (0.5, 1.3), (1.0, 0.0)];
    let level = chi2::sidak(0.01, cases.len());
    for (alpha, theta_o) in cases {
        let (ndf, wider) = (Ndf::Beckmann(Beckmann::new(alpha)), Ndf::Beckmann(Beckmann::new(1.05 * alpha)));
        let wo = Vec3::new(theta_o.sin(), 0.0, theta_o.cos());
        let p =
            chi2_directions(200_000, PI / 2.0, |rng| wider.sample(wo, rng.next3()).map(|(h, _)| h), |h| ndf.pdf(wo, h) as f64);
        eprintln!("Beckmann α {alpha} sampled at 1.05 α, θo {theta_o}: p = {p:.3e}");
        assert!(p < level, "alpha {alpha}, theta_o {theta_o}: a 5% rougher sampler passes with p = {p:e}");
    }
}
