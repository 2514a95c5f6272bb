//! Parts and merges through the `render` binary (no Slurm needed): tiles and sample passes of an
//! animated scene with a microstructure floor merge into the one-process images bit for bit, and
//! `render merge` refuses missing, foreign and unreadable parts with one line naming them;
//! `render merge --parts-from` reads its parts from a list; `render farm --dry-run` prints the
//! job array and its dependent merge, and refuses more tasks than a farm submits and paths that
//! cannot go into a batch script before anything else.

mod common;

use std::ffi::OsString;
use std::path::Path;

use common::{IMAGE, assert_same_image, render, render_ok, render_whole, scene_dir, strings};

/// Renders a part of `scene` into `out` (numbered by frame): `IMAGE` with `extra` options (which
/// replace those of `IMAGE` they name).
fn part(scene: &Path, out: &Path, extra: &[&str]) {
    let mut args = strings(&[&scene, &"-o", &out]);
    for pair in IMAGE.chunks(2) {
        if !extra.contains(&pair[0]) {
            args.extend(pair.iter().map(OsString::from));
        }
    }
    args.extend(extra.iter().map(OsString::from));
    render_ok(&args);
}

fn merge(dir: &Path, parts: &[&Path], extra: &[&str]) -> std::process::Output {
    let mut args = strings(&[&"merge", &"-o", &dir.join("merged.png"), &"--exr", &dir.join("merged.exr")]);
    args.extend(extra.iter().map(OsString::from));
    args.extend(parts.iter().map(|p| p.as_os_str().to_os_string()));
    render(&args)
}

/// One `error: …` line naming `name` and saying `what`.
fn refused(o: &std::process::Output, name: &str, what: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.starts_with("error: ") && err.contains(name) && err.contains(what), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
}

