//! The detector's tones taken out of the error APC measures.
//!
//! APC measures the tracking error at each reference tone over short blocks (a whole
//! number of the tone's half periods, 25 ms at 40 Hz). A detector tone at 66 Hz sounds
//! through such a block as 0.45 of its amplitude at 40 Hz, a little differently in every
//! block, and APC corrects the command by it. Here each excitation component's share of
//! the error is learnt and subtracted: an adaptive sinusoid canceller (Widrow et al., 1975,
//! "Adaptive noise cancelling"), whose references are the synthesiser's own oscillators
//! (amplitude times cosine and sine, so the learnt gain is the loop's response from the
//! tone's drive to the error and does not change with the amplitude), updated by normalised
//! LMS:
//!
//! ê(k) = Σᵢ aᵢ (gᶜᵢ cᵢ(k) + gˢᵢ sᵢ(k)),  ε(k) = e(k) − ê(k),
//! gᶜᵢ ← gᶜᵢ + μ ε(k) cᵢ(k) / aᵢ,  gˢᵢ ← gˢᵢ + μ ε(k) sᵢ(k) / aᵢ.
//!
//! From e to ε it is a notch at each tone of width about μ/(2πT) Hz (Glover, 1977): with
//! [`CANCEL_TAU_S`] 0.5 s at 10 kHz, 0.64 Hz wide, so a reference tone 25 Hz away passes
//! it within about 1 %, a constant factor APC's updates correct like any other part of
//! the loop (tested below: APC's 25 ms blocks at 40 Hz read the sine within 1.9 % beside
//! two tones of a third of its size, 25 % without). With no component sounding ε = e
//! exactly.

use crate::excitation::ExcitationSynth;
use protocol::MAX_EXCITATION;

/// The gains' time constant, s (μ = 2T/τ).
pub const CANCEL_TAU_S: f64 = 0.5;

/// How long a tone that starts keeps APC's blocks out of its fits, s
/// ([`ToneCanceller::settling`]).
pub const SETTLE_S: f64 = 0.1;

/// The learnt gains, one (cosine, sine) pair per excitation slot.
#[derive(Debug, Clone)]
pub struct ToneCanceller {
    mu: f64,
    g_c: [f64; MAX_EXCITATION],
    g_s: [f64; MAX_EXCITATION],
    age: [u32; MAX_EXCITATION],
    young: u32,
    /// Some slot's age is within (0, `young`) after the last [`Self::cancel`].
    settling: bool,
}

impl ToneCanceller {
    /// A canceller at `period_s` with nothing learnt.
    pub fn new(period_s: f64) -> Self {
        Self {
            mu: 2.0 * period_s / CANCEL_TAU_S,
            g_c: [0.0; MAX_EXCITATION],
            g_s: [0.0; MAX_EXCITATION],
            age: [0; MAX_EXCITATION],
            young: (SETTLE_S / period_s) as u32,
            settling: false,
        }
    }

    /// A tone started less than [`SETTLE_S`] ago (from silence: a slot that was not
    /// sounding, or not in the plan). Its share is not learnt yet, and what is left of it
    /// in the error spoils APC's ring fit at the ladder's end (measured on the default bench
    /// with the tones starting with the ladder's last step: the update's fit rejected,
    /// corrected from its last block at half gain, the error max from 4.5 s 0.117 against
    /// 0.062 m/s² silent; with the blocks of the first 0.1 s left out, and so the update in
    /// progress skipped, 0.070, the tones' own share; 0.2 s: 0.079). The controller marks
    /// those cycles disturbed for APC.
    pub fn settling(&self) -> bool {
        self.settling
    }

