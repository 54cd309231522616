//! Synthesis of the detector's excitation, eq 23: x_exc(k) = Σ aᵢ cos(ωᵢ T k + θᵢ), by
//! phase-continuous recursive oscillators (a rotation per sample, renormalised), so a new
//! plan changes frequencies and amplitudes without a jump.

use protocol::{ExcitationPlan, MAX_EXCITATION};

/// The oscillator bank.
#[derive(Debug, Clone)]
pub struct ExcitationSynth {
    period_s: f64,
    count: usize,
    amp: [f64; MAX_EXCITATION],
    cos_d: [f64; MAX_EXCITATION],
    sin_d: [f64; MAX_EXCITATION],
    c: [f64; MAX_EXCITATION],
    s: [f64; MAX_EXCITATION],
    pending: Option<ExcitationPlan>,
}

impl ExcitationSynth {
    /// A silent bank at `period_s`.
    pub fn new(period_s: f64) -> Self {
        Self {
            period_s,
            count: 0,
            amp: [0.0; MAX_EXCITATION],
            cos_d: [1.0; MAX_EXCITATION],
            sin_d: [0.0; MAX_EXCITATION],
            c: [1.0; MAX_EXCITATION],
            s: [0.0; MAX_EXCITATION],
            pending: None,
        }
    }

    /// Stages a plan for its effective cycle (latest wins). Non-finite entries are dropped.
    pub fn propose(&mut self, plan: &ExcitationPlan) {
        self.pending = Some(*plan);
    }

    fn apply(&mut self, plan: &ExcitationPlan) {
        let n = (plan.count as usize).min(MAX_EXCITATION);
        for i in 0..n {
            let p = plan.components[i];
            let ok = p.f_hz.is_finite() && p.amplitude.is_finite() && p.phase_rad.is_finite();
            if i >= self.count {
                // A new slot starts at its own phase.
                let (s, c) = if ok {
                    p.phase_rad.sin_cos()
                } else {
                    (0.0, 1.0)
                };
                self.c[i] = c;
                self.s[i] = s;
            }
            let (sd, cd) = (core::f64::consts::TAU * p.f_hz * self.period_s).sin_cos();
            self.amp[i] = if ok { p.amplitude } else { 0.0 };
            self.cos_d[i] = if ok { cd } else { 1.0 };
            self.sin_d[i] = if ok { sd } else { 0.0 };
        }
        self.count = n;
    }

    /// The excitation at this cycle; the oscillators then advance one sample.
    #[inline]
    pub fn next(&mut self, cycle: u64) -> f64 {
        if let Some(p) = self.pending
            && p.effective_cycle <= cycle
        {
            self.pending = None;
            self.apply(&p);
        }
        let mut out = 0.0;
        for i in 0..self.count {
            let (c, s) = (self.c[i], self.s[i]);
            out += self.amp[i] * c;
            let c2 = c * self.cos_d[i] - s * self.sin_d[i];
            let s2 = s * self.cos_d[i] + c * self.sin_d[i];
            let g = 1.5 - 0.5 * (c2 * c2 + s2 * s2);
            self.c[i] = c2 * g;
            self.s[i] = s2 * g;
        }
        out
    }
}
