//! The target PSD of a random test: breakpoints in (m/s²)²/Hz joined by straight lines on
//! log–log axes (constant dB/octave), as vibration test standards write them (MIL-STD-810,
//! IEC 60068-2-64): each breakpoint gives either its level or the slope from the one before.

use serde::{Deserialize, Serialize};

use crate::error::ControllerConfigError;

/// One breakpoint of `[controller.reference] profile`: `{ frequency_hz, psd_m2_s4_hz }`, or
/// `{ frequency_hz, db_per_octave }` (the slope from the breakpoint before, its level
/// following from it). The first breakpoint gives a level.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PsdBreakpoint {
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// Level, (m/s²)²/Hz.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub psd_m2_s4_hz: Option<f64>,
    /// Slope from the breakpoint before, dB/octave.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub db_per_octave: Option<f64>,
}

/// A resolved target PSD: every breakpoint's level known.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    /// (frequency Hz, level (m/s²)²/Hz), ascending in frequency.
    points: Vec<(f64, f64)>,
}

/// 10·log10(2): dB per octave per unit of the log–log exponent.
const DB_PER_OCTAVE_PER_EXPONENT: f64 = 3.010_299_956_639_812;

impl Profile {
    /// Resolves `breakpoints` (the error names `controller.reference.profile[i]`).
    pub fn new(breakpoints: &[PsdBreakpoint]) -> Result<Self, ControllerConfigError> {
        let err = |i: usize, reason: String| ControllerConfigError {
            field: format!("controller.reference.profile[{i}]"),
            reason,
        };
        if breakpoints.len() < 2 {
            return Err(ControllerConfigError {
                field: "controller.reference.profile".into(),
                reason: format!(
                    "{} breakpoint(s); a band needs at least two",
                    breakpoints.len()
                ),
            });
        }
        let mut points: Vec<(f64, f64)> = Vec::with_capacity(breakpoints.len());
        for (i, b) in breakpoints.iter().enumerate() {
            let f = b.frequency_hz;
            if !(f.is_finite() && f > 0.0) {
                return Err(err(i, format!("frequency_hz {f} must be > 0 Hz")));
            }
            if let Some(&(f_prev, _)) = points.last()
                && f <= f_prev
            {
                return Err(err(
                    i,
                    format!("frequency_hz {f} must be above the breakpoint before ({f_prev} Hz)"),
                ));
            }
            let level = match (b.psd_m2_s4_hz, b.db_per_octave, points.last()) {
                (Some(_), Some(_), _) => {
                    return Err(err(
                        i,
                        "give psd_m2_s4_hz or db_per_octave, not both".into(),
                    ));
                }
                (None, None, _) => {
                    return Err(err(i, "needs psd_m2_s4_hz or db_per_octave".into()));
                }
                (None, Some(_), None) => {
                    return Err(err(
                        i,
                        "the first breakpoint gives a level (psd_m2_s4_hz), not a slope".into(),
                    ));
                }
                (Some(p), None, _) => p,
                (None, Some(s), Some(&(f_prev, p_prev))) => {
                    if !(s.is_finite() && s.abs() <= 60.0) {
                        return Err(err(i, format!("db_per_octave {s} must be within ±60")));
                    }
                    p_prev * (f / f_prev).powf(s / DB_PER_OCTAVE_PER_EXPONENT)
                }
            };
            if !(level.is_finite() && level > 0.0 && level < 1e8) {
                return Err(err(
                    i,
                    format!("its level {level} (m/s²)²/Hz must be > 0 and < 1e8"),
                ));
            }
            points.push((f, level));
        }
        Ok(Self { points })
    }

    /// The band, Hz.
    pub fn band_hz(&self) -> (f64, f64) {
        (self.points[0].0, self.points[self.points.len() - 1].0)
    }

    /// The breakpoints with their levels, (Hz, (m/s²)²/Hz).
    pub fn points(&self) -> &[(f64, f64)] {
        &self.points
    }

    /// The target at `f_hz`, (m/s²)²/Hz: log–log between breakpoints, 0 outside the band.
    pub fn level(&self, f_hz: f64) -> f64 {
        let (lo, hi) = self.band_hz();
        if !(lo..=hi).contains(&f_hz) {
            return 0.0;
        }
        let i = self
            .points
            .windows(2)
            .position(|w| f_hz <= w[1].0)
            .unwrap_or(self.points.len() - 2);
        let ((f0, p0), (f1, p1)) = (self.points[i], self.points[i + 1]);
        p0 * (f_hz / f0).powf((p1 / p0).ln() / (f1 / f0).ln())
    }

    /// The slope of segment `i` (breakpoint i to i + 1), dB/octave.
    pub fn slope_db_per_octave(&self, i: usize) -> f64 {
        let ((f0, p0), (f1, p1)) = (self.points[i], self.points[i + 1]);
        (p1 / p0).ln() / (f1 / f0).ln() * DB_PER_OCTAVE_PER_EXPONENT
    }

