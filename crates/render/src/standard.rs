//! A 3ds Max Standard material with its textures loaded, and the BSDF it is at a hit
//! ([`SceneMaterial::bsdf`]).

use std::sync::Arc;

use glam::{Vec2, Vec3};

use crate::bsdf::{Bsdf, Lobes, ShadingContext, SurfaceParams};
use crate::geometry::{Frame, SurfaceInteraction};
use crate::scene::{Material, TextureMap, UvTransform};
use crate::texture::{Texture, TextureCache, TextureEncoding};

/// A texture with the map's amount and UV transform.
#[derive(Clone, Debug)]
pub struct BoundTexture {
    pub texture: Arc<Texture>,
    pub amount: f32,
    pub uv: UvTransform,
}

impl BoundTexture {
    fn bind(cache: &TextureCache, map: &Option<TextureMap>, encoding: TextureEncoding) -> Option<BoundTexture> {
        let map = map.as_ref()?;
        let texture = cache.get(map, encoding)?;
        let amount = if map.amount.is_finite() { map.amount } else { 1.0 };
        Some(BoundTexture { texture, amount, uv: map.uv })
    }

    pub fn rgb(&self, uv: Vec2) -> Vec3 {
        self.texture.sample(self.uv.apply(uv)).truncate()
    }

    /// Height (mean of RGB) for bump mapping.
    pub fn height(&self, uv: Vec2) -> f32 {
        let c = self.rgb(uv);
        (c.x + c.y + c.z) / 3.0
    }

    /// The map's amount, clamped to [0, 1] (3ds Max blends a map over its base value by it).
    fn weight(&self) -> f32 {
        self.amount.clamp(0.0, 1.0)
    }
}

/// A material and its loaded maps. Maps whose file is missing are `None` (the loader warned).
#[derive(Clone, Debug)]
pub struct SceneMaterial {
    pub params: Material,
    pub diffuse_map: Option<BoundTexture>,
    /// `*MAP_SPECULAR`: the specular colour (sRGB).
    pub specular_map: Option<BoundTexture>,
    /// `*MAP_SHINE`: the glossiness (mean of RGB, stored values).
    pub shine_map: Option<BoundTexture>,
    /// `*MAP_OPACITY`: the cut-out opacity (mean of RGB × alpha, stored values).
    pub opacity_map: Option<BoundTexture>,
    pub bump_map: Option<BoundTexture>,
    /// The lobes of `params` when no map varies them over the surface (no diffuse, specular or
    /// shine map), built once at load; `None` otherwise (built per hit from
    /// [`SceneMaterial::params_at`]). Set by [`SceneMaterial::new`] and [`SceneMaterial::plain`]
    /// from `params` and the maps as they are then.
    lobes: Option<Lobes>,
}

impl SceneMaterial {
    pub fn new(params: Material, cache: &TextureCache) -> Self {
        let bind = |map, encoding| BoundTexture::bind(cache, map, encoding);
        SceneMaterial {
            diffuse_map: bind(&params.diffuse_map, TextureEncoding::Srgb),
            specular_map: bind(&params.specular_map, TextureEncoding::Srgb),
            shine_map: bind(&params.shine_map, TextureEncoding::Linear),
            opacity_map: bind(&params.opacity_map, TextureEncoding::Linear),
            bump_map: bind(&params.bump_map, TextureEncoding::Linear),
            params,
            lobes: None,
        }
        .with_lobes()
    }

    /// A material without textures.
    pub fn plain(params: Material) -> Self {
        SceneMaterial {
            params,
            diffuse_map: None,
            specular_map: None,
            shine_map: None,
            opacity_map: None,
            bump_map: None,
            lobes: None,
        }
        .with_lobes()
    }

    /// This material with its lobes built once when no map varies them.
    fn with_lobes(mut self) -> Self {
        let uniform = self.diffuse_map.is_none() && self.specular_map.is_none() && self.shine_map.is_none();
        self.lobes = uniform.then(|| Lobes::new(&self.params_at(Vec2::ZERO)));
        self
    }

