//! The ASE corpus (`shared/corpus/ase`, see its SOURCES.md): every file parses or fails with a
//! precise message, and the known quirks come out as documented in docs/ase.md. Tests skip
//! (pass with a note) when the corpus is not present.

use std::path::{Path, PathBuf};

use ase_scene as ase;
use ase_scene::AseError;
use ase_scene::{LightKind, Scene};
use glam::Vec3;

const CORPUS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/corpus/ase");

fn corpus_file(rel: &str) -> Option<PathBuf> {
    let p = Path::new(CORPUS).join(rel);
    if p.is_file() {
        Some(p)
    } else {
        eprintln!("corpus file {} not present; skipping", p.display());
        None
    }
}

fn load(rel: &str) -> Option<Scene> {
    let p = corpus_file(rel)?;
    Some(ase::load(&p).unwrap_or_else(|e| panic!("{rel} should parse: {e}")))
}

fn ase_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else { return };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            ase_files(&p, out);
        } else if p.extension().and_then(|x| x.to_str()).is_some_and(|x| x.eq_ignore_ascii_case("ase")) {
            out.push(p);
        }
    }
}

#[test]
fn every_corpus_file_parses_or_fails_with_file_line_and_column() {
    let mut files = Vec::new();
    ase_files(Path::new(CORPUS), &mut files);
    if files.is_empty() {
        eprintln!("corpus not present at {CORPUS}; skipping");
        return;
    }
    files.sort();
    let mut parsed = 0;
    for f in &files {
        match ase::load(f) {
            Ok(scene) => {
                parsed += 1;
                let s = ase::summary(&scene);
                eprintln!(
                    "{}: {} objects, {} triangles, {} materials, {} warnings",
                    f.display(),
                    s.objects,
                    s.triangles,
                    s.materials,
                    s.warnings.len()
                );
                for w in &scene.warnings {
                    eprintln!("    {w}");
                }
                for m in &scene.meshes {
                    assert!(m.positions.iter().all(|p| p.is_finite()), "{}: non-finite vertex in {}", f.display(), m.name);
                    assert!(m.normals.is_empty() || m.normals.len() == m.triangles.len());
                    for n in m.normals.iter().flatten() {
                        assert!((n.length() - 1.0).abs() < 1e-3, "{}: normal {n} of {} is not unit", f.display(), m.name);
                    }
                    for t in &m.triangles {
                        assert!(t.v.iter().all(|&v| (v as usize) < m.positions.len()));
                        assert!((t.material as usize) < scene.materials.len());
                        if let Some(uv) = t.uv {
                            assert!(uv.iter().all(|&i| (i as usize) < m.uvs.len()));
                        }
                    }
                }
            }
            Err(e) => {
                let msg = e.to_string();
                eprintln!("{}: error {msg}", f.display());
                assert!(matches!(e, AseError::Parse { .. }), "{msg}");
                assert!(msg.starts_with(&f.display().to_string()), "message names the file: {msg}");
            }
        }
    }
    assert!(parsed >= files.len() - 1, "only {parsed} of {} corpus files parsed", files.len());
}

