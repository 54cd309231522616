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

use nalgebra::Complex;

use super::Tracker;
use super::settings::HOPS;
use crate::lock_in::ModeFit;

/// Hops of estimates kept: two windows.
pub const PAST_HOPS: usize = 2 * HOPS;
/// A window's mode this far from the estimate, as a fraction of the tone spacing, is a jump
/// (a 3 Hz step of eq 35's first mode reads 2.4 Hz at a 4 Hz spacing; the second tracker's
/// windows through that step move by 0.17 Hz at most from one to the next).
pub const JUMP_FRACTION: f64 = 0.25;

/// A window whose response at the tones moved this much (relative, at either tone) from the
/// previous window's is changing: a mode in or near the band stepped. Steady windows on
/// eq 35 move by 0.02–0.2 %; the window after a 3 Hz step of its first mode by 1.2 % (both
/// trackers, the step one hop into the window), the next by 4.5 % in the first tracker's and
/// 2.5 % in the second's.
pub const CHANGING_WINDOW: f64 = 0.01;

/// A window's change is a step's only if it is this many times the tracker's usual change
/// (`change_floor`, an exponential mean): a tracker whose windows change steadily (a ramp, a
/// reference beside its band) is no neighbour's step.
pub const BURST_RATIO: f64 = 4.0;

/// Hops over which the usual change follows a change that persists (an exponential mean,
/// each hop's change counted at most [`BURST_RATIO`] times the mean).
pub const FLOOR_HOPS: f64 = 16.0;

impl Tracker {
    /// Notes how far the window's `response` at the tones moved from the previous window's
    /// (warm, not holding: a restart's own transient is no neighbour's step).
    pub(super) fn note_window_change(&mut self, response: Option<[(f64, Complex<f64>); 2]>) {
        let warm = self.bias_hz.is_finite() && !self.hold;
        self.window_change = match (self.prev_response, response) {
            (Some(p), Some(r)) if warm && (p[0].0 - r[0].0).abs() < 1e-9 => (0..2)
                .map(|i| (r[i].1 - p[i].1).norm() / p[i].1.norm())
                .filter(|d| d.is_finite())
                .fold(0.0, f64::max),
            _ => 0.0,
        };
        self.prev_response = response;
        let (change, floor) = (self.window_change, self.change_floor);
        self.burst = change > CHANGING_WINDOW && change > BURST_RATIO * floor;
        if change > 0.0 {
            self.change_floor = if floor.is_finite() {
                floor + (change.min(BURST_RATIO * floor) - floor) / FLOOR_HOPS
            } else {
                change
            };
        }
    }

    /// How far the last window's response at the tones moved from the previous window's
    /// (relative; 0 when not measured).
    pub fn window_change(&self) -> f64 {
        self.window_change
    }

    /// The last window's change if it is a burst (a step in or near the band: past
    /// [`CHANGING_WINDOW`] and [`BURST_RATIO`] times the usual change), else 0.
    pub fn window_burst(&self) -> f64 {
        if self.burst { self.window_change } else { 0.0 }
    }

    /// The hop just ended measured a step, not this mode (a neighbour's window changed more
    /// than this one's, or, sounding under a sine, its own window is in a burst): the hop's
    /// update is undone (the estimate and the drift line go
    /// back to where they were before the hop); the next hop measures again. Not while the
    /// tracker holds after a restart of its own (its window's change is then not measured)
    /// or followed a drift line before the hop (a ramp changes its windows steadily).
    pub fn undo_hop(&mut self) {
        let warm = self.bias_hz.is_finite() && self.before_hop_hz.is_finite();
        if !warm || self.hold || self.trend_before_hop.line().is_some() {
            return;
        }
        self.estimate_hz = self.before_hop_hz;
        self.past_hz[PAST_HOPS - 1] = self.before_hop_hz;
        self.trend = self.trend_before_hop;
    }

    /// Drops the drift line and the estimates it was fitted through.
    pub fn drop_trend(&mut self) {
        self.trend.clear();
    }

    /// Starts measuring again at `cycle` after the tones were off (the sounding under a
    /// sine), its amplitude scaled by `amplitude_scale`: the windows start afresh and the
    /// estimate holds until they agree; a drift line is dropped.
    pub fn resume(&mut self, cycle: u64, amplitude_scale: f64) {
        self.clock = cycle;
        self.amplitude *= amplitude_scale;
        self.trend.clear();
        self.past_hz = [f64::NAN; PAST_HOPS];
        if self.blocks > 0 {
            self.settling = true;
            self.restart_block();
        }
    }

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
