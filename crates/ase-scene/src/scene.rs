//! The scene as plain data: what the ASE reader produces (and what a renderer consumes).
//!
//! Everything is in world space at frame 0 (ASE stores mesh vertices in world space); animated
//! nodes carry a [`Motion`] that maps their frame-0 pose to the pose at any frame.
//! Colours are linear RGB.

use std::path::PathBuf;

use glam::{Affine3A, Mat3, Vec2, Vec3};

/// A loaded scene.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    /// The file the scene was read from (texture paths are resolved relative to it).
    pub source: PathBuf,
    pub frames: FrameInfo,
    /// Radiance of rays that escape the scene (`*SCENE_BACKGROUND_STATIC`).
    pub background: Vec3,
    /// Flattened material list: multi/sub-object materials are expanded and triangles refer to
    /// the resolved entry.
    pub materials: Vec<Material>,
    pub meshes: Vec<Mesh>,
    pub lights: Vec<OmniLight>,
    /// The first camera of the file.
    pub camera: Option<Camera>,
    /// Non-fatal problems met while loading (unsupported light types, dropped UVs, missing
    /// textures), one line each, naming the file and line.
    pub warnings: Vec<String>,
}

/// Frame range and timing from `*SCENE`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameInfo {
    pub first: u32,
    pub last: u32,
    /// Frames per second (`*SCENE_FRAMESPEED`).
    pub speed: f32,
    pub ticks_per_frame: u32,
}

impl Default for FrameInfo {
    fn default() -> Self {
        FrameInfo { first: 0, last: 0, speed: 30.0, ticks_per_frame: 160 }
    }
}

/// A 3ds Max "Standard" material.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub name: String,
    pub diffuse: Vec3,
    pub specular: Vec3,
    /// `*MATERIAL_SHINE` in [0, 1] (glossiness).
    pub shine: f32,
    /// `*MATERIAL_SHINESTRENGTH` (specular level).
    pub shine_strength: f32,
    /// `*MATERIAL_TRANSPARENCY` in [0, 1].
    pub transparency: f32,
    pub diffuse_map: Option<TextureMap>,
    pub specular_map: Option<TextureMap>,
    pub shine_map: Option<TextureMap>,
    pub opacity_map: Option<TextureMap>,
    pub bump_map: Option<TextureMap>,
}

impl Default for Material {
    fn default() -> Self {
        Material {
            name: "default".into(),
            diffuse: Vec3::splat(0.5),
            specular: Vec3::ZERO,
            shine: 0.0,
            shine_strength: 0.0,
            transparency: 0.0,
            diffuse_map: None,
            specular_map: None,
            shine_map: None,
            opacity_map: None,
            bump_map: None,
        }
    }
}

/// A `*MAP_*` block with a `*BITMAP`.
#[derive(Clone, Debug, PartialEq)]
pub struct TextureMap {
    /// `*BITMAP` as written in the file.
    pub bitmap: String,
    /// The file it resolved to beside the scene, if any.
    pub path: Option<PathBuf>,
    /// `*MAP_AMOUNT`.
    pub amount: f32,
    pub uv: UvTransform,
}

/// `*UVW_U_OFFSET`, `*UVW_V_OFFSET`, `*UVW_U_TILING`, `*UVW_V_TILING`, `*UVW_ANGLE` (radians).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UvTransform {
    pub offset: Vec2,
    pub tiling: Vec2,
    pub angle: f32,
}

impl Default for UvTransform {
    fn default() -> Self {
        UvTransform { offset: Vec2::ZERO, tiling: Vec2::ONE, angle: 0.0 }
    }
}

impl UvTransform {
    /// 3ds Max's bitmap coordinate transform (`*UVW_U/V_OFFSET`, `*UVW_U/V_TILING`,
    /// `*UVW_ANGLE` in radians): about the tile centre (0.5, 0.5), rotate the coordinates by
    /// +angle (counter-clockwise with v up, so the image turns clockwise), scale by the tiling,
    /// and shift by minus the offset (a positive offset moves the image towards +u/+v).
    /// The rotation direction and pivot are checked against assimp's baked image
    /// `expected/UVTransform_ScaleUV2x_Rotate45.png` (render's `tests/ase_textures.rs`); the
    /// offset sign follows the 3ds Max UI and is not checked by an image (see docs/ase.md).
    pub fn apply(&self, uv: Vec2) -> Vec2 {
        let (s, c) = self.angle.sin_cos();
        let d = uv - Vec2::splat(0.5);
        let r = Vec2::new(c * d.x - s * d.y, s * d.x + c * d.y);
        r * self.tiling + Vec2::splat(0.5) - self.offset
    }
}

