//! Scouts: a resonance that is not in `[[detector.modes]]` but appears inside a configured
//! search band (a specimen that starts to rock, a connection that loosens) is found and
//! given a tracker and a notch.
//!
//! A band is covered by scouts side by side, each a [`Tracker`] whose two tones stay put
//! (`spacing_hz` apart, the band split evenly between them). A scout learns the plant's
//! complex response at its tones (a slow average, [`BASELINE_S`]); a mode that appears adds
//! its own term r/(s² + 2ζω s + ω²) to it, so every hop the scout fits one mode
//! ([`fit_mode`], exact for one mode alone) through the change since, not through the
//! response: what was there before (a neighbour's flank, an anti-resonance, which a
//! two-point fit can take for a mode: eq 35 at 52.5/56.5 Hz reads a "mode" at 48.2 Hz,
//! ζ 0.009) is taken out. A change of at least [`MIN_CHANGE`] of the response, fitting a
//! lightly damped mode (ζ ≤ [`FOUND_MAX_ZETA`]) peaking inside the band, near the scout's
//! tones and away from every tracked estimate, in [`CONFIRM_WINDOWS`] windows in a row that
//! agree, is a new mode. The scout's tracker is
//! then handed to it (its measurements go on, now moving its tones), and the scout starts
//! afresh. A scout near a tracked estimate rests (no tones) so that it and the tracker do
//! not measure each other's tones.
//!
//! [`fit_mode`]: crate::lock_in::fit_mode

use serde::{Deserialize, Serialize};

use nalgebra::Complex;

use crate::lock_in::fit_mode;
use crate::tracker::{HOPS, ModeConfig, Tracker, TrackerSettings};

/// `[[detector.search]]`: a band searched for a resonance not in `modes`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SearchBand {
    /// Lower edge, Hz.
    pub lo_hz: f64,
    /// Upper edge, Hz.
    pub hi_hz: f64,
    /// Tone spacing of the band's scouts, Hz; a scout's window is 1/spacing long, and the
    /// band gets one scout per two spacings of its width.
    #[serde(default = "default_spacing_hz")]
    pub spacing_hz: f64,
}

fn default_spacing_hz() -> f64 {
    4.0
}

impl SearchBand {
    /// Scouts in the band: one per two spacings of its width, at least one.
    pub fn scouts(&self) -> usize {
        (((self.hi_hz - self.lo_hz) / (2.0 * self.spacing_hz)).ceil() as usize).max(1)
    }

    /// Tone centre of scout `k`, Hz: the band split evenly.
    pub fn centre_hz(&self, k: usize) -> f64 {
        let width = (self.hi_hz - self.lo_hz) / self.scouts() as f64;
        self.lo_hz + (k as f64 + 0.5) * width
    }

    /// The band as the tracker a found mode gets sees it: the estimate stays inside.
    pub fn as_mode(&self) -> ModeConfig {
        ModeConfig {
            expected_hz: 0.5 * (self.lo_hz + self.hi_hz),
            search_hz: 0.5 * (self.hi_hz - self.lo_hz),
            spacing_hz: Some(self.spacing_hz),
        }
    }
}

/// Most scouts over all bands (each costs what a tracker costs, per sample).
pub const MAX_SCOUTS: usize = 4;

/// A scout's tones aim at this fraction of a tracker's target response
/// (`detector.target_rms_m_s2`): a mode appearing under a scout's tone rings up, and the
/// ring leaks into the trackers beside it.
pub const TARGET_FRACTION: f64 = 0.25;

/// The scouts wait for the trackers' calibration at most this long from the start, s.
pub const SCOUT_WAIT_S: f64 = 3.0;

/// A fit damped at most this much is a mode worth a notch (Q ≥ 5).
pub const FOUND_MAX_ZETA: f64 = 0.1;

/// Windows in a row (one hop apart) that must show the same new mode.
pub const CONFIRM_WINDOWS: usize = 3;

/// Time constant of the learned response, s: a mode that appears faster than this is a
/// change; the plant drifting slower is learned.
pub const BASELINE_S: f64 = 2.0;

/// A change smaller than this fraction of the learned response (at both tones) is noise.
pub const MIN_CHANGE: f64 = 0.3;

/// Consecutive fits agree within this fraction of the spacing.
const AGREE_FRACTION: f64 = 0.25;

/// A scout rests while a tracked estimate is within this many spacings of its centre.
const REST_SPACINGS: f64 = 1.5;

/// A new mode must lie farther than this many spacings from every tracked estimate.
const APART_SPACINGS: f64 = 1.0;

