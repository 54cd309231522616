//! The detector's side of [`crate::reference_probe`]: once the tones are off, the mode
//! nearest a steady sine reference follows the plant's response at it, and its notch with
//! it, at a pace and in a place that spare the sine test.
//!
//! Each window (every hop, 50 ms) reads the mode's peak through [`moved_mode`]. While the
//! loop rings (after the step itself, APC's corrections, a new set) a window reads it
//! within about ±1 Hz; so the estimate moves on
//! - a fine move: three steady windows ([`crate::reference_probe::STEADY_TOL`]) within
//!   [`AGREE_HZ`], or five windows within [`DRIFT_AGREE_HZ`] (a drift moves G by more than
//!   the steady tolerance between windows; a transient seldom reads five alike);
//! - a jump: the median of five windows within [`JUMP_SPREAD_HZ`] of each other, farther
//!   than [`JUMP_HZ`] from where the estimate is going.
//!
//! The notch then goes there at most [`SLEW_HZ_PER_HOP`] a hop, keeps [`SINE_CLEARANCE_HZ`]
//! from the sine, and crosses the sine in one move.

use protocol::MAX_NOTCHES;

use super::{Detector, DetectorOutput};
use crate::lock_in::{ModeFit, ModeModel, unit_factor};
use crate::weighting::Weighting;
use nalgebra::Complex;

use crate::reference_probe::{FREQ_TOL_HZ, ReferenceProbe, Window, moved_mode};

/// A fine move only by more than this, Hz (a steady window's spread is ~0.02 Hz).
pub const FOLLOW_MIN_HZ: f64 = 0.1;
/// A fine move: the last [`FINE_WINDOWS`] steady windows within this, Hz.
pub const AGREE_HZ: f64 = 0.15;
/// Steady windows that agree for a fine move.
pub const FINE_WINDOWS: usize = 3;
/// A fine move: or the last [`WINDOWS`] windows within this, steady or not, Hz.
pub const DRIFT_AGREE_HZ: f64 = 0.3;
/// Windows whose median makes a jump.
pub const WINDOWS: usize = 5;
/// A jump: the median farther than this from the target, Hz.
pub const JUMP_HZ: f64 = 0.5;
/// A jump: its windows within this of each other, Hz (measured over six step times, a
/// 3 Hz step up across the sine: 3 Hz let transient windows jump the notch onto the sine,
/// 49 m/s² of error and a trip; 1 Hz, 5.3–6.0 m/s², as without the probe).
pub const JUMP_SPREAD_HZ: f64 = 1.0;
/// The followed estimate (and its notch) moves at most this per hop, Hz: the loop at the
/// sine changes with the notch, and APC follows a gradual change with less error (3 Hz
/// step down: 2.9–6.7 m/s² of error, against 5.5–7.5 in one move).
pub const SLEW_HZ_PER_HOP: f64 = 0.5;
/// The followed notch stays this far from the sine, on its side until the mode is as far
/// on the other, Hz: a notch on the sine makes APC raise the command through it, and the
/// loop overshoots once it leaves (a drift across the sine followed closely: 12.5 m/s² of
/// error against a 3 m/s² sine; flip-flopping across it, 4.9 m/s²).
pub const SINE_CLEARANCE_HZ: f64 = 1.0;

/// A window that reads the mode within this of the model's pole pair, when the follow
/// begins, says the model was off, not the mode, Hz.
pub const MODEL_TOL_HZ: f64 = 0.3;

/// The mode the probe follows: tracker `tracker`, whose pole pair was `base` when the
/// response at the sine was `g0`.
#[derive(Debug, Clone, Copy)]
struct Following {
    /// Index of the tracker.
    tracker: usize,
    /// The sine's frequency, Hz.
    f_hz: f64,
    /// The response at it when followed from, acceleration over drive.
    g0: Complex<f64>,
    /// The mode then.
    base: ModeFit,
    /// The tracker's estimate less the fit's peak then, Hz (its calibrated bias).
    offset_hz: f64,
    /// `g0` was measured, or checked against the first steady window: until then it is
    /// the model's prediction ([`Follower::confirm`]).
    confirmed: bool,
}

