//! Microstructure rendering end to end: stability of the P-NDF, classic and smooth methods on
//! the demo and on adversarial setups, fireflies, agreement of P-NDF and classic, and
//! independence of the normal map's resolution. Tiny images (32×24) and 128² maps keep every
//! test to seconds.

use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3};
use pnd_bake::generate::{Kind, generate, to_rgb16};
use render::film::Film;
use render::filter::PixelFilter;
use render::metrics::{fireflies, luminance};
use render::microstructure::{CacheOptions, NdfMethod, ShadingNormal};
use render::pipeline::render_frame;
use render::scene::{Light, Material, Mesh, Scene, TextureMap, Triangle, UvTransform};
use render::settings::{GlintSettings, RenderSettings, Strategy};
use render::testing::{look_at_camera, quad, uv_sphere};

fn write_map(dir: &Path, name: &str, kind: Kind, size: u32, seed: u64) -> PathBuf {
    let path = dir.join(name);
    to_rgb16(&generate(kind, size, seed)).save(&path).expect("write test map");
    path
}

fn micro_material(map: &Path, tiling: f32) -> Material {
    Material {
        name: "steel".into(),
        diffuse: Vec3::splat(0.02),
        specular: Vec3::splat(0.9),
        shine: 0.9,
        shine_strength: 1.0,
        bump_map: Some(TextureMap {
            bitmap: map.file_name().unwrap().to_string_lossy().into_owned(),
            path: Some(map.to_path_buf()),
            amount: 1.0,
            uv: UvTransform { tiling: Vec2::splat(tiling), ..UvTransform::default() },
        }),
        ..Material::default()
    }
}

/// A 4×4 microstructure plate at z = 0 (material 0), a matte wall behind it (material 1), one
/// omni light.
fn plate_scene(map: &Path, tiling: f32, eye: Vec3, target: Vec3, fov: f32, light: Vec3) -> Scene {
    Scene {
        background: Vec3::splat(0.02),
        materials: vec![micro_material(map, tiling), Material { name: "wall".into(), ..Material::default() }],
        meshes: vec![
            quad(Vec3::new(-2.0, -2.0, 0.0), Vec3::new(4.0, 0.0, 0.0), Vec3::new(0.0, 4.0, 0.0), 0),
            quad(Vec3::new(-4.0, 3.0, 0.0), Vec3::new(8.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 4.0), 1),
        ],
        lights: vec![Light::omni("omni", light, Vec3::ONE, 20.0)],
        cameras: vec![look_at_camera(eye, target, fov)],
        ..Scene::default()
    }
}

fn settings(ndf: NdfMethod, spp: u32, seed: u64) -> RenderSettings {
    RenderSettings {
        width: 32,
        height: 24,
        spp,
        max_depth: 3,
        seed,
        glints: GlintSettings { ndf, shading_normal: ShadingNormal::Geometric, ..GlintSettings::default() },
        filter: PixelFilter::Gaussian { sigma: 0.3 },
        light_radius: Some(0.15),
        ..RenderSettings::default()
    }
}

fn cache(dir: &Path) -> CacheOptions {
    CacheOptions { dir: dir.join("cache"), ..CacheOptions::for_scene(&dir.join("scene.ase")) }
}

fn assert_finite(label: &str, scene: &Scene, dir: &Path) {
    for ndf in [NdfMethod::Pndf, NdfMethod::Classic, NdfMethod::Smooth] {
        for seed in 0..3 {
            let s = settings(ndf, 4, seed);
            let (film, stats, _) = render_frame(scene, 0, &s, &cache(dir)).expect("render");
            assert_eq!(stats.nonfinite_samples, 0, "{label}, {ndf:?}, seed {seed}: non-finite samples");
            assert!(film.pixels.iter().all(|p| p.is_finite() && p.min_element() >= 0.0), "{label}, {ndf:?}, seed {seed}");
        }
    }
}

#[test]
fn demo_scene_renders_finite_pixels_for_every_method_and_seed() {
    let dir = tempfile::tempdir().unwrap();
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/demo/demo.ase");
    let scene = render::ase::load(&demo).expect("demo scene loads");
    assert!(scene.materials.iter().filter(|m| m.bump_map.as_ref().is_some_and(|b| b.path.is_some())).count() >= 2);
    assert_finite("demo", &scene, dir.path());
}

