//! Turning the parser's raw records into a [`Scene`]: material flattening, mesh validation,
//! normals, cameras, lights and motion.

use std::collections::BTreeMap;
use std::path::Path;

use glam::{Mat3, Vec3};

use crate::error::{AseError, ErrorKind};
use crate::normals::{self, NormalSpace};
use crate::parser::{NodeTm, RawAnimation, RawCamera, RawGeom, RawLight, RawMap, RawMaterial, RawScene};
use crate::paths;
use crate::scene::{Camera, Key, Material, Mesh, Motion, OmniLight, Scene, TextureMap, Triangle};

/// Field of view used when a camera has no `*CAMERA_FOV` (3ds Max's default, 45°).
const DEFAULT_FOV: f32 = std::f32::consts::FRAC_PI_4;

/// How a `*MATERIAL_REF` index maps to flattened materials.
#[derive(Clone, Copy, Debug)]
struct MaterialSlot {
    first: u32,
    /// Number of submaterials for a Multi/Sub-Object material, 0 for a plain one.
    subs: u32,
}

struct Assembler<'a> {
    file: &'a Path,
    dir: &'a Path,
    warnings: Vec<String>,
}

pub fn assemble(raw: RawScene, file: &Path) -> Result<Scene, AseError> {
    let dir = file.parent().unwrap_or(Path::new(""));
    let mut a = Assembler { file, dir, warnings: raw.warnings };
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
    let fps = raw.frames.ticks_per_frame as f32;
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
        if let Some(m) = a.mesh(g, slot, fps)? {
            meshes.push(m);
        }
    }
    let mut lights = Vec::new();
    for l in raw.lights {
        if let Some(l) = a.light(l, fps) {
            lights.push(l);
        }
    }
    let mut cameras = raw.cameras.into_iter();
    let camera = cameras.next().map(|c| a.camera(c, fps));
    let extra = cameras.count();
    if extra > 0 {
        a.warn(0, format_args!("{extra} more camera(s) ignored; the first *CAMERAOBJECT is used"));
    }
    Ok(Scene {
        source: file.to_path_buf(),
        frames: raw.frames,
        background: raw.background,
        materials,
        meshes,
        lights,
        camera,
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

    fn mesh(&mut self, g: RawGeom, slot: MaterialSlot, ticks_per_frame: f32) -> Result<Option<Mesh>, AseError> {
        let name = g.node.name.clone();
        let Some(raw) = g.mesh else {
            return Ok(None);
        };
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
        let tm = g.node.tm.clone().unwrap_or_default();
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
        let motion = self.motion(&name, g.node.animation.as_ref(), &tm, g.node.parent.as_deref(), ticks_per_frame);
        Ok(Some(Mesh {
            name,
            positions: raw.positions,
            uvs: if uv_ok { raw.uvs } else { Vec::new() },
            triangles,
            normals,
            motion,
        }))
    }

    fn light(&mut self, l: RawLight, ticks_per_frame: f32) -> Option<OmniLight> {
        let name = l.node.name.clone();
        if !l.kind.eq_ignore_ascii_case("omni") {
            let kind = if l.kind.is_empty() { "Target Direct (no value)" } else { l.kind.as_str() };
            self.warn(l.node.line, format_args!("light '{name}' of type {kind} is not supported (only Omni); skipped"));
            return None;
        }
        if !l.enabled {
            self.warn(l.node.line, format_args!("light '{name}' is switched off (*LIGHT_USELIGHT 0); skipped"));
            return None;
        }
        let tm = l.node.tm.clone().unwrap_or_default();
        let motion = self.motion(&name, l.node.animation.as_ref(), &tm, l.node.parent.as_deref(), ticks_per_frame);
        Some(OmniLight { name, position: tm.rows[3], color: l.color, intensity: l.intensity, motion })
    }

    /// The camera frame from `*NODE_TM`: the rows are the images of the local axes; the camera
    /// looks along local −Z with local +Y up (3ds Max). The rows are orthonormalized (Gram–Schmidt
    /// from Z, then Y) into a right-handed frame; nothing is inverted, so a singular TM falls
    /// back to the remaining axes or to the identity with a warning.
    fn camera(&mut self, c: RawCamera, ticks_per_frame: f32) -> Camera {
        let name = c.node.name.clone();
        let tm = c.node.tm.clone().unwrap_or_default();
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
        let motion = self.motion(&name, c.node.animation.as_ref(), &tm, c.node.parent.as_deref(), ticks_per_frame);
        Camera { name, position: tm.rows[3], orientation, fov_x, motion }
    }

    /// Position and scale tracks in frames. A track counts only with more than one key (3ds Max
    /// writes one-key tracks for static nodes); rotation tracks are reported and ignored.
    fn motion(
        &mut self,
        name: &str,
        anim: Option<&RawAnimation>,
        tm: &NodeTm,
        parent: Option<&str>,
        ticks_per_frame: f32,
    ) -> Option<Motion> {
        let anim = anim?;
        if anim.rotation_keys > 1 {
            self.warn(anim.line, format_args!("rotation animation of '{name}' is not supported; ignored"));
        }
        let to_frames = |keys: &[(f32, Vec3)]| -> Vec<Key<Vec3>> {
            if keys.len() < 2 {
                return Vec::new();
            }
            let mut k: Vec<Key<Vec3>> = keys.iter().map(|&(t, v)| Key { frame: t / ticks_per_frame, value: v }).collect();
            k.sort_by(|a, b| a.frame.total_cmp(&b.frame));
            k
        };
        let position_keys = to_frames(&anim.position);
        let scale_keys = to_frames(&anim.scale);
        if position_keys.is_empty() && scale_keys.is_empty() {
            return None;
        }
        if let Some(p) = parent {
            self.warn(
                anim.line,
                format_args!("'{name}' is animated relative to its parent '{p}'; keys are used as world values"),
            );
        }
        Some(Motion { base_position: tm.rows[3], base_scale: tm.scale, position_keys, scale_keys })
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
