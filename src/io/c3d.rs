//! c3d importer (being written).

/// Errors of the c3d reader and writer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum C3dError {
    #[error("{message} at {at}")]
    Malformed { at: String, message: String },
}