#[test]
fn adversarial_setups_render_finite_pixels() {
    let dir = tempfile::tempdir().unwrap();
    let map = write_map(dir.path(), "scratch_micro.png", Kind::Scratches, 128, 3);
    let light = Vec3::new(0.0, 1.0, 2.0);
    // Grazing: the camera 2 mm above the plate, looking along it.
    let grazing = plate_scene(&map, 2.0, Vec3::new(0.0, -2.5, 0.002), Vec3::new(0.0, 2.0, 0.0), 0.8, light);
    assert_finite("grazing camera", &grazing, dir.path());
    // Far below a texel: 5 cm above the plate, 0.1 rad field of view (≈ 0.005 texel per pixel).
    let tiny = plate_scene(&map, 1.0, Vec3::new(0.1, 0.0, 0.05), Vec3::new(0.1, 0.0001, 0.0), 0.1, light);
    assert_finite("sub-texel footprint", &tiny, dir.path());
    // The texture repeats 2000 times across the plate: each footprint covers many periods.
    let whole = plate_scene(&map, 2000.0, Vec3::new(0.0, -5.0, 2.0), Vec3::ZERO, 0.8, light);
    assert_finite("footprint over the whole texture", &whole, dir.path());
    // The light inside a closed microstructure sphere.
    let mut inside = plate_scene(&map, 1.0, Vec3::new(0.0, -5.0, 2.0), Vec3::ZERO, 0.8, Vec3::new(0.0, 0.0, 1.0));
    inside.meshes.push(uv_sphere(Vec3::new(0.0, 0.0, 1.0), 0.5, 8, 16, 0));
    assert_finite("light inside an object", &inside, dir.path());
    // Every UV of the plate equal: zero-area mapping, no tangents, no footprint.
    let mut flat = plate_scene(&map, 1.0, Vec3::new(0.0, -5.0, 2.0), Vec3::ZERO, 0.8, light);
    flat.meshes[0].uvs = vec![Vec2::splat(0.3); 4];
    assert_finite("degenerate UV mapping", &flat, dir.path());
    // No UVs at all on a triangle.
    let mut none = plate_scene(&map, 1.0, Vec3::new(0.0, -5.0, 2.0), Vec3::ZERO, 0.8, light);
    none.meshes.push(Mesh {
        name: "bare".into(),
        positions: vec![Vec3::new(-1.0, 0.0, 0.5), Vec3::new(1.0, 0.0, 0.5), Vec3::new(0.0, 0.5, 1.5)],
        uvs: Vec::new(),
        triangles: vec![Triangle { v: [0, 1, 2], uv: None, material: 0 }],
        normals: Vec::new(),
        motion: None,
    });
    assert_finite("triangle without UVs", &none, dir.path());
}

/// The small glint test scene: a 128² map tiled 8 times over a 4×4 plate seen from 18 units
/// through a 0.1 rad field of view (about 15 texels per pixel, footprint σ ≈ 4.4 texels), lit by
/// a small sphere light in the mirror direction. The narrow field of view keeps the change of
/// the half vector across one footprint (≈ 0.0005) far below σr = 0.005: the P-NDF treats the
/// half vector as constant over a footprint, and at 32×24 pixels with a wide view it is not
/// (docs/glints.md, "Footprints").
/// The plate seen at 45° with the light in the mirror direction, and no wall (it would hide the
/// light from the plate): the image is the light's glints.
fn glint_scene(map: &Path) -> Scene {
    let mut s = plate_scene(map, 8.0, Vec3::new(0.0, -13.0, 13.0), Vec3::ZERO, 0.1, Vec3::new(0.0, 13.0, 13.0));
    s.lights[0].intensity = 700.0;
    s.meshes.truncate(1);
    s
}

/// Per-pixel mean and variance of the mean over `runs` independent renders (different seeds).
fn mean_and_variance(scene: &Scene, dir: &Path, ndf: NdfMethod, spp: u32, runs: u64) -> (Vec<Vec3>, Vec<f32>) {
    let films: Vec<Film> = (0..runs)
        .map(|seed| {
            let s = RenderSettings { max_depth: 1, ..settings(ndf, spp, 1000 + seed) };
            render_frame(scene, 0, &s, &cache(dir)).expect("render").0
        })
        .collect();
    pixel_mean_and_variance(&films)
}

