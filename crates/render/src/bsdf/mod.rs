//! The BSDF at a surface point: a material's lobes in a shading frame, built per hit from the
//! material's parameters ([`Bsdf::from_parameters`]); materials (`standard`, `microstructure`)
//! choose the frame and, for glints, replace the specular lobe's distribution.
//!
//! Interface after pbrt-v4's `BSDF`: world-space [`Bsdf::f`], [`Bsdf::sample_f`] (explicit
//! uniforms in, `Option` out, never NaN) and [`Bsdf::pdf`], the exact density of `sample_f`.

mod lobes;

pub use lobes::{
    CoupledDiffuse, LobeSample, MicrofacetReflection, RoughDielectric, fr_dielectric, reflect, refract, sample_cosine_hemisphere,
    schlick,
};

use glam::{Vec2, Vec3};

use crate::geometry::Frame;
use crate::metrics::luminance;
use crate::ndf::{Beckmann, LightEllipse, LightRegion, Ndf};
use crate::scene::Material;

/// Renderer-wide settings a material needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadingContext {
    /// Index of refraction of transparent materials (`--ior`).
    pub ior: f32,
}

impl Default for ShadingContext {
    fn default() -> Self {
        ShadingContext { ior: 1.5 }
    }
}

/// Which lobe produced a sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LobeKind {
    Diffuse,
    Glossy,
    Transmission,
}

/// How much the factor before `D_P` in [`Bsdf::sphere_specular`] may vary across a light
/// (largest over smallest at its centre and the four axis ends of its cone, minus 1) for the
/// closed form to be used.
pub const FACTOR_SPREAD: f32 = 0.3;

/// A sphere light's specular contribution in closed form ([`Bsdf::sphere_specular`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SphereSpecular {
    /// `∫_cone f_spec cos θi dωi`, to be multiplied by the light's radiance (and visibility).
    pub value: Vec3,
    pub light: LightEllipse,
}

/// A sampled scattering event.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BsdfSample {
    pub wi: Vec3,
    /// The full BSDF value f(ωo, ωi) (all lobes).
    pub f: Vec3,
    /// The full mixture density of ωi.
    pub pdf: f32,
    /// Relative index of refraction along ωi when the sample refracted.
    pub eta: Option<f32>,
    pub lobe: LobeKind,
    /// The roughness of the sampled lobe (1 for diffuse), for widening ray differentials.
    pub roughness: f32,
}

/// 3ds Max glossiness to Beckmann roughness: a Blinn–Phong exponent n = 2^(10·shine) (Max's
/// glossiness slider spans exponents 1 to 1024), matched to Beckmann by α = √(2/(n + 2))
/// (Walter et al. 2007, Sec. 5.2).
pub fn shine_to_alpha(shine: f32) -> f32 {
    let n = 2f32.powf(10.0 * shine.clamp(0.0, 1.0));
    (2.0 / (n + 2.0)).sqrt()
}

/// The parameters of a material its BSDF is built from ([`Bsdf::from_parameters`]): plain
/// numbers, copied per shading point instead of the whole [`Material`] with its name and maps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceParams {
    pub diffuse: Vec3,
    pub specular: Vec3,
    /// Glossiness in [0, 1].
    pub shine: f32,
    pub shine_strength: f32,
    pub transparency: f32,
}

impl From<&Material> for SurfaceParams {
    fn from(m: &Material) -> Self {
        SurfaceParams {
            diffuse: m.diffuse,
            specular: m.specular,
            shine: m.shine,
            shine_strength: m.shine_strength,
            transparency: m.transparency,
        }
    }
}

/// What a BSDF is built from: a [`Material`] or its [`SurfaceParams`].
pub trait ToSurfaceParams {
    fn surface_params(&self) -> SurfaceParams;
}

impl ToSurfaceParams for Material {
    fn surface_params(&self) -> SurfaceParams {
        SurfaceParams::from(self)
    }
}

