//! Hostile and mistaken inputs of issue 13: wrong normal-map encodings (W3), parameters beyond
//! the limits (σr, threads), EXR sample types named as stored, bakes that cannot fit in memory.

use std::path::Path;

use pnd_bake::{BakeError, BakeParams, LoadOptions, NoProgress, NormalMap, bake};

/// An 8-bit RGB PNG of `w × h` texels all of colour `rgb`.
fn uniform_png(path: &Path, w: u32, h: u32, rgb: [u8; 3]) {
    image::RgbImage::from_pixel(w, h, image::Rgb(rgb)).save(path).expect("write png");
}

#[test]
fn w3_normals_pointing_into_the_surface_are_counted_mirrored_and_refused_under_no_repair() {
    let dir = tempfile::tempdir().expect("tempdir");
    let inward = dir.path().join("inward.png");
    uniform_png(&inward, 8, 8, [128, 128, 0]);
    let (map, report) = NormalMap::load(&inward, &LoadOptions::default()).expect("repaired");
    assert_eq!((report.inward, report.repaired), (64, 64), "every texel points into the surface");
    let s = map.texel(0, 0);
    assert!((s[0] - 0.0039).abs() < 1e-3 && (s[1] - 0.0039).abs() < 1e-3, "mirrored, the projected normal kept: {s:?}");
    let warnings = report.warnings(&inward);
    assert!(warnings.iter().any(|w| w.contains("64 texels") && w.contains("into the surface")), "{warnings:?}");
    assert!(warnings.iter().any(|w| w.contains("mean normal")), "{warnings:?}");
    let err = NormalMap::load(&inward, &LoadOptions { repair: false, ..LoadOptions::default() }).expect_err("refused");
    assert!(err.to_string().contains("texel (0, 0)") && err.to_string().contains("into the surface"), "{err}");
}

#[test]
fn w3_a_map_whose_mean_normal_is_far_from_z_gets_a_warning_and_plausible_maps_none() {
    let dir = tempfile::tempdir().expect("tempdir");
    // (127, 127, 127): a height map saved as RGB, not a normal map.
    let grey = dir.path().join("grey.png");
    uniform_png(&grey, 8, 8, [127, 127, 127]);
    let (_, report) = NormalMap::load(&grey, &LoadOptions::default()).expect("load");
    assert!(report.mean_normal_degrees() > 90.0, "{report:?}");
    assert!(report.warnings(&grey).iter().any(|w| w.starts_with(&grey.display().to_string()) && w.contains("mean normal")));
    // A tilted but plausible map (15° everywhere) and a flat one: no warning.
    for (rgb, name) in [([161, 128, 250], "tilted.png"), ([128, 128, 255], "flat.png")] {
        let p = dir.path().join(name);
        uniform_png(&p, 8, 8, rgb);
        let (_, report) = NormalMap::load(&p, &LoadOptions::default()).expect("load");
        assert!(report.warnings(&p).is_empty() && report.inward == 0, "{name}: {:?}", report.warnings(&p));
    }
}

#[test]
fn minor_a_half_float_exr_is_called_half_float() {
    use exr::prelude::*;
    let dir = tempfile::tempdir().expect("tempdir");
    let (half, full) = (dir.path().join("half.exr"), dir.path().join("full.exr"));
    let flat = |_: Vec2<usize>| (f16::from_f32(0.5), f16::from_f32(0.5), f16::from_f32(1.0));
    write_rgb_file(&half, 8, 8, |x, y| flat(Vec2(x, y))).expect("half exr");
    write_rgb_file(&full, 8, 8, |_, _| (0.5f32, 0.5f32, 1.0f32)).expect("float exr");
    let (_, report) = NormalMap::load(&half, &LoadOptions::default()).expect("half");
    assert!(report.encoding.contains("float16") && !report.encoding.contains("float32"), "{}", report.encoding);
    let (_, report) = NormalMap::load(&full, &LoadOptions::default()).expect("float");
    assert!(report.encoding.contains("float32"), "{}", report.encoding);
}

#[test]
fn minor_a_tiny_sigma_r_and_too_many_threads_are_refused_as_the_parameter() {
    let map = NormalMap::from_fn(16, 16, |_, _| [0.0, 0.0, 1.0]);
    let run = |p: BakeParams| bake(&map, "flat", 0, &p, &NoProgress).map(|_| ()).expect_err("refused");
    let e = run(BakeParams { sigma_r: 1e-30, ..BakeParams::default() });
    assert!(matches!(e, BakeError::Param { name: "sigma_r", .. }) && e.to_string().contains("1e-6"), "{e}");
    let e = run(BakeParams { threads: Some(100_000), ..BakeParams::default() });
    assert!(matches!(e, BakeError::Param { name: "threads", .. }) && e.to_string().contains("100000"), "{e}");
    // The smallest accepted σr bakes into valid elements.
    let b = bake(&map, "flat", 0, &BakeParams { sigma_r: pnd_bake::MIN_SIGMA_R, ..BakeParams::default() }, &NoProgress);
    assert!(b.expect("σr = 1e-6 bakes").elements.iter().all(|e| e.is_well_formed()));
}

#[test]
fn h3_a_stream_that_is_no_image_is_refused_after_its_first_bytes() {
    let e = NormalMap::load(Path::new("/dev/zero"), &LoadOptions::default()).expect_err("/dev/zero");
    assert!(e.to_string().contains("/dev/zero") && e.to_string().contains("not a recognised image"), "{e}");
}

#[test]
fn bake_memory_estimates_cover_the_measured_peaks() {
    // Peak RSS measured with /usr/bin/time (release, 2 cores): a 1024² map at step 1 (1.4 M
    // elements stored) 118 MB, at step 0.5 421 MB; levels 2.. at step 0.5 279 MB; step 0.01 on a
    // 64² map (54.6 M elements) 4.3 GB.
    let mb = |b: u64| b as f64 / 1e6;
    let level0 = |n: u64| n * n;
    let all = |n0: u64| n0 * 4 / 3;
    assert!(mb(pnd_bake::bake_memory(level0(1024), all(level0(1024)), true)) >= 118.0);
    assert!(mb(pnd_bake::bake_memory(level0(2048), all(level0(2048)), true)) >= 421.0);
    assert!(mb(pnd_bake::bake_memory(level0(2048), all(level0(2048)) / 16, false)) >= 279.0);
    assert!(mb(pnd_bake::bake_memory(level0(6400), all(level0(6400)), true)) >= 4300.0);
    assert!(mb(pnd_bake::bake_memory(level0(6400), all(level0(6400)), true)) < 1.5 * 4300.0, "not far above");
}
