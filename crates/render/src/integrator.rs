//! Unidirectional path tracing with next-event estimation and BSDF sampling combined by
//! multiple importance sampling (Veach 1997, ch. 9; structure of pbrt-v4's `PathIntegrator`).
//!
//! Determinism: each camera sample draws from its own stream ([`SampleStream`], keyed by seed,
//! frame, pixel and sample index) and each pixel sums its samples in order, so the image is
//! bit-identical for any thread count or tile schedule.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use glam::{Affine3A, Vec2, Vec3};
use rayon::prelude::*;

use crate::bsdf::{Bsdf, LobeKind, ShadingContext};
use crate::bvh::Accel;
use crate::camera::PinholeCamera;
use crate::film::Film;
use crate::geometry::{Ray, offset_origin, power_heuristic};
use crate::light::{LightSet, SphereLight};
use crate::material::SceneMaterial;
use crate::microstructure::PixelNdfCache;
use crate::microstructure::{Microstructure, NdfMethod, ShadingNormal};
use crate::sampler::{PixelPattern, SampleStream, pixel_offset};
use crate::scene::{Material, Mesh, Scene};
use crate::texture::TextureCache;

/// How direct light is estimated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Strategy {
    /// Light sampling and BSDF sampling weighted by the power heuristic (β = 2).
    #[default]
    Mis,
    /// Light sampling only (`--no-mis`): emitters hit by BSDF-sampled rays are ignored after
    /// the camera vertex.
    LightOnly,
    /// BSDF sampling only: no next-event estimation (for convergence tests).
    BsdfOnly,
}

/// Everything that controls a render.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    pub pattern: PixelPattern,
    /// Maximum number of scattering events on a path (1 = direct lighting).
    pub max_depth: u32,
    /// Only direct lighting (same as `max_depth = 1`).
    pub direct_only: bool,
    pub strategy: Strategy,
    /// Radius of the spherical lights replacing omni lights; `None` = 1% of the diagonal of the
    /// scene's bounding box.
    pub light_radius: Option<f32>,
    pub ior: f32,
    /// Clamp each sample's radiance to this maximum channel value (biased; off by default).
    pub clamp: Option<f32>,
    pub seed: u64,
    /// Side of the square image tiles scheduled on the thread pool.
    pub tile_size: u32,
    /// Reconstruction filter of the camera samples (and the pixel footprint of microstructure
    /// materials).
    pub filter: PixelFilter,
    /// Specular model of microstructure materials (`--ndf`).
    pub ndf: NdfMethod,
    /// Normal of the cosine terms of microstructure materials (`--shading-normal`).
    pub shading_normal: ShadingNormal,
    /// Octaves added to pnd-query's level choice for P-NDF queries (`--pndf-level-bias`;
    /// positive = coarser levels, fewer elements per query).
    pub pndf_level_bias: f32,
    /// The camera samples of a pixel share one P-NDF candidate list when their footprints match
    /// (`--no-pndf-pixel-reuse` turns it off; [`crate::microstructure::PixelNdfCache`]).
    pub pndf_pixel_reuse: bool,
}

/// How camera samples are spread around the pixel centre; their distribution is the pixel
/// filter, and its covariance (in pixels²) times the ray differentials' outer products is the
/// pixel footprint that microstructure materials integrate over (docs/glints.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PixelFilter {
    /// Uniform over the pixel square (standard deviation 1/√12 per axis).
    Box,
    /// Gaussian of standard deviation `sigma` pixels per axis (the offsets of the pixel pattern
    /// mapped through the inverse normal CDF, so stratification carries over).
    Gaussian { sigma: f32 },
}

impl PixelFilter {
    /// The filter's standard deviation per axis, in pixels.
    pub fn sigma(&self) -> f32 {
        match self {
            PixelFilter::Box => (1.0f32 / 12.0).sqrt(),
            PixelFilter::Gaussian { sigma } => *sigma,
        }
    }

    /// The offset from the pixel centre of a sample whose pattern position is `u` ∈ [0, 1)².
    pub fn offset(&self, u: Vec2) -> Vec2 {
        match self {
            PixelFilter::Box => u - Vec2::splat(0.5),
            PixelFilter::Gaussian { sigma } => Vec2::new(inverse_normal_cdf(u.x), inverse_normal_cdf(u.y)) * *sigma,
        }
    }
}