impl ToSurfaceParams for SurfaceParams {
    fn surface_params(&self) -> SurfaceParams {
        *self
    }
}

/// The lobes of a material, without a frame: [`SurfaceParams`] sanitised and turned into lobe
/// parameters once ([`Lobes::new`]), so that a material whose parameters do not vary over its
/// surface builds them at load and each hit only adds the frame ([`Bsdf::from_lobes`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lobes {
    pub diffuse: Option<CoupledDiffuse>,
    /// The specular lobe's Beckmann NDF and F0.
    pub specular: Option<(Beckmann, Vec3)>,
    /// Transparency in [0, 1] and the dielectric's Beckmann NDF when it is positive.
    pub transparency: f32,
    pub dielectric: Option<Beckmann>,
}

impl Lobes {
    /// The lobes of `material` (see [`Bsdf::from_parameters`]): Rd = diffuse colour, F0 =
    /// specular colour × shine strength, both clamped to [0, 1]; α = [`shine_to_alpha`] (its
    /// `powf` only for a material that has a specular or dielectric lobe).
    pub fn new(material: &SurfaceParams) -> Lobes {
        let sanitize = |c: Vec3| if c.is_finite() { c.clamp(Vec3::ZERO, Vec3::ONE) } else { Vec3::ZERO };
        let rd = sanitize(material.diffuse);
        let f0 = sanitize(material.specular * material.shine_strength);
        let t = if material.transparency.is_finite() { material.transparency.clamp(0.0, 1.0) } else { 0.0 };
        let has_spec = f0.max_element() > 0.0;
        let ndf = (has_spec || t > 0.0).then(|| Beckmann::new(shine_to_alpha(material.shine)));
        let diffuse = (rd.max_element() > 0.0).then_some(CoupledDiffuse { rd, rs: f0, coupled: has_spec });
        Lobes {
            diffuse,
            specular: ndf.filter(|_| has_spec).map(|b| (b, f0)),
            transparency: t,
            dielectric: ndf.filter(|_| t > 0.0),
        }
    }
}

/// A material's lobes in a shading frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Bsdf {
    /// Shading frame; its normal is the mean normal of the lobes (an input: bump maps or a
    /// footprint P-NDF replace it).
    pub frame: Frame,
    pub diffuse: Option<CoupledDiffuse>,
    pub specular: Option<MicrofacetReflection>,
    pub dielectric: Option<RoughDielectric>,
    /// Weight of the dielectric (transparent) part; the opaque lobes get 1 − this.
    pub transparency: f32,
}

impl Bsdf {
    /// The BSDF of `material` (a [`Material`] or its [`SurfaceParams`]) in `frame`:
    /// - Rd = diffuse colour, F0 = specular colour × shine strength, both clamped to [0, 1];
    /// - opaque part: Torrance–Sparrow (Beckmann α = [`shine_to_alpha`], Schlick F from F0,
    ///   Smith G) plus, when F0 > 0, Ashikhmin–Shirley's coupled diffuse with Rs = F0, else
    ///   plain Lambert; this mix conserves energy (docs/rendering.md);
    /// - transparency t blends in a rough dielectric (index `ctx.ior`, same α) with weight t.
    pub fn from_parameters(material: &impl ToSurfaceParams, frame: Frame, ctx: &ShadingContext) -> Bsdf {
        Self::from_lobes(&Lobes::new(&material.surface_params()), frame, ctx)
    }

    /// The BSDF of `lobes` ([`Lobes::new`]) in `frame`.
    #[inline]
    pub fn from_lobes(lobes: &Lobes, frame: Frame, ctx: &ShadingContext) -> Bsdf {
        let specular = lobes.specular.map(|(b, f0)| MicrofacetReflection { ndf: Ndf::Beckmann(b), f0 });
        let ior = if ctx.ior.is_finite() && ctx.ior > 0.0 { ctx.ior } else { 1.5 };
        let dielectric = lobes.dielectric.map(|ndf| RoughDielectric { ndf, eta: ior });
        Bsdf { frame, diffuse: lobes.diffuse, specular, dielectric, transparency: lobes.transparency }
    }

