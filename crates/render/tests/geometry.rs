//! Ray–triangle watertightness and the camera conventions.

use glam::{Mat3, Vec2, Vec3};
use rand_core::{RngCore, SeedableRng};
use rand_pcg::Pcg32;
use render::bvh::Accel;
use render::camera::PinholeCamera;
use render::film::Film;
use render::geometry::Ray;
use render::microstructure::CacheOptions;
use render::scene::{Camera, Material, Scene};
use render::settings::RenderSettings;
use render::testing::uv_sphere;

/// Renders frame 0 (these scenes have no microstructure material, so no file is written).
fn render_frame(scene: &Scene, frame: u32, settings: &RenderSettings) -> (Film, render::integrator::RenderStats) {
    let cache = CacheOptions::for_scene(&scene.source);
    let (film, stats, _) = render::pipeline::render_frame(scene, frame, settings, &cache).expect("render");
    (film, stats)
}

fn uniform(rng: &mut Pcg32) -> f32 {
    (rng.next_u32() >> 8) as f32 / 16_777_216.0
}

fn uniform_dir(rng: &mut Pcg32) -> Vec3 {
    let z = 1.0 - 2.0 * uniform(rng);
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * std::f32::consts::PI * uniform(rng);
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// pbrt-v4's watertightness test: rays from points inside a closed sphere mesh (vertices
/// jittered so edges are not axis-aligned) must all hit, including rays aimed exactly at
/// vertices and edge midpoints, where non-watertight tests leak.
#[test]
fn rays_from_inside_a_closed_mesh_all_hit() {
    let mut mesh = uv_sphere(Vec3::new(0.3, -0.2, 0.1), 2.0, 24, 48, 0);
    let mut rng = Pcg32::seed_from_u64(42);
    let c = Vec3::new(0.3, -0.2, 0.1);
    // Move every vertex radially by a function of its position, so that coincident vertices
    // (poles, seam) move together and the mesh stays closed.
    for p in &mut mesh.positions {
        let d = *p - c;
        *p = c + d * (1.0 + 0.04 * (7.0 * d.x + 3.0 * d.y).sin() * (5.0 * d.z).cos());
    }
    let accel = Accel::build(std::slice::from_ref(&mesh));
    let mut targets: Vec<Vec3> = mesh.positions.clone();
    for t in &mesh.triangles {
        let p = t.v.map(|i| mesh.positions[i as usize]);
        targets.extend([0.5 * (p[0] + p[1]), 0.5 * (p[1] + p[2]), 0.5 * (p[2] + p[0])]);
    }
    let mut misses = 0;
    let mut total = 0;
    for i in 0..100_000 {
        let o = c + uniform_dir(&mut rng) * 1.5 * uniform(&mut rng);
        let d = if i % 2 == 0 { (targets[i / 2 % targets.len()] - o).normalize() } else { uniform_dir(&mut rng) };
        total += 1;
        if accel.intersect(&Ray::new(o, d), f32::INFINITY).is_none() {
            misses += 1;
        }
    }
    assert_eq!(misses, 0, "{misses} of {total} rays escaped the closed mesh");
}

/// Renders a black unit sphere in front of a white background and returns the centroid (in
/// pixels) of the dark pixels.
fn dark_centroid(camera: Camera, target: Vec3, size: u32) -> Vec2 {
    let scene = Scene {
        background: Vec3::ONE,
        materials: vec![Material { diffuse: Vec3::ZERO, ..Material::default() }],
        meshes: vec![uv_sphere(target, 0.5, 16, 32, 0)],
        cameras: vec![camera],
        ..Scene::default()
    };
    let s = RenderSettings { width: size, height: size, spp: 4, max_depth: 1, ..Default::default() };
    let (film, _) = render_frame(&scene, 0, &s);
    let (mut sum, mut n) = (Vec2::ZERO, 0.0);
    for y in 0..size {
        for x in 0..size {
            let v = film.get(x, y).x;
            let w = 1.0 - v.clamp(0.0, 1.0);
            sum += w * Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
            n += w;
        }
    }
    assert!(n > 4.0, "the sphere must be visible");
    sum / n
}

/// A camera as 3ds Max exports it: position and node rotation (columns = camera x, y, z); it
/// looks along −z.
fn max_camera(rotation: Mat3) -> Camera {
    Camera { name: "cam".into(), position: Vec3::new(1.0, 2.0, 3.0), orientation: rotation, fov_x: 0.8, motion: None }
}

#[test]
fn object_on_the_camera_axis_lands_in_the_image_centre() {
    let rot = Mat3::from_rotation_x(1.2) * Mat3::from_rotation_z(0.5);
    let cam = max_camera(rot);
    let target = cam.position - 6.0 * rot.z_axis;
    let c = dark_centroid(cam, target, 33);
    assert!((c - Vec2::splat(16.5)).length() < 0.3, "centroid {c}");
}

/// Rolling the camera by +90° about its view axis (a positive rotation about its local z, as
/// 3ds Max's local-rotate) turns the image by −90°: an object on the camera's original right
/// moves to the bottom of the image.
#[test]
fn rolled_camera_turns_the_image_as_3ds_max_does() {
    let rot = Mat3::from_rotation_x(1.2);
    let base = max_camera(rot);
    let target = base.position - 6.0 * rot.z_axis + 1.5 * rot.x_axis;
    let before = dark_centroid(base, target, 33);
    assert!(before.x > 22.0 && (before.y - 16.5).abs() < 0.5, "before roll: {before}");
    let rolled = max_camera(rot * Mat3::from_rotation_z(std::f32::consts::FRAC_PI_2));
    let after = dark_centroid(rolled, target, 33);
    assert!(after.y > 22.0 && (after.x - 16.5).abs() < 0.5, "after roll: {after}");
    let cam = PinholeCamera::from_scene(&max_camera(rot), 33, 33);
    let p = cam.project(target).unwrap();
    assert!((p - before).length() < 0.5, "projection {p} vs image {before}");
}

/// The same conventions through the ASE loader: a 3ds Max camera whose `*NODE_TM` rows are its
/// local axes (looking along −z) sees a black quad on its axis in the image centre, and after a
/// +90° roll a quad on its right moves to the bottom of the image.
#[test]
fn ase_camera_centres_its_axis_and_rolls_as_3ds_max() {
    let scene_text = |rows: [&str; 3], qx: f32| {
        format!(
            r#"*3DSMAX_ASCIIEXPORT 200
*SCENE {{ *SCENE_BACKGROUND_STATIC 1 1 1 }}
*MATERIAL_LIST {{ *MATERIAL_COUNT 1 *MATERIAL 0 {{ *MATERIAL_NAME "black" *MATERIAL_DIFFUSE 0 0 0 }} }}
*GEOMOBJECT {{ *NODE_NAME "quad" *MESH {{
    *MESH_NUMVERTEX 4 *MESH_NUMFACES 2
    *MESH_VERTEX_LIST {{ *MESH_VERTEX 0 {a} 0 -0.5 *MESH_VERTEX 1 {b} 0 -0.5 *MESH_VERTEX 2 {b} 0 0.5 *MESH_VERTEX 3 {a} 0 0.5 }}
    *MESH_FACE_LIST {{ *MESH_FACE 0: A: 0 B: 1 C: 2 *MESH_MTLID 0 *MESH_FACE 1: A: 0 B: 2 C: 3 *MESH_MTLID 0 }}
}} *MATERIAL_REF 0 }}
*CAMERAOBJECT {{ *NODE_NAME "cam" *CAMERA_TYPE Free
    *NODE_TM {{ *TM_ROW0 {} *TM_ROW1 {} *TM_ROW2 {} *TM_ROW3 0 -8 0 }}
    *CAMERA_SETTINGS {{ *CAMERA_FOV 0.8 }} }}
"#,
            rows[0],
            rows[1],
            rows[2],
            a = qx - 0.5,
            b = qx + 0.5
        )
    };
    let centroid = |text: String| {
        let scene = render::ase::parse_str(&text, std::path::Path::new("camera.ase")).expect("test scene parses");
        let cam = scene.cameras.first().cloned().expect("camera");
        let s = RenderSettings { width: 33, height: 33, spp: 4, max_depth: 1, ..Default::default() };
        let (film, _) = render_frame(&Scene { cameras: vec![cam], ..scene }, 0, &s);
        let (mut sum, mut n) = (Vec2::ZERO, 0.0);
        for y in 0..33 {
            for x in 0..33 {
                let w = 1.0 - film.get(x, y).x.clamp(0.0, 1.0);
                sum += w * Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                n += w;
            }
        }
        assert!(n > 4.0, "the quad must be visible");
        sum / n
    };
    let front = ["1 0 0", "0 0 1", "0 -1 0"];
    let c = centroid(scene_text(front, 0.0));
    assert!((c - Vec2::splat(16.5)).length() < 0.3, "on-axis quad at {c}");
    let right = centroid(scene_text(front, 2.0));
    assert!(right.x > 22.0 && (right.y - 16.5).abs() < 0.5, "quad on the right at {right}");
    // Rolled +90° about the view axis: new x = old y, new y = −old x.
    let rolled = centroid(scene_text(["0 0 1", "-1 0 0", "0 -1 0"], 2.0));
    assert!(rolled.y > 22.0 && (rolled.x - 16.5).abs() < 0.5, "after the roll the quad is at {rolled}");
}

/// A scene without a camera (and `--camera auto`) is framed from the three-quarter view, z up:
/// its bounding box fills the image without leaving it, and a flat model (a quad in each of the
/// three axis planes, and one tilted to contain the default view direction) covers a good part
/// of the image, never seen edge-on.
#[test]
fn scenes_without_a_camera_are_framed_from_three_quarters_and_flat_models_are_never_edge_on() {
    use render::settings::CameraChoice;
    use render::testing::quad;
    let default_back = PinholeCamera::three_quarter_view(Vec3::ZERO, Vec3::ONE, None, 8, 8).orientation.z_axis;
    let tilted_e2 = default_back.cross(Vec3::X).normalize();
    let flats = [
        ("ground", Vec3::new(4.0, 0.0, 0.0), Vec3::new(0.0, 4.0, 0.0)),
        ("front", Vec3::new(4.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 4.0)),
        ("side", Vec3::new(0.0, 4.0, 0.0), Vec3::new(0.0, 0.0, 4.0)),
        ("along the default view", Vec3::new(4.0, 0.0, 0.0), 4.0 * tilted_e2),
    ];
    for (name, e1, e2) in flats {
        let scene = Scene {
            materials: vec![Material { diffuse: Vec3::ONE, ..Material::default() }],
            meshes: vec![quad(Vec3::new(10.0, 20.0, 30.0) - 0.5 * (e1 + e2), e1, e2, 0)],
            ..Scene::default()
        };
        for camera in [CameraChoice::First, CameraChoice::Auto] {
            let s = RenderSettings { width: 40, height: 30, spp: 1, max_depth: 1, camera, ..Default::default() };
            let fs = render::frame::FrameScene::new(&scene, 0, &s);
            assert!(fs.notes.iter().any(|n| n.contains("three-quarter view")), "{name}: {:?}", fs.notes);
            assert!(fs.camera.orientation.y_axis.z > 0.4, "{name}: upright: {}", fs.camera.orientation.y_axis);
            let (film, _) = render_frame(&scene, 0, &s);
            let covered = film.pixels.iter().filter(|p| p.x > 0.01).count() as f32 / film.pixels.len() as f32;
            assert!(covered > 0.2, "{name}: the quad covers only {:.0}% of the image", 100.0 * covered);
            let border = (0..40).flat_map(|x| [(x, 0), (x, 29)]).chain((0..30).flat_map(|y| [(0, y), (39, y)]));
            assert!(border.into_iter().all(|(x, y)| film.get(x, y).x == 0.0), "{name}: the quad stays inside the frame");
        }
    }
    // With a scene camera, --camera auto still frames the bounds.
    let scene = Scene {
        materials: vec![Material::default()],
        meshes: vec![quad(Vec3::ZERO, Vec3::X, Vec3::Y, 0)],
        cameras: vec![max_camera(Mat3::IDENTITY)],
        ..Scene::default()
    };
    let auto = RenderSettings { width: 8, height: 8, camera: CameraChoice::Auto, ..Default::default() };
    let fs = render::frame::FrameScene::new(&scene, 0, &auto);
    assert_ne!(fs.camera.position, Vec3::new(1.0, 2.0, 3.0));
    let fs = render::frame::FrameScene::new(&scene, 0, &RenderSettings { width: 8, height: 8, ..Default::default() });
    assert_eq!(fs.camera.position, Vec3::new(1.0, 2.0, 3.0), "the first scene camera by default");
}

/// Rotation tracks pose meshes and cameras: a mesh and a camera turning 90° about +z over ten
/// frames (3ds Max writes −90° about its axis: Max's handedness).
#[test]
fn rotation_tracks_pose_meshes_and_cameras_at_each_frame() {
    // The first sample is the node's orientation (relative to the identity), the second turns it
    // by a further 90° about world +z.
    let track =
        "*TM_ANIMATION { *CONTROL_ROT_TRACK { *CONTROL_ROT_SAMPLE 0 0 0 1 0 *CONTROL_ROT_SAMPLE 1600 0 0 1 -1.5707963 } }";
    let camera_track = "*TM_ANIMATION { *CONTROL_ROT_TRACK { *CONTROL_ROT_SAMPLE 0 -1 0 0 1.5707963 *CONTROL_ROT_SAMPLE 1600 0 0 1 -1.5707963 } }";
    let text = format!(
        "*SCENE {{ *SCENE_FIRSTFRAME 0 *SCENE_LASTFRAME 10 *SCENE_TICKSPERFRAME 160 }}
         *GEOMOBJECT {{ *NODE_NAME \"N\" *NODE_TM {{ *NODE_NAME \"N\" *TM_ROW3 0 0 0 }}
           *MESH {{ *MESH_NUMVERTEX 3 *MESH_NUMFACES 1
             *MESH_VERTEX_LIST {{ *MESH_VERTEX 0 1 0 0 *MESH_VERTEX 1 2 0 0 *MESH_VERTEX 2 1 1 0 }}
             *MESH_FACE_LIST {{ *MESH_FACE 0: A: 0 B: 1 C: 2 }} }} {track} }}
         *CAMERAOBJECT {{ *NODE_NAME \"C\" *NODE_TM {{ *NODE_NAME \"C\" *TM_ROW0 1 0 0 *TM_ROW1 0 0 1 *TM_ROW2 0 -1 0 *TM_ROW3 0 0 0 }}
           *CAMERA_SETTINGS {{ *CAMERA_FOV 0.8 }} {camera_track} }}"
    );
    let scene = render::ase::parse_str(&text, std::path::Path::new("rot.ase")).expect("parses");
    let s = RenderSettings { width: 8, height: 8, ..Default::default() };
    let f0 = render::frame::FrameScene::new(&scene, 0, &s);
    let f10 = render::frame::FrameScene::new(&scene, 10, &s);
    assert!((f0.meshes[0].positions[0] - Vec3::X).length() < 1e-5);
    assert!((f10.meshes[0].positions[0] - Vec3::Y).length() < 1e-5, "{}", f10.meshes[0].positions[0]);
    let f5 = render::frame::FrameScene::new(&scene, 5, &s);
    let half = std::f32::consts::FRAC_1_SQRT_2;
    assert!((f5.meshes[0].positions[0] - Vec3::new(half, half, 0.0)).length() < 1e-5, "slerp half way");
    // The camera looked along +y (3ds Max's Front view); turned 90° about +z it looks along −x.
    assert!((-f0.camera.orientation.z_axis - Vec3::Y).length() < 1e-5);
    assert!((-f10.camera.orientation.z_axis + Vec3::X).length() < 1e-5, "{}", f10.camera.orientation.z_axis);
    assert!((f10.camera.orientation.y_axis - Vec3::Z).length() < 1e-5, "still upright");
}
