//! Drift schedule: steps and ramps of a plant parameter during a run, so the resonances
//! move as they do in a real test (paper section 1: the resonance frequency varies).

use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, check_range};

/// Which parameter an event moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum DriftParam {
    /// Specimen stiffness K, N/m (hydraulic model).
    #[serde(rename = "specimen_stiffness_n_m")]
    SpecimenStiffness,
    /// Specimen mass m_s, kg (hydraulic model).
    #[serde(rename = "specimen_mass_kg")]
    SpecimenMass,
    /// Natural frequency of pole factor `index`, Hz (factored transfer-function models).
    #[serde(rename = "pole_f_hz")]
    PoleFrequency,
    /// Damping ratio of pole factor `index` (factored transfer-function models).
    #[serde(rename = "pole_zeta")]
    PoleDamping,
    /// Natural frequency of zero factor `index`, Hz (factored transfer-function models).
    #[serde(rename = "zero_f_hz")]
    ZeroFrequency,
    /// Damping ratio of zero factor `index` (factored transfer-function models). A zero at
    /// a pole's frequency and damping hides the mode; raising its damping makes the mode
    /// appear (its residue grows: a specimen that starts to rock), lowering it back fades
    /// the mode out.
    #[serde(rename = "zero_zeta")]
    ZeroDamping,
}

impl DriftParam {
    /// The factor parameter a transfer-function model moves, if this is one.
    pub fn factor(self) -> Option<crate::tf::Factor> {
        use crate::tf::Factor;
        match self {
            Self::PoleFrequency => Some(Factor::PoleFrequency),
            Self::PoleDamping => Some(Factor::PoleDamping),
            Self::ZeroFrequency => Some(Factor::ZeroFrequency),
            Self::ZeroDamping => Some(Factor::ZeroDamping),
            Self::SpecimenStiffness | Self::SpecimenMass => None,
        }
    }
}

/// One event: from `at_s`, move `param` linearly to `to` over `ramp_s` (0: a step).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriftEvent {
    /// The parameter.
    pub param: DriftParam,
    /// Factor index for `pole_f_hz`, `pole_zeta`, `zero_f_hz` and `zero_zeta`.
    #[serde(default)]
    pub index: usize,
    /// Start time, s from cycle 0.
    pub at_s: f64,
    /// Final value, in the parameter's unit.
    pub to: f64,
    /// Ramp duration, s; 0 makes a step.
    #[serde(default)]
    pub ramp_s: f64,
}

/// A validated event with its start value resolved.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Segment {
    pub param: DriftParam,
    pub index: usize,
    pub t0_s: f64,
    pub t1_s: f64,
    pub from: f64,
    pub to: f64,
    pub done: bool,
}

impl Segment {
    /// The value at `t_s`, or None before the start or once finished.
    pub fn value_at(&mut self, t_s: f64) -> Option<f64> {
        if self.done || t_s < self.t0_s {
            return None;
        }
        if t_s >= self.t1_s {
            self.done = true;
            return Some(self.to);
        }
        let u = (t_s - self.t0_s) / (self.t1_s - self.t0_s);
        Some(self.from + u * (self.to - self.from))
    }
}

/// Resolves `events` against the initial values `initial(param, index)`, checking fields.
pub(crate) fn resolve(
    events: &[DriftEvent],
    mut initial: impl FnMut(DriftParam, usize) -> Option<f64>,
) -> Result<Vec<Segment>, ConfigError> {
    let mut order: Vec<usize> = (0..events.len()).collect();
    for (i, e) in events.iter().enumerate() {
        let f = |n: &str| format!("plant.schedule[{i}].{n}");
        check_range(&f("at_s"), e.at_s, 0.0, 1e7)?;
        check_range(&f("ramp_s"), e.ramp_s, 0.0, 1e7)?;
        match e.param {
            DriftParam::PoleFrequency | DriftParam::ZeroFrequency => {
                check_range(&f("to"), e.to, 1e-3, 1e5)?
            }
            DriftParam::PoleDamping => check_range(&f("to"), e.to, 1e-4, 10.0)?,
            DriftParam::ZeroDamping => check_range(&f("to"), e.to, 0.0, 10.0)?,
            _ => check_range(&f("to"), e.to, 1e-9, 1e12)?,
        };
        if initial(e.param, e.index).is_none() {
            return Err(ConfigError::invalid(
                f("param"),
                format!(
                    "{:?} (index {}) does not exist in this plant model",
                    e.param, e.index
                ),
            ));
        }
    }
    order.sort_by(|a, b| events[*a].at_s.total_cmp(&events[*b].at_s));
    let mut segments: Vec<Segment> = Vec::with_capacity(events.len());
    for i in order {
        let e = events[i];
        let previous = segments
            .iter()
            .rev()
            .find(|s| s.param == e.param && s.index == e.index);
        if let Some(p) = previous
            && e.at_s < p.t1_s
        {
            return Err(ConfigError::invalid(
                format!("plant.schedule[{i}].at_s"),
                format!(
                    "starts at {} s, before the previous event on the same parameter ends at {} s",
                    e.at_s, p.t1_s
                ),
            ));
        }
        let from = previous
            .map(|p| p.to)
            .or_else(|| initial(e.param, e.index))
            .unwrap_or(e.to);
        segments.push(Segment {
            param: e.param,
            index: e.index,
            t0_s: e.at_s,
            t1_s: e.at_s + e.ramp_s,
            from,
            to: e.to,
            done: false,
        });
    }
    Ok(segments)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(at_s: f64, to: f64, ramp_s: f64) -> DriftEvent {
        DriftEvent {
            param: DriftParam::PoleFrequency,
            index: 0,
            at_s,
            to,
            ramp_s,
        }
    }

    #[test]
    fn ramp_then_step_chain_their_values() {
        let mut s = resolve(&[ev(5.0, 30.0, 0.0), ev(1.0, 45.0, 2.0)], |_, _| Some(39.0)).unwrap();
        assert_eq!(s[0].value_at(0.5), None);
        assert_eq!(s[0].value_at(2.0), Some(42.0));
        assert_eq!(s[0].value_at(3.5), Some(45.0));
        assert_eq!(s[0].value_at(4.0), None);
        assert_eq!(s[1].from, 45.0);
        assert_eq!(s[1].value_at(5.0), Some(30.0));
    }

    #[test]
    fn overlap_and_bad_values_are_named() {
        let e = resolve(&[ev(1.0, 45.0, 2.0), ev(2.0, 30.0, 0.0)], |_, _| Some(39.0)).unwrap_err();
        assert!(e.to_string().contains("plant.schedule[1].at_s"), "{e}");
        let e = resolve(&[ev(f64::NAN, 45.0, 2.0)], |_, _| Some(39.0)).unwrap_err();
        assert!(e.to_string().contains("plant.schedule[0].at_s"), "{e}");
        let e = resolve(&[ev(1.0, 45.0, 2.0)], |_, _| None).unwrap_err();
        assert!(e.to_string().contains("plant.schedule[0].param"), "{e}");
    }
}
