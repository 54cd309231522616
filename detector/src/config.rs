//! `[detector]`: the detector's configuration and its validation against the loop rate.

use protocol::MAX_NOTCHES;
use serde::{Deserialize, Serialize};

use crate::design::NotchDesign;
use crate::tracker::ModeConfig;
pub use crate::weighting::InputWeighting;

/// A configuration the detector cannot run with; names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct DetectorConfigError {
    /// Dotted path of the field.
    pub field: String,
    /// What is wrong.
    pub reason: String,
}

/// `[detector]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectorConfig {
    /// The modes to track (1 to 4).
    pub modes: Vec<ModeConfig>,
    /// The motion whose response peaks are tracked.
    pub input_weighting: InputWeighting,
    /// Notch width and depth.
    pub notch: NotchDesign,
    /// Comb spacing, Hz; also sets the averaging block, 1/spacing.
    pub spacing_hz: f64,
    /// Length of the first block, which only sets the excitation amplitude, s.
    pub priming_s: f64,
    /// Start of each block left out while the response settles after the tones move, s.
    pub settle_s: f64,
    /// How λ* of a block is obtained.
    pub estimator: crate::tracker::Estimator,
    /// What leads the estimates from cold: `powers` (eq 30's, the default) or `lock-in`
    /// (the two-point mode fit, for a plant whose resonances have no close neighbour).
    pub cold_start: crate::tracker::ColdStart,
    /// LMS adaptive gain μ (eq 32).
    pub mu: f64,
    /// Normalise the LMS step by the signal power.
    pub normalised: bool,
    /// Band-pass quality factor of each tracker.
    pub bandpass_q: f64,
    /// Target RMS of each tracker's band-passed response, m/s².
    pub target_rms_m_s2: f64,
    /// Starting excitation amplitude per component, drive units.
    pub initial_amplitude: f64,
    /// Largest excitation amplitude per component, drive units.
    pub max_amplitude: f64,
    /// Hold a tracker's estimate while the reference's RMS in its band exceeds this, m/s².
    pub reference_guard_m_s2: f64,
    /// Publish a set only if an estimate moved more than this since the last one, Hz.
    pub publish_threshold_hz: f64,
    /// At most one set per this interval, s.
    pub min_publish_interval_s: f64,
    /// Blocks before the first set is published (the first estimate needs one block).
    pub warmup_blocks: u64,
    /// Publish a set at the modes' expected frequencies for cycle 0, before any estimate
    /// (a loop that only the notch makes stable is then stable from its first cycle).
    pub initial_notches: bool,
    /// Stop exciting after this time, s (0: excite for the whole run).
    pub excite_until_s: f64,
    /// Once the tones stop (`excite_until_s`), follow the mode nearest a steady sine
    /// reference through the plant's response at it ([`crate::reference_probe`]).
    pub reference_probe: bool,
    /// Once the tones stop, follow each mode through what any other reference (a record,
    /// a sweep, a multi-sine) puts near it: a steady tone's response, or the band's pole
    /// pair fitted from the drive and acceleration ([`crate::band_probe`],
    /// [`crate::mode_arx`]). On by default (judged beside the sine's probe:
    /// detector/README.md).
    pub broadband_probe: bool,
    /// While the reference probe follows one mode at a steady sine, the other trackers
    /// sound their tones under it at this target response (band-passed, weighted rms,
    /// m/s²; 0, the default: they stay silent), so every mode is followed during a sine
    /// (the detector's sounding, `detector/src/detector/sounding.rs`; the controller
    /// takes the tones out of the error its amplitude-phase control measures;
    /// detector/README.md gives 0.004 and its figures).
    pub sine_tones_rms_m_s2: f64,
    /// Corrupted sets to publish (testing the controller's set validation).
    pub faults: Vec<crate::faults::SetFault>,
    /// Bands searched for a resonance not in `modes` (`[[detector.search]]`); a mode found
    /// gets a tracker and a notch, up to the cascade's sections, and is released when it
    /// fades ([`crate::scout`]). Empty (the default): no search, no extra tones.
    pub search: Vec<crate::scout::SearchBand>,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            modes: vec![
                ModeConfig {
                    expected_hz: 40.0,
                    search_hz: 10.0,
                    spacing_hz: Some(4.0),
                },
                ModeConfig {
                    expected_hz: 65.0,
                    search_hz: 10.0,
                    spacing_hz: Some(4.0),
                },
            ],
            input_weighting: InputWeighting::Displacement,
            notch: NotchDesign::default(),
            spacing_hz: 2.0,
            priming_s: 0.1,
            settle_s: 0.15,
            estimator: crate::tracker::Estimator::BlockLs,
            cold_start: crate::tracker::ColdStart::Powers,
            mu: 5e-3,
            normalised: true,
            bandpass_q: 8.0,
            target_rms_m_s2: 0.03,
            initial_amplitude: 1e-6,
            max_amplitude: 2e-2,
            reference_guard_m_s2: 0.05,
            publish_threshold_hz: 0.05,
            min_publish_interval_s: 0.05,
            warmup_blocks: 1,
            initial_notches: false,
            excite_until_s: 0.0,
            reference_probe: true,
            broadband_probe: true,
            sine_tones_rms_m_s2: 0.0,
            faults: Vec::new(),
            search: Vec::new(),
        }
    }
}

