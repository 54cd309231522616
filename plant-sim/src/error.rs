//! Configuration errors: each names the field, the value and the allowed range.

/// A configuration value that the plant cannot run with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A number outside its allowed range (NaN is always outside).
    #[error("{field} = {value}: must be {allowed}")]
    OutOfRange {
        /// Dotted path of the field, e.g. `plant.hydraulic.bulk_modulus_pa`.
        field: String,
        /// The rejected value.
        value: f64,
        /// The allowed range in words, e.g. `finite and > 0`.
        allowed: String,
    },
    /// A structurally wrong value (unstable denominator, conflicting fields, ...).
    #[error("{field}: {reason}")]
    Invalid {
        /// Dotted path of the field.
        field: String,
        /// What is wrong and what would be accepted.
        reason: String,
    },
}

impl ConfigError {
    /// Builds an [`ConfigError::Invalid`].
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Invalid {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

impl From<protocol::field::OutOfRange> for ConfigError {
    fn from(e: protocol::field::OutOfRange) -> Self {
        Self::OutOfRange {
            field: e.field,
            value: e.value,
            allowed: e.allowed,
        }
    }
}

/// The one range check (`protocol::field`), under the names this crate uses.
pub use protocol::field::{
    in_range as check_range, non_negative as check_non_negative, positive as check_positive,
};
