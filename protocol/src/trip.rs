//! A tripped interlock, as the plant names it and the summary, the log and the recording
//! report it.

/// Which signal tripped, its value, the limit it crossed, the cycle.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Trip {
    /// The signal (`acceleration_m_s2`, `tracking_error_rms_m_s2`, `drive`, …) or the cause
    /// (`controller_fault`, `drive_stale`, `frozen_sensor`, `stop_requested`, …).
    pub signal: String,
    /// Its value when it tripped (null in JSON when not finite).
    pub value: f64,
    /// The limit it crossed.
    pub limit: f64,
    /// The cycle.
    pub cycle: u64,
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
