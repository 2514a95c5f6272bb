//! The Standard material's specular, glossiness and opacity maps, each on a small scene read from
//! ASE text with its bitmap written beside it, rendered end to end.

use std::path::Path;

use glam::{Vec2, Vec3};
use render::film::Film;
use render::microstructure::CacheOptions;
use render::scene::{Light, LightKind, Scene};
use render::settings::{Lighting, RenderSettings};
use render::testing::look_at_camera;

/// A 16 × 16 grey-level PNG: `left` on the columns u < ½, `right` on the others.
fn halves(path: &Path, left: u8, right: u8) {
    image::GrayImage::from_fn(16, 16, |x, _| image::Luma([if x < 8 { left } else { right }])).save(path).expect("write bitmap");
}

/// A 2 × 2 quad at z = 0 (u along x, v along y) with the material `material` (a `*MATERIAL 0`
/// body), and, when `occluder` is given, a floor 1 below it with a white Lambertian material.
fn scene(dir: &Path, material: &str, occluder: bool) -> Scene {
    let floor = if occluder {
        r#"*GEOMOBJECT { *NODE_NAME "floor" *MESH { *MESH_NUMVERTEX 4 *MESH_NUMFACES 2
            *MESH_VERTEX_LIST { *MESH_VERTEX 0 -5 -5 -1 *MESH_VERTEX 1 5 -5 -1 *MESH_VERTEX 2 5 5 -1 *MESH_VERTEX 3 -5 5 -1 }
            *MESH_FACE_LIST { *MESH_FACE 0: A: 0 B: 1 C: 2 *MESH_FACE 1: A: 0 B: 2 C: 3 } } *MATERIAL_REF 1 }"#
    } else {
        ""
    };
    let text = format!(
        r#"*3DSMAX_ASCIIEXPORT 200
*MATERIAL_LIST {{ *MATERIAL_COUNT 2
  *MATERIAL 0 {{ *MATERIAL_NAME "mapped" {material} }}
  *MATERIAL 1 {{ *MATERIAL_NAME "white" *MATERIAL_DIFFUSE 1 1 1 }} }}
*GEOMOBJECT {{ *NODE_NAME "quad" *MESH {{ *MESH_NUMVERTEX 4 *MESH_NUMFACES 2
    *MESH_VERTEX_LIST {{ *MESH_VERTEX 0 -1 -1 0 *MESH_VERTEX 1 1 -1 0 *MESH_VERTEX 2 1 1 0 *MESH_VERTEX 3 -1 1 0 }}
    *MESH_FACE_LIST {{ *MESH_FACE 0: A: 0 B: 1 C: 2 *MESH_FACE 1: A: 0 B: 2 C: 3 }}
    *MESH_NUMTVERTEX 4 *MESH_TVERTLIST {{ *MESH_TVERT 0 0 0 0 *MESH_TVERT 1 1 0 0 *MESH_TVERT 2 1 1 0 *MESH_TVERT 3 0 1 0 }}
    *MESH_NUMTVFACES 2 *MESH_TFACELIST {{ *MESH_TFACE 0 0 1 2 *MESH_TFACE 1 0 2 3 }} }} *MATERIAL_REF 0 }}
{floor}
"#
    );
    let path = dir.join("maps.ase");
    std::fs::write(&path, &text).expect("write scene");
    let s = render::ase::load(&path).expect("scene parses");
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    s
}

/// A directional light travelling along `direction` with irradiance `e`, everywhere.
fn sun(direction: Vec3, e: f32) -> Light {
    Light { kind: LightKind::FreeDirect, direction: direction.normalize(), ..Light::omni("sun", Vec3::ZERO, Vec3::ONE, e) }
}

fn render(scene: &Scene, spp: u32) -> Film {
    let s = RenderSettings {
        width: 32,
        height: 32,
        spp,
        max_depth: 1,
        lighting: Lighting { default_light: false, ..Lighting::default() },
        ..Default::default()
    };
    let (film, stats, _) = render::pipeline::render_frame(scene, 0, &s, &CacheOptions::for_scene(&scene.source)).expect("render");
    assert_eq!(stats.nonfinite_samples, 0);
    film
}

