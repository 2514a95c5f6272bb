//! The `render` binary end to end on a tiny ASE scene in a temporary directory.

use std::process::Command;

const SCENE: &str = r#"*3DSMAX_ASCIIEXPORT 200
*SCENE { *SCENE_FIRSTFRAME 0 *SCENE_LASTFRAME 2 *SCENE_FRAMESPEED 30 *SCENE_TICKSPERFRAME 160 *SCENE_BACKGROUND_STATIC 0.2 0.2 0.2 }
*MATERIAL_LIST { *MATERIAL_COUNT 1 *MATERIAL 0 { *MATERIAL_NAME "grey" *MATERIAL_DIFFUSE 0.7 0.7 0.7 *MATERIAL_SPECULAR 1 1 1 *MATERIAL_SHINE 0.4 *MATERIAL_SHINESTRENGTH 0.3 *MATERIAL_TRANSPARENCY 0 } }
*GEOMOBJECT { *NODE_NAME "floor" *MESH {
    *MESH_NUMVERTEX 4 *MESH_NUMFACES 2
    *MESH_VERTEX_LIST { *MESH_VERTEX 0 -5 -5 0 *MESH_VERTEX 1 5 -5 0 *MESH_VERTEX 2 5 5 0 *MESH_VERTEX 3 -5 5 0 }
    *MESH_FACE_LIST { *MESH_FACE 0: A: 0 B: 1 C: 2 *MESH_SMOOTHING 1 *MESH_MTLID 0 *MESH_FACE 1: A: 0 B: 2 C: 3 *MESH_SMOOTHING 1 *MESH_MTLID 0 }
} *MATERIAL_REF 0 }
*LIGHTOBJECT { *NODE_NAME "omni" *LIGHT_TYPE Omni *NODE_TM { *TM_ROW0 1 0 0 *TM_ROW1 0 1 0 *TM_ROW2 0 0 1 *TM_ROW3 0 0 4 } *LIGHT_SETTINGS { *LIGHT_COLOR 1 1 1 *LIGHT_INTENSITY 10 } }
*CAMERAOBJECT { *NODE_NAME "cam" *CAMERA_TYPE Free
    *NODE_TM { *TM_ROW0 1 0 0 *TM_ROW1 0 0 1 *TM_ROW2 0 -1 0 *TM_ROW3 0 -8 3 }
    *CAMERA_SETTINGS { *CAMERA_FOV 0.8 } }
"#;

fn run(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_render")).args(args).output().expect("run render")
}

#[test]
fn cli_renders_numbered_frames_with_exr_and_reports_rays() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("s.ase");
    std::fs::write(&scene, SCENE).unwrap();
    let out = dir.path().join("o.png");
    let exr = dir.path().join("o.exr");
    let o = run(&[
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--exr",
        exr.to_str().unwrap(),
        "--width",
        "12",
        "--height",
        "8",
        "--spp",
        "2",
        "--frames",
        "1..2",
        "--threads",
        "2",
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(stderr.contains("million rays/s"), "{stderr}");
    let o1 = dir.path().join("o_0001.png");
    let e1 = dir.path().join("o_0001.exr");
    assert!(stderr.contains(&format!("wrote {} and {}", o1.display(), e1.display())), "the log names both files: {stderr}");
    for f in ["o_0001.png", "o_0002.png", "o_0001.exr", "o_0002.exr"] {
        assert!(dir.path().join(f).exists(), "{f} missing: {stderr}");
    }
    let img = image::open(dir.path().join("o_0001.exr")).unwrap().to_rgb32f();
    assert_eq!(img.dimensions(), (12, 8));
    assert!(img.pixels().all(|p| p.0.iter().all(|c| c.is_finite())));
    assert!(img.pixels().any(|p| p.0[0] > 0.2), "the lit floor must be brighter than the background");
}

#[test]
fn cli_fails_clearly_on_a_missing_scene() {
    let o = run(&["/nonexistent/x.ase", "-o", "/tmp/never.png"]);
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.starts_with("error:") && stderr.contains("x.ase"), "{stderr}");
}

#[test]
fn cli_info_prints_json_with_the_scene_counts() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("s.ase");
    std::fs::write(&scene, SCENE).unwrap();
    let o = run(&["info", scene.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["triangles"], 2);
    assert_eq!(v["lights"].as_array().map(Vec::len), Some(1));
    assert_eq!(v["lights"][0]["type"], "Omni");
    assert_eq!(v["cameras"][0]["name"], "cam");
}

