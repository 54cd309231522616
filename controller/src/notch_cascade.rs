//! The notch cascade between the TVC output and the servo valve (paper Fig. 6, eqs 21–22).
//!
//! A coefficient set is staged and applied whole at the cycle it names, and only if every
//! section is finite, stable with a margin (pole radius ≤ 1 − margin) and centred inside
//! the allowed band; otherwise it is rejected, counted by reason, and the last good set
//! stays. All [`MAX_NOTCHES`] sections always run
//! (unused ones as pass-through), so a section that comes into use has a state that already
//! follows the signal.

use protocol::{BiquadCoeffs, MAX_NOTCHES, NotchSet};

use crate::biquad::{Df1State, dc_group_delay_samples};
use crate::staged::Staged;

/// Sets that may wait at once (a lead of 64 cycles holds one or two: the detector
/// publishes at most every `min_publish_interval_s`).
const STAGED_SETS: usize = 8;

/// Why a set was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// More sections than the cascade holds.
    TooManySections,
    /// A coefficient is NaN or infinite.
    NotFinite,
    /// A section has a pole on or outside radius 1 − margin.
    Unstable,
    /// A section is not a notch centred inside the allowed band (eq 33 read backwards).
    OutOfBand,
}

impl Rejection {
    /// Every reason, in the order of [`NotchCascade::rejected_by`].
    pub const ALL: [Self; 4] = [
        Self::TooManySections,
        Self::NotFinite,
        Self::Unstable,
        Self::OutOfBand,
    ];

    /// The reason's name in reports and logs.
    pub fn name(self) -> &'static str {
        match self {
            Self::TooManySections => "too_many_sections",
            Self::NotFinite => "not_finite",
            Self::Unstable => "unstable",
            Self::OutOfBand => "out_of_band",
        }
    }
}

/// The centre of an eq 21 notch section as cos(ω_c T) = λ (eq 33 read backwards): for
/// eqs 22 and 34, β₁ = −2λ/D and 1 + β₀ = 2/D, so λ = −β₁ / (1 + β₀). None for a
/// pass-through section (H = 1), which has no centre.
pub fn notch_centre_cos(c: &BiquadCoeffs) -> Option<f64> {
    let pass_through = c.alpha2 == 1.0 && c.alpha1 == c.beta1 && c.alpha0 == c.beta0;
    (!pass_through).then(|| -c.beta1 / (1.0 + c.beta0))
}

/// The running cascade.
#[derive(Debug, Clone)]
pub struct NotchCascade {
    active: NotchSet,
    pending: Staged<NotchSet, STAGED_SETS>,
    state: [Df1State; MAX_NOTCHES],
    pole_margin: f64,
    /// Allowed centres as cos(ω T): from cos(ω_hi T) to cos(ω_lo T).
    band_cos: (f64, f64),
    applied: u64,
    rejected_by: [u64; 4],
    /// The active set's low-frequency delay, samples.
    delay_samples: f64,
    /// The delay the feedforward is advanced by: it follows `delay_samples` through two
    /// one-pole smoothers (critically damped: neither it nor its rate steps), so that a set
    /// switching does not kink the feedforward.
    delay_followed: [f64; 2],
    /// The smoother's gain per cycle (1: none).
    delay_gain: f64,
    /// The set active before the last switch.
    previous: NotchSet,
}

impl NotchCascade {
    /// An empty cascade (pass-through) that accepts sets whose poles are within 1 − `pole_margin`,
    /// centred anywhere below Nyquist.
    pub fn new(pole_margin: f64) -> Self {
        Self {
            active: NotchSet::default(),
            pending: Staged::default(),
            state: [Df1State::default(); MAX_NOTCHES],
            pole_margin,
            band_cos: (-1.0, 1.0),
            applied: 0,
            rejected_by: [0; 4],
            delay_samples: 0.0,
            delay_followed: [0.0; 2],
            delay_gain: 1.0,
            previous: NotchSet::default(),
        }
    }

