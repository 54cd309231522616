//! Amplitude-phase control (APC) for periodic references, as commercial seismic
//! controllers do it: for each tone of a sine or multi-sine reference the controller
//! measures the table's response at that frequency and corrects the command until the
//! response equals the reference. It works after the notches, on whatever loop they leave,
//! from measurement only (no model of the plant).
//!
//! In the sine-phasor convention x(t) = Im(X e^{jωt}), each tone i has the desired
//! amplitude D_i (the reference's a e^{jφ}) and a command C_i, starting at D_i. Per tone, in
//! blocks of a whole number of its periods (about `block_s`): the command moves from the
//! old to the new value over one block (a linear cross-fade: no step), the loop settles for
//! `settle_s`, and one block measures the tracking error at the tone,
//! E_i = (2j/N) Σ (a_r − a)_k e^{−jωt_k}, so the response is Y_i = D_i − E_i (measured on
//! the error, what a and a_r share — the input filter's slow transient — cancels instead of
//! leaking into a short block). Then, with the loop's gain at the tone read as T_i = Y_i / C_i,
//!
//! C_i ← C_i + γ E_i / T_i,
//!
//! which for a linear loop leaves the error (1 − γ) of what it was after every update.
//! |C_i| is held within `max_correction` · |D_i|. No allocation per cycle.

use nalgebra::Complex;
use serde::{Deserialize, Serialize};

use crate::error::ControllerConfigError;

type C = Complex<f64>;

/// `[controller.apc]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ApcConfig {
    /// Correct periodic references (sine, multi-sine); off: the command is the reference.
    pub enabled: bool,
    /// γ, the share of the measured error corrected per update (0 < γ ≤ 1).
    pub gain: f64,
    /// Block length, s (rounded up to whole periods of each tone).
    pub block_s: f64,
    /// The command of a tone stays within this factor of its reference amplitude.
    pub max_correction: f64,
    /// Updates start this long after the reference's fade-in ends, s.
    pub start_after_s: f64,
    /// The loop settles this long between a new command and its measurement, s (rounded up
    /// to whole blocks; a lightly damped mode near the tone rings for a few of its 1/(ζω),
    /// 0.12 s for eq 35's first mode).
    pub settle_s: f64,
}

impl Default for ApcConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            gain: 0.8,
            block_s: 0.05,
            max_correction: 20.0,
            start_after_s: 0.0,
            settle_s: 0.2,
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
    block: u64,
    /// Blocks per update: the ramp, the settling, the measurement.
    blocks: u64,
    acc: C,
    updates: u64,
}

/// The running APC of one periodic reference.
#[derive(Debug, Clone)]
pub struct Apc {
    cfg: ApcConfig,
    period_s: f64,
    start_cycle: u64,
    active_cycle: u64,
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
                let periods = (cfg.block_s * t.f_hz).ceil().max(1.0);
                let desired = C::from_polar(t.amplitude_m_s2, t.phase_rad);
                let block_s = periods / t.f_hz;
                ToneState {
                    blocks: (cfg.settle_s / block_s).ceil() as u64 + 2,
                    w: core::f64::consts::TAU * t.f_hz,
                    desired,
                    command: desired,
                    previous: desired,
                    block: ((periods / t.f_hz) / period_s).round().max(1.0) as u64,
                    acc: C::new(0.0, 0.0),
                    updates: 0,
                }
            })
            .collect();
        Self {
            cfg: *cfg,
            period_s,
            start_cycle,
            active_cycle,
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

    /// The tracking error a_r − a of cycle `k`, m/s²: accumulates and updates.
    #[inline]
    pub fn observe(&mut self, k: u64, error_m_s2: f64) {
        if k < self.active_cycle || !error_m_s2.is_finite() {
            return;
        }
        let t = (k - self.start_cycle) as f64 * self.period_s;
        let n = k - self.active_cycle;
        let (gain, max) = (self.cfg.gain, self.cfg.max_correction);
        for s in &mut self.tones {
            let (phase, i) = ((n / s.block) % s.blocks, n % s.block);
            match phase {
                p if p + 1 == s.blocks => {
                    s.acc += C::from_polar(error_m_s2, -s.w * t);
                    if i + 1 == s.block {
                        let e = s.acc * C::new(0.0, 2.0 / s.block as f64);
                        s.acc = C::new(0.0, 0.0);
                        // The response at the tone, from the error: what else is in a and
                        // a_r alike (the input filter's transient) cancels in a_r − a.
                        let y = s.desired - e;
                        let ok = y.norm() > 1e-9 * s.desired.norm() && y.re.is_finite();
                        if ok {
                            let next = s.command + e * s.command / y * gain;
                            let limit = max * s.desired.norm();
                            // The next block cross-fades from this command to the new one.
                            s.previous = s.command;
                            s.command = if next.norm() > limit {
                                next * (limit / next.norm())
                            } else {
                                next
                            };
                            s.updates += 1;
                        }
                    }
                }
                _ => {}
            }
        }
    }

    /// Updates made so far (summed over the tones).
    pub fn updates(&self) -> u64 {
        self.tones.iter().map(|s| s.updates).sum()
    }

    /// The command of each tone relative to its reference, C_i / D_i.
    pub fn corrections(&self) -> impl Iterator<Item = C> + '_ {
        self.tones.iter().map(|s| s.command / s.desired)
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
}
