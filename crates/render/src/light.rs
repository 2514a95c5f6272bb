//! Lights: one enum ([`Light`]) with a matched [`Light::sample`] / [`Light::pdf`] /
//! [`Light::eval`] (pbrt-v4's interface: explicit uniforms in, `Option` out), and the set of a
//! frame's emitters with the probabilities of choosing each for next-event estimation
//! ([`LightSet`]).
//!
//! - [`Light::Sphere`]: an omni light as a sphere of radius r > 0 emitting uniform radiance
//!   L = c·I / (π r²). Seen from distance d ≫ r it subtends π r²/d² steradians, so its irradiance
//!   is c·I/d²: it acts as a point light of intensity c·I (W/sr) and the image does not change
//!   with the radius beyond the softness of shadows.
//! - [`Light::Point`]: an omni light with `--light-radius 0`, a true point light of intensity c·I
//!   (irradiance c·I/d²). A delta light: sampled by next-event estimation only; BSDF-sampled
//!   rays never hit it and its samples carry no MIS weight.
//! - [`Light::Spot`]: a point light of intensity c·I on its axis, full inside the hotspot cone,
//!   falling off smoothly (pbrt-v4's smoothstep in cos θ) to zero at the falloff cone. Delta.
//! - [`Light::Directional`]: parallel light of irradiance c·I on a surface facing it, in a
//!   cylindrical beam along its axis (full inside the hotspot diameter, smoothly to zero at the
//!   falloff diameter, as 3ds Max's direct lights without overshoot), or everywhere. Delta.
//! - [`Light::Environment`]: light from infinitely far away, uniform ([`Environment::Uniform`],
//!   sampled uniformly on the sphere) or an equirectangular HDR map ([`EnvMap`], importance
//!   sampled by its luminance × sin θ).

use std::f32::consts::PI;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::{Vec2, Vec3};

use crate::geometry::Frame;
use crate::metrics::luminance;

/// A light sample as seen from a reference point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightSample {
    /// Unit direction from the reference point to the light.
    pub wi: Vec3,
    /// Distance to the sampled point (infinite for directional and environment lights).
    pub dist: f32,
    /// Radiance arriving along `wi`; for a delta light the arriving irradiance-like value
    /// (intensity / d² for point and spot lights, irradiance for directional ones), to be used
    /// with `pdf` = 1.
    pub radiance: Vec3,
    /// Solid-angle density of `wi` (not including the light-selection probability); 1 for a
    /// delta light.
    pub pdf: f32,
    /// The light is a delta light (point, spot, directional): no MIS weight.
    pub delta: bool,
}

/// A spherical area light emitting `radiance` from its outside.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SphereLight {
    pub center: Vec3,
    pub radius: f32,
    pub radiance: Vec3,
}

impl SphereLight {
    /// A sphere of radius `radius` replacing an omni light of colour × intensity `intensity`.
    pub fn from_intensity(center: Vec3, radius: f32, intensity: Vec3) -> Self {
        let r = radius.max(1e-6);
        SphereLight { center, radius: r, radiance: intensity / (PI * r * r) }
    }

    /// The intensity c·I this sphere stands for.
    pub fn intensity(&self) -> Vec3 {
        self.radiance * (PI * self.radius * self.radius)
    }

    /// Samples the cone of directions subtended by the sphere uniformly (pbrt-v4
    /// `Sphere::Sample(ctx, u)` / `SampleUniformCone`): cosθmax = √(1 − r²/d²), density
    /// 1 / (2π (1 − cosθmax)). Points inside the sphere see only its inside, which does not
    /// emit: `None`.
    #[inline(always)]
    pub fn sample(&self, p: Vec3, u: [f32; 2]) -> Option<LightSample> {
        let to_c = self.center - p;
        let d2 = to_c.length_squared();
        let r2 = self.radius * self.radius;
        if d2 <= r2 * 1.0001 {
            return None;
        }
        let d = d2.sqrt();
        let sin2_max = r2 / d2;
        let cos_max = (1.0 - sin2_max).max(0.0).sqrt();
        let one_minus = cone_one_minus_cos(sin2_max, cos_max);
        let cos_t = 1.0 - u[0] * one_minus;
        let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
        let phi = 2.0 * PI * u[1];
        let frame = Frame::from_normal(to_c / d);
        let wi = frame.to_world(Vec3::new(sin_t * phi.cos(), sin_t * phi.sin(), cos_t)).normalize();
        let dist = self.intersect(p, wi).unwrap_or(d - self.radius);
        Some(LightSample { wi, dist, radiance: self.radiance, pdf: 1.0 / (2.0 * PI * one_minus), delta: false })
    }