    /// The advance of the feedforward ([`Self::dc_delay_samples`]) follows a new set's delay
    /// through two one-pole smoothers of time constant `tau_s` each at the loop period
    /// `period_s`, instead of at once.
    ///
    /// Measured (`cargo test --release -p shaketable-tests --test e2e retracking::a_notch_set_switching`):
    /// with the advance switched at once, each set switching under a 3 Hz sine put a kink
    /// in the cascade's output 112× the largest second difference elsewhere; the notch
    /// sections themselves switch without one (0.89× with the advance off).
    pub fn with_delay_smoothing(mut self, tau_s: f64, period_s: f64) -> Self {
        self.delay_gain = if tau_s > 0.0 {
            1.0 - (-period_s / tau_s).exp()
        } else {
            1.0
        };
        self
    }

    /// Accepts only notches centred in [`lo_hz`, `hi_hz`] at the loop period `period_s`.
    pub fn with_band_hz(mut self, lo_hz: f64, hi_hz: f64, period_s: f64) -> Self {
        let cos = |f: f64| {
            (core::f64::consts::TAU * f * period_s)
                .min(core::f64::consts::PI)
                .cos()
        };
        self.band_cos = (cos(hi_hz), cos(lo_hz));
        self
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
            if let Some(lambda) = notch_centre_cos(c)
                && !(self.band_cos.0..=self.band_cos.1).contains(&lambda)
            {
                return Err(Rejection::OutOfBand);
            }
            let radius = c.pole_radius();
            if radius.is_nan() || radius > 1.0 - self.pole_margin {
                return Err(Rejection::Unstable);
            }
        }
        Ok(())
    }

    /// Stages `set` for its effective cycle, behind the sets already staged; an invalid set
    /// is rejected and counted now.
    pub fn propose(&mut self, set: &NotchSet) -> Result<(), Rejection> {
        match self.validate(set) {
            Ok(()) => {
                self.pending.push(*set);
                Ok(())
            }
            Err(e) => {
                self.rejected_by[e as usize] += 1;
                Err(e)
            }
        }
    }

    /// Applies a staged set whose effective cycle has come (call once per cycle, first).
    #[inline]
    pub fn begin_cycle(&mut self, cycle: u64) -> bool {
        let [mid, out] = &mut self.delay_followed;
        *mid += self.delay_gain * (self.delay_samples - *mid);
        *out += self.delay_gain * (*mid - *out);
        // Sets due at the same cycle (late ones, in real time): the latest switches in.
        let mut due = None;
        while let Some(p) = self.pending.pop_due(|p| p.effective_cycle <= cycle) {
            due = Some(p);
        }
        let Some(p) = due else { return false };
        self.previous = self.active;
        self.active = p;
        self.applied += 1;
        self.delay_samples = self.sections().iter().map(dc_group_delay_samples).sum();
        true
    }

    /// The cascade's response N(e^{jωT}) at `f_hz` before the last switch over the one
    /// after it: what a tone of the drive keeps of itself if its command is scaled by it.
    pub fn switch_ratio(&self, f_hz: f64, period_s: f64) -> nalgebra::Complex<f64> {
        set_response(&self.previous, f_hz, period_s) / set_response(&self.active, f_hz, period_s)
    }

    /// The response N(e^{jωT}) of the set in use at `f_hz`.
    #[inline]
    pub fn response(&self, f_hz: f64, period_s: f64) -> nalgebra::Complex<f64> {
        set_response(&self.active, f_hz, period_s)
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
        self.rejected_by.iter().sum()
    }

    /// Sets rejected so far per reason, in the order of [`Rejection::ALL`].
    pub fn rejected_by(&self) -> [u64; 4] {
        self.rejected_by
    }

    /// Low-frequency delay of the cascade in samples (for feedforward compensation), as
    /// followed after a switch ([`Self::with_delay_smoothing`]).
    pub fn dc_delay_samples(&self) -> f64 {
        self.delay_followed[1]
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

/// The product of a set's section responses at `f_hz`.
#[inline]
fn set_response(set: &NotchSet, f_hz: f64, period_s: f64) -> nalgebra::Complex<f64> {
    set.sections[..set.count as usize]
        .iter()
        .fold(nalgebra::Complex::new(1.0, 0.0), |acc, c| {
            let (mag, phase) = dsp::biquad::response(c, f_hz, period_s);
            acc * nalgebra::Complex::from_polar(mag, phase)
        })
}
