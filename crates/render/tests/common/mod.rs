//! A tiny animated scene with a microstructure floor for the tests of parts, merges and farms,
//! and helpers to run the `render` binary on it.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Two frames: a red tetrahedron moves across a glinty floor (`plate_micro.png`, 32² bumps).
pub const SCENE: &str = r#"*3DSMAX_ASCIIEXPORT 200
*SCENE { *SCENE_FIRSTFRAME 0 *SCENE_LASTFRAME 1 *SCENE_FRAMESPEED 30 *SCENE_TICKSPERFRAME 160 *SCENE_BACKGROUND_STATIC 0.2 0.2 0.2 }
*MATERIAL_LIST { *MATERIAL_COUNT 2
*MATERIAL 0 { *MATERIAL_NAME "plate" *MATERIAL_DIFFUSE 0.3 0.3 0.3 *MATERIAL_SPECULAR 1 1 1 *MATERIAL_SHINE 0.6 *MATERIAL_SHINESTRENGTH 0.8 *MATERIAL_TRANSPARENCY 0 *MAP_BUMP { *MAP_AMOUNT 1.0 *BITMAP "plate_micro.png" *UVW_U_TILING 2 *UVW_V_TILING 2 } }
*MATERIAL 1 { *MATERIAL_NAME "red" *MATERIAL_DIFFUSE 0.8 0.1 0.1 *MATERIAL_SPECULAR 1 1 1 *MATERIAL_SHINE 0.3 *MATERIAL_SHINESTRENGTH 0.2 *MATERIAL_TRANSPARENCY 0 } }
*GEOMOBJECT { *NODE_NAME "floor" *MESH {
    *MESH_NUMVERTEX 4 *MESH_NUMFACES 2
    *MESH_VERTEX_LIST { *MESH_VERTEX 0 -5 -5 0 *MESH_VERTEX 1 5 -5 0 *MESH_VERTEX 2 5 5 0 *MESH_VERTEX 3 -5 5 0 }
    *MESH_FACE_LIST { *MESH_FACE 0: A: 0 B: 1 C: 2 *MESH_SMOOTHING 1 *MESH_MTLID 0 *MESH_FACE 1: A: 0 B: 2 C: 3 *MESH_SMOOTHING 1 *MESH_MTLID 0 }
    *MESH_NUMTVERTEX 4 *MESH_TVERTLIST { *MESH_TVERT 0 0 0 0 *MESH_TVERT 1 1 0 0 *MESH_TVERT 2 1 1 0 *MESH_TVERT 3 0 1 0 }
    *MESH_NUMTVFACES 2 *MESH_TFACELIST { *MESH_TFACE 0 0 1 2 *MESH_TFACE 1 0 2 3 }
} *MATERIAL_REF 0 }
*GEOMOBJECT { *NODE_NAME "tetra" *MESH {
    *MESH_NUMVERTEX 4 *MESH_NUMFACES 4
    *MESH_VERTEX_LIST { *MESH_VERTEX 0 -1 -1 0.2 *MESH_VERTEX 1 1 -1 0.2 *MESH_VERTEX 2 0 1 0.2 *MESH_VERTEX 3 0 0 1.8 }
    *MESH_FACE_LIST { *MESH_FACE 0: A: 0 B: 2 C: 1 *MESH_MTLID 0 *MESH_FACE 1: A: 0 B: 1 C: 3 *MESH_MTLID 0 *MESH_FACE 2: A: 1 B: 2 C: 3 *MESH_MTLID 0 *MESH_FACE 3: A: 2 B: 0 C: 3 *MESH_MTLID 0 }
} *MATERIAL_REF 1
  *TM_ANIMATION { *NODE_NAME "tetra" *CONTROL_POS_TRACK { *CONTROL_POS_SAMPLE 0 -1 0 0 *CONTROL_POS_SAMPLE 160 1 0 0 } } }
*LIGHTOBJECT { *NODE_NAME "omni" *LIGHT_TYPE Omni *NODE_TM { *TM_ROW0 1 0 0 *TM_ROW1 0 1 0 *TM_ROW2 0 0 1 *TM_ROW3 1 2 4 } *LIGHT_SETTINGS { *LIGHT_COLOR 1 1 1 *LIGHT_INTENSITY 10 } }
*CAMERAOBJECT { *NODE_NAME "cam" *CAMERA_TYPE Free
    *NODE_TM { *TM_ROW0 1 0 0 *TM_ROW1 0 0.5 1 *TM_ROW2 0 -1 0.5 *TM_ROW3 0 -8 5 }
    *CAMERA_SETTINGS { *CAMERA_FOV 0.8 } }
"#;

/// Image options of every render of the tests: 32 × 24 pixels, 6 spp (a non-square count, so
/// the jittered strata depend on the total).
pub const IMAGE: [&str; 6] = ["--width", "32", "--height", "24", "--spp", "6"];

/// The scene and its microstructure map in a new temporary directory.
pub fn scene_dir() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = dir.path().join("s.ase");
    std::fs::write(&scene, SCENE).expect("write scene");
    let map = pnd_bake::generate::generate(pnd_bake::generate::Kind::Bumps, 32, 3);
    pnd_bake::generate::to_rgb16(&map).save(dir.path().join("plate_micro.png")).expect("write map");
    (dir, scene)
}

/// Runs the `render` binary with `args`.
pub fn render<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_render")).args(args).output().expect("run render")
}

/// Runs `render` and fails the test with its stderr when it fails.
pub fn render_ok<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> String {
    let o = render(args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "render failed: {err}");
    err
}

/// `args` as strings (paths converted).
pub fn strings(args: &[&dyn AsRef<std::ffi::OsStr>]) -> Vec<std::ffi::OsString> {
    args.iter().map(|a| a.as_ref().to_os_string()).collect()
}

/// The bits of every channel of every pixel of an EXR file.
pub fn exr_bits(path: &Path) -> Vec<u32> {
    let img = image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).to_rgb32f();
    img.pixels().flat_map(|p| p.0.map(f32::to_bits)).collect()
}

/// Asserts that two renders wrote the same image: the same EXR bits and the same PNG bytes.
pub fn assert_same_image(png: &Path, exr: &Path, reference_png: &Path, reference_exr: &Path) {
    assert_eq!(exr_bits(exr), exr_bits(reference_exr), "{} differs from {}", exr.display(), reference_exr.display());
    assert!(
        std::fs::read(png).expect("png") == std::fs::read(reference_png).expect("reference png"),
        "{} differs from {}",
        png.display(),
        reference_png.display()
    );
}

/// Renders frames 0..1 of `scene` in one process into `dir/whole_000F.{png,exr}` (the reference).
pub fn render_whole(dir: &Path, scene: &Path, extra: &[&str]) {
    let mut args: Vec<std::ffi::OsString> = strings(&[&scene, &"-o", &dir.join("whole.png"), &"--exr", &dir.join("whole.exr")]);
    args.extend(IMAGE.iter().chain(["--frames", "0..1"].iter()).chain(extra).map(Into::into));
    render_ok(&args);
}