    /// The rms over the band, m/s²: the square root of the PSD's integral, each segment's
    /// in closed form (∫ p0 (f/f0)^b df = p0 f0 ((f1/f0)^(b+1) − 1)/(b + 1), or
    /// p0 f0 ln(f1/f0) for b = −1).
    pub fn rms_m_s2(&self) -> f64 {
        self.points
            .windows(2)
            .map(|w| {
                let ((f0, p0), (f1, p1)) = (w[0], w[1]);
                let b = (p1 / p0).ln() / (f1 / f0).ln();
                if (b + 1.0).abs() < 1e-12 {
                    p0 * f0 * (f1 / f0).ln()
                } else {
                    p0 * f0 * ((f1 / f0).powf(b + 1.0) - 1.0) / (b + 1.0)
                }
            })
            .sum::<f64>()
            .sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn level(f: f64, p: f64) -> PsdBreakpoint {
        PsdBreakpoint {
            frequency_hz: f,
            psd_m2_s4_hz: Some(p),
            db_per_octave: None,
        }
    }

    fn slope(f: f64, s: f64) -> PsdBreakpoint {
        PsdBreakpoint {
            frequency_hz: f,
            psd_m2_s4_hz: None,
            db_per_octave: Some(s),
        }
    }

    #[test]
    fn a_slope_in_db_per_octave_doubles_the_level_every_octave_at_3_db() {
        // +3 dB/oct from 10 to 40 Hz: two octaves, 10^(6/10) = 3.98 times the level.
        let p = Profile::new(&[level(10.0, 0.01), slope(40.0, 3.0), level(200.0, 0.0398)]).unwrap();
        let at_40 = p.points()[1].1;
        assert!((at_40 / 0.01 - 10f64.powf(0.6)).abs() < 1e-12, "{at_40}");
        assert!((p.level(20.0) / 0.01 - 10f64.powf(0.3)).abs() < 1e-12);
        assert!((p.slope_db_per_octave(0) - 3.0).abs() < 1e-12);
        assert_eq!((p.level(9.99), p.level(200.01)), (0.0, 0.0));
        // -6 dB/oct halves the amplitude every octave.
        let q = Profile::new(&[level(100.0, 1.0), slope(400.0, -6.0)]).unwrap();
        assert!((q.level(200.0) - 10f64.powf(-0.6)).abs() < 1e-12);
    }

    #[test]
    fn the_rms_in_closed_form_matches_a_numerical_integral() {
        // A flat 0.04 (m/s²)²/Hz over 10–200 Hz: rms = √(0.04 · 190) = 2.757 m/s².
        let flat = Profile::new(&[level(10.0, 0.04), level(200.0, 0.04)]).unwrap();
        assert!((flat.rms_m_s2() - (0.04f64 * 190.0).sqrt()).abs() < 1e-12);
        // A shaped profile, including a −3 dB/oct segment (b = −1, the logarithm's case),
        // against the trapezoidal rule on 10⁶ points.
        let p = Profile::new(&[
            level(10.0, 0.01),
            slope(20.0, 6.0),
            level(100.0, 0.04),
            slope(200.0, -DB_PER_OCTAVE_PER_EXPONENT),
        ])
        .unwrap();
        let (lo, hi) = p.band_hz();
        let n = 1_000_000;
        let h = (hi - lo) / n as f64;
        let sum: f64 = (0..=n)
            .map(|i| {
                let w = if i == 0 || i == n { 0.5 } else { 1.0 };
                w * p.level(lo + i as f64 * h)
            })
            .sum();
        let numeric = (sum * h).sqrt();
        assert!(
            (p.rms_m_s2() / numeric - 1.0).abs() < 1e-8,
            "{} against {numeric}",
            p.rms_m_s2()
        );
    }

    #[test]
    fn a_bad_breakpoint_is_named() {
        let e = Profile::new(&[level(10.0, 0.01)]).unwrap_err();
        assert_eq!(e.field, "controller.reference.profile");
        let e = Profile::new(&[slope(10.0, 3.0), level(20.0, 0.1)]).unwrap_err();
        assert_eq!(e.field, "controller.reference.profile[0]");
        let e = Profile::new(&[level(10.0, 0.01), level(5.0, 0.1)]).unwrap_err();
        assert_eq!(e.field, "controller.reference.profile[1]");
        let both = PsdBreakpoint {
            db_per_octave: Some(3.0),
            ..level(20.0, 0.1)
        };
        let e = Profile::new(&[level(10.0, 0.01), both]).unwrap_err();
        assert!(e.reason.contains("not both"), "{e}");
        let e = Profile::new(&[level(10.0, -1.0), level(20.0, 0.1)]).unwrap_err();
        assert_eq!(e.field, "controller.reference.profile[0]");
    }
}