    /// Diffuse reflectance at `uv`: 3ds Max blends the map over the colour by the map amount,
    /// Rd = lerp(colour, map, amount).
    pub fn diffuse_at(&self, uv: Vec2) -> Vec3 {
        match &self.diffuse_map {
            Some(t) => self.params.diffuse.lerp(t.rgb(uv), t.weight()),
            None => self.params.diffuse,
        }
    }

    /// Specular colour at `uv`: lerp(colour, specular map, amount).
    pub fn specular_at(&self, uv: Vec2) -> Vec3 {
        match &self.specular_map {
            Some(t) => self.params.specular.lerp(t.rgb(uv), t.weight()),
            None => self.params.specular,
        }
    }

    /// Glossiness (`*MATERIAL_SHINE`) at `uv`: lerp(shine, mean of the shine map's RGB, amount);
    /// the BSDF maps it to roughness by [`crate::bsdf::shine_to_alpha`].
    pub fn shine_at(&self, uv: Vec2) -> f32 {
        match &self.shine_map {
            Some(t) => {
                let v = t.height(uv);
                self.params.shine + (v - self.params.shine) * t.weight()
            }
            None => self.params.shine,
        }
    }

    /// Whether the material has cut-outs (an opacity map): rays pass its transparent parts.
    pub fn has_cutout(&self) -> bool {
        self.opacity_map.is_some()
    }

    /// Cut-out opacity at `uv`, in [0, 1]: with an opacity map, lerp(1 − transparency, mean of
    /// the map's RGB × its alpha, amount) (3ds Max's opacity map: white opaque, black clear);
    /// 1 without one (`*MATERIAL_TRANSPARENCY` is then the rough dielectric of the BSDF).
    pub fn opacity_at(&self, uv: Vec2) -> f32 {
        let Some(t) = &self.opacity_map else { return 1.0 };
        let c = t.texture.sample(t.uv.apply(uv));
        let map = (c.x + c.y + c.z) / 3.0 * c.w;
        let base = 1.0 - self.params.transparency;
        let o = base + (map - base) * t.weight();
        if o.is_finite() { o.clamp(0.0, 1.0) } else { 1.0 }
    }

    /// The BSDF of this material at `si` ([`Bsdf::from_parameters`]): the diffuse map sets Rd
    /// ([`SceneMaterial::diffuse_at`]), the bump map tilts the mean normal
    /// ([`SceneMaterial::shading_frame`]).
    pub fn bsdf(&self, si: &SurfaceInteraction, ctx: &ShadingContext) -> Bsdf {
        self.bsdf_in(self.shading_frame(si), si.uv, ctx)
    }

    /// The BSDF of this material's parameters at `uv` in `frame`: from the lobes built at load
    /// when no map varies them, else from [`SceneMaterial::params_at`] (the same numbers either
    /// way).
    #[inline]
    pub fn bsdf_in(&self, frame: Frame, uv: Vec2, ctx: &ShadingContext) -> Bsdf {
        match &self.lobes {
            Some(lobes) => Bsdf::from_lobes(lobes, frame, ctx),
            None => Bsdf::from_parameters(&self.params_at(uv), frame, ctx),
        }
    }

    /// The material's parameters at `uv`: its own, with the diffuse colour, specular colour and
    /// glossiness from their maps when it has them. With an opacity map the transparency is
    /// the cut-out's ([`SceneMaterial::opacity_at`]) and the BSDF gets none. Plain numbers:
    /// nothing of the material (its name, its maps) is copied.
    pub fn params_at(&self, uv: Vec2) -> SurfaceParams {
        SurfaceParams {
            diffuse: self.diffuse_at(uv),
            specular: self.specular_at(uv),
            shine: self.shine_at(uv),
            transparency: if self.opacity_map.is_some() { 0.0 } else { self.params.transparency },
            ..SurfaceParams::from(&self.params)
        }
    }