    /// `error` less the share of it the sounding components of `synth` make, learnt so far;
    /// the gains then learn from the difference. Call once per cycle, after
    /// [`ExcitationSynth::next`].
    #[inline]
    pub fn cancel(&mut self, synth: &ExcitationSynth, error: f64) -> f64 {
        let mut predicted = 0.0;
        for (i, (a, c, s)) in synth.oscillators().enumerate() {
            if a != 0.0 {
                predicted += a * (self.g_c[i] * c + self.g_s[i] * s);
            }
        }
        let clean = error - predicted;
        if !clean.is_finite() {
            return error;
        }
        let (mut seen, mut settling) = (0, false);
        for (i, (a, c, s)) in synth.oscillators().enumerate() {
            if a == 0.0 {
                self.age[i] = 0;
            } else {
                self.age[i] = self.age[i].saturating_add(1);
                settling |= self.age[i] < self.young;
                let k = self.mu * clean / a;
                self.g_c[i] += k * c;
                self.g_s[i] += k * s;
            }
            seen = i + 1;
        }
        for a in &mut self.age[seen..] {
            *a = 0;
        }
        self.settling = settling;
        clean
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::{ExcitationComponent, ExcitationPlan};

    const T: f64 = 1e-4;

    fn plan(tones: &[(f64, f64)]) -> ExcitationPlan {
        let mut p = ExcitationPlan {
            count: tones.len() as u32,
            ..ExcitationPlan::EMPTY
        };
        for (c, (f, a)) in p.components.iter_mut().zip(tones) {
            *c = ExcitationComponent {
                f_hz: *f,
                amplitude: *a,
                phase_rad: 0.0,
            };
        }
        p
    }

    /// The loop's response from each tone's drive to the error: its own gain and lag.
    fn tones_response(k: f64) -> f64 {
        let w = |f: f64| core::f64::consts::TAU * f * T;
        0.02 * 1.5 * (w(64.7) * k - 0.7).cos() + 0.02 * 0.8 * (w(68.0) * k + 2.1).cos()
    }

    /// Two tones (64.7 and 68.0 Hz), each its own gain and phase in the error: after 3 s
    /// they are gone to 1 % of themselves.
    #[test]
    fn the_tones_leave_the_error() {
        let mut synth = ExcitationSynth::new(T);
        synth.propose(&plan(&[(64.7, 0.02), (68.0, 0.02)]));
        let mut canceller = ToneCanceller::new(T);
        let (mut left, mut tones) = (0.0, 0.0);
        for k in 0..40_000u64 {
            synth.next(k);
            let t = tones_response(k as f64);
            let clean = canceller.cancel(&synth, t);
            if k >= 30_000 {
                left += clean * clean;
                tones += t * t;
            }
        }
        let left = (left / tones).sqrt();
        assert!(left < 0.01, "tones left: {left}");
    }

    /// The worst 25 ms block phasor at 40 Hz (APC's block) over the last second, against
    /// the sine's, relative to it; with and without the canceller.
    fn worst_block_error(cancel: bool) -> f64 {
        let mut synth = ExcitationSynth::new(T);
        synth.propose(&plan(&[(64.7, 0.02), (68.0, 0.02)]));
        let mut canceller = ToneCanceller::new(T);
        let w = core::f64::consts::TAU * 40.0 * T;
        let truth = nalgebra::Complex::from_polar(0.1, 0.4);
        let block = 250u64;
        let (mut acc, mut worst) = (nalgebra::Complex::new(0.0, 0.0), 0.0f64);
        for k in 0..40_000u64 {
            synth.next(k);
            let e = 0.1 * (w * k as f64 + 0.4).sin() + tones_response(k as f64);
            let seen = if cancel {
                canceller.cancel(&synth, e)
            } else {
                e
            };
            if k >= 30_000 {
                acc += nalgebra::Complex::from_polar(seen, -w * k as f64);
                if (k + 1) % block == 0 {
                    let phasor = acc * nalgebra::Complex::new(0.0, 2.0 / block as f64);
                    worst = worst.max((phasor - truth).norm() / truth.norm());
                    acc = nalgebra::Complex::new(0.0, 0.0);
                }
            }
        }
        worst
    }

    /// Under a 40 Hz error three times the tones' response, APC's 25 ms blocks read the
    /// sine within 3 % with the canceller; without it the tones sound through them as
    /// more than 10 % of it (measured 1.9 % and 25 %).
    #[test]
    fn apc_blocks_read_the_sine_not_the_tones() {
        let (with, without) = (worst_block_error(true), worst_block_error(false));
        eprintln!("worst 25 ms block at 40 Hz: {with:.4} with the canceller, {without:.4} without");
        assert!(with < 0.03, "with the canceller {with}");
        assert!(without > 0.1, "without {without}");
    }

    /// A tone that starts settles for [`SETTLE_S`]; one that stops and starts again
    /// settles again, also when the plan dropped its slot in between.
    #[test]
    fn a_tone_that_starts_settles_for_its_time() {
        let mut synth = ExcitationSynth::new(T);
        let mut canceller = ToneCanceller::new(T);
        let young = (SETTLE_S / T) as u64;
        let mut k = 0u64;
        let mut run = |synth: &mut ExcitationSynth, canceller: &mut ToneCanceller, n: u64| {
            let mut settling = 0;
            for _ in 0..n {
                synth.next(k);
                canceller.cancel(synth, 0.001);
                settling += u64::from(canceller.settling());
                k += 1;
            }
            settling
        };
        assert_eq!(run(&mut synth, &mut canceller, 100), 0, "silent");
        synth.propose(&plan(&[(64.7, 0.02), (68.0, 0.02)]));
        assert_eq!(run(&mut synth, &mut canceller, 2 * young), young - 1);
        synth.propose(&plan(&[]));
        assert_eq!(run(&mut synth, &mut canceller, 100), 0, "dropped");
        synth.propose(&plan(&[(64.7, 0.02)]));
        assert_eq!(run(&mut synth, &mut canceller, 2 * young), young - 1);
    }

    /// Nothing sounding: the error passes bit for bit.
    #[test]
    fn without_tones_the_error_passes_unchanged() {
        let mut synth = ExcitationSynth::new(T);
        let mut canceller = ToneCanceller::new(T);
        for k in 0..1000u64 {
            synth.next(k);
            let e = (k as f64 * 0.37).sin();
            assert_eq!(canceller.cancel(&synth, e).to_bits(), e.to_bits());
        }
    }
}