/// The mean red value over the pixels whose centre ray hits the quad at texture u in `u0..u1`
/// (v in 0.1..0.9).
fn mean_over_u(film: &Film, scene: &Scene, u0: f32, u1: f32) -> f32 {
    let fs = render::frame::FrameScene::new(
        scene,
        0,
        &RenderSettings { width: film.width, height: film.height, ..Default::default() },
    );
    let (mut sum, mut n) = (0.0, 0);
    for y in 0..film.height {
        for x in 0..film.width {
            let ray = fs.camera.generate_ray(Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
            let t = -ray.origin.z / ray.direction.z;
            let p = ray.at(t);
            let (u, v) = (0.5 * (p.x + 1.0), 0.5 * (p.y + 1.0));
            if t > 0.0 && (u0..u1).contains(&u) && (0.1..0.9).contains(&v) {
                sum += film.get(x, y).x;
                n += 1;
            }
        }
    }
    assert!(n >= 10, "only {n} pixels in u {u0}..{u1}");
    sum / n as f32
}

/// Camera far along (0, −sin 30°, cos 30°) and a sun from the mirror direction: every point of
/// the quad reflects the sun towards the camera through the peak of its specular lobe.
fn mirror_setup(s: &mut Scene) {
    let view = Vec3::new(0.0, -30f32.to_radians().sin(), 30f32.to_radians().cos());
    s.cameras = vec![look_at_camera(100.0 * view, Vec3::ZERO, 0.025)];
    s.lights = vec![sun(-Vec3::new(0.0, -view.y, view.z), 1.0)];
}

#[test]
fn specular_map_sets_the_specular_colour() {
    let dir = tempfile::tempdir().unwrap();
    halves(&dir.path().join("spec.png"), 255, 0);
    let mut s = scene(
        dir.path(),
        r#"*MATERIAL_DIFFUSE 0 0 0 *MATERIAL_SPECULAR 0 0 0 *MATERIAL_SHINE 0.6 *MATERIAL_SHINESTRENGTH 1
           *MAP_SPECULAR { *MAP_CLASS "Bitmap" *BITMAP "spec.png" *MAP_AMOUNT 1 }"#,
        false,
    );
    mirror_setup(&mut s);
    let film = render(&s, 4);
    let (white, black) = (mean_over_u(&film, &s, 0.1, 0.4), mean_over_u(&film, &s, 0.6, 0.9));
    assert!(white > 0.1, "the white half of the map reflects the sun: {white}");
    assert_eq!(black, 0.0, "the black half has no specular colour (and no diffuse)");
}

#[test]
fn shine_map_sets_the_glossiness_through_the_shine_mapping() {
    let dir = tempfile::tempdir().unwrap();
    halves(&dir.path().join("gloss.png"), 255, 0);
    let mut s = scene(
        dir.path(),
        r#"*MATERIAL_DIFFUSE 0 0 0 *MATERIAL_SPECULAR 1 1 1 *MATERIAL_SHINE 0.5 *MATERIAL_SHINESTRENGTH 1
           *MAP_SHINE { *MAP_CLASS "Bitmap" *BITMAP "gloss.png" *MAP_AMOUNT 1 }"#,
        false,
    );
    mirror_setup(&mut s);
    let film = render(&s, 4);
    let (glossy, rough) = (mean_over_u(&film, &s, 0.1, 0.4), mean_over_u(&film, &s, 0.6, 0.9));
    // At the lobe's peak the radiance goes as D(n) = 1/(π α²): shine 1 gives α = 0.044, shine 0
    // gives α = 0.82 (docs/rendering.md), a ratio of about 350 (the Fresnel and masking terms
    // differ little at 30°).
    let (a1, a0) = (render::bsdf::shine_to_alpha(1.0), render::bsdf::shine_to_alpha(0.0));
    let expect = (a0 * a0) / (a1 * a1);
    assert!(rough > 0.0 && glossy / rough > 0.5 * expect && glossy / rough < 2.0 * expect, "{glossy} / {rough} vs {expect}");
}

#[test]
fn opacity_map_cuts_out_the_surface_for_camera_and_shadow_rays() {
    let dir = tempfile::tempdir().unwrap();
    // Left half opaque (white), right half clear (black); the quad itself is black.
    halves(&dir.path().join("mask.png"), 255, 0);
    let mut s = scene(dir.path(), r#"*MATERIAL_DIFFUSE 0 0 0 *MAP_OPACITY { *MAP_CLASS "Bitmap" *BITMAP "mask.png" }"#, true);
    s.cameras = vec![look_at_camera(Vec3::new(0.0, -0.001, 20.0), Vec3::ZERO, 0.12)];
    s.lights = vec![sun(-Vec3::Z, std::f32::consts::PI)];
    let film = render(&s, 4);
    // Straight down: the opaque half is the black quad, the clear half shows the floor lit
    // through it (white Lambertian under irradiance π: radiance 1).
    assert_eq!(mean_over_u(&film, &s, 0.1, 0.4), 0.0);
    let clear = mean_over_u(&film, &s, 0.6, 0.9);
    assert!((clear - 1.0).abs() < 1e-3, "{clear}");

    // Uniform opacity ½ (128/255): half of the camera rays stop at the black quad, the others
    // see the floor, which the shadow rays reach through the quad with transmittance ½: the
    // mean is (1 − o)², 0.248. Opaque shadows would give 0, ignored cut-outs (1 − o) = 0.498.
    halves(&dir.path().join("mask.png"), 128, 128);
    let mut s = scene(dir.path(), r#"*MATERIAL_DIFFUSE 0 0 0 *MAP_OPACITY { *MAP_CLASS "Bitmap" *BITMAP "mask.png" }"#, true);
    s.cameras = vec![look_at_camera(Vec3::new(0.0, -0.001, 20.0), Vec3::ZERO, 0.12)];
    s.lights = vec![sun(-Vec3::Z, std::f32::consts::PI)];
    let film = render(&s, 16);
    let m = mean_over_u(&film, &s, 0.1, 0.9);
    let clear = 1.0 - 128.0 / 255.0;
    assert!((m - clear * clear).abs() < 0.02, "{m} vs {}", clear * clear);
}

#[test]
fn a_ray_past_64_cut_out_surfaces_is_blocked_not_escaping() {
    // 70 black quads stacked 0.01 apart, each of uniform opacity 1/255: a camera ray passes
    // each with probability 254/255, so most pass the 64 the renderer follows. Such a ray used
    // to be taken as escaping (it saw the white background); it is blocked there, as shadow rays
    // are, and the image is black.
    let dir = tempfile::tempdir().unwrap();
    halves(&dir.path().join("mask.png"), 1, 1);
    let mut objects = String::new();
    for k in 0..70 {
        let z = -0.01 * k as f32;
        objects += &format!(
            r#"*GEOMOBJECT {{ *NODE_NAME "q{k}" *MESH {{ *MESH_NUMVERTEX 4 *MESH_NUMFACES 2
    *MESH_VERTEX_LIST {{ *MESH_VERTEX 0 -1 -1 {z} *MESH_VERTEX 1 1 -1 {z} *MESH_VERTEX 2 1 1 {z} *MESH_VERTEX 3 -1 1 {z} }}
    *MESH_FACE_LIST {{ *MESH_FACE 0: A: 0 B: 1 C: 2 *MESH_FACE 1: A: 0 B: 2 C: 3 }}
    *MESH_NUMTVERTEX 4 *MESH_TVERTLIST {{ *MESH_TVERT 0 0 0 0 *MESH_TVERT 1 1 0 0 *MESH_TVERT 2 1 1 0 *MESH_TVERT 3 0 1 0 }}
    *MESH_NUMTVFACES 2 *MESH_TFACELIST {{ *MESH_TFACE 0 0 1 2 *MESH_TFACE 1 0 2 3 }} }} *MATERIAL_REF 0 }}
"#
        );
    }
    let text = format!(
        r#"*3DSMAX_ASCIIEXPORT 200
*MATERIAL_LIST {{ *MATERIAL_COUNT 1
  *MATERIAL 0 {{ *MATERIAL_NAME "veil" *MATERIAL_DIFFUSE 0 0 0 *MATERIAL_SPECULAR 0 0 0
    *MAP_OPACITY {{ *MAP_CLASS "Bitmap" *BITMAP "mask.png" }} }} }}
{objects}"#
    );
    let path = dir.path().join("stack.ase");
    std::fs::write(&path, text).unwrap();
    let mut s = render::ase::load(&path).expect("scene parses");
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    s.cameras = vec![look_at_camera(Vec3::new(0.0, -0.001, 20.0), Vec3::ZERO, 0.05)];
    s.lights = Vec::new();
    let settings = RenderSettings {
        width: 16,
        height: 16,
        spp: 4,
        max_depth: 1,
        lighting: Lighting { default_light: false, background: Some(Vec3::ONE), environment: None },
        ..Default::default()
    };
    let (film, stats, _) = render::pipeline::render_frame(&s, 0, &settings, &CacheOptions::for_scene(&s.source)).expect("render");
    assert_eq!(stats.nonfinite_samples, 0);
    // Every pixel looks at the stack (its 2 × 2 covers the view); rays that stop at a quad see
    // black, rays past 64 quads are blocked.
    let bright = film.pixels.iter().filter(|p| p.max_element() > 0.0).count();
    assert_eq!(bright, 0, "{bright} of {} pixels see the background through 70 cut-out quads", film.pixels.len());
    // The same scene with the stack cut to 10 quads lets most rays through to the background.
    s.meshes.truncate(10);
    let (film, _, _) = render::pipeline::render_frame(&s, 0, &settings, &CacheOptions::for_scene(&s.source)).expect("render");
    let mean = film.pixels.iter().map(|p| p.x).sum::<f32>() / film.pixels.len() as f32;
    let expect = (254.0f32 / 255.0).powi(10);
    assert!((mean - expect).abs() < 0.05, "{mean} vs {expect}");
}
