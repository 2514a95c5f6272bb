//! The `pnd-build` binary end to end, in temporary directories.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pnd-build"))
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("spawn pnd-build")
}

fn ok(args: &[&str]) -> Output {
    let o = run(args);
    assert!(o.status.success(), "{args:?} failed: {}", String::from_utf8_lossy(&o.stderr));
    o
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 temp path")
}

fn files_in(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir).expect("read_dir").map(|e| e.expect("entry").path()).collect();
    v.sort();
    v
}

/// Asserts a failed run with a one-line error naming `name`, and that `out` was not created.
fn fails_naming(args: &[&str], name: &str, out: &Path) -> String {
    let o = run(args);
    assert!(!o.status.success(), "{args:?} unexpectedly succeeded");
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    assert!(err.contains(name), "error does not name {name}: {err}");
    assert!(!out.exists(), "{} left behind", out.display());
    err
}

#[test]
fn identical_input_and_flags_give_byte_identical_files_for_one_and_two_threads() {
    let d = tempfile::tempdir().expect("tempdir");
    let map = d.path().join("s.png");
    ok(&["gen", "scratches", "-o", s(&map), "--size", "96", "--seed", "5", "--quiet"]);
    let mut outs = Vec::new();
    for (name, threads) in [("a.pnd", "1"), ("b.pnd", "2"), ("c.pnd", "2")] {
        let out = d.path().join(name);
        ok(&["bake", s(&map), "-o", s(&out), "--threads", threads, "--step", "0.5", "--quiet"]);
        outs.push(std::fs::read(&out).expect("read"));
    }
    assert!(outs[0] == outs[1] && outs[1] == outs[2], "files differ");
}

#[test]
fn gen_is_deterministic_per_seed_and_writes_16_bit_png() {
    let d = tempfile::tempdir().expect("tempdir");
    for kind in ["scratches", "brushed", "flakes", "bumps"] {
        let (a, b, c) = (d.path().join("a.png"), d.path().join("b.png"), d.path().join("c.png"));
        ok(&["gen", kind, "-o", s(&a), "--size", "64", "--seed", "9", "--quiet"]);
        ok(&["gen", kind, "-o", s(&b), "--size", "64", "--seed", "9", "--quiet"]);
        ok(&["gen", kind, "-o", s(&c), "--size", "64", "--seed", "10", "--quiet"]);
        let (ba, bb, bc) = (std::fs::read(&a).expect("a"), std::fs::read(&b).expect("b"), std::fs::read(&c).expect("c"));
        assert_eq!(ba, bb, "{kind}");
        assert_ne!(ba, bc, "{kind}");
        let img = image::open(&a).expect("decode");
        assert_eq!(img.color(), image::ColorType::Rgb16, "{kind}");
        assert_eq!((img.width(), img.height()), (64, 64));
    }
}

