//! Open throughput and memory of a ~1 GiB uncompressed `.pnd` file, warm page cache.
//!
//! `cargo bench -p pnd-format --bench open_1gib [-- --mib N]` writes the file in a temporary
//! directory (`PND_BENCH_DIR` overrides, default the system temp dir) from a child process, then
//! opens it repeatedly with and without array checksums and prints time, GB/s and memory
//! (VmHWM, RssAnon, RssFile from /proc/self/status). `-- --zstd LEVEL` writes the arrays
//! compressed instead (GB/s then counts stored bytes). Under `cargo test` it does nothing.

#[path = "../tests/common/mod.rs"]
mod common;

use std::path::Path;
use std::time::Instant;

use pnd_format::{Mixture, OpenOptions, WriteOptions, write_mixture};

/// Bytes per element including its share of BVH nodes (leaf size 8: about n/4 nodes of 40 bytes).
const BYTES_PER_ELEMENT: u64 = 52 + 10;

fn status_kib(field: &str) -> u64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines().find(|l| l.starts_with(field)).and_then(|l| l.split_whitespace().nth(1)).and_then(|v| v.parse().ok()).unwrap_or(0)
}

fn write_file(path: &Path, mib: u64, zstd_level: Option<i32>) {
    let n = (mib << 20) / BYTES_PER_ELEMENT;
    let sizes = [(n * 4 / 5) as usize, (n / 5) as usize];
    let t = Instant::now();
    let (meta, el, nodes) = common::random_mixture(1, &sizes, 8);
    let generated = t.elapsed();
    let t = Instant::now();
    let len = write_mixture(path, &meta, &el, &nodes, &WriteOptions { zstd_level }).expect("write benchmark file");
    println!(
        "wrote {} elements, {} nodes, {:.3} GiB in {:.2?} (generated in {generated:.2?})",
        el.len(),
        nodes.len(),
        len as f64 / (1u64 << 30) as f64,
        t.elapsed()
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--write-child") {
        write_file(
            Path::new(&args[i + 1]),
            args[i + 2].parse().expect("size in MiB"),
            args.get(i + 3).and_then(|z| z.parse().ok()),
        );
        return;
    }
    if !args.iter().any(|a| a == "--bench") {
        return;
    }
    let mib: u64 =
        args.iter().position(|a| a == "--mib").and_then(|i| args.get(i + 1)).and_then(|v| v.parse().ok()).unwrap_or(1024);
    let zstd: Option<String> = args.iter().position(|a| a == "--zstd").and_then(|i| args.get(i + 1)).cloned();
    let base = std::env::var_os("PND_BENCH_DIR").map(Into::into).unwrap_or_else(std::env::temp_dir);
    let dir = tempfile::tempdir_in(base).expect("temporary directory");
    let path = dir.path().join("bench.pnd");
    let exe = std::env::current_exe().expect("own executable");
    let status = std::process::Command::new(exe)
        .args(["--write-child", path.to_str().expect("utf-8 temp path"), &mib.to_string()])
        .args(zstd.as_slice())
        .status()
        .expect("spawn writer");
    assert!(status.success(), "writer failed");
    let len = std::fs::metadata(&path).expect("benchmark file").len();
    println!("before open: VmHWM {} MiB, RssAnon {} MiB", status_kib("VmHWM:") >> 10, status_kib("RssAnon:") >> 10);
    for verify_checksums in [true, false] {
        let mut best = f64::MAX;
        for _ in 0..5 {
            let t = Instant::now();
            let m = Mixture::open_with(&path, &OpenOptions { verify_checksums }).expect("open benchmark file");
            let secs = t.elapsed().as_secs_f64();
            best = best.min(secs);
            assert_eq!(m.is_mapped(), zstd.is_none());
            println!(
                "  open(verify_checksums: {verify_checksums}): {:.1} ms, {:.2} GB/s  [RssAnon {} KiB, RssFile {} MiB]",
                secs * 1e3,
                len as f64 / secs / 1e9,
                status_kib("RssAnon:"),
                status_kib("RssFile:") >> 10
            );
        }
        println!("best open(verify_checksums: {verify_checksums}): {:.1} ms = {:.2} GB/s", best * 1e3, len as f64 / best / 1e9);
    }
    println!(
        "peak: VmHWM {} MiB (mapped file pages count as RSS), RssAnon now {} KiB, file {} MiB",
        status_kib("VmHWM:") >> 10,
        status_kib("RssAnon:"),
        len >> 20
    );
}