/// Φ⁻¹(p) for p clamped to [10⁻⁶, 1 − 10⁻⁶] (so |result| ≤ 4.75): Acklam's rational
/// approximation (relative error below 1.15·10⁻⁹ in f64), evaluated in f64. The coefficients
/// are quoted as published.
#[allow(clippy::excessive_precision)]
pub fn inverse_normal_cdf(p: f32) -> f32 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383577518672690e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] =
        [-5.447609879822406e1, 1.615858368580409e2, -1.556989798598866e2, 6.680131188771972e1, -1.328068155288572e1];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [7.784695709041462e-3, 3.224671290700398e-1, 2.445134137142996, 3.754408661907416];
    let p = if p.is_finite() { (p as f64).clamp(1e-6, 1.0 - 1e-6) } else { 0.5 };
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    let x = if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    };
    x as f32
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 640,
            height: 480,
            spp: 16,
            pattern: PixelPattern::Jitter,
            max_depth: 8,
            direct_only: false,
            strategy: Strategy::Mis,
            light_radius: None,
            ior: 1.5,
            clamp: None,
            seed: 0,
            tile_size: 16,
            filter: PixelFilter::Box,
            ndf: NdfMethod::Pndf,
            shading_normal: ShadingNormal::Geometric,
            pndf_pixel_reuse: true,
            pndf_level_bias: 0.0,
        }
    }
}

/// Counters of a finished render.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RenderStats {
    pub samples: u64,
    /// Closest-hit and shadow rays traced.
    pub rays: u64,
    /// Samples whose radiance was not finite (dropped; a correct renderer reports 0).
    pub nonfinite_samples: u64,
    /// Camera-vertex P-NDF candidate lists gathered (one BVH traversal each) and reused from an
    /// earlier sample of the same pixel.
    pub pndf_camera_gathers: u64,
    pub pndf_camera_reuses: u64,
}

/// The scene at one frame, ready to trace: posed meshes, BVH, lights and camera.
#[derive(Debug)]
pub struct FrameScene {
    pub meshes: Vec<Mesh>,
    pub materials: Arc<[SceneMaterial]>,
    pub accel: Accel,
    pub lights: LightSet,
    pub camera: PinholeCamera,
    pub frame: u32,
    /// Notes about defaults that were applied (no camera, no lights).
    pub warnings: Vec<String>,
    /// Per material: its microstructure (baked mixture and normal map) when it is a
    /// microstructure material ([`crate::microstructure::prepare`]); empty or `None` entries
    /// render as plain materials.
    pub microstructure: Vec<Option<Arc<Microstructure>>>,
}

fn transform_mesh(mesh: &Mesh, xf: Affine3A) -> Mesh {
    let mut m = mesh.clone();
    m.motion = None;
    for p in &mut m.positions {
        *p = xf.transform_point3(*p);
    }
    let normal_m = xf.matrix3.inverse().transpose();
    if normal_m.is_finite() {
        for n in m.normals.iter_mut().flatten() {
            *n = (normal_m * *n).normalize_or(*n);
        }
    }
    m
}

impl FrameScene {
    /// Loads the scene's textures once, for [`FrameScene::with_materials`].
    pub fn load_materials(scene: &Scene) -> (Arc<[SceneMaterial]>, Vec<String>) {
        let cache = TextureCache::new();
        let m: Arc<[SceneMaterial]> = scene.materials.iter().map(|m| SceneMaterial::new(m.clone(), &cache)).collect();
        (m, cache.warnings())
    }

    /// Poses `scene` at `frame` (applying each node's [`crate::scene::Motion`]) and builds the
    /// BVH, the lights and the camera for the settings' resolution (loading textures).
    pub fn new(scene: &Scene, frame: u32, settings: &RenderSettings) -> Self {
        let (materials, warnings) = Self::load_materials(scene);
        let mut fs = Self::with_materials(scene, frame, settings, materials);
        fs.warnings.extend(warnings);
        fs
    }

