//! The desktop app (eframe/egui + wgpu): the animator's hand-over workbench.

use std::path::PathBuf;

/// Opens the app window on `files`, or on the built-in demo when empty.
pub fn run(_files: Vec<PathBuf>) -> anyhow::Result<()> {
    anyhow::bail!("the app is not written yet")
}
