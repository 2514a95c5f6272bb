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

use std::cell::{Cell, RefCell};
use std::rc::Rc;
use std::thread::LocalKey;

use glam::{Mat2, Vec2, Vec3};
use pnd_query::ellipse::Ellipse;
use pnd_query::{FootprintNdf, Query, QueryStats};

use super::Beckmann;
use super::projected::{normal_of_s, s_of_normal};
use crate::geometry::Frame;

/// Candidate lists of dropped [`Pndf`]s kept per thread, refilled by the next gathers, and
/// likewise the buffers of [`Pndf::light_region`]'s terms. A fresh, growing Vec per shading
/// point spent ≈ 2.5% of a P-NDF render in malloc, realloc, memmove and free (perf, demo
/// 160×120 8 spp). The lists are pooled with their `Rc` (an unshared `Rc` is reused as is), so a
/// gather allocates nothing once the pool is warm, and neither does a light sample. A path holds
/// one BSDF at a time, so a few of each suffice.
const POOL_SIZE: usize = 4;

thread_local! {
    static POOL: RefCell<Vec<Rc<FootprintNdf>>> = const { RefCell::new(Vec::new()) };
    static NEAR_POOL: RefCell<Vec<Vec<u32>>> = const { RefCell::new(Vec::new()) };
    /// An empty list a dropped [`Pndf`] swaps in for its own (no allocation).
    static EMPTY: Rc<FootprintNdf> = Rc::new(FootprintNdf::default());
}

/// An item of this thread's `pool`, if it holds one.
fn take<T: 'static>(pool: &'static LocalKey<RefCell<Vec<T>>>) -> Option<T> {
    pool.try_with(|p| p.borrow_mut().pop()).ok().flatten()
}

/// Keeps `item` in this thread's `pool` for a later [`take`] (dropped when the pool is full or
/// the thread is ending).
fn give_back<T: 'static>(pool: &'static LocalKey<RefCell<Vec<T>>>, item: T) {
    let _ = pool.try_with(|p| {
        let mut p = p.borrow_mut();
        if p.len() < POOL_SIZE {
            p.push(item);
        }
    });
}

/// The projected normals that can reflect a light towards the eye: the square `c ± r` in `s`,
/// the weight `z` of the candidate terms near it, their means moved by `gradient`
/// ([`Pndf::light_region`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightRegion {
    pub c: Vec2,
    pub r: f32,
    pub z: f32,
    /// The half vector's gradient over the footprint towards the light's centre (row-major,
    /// in `s` per UV unit; zero without footprint geometry).
    pub gradient: [f32; 4],
}

/// A sphere light as a footprint P-NDF sees it ([`Pndf::light_ellipse`]): the directions of the
/// cone towards it, `normalize(wc + tan α (v₁ t₁ + v₂ t₂))` for `|v| ≤ 1` (exactly the cone of
/// half-angle α), reflect towards the eye about projected normals that fill, to first order,
/// the ellipse `s = c + M v`; `mass` is the P-NDF's weight over it, `∫_ellipse D_P ds`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightEllipse {
    pub ellipse: Ellipse,
    pub mass: f32,
    /// The half vector's gradient over the footprint towards the light's centre.
    pub gradient: [f32; 4],
    /// The cone: its axis `wc` and tangents `t₁`, `t₂` (local frame), scaled by `tan α`.
    pub axis: Vec3,
    pub t1: Vec3,
    pub t2: Vec3,
}

impl LightEllipse {
    /// The cone's direction at ellipse coordinates `v` (local frame, unit), `|v| ≤ 1` inside.
    pub fn direction(&self, v: Vec2) -> Vec3 {
        (self.axis + v.x * self.t1 + v.y * self.t2).normalize_or_zero()
    }
}

/// The largest `sin α` (light radius over distance) of a sphere light whose specular light a
/// footprint P-NDF takes in closed form (`Bsdf::sphere_specular`): the light's half vectors
/// are an ellipse of projected normals to first order, and the factor before `D_P` is taken at
/// the light's centre, both of which lose accuracy as the cone widens (docs/glints.md).
pub const MAX_CLOSED_FORM_SIN: f32 = 0.15;

/// How far (as a fraction of the ellipse's minor semi-axis) the exact half vectors of a sphere
/// light's cone may lie from the fitted ellipse ([`Pndf::light_ellipse`]) for the closed form to
/// be used.
pub const ELLIPSE_FIT: f32 = 0.05;

