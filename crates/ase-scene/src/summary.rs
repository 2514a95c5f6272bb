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
    /// Every camera, in file order (`render --camera` takes a name or an index into this list).
    pub cameras: Vec<CameraSummary>,
    /// Every light, in file order.
    pub lights: Vec<LightSummary>,
    /// Frames in `*SCENE_FIRSTFRAME..=*SCENE_LASTFRAME`.
    pub frames: u32,
    pub first_frame: u32,
    pub last_frame: u32,
    pub animated_nodes: usize,
    pub warnings: Vec<String>,
}

/// A camera of the scene.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CameraSummary {
    pub name: String,
    /// Horizontal field of view in degrees.
    pub fov_degrees: f32,
    pub animated: bool,
}

/// A light of the scene.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LightSummary {
    pub name: String,
    /// [`crate::LightKind::label`]: "Omni", "Target Spot", "Free Spot", "Target Direct",
    /// "Free Direct" or "Skylight".
    #[serde(rename = "type")]
    pub kind: &'static str,
    /// `*LIGHT_USELIGHT`.
    pub enabled: bool,
    /// Colour × intensity.
    pub color: [f32; 3],
    pub animated: bool,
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
        + scene.cameras.iter().filter(|c| c.motion.is_some()).count();
    SceneSummary {
        source: scene.source.display().to_string(),
        objects: scene.meshes.len(),
        triangles: scene.meshes.iter().map(|m| m.triangles.len()).sum(),
        vertices: scene.meshes.iter().map(|m| m.positions.len()).sum(),
        materials: scene.materials.len(),
        textures: all.len(),
        textures_missing: missing.len(),
        cameras: scene
            .cameras
            .iter()
            .map(|c| CameraSummary { name: c.name.clone(), fov_degrees: c.fov_x.to_degrees(), animated: c.motion.is_some() })
            .collect(),
        lights: scene
            .lights
            .iter()
            .map(|l| LightSummary {
                name: l.name.clone(),
                kind: l.kind.label(),
                enabled: l.enabled,
                color: (l.color * l.intensity).to_array(),
                animated: l.motion.is_some(),
            })
            .collect(),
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
        write!(f, "  cameras    {}", self.cameras.len())?;
        for (i, c) in self.cameras.iter().enumerate() {
            let anim = if c.animated { ", animated" } else { "" };
            write!(f, "\n    [{i}] {} ({:.1}° wide{anim})", c.name, c.fov_degrees)?;
        }
        write!(f, "\n  lights     {}", self.lights.len())?;
        for l in &self.lights {
            let off = if l.enabled { "" } else { ", switched off" };
            let anim = if l.animated { ", animated" } else { "" };
            let [r, g, b] = l.color;
            write!(f, "\n    {} ({}, colour × intensity {r} {g} {b}{off}{anim})", l.name, l.kind)?;
        }
        writeln!(f)?;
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