    /// The density [`SphereLight::sample`] gives direction `wi` from `o`. It is positive
    /// exactly for the directions [`SphereLight::intersect`] finds the sphere along from `o` (the
    /// same closest-approach test decides both), so a ray that hits the sphere never gets
    /// density 0; the value is the cone density as seen from `o`.
    pub fn pdf(&self, o: Vec3, wi: Vec3) -> f32 {
        let to_c = self.center - o;
        let d2 = to_c.length_squared();
        let r2 = self.radius * self.radius;
        if d2 <= r2 * 1.0001 || self.intersect(o, wi).is_none() {
            return 0.0;
        }
        let sin2_max = r2 / d2;
        let cos_max = (1.0 - sin2_max).max(0.0).sqrt();
        1.0 / (2.0 * PI * cone_one_minus_cos(sin2_max, cos_max))
    }

    /// The nearest positive distance along the unit direction `w` from `o` to the sphere's
    /// outside surface (rays from inside find nothing: the inside does not emit).
    pub fn intersect(&self, o: Vec3, w: Vec3) -> Option<f32> {
        let oc = o - self.center;
        let b = oc.dot(w);
        let c = oc.length_squared() - self.radius * self.radius;
        if c <= 0.0 {
            return None;
        }
        // Numerically stable form: the discriminant from the closest-approach distance
        // (pbrt-v4 Sphere::BasicIntersect, Hearn & Baker).
        let closest = oc - b * w;
        let disc = self.radius * self.radius - closest.length_squared();
        if disc < 0.0 || b >= 0.0 {
            return None;
        }
        let t = -b - disc.sqrt();
        (t > 0.0).then_some(t)
    }
}

/// 1 − cosθmax, computed from sin²θmax when the cone is narrow to avoid cancellation.
fn cone_one_minus_cos(sin2_max: f32, cos_max: f32) -> f32 {
    if sin2_max < 1e-3 { 0.5 * sin2_max + 0.125 * sin2_max * sin2_max } else { 1.0 - cos_max }
}

/// pbrt-v4's `SmoothStep`: 0 below `a`, 1 above `b`, 3t² − 2t³ between.
fn smoothstep(a: f32, b: f32, x: f32) -> f32 {
    if a == b {
        return if x < a { 0.0 } else { 1.0 };
    }
    let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// A spot light: a point light of intensity `intensity` along `direction`, full inside the
/// hotspot cone, smoothly to zero at the falloff cone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpotLight {
    pub position: Vec3,
    /// Unit direction the spot shines along.
    pub direction: Vec3,
    pub intensity: Vec3,
    /// cos of the half angles of the hotspot and falloff cones (`cos_hotspot ≥ cos_falloff`).
    pub cos_hotspot: f32,
    pub cos_falloff: f32,
}

impl SpotLight {
    /// A spot from 3ds Max's full cone angles in degrees (the hotspot is kept inside the falloff).
    pub fn from_cones(position: Vec3, direction: Vec3, intensity: Vec3, hotspot_deg: f32, falloff_deg: f32) -> Self {
        let falloff = falloff_deg.clamp(0.0, 360.0).to_radians() * 0.5;
        let hotspot = hotspot_deg.clamp(0.0, 360.0).to_radians() * 0.5;
        let falloff = falloff.min(PI);
        let hotspot = hotspot.min(falloff);
        SpotLight {
            position,
            direction: direction.normalize_or(-Vec3::Z),
            intensity,
            cos_hotspot: hotspot.cos(),
            cos_falloff: falloff.cos(),
        }
    }

