//! The baking group: seconds, peak memory and file size against map size, each bake in a fresh
//! child process (`pnd-bench bake-child`) that reports its own peak resident set (`VmHWM` from
//! `/proc/self/status`), so one bake's allocations cannot inflate another's figure.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use pnd_bake::generate::{Kind, generate, to_rgb16};
use pnd_bake::{BakeParams, LevelSelection, NoProgress, WriteOptions, bake_file};
use serde::{Deserialize, Serialize};

use crate::error::BenchError;
use crate::queries::SIGMA_R;

/// Which levels and encoding a bake stores.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Variant {
    pub name: &'static str,
    pub compress: bool,
    /// `Some((min, max))` stores only levels `min..=max`.
    pub levels: Option<(u32, u32)>,
}

/// The variants of the baking chart: all levels raw and zstd-compressed, and the two level
/// ranges a near scene (only the finest levels) and a far scene (only coarse levels) read. Which
/// footprints each range serves follows from pnd-query's automatic rule, level k being read when
/// its spacing `2^k` is at most `σ / LEVEL_C` (docs/results.md states the figures for the
/// `LEVEL_C` of the run).
pub const VARIANTS: [Variant; 4] = [
    Variant { name: "all levels", compress: false, levels: None },
    Variant { name: "all levels + zstd (--compress)", compress: true, levels: None },
    Variant { name: "levels 0-2 only (near scene)", compress: false, levels: Some((0, 2)) },
    Variant { name: "levels 4+ only (far scene)", compress: false, levels: Some((4, u32::MAX)) },
];

/// What one child bake reports.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ChildReport {
    pub seconds: f64,
    pub bytes: u64,
    pub vmhwm_kib: u64,
    pub elements: u64,
}

/// `VmHWM` of this process in KiB (0 where `/proc` is unavailable).
pub fn vmhwm_kib() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0)
}

/// The child side: bakes `input` into `output` (σr = [`SIGMA_R`], step 1) and returns its report.
pub fn child(input: &Path, output: &Path, compress: bool, levels: Option<(u32, u32)>) -> Result<ChildReport, BenchError> {
    let params = BakeParams {
        sigma_r: SIGMA_R,
        levels: match levels {
            Some((min, max)) => LevelSelection::Range { min, max },
            None => LevelSelection::Auto,
        },
        ..BakeParams::default()
    };
    let write = WriteOptions { zstd_level: compress.then_some(3) };
    let t = Instant::now();
    let summary = bake_file(input, output, &params, &write, &NoProgress)?;
    let seconds = t.elapsed().as_secs_f64();
    let elements = summary.levels.iter().map(|l| l.elements.count).sum();
    Ok(ChildReport { seconds, bytes: summary.bytes, vmhwm_kib: vmhwm_kib(), elements })
}

/// One row of the baking table.
#[derive(Clone, Debug, Serialize)]
pub struct BakeRow {
    pub size: u32,
    pub variant: String,
    pub seconds: f64,
    pub peak_mib: f64,
    pub file_mib: f64,
    pub elements: u64,
}

/// Bakes a `bumps` map of every size in `sizes` in every variant, running `exe bake-child`.
pub fn run(exe: &Path, sizes: &[u32], seed: u64, log: &mut dyn FnMut(&str)) -> Result<Vec<BakeRow>, BenchError> {
    let dir = tempfile::tempdir().map_err(BenchError::TempDir)?;
    let mut rows = Vec::new();
    for &size in sizes {
        let input = dir.path().join(format!("bumps-{size}.png"));
        pnd_bake::png::write_png(&input, &[], &to_rgb16(&generate(Kind::Bumps, size, seed)))?;
        for v in VARIANTS {
            let output = dir.path().join("out.pnd");
            let mut cmd = Command::new(exe);
            cmd.arg("bake-child").arg("--input").arg(&input).arg("--output").arg(&output);
            if v.compress {
                cmd.arg("--compress");
            }
            if let Some((min, max)) = v.levels {
                cmd.arg("--min-level").arg(min.to_string()).arg("--max-level").arg(max.to_string());
            }
            let out = cmd.output().map_err(crate::error::io(exe))?;
            if !out.status.success() {
                let stderr = String::from_utf8_lossy(&out.stderr).trim().to_string();
                return Err(BenchError::Child { exe: exe.to_path_buf(), size, variant: v.name, stderr });
            }
            let r: ChildReport = serde_json::from_slice(&out.stdout).map_err(BenchError::ChildOutput)?;
            let _ = std::fs::remove_file(&output);
            log(&format!(
                "bake: {size}² {}: {:.2} s, peak {:.0} MiB, {} bytes",
                v.name,
                r.seconds,
                r.vmhwm_kib as f64 / 1024.0,
                r.bytes
            ));
            rows.push(BakeRow {
                size,
                variant: v.name.to_string(),
                seconds: r.seconds,
                peak_mib: r.vmhwm_kib as f64 / 1024.0,
                file_mib: r.bytes as f64 / (1024.0 * 1024.0),
                elements: r.elements,
            });
        }
        let _ = std::fs::remove_file(&input);
    }
    Ok(rows)
}