/// `SCENE` without its light and camera: what most real exports are.
fn bare_scene() -> String {
    let light = SCENE.find("*LIGHTOBJECT").unwrap();
    SCENE[..light].to_string()
}

#[test]
fn every_render_flag_has_help() {
    let o = run(&["--help"]);
    let help = String::from_utf8_lossy(&o.stdout);
    for flag in
        ["--env", "--background", "--no-default-light", "--camera", "--light-radius", "--exr", "--spp", "--frames", "--exposure"]
    {
        let line = help.lines().find(|l| l.trim_start().starts_with(flag) || l.contains(&format!(" {flag}"))).unwrap_or("");
        assert!(!line.is_empty(), "{flag} missing from --help:\n{help}");
    }
    assert!(help.contains("point lights") && help.contains("equirectangular") && help.contains("three-quarter"), "{help}");
}

#[test]
fn a_scene_without_lights_or_camera_is_lit_and_framed_by_default_and_says_so_once() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("bare.ase");
    std::fs::write(&scene, bare_scene()).unwrap();
    let out = dir.path().join("o.png");
    let o = run(&[
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--width",
        "16",
        "--height",
        "12",
        "--spp",
        "2",
        "--frames",
        "0..2",
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert_eq!(stderr.matches("default light").count(), 1, "announced once for three frames: {stderr}");
    assert_eq!(stderr.matches("three-quarter view").count(), 1, "{stderr}");
    let img = image::open(dir.path().join("o_0001.png")).unwrap().to_rgb8();
    assert!(img.pixels().any(|p| p.0[0] > 40), "the floor is lit");
    // --no-default-light: the background (0.2) alone.
    let o = run(&[
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--width",
        "16",
        "--height",
        "12",
        "--spp",
        "2",
        "--no-default-light",
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && !stderr.contains("default light"), "{stderr}");
}

#[test]
fn environment_background_and_camera_flags() {
    let (dir, scene) = scene_dir();
    let s = scene.to_str().unwrap();
    let out = dir.path().join("o.png");
    let o = out.to_str().unwrap();
    // An equirectangular EXR: uniform 2 over the upper half, 0 below.
    let exr = dir.path().join("sky.exr");
    let sky = image::Rgb32FImage::from_fn(8, 4, |_, y| image::Rgb(if y < 2 { [2.0, 2.0, 2.0] } else { [0.0; 3] }));
    image::DynamicImage::ImageRgb32F(sky).save(&exr).unwrap();
    for args in [
        &["--env", "1,1,1", "--background", "0,0,1"][..],
        &["--env", exr.to_str().unwrap()],
        &["--camera", "cam"],
        &["--camera", "0"],
        &["--camera", "auto"],
        &["--light-radius", "0"],
    ] {
        let r = run(&[&[s, "-o", o][..], &SMALL, args].concat());
        assert!(r.status.success(), "{args:?}: {}", String::from_utf8_lossy(&r.stderr));
    }
    refused(&run(&[&[s, "-o", o][..], &SMALL, &["--camera", "nosuch"]].concat()), "'nosuch'", "0: cam");
    refused(&run(&[&[s, "-o", o][..], &SMALL, &["--camera", "3"]].concat()), "--camera 3", "0: cam");
    let missing = dir.path().join("missing.exr");
    refused(&run(&[&[s, "-o", o][..], &SMALL, &["--env", missing.to_str().unwrap()]].concat()), "missing.exr", "environment map");
    // The background colour is what escaping camera rays see.
    let r = run(&[s, "-o", o, "--width", "8", "--height", "8", "--spp", "1", "--background", "0,0,1", "--camera", "auto"]);
    assert!(r.status.success());
    let img = image::open(&out).unwrap().to_rgb8();
    assert_eq!(img.get_pixel(0, 0).0, [0, 0, 255], "corner: the background");
}

#[test]
fn without_a_terminal_progress_is_printed_every_tenth_and_warnings_once() {
    let (dir, scene) = scene_dir();
    let out = dir.path().join("o.png");
    let o = run(&[scene.to_str().unwrap(), "-o", out.to_str().unwrap(), "--width", "96", "--height", "64", "--spp", "1"]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    let lines = stderr.lines().filter(|l| l.contains("% of the pixels")).count();
    assert!((5..=10).contains(&lines), "{lines} progress lines: {stderr}");
    // render info lists a warning once (in the summary), not also on stderr.
    let warned = SCENE.replace("*MATERIAL_REF 0", "*MATERIAL_REF 7");
    std::fs::write(&scene, warned).unwrap();
    let o = run(&["info", scene.to_str().unwrap()]);
    let all = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert_eq!(all.matches("names no material").count(), 1, "{all}");
}

/// `SCENE` with its material turned into a microstructure material of `plate_micro.png`.
fn micro_scene() -> String {
    SCENE.replace(
        "*MATERIAL_TRANSPARENCY 0 }",
        "*MATERIAL_TRANSPARENCY 0 *MAP_BUMP { *MAP_AMOUNT 1.0 *BITMAP \"plate_micro.png\" } }",
    )
}

#[test]
fn w4_a_cache_file_baked_with_other_parameters_is_not_used() {
    // Issue 13, W4: the cache used to check only the source hash, so a file baked at another step
    // but stored under the expected name was rendered from as is.
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("s.ase");
    std::fs::write(&scene, micro_scene()).unwrap();
    let map = dir.path().join("plate_micro.png");
    let g = pnd_bake::generate::generate(pnd_bake::generate::Kind::Bumps, 32, 3);
    pnd_bake::generate::to_rgb16(&g).save(&map).unwrap();
    let cache = dir.path().join("cache");
    let bake_only = || run(&[scene.to_str().unwrap(), "--bake-only", "--pnd-cache", cache.to_str().unwrap()]);
    let o = bake_only();
    assert!(o.status.success() && String::from_utf8_lossy(&o.stderr).contains("baked"), "{}", String::from_utf8_lossy(&o.stderr));
    let files: Vec<_> = std::fs::read_dir(&cache).unwrap().flatten().map(|e| e.path()).collect();
    assert_eq!(files.len(), 1);
    // The same map baked at step 1, under the name of the step-0.5 file.
    let (normals, report) = pnd_bake::NormalMap::load(&map, &pnd_bake::LoadOptions::default()).unwrap();
    let params = pnd_bake::BakeParams { step: 1.0, ..pnd_bake::BakeParams::default() };
    let b = pnd_bake::bake(&normals, "plate_micro.png", report.hash, &params, &pnd_bake::NoProgress).unwrap();
    pnd_format::write_mixture(&files[0], &b.metadata, &b.elements, &b.nodes, &pnd_format::WriteOptions::default()).unwrap();
    let o = bake_only();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && stderr.contains("not used") && stderr.contains("step") && stderr.contains("baked"), "{stderr}");
    assert_eq!(pnd_format::Mixture::open(&files[0]).unwrap().metadata().step, 0.5, "re-baked at the requested step");
}

fn refused(o: &std::process::Output, name: &str, what: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.starts_with("error: ") && err.contains(name) && err.contains(what), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
}

/// The tiny scene in a temporary directory, and the directory.
fn scene_dir() -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("s.ase");
    std::fs::write(&scene, SCENE).unwrap();
    (dir, scene)
}

const SMALL: [&str; 6] = ["--width", "4", "--height", "3", "--spp", "1"];

#[test]
fn d3_render_refuses_to_write_over_its_scene() {
    let (_dir, scene) = scene_dir();
    let s = scene.to_str().unwrap();
    refused(&run(&[&[s, "-o", s][..], &SMALL].concat()), "s.ase", "an input of this command");
    refused(&run(&[&[s, "-o", "/tmp/unused-d3.png", "--exr", s][..], &SMALL].concat()), "s.ase", "an input of this command");
    assert_eq!(std::fs::read_to_string(&scene).unwrap(), SCENE, "the scene is untouched");
    // Nor over a texture the scene uses.
    let dir = scene.parent().unwrap();
    std::fs::write(&scene, micro_scene()).unwrap();
    let map = dir.join("plate_micro.png");
    pnd_bake::generate::to_rgb16(&pnd_bake::generate::generate(pnd_bake::generate::Kind::Bumps, 16, 1)).save(&map).unwrap();
    let before = std::fs::read(&map).unwrap();
    let cache = dir.join("cache");
    let args = [s, "-o", map.to_str().unwrap(), "--pnd-cache", cache.to_str().unwrap()];
    refused(&run(&[&args[..], &SMALL].concat()), "plate_micro.png", "an input of this command");
    assert_eq!(std::fs::read(&map).unwrap(), before);
}

#[test]
fn d4_render_refuses_the_same_file_for_png_and_exr() {
    let (dir, scene) = scene_dir();
    let a = dir.path().join("a.png");
    let o = run(&[&[scene.to_str().unwrap(), "-o", a.to_str().unwrap(), "--exr", a.to_str().unwrap()][..], &SMALL].concat());
    refused(&o, "a.png", "both -o and --exr");
    assert!(!a.exists(), "nothing rendered or written");
    // Numbered frames of one name collide as well.
    let o = run(&[
        &[scene.to_str().unwrap(), "-o", a.to_str().unwrap(), "--exr", a.to_str().unwrap(), "--frames", "1..2"][..],
        &SMALL,
    ]
    .concat());
    refused(&o, "a_0001.png", "both -o and --exr");
}

#[test]
fn d5_render_refuses_a_fifo_or_a_directory_as_output() {
    let (dir, scene) = scene_dir();
    let fifo = dir.path().join("fifo");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let sub = dir.path().join("sub.png");
    std::fs::create_dir(&sub).unwrap();
    let out = dir.path().join("o.png");
    for (t, kind) in [(&fifo, "a fifo"), (&sub, "a directory")] {
        let t = t.to_str().unwrap();
        refused(&run(&[&[scene.to_str().unwrap(), "-o", t][..], &SMALL].concat()), t, kind);
        refused(&run(&[&[scene.to_str().unwrap(), "-o", out.to_str().unwrap(), "--exr", t][..], &SMALL].concat()), t, kind);
    }
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo() && sub.is_dir());
}

