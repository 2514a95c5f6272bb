//! The BxDF lobes in the local shading frame (z = shading normal): each is a matched
//! `f` / `sample_f` / `pdf` triple with explicit uniforms in and `Option` out.

use std::f32::consts::{FRAC_1_PI, PI};

use glam::{Vec2, Vec3};

use crate::ndf::{Beckmann, Ndf};

/// One sampled direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LobeSample {
    pub wi: Vec3,
    /// Relative index of refraction across the surface along the sampled path (`None` for
    /// reflection).
    pub eta: Option<f32>,
}

/// Schlick's approximation of the Fresnel reflectance (Schlick 1994, eq. 24).
pub fn schlick(f0: Vec3, cos: f32) -> Vec3 {
    let m = (1.0 - cos.clamp(0.0, 1.0)).powi(5);
    f0 + (Vec3::ONE - f0) * m
}

/// Unpolarised Fresnel reflectance of a dielectric interface with relative index `eta`
/// (transmitted over incident side); `cos_i < 0` means the ray arrives from the other side
/// (pbrt-v4 `FrDielectric`).
pub fn fr_dielectric(cos_i: f32, eta: f32) -> f32 {
    let (mut cos_i, mut eta) = (cos_i.clamp(-1.0, 1.0), eta);
    if cos_i < 0.0 {
        eta = 1.0 / eta;
        cos_i = -cos_i;
    }
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).max(0.0).sqrt();
    let r_parl = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let r_perp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    0.5 * (r_parl * r_parl + r_perp * r_perp)
}

pub fn reflect(wo: Vec3, n: Vec3) -> Vec3 {
    -wo + 2.0 * wo.dot(n) * n
}

/// Refraction of `wi` through a surface of normal `n` and relative index `eta`; returns the
/// transmitted direction and the relative index along it, `None` at total internal reflection.
pub fn refract(wi: Vec3, n: Vec3, eta: f32) -> Option<(Vec3, f32)> {
    let (mut n, mut eta, mut cos_i) = (n, eta, n.dot(wi));
    if cos_i < 0.0 {
        eta = 1.0 / eta;
        cos_i = -cos_i;
        n = -n;
    }
    let sin2_t = (1.0 - cos_i * cos_i).max(0.0) / (eta * eta);
    if sin2_t >= 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    Some((-wi / eta + (cos_i / eta - cos_t) * n, eta))
}

/// Cosine-weighted hemisphere direction (Malley's method over a concentric disk, Shirley &
/// Chiu 1997).
pub fn sample_cosine_hemisphere(u: Vec2) -> Vec3 {
    let o = 2.0 * u - Vec2::ONE;
    let d = if o == Vec2::ZERO {
        Vec2::ZERO
    } else {
        let (r, theta) =
            if o.x.abs() > o.y.abs() { (o.x, PI / 4.0 * (o.y / o.x)) } else { (o.y, PI / 2.0 - PI / 4.0 * (o.x / o.y)) };
        r * Vec2::new(theta.cos(), theta.sin())
    };
    Vec3::new(d.x, d.y, (1.0 - d.length_squared()).max(0.0).sqrt())
}

/// Ashikhmin–Shirley's coupled diffuse term (Ashikhmin & Shirley 2000, "An anisotropic Phong
/// BRDF model", eq. 5): f = 28 Rd (1 − Rs) / (23π) · (1 − (1 − cosθi/2)⁵)(1 − (1 − cosθo/2)⁵).
/// Its albedo is Rd (1 − Rs)(1 − (1 − cosθo/2)⁵), which together with a Schlick-Fresnel
/// specular lobe of normal reflectance Rs never exceeds 1 (docs/rendering.md, "Lobe mixing").
/// With `rs = 0` and `coupled = false` it is plain Lambert Rd/π.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoupledDiffuse {
    pub rd: Vec3,
    pub rs: Vec3,
    pub coupled: bool,
}

impl CoupledDiffuse {
    fn shape(&self, cos_o: f32, cos_i: f32) -> f32 {
        if !self.coupled {
            return 1.0;
        }
        let a = 1.0 - (1.0 - 0.5 * cos_i).powi(5);
        let b = 1.0 - (1.0 - 0.5 * cos_o).powi(5);
        28.0 / 23.0 * a * b
    }