    /// The fraction of the axial intensity sent towards the unit direction `w` (from the light).
    pub fn falloff(&self, w: Vec3) -> f32 {
        smoothstep(self.cos_falloff, self.cos_hotspot, w.dot(self.direction))
    }
}

/// A beam of parallel light: a cylinder about the axis through `origin`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Beam {
    pub origin: Vec3,
    /// Radii of full intensity and of zero intensity (half of 3ds Max's hotspot/falloff).
    pub hotspot_radius: f32,
    pub falloff_radius: f32,
}

/// A directional light: irradiance `irradiance` (on a surface facing it) travelling along
/// `direction`, inside `beam` or everywhere.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DirectionalLight {
    /// Unit direction the light travels along.
    pub direction: Vec3,
    pub irradiance: Vec3,
    pub beam: Option<Beam>,
}

impl DirectionalLight {
    /// The fraction of the irradiance that reaches `p` (1 without a beam).
    pub fn falloff(&self, p: Vec3) -> f32 {
        let Some(b) = &self.beam else { return 1.0 };
        let d = p - b.origin;
        let r = (d - self.direction * d.dot(self.direction)).length();
        1.0 - smoothstep(b.hotspot_radius, b.falloff_radius.max(b.hotspot_radius), r)
    }
}

/// Why an environment map could not be used.
#[derive(Debug, thiserror::Error)]
pub enum EnvMapError {
    #[error("{}: cannot read environment map: {source}", path.display())]
    Image { path: PathBuf, source: image::ImageError },
    #[error("{}: environment map has no pixels", path.display())]
    Empty { path: PathBuf },
}

/// A 1D piecewise-constant distribution over [0, 1) (pbrt's `Distribution1D`).
#[derive(Clone, Debug, PartialEq)]
struct Distribution1d {
    func: Vec<f32>,
    /// cdf[i] = ∫₀^(i/n) f / ∫₀¹ f, n + 1 entries.
    cdf: Vec<f32>,
    /// ∫₀¹ f.
    integral: f32,
}

impl Distribution1d {
    fn new(func: Vec<f32>) -> Self {
        let n = func.len().max(1);
        let mut cdf = Vec::with_capacity(n + 1);
        cdf.push(0.0f32);
        let mut acc = 0.0f64;
        for f in &func {
            acc += f64::from(*f) / n as f64;
            cdf.push(acc as f32);
        }
        let integral = acc as f32;
        if integral > 0.0 {
            for c in &mut cdf {
                *c /= integral;
            }
        } else {
            for (i, c) in cdf.iter_mut().enumerate() {
                *c = i as f32 / n as f32;
            }
        }
        Distribution1d { func, cdf, integral }
    }

    fn count(&self) -> usize {
        self.func.len()
    }

    /// A continuous sample in [0, 1), its density, and its cell.
    fn sample(&self, u: f32) -> (f32, f32, usize) {
        let n = self.count();
        let i = self.cdf.partition_point(|&c| c <= u).saturating_sub(1).min(n - 1);
        let span = self.cdf[i + 1] - self.cdf[i];
        let du = if span > 0.0 { ((u - self.cdf[i]) / span).clamp(0.0, 1.0) } else { 0.5 };
        let pdf = if self.integral > 0.0 { self.func[i] / self.integral } else { 1.0 };
        let x = ((i as f32 + du) / n as f32).min(1.0 - f32::EPSILON);
        (x, pdf, i)
    }

    /// The density at cell `i`.
    fn pdf(&self, i: usize) -> f32 {
        if self.integral > 0.0 { self.func.get(i).map_or(0.0, |f| f / self.integral) } else { 1.0 }
    }
}

