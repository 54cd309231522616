//! What a tracker is told: the mode to track, the settings shared by every tracker, and
//! the thresholds of its decisions.

use serde::{Deserialize, Serialize};

/// One mode to track.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModeConfig {
    /// Where to start looking, Hz.
    pub expected_hz: f64,
    /// The estimate stays within expected ± this, Hz.
    pub search_hz: f64,
    /// Tone spacing for this mode, Hz (default: `[detector] spacing_hz`); the block is
    /// 1/spacing long.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spacing_hz: Option<f64>,
}

/// How a tracker turns a block of samples into λ*.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Estimator {
    /// The block's minimiser of eq 27 in closed form (eq 29 = 0): what eq 32 converges to.
    BlockLs,
    /// The mean over the block of the LMS λ of eq 32.
    Lms,
}

/// What leads a tracker's estimate from cold, before the two-point mode fit's bias is
/// calibrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ColdStart {
    /// Eq 30's powers at the tones (|H|²) and the peak's shape through them: unbiased by a
    /// close anti-resonance (eq 35's 60 Hz zero moves the two-point fit of its 66.31 Hz
    /// peak by +0.3 to +0.7 Hz), but slow on a broad mode in a loop (`hydraulic`: 85.17 Hz
    /// from the second position against the peak's 84.10).
    #[default]
    Powers,
    /// The two-point mode fit through the complex response (exact for one mode alone):
    /// for a plant whose resonance has no close neighbour (`hydraulic`: 83.80 Hz from the
    /// second position, within 0.5 Hz 0.30 s sooner).
    LockIn,
}

/// Settings shared by every tracker (from `[detector]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerSettings {
    /// The input weighting (its exact gain is divided out of the tone powers).
    pub weighting: crate::weighting::Weighting,
    /// Sample period T, s.
    pub period_s: f64,
    /// Default tone spacing, Hz.
    pub spacing_hz: f64,
    /// Length of the first block, which only sets the amplitude, s.
    pub priming_s: f64,
    /// Unmeasured start of a block after the tones moved, s.
    pub settle_s: f64,
    /// Block estimate of λ*.
    pub estimator: Estimator,
    /// What leads the estimate from cold.
    pub cold_start: ColdStart,
    /// LMS adaptive gain μ of eq 32 (normalised by signal power when `normalised`).
    pub mu: f64,
    /// Power-normalised LMS step.
    pub normalised: bool,
    /// Band-pass quality factor.
    pub bandpass_q: f64,
    /// Target RMS of the tracker's band-passed response (amplitude control), m/s² (weighted).
    pub target_rms_m_s2: f64,
    /// Excitation amplitude bounds per tone, drive units.
    pub amplitude_range: (f64, f64),
    /// Hold the estimate while the reference's RMS in the band exceeds this, m/s².
    pub reference_guard_m_s2: f64,
}

/// The cascade notches inside the detector at other trackers' tone centres are wide and
/// full-depth.
pub const CASCADE_XI: f64 = 0.3;

/// A tracker's notches at a scout's two tones are narrow (ξ 0.02: 1.8 Hz wide at 45 Hz):
/// a scout's tones stay put, and a tracker's own tones a few hertz away pass (−0.2 dB
/// 3.7 Hz away). Through the wide notch at the scout's centre alone, eq 35's first estimate
/// sat 0.25–0.5 Hz off with the scouts of a 44–58 Hz band beside it.
pub const SCOUT_TONE_XI: f64 = 0.02;

/// Most scouts over all bands (`[[detector.search]]`; each costs what a tracker costs, per
/// sample).
pub const MAX_SCOUTS: usize = 4;

/// Most notches in a tracker's cascade: the other trackers', and two per scout.
pub const MAX_PRE: usize = protocol::MAX_NOTCHES + 2 * MAX_SCOUTS;

/// Hops per window: the window (one beat period of the tones) slides by 1/HOPS of itself.
pub const HOPS: usize = 8;

/// Two windows whose estimates differ by at most this fraction of the tone spacing agree
/// (a jump of the tones needs two that agree).
pub(super) const STEADY_FRACTION: f64 = 0.05;

/// Windows (one hop apart) that must agree for the estimate to be steady once calibrated: a
/// step or a move rings the mode, and two can agree at a turning point of the ringing.
pub(super) const STEADY_WINDOWS: usize = 3;

/// The tones move when the estimate leaves their centre by more than this fraction of the
/// spacing (and two windows agree).
pub(super) const MOVE_FRACTION: f64 = 0.25;

/// The four-point estimate is used while it lies within this fraction of the spacing of the
/// newest pair's.
pub(super) const CONSISTENT_FRACTION: f64 = 0.15;

/// A calibrated bias within this fraction of the spacing is taken as none: it is within the
/// calibration's own error from cold (eq 35's first mode, alone enough to have no bias,
/// calibrated at +0.066 Hz, which left its estimate 0.09 Hz low; the second mode's bias,
/// which the calibration is for, is 0.3 Hz).
pub(super) const BIAS_DEADBAND_FRACTION: f64 = 0.025;

/// The free ring is modelled while the two-point fit is this fraction of the spacing away
/// from the estimate (a change under way), or after a restart.
pub(super) const CHANGE_FRACTION: f64 = 0.1;

/// A drift line is kept only while every accepted estimate is within this fraction of the
/// spacing of it ([`super::trend::Trend`]): a step is not a line.
pub(super) const TREND_RESIDUAL_FRACTION: f64 = 0.1;

/// The free ring is modelled for modes damped at most this much.
pub(super) const DECAY_MAX_ZETA: f64 = 0.08;

/// Passes of the fit with the mode's free ring in the model, once warm.
pub(super) const DECAY_PASSES: usize = 2;

/// Moves from cold at which the bias calibration is tried.
pub(super) const CALIBRATION_ATTEMPTS: u8 = 2;
