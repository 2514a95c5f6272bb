//! Microstructure materials: glinty specular surfaces described by a normal map and rendered
//! from its baked position-normal mixture (Yan et al. 2016), with the classic normal-mapped and
//! smooth methods beside it (docs/glints.md).
//!
//! Convention: a material whose `*MAP_BUMP` bitmap has a file stem ending in `micro`
//! (case-insensitive, e.g. `scratches_micro.png`) is a microstructure material; its bump bitmap is
//! read as a tangent-space normal map (red = +u, green = +v up the image, OpenGL), not as a height
//! map. Its mixture is `<stem>.pnd` beside the texture when that file's `source.hash` is the
//! xxh3-64 of the texture's bytes; otherwise one is found or baked in the cache directory
//! ([`pnd_bake::cache`]), holding only the levels the scene's footprints need
//! ([`estimate_footprints`], [`pnd_query::level_for_footprint`]).
//!
//! Texture space: ASE coordinates pass through the map's [`UvTransform`] to `t`, and the mixture's
//! coordinates are `u = (t.x, 1 − t.y)` (its rows run down the image while ASE's v runs up). The
//! shading frame's x axis is the surface tangent along +t.x and its y axis the tangent along +t.y,
//! so that the mixture's `s = (n.x, n.y)` (green = up = +t.y) is `(h.x, h.y)` in that frame.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::Arc;

use glam::{Mat2, Vec2, Vec3};
pub use pnd_bake::cache::{CacheOptions, DEFAULT_STEP, MixtureSource};
use pnd_bake::{BakeError, NormalMap};
use pnd_format::Sym2;
use pnd_query::{Footprint, FootprintNdf, MixtureView, QueryOptions};

use crate::bsdf::{Bsdf, ShadingContext};
use crate::film::Film;
use crate::geometry::{Frame, SurfaceInteraction};
use crate::integrator::{FrameScene, Integrator, RenderSettings, RenderStats};
use crate::material::SceneMaterial;
use crate::ndf::{Beckmann, Ndf, NormalMapped, Pndf};
use crate::scene::{Scene, TextureMap, UvTransform};

/// Which specular model a microstructure material uses (`--ndf`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum NdfMethod {
    /// The footprint P-NDF from the baked mixture.
    #[default]
    Pndf,
    /// Per camera sample: the bilinear normal-map normal at the hit and a Gaussian lobe of σr.
    Classic,
    /// A plain Beckmann lobe of the microstructure's overall roughness (no glints).
    Smooth,
}

/// Which normal the cosine terms of a microstructure BSDF use (`--shading-normal`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ShadingNormal {
    /// The footprint's contribution-weighted mean normal (P-NDF), the map normal (classic). The
    /// classic method's map normal is correlated with the facets that reflect (n ≈ h), the
    /// footprint mean is not, so at grazing views the two methods converge to different images
    /// (pnd-bench: P-NDF 1.13× and 1.21× the classic image's mean at 80° and 85°).
    Mixture,
    /// The interpolated geometric (macro) normal: the macro-surface microfacet model of the
    /// P-NDF (Yan et al. 2016, eq. 1 with D = D_P), which the classic method converges to as well.
    #[default]
    Geometric,
}

/// Why a microstructure material could not be prepared. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum MicroError {
    /// Loading the normal map, or finding, baking or writing its mixture.
    #[error(transparent)]
    Bake(#[from] BakeError),
    /// The mixture opens but cannot be queried.
    #[error("{}: cannot use the mixture: {source}", path.display())]
    View { path: PathBuf, source: pnd_query::QueryError },
}

/// Whether `map` names a microstructure normal map (file stem ending in `micro`).
pub fn is_microstructure_map(map: &TextureMap) -> bool {
    let stem = Path::new(&map.bitmap.replace('\\', "/")).file_stem().map(|s| s.to_string_lossy().to_lowercase());
    stem.is_some_and(|s| s.ends_with("micro"))
}