    pub fn f(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Vec3::ZERO;
        }
        self.rd * (Vec3::ONE - self.rs) * (FRAC_1_PI * self.shape(wo.z, wi.z))
    }

    pub fn sample_f(&self, wo: Vec3, u: Vec2) -> Option<LobeSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let wi = sample_cosine_hemisphere(u);
        (wi.z > 0.0).then_some(LobeSample { wi, eta: None })
    }

    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if wo.z <= 0.0 || wi.z <= 0.0 { 0.0 } else { wi.z * FRAC_1_PI }
    }

    /// Directional albedo for outgoing `cos_o`, per channel.
    pub fn albedo(&self, cos_o: f32) -> Vec3 {
        let s = if self.coupled { 1.0 - (1.0 - 0.5 * cos_o.clamp(0.0, 1.0)).powi(5) } else { 1.0 };
        self.rd * (Vec3::ONE - self.rs) * s
    }
}

/// Torrance–Sparrow microfacet reflection (Torrance & Sparrow 1967; Walter et al. 2007,
/// eq. 20): f = D(h) G(ωo, ωi, h) F(ωo·h) / (4 cosθo cosθi), with Schlick's Fresnel of normal
/// reflectance `f0`. Sampling draws `h` from the NDF and reflects: pdf = pdf_h / (4 |ωo·h|).
#[derive(Clone, Debug, PartialEq)]
pub struct MicrofacetReflection {
    pub ndf: Ndf,
    pub f0: Vec3,
}

impl MicrofacetReflection {
    pub fn f(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        self.f_with(wo, wi, None)
    }

    /// `f` for light from the world point `y` (see [`Ndf::d_from_point`]), or along `wi` alone.
    pub fn f_with(&self, wo: Vec3, wi: Vec3, y: Option<Vec3>) -> Vec3 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Vec3::ZERO;
        }
        let h = (wo + wi).normalize_or_zero();
        if h == Vec3::ZERO {
            return Vec3::ZERO;
        }
        let d = match y {
            Some(y) => self.ndf.d_from_point(h, y),
            None => self.ndf.d(h),
        };
        let g = self.ndf.g(wo, wi, h);
        let v = d * g / (4.0 * wo.z * wi.z);
        if !v.is_finite() {
            return Vec3::ZERO;
        }
        schlick(self.f0, wo.dot(h)) * v
    }

    /// `(f_with(wo, wi, y), pdf(wo, wi))` with one half vector and one D(h) (two for a P-NDF
    /// lit from a point, whose value follows the half vector over the footprint but whose
    /// density does not); the same bits as the two calls.
    pub fn f_pdf(&self, wo: Vec3, wi: Vec3, y: Option<Vec3>) -> (Vec3, f32) {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return (Vec3::ZERO, 0.0);
        }
        let h = (wo + wi).normalize_or_zero();
        if h == Vec3::ZERO {
            return (Vec3::ZERO, 0.0);
        }
        let d = match y {
            Some(y) => self.ndf.d_from_point(h, y),
            None => self.ndf.d(h),
        };
        let cos = wo.dot(h);
        let pdf = if cos <= 0.0 {
            0.0
        } else {
            let d_pdf = match (y, &self.ndf) {
                (Some(_), Ndf::Pndf(_)) => self.ndf.d(h),
                _ => d,
            };
            let p = self.ndf.pdf_given_d(wo, h, d_pdf) / (4.0 * cos);
            if p.is_finite() { p } else { 0.0 }
        };
        let g = self.ndf.g(wo, wi, h);
        let v = d * g / (4.0 * wo.z * wi.z);
        let f = if v.is_finite() { schlick(self.f0, cos) * v } else { Vec3::ZERO };
        (f, pdf)
    }

    pub fn sample_f(&self, wo: Vec3, u: [f32; 3]) -> Option<LobeSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let h = self.ndf.sample_normal(wo, u)?;
        if wo.dot(h) <= 0.0 {
            return None;
        }
        let wi = reflect(wo, h);
        (wi.z > 0.0).then_some(LobeSample { wi, eta: None })
    }

    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return 0.0;
        }
        let h = (wo + wi).normalize_or_zero();
        let cos = wo.dot(h);
        if cos <= 0.0 {
            return 0.0;
        }
        let p = self.ndf.pdf(wo, h) / (4.0 * cos);
        if p.is_finite() { p } else { 0.0 }
    }
}

/// Rough dielectric interface (Walter et al. 2007): reflection as Torrance–Sparrow with the
/// exact dielectric Fresnel F, and transmission
/// f_t = |ωi·h||ωo·h| / (|cosθi||cosθo|) · (1 − F) D G / (ωi·h + (ωo·h)/η')² / η'²
/// (eq. 21, with the 1/η'² radiance scaling of pbrt-v4's `DielectricBxDF`). `h` is sampled from
/// the NDF; reflection is chosen with probability F, so pdf_r = F pdf_h / (4|ωo·h|) and
/// pdf_t = (1 − F) pdf_h |ωi·h| / (ωi·h + (ωo·h)/η')² (eq. 17 Jacobian).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoughDielectric {
    pub ndf: Beckmann,
    /// Interior over exterior index of refraction (the shading normal points outside).
    pub eta: f32,
}

