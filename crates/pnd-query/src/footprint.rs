//! The pixel footprint: a normalized 2D Gaussian over texture space.

use glam::Vec2;

/// A footprint `Gp(u) = N(u; center, cov)` in UV units (Yan et al. 2016, §3: the pixel's
/// Gaussian footprint projected into texture space). `cov` is the symmetric 2×2 covariance
/// `(xx, xy, yy)` in UV².
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Footprint {
    pub center: Vec2,
    pub cov: [f32; 3],
}

impl Footprint {
    /// An isotropic footprint with standard deviation `sigma_uv` (UV units) on both axes.
    pub fn isotropic(center: Vec2, sigma_uv: f32) -> Self {
        let v = sigma_uv * sigma_uv;
        Footprint { center, cov: [v, 0.0, v] }
    }

    /// An isotropic footprint of `sigma_texels` level-0 texels on a `width`×`height` texture
    /// (σ_u = S/width, σ_v = S/height).
    pub fn isotropic_texels(center: Vec2, sigma_texels: f32, width: u32, height: u32) -> Self {
        let su = sigma_texels / width as f32;
        let sv = sigma_texels / height as f32;
        Footprint { center, cov: [su * su, 0.0, sv * sv] }
    }

    /// A footprint whose covariance is `a aᵀ + b bᵀ` for two UV-space axes, e.g. the UV ray
    /// differentials ∂u/∂x and ∂u/∂y of a pixel (each taken as one standard deviation).
    pub fn from_axes(center: Vec2, a: Vec2, b: Vec2) -> Self {
        Footprint { center, cov: [a.x * a.x + b.x * b.x, a.x * a.y + b.x * b.y, a.y * a.y + b.y * b.y] }
    }

    /// An anisotropic footprint with standard deviations `sx`, `sy` (texels) along axes rotated by
    /// `angle` radians from the texture's x axis: covariance `R diag(sx², sy²) Rᵀ`, converted to UV.
    pub fn anisotropic_texels(center: Vec2, sx: f32, sy: f32, angle: f32, width: u32, height: u32) -> Self {
        let (sn, cs) = angle.sin_cos();
        let a = Vec2::new(cs * sx / width as f32, sn * sx / height as f32);
        let b = Vec2::new(-sn * sy / width as f32, cs * sy / height as f32);
        Self::from_axes(center, a, b)
    }

    /// True when the centre is finite and the covariance is finite and positive semi-definite.
    pub fn is_valid(&self) -> bool {
        let [xx, xy, yy] = self.cov;
        self.center.is_finite()
            && [xx, xy, yy].iter().all(|v| v.is_finite())
            && xx >= 0.0
            && yy >= 0.0
            && (xx as f64) * (yy as f64) - (xy as f64) * (xy as f64) >= -1e-12 * (xx as f64) * (yy as f64)
    }
}

/// Eigenvalues `(λ_min, λ_max)` of the symmetric 2×2 matrix `(xx, xy, yy)`.
pub(crate) fn sym_eigen(m: [f32; 3]) -> (f32, f32) {
    let [xx, xy, yy] = m;
    let mean = 0.5 * (xx + yy);
    let r = (0.25 * (xx - yy) * (xx - yy) + xy * xy).sqrt();
    (mean - r, mean + r)
}

/// Raises every eigenvalue of the symmetric 2×2 matrix `m` to at least `floor`, keeping its
/// eigenvectors: `m + Σ_k max(0, floor − λ_k) e_k e_kᵀ`.
pub(crate) fn clamp_eigen(m: [f32; 3], floor: f32) -> [f32; 3] {
    let [xx, xy, yy] = m;
    let (l0, l1) = sym_eigen(m);
    if l0 >= floor {
        return m;
    }
    if l1 <= floor {
        return [floor, 0.0, floor];
    }
    // Eigenvector of λ_max: (xy, λ_max − xx) or (λ_max − yy, xy), whichever is better conditioned.
    let (vx, vy) = if (l1 - xx).abs() > (l1 - yy).abs() { (xy, l1 - xx) } else { (l1 - yy, xy) };
    let n2 = vx * vx + vy * vy;
    if n2 <= 0.0 {
        return [xx.max(floor), xy, yy.max(floor)];
    }
    // m' = λ_max v vᵀ + floor (I − v vᵀ) with v normalized.
    let (px, pxy, py) = (vx * vx / n2, vx * vy / n2, vy * vy / n2);
    [l1 * px + floor * (1.0 - px), (l1 - floor) * pxy, l1 * py + floor * (1.0 - py)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamp_eigen_raises_only_the_small_axis() {
        let m = Footprint::anisotropic_texels(Vec2::ZERO, 4.0, 0.1, 0.6, 1, 1).cov;
        let c = clamp_eigen(m, 1.0);
        let (a, b) = sym_eigen(c);
        assert!((a - 1.0).abs() < 1e-4 && (b - 16.0).abs() < 1e-3, "{a} {b}");
        assert_eq!(clamp_eigen([4.0, 0.5, 3.0], 1.0), [4.0, 0.5, 3.0]);
    }

    #[test]
    fn from_axes_builds_sum_of_outer_products() {
        let f = Footprint::from_axes(Vec2::ZERO, Vec2::new(1.0, 2.0), Vec2::new(-3.0, 0.5));
        assert_eq!(f.cov, [10.0, 0.5, 4.25]);
        assert!(f.is_valid());
        assert!(!Footprint { center: Vec2::ZERO, cov: [1.0, 2.0, 1.0] }.is_valid());
    }
}
