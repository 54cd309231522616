//! Sensor fault injection: `[[plant.faults]]`, a schedule of transducer failures applied to
//! what the plant publishes (after noise and the ADC), so that a real run shows what the
//! interlocks do with a broken sensor. Not part of the physics: an empty schedule (the
//! default) changes nothing.
//!
//! Each fault acts on one channel from `at_s` for `duration_s` (0: to the end of the run):
//! - `nan`, `inf`, `neg_inf`: the reading is NaN, +∞ or −∞ (a broken conversion);
//! - `stuck`: the reading keeps the value it had at `at_s` (a frozen converter or cable);
//! - `spike`: `value` is added to the reading (electrical interference).

use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, check_range};
use crate::sensors::Measurements;

/// The transducer a fault acts on (the names of `[plant.sensors]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultChannel {
    /// Table displacement, m.
    Displacement,
    /// Table velocity, m/s.
    Velocity,
    /// Table acceleration, m/s².
    Acceleration,
    /// Specimen acceleration, m/s².
    SpecimenAcceleration,
    /// Load pressure, Pa.
    LoadPressure,
    /// Spool position, A-equivalent.
    Spool,
}

/// What goes wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// The reading is NaN.
    Nan,
    /// The reading is +∞.
    Inf,
    /// The reading is −∞.
    NegInf,
    /// The reading keeps its value at the fault's start.
    Stuck,
    /// `value` is added to the reading.
    Spike,
}

/// One scheduled fault.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorFault {
    /// The channel.
    pub channel: FaultChannel,
    /// The failure.
    pub kind: FaultKind,
    /// Start, s from cycle 0.
    pub at_s: f64,
    /// Length, s; 0 lasts to the end of the run.
    #[serde(default)]
    pub duration_s: f64,
    /// `spike`: the offset added, in the channel's unit.
    #[serde(default)]
    pub value: f64,
}

/// A validated fault in cycles, with the stuck value it latched.
#[derive(Debug, Clone, Copy)]
struct Active {
    fault: SensorFault,
    from_cycle: u64,
    /// Exclusive; `u64::MAX` for the rest of the run.
    to_cycle: u64,
    held: Option<f64>,
}

/// The schedule of one run (allocation-free per cycle).
#[derive(Debug, Clone, Default)]
pub struct SensorFaults {
    faults: Vec<Active>,
}

impl SensorFaults {
    /// The schedule of `faults` at `rate_hz`; errors name `plant.faults[i].field`.
    pub fn new(faults: &[SensorFault], rate_hz: f64) -> Result<Self, ConfigError> {
        let mut out = Vec::with_capacity(faults.len());
        for (i, f) in faults.iter().enumerate() {
            let key = |n: &str| format!("plant.faults[{i}].{n}");
            check_range(&key("at_s"), f.at_s, 0.0, 1e7)?;
            check_range(&key("duration_s"), f.duration_s, 0.0, 1e7)?;
            check_range(&key("value"), f.value, -1e12, 1e12)?;
            let from_cycle = (f.at_s * rate_hz).round() as u64;
            let to_cycle = if f.duration_s == 0.0 {
                u64::MAX
            } else {
                from_cycle + ((f.duration_s * rate_hz).round() as u64).max(1)
            };
            out.push(Active {
                fault: *f,
                from_cycle,
                to_cycle,
                held: None,
            });
        }
        Ok(Self { faults: out })
    }

    /// No faults scheduled.
    pub fn is_empty(&self) -> bool {
        self.faults.is_empty()
    }

    /// Applies the faults active at cycle `k` to the readings `m`.
    #[inline]
    pub fn apply(&mut self, k: u64, m: &mut Measurements) {
        for a in &mut self.faults {
            if k < a.from_cycle || k >= a.to_cycle {
                continue;
            }
            let v = channel_mut(m, a.fault.channel);
            *v = match a.fault.kind {
                FaultKind::Nan => f64::NAN,
                FaultKind::Inf => f64::INFINITY,
                FaultKind::NegInf => f64::NEG_INFINITY,
                FaultKind::Stuck => *a.held.get_or_insert(*v),
                FaultKind::Spike => *v + a.fault.value,
            };
        }
    }
}

