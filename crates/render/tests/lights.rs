//! Every light type on a small scene (read from ASE text, posed, rendered), the default light,
//! the MIS density of sphere lights seen from a ray's own origin, and the environment map's
//! importance sampling against uniform sampling.

use std::f32::consts::PI;
use std::path::Path;
use std::sync::Arc;

use glam::Vec3;
use pnd_testkit::{Uniforms, chi2, stats::mean_and_stderr};
use render::film::Film;
use render::frame::{DEFAULT_FILL, FrameScene};
use render::light::{EnvMap, Environment, Light, LightSet, SphereLight};
use render::microstructure::CacheOptions;
use render::scene::Scene;
use render::settings::{Lighting, RenderSettings, Strategy};
use render::testing::{look_at_camera, quad, uv_sphere};

/// Floor albedo of the test scenes.
const RD: f32 = 0.5;

/// A 20 × 20 white-ish floor at z = 0 seen straight down from (0, 0, 10) with a horizontal field
/// of view of `fov` radians, black background, and the `*LIGHTOBJECT` blocks `lights`.
fn floor_scene(lights: &str, fov: f32) -> Scene {
    let text = format!(
        r#"*3DSMAX_ASCIIEXPORT 200
*MATERIAL_LIST {{ *MATERIAL_COUNT 1 *MATERIAL 0 {{ *MATERIAL_NAME "floor" *MATERIAL_DIFFUSE {RD} {RD} {RD} }} }}
*GEOMOBJECT {{ *NODE_NAME "floor" *MESH {{
    *MESH_NUMVERTEX 4 *MESH_NUMFACES 2
    *MESH_VERTEX_LIST {{ *MESH_VERTEX 0 -10 -10 0 *MESH_VERTEX 1 10 -10 0 *MESH_VERTEX 2 10 10 0 *MESH_VERTEX 3 -10 10 0 }}
    *MESH_FACE_LIST {{ *MESH_FACE 0: A: 0 B: 1 C: 2 *MESH_FACE 1: A: 0 B: 2 C: 3 }}
}} *MATERIAL_REF 0 }}
{lights}
*CAMERAOBJECT {{ *NODE_NAME "top" *CAMERA_TYPE Free
    *NODE_TM {{ *NODE_NAME "top" *TM_ROW0 1 0 0 *TM_ROW1 0 1 0 *TM_ROW2 0 0 1 *TM_ROW3 0 0 10 }}
    *CAMERA_SETTINGS {{ *CAMERA_FOV {fov} }} }}
"#
    );
    render::ase::parse_str(&text, Path::new("lights.ase")).expect("test scene parses")
}

/// A `*LIGHTOBJECT` of `kind` at `pos` shining along local −Z of the identity TM (straight down).
fn light(name: &str, kind: &str, pos: Vec3, intensity: f32, settings: &str) -> String {
    format!(
        "*LIGHTOBJECT {{ *NODE_NAME \"{name}\" *LIGHT_TYPE {kind}
           *NODE_TM {{ *NODE_NAME \"{name}\" *TM_ROW0 1 0 0 *TM_ROW1 0 1 0 *TM_ROW2 0 0 1 *TM_ROW3 {} {} {} }}
           *LIGHT_SETTINGS {{ *LIGHT_COLOR 1 1 1 *LIGHT_INTENS {intensity} {settings} }} }}",
        pos.x, pos.y, pos.z
    )
}

fn direct(size: u32, spp: u32) -> RenderSettings {
    RenderSettings {
        width: size,
        height: size,
        spp,
        max_depth: 1,
        lighting: Lighting { default_light: false, ..Lighting::default() },
        ..Default::default()
    }
}

fn render(scene: &Scene, settings: &RenderSettings) -> Film {
    let (film, stats, _) =
        render::pipeline::render_frame(scene, 0, settings, &CacheOptions::for_scene(&scene.source)).expect("render");
    assert_eq!(stats.nonfinite_samples, 0);
    film
}

