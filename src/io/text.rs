//! text importer (being written).

/// Errors of the text reader and writer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TextError {
    #[error("{message} at {at}")]
    Malformed { at: String, message: String },
}
