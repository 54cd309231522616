//! Interlocks: the limit detectors and the error detector that whatever drives the valve
//! runs on every cycle, as commercial seismic controllers do (limit and error detectors on
//! every signal, an interlock chain to hydraulic shutdown). A trip is data — the signal, its
//! value, the limit and the cycle — and the valve then ramps to zero ([`crate::DrivePolicy`]).
//!
//! Checked per cycle, on what the controller sees and what it commands:
//! - limits on |displacement|, |velocity|, |acceleration|, |load pressure| and |drive|;
//! - a non-finite measurement or drive;
//! - the error detector: the RMS of the tracking error a_r − a (an exponentially weighted
//!   mean square over `error_window_s`) above `error_limit_m_s2` for longer than
//!   `error_hold_s` — the signature of an unstable loop, whose error oscillates;
//! - a frozen sensor: the acceleration bit for bit unchanged for `frozen_sensor_s`;
//! - a controller that reports its own safe stop, or a sweep outside its abort band.

use serde::{Deserialize, Serialize};

use crate::level_watch::LevelWatch;
use crate::sensors::Measurements;

/// What to do when the detector is lost during a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DetectorLoss {
    /// Keep running with the last good notch set (real time only; reported).
    Continue,
    /// Stop the run (ramp to zero).
    Stop,
}

/// `[safety]`: the interlock limits. Zero or a negative value turns a check off.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    /// |x_p| limit, m.
    pub displacement_limit_m: f64,
    /// |ẋ_p| limit, m/s.
    pub velocity_limit_m_s: f64,
    /// |ẍ_p| limit, m/s².
    pub acceleration_limit_m_s2: f64,
    /// |p_L| limit, Pa.
    pub load_pressure_limit_pa: f64,
    /// |u| limit on the commanded drive (normalised valve command).
    pub drive_limit: f64,
    /// Error detector: RMS of a_r − a above this, m/s².
    pub error_limit_m_s2: f64,
    /// Error detector: the RMS's averaging time constant, s.
    pub error_window_s: f64,
    /// Error detector: above the limit for longer than this trips, s.
    pub error_hold_s: f64,
    /// The acceleration unchanged bit for bit for this long trips (a stuck sensor), s.
    pub frozen_sensor_s: f64,
    /// No drive for this long trips `drive_stale` (the valve already ramps after
    /// `pipeline.max_consecutive_misses`; this ends the run), s. Longer than this machine's
    /// stalls (the longest miss runs measured are about 12 ms).
    pub drive_stale_s: f64,
    /// The detector died: continue with the last good notch set, or stop.
    pub on_detector_loss: DetectorLoss,
    /// Overshoot: |ẍ_p| above the test's commanded peak (the reference's own, from its
    /// definition) by more than this share trips `overshoot_m_s2` (≤ 0 turns it off).
    pub overshoot_margin: f64,
    /// Overshoot: so many cycles above the limit within `overshoot_window_s` trip (one
    /// sample over is a glitch, not a table past its command).
    pub overshoot_cycles: u32,
    /// Overshoot: the window the cycles above are counted in, s.
    pub overshoot_window_s: f64,
    /// Overshoot of the level in force, for a sine on a level ladder: the level's envelope
    /// steady for this long arms a limit of (1 + `overshoot_margin`) × that level
    /// ([`crate::level_watch`]), s (≤ 0 turns it off).
    pub overshoot_level_settle_s: f64,
}

