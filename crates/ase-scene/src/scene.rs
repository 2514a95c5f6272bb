//! The scene as plain data: what the ASE reader produces (and what a renderer consumes).
//!
//! Everything is in world space at frame 0 (ASE stores mesh vertices in world space); animated
//! nodes carry a [`Motion`] that maps their frame-0 pose to the pose at any frame.
//! Colours are linear RGB.

use std::path::PathBuf;

use glam::{Affine3A, Mat3, Quat, Vec2, Vec3};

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
    /// Every `*LIGHTOBJECT` of a known type, in file order (switched-off lights included, with
    /// [`Light::enabled`] false).
    pub lights: Vec<Light>,
    /// Every `*CAMERAOBJECT`, in file order.
    pub cameras: Vec<Camera>,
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

/// The kinds of `*LIGHTOBJECT` (3ds Max's standard lights, `*LIGHT_TYPE`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LightKind {
    /// `Omni`: a point light shining in all directions.
    Omni,
    /// `Target`: a spot light aimed at a target node.
    TargetSpot,
    /// `Free`: a spot light aimed along its local −Z.
    FreeSpot,
    /// `*LIGHT_TYPE` with no value: a directional light aimed at a target node.
    TargetDirect,
    /// `Directional`: a directional light along its local −Z.
    FreeDirect,
    /// A `Free` light whose hotspot and falloff are both written as 0 (a spot with an empty
    /// cone cannot emit): how 3ds Max's exporter writes a Skylight (anim2's `Sky01`). Read as a
    /// uniform sky of its colour × intensity.
    Sky,
}

impl LightKind {
    /// The name shown by `render info` ("Omni", "Target Spot", ...).
    pub fn label(self) -> &'static str {
        match self {
            LightKind::Omni => "Omni",
            LightKind::TargetSpot => "Target Spot",
            LightKind::FreeSpot => "Free Spot",
            LightKind::TargetDirect => "Target Direct",
            LightKind::FreeDirect => "Free Direct",
            LightKind::Sky => "Skylight",
        }
    }

    /// Spot lights (a cone of `hotspot`/`falloff` degrees).
    pub fn is_spot(self) -> bool {
        matches!(self, LightKind::TargetSpot | LightKind::FreeSpot)
    }

    /// Directional lights (parallel rays in a beam of `hotspot`/`falloff` diameter).
    pub fn is_directional(self) -> bool {
        matches!(self, LightKind::TargetDirect | LightKind::FreeDirect)
    }
}

/// A light as 3ds Max describes it. Emitted colour = `color` × `intensity` (`*LIGHT_COLOR` ×
/// `*LIGHT_INTENS`); how that becomes radiance is the renderer's choice (docs/rendering.md).
#[derive(Clone, Debug, PartialEq)]
pub struct Light {
    pub name: String,
    pub kind: LightKind,
    /// World position at the export frame (`*TM_ROW3`).
    pub position: Vec3,
    /// Unit world direction the light shines along: its local −Z (`−*TM_ROW2`, which for a
    /// targeted light points at the target). Unused by omni lights and skylights.
    pub direction: Vec3,
    /// `*LIGHT_COLOR`.
    pub color: Vec3,
    /// `*LIGHT_INTENS` (the multiplier).
    pub intensity: f32,
    /// `*LIGHT_HOTSPOT` and `*LIGHT_FALLOFF`: for spots the full cone angles in degrees (full
    /// intensity inside the hotspot, none outside the falloff); for directional lights the beam
    /// diameters in scene units; 0 for omni lights and skylights.
    pub hotspot: f32,
    pub falloff: f32,
    /// `*LIGHT_USELIGHT`: a switched-off light is kept (for `render info`) but emits nothing.
    pub enabled: bool,
    pub motion: Option<Motion>,
}