/// A footprint P-NDF in the local frame.
///
/// Cost: the footprint's candidate elements are gathered once per shading point (one BVH
/// traversal, [`Query::footprint_ndf`]); every `d`, `pdf` and `sample` then reads that list
/// (a few multiply-adds and at most one `exp` per element) instead of walking the tree again.
///
/// Masking: the P-NDF has no closed-form Smith Λ, so shadowing and masking use the exact Smith
/// height-correlated term of a Beckmann surface of the microstructure's overall roughness
/// (`masking.alpha`, the RMS slope of the whole normal map plus σr, see
/// [`crate::microstructure`]). The same term is used by the classic and smooth methods, so the
/// three describe one surface.
#[derive(Clone, Debug, PartialEq)]
pub struct Pndf {
    /// The footprint's P-NDF as its list of candidate elements, with `Z = ∫ D_P ds` and the mean
    /// normal; shared by the camera samples of one pixel (the microstructure module's
    /// `PixelNdfCache`, which also hands a list it lets go back through [`recycle`]).
    pub ndf: Rc<FootprintNdf>,
    /// True when the local y axis points along the texture's −v (mirrored UV mapping).
    pub flip_y: bool,
    pub masking: Beckmann,
    /// Where the footprint lies, for the half vector's variation over it (camera vertices).
    pub geometry: Option<FootprintGeometry>,
    /// The last `(s, D_P(s))` evaluated without a gradient: a BSDF evaluates the same half vector
    /// for its value and its density.
    last: Cell<(Vec2, f32)>,
    /// The terms of the last [`Pndf::light_region`], which [`Pndf::sample_near`] and
    /// [`Pndf::pdf_near`] read (one light at a time).
    near: RefCell<Vec<u32>>,
}

/// The world-space geometry of a footprint, for the variation of the half vector over it: the
/// footprint's centre `p`, the viewer `eye`, the local frame there, the world offsets `dp` of the
/// footprint's two axes and the frames at `p + dp` (the shading normal turns over a curved
/// surface), and `axes⁻¹`, the inverse of the axes' images `[a b]` in mixture coordinates.
///
/// For a light point `y` the half vector `h(p') = normalize(normalize(eye − p') + normalize(y − p'))`
/// in the local frame at `p'` varies over the footprint as `s_c + H (u − u_p)` to first order,
/// with `H [a b] = [s(p + dp_a) − s(p), s(p + dp_b) − s(p)]` (differences along the axes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FootprintGeometry {
    pub p: Vec3,
    pub eye: Vec3,
    pub frame: Frame,
    pub dp: [Vec3; 2],
    pub frames: [Frame; 2],
    pub axes_inv: Mat2,
}

impl FootprintGeometry {
    /// `H = ∂s_h/∂u` (row-major, local frame, y not yet flipped) for the light point `y`, or
    /// `None` when it is not finite.
    pub fn gradient(&self, y: Vec3) -> Option<[f32; 4]> {
        let s = |f: &Frame, p: Vec3| {
            let h = ((self.eye - p).normalize_or_zero() + (y - p).normalize_or_zero()).normalize_or_zero();
            let l = f.to_local(h);
            Vec2::new(l.x, l.y)
        };
        let s0 = s(&self.frame, self.p);
        let da = s(&self.frames[0], self.p + self.dp[0]) - s0;
        let db = s(&self.frames[1], self.p + self.dp[1]) - s0;
        let h = Mat2::from_cols(da, db) * self.axes_inv;
        let g = [h.x_axis.x, h.y_axis.x, h.x_axis.y, h.y_axis.y];
        g.iter().all(|v| v.is_finite()).then_some(g)
    }
}

impl Pndf {
    /// Gathers the candidate elements of `query` (one traversal) into a buffer of this thread's
    /// pool.
    pub fn new(query: &Query<'_, '_>, flip_y: bool, masking: Beckmann) -> Self {
        // Only unshared lists enter the pool ([`recycle`]), so `get_mut` reaches a pooled one.
        let mut ndf = take(&POOL).unwrap_or_default();
        if let Some(fresh) = Rc::get_mut(&mut ndf) {
            query.footprint_ndf_into(fresh, &mut QueryStats::default());
        }
        Self::shared(ndf, flip_y, masking)
    }

    /// A P-NDF reading a candidate list gathered earlier (the same footprint).
    pub fn shared(ndf: Rc<FootprintNdf>, flip_y: bool, masking: Beckmann) -> Self {
        let near = take(&NEAR_POOL).unwrap_or_default();
        Pndf { ndf, flip_y, masking, geometry: None, last: Cell::new((Vec2::NAN, 0.0)), near: RefCell::new(near) }
    }

