//! The generated scenes of the image group: one textured quad per `gen` kind, written as ASE
//! files with a `<kind>_micro.png` normal map from pnd-build's generator.
//!
//! Geometry: a square quad of side [`QUAD_SIDE`] in the z = 0 plane, centred on the origin, with
//! UVs (0, 0)–(1, 1) along +x/+y (2 triangles, normals +z) and one microstructure material
//! (diffuse 0.02, specular 0.9, shine strength 1: F0 = 0.9). No backdrop; the background is black.
//! Camera: at distance [`CAMERA_DISTANCE`] from the origin in the y–z plane, `view_deg` from the
//! normal, looking at the origin, horizontal field of view [`FOV`]. Light: one omni light at the
//! same distance in the mirror direction of the camera about the quad normal, so the highlight is
//! centred in the image; its intensity grows as 1/cos θ so the irradiance at the image centre does
//! not depend on the view angle.
//!
//! Tiling: a pixel at the image centre spans `d·fov/width` on the quad across the view (and
//! `1/cos θ` times that along it), a texel `QUAD_SIDE/(tiling·map_size)`, so the UV tiling for
//! `texels_per_pixel` texels per pixel (across the view) is
//! `texels_per_pixel · width · QUAD_SIDE / (d · fov · map_size)`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::error::BenchError;

use pnd_bake::generate::{Kind, generate, to_rgb16};

/// Side of the quad (world units): large enough that the quad fills the lower image up to the
/// horizon at 89°.
pub const QUAD_SIDE: f32 = 16.0;
/// Distance of the camera and of the light from the quad centre.
pub const CAMERA_DISTANCE: f32 = 4.0;
/// Horizontal field of view (radians): the half vector changes by about ±0.25 across the image,
/// within the slope spread of every generated kind, so glints cover the image.
pub const FOV: f32 = 0.5;
/// Radius of the spherical light that replaces the omni light, away from grazing angles: an
/// angular radius of 0.05 rad, which blurs the half vector by about 0.025 (5 σr), so that glints
/// are not single pixels and the P-NDF's constant half vector over a pixel (docs/glints.md) is
/// not what the comparison measures.
pub const LIGHT_RADIUS: f32 = 0.2;
/// Omni intensity (c·I) at normal incidence; scaled by 1/cos θ.
pub const LIGHT_INTENSITY: f32 = 8.0;

/// One generated scene.
#[derive(Clone, Debug, PartialEq)]
pub struct QuadScene {
    /// Scene name (file stem of the ASE file).
    pub name: String,
    pub kind: Kind,
    /// Side of the generated normal map.
    pub map_size: u32,
    /// Angle between the view ray at the image centre and the quad normal (degrees).
    pub view_deg: f32,
    /// Texels covered by a pixel at the image centre, across the view direction.
    pub texels_per_pixel: f32,
    /// Image width the tiling is computed for.
    pub width: u32,
    pub seed: u64,
}

impl QuadScene {
    /// The light radius: [`LIGHT_RADIUS`], reduced at grazing angles so the sphere stays at least
    /// two radii above the quad (`0.5 · d · cos θ`).
    pub fn light_radius(&self) -> f32 {
        LIGHT_RADIUS.min(0.5 * CAMERA_DISTANCE * self.view_deg.to_radians().cos())
    }

    /// The UV tiling that gives `texels_per_pixel` texels per pixel at the image centre.
    pub fn tiling(&self) -> f32 {
        self.texels_per_pixel * self.width as f32 * QUAD_SIDE / (CAMERA_DISTANCE * FOV * self.map_size as f32)
    }

    /// One-line description for tables (no commas).
    pub fn setup(&self) -> String {
        format!(
            "quad {}² map tiling {:.3} view {}° {} texels/px light radius {:.3}",
            self.map_size,
            self.tiling(),
            self.view_deg,
            self.texels_per_pixel,
            self.light_radius()
        )
    }
}

/// The map file name of `kind` (a stem ending in `micro`, so a microstructure material).
pub fn map_name(kind: Kind) -> String {
    format!("{}_micro.png", crate::queries::kind_name(kind))
}

/// Writes `scene` as `<dir>/<name>.ase` and its normal map as `<dir>/<kind>_micro.png`
/// (regenerated each time, so the map always matches the scene's size and seed). Returns the ASE
/// path.
pub fn write(dir: &Path, scene: &QuadScene) -> Result<PathBuf, BenchError> {
    std::fs::create_dir_all(dir).map_err(crate::error::io(dir))?;
    let bitmap = map_name(scene.kind);
    let map = dir.join(&bitmap);
    pnd_bake::png::write_png(&map, &[], &to_rgb16(&generate(scene.kind, scene.map_size, scene.seed)))?;
    let path = dir.join(format!("{}.ase", scene.name));
    std::fs::write(&path, ase_text(scene, &bitmap)).map_err(crate::error::io(&path))?;
    Ok(path)
}

