//! The end of a hop: the window's estimate (eqs 30–32 and the peak fit), the hold after a
//! restart, the drift line, and the tones' and the amplitude's moves.

use super::measure::add_pair;
use super::settings::*;
use super::{ColdStart, Estimator, Tracker, TrackerSettings};
use crate::fir_lms::lambda_of_sums;
use crate::lock_in::fit_mode;

impl Tracker {
    /// Ends a hop: with a whole window (the last beat period), updates the estimate (unless
    /// held), and on a fresh window the amplitude and the peak's shape; moves the tones if
    /// the estimate left them. Returns true if the tones moved (a new plan is needed).
    ///
    /// The window slides by one hop (1/[`HOPS`] of a beat period), so a resonance that
    /// steps is seen one hop after the window holds the new response, not a block later;
    /// with the peak's shape known the vertex through the window's pair lands on the new
    /// peak wherever it is ([`crate::peak_fit::pair_vertex`]), and the tones follow once two windows agree.
    pub fn end_block(&mut self, s: &TrackerSettings) -> bool {
        self.before_hop_hz = self.estimate_hz();
        self.trend_before_hop = self.trend;
        self.window_change = 0.0;
        self.burst = false;
        let Some((w, fresh)) = self.close_hop() else {
            return false;
        };
        let n = w.lock.n.max(1) as f64;
        let block_lambda = lambda_of_sums(w.y_sxx, w.y_sxy);
        let drive_lambda = lambda_of_sums(w.u_sxx, w.u_sxy).unwrap_or(f64::NAN);
        let drive_ms = w.uu / n;
        let mean_lambda = match s.estimator {
            Estimator::BlockLs => block_lambda.unwrap_or(f64::NAN),
            Estimator::Lms => w.lambda_sum / n,
        };
        let (rms_in, rms_ref) = ((w.yy / n).sqrt(), (w.rr / n).sqrt());
        if self.blocks == 0 {
            return self.end_priming(rms_in, s);
        }
        if fresh {
            self.blocks += 1;
        }
        let held = rms_ref > s.reference_guard_m_s2 || !mean_lambda.is_finite();
        if held {
            if fresh {
                self.held_blocks += 1;
            }
            return false;
        }
        // Powers first, with the amplitude the window was measured at.
        let tones = self
            .tone_powers(mean_lambda, rms_in * rms_in, s.period_s)
            .zip(self.tone_powers(drive_lambda, drive_ms, s.period_s))
            .map(|(y, u)| {
                let ratio = |i: usize| y[i].1 / u[i].1 * s.weighting.power_correction(y[i].0);
                [(y[0].0, ratio(0)), (y[1].0, ratio(1))]
            });
        let (lo, hi) = self.band_hz();
        let (centre, spacing) = (self.centre_hz, self.spacing_hz);
        let near = |f: &f64| (lo..=hi).contains(f) && (f - centre).abs() <= 3.0 * spacing;
        let mut response = self.tone_response(&w, s);
        self.note_window_change(response);
        let mut mode = response.and_then(fit_mode);
        self.note_jump(mode);
        let changing = mode.is_some_and(|m| {
            self.hold || (m.peak_hz - self.estimate_hz).abs() > CHANGE_FRACTION * self.spacing_hz
        });
        if self.bias_hz.is_finite() && changing {
            // Warm, and the mode moved or the window restarted: the ring a step (or a move)
            // leaves at the mode leaks into the tones' sums; take it out with the mode as
            // last fitted, twice. (In a steady state there is no ring, and in a noisy loop
            // its model only adds noise.)
            for _ in 0..DECAY_PASSES {
                // Only a lightly damped mode rings long enough to matter; a broad one's ring
                // overlaps the tones and its model only adds noise.
                let Some(m) = mode.filter(|m| m.zeta <= DECAY_MAX_ZETA) else {
                    break;
                };
                let refined = self.tone_response_with_decay(&m, s);
                let Some(refit) = refined.and_then(fit_mode) else {
                    break;
                };
                (response, mode) = (refined, Some(refit));
            }
        }
        let pair = mode.map(|m| m.peak_hz).filter(near);
        if let Some(h) = response {
            add_pair(&mut self.cpoints, &mut self.cpoint_count, h);
        }
        if let Some(t) = tones {
            add_pair(&mut self.points, &mut self.point_count, t);
        }
        self.calibrate_bias(fresh, pair, (lo, hi));
        let calibrated = self.bias_hz.is_finite();
        let estimate = match (pair, tones) {
            // The mode through the window's complex response, less its calibrated bias.
            (Some(p), _) if calibrated => {
                // The powers' shape stays current for the fallback.
                self.update_shape(fresh);
                p - self.bias_hz
            }
            // From cold, where the lock-in leads (`cold_start`): the powers' shape stays
            // current for the fallback.
            (Some(p), Some(_)) if fresh && s.cold_start == ColdStart::LockIn => {
                self.update_shape(fresh);
                p
            }
            // Before the first calibration, and where the lock-in fails: eq 30's powers,
            // from fresh windows only.
            (_, Some(t)) if fresh => self.next_estimate(t, fresh),
            (Some(p), _) => p,
            _ => return false,
        }
        .clamp(lo, hi);
        self.judge(mode, estimate);
        self.recent_hz.rotate_left(1);
        self.recent_hz[STEADY_WINDOWS - 1] = estimate;
        let steady = if calibrated {
            let (lo, hi) = self
                .recent_hz
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                    (a.min(*v), b.max(*v))
                });
            self.recent_hz.iter().all(|v| v.is_finite())
                && hi - lo <= STEADY_FRACTION * self.spacing_hz
        } else {
            let prev = self.recent_hz[STEADY_WINDOWS - 2];
            (estimate - prev).abs() <= STEADY_FRACTION * self.spacing_hz
        };
        // After a restart the windows start in the transient it excites: the estimate from
        // before holds until they agree, or for one window's worth of hops at most (a broad
        // mode in a loop may not settle to the tolerance).
        self.held_windows += 1;
        self.hold &= !steady && self.held_windows <= HOPS as u64;
        // The tones move on two windows that agree (a move restarts the windows anyway).
        let prev = self.recent_hz[STEADY_WINDOWS - 2];
        let steady = (estimate - prev).abs() <= STEADY_FRACTION * self.spacing_hz;
        // A drift on a line: the accepted estimates of the last second (not the held ones).
        let now = self.now_s();
        // Where a line is dropped (a step), the estimate goes on from where the line had it.
        if let Some(f) = self.trend.at(now) {
            self.estimate_hz = f.clamp(lo, hi);
        }
        if calibrated {
            if !self.hold {
                self.trend.push(now, estimate);
            }
            self.trend
                .refit(now, TREND_RESIDUAL_FRACTION * self.spacing_hz);
        } else {
            self.trend.forget();
        }
        if !self.hold || self.extrapolating() {
            self.estimate_hz = self.trend.at(now).unwrap_or(estimate).clamp(lo, hi);
        }
        self.remember_estimate();
        let offset = self.estimate_hz - self.centre_hz;
        let moved = if calibrated {
            // The tones follow once two windows agree, as far as two spacings: the lock-in's
            // estimate holds far from them.
            steady && offset.abs() > MOVE_FRACTION * self.spacing_hz
        } else {
            // Cold: every fresh window moves them, by δ/2 at least until there are two
            // positions (the calibration needs them), by a spacing at most.
            fresh && (self.point_count < 4 || offset.abs() > 0.1 * self.spacing_hz)
        };
        if moved {
            let (min_step, max_step) = match (calibrated, self.point_count < 4) {
                (true, _) => (0.0, 2.0 * self.spacing_hz),
                (false, true) => (0.25 * self.spacing_hz, self.spacing_hz),
                (false, false) => (0.0, self.spacing_hz),
            };
            self.centre_hz += offset.signum() * offset.abs().max(min_step).min(max_step);
            self.retune(s);
        }
        // The amplitude changes with a move or in a steady fresh window (a change restarts
        // the window: not while a jump is under way); cold, with every fresh window.
        let amplitude_changed =
            (moved || (fresh && (steady || !calibrated))) && self.adjust_amplitude(rms_in, s);
        if moved || amplitude_changed {
            self.settling = true;
            self.restart_block();
        }
        moved || amplitude_changed
    }
}
