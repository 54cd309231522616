//! The one range check every configuration table uses (plant, controller, detector,
//! pipeline): a value that is not finite or not inside its range is refused, naming the
//! field, the value and what is allowed.

/// A configuration value outside its allowed range (NaN and ±∞ are always outside).
#[derive(Debug, Clone, PartialEq)]
pub struct OutOfRange {
    /// Dotted path of the field, e.g. `plant.hydraulic.bulk_modulus_pa`.
    pub field: String,
    /// The rejected value.
    pub value: f64,
    /// What is allowed, in words, e.g. `finite and > 0`.
    pub allowed: String,
}

impl core::fmt::Display for OutOfRange {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "{} = {}: must be {}",
            self.field, self.value, self.allowed
        )
    }
}

impl std::error::Error for OutOfRange {}

/// Accepts `value` if `ok`; else names `field` and what is `allowed`.
pub fn require(field: &str, value: f64, ok: bool, allowed: &str) -> Result<f64, OutOfRange> {
    if ok {
        Ok(value)
    } else {
        Err(OutOfRange {
            field: field.to_owned(),
            value,
            allowed: allowed.to_owned(),
        })
    }
}

/// Accepts `value` if it is finite and inside `[lo, hi]`.
pub fn in_range(field: &str, value: f64, lo: f64, hi: f64) -> Result<f64, OutOfRange> {
    let ok = value.is_finite() && value >= lo && value <= hi;
    require(field, value, ok, &format!("finite and in [{lo:e}, {hi:e}]"))
}

/// Accepts `value` if it is finite and strictly positive.
pub fn positive(field: &str, value: f64) -> Result<f64, OutOfRange> {
    require(
        field,
        value,
        value.is_finite() && value > 0.0,
        "finite and > 0",
    )
}

/// Accepts `value` if it is finite and not negative.
pub fn non_negative(field: &str, value: f64) -> Result<f64, OutOfRange> {
    require(
        field,
        value,
        value.is_finite() && value >= 0.0,
        "finite and >= 0",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_are_inclusive_and_non_finite_is_always_refused() {
        assert_eq!(in_range("a.b", 1.0, 1.0, 2.0), Ok(1.0));
        assert_eq!(in_range("a.b", 2.0, 1.0, 2.0), Ok(2.0));
        for bad in [0.999, 2.001, f64::NAN, f64::INFINITY] {
            let e = in_range("a.b", bad, 1.0, 2.0).unwrap_err();
            assert!(e.to_string().starts_with("a.b = "), "{e}");
        }
        assert!(positive("x", 0.0).is_err() && positive("x", 1e-300).is_ok());
        assert!(non_negative("x", 0.0).is_ok() && non_negative("x", -0.0).is_ok());
        assert!(non_negative("x", f64::NEG_INFINITY).is_err());
        let e = require("pipeline.deadline_fraction", 2.0, false, "(0, 1]").unwrap_err();
        assert_eq!(
            e.to_string(),
            "pipeline.deadline_fraction = 2: must be (0, 1]"
        );
    }
}
