//! The plant process's report: what it writes at exit (JSON, to the file the launcher names,
//! `runtime::report::write`); the launcher merges it into the run's summary.

use serde::{Deserialize, Serialize};

use runtime::rt::RtReport;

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
    /// Peaks over the whole run, from cycle 0 (the guard's).
    #[serde(default)]
    pub whole_run: plant_sim::WholeRun,
    /// The hardware-in-the-loop link's counters (the bridge only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link: Option<crate::link::LinkReport>,
}
