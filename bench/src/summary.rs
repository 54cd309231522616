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
    /// What each tracker found in its search band, in the order of the estimates:
    /// `found`, `nothing` (no notch is published for it) or `undecided`.
    #[serde(default)]
    pub resonances_found: Vec<String>,
    /// The modes the scouts of `[[detector.search]]` hold at the end, Hz (each has its
    /// notch; a tracker that found nothing hands its band to them).
    #[serde(default)]
    pub resonances_searched_hz: Vec<f64>,
    /// Whether the controller applied notch sets.
    pub notches_enabled: bool,
    /// Notch sets applied by the controller.
    pub notch_sets_applied: u64,
    /// Notch sets the controller refused.
    pub notch_sets_rejected: u64,
    /// Why it refused them, per reason (the last good set stayed each time).
    #[serde(default)]
    pub notch_rejections: shaketable_controller_process::NotchRejections,
    /// Largest |a_r − a_f| after `report_after_s`, m/s² (the settled window; the whole
    /// run is `whole_run`).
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
    /// Wall time of the cycle loop, s (cycle 0 to the last; start-up not included).
    #[serde(default)]
    pub loop_s: f64,
    /// The interlock that tripped (signal, value, limit, cycle); null when none did.
    #[serde(default)]
    pub trip: Option<protocol::Trip>,
    /// Where the windowed tracking figures start, s.
    #[serde(default)]
    pub report_after_s: f64,
    /// The whole run from cycle 0: the largest |a| measured (and its cycle), the largest
    /// |a_r| commanded, their ratio `peak_ratio`, the largest |a_r − a|.
    #[serde(default)]
    pub whole_run: plant_sim::WholeRun,
    /// Closed-loop sine control of a sweep: the measured amplitude over the command, where
    /// it was out of tolerance or drive-limited, the abort (absent without a controlled sweep).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sine_control: Option<controller::sine_control::SineControlReport>,
    /// A periodic reference's level ladder under APC: where it got to (absent without one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub level_ladder: Option<controller::apc::ladder::LadderReport>,
    /// What only a multi-process run has (absent for `sim`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pipeline: Option<PipelineSummary>,
}

/// The process set's own figures.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PipelineSummary {
    /// The run id (in every service name).
    pub run_id: String,
    /// The run stopped on SIGINT/SIGTERM before its last cycle.
    pub interrupted: bool,
    /// Longest run of consecutive deadline misses.
    pub longest_miss_run: u64,
    /// Loop latency Sensor(k) published → Drive(k) at the plant, median / p99 / max, ns
    /// (real time; 100 ns bins).
    pub loop_latency_ns: [u64; 3],
    /// Plant wake-up jitter (actual − scheduled), 99th percentile, ns.
    pub wake_jitter_p99_ns: u64,
    /// Cycles the plant spent ramping the valve to zero.
    pub ramp_down_cycles: u64,
    /// Notch sets that reached the controller after the cycle they named.
    pub notch_sets_late: u64,
    /// Notch sets the detector published.
    pub notch_sets_published: u64,
    /// Sensor samples the controller stepped through without a drive to catch up after a
    /// stall (real time).
    pub sensors_skipped: u64,
    /// Cycles the controller stepped with the feedback last seen, their samples gone from
    /// its queue (a stall past the queue's room; real time).
    #[serde(default)]
    pub sensors_lost: u64,
    /// Amplitude-phase control: corrections made, predicted from the fitted ring, skipped.
    #[serde(default)]
    pub apc: shaketable_controller_process::ApcReport,
    /// Cycles missing from the detector's input (tap sequence gaps).
    pub detector_gaps: u64,
    /// Hash over the drives the plant applied (differs from `drive_digest` on misses).
    pub applied_drive_digest: String,
    /// Recorder: messages per topic.
    pub recorded: Vec<(String, u64)>,
    /// Recorder: messages lost per topic (sensor cycles missing from the tap, drives the
    /// plant tapped that did not arrive).
    pub recorder_gaps: Vec<(String, u64)>,
    /// Cycles with no drive in the recording because none reached the plant (loop misses,
    /// not recording losses).
    #[serde(default)]
    pub absent_drive_cycles: u64,
    /// Real-time setup each process got, and what the OS refused.
    pub rt: Vec<(String, runtime::rt::RtReport)>,
    /// Degraded modes the run went through (the detector lost, the loop went on).
    #[serde(default)]
    pub degraded: Vec<String>,
    /// The monitor's report (live view and gateway counts, operator trips), when it ran.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub monitor: Option<serde_json::Value>,
    /// The hardware-in-the-loop link's counters, when the bridge took the plant's role.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link: Option<plant_sim_process::link::LinkReport>,
}

impl Summary {
    /// A readable multi-line report.
    pub fn render(&self) -> String {
        let mut text = self.render_common();
        if self.pipeline.as_ref().is_some_and(|p| p.link.is_some()) {
            // The bridge has no model: the truth is at the far end.
            text = text.replacen(
                "resonances  true (peak) [] Hz, natural [] Hz",
                "resonances  true: not known here (the plant is at the far end of the link)",
                1,
            );
        }
        if let Some(l) = &self.level_ladder {
            text.push_str(&format!("\nladder      {}", l.render()));
        }
        if let Some(sc) = &self.sine_control {
            text.push_str(&format!("\nsine control {}", render_sine_control(sc)));
        }
        match &self.trip {
            Some(t) => text.push_str(&format!("\nTRIP        {t}")),
            None => text.push_str("\ntrip        none"),
        }
        if let Some(p) = &self.pipeline
            && self.mode == "realtime"
        {
            let [p50, p99, max] = p.loop_latency_ns.map(|v| v as f64 * 1e-3);
            text.push_str(&format!(
                "\nloop latency p50 {p50:.1} us, p99 {p99:.1} us, max {max:.1} us | wake jitter p99 {:.1} us | longest miss run {}",
                p.wake_jitter_p99_ns as f64 * 1e-3,
                p.longest_miss_run
            ));
        }
        if let Some(l) = self.pipeline.as_ref().and_then(|p| p.link.as_ref()) {
            text.push_str(&format!("\nlink        {}", render_link(l)));
        }
        text
    }

