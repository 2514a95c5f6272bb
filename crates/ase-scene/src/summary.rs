//! A short description of a loaded scene (`render info SCENE.ase [--json]`).

use std::collections::BTreeSet;
use std::fmt;

use serde::Serialize;

use crate::scene::Scene;

/// Counts describing a scene.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SceneSummary {
    pub source: String,
    /// Meshes (non-empty `*GEOMOBJECT`s).
    pub objects: usize,
    pub triangles: usize,
    pub vertices: usize,
    /// Flattened materials (submaterials counted individually, default material included).
    pub materials: usize,
    /// Distinct `*BITMAP` values referenced by materials.
    pub textures: usize,
    /// How many of those were not found beside the scene.
    pub textures_missing: usize,
    pub cameras: usize,
    pub lights: usize,
    /// Frames in `*SCENE_FIRSTFRAME..=*SCENE_LASTFRAME`.
    pub frames: u32,
    pub first_frame: u32,
    pub last_frame: u32,
    pub animated_nodes: usize,
    pub warnings: Vec<String>,
}

/// Summarizes `scene`.
pub fn summary(scene: &Scene) -> SceneSummary {
    let mut all = BTreeSet::new();
    let mut missing = BTreeSet::new();
    for m in &scene.materials {
        for t in [&m.diffuse_map, &m.specular_map, &m.shine_map, &m.opacity_map, &m.bump_map].into_iter().flatten() {
            all.insert(t.bitmap.clone());
            if t.path.is_none() {
                missing.insert(t.bitmap.clone());
            }
        }
    }
    let animated = scene.meshes.iter().filter(|m| m.motion.is_some()).count()
        + scene.lights.iter().filter(|l| l.motion.is_some()).count()
        + scene.camera.iter().filter(|c| c.motion.is_some()).count();
    SceneSummary {
        source: scene.source.display().to_string(),
        objects: scene.meshes.len(),
        triangles: scene.meshes.iter().map(|m| m.triangles.len()).sum(),
        vertices: scene.meshes.iter().map(|m| m.positions.len()).sum(),
        materials: scene.materials.len(),
        textures: all.len(),
        textures_missing: missing.len(),
        cameras: usize::from(scene.camera.is_some()),
        lights: scene.lights.len(),
        frames: scene.frames.last.saturating_sub(scene.frames.first).saturating_add(1),
        first_frame: scene.frames.first,
        last_frame: scene.frames.last,
        animated_nodes: animated,
        warnings: scene.warnings.clone(),
    }
}

impl fmt::Display for SceneSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{}", self.source)?;
        writeln!(f, "  objects    {} ({} triangles, {} vertices)", self.objects, self.triangles, self.vertices)?;
        writeln!(f, "  materials  {}", self.materials)?;
        writeln!(f, "  textures   {} ({} missing)", self.textures, self.textures_missing)?;
        writeln!(f, "  cameras    {}", self.cameras)?;
        writeln!(f, "  lights     {}", self.lights)?;
        writeln!(
            f,
            "  frames     {} ({}..={}), {} animated node(s)",
            self.frames, self.first_frame, self.last_frame, self.animated_nodes
        )?;
        write!(f, "  warnings   {}", self.warnings.len())?;
        for w in &self.warnings {
            write!(f, "\n    {w}")?;
        }
        Ok(())
    }
}
