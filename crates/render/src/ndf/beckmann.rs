//! The Beckmann distribution with exact Smith masking.

use std::f32::consts::PI;

use glam::Vec3;

/// Isotropic Beckmann distribution of roughness `alpha` (RMS slope·√2).
///
/// D(h) = exp(−tan²θh / α²) / (π α² cos⁴θh) (Walter et al. 2007, "Microfacet models for
/// refraction through rough surfaces", eq. 25). Sampling draws `h` with density D(h) cosθh
/// (eq. 28–29: tan²θh = −α² ln(1 − u₀), φh = 2π u₁). Masking is the exact Smith form for
/// Beckmann (Walter et al. 2007, eq. 26/27 before their rational approximation):
/// Λ(ω) = (erf(a) − 1)/2 + exp(−a²)/(2a√π) with a = 1/(α tanθω), G1 = 1/(1 + Λ), and the
/// height-correlated G = 1/(1 + Λ(ωo) + Λ(ωi)) (Heitz 2014, "Understanding the masking-shadowing
/// function", eq. 99).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Beckmann {
    pub alpha: f32,
}

/// erf(x) by Abramowitz & Stegun 7.1.26 (absolute error below 1.5·10⁻⁷).
pub fn erf(x: f32) -> f32 {
    let s = x.signum();
    let x = x.abs();
    let t = 1.0 / (1.0 + 0.327_591_1 * x);
    let y =
        1.0 - (((((1.061_405_4 * t - 1.453_152_1) * t) + 1.421_413_8) * t - 0.284_496_74) * t + 0.254_829_6) * t * (-x * x).exp();
    s * y
}

impl Beckmann {
    /// Roughness below 10⁻⁴ is raised to 10⁻⁴ so that D stays representable in f32.
    pub fn new(alpha: f32) -> Self {
        Beckmann { alpha: if alpha.is_finite() { alpha.max(1e-4) } else { 1.0 } }
    }

    pub fn d(&self, h: Vec3) -> f32 {
        let cos2 = h.z * h.z;
        if h.z <= 0.0 || cos2 < 1e-12 {
            return 0.0;
        }
        let tan2 = (1.0 - cos2).max(0.0) / cos2;
        let a2 = self.alpha * self.alpha;
        let d = (-tan2 / a2).exp() / (PI * a2 * cos2 * cos2);
        if d.is_finite() { d } else { 0.0 }
    }

    pub fn sample(&self, _wo: Vec3, u: [f32; 3]) -> Option<(Vec3, f32)> {
        let tan2 = -self.alpha * self.alpha * (1.0 - u[0]).ln();
        let cos = 1.0 / (1.0 + tan2).sqrt();
        let sin = (1.0 - cos * cos).max(0.0).sqrt();
        let phi = 2.0 * PI * u[1];
        let h = Vec3::new(sin * phi.cos(), sin * phi.sin(), cos);
        let pdf = self.d(h) * cos;
        (pdf > 0.0 && pdf.is_finite()).then_some((h, pdf))
    }

    pub fn pdf(&self, wo: Vec3, h: Vec3) -> f32 {
        self.pdf_given_d(wo, h, self.d(h))
    }

    /// [`Beckmann::pdf`] given `d` = D(h) already evaluated: D(h) cosθh.
    #[inline]
    pub fn pdf_given_d(&self, _wo: Vec3, h: Vec3, d: f32) -> f32 {
        d * h.z.max(0.0)
    }

    /// Smith Λ(ω) for the exact Beckmann form.
    pub fn lambda(&self, w: Vec3) -> f32 {
        let cos2 = w.z * w.z;
        let sin2 = (1.0 - cos2).max(0.0);
        if sin2 <= 0.0 {
            return 0.0;
        }
        let a = w.z.abs() / (self.alpha * sin2.sqrt());
        if a > 8.0 {
            return 0.0;
        }
        if a < 1e-7 {
            return f32::INFINITY;
        }
        0.5 * (erf(a) - 1.0) + (-a * a).exp() / (2.0 * a * PI.sqrt())
    }

    pub fn g1(&self, w: Vec3, h: Vec3) -> f32 {
        if w.dot(h) * w.z <= 0.0 {
            return 0.0;
        }
        1.0 / (1.0 + self.lambda(w))
    }

    pub fn g(&self, wo: Vec3, wi: Vec3, h: Vec3) -> f32 {
        if wo.dot(h) * wo.z <= 0.0 || wi.dot(h) * wi.z <= 0.0 {
            return 0.0;
        }
        1.0 / (1.0 + self.lambda(wo) + self.lambda(wi))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erf_matches_tabulated_values() {
        for (x, e) in [(0.0f32, 0.0f32), (0.5, 0.520_499_9), (1.0, 0.842_700_8), (2.0, 0.995_322_3), (-1.0, -0.842_700_8)] {
            assert!((erf(x) - e).abs() < 3e-7, "erf({x})");
        }
    }

    /// ∫ D(h) cosθh dω = 1, and the Smith relation ∫ G1(ωo, h) max(0, ωo·h) D(h) dω = cosθo
    /// (Heitz 2014, eq. 2), by midpoint quadrature in (θ, φ) whose error is far below 10⁻³.
    #[test]
    fn beckmann_is_normalised_and_smith_masking_projects_correctly() {
        for alpha in [0.1f32, 0.3, 0.8] {
            let b = Beckmann::new(alpha);
            let wo = Vec3::new(0.6, 0.0, 0.8);
            let (nt, np) = (2000, 256);
            let (mut norm, mut proj) = (0.0f64, 0.0f64);
            for i in 0..nt {
                let theta = (i as f32 + 0.5) / nt as f32 * PI / 2.0;
                for j in 0..np {
                    let phi = (j as f32 + 0.5) / np as f32 * 2.0 * PI;
                    let h = Vec3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos());
                    let dw = (theta.sin() * (PI / 2.0 / nt as f32) * (2.0 * PI / np as f32)) as f64;
                    let d = b.d(h) as f64;
                    norm += d * h.z as f64 * dw;
                    proj += (b.g1(wo, h) * wo.dot(h).max(0.0)) as f64 * d * dw;
                }
            }
            assert!((norm - 1.0).abs() < 2e-3, "alpha {alpha}: {norm}");
            assert!((proj - 0.8).abs() < 2e-3, "alpha {alpha}: {proj}");
        }
    }
}
