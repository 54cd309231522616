//! Synthesis of the detector's excitation, eq 23: x_exc(k) = Σ aᵢ cos(ωᵢ T k + θᵢ), by
//! phase-continuous recursive oscillators (a rotation per sample, renormalised), so a new
//! plan changes frequencies and amplitudes without a jump.
//!
//! The bank follows the cycle index, not the number of calls: a cycle the controller skips
//! (it was late and took the newest sensor sample) advances the oscillators all the same.
//! Without that every skip slipped each tone's phase by ωT (12° at 66 Hz and 2 kHz), and the
//! detector, which measures the tones' response through a lightly damped mode, read the
//! transients as a moving resonance (2 Hz off in a loaded realtime run).

use protocol::{ExcitationPlan, MAX_EXCITATION};

use crate::staged::Staged;

/// Plans that may wait at once (a lead of 64 cycles holds at most a few).
const STAGED_PLANS: usize = 8;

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
    pending: Staged<ExcitationPlan, STAGED_PLANS>,
    /// The cycle the oscillators' phase belongs to (the next one expected).
    next_cycle: u64,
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
            pending: Staged::default(),
            next_cycle: 0,
        }
    }

    /// Stages a plan for its effective cycle, behind those already staged; each is applied
    /// at its own cycle, in order. Non-finite entries are dropped.
    pub fn propose(&mut self, plan: &ExcitationPlan) {
        self.pending.push(*plan);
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
        if cycle > self.next_cycle {
            self.skip(cycle - self.next_cycle);
        }
        self.next_cycle = cycle.saturating_add(1);
        while let Some(p) = self.pending.pop_due(|p| p.effective_cycle <= cycle) {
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

    /// Each slot's (amplitude, cosine, sine) as the oscillators stand now (after
    /// [`Self::next`]: the next cycle's phase).
    pub fn oscillators(&self) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
        (0..self.count).map(|i| (self.amp[i], self.c[i], self.s[i]))
    }

    /// Advances every oscillator by `samples` at once (cycles that were never computed).
    #[cold]
    fn skip(&mut self, samples: u64) {
        for i in 0..self.count {
            // The step's rotation angle, recovered from its cosine and sine, times the gap.
            let angle = self.sin_d[i].atan2(self.cos_d[i]) * samples as f64;
            let (sd, cd) = angle.sin_cos();
            let (c, s) = (self.c[i], self.s[i]);
            self.c[i] = c * cd - s * sd;
            self.s[i] = s * cd + c * sd;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::ExcitationComponent;

    fn plan(f_hz: &[f64]) -> ExcitationPlan {
        let mut p = ExcitationPlan {
            count: f_hz.len() as u32,
            ..ExcitationPlan::EMPTY
        };
        for (c, f) in p.components.iter_mut().zip(f_hz) {
            *c = ExcitationComponent {
                f_hz: *f,
                amplitude: 0.5,
                phase_rad: 0.3,
            };
        }
        p
    }

    /// Eq 23 in closed form: Σ a cos(2π f T k + θ).
    fn closed_form(f_hz: &[f64], period_s: f64, k: u64) -> f64 {
        f_hz.iter()
            .map(|f| 0.5 * (core::f64::consts::TAU * f * period_s * k as f64 + 0.3).cos())
            .sum()
    }

    #[test]
    fn tones_follow_eq_23_every_cycle_and_across_skipped_cycles() {
        let period_s = 1.0 / 2_000.0;
        let f_hz = [38.4, 66.7];
        let mut synth = ExcitationSynth::new(period_s);
        synth.propose(&plan(&f_hz));
        let mut worst: f64 = 0.0;
        let mut k = 0;
        let mut skipped = 0;
        while k < 20_000 {
            let x = synth.next(k);
            worst = worst.max((x - closed_form(&f_hz, period_s, k)).abs());
            // Skip 1 to 7 cycles every 97 (a late controller taking the newest sample).
            let gap = if k % 97 == 0 { 1 + (k / 97) % 7 } else { 0 };
            skipped += gap;
            k += 1 + gap;
        }
        assert!(skipped > 500, "{skipped}");
        assert!(worst < 1e-9, "worst deviation from eq 23: {worst:e}");
    }
}
