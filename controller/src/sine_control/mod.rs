//! Closed-loop sine control of a sweep, as a vibration controller's sine test runs: the
//! tracking filter measures the table's response at the sweep's instantaneous frequency,
//! and the drive's amplitude and phase at that frequency are corrected sample by sample so
//! that the measured motion follows the command across the modes and the notches.
//!
//! With the reference r = A(t) sin φ(t) (A the amplitude through the fade), the command the
//! TVC's feedforward follows is c = A(t) Im(K e^{jφ}) = A (Re K sin φ + Im K cos φ), K the
//! complex correction, 1 at the start. Each cycle the [`TrackingFilter`] gives the phasors
//! of the reference a_r and of the error a_r − a over the latest `tracking_cycles` periods,
//! R and E; the measured motion is M = R − E, and the loop's response at the frequency is
//! T = M / (K R). The correction moves in the log domain toward 1 / T,
//!
//! ln K ← ln K + T_s (κ ln(R / M) + τ),   τ ← τ + T_s (κ² / 4) ln(R / M),
//!
//! κ = `correction_per_cycle` · f: each period of the sweep frequency corrects about
//! `correction_per_cycle` of the log error. The filter's delay (`tracking_cycles` / 2
//! periods) costs κ · delay = `correction_per_cycle` · `tracking_cycles` / 2 rad of phase at
//! the crossover (0.5 rad at the defaults). The second path τ (`trend`, a critically damped
//! type-2 loop) follows a response that changes at a steady rate along the sweep — the flank
//! of a mode — without the first-order loop's lag. The step of |K| is limited to
//! `max_rate_db_s`, |K| to + `max_gain_db` (and −3 × that: down is never a danger): where
//! the correction sits at its upper limit, or the drive at its own, the sweep is
//! **drive-limited** there, and the report gives that band instead of calling it a
//! tracking failure.
//!
//! **Where it cannot follow** (measured on eq 35 and the hydraulic model with their
//! notches, 2 octaves a minute): through the centre of a notch that sits on a lightly
//! damped mode the loop's response falls and rises by 13× within about 1 Hz (a second of
//! the sweep), faster than the mode's own ring (1 / ζω ≈ 0.1 s) lets any measurement
//! follow. There the amplitude leaves the tolerance and the valve's overshoot interlock
//! trips (`overshoot_m_s2`, a named trip and a ramp), instead of the 4× the uncontrolled
//! sweep reaches on the notch's side lobes.
//!
//! Judged from `judge_after_s` after the sweep's start: the measured amplitude |M| / |R|
//! outside ± `tolerance` is counted (and the band reported), and outside ± `abort_db` for
//! `abort_s` (above it always, below it where the drive is not limited) latches an abort
//! that the valve's interlocks trip on (`sine_abort`).

use nalgebra::Complex;
use serde::{Deserialize, Serialize};

use crate::error::ControllerConfigError;
pub use crate::reference::SweepPoint;
pub use tracking::TrackingFilter;

#[cfg(test)]
mod tests;
pub mod tracking;

type C = Complex<f64>;

/// `[controller.sine_control]`: closed-loop control of a sweep's amplitude.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SineControlConfig {
    /// Control a sweep reference's amplitude and phase (off: the command is the reference).
    pub enabled: bool,
    /// The tracking filter averages this many periods of the sweep's frequency.
    pub tracking_cycles: f64,
    /// The share of the log error corrected per period of the sweep frequency.
    pub correction_per_cycle: f64,
    /// |correction| stays below + this, dB (and above −3 × this).
    pub max_gain_db: f64,
    /// |correction| moves at most this fast, dB/s.
    pub max_rate_db_s: f64,
    /// The measured amplitude within ± this share of the command is on tolerance.
    pub tolerance: f64,
    /// Outside ± this, dB, for `abort_s` aborts the test (≤ 0: never).
    pub abort_db: f64,
    /// How long outside the abort band aborts, s.
    pub abort_s: f64,
    /// Follow the response's trend (a second, integral path).
    pub trend: bool,
    /// Tolerance and abort are judged from this long after the sweep's start, s.
    pub judge_after_s: f64,
}

impl Default for SineControlConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            tracking_cycles: 2.0,
            correction_per_cycle: 0.5,
            max_gain_db: 20.0,
            max_rate_db_s: 40.0,
            tolerance: 0.10,
            abort_db: 6.0,
            abort_s: 0.1,
            judge_after_s: 0.5,
            trend: true,
        }
    }
}