    /// Whether any lobe can scatter light.
    pub fn is_black(&self) -> bool {
        self.diffuse.is_none() && self.specular.is_none() && self.dielectric.is_none()
    }

    /// Opaque lobes are two-sided: they see ωo and ωi mirrored to the front when ωo is behind.
    fn opaque_local(lo: Vec3, li: Vec3) -> (Vec3, Vec3) {
        if lo.z < 0.0 { (lo * Vec3::new(1.0, 1.0, -1.0), li * Vec3::new(1.0, 1.0, -1.0)) } else { (lo, li) }
    }

    /// Lobe selection probabilities (diffuse, glossy, transmission) for `lo`: proportional to
    /// each lobe's estimated albedo at that angle.
    #[inline]
    fn lobe_probabilities(&self, lo: Vec3) -> [f32; 3] {
        let cos = lo.z.abs();
        let w_opaque = 1.0 - self.transparency;
        let pd = self.diffuse.as_ref().map_or(0.0, |d| w_opaque * luminance(d.albedo(cos)).max(1e-3));
        let ps = self.specular.as_ref().map_or(0.0, |s| w_opaque * luminance(schlick(s.f0, cos)).max(1e-3));
        let pt = if self.dielectric.is_some() { self.transparency } else { 0.0 };
        let sum = pd + ps + pt;
        if sum > 0.0 { [pd / sum, ps / sum, pt / sum] } else { [0.0; 3] }
    }

    /// f(ωo, ωi) for world-space unit directions.
    pub fn f(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        self.f_with(wo, wi, None)
    }

    /// f(ωo, ωi) for light leaving the world point `y` towards the shading point: a footprint
    /// P-NDF follows the half vector that each part of its footprint sees for `y`
    /// (docs/glints.md, "Half vector over the footprint"); every other lobe is [`Bsdf::f`].
    pub fn f_from_point(&self, wo: Vec3, wi: Vec3, y: Vec3) -> Vec3 {
        self.f_with(wo, wi, Some(y))
    }

    /// f(ωo, ωi) without the specular lobe: what light sampling adds at a vertex whose specular
    /// P-NDF takes a sphere light in closed form ([`Bsdf::sphere_specular`]).
    pub fn f_without_specular(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        self.f_parts(wo, wi, None, false)
    }

    /// [`Bsdf::f_from_point`] for `Some(y)`, [`Bsdf::f`] for `None`.
    pub fn f_with(&self, wo: Vec3, wi: Vec3, y: Option<Vec3>) -> Vec3 {
        self.f_parts(wo, wi, y, true)
    }

    fn f_parts(&self, wo: Vec3, wi: Vec3, y: Option<Vec3>, specular: bool) -> Vec3 {
        let (lo, li) = (self.frame.to_local(wo), self.frame.to_local(wi));
        let (oo, oi) = Self::opaque_local(lo, li);
        let mut f = Vec3::ZERO;
        if let Some(d) = &self.diffuse {
            f += d.f(oo, oi);
        }
        if let Some(s) = self.specular.as_ref().filter(|_| specular) {
            f += s.f_with(oo, oi, y);
        }
        f *= 1.0 - self.transparency;
        if let Some(t) = &self.dielectric {
            f += self.transparency * t.f(lo, li);
        }
        if f.is_finite() { f } else { Vec3::ZERO }
    }

