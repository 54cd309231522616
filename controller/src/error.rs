//! The controller's configuration error.

/// A configuration the controller cannot run with; names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct ControllerConfigError {
    /// Dotted path of the field.
    pub field: String,
    /// What is wrong.
    pub reason: String,
}

impl From<protocol::field::OutOfRange> for ControllerConfigError {
    fn from(e: protocol::field::OutOfRange) -> Self {
        Self {
            reason: format!("{} must be {}", e.value, e.allowed),
            field: e.field,
        }
    }
}
