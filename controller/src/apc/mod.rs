//! Amplitude-phase control (APC) for periodic references, as commercial seismic
//! controllers do it: for each tone of a sine or multi-sine reference the controller
//! measures the table's response at that frequency and corrects the command until the
//! response equals the reference. It works after the notches, on whatever loop they leave,
//! from measurement only (no model of the plant).
//!
//! In the sine-phasor convention x(t) = Im(X e^{jωt}), each tone i has the desired
//! amplitude D_i (the reference's a e^{jφ}) and a command C_i, starting at D_i. An update
//! is a number of blocks, each a whole number of the tone's half periods (about
//! `block_s`; over a half period the image at −ω demodulates to a whole cycle of 2ω and
//! cancels): the command moves from the old to the new value over the first block (a
//! linear cross-fade: no step), then every block measures the tracking error at the tone,
//! e_b = (2j/N) Σ (a_r − a)_k e^{−jωt_k}.
//!
//! **The ring is fitted, not waited out.** A lightly damped mode near the tone rings after
//! every change of the command (eq 35's 39 Hz mode for 1/(ζω) = 0.12 s), and a block
//! measured inside that ring biases the correction. Once the command is constant, the error
//! phasor of a linear loop is its steady state plus the ring's decaying exponentials; with
//! one dominant ring the block phasors obey e_{b+1} = α + z e_b (first-order Prony, z the
//! ring's pole over one block), fitted by least squares over the update's blocks, and the
//! steady state is E_i = α / (1 − z). A fit that does not describe a decaying ring
//! (|z| ≥ `max_ring_pole`, or no transient to fit) uses the last block instead. With
//! `predict = false` the update waits `settle_s` and measures one block, as before.
//!
//! Then the response is Y_i = D_i − E_i (measured on the error, what a and a_r share — the
//! input filter's slow transient — cancels instead of leaking into a short block), the
//! loop's gain at the tone is T_i = Y_i / C_i, and
//!
//! C_i ← C_i + γ E_i / T_i,
//!
//! which for a linear loop leaves the error (1 − γ) of what it was after every update.
//! |C_i| is held within `max_correction` · |D_i|. No allocation per cycle.

use nalgebra::Complex;
use serde::{Deserialize, Serialize};

use crate::error::ControllerConfigError;
use crate::prony::steady_state;
use ladder::{Ladder, LevelLadder};

pub mod ladder;

type C = Complex<f64>;

/// Most measurement blocks per update.
pub const MAX_BLOCKS: usize = 16;

/// `[controller.apc]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ApcConfig {
    /// Correct periodic references (sine, multi-sine); off: the command is the reference.
    pub enabled: bool,
    /// γ, the share of the measured error corrected per update (0 < γ ≤ 1).
    pub gain: f64,
    /// Block length, s (rounded up to whole half periods of each tone).
    pub block_s: f64,
    /// The command of a tone stays within this factor of its reference amplitude.
    pub max_correction: f64,
    /// Updates start this long after the reference's fade-in ends, s.
    pub start_after_s: f64,
    /// Measured time per update after the cross-fade, s (rounded up to whole blocks, at
    /// least 3 and at most 16 with `predict`): with `predict` every block of it is fitted;
    /// without, the loop settles this long and one more block is measured (a lightly damped
    /// mode near the tone rings for a few of its 1/(ζω), 0.12 s for eq 35's first mode).
    pub settle_s: f64,
    /// Fit the ring after each new command and correct by its predicted steady state.
    pub predict: bool,
    /// A fitted ring pole per block at or above this magnitude is not trusted (0 < · < 1).
    pub max_ring_pole: f64,
    /// When a notch set switches while the updates run, scale each tone's command by the
    /// cascade's response at the tone before over after ([`Apc::notches_switched`]), so
    /// that the drive keeps its component at the tone instead of waiting for the updates.
    pub carry_over_notches: bool,
    /// Take the detector's tones out of the error the updates measure
    /// ([`crate::tone_canceller`]): a tone beside the reference's sounds through a short
    /// block as an error at the reference's tone.
    pub cancel_tones: bool,
}

