//! Unidirectional path tracing with next-event estimation and BSDF sampling combined by
//! multiple importance sampling (Veach 1997, ch. 9; structure of pbrt-v4's `PathIntegrator`).
//!
//! The integrator sees a posed [`FrameScene`] and the scene's materials only through
//! [`SurfaceMaterial::bsdf`]: what a material is (Standard, microstructure) is not its concern.
//!
//! Determinism: each camera sample draws from its own stream ([`SampleStream`], keyed by seed,
//! frame, pixel and sample index) and each pixel sums its samples exactly ([`RgbSum`]), so the
//! image is bit-identical for any thread count or tile schedule, and a pixel rendered in parts
//! (rows of a [`crate::tiles::Tile`], samples of a [`SampleRange`]) sums to the same bits.

use std::ops::Range;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use crate::bsdf::{LobeKind, ShadingContext};
use crate::film::Film;
use crate::frame::FrameScene;
use crate::geometry::{Ray, SurfaceInteraction, offset_origin, power_heuristic};
use crate::light::Light;
use crate::material::{MaterialStats, MaterialTable, PixelScratch, SurfaceMaterial};
use crate::ndf::MAX_CLOSED_FORM_SIN;
use crate::sampler::{PixelSampler, SampleStream, ray_hash_uniform};

use crate::settings::{RenderSettings, Strategy};
use crate::sum::RgbSum;
use crate::tiles::SampleRange;

/// Most cut-out surfaces a ray passes before it is taken as blocked.
const MAX_CUTOUT_PASSES: u32 = 64;

/// What a ray traced by [`Integrator::closest_hit`] meets.
#[derive(Clone, Copy, Debug)]
enum Hit {
    /// A surface that stops it, at this distance from the ray's origin.
    Surface(f32, SurfaceInteraction),
    /// Nothing: the ray escapes to the environment.
    Miss,
    /// It passed [`MAX_CUTOUT_PASSES`] cut-out surfaces, the last at this distance, and is taken
    /// as blocked there: it sees nothing behind that surface, neither an emitter nor the
    /// environment.
    Blocked(f32),
}

impl Hit {
    /// Distance to where the ray stops (infinite when it escapes).
    fn distance(&self) -> f32 {
        match self {
            Hit::Surface(t, _) | Hit::Blocked(t) => *t,
            Hit::Miss => f32::INFINITY,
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
    /// What the materials counted (shared P-NDF candidate lists).
    pub materials: MaterialStats,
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
    /// What the materials keep for the current pixel, and their counts so far.
    scratch: PixelScratch,
    /// The current pixel's centre ray and what it hits, traced when a camera sample first meets
    /// a material that integrates the pixel footprint (`None` until then, `Some(None)` on a miss).
    centre: Option<Option<(SurfaceInteraction, Ray)>>,
}

/// The path tracer over a posed scene and its materials.
#[derive(Debug)]
pub struct Integrator<'a> {
    pub scene: &'a FrameScene,
    pub materials: &'a MaterialTable,
    pub settings: &'a RenderSettings,
    ctx: ShadingContext,
    /// Some material has an opacity map: rays and shadow rays pass its cut-outs.
    cutouts: bool,
    /// Camera rays carry ray differentials (and paths update them at every hit and bounce):
    /// only when some material reads the footprint ([`MaterialTable::reads_footprints`]).
    differentials: bool,
}

impl<'a> Integrator<'a> {
    pub fn new(scene: &'a FrameScene, materials: &'a MaterialTable, settings: &'a RenderSettings) -> Self {
        let cutouts = materials.has_cutouts();
        let differentials = materials.reads_footprints(settings);
        Integrator { scene, materials, settings, ctx: ShadingContext { ior: settings.ior }, cutouts, differentials }
    }

    /// This integrator with camera rays that carry differentials (`true`) or not, whatever the
    /// materials read. A material that does not read the footprint sees the same interaction
    /// either way, so on such a scene both give the same image bits (a test holds it to that).
    pub fn with_differentials(mut self, differentials: bool) -> Self {
        self.differentials = differentials;
        self
    }