    fn render_common(&self) -> String {
        format!(
            "mode {} | plant {} | {} cycles at {} Hz\n\
             resonances  true (peak) [{}] Hz, natural [{}] Hz\n\
             estimated               [{}] Hz{}\n\
             notches     {} | sets applied {} rejected {}\n\
             tracking    max |a_r - a| {:.4} m/s2, rms {:.4} m/s2 (from {:.2} s)\n\
             whole run   {}\n\
             deadline misses {} | safe stop {} | plant fault {}\n\
             drive digest {} | loop {:.3} s ({:.0} cycles/s)",
            self.mode,
            self.plant_model,
            self.cycles,
            self.rate_hz,
            hz(&self.resonances_true_hz),
            hz(&self.resonances_natural_hz),
            hz(&self.resonances_estimated_hz),
            findings_note(&self.resonances_found, &self.resonances_searched_hz),
            if self.notches_enabled { "on" } else { "off" },
            self.notch_sets_applied,
            self.notch_sets_rejected,
            self.tracking_error_max_m_s2,
            self.tracking_error_rms_m_s2,
            self.report_after_s,
            self.whole_run.render(self.rate_hz),
            self.deadline_misses,
            self.safe_stop,
            self.plant_fault.as_deref().unwrap_or("none"),
            self.drive_digest,
            self.loop_s,
            self.cycles as f64 / self.loop_s.max(1e-9),
        )
    }
}

/// ` (found nothing: tracker 1, 2; no notch)` for the trackers that found no resonance, and
/// `; search bands hold [83.43] Hz` for the modes the scouts hold.
fn findings_note(found: &[String], searched_hz: &[f64]) -> String {
    let held = if searched_hz.is_empty() {
        String::new()
    } else {
        format!("; search bands hold [{}] Hz", hz(searched_hz))
    };
    let nothing: Vec<String> = found
        .iter()
        .enumerate()
        .filter(|(_, f)| f.as_str() == "nothing")
        .map(|(i, _)| (i + 1).to_string())
        .collect();
    if nothing.is_empty() {
        held
    } else {
        format!(
            " (found nothing: tracker {}; no notch){held}",
            nothing.join(", ")
        )
    }
}

/// Frequencies as `38.93, 66.09` (Hz, two decimals).
fn hz(v: &[f64]) -> String {
    v.iter()
        .map(|f| format!("{f:.2}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// One line on a controlled sweep: the measured amplitude's extremes over the command, the
/// time and band out of tolerance, the drive-limited band, the abort.
pub fn render_sine_control(sc: &controller::sine_control::SineControlReport) -> String {
    let band = |b: &controller::sine_control::Band| {
        format!("{:.2} s ({:.1}-{:.1} Hz)", b.s, b.from_hz, b.to_hz)
    };
    let mut line = format!(
        "measured / commanded {:+.1} % .. {:+.1} %",
        100.0 * sc.max_under,
        100.0 * sc.max_over
    );
    line.push_str(&if sc.out_of_tolerance.s > 0.0 {
        format!(" | out of tolerance {}", band(&sc.out_of_tolerance))
    } else {
        " | within tolerance".to_owned()
    });
    if sc.drive_limited.s > 0.0 {
        line.push_str(&format!(
            " | DRIVE-LIMITED {} (down to {:+.1} %)",
            band(&sc.drive_limited),
            100.0 * sc.max_under_limited
        ));
    }
    if let (Some(k), Some((f, ratio))) = (sc.abort_cycle, sc.abort_at) {
        line.push_str(&format!(
            " | ABORT at cycle {k}, {f:.1} Hz, {ratio:.2}x the command"
        ));
    }
    line
}

pub use runtime::stats::{DriveDigest, ErrorStats};

/// The link's line: where, what came, what went wrong, the round trip.
pub fn render_link(l: &plant_sim_process::link::LinkReport) -> String {
    let c = &l.sensor;
    let mut t = format!(
        "udp {} -> {} | sensors {} lost {} late {} dup {} reordered {} corrupt {} refused {} | far-end misses {} | bucket peak {}/{} | round trip p50 {:.1} us p99 {:.1} us (this host's part p50 {:.1} us)",
        l.local,
        l.peer,
        c.received,
        c.lost,
        c.late,
        c.duplicated,
        c.reordered,
        c.corrupt,
        c.refused,
        l.far_end_misses,
        l.bucket_peak,
        l.bucket_limit,
        l.round_trip_p50_ns as f64 * 1e-3,
        l.round_trip_p99_ns as f64 * 1e-3,
        l.host_turnaround_p50_ns as f64 * 1e-3,
    );
    if let Some(cause) = &l.trip_cause {
        t.push_str(&format!(" | tripped: {cause}"));
    }
    if let Some(r) = &l.first_refusal {
        t.push_str(&format!(" | first refusal: {r}"));
    }
    t
}