/// One scout.
#[derive(Debug, Clone)]
pub struct Scout {
    /// Its instrument.
    pub tracker: Tracker,
    /// Index into `[[detector.search]]`.
    pub band: usize,
    /// Position in the band ([`SearchBand::centre_hz`]).
    pub position: usize,
    /// At rest: no tones, no measurement.
    pub resting: bool,
    /// Peaks of the last windows' fits that qualified, Hz, newest last (NaN: none).
    recent_hz: [f64; CONFIRM_WINDOWS],
    /// The learned response at the two tones (None: not yet).
    baseline: Option<[Complex<f64>; 2]>,
    /// The average's gain per hop.
    baseline_gain: f64,
}

impl Scout {
    /// Scout `k` of band `band` (index `band_index`).
    pub fn new(
        band: &SearchBand,
        band_index: usize,
        k: usize,
        s: &TrackerSettings,
        amplitude0: f64,
    ) -> Self {
        Self {
            tracker: Self::instrument(band, k, s, amplitude0),
            band: band_index,
            position: k,
            resting: false,
            recent_hz: [f64::NAN; CONFIRM_WINDOWS],
            baseline: None,
            baseline_gain: 1.0 - (-1.0 / (band.spacing_hz * HOPS as f64 * BASELINE_S)).exp(),
        }
    }

    fn instrument(band: &SearchBand, k: usize, s: &TrackerSettings, amplitude0: f64) -> Tracker {
        let centre = band.centre_hz(k);
        Tracker::new(
            ModeConfig {
                expected_hz: centre,
                search_hz: band.spacing_hz.min(centre - 0.25),
                spacing_hz: Some(band.spacing_hz),
            },
            s,
            amplitude0,
        )
        .scout()
    }

    /// Rests while a tracked estimate is near, or while `hold`; waking, it starts from
    /// cold. Returns true if the state changed.
    pub fn rest_if_near(&mut self, estimates_hz: &[f64], spacing_hz: f64, hold: bool) -> bool {
        let c = self.tracker.centre_hz();
        let near = hold
            || estimates_hz
                .iter()
                .any(|f| (f - c).abs() < REST_SPACINGS * spacing_hz);
        if near == self.resting {
            return false;
        }
        self.resting = near;
        self.recent_hz = [f64::NAN; CONFIRM_WINDOWS];
        true
    }

    /// Judges one window's response: Some(peak Hz) once [`CONFIRM_WINDOWS`] in a row show a
    /// new mode inside `band`, near the scout's tones and apart from `estimates_hz`.
    pub fn judge(
        &mut self,
        response: Option<[(f64, Complex<f64>); 2]>,
        band: &SearchBand,
        estimates_hz: &[f64],
    ) -> Option<f64> {
        let c = self.tracker.centre_hz();
        let sp = band.spacing_hz;
        let h = response?;
        let Some(base) = self.baseline else {
            self.baseline = Some([h[0].1, h[1].1]);
            return None;
        };
        let change = [(h[0].0, h[0].1 - base[0]), (h[1].0, h[1].1 - base[1])];
        let large = (0..2).any(|i| change[i].1.norm() >= MIN_CHANGE * base[i].norm());
        let peak = large
            .then(|| fit_mode(change))
            .flatten()
            .filter(|m| m.zeta <= FOUND_MAX_ZETA)
            .map(|m| m.peak_hz)
            .filter(|f| (band.lo_hz..=band.hi_hz).contains(f))
            .filter(|f| (f - c).abs() <= sp)
            .filter(|f| {
                estimates_hz
                    .iter()
                    .all(|e| (e - f).abs() > APART_SPACINGS * sp)
            })
            .unwrap_or(f64::NAN);
        if peak.is_nan() {
            // Nothing new: the response is learned (slowly, so that a mode appearing is not).
            let g = self.baseline_gain;
            self.baseline = Some([
                base[0] + g * (h[0].1 - base[0]),
                base[1] + g * (h[1].1 - base[1]),
            ]);
        }
        self.recent_hz.rotate_left(1);
        self.recent_hz[CONFIRM_WINDOWS - 1] = peak;
        let (lo, hi) = self
            .recent_hz
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(*v), b.max(*v))
            });
        let agreed = self.recent_hz.iter().all(|v| v.is_finite()) && hi - lo <= AGREE_FRACTION * sp;
        agreed.then_some(peak)
    }

    /// Takes the scout's tracker for the mode it found at `peak_hz`, leaving a fresh one.
    pub fn hand_over(
        &mut self,
        band: &SearchBand,
        peak_hz: f64,
        s: &TrackerSettings,
        amplitude0: f64,
    ) -> Tracker {
        let fresh = Self::instrument(band, self.position, s, amplitude0);
        let mut found = core::mem::replace(&mut self.tracker, fresh);
        found.adopt(band.as_mode(), peak_hz);
        self.recent_hz = [f64::NAN; CONFIRM_WINDOWS];
        found
    }
}