/// A microstructure material ready to shade.
#[derive(Debug)]
pub struct Microstructure {
    pub material: u32,
    pub texture: PathBuf,
    /// The mixture's view, which keeps the mapped file alive (shared by all render threads).
    pub view: MixtureView<'static>,
    /// The normal map itself, for the classic method.
    pub normals: NormalMap,
    pub uv: UvTransform,
    pub sigma_r: f32,
    /// Overall roughness: Beckmann α with α² = E|s|² over the whole map (element means,
    /// σr and curvature spread), used for masking and by the smooth method.
    pub alpha: f32,
    pub source: MixtureSource,
}

/// The texture-space geometry at a hit: the shading frame aligned with the texture's axes and the
/// map from ASE-UV differentials to the mixture's `u` differentials.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TextureFrame {
    pub frame: Frame,
    /// True when the frame's y axis points along the texture's −v (mirrored mapping).
    pub flip_y: bool,
    /// Mixture coordinates of the hit.
    pub u: Vec2,
    /// `du_mixture = A · duv_ase`.
    pub a: Mat2,
}

/// `M` with `dt = M duv` for a 3ds Max UV transform: tiling times rotation by the angle
/// (the linear part of [`UvTransform::apply`]).
fn uv_linear(uv: &UvTransform) -> Mat2 {
    let (s, c) = uv.angle.sin_cos();
    Mat2::from_cols(Vec2::new(c * uv.tiling.x, s * uv.tiling.y), Vec2::new(-s * uv.tiling.x, c * uv.tiling.y))
}

impl Microstructure {
    /// Mixture size in texels.
    pub fn size(&self) -> (u32, u32) {
        (self.view.width, self.view.height)
    }

    /// The texture-aligned frame and coordinates at `si`.
    pub fn texture_frame(&self, si: &SurfaceInteraction) -> TextureFrame {
        texture_frame(&self.uv, si)
    }

    /// The pixel footprint at `si` in mixture coordinates: `N(u_c, σf² (a aᵀ + b bᵀ))` with
    /// `a, b` the mixture-space images of the ray's one-pixel differentials and σf the pixel
    /// filter's standard deviation in pixels. For a camera ray, `film_offset` (the sample's
    /// offset from the pixel centre, pixels) moves the centre back to the pixel centre's
    /// texture position `u_c = u − a·ox − b·oy`, so that every camera sample of a pixel sees the
    /// same footprint: the one whose average the classic method estimates by its samples. A ray
    /// without a usable footprint sees the whole texture (its footprint is unbounded).
    pub fn footprint(&self, tf: &TextureFrame, si: &SurfaceInteraction, film_offset: Option<Vec2>, sigma_f: f32) -> Footprint {
        let whole = Footprint { center: tf.u, cov: [4.0, 0.0, 4.0] };
        if !si.has_differentials {
            return whole;
        }
        let (a, b) = (tf.a * si.duvdx, tf.a * si.duvdy);
        let center = match film_offset {
            Some(o) => tf.u - a * o.x - b * o.y,
            None => tf.u,
        };
        let fp = Footprint::from_axes(center, a * sigma_f, b * sigma_f);
        if !fp.is_valid() {
            return whole;
        }
        let (w, h) = (self.view.width as f32, self.view.height as f32);
        let t = Sym2::from_array(fp.cov).uv_to_texels(w, h).bound_anisotropy(MAX_ANISOTROPY);
        Footprint { center, cov: t.texels_to_uv(w, h).to_array() }
    }