    /// [`FrameScene::new`] with materials loaded beforehand (shared across frames).
    pub fn with_materials(scene: &Scene, frame: u32, settings: &RenderSettings, materials: Arc<[SceneMaterial]>) -> Self {
        let f = frame as f32;
        let meshes: Vec<Mesh> = scene
            .meshes
            .iter()
            .map(|m| match &m.motion {
                Some(mo) => transform_mesh(m, mo.transform_at(f)),
                None => m.clone(),
            })
            .collect();
        let accel = Accel::build(&meshes);
        let (lo, hi) = accel.bounds();
        let diag = (hi - lo).length();
        let mut warnings = Vec::new();
        let radius = settings.light_radius.filter(|r| r.is_finite() && *r > 0.0).unwrap_or(0.01 * diag.max(1e-3));
        let spheres: Vec<SphereLight> = scene
            .lights
            .iter()
            .map(|l| {
                let pos = l.motion.as_ref().map_or(l.position, |m| m.transform_at(f).transform_point3(l.position));
                SphereLight::from_intensity(pos, radius, l.color * l.intensity)
            })
            .filter(|s| s.center.is_finite() && s.radiance.is_finite())
            .collect();
        let lights = LightSet::new(spheres, scene.background, 0.5 * diag.max(1e-3));
        if !lights.has_emitters() {
            warnings.push("scene has no lights and a black background: the image will be black".into());
        }
        let camera = match &scene.camera {
            Some(c) => {
                let mut c = c.clone();
                if let Some(m) = &c.motion {
                    c.position = m.transform_at(f).transform_point3(c.position);
                }
                PinholeCamera::from_scene(&c, settings.width, settings.height)
            }
            None => {
                warnings.push("scene has no camera: using the default front camera (45°, looking along +y)".into());
                PinholeCamera::default_for_bounds(lo, hi, settings.width, settings.height)
            }
        };
        FrameScene { meshes, materials, accel, lights, camera, frame, warnings, microstructure: Vec::new() }
    }
}

/// The cosine factor multiplying f(ωo, ωi) in the rendering equation: |ωi·n| for the BSDF's own
/// normal `n`; with a separate cosine normal `m` (a microstructure's mixture normal) the
/// BSDF's cosines |ωo·n||ωi·n| in its denominator are exchanged for |ωo·m||ωi·m|, giving
/// |ωo·n||ωi·n|/|ωo·m|. When ωo is (nearly) tangent to `m` the BSDF's own normal is used.
fn cosine_weight(n: Vec3, m: Option<Vec3>, wo: Vec3, wi: Vec3) -> f32 {
    let own = wi.dot(n).abs();
    match m {
        Some(m) if wo.dot(m).abs() > 1e-3 => wo.dot(n).abs() * own / wo.dot(m).abs(),
        _ => own,
    }
}

/// Per-thread ray counter flushed per tile.
struct Counters {
    rays: u64,
    nonfinite: u64,
    /// This pixel's camera-vertex P-NDF list and the lists gathered and reused so far.
    pixel_ndf: PixelNdfCache,
}

/// The path tracer over a posed scene.
#[derive(Debug)]
pub struct Integrator<'a> {
    pub scene: &'a FrameScene,
    pub settings: &'a RenderSettings,
    ctx: ShadingContext,
    default_material: SceneMaterial,
}

impl<'a> Integrator<'a> {
    pub fn new(scene: &'a FrameScene, settings: &'a RenderSettings) -> Self {
        Integrator {
            scene,
            settings,
            ctx: ShadingContext { ior: settings.ior },
            default_material: SceneMaterial::plain(Material::default()),
        }
    }

    fn max_depth(&self) -> u32 {
        if self.settings.direct_only { 1 } else { self.settings.max_depth }
    }

    /// Whether the segment from `o` along `w` of length `dist` is blocked by geometry or by a
    /// light sphere other than `target`.
    fn occluded(&self, o: Vec3, w: Vec3, dist: f32, target: Option<usize>, c: &mut Counters) -> bool {
        c.rays += 1;
        let tmax = if dist.is_finite() { dist * (1.0 - 1e-4) } else { f32::INFINITY };
        if let Some((j, _)) = self.scene.lights.intersect(o, w, tmax)
            && Some(j) != target
        {
            return true;
        }
        self.scene.accel.occluded(&Ray::new(o, w), tmax)
    }