    /// The first surface along `ray` that is not cut out, its distance from `ray.origin`, and
    /// the interaction there. A surface of opacity o stops the ray when a uniform hashed from
    /// the ray (`ray_hash_uniform`) is below o (pbrt-v4's stochastic alpha test), else the ray
    /// goes on from it unchanged (same direction and differentials); after
    /// [`MAX_CUTOUT_PASSES`] cut-out surfaces it is blocked (as shadow rays are in
    /// [`Integrator::visibility`]).
    #[inline(always)]
    fn closest_hit(&self, ray: &Ray, c: &mut Counters) -> Hit {
        let accel = &self.scene.accel;
        let mut r = *ray;
        let mut travelled = 0.0;
        for _ in 0..MAX_CUTOUT_PASSES {
            c.rays += 1;
            let Some(hit) = accel.intersect(&r, f32::INFINITY) else { return Hit::Miss };
            let si = accel.interaction(&self.scene.meshes, &r, &hit);
            if !self.cutouts {
                return Hit::Surface(hit.t, si);
            }
            let opacity = self.materials.get(si.material).opacity(si.uv);
            if opacity >= 1.0 || ray_hash_uniform(r.origin, r.direction) < opacity {
                return Hit::Surface(travelled + hit.t, si);
            }
            travelled += (si.p - r.origin).length();
            r.origin = offset_origin(si.p, si.n_geometric, r.direction);
        }
        Hit::Blocked(travelled)
    }

    fn max_depth(&self) -> u32 {
        if self.settings.direct_only { 1 } else { self.settings.max_depth }
    }

    /// The fraction of light that passes the segment from `o` along `w` of length `dist`: 0 if
    /// geometry or a light sphere other than `target` blocks it, else the product of (1 − opacity)
    /// over the cut-out surfaces it crosses (1 without any).
    #[inline(always)]
    fn visibility(&self, o: Vec3, w: Vec3, dist: f32, target: usize, c: &mut Counters) -> f32 {
        c.rays += 1;
        let tmax = if dist.is_finite() { dist * (1.0 - 1e-4) } else { f32::INFINITY };
        if self.scene.lights.blocks(o, w, tmax, Some(target)) {
            return 0.0;
        }
        let accel = &self.scene.accel;
        if !self.cutouts {
            return if accel.occluded(&Ray::new(o, w), tmax) { 0.0 } else { 1.0 };
        }
        let (mut r, mut left, mut pass) = (Ray::new(o, w), tmax, 1.0f32);
        for _ in 0..MAX_CUTOUT_PASSES {
            let Some(hit) = accel.intersect(&r, left) else { return pass };
            let si = accel.interaction(&self.scene.meshes, &r, &hit);
            pass *= 1.0 - self.materials.get(si.material).opacity(si.uv);
            if pass <= 0.0 {
                return 0.0;
            }
            left -= (si.p - r.origin).length();
            r.origin = offset_origin(si.p, si.n_geometric, w);
            c.rays += 1;
        }
        0.0
    }

