//! Hand-written ASE snippets: each supported keyword, the conventions of docs/ase.md, and the
//! errors for malformed input.

use std::path::Path;

use ase_scene as ase;
use ase_scene::{AseError, ErrorKind};
use ase_scene::{LightKind, Scene};
use glam::{Vec2, Vec3};

fn parse(text: &str) -> Scene {
    ase::parse_str(text, Path::new("test.ase")).unwrap_or_else(|e| panic!("should parse: {e}"))
}

fn fail(text: &str) -> AseError {
    match ase::parse_str(text, Path::new("bad.ase")) {
        Ok(_) => panic!("should fail:\n{text}"),
        Err(e) => e,
    }
}

const TRIANGLE_MESH: &str = "*MESH {
    *MESH_NUMVERTEX 3
    *MESH_NUMFACES 1
    *MESH_VERTEX_LIST {
        *MESH_VERTEX 0 0 0 0
        *MESH_VERTEX 1 1 0 0
        *MESH_VERTEX 2 0 1 0
    }
    *MESH_FACE_LIST {
        *MESH_FACE 0: A: 0 B: 1 C: 2 AB: 1 BC: 1 CA: 1 *MESH_SMOOTHING 1 *MESH_MTLID 3
    }
}";

fn geom(name: &str, extra: &str) -> String {
    format!("*GEOMOBJECT {{\n*NODE_NAME \"{name}\"\n{TRIANGLE_MESH}\n{extra}\n}}\n")
}

const MATERIALS: &str = r#"*MATERIAL_LIST {
    *MATERIAL_COUNT 2
    *MATERIAL 0 {
        *MATERIAL_NAME "plain"
        *MATERIAL_CLASS "Standard"
        *MATERIAL_DIFFUSE 0.1 0.2 0.3
        *MATERIAL_SPECULAR 0.9 0.8 0.7
        *MATERIAL_SHINE 0.25
        *MATERIAL_SHINESTRENGTH 1.5
        *MATERIAL_TRANSPARENCY 0.4
        *MAP_DIFFUSE {
            *MAP_CLASS "Bitmap"
            *BITMAP "C:\Users\someone\maps\wood grain.png"
            *MAP_AMOUNT 0.75
            *UVW_U_OFFSET 0.1
            *UVW_V_OFFSET 0.2
            *UVW_U_TILING 3
            *UVW_V_TILING 4
            *UVW_ANGLE 0.5
            *UVW_NOUSE_AMT 1.0
        }
        *MAP_SPECULAR { *BITMAP "spec.tga" }
        *MAP_SHINE { *BITMAP "gloss" }
        *MAP_OPACITY { *BITMAP "mask.bmp" }
        *MAP_BUMP {
            *MAP_CLASS "Normal Bump"
            *MAP_AMOUNT 0.3
            *MAP_GENERIC { *MAP_CLASS "Bitmap" *BITMAP "normal.png" }
        }
    }
    *MATERIAL 1 {
        *MATERIAL_NAME "multi"
        *MATERIAL_CLASS "Multi/Sub-Object"
        *NUMSUBMTLS 2
        *SUBMATERIAL 0 { *MATERIAL_NAME "sub a" *MATERIAL_DIFFUSE 1 0 0 }
        *SUBMATERIAL 1 { *MATERIAL_NAME "sub b" *MATERIAL_DIFFUSE 0 1 0 }
    }
}
"#;

#[test]
fn scene_block_sets_frames_timing_and_background() {
    let s = parse(
        "*3DSMAX_ASCIIEXPORT 200\n*COMMENT \"x\"\n*SCENE {\n *SCENE_FILENAME \"a b.max\"\n *SCENE_FIRSTFRAME 2\n *SCENE_LASTFRAME 40\n \
         *SCENE_FRAMESPEED 25\n *SCENE_TICKSPERFRAME 192\n *SCENE_BACKGROUND_STATIC 0.5 0.25 1\n *SCENE_AMBIENT_STATIC 0 0 0\n}\n",
    );
    assert_eq!((s.frames.first, s.frames.last, s.frames.speed, s.frames.ticks_per_frame), (2, 40, 25.0, 192));
    assert_eq!(s.background, Vec3::new(0.5, 0.25, 1.0));
    assert_eq!(ase::summary(&s).frames, 39);
}

#[test]
fn material_keywords_and_maps_are_read_and_multi_sub_materials_are_flattened() {
    let s = parse(&format!("{MATERIALS}{}{}", geom("a", "*MATERIAL_REF 0"), geom("b", "*MATERIAL_REF 1")));
    let plain = &s.materials[0];
    assert_eq!(plain.name, "plain");
    assert_eq!((plain.diffuse, plain.specular), (Vec3::new(0.1, 0.2, 0.3), Vec3::new(0.9, 0.8, 0.7)));
    assert_eq!((plain.shine, plain.shine_strength, plain.transparency), (0.25, 1.5, 0.4));
    let d = plain.diffuse_map.as_ref().expect("diffuse map");
    assert_eq!(d.bitmap, r"C:\Users\someone\maps\wood grain.png");
    assert_eq!(d.path, None, "no such file beside test.ase");
    assert_eq!(d.amount, 0.75);
    assert_eq!((d.uv.offset, d.uv.tiling, d.uv.angle), (Vec2::new(0.1, 0.2), Vec2::new(3.0, 4.0), 0.5));
    assert_eq!(plain.specular_map.as_ref().map(|m| m.bitmap.as_str()), Some("spec.tga"));
    assert_eq!(plain.shine_map.as_ref().map(|m| m.bitmap.as_str()), Some("gloss"));
    assert_eq!(plain.opacity_map.as_ref().map(|m| m.bitmap.as_str()), Some("mask.bmp"));
    let bump = plain.bump_map.as_ref().expect("normal bump");
    assert_eq!((bump.bitmap.as_str(), bump.amount), ("normal.png", 1.0), "the child bitmap of a Normal Bump map");
    assert!(s.warnings.iter().filter(|w| w.contains("not found beside the scene")).count() == 5, "{:?}", s.warnings);
    // Flattened: plain, sub a, sub b. A plain material ignores MTLID 3; the multi material
    // picks submaterial 3 mod 2 = 1.
    let names: Vec<_> = s.materials.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["plain", "sub a", "sub b"]);
    assert_eq!(s.meshes[0].triangles[0].material, 0);
    assert_eq!(s.meshes[1].triangles[0].material, 2);
    let sum = ase::summary(&s);
    assert_eq!((sum.materials, sum.textures, sum.textures_missing), (3, 5, 5));
}