    /// This P-NDF with the footprint's geometry, so that [`Pndf::d_from_point`] follows the half
    /// vector over the footprint.
    pub fn with_geometry(mut self, geometry: Option<FootprintGeometry>) -> Self {
        self.geometry = geometry;
        self
    }

    /// `Z = ∫ D_P ds`, the footprint weight in reach.
    pub fn z(&self) -> f32 {
        self.ndf.total_weight()
    }

    fn s_of(&self, h: Vec3) -> Vec2 {
        s_of_normal(h, self.flip_y)
    }

    fn h_of(&self, s: Vec2) -> Vec3 {
        normal_of_s(s, self.flip_y)
    }

    /// A drawn `s` of density `pdf_s` as the normal `h` with its solid-angle density
    /// `pdf_s · cos θh`, or `None` when that is not a positive finite density.
    fn lift(&self, s: Vec2, pdf_s: f32) -> Option<(Vec3, f32)> {
        let h = self.h_of(s);
        let pdf = pdf_s * h.z;
        (pdf > 0.0 && pdf.is_finite() && h.is_finite()).then_some((h, pdf))
    }

    /// D(h) = D_P(s(h)) for `h` in the upper hemisphere.
    pub fn d(&self, h: Vec3) -> f32 {
        if h.z.is_nan() || h.z <= 0.0 {
            return 0.0;
        }
        let s = self.s_of(h);
        let (ls, ld) = self.last.get();
        if ls == s {
            return ld;
        }
        let d = self.ndf.eval(s);
        let d = if d.is_finite() { d } else { 0.0 };
        self.last.set((s, d));
        d
    }

    /// D for light arriving from the point `y`: the footprint's distribution with the half
    /// vector that each part of the footprint sees for that point (to first order,
    /// [`FootprintGeometry`]), `h` being the half vector at the footprint's centre. Without
    /// geometry this is [`Pndf::d`].
    pub fn d_from_point(&self, h: Vec3, y: Vec3) -> f32 {
        if h.z.is_nan() || h.z <= 0.0 {
            return 0.0;
        }
        let Some(g) = self.geometry.and_then(|g| g.gradient(y)) else { return self.d(h) };
        let g = if self.flip_y { [g[0], g[1], -g[2], -g[3]] } else { g };
        let d = self.ndf.eval_with_gradient(self.s_of(h), g);
        if d.is_finite() { d } else { 0.0 }
    }

    /// Draws `s` from `D_P / Z` (`u[2]` picks the element, `u[0]`, `u[1]` place `s` inside
    /// it) and lifts it to `h = (s, √(1 − |s|²))`; the density w.r.t. solid angle of `h` is
    /// `pdf_s · cos θh`.
    pub fn sample(&self, _wo: Vec3, u: [f32; 3]) -> Option<(Vec3, f32)> {
        let (s, pdf_s) = self.ndf.sample(u[2], u[0], u[1])?;
        self.lift(s, pdf_s)
    }

    /// The normal of [`Pndf::sample`] without its density: for a BSDF, which evaluates `D` and
    /// the density at the direction it reflects to anyway (one read of the list instead of two).
    pub fn sample_normal(&self, u: [f32; 3]) -> Option<Vec3> {
        let s = self.ndf.sample_s(u[2], u[0], u[1])?;
        let h = self.h_of(s);
        (h.z > 0.0 && h.is_finite()).then_some(h)
    }

    /// The square of projected normals `c ± r` that holds the half vectors of every direction
    /// within the angle `asin(sin_max)` of the unit direction `wc` (local frame, towards a
    /// light's centre) seen from `wo`, with the weight of the terms near it
    /// ([`FootprintNdf::near_terms`], kept for [`Pndf::sample_near`] and [`Pndf::pdf_near`]);
    /// `None` when no term is. A direction `δωi` away moves the
    /// half vector by at most `|δωi| / (2 ωo·h)` (`h = (ωo + ωi)/(2 ωo·h)`), and the projection
    /// to `s` shortens it; the radius has 25% to spare for the second order.
    pub fn light_region(&self, wo: Vec3, wc: Vec3, sin_max: f32, centre: Vec3) -> Option<LightRegion> {
        let h = (wo + wc).normalize_or_zero();
        let cos_d = wo.dot(h);
        if h.z <= 0.0 || cos_d <= 0.0 || sin_max.is_nan() || sin_max < 0.0 {
            return None;
        }
        let alpha = sin_max.min(1.0).asin();
        let r = 1.25 * alpha / (2.0 * cos_d.max(0.05)) + 1e-4;
        let c = self.s_of(h);
        // The terms move with the half vector's gradient towards the light's centre, as light
        // samples from its points evaluate them (`d_from_point`).
        let g = self.geometry.and_then(|g| g.gradient(centre)).unwrap_or([0.0; 4]);
        let g = if self.flip_y { [g[0], g[1], -g[2], -g[3]] } else { g };
        let z = self.ndf.near_terms(c, r, g, &mut self.near.borrow_mut());
        (z > 0.0 && z.is_finite()).then_some(LightRegion { c, r, z, gradient: g })
    }

