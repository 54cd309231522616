//! What a missed drive of a sine test is filled with: the drive of one period before,
//! continued.
//!
//! Holding the last drive through a stall of the controller stops a 40 Hz command dead for
//! the stall's length: a 3.5 ms hold (this VM's longest stalls) is a seventh of a period,
//! and the step it leaves rings eq 35's 39 Hz mode past the overshoot limit. The drive of a
//! sine test is periodic at the test's frequency, with a slow drift (the TVC's
//! displacement loop) and small feedback terms: a missed drive gets the drive one period
//! N = rate / f earlier, offset by how far the drive moved over the latest period,
//! u(k) = u(k − N) + (u(k₀) − u(k₀ − N)), k₀ the last drive that came. The fill starts
//! where the last drive left off and follows the test's waveform, harmonics included; a
//! least-squares sine fit was tried first and left a step of half the 40 Hz component at
//! the stall's start (the drive is more than a sine and a constant).
//!
//! Never more than was commanded: the fill is bounded by the largest |u| of the period
//! before the stall, and it is not used until a whole period has come, nor after a drive
//! that was not finite — the last drive is held instead. Allocation-free per cycle: the
//! period's ring is allocated once.

/// The longest period kept, s (a sine below 1 Hz holds instead).
pub const MAX_PERIOD_S: f64 = 1.0;

/// The period fill of a sine test's misses.
#[derive(Debug, Clone, PartialEq)]
pub struct PeriodFill {
    /// u(k) at slot k mod N, for the latest N cycles (drives and fills).
    ring: Vec<f64>,
    /// Cycles in the ring so far (N: full).
    filled: usize,
    /// u(k₀) − u(k₀ − N) of the last drive that came.
    last_delta: f64,
    /// Within a run of misses: the offset and the bound taken at its start.
    run: Option<(f64, f64)>,
}

impl PeriodFill {
    /// The fill of a sine test at `f_hz` at `rate_hz` (None for a frequency at or above
    /// Nyquist, a period over [`MAX_PERIOD_S`], or one that is not finite).
    pub fn new(f_hz: f64, rate_hz: f64) -> Option<Self> {
        let n = (rate_hz / f_hz).round();
        if !(n.is_finite() && n >= 2.0 && n <= MAX_PERIOD_S * rate_hz && f_hz < 0.5 * rate_hz) {
            return None;
        }
        Some(Self {
            ring: vec![0.0; n as usize],
            filled: 0,
            last_delta: 0.0,
            run: None,
        })
    }

    fn slot(&self, k: u64) -> usize {
        (k % self.ring.len() as u64) as usize
    }

    /// Drive(k) as applied.
    #[inline]
    pub fn push(&mut self, k: u64, drive: f64) {
        self.run = None;
        if !drive.is_finite() {
            // A drive that trips the run: the period starts again.
            self.filled = 0;
            return;
        }
        let i = self.slot(k);
        self.last_delta = drive - self.ring[i];
        self.ring[i] = drive;
        self.filled = (self.filled + 1).min(self.ring.len());
    }

    /// The fill for missed cycle `k` (None before a whole period has come).
    #[inline]
    pub fn fill(&mut self, k: u64) -> Option<f64> {
        if self.filled < self.ring.len() {
            return None;
        }
        let (offset, bound) = match self.run {
            Some(r) => r,
            None => {
                let bound = self
                    .ring
                    .iter()
                    .copied()
                    .fold(0.0, |m, u| f64::max(m, u.abs()));
                *self.run.insert((self.last_delta, bound))
            }
        };
        let i = self.slot(k);
        let v = (self.ring[i] + offset).clamp(-bound, bound);
        self.ring[i] = v;
        Some(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    /// A drive like the default bench's: a 2.9e-3 offset drifting by −3e-4 /s, a 40 Hz
    /// component of 5e-5 and its third harmonic, at 10 kHz.
    fn drive(k: u64) -> f64 {
        let t = k as f64 / 1e4;
        2.9e-3 - 3e-4 * t + 5e-5 * (TAU * 40.0 * t).sin() + 1e-5 * (TAU * 120.0 * t + 0.4).sin()
    }

    #[test]
    fn a_stall_continues_the_drive_without_a_step() {
        let mut fill = PeriodFill::new(40.0, 1e4).unwrap();
        assert_eq!(fill.fill(0), None, "no period yet");
        for k in 0..10_000 {
            fill.push(k, drive(k));
        }
        // 40 missed cycles: the first fill continues the last drive by the waveform's own
        // step, and the fill stays within the drift's change over the stall of the drive.
        let first = fill.fill(10_000).unwrap();
        let step = drive(10_000) - drive(9_999);
        assert!((first - drive(9_999) - step).abs() < 1e-10, "{first}");
        for k in 10_001..10_040 {
            let v = fill.fill(k).unwrap();
            assert!(
                (v - drive(k)).abs() < 1e-10,
                "cycle {k}: {v} for {}",
                drive(k)
            );
        }
        // The next drive that comes ends the run.
        fill.push(10_040, drive(10_040));
        assert!((fill.fill(10_041).unwrap() - drive(10_041)).abs() < 1e-10);
    }

    #[test]
    fn the_fill_is_bounded_by_the_period_before_the_stall() {
        // A drive that fell within its latest period: the offset would carry the fill
        // past |u| of that period; the bound holds it there.
        let mut fill = PeriodFill::new(40.0, 1e4).unwrap();
        for k in 0..500u64 {
            fill.push(k, if k < 499 { 0.2 } else { -0.3 });
        }
        let peak = 0.3;
        for k in 500..540 {
            assert!(fill.fill(k).unwrap().abs() <= peak);
        }
    }

    #[test]
    fn a_non_finite_drive_restarts_the_period_and_bad_frequencies_hold() {
        let mut fill = PeriodFill::new(40.0, 1e4).unwrap();
        for k in 0..300 {
            fill.push(k, 0.1);
        }
        assert_eq!(fill.fill(300), Some(0.1));
        fill.push(301, f64::NAN);
        assert_eq!(fill.fill(302), None);
        for f in [0.0, -1.0, 0.5, 6_000.0, f64::NAN] {
            assert_eq!(PeriodFill::new(f, 1e4), None, "{f} Hz");
        }
    }
}