impl Default for SafetyConfig {
    /// The `paper-eq35` bench. Limits at 90 % of the transducers' full scale (the emulator's
    /// defaults: LVDT ±0.1 m, velocity ±1 m/s, accelerometer ±50 m/s²), so a clipped sensor
    /// trips rather than lies; load pressure 20 MPa (supply 21 MPa). The 40 Hz 3 m/s² sine
    /// without notches has an error of up to 32 m/s² (RMS about 20): the error detector's
    /// limit sits above it.
    fn default() -> Self {
        Self {
            displacement_limit_m: 0.09,
            velocity_limit_m_s: 0.9,
            acceleration_limit_m_s2: 45.0,
            load_pressure_limit_pa: 20.0e6,
            drive_limit: 1.0,
            error_limit_m_s2: 30.0,
            error_window_s: 0.1,
            error_hold_s: 0.2,
            frozen_sensor_s: 0.05,
            drive_stale_s: 0.1,
            on_detector_loss: DetectorLoss::Stop,
            overshoot_margin: 0.25,
            overshoot_cycles: 3,
            overshoot_window_s: 0.05,
            overshoot_level_settle_s: 1.0,
        }
    }
}

impl SafetyConfig {
    /// The `hydraulic` preset: a table with a 0.3 A valve on 21 MPa; its clean 40 Hz run has
    /// an error RMS under 1 m/s², an unstable loop tens of m/s².
    pub fn hydraulic() -> Self {
        Self {
            error_limit_m_s2: 10.0,
            ..Self::default()
        }
    }

    /// Checks the values; the error names the key.
    pub fn validate(&self) -> Result<(), protocol::field::OutOfRange> {
        for (k, v) in [
            ("safety.displacement_limit_m", self.displacement_limit_m),
            ("safety.velocity_limit_m_s", self.velocity_limit_m_s),
            (
                "safety.acceleration_limit_m_s2",
                self.acceleration_limit_m_s2,
            ),
            ("safety.load_pressure_limit_pa", self.load_pressure_limit_pa),
            ("safety.drive_limit", self.drive_limit),
            ("safety.error_limit_m_s2", self.error_limit_m_s2),
            ("safety.error_hold_s", self.error_hold_s),
            ("safety.frozen_sensor_s", self.frozen_sensor_s),
            ("safety.overshoot_margin", self.overshoot_margin),
            (
                "safety.overshoot_level_settle_s",
                self.overshoot_level_settle_s,
            ),
        ] {
            protocol::field::require(k, v, !v.is_nan(), "a number (<= 0 turns the check off)")?;
        }
        protocol::field::positive("safety.error_window_s", self.error_window_s)?;
        protocol::field::positive("safety.overshoot_window_s", self.overshoot_window_s)?;
        protocol::field::in_range(
            "safety.overshoot_cycles",
            f64::from(self.overshoot_cycles),
            1.0,
            1e6,
        )?;
        Ok(())
    }
}

pub use protocol::Trip;

/// The interlocks' running state (allocation-free per cycle).
#[derive(Debug, Clone)]
pub struct Interlocks {
    cfg: SafetyConfig,
    /// EWMA coefficient of the error's mean square.
    alpha: f64,
    mean_square: f64,
    above_cycles: u64,
    hold_cycles: u64,
    last_acceleration_bits: u64,
    frozen_cycles: u64,
    frozen_limit_cycles: u64,
    /// (1 + `overshoot_margin`) × the commanded peak, m/s² (0: off).
    overshoot_limit_m_s2: f64,
    overshoot_window_cycles: u64,
    /// The first cycle the overshoot check runs (the reference's start).
    overshoot_from: u64,
    /// The cycle of the first overshoot in the current window, and the count in it.
    overshoot_since: u64,
    overshoot_count: u32,
    /// The test's commanded peak, m/s².
    test_peak_m_s2: f64,
    rate_hz: f64,
    /// The level in force's overshoot ([`Interlocks::with_level_watch`]).
    level: Option<LevelWatch>,
}

fn over(value: f64, limit: f64) -> bool {
    limit > 0.0 && (value.is_nan() || value.abs() > limit)
}

