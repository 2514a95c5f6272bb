//! Pearson's chi-square goodness-of-fit test, after Mitsuba 3's `ChiSquareTest` (`chi2.py` and
//! `math::chi2`), and the binned tests of samplers built on it.
//!
//! **The statistic.** For cells with observed counts `O_k` and expected counts `E_k` (the
//! density integrated over the cell times the number of samples), `χ² = Σ (O_k − E_k)² / E_k`
//! is approximately chi-square distributed with (cells − 1) degrees of freedom when the sampler
//! draws from the density (one constraint: both sides sum to the number of samples).
//!
//! **Pooling.** The approximation needs every cell's expected count to be large; the usual rule
//! (Cochran 1954, Mitsuba's `min_expected_frequency`) asks for at least 5. Cells are therefore
//! visited in increasing order of expected count and merged into groups: a group closes as soon
//! as its expected count reaches [`MIN_EXPECTED`] (a cell expected at 5 or more is a group of its
//! own), and a last group still below 5 joins the group closed before it. Every observation is
//! counted (Mitsuba drops that last remainder), every group's expected count is at least 5, and
//! the tails are split into as many groups as their mass allows, so a sampler that puts too much
//! or too little in the tails is seen there. Degrees of freedom: groups − 1. A test with fewer
//! than two groups cannot reject anything and reports a NaN p-value, which fails every
//! `p > α` assertion.
//!
//! **Many tests.** A suite of `m` independent tests at an overall false-alarm rate α uses
//! [`sidak`]`(α, m) = 1 − (1 − α)^{1/m}` per test (Šidák 1967).

use glam::{Vec2, Vec3};
use rand_core::RngCore;

use crate::Uniforms;
use crate::quadrature::integrate;

/// Cells expected below this many samples are pooled.
pub const MIN_EXPECTED: f64 = 5.0;

/// The outcome of [`test()`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Chi2 {
    pub statistic: f64,
    /// Groups − 1.
    pub dof: usize,
    /// `P(χ²_dof ≥ statistic)`; NaN when `dof` is 0.
    pub p_value: f64,
    /// Cells that were merged into groups of several cells.
    pub pooled_cells: usize,
}

/// Pearson's test of `observed` against `expected` counts (same length), pooled as described in
/// the module documentation.
pub fn test(observed: &[f64], expected: &[f64]) -> Chi2 {
    let mut order: Vec<usize> = (0..observed.len().min(expected.len())).collect();
    order.sort_by(|&a, &b| expected[a].total_cmp(&expected[b]).then(a.cmp(&b)));
    // Groups as (observed, expected, cells), in increasing order of expected count.
    let mut groups: Vec<(f64, f64, usize)> = Vec::new();
    let mut open = (0.0, 0.0, 0usize);
    for k in order {
        open = (open.0 + observed[k], open.1 + expected[k], open.2 + 1);
        if open.1 >= MIN_EXPECTED {
            groups.push(open);
            open = (0.0, 0.0, 0);
        }
    }
    if open.2 > 0 {
        match groups.last_mut() {
            Some(last) => *last = (last.0 + open.0, last.1 + open.1, last.2 + open.2),
            None => groups.push(open),
        }
    }
    let statistic: f64 = groups.iter().filter(|g| g.1 > 0.0).map(|(o, e, _)| (o - e) * (o - e) / e).sum();
    let dof = groups.len().saturating_sub(1);
    let pooled_cells = groups.iter().filter(|g| g.2 > 1).map(|g| g.2).sum();
    let p_value = if dof == 0 { f64::NAN } else { gamma_q(dof as f64 / 2.0, statistic / 2.0) };
    Chi2 { statistic, dof, p_value, pooled_cells }
}

/// The p-value of [`test()`].
pub fn p_value(observed: &[f64], expected: &[f64]) -> f64 {
    test(observed, expected).p_value
}

/// Šidák-corrected per-test significance for an overall false-alarm rate `alpha` over `tests`
/// independent tests.
pub fn sidak(alpha: f64, tests: usize) -> f64 {
    1.0 - (1.0 - alpha).powf(1.0 / tests as f64)
}