    /// The BSDF of `material` at `si` with the specular lobe replaced by `method`'s distribution.
    /// Returns the BSDF and, for [`ShadingNormal::Mixture`], the world-space normal the cosine
    /// terms use.
    /// The method, cosine normal, pixel filter and level bias come from `settings`. A camera
    /// vertex (`film_offset` given) whose footprint matches the one `cache` holds for this pixel
    /// reads that candidate list instead of gathering its own.
    pub fn bsdf(
        &self,
        material: &SceneMaterial,
        si: &SurfaceInteraction,
        settings: &RenderSettings,
        film_offset: Option<Vec2>,
        ctx: &ShadingContext,
        cache: Option<&mut PixelNdfCache>,
    ) -> (Bsdf, Option<Vec3>) {
        let (method, shading_normal, sigma_f) = (settings.ndf, settings.shading_normal, settings.filter.sigma());
        let options = QueryOptions { level_bias: settings.pndf_level_bias, ..QueryOptions::default() };
        let tf = self.texture_frame(si);
        let params = if material.diffuse_map.is_some() {
            crate::scene::Material { diffuse: material.diffuse_at(si.uv), ..material.params.clone() }
        } else {
            material.params.clone()
        };
        let mut bsdf = Bsdf::from_parameters(&params, tf.frame, ctx);
        let masking = Beckmann::new(self.alpha);
        let mut cos_normal = None;
        let flip = |s: Vec2| Vec3::new(s.x, if tf.flip_y { -s.y } else { s.y }, (1.0 - s.length_squared()).max(0.0).sqrt());
        let ndf = match method {
            NdfMethod::Smooth => Ndf::Beckmann(masking),
            NdfMethod::Classic => {
                let s = self.normals.s_at([tf.u.x, tf.u.y]);
                let s0 = Vec2::new(s[0], s[1]);
                if shading_normal == ShadingNormal::Mixture {
                    cos_normal = Some(tf.frame.to_world(flip(s0)).normalize_or(tf.frame.n));
                }
                Ndf::Classic(NormalMapped::new(s0, self.sigma_r, tf.flip_y, masking))
            }
            NdfMethod::Pndf => {
                let fp = self.footprint(&tf, si, film_offset, sigma_f);
                let mut cache = cache.filter(|_| film_offset.is_some() && settings.pndf_pixel_reuse);
                let hit = cache.as_deref_mut().and_then(|c| c.lookup(si.material, &fp, self.view.width, self.view.height));
                let p = match hit {
                    Some(ndf) => Some(Pndf::shared(ndf, tf.flip_y, masking)),
                    None => {
                        let q = self
                            .view
                            .query(&fp, &options)
                            .or_else(|_| self.view.query(&Footprint { center: Vec2::ZERO, cov: [4.0, 0.0, 4.0] }, &options));
                        // One traversal gathers the candidates every eval and sample reads, with
                        // Z and the mixture's mean normal.
                        q.ok().map(|q| {
                            let p = Pndf::new(&q, tf.flip_y, masking);
                            if let Some(c) = cache {
                                c.store(si.material, fp, Rc::clone(&p.ndf));
                            }
                            p
                        })
                    }
                };
                match p {
                    Some(p) => {
                        if shading_normal == ShadingNormal::Mixture {
                            let m = p.ndf.mean_normal();
                            cos_normal = Some(tf.frame.to_world(flip(Vec2::new(m.x, m.y))).normalize_or(tf.frame.n));
                        }
                        Ndf::Pndf(p)
                    }
                    None => Ndf::Beckmann(masking),
                }
            }
        };
        if let Some(s) = &mut bsdf.specular {
            s.ndf = ndf;
        }
        (bsdf, cos_normal.filter(|n| n.is_finite()))
    }
}

/// Relative tolerance of [`PixelNdfCache`]: a camera vertex reuses the pixel's candidate list
/// when its footprint centre is within this Mahalanobis distance of the stored one (in the stored
/// footprint's covariance) and every covariance entry within this fraction of the stored trace. The
/// footprints of one pixel's camera samples are the pixel's footprint by construction
/// ([`Microstructure::footprint`] moves each centre back to the pixel centre), so on a plane they
/// agree to rounding and on curved surfaces to second order in the pixel offset.
pub const PIXEL_REUSE_TOLERANCE: f32 = 0.05;

