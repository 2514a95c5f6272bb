//! Microfacet normal distributions: small value types on the local shading frame (z = mean
//! normal), modelled on Mitsuba 3's `MicrofacetDistribution` and pbrt-v4's
//! `TrowbridgeReitzDistribution`.
//!
//! Every distribution offers the matched set
//! - [`Ndf::d`]: the solid-angle density of microfacet normals, normalised so that
//!   ∫ D(h) cosθh dω = 1 over the hemisphere;
//! - [`Ndf::sample`]: a normal `h` from three uniforms (a mixture picks its component with the
//!   third) and the density [`Ndf::pdf`] of that sample with respect to solid angle of `h`;
//! - [`Ndf::g1`] and [`Ndf::g`]: Smith masking and masking–shadowing.
//!
//! New distributions (the footprint P-NDF, a normal-mapped Beckmann) are new enum variants; the
//! enum keeps dispatch static in the integrator's hot loop.

mod beckmann;
mod classic;
mod pndf;
mod projected;

pub use beckmann::{Beckmann, erf};
pub use classic::NormalMapped;
pub use pndf::{FootprintGeometry, LightEllipse, LightRegion, MAX_CLOSED_FORM_SIN, Pndf, recycle};
pub use projected::{normal_of_s, s_of_normal};

use glam::Vec3;

/// A microfacet distribution in the local shading frame.
#[derive(Clone, Debug, PartialEq)]
// The P-NDF variant carries its footprint's geometry (a few hundred bytes); a BSDF is built once
// per shading point and never stored in bulk, so boxing it would only add an allocation.
#[allow(clippy::large_enum_variant)]
pub enum Ndf {
    Beckmann(Beckmann),
    /// The footprint P-NDF of a microstructure material (docs/glints.md).
    Pndf(Pndf),
    /// The classic method: a Gaussian of σr around the normal map's normal at the hit.
    Classic(NormalMapped),
}

impl Ndf {
    /// D(h): solid-angle density of microfacet normals (∫ D cosθh dω = 1).
    #[inline]
    pub fn d(&self, h: Vec3) -> f32 {
        match self {
            Ndf::Beckmann(b) => b.d(h),
            Ndf::Pndf(p) => p.d(h),
            Ndf::Classic(c) => c.d(h),
        }
    }

    /// D for light arriving from the point `y` (`h` the half vector at the shading point): a
    /// footprint P-NDF follows the half vector over its footprint; every other NDF is `d(h)`.
    #[inline]
    pub fn d_from_point(&self, h: Vec3, y: Vec3) -> f32 {
        match self {
            Ndf::Pndf(p) => p.d_from_point(h, y),
            _ => self.d(h),
        }
    }

    /// A microfacet normal for outgoing direction `wo` and its pdf w.r.t. solid angle of `h`;
    /// `None` when no valid normal results (never NaN).
    #[inline]
    pub fn sample(&self, wo: Vec3, u: [f32; 3]) -> Option<(Vec3, f32)> {
        match self {
            Ndf::Beckmann(b) => b.sample(wo, u),
            Ndf::Pndf(p) => p.sample(wo, u),
            Ndf::Classic(c) => c.sample(wo, u),
        }
    }

    /// The normal of [`Ndf::sample`] alone, for callers that evaluate the density where the
    /// normal reflects to (a BSDF sample): the P-NDF then reads its list once instead of twice.
    #[inline]
    pub fn sample_normal(&self, wo: Vec3, u: [f32; 3]) -> Option<Vec3> {
        match self {
            Ndf::Pndf(p) => p.sample_normal(u),
            _ => self.sample(wo, u).map(|(h, _)| h),
        }
    }

    /// The density of [`Ndf::sample`] at `h` given `wo`.
    #[inline]
    pub fn pdf(&self, wo: Vec3, h: Vec3) -> f32 {
        match self {
            Ndf::Beckmann(b) => b.pdf(wo, h),
            Ndf::Pndf(p) => p.pdf(wo, h),
            Ndf::Classic(c) => c.pdf(wo, h),
        }
    }

    /// [`Ndf::pdf`] given `d` = [`Ndf::d`]`(h)` already evaluated (one D per direction pair when
    /// a BSDF wants both its value and its density).
    #[inline]
    pub fn pdf_given_d(&self, wo: Vec3, h: Vec3, d: f32) -> f32 {
        match self {
            Ndf::Beckmann(b) => b.pdf_given_d(wo, h, d),
            Ndf::Pndf(p) => p.pdf_given_d(wo, h, d),
            Ndf::Classic(c) => c.pdf_given_d(wo, h, d),
        }
    }

    /// Smith masking G1(w, h).
    #[inline]
    pub fn g1(&self, w: Vec3, h: Vec3) -> f32 {
        match self {
            Ndf::Beckmann(b) => b.g1(w, h),
            Ndf::Pndf(p) => p.g1(w, h),
            Ndf::Classic(c) => c.g1(w, h),
        }
    }

    /// Masking–shadowing G(wo, wi, h).
    #[inline]
    pub fn g(&self, wo: Vec3, wi: Vec3, h: Vec3) -> f32 {
        match self {
            Ndf::Beckmann(b) => b.g(wo, wi, h),
            Ndf::Pndf(p) => p.g(wo, wi, h),
            Ndf::Classic(c) => c.g(wo, wi, h),
        }
    }

    /// An RMS-slope-like roughness, used to widen ray differentials after a bounce.
    pub fn roughness(&self) -> f32 {
        match self {
            Ndf::Beckmann(b) => b.alpha,
            Ndf::Pndf(p) => p.masking.alpha,
            Ndf::Classic(c) => c.masking.alpha,
        }
    }
}