#[test]
fn inspect_json_reports_the_documented_fields_correctly() {
    let d = tempfile::tempdir().expect("tempdir");
    let map = d.path().join("b.png");
    let out = d.path().join("b.pnd");
    ok(&["gen", "bumps", "-o", s(&map), "--size", "64", "--quiet"]);
    ok(&["bake", s(&map), "-o", s(&out), "--levels", "3", "--sigma-r", "0.01", "--compress", "--quiet"]);
    let o = ok(&["inspect", s(&out), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    assert_eq!(v["version"].as_str().map(|x| x.split('.').count()), Some(2));
    assert_eq!(v["width"], 64);
    assert_eq!(v["height"], 64);
    assert_eq!(v["step"].as_f64(), Some(1.0));
    assert!((v["sigma_r"].as_f64().expect("sigma_r") - 0.01).abs() < 1e-7);
    assert_eq!(v["compressed"], true);
    assert_eq!(v["element_size"], 52);
    assert_eq!(v["bytes"].as_u64(), Some(std::fs::metadata(&out).expect("meta").len()));
    assert_eq!(v["source"]["name"], "b.png");
    let hash = format!("{:016x}", xxhash_rust::xxh3::xxh3_64(&std::fs::read(&map).expect("map")));
    assert_eq!(v["source"]["hash"].as_str(), Some(hash.as_str()));
    let levels = v["levels"].as_array().expect("levels array");
    assert_eq!(levels.len(), 3);
    for (k, l) in levels.iter().enumerate() {
        let side = 64u64 >> k;
        assert_eq!(l["level"].as_u64(), Some(k as u64));
        assert_eq!(l["spacing"].as_f64(), Some((1u64 << k) as f64));
        // Level 0 holds one element per cell, coarser levels 1 to lobes_max lobes per cell.
        let elements = l["elements"].as_u64().expect("elements");
        let lobes_max = l["lobes_max"].as_u64().expect("lobes_max");
        assert_eq!(l["grid"], serde_json::json!([side, side]));
        assert!(elements >= side * side && elements <= side * side * lobes_max, "level {k}: {elements} elements");
        assert_eq!(k == 0, lobes_max == 1 && elements == side * side);
        assert!((l["lobes_mean"].as_f64().expect("lobes_mean") - elements as f64 / (side * side) as f64).abs() < 1e-9);
        let (p50, p95) = (l["error_p50"].as_f64().expect("p50"), l["error_p95"].as_f64().expect("p95"));
        assert!((0.0..=p95).contains(&p50) && p95 <= 2.0, "level {k}: errors {p50} {p95}");
        assert_eq!(k == 0, p95 == 0.0);
        assert_eq!(l["stored"], true);
        let nodes = l["nodes"].as_u64().expect("nodes");
        assert!(nodes >= 1 && nodes < elements);
        assert!(l["depth"].as_u64().expect("depth") >= 1);
        let leaves: u64 = l["leaf_sizes"]
            .as_array()
            .expect("hist")
            .iter()
            .map(|h| h["size"].as_u64().unwrap_or(0) * h["leaves"].as_u64().unwrap_or(0))
            .sum();
        assert_eq!(leaves, elements, "leaf histogram covers the elements");
    }
    let text = ok(&["inspect", s(&out)]);
    assert!(String::from_utf8_lossy(&text.stdout).contains("level  2"));
}

#[test]
fn dump_level_writes_one_pixel_per_grid_cell() {
    let d = tempfile::tempdir().expect("tempdir");
    let (map, out, img) = (d.path().join("f.png"), d.path().join("f.pnd"), d.path().join("l1.png"));
    ok(&["gen", "flakes", "-o", s(&map), "--size", "64", "--quiet"]);
    ok(&["bake", s(&map), "-o", s(&out), "--quiet"]);
    ok(&["inspect", s(&out), "--dump-level", "1", "-o", s(&img)]);
    let p = image::open(&img).expect("decode dump");
    assert_eq!((p.width(), p.height()), (32, 32));
    let missing = d.path().join("l9.png");
    fails_naming(&["inspect", s(&out), "--dump-level", "9", "-o", s(&missing)], "f.pnd", &missing);
}

/// A PNG whose IHDR claims `w × h` texels but which holds no pixel data.
fn png_header_only(w: u32, h: u32) -> Vec<u8> {
    fn crc32(data: &[u8]) -> u32 {
        let mut c = 0xFFFF_FFFFu32;
        for &b in data {
            c ^= b as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
            }
        }
        !c
    }
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    let mut v = b"\x89PNG\r\n\x1a\n".to_vec();
    v.extend_from_slice(&13u32.to_be_bytes());
    v.extend_from_slice(&ihdr);
    v.extend_from_slice(&crc32(&ihdr).to_be_bytes());
    // An empty IDAT chunk, so a decoder reaches the end of the header.
    v.extend_from_slice(&0u32.to_be_bytes());
    v.extend_from_slice(b"IDAT");
    v.extend_from_slice(&crc32(b"IDAT").to_be_bytes());
    v
}

#[test]
fn bad_inputs_give_one_line_errors_naming_the_file_and_leave_no_output() {
    let d = tempfile::tempdir().expect("tempdir");
    let out = d.path().join("out.pnd");
    let o = s(&out);
    let good = d.path().join("good.png");
    ok(&["gen", "bumps", "-o", s(&good), "--size", "16", "--quiet"]);

    fails_naming(&["bake", s(&d.path().join("missing.png")), "-o", o], "missing.png", &out);

    let text = d.path().join("notes.png");
    std::fs::write(&text, "not an image").expect("write");
    fails_naming(&["bake", s(&text), "-o", o], "notes.png", &out);

    let tiny = d.path().join("tiny.png");
    image::RgbImage::from_pixel(1, 1, image::Rgb([128, 128, 255])).save(&tiny).expect("save");
    let e = fails_naming(&["bake", s(&tiny), "-o", o], "tiny.png", &out);
    assert!(e.contains("1x1"));

    let huge = d.path().join("huge.png");
    std::fs::write(&huge, png_header_only(100_000, 100_000)).expect("write");
    let e = fails_naming(&["bake", s(&huge), "-o", o], "huge.png", &out);
    assert!(e.contains("limit"), "{e}");

    let grey = d.path().join("grey.png");
    image::GrayImage::from_pixel(8, 8, image::Luma([200])).save(&grey).expect("save");
    let e = fails_naming(&["bake", s(&grey), "-o", o], "grey.png", &out);
    assert!(e.contains("grey"), "{e}");

    for step in ["0", "-1", "nan"] {
        // Refused by the argument parser, naming the flag, with exit status 2 and before any work.
        let r = run(&["bake", s(&good), "-o", o, "--step", step]);
        let e = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{e}");
        assert!(e.starts_with("error:") && e.contains("--step"), "{e}");
        assert!(!out.exists());
    }

    let nested = d.path().join("no-such-dir").join("out.pnd");
    fails_naming(&["bake", s(&good), "-o", s(&nested)], "no-such-dir", &nested);

    // Only the inputs remain: no temporary files either.
    let names: Vec<String> =
        files_in(d.path()).iter().filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned())).collect();
    assert_eq!(names, ["good.png", "grey.png", "huge.png", "notes.png", "tiny.png"]);
}

