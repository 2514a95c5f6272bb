//! The footprint P-NDF of a microstructure material as a microfacet distribution
//! (Yan, Hašan, Marschner, Ramamoorthi 2016, "Position-normal distributions for efficient
//! rendering of specular microstructure").
//!
//! In the hit's texture-aligned shading frame (x along the texture's +u tangent, y along its +v
//! tangent, z the macro normal) a microfacet normal `h` has projected normal `s = (h.x, h.y)`,
//! the coordinates the mixture's `s` axes use (red = +u, green = +v up the image). Because
//! `ds = cos θh dω`, the solid-angle NDF is the P-NDF itself, with no extra Jacobian:
//! `D(h) = D_P(s(h))`, and `∫ D(h) cos θh dω = ∫ D_P ds = Z ≈ 1`. Sampling draws `s` exactly from
//! `D_P / Z` (pnd-query's exact sampler), so the solid-angle density of `h` is
//! `pdf_s(s) · cos θh`, and the microfacet-reflection lobe turns it into
//! `pdf(ωi) = pdf_s(s) · cos θh / (4 |ωo·h|)`.

use std::cell::Cell;

use glam::{Vec2, Vec3};
use pnd_query::Query;

use super::Beckmann;

/// Largest difference in `s` (per component) at which a memoised `D_P` is reused: ten times the
/// rounding error of recomputing a half vector in f32, and 500 times below σr = 0.005, where D_P
/// changes by less than 10⁻³ relative.
const MEMO_TOLERANCE: f32 = 1e-6;

/// A footprint P-NDF in the local frame.
///
/// Masking: the P-NDF has no closed-form Smith Λ, so shadowing and masking use the exact Smith
/// height-correlated term of a Beckmann surface of the microstructure's overall roughness
/// (`masking.alpha`, the RMS slope of the whole normal map plus σr, see
/// [`crate::microstructure`]). The same term is used by the classic and smooth methods, so the
/// three describe one surface.
#[derive(Clone, Debug)]
pub struct Pndf {
    /// The footprint resolved against its level of the mixture.
    pub query: Query<'static, 'static>,
    /// `Z = ∫ D_P ds`, the footprint weight in reach (computed once per shading point).
    pub z: f32,
    /// True when the local y axis points along the texture's −v (mirrored UV mapping).
    pub flip_y: bool,
    pub masking: Beckmann,
    /// The last `(s, D_P(s))` evaluated or sampled: a BSDF evaluates `f` and `pdf` at the same
    /// half vector (light sample, then MIS weight; BSDF sample, then its value and density), so
    /// each traversal is done once.
    memo: Cell<Option<(Vec2, f32)>>,
}

impl PartialEq for Pndf {
    /// Two P-NDFs are equal when they read the same level with the same effective footprint.
    fn eq(&self, other: &Self) -> bool {
        self.query.level() == other.query.level()
            && self.query.effective_cov() == other.query.effective_cov()
            && self.z == other.z
            && self.flip_y == other.flip_y
            && self.masking == other.masking
    }
}

impl Pndf {
    /// Resolves the total weight of `query` once.
    pub fn new(query: Query<'static, 'static>, flip_y: bool, masking: Beckmann) -> Self {
        let z = query.total_weight();
        Self::with_total(query, z, flip_y, masking)
    }

    /// As [`Pndf::new`] for a caller that already holds `z = query.total_weight()` (e.g. from
    /// `Query::total_weight_and_mean_normal`); sampling relies on it being exactly that value.
    pub fn with_total(query: Query<'static, 'static>, z: f32, flip_y: bool, masking: Beckmann) -> Self {
        Pndf { query, z: if z.is_finite() { z } else { 0.0 }, flip_y, masking, memo: Cell::new(None) }
    }

    fn s_of(&self, h: Vec3) -> Vec2 {
        Vec2::new(h.x, if self.flip_y { -h.y } else { h.y })
    }

    /// D(h) = D_P(s(h)) for `h` in the upper hemisphere.
    pub fn d(&self, h: Vec3) -> f32 {
        if h.z.is_nan() || h.z <= 0.0 {
            return 0.0;
        }
        let s = self.s_of(h);
        // Reflecting a sampled h and taking the half vector again reproduces s only up to
        // f32 rounding (a few 10⁻⁸), so the memo matches within MEMO_TOLERANCE.
        if let Some((ms, md)) = self.memo.get()
            && (ms - s).abs().max_element() <= MEMO_TOLERANCE
        {
            return md;
        }
        let d = self.query.eval(s);
        let d = if d.is_finite() { d } else { 0.0 };
        self.memo.set(Some((s, d)));
        d
    }