/// The candidate list of one pixel's camera-vertex P-NDF, shared by the pixel's samples
/// (`--no-pndf-pixel-reuse` turns it off). Reset per pixel, so images do not depend on the order
/// in which threads take pixels.
#[derive(Debug, Default)]
pub struct PixelNdfCache {
    entry: Option<(u32, Footprint, Rc<FootprintNdf>)>,
    /// Candidate lists gathered (one traversal each) and reused.
    pub gathered: u64,
    pub reused: u64,
}

impl PixelNdfCache {
    /// Forgets the stored list (the next pixel starts afresh); the counts are kept.
    pub fn clear(&mut self) {
        self.entry = None;
    }

    /// The stored list when `material` and `fp` match it within [`PIXEL_REUSE_TOLERANCE`] (the
    /// map is `width × height` texels).
    fn lookup(&mut self, material: u32, fp: &Footprint, width: u32, height: u32) -> Option<Rc<FootprintNdf>> {
        let (m, stored, ndf) = self.entry.as_ref()?;
        if *m != material {
            return None;
        }
        let (w, h) = (width as f32, height as f32);
        let tex = |c: [f32; 3]| Sym2::from_array(c).uv_to_texels(w, h);
        let (a, b) = (tex(stored.cov), tex(fp.cov));
        let trace = a.xx + a.yy;
        let det = a.det();
        // Mahalanobis distance of the centres in the stored footprint: dᵀ Σ⁻¹ d by the adjugate.
        let d = (fp.center - stored.center) * Vec2::new(w, h);
        let m2 = a.adjugate_form(d.x, d.y) / det;
        let tol = PIXEL_REUSE_TOLERANCE;
        let close =
            det > 0.0 && m2 <= tol * tol && a.to_array().iter().zip(&b.to_array()).all(|(x, y)| (x - y).abs() <= tol * trace);
        let hit = close.then(|| Rc::clone(ndf));
        self.reused += hit.is_some() as u64;
        hit
    }

    fn store(&mut self, material: u32, fp: Footprint, ndf: Rc<FootprintNdf>) {
        self.gathered += 1;
        self.entry = Some((material, fp, ndf));
    }
}

/// Largest ratio of a footprint's standard deviations (major over minor axis). The query reads
/// the level of the minor axis, so a footprint of anisotropy `r` sums `O(r)` times more elements
/// than an isotropic one; at grazing angles `r` is unbounded. As in anisotropic texture filtering
/// (EWA's maximum eccentricity), the minor axis is widened to `major / MAX_ANISOTROPY`; the major
/// axis, and hence the footprint's extent, is never reduced.
pub const MAX_ANISOTROPY: f32 = 8.0;

/// [`Microstructure::texture_frame`] for a UV transform.
pub fn texture_frame(uv: &UvTransform, si: &SurfaceInteraction) -> TextureFrame {
    let m = uv_linear(uv);
    let flip = Mat2::from_cols(Vec2::X, -Vec2::Y);
    let a = flip * m;
    let t = uv.apply(si.uv);
    let u = Vec2::new(t.x, 1.0 - t.y);
    // Tangents along +t.x and +t.y: [e_x e_y] = [dpdu dpdv] · M⁻¹.
    let inv = if m.determinant().abs() > 1e-20 { m.inverse() } else { Mat2::IDENTITY };
    let e_x = si.dpdu * inv.x_axis.x + si.dpdv * inv.x_axis.y;
    let e_y = si.dpdu * inv.y_axis.x + si.dpdv * inv.y_axis.y;
    let n = si.shading.n;
    let frame = if e_x.is_finite() { Frame::from_normal_tangent(n, e_x) } else { Frame::from_normal(n) };
    let flip_y = e_y.is_finite() && frame.b.dot(e_y) < 0.0;
    TextureFrame { frame, flip_y, u, a: if a.is_finite() { a } else { Mat2::ZERO } }
}