impl SineControlConfig {
    /// Checks every field; errors name `controller.sine_control.…`.
    pub fn validate(&self) -> Result<(), ControllerConfigError> {
        use protocol::field::in_range;
        let k = |n: &str| format!("controller.sine_control.{n}");
        in_range(&k("tracking_cycles"), self.tracking_cycles, 0.5, 100.0)?;
        in_range(
            &k("correction_per_cycle"),
            self.correction_per_cycle,
            1e-4,
            2.0,
        )?;
        in_range(&k("max_gain_db"), self.max_gain_db, 0.0, 80.0)?;
        in_range(&k("max_rate_db_s"), self.max_rate_db_s, 1e-3, 1e4)?;
        in_range(&k("tolerance"), self.tolerance, 1e-4, 10.0)?;
        in_range(&k("abort_db"), self.abort_db, -1e3, 1e3)?;
        in_range(&k("abort_s"), self.abort_s, 0.0, 1e3)?;
        in_range(&k("judge_after_s"), self.judge_after_s, 0.0, 1e4)?;
        Ok(())
    }
}

/// A frequency band, Hz, and the time spent in it, s.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Band {
    /// Lowest frequency, Hz.
    pub from_hz: f64,
    /// Highest frequency, Hz.
    pub to_hz: f64,
    /// Time, s.
    pub s: f64,
}

impl Band {
    fn add(&mut self, f_hz: f64, dt_s: f64) {
        if self.s == 0.0 {
            (self.from_hz, self.to_hz) = (f_hz, f_hz);
        }
        self.from_hz = self.from_hz.min(f_hz);
        self.to_hz = self.to_hz.max(f_hz);
        self.s += dt_s;
    }
}

/// What sine control saw: the judged run's extremes of the measured amplitude over the
/// command, and where it was out of tolerance or drive-limited.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SineControlReport {
    /// Sine control ran (a sweep with `enabled`).
    pub active: bool,
    /// Largest |M| / |R| − 1 judged (positive: above the command).
    pub max_over: f64,
    /// Smallest |M| / |R| − 1 judged where the drive was not limited (negative: below).
    pub max_under: f64,
    /// Smallest |M| / |R| − 1 judged anywhere.
    pub max_under_limited: f64,
    /// Judged time outside ± tolerance where the drive was not limited, and its band.
    pub out_of_tolerance: Band,
    /// Time the correction or the drive was at its limit, and its band.
    pub drive_limited: Band,
    /// The abort, if the measured amplitude left the abort band: its cycle.
    pub abort_cycle: Option<u64>,
    /// The abort's frequency, Hz, and |M| / |R|.
    pub abort_at: Option<(f64, f64)>,
}

/// The running sine control of one sweep.
#[derive(Debug, Clone)]
pub struct SineControl {
    cfg: SineControlConfig,
    rate_hz: f64,
    /// ln K.
    log_k: C,
    /// The trend of ln K, 1/s (the loop's integral part: a response that changes at a
    /// steady rate along the sweep is followed without a lag).
    trend: C,
    reference: TrackingFilter,
    error: TrackingFilter,
    /// The sweep point of the command just made (what `observe` demodulates with).
    point: Option<SweepPoint>,
    /// The drive was clipped at its limit in the last cycle.
    clipped: bool,
    abort_cycles: u64,
    outside: u64,
    report: SineControlReport,
}

impl SineControl {
    /// Sine control of a sweep whose lowest frequency is `f_min_hz`, at `rate_hz`.
    pub fn new(cfg: &SineControlConfig, f_min_hz: f64, rate_hz: f64) -> Self {
        let longest = (cfg.tracking_cycles * rate_hz / f_min_hz.max(1e-3)).ceil();
        let longest = longest.clamp(2.0, 4.0 * rate_hz) as usize + 2;
        Self {
            cfg: *cfg,
            rate_hz,
            log_k: C::new(0.0, 0.0),
            trend: C::new(0.0, 0.0),
            reference: TrackingFilter::new(longest),
            error: TrackingFilter::new(longest),
            point: None,
            clipped: false,
            abort_cycles: ((cfg.abort_s * rate_hz).round() as u64).max(1),
            outside: 0,
            report: SineControlReport {
                active: true,
                ..SineControlReport::default()
            },
        }
    }

    /// The correction K (1 at the start).
    pub fn correction(&self) -> C {
        self.log_k.exp()
    }