/// An equirectangular (latitude–longitude) HDR environment in world space, 3ds Max's z up.
/// Pixel column u ∈ [0, 1) is the azimuth φ = 2πu measured from +x towards +y, row v ∈ [0, 1)
/// from the top is the polar angle θ = πv from +z (the top row looks straight up): direction
/// (sin θ cos φ, sin θ sin φ, cos θ) (pbrt-v3's `InfiniteAreaLight` convention). Each pixel is
/// constant over its cell (nearest lookup), and directions are importance-sampled with density
/// ∝ max(R, G, B) × sin θ per cell: p(ω) = p(u, v) / (2π² sin θ).
#[derive(Clone, Debug, PartialEq)]
pub struct EnvMap {
    pub width: u32,
    pub height: u32,
    /// Linear RGB, rows from the top.
    texels: Vec<Vec3>,
    /// Over rows (θ), then per row over columns (φ).
    marginal: Distribution1d,
    conditional: Vec<Distribution1d>,
    /// The map's mean radiance weighted by solid angle (for the light-selection power).
    mean: Vec3,
}

impl EnvMap {
    /// Loads an image file as an environment: EXR (and other float formats) as linear radiance;
    /// 8- and 16-bit images (PNG, JPEG, ...) are decoded from sRGB to linear.
    pub fn load(path: &Path) -> Result<EnvMap, EnvMapError> {
        let img = image::open(path).map_err(|source| EnvMapError::Image { path: path.to_path_buf(), source })?;
        let float = matches!(img, image::DynamicImage::ImageRgb32F(_) | image::DynamicImage::ImageRgba32F(_));
        let rgb = img.to_rgb32f();
        let (width, height) = rgb.dimensions();
        if width == 0 || height == 0 {
            return Err(EnvMapError::Empty { path: path.to_path_buf() });
        }
        let decode = |c: f32| if float { c } else { crate::texture::srgb_to_linear(c) };
        let texels = rgb.pixels().map(|p| Vec3::new(decode(p.0[0]), decode(p.0[1]), decode(p.0[2]))).collect();
        Ok(EnvMap::from_texels(width, height, texels))
    }

    /// A map from linear RGB texels, rows from the top; negative and non-finite values are 0.
    /// Panics unless there are `width × height ≥ 1` texels (a programming error, not input).
    pub fn from_texels(width: u32, height: u32, texels: Vec<Vec3>) -> EnvMap {
        assert!(width > 0 && height > 0, "an environment map needs at least one texel");
        assert_eq!(texels.len(), width as usize * height as usize, "texel count must be width × height");
        let texels: Vec<Vec3> = texels.into_iter().map(|t| if t.is_finite() { t.max(Vec3::ZERO) } else { Vec3::ZERO }).collect();
        let mut conditional = Vec::with_capacity(height as usize);
        let mut row_weights = Vec::with_capacity(height as usize);
        let mut mean = Vec3::ZERO;
        let mut solid = 0.0f32;
        for j in 0..height as usize {
            let sin_t = (PI * (j as f32 + 0.5) / height as f32).sin();
            let row = &texels[j * width as usize..(j + 1) * width as usize];
            for t in row {
                mean += *t * sin_t;
            }
            solid += sin_t * width as f32;
            let d = Distribution1d::new(row.iter().map(|t| t.max_element() * sin_t).collect());
            row_weights.push(d.integral);
            conditional.push(d);
        }
        let marginal = Distribution1d::new(row_weights);
        EnvMap { width, height, texels, marginal, conditional, mean: if solid > 0.0 { mean / solid } else { Vec3::ZERO } }
    }

    /// The (u, v) image coordinates of direction `w`.
    fn uv(w: Vec3) -> Vec2 {
        let theta = w.z.clamp(-1.0, 1.0).acos();
        let phi = w.y.atan2(w.x).rem_euclid(2.0 * PI);
        Vec2::new(phi / (2.0 * PI), theta / PI)
    }

    fn cell(&self, uv: Vec2) -> (usize, usize) {
        let i = ((uv.x * self.width as f32) as usize).min(self.width as usize - 1);
        let j = ((uv.y * self.height as f32) as usize).min(self.height as usize - 1);
        (i, j)
    }

    /// Radiance arriving from direction `w` (unit, pointing away from the scene).
    pub fn eval(&self, w: Vec3) -> Vec3 {
        let (i, j) = self.cell(Self::uv(w));
        self.texels[j * self.width as usize + i]
    }