#[test]
fn d7_rendered_images_get_the_mode_of_a_plain_create() {
    use std::os::unix::fs::PermissionsExt;
    let (dir, scene) = scene_dir();
    let (png, exr) = (dir.path().join("o.png"), dir.path().join("o.exr"));
    let args = [&[scene.to_str().unwrap(), "-o", png.to_str().unwrap(), "--exr", exr.to_str().unwrap()][..], &SMALL].concat();
    let with_umask = |mask: &str| {
        Command::new("sh")
            .arg("-c")
            .arg(format!("umask {mask} && exec \"$0\" \"$@\""))
            .arg(env!("CARGO_BIN_EXE_render"))
            .args(&args)
            .output()
            .unwrap()
    };
    let mode = |p: &std::path::Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    assert!(with_umask("022").status.success());
    assert_eq!((mode(&png), mode(&exr)), (0o644, 0o644));
    // Overwriting keeps the files' mode whatever the umask.
    assert!(with_umask("077").status.success());
    assert_eq!((mode(&png), mode(&exr)), (0o644, 0o644));
}

#[test]
fn bad_flag_values_exit_with_status_2_before_reading_the_scene() {
    for bad in [
        &["--width", "0"][..],
        &["--spp", "0"],
        &["--ior", "-1"],
        &["--light-radius", "nan"],
        &["--clamp", "0"],
        &["--frames", "3..1"],
        &["--threads", "0"],
        &["--ndf", "glossy"],
        &["--filter", "mitchell"],
        &["--pnd-step", "0.01"],
        &["--light-radius", "-1"],
        &["--env", "1,1"],
        &["--env", "1,-1,1"],
        &["--background", "red"],
        &["--background", "1,1,1,1"],
        &["--camera", ""],
    ] {
        let o = run(&[&["/nonexistent/x.ase", "-o", "/tmp/never.png"][..], bad].concat());
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {}", String::from_utf8_lossy(&o.stderr));
        assert!(String::from_utf8_lossy(&o.stderr).starts_with("error:"));
    }
}