impl Light {
    /// A switched-on omni light without motion.
    pub fn omni(name: &str, position: Vec3, color: Vec3, intensity: f32) -> Light {
        Light {
            name: name.into(),
            kind: LightKind::Omni,
            position,
            direction: -Vec3::Z,
            color,
            intensity,
            hotspot: 0.0,
            falloff: 0.0,
            enabled: true,
            motion: None,
        }
    }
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

/// How the keys of a rotation track are interpolated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum RotationInterpolation {
    /// Spherical linear interpolation between neighbouring keys (`*CONTROL_ROT_TRACK` samples,
    /// `*CONTROL_ROT_LINEAR`).
    #[default]
    Linear,
    /// A Kochanek–Bartels spline on the unit quaternions (squad with tangents set by each
    /// key's tension, continuity and bias; `*CONTROL_ROT_TCB`, and `*CONTROL_ROT_BEZIER`, whose
    /// keys carry no tangents and are taken as smooth TCB keys with all three parameters 0).
    Tcb,
}

/// One rotation key: the node's absolute (parent-relative) orientation, after accumulating the
/// file's relative keys.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RotationKey {
    pub frame: f32,
    pub value: Quat,
    /// Tension, continuity and bias in [−1, 1] (0 = a Catmull–Rom-like spline) for
    /// [`RotationInterpolation::Tcb`].
    pub tcb: [f32; 3],
}

/// A rotation track.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RotationTrack {
    pub keys: Vec<RotationKey>,
    pub interpolation: RotationInterpolation,
}

/// One node of an animated hierarchy: its `*NODE_TM` at the export frame and its
/// `*TM_ANIMATION` tracks, which 3ds Max writes relative to the node's parent.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeMotion {
    pub name: String,
    /// The world transform at the export frame (`*NODE_TM`: column k = `*TM_ROWk`).
    pub node_tm: Affine3A,
    /// Parent-relative position keys, interpolated linearly (TCB and Bezier tangents ignored).
    pub position_keys: Vec<Key<Vec3>>,
    pub rotation: RotationTrack,
    /// Parent-relative scale keys, interpolated linearly (the scale axis is ignored).
    pub scale_keys: Vec<Key<Vec3>>,
}

impl NodeMotion {
    fn has_tracks(&self) -> bool {
        !(self.position_keys.is_empty() && self.rotation.keys.is_empty() && self.scale_keys.is_empty())
    }
}

/// The animation of a node: its own tracks and those of its ancestors.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Motion {
    /// The node first, then its parent, up to a root.
    pub chain: Vec<NodeMotion>,
    /// The file's axes to the scene's: the identity, or for exporters that write y up (AC3D)
    /// the quarter turn to 3ds Max's z up (`*NODE_TM`s and tracks stay in the file's axes).
    pub file_to_world: Option<Affine3A>,
}

impl Motion {
    /// The transform taking the stored (export-frame) pose to the pose at `frame`:
    /// W(frame) · W₀⁻¹, where W₀ is the node's `*NODE_TM` and W(frame) = W_parent(frame) · L(frame)
    /// with the local transform L = translation · rotation · scale from the node's tracks at
    /// `frame` (a missing track keeps that part of the export-frame local transform
    /// `NODE_TM_parent⁻¹ · NODE_TM`). The identity if a transform cannot be inverted.
    pub fn transform_at(&self, frame: f32) -> Affine3A {
        let Some(node) = self.chain.first() else { return Affine3A::IDENTITY };
        let mut world = Affine3A::IDENTITY;
        for (k, n) in self.chain.iter().enumerate().rev() {
            let parent_tm = self.chain.get(k + 1).map_or(Affine3A::IDENTITY, |p| p.node_tm);
            let static_local = invert(parent_tm).map_or(n.node_tm, |inv| inv * n.node_tm);
            let local = if n.has_tracks() {
                let (s0, r0, t0) = static_local.to_scale_rotation_translation();
                let t = sample_keys(&n.position_keys, frame).unwrap_or(t0);
                let r = sample_rotation(&n.rotation, frame).unwrap_or(r0);
                let s = sample_keys(&n.scale_keys, frame).unwrap_or(s0);
                Affine3A::from_scale_rotation_translation(s, r, t)
            } else {
                static_local
            };
            world *= local;
        }
        let mut out = invert(node.node_tm).map_or(Affine3A::IDENTITY, |inv| world * inv);
        if let Some(c) = self.file_to_world {
            out = c * out * c.inverse();
        }
        if out.is_finite() { out } else { Affine3A::IDENTITY }
    }
}