/// ln Γ(x) by the Lanczos approximation (g = 7, n = 9; relative error below 1e-13), with the
/// reflection formula below 1/2.
pub fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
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
    if x < 0.5 {
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + 7.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// The upper regularised incomplete gamma function Q(a, x) (Numerical Recipes §6.2: series for
/// x < a + 1, continued fraction otherwise).
pub fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let gln = ln_gamma(a);
    if x < a + 1.0 {
        let (mut sum, mut del, mut ap) = (1.0 / a, 1.0 / a, a);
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
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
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

/// Chi-square test of a sampler of points of the plane against its density: `samples` draws of
/// `sample` (three uniforms in, `None` for a failed draw) binned on `cells × cells` cells over the
/// square `[c − r, c + r]²` plus one cell for everything outside and every failed draw; expected
/// counts from `pdf` integrated per cell by a 4 × 4 midpoint rule, the outside cell taking the
/// rest of the unit mass. Returns the p-value of [`test()`].
pub fn plane_p_value<R: RngCore>(
    rng: &mut Uniforms<R>,
    c: [f32; 2],
    r: f32,
    cells: usize,
    samples: usize,
    mut sample: impl FnMut([f32; 3]) -> Option<Vec2>,
    pdf: impl Fn(Vec2) -> f32,
) -> f64 {
    let outside = cells * cells;
    let mut observed = vec![0.0f64; outside + 1];
    let (x0, y0) = (c[0] - r, c[1] - r);
    for _ in 0..samples {
        let cell = match sample(rng.next3()) {
            Some(s) => {
                let i = ((s.x - x0) / (2.0 * r) * cells as f32).floor();
                let j = ((s.y - y0) / (2.0 * r) * cells as f32).floor();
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
            let cc = [x0 + (i as f32 + 0.5) * h, y0 + (j as f32 + 0.5) * h];
            let p = integrate(cc, 0.5 * h, 4, |s| pdf(Vec2::from(s)));
            expected[j * cells + i] = p * samples as f64;
            inside += p;
        }
    }
    expected[outside] = (1.0 - inside).max(0.0) * samples as f64;
    p_value(&observed, &expected)
}

fn direction(theta: f64, phi: f64) -> Vec3 {
    Vec3::new((theta.sin() * phi.cos()) as f32, (theta.sin() * phi.sin()) as f32, theta.cos() as f32)
}

/// Chi-square test of a sampler of unit directions against its solid-angle density: `samples`
/// draws of `sample` binned on a 24 × 48 (θ, φ) grid over θ ∈ [0, θmax], expected counts from
/// `pdf` integrated per cell by a 12 × 6 midpoint rule in (θ, φ) with the sin θ Jacobian, and one
/// cell for failed draws expected to hold `samples · (1 − ∫pdf)`. Returns the p-value of [`test()`].
pub fn sphere_p_value<R: RngCore>(
    rng: &mut Uniforms<R>,
    samples: usize,
    theta_max: f64,
    sample: impl FnMut(&mut Uniforms<R>) -> Option<Vec3>,
    pdf: impl Fn(Vec3) -> f64,
) -> f64 {
    sphere_p_value_with(rng, samples, theta_max, [12, 6], sample, pdf)
}

/// [`sphere_p_value`] with a `quadrature[0] × quadrature[1]` midpoint rule per cell in (θ, φ):
/// a finer rule for densities whose lobes are narrower than a cell (sharp lobes seen at grazing
/// angles), where 12 × 6 points misjudge the expected counts.
pub fn sphere_p_value_with<R: RngCore>(
    rng: &mut Uniforms<R>,
    samples: usize,
    theta_max: f64,
    quadrature: [usize; 2],
    mut sample: impl FnMut(&mut Uniforms<R>) -> Option<Vec3>,
    pdf: impl Fn(Vec3) -> f64,
) -> f64 {
    use std::f64::consts::PI;
    let (nt, np) = (24usize, 48usize);
    let mut obs = vec![0.0f64; nt * np + 1];
    for _ in 0..samples {
        match sample(rng) {
            Some(w) => {
                let theta = (w.z as f64).clamp(-1.0, 1.0).acos();
                let phi = (w.y as f64).atan2(w.x as f64).rem_euclid(2.0 * PI);
                let i = ((theta / theta_max * nt as f64) as usize).min(nt - 1);
                let j = ((phi / (2.0 * PI) * np as f64) as usize).min(np - 1);
                obs[i * np + j] += 1.0;
            }
            None => obs[nt * np] += 1.0,
        }
    }
    let (dt, dp) = (theta_max / nt as f64, 2.0 * PI / np as f64);
    let [st, sp] = quadrature;
    let mut exp = vec![0.0f64; nt * np + 1];
    let mut total = 0.0;
    for i in 0..nt {
        for j in 0..np {
            let mut s = 0.0;
            for a in 0..st {
                let theta = (i as f64 + (a as f64 + 0.5) / st as f64) * dt;
                for b in 0..sp {
                    let phi = (j as f64 + (b as f64 + 0.5) / sp as f64) * dp;
                    s += pdf(direction(theta, phi)) * theta.sin();
                }
            }
            let cell = s * dt * dp / (st * sp) as f64;
            exp[i * np + j] = cell * samples as f64;
            total += cell;
        }
    }
    exp[nt * np] = (1.0 - total).max(0.0) * samples as f64;
    p_value(&obs, &exp)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_q_matches_known_chi_square_tail_values() {
        // P(χ²₂ > 2 ln 20) = 0.05 exactly; χ²₁₀ tail at 18.307 is 0.05 (tables).
        assert!((gamma_q(1.0, 20f64.ln()) - 0.05).abs() < 1e-12);
        assert!((gamma_q(5.0, 18.307 / 2.0) - 0.05).abs() < 1e-4);
    }

    #[test]
    fn pooling_keeps_every_observation_and_every_group_at_five_expected() {
        // Expected 1, 2, 3, 4, 10, 20 in increasing order: {1, 2, 3} reaches 6, {4, 10} 14, {20}.
        let e = [20.0, 1.0, 10.0, 2.0, 3.0, 4.0];
        let o = [21.0, 2.0, 9.0, 1.0, 3.0, 4.0];
        let t = test(&o, &e);
        assert_eq!((t.dof, t.pooled_cells), (2, 5));
        let want = (6.0 - 6.0f64).powi(2) / 6.0 + (13.0 - 14.0f64).powi(2) / 14.0 + (21.0 - 20.0f64).powi(2) / 20.0;
        assert!((t.statistic - want).abs() < 1e-12, "{} vs {want}", t.statistic);
        // Too little mass for two groups: no degrees of freedom.
        assert!(test(&[1.0, 2.0], &[1.0, 2.0]).p_value.is_nan());
    }

    /// A 2D Gaussian sampler by Box–Muller with standard deviation `sd`.
    fn gaussian(sd: f32) -> impl Fn([f32; 3]) -> Option<Vec2> {
        move |u| {
            let r = sd * (-2.0 * (1.0 - u[0]).ln()).sqrt();
            let (s, c) = (std::f32::consts::TAU * u[1]).sin_cos();
            Some(Vec2::new(r * c, r * s))
        }
    }

    fn gaussian_pdf(sd: f32) -> impl Fn(Vec2) -> f32 {
        move |s| (-0.5 * s.length_squared() / (sd * sd)).exp() / (std::f32::consts::TAU * sd * sd)
    }

    #[test]
    fn the_plane_test_accepts_a_correct_sampler_and_rejects_a_three_percent_wider_one() {
        // The size of the tests of pnd-query's samplers: 40² cells, 100 000 samples.
        let level = sidak(0.01, 3);
        for seed in 0..3 {
            let mut u = Uniforms::new(seed);
            let p = plane_p_value(&mut u, [0.0, 0.0], 0.45, 40, 100_000, gaussian(0.1), gaussian_pdf(0.1));
            assert!(p > level, "seed {seed}: correct sampler rejected, p = {p}");
            let mut u = Uniforms::new(seed);
            let p = plane_p_value(&mut u, [0.0, 0.0], 0.45, 40, 100_000, gaussian(0.103), gaussian_pdf(0.1));
            assert!(p < level, "seed {seed}: a 3% wider sampler passes, p = {p}");
        }
    }
}