/// The smaller standard deviation (texels) of a footprint covariance given in mixture UV², as
/// pnd-query computes it for its level rule.
fn sigma_min_texels(cov: [f32; 3], w: u32, h: u32) -> f32 {
    Sym2::from_array(cov).uv_to_texels(w as f32, h as f32).eigenvalues().0.max(0.0).sqrt()
}

/// Per microstructure material: the smallest and largest footprint (smaller standard deviation,
/// texels of a `size` map) seen by a `grid` of primary rays with differentials (pixel centres of
/// a coarse grid over the image). Materials no ray hits are absent.
pub fn estimate_footprints(
    fs: &FrameScene,
    maps: &HashMap<u32, (UvTransform, (u32, u32))>,
    sigma_f: f32,
    grid: (u32, u32),
) -> HashMap<u32, (f32, f32)> {
    let mut out: HashMap<u32, (f32, f32)> = HashMap::new();
    let (w, h) = (fs.camera.width, fs.camera.height);
    let (gx, gy) = (grid.0.max(1), grid.1.max(1));
    for j in 0..gy {
        for i in 0..gx {
            let film = Vec2::new((i as f32 + 0.5) * w as f32 / gx as f32, (j as f32 + 0.5) * h as f32 / gy as f32);
            let ray = fs.camera.generate_ray(film);
            let Some(hit) = fs.accel.intersect(&ray, f32::INFINITY) else { continue };
            let si = fs.accel.interaction(&fs.meshes, &ray, &hit);
            let Some((uv, size)) = maps.get(&si.material) else { continue };
            if !si.has_differentials {
                continue;
            }
            let tf = texture_frame(uv, &si);
            let (a, b) = (tf.a * si.duvdx * sigma_f, tf.a * si.duvdy * sigma_f);
            let fp = Footprint::from_axes(tf.u, a, b);
            let s = sigma_min_texels(fp.cov, size.0, size.1);
            if !s.is_finite() {
                continue;
            }
            let e = out.entry(si.material).or_insert((s, s));
            e.0 = e.0.min(s);
            e.1 = e.1.max(s);
        }
    }
    out
}

/// `RMS` slope of the whole map as a Beckmann α (α² = E[tan²θ] ≈ E|s|²), from the finest stored
/// level: each element contributes its mean, σr² per axis and its curvature spread `tr(J Σh Jᵀ)`.
fn overall_alpha(view: &MixtureView<'_>) -> f32 {
    let Some(level) = view.levels().first() else { return 0.1 };
    let (mut sw, mut s2) = (0.0f64, 0.0f64);
    for e in level.elements() {
        let w = e.weight();
        let det = e.u_precision().det();
        if det.is_nan() || det <= 0.0 || e.s_prec.is_nan() || e.s_prec <= 0.0 || !w.is_finite() {
            continue;
        }
        let h = e.sigma_h();
        let (a, b) = (e.jacobian_row(0), e.jacobian_row(1));
        let v = e.s[0] * e.s[0] + e.s[1] * e.s[1] + 2.0 / e.s_prec + h.quad_form(a.0, a.1) + h.quad_form(b.0, b.1);
        if v.is_finite() {
            sw += w;
            s2 += w * v as f64;
        }
    }
    if sw > 0.0 { ((s2 / sw).sqrt() as f32).clamp(1e-3, 1.0) } else { 0.1 }
}

/// Per material its microstructure (`None` for ordinary materials), and notes for the user.
pub type Prepared = (Vec<Option<Arc<Microstructure>>>, Vec<String>);