    /// `(f(ωo, ωi), pdf(ωo, ωi))` together, as Mitsuba's `BSDF::eval_pdf`: one transform to the
    /// local frame, one lobe-selection estimate and one D(h) per lobe instead of two; the same
    /// bits as [`Bsdf::f`] (or [`Bsdf::f_from_point`] for `Some(y)`) and [`Bsdf::pdf`].
    #[inline(always)]
    pub fn f_pdf(&self, wo: Vec3, wi: Vec3, y: Option<Vec3>) -> (Vec3, f32) {
        let (lo, li) = (self.frame.to_local(wo), self.frame.to_local(wi));
        let (oo, oi) = Self::opaque_local(lo, li);
        let p = self.lobe_probabilities(lo);
        let (mut f, mut pdf) = (Vec3::ZERO, 0.0);
        if let Some(d) = &self.diffuse {
            f += d.f(oo, oi);
            pdf += p[0] * d.pdf(oo, oi);
        }
        if let Some(s) = &self.specular {
            let (fs, ps) = s.f_pdf(oo, oi, y);
            f += fs;
            pdf += p[1] * ps;
        }
        f *= 1.0 - self.transparency;
        if let Some(t) = &self.dielectric {
            let (ft, pt) = t.f_pdf(lo, li);
            f += self.transparency * ft;
            pdf += p[2] * pt;
        }
        (if f.is_finite() { f } else { Vec3::ZERO }, if pdf.is_finite() { pdf } else { 0.0 })
    }

    /// Whether [`Bsdf::toward_light`] applies at `wo`: the specular lobe is a footprint P-NDF
    /// and `wo` is in front of the surface.
    pub fn has_light_strategy(&self, wo: Vec3) -> bool {
        matches!(self.specular.as_ref().map(|s| &s.ndf), Some(Ndf::Pndf(_))) && self.frame.to_local(wo).z > 0.0
    }

    /// The light-directed strategy of a footprint P-NDF (docs/glints.md, "Sampling towards a
    /// light"): where the specular lobe is a P-NDF and `wo` is in front, the region of projected
    /// normals that reflect a light whose centre is the point `centre`, seen from the shading
    /// point `p` across the angle `asin(sin_max)`; `None` otherwise.
    pub fn toward_light(&self, wo: Vec3, centre: Vec3, p: Vec3, sin_max: f32) -> Option<LightRegion> {
        let wc = (centre - p).normalize_or_zero();
        let Some(Ndf::Pndf(pndf)) = self.specular.as_ref().map(|s| &s.ndf) else { return None };
        let (lo, lc) = (self.frame.to_local(wo), self.frame.to_local(wc));
        if lo.z <= 0.0 || !lo.is_finite() || !lc.is_finite() {
            return None;
        }
        pndf.light_region(lo, lc, sin_max, centre)
    }

