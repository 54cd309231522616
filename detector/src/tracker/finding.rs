//! What a tracker found in its search band: each window's mode fit judged as a resonance or
//! not, a find after two in a row, nothing after two without (or a second from the first
//! judgement, or the tones' end).

use super::Tracker;
use crate::lock_in::ModeFit;

/// What a tracker found in its search band.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Finding {
    /// Not yet judged (from cold, until its second window): its notch is published at its
    /// estimate, as the paper's method does from the first block (a loop that only the notch
    /// makes stable needs it: `hydraulic` without its initial notch trips at 0.3 s without).
    Undecided,
    /// [`FOUND_WINDOWS`] windows in a row fitted a resonance in the band
    /// ([`Tracker::judge`]): its notch is published.
    Found,
    /// As many windows in a row fitted none, or [`NOTHING_AFTER_S`] passed, or the tones
    /// stopped, before a find: no notch is published for it (until it finds one).
    Nothing,
}

impl Finding {
    /// The name in the summary and the log: `undecided`, `found`, `nothing`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Undecided => "undecided",
            Self::Found => "found",
            Self::Nothing => "nothing",
        }
    }
}

/// Windows in a row whose mode fit is a resonance in the band: found.
pub const FOUND_WINDOWS: u32 = 2;
/// A fit more damped than this is no resonance to notch (the hydraulic presets' mode in
/// their loop fits ζ 0.19; a band with no mode fits 0.5 and more, or a peak outside it).
pub const FOUND_MAX_ZETA: f64 = 0.35;
/// Time from the first window judged without a find after which the band holds nothing, s
/// (eq 35 from cold finds both modes in its second window, at 0.9 s; a band with no mode
/// fits broad ones, peaks outside it or far from the powers' estimate).
pub const NOTHING_AFTER_S: f64 = 1.0;

impl Tracker {
    /// Whether a resonance was found in the search band.
    pub fn finding(&self) -> Finding {
        self.finding
    }

    /// The search band, expected ± search, Hz.
    pub fn search_band_hz(&self) -> (f64, f64) {
        self.band_hz()
    }

    /// Judges one window: its mode fit is a resonance when it is damped at most
    /// [`FOUND_MAX_ZETA`], peaks inside the band and within half a spacing of the window's
    /// estimate (`estimate_hz`; eq 30's powers lead it from cold: two estimators agree).
    /// [`FOUND_WINDOWS`] resonances in a row, each within a spacing of the one before, are
    /// a find; while undecided, as many windows in a row without one, or [`NOTHING_AFTER_S`]
    /// from the first window, are nothing ([`Self::conclude`] when the tones stop first).
    pub(super) fn judge(&mut self, mode: Option<ModeFit>, estimate_hz: f64) {
        let (lo, hi) = self.band_hz();
        let resonance = mode
            .filter(|m| {
                m.zeta <= FOUND_MAX_ZETA
                    && (lo..=hi).contains(&m.peak_hz)
                    && (m.peak_hz - estimate_hz).abs() <= 0.5 * self.spacing_hz
            })
            .map(|m| m.peak_hz);
        let agrees = |f: f64| (f - self.last_found_hz).abs() <= self.spacing_hz;
        self.found_windows = match resonance {
            Some(f) if self.found_windows > 0 && agrees(f) => self.found_windows + 1,
            Some(_) => 1,
            None => 0,
        };
        self.empty_windows = if resonance.is_some() {
            0
        } else {
            self.empty_windows + 1
        };
        self.last_found_hz = resonance.unwrap_or(f64::NAN);
        let now = self.now_s();
        let first = *self.first_judged_s.get_or_insert(now);
        if self.found_windows >= FOUND_WINDOWS {
            self.finding = Finding::Found;
        } else if self.finding == Finding::Undecided
            && (self.empty_windows >= FOUND_WINDOWS || now - first >= NOTHING_AFTER_S)
        {
            self.finding = Finding::Nothing;
        }
    }

    /// The tones stop: a tracker still undecided found nothing.
    pub fn conclude(&mut self) {
        if self.finding == Finding::Undecided {
            self.finding = Finding::Nothing;
        }
    }
}