    /// The command for this cycle's sweep point (0 outside the sweep).
    #[inline]
    pub fn command(&mut self, point: Option<SweepPoint>) -> f64 {
        self.point = point;
        let Some(p) = point else {
            return 0.0;
        };
        let k = self.correction();
        let (s, c) = p.phase_rad.sin_cos();
        p.amplitude_m_s2 * (k.re * s + k.im * c)
    }

    /// The drive of this cycle was clipped at the drive limit.
    #[inline]
    pub fn drive_clipped(&mut self, clipped: bool) {
        self.clipped = clipped;
    }

    /// A notch switch: the correction scaled by the cascade's response at the sweep's
    /// frequency before over after (see [`crate::apc::Apc::notches_switched`]).
    pub fn notches_switched(&mut self, ratio: impl Fn(f64) -> C) {
        let Some(p) = self.point else { return };
        let r = ratio(p.f_hz);
        if r.re.is_finite() && r.im.is_finite() && r.norm() > 0.0 {
            self.log_k = self.clamp_gain(self.log_k + r.ln());
        }
    }

    fn clamp_gain(&self, l: C) -> C {
        // Down is never a danger: three times the range below.
        let max = self.cfg.max_gain_db * core::f64::consts::LN_10 / 20.0;
        C::new(l.re.clamp(-3.0 * max, max), l.im)
    }

    /// Cycle `k`'s reference a_r and tracking error a_r − a, at the point of the command
    /// just made: measures, judges and corrects. No allocation.
    #[inline]
    pub fn observe(&mut self, k: u64, reference_m_s2: f64, error_m_s2: f64) {
        let Some(p) = self.point else {
            self.reference.reset();
            self.error.reset();
            return;
        };
        let window = self.cfg.tracking_cycles * self.rate_hz / p.f_hz.max(1e-3);
        let r = self.reference.push(reference_m_s2, p.phase_rad, window);
        let e = self.error.push(error_m_s2, p.phase_rad, window);
        let (Some(r), Some(e)) = (r, e) else { return };
        if r.norm() < 1e-6 * p.amplitude_m_s2.abs().max(1e-9) {
            return;
        }
        let m = r - e;
        let dt = 1.0 / self.rate_hz;
        let max_gain = self.cfg.max_gain_db * core::f64::consts::LN_10 / 20.0;
        let limited = self.clipped || self.log_k.re >= max_gain - 1e-9;
        self.judge(k, &p, m.norm() / r.norm() - 1.0, limited, dt);
        // ln(R / M), with |M| → 0 (an anti-resonance) bounded by the rate limit below.
        let q = if m.norm() > 0.0 {
            (r / m).ln()
        } else {
            C::new(max_gain, 0.0)
        };
        let kappa = self.cfg.correction_per_cycle * p.f_hz;
        if self.cfg.trend {
            self.trend += q * (0.25 * kappa * kappa * dt);
        }
        let mut step = (q * kappa + self.trend) * dt;
        let max_step = self.cfg.max_rate_db_s * core::f64::consts::LN_10 / 20.0 * dt;
        step.re = step.re.clamp(-max_step, max_step);
        // The drive at its limit: do not wind the correction up against it.
        if self.clipped && step.re > 0.0 {
            step.re = 0.0;
        }
        self.log_k = self.clamp_gain(self.log_k + step);
    }

    fn judge(&mut self, k: u64, p: &SweepPoint, deviation: f64, limited: bool, dt: f64) {
        if p.elapsed_s < self.cfg.judge_after_s {
            return;
        }
        let rep = &mut self.report;
        rep.max_over = rep.max_over.max(deviation);
        rep.max_under_limited = rep.max_under_limited.min(deviation);
        if limited {
            rep.drive_limited.add(p.f_hz, dt);
        } else {
            rep.max_under = rep.max_under.min(deviation);
            if deviation.abs() > self.cfg.tolerance {
                rep.out_of_tolerance.add(p.f_hz, dt);
            }
        }
        let db = 20.0 * (1.0 + deviation).max(1e-12).log10();
        let outside = self.cfg.abort_db > 0.0
            && (db > self.cfg.abort_db || (!limited && -db > self.cfg.abort_db));
        self.outside = if outside { self.outside + 1 } else { 0 };
        if self.outside >= self.abort_cycles && rep.abort_cycle.is_none() {
            rep.abort_cycle = Some(k);
            rep.abort_at = Some((p.f_hz, 1.0 + deviation));
        }
    }

    /// The abort is latched.
    #[inline]
    pub fn aborted(&self) -> bool {
        self.report.abort_cycle.is_some()
    }

    /// What it saw so far.
    pub fn report(&self) -> SineControlReport {
        self.report
    }
}