fn channel_mut(m: &mut Measurements, c: FaultChannel) -> &mut f64 {
    match c {
        FaultChannel::Displacement => &mut m.displacement_m,
        FaultChannel::Velocity => &mut m.velocity_m_s,
        FaultChannel::Acceleration => &mut m.acceleration_m_s2,
        FaultChannel::SpecimenAcceleration => &mut m.specimen_acceleration_m_s2,
        FaultChannel::LoadPressure => &mut m.load_pressure_pa,
        FaultChannel::Spool => &mut m.spool_a,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fault(kind: FaultKind, at_s: f64, duration_s: f64) -> SensorFault {
        SensorFault {
            channel: FaultChannel::Acceleration,
            kind,
            at_s,
            duration_s,
            value: 7.0,
        }
    }

    fn reading(a: f64) -> Measurements {
        Measurements {
            acceleration_m_s2: a,
            displacement_m: 0.5,
            ..Measurements::default()
        }
    }

    #[test]
    fn each_kind_acts_in_its_window_on_its_channel_only() {
        // 1 kHz: from cycle 10 for 5 cycles.
        for (kind, expect) in [
            (FaultKind::Nan, f64::NAN),
            (FaultKind::Inf, f64::INFINITY),
            (FaultKind::NegInf, f64::NEG_INFINITY),
            (FaultKind::Spike, 8.0),
        ] {
            let mut s = SensorFaults::new(&[fault(kind, 0.010, 0.005)], 1000.0).unwrap();
            for k in 0..20u64 {
                let mut m = reading(1.0);
                s.apply(k, &mut m);
                assert_eq!(m.displacement_m, 0.5);
                let inside = (10..15).contains(&k);
                let want = if inside { expect } else { 1.0 };
                assert_eq!(
                    m.acceleration_m_s2.to_bits(),
                    want.to_bits(),
                    "{kind:?} {k}"
                );
            }
        }
    }

    #[test]
    fn stuck_holds_the_reading_at_its_start_until_the_end_of_the_run() {
        let mut s = SensorFaults::new(&[fault(FaultKind::Stuck, 0.002, 0.0)], 1000.0).unwrap();
        let out: Vec<f64> = (0..6u64)
            .map(|k| {
                let mut m = reading(k as f64);
                s.apply(k, &mut m);
                m.acceleration_m_s2
            })
            .collect();
        assert_eq!(out, [0.0, 1.0, 2.0, 2.0, 2.0, 2.0]);
    }

    #[test]
    fn a_bad_field_is_named() {
        let e = SensorFaults::new(&[fault(FaultKind::Nan, -1.0, 0.0)], 1000.0).unwrap_err();
        assert!(e.to_string().contains("plant.faults[0].at_s"), "{e}");
        let mut f = fault(FaultKind::Spike, 1.0, 0.0);
        f.value = f64::NAN;
        let e = SensorFaults::new(&[fault(FaultKind::Nan, 1.0, 0.0), f], 1000.0).unwrap_err();
        assert!(e.to_string().contains("plant.faults[1].value"), "{e}");
    }

    #[test]
    fn the_toml_form_parses() {
        #[derive(Deserialize)]
        struct T {
            faults: Vec<SensorFault>,
        }
        let t: T = toml::from_str(
            "[[faults]]\nchannel = \"acceleration\"\nkind = \"neg_inf\"\nat_s = 2.5\n",
        )
        .unwrap();
        assert_eq!(t.faults[0].kind, FaultKind::NegInf);
        assert_eq!(t.faults[0].duration_s, 0.0);
    }
}
