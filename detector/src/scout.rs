//! Scouts: a resonance that is not in `[[detector.modes]]` but appears inside a configured
//! search band (a specimen that starts to rock, a connection that loosens) is found, held
//! and notched, and released when it fades.
//!
//! A band is covered by scouts side by side, each a [`Tracker`] whose two tones stay put
//! (`spacing_hz` apart, the band split evenly between them). A scout learns the plant's
//! complex response H₀ at its tones (a slow average, [`BASELINE_S`]); a mode that appears
//! multiplies the response by a pole–zero pair whose excess over 1 is one mode term, so
//! every hop the scout fits one mode ([`fit_mode`], exact for one mode alone, anywhere)
//! through the relative change H/H₀ − 1, not through the response: what was there before (a neighbour's flank, an anti-resonance, which a
//! two-point fit can take for a mode: eq 35 at 52.5/56.5 Hz reads a "mode" at 48.2 Hz,
//! ζ 0.009) is taken out. A change of at least [`MIN_CHANGE`] of the response, fitting a
//! lightly damped mode (ζ ≤ [`FOUND_MAX_ZETA`]) peaking inside the band, near the scout's
//! tones and away from every tracked estimate, in [`CONFIRM_WINDOWS`] windows in a row that
//! agree, is a new mode. The scout then holds it: the learned response freezes, the fit
//! through the change goes on every hop (the tones do not move, so nothing restarts), and
//! the detector gives the mode a notch section. When no window shows the mode for
//! [`RELEASE_HOPS`] hops, it has faded: the scout lets it go and learns again.
//!
//! The first design handed the scout's tracker to the mode, to track it from cold like a
//! configured one; on eq 35 with a 50 Hz mode appearing, the tracker's fits through the
//! whole response (the 39 Hz flank, the 60 Hz anti-resonance) walked it 4 Hz off the mode,
//! and a second scout then found the mode again. The change the scout sees is the mode's.
//!
//! A scout near a configured tracker's estimate rests (no tones), and all rest until the
//! trackers are calibrated (at most [`SCOUT_WAIT_S`]).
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
}

pub use crate::tracker::MAX_SCOUTS;

/// A scout's tones aim at this fraction of a tracker's target response
/// (`detector.target_rms_m_s2`): a mode appearing under a scout's tone rings up, and the
/// ring leaks into the trackers beside it.
pub const TARGET_FRACTION: f64 = 0.25;

/// The scouts wait for the trackers' calibration at most this long from the start, s.
pub const SCOUT_WAIT_S: f64 = 3.0;

/// A fit damped at most this much is a mode worth a notch (Q ≥ 5).
pub const FOUND_MAX_ZETA: f64 = 0.1;