/// Runs `render` with `args` under `ulimit -v kb` (an address-space limit of `kb` kilobytes).
fn run_limited(kb: u64, args: &[&str]) -> std::process::Output {
    Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {kb} && exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_render"))
        .args(args)
        .output()
        .expect("run render under ulimit")
}

/// A clap refusal: status 2, `error:` first, naming `flag`.
fn parser_refused(o: &std::process::Output, flag: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.starts_with("error:") && err.contains(flag), "{err}");
}

#[test]
fn p1_vertices_near_1e19_are_refused_not_panicking() {
    // obvhs's CWBVH builder panicked (index out of bounds in bvh2_to_cwbvh.rs) on a plate at ±1e19.
    for v in ["1e19", "3e38"] {
        let (dir, scene) = scene_dir();
        let text = SCENE.replace("-5 -5 0", &format!("-{v} -{v} 0")).replace(" 5 -5 0", &format!(" {v} -{v} 0"));
        std::fs::write(&scene, text).unwrap();
        let out = dir.path().join("o.png");
        let o = run(&[&[scene.to_str().unwrap(), "-o", out.to_str().unwrap()][..], &SMALL].concat());
        refused(&o, "s.ase", "object \"floor\": vertex 0");
        assert!(String::from_utf8_lossy(&o.stderr).contains("beyond ±1e15"));
        assert!(!out.exists());
    }
}