#[test]
fn zero_and_nan_normals_are_repaired_and_counted_or_refused_with_no_repair() {
    let d = tempfile::tempdir().expect("tempdir");
    let exr = d.path().join("holes.exr");
    let mut img = image::Rgb32FImage::from_pixel(8, 8, image::Rgb([0.5, 0.5, 1.0]));
    img.put_pixel(2, 3, image::Rgb([0.5, 0.5, 0.5]));
    img.put_pixel(5, 1, image::Rgb([f32::NAN, 0.5, 1.0]));
    img.save(&exr).expect("save exr");
    let out = d.path().join("holes.pnd");
    let o = ok(&["bake", s(&exr), "-o", s(&out)]);
    let summary = String::from_utf8_lossy(&o.stdout);
    assert!(summary.contains("2 texels repaired"), "{summary}");
    std::fs::remove_file(&out).expect("rm");
    let e = fails_naming(&["bake", s(&exr), "-o", s(&out), "--no-repair"], "holes.exr", &out);
    assert!(e.contains("NaN or zero-length"), "{e}");
}

#[test]
fn help_explains_every_bake_flag() {
    let o = ok(&["bake", "--help"]);
    let h = String::from_utf8_lossy(&o.stdout);
    for flag in [
        "--step",
        "--sigma-r",
        "--levels",
        "--min-level",
        "--max-level",
        "--leaf-size",
        "--compress",
        "--threads",
        "--quiet",
        "--green-down",
        "--wrap",
        "--no-repair",
    ] {
        assert!(h.contains(flag), "{flag} missing from help");
    }
}