    /// The solid-angle density [`EnvMap::sample`] gives direction `w`.
    pub fn pdf(&self, w: Vec3) -> f32 {
        let uv = Self::uv(w);
        let sin_t = (PI * uv.y).sin();
        if sin_t <= 0.0 {
            return 0.0;
        }
        let (i, j) = self.cell(uv);
        self.marginal.pdf(j) * self.conditional[j].pdf(i) / (2.0 * PI * PI * sin_t)
    }

    /// A direction with density ∝ max(R, G, B) sin θ, its radiance and density; `None` for a
    /// black map or a pole.
    pub fn sample(&self, u: [f32; 2]) -> Option<(Vec3, Vec3, f32)> {
        if self.marginal.integral <= 0.0 {
            return None;
        }
        let (v, pdf_v, j) = self.marginal.sample(u[1]);
        let (uu, pdf_u, _) = self.conditional[j].sample(u[0]);
        let (theta, phi) = (PI * v, 2.0 * PI * uu);
        let sin_t = theta.sin();
        if sin_t <= 0.0 {
            return None;
        }
        let w = Vec3::new(sin_t * phi.cos(), sin_t * phi.sin(), theta.cos());
        let pdf = pdf_u * pdf_v / (2.0 * PI * PI * sin_t);
        (pdf > 0.0 && pdf.is_finite()).then(|| (w, self.eval(w), pdf))
    }

    /// Mean radiance over the sphere.
    pub fn mean(&self) -> Vec3 {
        self.mean
    }
}

/// Light arriving from infinitely far away.
#[derive(Clone, Debug, PartialEq)]
pub enum Environment {
    /// The same radiance from every direction.
    Uniform(Vec3),
    /// An equirectangular HDR map (`--env FILE.exr`).
    Map(Arc<EnvMap>),
}

impl Environment {
    fn eval(&self, w: Vec3) -> Vec3 {
        match self {
            Environment::Uniform(l) => *l,
            Environment::Map(m) => m.eval(w),
        }
    }

    fn mean(&self) -> Vec3 {
        match self {
            Environment::Uniform(l) => *l,
            Environment::Map(m) => m.mean(),
        }
    }

    /// Whether it sends no light at all.
    pub fn is_black(&self) -> bool {
        self.mean().max_element() <= 0.0
    }
}

/// One emitter.
#[derive(Clone, Debug, PartialEq)]
pub enum Light {
    Sphere(SphereLight),
    /// A point light of intensity `intensity` (W/sr).
    Point {
        position: Vec3,
        intensity: Vec3,
    },
    Spot(SpotLight),
    Directional(DirectionalLight),
    Environment(Environment),
}

impl Light {
    /// Delta lights (point, spot, directional) are found only by next-event estimation.
    pub fn is_delta(&self) -> bool {
        matches!(self, Light::Point { .. } | Light::Spot(_) | Light::Directional(_))
    }

    /// Samples light arriving at `p` with the uniforms `u`.
    #[inline(always)]
    pub fn sample(&self, p: Vec3, u: [f32; 2]) -> Option<LightSample> {
        let delta = |wi: Vec3, dist: f32, radiance: Vec3| {
            (radiance.max_element() > 0.0 && wi.is_finite()).then_some(LightSample { wi, dist, radiance, pdf: 1.0, delta: true })
        };
        match self {
            Light::Sphere(s) => s.sample(p, u),
            Light::Point { position, intensity } => {
                let to = *position - p;
                let d2 = to.length_squared();
                if d2 <= 0.0 {
                    return None;
                }
                let d = d2.sqrt();
                delta(to / d, d, *intensity / d2)
            }
            Light::Spot(s) => {
                let to = s.position - p;
                let d2 = to.length_squared();
                if d2 <= 0.0 {
                    return None;
                }
                let d = d2.sqrt();
                let wi = to / d;
                delta(wi, d, s.intensity * (s.falloff(-wi) / d2))
            }
            Light::Directional(l) => delta(-l.direction, f32::INFINITY, l.irradiance * l.falloff(p)),
            Light::Environment(Environment::Uniform(l)) => {
                let z = 1.0 - 2.0 * u[0];
                let r = (1.0 - z * z).max(0.0).sqrt();
                let phi = 2.0 * PI * u[1];
                Some(LightSample {
                    wi: Vec3::new(r * phi.cos(), r * phi.sin(), z),
                    dist: f32::INFINITY,
                    radiance: *l,
                    pdf: 1.0 / (4.0 * PI),
                    delta: false,
                })
            }
            Light::Environment(Environment::Map(m)) => {
                let (wi, radiance, pdf) = m.sample(u)?;
                Some(LightSample { wi, dist: f32::INFINITY, radiance, pdf, delta: false })
            }
        }
    }