impl Default for ApcConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            gain: 0.8,
            block_s: 0.025,
            max_correction: 20.0,
            start_after_s: 0.0,
            settle_s: 0.15,
            predict: true,
            max_ring_pole: 0.9,
            carry_over_notches: true,
            cancel_tones: true,
        }
    }
}

impl ApcConfig {
    /// Checks every field; errors name `controller.apc.…`.
    pub fn validate(&self) -> Result<(), ControllerConfigError> {
        use protocol::field::in_range;
        in_range("controller.apc.gain", self.gain, 1e-3, 1.0)?;
        in_range("controller.apc.block_s", self.block_s, 1e-3, 100.0)?;
        in_range(
            "controller.apc.max_correction",
            self.max_correction,
            1.0,
            1e4,
        )?;
        in_range("controller.apc.start_after_s", self.start_after_s, 0.0, 1e4)?;
        in_range("controller.apc.settle_s", self.settle_s, 0.0, 1e3)?;
        in_range(
            "controller.apc.max_ring_pole",
            self.max_ring_pole,
            0.01,
            0.999,
        )?;
        Ok(())
    }
}

/// One tone of the reference: frequency, Hz; amplitude, m/s²; phase, rad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tone {
    /// Frequency, Hz.
    pub f_hz: f64,
    /// Amplitude, m/s².
    pub amplitude_m_s2: f64,
    /// Phase at the reference's start, rad.
    pub phase_rad: f64,
}

#[derive(Debug, Clone)]
struct ToneState {
    w: f64,
    desired: C,
    command: C,
    previous: C,
    /// Samples per block.
    block: u64,
    /// Blocks per update: the cross-fade, then the measured ones.
    blocks: u64,
    /// Blocks measured (and fitted with `predict`): the last `measured` of `blocks`.
    measured: u64,
    acc: C,
    phasors: [C; MAX_BLOCKS],
    /// The first measured block of this update after the last missing cycle.
    clean_from: u64,
    updates: u64,
    predicted: u64,
    skipped: u64,
    /// The cycle its updates count their blocks from: the first update's, and after a
    /// ladder's ramp, one block before the ramp's end (the first block measured right after).
    origin: u64,
    /// Updates made at the ladder's current level.
    at_level: u64,
    /// The last update's measured error over the reference, |E_i| / |D_i|.
    last_error: f64,
}

/// The running APC of one periodic reference.
#[derive(Debug, Clone)]
pub struct Apc {
    cfg: ApcConfig,
    period_s: f64,
    start_cycle: u64,
    active_cycle: u64,
    /// The last cycle observed.
    last_cycle: Option<u64>,
    tones: Vec<ToneState>,
    ladder: Ladder,
}

impl Apc {
    /// APC for `tones` of a reference starting at `start_s`, faded in over `fade_s`.
    pub fn new(cfg: &ApcConfig, tones: &[Tone], start_s: f64, fade_s: f64, period_s: f64) -> Self {
        let start_cycle = (start_s / period_s).round() as u64;
        let active_cycle = ((start_s + fade_s + cfg.start_after_s) / period_s).round() as u64;
        let tones = tones
            .iter()
            .map(|t| {
                let half_periods = (cfg.block_s * 2.0 * t.f_hz).ceil().max(1.0);
                let block_s = half_periods / (2.0 * t.f_hz);
                let settle = (cfg.settle_s / block_s).ceil() as u64;
                let (blocks, measured) = if cfg.predict {
                    let m = settle.clamp(3, MAX_BLOCKS as u64);
                    (1 + m, m)
                } else {
                    (settle + 2, 1)
                };
                let desired = C::from_polar(t.amplitude_m_s2, t.phase_rad);
                ToneState {
                    w: core::f64::consts::TAU * t.f_hz,
                    desired,
                    command: desired,
                    previous: desired,
                    block: (block_s / period_s).round().max(1.0) as u64,
                    blocks,
                    measured,
                    acc: C::new(0.0, 0.0),
                    phasors: [C::new(0.0, 0.0); MAX_BLOCKS],
                    clean_from: 0,
                    updates: 0,
                    predicted: 0,
                    skipped: 0,
                    origin: active_cycle,
                    at_level: 0,
                    last_error: f64::INFINITY,
                }
            })
            .collect();
        Self {
            cfg: *cfg,
            period_s,
            start_cycle,
            active_cycle,
            last_cycle: None,
            tones,
            ladder: Ladder::new(&LevelLadder::none(), period_s),
        }
    }

