//! A tracker as a scout's instrument: windows measured at fixed tones for the mode they
//! show, without estimating or moving; and the hand-over of a scout's tracker to a mode
//! it found, and the count of windows in which a tracked mode is missing.

use nalgebra::Complex;

use super::Tracker;
use super::settings::{FADED_ZETA, ModeConfig, TrackerSettings};
use crate::lock_in::ModeFit;

/// What one hop of a scouting tracker gave.
#[derive(Debug, Clone, Copy, Default)]
pub struct ScanHop {
    /// The plant's complex response at the two tones (Hz, H) over the window, if it is
    /// whole and unguarded.
    pub response: Option<[(f64, Complex<f64>); 2]>,
    /// The amplitude changed: a new plan is needed.
    pub replan: bool,
}

impl Tracker {
    /// The tracker as a scout's instrument: a change of its cascade (a tracker's tones
    /// moved) does not restart its window. The wide cascade notches settle within ~15 ms
    /// (1/(ξω) at ξ 0.3, 35 Hz), and a scout's tones, which do not move, leave the plant in
    /// its steady state; restarting instead left a scout blind for 0.4 s each time a
    /// tracker moved, which after a mode appears is most of the time.
    pub fn scout(mut self) -> Self {
        self.settle_on_cascade = false;
        self
    }

    /// Closes the hop [`Self::step`] reported complete, at tones that do not move: the
    /// complex response at them through the window (none while the reference's RMS in the
    /// band exceeds the guard), and the amplitude kept at its target on fresh windows.
    pub fn scan_hop(&mut self, s: &TrackerSettings) -> ScanHop {
        let Some((w, fresh)) = self.close_hop() else {
            return ScanHop::default();
        };
        let n = w.lock.n.max(1) as f64;
        let (rms_in, rms_ref) = ((w.yy / n).sqrt(), (w.rr / n).sqrt());
        if self.blocks == 0 {
            // The priming block only sets the amplitude.
            self.blocks = 1;
            self.restart_block();
            let replan = self.adjust_amplitude(rms_in, s);
            self.settling |= replan;
            return ScanHop {
                response: None,
                replan,
            };
        }
        if fresh {
            self.blocks += 1;
        }
        let response = (rms_ref <= s.reference_guard_m_s2)
            .then(|| self.tone_response(&w, s))
            .flatten();
        let replan = fresh && self.adjust_amplitude(rms_in, s);
        if replan {
            self.settling = true;
            self.restart_block();
        }
        ScanHop { response, replan }
    }

    /// Hands this (scouting) tracker to a mode found at `estimate_hz`, searched within
    /// `band`: from here it tracks, from cold, with the lock-in's fit leading (that is what
    /// found the mode). Its next window settles first (its tones change slot in the plan).
    pub fn adopt(&mut self, band: ModeConfig, estimate_hz: f64) {
        self.mode = band;
        self.estimate_hz = estimate_hz;
        self.lead_lock_in = true;
        self.settle_on_cascade = true;
        self.faint_windows = 0;
        self.trend.forget();
        self.start_settling();
    }

    /// Time since the tracker started, s.
    pub fn elapsed_s(&self) -> f64 {
        self.now_s()
    }

    /// True once the two-point fit's bias is calibrated (from cold, at the first moves).
    pub fn calibrated(&self) -> bool {
        self.bias_hz.is_finite()
    }

    /// Fresh windows in a row whose two-point fit shows no mode near the estimate: none
    /// fits, or it is damped more than [`FADED_ZETA`], or it peaks more than a spacing away.
    pub fn faint_windows(&self) -> u32 {
        self.faint_windows
    }

    pub(super) fn note_presence(&mut self, mode: Option<&ModeFit>) {
        let present = mode.is_some_and(|m| {
            m.zeta <= FADED_ZETA && (m.peak_hz - self.estimate_hz).abs() <= self.spacing_hz
        });
        self.faint_windows = if present {
            0
        } else {
            self.faint_windows.saturating_add(1)
        };
    }
}
