//! Preparing the microstructure materials of a scene: load each normal map, estimate the
//! footprints the camera sees, find or bake the mixture holding the levels they read
//! ([`pnd_bake::cache`]), and build the [`Microstructure`] the renderer shades with.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Arc;

use glam::Vec2;
use pnd_bake::{BakeError, NormalMap};
use pnd_format::Sym2;
use pnd_query::{Footprint, MixtureView};

use super::material::{Microstructure, is_microstructure_map, texture_frame};
use crate::frame::FrameScene;
use crate::scene::{Scene, UvTransform};
use crate::settings::RenderSettings;
use pnd_bake::cache::CacheOptions;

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
    let bias = if settings.glints.level_bias.is_finite() { settings.glints.level_bias.clamp(-8.0, 8.0) } else { 0.0 };
    let mut notes = Vec::new();
    let mut loaded: HashMap<u32, (PathBuf, NormalMap, u64, UvTransform)> = HashMap::new();
    for (i, m) in scene.materials.iter().enumerate() {
        let Some(map) = m.bump_map.as_ref().filter(|b| is_microstructure_map(b)) else { continue };
        let Some(path) = map.path.clone() else {
            notes.push(format!("material {:?}: microstructure map {:?} not found; rendered without it", m.name, map.bitmap));
            continue;
        };
        let (normals, report) = NormalMap::load(&path, &pnd_bake::LoadOptions::default()).map_err(MicroError::Bake)?;
        notes.extend(report.warnings(&path).into_iter().map(|w| format!("warning: {w}")));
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
        // The finest level pnd-query reads for the smallest footprint the camera sees: by spacing
        // first; once a bake has measured the levels' errors, finer where a level's error
        // exceeds the tolerance (then the finer levels are baked too).
        let lo = sizes.get(&k).map(|&(lo, _)| lo);
        let finest = lo.map_or(0, |lo| pnd_query::level_for_footprint(lo, opts.step, bias));
        let mut resolved = pnd_bake::cache::resolve(&path, &normals, hash, finest, opts)?;
        notes
            .extend(resolved.removed.iter().map(|p| format!("{}: removed, a temporary file left by a killed bake", p.display())));
        if let Some(lo) = lo {
            let need =
                pnd_query::level_for_footprint_among(lo, bias, settings.glints.max_error, &resolved.mixture.metadata().levels);
            let have = resolved.source.levels.first().copied().unwrap_or(0);
            if need < have {
                notes.extend(resolved.skipped.iter().map(|s| s.to_string()));
                notes.push(format!(
                    "material {:?}: level {finest} exceeds the error tolerance {} for the smallest footprint; using level {need}",
                    scene.materials[k as usize].name, settings.glints.max_error
                ));
                resolved = pnd_bake::cache::resolve(&path, &normals, hash, need, opts)?;
            }
        }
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
