//! Running frames: a scene's materials are prepared once ([`PreparedScene::new`]: textures
//! loaded, microstructure mixtures found or baked for the footprints of one frame), then each
//! frame is posed ([`PreparedScene::pose`]) and path-traced ([`PreparedScene::render`]).
//! [`render_frame`] does all three for one frame.

use pnd_bake::cache::CacheOptions;

use crate::film::Film;
use crate::frame::FrameScene;
use crate::integrator::{Integrator, RenderStats};
use crate::material::MaterialTable;
use crate::microstructure::{MicroError, is_microstructure_map, prepare};
use crate::scene::Scene;
use crate::settings::RenderSettings;
use crate::sum::RgbSum;
use crate::tiles::{SampleRange, Tile};

/// A scene with its materials resolved, ready to render any of its frames.
#[derive(Debug)]
pub struct PreparedScene<'s> {
    pub scene: &'s Scene,
    pub materials: MaterialTable,
    /// Warnings of the texture loader (missing or unreadable maps).
    pub texture_warnings: Vec<String>,
    /// What was done for each microstructure material (the file used or baked, its levels, the
    /// footprints seen), and files that were not used.
    pub notes: Vec<String>,
}

impl<'s> PreparedScene<'s> {
    /// Loads the textures of `scene` and, when it has microstructure materials, finds or bakes
    /// their mixtures (into `cache`) for the footprints the camera sees at `frame` with
    /// `settings` (its resolution, pixel filter and level bias).
    pub fn new(scene: &'s Scene, frame: u32, settings: &RenderSettings, cache: &CacheOptions) -> Result<Self, MicroError> {
        let (mut materials, texture_warnings) = MaterialTable::load(scene);
        let mut notes = Vec::new();
        if scene.materials.iter().any(|m| m.bump_map.as_ref().is_some_and(is_microstructure_map)) {
            let fs = FrameScene::new(scene, frame, settings);
            let (micro, micro_notes) = prepare(scene, &fs, settings, cache)?;
            materials = materials.with_microstructure(&micro);
            notes = micro_notes;
        }
        Ok(PreparedScene { scene, materials, texture_warnings, notes })
    }

    /// Whether the scene has microstructure materials in use.
    pub fn has_microstructure(&self) -> bool {
        self.materials.microstructure().next().is_some()
    }

    /// The scene posed at `frame` for `settings`.
    pub fn pose(&self, frame: u32, settings: &RenderSettings) -> FrameScene {
        FrameScene::new(self.scene, frame, settings)
    }

    /// Path-traces the posed frame `fs`, calling `progress(pixels)` after each tile.
    pub fn render(&self, fs: &FrameScene, settings: &RenderSettings, progress: &(dyn Fn(u64) + Sync)) -> (Film, RenderStats) {
        Integrator::new(fs, &self.materials, settings).render(progress)
    }

    /// Path-traces samples `samples` of the rows of `tile` of the posed frame `fs`: the exact
    /// sums of their pixels, row by row, as [`RgbSum::to_digits`] (what a part stores).
    pub fn render_part(
        &self,
        fs: &FrameScene,
        settings: &RenderSettings,
        tile: Tile,
        samples: SampleRange,
        progress: &(dyn Fn(u64) + Sync),
    ) -> (Vec<[[u32; crate::sum::DIGITS]; 3]>, RenderStats) {
        let rows = tile.rows(settings.height);
        Integrator::new(fs, &self.materials, settings).render_rows(rows, samples, &RgbSum::to_digits, progress)
    }
}

/// Prepares `scene` for `settings` at `frame` (baking microstructure mixtures into `cache` when
/// needed), poses it and renders it. Returns the film, the counters and the preparation notes.
pub fn render_frame(
    scene: &Scene,
    frame: u32,
    settings: &RenderSettings,
    cache: &CacheOptions,
) -> Result<(Film, RenderStats, Vec<String>), MicroError> {
    let prepared = PreparedScene::new(scene, frame, settings, cache)?;
    let fs = prepared.pose(frame, settings);
    let (film, stats) = prepared.render(&fs, settings, &|_| {});
    Ok((film, stats, prepared.notes))
}