/// The mean red value of the pixels whose centre sees the floor within `r0..r1` of the origin.
fn ring(film: &Film, scene: &Scene, settings: &RenderSettings, r0: f32, r1: f32) -> f32 {
    let fs = FrameScene::new(scene, 0, settings);
    let (mut sum, mut n) = (0.0, 0);
    for y in 0..film.height {
        for x in 0..film.width {
            let ray = fs.camera.generate_ray(glam::Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
            let t = -ray.origin.z / ray.direction.z;
            let r = ray.at(t).truncate().length();
            if r >= r0 && r < r1 {
                sum += film.get(x, y).x;
                n += 1;
            }
        }
    }
    assert!(n > 0, "no pixel sees radius {r0}..{r1}");
    sum / n as f32
}

/// Radiance of the Lambertian floor at distance `r` from the foot of a light at height `h` of
/// intensity `i` (irradiance i·cosθ/d²).
fn point_radiance(i: f32, h: f32, r: f32) -> f32 {
    let d2 = h * h + r * r;
    RD / PI * i * (h / d2.sqrt()) / d2
}

#[test]
fn omni_light_is_a_sphere_by_default_and_a_delta_point_light_at_radius_zero() {
    let scene = floor_scene(&light("omni", "Omni", Vec3::new(0.0, 0.0, 4.0), 16.0, ""), 0.3);
    let fs = FrameScene::new(&scene, 0, &direct(15, 1));
    assert!(matches!(fs.lights.lights[0], Light::Sphere(_)), "{:?}", fs.lights.lights[0]);
    let point = RenderSettings { light_radius: Some(0.0), ..direct(15, 4) };
    let fs = FrameScene::new(&scene, 0, &point);
    assert!(matches!(fs.lights.lights[0], Light::Point { .. }) && fs.lights.lights[0].is_delta());
    let expect = point_radiance(16.0, 4.0, 0.0);
    let p = render(&scene, &point);
    let centre = ring(&p, &scene, &point, 0.0, 0.3);
    assert!((centre / expect - 1.0).abs() < 0.01, "point light: {centre} vs {expect}");
    // A sphere of the same intensity gives the same irradiance (exactly, for a sphere above the
    // horizon) around the floor area the sphere hides from the camera.
    let sphere = RenderSettings { light_radius: Some(0.5), ..direct(15, 64) };
    let s = render(&scene, &sphere);
    let (ring_s, ring_p) = (ring(&s, &scene, &sphere, 1.0, 1.5), ring(&p, &scene, &point, 1.0, 1.5));
    assert!((ring_s / ring_p - 1.0).abs() < 0.02, "sphere light {ring_s} vs point light {ring_p}");
    // BSDF-sampled rays find a sphere light but never a point light.
    let bsdf = |radius| RenderSettings { light_radius: Some(radius), strategy: Strategy::BsdfOnly, ..direct(15, 16) };
    assert!(render(&scene, &bsdf(0.5)).mean().x > 0.0);
    assert_eq!(render(&scene, &bsdf(0.0)).mean(), Vec3::ZERO, "a delta light is found by light sampling only");
}

#[test]
fn spot_lights_are_full_inside_the_hotspot_and_dark_outside_the_falloff() {
    for kind in ["Free", "Target"] {
        // Hotspot 20°, falloff 40° (full cone angles): full within 10° of the axis, dark beyond 20°.
        let text = light("spot", kind, Vec3::new(0.0, 0.0, 5.0), 25.0, "*LIGHT_HOTSPOT 20 *LIGHT_FALLOFF 40");
        let scene = floor_scene(&text, 0.7);
        let s = direct(41, 2);
        let fs = FrameScene::new(&scene, 0, &s);
        assert!(matches!(fs.lights.lights[0], Light::Spot(_)) && fs.lights.lights[0].is_delta(), "{kind}");
        let film = render(&scene, &s);
        let inner = 5.0 * 8f32.to_radians().tan();
        let centre = ring(&film, &scene, &s, 0.0, 0.2);
        assert!((centre / point_radiance(25.0, 5.0, 0.0) - 1.0).abs() < 0.01, "{kind}: {centre}");
        let inside = ring(&film, &scene, &s, inner - 0.1, inner);
        assert!((inside / point_radiance(25.0, 5.0, inner - 0.05) - 1.0).abs() < 0.03, "{kind} at 8°: {inside}");
        let outside = ring(&film, &scene, &s, 5.0 * 21f32.to_radians().tan(), 10.0);
        assert_eq!(outside, 0.0, "{kind}: nothing beyond the falloff");
        let between = ring(&film, &scene, &s, 5.0 * 14f32.to_radians().tan(), 5.0 * 16f32.to_radians().tan());
        assert!(between > 0.0 && between < 0.9 * point_radiance(25.0, 5.0, 5.0 * 15f32.to_radians().tan()), "{kind}: {between}");
    }
}

#[test]
fn directional_lights_send_parallel_light_in_their_beam() {
    // Free Direct (`Directional`) and Target Direct (`*LIGHT_TYPE` without a value), beam
    // hotspot 2 and falloff 3 scene units across: full within radius 1, dark beyond 1.5.
    for kind in ["Directional", ""] {
        let text = light("sun", kind, Vec3::new(0.0, 0.0, 5.0), 2.0, "*LIGHT_HOTSPOT 2 *LIGHT_FALLOFF 3");
        let scene = floor_scene(&text, 0.5);
        let s = direct(41, 2);
        let fs = FrameScene::new(&scene, 0, &s);
        assert!(matches!(fs.lights.lights[0], Light::Directional(_)) && fs.lights.lights[0].is_delta(), "{kind:?}");
        let film = render(&scene, &s);
        let lit = ring(&film, &scene, &s, 0.0, 0.95);
        assert!((lit / (RD / PI * 2.0) - 1.0).abs() < 1e-3, "{kind:?}: E cos θ Rd/π with θ = 0, at any distance: {lit}");
        assert_eq!(ring(&film, &scene, &s, 1.55, 10.0), 0.0, "{kind:?}: outside the beam");
    }
}

#[test]
fn a_skylight_is_a_uniform_environment_and_switched_off_lights_emit_nothing() {
    let sky = "*LIGHTOBJECT { *NODE_NAME \"Sky01\" *LIGHT_TYPE Free *LIGHT_SETTINGS { *LIGHT_COLOR 0.5 0.5 1 *LIGHT_INTENS 2 *LIGHT_HOTSPOT 0 *LIGHT_FALLOFF 0 } }";
    let scene = floor_scene(sky, 0.5);
    let s = direct(9, 16);
    let fs = FrameScene::new(&scene, 0, &s);
    assert!(fs.lights.lights.iter().any(|l| *l == Light::Environment(Environment::Uniform(Vec3::new(1.0, 1.0, 2.0)))));
    // An open Lambertian floor under a uniform sky of radiance L has radiance Rd·L.
    let film = render(&scene, &s);
    let m = film.mean();
    assert!((m.z / (RD * 2.0) - 1.0).abs() < 0.03, "{m}");
    let off = light("off", "Omni", Vec3::new(0.0, 0.0, 4.0), 16.0, "")
        .replace("*LIGHT_TYPE Omni", "*LIGHT_TYPE Omni *LIGHT_USELIGHT 0");
    let scene = floor_scene(&off, 0.5);
    let fs = FrameScene::new(&scene, 0, &direct(9, 1));
    assert!(!fs.lights.has_emitters(), "{:?}", fs.lights);
    assert!(fs.warnings.iter().any(|w| w.contains("nothing in the scene emits light")), "{:?}", fs.warnings);
    assert!(fs.notes.is_empty(), "a scene with a (switched-off) light gets no default light: {:?}", fs.notes);
}

#[test]
fn a_scene_without_lights_gets_the_default_light_unless_told_otherwise() {
    let mut scene = floor_scene("", 0.5);
    scene.background = Vec3::new(0.0, 0.0, 0.2);
    let s = RenderSettings { width: 9, height: 9, spp: 4, max_depth: 1, ..Default::default() };
    let fs = FrameScene::new(&scene, 0, &s);
    assert_eq!(fs.notes.len(), 1, "{:?}", fs.notes);
    assert!(fs.notes[0].contains("default light"), "announced in one line: {:?}", fs.notes);
    let key =
        fs.lights.lights.iter().find_map(|l| if let Light::Directional(d) = l { Some(*d) } else { None }).expect("key light");
    let cam = &fs.camera;
    let towards = -key.direction;
    assert!(towards.dot(cam.orientation.z_axis) > 0.5, "from behind the camera: {towards}");
    assert!(towards.dot(cam.orientation.y_axis) > 0.3 && towards.dot(cam.orientation.x_axis) < -0.2, "above and to the left");
    assert!(fs.lights.lights.contains(&Light::Environment(Environment::Uniform(Vec3::splat(DEFAULT_FILL)))));
    assert_eq!(fs.lights.background, Some(scene.background), "the camera sees the scene's background");
    assert!(render(&scene, &s).mean().x > 0.05, "the floor is lit");
    // --no-default-light: the background colour alone lights the scene; --env replaces both.
    let off = RenderSettings { lighting: Lighting { default_light: false, ..Lighting::default() }, ..s.clone() };
    let fs = FrameScene::new(&scene, 0, &off);
    assert!(fs.notes.is_empty());
    assert_eq!(fs.lights.lights, [Light::Environment(Environment::Uniform(scene.background))]);
    let env = RenderSettings {
        lighting: Lighting { environment: Some(Environment::Uniform(Vec3::ONE)), background: Some(Vec3::X), default_light: true },
        ..s
    };
    let fs = FrameScene::new(&scene, 0, &env);
    assert_eq!(fs.lights.lights, [Light::Environment(Environment::Uniform(Vec3::ONE))]);
    assert_eq!(fs.lights.background, Some(Vec3::X));
    let film = render(&scene, &env);
    assert!(
        film.get(0, 0).x > 0.4 && film.get(0, 0).y > 0.4,
        "camera rays that hit the floor see it lit by --env: {}",
        film.get(0, 0)
    );
    let mut open = scene.clone();
    open.meshes.clear();
    let sky = render(&open, &env);
    assert_eq!(sky.get(4, 4), Vec3::X, "escaping camera rays see --background");
}

/// The MIS weight of a BSDF-sampled ray that hits a sphere light uses the light-sampling density
/// from the ray's own (offset) origin. Near the sphere's silhouette the un-offset hit point can
/// see the direction miss the sphere (density 0, MIS weight 1: fireflies); from the origin the
/// ray was traced from, every direction that hits has a positive density.
#[test]
fn a_ray_that_hits_a_sphere_light_has_a_positive_light_density_from_its_own_origin() {
    let sphere = SphereLight::from_intensity(Vec3::new(0.0, 0.0, 1.02), 1.0, Vec3::splat(10.0));
    let set = LightSet::new(vec![Light::Sphere(sphere)], None, 10.0);
    let mut u = Uniforms::new(7);
    let (mut hits, mut missed_from_surface) = (0, 0);
    for _ in 0..200_000 {
        // A point on the floor z = 0 under the sphere, and its offset origin.
        let p = Vec3::new(4.0 * u.next() - 2.0, 4.0 * u.next() - 2.0, 0.0);
        let o = render::geometry::offset_origin(p, Vec3::Z, Vec3::Z);
        // Directions around the sphere's silhouette as seen from p.
        let to_c = (sphere.center - p).normalize();
        let sin_max = (sphere.radius / (sphere.center - p).length()).min(1.0);
        let theta = sin_max.asin() * (0.98 + 0.04 * u.next());
        let phi = 2.0 * PI * u.next();
        let f = render::geometry::Frame::from_normal(to_c);
        let w = f.to_world(Vec3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos())).normalize();
        if w.z <= 0.0 || sphere.intersect(o, w).is_none() {
            continue;
        }
        hits += 1;
        let e = set.emission(o, w, f32::INFINITY, false).expect("the ray hits the light");
        assert!(e.pdf > 0.0, "a ray from {o} along {w} hits the sphere but has light density 0");
        if sphere.pdf(p, w) == 0.0 {
            missed_from_surface += 1;
        }
    }
    assert!(hits > 10_000, "{hits}");
    assert!(missed_from_surface > 0, "the test reaches directions that the un-offset point sees miss the sphere");
}

