//! bvh importer (being written).

/// Errors of the bvh reader and writer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BvhError {
    #[error("{message} at {at}")]
    Malformed { at: String, message: String },
}