#[test]
fn p2_spp_beyond_the_limit_is_refused_by_the_parser() {
    // --spp 4294836226 at 1×1 panicked with "remainder with a divisor of zero" (the strata count
    // wrapped in u32); the sampler no longer wraps (unit test in sampler.rs) and the command line
    // takes at most 2^24 samples per pixel.
    let (dir, scene) = scene_dir();
    let out = dir.path().join("o.png");
    let o = run(&[scene.to_str().unwrap(), "-o", out.to_str().unwrap(), "--width", "1", "--height", "1", "--spp", "4294836226"]);
    parser_refused(&o, "--spp");
    assert!(String::from_utf8_lossy(&o.stderr).contains("1..=16777216"));
}

#[test]
fn h2_threads_beyond_the_limit_are_refused_by_the_parser() {
    let o = run(&["/nonexistent/x.ase", "-o", "/tmp/never.png", "--threads", "100000"]);
    parser_refused(&o, "--threads");
    assert!(String::from_utf8_lossy(&o.stderr).contains("from 1 to 256"));
}

#[test]
fn h3_render_refuses_dev_zero_after_its_first_bytes() {
    // `render /dev/zero` read until memory ran out (24 GB, OOM-killed); under a 512 MB
    // address-space limit it must still give its one-line error.
    let o = run_limited(512 * 1024, &["/dev/zero", "-o", "/tmp/never.png"]);
    refused(&o, "/dev/zero", "not an ASE file");
}

#[test]
fn h3_large_sparse_scenes_under_an_address_space_limit_are_refused_not_aborted() {
    // Room for the whole file (up to 1 GiB) was reserved before the NUL sniff: under a 512 MB
    // address-space limit a 1000 MiB sparse file aborted the process (SIGABRT, "memory
    // allocation failed") instead of being refused.
    let dir = tempfile::tempdir().unwrap();
    let sparse = |name: &str, head: &[u8]| {
        let p = dir.path().join(name);
        std::fs::write(&p, head).unwrap();
        std::fs::OpenOptions::new().write(true).open(&p).and_then(|f| f.set_len(1000 << 20)).expect("sparse file");
        p
    };
    // NUL from the first byte: refused by the sniff of its first 64 KiB, nothing more reserved.
    let zeros = sparse("zeros.ase", b"");
    let o = run_limited(512 * 1024, &[zeros.to_str().unwrap(), "-o", "/tmp/never.png"]);
    refused(&o, "zeros.ase", "not an ASE file");
    // 64 KiB of text pass the sniff; the rest does not fit under the limit: refused, naming it.
    let mut text = b"*3DSMAX_ASCIIEXPORT 200\n".to_vec();
    text.resize(1 << 16, b' ');
    let text = sparse("text.ase", &text);
    let o = run_limited(512 * 1024, &[text.to_str().unwrap(), "-o", "/tmp/never.png"]);
    refused(&o, "text.ase", "no memory for its 1048576000 bytes");
}

#[test]
fn h4_huge_images_are_refused_with_their_memory_estimate() {
    let (dir, scene) = scene_dir();
    let out = dir.path().join("o.png");
    let args = |w: &'static str| {
        vec![
            scene.to_str().unwrap().to_string(),
            "-o".into(),
            out.to_str().unwrap().into(),
            "--width".into(),
            w.into(),
            "--height".into(),
            w.into(),
        ]
    };
    let a = args("100000");
    let o = run(&a.iter().map(String::as_str).collect::<Vec<_>>());
    refused(&o, "--width 100000 --height 100000", "more than the limit of 2147483648 pixels");
    assert!(String::from_utf8_lossy(&o.stderr).contains("270.0 GB"));
    // Within the pixel limit but not within the memory this process may allocate.
    let a = args("20000");
    let o = run_limited(2 * 1024 * 1024, &a.iter().map(String::as_str).collect::<Vec<_>>());
    refused(&o, "--width 20000 --height 20000", "of memory");
    assert!(String::from_utf8_lossy(&o.stderr).contains("10.8 GB") && !out.exists());
}