    /// Radiance arriving along the camera ray `ray` (one path sample), whose film position is
    /// `film_offset` pixels from its pixel's centre.
    fn li(&self, mut ray: Ray, film_offset: Vec2, stream: &mut SampleStream, c: &mut Counters) -> Vec3 {
        let strategy = self.settings.strategy;
        let lights = &self.scene.lights;
        let env_index = lights.spheres.len();
        let mut l = Vec3::ZERO;
        let mut beta = Vec3::ONE;
        let mut depth = 0u32;
        let mut prev_pdf = 0.0f32;
        let mut prev_p = ray.origin;
        loop {
            c.rays += 1;
            let hit = self.scene.accel.intersect(&ray, f32::INFINITY);
            let t_geo = hit.map_or(f32::INFINITY, |h| h.t);
            // Emission found by the camera ray or a BSDF-sampled ray.
            let emitted = match lights.intersect(ray.origin, ray.direction, t_geo) {
                Some((i, _)) => Some((i, lights.spheres[i].radiance)),
                None if hit.is_none() => Some((env_index, lights.background)),
                None => None,
            };
            if let Some((i, le)) = emitted {
                if le != Vec3::ZERO {
                    let weight = if depth == 0 {
                        1.0
                    } else {
                        match strategy {
                            Strategy::BsdfOnly => 1.0,
                            Strategy::LightOnly => 0.0,
                            Strategy::Mis => {
                                let pl = if i == env_index {
                                    1.0 / (4.0 * std::f32::consts::PI)
                                } else {
                                    lights.spheres[i].pdf(prev_p, ray.direction)
                                };
                                power_heuristic(prev_pdf, lights.selection_pdf(i) * pl)
                            }
                        }
                    };
                    l += beta * le * weight;
                }
                break;
            }
            let Some(hit) = hit else { break };
            let si = self.scene.accel.interaction(&self.scene.meshes, &ray, &hit);
            if depth == self.max_depth() {
                break;
            }
            let material = self.scene.materials.get(si.material as usize).unwrap_or(&self.default_material);
            let micro = self.scene.microstructure.get(si.material as usize).and_then(|m| m.as_ref());
            // Microstructure materials: the camera vertex's footprint is centred on the pixel
            // centre; later vertices use their (widened) differentials as they are.
            let (bsdf, cos_normal) = match micro {
                Some(m) => {
                    m.bsdf(material, &si, self.settings, (depth == 0).then_some(film_offset), &self.ctx, Some(&mut c.pixel_ndf))
                }
                None => (Bsdf::at(material, &si, &self.ctx), None),
            };
            if bsdf.is_black() {
                break;
            }
            depth += 1;
            let wo = si.wo;

            // Next-event estimation: one emitter chosen by power, its visible cap sampled.
            let u_light = stream.next_1d();
            let u_ls = stream.next_2d();
            if strategy != Strategy::BsdfOnly
                && let Some(i) = lights.choose(u_light)
            {
                let sel = lights.selection_pdf(i);
                let ls =
                    if i == env_index { Some(lights.sample_environment(u_ls)) } else { lights.spheres[i].sample(si.p, u_ls) };
                if let Some(ls) = ls {
                    let f = bsdf.f(wo, ls.wi) * cosine_weight(bsdf.frame.n, cos_normal, wo, ls.wi);
                    if f != Vec3::ZERO && ls.pdf > 0.0 {
                        let o = offset_origin(si.p, si.n_geometric, ls.wi);
                        let target = (i != env_index).then_some(i);
                        if !self.occluded(o, ls.wi, ls.dist, target, c) {
                            let pl = sel * ls.pdf;
                            let w = if strategy == Strategy::Mis { power_heuristic(pl, bsdf.pdf(wo, ls.wi)) } else { 1.0 };
                            l += beta * f * ls.radiance * (w / pl);
                        }
                    }
                }
            }

            // BSDF sampling continues the path.
            let uc = stream.next_1d();
            let u = stream.next_3d();
            let Some(bs) = bsdf.sample_f(wo, uc, u) else { break };
            beta *= bs.f * (cosine_weight(bsdf.frame.n, cos_normal, wo, bs.wi) / bs.pdf);
            prev_pdf = bs.pdf;
            prev_p = si.p;
            let spread = match bs.lobe {
                LobeKind::Diffuse => 1.0,
                LobeKind::Glossy | LobeKind::Transmission => (2.0 * bs.roughness).min(1.0),
            };
            let mut next = si.spawn(bs.wi);
            next.differentials = si.bounce_differentials(&ray, bs.wi, bs.eta, spread);
            ray = next;

            // Russian roulette after three bounces (pbrt-v4): survive with max(β) capped at 1.
            let u_rr = stream.next_1d();
            if depth >= 3 {
                let q = (1.0 - beta.max_element()).max(0.05);
                if u_rr < q {
                    break;
                }
                beta /= 1.0 - q;
            }
            if !beta.is_finite() || beta == Vec3::ZERO {
                break;
            }
        }
        l
    }

