//! The run summary (printed and written as JSON) and its accumulators.

use serde::{Deserialize, Serialize};

/// What a run reports. The field names are the JSON keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// `sim`, `lockstep` or `realtime`.
    pub mode: String,
    /// Loop rate, Hz.
    pub rate_hz: f64,
    /// Cycles run.
    pub cycles: u64,
    /// Plant model.
    pub plant_model: String,
    /// Ground truth: acceleration-response peak near each resonance at the end, Hz.
    pub resonances_true_hz: Vec<f64>,
    /// The plant's natural frequencies at the end, Hz.
    pub resonances_natural_hz: Vec<f64>,
    /// The detector's estimates at the end, Hz.
    pub resonances_estimated_hz: Vec<f64>,
    /// Whether the controller applied notch sets.
    pub notches_enabled: bool,
    /// Notch sets applied by the controller.
    pub notch_sets_applied: u64,
    /// Notch sets the controller refused.
    pub notch_sets_rejected: u64,
    /// Largest |a_r − a_f| after `report_after_s`, m/s².
    pub tracking_error_max_m_s2: f64,
    /// RMS of a_r − a_f after `report_after_s`, m/s².
    pub tracking_error_rms_m_s2: f64,
    /// Cycles whose drive came too late (real-time mode only).
    pub deadline_misses: u64,
    /// The controller ended in its safe state.
    pub safe_stop: bool,
    /// The plant's latched fault, if any.
    pub plant_fault: Option<String>,
    /// FNV-1a 64 over the bits of every drive value: the determinism fingerprint.
    pub drive_digest: String,
}

impl Summary {
    /// A readable multi-line report.
    pub fn render(&self) -> String {
        let hz = |v: &[f64]| {
            v.iter()
                .map(|f| format!("{f:.2}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        format!(
            "mode {} | plant {} | {} cycles at {} Hz\n\
             resonances  true (peak) [{}] Hz, natural [{}] Hz\n\
             estimated               [{}] Hz\n\
             notches     {} | sets applied {} rejected {}\n\
             tracking    max |a_r - a| {:.4} m/s2, rms {:.4} m/s2\n\
             deadline misses {} | safe stop {} | plant fault {}\n\
             drive digest {}",
            self.mode,
            self.plant_model,
            self.cycles,
            self.rate_hz,
            hz(&self.resonances_true_hz),
            hz(&self.resonances_natural_hz),
            hz(&self.resonances_estimated_hz),
            if self.notches_enabled { "on" } else { "off" },
            self.notch_sets_applied,
            self.notch_sets_rejected,
            self.tracking_error_max_m_s2,
            self.tracking_error_rms_m_s2,
            self.deadline_misses,
            self.safe_stop,
            self.plant_fault.as_deref().unwrap_or("none"),
            self.drive_digest,
        )
    }
}

/// FNV-1a 64 over the IEEE bits of every drive value.
#[derive(Debug, Clone, Copy)]
pub struct DriveDigest(u64);

impl Default for DriveDigest {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl DriveDigest {
    /// Adds one value.
    #[inline]
    pub fn push(&mut self, v: f64) {
        for b in v.to_bits().to_le_bytes() {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }

    /// The digest as 16 hex digits.
    pub fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }
}

/// Max and RMS of a signal.
#[derive(Debug, Clone, Copy, Default)]
pub struct ErrorStats {
    max: f64,
    sum_sq: f64,
    n: u64,
}

impl ErrorStats {
    /// Adds one value.
    #[inline]
    pub fn push(&mut self, v: f64) {
        self.max = self.max.max(v.abs());
        self.sum_sq += v * v;
        self.n += 1;
    }

    /// Largest |v|.
    pub fn max_abs(&self) -> f64 {
        self.max
    }

    /// Root mean square.
    pub fn rms(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            (self.sum_sq / self.n as f64).sqrt()
        }
    }
}
