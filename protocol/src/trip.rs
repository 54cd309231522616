//! A tripped interlock, as the plant names it and the summary, the log and the recording
//! report it.

/// Which signal tripped, its value, the limit it crossed, the cycle. Equal trips have equal
/// values also when the value is NaN (a NaN reading is a trip like any other).
#[derive(Debug, Clone)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Trip {
    /// The signal (`acceleration_m_s2`, `tracking_error_rms_m_s2`, `drive`, …) or the cause
    /// (`controller_fault`, `drive_stale`, `frozen_sensor`, `stop_requested`, …).
    pub signal: String,
    /// Its value when it tripped (in JSON a number, or `"NaN"`, `"inf"`, `"-inf"`).
    #[cfg_attr(feature = "serde", serde(with = "non_finite"))]
    pub value: f64,
    /// The limit it crossed.
    pub limit: f64,
    /// The cycle.
    pub cycle: u64,
}

impl PartialEq for Trip {
    fn eq(&self, other: &Self) -> bool {
        let same = |a: f64, b: f64| a == b || (a.is_nan() && b.is_nan());
        self.signal == other.signal
            && same(self.value, other.value)
            && same(self.limit, other.limit)
            && self.cycle == other.cycle
    }
}

/// An f64 that may be NaN or infinite, which JSON numbers cannot hold: written as a number
/// when finite, else as the string `"NaN"`, `"inf"` or `"-inf"`; read from either (and
/// `null` as NaN).
#[cfg(feature = "serde")]
mod non_finite {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else if v.is_nan() {
            s.serialize_str("NaN")
        } else if *v > 0.0 {
            s.serialize_str("inf")
        } else {
            s.serialize_str("-inf")
        }
    }

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Repr {
        Number(f64),
        Text(String),
        Null(()),
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        match Repr::deserialize(d)? {
            Repr::Number(v) => Ok(v),
            Repr::Null(()) => Ok(f64::NAN),
            Repr::Text(t) => match t.as_str() {
                "NaN" | "nan" => Ok(f64::NAN),
                "inf" | "+inf" => Ok(f64::INFINITY),
                "-inf" => Ok(f64::NEG_INFINITY),
                other => Err(serde::de::Error::custom(format!(
                    "{other:?}: expected a number, \"NaN\", \"inf\" or \"-inf\""
                ))),
            },
        }
    }
}

impl Trip {
    /// `signal` at `value` crossed `limit` at `cycle`.
    pub fn new(signal: &str, value: f64, limit: f64, cycle: u64) -> Self {
        Self {
            signal: signal.to_owned(),
            value,
            limit,
            cycle,
        }
    }
}

impl core::fmt::Display for Trip {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "{} = {} (limit {}) at cycle {}",
            self.signal, self.value, self.limit, self.cycle
        )
    }
}

#[cfg(all(test, feature = "serde"))]
mod tests {
    use super::*;

    #[test]
    fn a_non_finite_value_survives_json() {
        for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -48.06] {
            let t = Trip::new("acceleration_m_s2", v, 45.0, 5000);
            let text = serde_json::to_string(&t).unwrap();
            let back: Trip = serde_json::from_str(&text).unwrap();
            assert_eq!(back, t, "{text}");
        }
        let null: Trip =
            serde_json::from_str(r#"{"signal":"drive","value":null,"limit":1.0,"cycle":3}"#)
                .unwrap();
        assert!(null.value.is_nan());
        let bad = serde_json::from_str::<Trip>(r#"{"signal":"d","value":"x","limit":1,"cycle":3}"#);
        assert!(bad.is_err());
    }
}
