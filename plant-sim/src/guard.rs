//! The valve's guard: what the valve owner applies each cycle, given what it measured and
//! what the controller commanded (or did not). The interlocks ([`crate::Interlocks`]) and
//! the deadline policy ([`crate::DrivePolicy`]) in one place, so that the plant process and
//! the reference simulation apply exactly the same thing, and a lockstep run that trips
//! still equals `shaketable sim` bit for bit.
//!
//! After a trip every drive is ignored: the valve ramps to zero within `ramp_down_s`, and
//! the run ends once it is there ([`Guard::finished`]).

use serde::{Deserialize, Serialize};

use crate::drive_policy::DrivePolicy;
use crate::interlock::{Interlocks, SafetyConfig, Trip};
use crate::sensors::Measurements;

/// What the table did over the whole run, from cycle 0: a run is judged whole, the start
/// and any overshoot included, not only after a settling window. The guard sees every
/// cycle's measurement and every drive's reference, in the plant process and in the
/// reference simulation alike.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct WholeRun {
    /// Largest |ẍ_p| measured, m/s².
    pub acceleration_peak_m_s2: f64,
    /// The cycle it was measured at.
    pub acceleration_peak_cycle: u64,
    /// Largest |a_r| commanded (the reference after the input filter), m/s².
    pub reference_peak_m_s2: f64,
    /// Largest |a_r − ẍ_p| over the cycles whose drive came, m/s².
    pub tracking_error_max_m_s2: f64,
    /// `acceleration_peak_m_s2 / reference_peak_m_s2`: how far the table went past what it
    /// was asked (null when nothing was commanded).
    pub peak_ratio: Option<f64>,
}

impl WholeRun {
    /// The acceleration measured at cycle k, m/s².
    /// A non-finite value is left out (it trips the run; the peaks stay numbers, which
    /// JSON can carry).
    #[inline]
    pub fn measured(&mut self, k: u64, a_m_s2: f64) {
        if a_m_s2.is_finite() && a_m_s2.abs() > self.acceleration_peak_m_s2 {
            self.acceleration_peak_m_s2 = a_m_s2.abs();
            self.acceleration_peak_cycle = k;
        }
    }

    /// A drive's reference and the acceleration it answered, m/s².
    #[inline]
    pub fn commanded(&mut self, reference_m_s2: f64, a_m_s2: f64) {
        if reference_m_s2.is_finite() {
            self.reference_peak_m_s2 = self.reference_peak_m_s2.max(reference_m_s2.abs());
        }
        let e = (reference_m_s2 - a_m_s2).abs();
        if e.is_finite() {
            self.tracking_error_max_m_s2 = self.tracking_error_max_m_s2.max(e);
        }
    }

    /// With `peak_ratio` filled in.
    pub fn with_ratio(self) -> Self {
        Self {
            peak_ratio: (self.reference_peak_m_s2 > 0.0)
                .then(|| self.acceleration_peak_m_s2 / self.reference_peak_m_s2),
            ..self
        }
    }

    /// One line: the measured peak beside the commanded one (`rate_hz` for the time).
    pub fn render(&self, rate_hz: f64) -> String {
        let at_s = self.acceleration_peak_cycle as f64 / rate_hz;
        let ratio = self.with_ratio().peak_ratio.map_or_else(
            || "nothing commanded".to_owned(),
            |r| {
                format!(
                    "{r:.2}x the commanded peak {:.3} m/s2",
                    self.reference_peak_m_s2
                )
            },
        );
        format!(
            "max |a| {:.3} m/s2 at {at_s:.3} s, {ratio}; max |a_r - a| {:.3} m/s2",
            self.acceleration_peak_m_s2, self.tracking_error_max_m_s2
        )
    }
}

/// The guard of one run.
#[derive(Debug, Clone)]
pub struct Guard {
    interlocks: Interlocks,
    policy: DrivePolicy,
    /// Consecutive misses that trip `drive_stale`.
    stale_cycles: u32,
    trip: Option<Trip>,
    /// A stop from outside: ramp like a trip, but not a trip.
    stopping: bool,
    whole_run: WholeRun,
}