/// The inverse of `m`, if it has one that is finite.
fn invert(m: Affine3A) -> Option<Affine3A> {
    let det = m.matrix3.determinant();
    let scale = m.matrix3.x_axis.length() * m.matrix3.y_axis.length() * m.matrix3.z_axis.length();
    if det.is_nan() || det.abs() <= 1e-12 * scale.max(1e-30) {
        return None;
    }
    let inv = m.inverse();
    inv.is_finite().then_some(inv)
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

/// The unit quaternion's logarithm as a vector (axis × half angle), for `q.w ≥ 0`.
fn quat_log(q: Quat) -> Vec3 {
    let q = if q.w < 0.0 { -q } else { q };
    let v = Vec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s < 1e-9 { v } else { v * (s.atan2(q.w) / s) }
}

fn quat_exp(v: Vec3) -> Quat {
    let a = v.length();
    if a < 1e-9 {
        return Quat::from_xyzw(v.x, v.y, v.z, 1.0).normalize();
    }
    let s = a.sin() / a;
    Quat::from_xyzw(v.x * s, v.y * s, v.z * s, a.cos())
}

/// The orientation of a rotation track at `frame` (clamped to the keyed range).
pub fn sample_rotation(track: &RotationTrack, frame: f32) -> Option<Quat> {
    let keys = &track.keys;
    let first = keys.first()?;
    if frame <= first.frame || keys.len() == 1 {
        return Some(first.value);
    }
    let Some(i) = keys.windows(2).position(|w| frame <= w[1].frame) else {
        return keys.last().map(|k| k.value);
    };
    let (k0, k1) = (&keys[i], &keys[i + 1]);
    let span = k1.frame - k0.frame;
    let u = if span > 0.0 { ((frame - k0.frame) / span).clamp(0.0, 1.0) } else { 1.0 };
    let q0 = k0.value;
    let q1 = if q0.dot(k1.value) < 0.0 { -k1.value } else { k1.value };
    let q = match track.interpolation {
        RotationInterpolation::Linear => q0.slerp(q1, u),
        RotationInterpolation::Tcb => {
            let a = tcb_control(keys, i, true);
            let b = tcb_control(keys, i + 1, false);
            let b = if q0.dot(b) < 0.0 { -b } else { b };
            let a = if q0.dot(a) < 0.0 { -a } else { a };
            q0.slerp(q1, u).slerp(a.slerp(b, u), 2.0 * u * (1.0 - u))
        }
    };
    Some(q.normalize())
}

/// The inner squad control point of key `i` of a Kochanek–Bartels quaternion spline (Dam, Koch
/// & Lillholm 1998, sec. 6.2): with g₁ = log(q_{i−1}⁻¹ q_i) and g₂ = log(q_i⁻¹ q_{i+1}) (g₁ = g₂
/// at the ends), the outgoing tangent T = ((1−t)(1+c)(1+b)g₁ + (1−t)(1−c)(1−b)g₂)/2 gives
/// a_i = q_i exp((T − g₂)/2), the incoming one T' = ((1−t)(1−c)(1+b)g₁ + (1−t)(1+c)(1−b)g₂)/2
/// gives b_i = q_i exp((g₁ − T')/2). With t = c = b = 0 both are squad's
/// q_i exp((g₁ − g₂)/4).
fn tcb_control(keys: &[RotationKey], i: usize, outgoing: bool) -> Quat {
    let q = keys[i].value;
    let near = |j: usize| {
        let p = keys[j].value;
        if q.dot(p) < 0.0 { -p } else { p }
    };
    let g_next = (i + 1 < keys.len()).then(|| quat_log(q.inverse() * near(i + 1)));
    let g_prev = (i > 0).then(|| quat_log(near(i - 1).inverse() * q));
    let (g1, g2) = match (g_prev, g_next) {
        (Some(a), Some(b)) => (a, b),
        (Some(a), None) => (a, a),
        (None, Some(b)) => (b, b),
        (None, None) => return q,
    };
    let [t, c, b] = keys[i].tcb.map(|x| if x.is_finite() { x.clamp(-1.0, 1.0) } else { 0.0 });
    if outgoing {
        let tan = 0.5 * ((1.0 - t) * (1.0 + c) * (1.0 + b) * g1 + (1.0 - t) * (1.0 - c) * (1.0 - b) * g2);
        q * quat_exp(0.5 * (tan - g2))
    } else {
        let tan = 0.5 * ((1.0 - t) * (1.0 - c) * (1.0 + b) * g1 + (1.0 - t) * (1.0 + c) * (1.0 - b) * g2);
        q * quat_exp(0.5 * (g1 - tan))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(tm: Affine3A) -> NodeMotion {
        NodeMotion {
            name: "n".into(),
            node_tm: tm,
            position_keys: vec![],
            rotation: RotationTrack::default(),
            scale_keys: vec![],
        }
    }

    #[test]
    fn motion_interpolates_position_linearly_and_clamps() {
        let mut n = node(Affine3A::IDENTITY);
        n.position_keys = vec![Key { frame: 0.0, value: Vec3::ZERO }, Key { frame: 10.0, value: Vec3::new(10.0, 0.0, 0.0) }];
        let m = Motion { chain: vec![n], file_to_world: None };
        assert!((m.transform_at(5.0).transform_point3(Vec3::ZERO) - Vec3::new(5.0, 0.0, 0.0)).length() < 1e-6);
        assert!((m.transform_at(20.0).transform_point3(Vec3::ZERO) - Vec3::new(10.0, 0.0, 0.0)).length() < 1e-6);
    }

    #[test]
    fn rotation_keys_slerp_and_tcb_splines_pass_through_their_keys() {
        let rot = |deg: f32| Quat::from_rotation_z(deg.to_radians());
        let keys: Vec<RotationKey> = [0.0f32, 90.0, 180.0, 200.0]
            .iter()
            .enumerate()
            .map(|(i, &d)| RotationKey { frame: 10.0 * i as f32, value: rot(d), tcb: [0.0; 3] })
            .collect();
        let linear = RotationTrack { keys: keys.clone(), interpolation: RotationInterpolation::Linear };
        let half = sample_rotation(&linear, 5.0).unwrap();
        assert!(half.angle_between(rot(45.0)) < 1e-5, "slerp half way");
        let tcb = RotationTrack { keys, interpolation: RotationInterpolation::Tcb };
        for (i, d) in [0.0f32, 90.0, 180.0, 200.0].iter().enumerate() {
            assert!(sample_rotation(&tcb, 10.0 * i as f32).unwrap().angle_between(rot(*d)) < 1e-4);
        }
        // Rotations about one axis stay about that axis, monotonic in time.
        let mut last = -1.0;
        for f in 0..=30 {
            let q = sample_rotation(&tcb, f as f32).unwrap();
            let (axis, angle) = q.to_axis_angle();
            let angle = if axis.z < 0.0 { -angle } else { angle };
            assert!(angle >= last - 1e-5, "frame {f}: {angle} after {last}");
            last = angle;
        }
        // A child of a rotating parent: the parent's rotation carries the child's offset round.
        let mut parent = node(Affine3A::IDENTITY);
        parent.rotation = RotationTrack {
            keys: vec![
                RotationKey { frame: 0.0, value: Quat::IDENTITY, tcb: [0.0; 3] },
                RotationKey { frame: 10.0, value: rot(90.0), tcb: [0.0; 3] },
            ],
            interpolation: RotationInterpolation::Linear,
        };
        let child = node(Affine3A::from_translation(Vec3::X));
        let m = Motion { chain: vec![child, parent], file_to_world: None };
        let p = m.transform_at(10.0).transform_point3(Vec3::new(2.0, 0.0, 0.0));
        assert!((p - Vec3::new(0.0, 2.0, 0.0)).length() < 1e-5, "{p}");
        assert!((m.transform_at(0.0).transform_point3(Vec3::ONE) - Vec3::ONE).length() < 1e-6);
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