    /// Draws `s` from `D_P / Z` (`u[2]` picks the element, `u[0]`, `u[1]` place `s` inside
    /// it) and lifts it to `h = (s, √(1 − |s|²))`; the density w.r.t. solid angle of `h` is
    /// `pdf_s · cos θh`.
    pub fn sample(&self, _wo: Vec3, u: [f32; 3]) -> Option<(Vec3, f32)> {
        if self.z.is_nan() || self.z <= 0.0 {
            return None;
        }
        let (s, pdf_s) = self.query.sample_given_total(self.z, u[2], u[0], u[1])?;
        let z = (1.0 - s.length_squared()).max(0.0).sqrt();
        let h = Vec3::new(s.x, if self.flip_y { -s.y } else { s.y }, z);
        // The sampler evaluated D_P(s) = pdf_s · Z already.
        self.memo.set(Some((s, pdf_s * self.z)));
        let pdf = pdf_s * z;
        (pdf > 0.0 && pdf.is_finite() && h.is_finite()).then_some((h, pdf))
    }

    /// The density of [`Pndf::sample`]: `D_P(s)/Z · cos θh`.
    pub fn pdf(&self, _wo: Vec3, h: Vec3) -> f32 {
        if self.z.is_nan() || self.z <= 0.0 {
            return 0.0;
        }
        let p = self.d(h) / self.z * h.z.max(0.0);
        if p.is_finite() { p } else { 0.0 }
    }

    pub fn g1(&self, w: Vec3, h: Vec3) -> f32 {
        self.masking.g1(w, h)
    }

    pub fn g(&self, wo: Vec3, wi: Vec3, h: Vec3) -> f32 {
        self.masking.g(wo, wi, h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pnd_build::{BakeParams, NoProgress, NormalMap, bake};
    use pnd_query::{Footprint, MixtureView, QueryOptions};

    /// On a baked 32² bumpy map: ∫ D(h) cosθh dω = Z (midpoint quadrature over the s-disk, where
    /// dω cosθh = ds), and every sample's reported density equals `pdf` at the sampled normal.
    #[test]
    fn pndf_is_normalised_to_z_and_its_sampler_reports_its_density() {
        let map = NormalMap::from_fn(32, 32, |c, r| {
            let (x, y) = (c as f32 * 0.39, r as f32 * 0.27);
            [0.15 * x.sin(), 0.12 * y.cos(), 1.0]
        });
        let baked = bake(&map, "t", 0, &BakeParams { sigma_r: 0.02, ..BakeParams::default() }, &NoProgress).unwrap();
        let baked: &'static _ = Box::leak(Box::new(baked));
        let view = MixtureView::from_parts(&baked.metadata, &baked.elements, &baked.nodes).unwrap();
        let view: &'static MixtureView<'static> = Box::leak(Box::new(view));
        let fp = Footprint::isotropic_texels(Vec2::new(0.4, 0.6), 3.0, 32, 32);
        let p = Pndf::new(view.query(&fp, &QueryOptions::default()).unwrap(), false, Beckmann::new(0.2));
        let n = 400;
        let mut sum = 0.0f64;
        for i in 0..n {
            for j in 0..n {
                let s = Vec2::new((i as f32 + 0.5) / n as f32 * 2.0 - 1.0, (j as f32 + 0.5) / n as f32 * 2.0 - 1.0);
                if s.length_squared() < 1.0 {
                    let h = Vec3::new(s.x, s.y, (1.0 - s.length_squared()).sqrt());
                    sum += p.d(h) as f64 * (2.0 / n as f64).powi(2);
                }
            }
        }
        assert!((sum - p.z as f64).abs() < 1e-3 * p.z as f64, "∫D = {sum}, Z = {}", p.z);
        for k in 0..200 {
            let u = [(k as f32 * 0.618_034) % 1.0, (k as f32 * 0.414_214) % 1.0, (k as f32 + 0.5) / 200.0];
            if let Some((h, pdf)) = p.sample(Vec3::Z, u) {
                let fresh = Pndf::new(p.query, false, p.masking);
                assert!((fresh.pdf(Vec3::Z, h) - pdf).abs() <= 1e-3 * pdf, "sample {k}");
            }
        }
    }
}