/// Hops without the held mode after which it has faded (4 windows at 4 Hz spacing: 1 s).
pub const RELEASE_HOPS: u32 = 4 * crate::tracker::HOPS as u32;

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
    /// The mode held, Hz (NaN: none).
    held_hz: f64,
    /// Hops in a row without the held mode.
    missing: u32,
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
            held_hz: f64::NAN,
            missing: 0,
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

    /// Rests while a tracked estimate is near, or while `hold` (never while it holds a
    /// mode); waking, it starts from cold. Returns true if the state changed.
    pub fn rest_if_near(&mut self, estimates_hz: &[f64], spacing_hz: f64, hold: bool) -> bool {
        let c = self.tracker.centre_hz();
        let near = self.held_hz.is_nan()
            && (hold
                || estimates_hz
                    .iter()
                    .any(|f| (f - c).abs() < REST_SPACINGS * spacing_hz));
        if near == self.resting {
            return false;
        }
        self.resting = near;
        self.recent_hz = [f64::NAN; CONFIRM_WINDOWS];
        true
    }

    /// The mode held, Hz, if any.
    pub fn held_hz(&self) -> Option<f64> {
        self.held_hz.is_finite().then_some(self.held_hz)
    }

    /// Judges one window's response against the learned one. `others_hz`: the estimates
    /// of every other tracked mode; `may_hold`: a notch section is free.
    pub fn judge(
        &mut self,
        response: Option<[(f64, Complex<f64>); 2]>,
        band: &SearchBand,
        others_hz: &[f64],
        may_hold: bool,
    ) -> Judgement {
        let c = self.tracker.centre_hz();
        let sp = band.spacing_hz;
        let finite = |z: &Complex<f64>| z.re.is_finite() && z.im.is_finite() && z.norm() > 0.0;
        let Some(h) = response.filter(|h| h.iter().all(|p| finite(&p.1))) else {
            return Judgement::Nothing;
        };
        // A resonance there all along (a tracker that found nothing in its band hands
        // its search to the scouts): the response itself is one mode, lightly damped,
        // within the scout's reach and apart from every tracked one.
        let qualifies = |f: &f64| {
            (band.lo_hz..=band.hi_hz).contains(f)
                && (f - c).abs() <= sp
                && others_hz
                    .iter()
                    .all(|e| (e - f).abs() > APART_SPACINGS * sp)
        };
        let present = fit_mode([h[0], h[1]])
            .filter(|m| m.zeta <= FOUND_MAX_ZETA)
            .map(|m| m.peak_hz)
            .filter(qualifies);
        let Some(base) = self.baseline.or(present.map(|_| [h[0].1, h[1].1])) else {
            self.baseline = Some([h[0].1, h[1].1]);
            return Judgement::Nothing;
        };
        // The relative change H/H₀ − 1: a mode that appears in the table's response as a
        // pole–zero pair (the specimen's mode, coupled to the table) multiplies it by
        // (s² + 2ζ_z ω s + ω²)/(s² + 2ζ_p ω s + ω²), whose excess over 1 is one mode,
        // 2(ζ_z − ζ_p)ω s/(s² + 2ζ_p ω s + ω²); the difference H − H₀ carries the slope of
        // H₀ besides (eq 35 beside its 39 Hz flank: 1 Hz low at 49.67 Hz).
        let change = [
            (h[0].0, h[0].1 / base[0] - 1.0),
            (h[1].0, h[1].1 / base[1] - 1.0),
        ];
        let large = (0..2).any(|i| change[i].1.norm() >= MIN_CHANGE);
        let peak = large
            .then(|| fit_mode(change))
            .flatten()
            .filter(|m| m.zeta <= FOUND_MAX_ZETA)
            .map(|m| m.peak_hz)
            .filter(qualifies)
            .or(present)
            .unwrap_or(f64::NAN);
        self.recent_hz.rotate_left(1);
        self.recent_hz[CONFIRM_WINDOWS - 1] = peak;
        let finite = self.recent_hz.iter().filter(|v| v.is_finite());
        let (n, sum) = finite.fold((0, 0.0), |(n, s), v| (n + 1, s + v));
        if self.held_hz.is_finite() {
            // Holding: the mode through the change, the mean of the last windows that show
            // it; gone after RELEASE_HOPS hops without.
            if peak.is_finite() {
                self.missing = 0;
                self.held_hz = sum / n as f64;
                return Judgement::Holding(self.held_hz);
            }
            self.missing += 1;
            if self.missing < RELEASE_HOPS {
                return Judgement::Holding(self.held_hz);
            }
            self.held_hz = f64::NAN;
            self.missing = 0;
            self.recent_hz = [f64::NAN; CONFIRM_WINDOWS];
            // The mode has gone: what the scout sees now is learned afresh.
            self.baseline = Some([h[0].1, h[1].1]);
            return Judgement::Lost;
        }
        if peak.is_nan() {
            // Nothing new: the response is learned (slowly, so that a mode appearing is not).
            let g = self.baseline_gain;
            self.baseline = Some([
                base[0] + g * (h[0].1 - base[0]),
                base[1] + g * (h[1].1 - base[1]),
            ]);
        }
        let (lo, hi) = self
            .recent_hz
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(*v), b.max(*v))
            });
        let agreed = n == CONFIRM_WINDOWS && hi - lo <= AGREE_FRACTION * sp;
        if agreed && may_hold {
            self.held_hz = sum / n as f64;
            self.missing = 0;
            return Judgement::Found(self.held_hz);
        }
        Judgement::Nothing
    }
}