    /// The mean radiance of pixel (x, y) over `spp` samples.
    fn render_pixel(&self, x: u32, y: u32, c: &mut Counters) -> Vec3 {
        let s = self.settings;
        let mut sum = Vec3::ZERO;
        c.pixel_ndf.clear();
        for i in 0..s.spp {
            let u = pixel_offset(s.pattern, s.seed, self.scene.frame, (x, y), i, s.spp);
            let off = s.filter.offset(u);
            let mut stream = SampleStream::new(s.seed, self.scene.frame, (x, y), i);
            let ray = self.scene.camera.generate_ray(Vec2::new(x as f32 + 0.5, y as f32 + 0.5) + off);
            let mut li = self.li(ray, off, &mut stream, c);
            if !li.is_finite() {
                c.nonfinite += 1;
                li = Vec3::ZERO;
            }
            if let Some(m) = s.clamp {
                let mx = li.max_element();
                if mx > m {
                    li *= m / mx;
                }
            }
            sum += li;
        }
        sum / s.spp.max(1) as f32
    }

    /// Renders the image, calling `progress(pixels)` after each tile.
    pub fn render(&self, progress: &(dyn Fn(u64) + Sync)) -> (Film, RenderStats) {
        let s = self.settings;
        let (w, h) = (self.scene.camera.width, self.scene.camera.height);
        let ts = s.tile_size.max(1);
        let tiles: Vec<(u32, u32)> = (0..h.div_ceil(ts)).flat_map(|ty| (0..w.div_ceil(ts)).map(move |tx| (tx, ty))).collect();
        let rays = AtomicU64::new(0);
        let nonfinite = AtomicU64::new(0);
        let (gathers, reuses) = (AtomicU64::new(0), AtomicU64::new(0));
        let done: Vec<(u32, u32, Vec<Vec3>)> = tiles
            .par_iter()
            .map(|&(tx, ty)| {
                let mut c = Counters { rays: 0, nonfinite: 0, pixel_ndf: PixelNdfCache::default() };
                let (x0, y0) = (tx * ts, ty * ts);
                let (x1, y1) = ((x0 + ts).min(w), (y0 + ts).min(h));
                let mut px = Vec::with_capacity(((x1 - x0) * (y1 - y0)) as usize);
                for y in y0..y1 {
                    for x in x0..x1 {
                        px.push(self.render_pixel(x, y, &mut c));
                    }
                }
                rays.fetch_add(c.rays, Ordering::Relaxed);
                nonfinite.fetch_add(c.nonfinite, Ordering::Relaxed);
                gathers.fetch_add(c.pixel_ndf.gathered, Ordering::Relaxed);
                reuses.fetch_add(c.pixel_ndf.reused, Ordering::Relaxed);
                progress(px.len() as u64);
                (tx, ty, px)
            })
            .collect();
        let mut film = Film::new(w, h);
        for (tx, ty, px) in done {
            let (x0, y0) = (tx * ts, ty * ts);
            let tw = (x0 + ts).min(w) - x0;
            for (k, v) in px.into_iter().enumerate() {
                let (x, y) = (x0 + k as u32 % tw, y0 + k as u32 / tw);
                film.pixels[(y * w + x) as usize] = v;
            }
        }
        let stats = RenderStats {
            samples: w as u64 * h as u64 * s.spp as u64,
            rays: rays.into_inner(),
            nonfinite_samples: nonfinite.into_inner(),
            pndf_camera_gathers: gathers.into_inner(),
            pndf_camera_reuses: reuses.into_inner(),
        };
        (film, stats)
    }
}

/// Poses `scene` at `frame` and renders it (no progress reporting).
pub fn render_frame(scene: &Scene, frame: u32, settings: &RenderSettings) -> (Film, RenderStats) {
    let fs = FrameScene::new(scene, frame, settings);
    Integrator::new(&fs, settings).render(&|_| {})
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_normal_cdf_matches_tabulated_quantiles() {
        // Φ⁻¹ at 0.5, 0.8413447 (1σ), 0.975, 0.01, 0.999 from standard normal tables.
        for (p, x) in [(0.5f32, 0.0f32), (0.841_344_7, 1.0), (0.975, 1.959_964), (0.01, -2.326_348), (0.999, 3.090_232)] {
            assert!((inverse_normal_cdf(p) - x).abs() < 2e-4, "Φ⁻¹({p}) = {}", inverse_normal_cdf(p));
        }
        assert!(inverse_normal_cdf(0.0).is_finite() && inverse_normal_cdf(1.0).is_finite());
        assert_eq!(PixelFilter::Box.offset(Vec2::splat(0.5)), Vec2::ZERO);
    }
}
