//! c3d importer (being written).

/// Errors of the c3d reader and writer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum C3dError {
    #[error("{message} at {at}")]
    Malformed { at: String, message: String },
}

// Stubs until the C3D reader is merged (the c3d branch replaces them).
pub fn looks_like(prefix: &[u8]) -> bool {
    prefix.get(1) == Some(&0x50)
}
pub fn load(path: &std::path::Path) -> Result<crate::take::Take, super::IoError> {
    let source = C3dError::Malformed { at: "start".into(), message: "C3D reader not merged yet".into() };
    Err(super::IoError::C3d { source, path: path.to_path_buf() })
}