/// What a scout's window said.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Judgement {
    /// Nothing new.
    Nothing,
    /// A new mode, Hz: it needs a notch section.
    Found(f64),
    /// The mode held, Hz (its latest estimate).
    Holding(f64),
    /// The mode held has faded: its section is free.
    Lost,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tracker::{ColdStart, Estimator};
    use crate::weighting::{InputWeighting, Weighting};
    use core::f64::consts::TAU;

    fn settings() -> TrackerSettings {
        TrackerSettings {
            weighting: Weighting::new(InputWeighting::Acceleration, 1e-4),
            period_s: 1e-4,
            spacing_hz: 4.0,
            priming_s: 0.1,
            settle_s: 0.15,
            estimator: Estimator::BlockLs,
            cold_start: ColdStart::Powers,
            mu: 5e-3,
            normalised: true,
            bandpass_q: 8.0,
            target_rms_m_s2: 0.03,
            amplitude_range: (1e-9, 2e-2),
            reference_guard_m_s2: 0.05,
        }
    }

    /// A response at f Hz: a 39 Hz mode's flank and a 60 Hz anti-resonance (eq 35's
    /// shape), times the pole–zero pair of a mode at `f0` Hz whose zero is damped `zeta_z`
    /// (the pole 0.03).
    fn response(f: f64, f0: f64, zeta_z: f64) -> Complex<f64> {
        let s = Complex::new(0.0, TAU * f);
        let w = |f: f64| TAU * f;
        let pair = |f: f64, z: f64| s * s + s * (2.0 * z * w(f)) + w(f) * w(f);
        let base = pair(60.0, 0.01) / (pair(39.0, 0.035) * pair(65.0, 0.05));
        base * pair(f0, zeta_z) / pair(f0, 0.03)
    }

    #[test]
    fn a_pole_zero_pair_appearing_is_found_at_its_frequency_and_released_when_it_goes() {
        let band = SearchBand {
            lo_hz: 44.0,
            hi_hz: 58.0,
            spacing_hz: 4.0,
        };
        let mut scout = Scout::new(&band, 0, 0, &settings(), 1e-6);
        let c = scout.tracker.centre_hz();
        assert_eq!(c, 47.5);
        let at = |f0: f64, zeta_z: f64| {
            Some([
                (c - 2.0, response(c - 2.0, f0, zeta_z)),
                (c + 2.0, response(c + 2.0, f0, zeta_z)),
            ])
        };
        // Learned while hidden; nothing found however long.
        for _ in 0..50 {
            assert_eq!(
                scout.judge(at(50.0, 0.03), &band, &[], true),
                Judgement::Nothing
            );
        }
        // The mode appears: found on the third window that shows it, at its natural
        // frequency (|F − 1| = |2Δζω s/(s² + 2ζ_p ω s + ω²)| peaks at ω exactly; the
        // two-point fit's error is the s in the numerator, 9 % across the tones).
        assert_eq!(
            scout.judge(at(50.0, 0.15), &band, &[], true),
            Judgement::Nothing
        );
        assert_eq!(
            scout.judge(at(50.0, 0.15), &band, &[], true),
            Judgement::Nothing
        );
        let Judgement::Found(f) = scout.judge(at(50.0, 0.15), &band, &[], true) else {
            panic!("not found");
        };
        assert!((f - 50.0).abs() < 0.3, "{f}");
        // Not beside a tracked mode, nor without a free section.
        let mut other = Scout::new(&band, 0, 0, &settings(), 1e-6);
        other.judge(at(50.0, 0.03), &band, &[], true);
        for _ in 0..5 {
            assert_eq!(
                other.judge(at(50.0, 0.15), &band, &[49.0], true),
                Judgement::Nothing
            );
            assert_eq!(
                other.judge(at(50.0, 0.15), &band, &[], false),
                Judgement::Nothing
            );
        }
        // Held while it shows, released after RELEASE_HOPS hops without.
        assert!(matches!(
            scout.judge(at(50.0, 0.15), &band, &[], true),
            Judgement::Holding(_)
        ));
        for _ in 0..RELEASE_HOPS - 1 {
            let j = scout.judge(at(50.0, 0.03), &band, &[], true);
            assert!(matches!(j, Judgement::Holding(_)), "{j:?}");
        }
        assert_eq!(
            scout.judge(at(50.0, 0.03), &band, &[], true),
            Judgement::Lost
        );
        assert_eq!(scout.held_hz(), None);
        // Non-finite input is nothing, not a panic.
        let nan = Some([
            (45.5, Complex::new(f64::NAN, 0.0)),
            (49.5, Complex::new(0.0, 0.0)),
        ]);
        assert_eq!(scout.judge(nan, &band, &[], true), Judgement::Nothing);
    }
}