impl From<protocol::field::OutOfRange> for DetectorConfigError {
    fn from(e: protocol::field::OutOfRange) -> Self {
        Self {
            reason: format!("{} must be {}", e.value, e.allowed),
            field: e.field,
        }
    }
}

use protocol::field::in_range as check;

impl DetectorConfig {
    /// Checks every field against the loop rate.
    pub fn validate(&self, rate_hz: f64) -> Result<(), DetectorConfigError> {
        if self.modes.is_empty() || self.modes.len() > MAX_NOTCHES {
            return Err(DetectorConfigError {
                field: "detector.modes".into(),
                reason: format!(
                    "1 to {MAX_NOTCHES} modes required, got {}",
                    self.modes.len()
                ),
            });
        }
        let nyquist = 0.5 * rate_hz;
        for (i, m) in self.modes.iter().enumerate() {
            check(
                &format!("detector.modes[{i}].expected_hz"),
                m.expected_hz,
                0.5,
                0.4 * nyquist,
            )?;
            check(
                &format!("detector.modes[{i}].search_hz"),
                m.search_hz,
                0.0,
                m.expected_hz - 0.25,
            )?;
            if let Some(sp) = m.spacing_hz {
                check(&format!("detector.modes[{i}].spacing_hz"), sp, 0.05, 50.0)?;
            }
        }
        check("detector.spacing_hz", self.spacing_hz, 0.05, 50.0)?;
        check("detector.mu", self.mu, 0.0, 0.5)?;
        check("detector.priming_s", self.priming_s, 1.0 / rate_hz, 100.0)?;
        check("detector.settle_s", self.settle_s, 0.0, 100.0)?;
        check("detector.bandpass_q", self.bandpass_q, 0.3, 100.0)?;
        check("detector.target_rms_m_s2", self.target_rms_m_s2, 0.0, 100.0)?;
        check(
            "detector.sine_tones_rms_m_s2",
            self.sine_tones_rms_m_s2,
            0.0,
            100.0,
        )?;
        check(
            "detector.initial_amplitude",
            self.initial_amplitude,
            0.0,
            1.0,
        )?;
        check(
            "detector.max_amplitude",
            self.max_amplitude,
            self.initial_amplitude,
            1.0,
        )?;
        check(
            "detector.reference_guard_m_s2",
            self.reference_guard_m_s2,
            0.0,
            1e6,
        )?;
        check(
            "detector.publish_threshold_hz",
            self.publish_threshold_hz,
            0.0,
            1e3,
        )?;
        check(
            "detector.min_publish_interval_s",
            self.min_publish_interval_s,
            0.0,
            1e3,
        )?;
        check("detector.excite_until_s", self.excite_until_s, 0.0, 1e7)?;
        for (i, f) in self.faults.iter().enumerate() {
            check(&format!("detector.faults[{i}].at_s"), f.at_s, 0.0, 1e7)?;
        }
        let mut scouts = 0;
        for (i, b) in self.search.iter().enumerate() {
            let f = |n: &str| format!("detector.search[{i}].{n}");
            check(&f("spacing_hz"), b.spacing_hz, 0.5, 50.0)?;
            check(&f("lo_hz"), b.lo_hz, 0.5 + b.spacing_hz, 0.4 * nyquist)?;
            check(&f("hi_hz"), b.hi_hz, b.lo_hz + b.spacing_hz, 0.4 * nyquist)?;
            scouts += b.scouts();
            if scouts > crate::scout::MAX_SCOUTS {
                return Err(DetectorConfigError {
                    field: f("hi_hz"),
                    reason: format!(
                        "the bands need {scouts} scouts (one per two spacings), at most {} \
                         in all",
                        crate::scout::MAX_SCOUTS
                    ),
                });
            }
        }
        check("detector.notch.xi", self.notch.xi, 1e-4, 10.0)?;
        check(
            "detector.notch.notch_depth",
            self.notch.notch_depth,
            0.0,
            1.0 - 1e-9,
        )?;
        Ok(())
    }
}