    /// The sphere light seen from `wo` across the cone of half-angle `asin(sin_max)` around the
    /// unit direction `wc` (local frame, towards the light's centre `centre`) as an ellipse of
    /// projected normals, and the P-NDF's mass over it (docs/glints.md, "Sphere lights in closed
    /// form"). The ellipse is fitted through the exact half vectors of the four cone directions
    /// `v = ±e₁, ±e₂` (centre: their mean, axes: their half-differences), so its centre carries
    /// the map's second-order bend. `None` when the cone reaches the horizon or nothing lies in
    /// the ellipse.
    pub fn light_ellipse(&self, wo: Vec3, wc: Vec3, sin_max: f32, centre: Vec3) -> Option<LightEllipse> {
        if !(0.0..0.99).contains(&sin_max) || wo.z <= 0.0 {
            return None;
        }
        let tan_a = sin_max / (1.0 - sin_max * sin_max).sqrt();
        let (t1, t2) = wc.any_orthonormal_pair();
        let (t1, t2) = (t1 * tan_a, t2 * tan_a);
        let s_at = |d: Vec3| -> Option<Vec2> {
            let wi = (wc + d).normalize_or_zero();
            let h = (wo + wi).normalize_or_zero();
            (wi.z > 0.0 && h.z > 0.0).then(|| self.s_of(h))
        };
        let (a0, a1, b0, b1) = (s_at(t1)?, s_at(-t1)?, s_at(t2)?, s_at(-t2)?);
        let c = 0.25 * (a0 + a1 + b0 + b1);
        let (ca, cb) = (0.5 * (a0 - a1), 0.5 * (b0 - b1));
        let ellipse = Ellipse { c, m: [ca.x, cb.x, ca.y, cb.y] };
        // The map from the cone to s bends more as the view or the light nears grazing: the
        // exact half vectors of the four diagonal directions must lie within ELLIPSE_FIT of the
        // ellipse's minor semi-axis from where the ellipse puts them, or the light is sampled.
        let minor = ellipse.semi_axes().0;
        let r = core::f32::consts::FRAC_1_SQRT_2;
        for v in [Vec2::new(r, r), Vec2::new(-r, r), Vec2::new(-r, -r), Vec2::new(r, -r)] {
            if (s_at(v.x * t1 + v.y * t2)? - ellipse.point(v)).length() > ELLIPSE_FIT * minor {
                return None;
            }
        }
        let g = self.geometry.and_then(|g| g.gradient(centre)).unwrap_or([0.0; 4]);
        let g = if self.flip_y { [g[0], g[1], -g[2], -g[3]] } else { g };
        let mass = self.ndf.mass_in(g, &ellipse);
        (mass > 0.0 && mass.is_finite()).then_some(LightEllipse { ellipse, mass, gradient: g, axis: wc, t1, t2 })
    }

    /// `Σ_i m_i k(ωi_i)` (for two factors at once): each term's share `m_i` of the light's mass weighed by `k` at the cone
    /// direction `ωi_i` where that term's share lies (its mean's point of the ellipse), for the
    /// factors of the reflected light that vary across a light.
    ///
    /// The sums are remembered with the light's ellipse for `wo` (local frame): the camera
    /// samples of a pixel, shaded at its centre, share them (`k` must depend on nothing but `wo`
    /// and the cone direction, and the material, which owns the list).
    pub fn weighted_light_mass(&self, le: &LightEllipse, wo: Vec3, k: &mut dyn FnMut(Vec3) -> [f32; 2]) -> [f32; 2] {
        let key = [wo.x, wo.y, wo.z, le.axis.x, le.axis.y, le.axis.z].map(f32::to_bits);
        self.ndf.weighted_mass_in(le.gradient, &le.ellipse, key, &mut |v| k(le.direction(v)))
    }

