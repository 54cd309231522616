//! What the plant applies when Drive(k) does not come in time: the valve owner's safe state.
//! A late drive is a deadline miss: the last drive is held; after `max_consecutive_misses`
//! misses in a row the held drive ramps to zero at full scale per `ramp_down_s`; a drive
//! that arrives ends the hold (and the ramp). Pure bookkeeping, no clock: the process
//! decides what is late, this type decides what the valve gets.

/// The hold-then-ramp policy and its counters.
#[derive(Debug, Clone, PartialEq)]
pub struct DrivePolicy {
    max_consecutive_misses: u32,
    ramp_step: f64,
    applied: f64,
    consecutive: u32,
    run: u64,
    misses: u64,
    longest_run: u64,
    ramp_down_cycles: u64,
}

impl DrivePolicy {
    /// Hold for `max_consecutive_misses` missed cycles, then ramp from full scale (1) to
    /// zero in `ramp_down_s` at `rate_hz` (at least one cycle).
    pub fn new(max_consecutive_misses: u32, ramp_down_s: f64, rate_hz: f64) -> Self {
        Self {
            max_consecutive_misses,
            ramp_step: 1.0 / (ramp_down_s * rate_hz).max(1.0),
            applied: 0.0,
            consecutive: 0,
            run: 0,
            misses: 0,
            longest_run: 0,
            ramp_down_cycles: 0,
        }
    }

    /// Drive(k) arrived in time: it is applied.
    #[inline]
    pub fn on_drive(&mut self, drive: f64) -> f64 {
        self.applied = drive;
        self.consecutive = 0;
        self.run = 0;
        drive
    }

    /// Drive(k) missed its deadline: hold, or ramp once the misses exceed the limit.
    #[inline]
    pub fn on_miss(&mut self) -> f64 {
        self.misses += 1;
        self.consecutive = self.consecutive.saturating_add(1);
        self.run += 1;
        self.longest_run = self.longest_run.max(self.run);
        if self.consecutive > self.max_consecutive_misses {
            return self.ramp();
        }
        self.applied
    }

    /// One step of the ramp to zero (a trip: the drive that came is not applied).
    #[inline]
    pub fn ramp(&mut self) -> f64 {
        self.ramp_down_cycles += 1;
        let a = self.applied;
        self.applied = a - a.signum() * a.abs().min(self.ramp_step);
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

    /// The valve is ramping to zero.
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

    #[test]
    fn holds_then_ramps_linearly_to_zero_and_recovers() {
        // 3 misses held, then 0.01 s at 1 kHz: 10 cycles from full scale, 0.1 per cycle.
        let mut p = DrivePolicy::new(3, 0.01, 1000.0);
        assert_eq!(p.on_drive(0.45), 0.45);
        for _ in 0..3 {
            assert_eq!(p.on_miss(), 0.45);
            assert!(p.holding() && !p.ramping());
        }
        let ramp: Vec<f64> = (0..6).map(|_| p.on_miss()).collect();
        let want = [0.35, 0.25, 0.15, 0.05, 0.0, 0.0];
        for (g, w) in ramp.iter().zip(want) {
            assert!((g - w).abs() < 1e-12, "{ramp:?}");
        }
        assert!(p.ramping());
        assert_eq!(
            (p.misses(), p.longest_run(), p.ramp_down_cycles()),
            (9, 9, 6)
        );
        // A drive ends hold and ramp; a new miss run starts from 1.
        assert_eq!(p.on_drive(-0.2), -0.2);
        assert!(!p.holding());
        assert_eq!(p.on_miss(), -0.2);
        assert_eq!((p.misses(), p.longest_run()), (10, 9));
    }

    #[test]
    fn a_negative_drive_ramps_up_to_zero_and_never_overshoots() {
        let mut p = DrivePolicy::new(0, 0.0, 10_000.0);
        p.on_drive(-0.3);
        // ramp_down_s = 0: one cycle from full scale, so at once.
        assert_eq!(p.on_miss(), 0.0);
        assert_eq!(p.on_miss(), 0.0);
    }
}
