//! The controller process's report: what it writes at exit (JSON, to the file the launcher names,
//! `runtime::report::write`); the launcher merges it into the run's summary.

use serde::{Deserialize, Serialize};

use runtime::rt::RtReport;

/// The controller process.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ControllerReport {
    /// Cycles computed.
    pub cycles: u64,
    /// Hash over every drive value computed (equal to `shaketable sim`'s in lockstep).
    pub drive_digest: String,
    /// Notch sets applied.
    pub notch_sets_applied: u64,
    /// Notch sets rejected (any reason).
    pub notch_sets_rejected: u64,
    /// Notch sets rejected, per reason.
    pub notch_rejections: NotchRejections,
    /// Notch sets that arrived after the cycle they named (applied at once).
    pub notch_sets_late: u64,
    /// Sensor samples stepped through without a drive published, because a newer one was
    /// waiting (real-time catch-up after a stall).
    pub sensors_skipped: u64,
    /// Cycles stepped with the feedback last seen: their samples were gone from the queue.
    #[serde(default)]
    pub sensors_lost: u64,
    /// Largest |a_r − a_f| after `report_after_s`, m/s².
    pub tracking_error_max_m_s2: f64,
    /// RMS of a_r − a_f after `report_after_s`, m/s².
    pub tracking_error_rms_m_s2: f64,
    /// The controller ended in its safe state.
    pub safe_stop: bool,
    /// Amplitude-phase control: corrections made, how many from a fitted ring's steady
    /// state, and how many skipped for a disturbed measurement (summed over the tones).
    #[serde(default)]
    pub apc: ApcReport,
    /// Closed-loop sine control of a sweep, when it ran.
    #[serde(default)]
    pub sine_control: Option<controller::sine_control::SineControlReport>,
    /// The start's level ladder under APC, where it got to.
    #[serde(default)]
    pub level_ladder: Option<controller::apc::ladder::LadderReport>,
    /// Real-time setup.
    pub rt: RtReport,
}

/// What amplitude-phase control did (all zero when the reference is not periodic).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ApcReport {
    /// Corrections of the command.
    pub updates: u64,
    /// Of those, from the fitted ring's predicted steady state.
    pub predicted: u64,
    /// Updates skipped: missing cycles left too few clean blocks.
    pub skipped: u64,
}

/// Why the controller refused the notch sets it refused (the last good set stayed).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct NotchRejections {
    /// More sections than the cascade holds.
    pub too_many_sections: u64,
    /// A NaN or infinite coefficient.
    pub not_finite: u64,
    /// A pole outside the stability margin.
    pub unstable: u64,
    /// A notch centred outside `controller.notch_band_hz`.
    pub out_of_band: u64,
}

impl NotchRejections {
    /// From the cascade's counts, in the order of `controller::notch_cascade::Rejection::ALL`.
    pub fn from_counts([too_many_sections, not_finite, unstable, out_of_band]: [u64; 4]) -> Self {
        Self {
            too_many_sections,
            not_finite,
            unstable,
            out_of_band,
        }
    }
}
