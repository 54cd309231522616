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

/// Accepts `value` if it is finite and inside `[lo, hi]`.
pub fn check_range(field: &str, value: f64, lo: f64, hi: f64) -> Result<f64, ConfigError> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(value)
    } else {
        Err(ConfigError::OutOfRange {
            field: field.to_owned(),
            value,
            allowed: format!("finite and in [{lo:e}, {hi:e}]"),
        })
    }
}

/// Accepts `value` if it is finite and strictly positive.
pub fn check_positive(field: &str, value: f64) -> Result<f64, ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ConfigError::OutOfRange {
            field: field.to_owned(),
            value,
            allowed: "finite and > 0".to_owned(),
        })
    }
}

/// Accepts `value` if it is finite and not negative.
pub fn check_non_negative(field: &str, value: f64) -> Result<f64, ConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(ConfigError::OutOfRange {
            field: field.to_owned(),
            value,
            allowed: "finite and >= 0".to_owned(),
        })
    }
}
