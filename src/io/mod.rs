//! Files in and out: format sniffing by content, one importer module per format, writers.

use std::path::{Path, PathBuf};

pub mod bvh;
pub mod c3d;
pub mod text;

use crate::take::{Take, TakeError};

/// A capture file format the project reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Format {
    C3d,
    Trc,
    MotiveCsv,
    QualisysTsv,
    PlainCsv,
    Bvh,
}

/// Errors of reading and writing capture files. Paths come last in messages.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    #[error("cannot read {}: {source}", path.display())]
    Read { path: PathBuf, source: std::io::Error },
    #[error("cannot write {}: {source}", path.display())]
    Write { path: PathBuf, source: std::io::Error },
    #[error("unknown capture format (not C3D, TRC, Motive CSV, Qualisys TSV, per-column CSV or BVH): {}", path.display())]
    UnknownFormat { path: PathBuf },
    #[error("C3D: {source} in {}", path.display())]
    C3d { source: c3d::C3dError, path: PathBuf },
    #[error("BVH: {source} in {}", path.display())]
    Bvh { source: bvh::BvhError, path: PathBuf },
    #[error("{source} in {}", path.display())]
    Text { source: text::TextError, path: PathBuf },
    #[error("{0}")]
    Take(#[from] TakeError),
}

/// Options a format cannot carry itself.
#[derive(Debug, Clone)]
pub struct LoadOptions {
    /// Rate for formats without one (the plain per-column CSV); default 120 Hz.
    pub rate_hz: Option<f64>,
}

impl Default for LoadOptions {
    fn default() -> Self {
        LoadOptions { rate_hz: None }
    }
}

pub fn load(path: &Path) -> Result<(Format, Take), IoError> {
    load_with(path, &LoadOptions::default())
}

pub fn load_with(_path: &Path, _opts: &LoadOptions) -> Result<(Format, Take), IoError> {
    todo!("sniff and dispatch")
}
