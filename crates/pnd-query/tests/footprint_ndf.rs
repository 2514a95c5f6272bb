//! The candidate list ([`pnd_query::FootprintNdf`]) against the tree queries it replaces on a
//! shading point: same eval, weight and mean normal, the same sampler. (Its chi-square and
//! normalisation tests are the tree's, in lattice_queries.rs and baked_queries.rs.)

mod common;

use common::{Lattice, Uniforms, view};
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
fn empty_candidate_set_evaluates_to_zero_and_draws_nothing() {
    let ndf = FootprintNdf::new();
    assert!(ndf.is_empty());
    assert_eq!(ndf.eval(Vec2::ZERO), 0.0);
    assert_eq!(ndf.pdf(Vec2::ZERO), 0.0);
    assert_eq!(ndf.sample(0.5, 0.5, 0.5), None);
    assert_eq!(ndf.mean_normal(), glam::Vec3::Z);
}

/// `mass_in` is `∫_ellipse D_P ds` of the list it reads, gradient included: against a 120²
/// midpoint quadrature of `eval_with_gradient` over ellipses of several sizes and shears, placed
/// on the distribution's bulk and on its flanks, within 1% of the mass (or 10⁻³ of `Z`). And
/// `sample_in` only returns points of the ellipse, more often where more mass lies.
#[test]
fn mass_over_an_ellipse_is_the_integral_of_the_eval_and_sample_in_stays_inside() {
    use pnd_query::ellipse::Ellipse;
    let lat = Lattice::new(W, 0.5, 0.02);
    let v = view(&lat, WrapMode::Repeat);
    let mut rng = Uniforms::new(7);
    let mut buf = FootprintNdf::new();
    let mut checked = 0;
    for k in 0..4 {
        let fp = Footprint::isotropic_texels(Vec2::new(rng.next(), rng.next()), 1.0 + k as f32, W, W);
        let q = v.query(&fp, &QueryOptions::default()).expect("query");
        q.footprint_ndf_into(&mut buf, &mut QueryStats::default());
        let z = buf.total_weight();
        let h = if k % 2 == 0 { [0.0; 4] } else { [0.4, -0.1, 0.2, 0.3] };
        let centre = buf.mean_normal();
        for (j, m) in [[0.05f32, 0.0, 0.0, 0.05], [0.03, 0.02, -0.01, 0.04], [0.12, 0.0, 0.03, 0.06], [0.01, 0.0, 0.0, 0.015]]
            .iter()
            .enumerate()
        {
            let c = Vec2::new(centre.x, centre.y) + Vec2::new(0.04 * j as f32 - 0.05, 0.03 * (j % 2) as f32);
            let e = Ellipse { c, m: *m };
            let got = buf.mass_in(h, &e) as f64;
            let n = 120;
            let mut want = 0.0f64;
            for a in 0..n {
                for b in 0..n {
                    let p = Vec2::new((a as f32 + 0.5) / n as f32 * 2.0 - 1.0, (b as f32 + 0.5) / n as f32 * 2.0 - 1.0);
                    if p.length_squared() <= 1.0 {
                        want += buf.eval_with_gradient(e.point(p), h) as f64;
                    }
                }
            }
            want *= (m[0] * m[3] - m[1] * m[2]).abs() as f64 * (2.0 / n as f64).powi(2);
            assert!(
                (got - want).abs() <= (0.01 * want).max(1e-3 * z as f64),
                "footprint {k}, ellipse {j}: {got} vs {want} (Z {z})"
            );
            checked += usize::from(want > 0.01 * z as f64);
            let mut inside = 0;
            for _ in 0..50 {
                if let Some(p) = buf.sample_in(h, &e, [rng.next(), rng.next(), rng.next()]) {
                    assert!(p.length_squared() <= 1.0 + 1e-5, "{p}");
                    inside += 1;
                }
            }
            assert_eq!(inside > 0, got > 0.0, "footprint {k}, ellipse {j}: {inside} samples, mass {got}");
        }
    }
    assert!(checked >= 8, "only {checked} ellipses hold mass");
}

/// A list refilled into a used buffer (`footprint_ndf_into`, as the renderer's pool does) answers
/// every query bit for bit as a freshly built one, its remembered light ellipses included: the
/// buffer was asked about the same ellipses for another footprint before, with more ellipses
/// than a list remembers.
#[test]
fn a_refilled_list_answers_bit_for_bit_as_a_fresh_one_whatever_the_buffer_held_before() {
    use pnd_query::ellipse::Ellipse;
    let lat = Lattice::new(W, 0.5, 0.02);
    let v = view(&lat, WrapMode::Repeat);
    let fp = Footprint::isotropic_texels(Vec2::new(0.3, 0.6), 2.0, W, W);
    let other = Footprint::isotropic_texels(Vec2::new(0.7, 0.2), 3.0, W, W);
    let q = v.query(&fp, &QueryOptions::default()).expect("query");
    let fresh = q.footprint_ndf();
    let c = Vec2::new(fresh.mean_normal().x, fresh.mean_normal().y);
    let h = [0.2, -0.05, 0.1, 0.15];
    let ellipse = |j: usize| Ellipse {
        c: c + Vec2::new(0.013 * j as f32 - 0.03, 0.009 * (j % 3) as f32),
        m: [0.03 + 0.004 * j as f32, 0.004, -0.003, 0.035],
    };
    let run = |buf: &FootprintNdf, order: &[usize]| -> Vec<u32> {
        let mut out = Vec::new();
        let mut rng = Uniforms::new(5);
        for &j in order {
            let e = ellipse(j);
            out.push(buf.mass_in(h, &e).to_bits());
            let [a, b] = buf.weighted_mass_in(h, &e, [j as u32; 6], &mut |p| [1.0 + p.x, 1.0 - 0.5 * p.y]);
            out.extend([a.to_bits(), b.to_bits()]);
            for _ in 0..3 {
                let p = buf.sample_in(h, &e, [rng.next(), rng.next(), rng.next()]).unwrap_or(Vec2::NAN);
                out.extend([p.x.to_bits(), p.y.to_bits()]);
            }
        }
        out
    };
    // The ellipses the buffer was asked about first, seven in all (more than a list remembers),
    // then some of them again.
    let order = [4usize, 5, 6, 0, 1, 2, 3, 4, 6, 0, 1];
    let want = run(&fresh, &order);
    assert!(want.iter().step_by(9).any(|&m| f32::from_bits(m) > 0.0), "no ellipse holds mass");
    let mut used = v.query(&other, &QueryOptions::default()).expect("query").footprint_ndf();
    run(&used, &[4, 5, 6]);
    q.footprint_ndf_into(&mut used, &mut QueryStats::default());
    assert_eq!(run(&used, &order), want);
}