/// The probe and what it follows.
#[derive(Debug, Clone)]
pub(super) struct Follower {
    pub(super) probe: ReferenceProbe,
    following: Option<Following>,
    /// Where the followed estimate is going, Hz.
    target_hz: Option<f64>,
    /// The mode's peak through the last windows, Hz, newest last (NaN: none read).
    recent_hz: [f64; WINDOWS],
    /// Each tracker's plant model as last known, in its tones' units: their fit, then its
    /// pole pair where the probe moved it (None: not yet taken).
    modes: [Option<ModeModel>; MAX_NOTCHES],
}

impl Follower {
    pub(super) fn new(period_s: f64) -> Self {
        Self {
            probe: ReferenceProbe::new(period_s),
            following: None,
            target_hz: None,
            recent_hz: [f64::NAN; WINDOWS],
            modes: [None; MAX_NOTCHES],
        }
    }

    /// The mode followed now: (tracker, sine Hz).
    pub(super) fn following(&self) -> Option<(usize, f64)> {
        self.following.map(|f| (f.tracker, f.f_hz))
    }

    /// The first steady window after the follow began from the model: one that reads the
    /// mode within [`MODEL_TOL_HZ`] of the model's pole pair says the model's prediction of
    /// the response at the sine was off by its own error, and the window becomes the
    /// baseline (the model's c with it); one that reads it farther says it moved before
    /// the probe settled, and the model stays the baseline, so the move is followed.
    fn confirm(&mut self, follow: &mut Following, w: &Window, weighting: &Weighting) {
        let read = moved_mode(&follow.base, follow.g0, w.g, follow.f_hz);
        follow.confirmed = true;
        if read.is_some_and(|m| (m.peak_hz - follow.base.peak_hz).abs() <= MODEL_TOL_HZ) {
            follow.g0 = w.g;
            if let Some(model) = self.modes[follow.tracker].as_mut() {
                model.c =
                    w.g * weighting.ideal(follow.f_hz) * unit_factor(&model.mode, follow.f_hz);
            }
        }
    }

    /// Reads window `w` through the followed mode and returns where the estimate, now at
    /// `estimate_hz`, should go (None: stay).
    fn target(&mut self, follow: &Following, w: &Window, estimate_hz: f64) -> Option<f64> {
        let moved = moved_mode(&follow.base, follow.g0, w.g, follow.f_hz);
        let f = moved.map_or(f64::NAN, |m| m.peak_hz + follow.offset_hz);
        if moved.is_some() {
            self.probe.set_mode(moved.as_ref());
        }
        self.recent_hz.rotate_left(1);
        self.recent_hz[WINDOWS - 1] = f;
        let spread = |v: &[f64]| {
            let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            hi - lo
        };
        let all_read = self.recent_hz.iter().all(|f| f.is_finite());
        let target = self.target_hz.unwrap_or(estimate_hz);
        let fine = &self.recent_hz[WINDOWS - FINE_WINDOWS..];
        let median = |v: [f64; WINDOWS]| {
            let mut sorted = v;
            sorted.sort_by(f64::total_cmp);
            sorted[WINDOWS / 2]
        };
        // Three steady windows that agree: the newest; five that agree while the loop
        // rings: their median, and only a move larger than their spread (the windows of a
        // ringing loop scatter by that much: taking the newest moved the notch 0.4 Hz for
        // nothing beside the sine, and the switch cost 23 m/s² of error).
        let steady_move =
            w.steady && fine.iter().all(|f| f.is_finite()) && spread(fine) <= AGREE_HZ;
        let ringing = all_read && spread(&self.recent_hz) <= DRIFT_AGREE_HZ;
        let fine_move = if steady_move {
            Some((f, FOLLOW_MIN_HZ))
        } else if ringing {
            Some((median(self.recent_hz), DRIFT_AGREE_HZ))
        } else {
            None
        };
        if let Some((f, min_hz)) = fine_move
            && (f - target).abs() > min_hz
        {
            if let (Some(model), Some(mode)) = (self.modes[follow.tracker].as_mut(), moved) {
                model.mode = mode;
            }
            self.target_hz = Some(f);
        } else if all_read && spread(&self.recent_hz) <= JUMP_SPREAD_HZ {
            let median = median(self.recent_hz);
            if (median - target).abs() > JUMP_HZ {
                self.target_hz = Some(median);
            }
        }
        // The clearance, on the estimate's side of the sine until the target is clear of
        // it on the other (no flip-flop across it while the mode crosses).
        let side = (estimate_hz - follow.f_hz).signum();
        self.target_hz.map(|f| {
            if (f - follow.f_hz).abs() >= SINE_CLEARANCE_HZ {
                f
            } else {
                follow.f_hz + SINE_CLEARANCE_HZ * side
            }
        })
    }
}

