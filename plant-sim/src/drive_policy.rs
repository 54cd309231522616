//! What the plant applies when Drive(k) does not come in time: the valve owner's safe state.
//! A late drive is a deadline miss: the last drive is held (a sine test's drive is
//! continued instead, [`crate::period_fill`], when the policy has one); after `max_consecutive_misses`
//! misses in a row the held drive ramps to zero over `ramp_down_s`; a drive that arrives
//! ends the hold (and the ramp). Pure bookkeeping, no clock: the process decides what is
//! late, this type decides what the valve gets.
//!
//! The ramp is a raised cosine from the value it starts at, u(n) = u₀ (1 + cos(π n/N))/2,
//! N = `ramp_down_s` · rate: at zero after exactly N cycles whatever u₀, with no step in
//! the command and a bounded second difference, u₀ (π/N)²/2 per cycle². A linear ramp at
//! full scale per `ramp_down_s` was measured to trip the default bench: a 2.8 ms stall of
//! this VM ramped the eq 35 table's 1.3 mm offset to zero in 0.65 ms, an acceleration of
//! 48 m/s² (the limit is 45); the raised cosine over 50 ms peaks at 2.6 m/s² for it.

use crate::period_fill::PeriodFill;

/// The hold-then-ramp policy and its counters.
#[derive(Debug, Clone, PartialEq)]
pub struct DrivePolicy {
    /// A sine test's fill of the misses (None: hold the last drive).
    fill: Option<PeriodFill>,
    /// Steps of a ramp of the fill after too many misses (0: none).
    fill_ramp_step: u64,
    max_consecutive_misses: u32,
    /// N: cycles of a ramp.
    ramp_cycles: u64,
    applied: f64,
    /// u₀ of the ramp under way.
    ramp_from: f64,
    /// Steps of the ramp under way (0: none).
    ramp_step: u64,
    consecutive: u32,
    run: u64,
    misses: u64,
    longest_run: u64,
    ramp_down_cycles: u64,
}

impl DrivePolicy {
    /// Hold for `max_consecutive_misses` missed cycles, then ramp to zero in `ramp_down_s`
    /// at `rate_hz` (at least one cycle).
    pub fn new(max_consecutive_misses: u32, ramp_down_s: f64, rate_hz: f64) -> Self {
        Self {
            fill: None,
            fill_ramp_step: 0,
            max_consecutive_misses,
            ramp_cycles: (ramp_down_s * rate_hz).round().max(1.0) as u64,
            applied: 0.0,
            ramp_from: 0.0,
            ramp_step: 0,
            consecutive: 0,
            run: 0,
            misses: 0,
            longest_run: 0,
            ramp_down_cycles: 0,
        }
    }

    /// With the misses of a sine test filled by the drive of one period before (`fill`,
    /// from [`PeriodFill::new`]) instead of the last drive held; after
    /// `max_consecutive_misses` the fill's amplitude ramps along the same raised cosine.
    pub fn with_fill(self, fill: Option<PeriodFill>) -> Self {
        Self { fill, ..self }
    }

    /// Whether the misses are filled from the period before.
    pub fn fills(&self) -> bool {
        self.fill.is_some()
    }

    /// Drive(k) arrived in time: it is applied.
    #[inline]
    pub fn on_drive(&mut self, k: u64, drive: f64) -> f64 {
        if let Some(fill) = self.fill.as_mut() {
            fill.push(k, drive);
        }
        self.applied = drive;
        self.fill_ramp_step = 0;
        self.ramp_step = 0;
        self.consecutive = 0;
        self.run = 0;
        drive
    }

    /// Drive(k) missed its deadline: hold (or fill), or ramp once the misses exceed the
    /// limit.
    #[inline]
    pub fn on_miss(&mut self, k: u64) -> f64 {
        self.misses += 1;
        self.consecutive = self.consecutive.saturating_add(1);
        self.run += 1;
        self.longest_run = self.longest_run.max(self.run);
        let filled = self.fill.as_mut().and_then(|f| f.fill(k));
        if self.consecutive > self.max_consecutive_misses {
            return match filled {
                // A fill ramps on the fill's amplitude, unless a ramp of the held drive is
                // already under way (the fill had no window yet when it began).
                Some(v) if self.ramp_step == 0 => {
                    self.ramp_down_cycles += 1;
                    self.fill_ramp_step = self.fill_ramp_step.saturating_add(1);
                    self.applied = v * self.envelope(self.fill_ramp_step);
                    self.applied
                }
                _ => self.ramp(),
            };
        }
        if let Some(v) = filled {
            self.applied = v;
        }
        self.applied
    }

    /// The raised cosine's share after `step` of its `ramp_cycles`.
    #[inline]
    fn envelope(&self, step: u64) -> f64 {
        if step >= self.ramp_cycles {
            0.0
        } else {
            let x = core::f64::consts::PI * step as f64 / self.ramp_cycles as f64;
            0.5 * (1.0 + x.cos())
        }
    }

    /// One step of the ramp to zero (a trip: the drive that came is not applied).
    #[inline]
    pub fn ramp(&mut self) -> f64 {
        self.ramp_down_cycles += 1;
        if self.ramp_step == 0 {
            self.ramp_from = self.applied;
        }
        self.ramp_step = self.ramp_step.saturating_add(1);
        self.applied = self.ramp_from * self.envelope(self.ramp_step);
        self.applied
    }

