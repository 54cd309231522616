//! A tracker as a scout's instrument: windows measured at fixed tones for the plant's
//! response at them, without estimating or moving.

use nalgebra::Complex;

use super::Tracker;
use super::settings::TrackerSettings;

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
            return ScanHop {
                response: None,
                replan: self.end_priming(rms_in, s),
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

    /// Time since the tracker started, s.
    pub fn elapsed_s(&self) -> f64 {
        self.now_s()
    }

    /// True once the two-point fit's bias is calibrated (from cold, at the first moves).
    pub fn calibrated(&self) -> bool {
        self.bias_hz.is_finite()
    }
}