/// Per-pixel mean of `films` and the variance of that mean (luminance), from the spread of the
/// runs.
fn pixel_mean_and_variance(films: &[Film]) -> (Vec<Vec3>, Vec<f32>) {
    let n = films[0].pixels.len();
    let k = films.len() as f32;
    let mean: Vec<Vec3> = (0..n).map(|i| films.iter().map(|f| f.pixels[i]).sum::<Vec3>() / k).collect();
    let var: Vec<f32> = (0..n)
        .map(|i| {
            let m = luminance(mean[i]);
            films.iter().map(|f| (luminance(f.pixels[i]) - m).powi(2)).sum::<f32>() / (k - 1.0) / k
        })
        .collect();
    (mean, var)
}

/// Compares two estimates pixel by pixel. For unbiased independent estimates the squared
/// difference of pixel p has expectation `var_a,p + var_b,p` (the variances of the two means,
/// estimated from the runs), so the per-pixel MSE between them has expectation
/// `E = mean_p(var_a,p + var_b,p)`: the noise bound. The MSE may exceed E by at most 4 standard
/// errors of the mean of `e_p = d_p² − (var_a,p + var_b,p)` (from the e_p themselves).
/// Returns (RMSE, noise bound on the RMSE, relative difference of the means).
fn compare(a: &(Vec<Vec3>, Vec<f32>), b: &(Vec<Vec3>, Vec<f32>)) -> (f64, f64, f64) {
    let n = a.0.len() as f64;
    let d2: Vec<f64> = (0..a.0.len()).map(|i| ((luminance(a.0[i]) - luminance(b.0[i])) as f64).powi(2)).collect();
    let v: Vec<f64> = (0..a.0.len()).map(|i| (a.1[i] + b.1[i]) as f64).collect();
    let mse = d2.iter().sum::<f64>() / n;
    let expected = v.iter().sum::<f64>() / n;
    let e: Vec<f64> = d2.iter().zip(&v).map(|(d, v)| d - v).collect();
    let me = e.iter().sum::<f64>() / n;
    let se = (e.iter().map(|x| (x - me).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() / n.sqrt();
    let la: f64 = a.0.iter().map(|&c| luminance(c) as f64).sum();
    let lb: f64 = b.0.iter().map(|&c| luminance(c) as f64).sum();
    (mse.sqrt(), (expected + 4.0 * se).sqrt(), (la - lb).abs() / lb)
}

#[test]
fn pndf_and_classic_converge_to_the_same_image() {
    let dir = tempfile::tempdir().unwrap();
    // Bumps: a smooth height field, so the bilinear normal field of the classic method and the
    // P-NDF's curved elements describe the same surface (flakes' discontinuous normals are
    // represented differently by the two at cell borders).
    let map = write_map(dir.path(), "bumps_micro.png", Kind::Bumps, 128, 5);
    let scene = glint_scene(&map);
    let classic = mean_and_variance(&scene, dir.path(), NdfMethod::Classic, 512, 8);
    let pndf = mean_and_variance(&scene, dir.path(), NdfMethod::Pndf, 64, 8);
    let mean_classic: f32 = classic.0.iter().map(|&c| luminance(c)).sum::<f32>() / classic.0.len() as f32;
    assert!(mean_classic > 1e-3, "the test scene must not be black ({mean_classic})");
    let (rmse, bound, rel) = compare(&pndf, &classic);
    // The P-NDF's curved elements linearise the normal field inside each element and weigh it by
    // σh windows, so the two methods differ by a small model bias besides the noise (measured:
    // 1.0% in the image means). Allowed: a per-pixel RMS bias of 2% of the mean pixel, added to
    // the noise bound in quadrature.
    let allowed = (bound * bound + (0.02 * mean_classic as f64).powi(2)).sqrt();
    eprintln!(
        "pndf vs classic: per-pixel RMSE {rmse:.5} (noise bound {bound:.5}, with the model bias {allowed:.5}), mean {mean_classic:.5}, relative difference of the mean {rel:.4}"
    );
    assert!(rel < 0.02, "means differ by {rel}");
    assert!(rmse <= allowed, "per-pixel differences exceed the noise and model bias: RMSE {rmse} > {allowed}");
}

/// A diffuse bounce ends the ray differentials, so a path that reaches the microstructure after
/// one reads the whole map's P-NDF (docs/rendering.md, "Footprints"). Here a matte wall is lit by
/// a small light and by a bumpy plate's reflection of it, which reaches the camera only through
/// such paths (camera, wall, plate, light). The methods differ only in that reflected light: its
/// mean must agree with the classic method's within 5% (plus 4 standard errors), and the image
/// per pixel within the noise and the model bias of `pndf_and_classic_converge_to_the_same_image`.
#[test]
fn a_wall_lit_by_a_plates_reflection_converges_to_classic_after_the_diffuse_bounce() {
    let dir = tempfile::tempdir().unwrap();
    let map = write_map(dir.path(), "bumps_micro.png", Kind::Bumps, 128, 5);
    // The light above the plate's far half: its mirror image through the plate's band y ∈ [1.5, 2]
    // lights the wall (y = 3) from z = 1 to 3, where the camera looks; neither the light nor the
    // plate is in view.
    let scene = plate_scene(&map, 8.0, Vec3::new(2.5, 1.0, 0.5), Vec3::new(0.0, 3.0, 2.0), 0.8, Vec3::new(0.0, 1.0, 1.0));
    let runs = |ndf: NdfMethod, spp: u32, max_depth: u32| {
        let films: Vec<Film> = (0..8)
            .map(|seed| {
                let s = RenderSettings { max_depth, ..settings(ndf, spp, 2000 + seed) };
                render_frame(&scene, 0, &s, &cache(dir.path())).expect("render").0
            })
            .collect();
        pixel_mean_and_variance(&films)
    };
    let classic = runs(NdfMethod::Classic, 1024, 2);
    let pndf = runs(NdfMethod::Pndf, 256, 2);
    // The wall's own direct light, the same for both methods (the camera sees only the wall).
    let direct = image_mean(&runs(NdfMethod::Pndf, 16, 1)).0;
    let ((mc, vc), (mp, vp)) = (image_mean(&classic), image_mean(&pndf));
    let reflected = mc - direct;
    assert!(reflected > 0.15 * mc, "the plate's reflection must light the wall: {reflected} of {mc}");
    let (rmse, bound, _) = compare(&pndf, &classic);
    let allowed = (bound * bound + (0.02 * mc).powi(2)).sqrt();
    let mean_allowed = 0.05 * reflected + 4.0 * (vc + vp).sqrt();
    eprintln!(
        "wall: reflected light {:.5} (classic) and {:.5} (pndf), allowed difference {mean_allowed:.5}; per-pixel RMSE {rmse:.5} (allowed {allowed:.5})",
        reflected,
        mp - direct
    );
    assert!((mp - mc).abs() <= mean_allowed, "reflected light {} against {reflected}", mp - direct);
    assert!(rmse <= allowed, "per-pixel differences exceed the noise and model bias: RMSE {rmse} > {allowed}");
}

/// The image mean of `est` and the variance of that mean (independent pixels).
fn image_mean(est: &(Vec<Vec3>, Vec<f32>)) -> (f64, f64) {
    let n = est.0.len() as f64;
    let m = est.0.iter().map(|&c| luminance(c) as f64).sum::<f64>() / n;
    let v = est.1.iter().map(|&v| v as f64).sum::<f64>() / (n * n);
    (m, v)
}

#[test]
fn on_a_flat_map_pndf_and_classic_have_the_same_energy_under_point_and_sphere_lights() {
    // Every normal up: both methods are one Gaussian of σr around the macro normal, so no model
    // difference remains and the P-NDF machinery (footprint, truncation, the half vector's
    // gradient, the sphere light's closed form) must give classic's image mean. The u-pruning
    // without its renormalisation made this 1.1% dark.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flat_micro.png");
    let n = 128;
    let flat = pnd_bake::generate::Generated { size: n, normals: vec![[0.0, 0.0, 1.0]; (n * n) as usize] };
    to_rgb16(&flat).save(&path).expect("write flat map");
    let scene = glint_scene(&path);
    for radius in [0.0f32, 0.15] {
        let est = |ndf, spp, runs: u64| {
            let films: Vec<Film> = (0..runs)
                .map(|seed| {
                    let s = RenderSettings { max_depth: 1, light_radius: Some(radius), ..settings(ndf, spp, 2000 + seed) };
                    render_frame(&scene, 0, &s, &cache(dir.path())).expect("render").0
                })
                .collect();
            image_mean(&pixel_mean_and_variance(&films))
        };
        let (mc, vc) = est(NdfMethod::Classic, 256, 4);
        let (mp, vp) = est(NdfMethod::Pndf, 4, 2);
        assert!(mc > 1e-3, "the flat plate must reflect the light ({mc})");
        // Four standard errors of the difference, and 0.3% for the footprint's Gaussian against
        // the pixel filter's samples (measured on far plates: 0.04–0.11%).
        let allowed = 4.0 * (vc + vp).sqrt() + 0.003 * mc;
        eprintln!(
            "light radius {radius}: classic mean {mc:.5} (σ {:.5}), pndf {mp:.5} (σ {:.5}), ratio {:.4}",
            vc.sqrt(),
            vp.sqrt(),
            mp / mc
        );
        assert!((mp - mc).abs() <= allowed, "light radius {radius}: pndf mean {mp} against classic {mc} (allowed {allowed})");
    }
}

#[test]
fn doubling_the_normal_map_resolution_renders_the_same_image() {
    let dir = tempfile::tempdir().unwrap();
    let map = write_map(dir.path(), "bumps_micro.png", Kind::Bumps, 128, 5);
    let img = image::open(&map).unwrap().into_rgb16();
    let up = image::imageops::resize(&img, 256, 256, image::imageops::FilterType::Triangle);
    let map2 = dir.path().join("bumps2_micro.png");
    up.save(&map2).unwrap();
    let a = mean_and_variance(&glint_scene(&map), dir.path(), NdfMethod::Pndf, 16, 8);
    let b = mean_and_variance(&glint_scene(&map2), dir.path(), NdfMethod::Pndf, 16, 8);
    let (rmse, bound, rel) = compare(&a, &b);
    let mean = b.0.iter().map(|&c| luminance(c) as f64).sum::<f64>() / b.0.len() as f64;
    // The resized map is not quite the same surface: the triangle filter interpolates the
    // normals between the old texel centres (bilinear in the 256² texels, where the 128² map's
    // elements are curved patches). With the light's specular light in closed form the images
    // hardly have noise left, so that difference shows: allowed, a per-pixel RMS difference of
    // 2% of the mean pixel, added to the noise bound in quadrature.
    let allowed = (bound * bound + (0.02 * mean).powi(2)).sqrt();
    eprintln!(
        "128² vs 256²: per-pixel RMSE {rmse:.5} (noise bound {bound:.5}, with the surface difference {allowed:.5}), mean {mean:.5}, relative difference of the mean {rel:.4}"
    );
    assert!(rel < 0.02, "means differ by {rel}");
    assert!(rmse <= allowed, "per-pixel differences exceed the noise and the surface difference: RMSE {rmse} > {allowed}");
}

#[test]
fn pndf_has_no_more_fireflies_than_classic_at_equal_time() {
    let dir = tempfile::tempdir().unwrap();
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/demo/demo.ase");
    let scene = render::ase::load(&demo).expect("demo scene loads");
    // Equal time: classic gets EQUAL_TIME_SPP_RATIO × the samples of the P-NDF, the cost ratio
    // of one P-NDF sample over one classic sample on the demo (≈ 30× at 160×120, measured by
    // glint_bench, docs/glints.md "Measurements"), rounded up so that classic is not starved.
    const EQUAL_TIME_SPP_RATIO: u32 = 32;
    let (mut fp, mut fc) = (0, 0);
    for seed in 0..3 {
        fp += fireflies(&render_frame(&scene, 0, &settings(NdfMethod::Pndf, 2, seed), &cache(dir.path())).unwrap().0);
        let s = settings(NdfMethod::Classic, 2 * EQUAL_TIME_SPP_RATIO, seed);
        fc += fireflies(&render_frame(&scene, 0, &s, &cache(dir.path())).unwrap().0);
    }
    eprintln!("fireflies over 3 seeds: pndf {fp}, classic {fc}");
    assert!(fp <= fc, "P-NDF {fp} fireflies, classic {fc}");
}

#[test]
fn bakes_once_into_the_cache_and_reuses_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let map = write_map(dir.path(), "scratch_micro.png", Kind::Scratches, 128, 3);
    let scene = glint_scene(&map);
    let s = settings(NdfMethod::Pndf, 1, 0);
    let (_, _, notes) = render_frame(&scene, 0, &s, &cache(dir.path())).unwrap();
    assert!(notes.iter().any(|n| n.contains("baked")), "{notes:?}");
    let files: Vec<_> = std::fs::read_dir(dir.path().join("cache")).unwrap().flatten().collect();
    assert_eq!(files.len(), 1, "exactly one cache file and no temporary left behind");
    let (_, _, notes) = render_frame(&scene, 0, &s, &cache(dir.path())).unwrap();
    assert!(notes.iter().any(|n| n.contains("using")) && !notes.iter().any(|n| n.contains("baked")), "{notes:?}");
    // A changed texture does not match the cached hash: a new bake.
    write_map(dir.path(), "scratch_micro.png", Kind::Scratches, 128, 4);
    let (_, _, notes) = render_frame(&scene, 0, &s, &cache(dir.path())).unwrap();
    assert!(notes.iter().any(|n| n.contains("baked")), "{notes:?}");
}

#[test]
fn bake_only_fills_the_cache_without_rendering() {
    let dir = tempfile::tempdir().unwrap();
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/demo/demo.ase");
    let cache = dir.path().join("pnd");
    let args = ["render", demo.to_str().unwrap(), "--bake-only", "--pnd-cache", cache.to_str().unwrap()];
    let cli = <render::cli::Cli as clap::Parser>::try_parse_from(args).expect("--bake-only needs no -o");
    render::cli::run(cli).expect("bake-only run");
    let mut names: Vec<String> =
        std::fs::read_dir(&cache).unwrap().flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    assert_eq!(names.len(), 2, "one mixture per microstructure material: {names:?}");
    assert!(names[0].starts_with("brushed_micro-") && names[1].starts_with("scratches_micro-"), "{names:?}");
    for n in &names {
        let m = pnd_format::Mixture::open(cache.join(n)).expect("valid mixture");
        assert!(!m.levels().is_empty());
    }
}

#[test]
fn camera_samples_of_a_pixel_share_one_pndf_list_without_changing_the_image() {
    let dir = tempfile::tempdir().unwrap();
    let map = write_map(dir.path(), "bumps_micro.png", Kind::Bumps, 128, 5);
    let scene = glint_scene(&map);
    let (spp, runs) = (16, 8);
    let estimate = |reuse: bool| {
        let mut films = Vec::new();
        let (mut gathers, mut reuses) = (0, 0);
        for seed in 0..runs {
            let base = settings(NdfMethod::Pndf, spp, 2000 + seed);
            let s = RenderSettings { max_depth: 1, glints: GlintSettings { pixel_reuse: reuse, ..base.glints }, ..base };
            let (film, stats, _) = render_frame(&scene, 0, &s, &cache(dir.path())).expect("render");
            gathers += stats.materials.pndf_camera_gathers;
            reuses += stats.materials.pndf_camera_reuses;
            films.push(film);
        }
        (pixel_mean_and_variance(&films), gathers, reuses)
    };
    let (shared, gathers, reuses) = estimate(true);
    let (own, own_gathers, own_reuses) = estimate(false);
    // Every camera sample of a pixel on the plate sees the same footprint, so all but the
    // first of the pixel's samples reuse its list: a share of (spp − 1)/spp of the lookups.
    let share = reuses as f64 / (gathers + reuses).max(1) as f64;
    assert!(gathers > 0 && share >= 0.9 * (spp - 1) as f64 / spp as f64, "{gathers} gathered, {reuses} reused");
    assert_eq!((own_gathers, own_reuses), (0, 0), "reuse off keeps no list");
    let (rmse, bound, rel) = compare(&shared, &own);
    eprintln!(
        "pixel-shared vs per-sample P-NDF lists: RMSE {rmse:.5} (noise bound {bound:.5}), mean {rel:.4}; {reuses} of {} lookups reused",
        gathers + reuses
    );
    assert!(rel < 0.02, "means differ by {rel}");
    assert!(rmse <= bound, "per-pixel differences exceed the noise: RMSE {rmse} > {bound}");
}

#[test]
fn the_mixture_prepared_holds_the_level_pnd_query_reads_at_the_finest_footprint_seen() {
    // prepare asks pnd-query's level rule which level the smallest camera footprint reads and
    // bakes from there (less the margin); the query must then read exactly that level there.
    let dir = tempfile::tempdir().unwrap();
    let map = write_map(dir.path(), "bumps_micro.png", Kind::Bumps, 128, 5);
    let scene = glint_scene(&map);
    let s = settings(NdfMethod::Pndf, 1, 0);
    let opts = cache(dir.path());
    let prepared = render::pipeline::PreparedScene::new(&scene, 0, &s, &opts).expect("prepare");
    let micro = prepared.materials.microstructure().next().expect("one microstructure material");
    let fs = prepared.pose(0, &s);
    let maps = std::collections::HashMap::from([(micro.material, (micro.uv, micro.size()))]);
    let sizes = render::microstructure::estimate_footprints(&fs, &maps, s.filter.sigma(), (48, 36));
    let (lo, _) = sizes[&micro.material];
    let fp = pnd_query::Footprint::isotropic_texels(Vec2::new(0.5, 0.5), lo, micro.size().0, micro.size().1);
    let read = micro.view.query(&fp, &pnd_query::QueryOptions::default()).expect("query").level();
    assert!(read >= 1, "a footprint of {lo} texels reads a coarse level");
    assert_eq!(micro.source.levels.first().copied(), Some(read - opts.margin_levels), "levels {:?}", micro.source.levels);
}

#[test]
fn sphere_light_closed_form_and_light_directed_sampling_converge_to_light_sampling_with_less_noise() {
    // The plate under a sphere light of radius 1.5 at distance 18 (sin α = 0.08; its half
    // vectors span about ten times the lobes' width, where light sampling alone is noisy). At a
    // P-NDF vertex the default integrates the light's specular light in closed form (the
    // P-NDF's mass over the light's ellipse of half vectors, docs/glints.md "Sphere lights in
    // closed form"); `--no-pndf-sphere-closed-form` combines by MIS a point of the light with a
    // microfacet normal drawn from the P-NDF's terms that can reflect it ("Sampling towards a
    // light"). Light sampling alone is unbiased: the MIS estimate must agree with it within the
    // noise, the closed form within the noise and its model bias (its first-order ellipse and
    // per-term factor, within 2% by the unit test against quadrature), and each must be quieter
    // than the one before.
    let dir = tempfile::tempdir().unwrap();
    let map = write_map(dir.path(), "scratches_micro.png", Kind::Scratches, 128, 3);
    // Without the background: the plate lit by the light alone.
    let mut scene = glint_scene(&map);
    scene.background = Vec3::ZERO;
    let runs = |strategy: Strategy, closed: bool| {
        let films: Vec<Film> = (0..8)
            .map(|seed| {
                let mut s = RenderSettings {
                    max_depth: 1,
                    strategy,
                    light_radius: Some(1.5),
                    ..settings(NdfMethod::Pndf, 16, 2000 + seed)
                };
                s.glints.sphere_closed_form = closed;
                render_frame(&scene, 0, &s, &cache(dir.path())).expect("render").0
            })
            .collect();
        pixel_mean_and_variance(&films)
    };
    let closed = runs(Strategy::Mis, true);
    let mis = runs(Strategy::Mis, false);
    let light = runs(Strategy::LightOnly, true);
    let mean = light.0.iter().map(|&c| luminance(c) as f64).sum::<f64>() / light.0.len() as f64;
    assert!(mean > 1e-3, "the test scene must not be black ({mean})");
    let var = |e: &(Vec<Vec3>, Vec<f32>)| e.1.iter().map(|&v| v as f64).sum::<f64>() / e.1.len() as f64;
    let (vc, vm, vl) = (var(&closed), var(&mis), var(&light));
    let (rmse, bound, rel) = compare(&mis, &light);
    eprintln!("MIS vs light sampling: RMSE {rmse:.5} (noise bound {bound:.5}), means differ by {rel:.4}");
    assert!(rel < 0.03, "means differ by {rel}");
    assert!(rmse <= bound, "per-pixel differences exceed the noise: RMSE {rmse} > {bound}");
    let (rmse_c, bound_c, rel_c) = compare(&closed, &light);
    let allowed = (bound_c * bound_c + (0.02 * mean).powi(2)).sqrt();
    eprintln!(
        "closed form vs light sampling: RMSE {rmse_c:.5} (noise bound {bound_c:.5}, with the model bias {allowed:.5}), means differ by {rel_c:.4}; variance {vc:.3e} vs MIS {vm:.3e} vs light {vl:.3e}"
    );
    assert!(rel_c < 0.03, "means differ by {rel_c}");
    assert!(rmse_c <= allowed, "per-pixel differences exceed the noise and model bias: RMSE {rmse_c} > {allowed}");
    assert!(vc < vm && vm < vl, "not quieter in turn: variance {vc} (closed form), {vm} (MIS), {vl} (light)");
}
