//! What each process writes at exit (JSON, to the file the launcher names); the launcher
//! merges them into the run's summary.

use serde::{Deserialize, Serialize};

use crate::rt::RtReport;

/// The plant process.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PlantReport {
    /// Cycles stepped.
    pub cycles: u64,
    /// Wall time from cycle 0 to the end of the last cycle, ns.
    pub loop_ns: u64,
    /// The drive applied over the last cycle.
    pub last_applied_drive: f64,
    /// Cycles whose drive did not arrive in time (the plant held the last one).
    pub deadline_misses: u64,
    /// Longest run of consecutive misses.
    pub longest_miss_run: u64,
    /// Loop latency (real time): Sensor(k) published → Drive(k) in the plant, median, ns.
    pub loop_latency_p50_ns: u64,
    /// Loop latency 99th percentile, ns.
    pub loop_latency_p99_ns: u64,
    /// Loop latency maximum, ns.
    pub loop_latency_max_ns: u64,
    /// Wake-up jitter (actual − scheduled wake), 99th percentile, ns.
    pub wake_jitter_p99_ns: u64,
    /// Drive messages that came for an earlier cycle (discarded).
    pub stale_drives: u64,
    /// Cycles spent ramping the valve to zero.
    pub ramp_down_cycles: u64,
    /// Resonance peaks of the tracked response at the end, Hz.
    pub resonances_true_hz: Vec<f64>,
    /// Natural frequencies at the end, Hz.
    pub resonances_natural_hz: Vec<f64>,
    /// Fault latched by the plant, if any.
    pub plant_fault: Option<String>,
    /// The interlock that tripped, if one did.
    pub trip: Option<protocol::Trip>,
    /// Hash of every drive the plant applied.
    pub applied_drive_digest: String,
    /// Real-time setup.
    pub rt: RtReport,
    /// Set when the run stopped on SIGINT/SIGTERM before its last cycle.
    pub interrupted: bool,
}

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
    /// Sensor samples skipped because a newer one was waiting (real-time mode).
    pub sensors_skipped: u64,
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

/// The detector process.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DetectorReport {
    /// Cycles processed.
    pub cycles: u64,
    /// Estimated resonance frequencies, Hz.
    pub resonances_estimated_hz: Vec<f64>,
    /// Notch sets published.
    pub notch_sets_published: u64,
    /// Excitation plans published.
    pub plans_published: u64,
    /// Cycles missing from its input (tap sequence gaps).
    pub gaps: u64,
    /// Real-time setup.
    pub rt: RtReport,
}

/// The recorder process.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RecorderReport {
    /// Messages received per topic.
    pub messages: Vec<(String, u64)>,
    /// Messages lost per topic: sensor cycles missing from the tap, drives the plant tapped
    /// that never arrived.
    pub gaps: Vec<(String, u64)>,
    /// Cycles without a drive (the controller sent none in time or at all: loop misses the
    /// plant counted, not recording losses).
    pub absent_drive_cycles: u64,
    /// Messages dropped because the writer thread's queue was full (real time only).
    pub dropped: u64,
    /// Messages written to the MCAP file.
    pub written: u64,
    /// Real-time setup of the receiving thread.
    pub rt: RtReport,
    /// Real-time setup of the writer thread.
    pub writer_rt: RtReport,
}

/// Writes `report` as JSON to `path`.
pub fn write<T: Serialize>(path: &std::path::Path, report: &T) -> anyhow::Result<()> {
    let json = serde_json::to_string_pretty(report)?;
    std::fs::write(path, json)
        .map_err(|e| anyhow::anyhow!("cannot write report {}: {e}", path.display()))
}

/// Reads a report written by [`write`].
pub fn read<T: for<'de> Deserialize<'de>>(path: &std::path::Path) -> anyhow::Result<T> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| anyhow::anyhow!("cannot read report {}: {e}", path.display()))?;
    Ok(serde_json::from_str(&text)?)
}