/// Loads (or bakes) every microstructure material of `scene` for the footprints of `fs` (its
/// first posed frame) with pixel-filter standard deviation `sigma_f`. Returns one entry per
/// material (`None` for ordinary materials and for microstructure materials whose texture is
/// missing, which then render as their plain material, with a note) and notes for the user.
pub fn prepare(scene: &Scene, fs: &FrameScene, settings: &RenderSettings, opts: &CacheOptions) -> Result<Prepared, MicroError> {
    let sigma_f = settings.filter.sigma();
    let bias = if settings.pndf_level_bias.is_finite() { settings.pndf_level_bias.clamp(-8.0, 8.0) } else { 0.0 };
    let mut notes = Vec::new();
    let mut loaded: HashMap<u32, (PathBuf, NormalMap, u64, UvTransform)> = HashMap::new();
    for (i, m) in scene.materials.iter().enumerate() {
        let Some(map) = m.bump_map.as_ref().filter(|b| is_microstructure_map(b)) else { continue };
        let Some(path) = map.path.clone() else {
            notes.push(format!("material {:?}: microstructure map {:?} not found; rendered without it", m.name, map.bitmap));
            continue;
        };
        let (normals, report) = NormalMap::load(&path, &pnd_bake::LoadOptions::default()).map_err(MicroError::Bake)?;
        loaded.insert(i as u32, (path, normals, report.hash, map.uv));
    }
    let dims: HashMap<u32, (UvTransform, (u32, u32))> =
        loaded.iter().map(|(k, (_, n, _, uv))| (*k, (*uv, (n.width, n.height)))).collect();
    let sizes = estimate_footprints(fs, &dims, sigma_f, (48, 36));
    let mut out: Vec<Option<Arc<Microstructure>>> = (0..scene.materials.len()).map(|_| None).collect();
    let mut keys: Vec<u32> = loaded.keys().copied().collect();
    keys.sort_unstable();
    for k in keys {
        let Some((path, normals, hash, uv)) = loaded.remove(&k) else { continue };
        // The finest level pnd-query reads for the smallest footprint the camera sees.
        let finest = sizes.get(&k).map_or(0, |&(lo, _)| pnd_query::level_for_footprint(lo, opts.step, bias));
        let resolved = pnd_bake::cache::resolve(&path, &normals, hash, finest, opts)?;
        notes.extend(resolved.skipped.iter().map(|s| s.to_string()));
        let source = resolved.source;
        let sigma_r = resolved.mixture.metadata().sigma_r;
        let view = MixtureView::shared(Arc::new(resolved.mixture))
            .map_err(|e| MicroError::View { path: source.path.clone(), source: e })?;
        let alpha = overall_alpha(&view);
        let name = &scene.materials[k as usize].name;
        let range = sizes.get(&k).map_or("not seen by the camera".to_string(), |(lo, hi)| format!("{lo:.2}–{hi:.2} texels"));
        notes.push(format!(
            "material {name:?}: {} {} (levels {:?}, {} bytes{}); primary footprints σ {range}; overall roughness α = {alpha:.3}",
            if source.baked { "baked" } else { "using" },
            source.path.display(),
            source.levels,
            source.bytes,
            if source.baked { format!(", {:.2} s", source.seconds) } else { String::new() },
        ));
        out[k as usize] =
            Some(Arc::new(Microstructure { material: k, texture: path, view, normals, uv, sigma_r, alpha, source }));
    }
    Ok((out, notes))
}

/// Prepares the microstructure materials of `scene` for `settings` (footprints estimated at the
/// scene's first frame): [`prepare`] on a freshly posed frame.
pub fn prepare_scene(scene: &Scene, settings: &RenderSettings, opts: &CacheOptions) -> Result<Prepared, MicroError> {
    let fs = FrameScene::new(scene, scene.frames.first, settings);
    prepare(scene, &fs, settings, opts)
}

