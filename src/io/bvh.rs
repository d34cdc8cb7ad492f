//! bvh importer (being written).

/// Errors of the bvh reader and writer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BvhError {
    #[error("{message} at {at}")]
    Malformed { at: String, message: String },
}

// Stubs until the BVH reader is merged (the bvh branch replaces them).
pub fn looks_like(prefix: &[u8]) -> bool {
    String::from_utf8_lossy(prefix).trim_start().starts_with("HIERARCHY")
}
pub fn load(path: &std::path::Path) -> Result<crate::take::Take, super::IoError> {
    let source = BvhError::Malformed { at: "start".into(), message: "BVH reader not merged yet".into() };
    Err(super::IoError::Bvh { source, path: path.to_path_buf() })
}