    /// Starts on `ladder` ([`LevelLadder`]): the updates begin at its first level, and the
    /// first update of each tone corrects by the whole measured error (γ = 1: the command
    /// through the inverse of the response measured at that level).
    pub fn with_ladder(self, ladder: &LevelLadder) -> Self {
        Self {
            ladder: Ladder::new(ladder, self.period_s),
            ..self
        }
    }

    /// The level at cycle `k`, linear re the test level (1 without a ladder, and once the
    /// ladder's top is reached): the reference and the command are both scaled by it.
    #[inline]
    pub fn level(&self, k: u64) -> f64 {
        self.ladder.level(k)
    }

    /// The ladder's level now, dB re the test level.
    pub fn level_db(&self) -> f64 {
        20.0 * self.ladder.to.log10()
    }

    /// The cycle the test level was reached (None: still below it).
    pub fn full_level_cycle(&self) -> Option<u64> {
        self.ladder.full_cycle
    }

    /// Where the ladder got to (None without one: straight to the test level).
    pub fn ladder_report(&self) -> Option<ladder::LadderReport> {
        (self.ladder.levels.len() > 1).then(|| ladder::LadderReport {
            final_level_db: self.level_db(),
            test_level_at_s: self.full_level_cycle().map(|k| k as f64 * self.period_s),
        })
    }

    /// The corrected command at cycle `k` before the fade (`fade` ∈ [0, 1]), m/s².
    #[inline]
    pub fn command(&self, k: u64, fade: f64) -> f64 {
        if k < self.start_cycle {
            return 0.0;
        }
        let t = (k - self.start_cycle) as f64 * self.period_s;
        let mut r = 0.0;
        for s in &self.tones {
            let c = match self.phase(s, k) {
                Some((0, i)) => {
                    let u = i as f64 / s.block as f64;
                    s.previous + (s.command - s.previous) * u
                }
                _ => s.command,
            };
            r += (c * C::from_polar(1.0, s.w * t)).im;
        }
        fade * self.ladder.level(k) * r
    }

    /// (block within the update: 0 the ramp, the last the measurement; index within the
    /// block) of tone `s` at `k`; None before the updates start.
    fn phase(&self, s: &ToneState, k: u64) -> Option<(u64, u64)> {
        if k < self.active_cycle || k < s.origin {
            return None;
        }
        let n = k - s.origin;
        Some(((n / s.block) % s.blocks, n % s.block))
    }