fn geometric(m: &ase_scene::Mesh, t: &ase_scene::Triangle) -> Vec3 {
    let p = t.v.map(|i| m.positions[i as usize]);
    (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero()
}

/// Mean cosine between shading normals and geometric normals over non-degenerate faces.
fn normal_agreement(scene: &Scene) -> f32 {
    let (mut sum, mut n) = (0.0, 0);
    for m in &scene.meshes {
        for (t, ns) in m.triangles.iter().zip(&m.normals) {
            let g = geometric(m, t);
            if g != Vec3::ZERO {
                sum += ns.iter().map(|c| c.dot(g)).sum::<f32>() / 3.0;
                n += 1;
            }
        }
    }
    assert!(n > 0, "scene has shading normals");
    sum / n as f32
}

#[test]
fn three_cubes_green_has_three_objects_and_three_materials() {
    let Some(s) = load("assimp/ASE/ThreeCubesGreen.ASE") else { return };
    let sum = ase::summary(&s);
    assert_eq!((sum.objects, sum.triangles, sum.materials, sum.frames), (3, 36, 3, 101));
    assert_eq!(s.materials[0].name, "02 - Default");
    assert!((s.materials[0].diffuse - Vec3::new(0.6510, 0.2902, 0.0)).length() < 1e-6);
    assert!((s.materials[0].shine - 0.1).abs() < 1e-6);
}

#[test]
fn utf16le_copy_parses_to_the_same_scene_as_the_utf8_file() {
    let (Some(a), Some(b)) = (load("assimp/ASE/ThreeCubesGreen.ASE"), load("assimp/ASE/ThreeCubesGreen_UTF16LE.ASE")) else {
        return;
    };
    assert_eq!(a.materials, b.materials);
    assert_eq!(a.meshes.len(), b.meshes.len());
    for (x, y) in a.meshes.iter().zip(&b.meshes) {
        assert_eq!(
            (&x.name, &x.positions, &x.triangles, &x.normals, &x.uvs),
            (&y.name, &y.positions, &y.triangles, &y.normals, &y.uvs)
        );
    }
    assert_eq!(a.frames, b.frames);
}

#[test]
fn blender_249_vehicle_with_mesh_numcfaces_parses_with_world_space_normals() {
    let Some(s) = load("unvanquished-vega/vehicle.ase") else { return };
    let sum = ase::summary(&s);
    assert_eq!((sum.objects, sum.triangles), (10, 2868));
    assert!(normal_agreement(&s) > 0.9, "{}", normal_agreement(&s));
    // Textures named by engine path resolve to the file beside the scene.
    let hull =
        s.materials.iter().filter_map(|m| m.diffuse_map.as_ref()).find(|t| t.bitmap.ends_with("hull.png")).expect("hull map");
    assert!(hull.path.as_ref().is_some_and(|p| p.ends_with("hull.png")));
}

#[test]
fn console_with_singular_node_tm_has_finite_vertices_and_normals_agreeing_with_geometry() {
    let Some(s) = load("unvanquished-vega/console.ase") else { return };
    for m in &s.meshes {
        assert!(m.positions.iter().all(|p| p.is_finite()));
        assert!(m.normals.iter().flatten().all(|n| n.is_finite() && (n.length() - 1.0).abs() < 1e-3));
    }
    // Smooth-shaded hard-surface model: its vertex normals average across sharp edges, so the
    // agreement is lower than for faceted meshes (0.71), but far above the rotated reading.
    assert!(normal_agreement(&s) > 0.6, "{}", normal_agreement(&s));
    // `console_base` has no extension; it resolves to console_base.png.
    let maps: Vec<_> = s.materials.iter().filter_map(|m| m.diffuse_map.as_ref()).collect();
    assert!(maps.iter().any(|t| t.path.as_ref().is_some_and(|p| p.ends_with("console_base.png"))), "{maps:?}");
}

#[test]
fn object_space_normals_of_gauge_needle_are_rotated_into_world_space() {
    let Some(s) = load("darkradiant/gauge_needle.ase") else { return };
    assert!(normal_agreement(&s) > 0.95, "{}", normal_agreement(&s));
}

#[test]
fn max_native_object_space_normals_agree_with_geometry_after_rotation() {
    for f in ["unvanquished-vega/terminal1.ase", "unvanquished-vega/ceilinglight2.ase"] {
        let Some(s) = load(f) else { return };
        assert!(normal_agreement(&s) > 0.9, "{f}: {}", normal_agreement(&s));
    }
}

#[test]
fn invalid_uv_index_drops_the_uvs_with_a_warning_naming_the_line() {
    let Some(s) = load("assimp/ASE/invalid/InvalidUVIndex.ase") else { return };
    let m = &s.meshes[0];
    assert!(m.uvs.is_empty() && m.triangles.iter().all(|t| t.uv.is_none()));
    assert!(s.warnings.iter().any(|w| w.contains("InvalidUVIndex.ase:35:") && w.contains("UVs are dropped")), "{:?}", s.warnings);
}

#[test]
fn unclosed_material_list_of_mundo_tree_is_closed_at_the_first_object_with_a_warning() {
    let Some(s) = load("unvanquished-station15/mundo_tree2a.ase") else { return };
    assert!(s.warnings.iter().any(|w| w.contains(":103:") && w.contains("MATERIAL_LIST")), "{:?}", s.warnings);
    // The Multi/Sub-Object material expands to its two submaterials, chosen by MESH_MTLID.
    let names: Vec<_> = s.materials.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["models/station15/mundo_tree2_bark", "models/station15/mundo_tree2_leaves"]);
    let used: std::collections::BTreeSet<u32> = s.meshes[0].triangles.iter().map(|t| t.material).collect();
    assert_eq!(used.into_iter().collect::<Vec<_>>(), [0, 1]);
    // `*BITMAP "None"` is no texture (and no warning); the misspelt ticks keyword is ignored.
    assert!(s.materials.iter().all(|m| m.diffuse_map.is_none()));
    assert_eq!(s.frames.ticks_per_frame, 160);
}