#[test]
fn h_bake_memory_of_the_render_cache_is_checked_before_baking() {
    // The cache bakes at --pnd-step 0.125 (64 elements per texel); under a small address-space
    // limit the bake is refused with its estimate instead of aborting on a failed allocation.
    let (dir, scene) = scene_dir();
    std::fs::write(&scene, micro_scene()).unwrap();
    let map = dir.path().join("plate_micro.png");
    pnd_bake::generate::to_rgb16(&pnd_bake::generate::generate(pnd_bake::generate::Kind::Bumps, 512, 1)).save(&map).unwrap();
    let cache = dir.path().join("cache");
    let o = run_limited(
        400 * 1024,
        &[
            scene.to_str().unwrap(),
            "--bake-only",
            "--pnd-cache",
            cache.to_str().unwrap(),
            "--pnd-step",
            "0.125",
            "--width",
            "640",
            "--height",
            "480",
        ],
    );
    refused(&o, "plate_micro.png", "of memory to bake");
}

#[test]
fn w1_the_output_format_follows_the_extension_or_is_refused() {
    let (dir, scene) = scene_dir();
    let s = scene.to_str().unwrap();
    let magic = |p: &std::path::Path| std::fs::read(p).unwrap()[..4].to_vec();
    for (name, bytes) in [
        ("o.png", &b"\x89PNG"[..]),
        ("o.exr", &[0x76, 0x2f, 0x31, 0x01][..]),
        ("o.JPG", &[0xff, 0xd8, 0xff][..]),
        ("o.jpeg", &[0xff, 0xd8, 0xff][..]),
    ] {
        let out = dir.path().join(name);
        let o = run(&[&[s, "-o", out.to_str().unwrap()][..], &SMALL].concat());
        assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        assert!(magic(&out).starts_with(bytes), "{name}: {:?}", magic(&out));
    }
    for name in ["o.tiff", "o"] {
        let out = dir.path().join(name);
        refused(&run(&[&[s, "-o", out.to_str().unwrap()][..], &SMALL].concat()), name, "cannot tell the image format");
        assert!(!out.exists());
    }
    let (png, exr) = (dir.path().join("a.png"), dir.path().join("b.png"));
    refused(
        &run(&[&[s, "-o", png.to_str().unwrap(), "--exr", exr.to_str().unwrap()][..], &SMALL].concat()),
        "b.png",
        "--exr writes OpenEXR",
    );
    assert!(!exr.exists());
}

#[test]
fn w2_exposure_must_be_a_finite_number_of_stops() {
    for bad in ["128", "-128", "inf", "nan", "x"] {
        let o = run(&["/nonexistent/x.ase", "-o", "/tmp/never.png", "--exposure", bad]);
        parser_refused(&o, "--exposure");
    }
    // The largest exposure turns the lit floor white, not black.
    let (dir, scene) = scene_dir();
    let out = dir.path().join("o.png");
    let o = run(&[&[scene.to_str().unwrap(), "-o", out.to_str().unwrap(), "--exposure", "64"][..], &SMALL].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let img = image::open(&out).unwrap().to_rgb8();
    assert!(img.pixels().all(|p| p.0 == [255, 255, 255]), "{:?}", img.pixels().next());
}

#[test]
fn w5_non_ase_input_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let utf16: Vec<u8> = SCENE.encode_utf16().flat_map(|u| u.to_le_bytes()).collect();
    for (name, bytes) in
        [("passwd.ase", b"root:x:0:0:root:/root:/bin/bash\n".to_vec()), ("utf16.ase", utf16), ("nul.ase", b"a\0b\0c\0".to_vec())]
    {
        let scene = dir.path().join(name);
        std::fs::write(&scene, bytes).unwrap();
        let out = dir.path().join("o.png");
        refused(&run(&[&[scene.to_str().unwrap(), "-o", out.to_str().unwrap()][..], &SMALL].concat()), name, "not an ASE file");
        assert!(!out.exists());
    }
    refused(&run(&["info", "/etc/passwd"]), "/etc/passwd", "not an ASE file");
}