#[test]
fn missing_or_dangling_material_ref_uses_one_default_material() {
    let s = parse(&format!("{MATERIALS}{}{}", geom("a", ""), geom("b", "*MATERIAL_REF 9")));
    assert_eq!(s.materials.len(), 4);
    assert_eq!(s.materials[3], ase_scene::Material::default());
    assert!(s.meshes.iter().all(|m| m.triangles[0].material == 3));
    assert!(s.warnings.iter().any(|w| w.contains("*MATERIAL_REF 9")));
}

#[test]
fn uvs_and_file_normals_are_read_per_corner() {
    let text = "*GEOMOBJECT { *NODE_NAME \"n\" *MESH {
        *MESH_NUMVERTEX 3 *MESH_NUMFACES 1
        *MESH_VERTEX_LIST { *MESH_VERTEX 0 0 0 0 *MESH_VERTEX 1 1 0 0 *MESH_VERTEX 2 0 1 0 }
        *MESH_FACE_LIST { *MESH_FACE 0: A: 0 B: 1 C: 2 *MESH_SMOOTHING *MESH_MTLID 0 }
        *MESH_NUMTVERTEX 2
        *MESH_TVERTLIST { *MESH_TVERT 0 0.25 0.5 0 *MESH_TVERT 1 1 1 0 }
        *MESH_NUMTVFACES 1
        *MESH_TFACELIST { *MESH_TFACE 0 1 0 1 }
        *MESH_NORMALS {
            *MESH_FACENORMAL 0 0 0 1
            *MESH_VERTEXNORMAL 0 0 0.6 0.8
            *MESH_VERTEXNORMAL 1 0 0 1
            *MESH_VERTEXNORMAL 2 0.6 0 0.8
        }
    } }";
    let s = parse(text);
    let m = &s.meshes[0];
    assert_eq!(m.uvs, [Vec2::new(0.25, 0.5), Vec2::ONE]);
    assert_eq!(m.triangles[0].uv, Some([1, 0, 1]));
    assert_eq!(m.normals[0], [Vec3::new(0.0, 0.6, 0.8), Vec3::Z, Vec3::new(0.6, 0.0, 0.8)]);
}

#[test]
fn smoothing_groups_give_normals_when_the_file_has_none() {
    // Two faces folded along the x axis in one smoothing group: the shared corners average.
    let text = "*GEOMOBJECT { *MESH {
        *MESH_NUMVERTEX 4 *MESH_NUMFACES 2
        *MESH_VERTEX_LIST { *MESH_VERTEX 0 0 0 0 *MESH_VERTEX 1 1 0 0 *MESH_VERTEX 2 0 1 0 *MESH_VERTEX 3 0 0 1 }
        *MESH_FACE_LIST {
            *MESH_FACE 0: A: 0 B: 1 C: 2 *MESH_SMOOTHING 1,4
            *MESH_FACE 1: A: 1 B: 0 C: 3 *MESH_SMOOTHING 4
        }
    } }";
    let s = parse(text);
    let n = &s.meshes[0].normals;
    let avg = (Vec3::Z + Vec3::Y).normalize();
    assert!((n[0][0] - avg).length() < 1e-5 && (n[1][1] - avg).length() < 1e-5, "{n:?}");
    assert!((n[0][2] - Vec3::Z).length() < 1e-5);
    // All faces ungrouped and no file normals: flat shading (no normals stored).
    let flat = parse(&text.replace("*MESH_SMOOTHING 1,4", "*MESH_SMOOTHING 0").replace("*MESH_SMOOTHING 4", ""));
    assert!(flat.meshes[0].normals.is_empty());
}

#[test]
fn object_space_file_normals_are_rotated_by_the_node_tm() {
    // Node rotated +90° about world Z: object +X is world +Y. The world-space triangle faces
    // +Y... its object-space normal is +X.
    let text = "*GEOMOBJECT { *NODE_NAME \"r\"
        *NODE_TM { *NODE_NAME \"r\" *TM_ROW0 0 1 0 *TM_ROW1 -1 0 0 *TM_ROW2 0 0 1 *TM_ROW3 0 0 0 }
        *MESH { *MESH_NUMVERTEX 3 *MESH_NUMFACES 1
        *MESH_VERTEX_LIST { *MESH_VERTEX 0 0 0 0 *MESH_VERTEX 1 0 0 1 *MESH_VERTEX 2 1 0 0 }
        *MESH_FACE_LIST { *MESH_FACE 0: A: 0 B: 1 C: 2 }
        *MESH_NORMALS { *MESH_FACENORMAL 0 1 0 0 *MESH_VERTEXNORMAL 0 1 0 0 *MESH_VERTEXNORMAL 1 1 0 0 *MESH_VERTEXNORMAL 2 1 0 0 }
    } }";
    let s = parse(text);
    for n in s.meshes[0].normals[0] {
        assert!((n - Vec3::Y).length() < 1e-6, "{n}");
    }
}

