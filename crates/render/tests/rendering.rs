//! End-to-end renders of small code-built scenes: white furnace, agreement of the three
//! direct-lighting strategies, thread-count independence and finiteness.

use glam::Vec3;
use pnd_testkit::stats::mean_and_stderr;
use render::film::Film;
use render::integrator::RenderStats;
use render::microstructure::CacheOptions;
use render::pipeline::PreparedScene;
use render::scene::{Light, Material, Scene};
use render::settings::{Lighting, RenderSettings, Strategy};
use render::testing::{cornell_like_scene, look_at_camera, quad, uv_sphere};

/// Renders frame `frame` (these scenes have no microstructure material, so no file is written).
fn render_frame(scene: &Scene, frame: u32, settings: &RenderSettings) -> (Film, RenderStats) {
    let cache = CacheOptions::for_scene(&scene.source);
    let (film, stats, _) = render::pipeline::render_frame(scene, frame, settings, &cache).expect("render");
    (film, stats)
}

fn furnace_scene(material: Material) -> Scene {
    Scene {
        background: Vec3::ONE,
        materials: vec![material],
        meshes: vec![
            uv_sphere(Vec3::new(0.0, 0.0, 1.0), 1.0, 16, 32, 0),
            quad(Vec3::new(-2.0, -2.0, 0.0), Vec3::new(4.0, 0.0, 0.0), Vec3::new(0.0, 4.0, 0.0), 0),
        ],
        cameras: vec![look_at_camera(Vec3::new(0.0, -5.0, 2.0), Vec3::new(0.0, 0.0, 0.7), 0.9)],
        ..Scene::default()
    }
}

/// No default light: these scenes are lit by their background (a uniform environment) alone.
fn environment_only() -> Lighting {
    Lighting { default_light: false, ..Lighting::default() }
}

/// A white Lambertian object (sphere resting on a quad, so light interreflects) inside a
/// uniform white environment has radiance exactly 1 everywhere. The mean over pixels must be 1
/// within 4 standard errors (pixels are independent estimates) for each strategy.
#[test]
fn white_furnace_returns_one_within_noise() {
    let white = Material { diffuse: Vec3::ONE, ..Material::default() };
    for strategy in [Strategy::Mis, Strategy::LightOnly, Strategy::BsdfOnly] {
        let settings = RenderSettings {
            width: 24,
            height: 18,
            spp: 8,
            max_depth: 64,
            strategy,
            lighting: environment_only(),
            ..Default::default()
        };
        let (film, stats) = render_frame(&furnace_scene(white.clone()), 0, &settings);
        assert_eq!(stats.nonfinite_samples, 0);
        let values: Vec<f64> = film.pixels.iter().map(|p| p.x as f64).collect();
        let (m, se) = mean_and_stderr(&values);
        assert!((m - 1.0).abs() < 4.0 * se + 1e-4, "{strategy:?}: mean {m} ± {se}");
    }
}

/// A clear rough dielectric loses no energy either: the furnace stays at 1 for a closed glass
/// sphere (radiance is scaled by 1/η² on entry and η² on exit, so only closed objects balance).
#[test]
fn white_furnace_with_glass_returns_one_within_noise() {
    // Nearly smooth (α ≈ 0.044): single-scattering microfacet models lose energy to masking at
    // higher roughness (a few percent at α ≈ 0.45), which this test must not mistake for a bug.
    let glass = Material { diffuse: Vec3::ZERO, transparency: 1.0, shine: 1.0, ..Material::default() };
    let settings =
        RenderSettings { width: 24, height: 18, spp: 8, max_depth: 128, lighting: environment_only(), ..Default::default() };
    let mut scene = furnace_scene(glass);
    scene.meshes.truncate(1);
    let (film, _) = render_frame(&scene, 0, &settings);
    let values: Vec<f64> = film.pixels.iter().map(|p| p.y as f64).collect();
    let (m, se) = mean_and_stderr(&values);
    assert!((m - 1.0).abs() < 4.0 * se + 1e-4, "mean {m} ± {se}");
}

