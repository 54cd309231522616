//! Published-set fault injection: `[[detector.faults]]`, corrupted notch sets the detector
//! publishes at a scheduled time, so that a real run shows the controller refusing them
//! (`controller::notch_cascade`: each is rejected, counted by reason, and the last good set
//! stays). Not part of the method: an empty schedule (the default) changes nothing.

use protocol::{BiquadCoeffs, MAX_NOTCHES, NotchSet};
use serde::{Deserialize, Serialize};

use crate::design::notch_eq34;
use crate::fir_lms::hz_to_lambda;

/// How the published set is corrupted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SetFaultKind {
    /// A NaN coefficient.
    Nan,
    /// A section with its poles outside the unit circle (radius √1.2).
    Unstable,
    /// A valid, stable notch centred at 1 Hz, far below any resonance of the table.
    OutOfBand,
    /// More sections than the cascade holds.
    TooManySections,
}

/// One corrupted set, published at `at_s` in place of (or in addition to) the normal output.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetFault {
    /// When, s from cycle 0.
    pub at_s: f64,
    /// What is wrong with the set.
    pub kind: SetFaultKind,
}

/// `set` with the fault `kind` applied to its first section (loop period `period_s`).
pub fn corrupt(mut set: NotchSet, kind: SetFaultKind, period_s: f64) -> NotchSet {
    set.count = set.count.max(1);
    let first = &mut set.sections[0];
    match kind {
        SetFaultKind::Nan => first.alpha1 = f64::NAN,
        SetFaultKind::Unstable => {
            *first = BiquadCoeffs {
                beta1: -1.9,
                beta0: 1.2,
                ..*first
            }
        }
        SetFaultKind::OutOfBand => {
            *first = notch_eq34(hz_to_lambda(1.0, period_s), 0.08, 0.02);
            set.centre_hz[0] = 1.0;
        }
        SetFaultKind::TooManySections => set.count = MAX_NOTCHES as u32 + 1,
    }
    set
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_corruption_is_what_its_name_says() {
        let t = 1e-4;
        let good = NotchSet {
            count: 1,
            sections: [notch_eq34(hz_to_lambda(40.0, t), 0.08, 0.02); MAX_NOTCHES],
            ..NotchSet::default()
        };
        assert!(!corrupt(good, SetFaultKind::Nan, t).sections[0].is_finite());
        assert!(corrupt(good, SetFaultKind::Unstable, t).sections[0].pole_radius() > 1.0);
        let oob = corrupt(good, SetFaultKind::OutOfBand, t).sections[0];
        assert!(oob.is_finite() && oob.pole_radius() < 1.0);
        // Its centre is 1 Hz: cos(2 pi 1 Hz T) = -beta1 / (1 + beta0) (eq 33).
        let lambda = -oob.beta1 / (1.0 + oob.beta0);
        assert!((lambda - (std::f64::consts::TAU * t).cos()).abs() < 1e-12);
        assert!(corrupt(good, SetFaultKind::TooManySections, t).count as usize > MAX_NOTCHES);
    }
}