    /// The specular lobe's light from a sphere light in closed form (docs/glints.md, "Sphere
    /// lights in closed form"): where the specular lobe is a footprint P-NDF and `wo` is in
    /// front, `∫_cone f_spec(ωo, ωi) cos θi dωi` over the cone of half-angle `asin(sin_max)`
    /// towards `centre` seen from `p`, per unit of the light's radiance. With
    /// `dωi = 4 (ωo·h) dω_h` and `dω_h = ds / cos θh` the integrand
    /// `F D G / (4 cos θo)` becomes `F G (ωo·h) / (cos θo cos θh) · D_P(s) ds`; the factor before
    /// `D_P` varies slowly across a small light and is taken at the half vector of its centre,
    /// and `∫ D_P ds` over the light's ellipse of projected normals is exact per term
    /// ([`crate::ndf::Pndf::light_ellipse`]).
    pub fn sphere_specular(&self, wo: Vec3, centre: Vec3, p: Vec3, sin_max: f32) -> Option<SphereSpecular> {
        let s = self.specular.as_ref()?;
        let Ndf::Pndf(pndf) = &s.ndf else { return None };
        let wc = (centre - p).normalize_or_zero();
        let (lo, lc) = (self.frame.to_local(wo), self.frame.to_local(wc));
        if lo.z <= 0.0 || lc.z <= 0.0 || !lo.is_finite() || !lc.is_finite() {
            return None;
        }
        let le = pndf.light_ellipse(lo, lc, sin_max, centre)?;
        let k_at = |li: Vec3| -> Option<(f32, f32)> {
            let h = (lo + li).normalize_or_zero();
            let cos_d = lo.dot(h);
            (h.z > 0.0 && cos_d > 0.0 && li.z > 0.0).then(|| (s.ndf.g(lo, li, h) * cos_d / (lo.z * h.z), cos_d))
        };
        // The factor before D_P must vary by at most FACTOR_SPREAD across the light (it does not
        // near grazing, where masking falls steeply), or the light is sampled.
        let (mut lo_k, mut hi_k) = (f32::INFINITY, 0.0f32);
        for v in [Vec2::ZERO, Vec2::X, -Vec2::X, Vec2::Y, -Vec2::Y] {
            let (k, _) = k_at(le.direction(v))?;
            lo_k = lo_k.min(k);
            hi_k = hi_k.max(k);
        }
        if hi_k.is_nan() || hi_k > (1.0 + FACTOR_SPREAD) * lo_k {
            return None;
        }
        // F G (ωo·h) / (cos θo cos θh) at each term's direction of the cone. Schlick's
        // F = F0 + (1 − F0)(1 − ωo·h)⁵ is affine in its last factor, so two weighted sums give
        // every channel.
        let [k, k5] = pndf.weighted_light_mass(&le, lo, &mut |li| k_at(li).map_or([0.0; 2], |(k, c)| [k, k * (1.0 - c).powi(5)]));
        let value = (1.0 - self.transparency) * (s.f0 * k + (Vec3::ONE - s.f0) * k5);
        (value.is_finite() && value != Vec3::ZERO).then_some(SphereSpecular { value, light: le })
    }

    /// A direction towards the light of `sphere` for its shadow ray, drawn where the P-NDF
    /// reflects it ([`crate::ndf::Pndf::sample_light_ellipse`]); world space.
    pub fn sample_sphere_specular(&self, sphere: &SphereSpecular, u: [f32; 3]) -> Option<Vec3> {
        let Some(Ndf::Pndf(p)) = self.specular.as_ref().map(|s| &s.ndf) else { return None };
        let li = p.sample_light_ellipse(&sphere.light, u)?;
        let wi = self.frame.to_world(li).normalize_or_zero();
        (wi != Vec3::ZERO).then_some(wi)
    }

    /// Draws ωi by reflecting `wo` about a microfacet normal drawn from the P-NDF's terms near
    /// `region`; returns ωi and its solid-angle density `pdf_h / (4 ωo·h)`.
    pub fn sample_toward(&self, wo: Vec3, region: &LightRegion, u: [f32; 3]) -> Option<(Vec3, f32)> {
        let Some(Ndf::Pndf(p)) = self.specular.as_ref().map(|s| &s.ndf) else { return None };
        let lo = self.frame.to_local(wo);
        let (h, pdf_h) = p.sample_near(region, u)?;
        let cos = lo.dot(h);
        if cos <= 0.0 {
            return None;
        }
        let li = 2.0 * cos * h - lo;
        if li.z <= 0.0 {
            return None;
        }
        let wi = self.frame.to_world(li).normalize();
        let pdf = pdf_h / (4.0 * cos);
        (pdf > 0.0 && pdf.is_finite() && wi.is_finite()).then_some((wi, pdf))
    }

    /// The density of [`Bsdf::sample_toward`] drawing ωi.
    pub fn pdf_toward(&self, wo: Vec3, wi: Vec3, region: &LightRegion) -> f32 {
        let Some(Ndf::Pndf(p)) = self.specular.as_ref().map(|s| &s.ndf) else { return 0.0 };
        let (lo, li) = (self.frame.to_local(wo), self.frame.to_local(wi));
        if lo.z <= 0.0 || li.z <= 0.0 {
            return 0.0;
        }
        let h = (lo + li).normalize_or_zero();
        let cos = lo.dot(h);
        if cos <= 0.0 {
            return 0.0;
        }
        let pdf = p.pdf_near(region, h) / (4.0 * cos);
        if pdf.is_finite() { pdf } else { 0.0 }
    }