    /// The solid-angle density [`Light::sample`] gives direction `wi` from the point `o`
    /// (0 for delta lights). For the MIS weight of a ray that found this light, `o` must be the
    /// ray's own origin, the point [`Light::eval`] traced from.
    pub fn pdf(&self, o: Vec3, wi: Vec3) -> f32 {
        match self {
            Light::Sphere(s) => s.pdf(o, wi),
            Light::Point { .. } | Light::Spot(_) | Light::Directional(_) => 0.0,
            Light::Environment(Environment::Uniform(_)) => 1.0 / (4.0 * PI),
            Light::Environment(Environment::Map(m)) => m.pdf(wi),
        }
    }

    /// What a ray from `o` along the unit direction `w` finds of this light before `tmax`: the
    /// distance and the radiance arriving. Delta lights are never found; the environment is
    /// found by rays that escape (`tmax` infinite).
    #[inline(always)]
    pub fn eval(&self, o: Vec3, w: Vec3, tmax: f32) -> Option<(f32, Vec3)> {
        match self {
            Light::Sphere(s) => s.intersect(o, w).filter(|&t| t < tmax).map(|t| (t, s.radiance)),
            Light::Point { .. } | Light::Spot(_) | Light::Directional(_) => None,
            Light::Environment(e) => tmax.is_infinite().then(|| (f32::INFINITY, e.eval(w))),
        }
    }

    /// Estimated emitted power (luminance), for choosing emitters: 4π·lum(I) for a sphere or
    /// point light; 2π(1 − (cos θh + cos θf)/2)·lum(I) for a spot (pbrt-v4); the beam's (or the
    /// scene's) cross-section × lum(E) for a directional light; π·lum(L̄)·4πR² for the
    /// environment seen by a scene of bounding radius R.
    pub fn power(&self, scene_radius: f32) -> f32 {
        let lum = |c: Vec3| luminance(c).max(0.0);
        let r = scene_radius.max(1e-3);
        let disc = PI * r * r;
        match self {
            Light::Sphere(s) => 4.0 * PI * lum(s.intensity()),
            Light::Point { intensity, .. } => 4.0 * PI * lum(*intensity),
            Light::Spot(s) => 2.0 * PI * (1.0 - 0.5 * (s.cos_hotspot + s.cos_falloff)) * lum(s.intensity),
            Light::Directional(l) => {
                let area = l.beam.map_or(disc, |b| (PI * b.falloff_radius * b.falloff_radius).min(disc));
                area * lum(l.irradiance)
            }
            Light::Environment(e) => PI * lum(e.mean()) * 4.0 * disc,
        }
    }
}

/// What a ray found of the emitters: the radiance arriving and the density with which light
/// sampling (emitter choice × direction) would have produced its direction from its origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Emission {
    pub radiance: Vec3,
    pub pdf: f32,
    /// Whether a sphere light emitted it (not the environment or background).
    pub sphere: bool,
}

