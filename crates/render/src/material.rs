//! Material dispatch: the scene's materials as the integrator sees them, each turned into a BSDF
//! at a hit by [`SurfaceMaterial::bsdf`]. The integrator only calls this interface; what a
//! microstructure material does with the vertex and the pixel's scratch state is its own
//! business ([`crate::microstructure`]).

use std::sync::Arc;

use glam::{Vec2, Vec3};

use crate::bsdf::{Bsdf, ShadingContext};
use crate::geometry::SurfaceInteraction;
use crate::microstructure::{Microstructure, NdfCaches};
use crate::scene::{Material, Scene};
use crate::settings::RenderSettings;
use crate::standard::SceneMaterial;
use crate::texture::TextureCache;

/// One material of the scene, ready to shade.
#[derive(Clone, Debug)]
pub enum SurfaceMaterial {
    /// A 3ds Max Standard material with its textures.
    Standard(SceneMaterial),
    /// A microstructure material: the Standard material's parameters, with the specular
    /// distribution from its normal map's mixture (docs/glints.md).
    Microstructure { base: SceneMaterial, micro: Arc<Microstructure> },
}

/// State a material keeps across the camera samples of one pixel (the P-NDF candidate list of
/// microstructure materials). The integrator owns one per worker and starts it afresh per pixel,
/// so images do not depend on the order in which threads take pixels.
#[derive(Debug, Default)]
pub struct PixelScratch {
    ndf: NdfCaches,
}

/// Work counted by the materials over a render.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MaterialStats {
    /// Camera-vertex P-NDF candidate lists gathered (one BVH traversal each) and reused from an
    /// earlier sample of the same pixel.
    pub pndf_camera_gathers: u64,
    pub pndf_camera_reuses: u64,
    /// Indirect-vertex P-NDF candidate lists gathered and reused from the worker's cache of
    /// snapped indirect footprints.
    pub pndf_indirect_gathers: u64,
    pub pndf_indirect_reuses: u64,
}

impl std::ops::Add for MaterialStats {
    type Output = MaterialStats;
    fn add(self, o: MaterialStats) -> MaterialStats {
        MaterialStats {
            pndf_camera_gathers: self.pndf_camera_gathers + o.pndf_camera_gathers,
            pndf_camera_reuses: self.pndf_camera_reuses + o.pndf_camera_reuses,
            pndf_indirect_gathers: self.pndf_indirect_gathers + o.pndf_indirect_gathers,
            pndf_indirect_reuses: self.pndf_indirect_reuses + o.pndf_indirect_reuses,
        }
    }
}

impl PixelScratch {
    /// Forgets what the previous pixel stored (the counts are kept).
    pub fn start_pixel(&mut self) {
        self.ndf.pixel.clear();
    }

    /// What the materials counted so far.
    pub fn stats(&self) -> MaterialStats {
        MaterialStats {
            pndf_camera_gathers: self.ndf.pixel.gathered,
            pndf_camera_reuses: self.ndf.pixel.reused,
            pndf_indirect_gathers: self.ndf.indirect.gathered,
            pndf_indirect_reuses: self.ndf.indirect.reused,
        }
    }
}

impl SurfaceMaterial {
    /// Whether this material integrates the pixel's footprint in closed form at the camera
    /// vertex (a footprint P-NDF): then every camera sample of a pixel that hits it shades the
    /// pixel's footprint at the pixel centre's interaction, and the samples differ only in the
    /// light and BSDF samples they draw (docs/glints.md, "Camera vertices").
    pub fn integrates_pixel_footprint(&self, settings: &RenderSettings) -> bool {
        matches!(self, SurfaceMaterial::Microstructure { .. }) && settings.glints.ndf == crate::settings::NdfMethod::Pndf
    }

    /// Whether this material reads the ray-differential footprint of its hits
    /// ([`SurfaceInteraction::has_differentials`] and what comes with it): a microstructure
    /// material under the P-NDF method. No other material looks at it.
    pub fn reads_footprint(&self, settings: &RenderSettings) -> bool {
        matches!(self, SurfaceMaterial::Microstructure { .. }) && settings.glints.ndf == crate::settings::NdfMethod::Pndf
    }

