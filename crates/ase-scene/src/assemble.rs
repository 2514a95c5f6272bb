//! Turning the parser's raw records into a [`Scene`]: material flattening, mesh validation,
//! normals, cameras, lights and motion.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use glam::{Affine3A, Mat3, Quat, Vec3};

use crate::error::{AseError, ErrorKind};
use crate::normals::{self, NormalSpace};
use crate::parser::{NodeTm, RawCamera, RawGeom, RawLight, RawMap, RawMaterial, RawNode, RawScene};
use crate::paths;
use crate::scene::{
    Camera, Key, Light, LightKind, Material, Mesh, Motion, NodeMotion, RotationInterpolation, RotationKey, RotationTrack, Scene,
    TextureMap, Triangle,
};

/// Field of view used when a camera has no `*CAMERA_FOV` (3ds Max's default, 45°).
const DEFAULT_FOV: f32 = std::f32::consts::FRAC_PI_4;

/// How a `*MATERIAL_REF` index maps to flattened materials.
#[derive(Clone, Copy, Debug)]
struct MaterialSlot {
    first: u32,
    /// Number of submaterials for a Multi/Sub-Object material, 0 for a plain one.
    subs: u32,
}

/// Deepest `*NODE_PARENT` chain followed (MotionCaptureROM's biped is 30 links deep).
const MAX_HIERARCHY_DEPTH: usize = 256;

/// A node of the hierarchy, as the motion of its descendants needs it.
struct HierarchyNode {
    parent: Option<String>,
    motion: NodeMotion,
    line: u32,
}

struct Assembler<'a> {
    file: &'a Path,
    dir: &'a Path,
    warnings: Vec<String>,
    ticks_per_frame: f32,
    /// Every named node (meshes, helpers, lights, cameras), first of each name.
    nodes: HashMap<String, HierarchyNode>,
    /// The file is written with y up (AC3D): positions, normals and transforms are turned to z up.
    y_up: bool,
}

/// AC3D's y-up axes to 3ds Max's z-up ones: (x, y, z) → (x, −z, y), a quarter turn about x.
fn y_up_to_z_up(v: Vec3) -> Vec3 {
    Vec3::new(v.x, -v.z, v.y)
}

pub fn assemble(raw: RawScene, file: &Path) -> Result<Scene, AseError> {
    let dir = file.parent().unwrap_or(Path::new(""));
    let ticks_per_frame = raw.frames.ticks_per_frame as f32;
    // AC3D's exporter writes its own y-up coordinates (the Rifle files stand on end otherwise).
    let y_up = raw.comments.iter().any(|c| c.contains("AC3D"));
    let mut a = Assembler { file, dir, warnings: raw.warnings, ticks_per_frame, nodes: HashMap::new(), y_up };
    let all_nodes = raw
        .geoms
        .iter()
        .map(|g| &g.node)
        .chain(&raw.helpers)
        .chain(raw.lights.iter().map(|l| &l.node))
        .chain(raw.cameras.iter().map(|c| &c.node));
    for node in all_nodes {
        if !node.name.is_empty() && !a.nodes.contains_key(&node.name) {
            let motion = a.node_motion(node);
            a.nodes.insert(node.name.clone(), HierarchyNode { parent: node.parent.clone(), motion, line: node.line });
        }
    }
    let mut materials = Vec::new();
    let mut slots: BTreeMap<u32, MaterialSlot> = BTreeMap::new();
    for (&i, m) in &raw.materials {
        let first = materials.len() as u32;
        if m.subs.is_empty() {
            materials.push(a.material(m));
            slots.insert(i, MaterialSlot { first, subs: 0 });
        } else {
            for sub in m.subs.values() {
                let leaf = a.leaf(sub);
                materials.push(a.material(leaf));
            }
            slots.insert(i, MaterialSlot { first, subs: m.subs.len() as u32 });
        }
    }
    let mut default_material: Option<u32> = None;
    let mut meshes = Vec::new();
    for g in raw.geoms {
        let slot = match g.material_ref {
            Some((i, line)) => match slots.get(&i) {
                Some(s) => Some(*s),
                None => {
                    a.warn(
                        line,
                        format_args!("*MATERIAL_REF {i} of '{}' names no material; using the default material", g.node.name),
                    );
                    None
                }
            },
            None => None,
        };
        let slot = slot.unwrap_or_else(|| {
            let d = *default_material.get_or_insert_with(|| {
                materials.push(Material::default());
                materials.len() as u32 - 1
            });
            MaterialSlot { first: d, subs: 0 }
        });
        if let Some(m) = a.mesh(g, slot)? {
            meshes.push(m);
        }
    }
    let lights = raw.lights.into_iter().filter_map(|l| a.light(l)).collect();
    let cameras = raw.cameras.into_iter().map(|c| a.camera(c)).collect();
    // A problem of a shared ancestor is met once per descendant: report it once.
    let mut seen = std::collections::HashSet::new();
    a.warnings.retain(|w| seen.insert(w.clone()));
    Ok(Scene {
        source: file.to_path_buf(),
        frames: raw.frames,
        background: raw.background,
        materials,
        meshes,
        lights,
        cameras,
        warnings: a.warnings,
    })
}

