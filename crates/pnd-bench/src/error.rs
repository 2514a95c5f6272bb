//! The error of every group of the suite.

use std::path::PathBuf;

/// Why a run of the suite failed; every variant names the file or step involved.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error(transparent)]
    Bake(#[from] pnd_bake::BakeError),
    #[error(transparent)]
    Micro(#[from] render::microstructure::MicroError),
    #[error(transparent)]
    Ase(#[from] render::ase::AseError),
    #[error(transparent)]
    WriteImage(#[from] pnd_format::atomic::AtomicError<image::ImageError>),
    #[error(transparent)]
    Query(#[from] pnd_query::QueryError),
    #[error(transparent)]
    Lattice(#[from] crate::lattice::LatticeError),
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{}: cannot draw the chart: {source}", path.display())]
    Plot { path: PathBuf, source: plotters::drawing::DrawingAreaErrorKind<std::io::Error> },
    #[error("{}: a field contains a comma: {row}", path.display())]
    CsvField { path: PathBuf, row: String },
    #[error("{}: bake-child {size}² {variant} failed: {stderr}", exe.display())]
    Child { exe: PathBuf, size: u32, variant: &'static str, stderr: String },
    #[error("cannot print JSON: {0}")]
    Json(#[from] serde_json::Error),
    #[error("bake-child output: {0}")]
    ChildOutput(#[source] serde_json::Error),
    #[error("the sampler keeps failing: no s inside the unit disk")]
    SamplerFails,
    #[error("--scenes: no glint scene {name:?} (known: {known})")]
    UnknownScene { name: String, known: String },
    #[error("unknown mesh {name:?} (expected one of {known})")]
    UnknownMesh { name: String, known: String },
    #[error(transparent)]
    Write(#[from] pnd_format::atomic::AtomicError<std::io::Error>),
    #[error("cannot create a temporary directory: {0}")]
    TempDir(#[source] std::io::Error),
}

/// The [`BenchError::Io`] of `path`.
pub(crate) fn io(path: &std::path::Path) -> impl Fn(std::io::Error) -> BenchError + '_ {
    move |source| BenchError::Io { path: path.to_path_buf(), source }
}
