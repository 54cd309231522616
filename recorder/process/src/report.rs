//! The recorder process's report: what it writes at exit (JSON, to the file the launcher names,
//! `runtime::report::write`); the launcher merges it into the run's summary.

use serde::{Deserialize, Serialize};

use runtime::rt::RtReport;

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