impl Assembler<'_> {
    fn warn(&mut self, line: u32, message: impl std::fmt::Display) {
        self.warnings.push(format!("{}:{line}: {message}", self.file.display()));
    }

    /// A nested Multi/Sub-Object submaterial is reduced to its first leaf: MTLIDs select one level.
    fn leaf<'m>(&mut self, m: &'m RawMaterial) -> &'m RawMaterial {
        let mut m = m;
        while let Some(first) = m.subs.values().next() {
            self.warn(
                m.line,
                format_args!("nested multi/sub-object material '{}': using its first submaterial", m.material.name),
            );
            m = first;
        }
        m
    }

    fn material(&mut self, m: &RawMaterial) -> Material {
        let mut out = m.material.clone();
        out.diffuse_map = m.diffuse_map.as_ref().and_then(|x| self.map(x));
        out.specular_map = m.specular_map.as_ref().and_then(|x| self.map(x));
        out.shine_map = m.shine_map.as_ref().and_then(|x| self.map(x));
        out.opacity_map = m.opacity_map.as_ref().and_then(|x| self.map(x));
        out.bump_map = m.bump_map.as_ref().and_then(|x| self.map(x));
        out
    }

    /// A map's bitmap: its own `*BITMAP`, else (compound maps such as "Normal Bump") the first
    /// `*MAP_GENERIC` child that has one.
    fn map(&mut self, m: &RawMap) -> Option<TextureMap> {
        let own = m.bitmap.as_deref().filter(|b| !paths::is_no_bitmap(b));
        let Some(bitmap) = own else {
            return m.generics.iter().find_map(|g| self.map(g));
        };
        let path = paths::resolve(bitmap, self.dir);
        if path.is_none() {
            self.warn(m.line, format_args!("texture \"{bitmap}\" not found beside the scene; the renderer uses a neutral value"));
        }
        Some(TextureMap { bitmap: bitmap.to_string(), path, amount: m.amount, uv: m.uv })
    }

    fn mesh(&mut self, g: RawGeom, slot: MaterialSlot) -> Result<Option<Mesh>, AseError> {
        let name = g.node.name.clone();
        let Some(mut raw) = g.mesh else {
            return Ok(None);
        };
        if self.y_up {
            for p in &mut raw.positions {
                *p = y_up_to_z_up(*p);
            }
            for n in &mut raw.normals {
                n.map_vector(y_up_to_z_up);
            }
        }
        if raw.faces.is_empty() {
            return Ok(None);
        }
        let n_v = raw.positions.len() as u64;
        for (i, f) in raw.faces.iter().enumerate() {
            if let Some(k) = (0..3).find(|&k| f.v[k] >= n_v) {
                return Err(AseError::Parse {
                    file: self.file.to_path_buf(),
                    line: f.at[k].0,
                    column: f.at[k].1,
                    kind: ErrorKind::FaceIndexOutOfRange { face: i as u32, vertex: f.v[k], count: n_v },
                });
            }
        }
        // Every index is below the vertex count now, which a file within the size limit keeps far
        // below 2^32.
        let faces: Vec<[u32; 3]> = raw.faces.iter().map(|f| f.v.map(|v| v as u32)).collect();
        let n_uv = raw.uvs.len() as u32;
        let mut uv_ok = true;
        if let Some((_, line)) = raw.tfaces.iter().flatten().find(|(t, _)| t.iter().any(|&i| i >= n_uv)) {
            self.warn(
                *line,
                format_args!(
                    "texture face indices of '{name}' point past its {n_uv} texture vertices; the mesh's UVs are dropped"
                ),
            );
            uv_ok = false;
        }
        let triangles = raw
            .faces
            .iter()
            .enumerate()
            .zip(&faces)
            .map(|((i, f), v)| Triangle {
                v: *v,
                uv: if uv_ok { raw.tfaces.get(i).copied().flatten().map(|(t, _)| t) } else { None },
                material: if slot.subs == 0 { slot.first } else { slot.first + f.mtlid % slot.subs },
            })
            .collect();
        let tm = self.node_tm(&g.node);
        let rows = [tm.rows[0], tm.rows[1], tm.rows[2]];
        let groups: Vec<u32> = raw.faces.iter().map(|f| f.smoothing).collect();
        let file_normals = normals::file_corner_normals(&raw.normals, &faces, raw.positions.len());
        if file_normals.is_none() && !raw.normals.is_empty() {
            self.warn(
                g.node.line,
                format_args!("*MESH_NORMALS of '{name}' do not cover every face corner; rebuilt from smoothing groups"),
            );
        }
        let normals = match file_normals {
            Some(corners) => {
                let (space, as_is, rotated) = normals::detect_space(&raw.positions, &faces, &corners, &rows);
                if space == NormalSpace::Unreliable {
                    self.warn(
                        g.node.line,
                        format_args!(
                            "normals of '{name}' agree with its geometry neither as written (mean cosine {as_is:.2}) nor rotated by \
                             *NODE_TM ({rotated:.2}); rebuilt from smoothing groups"
                        ),
                    );
                    normals::smoothing_group_normals(&raw.positions, &faces, &groups)
                } else {
                    normals::world_corner_normals(&raw.positions, &faces, &corners, space, &rows)
                }
            }
            None if groups.iter().all(|&s| s == 0) => Vec::new(),
            None => normals::smoothing_group_normals(&raw.positions, &faces, &groups),
        };
        let motion = self.motion(&g.node);
        Ok(Some(Mesh {
            name,
            positions: raw.positions,
            uvs: if uv_ok { raw.uvs } else { Vec::new() },
            triangles,
            normals,
            motion,
        }))
    }

    /// A light of a known `*LIGHT_TYPE` (an unknown one is skipped with a warning). Its
    /// direction is local −Z of `*NODE_TM`; spots without `*LIGHT_HOTSPOT`/`*LIGHT_FALLOFF`
    /// get 3ds Max's defaults (43°, 45°).
    fn light(&mut self, l: RawLight) -> Option<Light> {
        let name = l.node.name.clone();
        let kind = match l.kind.to_ascii_lowercase().as_str() {
            "omni" => LightKind::Omni,
            "target" => LightKind::TargetSpot,
            "free" if l.hotspot == Some(0.0) && l.falloff == Some(0.0) => LightKind::Sky,
            "free" => LightKind::FreeSpot,
            "directional" => LightKind::FreeDirect,
            // A Target Direct light writes `*LIGHT_TYPE` with no value (3ds Max SDK sample).
            "" => LightKind::TargetDirect,
            _ => {
                let line = if l.kind_line > 0 { l.kind_line } else { l.node.line };
                self.warn(line, format_args!("light '{name}' has the unknown *LIGHT_TYPE '{}'; skipped", l.kind));
                return None;
            }
        };
        let tm = self.node_tm(&l.node);
        let direction = match orthonormal_frame(tm.rows[0], tm.rows[1], tm.rows[2]) {
            Some(m) => -m.z_axis,
            None => {
                self.warn(l.node.line, format_args!("light '{name}' has a degenerate *NODE_TM; it shines along −z"));
                -Vec3::Z
            }
        };
        let (hotspot, falloff) = match kind {
            LightKind::Omni | LightKind::Sky => (0.0, 0.0),
            _ => (l.hotspot.unwrap_or(43.0), l.falloff.unwrap_or(45.0)),
        };
        let motion = self.motion(&l.node);
        Some(Light {
            name,
            kind,
            position: tm.rows[3],
            direction,
            color: l.color,
            intensity: l.intensity,
            hotspot,
            falloff,
            enabled: l.enabled,
            motion,
        })
    }

    /// The camera frame from `*NODE_TM`: the rows are the images of the local axes; the camera
    /// looks along local −Z with local +Y up (3ds Max). The rows are orthonormalized (Gram–Schmidt
    /// from Z, then Y) into a right-handed frame; nothing is inverted, so a singular TM falls
    /// back to the remaining axes or to the identity with a warning.
    fn camera(&mut self, c: RawCamera) -> Camera {
        let name = c.node.name.clone();
        let tm = self.node_tm(&c.node);
        let orientation = match orthonormal_frame(tm.rows[0], tm.rows[1], tm.rows[2]) {
            Some(m) => m,
            None => {
                self.warn(c.node.line, format_args!("camera '{name}' has a degenerate *NODE_TM; using the identity orientation"));
                Mat3::IDENTITY
            }
        };
        let fov_x = match c.fov {
            Some(f) if f > 0.0 && f < std::f32::consts::PI => f,
            other => {
                self.warn(c.node.line, format_args!("camera '{name}' has no usable *CAMERA_FOV ({other:?}); using 45°"));
                DEFAULT_FOV
            }
        };
        let motion = self.motion(&c.node);
        Camera { name, position: tm.rows[3], orientation, fov_x, motion }
    }

    /// A node's `*NODE_TM` in the scene's axes (the identity when it has none).
    fn node_tm(&self, node: &RawNode) -> NodeTm {
        let mut tm = node.tm.clone().unwrap_or_default();
        if self.y_up {
            tm.rows = tm.rows.map(y_up_to_z_up);
        }
        tm
    }

    /// A node's `*NODE_TM` (in the file's axes) and tracks in frames. A track counts only with more than one key
    /// (3ds Max writes one-key tracks for static nodes). Rotation keys are relative to the
    /// previous key (the first to the identity) and are accumulated into absolute orientations:
    /// q_k = Δq_k · q_(k−1), where 3ds Max's axis-angle (a, θ) is the rotation by −θ about a
    /// (Max's handedness; checked on TargetCameraAnim.ase, whose rotation track keeps the camera
    /// aimed at its animated target within 0.2°).
    fn node_motion(&mut self, node: &RawNode) -> NodeMotion {
        let tm = node.tm.clone().unwrap_or_default();
        let node_tm = Affine3A::from_cols(tm.rows[0].into(), tm.rows[1].into(), tm.rows[2].into(), tm.rows[3].into());
        let tpf = self.ticks_per_frame;
        let to_frames = |keys: &[(f32, Vec3)]| -> Vec<Key<Vec3>> {
            if keys.len() < 2 {
                return Vec::new();
            }
            let mut k: Vec<Key<Vec3>> = keys.iter().map(|&(t, v)| Key { frame: t / tpf, value: v }).collect();
            k.sort_by(|a, b| a.frame.total_cmp(&b.frame));
            k
        };
        let Some(anim) = &node.animation else {
            return NodeMotion {
                name: node.name.clone(),
                node_tm,
                position_keys: Vec::new(),
                rotation: RotationTrack::default(),
                scale_keys: Vec::new(),
            };
        };
        let mut rotation = RotationTrack {
            keys: Vec::new(),
            interpolation: if anim.rotation_smooth { RotationInterpolation::Tcb } else { RotationInterpolation::Linear },
        };
        if anim.rotation.len() > 1 {
            let mut sorted = anim.rotation.clone();
            sorted.sort_by(|a, b| a.time.total_cmp(&b.time));
            let mut q = Quat::IDENTITY;
            for k in &sorted {
                let delta = k.axis.try_normalize().map_or(Quat::IDENTITY, |axis| Quat::from_axis_angle(axis, -k.angle));
                q = (delta * q).normalize();
                rotation.keys.push(RotationKey { frame: k.time / tpf, value: q, tcb: k.tcb });
            }
        }
        NodeMotion {
            name: node.name.clone(),
            node_tm,
            position_keys: to_frames(&anim.position),
            rotation,
            scale_keys: to_frames(&anim.scale),
        }
    }

    /// The motion of `node`: its tracks and its ancestors' (`*NODE_PARENT`, resolved by name);
    /// `None` when nothing in the chain is animated. An unknown parent ends the chain with a
    /// warning, as does a cycle.
    fn motion(&mut self, node: &RawNode) -> Option<Motion> {
        let mut chain = vec![self.node_motion(node)];
        let mut parent = node.parent.clone();
        let mut line = node.line;
        let mut problem = None;
        while let Some(p) = parent.take() {
            if chain.len() > MAX_HIERARCHY_DEPTH || chain.iter().any(|n| n.name == p) {
                problem = Some((line, format!("the *NODE_PARENT chain of '{}' loops or is too deep; cut at '{p}'", node.name)));
                break;
            }
            match self.nodes.get(&p) {
                Some(h) => {
                    chain.push(h.motion.clone());
                    parent = h.parent.clone();
                    line = h.line;
                }
                None => problem = Some((line, format!("*NODE_PARENT '{p}' is not in the file; its child is animated as a root"))),
            }
        }
        if !chain.iter().any(|n| !n.position_keys.is_empty() || !n.rotation.keys.is_empty() || !n.scale_keys.is_empty()) {
            return None;
        }
        if let Some((line, message)) = problem {
            self.warn(line, message);
        }
        if chain[0].node_tm.matrix3.determinant().abs() < 1e-12 {
            self.warn(node.line, format_args!("animated node '{}' has a singular *NODE_TM; its animation is ignored", node.name));
            return None;
        }
        let file_to_world = self.y_up.then(|| Affine3A::from_mat3(Mat3::from_cols(Vec3::X, Vec3::Z, -Vec3::Y)));
        Some(Motion { chain, file_to_world })
    }
}

/// Right-handed orthonormal frame (columns x, y, z) closest to the given axis images, built
/// from z first (the view axis), then y (up); `None` if the axes are too degenerate.
pub fn orthonormal_frame(x: Vec3, y: Vec3, z: Vec3) -> Option<Mat3> {
    const EPS: f32 = 1e-8;
    let z = if z.length_squared() > EPS { z } else { x.cross(y) };
    let z = z.try_normalize()?;
    let y = (y - z * z.dot(y)).try_normalize().or_else(|| z.cross(x).try_normalize())?;
    let x = y.cross(z);
    Some(Mat3::from_cols(x, y, z))
}