    /// A direction of the cone of `le` (local frame), drawn from the P-NDF's share of the
    /// ellipse ([`FootprintNdf::sample_in`]): where to look for the light's visibility.
    pub fn sample_light_ellipse(&self, le: &LightEllipse, u: [f32; 3]) -> Option<Vec3> {
        let wi = le.direction(self.ndf.sample_in(le.gradient, &le.ellipse, u)?);
        (wi != Vec3::ZERO && wi.is_finite()).then_some(wi)
    }

    /// Draws `h` from the P-NDF restricted to the terms near `region`, the last region this P-NDF
    /// made (its density inside the region is `D_P / z`, [`FootprintNdf::sample_among`]), with
    /// its solid-angle density `pdf_s · cos θh`.
    pub fn sample_near(&self, region: &LightRegion, u: [f32; 3]) -> Option<(Vec3, f32)> {
        let (s, pdf_s) = self.ndf.sample_among(&self.near.borrow(), region.gradient, region.z, [u[2], u[0], u[1]])?;
        self.lift(s, pdf_s)
    }

    /// The density of [`Pndf::sample_near`] drawing `h`.
    pub fn pdf_near(&self, region: &LightRegion, h: Vec3) -> f32 {
        if h.z.is_nan() || h.z <= 0.0 {
            return 0.0;
        }
        let p = self.ndf.pdf_among(&self.near.borrow(), self.s_of(h), region.gradient, region.z) * h.z;
        if p.is_finite() { p } else { 0.0 }
    }

    /// The density of [`Pndf::sample`]: `D_P(s)/Z · cos θh`.
    pub fn pdf(&self, wo: Vec3, h: Vec3) -> f32 {
        self.pdf_given_d(wo, h, self.d(h))
    }

    /// [`Pndf::pdf`] given `d` = [`Pndf::d`]`(h)` already evaluated.
    pub fn pdf_given_d(&self, _wo: Vec3, h: Vec3, d: f32) -> f32 {
        let z = self.z();
        if z.is_nan() || z <= 0.0 {
            return 0.0;
        }
        let p = d / z * h.z.max(0.0);
        if p.is_finite() { p } else { 0.0 }
    }

    pub fn g1(&self, w: Vec3, h: Vec3) -> f32 {
        self.masking.g1(w, h)
    }

    pub fn g(&self, wo: Vec3, wi: Vec3, h: Vec3) -> f32 {
        self.masking.g(wo, wi, h)
    }
}

impl Drop for Pndf {
    /// Returns the light-region buffer to this thread's pool, and the candidate list too when no
    /// other P-NDF shares it.
    fn drop(&mut self) {
        let mut near = std::mem::take(self.near.get_mut());
        if near.capacity() > 0 {
            near.clear();
            give_back(&NEAR_POOL, near);
        }
        let Ok(empty) = EMPTY.try_with(Rc::clone) else { return };
        recycle(std::mem::replace(&mut self.ndf, empty));
    }
}

/// Drops a candidate list, returning its buffers to this thread's pool (for the next
/// [`Pndf::new`]) when this was its last holder: the caches that keep a pixel's or an indirect
/// footprint's list call it when they let one go.
pub fn recycle(mut ndf: Rc<FootprintNdf>) {
    // A list another holder keeps (the thread's shared empty list among them) is not ours.
    if Rc::get_mut(&mut ndf).is_some() {
        give_back(&POOL, ndf);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pnd_bake::{BakeParams, NoProgress, NormalMap, bake};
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
        let view = MixtureView::from_parts(&baked.metadata, &baked.elements, &baked.nodes).unwrap();
        let fp = Footprint::isotropic_texels(Vec2::new(0.4, 0.6), 3.0, 32, 32);
        let q = view.query(&fp, &QueryOptions::default()).unwrap();
        let p = Pndf::new(&q, false, Beckmann::new(0.2));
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
        assert!((sum - p.z() as f64).abs() < 1e-3 * p.z() as f64, "∫D = {sum}, Z = {}", p.z());
        for k in 0..200 {
            let u = [(k as f32 * 0.618_034) % 1.0, (k as f32 * 0.414_214) % 1.0, (k as f32 + 0.5) / 200.0];
            if let Some((h, pdf)) = p.sample(Vec3::Z, u) {
                let fresh = Pndf::new(&q, false, p.masking);
                assert!((fresh.pdf(Vec3::Z, h) - pdf).abs() <= 1e-3 * pdf, "sample {k}");
            }
        }
    }
}