impl Interlocks {
    /// The interlocks of `cfg` at `rate_hz`.
    pub fn new(cfg: &SafetyConfig, rate_hz: f64) -> Self {
        let cycles = |s: f64| (s * rate_hz).round().max(1.0) as u64;
        Self {
            cfg: cfg.clone(),
            alpha: 1.0 - (-1.0 / (cfg.error_window_s * rate_hz).max(1.0)).exp(),
            mean_square: 0.0,
            above_cycles: 0,
            hold_cycles: cycles(cfg.error_hold_s),
            last_acceleration_bits: u64::MAX,
            frozen_cycles: 0,
            frozen_limit_cycles: cycles(cfg.frozen_sensor_s),
            overshoot_limit_m_s2: 0.0,
            overshoot_window_cycles: cycles(cfg.overshoot_window_s),
            overshoot_from: 0,
            overshoot_since: 0,
            overshoot_count: 0,
            test_peak_m_s2: 0.0,
            rate_hz,
            level: None,
        }
    }

    /// With the test's commanded peak |a_r|, m/s² (the reference's definition: a sine's
    /// amplitude, a record's largest sample): the overshoot limit is (1 + margin) times it.
    /// 0 (nothing commanded) or a margin ≤ 0 leaves the check off.
    pub fn with_commanded_peak(mut self, peak_m_s2: f64) -> Self {
        let m = self.cfg.overshoot_margin;
        self.overshoot_limit_m_s2 = if m > 0.0 && peak_m_s2.is_finite() && peak_m_s2 > 0.0 {
            self.test_peak_m_s2 = peak_m_s2;
            (1.0 + m) * peak_m_s2
        } else {
            0.0
        };
        self
    }

    /// With the overshoot of the level in force watched as well ([`crate::level_watch`]):
    /// for a sine that starts on a level ladder, whose held level the test's limit does not
    /// see. After [`Self::with_commanded_peak`]; off when the overshoot check or
    /// `overshoot_level_settle_s` is.
    pub fn with_level_watch(mut self) -> Self {
        let settle_s = self.cfg.overshoot_level_settle_s;
        self.level = (self.overshoot_limit_m_s2 > 0.0 && settle_s > 0.0).then(|| {
            LevelWatch::new(
                self.rate_hz,
                self.test_peak_m_s2,
                self.cfg.overshoot_margin,
                settle_s,
            )
        });
        self
    }

    /// The overshoot check runs from cycle `k` on, the reference's start: before it the
    /// motion is the detector's identification, which the reference's peak does not
    /// describe (a 0.5 m/s² sweep after an identification that moves the table by more);
    /// the acceleration limit and the error detector guard it.
    pub fn with_overshoot_from(mut self, k: u64) -> Self {
        self.overshoot_from = k;
        self
    }

    /// The overshoot limit, m/s² (0: off).
    pub fn overshoot_limit_m_s2(&self) -> f64 {
        self.overshoot_limit_m_s2
    }

    /// The configuration.
    pub fn config(&self) -> &SafetyConfig {
        &self.cfg
    }

    /// The measurements of cycle `k` (what the controller will see).
    #[inline]
    pub fn check_measurements(&mut self, k: u64, m: &Measurements) -> Option<Trip> {
        let trip = |signal: &str, value: f64, limit: f64| Some(Trip::new(signal, value, limit, k));
        let c = &self.cfg;
        for (name, v, limit) in [
            ("displacement_m", m.displacement_m, c.displacement_limit_m),
            ("velocity_m_s", m.velocity_m_s, c.velocity_limit_m_s),
            (
                "acceleration_m_s2",
                m.acceleration_m_s2,
                c.acceleration_limit_m_s2,
            ),
            (
                "load_pressure_pa",
                m.load_pressure_pa,
                c.load_pressure_limit_pa,
            ),
        ] {
            if !v.is_finite() {
                return trip(name, v, limit);
            }
            if over(v, limit) {
                return trip(name, v, limit);
            }
        }
        if c.frozen_sensor_s > 0.0 {
            let bits = m.acceleration_m_s2.to_bits();
            if bits == self.last_acceleration_bits {
                self.frozen_cycles += 1;
                if self.frozen_cycles >= self.frozen_limit_cycles {
                    return trip("frozen_sensor", m.acceleration_m_s2, c.frozen_sensor_s);
                }
            } else {
                self.frozen_cycles = 0;
                self.last_acceleration_bits = bits;
            }
        }
        let limit = match self.level.as_ref().map(LevelWatch::limit_m_s2) {
            Some(level) if level > 0.0 => level.min(self.overshoot_limit_m_s2),
            _ => self.overshoot_limit_m_s2,
        };
        if limit > 0.0 && k >= self.overshoot_from && m.acceleration_m_s2.abs() > limit {
            if self.overshoot_count == 0 || k >= self.overshoot_since + self.overshoot_window_cycles
            {
                self.overshoot_since = k;
                self.overshoot_count = 0;
            }
            self.overshoot_count += 1;
            if self.overshoot_count >= c.overshoot_cycles {
                return trip("overshoot_m_s2", m.acceleration_m_s2, limit);
            }
        }
        None
    }

