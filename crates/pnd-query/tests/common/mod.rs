//! Test helpers: a hand-built level-0 lattice over an analytic normal field, a deterministic
//! RNG, and the chi-square distribution.
#![allow(dead_code)]

pub mod brute;

use pnd_format::{Element, Node, WrapMode};
use pnd_query::{LevelRef, MixtureView};
use rand_core::{RngCore, SeedableRng};

/// Periodic analytic normal field on a `w`×`w` texture: `s = (a sin 2πf x, b cos 2πg y)` with x, y
/// in UV, and its Jacobian per UV unit.
pub fn field(u: [f32; 2], a: f32, f: f32, b: f32, g: f32) -> ([f32; 2], [f32; 4]) {
    let tau = std::f32::consts::TAU;
    let s = [a * (tau * f * u[0]).sin() + 0.3 * a * (tau * g * (u[0] + u[1])).sin(), b * (tau * g * u[1]).cos()];
    let j = [
        a * tau * f * (tau * f * u[0]).cos() + 0.3 * a * tau * g * (tau * g * (u[0] + u[1])).cos(),
        0.3 * a * tau * g * (tau * g * (u[0] + u[1])).cos(),
        0.0,
        -b * tau * g * (tau * g * u[1]).sin(),
    ];
    (s, j)
}

/// Curved elements every `h` texels on a `w`×`w` texture (σh = 0.4247 h), σr = `sigma_r`.
pub fn lattice(w: u32, h: f32, sigma_r: f32) -> Vec<Element> {
    let n = (w as f32 / h).round() as u32;
    let hu = h / w as f32;
    let sh = 0.4247 * hu;
    let mut out = Vec::new();
    for r in 0..n {
        for c in 0..n {
            let u = [(c as f32 + 0.5) * hu, (r as f32 + 0.5) * hu];
            let (s, j) = field(u, 0.15, 3.0, 0.1, 2.0);
            out.push(Element::curved(u, s, j, [sh, sh], sigma_r, hu * hu));
        }
    }
    out
}

/// A median-split BVH over `elems` (reordered into leaf order), leaves of at most 4 elements.
pub fn build_bvh(elems: &mut [Element]) -> Vec<Node> {
    fn rec(nodes: &mut Vec<Node>, elems: &mut [Element], idx: usize, start: usize) {
        if elems.len() <= 4 {
            nodes[idx] = Node { first: start as u32, count: elems.len() as u32, ..Node::default() };
            return;
        }
        let span = |a: usize| {
            let (lo, hi) = elems.iter().fold((f32::MAX, f32::MIN), |(l, h), e| (l.min(e.u[a]), h.max(e.u[a])));
            hi - lo
        };
        let axis = if span(0) >= span(1) { 0 } else { 1 };
        elems.sort_by(|x, y| x.u[axis].total_cmp(&y.u[axis]));
        let mid = elems.len() / 2;
        let c = nodes.len();
        nodes.push(Node::default());
        nodes.push(Node::default());
        nodes[idx] = Node { first: c as u32, count: 0, ..Node::default() };
        let (l, r) = elems.split_at_mut(mid);
        rec(nodes, l, c, start);
        rec(nodes, r, c + 1, start + mid);
    }
    let mut nodes = vec![Node::default()];
    rec(&mut nodes, elems, 0, 0);
    nodes
}

/// A lattice mixture with its BVH, kept alive for a view.
pub struct Lattice {
    pub elements: Vec<Element>,
    pub nodes: Vec<Node>,
    pub width: u32,
    pub spacing: f32,
}

impl Lattice {
    pub fn new(w: u32, h: f32, sigma_r: f32) -> Self {
        let mut elements = lattice(w, h, sigma_r);
        let nodes = build_bvh(&mut elements);
        Lattice { elements, nodes, width: w, spacing: h }
    }
    pub fn view(&self, wrap: WrapMode) -> MixtureView<'_> {
        let level = LevelRef::new(0, self.spacing, &self.elements, &self.nodes).expect("valid lattice");
        MixtureView::from_level_refs(vec![level], self.width, self.width, wrap).expect("valid view")
    }
}

/// Deterministic uniforms in [0, 1).
pub struct Uniforms(rand_pcg::Pcg64);