    /// The density of [`Bsdf::sample_f`] choosing ωi.
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        let (lo, li) = (self.frame.to_local(wo), self.frame.to_local(wi));
        let (oo, oi) = Self::opaque_local(lo, li);
        let p = self.lobe_probabilities(lo);
        let mut pdf = 0.0;
        if let Some(d) = &self.diffuse {
            pdf += p[0] * d.pdf(oo, oi);
        }
        if let Some(s) = &self.specular {
            pdf += p[1] * s.pdf(oo, oi);
        }
        if let Some(t) = &self.dielectric {
            pdf += p[2] * t.pdf(lo, li);
        }
        if pdf.is_finite() { pdf } else { 0.0 }
    }

    /// Samples ωi: `uc` picks the lobe (and, rescaled, the dielectric's reflect/refract
    /// choice), `u` drives the lobe (`u[2]` is for mixture NDFs).
    #[inline(always)]
    pub fn sample_f(&self, wo: Vec3, uc: f32, u: [f32; 3]) -> Option<BsdfSample> {
        let lo = self.frame.to_local(wo);
        if lo.z == 0.0 || !lo.is_finite() {
            return None;
        }
        let p = self.lobe_probabilities(lo);
        let flip = if lo.z < 0.0 { Vec3::new(1.0, 1.0, -1.0) } else { Vec3::ONE };
        let (kind, sample) = if uc < p[0] {
            (LobeKind::Diffuse, self.diffuse.as_ref()?.sample_f(lo * flip, glam::Vec2::new(u[0], u[1]))?)
        } else if uc < p[0] + p[1] {
            (LobeKind::Glossy, self.specular.as_ref()?.sample_f(lo * flip, u)?)
        } else {
            let uc2 = ((uc - p[0] - p[1]) / p[2].max(1e-12)).clamp(0.0, 1.0 - f32::EPSILON);
            (LobeKind::Transmission, self.dielectric.as_ref()?.sample_f(lo, uc2, u)?)
        };
        let li = if kind == LobeKind::Transmission { sample.wi } else { sample.wi * flip };
        let wi = self.frame.to_world(li).normalize();
        let (f, pdf) = self.f_pdf(wo, wi, None);
        if pdf.is_nan() || pdf <= 0.0 || !pdf.is_finite() || f == Vec3::ZERO || !f.is_finite() || !wi.is_finite() {
            return None;
        }
        let roughness = match kind {
            LobeKind::Diffuse => 1.0,
            LobeKind::Glossy => self.specular.as_ref().map_or(1.0, |s| s.ndf.roughness()),
            LobeKind::Transmission => self.dielectric.as_ref().map_or(1.0, |s| s.ndf.alpha),
        };
        Some(BsdfSample { wi, f, pdf, eta: sample.eta, lobe: kind, roughness })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ndf::NormalMapped;
    use glam::Vec2;

    /// `f_pdf` gives exactly the bits of `f_with` and `pdf`, for diffuse, glossy (Beckmann and
    /// normal-mapped), coupled and glass lobes, directions on both sides, from a point or not.
    #[test]
    fn f_pdf_is_bit_identical_to_f_and_pdf() {
        let ctx = ShadingContext::default();
        let frame = Frame::from_normal_tangent(Vec3::new(0.2, -0.1, 1.0).normalize(), Vec3::X);
        let params = [
            SurfaceParams { diffuse: Vec3::splat(0.5), specular: Vec3::ZERO, shine: 0.3, shine_strength: 0.0, transparency: 0.0 },
            SurfaceParams {
                diffuse: Vec3::new(0.4, 0.2, 0.1),
                specular: Vec3::ONE,
                shine: 0.6,
                shine_strength: 0.5,
                transparency: 0.0,
            },
            SurfaceParams { diffuse: Vec3::splat(0.1), specular: Vec3::ONE, shine: 0.8, shine_strength: 0.3, transparency: 0.7 },
        ];
        let mut bsdfs: Vec<Bsdf> = params.iter().map(|p| Bsdf::from_parameters(p, frame, &ctx)).collect();
        let mut mapped = bsdfs[1].clone();
        if let Some(s) = &mut mapped.specular {
            s.ndf = Ndf::Classic(NormalMapped::new(Vec2::new(0.1, -0.2), 0.05, true, Beckmann::new(0.2)));
        }
        bsdfs.push(mapped);
        let dir = |i: u32, k: u32| {
            let (a, b) = ((i * 37 + k * 11) as f32 * 0.618, (i * 13 + k * 29) as f32 * 0.414);
            let z = (a.fract() * 2.0 - 1.0).clamp(-0.999, 0.999);
            let r = (1.0 - z * z).sqrt();
            let phi = b.fract() * std::f32::consts::TAU;
            Vec3::new(r * phi.cos(), r * phi.sin(), z)
        };
        let mut nonzero = 0;
        for (n, b) in bsdfs.iter().enumerate() {
            for i in 0..400 {
                let (wo, wi) = (dir(i, 1), dir(i, 2));
                for y in [None, Some(Vec3::new(1.0, 2.0, 3.0))] {
                    let (f, pdf) = b.f_pdf(wo, wi, y);
                    assert_eq!(
                        f.to_array().map(f32::to_bits),
                        b.f_with(wo, wi, y).to_array().map(f32::to_bits),
                        "bsdf {n} pair {i}"
                    );
                    assert_eq!(pdf.to_bits(), b.pdf(wo, wi).to_bits(), "bsdf {n} pair {i}");
                    nonzero += (pdf > 0.0) as usize;
                }
            }
        }
        assert!(nonzero > 1000, "{nonzero} pairs with a density");
    }

    /// On a baked 64² scratched map at σr 0.01, seen over a 6-texel footprint: a sphere light's
    /// closed-form specular light (`Bsdf::sphere_specular`, the P-NDF's mass over the light's
    /// ellipse of half vectors times the factor at its centre) against a 240² quadrature of
    /// `f_spec cos θi` over the light's cone, at normal and oblique views and cone half-angles
    /// from 0.02 to asin(MAX_CLOSED_FORM_SIN): within 2% wherever the light carries 1% or more
    /// of the strongest case's value (and within 0.002 of it elsewhere), and declined (left to
    /// sampling) only where the view or the light is beyond 53°.
    #[test]
    fn sphere_light_closed_form_matches_quadrature_over_the_cone() {
        use crate::ndf::{Beckmann, MAX_CLOSED_FORM_SIN, Pndf};
        use pnd_bake::{BakeParams, NoProgress, NormalMap, bake};
        use pnd_query::{Footprint, MixtureView, QueryOptions};
        let map = NormalMap::from_fn(64, 64, |c, r| {
            // Grooves along y every 7 texels, and a diagonal set every 11.
            let a = if c % 7 == 0 { 0.35 } else { 0.0 };
            let b = if (c + r) % 11 == 0 { -0.25 } else { 0.0 };
            [a + 0.7 * b, 0.7 * b, 1.0]
        });
        let baked = bake(&map, "t", 0, &BakeParams { sigma_r: 0.01, ..BakeParams::default() }, &NoProgress).unwrap();
        let view = MixtureView::from_parts(&baked.metadata, &baked.elements, &baked.nodes).unwrap();
        let fp = Footprint::isotropic_texels(Vec2::new(0.37, 0.61), 6.0, 64, 64);
        let q = view.query(&fp, &QueryOptions::default()).unwrap();
        let frame = Frame::from_normal(Vec3::Z);
        let bsdf = |p: Pndf| Bsdf {
            frame,
            diffuse: None,
            specular: Some(MicrofacetReflection { ndf: Ndf::Pndf(p), f0: Vec3::splat(0.9) }),
            dielectric: None,
            transparency: 0.0,
        };
        let b = bsdf(Pndf::new(&q, false, Beckmann::new(0.2)));
        let sin_max_limit = MAX_CLOSED_FORM_SIN;
        let mut cases = Vec::new();
        for (theta_o, phi_o) in [(0.0f32, 0.0f32), (0.6, 0.4), (1.1, 2.0)] {
            let wo = Vec3::new(theta_o.sin() * phi_o.cos(), theta_o.sin() * phi_o.sin(), theta_o.cos());
            // Lights near the mirror direction of the mean normal and of the grooves' normals.
            for tilt in [Vec2::ZERO, Vec2::new(0.3, 0.0), Vec2::new(-0.15, -0.12), Vec2::new(0.05, 0.2)] {
                let n = Vec3::new(tilt.x, tilt.y, 1.0).normalize();
                let wc = (2.0 * wo.dot(n) * n - wo).normalize();
                if wc.z <= 0.05 {
                    continue;
                }
                for sin_max in [0.02f32, 0.05, sin_max_limit] {
                    let centre = wc * 10.0;
                    let got = b.sphere_specular(wo, centre, Vec3::ZERO, sin_max).map(|s| s.value.x as f64);
                    let tan_a = (sin_max / (1.0 - sin_max * sin_max).sqrt()) as f64;
                    let (t1, t2) = wc.any_orthonormal_pair();
                    let n_q = 240;
                    let mut want = 0.0f64;
                    for i in 0..n_q {
                        for j in 0..n_q {
                            let v =
                                Vec2::new((i as f32 + 0.5) / n_q as f32 * 2.0 - 1.0, (j as f32 + 0.5) / n_q as f32 * 2.0 - 1.0);
                            if v.length_squared() > 1.0 {
                                continue;
                            }
                            let d = wc + tan_a as f32 * (v.x * t1 + v.y * t2);
                            let wi = d.normalize();
                            // dω = tan²α / (1 + tan²α |v|²)^{3/2} dv (the gnomonic map).
                            let l2 = (d.length_squared()) as f64;
                            let dw = tan_a * tan_a / l2.powf(1.5) * (2.0 / n_q as f64).powi(2);
                            want += b.f(wo, wi).x as f64 * wi.z.max(0.0) as f64 * dw;
                        }
                    }
                    cases.push((theta_o, tilt, sin_max, got, want, wo.z.min(wc.z) < 0.6));
                }
            }
        }
        let top = cases.iter().map(|c| c.4).fold(0.0, f64::max);
        assert!(top > 0.0);
        let (mut checked, mut declined) = (0, 0);
        for (theta_o, tilt, sin_max, got, want, grazing) in &cases {
            let Some(got) = got else {
                // The closed form declines only where the map or the factor bends: the view or
                // the light beyond 53° (cos < 0.6), with the wider cones.
                assert!(*grazing && *sin_max > 0.02, "θo {theta_o}, tilt {tilt}, sin α {sin_max}: no closed form");
                declined += 1;
                continue;
            };
            if *want >= 0.01 * top {
                assert!((got - want).abs() <= 0.02 * want, "θo {theta_o}, tilt {tilt}, sin α {sin_max}: {got} vs {want}");
                checked += 1;
            } else {
                assert!((got - want).abs() <= 0.002 * top, "θo {theta_o}, tilt {tilt}, sin α {sin_max}: {got} vs {want}");
            }
        }
        assert!(checked >= 10 && declined <= 6, "{checked} lit cases checked, {declined} declined");
    }
}