impl Guard {
    /// The guard for `safety` with the deadline policy `policy`.
    pub fn new(safety: &SafetyConfig, policy: DrivePolicy, rate_hz: f64) -> Self {
        let stale = (safety.drive_stale_s * rate_hz)
            .round()
            .clamp(1.0, u32::MAX as f64) as u32;
        Self {
            interlocks: Interlocks::new(safety, rate_hz),
            policy,
            stale_cycles: stale,
            trip: None,
            stopping: false,
            whole_run: WholeRun::default(),
        }
    }

    /// With the test's commanded peak, m/s² ([`Interlocks::with_commanded_peak`]).
    pub fn with_commanded_peak(mut self, peak_m_s2: f64) -> Self {
        self.interlocks = self.interlocks.with_commanded_peak(peak_m_s2);
        self
    }

    /// With the level in force watched ([`Interlocks::with_level_watch`]) when `watch`.
    pub fn with_level_watch(mut self, watch: bool) -> Self {
        if watch {
            self.interlocks = self.interlocks.with_level_watch();
        }
        self
    }

    /// The overshoot check from cycle `k` ([`Interlocks::with_overshoot_from`]).
    pub fn with_overshoot_from(mut self, k: u64) -> Self {
        self.interlocks = self.interlocks.with_overshoot_from(k);
        self
    }

    /// The measurements of cycle `k` (checked before the controller sees them).
    #[inline]
    pub fn measured(&mut self, k: u64, m: &Measurements) {
        self.whole_run.measured(k, m.acceleration_m_s2);
        if self.trip.is_none()
            && let Some(t) = self.interlocks.check_measurements(k, m)
        {
            self.trip(t);
        }
    }

    /// Drive(k) arrived in time: what the valve gets.
    #[inline]
    pub fn on_drive(
        &mut self,
        k: u64,
        drive: f64,
        reference_m_s2: f64,
        acceleration_m_s2: f64,
        controller_flags: u32,
    ) -> f64 {
        self.whole_run.commanded(reference_m_s2, acceleration_m_s2);
        if self.trip.is_none()
            && let Some(t) = self.interlocks.check_drive(
                k,
                drive,
                reference_m_s2,
                acceleration_m_s2,
                controller_flags,
            )
        {
            self.trip(t);
        }
        if self.trip.is_some() || self.stopping {
            self.policy.ramp()
        } else {
            self.policy.on_drive(k, drive)
        }
    }

    /// Drive(k) missed its deadline: hold, then ramp; a ramp of the hold is a trip
    /// (`drive_stale`: the controller or its link is gone).
    #[inline]
    pub fn on_miss(&mut self, k: u64, max_consecutive_misses: u32) -> f64 {
        let applied = self.policy.on_miss(k);
        let stale = self.stale_cycles.max(max_consecutive_misses + 1);
        if self.trip.is_none() && self.policy.consecutive() >= stale {
            let misses = self.policy.consecutive() as f64;
            self.trip(Trip::new("drive_stale", misses, f64::from(stale), k));
        }
        applied
    }

    /// A stop from outside (the operator, the supervisor, a peer's death): the valve ramps
    /// to zero like after a trip, but it is not a trip.
    pub fn stop(&mut self) {
        self.stopping = true;
    }

    /// Ramping to zero (a trip or a stop).
    pub fn ramping_to_stop(&self) -> bool {
        self.trip.is_some() || self.stopping
    }

    /// One step of the ramp without a drive (after a stop: not a deadline miss).
    #[inline]
    pub fn ramp(&mut self) -> f64 {
        self.policy.ramp()
    }

    fn trip(&mut self, t: Trip) {
        self.trip = Some(t);
    }

    /// An operator's trip from off the loop (`remote_stop`, `host_watchdog`): like an
    /// interlock's, the valve ramps to zero; the first trip stays the run's trip.
    pub fn operator_trip(&mut self, t: Trip) {
        if self.trip.is_none() {
            self.trip(t);
        }
    }

