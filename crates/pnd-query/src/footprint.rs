//! The pixel footprint: a normalized 2D Gaussian over texture space.

use glam::Vec2;
use pnd_format::Sym2;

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
            && Sym2::<f64>::from(Sym2::from_array(self.cov)).det() >= -1e-12 * (xx as f64) * (yy as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn from_axes_builds_sum_of_outer_products() {
        let f = Footprint::from_axes(Vec2::ZERO, Vec2::new(1.0, 2.0), Vec2::new(-3.0, 0.5));
        assert_eq!(f.cov, [10.0, 0.5, 4.25]);
        assert!(f.is_valid());
        assert!(!Footprint { center: Vec2::ZERO, cov: [1.0, 2.0, 1.0] }.is_valid());
    }
}