#[test]
fn min_and_max_level_store_only_that_range() {
    let d = tempfile::tempdir().expect("tempdir");
    let (map, out) = (d.path().join("b.png"), d.path().join("b.pnd"));
    ok(&["gen", "brushed", "-o", s(&map), "--size", "64", "--quiet"]);
    ok(&["bake", s(&map), "-o", s(&out), "--min-level", "1", "--max-level", "2", "--quiet"]);
    let o = ok(&["inspect", s(&out), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let stored: Vec<u64> = v["levels"]
        .as_array()
        .expect("levels")
        .iter()
        .filter(|l| l["stored"] == true)
        .filter_map(|l| l["level"].as_u64())
        .collect();
    assert_eq!(stored, [1, 2]);
    // Level 0 was built (and measured against) but not stored.
    assert_eq!(v["levels"][0]["level"], 0);
    assert_eq!(v["levels"][0]["elements"], 0);
    assert_eq!(v["levels"][1]["grid"], serde_json::json!([32, 32]));
}

/// Runs the binary under `umask MASK` (through `sh`, so the test does not change its own umask).
fn run_with_umask(mask: &str, args: &[&str]) -> Output {
    Command::new("sh")
        .arg("-c")
        .arg(format!("umask {mask} && exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_pnd-build"))
        .args(args)
        .output()
        .expect("spawn sh")
}

fn mode(p: &Path) -> u32 {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(p).expect("metadata").permissions().mode() & 0o777
}

/// Asserts a one-line refusal naming `name` with exit status 1.
fn refused(o: &Output, name: &str, what: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    assert!(err.starts_with("error: ") && err.contains(name) && err.contains(what), "{err}");
}

#[test]
fn d1_bake_refuses_to_replace_its_input() {
    let d = tempfile::tempdir().expect("tempdir");
    let same = d.path().join("same.png");
    ok(&["gen", "bumps", "-o", s(&same), "--size", "16", "--quiet"]);
    let before = std::fs::read(&same).expect("read");
    refused(&run(&["bake", s(&same), "-o", s(&same)]), "same.png", "an input of this command");
    // The same file under another name of its directory.
    let again = d.path().join(".").join("same.png");
    refused(&run(&["bake", s(&same), "-o", s(&again)]), "same.png", "an input of this command");
    assert_eq!(std::fs::read(&same).expect("read"), before, "the input is untouched");
    assert_eq!(files_in(d.path()).len(), 1, "no temporary file left");
}

#[test]
fn d2_inspect_dump_level_refuses_to_replace_the_pnd_it_reads() {
    let d = tempfile::tempdir().expect("tempdir");
    let (map, x) = (d.path().join("m.png"), d.path().join("x.pnd"));
    ok(&["gen", "flakes", "-o", s(&map), "--size", "16", "--quiet"]);
    ok(&["bake", s(&map), "-o", s(&x), "--quiet"]);
    let before = std::fs::read(&x).expect("read");
    refused(&run(&["inspect", s(&x), "--dump-level", "0", "-o", s(&x)]), "x.pnd", "an input of this command");
    assert_eq!(std::fs::read(&x).expect("read"), before);
    ok(&["inspect", s(&x)]);
}

#[test]
fn d5_no_command_replaces_a_fifo_or_a_directory() {
    let d = tempfile::tempdir().expect("tempdir");
    let (map, pnd) = (d.path().join("m.png"), d.path().join("m.pnd"));
    ok(&["gen", "bumps", "-o", s(&map), "--size", "16", "--quiet"]);
    ok(&["bake", s(&map), "-o", s(&pnd), "--quiet"]);
    let fifo = d.path().join("fifo");
    let made = Command::new("mkfifo").arg(&fifo).status().expect("mkfifo");
    assert!(made.success());
    let dir = d.path().join("dir");
    std::fs::create_dir(&dir).expect("mkdir");
    for (target, kind) in [(&fifo, "a fifo"), (&dir, "a directory")] {
        let t = s(target);
        refused(&run(&["gen", "bumps", "-o", t, "--size", "16"]), t, kind);
        refused(&run(&["bake", s(&map), "-o", t]), t, kind);
        refused(&run(&["inspect", s(&pnd), "--dump-level", "0", "-o", t]), t, kind);
        refused(&run(&["ndf", s(&pnd), "--at", "0.5,0.5", "-o", t]), t, kind);
    }
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::metadata(&fifo).expect("fifo").file_type().is_fifo(), "the fifo is still a fifo");
    assert!(dir.is_dir());
}

#[test]
fn d7_outputs_get_the_mode_of_a_plain_create_and_replaced_files_keep_theirs() {
    let d = tempfile::tempdir().expect("tempdir");
    let (map, pnd, pic, exr) = (d.path().join("m.png"), d.path().join("m.pnd"), d.path().join("l0.png"), d.path().join("d.exr"));
    let ok022 = |args: &[&str]| {
        let o = run_with_umask("022", args);
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    };
    ok022(&["gen", "bumps", "-o", s(&map), "--size", "16", "--quiet"]);
    ok022(&["bake", s(&map), "-o", s(&pnd), "--quiet"]);
    ok022(&["inspect", s(&pnd), "--dump-level", "0", "-o", s(&pic)]);
    ok022(&["ndf", s(&pnd), "--at", "0.5,0.5", "--size", "8", "-o", s(&exr)]);
    for p in [&map, &pnd, &pic, &exr] {
        assert_eq!(mode(p), 0o644, "{}", p.display());
    }
    // Overwriting keeps the file's mode, whatever the umask (as writing into it would).
    let o = run_with_umask("077", &["bake", s(&map), "-o", s(&pnd), "--quiet", "--step", "2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(mode(&pnd), 0o644);
}

/// Runs `pnd-build` with `args` under `ulimit -v kb` (an address-space limit of `kb` kilobytes).
fn run_limited(kb: u64, args: &[&str]) -> Output {
    Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {kb} && exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_pnd-build"))
        .args(args)
        .output()
        .expect("spawn pnd-build under ulimit")
}

/// A clap refusal: status 2, `error:` first, naming `flag`.
fn parser_refused(args: &[&str], flag: &str) -> String {
    let o = run(args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.starts_with("error:") && err.contains(flag), "{err}");
    err
}

/// A 64² bumps map and its default bake in `d`.
fn small_bake(d: &Path) -> (PathBuf, PathBuf) {
    let (map, pnd) = (d.join("m.png"), d.join("m.pnd"));
    ok(&["gen", "bumps", "-o", s(&map), "--size", "64", "--quiet"]);
    ok(&["bake", s(&map), "-o", s(&pnd), "--quiet"]);
    (map, pnd)
}

#[test]
fn a1_bench_holds_a_bounded_batch_of_queries() {
    // `bench --queries 4294967295` allocated 120 GB up front and aborted; 4 M queries (112 MB up
    // front) now run under a 64 MB address-space limit.
    let d = tempfile::tempdir().expect("tempdir");
    let (_, pnd) = small_bake(d.path());
    let o = run_limited(64 * 1024, &["bench", s(&pnd), "--sigma", "0.01", "--queries", "4000000", "--query-normals", "uniform"]);
    assert!(o.status.success(), "{:?}: {}", o.status, String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    assert_eq!(v["queries"], 4_000_000);
}

#[test]
fn h2_bake_threads_beyond_the_limit_are_refused_by_the_parser() {
    let err = parser_refused(&["bake", "a.png", "-o", "a.pnd", "--threads", "100000"], "--threads");
    assert!(err.contains("from 1 to"), "{err}");
}

#[test]
fn h5_a_10_gb_sparse_file_is_refused_by_its_header_not_mapped_whole() {
    // It was mapped with MAP_POPULATE and read whole (10.5 GB) before "bad magic bytes"; under a
    // 1 GB address-space limit the map itself failed.
    let d = tempfile::tempdir().expect("tempdir");
    let big = d.path().join("big.pnd");
    std::fs::File::create(&big).and_then(|f| f.set_len(10 << 30)).expect("sparse file");
    refused(&run_limited(1 << 20, &["inspect", s(&big)]), "big.pnd", "bad magic bytes");
}

#[test]
fn h3_a_large_sparse_normal_map_under_an_address_space_limit_is_refused_not_aborted() {
    // Room for the whole file (up to 5 GiB) was reserved once its first 64 bytes looked like a
    // PNG: under a 1 GB address-space limit a 3 GiB sparse file aborted the bake (SIGABRT,
    // "memory allocation failed") instead of being refused.
    let d = tempfile::tempdir().expect("tempdir");
    let big = d.path().join("big.png");
    std::fs::write(&big, png_header_only(64, 64)).expect("write");
    std::fs::OpenOptions::new().write(true).open(&big).and_then(|f| f.set_len(3 << 30)).expect("sparse file");
    let out = d.path().join("big.pnd");
    let o = run_limited(1 << 20, &["bake", s(&big), "-o", s(&out)]);
    refused(&o, "big.png", "no memory for its 3221225472 bytes");
    assert!(!out.exists() && temporaries(d.path()).is_empty(), "{:?}", files_in(d.path()));
}

#[test]
fn bake_memory_step_0_01_on_a_64_map_is_refused_up_front_with_its_estimate() {
    // Single-lobe levels (--lobes 1): 54.6 M elements, 4.3 GB of bake memory measured and a
    // 3.7 GB file. The default coarse levels keep up to 2^k lobes a cell (at most 16), which the
    // estimate counts in full: 80.2 M elements. Under a 1.5 GB address-space limit the bake is
    // refused before it allocates, saying what it needs and what there is.
    let d = tempfile::tempdir().expect("tempdir");
    let map = d.path().join("m.png");
    ok(&["gen", "bumps", "-o", s(&map), "--size", "64", "--quiet"]);
    let out = d.path().join("m.pnd");
    for (lobes, elements, memory) in
        [(None, "80212304 elements", "7.1 GB of memory"), (Some("1"), "54613269 elements", "5.6 GB of memory")]
    {
        let mut args = vec!["bake", s(&map), "-o", s(&out), "--step", "0.01"];
        args.extend(lobes.iter().flat_map(|l| ["--lobes", *l]));
        let o = run_limited(1536 * 1024, &args);
        refused(&o, "m.png", "invalid step");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(elements) && err.contains(memory) && err.contains("is available"), "{err}");
        assert!(!out.exists());
    }
}

#[test]
fn minor_sigma_r_1e_30_is_refused_as_the_parameter() {
    // It used to fail after the bake, blaming the output's "elements section".
    let err = parser_refused(&["bake", "a.png", "-o", "a.pnd", "--sigma-r", "1e-30"], "--sigma-r");
    assert!(err.contains("1e-6") && !err.contains("elements section"), "{err}");
}

#[test]
fn minor_huge_footprints_are_refused_without_a_debug_dump() {
    let d = tempfile::tempdir().expect("tempdir");
    let (_, pnd) = small_bake(d.path());
    let out = d.path().join("n.exr");
    for args in [
        &["ndf", s(&pnd), "--at", "0.5,0.5", "--sigma", "1e30", "-o", s(&out)][..],
        &["ndf", s(&pnd), "--at", "0.5,0.5", "--aniso", "1e30,1,0", "-o", s(&out)],
        &["bench", s(&pnd), "--sigma", "1e30"],
    ] {
        let err = parser_refused(args, "1e30");
        assert!(!err.contains("Footprint {") && err.contains("1e6"), "{err}");
    }
}

#[test]
fn minor_zstd_level_22_is_refused() {
    // Level 22 used 727 MB for a 337 KB output; levels above 19 are refused.
    parser_refused(&["bake", "a.png", "-o", "a.pnd", "--compress", "--zstd-level", "22"], "--zstd-level");
    let d = tempfile::tempdir().expect("tempdir");
    let (map, _) = small_bake(d.path());
    ok(&["bake", s(&map), "-o", s(&d.path().join("z.pnd")), "--compress", "--zstd-level", "19", "--quiet"]);
}

#[test]
fn minor_an_unwritable_output_directory_is_refused_before_the_bake() {
    // Nobody, root included, creates files in /proc/self: the output is refused before the input
    // is even read (it does not exist here).
    let o = run(&["bake", "/nonexistent/m.png", "-o", "/proc/self/x.pnd"]);
    refused(&o, "/proc/self/x.pnd", "cannot write into directory /proc/self");
}

#[test]
fn w3_inward_normals_are_reported_and_refused_under_no_repair() {
    let d = tempfile::tempdir().expect("tempdir");
    let map = d.path().join("inward.png");
    image::RgbImage::from_pixel(16, 16, image::Rgb([128, 128, 0])).save(&map).expect("png");
    let out = d.path().join("inward.pnd");
    let o = ok(&["bake", s(&map), "-o", s(&out)]);
    let (stdout, stderr) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("256 texels repaired (256 pointing into the surface)"), "{stdout}");
    assert!(stderr.contains("warning:") && stderr.contains("into the surface") && stderr.contains("mean normal"), "{stderr}");
    let o = run(&["bake", s(&map), "-o", s(&d.path().join("refused.pnd")), "--no-repair"]);
    refused(&o, "inward.png", "pointing into the surface");
}

/// The temporary files (`NAME.tmp-PID-XXXXXX`) in `dir`.
fn temporaries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .expect("read_dir")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp-"))
        .collect()
}

/// Whether `dir` holds a temporary with content: the output's own temporary being written, not
/// the empty one `check_target` creates and removes again to probe the directory before the bake.
fn writing_output(dir: &Path) -> bool {
    std::fs::read_dir(dir)
        .expect("read_dir")
        .flatten()
        .any(|e| e.file_name().to_string_lossy().contains(".tmp-") && e.metadata().is_ok_and(|m| m.is_file() && m.len() > 0))
}

/// Spawns `pnd-build bake MAP -o OUT --quiet` (through `sh -c PRELUDE; exec …` when a prelude is
/// given) with SIGTERM, SIGHUP and SIGINT at their defaults whatever this test inherited (under
/// `nohup` it would pass SIGHUP on ignored), waits until it writes the output's temporary in
/// `out_dir`, then sends it SIG`signal` (by name, through `kill`). Returns the exit status and
/// whether the signal was sent while the temporary was being written (false: the bake finished
/// first).
fn signal_during_the_write(
    prelude: Option<&str>,
    map: &Path,
    out: &Path,
    out_dir: &Path,
    signal: &str,
) -> (std::process::ExitStatus, bool) {
    use std::os::unix::process::CommandExt;
    let args = ["bake", s(map), "-o", s(out), "--quiet"];
    let mut command = match prelude {
        Some(p) => {
            let mut c = Command::new("sh");
            c.arg("-c").arg(format!("{p}; exec \"$0\" \"$@\"")).arg(env!("CARGO_BIN_EXE_pnd-build"));
            c
        }
        None => bin(),
    };
    // SAFETY: between fork and exec the closure only calls `signal`, which is async-signal-safe.
    unsafe {
        command.pre_exec(|| {
            for signal in [libc::SIGTERM, libc::SIGHUP, libc::SIGINT] {
                libc::signal(signal, libc::SIG_DFL);
            }
            Ok(())
        });
    }
    let mut child = command.args(args).spawn().expect("spawn");
    let seen = loop {
        if writing_output(out_dir) {
            break true;
        }
        if child.try_wait().expect("try_wait").is_some() {
            break false;
        }
        std::thread::sleep(std::time::Duration::from_micros(200));
    };
    if seen {
        let kill = Command::new("sh").arg("-c").arg(format!("kill -{signal} {}", child.id())).status().expect("kill");
        assert!(kill.success());
    }
    (child.wait().expect("wait"), seen)
}

#[test]
fn d6_sigterm_sighup_and_sigint_during_a_write_remove_the_temporary() {
    use std::os::unix::process::ExitStatusExt;
    let d = tempfile::tempdir().expect("tempdir");
    let out_dir = d.path().join("out");
    std::fs::create_dir(&out_dir).expect("mkdir");
    for (signal, number) in [("TERM", 15), ("HUP", 1), ("INT", 2)] {
        let mut caught = false;
        // The write lasts a fraction of a second: poll for the temporary and signal the writer
        // when it appears; a larger map widens the window if an attempt misses it.
        for size in [512, 1024, 2048] {
            let map = d.path().join(format!("m{size}.png"));
            if !map.exists() {
                ok(&["gen", "scratches", "-o", s(&map), "--size", &size.to_string(), "--quiet"]);
            }
            let out = out_dir.join("m.pnd");
            // Signalled only once the output's own temporary has content: the empty probe of
            // `check_target` before the bake would test nothing of the write.
            let (status, _) = signal_during_the_write(None, &map, &out, &out_dir, signal);
            assert!(temporaries(&out_dir).is_empty(), "SIG{signal} left {:?}", temporaries(&out_dir));
            // The bake may have finished before the signal landed; otherwise it died of it.
            if status.signal() == Some(number) {
                assert!(!out.exists(), "SIG{signal} during the write left {}", out.display());
                caught = true;
                break;
            }
            assert!(status.success(), "SIG{signal}: {status:?}");
            let _ = std::fs::remove_file(&out);
        }
        assert!(caught, "never caught a write to signal it with SIG{signal}");
    }
}

#[test]
fn d6_sighup_inherited_as_ignored_stays_ignored_and_the_bake_completes() {
    // Under `nohup` (here `trap "" HUP`, which hands the bake SIGHUP ignored) a SIGHUP killed the
    // bake: the handler that removes temporaries was installed over the inherited SIG_IGN.
    let d = tempfile::tempdir().expect("tempdir");
    let out_dir = d.path().join("out");
    std::fs::create_dir(&out_dir).expect("mkdir");
    let mut hit = false;
    for size in [512, 1024, 2048] {
        let map = d.path().join(format!("m{size}.png"));
        ok(&["gen", "scratches", "-o", s(&map), "--size", &size.to_string(), "--quiet"]);
        let out = out_dir.join("m.pnd");
        let (status, seen) = signal_during_the_write(Some("trap '' HUP"), &map, &out, &out_dir, "HUP");
        assert!(status.success(), "a bake with SIGHUP ignored died of it: {status:?}");
        assert!(out.exists() && temporaries(&out_dir).is_empty(), "{:?}", files_in(&out_dir));
        // The file is whole: the same bake without the signal gives the same bytes.
        let again = d.path().join("again.pnd");
        ok(&["bake", s(&map), "-o", s(&again), "--quiet"]);
        assert!(std::fs::read(&out).expect("out") == std::fs::read(&again).expect("again"), "the output differs");
        let _ = std::fs::remove_file(&out);
        if seen {
            hit = true;
            break;
        }
    }
    assert!(hit, "never caught a write to send it SIGHUP");
}

#[test]
fn d6_a_file_size_limit_is_a_write_error_that_leaves_no_temporary() {
    // SIGXFSZ used to kill the writer and leave its temporary; it is now a write error.
    let d = tempfile::tempdir().expect("tempdir");
    let map = d.path().join("m.png");
    ok(&["gen", "bumps", "-o", s(&map), "--size", "256", "--quiet"]);
    let out_dir = d.path().join("out");
    std::fs::create_dir(&out_dir).expect("mkdir");
    let out = out_dir.join("m.pnd");
    // 1 MB: the input is read, the 5 MB output cannot be written.
    let o = Command::new("sh")
        .arg("-c")
        .arg("ulimit -f 1024 && exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_pnd-build"))
        .args(["bake", s(&map), "-o", s(&out), "--quiet"])
        .output()
        .expect("spawn");
    refused(&o, "m.pnd", "write");
    assert!(files_in(&out_dir).is_empty(), "{:?}", files_in(&out_dir));
}

/// Without a terminal (here: a pipe) a bake prints a line as each stage ends (and, in long
/// stages, at every tenth and every 10 s) and names the file it wrote; `--quiet` prints nothing.
#[test]
fn bake_without_a_terminal_prints_progress_lines_and_names_its_output() {
    let d = tempfile::tempdir().expect("tempdir");
    let (map, out) = (d.path().join("m.png"), d.path().join("m.pnd"));
    let o = ok(&["gen", "bumps", "-o", s(&map), "--size", "64"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains(&format!("Wrote {}", map.display())));
    let o = ok(&["bake", s(&map), "-o", s(&out)]);
    let (stdout, stderr) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains(&format!("into {}", out.display())), "{stdout}");
    assert!(stderr.contains("level-0 elements: done (") && stderr.contains("BVH level 0: done ("), "{stderr}");
    let o = ok(&["bake", s(&map), "-o", s(&out), "--quiet"]);
    assert!(o.stdout.is_empty() && o.stderr.is_empty());
}