impl RoughDielectric {
    /// The generalised half vector, facing +z, and η' (1 for reflection).
    fn half(&self, wo: Vec3, wi: Vec3) -> Option<(Vec3, f32, bool)> {
        let (co, ci) = (wo.z, wi.z);
        if co == 0.0 || ci == 0.0 {
            return None;
        }
        let reflect = co * ci > 0.0;
        let etap = if reflect {
            1.0
        } else if co > 0.0 {
            self.eta
        } else {
            1.0 / self.eta
        };
        let mut h = (wi * etap + wo).normalize_or_zero();
        if h == Vec3::ZERO {
            return None;
        }
        if h.z < 0.0 {
            h = -h;
        }
        if h.dot(wi) * ci < 0.0 || h.dot(wo) * co < 0.0 {
            return None;
        }
        Some((h, etap, reflect))
    }

    pub fn f(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        let Some((h, etap, reflect)) = self.half(wo, wi) else { return Vec3::ZERO };
        let f = fr_dielectric(wo.dot(h), self.eta);
        let d = self.ndf.d(h);
        let g = self.ndf.g(wo, wi, h);
        let v = if reflect {
            d * g * f / (4.0 * wo.z * wi.z).abs()
        } else {
            let denom = (wi.dot(h) + wo.dot(h) / etap).powi(2) * wi.z * wo.z;
            (d * g * (1.0 - f) * (wi.dot(h) * wo.dot(h) / denom)).abs() / (etap * etap)
        };
        if v.is_finite() { Vec3::splat(v) } else { Vec3::ZERO }
    }

    /// `(f(wo, wi), pdf(wo, wi))` with one half vector, Fresnel term and D(h); the same bits as
    /// the two calls.
    pub fn f_pdf(&self, wo: Vec3, wi: Vec3) -> (Vec3, f32) {
        let Some((h, etap, reflect)) = self.half(wo, wi) else { return (Vec3::ZERO, 0.0) };
        let f = fr_dielectric(wo.dot(h), self.eta);
        let d = self.ndf.d(h);
        let g = self.ndf.g(wo, wi, h);
        let pdf_h = self.ndf.pdf_given_d(wo, h, d);
        let (v, p) = if reflect {
            (d * g * f / (4.0 * wo.z * wi.z).abs(), f * pdf_h / (4.0 * wo.dot(h).abs()))
        } else {
            let denom = (wi.dot(h) + wo.dot(h) / etap).powi(2);
            let v = (d * g * (1.0 - f) * (wi.dot(h) * wo.dot(h) / (denom * wi.z * wo.z))).abs() / (etap * etap);
            (v, (1.0 - f) * pdf_h * wi.dot(h).abs() / denom)
        };
        (if v.is_finite() { Vec3::splat(v) } else { Vec3::ZERO }, if p.is_finite() { p } else { 0.0 })
    }

    pub fn sample_f(&self, wo: Vec3, uc: f32, u: [f32; 3]) -> Option<LobeSample> {
        if wo.z == 0.0 {
            return None;
        }
        let (h, _) = self.ndf.sample(wo, u)?;
        let cos_oh = wo.dot(h);
        if cos_oh * wo.z <= 0.0 {
            return None;
        }
        let f = fr_dielectric(cos_oh, self.eta);
        if uc < f {
            let wi = reflect(wo, h);
            (wi.z * wo.z > 0.0).then_some(LobeSample { wi, eta: None })
        } else {
            let (wi, etap) = refract(wo, h, self.eta)?;
            (wi.z * wo.z < 0.0 && wi.is_finite()).then_some(LobeSample { wi: wi.normalize(), eta: Some(etap) })
        }
    }

    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        let Some((h, etap, reflect)) = self.half(wo, wi) else { return 0.0 };
        let f = fr_dielectric(wo.dot(h), self.eta);
        let pdf_h = self.ndf.pdf(wo, h);
        let p = if reflect {
            f * pdf_h / (4.0 * wo.dot(h).abs())
        } else {
            let denom = (wi.dot(h) + wo.dot(h) / etap).powi(2);
            (1.0 - f) * pdf_h * wi.dot(h).abs() / denom
        };
        if p.is_finite() { p } else { 0.0 }
    }
}
