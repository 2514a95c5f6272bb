//! The classic normal-mapped lobe: the bilinear normal of the normal map at the hit point and a
//! Gaussian of the microstructure's intrinsic roughness σr around it, in projected-normal space.
//!
//! This is exactly what a P-NDF of a single point of the surface is (Yan et al. 2016, eq. 3 with
//! a footprint shrunk to the point): `D(h) = N(s(h); s₀, σr² I)` with `s = (h.x, h.y)`, so that
//! averaging it over the camera samples of a pixel converges to the footprint P-NDF of that
//! pixel. As for the P-NDF, `ds = cos θh dω` makes `D` a solid-angle NDF with
//! `∫ D cos θh dω = ∫ N ds` (the Gaussian's mass outside the unit disk, below 10⁻⁶ for
//! |s₀| + 4σr < 1, is lost).

use std::f32::consts::TAU;

use glam::{Vec2, Vec3};

use super::Beckmann;
use super::projected::{normal_of_s, s_of_normal};

/// A Gaussian lobe in `s` around the normal-map normal `s0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NormalMapped {
    /// Projected normal of the map at the hit, in the mixture's `s` axes.
    pub s0: Vec2,
    pub sigma_r: f32,
    /// True when the local y axis points along the texture's −v.
    pub flip_y: bool,
    /// Masking and shadowing (the same term as [`super::Pndf`]).
    pub masking: Beckmann,
}

impl NormalMapped {
    /// A lobe around `s0`; σr below 10⁻⁴ is raised to 10⁻⁴ so that `D` stays finite in f32.
    pub fn new(s0: Vec2, sigma_r: f32, flip_y: bool, masking: Beckmann) -> Self {
        let s0 = if s0.is_finite() && s0.length_squared() < 1.0 { s0 } else { Vec2::ZERO };
        let sigma_r = if sigma_r.is_finite() { sigma_r.max(1e-4) } else { 0.005 };
        NormalMapped { s0, sigma_r, flip_y, masking }
    }

    /// D(h) = exp(−|s − s₀|²/(2σr²)) / (2π σr²).
    pub fn d(&self, h: Vec3) -> f32 {
        if h.z.is_nan() || h.z <= 0.0 {
            return 0.0;
        }
        let v = self.sigma_r * self.sigma_r;
        let d2 = (s_of_normal(h, self.flip_y) - self.s0).length_squared();
        let d = (-0.5 * d2 / v).exp() / (TAU * v);
        if d.is_finite() { d } else { 0.0 }
    }

    /// `s = s₀ + σr · (Box–Muller normal pair of u[0], u[1])`; `None` outside the unit disk.
    pub fn sample(&self, wo: Vec3, u: [f32; 3]) -> Option<(Vec3, f32)> {
        let r = self.sigma_r * (-2.0 * (1.0 - u[0]).max(f32::MIN_POSITIVE).ln()).sqrt();
        let (sn, cs) = (TAU * u[1]).sin_cos();
        let s = self.s0 + Vec2::new(r * cs, r * sn);
        if s.length_squared().is_nan() || s.length_squared() >= 1.0 {
            return None;
        }
        let h = normal_of_s(s, self.flip_y);
        let pdf = self.pdf(wo, h);
        (pdf > 0.0 && pdf.is_finite()).then_some((h, pdf))
    }

    /// The density of [`NormalMapped::sample`] w.r.t. solid angle of `h`: `D(h) cos θh`.
    pub fn pdf(&self, wo: Vec3, h: Vec3) -> f32 {
        self.pdf_given_d(wo, h, self.d(h))
    }

    /// [`NormalMapped::pdf`] given `d` = D(h) already evaluated.
    #[inline]
    pub fn pdf_given_d(&self, _wo: Vec3, h: Vec3, d: f32) -> f32 {
        d * h.z.max(0.0)
    }

    pub fn g1(&self, w: Vec3, h: Vec3) -> f32 {
        self.masking.g1(w, h)
    }

    pub fn g(&self, wo: Vec3, wi: Vec3, h: Vec3) -> f32 {
        self.masking.g(wo, wi, h)
    }
}