/// A triangle mesh in world space.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    pub name: String,
    pub positions: Vec<Vec3>,
    /// Texture coordinates referenced by [`Triangle::uv`] (ASE v points up the image).
    pub uvs: Vec<Vec2>,
    pub triangles: Vec<Triangle>,
    /// Per-corner world-space shading normals, parallel to `triangles` (from `*MESH_NORMALS`, else
    /// from smoothing groups). Empty means flat shading.
    pub normals: Vec<[Vec3; 3]>,
    pub motion: Option<Motion>,
}

/// One triangle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Triangle {
    /// Indices into [`Mesh::positions`].
    pub v: [u32; 3],
    /// Indices into [`Mesh::uvs`], when the mesh has texture faces for this triangle.
    pub uv: Option<[u32; 3]>,
    /// Index into [`Scene::materials`].
    pub material: u32,
}

/// An omni light (rendered as a spherical area light).
#[derive(Clone, Debug, PartialEq)]
pub struct OmniLight {
    pub name: String,
    pub position: Vec3,
    /// `*LIGHT_COLOR`.
    pub color: Vec3,
    /// `*LIGHT_INTENSITY`.
    pub intensity: f32,
    pub motion: Option<Motion>,
}

/// A pinhole camera.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    pub name: String,
    pub position: Vec3,
    /// Columns are the camera's local x (right), y (up) and z axes in world space; the camera
    /// looks along −z.
    pub orientation: Mat3,
    /// Horizontal field of view in radians (`*CAMERA_FOV`).
    pub fov_x: f32,
    pub motion: Option<Motion>,
}

/// A keyframe at a frame number (ticks already divided by ticks per frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Key<T> {
    pub frame: f32,
    pub value: T,
}

/// `*TM_ANIMATION` position and scale tracks, absolute values per key, interpolated linearly.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Motion {
    /// Node position and scale at frame 0 (from `*NODE_TM`), the pose the geometry is stored in.
    pub base_position: Vec3,
    pub base_scale: Vec3,
    pub position_keys: Vec<Key<Vec3>>,
    pub scale_keys: Vec<Key<Vec3>>,
}

impl Motion {
    /// The transform taking the stored (frame-0) pose to the pose at `frame`: scale about the
    /// node's pivot, then move the pivot.
    pub fn transform_at(&self, frame: f32) -> Affine3A {
        let pos = sample_keys(&self.position_keys, frame).unwrap_or(self.base_position);
        let scale = sample_keys(&self.scale_keys, frame).unwrap_or(self.base_scale);
        let rel = scale / self.base_scale.max(Vec3::splat(1e-20));
        Affine3A::from_translation(pos) * Affine3A::from_scale(rel) * Affine3A::from_translation(-self.base_position)
    }
}

/// Linear interpolation between keys sorted by frame; clamps outside the keyed range.
fn sample_keys(keys: &[Key<Vec3>], frame: f32) -> Option<Vec3> {
    let first = keys.first()?;
    if frame <= first.frame {
        return Some(first.value);
    }
    for w in keys.windows(2) {
        if frame <= w[1].frame {
            let span = w[1].frame - w[0].frame;
            let t = if span > 0.0 { (frame - w[0].frame) / span } else { 1.0 };
            return Some(w[0].value.lerp(w[1].value, t));
        }
    }
    keys.last().map(|k| k.value)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn motion_interpolates_position_linearly_and_clamps() {
        let m = Motion {
            base_position: Vec3::ZERO,
            base_scale: Vec3::ONE,
            position_keys: vec![Key { frame: 0.0, value: Vec3::ZERO }, Key { frame: 10.0, value: Vec3::new(10.0, 0.0, 0.0) }],
            scale_keys: vec![],
        };
        assert!((m.transform_at(5.0).transform_point3(Vec3::ZERO) - Vec3::new(5.0, 0.0, 0.0)).length() < 1e-6);
        assert!((m.transform_at(20.0).transform_point3(Vec3::ZERO) - Vec3::new(10.0, 0.0, 0.0)).length() < 1e-6);
    }

    #[test]
    fn uv_transform_identity_offset_tiling_and_rotation_about_the_centre() {
        let p = Vec2::new(0.8, 0.3);
        assert_eq!(UvTransform::default().apply(p), p);
        let t = UvTransform { offset: Vec2::new(0.1, 0.2), tiling: Vec2::new(2.0, 3.0), angle: 0.0 };
        assert!((t.apply(p) - Vec2::new(0.5 + 0.6 - 0.1, 0.5 - 0.6 - 0.2)).length() < 1e-6);
        let r = UvTransform { angle: std::f32::consts::FRAC_PI_2, ..UvTransform::default() };
        assert!((r.apply(Vec2::splat(0.5)) - Vec2::splat(0.5)).length() < 1e-6, "the centre is fixed");
        assert!((r.apply(Vec2::new(1.0, 0.5)) - Vec2::new(0.5, 1.0)).length() < 1e-6);
    }
}