impl Uniforms {
    pub fn new(seed: u64) -> Self {
        Uniforms(rand_pcg::Pcg64::seed_from_u64(seed))
    }
    pub fn next(&mut self) -> f32 {
        (self.0.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }
}

/// ∫ f(s) ds over [c − r, c + r]² by the midpoint rule on an n×n grid (f64 accumulation).
pub fn integrate(c: [f32; 2], r: f32, n: usize, mut f: impl FnMut([f32; 2]) -> f32) -> f64 {
    let step = 2.0 * r / n as f32;
    let mut sum = 0.0f64;
    for i in 0..n {
        for j in 0..n {
            let s = [c[0] - r + (i as f32 + 0.5) * step, c[1] - r + (j as f32 + 0.5) * step];
            sum += f(s) as f64;
        }
    }
    sum * (step as f64) * (step as f64)
}

/// ln Γ(x) (Lanczos, g = 7).
fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    let x = x - 1.0;
    let t = x + 7.5;
    let mut a = G[0];
    for (i, g) in G.iter().enumerate().skip(1) {
        a += g / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Upper regularized incomplete gamma Q(a, x) (Numerical Recipes §6.2: series below a + 1,
/// continued fraction above).
fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let gln = ln_gamma(a);
    if x < a + 1.0 {
        let (mut ap, mut del, mut sum) = (a, 1.0 / a, 1.0 / a);
        for _ in 0..10_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        1.0 - sum * (-x + a * x.ln() - gln).exp()
    } else {
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / 1e-300;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < 1e-300 {
                d = 1e-300;
            }
            c = b + an / c;
            if c.abs() < 1e-300 {
                c = 1e-300;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-15 {
                break;
            }
        }
        (-x + a * x.ln() - gln).exp() * h
    }
}

/// Mitsuba-3-style chi-square test: observed vs expected counts per cell, cells with expected
/// count < 5 pooled into one; returns the p-value of the statistic with (cells − 1) dof.
pub fn chi2_pvalue(observed: &[f64], expected: &[f64]) -> f64 {
    let (mut chi2, mut dof) = (0.0, 0usize);
    let (mut pool_o, mut pool_e) = (0.0, 0.0);
    for (&o, &e) in observed.iter().zip(expected) {
        if e < 5.0 {
            pool_o += o;
            pool_e += e;
        } else {
            chi2 += (o - e) * (o - e) / e;
            dof += 1;
        }
    }
    if pool_e > 0.0 {
        chi2 += (pool_o - pool_e) * (pool_o - pool_e) / pool_e.max(5.0);
        dof += 1;
    }
    gamma_q((dof.saturating_sub(1)) as f64 / 2.0, chi2 / 2.0)
}

/// Chi-square goodness of fit of a sampler of `s` against its density (Mitsuba 3's
/// ChiSquareTest): `cells × cells` cells over `[−r, r]²` plus one cell for everything outside
/// (and failed draws), expected counts from integrating `pdf` per cell (4×4 midpoints). Returns
/// the p-value of `samples` draws of `sample(u1, u2, u3)`.
pub fn sampler_chi2_pvalue(
    rng: &mut Uniforms,
    cells: usize,
    r: f32,
    samples: usize,
    mut sample: impl FnMut(f32, f32, f32) -> Option<glam::Vec2>,
    pdf: impl Fn(glam::Vec2) -> f32,
) -> f64 {
    let outside = cells * cells;
    let mut observed = vec![0.0f64; outside + 1];
    for _ in 0..samples {
        let cell = match sample(rng.next(), rng.next(), rng.next()) {
            Some(s) => {
                let i = ((s.x + r) / (2.0 * r) * cells as f32).floor();
                let j = ((s.y + r) / (2.0 * r) * cells as f32).floor();
                if (0.0..cells as f32).contains(&i) && (0.0..cells as f32).contains(&j) {
                    j as usize * cells + i as usize
                } else {
                    outside
                }
            }
            None => outside,
        };
        observed[cell] += 1.0;
    }
    let h = 2.0 * r / cells as f32;
    let mut expected = vec![0.0f64; outside + 1];
    let mut inside = 0.0;
    for j in 0..cells {
        for i in 0..cells {
            let cc = [-r + (i as f32 + 0.5) * h, -r + (j as f32 + 0.5) * h];
            let p = integrate(cc, 0.5 * h, 4, |s| pdf(glam::Vec2::from(s)));
            expected[j * cells + i] = p * samples as f64;
            inside += p;
        }
    }
    expected[outside] = (1.0 - inside).max(0.0) * samples as f64;
    chi2_pvalue(&observed, &expected)
}

#[test]
fn chi2_pvalue_matches_known_quantile() {
    // χ²(10 dof) has its 0.05 upper quantile at 18.307.
    assert!((gamma_q(5.0, 18.307 / 2.0) - 0.05).abs() < 1e-4);
}
