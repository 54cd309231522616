//! The detector process's report: what it writes at exit (JSON, to the file the launcher names,
//! `runtime::report::write`); the launcher merges it into the run's summary.

use serde::{Deserialize, Serialize};

use runtime::rt::RtReport;

/// The detector process.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DetectorReport {
    /// Cycles processed.
    pub cycles: u64,
    /// Estimated resonance frequencies, Hz.
    pub resonances_estimated_hz: Vec<f64>,
    /// What each tracker found in its search band (`found`, `nothing`, `undecided`).
    #[serde(default)]
    pub resonances_found: Vec<String>,
    /// The modes the scouts of `[[detector.search]]` hold, Hz.
    #[serde(default)]
    pub resonances_searched_hz: Vec<f64>,
    /// Notch sets published.
    pub notch_sets_published: u64,
    /// Excitation plans published.
    pub plans_published: u64,
    /// Cycles missing from its input (tap sequence gaps).
    pub gaps: u64,
    /// Real-time setup.
    pub rt: RtReport,
}