    /// The BSDF at `si` and, when the material's cosine terms use another normal than the BSDF's
    /// own (a microstructure's mixture normal), that normal. `film_offset` is the camera
    /// sample's offset from its pixel centre at the camera vertex, `None` after a bounce.
    pub fn bsdf(
        &self,
        si: &SurfaceInteraction,
        settings: &RenderSettings,
        ctx: &ShadingContext,
        film_offset: Option<Vec2>,
        scratch: &mut PixelScratch,
    ) -> (Bsdf, Option<Vec3>) {
        match self {
            SurfaceMaterial::Standard(m) => (m.bsdf(si, ctx), None),
            SurfaceMaterial::Microstructure { base, micro } => {
                micro.bsdf(base, si, &settings.glints, settings.filter.sigma(), film_offset, ctx, Some(&mut scratch.ndf))
            }
        }
    }
}

impl SurfaceMaterial {
    /// The Standard material under it (a microstructure material's base).
    pub fn standard(&self) -> &SceneMaterial {
        match self {
            SurfaceMaterial::Standard(m) | SurfaceMaterial::Microstructure { base: m, .. } => m,
        }
    }

    /// Cut-out opacity at `uv` ([`SceneMaterial::opacity_at`]).
    pub fn opacity(&self, uv: Vec2) -> f32 {
        self.standard().opacity_at(uv)
    }
}

/// The scene's materials by index, with a default for triangles whose index is out of range.
#[derive(Clone, Debug)]
pub struct MaterialTable {
    materials: Arc<[SurfaceMaterial]>,
    default: SurfaceMaterial,
}

impl MaterialTable {
    /// The scene's materials as Standard materials, their textures loaded once; returns the
    /// texture loader's warnings.
    pub fn load(scene: &Scene) -> (MaterialTable, Vec<String>) {
        let cache = TextureCache::new();
        let materials =
            scene.materials.iter().map(|m| SurfaceMaterial::Standard(SceneMaterial::new(m.clone(), &cache))).collect();
        let default = SurfaceMaterial::Standard(SceneMaterial::plain(Material::default()));
        (MaterialTable { materials, default }, cache.warnings())
    }

    /// The table with material `i` made a microstructure material wherever `micro[i]` is given
    /// ([`crate::microstructure::prepare()`]).
    pub fn with_microstructure(self, micro: &[Option<Arc<Microstructure>>]) -> MaterialTable {
        let materials = self
            .materials
            .iter()
            .enumerate()
            .map(|(i, m)| match (m, micro.get(i).and_then(Option::as_ref)) {
                (SurfaceMaterial::Standard(base), Some(micro)) => {
                    SurfaceMaterial::Microstructure { base: base.clone(), micro: Arc::clone(micro) }
                }
                _ => m.clone(),
            })
            .collect();
        MaterialTable { materials, default: self.default }
    }

    /// Material `index`, or the default material when there is none.
    #[inline]
    pub fn get(&self, index: u32) -> &SurfaceMaterial {
        self.materials.get(index as usize).unwrap_or(&self.default)
    }

    /// Whether any material reads ray-differential footprints
    /// ([`SurfaceMaterial::reads_footprint`]): without one, rays need no differentials.
    pub fn reads_footprints(&self, settings: &RenderSettings) -> bool {
        self.materials.iter().chain([&self.default]).any(|m| m.reads_footprint(settings))
    }

    /// Whether any material has cut-outs (an opacity map).
    pub fn has_cutouts(&self) -> bool {
        self.materials.iter().any(|m| m.standard().has_cutout())
    }

    /// The microstructure materials, in index order.
    pub fn microstructure(&self) -> impl Iterator<Item = &Microstructure> {
        self.materials.iter().filter_map(|m| match m {
            SurfaceMaterial::Microstructure { micro, .. } => Some(&**micro),
            SurfaceMaterial::Standard(_) => None,
        })
    }
}
