//! The mass of a 2D Gaussian over an ellipse: how much of a footprint P-NDF term reflects a
//! sphere light, whose half vectors fill (to first order) an ellipse of the s-plane
//! (docs/glints.md, "Sphere lights in closed form").
//!
//! The method is exact along rays from the Gaussian's mean (the 2D normal's radial integral has a
//! closed form) and numerical only around the ellipse's boundary; see [`gaussian_mass`].

use glam::Vec2;
use pnd_format::Sym2;

/// An ellipse `{c + M v : |v| ≤ 1}` of the s-plane, `M` row-major.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ellipse {
    pub c: Vec2,
    pub m: [f32; 4],
}

impl Ellipse {
    /// `c + M v`.
    pub fn point(&self, v: Vec2) -> Vec2 {
        self.c + Vec2::new(self.m[0] * v.x + self.m[1] * v.y, self.m[2] * v.x + self.m[3] * v.y)
    }

    /// `v = M⁻¹ (s − c)`, or `None` when `M` is singular.
    pub fn coordinates(&self, s: Vec2) -> Option<Vec2> {
        let det = self.m[0] * self.m[3] - self.m[1] * self.m[2];
        if !(det.abs() > 0.0 && det.is_finite()) {
            return None;
        }
        let d = s - self.c;
        Some(Vec2::new(self.m[3] * d.x - self.m[1] * d.y, self.m[0] * d.y - self.m[2] * d.x) / det)
    }

    /// The semi-axes `(minor, major)`: the singular values of `M` ([`singular_values`]).
    pub fn semi_axes(&self) -> (f32, f32) {
        singular_values(self.m)
    }

    /// Half-widths of the axis-aligned box around the ellipse: `√(M_k0² + M_k1²)`.
    pub fn half_extent(&self) -> Vec2 {
        Vec2::new(self.m[0].hypot(self.m[1]), self.m[2].hypot(self.m[3]))
    }
}

/// The singular values `(σ_min, σ_max)` of the row-major 2×2 matrix `m`: with `f = ‖m‖_F²` and
/// `d = |det m|`, `σ_max² = ½ (f + √(f² − 4d²))` and `σ_min = d / σ_max` (0 for a zero matrix).
pub fn singular_values(m: [f32; 4]) -> (f32, f32) {
    let f = m.iter().map(|x| x * x).sum::<f32>();
    let det = (m[0] * m[3] - m[1] * m[2]).abs();
    let smax = (0.5 * (f + (f * f - 4.0 * det * det).max(0.0).sqrt())).sqrt();
    (if smax > 0.0 { det / smax } else { 0.0 }, smax)
}

/// Beyond this radius the standard normal keeps 1.5·10⁻⁸ of its mass.
const CLIP: f32 = 6.0;

/// Boundary points per unit of whitened boundary length (at least [`MIN_POINTS`], at most
/// [`MAX_POINTS`]): 1.5 per standard deviation where the boundary passes the mean, as accurate as a
/// 600² quadrature (the test's differences are the same from 1.5 to 8).
const POINTS_PER_UNIT: f32 = 1.5;
const MIN_POINTS: usize = 16;
const MAX_POINTS: usize = 512;

/// The standard normal's mass within radius `r = √r2` of the origin, truncated at `trunc`:
/// `1 − exp(−min(r, trunc)²/2)` (chi-square with 2 degrees of freedom).
fn radial(r2: f32, trunc: f32) -> f32 {
    -(-0.5 * r2.min(trunc * trunc)).exp_m1()
}