/// All emitters of a frame and how next-event estimation samples them: every delta light at
/// every vertex (they need no random numbers and one shadow ray each, and a light chosen at
/// random among lights of very different kinds, such as the default light's key and fill, makes
/// salt-and-pepper noise), and one of the other emitters chosen with probability proportional
/// to its [`Light::power`].
#[derive(Clone, Debug, PartialEq)]
pub struct LightSet {
    pub lights: Vec<Light>,
    /// What camera rays that escape see instead of the environment (`--background`).
    pub background: Option<Vec3>,
    /// Selection probability of each light (0 for delta lights, which are all sampled).
    select: Vec<f32>,
    cdf: Vec<f32>,
    /// Indices of the delta lights.
    delta: Vec<usize>,
}

impl LightSet {
    /// Selection probabilities of the non-delta lights proportional to [`Light::power`] for a
    /// scene of bounding radius `scene_radius`. Lights that send nothing are dropped.
    pub fn new(lights: Vec<Light>, background: Option<Vec3>, scene_radius: f32) -> Self {
        let lights: Vec<Light> = lights.into_iter().filter(|l| l.power(scene_radius) > 0.0).collect();
        let delta = (0..lights.len()).filter(|&i| lights[i].is_delta()).collect();
        let w: Vec<f32> = lights.iter().map(|l| if l.is_delta() { 0.0 } else { l.power(scene_radius) }).collect();
        let total: f32 = w.iter().sum();
        let select: Vec<f32> =
            if total > 0.0 && total.is_finite() { w.iter().map(|x| x / total).collect() } else { vec![0.0; w.len()] };
        let mut acc = 0.0;
        let cdf = select
            .iter()
            .map(|p| {
                acc += p;
                acc
            })
            .collect();
        LightSet { lights, background, select, cdf, delta }
    }

    pub fn has_emitters(&self) -> bool {
        !self.delta.is_empty() || self.select.iter().any(|&p| p > 0.0)
    }

    /// The delta lights, each sampled at every vertex.
    pub fn delta_lights(&self) -> &[usize] {
        &self.delta
    }

    /// Probability of choosing light `i` among the non-delta lights (1 for a delta light, which
    /// is always sampled).
    pub fn selection_pdf(&self, i: usize) -> f32 {
        if self.delta.contains(&i) { 1.0 } else { self.select.get(i).copied().unwrap_or(0.0) }
    }

    /// Chooses one of the non-delta emitters with `u`.
    pub fn choose(&self, u: f32) -> Option<usize> {
        if !self.select.iter().any(|&p| p > 0.0) {
            return None;
        }
        let i = self.cdf.partition_point(|&c| c <= u).min(self.select.len() - 1);
        // Skip zero-probability entries that rounding could land on.
        (0..self.select.len()).map(|k| (i + k) % self.select.len()).find(|&k| self.select[k] > 0.0)
    }

    /// The emission a ray from `o` along `w` finds before the first surface at `t_surface`
    /// (infinite when it escapes): the closest sphere light, or for an escaping ray every
    /// environment (a camera ray sees the background instead, when one is set). Its `pdf` is
    /// computed from `o` itself, the origin the ray was traced from.
    #[inline(always)]
    pub fn emission(&self, o: Vec3, w: Vec3, t_surface: f32, camera_ray: bool) -> Option<Emission> {
        let mut closest: Option<(usize, f32, Vec3)> = None;
        for (i, l) in self.lights.iter().enumerate() {
            if let Light::Sphere(_) = l
                && let Some((t, le)) = l.eval(o, w, closest.map_or(t_surface, |c| c.1))
            {
                closest = Some((i, t, le));
            }
        }
        if let Some((i, _, radiance)) = closest {
            return Some(Emission { radiance, pdf: self.selection_pdf(i) * self.lights[i].pdf(o, w), sphere: true });
        }
        if t_surface.is_finite() {
            return None;
        }
        if camera_ray && let Some(bg) = self.background {
            return Some(Emission { radiance: bg, pdf: 0.0, sphere: false });
        }
        let mut e = Emission { radiance: Vec3::ZERO, pdf: 0.0, sphere: false };
        for (i, l) in self.lights.iter().enumerate() {
            if let Light::Environment(_) = l
                && let Some((_, le)) = l.eval(o, w, f32::INFINITY)
            {
                e.radiance += le;
                e.pdf += self.selection_pdf(i) * l.pdf(o, w);
            }
        }
        Some(e)
    }