fn camera(rows: &str) -> ase_scene::Camera {
    let text = format!(
        "*CAMERAOBJECT {{ *NODE_NAME \"Camera01\" *CAMERA_TYPE Free
        *NODE_TM {{ *NODE_NAME \"Camera01\" {rows} }}
        *CAMERA_SETTINGS {{ *TIMEVALUE 0 *CAMERA_NEAR 0 *CAMERA_FAR 1000 *CAMERA_FOV 1.0 *CAMERA_TDIST 100 }} }}"
    );
    parse(&text).cameras.into_iter().next().expect("camera")
}

#[test]
fn camera_with_identity_tm_at_origin_looks_along_minus_z_with_y_up() {
    let c = camera("*TM_ROW0 1 0 0 *TM_ROW1 0 1 0 *TM_ROW2 0 0 1 *TM_ROW3 0 0 0");
    assert_eq!(c.position, Vec3::ZERO);
    assert_eq!(-c.orientation.z_axis, -Vec3::Z);
    assert_eq!((c.orientation.x_axis, c.orientation.y_axis), (Vec3::X, Vec3::Y));
    assert_eq!(c.fov_x, 1.0);
}

#[test]
fn camera_rotated_like_max_front_view_looks_along_plus_y_with_z_up() {
    // A camera created in 3ds Max's Front viewport: rotated +90° about X, so local −Z (view) is
    // world +Y, local +Y (up) is world +Z and local +X (right) stays world +X.
    let c = camera("*TM_ROW0 1 0 0 *TM_ROW1 0 0 1 *TM_ROW2 0 -1 0 *TM_ROW3 5 -100 20");
    assert!((-c.orientation.z_axis - Vec3::Y).length() < 1e-6);
    assert!((c.orientation.y_axis - Vec3::Z).length() < 1e-6);
    assert!((c.orientation.x_axis - Vec3::X).length() < 1e-6);
    assert_eq!(c.position, Vec3::new(5.0, -100.0, 20.0));
}

#[test]
fn scaled_skewed_or_singular_camera_tm_is_orthonormalized_without_inversion() {
    let c = camera("*TM_ROW0 2 0 0 *TM_ROW1 0.1 3 0 *TM_ROW2 0 0 0 *TM_ROW3 1 2 3");
    let m = c.orientation;
    assert!((m.determinant() - 1.0).abs() < 1e-5);
    assert!((m.z_axis - Vec3::Z).length() < 1e-5, "a zero ROW2 is rebuilt from ROW0 × ROW1");
    assert!(m.x_axis.dot(m.y_axis).abs() < 1e-6);
    let all_zero = parse(
        "*CAMERAOBJECT { *NODE_TM { *TM_ROW0 0 0 0 *TM_ROW1 0 0 0 *TM_ROW2 0 0 0 *TM_ROW3 0 0 0 } *CAMERA_SETTINGS { *CAMERA_FOV 0.7 } }",
    );
    assert_eq!(all_zero.cameras[0].orientation, glam::Mat3::IDENTITY);
    assert!(all_zero.warnings.iter().any(|w| w.contains("degenerate")));
}