/// Light sampling only, BSDF sampling only and MIS estimate the same direct-plus-indirect
/// image. Each strategy renders K independent seeds; the image is cut into 3×3 blocks, and each
/// block's mean must agree between strategies within 4.5 combined standard errors estimated
/// from the seed-to-seed spread (Šidák over 27 comparisons gives a per-test level of 4σ-ish).
#[test]
fn light_bsdf_and_mis_sampling_converge_to_the_same_image() {
    let scene = cornell_like_scene();
    let k = 6u64;
    let (w, h) = (18u32, 12u32);
    let blocks = |strategy: Strategy| -> Vec<Vec<f64>> {
        (0..k)
            .map(|seed| {
                let s = RenderSettings {
                    width: w,
                    height: h,
                    spp: 16,
                    max_depth: 3,
                    strategy,
                    light_radius: Some(0.8),
                    seed,
                    ..Default::default()
                };
                let (film, _) = render_frame(&scene, 0, &s);
                let mut b = vec![0.0f64; 9];
                for y in 0..h {
                    for x in 0..w {
                        let p = film.get(x, y);
                        b[(y * 3 / h * 3 + x * 3 / w) as usize] += (p.x + p.y + p.z) as f64 / 3.0;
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

#[test]
fn images_are_bit_identical_for_one_and_two_threads() {
    let scene = cornell_like_scene();
    let settings = RenderSettings { width: 40, height: 24, spp: 3, tile_size: 8, ..Default::default() };
    let prepared = PreparedScene::new(&scene, 0, &settings, &CacheOptions::for_scene(&scene.source)).unwrap();
    let fs = prepared.pose(0, &settings);
    let render_with = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| prepared.render(&fs, &settings, &|_| {}))
    };
    let (a, sa) = render_with(1);
    let (b, sb) = render_with(2);
    assert_eq!(sa, sb);
    let bits = |f: &Film| f.pixels.iter().flat_map(|p| p.to_array().map(f32::to_bits)).collect::<Vec<_>>();
    assert_eq!(bits(&a), bits(&b));
    assert!(a.mean().max_element() > 0.0, "the test scene must not be black");
}

/// Ray differentials are traced only where a material reads the footprint (a microstructure
/// material under the P-NDF method). On a scene without one, forcing them on (camera rays with
/// differentials, footprints at every hit, new differentials at every bounce) must change no
/// bit: diffuse, glossy and glass lobes, several bounces.
#[test]
fn differentials_change_no_bit_where_no_material_reads_them() {
    let mut scene = cornell_like_scene();
    scene.materials.push(Material { name: "glass".into(), transparency: 0.9, shine: 0.8, ..Material::default() });
    scene.meshes.push(uv_sphere(Vec3::new(1.6, -0.8, 0.6), 0.6, 10, 20, 2));
    let settings = RenderSettings { width: 48, height: 32, spp: 4, max_depth: 6, ..Default::default() };
    let prepared = PreparedScene::new(&scene, 0, &settings, &CacheOptions::for_scene(&scene.source)).unwrap();
    assert!(!prepared.materials.reads_footprints(&settings));
    let fs = prepared.pose(0, &settings);
    let render_with = |differentials: bool| {
        render::integrator::Integrator::new(&fs, &prepared.materials, &settings).with_differentials(differentials).render(&|_| {})
    };
    let (a, sa) = render_with(false);
    let (b, sb) = render_with(true);
    assert_eq!(sa, sb);
    let bits = |f: &Film| f.pixels.iter().flat_map(|p| p.to_array().map(f32::to_bits)).collect::<Vec<_>>();
    assert_eq!(bits(&a), bits(&b));
    assert!(a.mean().max_element() > 0.0, "the test scene must not be black");
}

/// Adversarial set-ups (grazing camera, a light inside an object, degenerate triangles and UVs,
/// a mirror-like surface) over several seeds produce only finite pixels and no non-finite
/// sample.
#[test]
fn adversarial_scenes_render_only_finite_pixels() {
    let mut scene = cornell_like_scene();
    scene.materials.push(Material { specular: Vec3::ONE, shine: 1.0, shine_strength: 1.0, ..Material::default() });
    scene.materials.push(Material { transparency: 0.7, shine: 1.0, ..Material::default() });
    let mut degenerate = quad(Vec3::new(0.5, 0.5, 0.3), Vec3::new(1.0, 0.0, 0.0), Vec3::new(2.0, 0.0, 0.0), 2);
    degenerate.uvs = vec![glam::Vec2::ZERO; 4];
    scene.meshes.push(degenerate);
    scene.meshes.push(uv_sphere(Vec3::new(1.5, 1.0, 0.5), 0.5, 6, 12, 3));
    scene.meshes.push(uv_sphere(Vec3::new(-1.5, 0.5, 0.5), 0.4, 6, 12, 2));
    scene.lights.push(Light::omni("inside", Vec3::new(0.0, 0.0, 1.0), Vec3::ONE, 5.0));
    let cameras = [
        look_at_camera(Vec3::new(0.0, -6.0, 0.01), Vec3::new(0.0, 0.0, 0.0), 1.2),
        look_at_camera(Vec3::new(0.0, 0.0, 1.0), Vec3::new(0.0, 0.0, 0.0), 1.0),
        look_at_camera(Vec3::new(3.0, -3.0, 3.0), Vec3::new(0.0, 0.0, 0.5), 0.5),
    ];
    for (ci, cam) in cameras.into_iter().enumerate() {
        scene.cameras = vec![cam];
        for seed in 0..3 {
            let s = RenderSettings { width: 16, height: 12, spp: 4, seed, max_depth: 12, ..Default::default() };
            let (film, stats) = render_frame(&scene, 0, &s);
            assert_eq!(stats.nonfinite_samples, 0, "camera {ci} seed {seed}");
            assert!(film.pixels.iter().all(|p| p.is_finite()), "camera {ci} seed {seed}");
        }
    }
}