    /// The tracking error a_r − a of cycle `k`, m/s²: accumulates and updates. A cycle
    /// that is skipped (a late controller jumps to the newest sample; the plant held the
    /// drive meanwhile) or not finite spoils the block it falls in and every block before
    /// it: the fit uses the blocks after it, in which the disturbance is one more decaying
    /// ring, and the update is skipped when fewer than three are left.
    #[inline]
    pub fn observe(&mut self, k: u64, error_m_s2: f64) {
        let gap = self.last_cycle.is_some_and(|l| k != l + 1);
        self.last_cycle = Some(k);
        if k < self.active_cycle {
            return;
        }
        let t = (k - self.start_cycle) as f64 * self.period_s;
        if gap || !error_m_s2.is_finite() {
            self.disturbed(k);
            if !error_m_s2.is_finite() {
                return;
            }
        }
        let ramp_end = self.ladder.ramp_start + self.ladder.ramp_len;
        if k == ramp_end {
            // The ramp is over: each tone whose cross-fade it outlasted measures from here
            // (block 1 of an update), instead of waiting for its old block boundaries.
            for s in &mut self.tones {
                if self.ladder.ramp_len > s.block {
                    s.origin = k - s.block;
                    s.previous = s.command;
                    s.clean_from = 0;
                    s.acc = C::new(0.0, 0.0);
                }
            }
        }
        let ramping = self.ladder.ramping(k);
        if ramping {
            // The level moves (or the ring of the first update decays): nothing up to here
            // is measured.
            self.disturbed(k);
        }
        let cfg = self.cfg;
        // The error at the test level: the level is constant over every measured block (a
        // step ramps within the block-0 cross-fade of the tone that made it; the other
        // tones drop the blocks it spans).
        let error_m_s2 = error_m_s2 / self.ladder.level(k);
        let ladder = self.ladder.levels.len() > 1;
        let (mut updated, mut first) = (false, false);
        for s in &mut self.tones {
            let n = k - s.origin;
            let (phase, i) = ((n / s.block) % s.blocks, n % s.block);
            if phase > 0 {
                // The cross-fade is over: a later block 0 whose update never came (its
                // last cycle skipped) holds the command instead of fading from the old one.
                s.previous = s.command;
            }
            let first_measured = s.blocks - s.measured;
            if phase < first_measured {
                continue;
            }
            s.acc += C::from_polar(error_m_s2, -s.w * t);
            if i + 1 < s.block {
                continue;
            }
            s.phasors[(phase - first_measured) as usize] =
                s.acc * C::new(0.0, 2.0 / s.block as f64);
            s.acc = C::new(0.0, 0.0);
            if phase + 1 == s.blocks {
                if ramping {
                    // An update inside a ramp: none (not a skip for missing cycles).
                    s.clean_from = 0;
                } else if s.update(&cfg, ladder) {
                    updated = true;
                    first |= ladder && s.updates == 1;
                }
            }
        }
        if first {
            self.ladder.wait(k + 1);
            return;
        }
        let converged = self
            .tones
            .iter()
            .all(|s| s.at_level > 0 && s.last_error <= self.ladder.tolerance);
        if updated && converged && self.ladder.step(k + 1) {
            for s in &mut self.tones {
                s.at_level = 0;
            }
        }
    }

    /// Cycle `k`'s response was disturbed by something outside the loop's model (a drive
    /// the plant held because it came late, a skipped cycle): the blocks of the current
    /// update up to and including `k`'s are not fitted.
    pub fn disturbed(&mut self, k: u64) {
        if k < self.active_cycle {
            return;
        }
        for s in &mut self.tones {
            let phase = (k.saturating_sub(s.origin) / s.block) % s.blocks;
            s.clean_from = (phase + 1).saturating_sub(s.blocks - s.measured);
            s.acc = C::new(0.0, 0.0);
        }
    }

    /// A notch set switched at cycle `k`: once the updates run, each tone's command (and
    /// the one it fades from) is multiplied by `ratio(f_hz)`, the cascade's response at the
    /// tone before over after the switch, within `max_correction`.
    ///
    /// Exact where the tone's drive is the command's feedforward through the notches (the
    /// loop's gain at the tone small: a notch near it); elsewhere it corrects the share of
    /// the drive that goes through the feedforward, and the updates the rest. A switch that
    /// changes the cascade at the tone by more than [`RESTART_RATIO`] restarts the update in
    /// progress: it measures from the switch on.
    pub fn notches_switched(&mut self, k: u64, ratio: impl Fn(f64) -> C) {
        if !self.cfg.carry_over_notches || k < self.active_cycle {
            return;
        }
        for s in &mut self.tones {
            let r = ratio(s.w / core::f64::consts::TAU);
            if !(r.re.is_finite() && r.im.is_finite()) {
                continue;
            }
            let limit = self.cfg.max_correction * s.desired.norm();
            let clamp = |c: C| {
                if c.norm() > limit {
                    c * (limit / c.norm())
                } else {
                    c
                }
            };
            s.command = clamp(s.command * r);
            s.previous = clamp(s.previous * r);
            // The update in progress restarts at the switch, from its cross-fade block (the
            // command is constant through it, and the switch's ring is not measured): its
            // blocks before the switch measured the loop with the old notches, and an update
            // fitted across the switch corrected by a wrong error. A 3 Hz step of eq 35's
            // first mode across the default bench's sine, followed by the reference probe,
            // went from 5.6 to 27 m/s² of error one update after the notch crossed the
            // sine; restarted, 5.2–5.8 m/s², what the step costs with the notch left alone.
            // (Restarted measuring at once, the drift across the sine made 8.0 m/s², against
            // 5.1 from the cross-fade block.)
            if (r - C::new(1.0, 0.0)).norm() > RESTART_RATIO {
                s.origin = k;
                s.previous = s.command;
                s.clean_from = 0;
                s.acc = C::new(0.0, 0.0);
            }
        }
    }