/// A small environment: a dim sky gradient and a bright sun patch, 48 × 24 texels (the chi-square
/// grid's cells, so the piecewise-constant density is integrated exactly).
fn sun_and_sky() -> EnvMap {
    let (w, h) = (48u32, 24u32);
    let texels = (0..h)
        .flat_map(|j| {
            (0..w).map(move |i| {
                let sky = Vec3::new(0.2, 0.3, 0.6) * (1.0 - j as f32 / h as f32) + Vec3::splat(0.02);
                if (5..8).contains(&i) && (4..6).contains(&j) { Vec3::new(60.0, 50.0, 40.0) } else { sky }
            })
        })
        .collect();
    EnvMap::from_texels(w, h, texels)
}

#[test]
fn env_map_sampling_follows_its_density() {
    let map = sun_and_sky();
    let mut u = Uniforms::new(11);
    let p = chi2::sphere_p_value(
        &mut u,
        200_000,
        std::f64::consts::PI,
        |u| map.sample([u.next(), u.next()]).map(|s| s.0),
        |w| f64::from(map.pdf(w)),
    );
    assert!(p > chi2::sidak(0.01, 1), "p = {p}");
}

/// Irradiance E(n) = ∫ L(ω) max(0, n·ω) dω estimated with N importance samples of the map and
/// with N uniform samples of the sphere (fixed seeds): the two agree within 4 combined standard
/// errors (each from its own N samples), both agree with the texel-exact quadrature, and the
/// importance sampler's standard error is the smaller.
#[test]
fn env_map_importance_sampling_agrees_with_uniform_sampling_within_noise() {
    let map = sun_and_sky();
    let n_samples = 40_000;
    for (k, n) in [Vec3::Z, Vec3::X, Vec3::new(0.3, -0.5, 0.8).normalize(), -Vec3::Z].into_iter().enumerate() {
        let mut u = Uniforms::new(100 + k as u64);
        let importance: Vec<f64> = (0..n_samples)
            .map(|_| match map.sample([u.next(), u.next()]) {
                Some((w, l, pdf)) => f64::from(l.x * n.dot(w).max(0.0) / pdf),
                None => 0.0,
            })
            .collect();
        let uniform: Vec<f64> = (0..n_samples)
            .map(|_| {
                let z = 1.0 - 2.0 * u.next();
                let r = (1.0 - z * z).max(0.0).sqrt();
                let phi = 2.0 * PI * u.next();
                let w = Vec3::new(r * phi.cos(), r * phi.sin(), z);
                f64::from(map.eval(w).x * n.dot(w).max(0.0) * 4.0 * PI)
            })
            .collect();
        let (mi, si) = mean_and_stderr(&importance);
        let (mu, su) = mean_and_stderr(&uniform);
        // Texel-exact irradiance: a fine midpoint rule in (θ, φ), 8 × 8 points per texel.
        let (w, h) = (map.width as usize, map.height as usize);
        let mut exact = 0.0f64;
        let (dt, dp) = (std::f64::consts::PI / (8 * h) as f64, 2.0 * std::f64::consts::PI / (8 * w) as f64);
        for a in 0..8 * h {
            let t = (a as f64 + 0.5) * dt;
            for b in 0..8 * w {
                let ph = (b as f64 + 0.5) * dp;
                let dir = Vec3::new((t.sin() * ph.cos()) as f32, (t.sin() * ph.sin()) as f32, t.cos() as f32);
                exact += f64::from(map.eval(dir).x * n.dot(dir).max(0.0)) * t.sin() * dt * dp;
            }
        }
        let tol = 4.0 * (si * si + su * su).sqrt();
        assert!((mi - mu).abs() < tol, "n = {n}: importance {mi} ± {si}, uniform {mu} ± {su}");
        assert!((mi - exact).abs() < 4.0 * si + 1e-3 * exact, "n = {n}: importance {mi} ± {si}, exact {exact}");
        assert!((mu - exact).abs() < 4.0 * su + 1e-3 * exact, "n = {n}: uniform {mu} ± {su}, exact {exact}");
        if mi > 0.5 {
            assert!(si < su, "n = {n}: importance sampling should be the less noisy: {si} vs {su}");
        }
    }
}

