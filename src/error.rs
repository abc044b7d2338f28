//! Errors that name the file (and, inside the message, the entity) they concern.

/// A file that could not be read into a model at all.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{file}: {message}")]
pub struct ImportError {
    pub file: String,
    pub message: String,
}