/// The ASE text of `scene` with the bump bitmap `bitmap` (relative to the ASE file).
pub fn ase_text(scene: &QuadScene, bitmap: &str) -> String {
    let t = scene.view_deg.to_radians();
    let (s, c) = t.sin_cos();
    let d = CAMERA_DISTANCE;
    let h = QUAD_SIDE / 2.0;
    let tiling = scene.tiling();
    let intensity = LIGHT_INTENSITY / c.max(1e-3);
    let mut a = String::new();
    let _ = writeln!(a, "*3DSMAX_ASCIIEXPORT\t200");
    let _ = writeln!(a, "*COMMENT \"pnd-bench image scene {}: {}\"", scene.name, scene.setup());
    let _ = writeln!(
        a,
        "*SCENE {{\n\t*SCENE_FILENAME \"{}.max\"\n\t*SCENE_FIRSTFRAME 0\n\t*SCENE_LASTFRAME 0\n\t*SCENE_FRAMESPEED 30\n\t\
         *SCENE_TICKSPERFRAME 160\n\t*SCENE_BACKGROUND_STATIC 0.0000\t0.0000\t0.0000\n\t*SCENE_AMBIENT_STATIC 0.0000\t0.0000\t0.0000\n}}",
        scene.name
    );
    let _ = writeln!(
        a,
        "*MATERIAL_LIST {{\n\t*MATERIAL_COUNT 1\n\t*MATERIAL 0 {{\n\t\t*MATERIAL_NAME \"{kind}\"\n\t\t*MATERIAL_CLASS \"Standard\"\n\t\t\
         *MATERIAL_AMBIENT 0.0000\t0.0000\t0.0000\n\t\t*MATERIAL_DIFFUSE 0.0200\t0.0200\t0.0200\n\t\t\
         *MATERIAL_SPECULAR 0.9000\t0.9000\t0.9000\n\t\t*MATERIAL_SHINE 0.9000\n\t\t*MATERIAL_SHINESTRENGTH 1.0000\n\t\t\
         *MATERIAL_TRANSPARENCY 0.0000\n\t\t*MATERIAL_SHADING Blinn\n\t\t*MAP_BUMP {{\n\t\t\t*MAP_NAME \"Map #1\"\n\t\t\t\
         *MAP_CLASS \"Bitmap\"\n\t\t\t*MAP_SUBNO 8\n\t\t\t*MAP_AMOUNT 1.0000\n\t\t\t*BITMAP \"{bitmap}\"\n\t\t\t*MAP_TYPE Screen\n\t\t\t\
         *UVW_U_OFFSET 0.0000\n\t\t\t*UVW_V_OFFSET 0.0000\n\t\t\t*UVW_U_TILING {tiling:.6}\n\t\t\t*UVW_V_TILING {tiling:.6}\n\t\t\t\
         *UVW_ANGLE 0.0000\n\t\t\t*BITMAP_FILTER Pyramidal\n\t\t}}\n\t}}\n}}",
        kind = crate::queries::kind_name(scene.kind),
    );
    let identity =
        "\t\t*TM_ROW0 1.0000\t0.0000\t0.0000\n\t\t*TM_ROW1 0.0000\t1.0000\t0.0000\n\t\t*TM_ROW2 0.0000\t0.0000\t1.0000";
    let _ = writeln!(
        a,
        "*GEOMOBJECT {{\n\t*NODE_NAME \"Quad\"\n\t*NODE_TM {{\n\t\t*NODE_NAME \"Quad\"\n{identity}\n\t\t*TM_ROW3 0.0000\t0.0000\t0.0000\n\t}}\n\
         \t*MESH {{\n\t\t*TIMEVALUE 0\n\t\t*MESH_NUMVERTEX 4\n\t\t*MESH_NUMFACES 2\n\t\t*MESH_VERTEX_LIST {{\n\
         \t\t\t*MESH_VERTEX 0\t{m:.4}\t{m:.4}\t0.0000\n\t\t\t*MESH_VERTEX 1\t{h:.4}\t{m:.4}\t0.0000\n\
         \t\t\t*MESH_VERTEX 2\t{h:.4}\t{h:.4}\t0.0000\n\t\t\t*MESH_VERTEX 3\t{m:.4}\t{h:.4}\t0.0000\n\t\t}}\n\
         \t\t*MESH_FACE_LIST {{\n\
         \t\t\t*MESH_FACE 0: A: 0 B: 1 C: 2 AB: 1 BC: 1 CA: 0 *MESH_SMOOTHING 1 *MESH_MTLID 0\n\
         \t\t\t*MESH_FACE 1: A: 0 B: 2 C: 3 AB: 1 BC: 1 CA: 0 *MESH_SMOOTHING 1 *MESH_MTLID 0\n\t\t}}\n\
         \t\t*MESH_NUMTVERTEX 4\n\t\t*MESH_TVERTLIST {{\n\t\t\t*MESH_TVERT 0\t0.0000\t0.0000\t0.0000\n\
         \t\t\t*MESH_TVERT 1\t1.0000\t0.0000\t0.0000\n\t\t\t*MESH_TVERT 2\t1.0000\t1.0000\t0.0000\n\
         \t\t\t*MESH_TVERT 3\t0.0000\t1.0000\t0.0000\n\t\t}}\n\t\t*MESH_NUMTVFACES 2\n\t\t*MESH_TFACELIST {{\n\
         \t\t\t*MESH_TFACE 0\t0\t1\t2\n\t\t\t*MESH_TFACE 1\t0\t2\t3\n\t\t}}\n\t\t*MESH_NORMALS {{\n\
         \t\t\t*MESH_FACENORMAL 0\t0.0000\t0.0000\t1.0000\n\t\t\t\t*MESH_VERTEXNORMAL 0\t0.0000\t0.0000\t1.0000\n\
         \t\t\t\t*MESH_VERTEXNORMAL 1\t0.0000\t0.0000\t1.0000\n\t\t\t\t*MESH_VERTEXNORMAL 2\t0.0000\t0.0000\t1.0000\n\
         \t\t\t*MESH_FACENORMAL 1\t0.0000\t0.0000\t1.0000\n\t\t\t\t*MESH_VERTEXNORMAL 0\t0.0000\t0.0000\t1.0000\n\
         \t\t\t\t*MESH_VERTEXNORMAL 2\t0.0000\t0.0000\t1.0000\n\t\t\t\t*MESH_VERTEXNORMAL 3\t0.0000\t0.0000\t1.0000\n\t\t}}\n\t}}\n\
         \t*PROP_MOTIONBLUR 0\n\t*PROP_CASTSHADOW 1\n\t*PROP_RECVSHADOW 1\n\t*MATERIAL_REF 0\n}}",
        m = -h,
    );
    // Camera frame: x = right, y = up, z = back (the view is −z).
    let _ = writeln!(
        a,
        "*CAMERAOBJECT {{\n\t*NODE_NAME \"Camera01\"\n\t*CAMERA_TYPE Free\n\t*NODE_TM {{\n\t\t*NODE_NAME \"Camera01\"\n\
         \t\t*TM_ROW0 1.0000\t0.0000\t0.0000\n\t\t*TM_ROW1 0.0000\t{c:.6}\t{s:.6}\n\t\t*TM_ROW2 0.0000\t{ms:.6}\t{c:.6}\n\
         \t\t*TM_ROW3 0.0000\t{cy:.6}\t{cz:.6}\n\t}}\n\t*CAMERA_SETTINGS {{\n\t\t*TIMEVALUE 0\n\t\t*CAMERA_NEAR 0.0000\n\
         \t\t*CAMERA_FAR 1000.0000\n\t\t*CAMERA_FOV {FOV:.6}\n\t\t*CAMERA_TDIST {d:.4}\n\t}}\n}}",
        ms = -s,
        cy = -d * s,
        cz = d * c,
    );
    let _ = writeln!(
        a,
        "*LIGHTOBJECT {{\n\t*NODE_NAME \"Omni01\"\n\t*LIGHT_TYPE Omni\n\t*NODE_TM {{\n\t\t*NODE_NAME \"Omni01\"\n{identity}\n\
         \t\t*TM_ROW3 0.0000\t{ly:.6}\t{lz:.6}\n\t}}\n\t*LIGHT_SHADOWS Raytraced\n\t*LIGHT_USELIGHT 1\n\t*LIGHT_SETTINGS {{\n\
         \t\t*TIMEVALUE 0\n\t\t*LIGHT_COLOR 1.0000\t1.0000\t1.0000\n\t\t*LIGHT_INTENS {intensity:.4}\n\t}}\n}}",
        ly = d * s,
        lz = d * c,
    );
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(view_deg: f32, texels_per_pixel: f32) -> QuadScene {
        QuadScene { name: "t".into(), kind: Kind::Bumps, map_size: 64, view_deg, texels_per_pixel, width: 32, seed: 3 }
    }

    #[test]
    fn tiling_gives_the_requested_texels_per_pixel_at_the_image_centre() {
        let q = scene(30.0, 2.0);
        let pixel = CAMERA_DISTANCE * FOV / q.width as f32;
        let texel = QUAD_SIDE / (q.tiling() * q.map_size as f32);
        assert!((pixel / texel - 2.0).abs() < 1e-5);
    }

    #[test]
    fn written_scene_loads_with_camera_light_and_one_microstructure_material() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = write(dir.path(), &scene(80.0, 0.25)).expect("write scene");
        let s = render::ase::load(&path).expect("load scene");
        assert!(s.warnings.is_empty(), "{:?}", s.warnings);
        assert_eq!(s.materials.len(), 1);
        let map = s.materials[0].bump_map.as_ref().expect("bump map");
        assert!(render::microstructure::is_microstructure_map(map) && map.path.is_some(), "{map:?}");
        assert_eq!(s.meshes.len(), 1);
        assert_eq!(s.lights.len(), 1);
        let light = s.lights[0].position.z;
        let expect = CAMERA_DISTANCE * 80f32.to_radians().cos();
        assert!((light - expect).abs() < 1e-3, "light height {light}, expected {expect}");
    }
}
