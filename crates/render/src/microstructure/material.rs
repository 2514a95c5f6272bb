//! The microstructure material at a hit: its texture-aligned frame, the pixel footprint in
//! mixture coordinates, and its BSDF with the specular distribution of the chosen method.

use std::path::{Path, PathBuf};
use std::rc::Rc;

use glam::{Mat2, Vec2, Vec3};
use pnd_bake::NormalMap;
use pnd_format::Sym2;
use pnd_query::{Footprint, MixtureView, QueryOptions};

use super::pixel_cache::{IndirectKey, NdfCaches};
use crate::bsdf::{Bsdf, ShadingContext};
use crate::geometry::{Frame, SurfaceInteraction};
use crate::ndf::{Beckmann, FootprintGeometry, Ndf, NormalMapped, Pndf, normal_of_s};

/// Levels coarser than its footprint's size calls for that an indirect vertex reads (16 times
/// fewer cells, so a list of about a sixteenth of the elements): the lobe that sent the path
/// there has blurred the glints below that scale already (docs/glints.md, "Indirect vertices").
pub const INDIRECT_LEVEL_BIAS: f32 = 2.0;
use crate::scene::{TextureMap, UvTransform};
use crate::settings::{GlintSettings, NdfMethod, ShadingNormal};
use crate::standard::SceneMaterial;
use pnd_bake::cache::MixtureSource;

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

    /// The footprint's world geometry at `si` for the half vector's variation over it: the
    /// footprint's axes are the ray's one-pixel differentials times the pixel filter's σ, but `H`
    /// is a derivative, so the axes themselves (per pixel) serve; the frames at the offset points
    /// turn with the shading normal's derivatives (`None` without differentials).
    fn footprint_geometry(&self, tf: &TextureFrame, si: &SurfaceInteraction) -> Option<FootprintGeometry> {
        if !si.has_differentials {
            return None;
        }
        let axes = Mat2::from_cols(tf.a * si.duvdx, tf.a * si.duvdy);
        if axes.determinant().abs().is_nan() || axes.determinant().abs() <= 1e-30 {
            return None;
        }
        let turned = |duv: Vec2| {
            let n = (tf.frame.n + si.dndu * duv.x + si.dndv * duv.y).normalize_or(tf.frame.n);
            Frame::from_normal_tangent(n, tf.frame.t)
        };
        Some(FootprintGeometry {
            p: si.p,
            eye: si.origin,
            frame: tf.frame,
            dp: [si.dpdx, si.dpdy],
            frames: [turned(si.duvdx), turned(si.duvdy)],
            axes_inv: axes.inverse(),
        })
    }

    /// The BSDF of `material` (the Standard material this microstructure material is) at `si`
    /// with the specular lobe's distribution replaced by the one `glints.ndf` names. Returns the
    /// BSDF and, for [`ShadingNormal::Mixture`], the world-space normal the cosine terms use.
    /// `sigma_f` is the pixel filter's standard deviation in pixels. A camera vertex
    /// (`film_offset` given) whose footprint matches the one `cache` holds for this pixel reads
    /// that candidate list instead of gathering its own.
    #[allow(clippy::too_many_arguments)]
    pub fn bsdf(
        &self,
        material: &SceneMaterial,
        si: &SurfaceInteraction,
        glints: &GlintSettings,
        sigma_f: f32,
        film_offset: Option<Vec2>,
        ctx: &ShadingContext,
        caches: Option<&mut NdfCaches>,
    ) -> (Bsdf, Option<Vec3>) {
        let (method, shading_normal) = (glints.ndf, glints.shading_normal);
        let options = QueryOptions { level_bias: glints.level_bias, max_error: glints.max_error, ..QueryOptions::default() };
        let tf = self.texture_frame(si);
        let mut bsdf = material.bsdf_in(tf.frame, si.uv, ctx);
        let masking = Beckmann::new(self.alpha);
        let mut cos_normal = None;
        let flip = |s: Vec2| normal_of_s(s, tf.flip_y);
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
                let (w, h) = (self.view.width, self.view.height);
                // After a bounce the path's previous lobe has already blurred the footprint's
                // glints: indirect vertices read [`INDIRECT_LEVEL_BIAS`] levels coarser than
                // their footprint's size calls for, without stepping to finer levels for accuracy
                // (docs/glints.md, "Indirect vertices").
                let options = if film_offset.is_some() {
                    options
                } else {
                    QueryOptions { max_error: f32::INFINITY, level_bias: options.level_bias + INDIRECT_LEVEL_BIAS, ..options }
                };
                let gather = |fp: &Footprint| {
                    let q = self
                        .view
                        .query(fp, &options)
                        .or_else(|_| self.view.query(&Footprint { center: Vec2::ZERO, cov: [4.0, 0.0, 4.0] }, &options));
                    // One traversal gathers the candidates every eval and sample reads, with Z
                    // and the mixture's mean normal.
                    q.ok().map(|q| Pndf::new(&q, tf.flip_y, masking))
                };
                let p = match (film_offset, caches) {
                    // A camera vertex: the pixel's list, gathered by its first sample.
                    (Some(_), Some(c)) if glints.pixel_reuse => match c.pixel.lookup(si.material, &fp, w, h) {
                        Some(ndf) => Some(Pndf::shared(ndf, tf.flip_y, masking)),
                        None => gather(&fp).inspect(|p| c.pixel.store(si.material, fp, Rc::clone(&p.ndf))),
                    },
                    // An indirect vertex: the list of its snapped footprint.
                    (None, Some(c)) => {
                        let major = Sym2::from_array(fp.cov).uv_to_texels(w as f32, h as f32).eigenvalues().1.max(0.0).sqrt();
                        let centre = if self.view.wrap == pnd_format::WrapMode::Repeat {
                            fp.center - fp.center.floor()
                        } else {
                            fp.center
                        };
                        match IndirectKey::snap(si.material, centre, major, w, h) {
                            Some((key, snapped)) => match c.indirect.lookup(&key) {
                                Some(ndf) => Some(Pndf::shared(ndf, tf.flip_y, masking)),
                                None => gather(&snapped).inspect(|p| c.indirect.store(key, Rc::clone(&p.ndf))),
                            },
                            None => gather(&fp),
                        }
                    }
                    _ => gather(&fp),
                };
                // The camera vertex shades the pixel's footprint: follow the half vector over it.
                let p = p.map(|p| p.with_geometry(film_offset.and_then(|_| self.footprint_geometry(&tf, si))));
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

    #[test]
    fn texture_frame_follows_the_texture_axes_and_the_v_up_convention() {
        // Plain mapping: x along ∂p/∂u, y along ∂p/∂v; ASE v = 0.9 (near the top of the image)
        // is mixture row coordinate 0.1.
        let tf = texture_frame(&UvTransform::default(), &SurfaceInteraction::on_plane(Vec2::new(0.1, 0.9), Vec3::X, Vec3::Y));
        assert!((tf.frame.t - Vec3::X).length() < 1e-6 && (tf.frame.b - Vec3::Y).length() < 1e-6 && !tf.flip_y);
        assert!((tf.u - Vec2::new(0.1, 0.1)).length() < 1e-6, "{:?}", tf.u);
        // v increasing up the image means mixture rows decreasing: du = (du, −dv).
        assert!((tf.a * Vec2::new(0.0, 1.0) - Vec2::new(0.0, -1.0)).length() < 1e-6);
        // Tiling 2 doubles texture-space differentials, not the tangents.
        let tiled = UvTransform { tiling: Vec2::splat(2.0), ..UvTransform::default() };
        let tf = texture_frame(&tiled, &SurfaceInteraction::on_plane(Vec2::new(0.1, 0.9), Vec3::X, Vec3::Y));
        assert!((tf.frame.t - Vec3::X).length() < 1e-6 && (tf.a * Vec2::X - Vec2::new(2.0, 0.0)).length() < 1e-6);
        // A 90° UV rotation: t.x = −(v − ½) + ½ grows towards −∂p/∂v.
        let rot = UvTransform { angle: std::f32::consts::FRAC_PI_2, ..UvTransform::default() };
        let tf = texture_frame(&rot, &SurfaceInteraction::on_plane(Vec2::new(0.3, 0.3), Vec3::X, Vec3::Y));
        assert!((tf.frame.t + Vec3::Y).length() < 1e-5, "{:?}", tf.frame.t);
        // A mirrored mapping (v running along −y) flips the frame's y against the texture's +v.
        let tf = texture_frame(&UvTransform::default(), &SurfaceInteraction::on_plane(Vec2::new(0.3, 0.3), Vec3::X, -Vec3::Y));
        assert!(tf.flip_y);
    }
}