#[test]
fn frames_beyond_the_limit_are_refused_by_the_parser() {
    // Every frame's outputs are checked before rendering: 2^32 frames would never start.
    let o = run(&["/nonexistent/x.ase", "-o", "/tmp/never.png", "--frames", "0..4294967295"]);
    parser_refused(&o, "--frames");
}

#[test]
fn minor_an_unwritable_output_directory_is_refused_before_the_cache_bake() {
    let (dir, scene) = scene_dir();
    std::fs::write(&scene, micro_scene()).unwrap();
    let map = dir.path().join("plate_micro.png");
    pnd_bake::generate::to_rgb16(&pnd_bake::generate::generate(pnd_bake::generate::Kind::Bumps, 32, 1)).save(&map).unwrap();
    let cache = dir.path().join("cache");
    // Nobody, root included, creates files in /proc/self.
    let o =
        run(&[&[scene.to_str().unwrap(), "-o", "/proc/self/o.png", "--pnd-cache", cache.to_str().unwrap()][..], &SMALL].concat());
    refused(&o, "/proc/self/o.png", "cannot write into directory /proc/self");
    assert!(!cache.exists(), "nothing baked before the refusal");
}

/// The temporary files (`NAME.tmp-PID-XXXXXX`) in `dir`.
fn temporaries(dir: &std::path::Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .map(|d| d.flatten().map(|e| e.file_name().to_string_lossy().into_owned()).filter(|n| n.contains(".tmp-")).collect())
        .unwrap_or_default()
}

#[test]
fn d6_a_cache_temporary_left_by_sigkill_is_removed_by_the_next_run() {
    // SIGKILL cannot be handled: a bake killed while it writes leaves its temporary in the cache
    // (three kills left 202 MB that later runs never cleaned). The next run removes it, since its
    // writer is dead and nobody holds its lock.
    let (dir, scene) = scene_dir();
    std::fs::write(&scene, micro_scene()).unwrap();
    let cache = dir.path().join("cache");
    let bake_only = |extra: &[&str]| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_render"));
        c.args([
            scene.to_str().unwrap(),
            "--bake-only",
            "--pnd-cache",
            cache.to_str().unwrap(),
            "--width",
            "640",
            "--height",
            "480",
        ])
        .args(extra);
        c
    };
    let mut left = Vec::new();
    // The write lasts a fraction of a second: poll for the temporary and kill the writer when it
    // appears; a larger map widens the window if an attempt misses it.
    for size in [256, 512, 1024, 1024] {
        let map = dir.path().join("plate_micro.png");
        pnd_bake::generate::to_rgb16(&pnd_bake::generate::generate(pnd_bake::generate::Kind::Scratches, size, 1))
            .save(&map)
            .unwrap();
        let _ = std::fs::remove_dir_all(&cache);
        let mut child = bake_only(&[]).stdout(std::process::Stdio::null()).stderr(std::process::Stdio::null()).spawn().unwrap();
        let caught = loop {
            if !temporaries(&cache).is_empty() {
                break true;
            }
            if child.try_wait().unwrap().is_some() {
                break false;
            }
            std::thread::sleep(std::time::Duration::from_micros(500));
        };
        if caught {
            child.kill().unwrap();
        }
        child.wait().unwrap();
        left = temporaries(&cache);
        if !left.is_empty() {
            break;
        }
    }
    assert!(!left.is_empty(), "never caught a bake while it wrote");
    let o = bake_only(&[]).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(stderr.contains("removed, a temporary file left by a killed bake"), "{stderr}");
    assert!(temporaries(&cache).is_empty(), "{:?} left: {stderr}", temporaries(&cache));
    assert_eq!(std::fs::read_dir(&cache).unwrap().count(), 1, "the baked file alone");
}

#[test]
fn missing_output_directories_are_created_and_named() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("s.ase");
    std::fs::write(&scene, SCENE).unwrap();
    let out = dir.path().join("out/a/b.png");
    let exr = dir.path().join("exr/b.exr");
    let args = [scene.to_str().unwrap(), "-o", out.to_str().unwrap(), "--exr", exr.to_str().unwrap(), "--width", "8"];
    let o = run(&[&args[..], &["--height", "6", "--spp", "1"]].concat());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(out.is_file() && exr.is_file());
    assert!(err.contains(&format!("created directory {}", dir.path().join("out/a").display())), "{err}");
}