    /// The trip, if one happened.
    pub fn tripped(&self) -> Option<&Trip> {
        self.trip.as_ref()
    }

    /// Tripped or stopped, and the valve is at zero: the run is over.
    pub fn finished(&self) -> bool {
        self.ramping_to_stop() && self.policy.applied() == 0.0
    }

    /// The deadline policy (its counters).
    pub fn policy(&self) -> &DrivePolicy {
        &self.policy
    }

    /// The whole run so far: peaks from cycle 0.
    pub fn whole_run(&self) -> WholeRun {
        self.whole_run.with_ratio()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_whole_run_keeps_the_peaks_from_cycle_0() {
        // A reference of 3 m/s² at 50 Hz, sampled at 1 kHz (its peaks on the grid: k = 5 +
        // 10 n); the table overshoots threefold for the first 50 cycles, then follows.
        let mut g = Guard::new(
            &SafetyConfig::default(),
            DrivePolicy::new(5, 0.01, 1000.0),
            1000.0,
        );
        assert_eq!(g.whole_run().peak_ratio, None, "nothing commanded yet");
        for k in 0..1000u64 {
            let r = 3.0 * (std::f64::consts::TAU * 50.0 * k as f64 / 1000.0).sin();
            let a = if k < 50 { 3.0 * r } else { r };
            let m = Measurements {
                acceleration_m_s2: a,
                ..Measurements::default()
            };
            g.measured(k, &m);
            // Cycle 500's drive missed: measured, not commanded.
            if k != 500 {
                g.on_drive(k, 0.0, r, a, 0);
            }
        }
        // A non-finite sample (it trips the run) is no peak: the figures stay numbers.
        let inf = Measurements {
            acceleration_m_s2: f64::INFINITY,
            ..Measurements::default()
        };
        g.measured(1000, &inf);
        g.on_drive(1000, 0.0, f64::NAN, f64::INFINITY, 0);
        let w = g.whole_run();
        let close = |x: f64, want: f64| (x - want).abs() < 1e-9;
        assert!(close(w.acceleration_peak_m_s2, 9.0), "{w:?}");
        assert_eq!(w.acceleration_peak_cycle, 5, "the first peak");
        assert!(close(w.reference_peak_m_s2, 3.0), "{w:?}");
        assert!(close(w.peak_ratio.unwrap(), 3.0), "{w:?}");
        assert!(close(w.tracking_error_max_m_s2, 6.0), "{w:?}");
    }

    #[test]
    fn after_a_trip_drives_are_ignored_and_the_valve_ramps_to_zero_in_ramp_down_s() {
        // 1 kHz, ramp 0.01 s = 10 cycles.
        let mut g = Guard::new(
            &SafetyConfig::default(),
            DrivePolicy::new(5, 0.01, 1000.0),
            1000.0,
        );
        assert_eq!(g.on_drive(0, 0.5, 0.0, 0.0, 0), 0.5);
        // The controller commands more than the drive limit: trip, then ramp.
        let first = g.on_drive(1, 1.5, 0.0, 0.0, 0);
        assert_eq!(g.tripped().unwrap().signal, "drive");
        let want = 0.5 * (0.5 + 0.5 * (std::f64::consts::PI / 10.0).cos());
        assert!((first - want).abs() < 1e-12, "{first}");
        let mut n = 1;
        while !g.finished() {
            g.on_drive(1 + n, 0.9, 0.0, 0.0, 0);
            n += 1;
            assert!(n < 20);
        }
        assert_eq!(n, 10, "at zero after ramp_down_s");
        // The first trip is the one named; a later stop does not rename it.
        g.stop();
        assert_eq!(g.tripped().unwrap().cycle, 1);
    }

    #[test]
    fn a_drive_stream_that_stops_is_a_named_trip_after_the_hold() {
        // drive_stale_s 0.004 s at 1 kHz: 4 cycles.
        let safety = SafetyConfig {
            drive_stale_s: 0.004,
            ..SafetyConfig::default()
        };
        let mut g = Guard::new(&safety, DrivePolicy::new(3, 0.01, 1000.0), 1000.0);
        g.on_drive(0, 0.2, 0.0, 0.0, 0);
        for k in 1..=3 {
            assert_eq!(g.on_miss(k, 3), 0.2, "held");
            assert!(g.tripped().is_none());
        }
        g.on_miss(4, 3);
        let t = g.tripped().unwrap();
        assert_eq!(
            (t.signal.as_str(), t.value, t.limit, t.cycle),
            ("drive_stale", 4.0, 4.0, 4)
        );
        // A drive that comes back now does not reopen the valve.
        let a = g.on_drive(5, 0.9, 0.0, 0.0, 0);
        assert!((0.0..0.2).contains(&a));
    }

    #[test]
    fn a_stop_ramps_without_being_a_trip() {
        let mut g = Guard::new(
            &SafetyConfig::default(),
            DrivePolicy::new(3, 0.01, 1000.0),
            1000.0,
        );
        g.on_drive(0, -0.15, 0.0, 0.0, 0);
        g.stop();
        let first = g.on_drive(1, 0.5, 0.0, 0.0, 0);
        assert!((-0.15..-0.14).contains(&first), "{first}");
        for _ in 0..8 {
            assert!(g.ramp() < 0.0);
        }
        assert_eq!(g.ramp(), 0.0);
        assert!(g.finished() && g.tripped().is_none());
    }

    #[test]
    fn a_bad_measurement_trips_before_the_drive_is_applied() {
        let mut g = Guard::new(
            &SafetyConfig::default(),
            DrivePolicy::new(3, 0.0, 1000.0),
            1000.0,
        );
        g.on_drive(0, 0.3, 0.0, 0.0, 0);
        let m = Measurements {
            acceleration_m_s2: f64::NAN,
            ..Measurements::default()
        };
        g.measured(1, &m);
        assert_eq!(g.tripped().unwrap().signal, "acceleration_m_s2");
        // ramp_down_s 0: at zero at once.
        assert_eq!(g.on_drive(1, 0.3, 0.0, 0.0, 0), 0.0);
        assert!(g.finished());
    }

    /// A 3 m/s² test at 40 Hz and 10 kHz held at −12 dB (0.75 m/s²) for 4 s, the table at
    /// `ratio` × the level from 3 s on, the level watch on when `watch`: the trip.
    fn held_ladder(ratio: f64, watch: bool) -> Option<Trip> {
        let rate = 10_000.0;
        let mut g = Guard::new(
            &SafetyConfig::default(),
            DrivePolicy::new(5, 0.01, rate),
            rate,
        )
        .with_commanded_peak(3.0)
        .with_level_watch(watch);
        for k in 0..40_000u64 {
            let r = 0.75 * (std::f64::consts::TAU * 40.0 * k as f64 / rate).sin();
            let a = if k >= 30_000 { ratio * r } else { r };
            g.measured(
                k,
                &Measurements {
                    acceleration_m_s2: a,
                    ..Measurements::default()
                },
            );
            g.on_drive(k, 0.0, r, a, 0);
        }
        g.tripped().cloned()
    }

    #[test]
    fn a_table_past_a_held_ladder_level_trips_overshoot_at_that_level() {
        // The test's limit (3.75 m/s²) never sees 1.3 × 0.75 = 0.975 m/s²; the level watch,
        // armed at 1.25 × 0.75 = 0.9375, trips within the first half periods above it.
        assert_eq!(held_ladder(1.3, false), None);
        let t = held_ladder(1.3, true).expect("1.3x the level in force trips");
        assert_eq!(t.signal, "overshoot_m_s2");
        assert!((t.limit - 0.9375).abs() < 1e-3, "{}", t.limit);
        assert!((30_000..30_200).contains(&t.cycle), "{}", t.cycle);
        // Within the margin of the level: no trip.
        assert_eq!(held_ladder(1.2, true), None);
    }
}
