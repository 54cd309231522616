//! The notch cascade between the TVC output and the servo valve (paper Fig. 6, eqs 21–22).
//!
//! A coefficient set is staged and applied whole at the cycle it names, and only if every
//! section is finite and stable with a margin (pole radius ≤ 1 − margin); otherwise it is
//! rejected, counted, and the last good set stays. All [`MAX_NOTCHES`] sections always run
//! (unused ones as pass-through), so a section that comes into use has a state that already
//! follows the signal.

use protocol::{BiquadCoeffs, MAX_NOTCHES, NotchSet};

use crate::biquad::{Df1State, dc_group_delay_samples};

/// Why a set was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// More sections than the cascade holds.
    TooManySections,
    /// A coefficient is NaN or infinite.
    NotFinite,
    /// A section has a pole on or outside radius 1 − margin.
    Unstable,
}

/// The running cascade.
#[derive(Debug, Clone)]
pub struct NotchCascade {
    active: NotchSet,
    pending: Option<NotchSet>,
    state: [Df1State; MAX_NOTCHES],
    pole_margin: f64,
    applied: u64,
    rejected: u64,
    delay_samples: f64,
}

impl NotchCascade {
    /// An empty cascade (pass-through) that accepts sets whose poles are within 1 − `pole_margin`.
    pub fn new(pole_margin: f64) -> Self {
        Self {
            active: NotchSet::default(),
            pending: None,
            state: [Df1State::default(); MAX_NOTCHES],
            pole_margin,
            applied: 0,
            rejected: 0,
            delay_samples: 0.0,
        }
    }

    /// Checks a set without applying it.
    pub fn validate(&self, set: &NotchSet) -> Result<(), Rejection> {
        let n = set.count as usize;
        if n > MAX_NOTCHES {
            return Err(Rejection::TooManySections);
        }
        for c in &set.sections[..n] {
            if !c.is_finite() {
                return Err(Rejection::NotFinite);
            }
            let radius = c.pole_radius();
            if radius.is_nan() || radius > 1.0 - self.pole_margin {
                return Err(Rejection::Unstable);
            }
        }
        Ok(())
    }

    /// Stages `set` for its effective cycle; an invalid set is rejected and counted now.
    /// A later proposal replaces a staged one (latest value wins).
    pub fn propose(&mut self, set: &NotchSet) -> Result<(), Rejection> {
        match self.validate(set) {
            Ok(()) => {
                self.pending = Some(*set);
                Ok(())
            }
            Err(e) => {
                self.rejected += 1;
                Err(e)
            }
        }
    }

    /// Applies a staged set whose effective cycle has come (call once per cycle, first).
    #[inline]
    pub fn begin_cycle(&mut self, cycle: u64) -> bool {
        match self.pending {
            Some(p) if p.effective_cycle <= cycle => {
                self.active = p;
                self.pending = None;
                self.applied += 1;
                self.delay_samples = self.sections().iter().map(dc_group_delay_samples).sum();
                true
            }
            _ => false,
        }
    }

    /// The sections in use.
    pub fn sections(&self) -> &[BiquadCoeffs] {
        &self.active.sections[..self.active.count as usize]
    }

    /// The set in use.
    pub fn active(&self) -> &NotchSet {
        &self.active
    }

    /// Sets applied so far.
    pub fn applied(&self) -> u64 {
        self.applied
    }

    /// Sets rejected so far.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Low-frequency delay of the cascade in samples (for feedforward compensation).
    pub fn dc_delay_samples(&self) -> f64 {
        self.delay_samples
    }

    /// Filters one sample through every section.
    #[inline]
    pub fn process(&mut self, x: f64) -> f64 {
        let n = self.active.count as usize;
        let mut y = x;
        for (i, st) in self.state.iter_mut().enumerate() {
            let c = if i < n {
                &self.active.sections[i]
            } else {
                &BiquadCoeffs::IDENTITY
            };
            y = st.process(c, y);
        }
        y
    }
}