/// `P(X ∈ e)` for `X ~ N(mean, cov)` truncated at Mahalanobis radius `trunc` and renormalised
/// (`trunc = ∞` for the plain Gaussian), `cov` = (xx, xy, yy); 0 when `cov` or `e` is degenerate
/// or anything is not finite.
///
/// In whitened coordinates (`Σ = L Lᵀ`, `z = L⁻¹ (s − μ)`) the ellipse is
/// `{z_c + M' v : |v| ≤ 1}`, `z_c = L⁻¹ (c − μ)`, `M' = L⁻¹ M`. The standard normal's radial
/// integral is exact, `∫₀^r φ₂ ρ dρ = F(r)/(2π)`, `F(r) = 1 − e^{−min(r, trunc)²/2}`, so by
/// Green's theorem the mass is one integral around the boundary `z(ψ) = z_c + M'(cos ψ, sin ψ)`:
///
/// ```text
/// P = 1/(2π K) ∮ F(|z|) dθ = 1/(2π K) ∫₀^{2π} F(|z|)/|z|² · (z × z′) dψ,   K = F(∞),
/// ```
///
/// whether the mean (the origin) is inside or outside. `F(r)/r²` is smooth (→ ½ at 0), so the
/// periodic integrand is smooth in ψ and the trapezoid rule converges fast; its points are
/// spaced by the boundary's whitened length ([`POINTS_PER_UNIT`]).
pub fn gaussian_mass(mean: Vec2, cov: [f32; 3], e: &Ellipse, trunc: f32) -> f32 {
    let (l00, l10, l11) = Sym2::from_array(cov).cholesky();
    if !(l00 > 0.0 && l00.is_finite() && l11 > 0.0 && l11.is_finite()) {
        return 0.0;
    }
    // L⁻¹ = [[1/l00, 0], [−l10/(l00 l11), 1/l11]].
    let (i00, i10, i11) = (1.0 / l00, -l10 / (l00 * l11), 1.0 / l11);
    let d = e.c - mean;
    let zc = Vec2::new(i00 * d.x, i10 * d.x + i11 * d.y);
    let m = [i00 * e.m[0], i00 * e.m[1], i10 * e.m[0] + i11 * e.m[2], i10 * e.m[1] + i11 * e.m[3]];
    let det_m = m[0] * m[3] - m[1] * m[2];
    if !(det_m.abs() > 0.0 && det_m.is_finite() && zc.is_finite()) {
        return 0.0;
    }
    // The ellipse's points lie within σ_max(M') of z_c: nothing when all of them are beyond
    // the truncation (or beyond CLIP).
    let (smin, smax) = singular_values(m);
    let dist = zc.length();
    if dist - smax >= trunc.min(CLIP) {
        return 0.0;
    }
    // The whole truncation disc (or the CLIP disc) inside: everything.
    if smin >= dist + trunc.min(CLIP) {
        return 1.0;
    }
    let n = ((core::f32::consts::TAU * smax * POINTS_PER_UNIT).ceil() as usize).clamp(MIN_POINTS, MAX_POINTS);
    let step = core::f32::consts::TAU / n as f32;
    let (sd, cd) = step.sin_cos();
    // (cos ψ, sin ψ) by rotation, re-anchored every 32 steps against drift.
    let (mut cs, mut sn) = (1.0f32, 0.0f32);
    // Beyond the truncation radius F is the constant K: no exponential there.
    let t2 = trunc * trunc;
    let k = if trunc.is_finite() { radial(t2, trunc) } else { 1.0 };
    let mut acc = 0.0f32;
    for i in 0..n {
        if i % 32 == 0 {
            (sn, cs) = (i as f32 * step).sin_cos();
        }
        let z = zc + Vec2::new(m[0] * cs + m[1] * sn, m[2] * cs + m[3] * sn);
        let zp = Vec2::new(m[1] * cs - m[0] * sn, m[3] * cs - m[2] * sn);
        let r2 = z.length_squared();
        let h = if r2 >= t2 {
            k / r2
        } else if r2 > 1e-12 {
            radial(r2, trunc) / r2
        } else {
            0.5
        };
        acc += h * (z.x * zp.y - z.y * zp.x);
        (cs, sn) = (cs * cd - sn * sd, sn * cd + cs * sd);
    }
    (acc.abs() * step / (core::f32::consts::TAU * k)).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Midpoint quadrature of the Gaussian density over the ellipse on a fine grid.
    fn brute(mean: Vec2, cov: [f32; 3], e: &Ellipse) -> f64 {
        let n = 600;
        let det = (cov[0] * cov[2] - cov[1] * cov[1]) as f64;
        let mut sum = 0.0f64;
        for i in 0..n {
            for j in 0..n {
                let v = Vec2::new((i as f32 + 0.5) / n as f32 * 2.0 - 1.0, (j as f32 + 0.5) / n as f32 * 2.0 - 1.0);
                if v.length_squared() > 1.0 {
                    continue;
                }
                let s = e.point(v) - mean;
                let (x, y) = (s.x as f64, s.y as f64);
                let q = (cov[2] as f64 * x * x - 2.0 * cov[1] as f64 * x * y + cov[0] as f64 * y * y) / det;
                sum += (-0.5 * q).exp() / (std::f64::consts::TAU * det.sqrt());
            }
        }
        let jac = (e.m[0] * e.m[3] - e.m[1] * e.m[2]).abs() as f64;
        sum * jac * (2.0 / n as f64).powi(2)
    }

    /// Gaussians narrow and wide against the ellipse, centred inside, on the boundary and
    /// outside, with correlated covariances and sheared ellipses: within 3·10⁻³ of a 600²
    /// midpoint quadrature (whose own error, 1.8·10⁻³ at most here, is what remains: the
    /// difference does not change from 1.5 to 8 boundary points per unit).
    #[test]
    fn gaussian_mass_over_an_ellipse_matches_quadrature() {
        let ellipses = [
            Ellipse { c: Vec2::new(0.1, -0.05), m: [0.02, 0.0, 0.0, 0.02] },
            Ellipse { c: Vec2::new(0.0, 0.0), m: [0.03, 0.01, -0.004, 0.012] },
            Ellipse { c: Vec2::new(0.3, 0.2), m: [0.05, 0.0, 0.02, 0.004] },
        ];
        let covs = [[1e-6f32, 0.0, 1e-6], [4e-5, 1e-5, 2.5e-5], [4e-4, -1e-4, 1e-4], [1e-2, 0.0, 1e-2], [2.5e-5, 0.0, 4e-6]];
        let mut checked = 0;
        let mut worst = 0.0f64;
        for e in &ellipses {
            for cov in covs {
                for off in [Vec2::ZERO, Vec2::new(1.0, 0.0), Vec2::new(0.7, 0.7), Vec2::new(0.0, -1.3), Vec2::new(2.5, 0.5)] {
                    let mean = e.point(off);
                    let got = gaussian_mass(mean, cov, e, f32::INFINITY) as f64;
                    let want = brute(mean, cov, e);
                    worst = worst.max((got - want).abs());
                    assert!((got - want).abs() <= 3e-3, "cov {cov:?} ellipse {e:?} offset {off}: {got} vs {want}");
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 75);
        eprintln!("largest difference {worst:.2e}");
    }

    #[test]
    fn degenerate_inputs_give_zero_not_nan() {
        let e = Ellipse { c: Vec2::ZERO, m: [0.01, 0.0, 0.0, 0.01] };
        assert_eq!(gaussian_mass(Vec2::ZERO, [0.0, 0.0, 0.0], &e, 4.0), 0.0);
        assert_eq!(gaussian_mass(Vec2::ZERO, [1e-4, 1e-4, 1e-4], &e, 4.0), 0.0);
        assert_eq!(gaussian_mass(Vec2::NAN, [1e-4, 0.0, 1e-4], &e, 4.0), 0.0);
        assert_eq!(gaussian_mass(Vec2::ZERO, [1e-4, 0.0, 1e-4], &Ellipse { c: Vec2::ZERO, m: [0.0; 4] }, 4.0), 0.0);
    }
}
