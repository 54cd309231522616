//! A measurement signal added at the valve, after the notches (where the loop is broken
//! for its margins): a multi-sine Σ aᵢ sin(2π fᵢ (t − t₀) + φᵢ) from `start_s`, for
//! `shaketable margins`. Off (no tones) unless configured; it never touches the reference.
//! The loop gain at fᵢ is then L = −C/U, with U the valve command and C = U − injection the
//! controller's own part (the notch cascade's output).

use serde::{Deserialize, Serialize};

use crate::error::ControllerConfigError;

/// One tone.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InjectionTone {
    /// Frequency, Hz.
    pub f_hz: f64,
    /// Amplitude, drive units (normalised valve command).
    pub amplitude: f64,
    /// Phase at `start_s`, rad.
    #[serde(default)]
    pub phase_rad: f64,
}

/// `[controller.valve_injection]`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ValveInjection {
    /// Start, s from cycle 0.
    pub start_s: f64,
    /// The tones (none: off).
    pub tones: Vec<InjectionTone>,
}

impl ValveInjection {
    /// Checks every field; errors name `controller.valve_injection.…`.
    pub fn validate(&self, rate_hz: f64) -> Result<(), ControllerConfigError> {
        use protocol::field::in_range;
        let k = "controller.valve_injection";
        in_range(&format!("{k}.start_s"), self.start_s, 0.0, 1e7)?;
        for (i, t) in self.tones.iter().enumerate() {
            in_range(&format!("{k}.tones[{i}].f_hz"), t.f_hz, 0.0, 0.5 * rate_hz)?;
            in_range(&format!("{k}.tones[{i}].amplitude"), t.amplitude, 0.0, 1.0)?;
            in_range(&format!("{k}.tones[{i}].phase_rad"), t.phase_rad, -1e3, 1e3)?;
        }
        Ok(())
    }

    /// The signal at `t_s` (0 before `start_s` or without tones). No allocation.
    #[inline]
    pub fn value(&self, t_s: f64) -> f64 {
        if self.tones.is_empty() || t_s < self.start_s {
            return 0.0;
        }
        let t = t_s - self.start_s;
        self.tones
            .iter()
            .map(|x| x.amplitude * (core::f64::consts::TAU * x.f_hz * t + x.phase_rad).sin())
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn silent_before_its_start_and_the_sum_of_its_tones_after() {
        let inj = ValveInjection {
            start_s: 1.0,
            tones: vec![
                InjectionTone {
                    f_hz: 10.0,
                    amplitude: 0.1,
                    phase_rad: 0.0,
                },
                InjectionTone {
                    f_hz: 25.0,
                    amplitude: 0.02,
                    phase_rad: 1.0,
                },
            ],
        };
        assert_eq!(inj.value(0.999), 0.0);
        let t = 1.0123;
        let want = 0.1 * (std::f64::consts::TAU * 10.0 * 0.0123).sin()
            + 0.02 * (std::f64::consts::TAU * 25.0 * 0.0123 + 1.0).sin();
        assert!((inj.value(t) - want).abs() < 1e-12);
        assert!(inj.validate(10_000.0).is_ok());
        let mut bad = inj.clone();
        bad.tones[1].f_hz = 6000.0;
        let e = bad.validate(10_000.0).unwrap_err().to_string();
        assert!(
            e.contains("controller.valve_injection.tones[1].f_hz"),
            "{e}"
        );
        assert_eq!(ValveInjection::default().value(5.0), 0.0);
    }
}
