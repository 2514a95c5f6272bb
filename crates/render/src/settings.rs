//! Everything that controls a render, as plain data: the image and sampling settings, the light
//! transport strategy, and the settings of microstructure materials grouped apart
//! ([`GlintSettings`]). The command line resolves its flags into these.

use glam::Vec3;

use crate::filter::PixelFilter;
use crate::light::Environment;
use crate::sampler::PixelPattern;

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
    /// scene's bounding box; `Some(0)` = true point lights (delta lights).
    pub light_radius: Option<f32>,
    /// Environment, background and default light.
    pub lighting: Lighting,
    /// Which camera renders (`--camera`).
    pub camera: CameraChoice,
    pub ior: f32,
    /// Clamp each sample's radiance to this maximum channel value (biased; off by default).
    pub clamp: Option<f32>,
    pub seed: u64,
    /// Side of the square image tiles scheduled on the thread pool.
    pub tile_size: u32,
    /// Reconstruction filter of the camera samples (and the pixel footprint of microstructure
    /// materials).
    pub filter: PixelFilter,
    /// How microstructure materials are shaded.
    pub glints: GlintSettings,
}

/// The light a frame gets besides its scene's lights (docs/rendering.md, "Lights").
#[derive(Clone, Debug, PartialEq)]
pub struct Lighting {
    /// The environment (`--env`), replacing the scene's background colour as light from
    /// infinitely far away; `None` = a uniform environment of `*SCENE_BACKGROUND_STATIC`.
    pub environment: Option<Environment>,
    /// What camera rays that escape see (`--background`); `None` = the environment (under the
    /// default light, the scene's background colour).
    pub background: Option<Vec3>,
    /// A scene without lights (none of a known type, switched on or off) gets the default light
    /// (`frame::DEFAULT_KEY` and `frame::DEFAULT_FILL`) unless an environment is given
    /// (`--no-default-light` turns it off).
    pub default_light: bool,
}

impl Default for Lighting {
    fn default() -> Self {
        Lighting { environment: None, background: None, default_light: true }
    }
}

/// Which camera a frame is seen from (`--camera NAME|INDEX|auto`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum CameraChoice {
    /// The scene's first camera, or the automatic framing when it has none.
    #[default]
    First,
    /// The scene camera with this index (in file order).
    Index(usize),
    /// The automatic three-quarter framing of the scene's bounds
    /// ([`crate::camera::PinholeCamera::three_quarter_view`]).
    Auto,
}

/// The settings of microstructure materials (glints); other materials ignore them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GlintSettings {
    /// Specular model (`--ndf`).
    pub ndf: NdfMethod,
    /// Normal of the cosine terms (`--shading-normal`).
    pub shading_normal: ShadingNormal,
    /// Octaves added to pnd-query's level choice for P-NDF queries (`--pndf-level-bias`;
    /// positive = coarser levels, fewer elements per query).
    pub level_bias: f32,
    /// The automatic level choice reads no level whose measured error exceeds this
    /// (`--pndf-max-error`; pnd-query's `QueryOptions::max_error`).
    pub max_error: f32,
    /// The camera samples of a pixel share one P-NDF candidate list when their footprints match
    /// (`--no-pndf-pixel-reuse` turns it off).
    pub pixel_reuse: bool,
    /// Small sphere lights' specular light at P-NDF vertices in closed form
    /// (`--no-pndf-sphere-closed-form` samples them instead).
    pub sphere_closed_form: bool,
}

impl Default for GlintSettings {
    fn default() -> Self {
        GlintSettings {
            ndf: NdfMethod::Pndf,
            shading_normal: ShadingNormal::Geometric,
            level_bias: 0.0,
            max_error: pnd_query::DEFAULT_MAX_ERROR,
            pixel_reuse: true,
            sphere_closed_form: true,
        }
    }
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 640,
            height: 480,
            spp: 16,
            pattern: PixelPattern::Stratified,
            max_depth: 8,
            direct_only: false,
            strategy: Strategy::Mis,
            light_radius: None,
            lighting: Lighting::default(),
            camera: CameraChoice::First,
            ior: 1.5,
            clamp: None,
            seed: 0,
            tile_size: 16,
            filter: PixelFilter::Box,
            glints: GlintSettings::default(),
        }
    }
}

/// Which specular model a microstructure material uses (`--ndf`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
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
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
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