#[test]
fn standard_material_ignores_mesh_mtlids_in_ceilinglight() {
    let Some(s) = load("unvanquished-vega/ceilinglight2.ase") else { return };
    assert_eq!(s.materials.len(), 8, "material 0 plus the 7 submaterials of material 1");
    assert!(s.meshes[0].triangles.iter().all(|t| t.material == 0));
}

#[test]
fn object_without_material_ref_gets_the_grey_default_material() {
    let Some(s) = load("darkradiant/testcube_without_material_ref.ase") else { return };
    let m = s.meshes[0].triangles[0].material as usize;
    assert_eq!(m, s.materials.len() - 1);
    assert_eq!(s.materials[m], ase_scene::Material::default());
}

#[test]
fn q3map2_per_vertex_normals_and_tab_separated_faces_are_read() {
    let Some(s) = load("unvanquished-station15/tree01a.ase") else { return };
    assert_eq!(ase::summary(&s).objects, 4);
    assert!(normal_agreement(&s) > 0.5, "{}", normal_agreement(&s));
}

#[test]
fn target_camera_looks_along_minus_z_at_its_target() {
    let Some(s) = load("assimp/ASE/TargetCameraAnim.ase") else { return };
    let c = &s.cameras[0];
    let target = Vec3::new(14.4292, 28.2159, 0.0);
    let view = -c.orientation.z_axis;
    assert!(view.dot((target - c.position).normalize()) > 0.9999, "{view}");
    assert!((c.orientation.y_axis - Vec3::Z).length() < 1e-3, "3ds Max is Z-up: {}", c.orientation.y_axis);
    // The file writes 0.7854, π/4 rounded to 4 decimals.
    assert!((c.fov_x - std::f32::consts::FRAC_PI_4).abs() < 1e-5);
    assert!(c.motion.is_some(), "position track");
}

/// The `*CONTROL_POS_SAMPLE` keys of the `*TM_ANIMATION` of `node` in `text`, as (frame, position).
fn position_samples(text: &str, node: &str) -> Vec<(f32, Vec3)> {
    let start = text.find(&format!("*TM_ANIMATION {{\n\t\t*NODE_NAME \"{node}\"")).expect("track");
    let block = &text[start..];
    let end = block[1..].find("*TM_ANIMATION").map_or(block.len(), |e| e + 1);
    block[..end]
        .lines()
        .filter(|l| l.contains("*CONTROL_POS_SAMPLE"))
        .map(|l| {
            let v: Vec<f32> = l.split_whitespace().skip(1).map(|x| x.parse().expect("number")).collect();
            (v[0] / 160.0, Vec3::new(v[1], v[2], v[3]))
        })
        .collect()
}

/// The camera's rotation track alone (relative keys accumulated with 3ds Max's handedness) keeps
/// it aimed at its separately animated target: the check that fixes the sign and the order of
/// the accumulation.
#[test]
fn target_camera_rotation_track_keeps_it_aimed_at_its_animated_target() {
    let Some(path) = corpus_file("assimp/ASE/TargetCameraAnim.ase") else { return };
    let text = std::fs::read_to_string(&path).expect("read");
    let s = ase::load(&path).expect("parses");
    let c = &s.cameras[0];
    let m = c.motion.as_ref().expect("animated");
    let target = position_samples(&text, "Camera01.Target");
    assert!(target.len() > 20);
    let at = |f: f32| {
        let i = target.iter().rposition(|k| k.0 <= f).unwrap_or(0);
        match target.get(i + 1) {
            Some(n) => target[i].1.lerp(n.1, (f - target[i].0) / (n.0 - target[i].0)),
            None => target[i].1,
        }
    };
    for frame in (0..=100).step_by(5) {
        let f = frame as f32;
        let xf = m.transform_at(f);
        let eye = xf.transform_point3(c.position);
        let view = (xf.matrix3 * -c.orientation.z_axis).normalize();
        let angle = view.dot((at(f) - eye).normalize()).clamp(-1.0, 1.0).acos().to_degrees();
        assert!(angle < 0.5, "frame {frame}: the camera misses its target by {angle}°");
    }
}