/// Poses `scene` at `frame`, prepares its microstructure materials (baking into `opts.dir` when
/// needed) and renders it. Returns the film, the counters and the preparation notes.
pub fn render_frame(
    scene: &Scene,
    frame: u32,
    settings: &RenderSettings,
    opts: &CacheOptions,
) -> Result<(Film, RenderStats, Vec<String>), MicroError> {
    let mut fs = FrameScene::new(scene, frame, settings);
    let (micro, notes) = prepare(scene, &fs, settings, opts)?;
    fs.microstructure = micro;
    let (film, stats) = Integrator::new(&fs, settings).render(&|_| {});
    Ok((film, stats, notes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn micro_stems_are_recognised_case_insensitively() {
        let map = |b: &str| TextureMap { bitmap: b.into(), path: None, amount: 1.0, uv: UvTransform::default() };
        assert!(is_microstructure_map(&map("maps\\Scratches_MICRO.png")));
        assert!(is_microstructure_map(&map("brushed_micro.png")));
        assert!(!is_microstructure_map(&map("micro_scratches.png")));
        assert!(!is_microstructure_map(&map("bump.png")));
    }

    fn plane_hit(uv: Vec2, dpdu: Vec3, dpdv: Vec3) -> SurfaceInteraction {
        SurfaceInteraction {
            p: Vec3::ZERO,
            n_geometric: Vec3::Z,
            shading: Frame::from_normal(Vec3::Z),
            uv,
            dpdu,
            dpdv,
            dndu: Vec3::ZERO,
            dndv: Vec3::ZERO,
            wo: Vec3::Z,
            dpdx: Vec3::ZERO,
            dpdy: Vec3::ZERO,
            duvdx: Vec2::new(0.01, 0.0),
            duvdy: Vec2::new(0.0, 0.01),
            has_differentials: true,
            material: 0,
            mesh: 0,
            triangle: 0,
        }
    }

    #[test]
    fn texture_frame_follows_the_texture_axes_and_the_v_up_convention() {
        // Plain mapping: x along ∂p/∂u, y along ∂p/∂v; ASE v = 0.9 (near the top of the image)
        // is mixture row coordinate 0.1.
        let tf = texture_frame(&UvTransform::default(), &plane_hit(Vec2::new(0.1, 0.9), Vec3::X, Vec3::Y));
        assert!((tf.frame.t - Vec3::X).length() < 1e-6 && (tf.frame.b - Vec3::Y).length() < 1e-6 && !tf.flip_y);
        assert!((tf.u - Vec2::new(0.1, 0.1)).length() < 1e-6, "{:?}", tf.u);
        // v increasing up the image means mixture rows decreasing: du = (du, −dv).
        assert!((tf.a * Vec2::new(0.0, 1.0) - Vec2::new(0.0, -1.0)).length() < 1e-6);
        // Tiling 2 doubles texture-space differentials, not the tangents.
        let tiled = UvTransform { tiling: Vec2::splat(2.0), ..UvTransform::default() };
        let tf = texture_frame(&tiled, &plane_hit(Vec2::new(0.1, 0.9), Vec3::X, Vec3::Y));
        assert!((tf.frame.t - Vec3::X).length() < 1e-6 && (tf.a * Vec2::X - Vec2::new(2.0, 0.0)).length() < 1e-6);
        // A 90° UV rotation: t.x = −(v − ½) + ½ grows towards −∂p/∂v.
        let rot = UvTransform { angle: std::f32::consts::FRAC_PI_2, ..UvTransform::default() };
        let tf = texture_frame(&rot, &plane_hit(Vec2::new(0.3, 0.3), Vec3::X, Vec3::Y));
        assert!((tf.frame.t + Vec3::Y).length() < 1e-5, "{:?}", tf.frame.t);
        // A mirrored mapping (v running along −y) flips the frame's y against the texture's +v.
        let tf = texture_frame(&UvTransform::default(), &plane_hit(Vec2::new(0.3, 0.3), Vec3::X, -Vec3::Y));
        assert!(tf.flip_y);
    }
}