    /// Radiance arriving along the camera ray `ray` (one path sample), whose film position is
    /// `film_offset` pixels from its pixel's centre, in pixel `pixel`. With `camera_vertex_only`
    /// the path stops once the camera vertex's BSDF is built (what the pixel's scratch state
    /// remembers of a sample; see [`Integrator::render_pixel`]) and the radiance is zero.
    #[inline(always)]
    fn li(
        &self,
        mut ray: Ray,
        film_offset: Vec2,
        pixel: (u32, u32),
        stream: &mut SampleStream,
        c: &mut Counters,
        camera_vertex_only: bool,
    ) -> Vec3 {
        let strategy = self.settings.strategy;
        let lights = &self.scene.lights;
        let mut l = Vec3::ZERO;
        let mut beta = Vec3::ONE;
        let mut depth = 0u32;
        let mut prev_pdf = 0.0f32;
        let mut prev_toward = false;
        loop {
            let hit = self.closest_hit(&ray, c);
            // A blocked ray still sees an emitter before the surface that blocked it.
            let t_geo = hit.distance();
            // Emission found by the camera ray or a BSDF-sampled ray. Its light-sampling density
            // is taken from the ray's own origin (the offset point it was traced from), the point
            // the emitter was intersected from, so a ray that hits a light never gets density 0.
            if let Some(e) = lights.emission(ray.origin, ray.direction, t_geo, depth == 0) {
                if e.radiance != Vec3::ZERO {
                    let weight = if depth == 0 {
                        1.0
                    } else {
                        match strategy {
                            Strategy::BsdfOnly => 1.0,
                            Strategy::LightOnly => 0.0,
                            // A footprint P-NDF vertex lights itself from sphere lights by light
                            // sampling and its light-directed sampling alone (see below).
                            Strategy::Mis if e.sphere && prev_toward => 0.0,
                            Strategy::Mis => power_heuristic(prev_pdf, e.pdf),
                        }
                    };
                    l += beta * e.radiance * weight;
                }
                break;
            }
            let Hit::Surface(_, mut si) = hit else { break };
            if depth == self.max_depth() {
                break;
            }
            let material: &SurfaceMaterial = self.materials.get(si.material);
            // The camera vertex knows its sample's offset from the pixel centre; later vertices
            // do not. A material that integrates the pixel footprint is shaded at the pixel
            // centre's interaction when this sample hits the same mesh with it: the footprint,
            // the viewing and the lighting directions are then the pixel's, and only the light
            // and BSDF samples differ between the pixel's camera samples.
            let mut film = (depth == 0).then_some(film_offset);
            if depth == 0 && material.integrates_pixel_footprint(self.settings) {
                if c.centre.is_none() {
                    let rc = self.scene.camera.generate_ray(Vec2::new(pixel.0 as f32 + 0.5, pixel.1 as f32 + 0.5));
                    let centre = match self.closest_hit(&rc, c) {
                        Hit::Surface(_, sc) => Some((sc, rc)),
                        Hit::Miss | Hit::Blocked(_) => None,
                    };
                    c.centre = Some(centre);
                }
                if let Some(Some((sc, rc))) = &c.centre
                    && sc.mesh == si.mesh
                    && sc.material == si.material
                {
                    si = *sc;
                    ray = *rc;
                    film = Some(Vec2::ZERO);
                }
            }
            let (bsdf, cos_normal) = material.bsdf(&si, self.settings, &self.ctx, film, &mut c.scratch);
            if camera_vertex_only {
                return Vec3::ZERO;
            }
            if bsdf.is_black() {
                break;
            }
            depth += 1;
            let wo = si.wo;

            // Next-event estimation: every delta light (point, spot, directional: BSDF sampling
            // cannot find them, so no MIS), and one other emitter chosen by power, each sampled
            // as seen from the hit. At a footprint P-NDF vertex (under MIS) a sphere light is
            // sampled twice: a point of the light, and a microfacet normal drawn from the
            // P-NDF's terms that can reflect it (`Bsdf::sample_toward`), combined by the power
            // heuristic; the path's BSDF sample then leaves sphere lights to those two
            // (docs/glints.md, "Sampling towards a light").
            let u_light = stream.next_1d();
            let u_ls = stream.next_2d();
            let toward = strategy == Strategy::Mis && bsdf.has_light_strategy(wo);
            if strategy != Strategy::BsdfOnly {
                let chosen = lights.choose(u_light);
                for &i in lights.delta_lights().iter().chain(chosen.as_ref()) {
                    let Some(ls) = lights.lights[i].sample(si.p, u_ls) else { continue };
                    let sphere = match &lights.lights[i] {
                        Light::Sphere(sp) if toward => Some(sp),
                        _ => None,
                    };
                    // A small sphere light's specular light at a camera vertex in closed form: the
                    // P-NDF's mass over the light's ellipse of half vectors, with one shadow ray
                    // where the P-NDF reflects it; light sampling then adds only the other lobes.
                    // The pixel's camera samples share that vertex, so the mass is computed once
                    // per pixel and light. Indirect vertices (each its own, where one evaluation
                    // of the closed form costs more than the sampled estimate), larger lights and
                    // a light the closed form cannot take are sampled twice: a point of the
                    // light, and a microfacet normal drawn from the P-NDF's terms that can
                    // reflect it, by MIS (docs/glints.md).
                    // The light's angular radius `sin α` as seen from the vertex.
                    let sin_max = sphere.and_then(|sp| {
                        let d = (sp.center - si.p).length();
                        (d > 0.0).then(|| (sp.radius / d).min(1.0))
                    });
                    let closed = match (sphere, sin_max) {
                        (Some(sp), Some(s))
                            if self.settings.glints.sphere_closed_form && depth == 1 && s <= MAX_CLOSED_FORM_SIN =>
                        {
                            bsdf.sphere_specular(wo, sp.center, si.p, s)
                        }
                        _ => None,
                    };
                    let region = match (sphere, sin_max) {
                        (Some(sp), Some(s)) if closed.is_none() => bsdf.toward_light(wo, sp.center, si.p, s),
                        _ => None,
                    };
                    let sel = lights.selection_pdf(i);
                    // Light from a point (of a sphere, a point or spot light): a footprint P-NDF
                    // follows the half vector over its footprint towards that point
                    // (docs/glints.md).
                    // The BSDF's density is needed for the MIS weight of this sample alone; when it
                    // is, value and density are evaluated together (one D(h) per lobe). Where the
                    // specular light comes in closed form, the light sample adds the other lobes.
                    let y = ls.dist.is_finite().then(|| si.p + ls.wi * ls.dist);
                    let mis_pdf = region.is_none() && sphere.is_none() && strategy == Strategy::Mis && !ls.delta;
                    let (f, pdf) = if closed.is_some() {
                        (bsdf.f_without_specular(wo, ls.wi), 0.0)
                    } else if mis_pdf {
                        bsdf.f_pdf(wo, ls.wi, y)
                    } else {
                        (bsdf.f_with(wo, ls.wi, y), 0.0)
                    };
                    let f = f * cosine_weight(bsdf.frame.n, cos_normal, wo, ls.wi);
                    if f != Vec3::ZERO && ls.pdf > 0.0 {
                        let o = offset_origin(si.p, si.n_geometric, ls.wi);
                        let vis = self.visibility(o, ls.wi, ls.dist, i, c);
                        if vis > 0.0 {
                            let w = match (&region, sphere) {
                                (Some(rg), _) => power_heuristic(ls.pdf, bsdf.pdf_toward(wo, ls.wi, rg)),
                                (None, Some(_)) => 1.0,
                                _ if mis_pdf => power_heuristic(sel * ls.pdf, pdf),
                                _ => 1.0,
                            };
                            l += beta * f * ls.radiance * (w * vis / (sel * ls.pdf));
                        }
                    }
                    if let (Some(cf), Some(sp)) = (&closed, sphere) {
                        let u_b = stream.next_3d();
                        if let Some(wi) = bsdf.sample_sphere_specular(cf, u_b) {
                            // The cone's direction hits the sphere but for rounding at its rim.
                            let t = sp.intersect(si.p, wi).unwrap_or_else(|| ((sp.center - si.p).length() - sp.radius).max(0.0));
                            let o = offset_origin(si.p, si.n_geometric, wi);
                            let vis = self.visibility(o, wi, t, i, c);
                            // `value` holds cos θi about the frame's normal; the cosine weight's
                            // ratio to it depends on ωo alone.
                            let cos_i = wi.dot(bsdf.frame.n).abs();
                            if vis > 0.0 && cos_i > 0.0 {
                                let cw = cosine_weight(bsdf.frame.n, cos_normal, wo, wi) / cos_i;
                                l += beta * cf.value * sp.radiance * (cw * vis / sel);
                            }
                        }
                    } else if let (Some(rg), Some(sp)) = (&region, sphere) {
                        let u_b = stream.next_3d();
                        if let Some((wi, pb)) = bsdf.sample_toward(wo, rg, u_b)
                            && let Some(t) = sp.intersect(si.p, wi)
                        {
                            let f = bsdf.f_from_point(wo, wi, si.p + wi * t) * cosine_weight(bsdf.frame.n, cos_normal, wo, wi);
                            if f != Vec3::ZERO {
                                let o = offset_origin(si.p, si.n_geometric, wi);
                                let vis = self.visibility(o, wi, t, i, c);
                                if vis > 0.0 {
                                    let w = power_heuristic(pb, sp.pdf(si.p, wi));
                                    l += beta * f * sp.radiance * (w * vis / (sel * pb));
                                }
                            }
                        }
                    }
                }
            }
            prev_toward = toward;

            // BSDF sampling continues the path.
            let uc = stream.next_1d();
            let u = stream.next_3d();
            let Some(bs) = bsdf.sample_f(wo, uc, u) else { break };
            beta *= bs.f * (cosine_weight(bsdf.frame.n, cos_normal, wo, bs.wi) / bs.pdf);
            prev_pdf = bs.pdf;
            // A diffuse bounce ends the ray differentials (docs/rendering.md, "Footprints"): its
            // spread would widen the footprint to about the distance to the next hit per pixel
            // axis, which the coarsest levels serve, and the next vertices read the whole map.
            let mut next = si.spawn(bs.wi);
            next.differentials = match bs.lobe {
                LobeKind::Diffuse => None,
                LobeKind::Glossy | LobeKind::Transmission => {
                    si.bounce_differentials(&ray, bs.wi, bs.eta, (2.0 * bs.roughness).min(1.0))
                }
            };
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

    /// The exact sum of the radiance of samples `samples` of pixel (x, y). The pixel's scratch
    /// state (the P-NDF candidate list its first camera sample gathered) is what one sample
    /// leaves for the next; a range starting after sample 0 first replays the camera vertices of
    /// the samples before it, so that its samples see the state they see in a whole render.
    fn render_pixel(&self, x: u32, y: u32, samples: SampleRange, c: &mut Counters) -> RgbSum {
        #[cfg(target_arch = "x86_64")]
        if pnd_format::cpu::has_x86_64_v3() {
            // SAFETY: the CPU has every feature `render_pixel_v3` is compiled for (checked above).
            return unsafe { self.render_pixel_v3(x, y, samples, c) };
        }
        self.render_pixel_body(x, y, samples, c)
    }

    /// [`Integrator::render_pixel`] compiled for x86-64-v3, the path loop inlined into it.
    ///
    /// # Safety
    /// The CPU must have those features ([`pnd_format::cpu::has_x86_64_v3`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
    unsafe fn render_pixel_v3(&self, x: u32, y: u32, samples: SampleRange, c: &mut Counters) -> RgbSum {
        self.render_pixel_body(x, y, samples, c)
    }

    #[inline(always)]
    fn render_pixel_body(&self, x: u32, y: u32, samples: SampleRange, c: &mut Counters) -> RgbSum {
        let s = self.settings;
        let mut sum = RgbSum::default();
        c.scratch.start_pixel();
        c.centre = None;
        let replay = if self.materials.microstructure().next().is_some() { 0..samples.first } else { 0..0 };
        let sampler = PixelSampler::new(s.pattern, s.seed, self.scene.frame, (x, y), samples.total);
        for i in replay.chain(samples.indices()) {
            let off = s.filter.offset(sampler.offset(i));
            let mut stream = sampler.stream(i);
            let ray = self.scene.camera.generate_ray_with(Vec2::new(x as f32 + 0.5, y as f32 + 0.5) + off, self.differentials);
            let mut li = self.li(ray, off, (x, y), &mut stream, c, i < samples.first);
            if i < samples.first {
                continue;
            }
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
            sum.add(li);
        }
        sum
    }

    /// Renders the image, calling `progress(pixels)` after each tile.
    pub fn render(&self, progress: &(dyn Fn(u64) + Sync)) -> (Film, RenderStats) {
        let (w, h) = (self.scene.camera.width, self.scene.camera.height);
        let spp = self.settings.spp;
        let (pixels, stats) = self.render_rows(0..h, SampleRange::all(spp), &|sum| sum.mean(spp), progress);
        (Film { width: w, height: h, pixels }, stats)
    }

    /// Renders samples `samples` of the pixels of `rows` (full width), turning each pixel's exact
    /// sum into a value by `finish`; returns the values row by row and the counters.
    pub fn render_rows<T: Send + Copy + Default>(
        &self,
        rows: Range<u32>,
        samples: SampleRange,
        finish: &(dyn Fn(&RgbSum) -> T + Sync),
        progress: &(dyn Fn(u64) + Sync),
    ) -> (Vec<T>, RenderStats) {
        let s = self.settings;
        let (w, h) = (self.scene.camera.width, self.scene.camera.height);
        let rows = rows.start.min(h)..rows.end.min(h);
        let ts = s.tile_size.max(1);
        let tiles: Vec<(u32, u32)> = (0..rows.len() as u32)
            .step_by(ts as usize)
            .flat_map(|y| (0..w.div_ceil(ts)).map(move |tx| (tx, rows.start + y)))
            .collect();
        let rays = AtomicU64::new(0);
        let nonfinite = AtomicU64::new(0);
        let materials = Mutex::new(MaterialStats::default());
        let done: Vec<(u32, u32, Vec<T>)> = tiles
            .par_iter()
            .map(|&(tx, y0)| {
                let mut c = Counters { rays: 0, nonfinite: 0, scratch: PixelScratch::default(), centre: None };
                let x0 = tx * ts;
                let (x1, y1) = ((x0 + ts).min(w), (y0 + ts).min(rows.end));
                let mut px = Vec::with_capacity(((x1 - x0) * (y1 - y0)) as usize);
                for y in y0..y1 {
                    for x in x0..x1 {
                        px.push(finish(&self.render_pixel(x, y, samples, &mut c)));
                    }
                }
                rays.fetch_add(c.rays, Ordering::Relaxed);
                nonfinite.fetch_add(c.nonfinite, Ordering::Relaxed);
                if let Ok(mut m) = materials.lock() {
                    *m = *m + c.scratch.stats();
                }
                progress(px.len() as u64);
                (x0, y0, px)
            })
            .collect();
        let mut out = vec![T::default(); w as usize * rows.len()];
        for (x0, y0, px) in done {
            let tw = (x0 + ts).min(w) - x0;
            for (k, v) in px.into_iter().enumerate() {
                let (x, y) = (x0 + k as u32 % tw, y0 - rows.start + k as u32 / tw);
                out[(y * w + x) as usize] = v;
            }
        }
        let stats = RenderStats {
            samples: w as u64 * rows.len() as u64 * samples.count as u64,
            rays: rays.into_inner(),
            nonfinite_samples: nonfinite.into_inner(),
            materials: materials.into_inner().unwrap_or_default(),
        };
        (out, stats)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::cornell_like_scene;

    /// `render_pixel` (the x86-64-v3 copy of the path loop on a CPU that has its features) sums
    /// the same bits as the baseline path loop, pixel by pixel.
    #[test]
    fn dispatched_path_loop_equals_the_baseline_path() {
        let scene = cornell_like_scene();
        let settings = RenderSettings { width: 24, height: 16, spp: 4, max_depth: 5, ..Default::default() };
        let (materials, _) = MaterialTable::load(&scene);
        let fs = FrameScene::new(&scene, 0, &settings);
        let it = Integrator::new(&fs, &materials, &settings);
        let counters = || Counters { rays: 0, nonfinite: 0, scratch: PixelScratch::default(), centre: None };
        let (mut a, mut b) = (counters(), counters());
        let mut lit = 0;
        for y in 0..16 {
            for x in 0..24 {
                let dispatched = it.render_pixel(x, y, SampleRange::all(4), &mut a).mean(4);
                let baseline = it.render_pixel_body(x, y, SampleRange::all(4), &mut b).mean(4);
                assert_eq!(dispatched.to_array().map(f32::to_bits), baseline.to_array().map(f32::to_bits), "pixel {x},{y}");
                lit += (dispatched.max_element() > 0.0) as usize;
            }
        }
        assert_eq!(a.rays, b.rays);
        assert!(lit > 100, "{lit} lit pixels");
    }
}
