//! The closed-form footprint integral of one general element (non-diagonal Pu, full J, τ)
//! against dense quadrature of ∫ Gp(u) G(u, s) du. The query renormalises its s-truncation by
//! `KAPPA` and its u-truncation by `KAPPA_U` (the footprint is the Gaussian truncated at `R_U`
//! and renormalised); one element's value is the untruncated integral over both.

mod common;

use glam::Vec2;
use pnd_format::{Element, Node, WrapMode};
use pnd_query::contribution::{KAPPA, KAPPA_U};
use pnd_query::{Footprint, LevelChoice, LevelRef, MixtureView, QueryOptions};

const W: u32 = 100;

fn element() -> Element {
    let s2 = 1.0 / (0.01f32 * 0.01);
    Element::from_weight(
        [0.5, 0.5],
        [0.1, -0.05],
        [1.3 * s2, 0.4 * s2, 0.8 * s2],
        [3.0, -1.5, 2.0, 4.0],
        1.0 / (0.02 * 0.02),
        0.7,
    )
}

/// G(u, s) of the stored form, in f64.
fn density(e: &Element, u: [f64; 2], s: [f64; 2]) -> f64 {
    let du = [u[0] - e.u[0] as f64, u[1] - e.u[1] as f64];
    let p = e.u_prec.map(|x| x as f64);
    let j = e.jacobian.map(|x| x as f64);
    let qu = p[0] * du[0] * du[0] + 2.0 * p[1] * du[0] * du[1] + p[2] * du[1] * du[1];
    let r = [s[0] - e.s[0] as f64 - j[0] * du[0] - j[1] * du[1], s[1] - e.s[1] as f64 - j[2] * du[0] - j[3] * du[1]];
    e.c as f64 * (-0.5 * qu - 0.5 * e.s_prec as f64 * (r[0] * r[0] + r[1] * r[1])).exp()
}

fn gauss2(x: [f64; 2], m: [f64; 2], c: [f64; 3]) -> f64 {
    let det = c[0] * c[2] - c[1] * c[1];
    let d = [x[0] - m[0], x[1] - m[1]];
    let q = (c[2] * d[0] * d[0] - 2.0 * c[1] * d[0] * d[1] + c[0] * d[1] * d[1]) / det;
    (-0.5 * q).exp() / (2.0 * std::f64::consts::PI * det.sqrt())
}

fn quadrature(e: &Element, fp: &Footprint, s: [f64; 2]) -> f64 {
    let (n, r) = (400, 0.07f64);
    let h = 2.0 * r / n as f64;
    let c = fp.cov.map(|x| x as f64);
    let mut sum = 0.0;
    for i in 0..n {
        for k in 0..n {
            let u = [0.5 - r + (i as f64 + 0.5) * h, 0.5 - r + (k as f64 + 0.5) * h];
            sum += gauss2(u, [fp.center.x as f64, fp.center.y as f64], c) * density(e, u, s);
        }
    }
    sum * h * h
}

fn view(elements: &[Element]) -> MixtureView<'_> {
    let nodes = [Node { first: 0, count: 1, ..Node::default() }];
    let level = LevelRef::new(0, 1e-3, elements, &nodes).expect("one-element level");
    MixtureView::from_level_refs(vec![level], W, W, WrapMode::Clamp).expect("view")
}

#[test]
fn general_element_footprint_integral_matches_quadrature() {
    let e = [element()];
    let v = view(&e);
    let opts = QueryOptions { level: LevelChoice::Forced(0), ..Default::default() };
    for fp in [
        Footprint::anisotropic_texels(Vec2::new(0.51, 0.495), 1.5, 0.6, 0.7, W, W),
        Footprint::isotropic_texels(Vec2::new(0.49, 0.5), 3.0, W, W),
    ] {
        let q = v.query(&fp, &opts).expect("query");
        for s in [[0.1, -0.05], [0.14, 0.0], [0.06, -0.1], [0.12, -0.02]] {
            let got = q.eval(Vec2::new(s[0], s[1])) as f64 * (KAPPA * KAPPA_U) as f64;
            let want = quadrature(&e[0], &fp, s.map(|x| x as f64));
            assert!((got - want).abs() <= 2e-3 * want.max(1e-3), "s {s:?}: closed form {got}, quadrature {want}");
        }
    }
}

#[test]
fn point_footprint_reduces_to_the_element_density() {
    let e = [element()];
    let v = view(&e);
    let fp = Footprint { center: Vec2::new(0.503, 0.498), cov: [1e-14, 0.0, 1e-14] };
    let q = v.query(&fp, &QueryOptions::default()).expect("query");
    for s in [[0.1f32, -0.05], [0.12, -0.03]] {
        let got = q.eval(Vec2::new(s[0], s[1])) as f64 * (KAPPA * KAPPA_U) as f64;
        let want = density(&e[0], [0.503, 0.498], s.map(|x| x as f64));
        assert!((got - want).abs() <= 2e-3 * want, "s {s:?}: {got} vs {want}");
    }
}

#[test]
fn element_total_weight_is_w_times_footprint_gaussian() {
    let e = [element()];
    let v = view(&e);
    let fp = Footprint::anisotropic_texels(Vec2::new(0.505, 0.49), 2.0, 1.0, -0.3, W, W);
    let q = v.query(&fp, &QueryOptions::default()).expect("query");
    let p = e[0].u_prec.map(|x| x as f64);
    let det = p[0] * p[2] - p[1] * p[1];
    let c = fp.cov.map(|x| x as f64);
    let m = [c[0] + p[2] / det, c[1] - p[1] / det, c[2] + p[0] / det];
    let want = e[0].weight() * gauss2([0.505, 0.49], [0.5, 0.5], m);
    let z = q.total_weight() as f64 * KAPPA_U as f64;
    assert!((z - want).abs() < 1e-4 * want, "{z} vs {want}");
    let integral = KAPPA_U as f64 * common::integrate([0.1, -0.05], 0.35, 500, |s| q.eval(Vec2::new(s[0], s[1])));
    assert!((integral - want).abs() < 5e-3 * want, "∫D = {integral}, Z = {want}");
}