    /// Consecutive misses now.
    pub fn consecutive(&self) -> u32 {
        self.consecutive
    }

    /// The drive applied over the last cycle.
    pub fn applied(&self) -> f64 {
        self.applied
    }

    /// The last cycle held a drive (its own did not come).
    pub fn holding(&self) -> bool {
        self.consecutive > 0
    }

    /// The valve is ramping to zero (misses past the limit; a fill ramps its amplitude).
    pub fn ramping(&self) -> bool {
        self.consecutive > self.max_consecutive_misses
    }

    /// Deadline misses so far.
    pub fn misses(&self) -> u64 {
        self.misses
    }

    /// Longest run of consecutive misses.
    pub fn longest_run(&self) -> u64 {
        self.longest_run
    }

    /// Cycles spent ramping.
    pub fn ramp_down_cycles(&self) -> u64 {
        self.ramp_down_cycles
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn holds_then_ramps_along_a_raised_cosine_and_recovers() {
        // 3 misses held, then 0.01 s at 1 kHz: N = 10 cycles, whatever the amplitude.
        let mut p = DrivePolicy::new(3, 0.01, 1000.0);
        assert_eq!(p.on_drive(0, 0.45), 0.45);
        for _ in 0..3 {
            assert_eq!(p.on_miss(1), 0.45);
            assert!(p.holding() && !p.ramping());
        }
        let ramp: Vec<f64> = (0..12).map(|_| p.on_miss(1)).collect();
        for (n, g) in ramp.iter().enumerate() {
            let n = (n + 1) as f64;
            let want = if n >= 10.0 {
                0.0
            } else {
                0.45 * (0.5 + 0.5 * (PI * n / 10.0).cos())
            };
            assert!((g - want).abs() < 1e-12, "{ramp:?}");
        }
        // Monotone, and its second difference within u0 (pi/N)^2 / 2.
        let mut u = vec![0.45, 0.45];
        u.extend(&ramp);
        assert!(u.windows(2).all(|w| w[1] <= w[0]));
        let bound = 0.45 * (PI / 10.0).powi(2) / 2.0 * 1.0001;
        for w in u.windows(3) {
            assert!((w[2] - 2.0 * w[1] + w[0]).abs() <= bound, "{w:?}");
        }
        assert!(p.ramping());
        assert_eq!(
            (p.misses(), p.longest_run(), p.ramp_down_cycles()),
            (15, 15, 12)
        );
        // A drive ends hold and ramp; a new miss run starts from 1, a new ramp from its value.
        assert_eq!(p.on_drive(20, -0.2), -0.2);
        assert!(!p.holding());
        assert_eq!(p.on_miss(1), -0.2);
        assert_eq!((p.misses(), p.longest_run()), (16, 15));
        for _ in 0..2 {
            assert_eq!(p.on_miss(1), -0.2);
        }
        let first = -0.2 * (0.5 + 0.5 * (PI / 10.0).cos());
        assert!((p.on_miss(1) - first).abs() < 1e-12);
    }

    #[test]
    fn a_negative_drive_ramps_up_to_zero_and_never_overshoots() {
        let mut p = DrivePolicy::new(0, 0.0, 10_000.0);
        p.on_drive(0, -0.3);
        // ramp_down_s = 0: one cycle, so at once.
        assert_eq!(p.on_miss(1), 0.0);
        assert_eq!(p.on_miss(1), 0.0);
        let mut p = DrivePolicy::new(0, 0.001, 10_000.0);
        p.on_drive(0, -0.3);
        let ramp: Vec<f64> = (0..12).map(|_| p.on_miss(1)).collect();
        assert!(
            ramp.windows(2).all(|w| w[0] <= w[1] && w[1] <= 0.0),
            "{ramp:?}"
        );
        assert_eq!(ramp[9], 0.0);
    }

    #[test]
    fn a_sine_tests_misses_continue_its_drive_then_ramp_its_amplitude() {
        // 0.3 sin at 40 Hz and 10 kHz; a 35-cycle stall (this VM's) after 1 s: the 10 misses
        // allowed continue the sine, the 25 after it ramp its amplitude over 0.05 s.
        let rate = 10_000.0;
        let u = |k: u64| 0.3 * (std::f64::consts::TAU * 40.0 * k as f64 / rate).sin();
        let mut p = DrivePolicy::new(10, 0.05, rate).with_fill(PeriodFill::new(40.0, rate));
        assert!(p.fills());
        for k in 0..10_000 {
            p.on_drive(k, u(k));
        }
        for k in 10_000..10_035 {
            let got = p.on_miss(k);
            let n = k - 10_000 + 1;
            let share = if n <= 10 {
                1.0
            } else {
                0.5 * (1.0 + (PI * (n - 10) as f64 / 500.0).cos())
            };
            assert!((got - share * u(k)).abs() < 1e-9, "cycle {k}: {got}");
        }
        assert!(p.ramping());
        // The held drive would have stood at u(9 999) for the whole stall.
        assert_eq!(p.on_drive(10_035, u(10_035)), u(10_035));
        // Before a whole window, a miss holds the last drive as without a fill.
        let mut q = DrivePolicy::new(10, 0.05, rate).with_fill(PeriodFill::new(40.0, rate));
        q.on_drive(0, 0.2);
        assert_eq!(q.on_miss(1), 0.2);
    }
}