impl Detector {
    /// A probe hop ended: a window's response at the sine moves the nearest tracker's
    /// estimate, and its notch follows.
    #[cold]
    #[inline(never)]
    pub(super) fn follow_reference(&mut self, cycle: u64) -> DetectorOutput {
        let Some(fw) = self.follower.as_mut() else {
            return DetectorOutput::default();
        };
        let window = fw.probe.end_hop();
        let Some(f_r) = fw.probe.locked_hz() else {
            fw.following = None;
            return DetectorOutput::default();
        };
        if fw
            .following
            .is_some_and(|f| (f.f_hz - f_r).abs() > FREQ_TOL_HZ)
        {
            fw.following = None;
        }
        let Some(w) = window else {
            return DetectorOutput::default();
        };
        let Some(mut follow) = fw.following else {
            // The tracker nearest the sine whose band holds it, from its plant model as last
            // known: the response the model predicts at the sine is the baseline, so a move
            // made before the probe settled is still a move ([`Follower::confirm`]).
            let nearest = self
                .trackers
                .iter()
                .enumerate()
                .filter(|(_, t)| t.in_band(f_r) && t.finding() != crate::tracker::Finding::Nothing)
                .min_by(|a, b| {
                    let d = |t: &crate::tracker::Tracker| (t.estimate_hz() - f_r).abs();
                    d(a.1).total_cmp(&d(b.1))
                });
            if let Some((i, t)) = nearest
                && let Some(model) = fw.modes[i].or_else(|| t.mode_model())
            {
                fw.modes[i] = Some(model);
                fw.probe.set_mode(Some(&model.mode));
                fw.recent_hz = [f64::NAN; WINDOWS];
                fw.target_hz = None;
                fw.following = Some(Following {
                    tracker: i,
                    f_hz: f_r,
                    g0: model.response(f_r) / self.settings.weighting.ideal(f_r),
                    base: model.mode,
                    offset_hz: t.estimate_hz() - model.mode.peak_hz,
                    confirmed: false,
                });
            }
            return DetectorOutput::default();
        };
        if !follow.confirmed && w.steady {
            fw.confirm(&mut follow, &w, &self.settings.weighting);
            fw.following = Some(follow);
        }
        let t = &mut self.trackers[follow.tracker];
        let estimate = t.estimate_hz();
        let Some(target) = fw.target(&follow, &w, estimate).filter(|f| t.in_band(*f)) else {
            return DetectorOutput::default();
        };
        if (target - estimate).abs() < 1e-9 {
            return DetectorOutput::default();
        }
        // Across the sine in one move: a notch that slews over it sits on the sine for a
        // while, APC raises the command through it, and the loop overshoots once it leaves.
        let crosses = (estimate - f_r) * (target - f_r) < 0.0;
        let slew = if crosses {
            f64::INFINITY
        } else {
            SLEW_HZ_PER_HOP
        };
        t.follow(estimate + (target - estimate).clamp(-slew, slew));
        DetectorOutput {
            notch_set: self.publish(cycle),
            plan: None,
        }
    }
}