    /// The shading frame at `si`, with the bump map applied in tangent space: the height map h
    /// gives per-texel slopes (central differences one texel apart), and the tangent-space
    /// normal is normalize(−a·∂h/∂x, −a·∂h/∂y, 1) with a = the map amount — the usual
    /// bump-to-normal-map conversion — expressed in the frame (t along ∂p/∂u, b towards ∂p/∂v,
    /// n = interpolated normal).
    pub fn shading_frame(&self, si: &SurfaceInteraction) -> Frame {
        let Some(bump) = &self.bump_map else { return si.shading };
        let f = si.shading;
        let (w, h) = (bump.texture.width.max(1) as f32, bump.texture.height.max(1) as f32);
        let tiling = bump.uv.tiling.abs().max(Vec2::splat(1e-6));
        let eu = Vec2::new(0.5 / (w * tiling.x), 0.0);
        let ev = Vec2::new(0.0, 0.5 / (h * tiling.y));
        let su = bump.height(si.uv + eu) - bump.height(si.uv - eu);
        let sv = bump.height(si.uv + ev) - bump.height(si.uv - ev);
        let b_sign = if f.b.dot(si.dpdv) < 0.0 { -1.0 } else { 1.0 };
        let local = Vec3::new(-bump.amount * su, -bump.amount * sv * b_sign, 1.0);
        let n = f.to_world(local).normalize_or(f.n);
        if !n.is_finite() {
            return f;
        }
        Frame::from_normal_tangent(n, si.dpdu)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec4;

    /// The lobes built at load give the BSDF that building from the parameters at the hit gives
    /// (diffuse, glossy, glass, black and non-finite parameters).
    #[test]
    fn lobes_built_at_load_equal_the_per_hit_bsdf() {
        let si = SurfaceInteraction::on_plane(Vec2::new(0.3, 0.7), Vec3::X, Vec3::Y);
        let ctx = ShadingContext { ior: 1.4 };
        let materials = [
            Material { diffuse: Vec3::new(0.5, 0.2, 0.1), ..Material::default() },
            Material { specular: Vec3::ONE, shine: 0.6, shine_strength: 0.7, ..Material::default() },
            Material { transparency: 0.8, shine: 0.9, diffuse: Vec3::splat(0.3), ..Material::default() },
            Material { diffuse: Vec3::ZERO, specular: Vec3::ZERO, ..Material::default() },
            Material {
                diffuse: Vec3::NAN,
                shine: f32::NAN,
                specular: Vec3::splat(2.0),
                shine_strength: 1.0,
                ..Material::default()
            },
        ];
        for m in materials {
            let sm = SceneMaterial::plain(m.clone());
            assert!(sm.lobes.is_some());
            assert_eq!(sm.bsdf(&si, &ctx), Bsdf::from_parameters(&m, si.shading, &ctx), "{m:?}");
        }
    }

    #[test]
    fn bump_ramp_tilts_the_normal_against_the_height_gradient() {
        // Heights 0, 0.25, 0.5, 0.75 along u: slope 0.25 per texel.
        let texels = (0..4).map(|i| Vec4::new(0.25 * i as f32, 0.25 * i as f32, 0.25 * i as f32, 1.0)).collect();
        let tex = Arc::new(Texture::from_texels(4, 1, texels, TextureEncoding::Linear));
        let m = SceneMaterial {
            bump_map: Some(BoundTexture { texture: tex, amount: 1.0, uv: UvTransform::default() }),
            ..SceneMaterial::plain(Material::default())
        };
        let si = SurfaceInteraction::on_plane(Vec2::new(0.5, 0.5), Vec3::X, Vec3::Y);
        let f = m.shading_frame(&si);
        let expect = Vec3::new(-0.25, 0.0, 1.0).normalize();
        assert!((f.n - expect).length() < 1e-5, "{}", f.n);
        assert!(f.t.dot(f.n).abs() < 1e-6 && f.t.x > 0.9);
    }
}
