//! The overshoot of the level in force: a sine that starts on a level ladder (−24, −12, −6,
//! 0 dB of the test) is held at a level below the test's while its compensation converges,
//! and a ladder whose error never falls within its tolerance holds there to the end. The
//! test's own overshoot limit, (1 + margin) × the test's commanded peak, does not see the
//! table pass a held level; this watch does.
//!
//! The valve does not know the ladder: it sees the reference a_r of every drive. The level
//! in force is the envelope of |a_r|, the largest over the latest [`WINDOW_BLOCKS`] blocks of
//! [`BLOCK_S`]. The watch arms once that envelope has stayed within [`STEADY_TOLERANCE`] for
//! `settle_s` (a level's own start, the ring a step leaves, is the test limit's to judge,
//! not this one's): from then on |ẍ_p| above (1 + margin) × the envelope trips, as the test's
//! limit does. A step up disarms it until the new level has settled in turn. Levels below
//! [`FLOOR_SHARE`] of the test's peak are judged at that share: the detector's probe and the
//! identification's residue are a larger part of so small a motion, and a quarter of the
//! test's level is no hazard to the specimen.
//!
//! Allocation-free: a fixed ring of block maxima.

/// A block of the envelope, s.
pub const BLOCK_S: f64 = 0.1;
/// Blocks in the envelope's window (1 s: three periods of a 3 Hz sine, forty of a 40 Hz).
pub const WINDOW_BLOCKS: usize = 10;
/// The envelope is steady while it stays within this share of where it settled.
pub const STEADY_TOLERANCE: f64 = 0.02;
/// The lowest level judged, as a share of the test's commanded peak.
pub const FLOOR_SHARE: f64 = 0.25;

/// The watch's running state.
#[derive(Debug, Clone)]
pub struct LevelWatch {
    block_cycles: u64,
    settle_blocks: u64,
    margin: f64,
    floor_m_s2: f64,
    ring: [f64; WINDOW_BLOCKS],
    next: usize,
    filled: usize,
    block_max: f64,
    block_count: u64,
    /// The envelope it settled at, m/s², and the blocks since.
    settled_m_s2: f64,
    steady_blocks: u64,
    /// The armed limit, m/s² (0: not armed).
    limit_m_s2: f64,
}

impl LevelWatch {
    /// The watch at `rate_hz` for a test whose commanded peak is `test_peak_m_s2`, with the
    /// overshoot `margin` and the settling time `settle_s`.
    pub fn new(rate_hz: f64, test_peak_m_s2: f64, margin: f64, settle_s: f64) -> Self {
        Self {
            block_cycles: (BLOCK_S * rate_hz).round().max(1.0) as u64,
            settle_blocks: (settle_s / BLOCK_S).ceil().max(1.0) as u64,
            margin,
            floor_m_s2: FLOOR_SHARE * test_peak_m_s2,
            ring: [0.0; WINDOW_BLOCKS],
            next: 0,
            filled: 0,
            block_max: 0.0,
            block_count: 0,
            settled_m_s2: 0.0,
            steady_blocks: 0,
            limit_m_s2: 0.0,
        }
    }

    /// The reference of a drive, m/s².
    #[inline]
    pub fn reference(&mut self, reference_m_s2: f64) {
        if reference_m_s2.is_finite() {
            let r = reference_m_s2.abs();
            self.block_max = self.block_max.max(r);
            // A step up disarms at once, not at its block's end (a ladder whose ramp is 0).
            if r > (1.0 + STEADY_TOLERANCE) * self.settled_m_s2 {
                self.limit_m_s2 = 0.0;
            }
        }
        self.block_count += 1;
        if self.block_count >= self.block_cycles {
            self.end_block();
        }
    }

    fn end_block(&mut self) {
        self.ring[self.next] = self.block_max;
        self.next = (self.next + 1) % WINDOW_BLOCKS;
        self.filled = (self.filled + 1).min(WINDOW_BLOCKS);
        self.block_max = 0.0;
        self.block_count = 0;
        if self.filled < WINDOW_BLOCKS {
            return;
        }
        let envelope = self.ring.iter().copied().fold(0.0, f64::max);
        if (envelope - self.settled_m_s2).abs() > STEADY_TOLERANCE * self.settled_m_s2
            || self.settled_m_s2 == 0.0
        {
            self.settled_m_s2 = envelope;
            self.steady_blocks = 0;
            self.limit_m_s2 = 0.0;
            return;
        }
        // Within the tolerance, the settled level is the largest envelope since.
        self.settled_m_s2 = self.settled_m_s2.max(envelope);
        self.steady_blocks += 1;
        if self.steady_blocks >= self.settle_blocks {
            self.limit_m_s2 = (1.0 + self.margin) * self.settled_m_s2.max(self.floor_m_s2);
        }
    }