#[test]
fn rotating_cube_turns_about_x_from_its_export_pose() {
    let Some(s) = load("assimp/ASE/RotatingCube.ASE") else { return };
    let m = s.meshes[0].motion.as_ref().expect("rotation track");
    let at0 = m.transform_at(0.0);
    assert!(at0.matrix3.abs_diff_eq(glam::Mat3A::IDENTITY, 2e-4), "frame 0 is the export pose: {at0:?}");
    let later = m.transform_at(60.0);
    let axis_image = later.matrix3 * glam::Vec3A::X;
    assert!((axis_image - glam::Vec3A::X).length() < 1e-4, "the rotation axis is x");
    assert!((later.matrix3 * glam::Vec3A::Y - glam::Vec3A::Y).length() > 0.05, "and it turns");
}

/// The biped of MotionCaptureROM hangs from 5 helpers through 30 `*NODE_PARENT` links with
/// parent-relative tracks; composed through the hierarchy every part is at its stored pose at
/// the export frame (0), and parts joined at frame 0 stay joined at frame 600.
#[test]
fn motion_capture_biped_composes_its_hierarchy_to_the_export_pose() {
    let Some(s) = load("assimp/ASE/MotionCaptureROM.ase") else { return };
    let animated: Vec<&ase::Mesh> = s.meshes.iter().filter(|m| m.motion.is_some()).collect();
    assert!(animated.len() >= 20, "{}", animated.len());
    for m in &animated {
        let xf = m.motion.as_ref().expect("motion").transform_at(0.0);
        for p in &m.positions {
            let q = xf.transform_point3(*p);
            assert!((q - *p).length() < 0.02 * (1.0 + p.length()), "{}: {p} moves to {q} at frame 0", m.name);
        }
    }
    assert!(!s.warnings.iter().any(|w| w.contains("not in the file")), "{:?}", s.warnings);
}

#[test]
fn anim2_lights_are_two_directionals_and_a_skylight_and_box02_has_all_three_tracks() {
    let Some(s) = load("assimp/ASE/anim2.ASE") else { return };
    let kinds: Vec<LightKind> = s.lights.iter().map(|l| l.kind).collect();
    assert_eq!(kinds, [LightKind::FreeDirect, LightKind::FreeDirect, LightKind::Sky]);
    let d = &s.lights[0];
    assert!((d.direction - Vec3::new(0.0, 0.8493, -0.5278)).length() < 1e-3, "{}", d.direction);
    assert_eq!((d.hotspot, d.falloff), (43.0, 45.0));
    let m = s.meshes.iter().find(|m| m.name == "Box02").expect("Box02");
    let n = &m.motion.as_ref().expect("animated").chain[0];
    assert!(!n.scale_keys.is_empty() && !n.position_keys.is_empty() && !n.rotation.keys.is_empty());
    assert_eq!(n.scale_keys[0].frame, 0.0);
    assert_eq!(n.scale_keys[1].frame, 10.0, "1600 ticks at 160 ticks per frame");
}

#[test]
fn relative_windows_texture_path_resolves_in_the_uv_transform_files() {
    let Some(s) = load("assimp/ASE/TestUVTransform/UVTransform_ScaleUV2x_Rotate45.ASE") else { return };
    let t = s.materials[0].diffuse_map.as_ref().expect("diffuse map");
    assert!(t.path.as_ref().is_some_and(|p| p.ends_with("UVTransformTestImg.png") && p.is_file()), "{t:?}");
    assert_eq!((t.uv.tiling.x, t.uv.tiling.y), (2.0, 2.0));
    assert!((t.uv.angle - std::f32::consts::FRAC_PI_4).abs() < 1e-5, "the file writes 0.7854");
}

/// AC3D's exporter writes its own y-up axes: read as they are, the rifles stand on their butts.
/// Turned to 3ds Max's z up, their long axis is horizontal and the normals still agree with the
/// geometry.
#[test]
fn ac3d_rifles_written_y_up_are_turned_to_z_up() {
    for f in ["assimp-nonbsd/Rifle.ase", "assimp-nonbsd/Rifle2.ase"] {
        let Some(s) = load(f) else { return };
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for p in s.meshes.iter().flat_map(|m| &m.positions) {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        let e = hi - lo;
        assert!(e.z < 0.5 * e.y && e.x < e.z, "{f}: extent {e}");
        assert!(normal_agreement(&s) > 0.5, "{f}: {}", normal_agreement(&s));
    }
}