    /// Whether the segment from `o` along `w` up to `tmax` passes through a sphere light other
    /// than `except` (light spheres block shadow rays to other lights).
    pub fn blocks(&self, o: Vec3, w: Vec3, tmax: f32, except: Option<usize>) -> bool {
        self.lights
            .iter()
            .enumerate()
            .any(|(i, l)| Some(i) != except && matches!(l, Light::Sphere(_)) && l.eval(o, w, tmax).is_some())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cone_sampling_pdf_matches_its_samples_and_stays_in_the_cone() {
        let s = SphereLight::from_intensity(Vec3::new(0.0, 0.0, 5.0), 1.0, Vec3::ONE);
        let p = Vec3::ZERO;
        for i in 0..64 {
            let u = [(i as f32 + 0.5) / 64.0, ((i * 37) % 64) as f32 / 64.0];
            let ls = s.sample(p, u).unwrap();
            assert!((s.pdf(p, ls.wi) - ls.pdf).abs() < 1e-3 * ls.pdf);
            let t = s.intersect(p, ls.wi).expect("sampled direction must hit the sphere");
            assert!((t - ls.dist).abs() < 1e-4);
        }
        assert_eq!(s.pdf(p, Vec3::X), 0.0);
    }

    #[test]
    fn sphere_irradiance_is_independent_of_radius() {
        // E = ∫ L cosθ dω over the cap = L π sin²θmax = c·I / d² exactly for a sphere.
        for r in [0.1f32, 0.5, 2.0] {
            let s = SphereLight::from_intensity(Vec3::new(0.0, 0.0, 10.0), r, Vec3::splat(100.0));
            let sin2 = r * r / 100.0;
            let e = s.radiance.x * PI * sin2;
            assert!((e - 1.0).abs() < 1e-4, "r {r}: {e}");
        }
    }

    #[test]
    fn spot_cone_is_full_inside_the_hotspot_and_dark_outside_the_falloff() {
        let s = SpotLight::from_cones(Vec3::ZERO, -Vec3::Z, Vec3::ONE, 30.0, 60.0);
        let at = |deg: f32| s.falloff(Vec3::new(deg.to_radians().sin(), 0.0, -deg.to_radians().cos()));
        assert_eq!(at(0.0), 1.0);
        assert_eq!(at(14.9), 1.0);
        assert!(at(22.5) > 0.0 && at(22.5) < 1.0);
        assert_eq!(at(30.1), 0.0);
        // A hotspot wider than the falloff is clamped to it (a hard-edged cone).
        let hard = SpotLight::from_cones(Vec3::ZERO, -Vec3::Z, Vec3::ONE, 90.0, 40.0);
        assert_eq!(hard.cos_hotspot, hard.cos_falloff);
    }

    #[test]
    fn directional_beam_is_a_cylinder_about_its_axis() {
        let l = DirectionalLight {
            direction: -Vec3::Z,
            irradiance: Vec3::ONE,
            beam: Some(Beam { origin: Vec3::new(0.0, 0.0, 10.0), hotspot_radius: 1.0, falloff_radius: 2.0 }),
        };
        assert_eq!(l.falloff(Vec3::new(0.9, 0.0, -50.0)), 1.0);
        assert!(l.falloff(Vec3::new(1.5, 0.0, 3.0)) > 0.0 && l.falloff(Vec3::new(1.5, 0.0, 3.0)) < 1.0);
        assert_eq!(l.falloff(Vec3::new(0.0, 2.1, 0.0)), 0.0);
    }

    #[test]
    fn distribution_1d_samples_its_cells_in_proportion() {
        let d = Distribution1d::new(vec![1.0, 0.0, 3.0]);
        let (x, pdf, i) = d.sample(0.1);
        assert_eq!(i, 0);
        assert!((pdf - 0.75).abs() < 1e-6 && x < 1.0 / 3.0);
        let (_, _, i) = d.sample(0.9);
        assert_eq!(i, 2);
        assert_eq!(d.pdf(1), 0.0);
    }
}