    /// Updates made so far (summed over the tones).
    pub fn updates(&self) -> u64 {
        self.tones.iter().map(|s| s.updates).sum()
    }

    /// Updates whose error came from a fitted ring's steady state (summed over the tones).
    pub fn predicted_updates(&self) -> u64 {
        self.tones.iter().map(|s| s.predicted).sum()
    }

    /// Updates skipped because missing cycles left fewer than five clean blocks (summed
    /// over the tones).
    pub fn skipped_updates(&self) -> u64 {
        self.tones.iter().map(|s| s.skipped).sum()
    }

    /// The command of each tone relative to its reference, C_i / D_i.
    pub fn corrections(&self) -> impl Iterator<Item = C> + '_ {
        self.tones.iter().map(|s| s.command / s.desired)
    }
}

/// A notch switch whose ratio at a tone differs from 1 by more than this restarts the
/// tone's update ([`Apc::notches_switched`]).
pub const RESTART_RATIO: f64 = 0.01;

impl ToneState {
    /// The update at the end of the measured blocks: E from the fit (or the last block),
    /// then C ← C + γ E C / (D − E), held within the correction limit; γ = 1 on the first
    /// update of a ladder's start. True if it updated.
    fn update(&mut self, cfg: &ApcConfig, ladder: bool) -> bool {
        let clean = core::mem::take(&mut self.clean_from) as usize;
        let e = &self.phasors[clean..self.measured as usize];
        // As many clean blocks as a second-order fit needs, or all of them when fewer are
        // measured: a first-order fit of two rings is biased.
        if e.len() < 5.min(self.measured as usize) {
            self.skipped += 1;
            return false;
        }
        let last = e[e.len() - 1];
        let (err, fitted, gain) = match cfg.predict {
            true => match steady_state(e, cfg.max_ring_pole) {
                Some(x) => (x, true, cfg.gain),
                None => {
                    // No trusted ring: the blocks have settled (within a quarter of the
                    // last one), or they hold something the fit cannot explain (noise
                    // from a late loop, another tone's leak), then the last block is
                    // biased by it and only half the usual share is corrected.
                    let spread = e.iter().map(|x| (x - last).norm()).fold(0.0, f64::max);
                    let settled = spread <= 0.25 * last.norm();
                    (last, false, if settled { cfg.gain } else { 0.5 * cfg.gain })
                }
            },
            false => (last, false, cfg.gain),
        };
        // The response at the tone, from the error: what else is in a and a_r alike (the
        // input filter's transient) cancels in a_r − a.
        let y = self.desired - err;
        if !(y.norm() > 1e-9 * self.desired.norm() && y.re.is_finite() && y.im.is_finite()) {
            return false;
        }
        let gain = if ladder && self.updates == 0 {
            1.0
        } else {
            gain
        };
        let next = self.command + err * self.command / y * gain;
        let limit = cfg.max_correction * self.desired.norm();
        // The next block cross-fades from this command to the new one.
        self.previous = self.command;
        self.command = if next.norm() > limit {
            next * (limit / next.norm())
        } else {
            next
        };
        self.updates += 1;
        self.predicted += u64::from(fitted);
        self.at_level += 1;
        self.last_error = err.norm() / self.desired.norm();
        true
    }
}

#[cfg(test)]
mod tests;
