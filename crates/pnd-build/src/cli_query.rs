//! `pnd-build ndf` and `pnd-build bench`: P-NDF queries from the command line.

use std::path::PathBuf;

/// Arguments of `pnd-build ndf`.
#[derive(Debug, clap::Args)]
pub struct NdfArgs {
    /// The .pnd file to query.
    pub file: PathBuf,
}

/// Arguments of `pnd-build bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// The .pnd file to query.
    pub file: PathBuf,
}

/// Runs `pnd-build ndf`.
pub fn run_ndf(_args: &NdfArgs) -> Result<(), String> {
    Err("pnd-build ndf: not implemented yet".into())
}

/// Runs `pnd-build bench`.
pub fn run_bench(_args: &BenchArgs) -> Result<(), String> {
    Err("pnd-build bench: not implemented yet".into())
}
