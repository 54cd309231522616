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
        }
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
        fade * r
    }

    /// (block within the update: 0 the ramp, the last the measurement; index within the
    /// block) of tone `s` at `k`; None before the updates start.
    fn phase(&self, s: &ToneState, k: u64) -> Option<(u64, u64)> {
        if k < self.active_cycle {
            return None;
        }
        let n = k - self.active_cycle;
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
        let n = k - self.active_cycle;
        if gap || !error_m_s2.is_finite() {
            self.disturbed(k);
            if !error_m_s2.is_finite() {
                return;
            }
        }
        let cfg = self.cfg;
        for s in &mut self.tones {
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
                s.update(&cfg);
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
        let n = k - self.active_cycle;
        for s in &mut self.tones {
            let phase = (n / s.block) % s.blocks;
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
    /// the drive that goes through the feedforward, and the updates the rest.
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

impl ToneState {
    /// The update at the end of the measured blocks: E from the fit (or the last block),
    /// then C ← C + γ E C / (D − E), held within the correction limit.
    fn update(&mut self, cfg: &ApcConfig) {
        let clean = core::mem::take(&mut self.clean_from) as usize;
        let e = &self.phasors[clean..self.measured as usize];
        // As many clean blocks as a second-order fit needs, or all of them when fewer are
        // measured: a first-order fit of two rings is biased.
        if e.len() < 5.min(self.measured as usize) {
            self.skipped += 1;
            return;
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
            return;
        }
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
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A loop whose gain and phase at the tone are known in closed form: a first-order lag
    /// y_k = p y_{k−1} + (1 − p) u_{k−D} (a pole and a D-sample delay), with
    /// G(e^{jωT}) = (1 − p) e^{−jωDT} / (1 − p e^{−jωT}). APC must find 1/G and make the
    /// response the reference.
    #[test]
    fn converges_on_a_loop_with_a_known_gain_and_phase() {
        let t = 1e-4;
        let (p, delay) = (0.98, 30usize);
        let tone = Tone {
            f_hz: 40.0,
            amplitude_m_s2: 3.0,
            phase_rad: 0.3,
        };
        let mut apc = Apc::new(&ApcConfig::default(), &[tone], 0.0, 0.0, t);
        let w = std::f64::consts::TAU * 40.0;
        let g =
            C::from_polar(1.0 - p, -w * delay as f64 * t) / (1.0 - p * C::from_polar(1.0, -w * t));
        let mut u = vec![0.0; delay + 1];
        let mut y = 0.0;
        let mut err_last_s: f64 = 0.0;
        for k in 0..(5.0 / t) as u64 {
            u.rotate_right(1);
            u[0] = apc.command(k, 1.0);
            y = p * y + (1.0 - p) * u[delay];
            let tk = k as f64 * t;
            apc.observe(k, 3.0 * (w * tk + 0.3).sin() - y);
            if tk > 4.0 {
                err_last_s = err_last_s.max((y - 3.0 * (w * tk + 0.3).sin()).abs());
            }
        }
        let corr = apc.corrections().next().unwrap();
        assert!(
            (corr - g.inv()).norm() < 1e-3 * g.inv().norm(),
            "{corr} vs {}",
            g.inv()
        );
        assert!(err_last_s < 3e-3, "{err_last_s}");
    }

    #[test]
    fn the_command_is_the_reference_before_the_first_update_and_never_steps() {
        let t = 1e-4;
        let tone = Tone {
            f_hz: 10.0,
            amplitude_m_s2: 1.0,
            phase_rad: 0.0,
        };
        let mut apc = Apc::new(&ApcConfig::default(), &[tone], 0.5, 0.0, t);
        assert_eq!(apc.command(100, 1.0), 0.0);
        let k = 5000 + 500;
        let want = (std::f64::consts::TAU * 10.0 * 0.05).sin();
        assert!((apc.command(k, 1.0) - want).abs() < 1e-12);
        // A response at half the amplitude: the command grows, continuously.
        let mut last = apc.command(0, 1.0);
        let mut worst: f64 = 0.0;
        for k in 0..40_000u64 {
            let c = apc.command(k, 1.0);
            let r = (std::f64::consts::TAU * 10.0 * (k as f64 * t - 0.5)).sin();
            apc.observe(k, r - 0.5 * c);
            worst = worst.max((c - last).abs());
            last = c;
        }
        // A 10 Hz sine of amplitude up to 2 moves at most 2·ω·T per sample.
        assert!(
            worst < 2.0 * std::f64::consts::TAU * 10.0 * t * 1.05,
            "{worst}"
        );
        let corr = apc.corrections().next().unwrap();
        assert!((corr.norm() - 2.0).abs() < 0.01, "{corr}");
    }

    /// A mode 1 Hz below the tone (39 Hz, ζ = 0.035, 1/(ζω) = 0.12 s: eq 35's first mode),
    /// as a digital resonator of unit DC gain, y_k = 2r cos θ y_{k−1} − r² y_{k−2} + b₀ u_k,
    /// whose response at the tone is the closed form
    /// G = b₀ / (1 − 2r cos θ e^{−jωT} + r² e^{−2jωT}). Returns the largest error over the
    /// second after `after_updates_s` of updates and the final correction against 1/G.
    fn beside_a_mode(cfg: &ApcConfig, after_updates_s: f64) -> (f64, f64) {
        beside_a_mode_skipping(cfg, after_updates_s, |_| false).0
    }

    /// As `beside_a_mode`, but the controller skips the cycles `skip` names: the plant
    /// holds the last drive, and APC sees neither the command nor the error of those
    /// cycles. Also returns the updates skipped and the largest step of the command.
    fn beside_a_mode_skipping(
        cfg: &ApcConfig,
        after_updates_s: f64,
        mut skip: impl FnMut(u64) -> bool,
    ) -> ((f64, f64), u64, f64) {
        let t = 1.0 / 2000.0;
        let (f_mode, zeta) = (39.0, 0.035);
        let wn = std::f64::consts::TAU * f_mode;
        let r = (-zeta * wn * t).exp();
        let th = wn * (1.0 - zeta * zeta).sqrt() * t;
        let b0 = 1.0 - 2.0 * r * th.cos() + r * r;
        let w = std::f64::consts::TAU * 40.0;
        let zi = C::from_polar(1.0, -w * t);
        // The error at k sees the response to the drives before k: one cycle of delay.
        let g = b0 * zi / (1.0 - 2.0 * r * th.cos() * zi + r * r * zi * zi);
        let tone = Tone {
            f_hz: 40.0,
            amplitude_m_s2: 3.0,
            phase_rad: 0.0,
        };
        let mut apc = Apc::new(cfg, &[tone], 0.0, 0.0, t);
        let (mut y1, mut y2, mut u) = (0.0, 0.0, 0.0);
        let (mut worst, mut step): (f64, f64) = (0.0, 0.0);
        let end = after_updates_s + 1.0;
        for k in 0..(end / t) as u64 {
            let tk = k as f64 * t;
            // The error seen at k is that of the response to the drives before k.
            let e = 3.0 * (w * tk).sin() - y1;
            if !skip(k) {
                let next = apc.command(k, 1.0);
                step = step.max((next - u).abs());
                u = next;
                apc.observe(k, e);
            }
            if tk >= after_updates_s {
                worst = worst.max(e.abs());
            }
            let y = 2.0 * r * th.cos() * y1 - r * r * y2 + b0 * u;
            (y2, y1) = (y1, y);
        }
        let corr = apc.corrections().next().unwrap();
        let rel = (corr - g.inv()).norm() / g.inv().norm();
        ((worst, rel), apc.skipped_updates(), step)
    }

    #[test]
    fn the_ring_of_a_mode_beside_the_tone_is_fitted_not_waited_out() {
        let fitted = ApcConfig::default();
        let waited = ApcConfig {
            predict: false,
            settle_s: 0.2,
            block_s: 0.05,
            ..fitted
        };
        let (fit_1s, fit_corr) = beside_a_mode(&fitted, 1.0);
        let (wait_1s, _) = beside_a_mode(&waited, 1.0);
        let (_, wait_corr) = beside_a_mode(&waited, 4.0);
        eprintln!(
            "1 s of updates beside a 39 Hz mode: max error {fit_1s:.4} (fitted) vs {wait_1s:.4} m/s2 (waited)"
        );
        // The paper's 0.1 m/s² on a 3 m/s² tone where |G| = 11.3 and ∠G = −119° at 40 Hz.
        assert!(fit_1s < 0.1, "{fit_1s}");
        assert!(fit_1s < 0.5 * wait_1s, "{fit_1s} vs {wait_1s}");
        // Both end at the closed form's 1/G.
        assert!(
            fit_corr < 1e-3 && wait_corr < 1e-2,
            "{fit_corr} {wait_corr}"
        );
    }

    #[test]
    fn skipped_cycles_skip_the_update_they_fall_in_and_never_step_the_command() {
        // 0.2 % of cycles start a run of 0–6 more skipped cycles (a late controller; the plant holds
        // the drive), as `tests/late_controller.rs` does to the whole process set.
        let mut x: u64 = 0x2545_f491_4f6c_dd1d;
        let mut left = 0u64;
        let skip = move |_k: u64| {
            if left > 0 {
                left -= 1;
                return true;
            }
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            if x.is_multiple_of(500) {
                left = x % 7;
                return true;
            }
            false
        };
        let cfg = ApcConfig::default();
        let ((worst, rel), skipped, step) = beside_a_mode_skipping(&cfg, 3.0, skip);
        eprintln!(
            "skipping: max error {worst:.4} m/s2 after 3 s, correction off 1/G by {rel:.2e}, {skipped} updates skipped, largest command step {step:.3}"
        );
        assert!(skipped > 0);
        // The held drives ring the mode (a held 40 Hz drive is a step of up to ωT·|C|):
        // the error left is theirs, not a wrong correction's.
        assert!(rel < 0.01, "{rel}");
        // A 40 Hz command of amplitude |C| ≤ 3 (the reference, before APC has corrected it
        // to 3/|G|) moves at most ωT·|C| per cycle; across a skip of up to 7 cycles, 8
        // times that: the command follows its sine through a skip and never jumps.
        let wt = std::f64::consts::TAU * 40.0 / 2000.0;
        assert!(step < 8.0 * wt * 3.0 * 1.05, "{step}");
        assert!(worst < 0.1, "{worst}");
    }
}