#[test]
fn tiles_and_sample_passes_merge_into_the_single_process_images_bit_for_bit() {
    let (dir, scene) = scene_dir();
    let d = dir.path();
    render_whole(d, &scene, &[]);
    let parts = d.join("parts");
    std::fs::create_dir(&parts).unwrap();
    // Both frames as 4 tiles, each task rendering one frame as `render farm` runs them.
    for f in ["0", "1"] {
        for t in 0..4 {
            let tile = format!("{t}/4");
            part(&scene, &parts.join(format!("t{t}.exr")), &["--frames", f, "--footprint-frame", "0", "--tile", &tile]);
        }
    }
    let all: Vec<_> = (0..2u32).flat_map(|f| (0..4).map(move |t| format!("t{t}_{f:04}.exr"))).map(|n| parts.join(n)).collect();
    let o = merge(d, &all.iter().map(|p| p.as_path()).collect::<Vec<_>>(), &["--frames", "0..1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["0000", "0001"] {
        assert_same_image(
            &d.join(format!("merged_{f}.png")),
            &d.join(format!("merged_{f}.exr")),
            &d.join(format!("whole_{f}.png")),
            &d.join(format!("whole_{f}.exr")),
        );
    }
    // Frame 1 in two passes: samples 0..2 of 6 whole, samples 2..6 (the total by default) as
    // 3 tiles. The pattern is stratified for 6 samples in both, and the second pass replays the
    // camera vertices of samples 0..2 (the pixel's shared P-NDF candidate list).
    let passes = d.join("passes");
    std::fs::create_dir(&passes).unwrap();
    part(&scene, &passes.join("a.exr"), &["--frames", "1", "--footprint-frame", "0", "--spp", "2", "--spp-total", "6"]);
    for t in 0..3 {
        let tile = format!("{t}/3");
        let out = passes.join(format!("b{t}.exr"));
        part(&scene, &out, &["--frames", "1", "--footprint-frame", "0", "--spp", "4", "--spp-offset", "2", "--tile", &tile]);
    }
    let p: Vec<_> = ["a", "b0", "b1", "b2"].iter().map(|n| passes.join(format!("{n}_0001.exr"))).collect();
    let o = merge(d, &p.iter().map(|p| p.as_path()).collect::<Vec<_>>(), &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_image(&d.join("merged.png"), &d.join("merged.exr"), &d.join("whole_0001.png"), &d.join("whole_0001.exr"));
    // A first pass stratified for its own 2 samples does not belong to a 6-sample image.
    part(&scene, &passes.join("own.exr"), &["--frames", "1", "--footprint-frame", "0", "--spp", "2", "--spp-offset", "0"]);
    let own = passes.join("own_0001.exr");
    let o = merge(d, &[&p[1], &own, &p[2], &p[3]], &[]);
    refused(&o, "own_0001.exr", "stratified for 2 spp, not 6");
}

#[test]
fn merge_refuses_missing_foreign_and_unreadable_parts_naming_them() {
    let (dir, scene) = scene_dir();
    let d = dir.path();
    let tile = |t: u32, extra: &[&str]| {
        let name = format!("t{t}{}.exr", extra.join("").replace("-", ""));
        let mut e = vec!["--tile".to_string(), format!("{t}/2")];
        e.extend(extra.iter().map(|s| s.to_string()));
        part(&scene, &d.join(&name), &e.iter().map(String::as_str).collect::<Vec<_>>());
        if extra.contains(&"--frames") { render::film::numbered(&d.join(name), 1) } else { d.join(name) }
    };
    let (a, b) = (tile(0, &[]), tile(1, &[]));
    let o = merge(d, &[&a], &[]);
    refused(&o, "frame 0", "no part holds tile 1/2 (rows 12..24)");
    for (extra, what) in [
        (&["--seed", "1"][..], "seed 1, not 0"),
        (&["--width", "16"][..], "size 16x24, not 32x24"),
        (&["--max-depth", "3"][..], "max_depth: 3, not max_depth: 8"),
        (&["--spp", "4"][..], "stratified for 4 spp, not 6"),
        (&["--frames", "1", "--footprint-frame", "0"][..], "is frame 1, but"),
        (&["--frames", "1"][..], "footprint_frame: 1, not footprint_frame: 0"),
    ] {
        let odd = tile(1, extra);
        refused(&merge(d, &[&a, &odd], &[]), odd.file_name().unwrap().to_str().unwrap(), what);
    }
    // Other scene contents: the same scene with a brighter light.
    let other = d.join("other.ase");
    std::fs::write(&other, common::SCENE.replace("*LIGHT_INTENSITY 10", "*LIGHT_INTENSITY 11")).unwrap();
    let foreign = d.join("foreign.exr");
    part(&other, &foreign, &["--tile", "1/2"]);
    refused(&merge(d, &[&a, &foreign], &[]), "foreign.exr", "other scene contents");
    refused(&merge(d, &[&a, &b, &a], &[]), "t0.exr", "overlaps");
    refused(&merge(d, &[&a, &d.join("nope.exr")], &[]), "nope.exr", "cannot read");
    refused(&merge(d, &[&a, &b], &["--frames", "0..1"]), "frame 1", "missing part");
    render_ok(&strings(&[
        &scene,
        &"-o",
        &d.join("plain.png"),
        &"--exr",
        &d.join("plain.exr"),
        &"--width",
        &"4",
        &"--height",
        &"3",
    ]));
    refused(&merge(d, &[&a, &d.join("plain.exr")], &[]), "plain.exr", "not a render part");
    refused(&merge(d, &[&a, &b], &["--expect-identity", "0000000000000000"]), "t0.exr", "identity");
    // A part is never written over its scene, and takes no --exr.
    let o = render(&strings(&[&scene, &"-o", &scene, &"--tile", &"0/2"]));
    refused(&o, "s.ase", "refusing to write over");
    let o = render(&strings(&[&scene, &"-o", &d.join("x.exr"), &"--exr", &d.join("y.exr"), &"--tile", &"0/2"]));
    refused(&o, "--exr", "part");
    let o = render(&strings(&[&scene, &"-o", &d.join("x.exr"), &"--height", &"3", &"--tile", &"0/4"]));
    refused(&o, "4 tiles for 3 rows", "at most 3 tiles");
    let o = render(&strings(&[&scene, &"-o", &d.join("x.exr"), &"--spp", &"4", &"--spp-offset", &"4", &"--spp-total", &"6"]));
    refused(&o, "samples 4..8", "--spp-total 6");
    assert_eq!(merge(d, &[&a, &b], &[]).status.code(), Some(0));
    for bad in ["4/4", "x", "1/0"] {
        assert_eq!(render(&strings(&[&scene, &"-o", &d.join("x.exr"), &"--tile", &bad])).status.code(), Some(2), "{bad}");
    }
}

#[test]
fn farm_dry_run_prints_the_array_the_dependent_merge_and_changes_nothing() {
    let (dir, scene) = scene_dir();
    let d = dir.path();
    let out = d.join("anim.png");
    let mut args = strings(&[&"farm", &scene, &"-o", &out, &"--frames", &"0..1", &"--tiles", &"4", &"--dry-run"]);
    args.extend(IMAGE.iter().map(OsString::from));
    args.extend(["--partition", "gpu", "--max-parallel", "3", "--sbatch-arg=--account=lab"].map(OsString::from));
    let o = render(&args);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let work = d.join("anim.farm");
    for line in [
        "#SBATCH --partition=gpu".to_string(),
        "#SBATCH --account=lab".to_string(),
        "frame=$(( 0 + i / 4 ))".to_string(),
        "--footprint-frame 0 --frames \"$frame\" --tile \"$tile/4\"".to_string(),
        "--spp=6 --sampler=stratified".to_string(),
        format!("JOB0=$(sbatch --parsable --array=0-7%3 {})", work.join("render.sbatch").display()),
        format!("sbatch --parsable --dependency=afterok:$JOB0 --kill-on-invalid-dep=yes {}", work.join("merge.sbatch").display()),
        "merge --frames 0..1 --expect-identity ".to_string(),
        format!("--parts-from {}", work.join("parts.list").display()),
        format!("# {} (written on submission: the 8 parts", work.join("parts.list").display()),
    ] {
        assert!(stdout.contains(&line), "{line:?} not in:\n{stdout}");
    }
    assert!(!stdout.contains("tile0003_0001.exr"), "the merge job names its parts in parts.list:\n{stdout}");
    assert!(!work.exists() && !d.join(".pnd-cache").exists(), "a dry run writes nothing and bakes nothing");
    // More tasks than the cluster's array size: several arrays, each with its base index.
    let mut big = args.clone();
    big.extend(["--max-array-size", "3"].map(OsString::from));
    let o = render(&big);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("--array=0-2%3 ") && stdout.contains("--array=0-1%3 --export=ALL,PND_TASK_BASE=6"), "{stdout}");
    assert!(stdout.contains("afterok:$JOB0:$JOB1:$JOB2"), "{stdout}");
    // 24 000 tasks: the merge job's command stays a few lines (its parts are in parts.list; one
    // exec line naming them all passed Linux's 2 MB argument limit at about 40 000 parts).
    let mut many = strings(&[&"farm", &scene, &"-o", &out, &"--frames", &"0..999", &"--tiles", &"24", &"--dry-run"]);
    many.extend(IMAGE.iter().map(OsString::from));
    let o = render(&many);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let merge_job = &stdout[stdout.find("(merge job)").expect("merge job")..];
    let merge_job = &merge_job[..merge_job.find("parts.list (written on submission").expect("end of the merge script")];
    assert!(merge_job.len() < 2000 && merge_job.contains("--parts-from"), "{} bytes:\n{merge_job}", merge_job.len());
    // Options the farm sets per task are refused.
    let mut tiled = args.clone();
    tiled.extend(["--tile", "0/2"].map(OsString::from));
    refused(&render(&tiled), "render farm", "--tile");
}

#[test]
fn merge_reads_its_parts_from_a_list_file_and_refuses_a_list_that_is_none() {
    let (dir, scene) = scene_dir();
    let d = dir.path();
    let (a, b) = (d.join("t0.exr"), d.join("t1.exr"));
    part(&scene, &a, &["--tile", "0/2"]);
    part(&scene, &b, &["--tile", "1/2"]);
    assert_eq!(merge(d, &[&a, &b], &[]).status.code(), Some(0));
    let by_args = (std::fs::read(d.join("merged.png")).unwrap(), common::exr_bits(&d.join("merged.exr")));
    // One path per line, empty lines skipped, relative paths from the current directory (here
    // the test's): the same image as the parts given on the command line.
    let list = d.join("parts.list");
    std::fs::write(&list, format!("{}\n\n{}\n", a.display(), b.display())).unwrap();
    let o = merge(d, &[], &["--parts-from", list.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(std::fs::read(d.join("merged.png")).unwrap() == by_args.0, "PNG differs");
    assert_eq!(common::exr_bits(&d.join("merged.exr")), by_args.1);
    // Listed and given parts add up.
    std::fs::write(&list, format!("{}", b.display())).unwrap();
    assert_eq!(merge(d, &[&a], &["--parts-from", list.to_str().unwrap()]).status.code(), Some(0));
    // A listed part that is missing is named, as on the command line.
    std::fs::write(&list, format!("{}\n{}\n", a.display(), d.join("gone.exr").display())).unwrap();
    refused(&merge(d, &[], &["--parts-from", list.to_str().unwrap()]), "gone.exr", "cannot read");
    // Not a list: a NUL byte (`/dev/zero` at once, not after reading 256 MiB), a missing file.
    refused(&merge(d, &[], &["--parts-from", "/dev/zero"]), "/dev/zero:1", "NUL byte");
    refused(&merge(d, &[], &["--parts-from", d.join("none.list").to_str().unwrap()]), "none.list", "cannot read the part list");
    // Nothing given at all is a usage error; the list is never written over.
    let o = render(&["merge", "-o", "x.png"]);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::write(&list, format!("{}\n{}\n", a.display(), b.display())).unwrap();
    let o = render(&strings(&[&"merge", &"-o", &list, &"--parts-from", &list]));
    refused(&o, "parts.list", "an input of this command");
}

#[test]
fn farm_refuses_too_many_tasks_before_checking_each_frame_and_control_characters_in_paths() {
    let (dir, scene) = scene_dir();
    let d = dir.path();
    let out = d.join("anim.png");
    let farm = |extra: &[&dyn AsRef<std::ffi::OsStr>]| {
        let mut args = strings(&[&"farm", &scene, &"--dry-run"]);
        args.extend(IMAGE.iter().map(OsString::from));
        args.extend(strings(extra));
        render(&args)
    };
    // 100 000 frames × 11 tiles: refused by the task cap before the outputs of the frames are
    // checked one by one (frame 5's is a directory, which that check would refuse first).
    std::fs::create_dir(d.join("anim_0005.png")).unwrap();
    let start = std::time::Instant::now();
    let o = farm(&[&"-o", &out, &"--frames", &"0..99999", &"--tiles", &"11"]);
    refused(&o, "1100000 tasks", "more than a farm submits (1048576)");
    assert!(start.elapsed().as_secs() < 20, "{:?}", start.elapsed());
    // A line break in -o would end the `#SBATCH --job-name` line; in --work-dir the
    // `#SBATCH --output` line.
    let o = farm(&[&"-o", &d.join("a\nb.png")]);
    refused(&o, "-o", "control character");
    let o = farm(&[&"-o", &out, &"--work-dir", &d.join("w\n#SBATCH --x")]);
    refused(&o, "--work-dir", "control character");
    let o = farm(&[&"-o", &d.join("tab\there.png")]);
    refused(&o, "-o", "control character");
    assert!(!d.join("anim.farm").exists());
}
