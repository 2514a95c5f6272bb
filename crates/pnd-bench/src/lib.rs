//! `pnd-bench`: the speed-against-accuracy suite behind docs/results.md.
//!
//! Groups ([`Group`]): `queries` (P-NDF error against brute force versus ns per query, and
//! elements evaluated per query, for pnd-query's BVH at level 0 and at automatic levels, and the
//! BVH-free baselines of [`lattice`]), `bake` (time, peak memory, file size against map size,
//! [`bakebench`]), `stability` (sub-texel and grazing footprints, non-finite counts,
//! [`stability`]) and `images` (render RMSE against a `classic` reference versus time on the demo
//! and on one generated quad per kind of [`scenes`], and grazing and sub-texel images,
//! [`images`]). Each writes CSV files and SVG charts into the output directory ([`run_group`]); sizes come from a [`Config`] (full, `--quick`, or the tiny CI inputs).
//!
//! ```no_run
//! let cfg = pnd_bench::Config::tiny();
//! let exe = std::path::Path::new("target/release/pnd-bench");
//! let out = std::path::Path::new("/tmp/results");
//! pnd_bench::run_group(pnd_bench::Group::Queries, &cfg, out, exe, &mut |l| eprintln!("{l}"))?;
//! # Ok::<(), pnd_bench::BenchError>(())
//! ```

// `!(a <= b)` is how the closed form rejects NaN along with out-of-range values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod bakebench;
pub mod config;
pub mod error;
pub mod glints;
pub mod images;
pub mod lattice;
pub mod plot;
pub mod queries;
pub mod raytrace;
pub mod reference;
pub mod report;
pub mod scenes;
pub mod stability;

pub use config::Config;
pub use error::BenchError;
pub use report::{Group, run_group};