#[test]
fn target_node_tm_and_target_track_do_not_override_the_camera() {
    let s = parse(
        "*CAMERAOBJECT { *NODE_NAME \"C\" *CAMERA_TYPE Target
         *NODE_TM { *NODE_NAME \"C\" *TM_ROW0 1 0 0 *TM_ROW1 0 1 0 *TM_ROW2 0 0 1 *TM_ROW3 1 1 1 }
         *NODE_TM { *NODE_NAME \"C.Target\" *TM_ROW0 1 0 0 *TM_ROW1 0 1 0 *TM_ROW2 0 0 1 *TM_ROW3 9 9 9 }
         *CAMERA_SETTINGS { *CAMERA_FOV 0.5 } }
         *CAMERAOBJECT { *NODE_NAME \"second\" *CAMERA_SETTINGS { *CAMERA_FOV 1.5 } }",
    );
    let c = &s.cameras[0];
    assert_eq!((c.name.as_str(), c.position, c.fov_x), ("C", Vec3::ONE, 0.5));
    assert_eq!(s.cameras.len(), 2, "every camera is kept");
    assert_eq!((s.cameras[1].name.as_str(), s.cameras[1].fov_x), ("second", 1.5));
}

#[test]
fn every_light_type_is_read_with_its_cone_colour_and_switch() {
    let s = parse(
        "*LIGHTOBJECT { *NODE_NAME \"Omni01\" *LIGHT_TYPE Omni
           *NODE_TM { *NODE_NAME \"Omni01\" *TM_ROW3 1 2 3 }
           *LIGHT_SETTINGS { *TIMEVALUE 0 *LIGHT_COLOR 1 0.5 0.25 *LIGHT_INTENS 2.5 } }
         *LIGHTOBJECT { *NODE_NAME \"Spot\" *LIGHT_TYPE Target
           *NODE_TM { *NODE_NAME \"Spot\" *TM_ROW0 1 0 0 *TM_ROW1 0 0 1 *TM_ROW2 0 -1 0 *TM_ROW3 0 -5 0 }
           *NODE_TM { *NODE_NAME \"Spot.Target\" *TM_ROW3 0 0 0 }
           *LIGHT_SETTINGS { *LIGHT_HOTSPOT 30 *LIGHT_FALLOFF 50 } }
         *LIGHTOBJECT { *NODE_NAME \"Dir\" *LIGHT_TYPE\n*NODE_TM { *TM_ROW3 0 0 0 } }
         *LIGHTOBJECT { *NODE_NAME \"Free\" *LIGHT_TYPE Free *NODE_TM { *TM_ROW3 0 0 9 } }
         *LIGHTOBJECT { *NODE_NAME \"Sun\" *LIGHT_TYPE Directional *NODE_TM { *TM_ROW3 0 0 9 }
           *LIGHT_SETTINGS { *LIGHT_HOTSPOT 43 *LIGHT_FALLOFF 45 } }
         *LIGHTOBJECT { *NODE_NAME \"Sky01\" *LIGHT_TYPE Free *LIGHT_SETTINGS { *LIGHT_HOTSPOT 0 *LIGHT_FALLOFF 0 } }
         *LIGHTOBJECT { *NODE_NAME \"Off\" *LIGHT_TYPE omni *LIGHT_USELIGHT 0 }
         *LIGHTOBJECT { *NODE_NAME \"Area\" *LIGHT_TYPE Photometric }",
    );
    let kinds: Vec<(&str, LightKind)> = s.lights.iter().map(|l| (l.name.as_str(), l.kind)).collect();
    assert_eq!(
        kinds,
        [
            ("Omni01", LightKind::Omni),
            ("Spot", LightKind::TargetSpot),
            ("Dir", LightKind::TargetDirect),
            ("Free", LightKind::FreeSpot),
            ("Sun", LightKind::FreeDirect),
            ("Sky01", LightKind::Sky),
            ("Off", LightKind::Omni),
        ]
    );
    let l = &s.lights[0];
    assert_eq!((l.position, l.color, l.intensity, l.enabled), (Vec3::new(1.0, 2.0, 3.0), Vec3::new(1.0, 0.5, 0.25), 2.5, true));
    let spot = &s.lights[1];
    assert!((spot.direction - Vec3::Y).length() < 1e-6, "local −Z, towards the target: {}", spot.direction);
    assert_eq!((spot.hotspot, spot.falloff), (30.0, 50.0));
    assert_eq!((s.lights[3].hotspot, s.lights[3].falloff), (43.0, 45.0), "3ds Max's defaults");
    assert_eq!(s.lights[4].direction, -Vec3::Z);
    assert!(!s.lights[6].enabled, "*LIGHT_USELIGHT 0 is kept, switched off");
    assert!(s.warnings.iter().any(|w| w.contains("'Area' has the unknown *LIGHT_TYPE 'Photometric'")), "{:?}", s.warnings);
    let summary = serde_json::to_value(ase::summary(&s)).expect("json");
    assert_eq!(summary["lights"][1]["type"], "Target Spot");
    assert_eq!(summary["lights"][6]["enabled"], false);
}

#[test]
fn position_and_scale_tracks_of_every_controller_kind_interpolate_linearly_in_frames() {
    let anim = |body: &str| {
        let text = format!(
            "*SCENE {{ *SCENE_TICKSPERFRAME 100 }}\n*GEOMOBJECT {{ *NODE_NAME \"a\" *NODE_TM {{ *TM_ROW3 1 0 0 *TM_SCALE 1 1 1 }} {TRIANGLE_MESH}
             *TM_ANIMATION {{ *NODE_NAME \"a\" {body} }} }}"
        );
        parse(&text).meshes[0].motion.clone().expect("motion")
    };
    for pos in [
        "*CONTROL_POS_TRACK { *CONTROL_POS_SAMPLE 0 1 0 0 *CONTROL_POS_SAMPLE 1000 11 0 0 }",
        "*CONTROL_POS_LINEAR { *CONTROL_POS_KEY 0 1 0 0 *CONTROL_POS_KEY 1000 11 0 0 }",
        "*CONTROL_POS_TCB { *CONTROL_TCB_POS_KEY 0 1 0 0 0 0 0 0 0 *CONTROL_TCB_POS_KEY 1000 11 0 0 0 0 0 0 0 }",
        "*CONTROL_POS_BEZIER { *CONTROL_BEZIER_POS_KEY 1000 11 0 0 0 0 0 0 0 0 0 *CONTROL_BEZIER_POS_KEY 0 1 0 0 0 0 0 0 0 0 0 }",
    ] {
        let m = anim(pos);
        assert_eq!(m.chain[0].position_keys.iter().map(|k| k.frame).collect::<Vec<_>>(), [0.0, 10.0], "{pos}");
        let p = m.transform_at(5.0).transform_point3(Vec3::new(1.0, 0.0, 0.0));
        assert!((p - Vec3::new(6.0, 0.0, 0.0)).length() < 1e-5, "{pos}: {p}");
    }
    for scale in [
        "*CONTROL_SCALE_TRACK { *CONTROL_SCALE_SAMPLE 0 1 1 1 0 0 0 0 *CONTROL_SCALE_SAMPLE 1000 3 3 3 0 0 0 0 }",
        "*CONTROL_SCALE_LINEAR { *CONTROL_SCALE_KEY 0 1 1 1 0 0 0 0 *CONTROL_SCALE_KEY 1000 3 3 3 0 0 0 0 }",
        "*CONTROL_SCALE_TCB { *CONTROL_TCB_SCALE_KEY 0 1 1 1 0 0 0 0 0 0 0 0 0 *CONTROL_TCB_SCALE_KEY 1000 3 3 3 0 0 0 0 0 0 0 0 0 }",
        "*CONTROL_SCALE_BEZIER { *CONTROL_BEZIER_SCALE_KEY 0 1 1 1 0 0 0 0 0 0 0 0 0 0 0 *CONTROL_BEZIER_SCALE_KEY 1000 3 3 3 0 0 0 0 0 0 0 0 0 0 0 }",
    ] {
        let m = anim(scale);
        // Half way the scale is 2 about the pivot (1, 0, 0).
        let p = m.transform_at(5.0).transform_point3(Vec3::new(2.0, 0.0, 0.0));
        assert!((p - Vec3::new(3.0, 0.0, 0.0)).length() < 1e-5, "{scale}: {p}");
    }
    // A one-key track is static: no motion.
    let text =
        format!("*GEOMOBJECT {{ {TRIANGLE_MESH} *TM_ANIMATION {{ *CONTROL_POS_TRACK {{ *CONTROL_POS_SAMPLE 0 1 0 0 }} }} }}");
    assert!(parse(&text).meshes[0].motion.is_none());
}

/// A mesh node at `tm` with the given `*TM_ANIMATION` body, its motion.
fn animated(tm: &str, body: &str, extra: &str) -> Scene {
    parse(&format!(
        "*SCENE {{ *SCENE_TICKSPERFRAME 100 }}\n*GEOMOBJECT {{ *NODE_NAME \"a\" *NODE_TM {{ *NODE_NAME \"a\" {tm} }} {TRIANGLE_MESH}
         *TM_ANIMATION {{ *NODE_NAME \"a\" {body} }} {extra} }}"
    ))
}

#[test]
fn rotation_tracks_accumulate_relative_keys_with_max_handedness_and_interpolate_as_quaternions() {
    // Samples: 30° then a further 60° about Max's −z, i.e. +30° and +90° about +z in the usual
    // right-handed sense. Max's (axis, angle) turns by −angle about the axis.
    let s = animated(
        "*TM_ROW0 1 0 0 *TM_ROW1 0 1 0 *TM_ROW2 0 0 1 *TM_ROW3 0 0 0",
        "*CONTROL_ROT_TRACK { *CONTROL_ROT_SAMPLE 0 0 0 -1 0.5235988 *CONTROL_ROT_SAMPLE 1000 0 0 -1 1.0471976 }",
        "",
    );
    let m = s.meshes[0].motion.clone().expect("motion");
    let keys = &m.chain[0].rotation.keys;
    assert_eq!(keys.iter().map(|k| k.frame).collect::<Vec<_>>(), [0.0, 10.0]);
    let angle_z = |q: glam::Quat| {
        let v = q * Vec3::X;
        v.y.atan2(v.x).to_degrees()
    };
    assert!((angle_z(keys[0].value) - 30.0).abs() < 1e-3 && (angle_z(keys[1].value) - 90.0).abs() < 1e-3);
    // Stored pose = identity NODE_TM, so frame 5 turns the stored mesh by slerp(30°, 90°, ½) = 60°.
    let p = m.transform_at(5.0).transform_point3(Vec3::X);
    assert!((p - Vec3::new(60f32.to_radians().cos(), 60f32.to_radians().sin(), 0.0)).length() < 1e-5, "{p}");

    // TCB keys carry tension, continuity, bias (and eases); Bezier keys carry none. Both are
    // splines through their keys; with three keys about one axis at uneven steps the spline
    // differs from slerp between keys.
    for body in [
        "*CONTROL_ROT_TCB { *CONTROL_TCB_ROT_KEY 0 0 0 1 0 0 0 0 0 0 0\n*CONTROL_TCB_ROT_KEY 1000 0 0 -1 0.2 0.5 0 0 0 0\n*CONTROL_TCB_ROT_KEY 2000 0 0 -1 1.2 0 0 0 0 0 }",
        "*CONTROL_ROT_BEZIER { *CONTROL_BEZIER_ROT_KEY 0 0 0 1 0 *CONTROL_BEZIER_ROT_KEY 1000 0 0 -1 0.2 *CONTROL_BEZIER_ROT_KEY 2000 0 0 -1 1.2 }",
    ] {
        let s = animated("*TM_ROW0 1 0 0 *TM_ROW1 0 1 0 *TM_ROW2 0 0 1 *TM_ROW3 0 0 0", body, "");
        let m = s.meshes[0].motion.clone().expect("motion");
        let n = &m.chain[0];
        assert_eq!(n.rotation.interpolation, ase::RotationInterpolation::Tcb, "{body}");
        for (f, deg) in [(0.0, 0.0), (10.0, 0.2f32.to_degrees()), (20.0, 1.4f32.to_degrees())] {
            let v = m.transform_at(f).transform_vector3(Vec3::X);
            assert!((v.y.atan2(v.x).to_degrees() - deg).abs() < 1e-3, "{body}: frame {f}");
        }
        let v = m.transform_at(5.0).transform_vector3(Vec3::X);
        let mid = v.y.atan2(v.x).to_degrees();
        assert!((mid - 0.1f32.to_degrees()).abs() > 0.1, "a spline, not slerp: {mid}");
        assert!(mid > 0.0 && mid < 0.2f32.to_degrees() + 1.0, "{mid}");
    }
    let tcb = animated(
        "",
        "*CONTROL_ROT_TCB { *CONTROL_TCB_ROT_KEY 0 0 0 1 0 0.5 -0.25 1 0 0 *CONTROL_TCB_ROT_KEY 10 0 0 1 1 0 0 0 0 0 }",
        "",
    );
    assert_eq!(tcb.meshes[0].motion.as_ref().expect("motion").chain[0].rotation.keys[0].tcb, [0.5, -0.25, 1.0]);
}

#[test]
fn children_follow_their_animated_parent_through_helpers() {
    // a (mesh) → d (helper) → r (helper, rotating 90° about +z over 10 frames about the origin).
    let text = format!(
        "*SCENE {{ *SCENE_TICKSPERFRAME 100 }}
         *HELPEROBJECT {{ *NODE_NAME \"r\" *HELPER_CLASS \"Dummy\" *NODE_TM {{ *NODE_NAME \"r\" *TM_ROW3 0 0 0 }}
            *BOUNDINGBOX_MIN -1 -1 -1 *BOUNDINGBOX_MAX 1 1 1
            *TM_ANIMATION {{ *NODE_NAME \"r\" *CONTROL_ROT_TRACK {{ *CONTROL_ROT_SAMPLE 0 0 0 1 0 *CONTROL_ROT_SAMPLE 1000 0 0 -1 1.5707963 }} }} }}
         *GEOMOBJECT {{ *NODE_NAME \"a\" *NODE_PARENT \"d\" *NODE_TM {{ *NODE_NAME \"a\" *TM_ROW3 3 0 0 }} {TRIANGLE_MESH} }}
         *HELPEROBJECT {{ *NODE_NAME \"d\" *NODE_PARENT \"r\" *NODE_TM {{ *NODE_NAME \"d\" *TM_ROW3 2 0 0 }} }}"
    );
    let s = parse(&text);
    let m = s.meshes[0].motion.clone().expect("inherits its grandparent's motion");
    assert_eq!(m.chain.iter().map(|n| n.name.as_str()).collect::<Vec<_>>(), ["a", "d", "r"]);
    assert!((m.transform_at(0.0).transform_point3(Vec3::new(3.0, 1.0, 0.0)) - Vec3::new(3.0, 1.0, 0.0)).length() < 1e-5);
    let p = m.transform_at(10.0).transform_point3(Vec3::new(3.0, 0.0, 0.0));
    assert!((p - Vec3::new(0.0, 3.0, 0.0)).length() < 1e-4, "{p}");
    // A parent that is not in the file: animated as a root, with one warning.
    let orphan = animated(
        "*TM_ROW3 0 0 0",
        "*CONTROL_POS_TRACK { *CONTROL_POS_SAMPLE 0 0 0 0 *CONTROL_POS_SAMPLE 1000 1 0 0 }",
        "*NODE_PARENT \"nobody\"",
    );
    assert!(orphan.meshes[0].motion.is_some());
    assert_eq!(orphan.warnings.iter().filter(|w| w.contains("'nobody' is not in the file")).count(), 1, "{:?}", orphan.warnings);
}

#[test]
fn dialect_variants_crlf_tabs_no_colons_edge_flags_missing_and_unknown_blocks_parse_alike() {
    let max = parse(&geom("a", "*MATERIAL_REF 0"));
    let variant = "*GEOMOBJECT\t{\r\n*NODE_NAME\t\"a\"\r\n*MESH_ANIMATION { *MESH { *MESH_NUMVERTEX 99 } }\r\n*MESH\t{\r\n\t*TIMEVALUE\t0\r\n\
        *MESH_NUMVERTEX\t3\r\n*MESH_NUMFACES\t1\r\n*COMMENT \"SURFACETYPE MST_PLANAR\"\r\n*MESH_VERTEX_LIST\t{\r\n*MESH_VERTEX\t0\t0\t0\t0\r\n\
        *MESH_VERTEX\t1\t1\t0\t0\r\n*MESH_VERTEX\t2\t0\t1\t0\r\n}\r\n*MESH_FACE_LIST {\r\n*MESH_FACE\t0\tA:0\tB:\t1\tC:\t2\t*MESH_SMOOTHING\t1\r\n}\r\n\
        *MESH_NUMCVERTEX 0\r\n*MESH_NUMCFACES 0\r\n*MESH_MAPPINGCHANNEL 2 { *MESH_NUMTVERTEX 1 }\r\n}\r\n*UNKNOWN_THING 1 2 \"x\" { { nested } }\r\n}\r\n";
    let v = parse(variant);
    assert_eq!(v.meshes[0].positions, max.meshes[0].positions);
    assert_eq!(v.meshes[0].triangles[0].v, max.meshes[0].triangles[0].v);
    assert_eq!(v.meshes[0].normals, max.meshes[0].normals);
}

#[test]
fn groups_are_flattened_and_utf16le_with_bom_is_decoded() {
    let text = format!("*GROUP \"g\" {{\n{}{}}}\n", geom("a", ""), geom("b", ""));
    assert_eq!(parse(&text).meshes.len(), 2);
    let utf16: Vec<u8> = [0xFF, 0xFE].into_iter().chain(text.encode_utf16().flat_map(u16::to_le_bytes)).collect();
    let s = ase::parse_bytes(&utf16, Path::new("u16.ase")).expect("utf-16 parses");
    assert_eq!(s.meshes.len(), 2);
}

#[test]
fn summary_serializes_the_required_fields_and_displays() {
    let s = parse(&format!("{MATERIALS}{}", geom("a", "*MATERIAL_REF 1")));
    let json = serde_json::to_value(ase::summary(&s)).expect("json");
    for key in ["objects", "triangles", "materials", "textures", "cameras", "lights", "frames"] {
        assert!(json.get(key).is_some(), "{key} missing in {json}");
    }
    assert_eq!(json["objects"], 1);
    assert_eq!(json["triangles"], 1);
    let text = ase::summary(&s).to_string();
    assert!(text.contains("objects    1 (1 triangles, 3 vertices)"), "{text}");
}

// ---- errors ----------------------------------------------------------------------------------

fn assert_error(text: &str, line: u32, column: u32, check: impl Fn(&ErrorKind) -> bool) {
    let e = fail(text);
    assert!(e.kind().is_some_and(&check), "unexpected error kind: {e}");
    assert_eq!(e.position(), Some((line, column)), "{e}");
    assert!(e.to_string().starts_with(&format!("bad.ase:{line}:{column}: ")), "{e}");
}

#[test]
fn unbalanced_braces_are_errors_at_the_offending_position() {
    assert_error("*SCENE {\n *SCENE_FIRSTFRAME 0\n", 3, 1, |k| matches!(k, ErrorKind::UnclosedBlock { open_line: 1 }));
    assert_error("*SCENE { }\n  }", 2, 3, |k| matches!(k, ErrorKind::UnbalancedClose));
    assert_error("*GEOMOBJECT { *UNKNOWN { {\n } ", 2, 4, |k| matches!(k, ErrorKind::UnclosedBlock { open_line: 1 }));
}

#[test]
fn truncated_file_is_an_error() {
    let full = geom("a", "");
    let cut = &full[..full.find("*MESH_VERTEX 2").expect("marker") + 16];
    let e = fail(cut);
    assert!(matches!(e.kind(), Some(ErrorKind::UnexpectedEof { .. })), "{e}");
    let e = fail("*GEOMOBJECT { *NODE_NAME \"never closed");
    assert!(matches!(e.kind(), Some(ErrorKind::UnterminatedString)), "{e}");
    assert_eq!(e.position(), Some((1, 26)));
}

#[test]
fn wrong_counts_and_out_of_range_indices_are_errors() {
    let fewer = geom("a", "").replace("        *MESH_VERTEX 2 0 1 0\n", "");
    assert!(matches!(fail(&fewer).kind(), Some(ErrorKind::WrongCount { declared: 3, found: 2, .. })), "{}", fail(&fewer));
    let past = geom("a", "").replace("*MESH_VERTEX 2 0 1 0", "*MESH_VERTEX 3 0 1 0");
    assert_error(&past, 9, 22, |k| matches!(k, ErrorKind::IndexOutOfRange { index: 3, count: 3, .. }));
    let face = geom("a", "").replace("C: 2", "C: 7");
    assert_error(&face, 12, 36, |k| matches!(k, ErrorKind::FaceIndexOutOfRange { face: 0, vertex: 7, count: 3 }));
    let no_count = geom("a", "").replace("*MESH_NUMVERTEX 3", "");
    assert!(matches!(fail(&no_count).kind(), Some(ErrorKind::MissingCount { .. })));
    let duplicate = geom("a", "").replace("*MESH_VERTEX 2 0 1 0", "*MESH_VERTEX 1 0 1 0");
    assert_error(&duplicate, 9, 22, |k| matches!(k, ErrorKind::Expected { .. }));
    let extra = geom("a", "").replace("*MESH_VERTEX 2 0 1 0", "*MESH_VERTEX 2 0 1 0 *MESH_VERTEX 0 0 0 0");
    assert!(matches!(fail(&extra).kind(), Some(ErrorKind::WrongCount { declared: 3, found: 4, .. })));
    // Entries out of index order are placed by their index.
    let shuffled = geom("a", "")
        .replace("*MESH_VERTEX 0 0 0 0", "*MESH_VERTEX 9 0 0 0")
        .replace("*MESH_VERTEX 2 0 1 0", "*MESH_VERTEX 0 0 1 0")
        .replace("*MESH_VERTEX 9 0 0 0", "*MESH_VERTEX 2 0 0 0");
    assert_eq!(parse(&shuffled).meshes[0].positions, [Vec3::Y, Vec3::X, Vec3::ZERO]);
    let no_corner = geom("a", "").replace("C: 2 ", "");
    assert!(matches!(fail(&no_corner).kind(), Some(ErrorKind::Expected { .. })));
}

#[test]
fn nan_and_malformed_numbers_are_errors_except_nan_uvs_which_warn() {
    let nan = geom("a", "").replace("*MESH_VERTEX 1 1 0 0", "*MESH_VERTEX 1 nan 0 0");
    assert_error(&nan, 8, 24, |k| matches!(k, ErrorKind::NonFinite { .. }));
    let comma = geom("a", "").replace("*MESH_VERTEX 1 1 0 0", "*MESH_VERTEX 1 1,5 0 0");
    assert!(matches!(fail(&comma).kind(), Some(ErrorKind::BadNumber { .. })));
    let uv = "*GEOMOBJECT { *MESH { *MESH_NUMTVERTEX 1 *MESH_TVERTLIST { *MESH_TVERT 0 nan nan 1 } } }";
    let s = parse(uv);
    assert!(s.warnings.iter().any(|w| w.contains("non-finite texture coordinates")));
}

#[test]
fn huge_declared_counts_are_rejected_before_allocating() {
    let huge = geom("a", "").replace("*MESH_NUMVERTEX 3", "*MESH_NUMVERTEX 4000000000");
    assert_error(&huge, 4, 21, |k| matches!(k, ErrorKind::CountTooLarge { count: 4_000_000_000, .. }));
    let deep = format!("{}{}", "*GROUP {".repeat(200), "}".repeat(200));
    assert!(fail(&deep).to_string().contains("nested blocks"));
}

#[test]
fn out_of_range_texture_faces_drop_uvs_with_a_warning() {
    let text = geom("a", "").replace(
        "    }\n}\n\n}",
        "    }\n*MESH_NUMTVERTEX 1\n*MESH_TVERTLIST { *MESH_TVERT 0 0 0 0 }\n*MESH_NUMTVFACES 1\n*MESH_TFACELIST {\n*MESH_TFACE 0 0 0 5 }\n}\n\n}",
    );
    let s = parse(&text);
    assert!(s.meshes[0].uvs.is_empty() && s.meshes[0].triangles[0].uv.is_none(), "{text}");
    assert!(s.warnings.iter().any(|w| w.starts_with("test.ase:") && w.contains("UVs are dropped")), "{:?}", s.warnings);
}

#[test]
fn missing_file_is_an_io_error_naming_it() {
    let e = ase::load(Path::new("/nonexistent/dir/scene.ase")).expect_err("missing");
    assert!(matches!(e, AseError::Io { .. }) && e.to_string().contains("/nonexistent/dir/scene.ase"), "{e}");
}

#[test]
fn w5_text_that_is_not_ase_is_refused_instead_of_read_as_an_empty_scene() {
    let utf16: Vec<u8> = geom("a", "").encode_utf16().flat_map(|u| u.to_le_bytes()).collect();
    for (what, bytes) in [
        ("a password file", b"root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1::/:/usr/sbin/nologin\n".to_vec()),
        ("UTF-16LE without a byte-order mark", utf16.clone()),
        ("NUL bytes", b"*GEOMOBJECT\0{ }".to_vec()),
        ("an empty file", Vec::new()),
        ("unknown keywords only", b"*FOO 1 *BAR { *BAZ }".to_vec()),
    ] {
        let e = ase::parse_bytes(&bytes, Path::new("x.ase")).expect_err(what);
        assert!(matches!(e.kind(), Some(ErrorKind::NotAse(_))), "{what}: {e}");
        assert!(e.to_string().starts_with("x.ase:") && e.to_string().contains("not an ASE file"), "{what}: {e}");
    }
    // The same text with its byte-order mark is ASE, and a file with only a header is an empty scene.
    let with_bom = [&[0xFF, 0xFE][..], &utf16].concat();
    assert_eq!(ase::parse_bytes(&with_bom, Path::new("x.ase")).expect("UTF-16 with BOM").meshes.len(), 1);
    assert!(parse("*3DSMAX_ASCIIEXPORT 200\n*COMMENT \"nothing here\"").meshes.is_empty());
}

#[test]
fn h3_scene_reads_are_bounded_and_binary_streams_refused_early() {
    // /dev/zero is NUL from its first byte: refused after 64 KiB, not read until memory runs out.
    let e = ase::load(Path::new("/dev/zero")).expect_err("/dev/zero");
    assert!(matches!(e.kind(), Some(ErrorKind::NotAse(_))) && e.to_string().contains("/dev/zero"), "{e}");
    let dir = tempfile::tempdir().expect("tempdir");
    // A regular file over the limit is refused by its size, before it is read (sparse: no disk).
    let big = dir.path().join("big.ase");
    std::fs::File::create(&big).and_then(|f| f.set_len(ase::MAX_FILE_BYTES + 1)).expect("sparse file");
    let e = ase::load(&big).expect_err("too large");
    assert!(matches!(e, AseError::TooLarge { .. }) && e.to_string().contains("big.ase"), "{e}");
    // A stream of text that goes on past the limit is refused once it has.
    let fifo = dir.path().join("fifo.ase");
    if std::process::Command::new("mkfifo").arg(&fifo).status().is_ok_and(|s| s.success()) {
        let writer = {
            let fifo = fifo.clone();
            std::thread::spawn(move || {
                use std::io::Write;
                let mut f = std::fs::OpenOptions::new().write(true).open(&fifo).expect("open fifo");
                let chunk = vec![b' '; 1 << 16];
                for _ in 0..64 {
                    if f.write_all(&chunk).is_err() {
                        break;
                    }
                }
            })
        };
        let e = ase::read_bounded(&fifo, 1 << 20).expect_err("stream past the limit");
        assert!(matches!(e, AseError::TooLarge { limit: 1_048_576, .. }), "{e}");
        drop(e);
        writer.join().expect("writer");
    }
}

#[test]
fn minor_a_face_index_of_2_pow_32_is_reported_as_written() {
    let text = geom("a", "").replace("A: 0 B: 1", "A: 4294967296 B: 1");
    let e = fail(&text);
    assert!(matches!(e.kind(), Some(ErrorKind::FaceIndexOutOfRange { vertex: 4_294_967_296, .. })), "{e}");
    assert!(e.to_string().contains("vertex 4294967296"), "{e}");
}

#[test]
fn minor_a_huge_bad_token_is_cut_in_the_message() {
    let token = "x".repeat(5_000_000);
    let text = geom("a", "").replace("*MESH_VERTEX 1 1 0 0", &format!("*MESH_VERTEX 1 {token} 0 0"));
    let message = fail(&text).to_string();
    assert!(message.len() < 300 && message.contains("(5000000 bytes)"), "{} bytes: {}", message.len(), &message[..200]);
    let keyword = format!("*GEOMOBJECT {{ *MESH {{ *MESH_NUMVERTEX *{token} }} }}");
    let message = fail(&keyword).to_string();
    assert!(message.len() < 300 && message.contains("found *xxx"), "{} bytes: {}", message.len(), &message[..200]);
}