    /// The limit on |ẍ_p| of the level in force, m/s² (0: not armed).
    #[inline]
    pub fn limit_m_s2(&self) -> f64 {
        self.limit_m_s2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RATE_HZ: f64 = 10_000.0;

    /// A 40 Hz sine of `amplitude(t)` for `seconds` from `t0_s` into `w`.
    fn feed(w: &mut LevelWatch, t0_s: f64, seconds: f64, amplitude: impl Fn(f64) -> f64) {
        let n = (seconds * RATE_HZ) as u64;
        let k0 = (t0_s * RATE_HZ) as u64;
        for k in k0..k0 + n {
            let t = k as f64 / RATE_HZ;
            w.reference(amplitude(t) * (2.0 * std::f64::consts::PI * 40.0 * t).sin());
        }
    }

    #[test]
    fn a_held_level_arms_at_its_own_envelope_after_settling() {
        // A 3 m/s² test held at −12 dB (0.75 m/s²): armed 1 s after the window fills at
        // 1.25 × 0.75 = 0.9375 m/s², below the test's own 3.75.
        let mut w = LevelWatch::new(RATE_HZ, 3.0, 0.25, 1.0);
        feed(&mut w, 0.0, 1.95, |_| 0.75);
        assert_eq!(w.limit_m_s2(), 0.0, "armed before the level settled");
        feed(&mut w, 1.95, 0.2, |_| 0.75);
        let limit = w.limit_m_s2();
        assert!((limit - 0.9375).abs() < 1e-3, "limit {limit}");
    }

    #[test]
    fn a_step_disarms_until_the_new_level_has_settled() {
        let mut w = LevelWatch::new(RATE_HZ, 3.0, 0.25, 1.0);
        feed(&mut w, 0.0, 3.0, |_| 0.75);
        assert!(w.limit_m_s2() > 0.0);
        // The step to −6 dB over 0.3 s: disarmed through it and for the settling after.
        feed(&mut w, 3.0, 0.3, |t| 0.75 + (1.5 - 0.75) * (t - 3.0) / 0.3);
        assert_eq!(w.limit_m_s2(), 0.0, "armed on a rising envelope");
        // The envelope is at the new level from the ramp's end: armed `settle_s` later.
        feed(&mut w, 3.3, 0.85, |_| 1.5);
        assert_eq!(w.limit_m_s2(), 0.0, "armed before the new level settled");
        feed(&mut w, 4.15, 0.3, |_| 1.5);
        let limit = w.limit_m_s2();
        assert!((limit - 1.875).abs() < 1e-3, "limit {limit}");
    }

    #[test]
    fn a_low_level_is_judged_at_the_floor() {
        // −24 dB of 3 m/s² (0.19 m/s²): the floor, a quarter of the test, times 1.25.
        let mut w = LevelWatch::new(RATE_HZ, 3.0, 0.25, 1.0);
        feed(&mut w, 0.0, 3.0, |_| 0.19);
        let limit = w.limit_m_s2();
        assert!((limit - 0.9375).abs() < 1e-9, "limit {limit}");
    }

    #[test]
    fn an_instant_step_disarms_on_its_first_sample() {
        let mut w = LevelWatch::new(RATE_HZ, 3.0, 0.25, 1.0);
        feed(&mut w, 0.0, 3.0, |_| 0.75);
        assert!(w.limit_m_s2() > 0.0);
        // 1.5 m/s² from the next sample on (a ladder with level_ramp_s = 0): the first
        // sample past 0.75 × 1.02 disarms, before the block ends.
        feed(&mut w, 3.0, 0.004, |_| 1.5);
        assert_eq!(w.limit_m_s2(), 0.0);
    }

    #[test]
    fn an_armed_limit_is_never_below_what_the_window_commanded() {
        // A 0.2 Hz modulation of the amplitude: wherever it arms, at the envelope's crest,
        // the limit covers every |a_r| of the second before and the samples since.
        let mut w = LevelWatch::new(RATE_HZ, 3.0, 0.25, 1.0);
        let amplitude = |t: f64| 1.0 + 0.5 * (2.0 * std::f64::consts::PI * 0.2 * t).sin();
        let mut armed = 0;
        for k in 0..(20.0 * RATE_HZ) as u64 {
            let t = k as f64 / RATE_HZ;
            let r = amplitude(t) * (2.0 * std::f64::consts::PI * 40.0 * t).sin();
            w.reference(r);
            let limit = w.limit_m_s2();
            if limit > 0.0 {
                armed += 1;
                let t0 = (t - 1.0).max(0.0);
                let commanded = (0..=100)
                    .map(|i| amplitude(t0 + (t - t0) * f64::from(i) / 100.0))
                    .fold(0.0, f64::max);
                assert!(
                    limit >= 1.25 * 0.98 * commanded,
                    "t {t}: {limit} for {commanded}"
                );
            }
        }
        assert!(armed > 0, "never armed on the crests");
    }
}