/// A diffuse sphere on a floor lit by the map: light sampling only, BSDF sampling only and MIS
/// converge to the same image (block means over 6 seeds within 4.5 combined standard errors).
#[test]
fn env_map_light_bsdf_and_mis_sampling_converge_to_the_same_image() {
    let scene = Scene {
        materials: vec![render::scene::Material { diffuse: Vec3::splat(0.7), ..Default::default() }],
        meshes: vec![
            uv_sphere(Vec3::new(0.0, 0.0, 1.0), 1.0, 12, 24, 0),
            quad(Vec3::new(-3.0, -3.0, 0.0), Vec3::new(6.0, 0.0, 0.0), Vec3::new(0.0, 6.0, 0.0), 0),
        ],
        cameras: vec![look_at_camera(Vec3::new(0.0, -6.0, 2.5), Vec3::new(0.0, 0.0, 0.8), 0.8)],
        ..Scene::default()
    };
    let env = Environment::Map(Arc::new(sun_and_sky()));
    let (w, h) = (18u32, 12u32);
    let blocks = |strategy: Strategy| -> Vec<Vec<f64>> {
        (0..6u64)
            .map(|seed| {
                let s = RenderSettings {
                    width: w,
                    height: h,
                    spp: 16,
                    max_depth: 2,
                    strategy,
                    seed,
                    lighting: Lighting { environment: Some(env.clone()), ..Lighting::default() },
                    ..Default::default()
                };
                let film = render(&scene, &s);
                let mut b = vec![0.0f64; 9];
                for y in 0..h {
                    for x in 0..w {
                        b[(y * 3 / h * 3 + x * 3 / w) as usize] += f64::from(film.get(x, y).dot(Vec3::ONE)) / 3.0;
                    }
                }
                b
            })
            .collect()
    };
    let results: Vec<(Strategy, Vec<Vec<f64>>)> =
        [Strategy::Mis, Strategy::LightOnly, Strategy::BsdfOnly].into_iter().map(|s| (s, blocks(s))).collect();
    let stats = |r: &Vec<Vec<f64>>, b: usize| mean_and_stderr(&r.iter().map(|v| v[b]).collect::<Vec<_>>());
    for i in 0..3 {
        for j in i + 1..3 {
            for b in 0..9 {
                let (ma, sa) = stats(&results[i].1, b);
                let (mb, sb) = stats(&results[j].1, b);
                let tol = 4.5 * (sa * sa + sb * sb).sqrt() + 1e-6 * ma.abs().max(mb.abs());
                assert!((ma - mb).abs() < tol, "block {b}: {:?} {ma} ± {sa} vs {:?} {mb} ± {sb}", results[i].0, results[j].0);
            }
        }
    }
}