    /// Drive(k) as commanded, with the reference it answers and the acceleration measured
    /// at kT, and the drive's [`protocol::flags`]: `controller_fault` when the controller
    /// reports its safe stop, `sine_abort` when its sine control left the abort band,
    /// `random_abort` when its random test did.
    #[inline]
    pub fn check_drive(
        &mut self,
        k: u64,
        drive: f64,
        reference_m_s2: f64,
        acceleration_m_s2: f64,
        controller_flags: u32,
    ) -> Option<Trip> {
        let trip = |signal: &str, value: f64, limit: f64| Some(Trip::new(signal, value, limit, k));
        let c = &self.cfg;
        if let Some(level) = self.level.as_mut()
            && k >= self.overshoot_from
        {
            level.reference(reference_m_s2);
        }
        if controller_flags & protocol::flags::SAFE_STOP != 0 {
            return trip("controller_fault", drive, 0.0);
        }
        if controller_flags & protocol::flags::SINE_ABORT != 0 {
            return trip("sine_abort", drive, 0.0);
        }
        if controller_flags & protocol::flags::RANDOM_ABORT != 0 {
            return trip("random_abort", drive, 0.0);
        }
        if !drive.is_finite() || over(drive, c.drive_limit) {
            return trip("drive", drive, c.drive_limit);
        }
        if c.error_limit_m_s2 > 0.0 {
            let e = reference_m_s2 - acceleration_m_s2;
            if !e.is_finite() {
                return trip("tracking_error_m_s2", e, c.error_limit_m_s2);
            }
            self.mean_square += self.alpha * (e * e - self.mean_square);
            let rms = self.mean_square.sqrt();
            if rms > c.error_limit_m_s2 {
                self.above_cycles += 1;
                if self.above_cycles >= self.hold_cycles {
                    return trip("tracking_error_rms_m_s2", rms, c.error_limit_m_s2);
                }
            } else {
                self.above_cycles = 0;
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quiet() -> Measurements {
        Measurements {
            displacement_m: 0.01,
            velocity_m_s: 0.1,
            acceleration_m_s2: 1.0,
            ..Measurements::default()
        }
    }

    #[test]
    fn each_limit_names_its_signal_value_and_cycle() {
        let cfg = SafetyConfig {
            displacement_limit_m: 0.2,
            velocity_limit_m_s: 2.0,
            acceleration_limit_m_s2: 200.0,
            load_pressure_limit_pa: 1e6,
            ..SafetyConfig::default()
        };
        let mut i = Interlocks::new(&cfg, 1000.0);
        assert_eq!(i.check_measurements(0, &quiet()), None);
        let cases = [
            (
                Measurements {
                    displacement_m: -0.25,
                    ..quiet()
                },
                "displacement_m",
                0.2,
            ),
            (
                Measurements {
                    velocity_m_s: 2.5,
                    ..quiet()
                },
                "velocity_m_s",
                2.0,
            ),
            (
                Measurements {
                    acceleration_m_s2: 201.0,
                    ..quiet()
                },
                "acceleration_m_s2",
                200.0,
            ),
            (
                Measurements {
                    load_pressure_pa: 2e6,
                    ..quiet()
                },
                "load_pressure_pa",
                1e6,
            ),
        ];
        for (k, (m, name, limit)) in cases.into_iter().enumerate() {
            let t = i.check_measurements(k as u64 + 1, &m).expect(name);
            assert_eq!(
                (t.signal.as_str(), t.limit, t.cycle),
                (name, limit, k as u64 + 1)
            );
        }
        let nan = Measurements {
            acceleration_m_s2: f64::NAN,
            ..quiet()
        };
        assert_eq!(
            i.check_measurements(9, &nan).unwrap().signal,
            "acceleration_m_s2"
        );
        let inf = Measurements {
            velocity_m_s: f64::NEG_INFINITY,
            ..quiet()
        };
        assert_eq!(
            i.check_measurements(9, &inf).unwrap().signal,
            "velocity_m_s"
        );
        assert_eq!(i.check_drive(3, 1.5, 0.0, 0.0, 0).unwrap().signal, "drive");
        assert_eq!(
            i.check_drive(3, f64::NAN, 0.0, 0.0, 0).unwrap().signal,
            "drive"
        );
        assert_eq!(
            i.check_drive(3, 0.1, 0.0, 0.0, protocol::flags::SAFE_STOP)
                .unwrap()
                .signal,
            "controller_fault"
        );
        assert_eq!(
            i.check_drive(3, 0.1, 0.0, 0.0, protocol::flags::SINE_ABORT)
                .unwrap()
                .signal,
            "sine_abort"
        );
        assert_eq!(
            i.check_drive(3, 0.1, 0.0, 0.0, protocol::flags::RANDOM_ABORT)
                .unwrap()
                .signal,
            "random_abort"
        );
    }

    #[test]
    fn the_error_detector_trips_on_a_sustained_oscillation_not_on_peaks() {
        // 1 kHz, window 0.1 s, hold 0.2 s, limit 30 m/s² RMS.
        let cfg = SafetyConfig::default();
        let rate = 1000.0;
        // A 40 Hz error of amplitude 32 (RMS 22.6, peaks above 30): never trips.
        let mut i = Interlocks::new(&cfg, rate);
        for k in 0..5000u64 {
            let e = 32.0 * (std::f64::consts::TAU * 40.0 * k as f64 / rate).sin();
            assert_eq!(i.check_drive(k, 0.1, e, 0.0, 0), None, "cycle {k}");
        }
        // Amplitude 60 (RMS 42.4) from cycle 0: the EWMA crosses 30 RMS after
        // -ln(1 - (30/42.4)^2)·τ ≈ 0.69·0.1 s = 69 ms, then the hold of 0.2 s.
        let mut i = Interlocks::new(&cfg, rate);
        let tripped = (0..5000u64)
            .find_map(|k| {
                let e = 60.0 * (std::f64::consts::TAU * 40.0 * k as f64 / rate).sin();
                i.check_drive(k, 0.1, e, 0.0, 0)
            })
            .expect("trips");
        assert_eq!(tripped.signal, "tracking_error_rms_m_s2");
        let t_s = tripped.cycle as f64 / rate;
        assert!((0.25..0.30).contains(&t_s), "tripped at {t_s} s");
    }

    #[test]
    fn a_stuck_sensor_trips_after_its_time_and_a_live_one_never() {
        let cfg = SafetyConfig::default(); // 0.05 s
        let mut i = Interlocks::new(&cfg, 1000.0);
        for k in 0..1000u64 {
            let m = Measurements {
                acceleration_m_s2: (k as f64).sin(),
                ..quiet()
            };
            assert_eq!(i.check_measurements(k, &m), None);
        }
        let stuck = Measurements {
            acceleration_m_s2: 0.5,
            ..quiet()
        };
        let t = (1000..2000u64)
            .find_map(|k| i.check_measurements(k, &stuck))
            .unwrap();
        assert_eq!(t.signal, "frozen_sensor");
        assert_eq!(t.cycle, 1000 + 50);
    }

    #[test]
    fn a_zero_limit_turns_its_check_off() {
        let cfg = SafetyConfig {
            acceleration_limit_m_s2: 0.0,
            error_limit_m_s2: 0.0,
            frozen_sensor_s: 0.0,
            ..SafetyConfig::default()
        };
        let mut i = Interlocks::new(&cfg, 1000.0);
        let m = Measurements {
            acceleration_m_s2: 1e6,
            ..quiet()
        };
        for k in 0..500 {
            assert_eq!(i.check_measurements(k, &m), None);
            assert_eq!(i.check_drive(k, 0.1, 1e6, 0.0, 0), None);
        }
    }

    /// A 40 Hz sine of `ratio` × a 3 m/s² command at 10 kHz for 0.5 s, plus one sample of
    /// `spike` × at cycle 100: the first trip.
    fn sine_at(ratio: f64, spike: f64, cfg: &SafetyConfig, peak: f64) -> Option<Trip> {
        let mut i = Interlocks::new(cfg, 10_000.0).with_commanded_peak(peak);
        (0..5_000u64).find_map(|k| {
            let a = if k == 100 {
                spike * 3.0
            } else {
                ratio * 3.0 * (std::f64::consts::TAU * 40.0 * k as f64 / 1e4).sin()
            };
            let m = Measurements {
                acceleration_m_s2: a,
                ..quiet()
            };
            i.check_measurements(k, &m)
        })
    }

    #[test]
    fn a_table_past_its_command_by_the_margin_trips_overshoot() {
        let cfg = SafetyConfig::default();
        let t = sine_at(1.3, 0.0, &cfg, 3.0).expect("1.3x trips");
        assert_eq!(t.signal, "overshoot_m_s2");
        assert!((t.limit - 3.75).abs() < 1e-12, "{}", t.limit);
        assert!(t.value.abs() > 3.75, "{}", t.value);
        // Within the first two half periods above the limit (12.5 ms at 40 Hz).
        assert!(t.cycle < 200, "{}", t.cycle);
        // Within the margin, and a single sample over it, are no overshoot.
        assert_eq!(sine_at(1.2, 0.0, &cfg, 3.0), None);
        assert_eq!(sine_at(1.0, 2.0, &cfg, 3.0), None);
        // Off: nothing commanded, or no margin.
        assert_eq!(sine_at(1.3, 0.0, &cfg, 0.0), None);
        let off = SafetyConfig {
            overshoot_margin: 0.0,
            ..SafetyConfig::default()
        };
        assert_eq!(sine_at(1.3, 0.0, &off, 3.0), None);
        let bad = SafetyConfig {
            overshoot_cycles: 0,
            ..SafetyConfig::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "safety.overshoot_cycles");
    }

    #[test]
    fn the_overshoot_check_starts_with_the_reference() {
        // 1.3x from cycle 0, the reference starting at cycle 3000: the trip comes after it.
        let mut i = Interlocks::new(&SafetyConfig::default(), 10_000.0)
            .with_commanded_peak(3.0)
            .with_overshoot_from(3000);
        let t = (0..5_000u64)
            .find_map(|k| {
                let a = 1.3 * 3.0 * (std::f64::consts::TAU * 40.0 * k as f64 / 1e4).sin();
                let m = Measurements {
                    acceleration_m_s2: a,
                    ..quiet()
                };
                i.check_measurements(k, &m)
            })
            .expect("trips once armed");
        assert!((3000..3200).contains(&t.cycle), "{}", t.cycle);
    }
}
