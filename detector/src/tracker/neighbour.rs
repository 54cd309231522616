//! A neighbour's step is no measurement of this mode.
//!
//! When one mode steps (a crack), the plant's state is carried over to the new mode and the
//! step's transient rings in every band: through the cascade and the band-pass the other
//! trackers' windows that hold it read their own mode moved. On eq 35, reference off, a
//! 3 Hz step of the first mode took the second estimate 66.42 → 65.93 Hz over four hops
//! (its truth moved 0.04 Hz), a drift line was fitted through that dip, and extrapolated it
//! took the estimate to 65.14 Hz for 1.5 s.
//!
//! The tracker whose mode stepped sees a jump (its window's mode lands more than
//! [`JUMP_FRACTION`] of a spacing from its estimate, warm and not holding); the detector
//! then tells every other tracker ([`Tracker::neighbour_jumped`]): its estimate goes back to
//! where it was [`PAST_HOPS`] hops ago (two windows: the jump is seen at the latest one
//! window after the step), its drift line and the estimates it was fitted through are dropped (a step is no ramp), and it settles and
//! holds as after a move of its own tones, until windows wholly after the step agree.

use super::Tracker;
use super::settings::HOPS;
use crate::lock_in::ModeFit;

/// Hops of estimates kept: two windows.
pub const PAST_HOPS: usize = 2 * HOPS;
/// A window's mode this far from the estimate, as a fraction of the tone spacing, is a jump
/// (a 3 Hz step of eq 35's first mode reads 2.4 Hz at a 4 Hz spacing; the second tracker's
/// windows through that step move by 0.17 Hz at most from one to the next).
pub const JUMP_FRACTION: f64 = 0.25;

impl Tracker {
    /// Notes whether the window's `mode` jumped from the estimate (warm, not holding after a
    /// restart, not on a drift line).
    pub(super) fn note_jump(&mut self, mode: Option<ModeFit>) {
        self.jumped |= self.bias_hz.is_finite()
            && !self.hold
            && !self.extrapolating()
            && mode.is_some_and(|m| {
                (m.peak_hz - self.estimate_hz).abs() > JUMP_FRACTION * self.spacing_hz
            });
    }

    /// Keeps the estimate after a hop, for [`Self::neighbour_jumped`].
    pub(super) fn remember_estimate(&mut self) {
        self.past_hz.rotate_left(1);
        self.past_hz[PAST_HOPS - 1] = self.estimate_hz;
    }

    /// Whether a window jumped since the last call.
    pub fn take_jump(&mut self) -> bool {
        core::mem::take(&mut self.jumped)
    }

    /// Another tracker's mode jumped: the windows that hold its step measured its transient,
    /// not this mode. The estimate goes back two windows, the drift line is dropped, and the
    /// tracker settles and holds until fresh windows agree (cold, nothing is undone).
    pub fn neighbour_jumped(&mut self) {
        if !self.bias_hz.is_finite() {
            return;
        }
        if let Some(before) = self.past_hz.iter().copied().find(|f| f.is_finite()) {
            self.estimate_hz = before;
        }
        self.trend.clear();
        self.past_hz = [f64::NAN; PAST_HOPS];
        self.start_settling();
    }
}
