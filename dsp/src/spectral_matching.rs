//! Spectrum-compatible time histories (issue #33 item 2): a motion whose response spectrum
//! meets a required response spectrum (RRS), by iterating a sum of sines (Gasparini &
//! Vanmarcke, 1976, SIMQKE).
//!
//! The motion is a(t) = I(t) Σₖ Aₖ sin(2π fₖ t + φₖ): components at every 1/12 octave
//! fₖ = 2^(k/12) Hz across the RRS table's span (a superset of the ⅙-octave points the TRS
//! is judged on), phases φₖ drawn uniformly from a seeded generator (the same seed gives
//! the same motion in every process), and the envelope I(t) a quadratic rise, the strong
//! motion at 1, and a half-cosine decay to 0 (no step at either end). Each iteration
//! computes the response spectrum at every fₖ (`response_spectrum`, exact over each step)
//! and scales Aₖ by target/PSA(fₖ): a component dominates its own oscillator's response, so
//! the ratio converges where it is judged. The spectrum's rigid limit is the motion's peak,
//! and random phases give a sum of sines a crest factor near 4, which would hold the TRS
//! near the ZPA well above a plateau 2.5 times the ZPA (IEEE 693's shape at 5 %): during the
//! first two thirds of the iterations the motion is also clipped at 0.9 × the ZPA aimed at
//! and each phase taken from the clipped motion's projection on its component (the
//! multisine crest-factor reduction of Van der Ouderaa et al., 1988); the last third updates
//! the amplitudes only. Why sines rather than wavelets (Al Atik &
//! Abrahamson, 2010): this motion is synthetic, not a seed record to keep the character
//! of; a sum of sines has no wavelet's baseline drift to correct, and its iteration is a
//! few lines that cannot diverge (every factor is positive and bounded).

use crate::response_spectrum::{pseudo_acceleration, sixth_octave_hz};

/// Components per octave.
pub const COMPONENTS_PER_OCTAVE: f64 = 12.0;

/// The crest-factor reduction clips at this share of the ZPA aimed at (the amplitude
/// updates after it raise the peak again).
const CLIP: f64 = 0.9;

/// What to synthesise.
#[derive(Debug, Clone, PartialEq)]
pub struct MatchSettings {
    /// Damping ratio of the RRS.
    pub zeta: f64,
    /// Rise of the envelope, s.
    pub rise_s: f64,
    /// Strong motion (envelope at 1), s.
    pub strong_motion_s: f64,
    /// Decay of the envelope, s.
    pub decay_s: f64,
    /// Sample interval of the motion, s.
    pub dt_s: f64,
    /// Seed of the phases.
    pub seed: u64,
    /// Iterations of the amplitude update.
    pub iterations: usize,
    /// The spectrum aimed at, as a share of the RRS (above 1: room for the table's own
    /// error inside a tolerance band such as 90–130 %).
    pub target_ratio: f64,
}

impl Default for MatchSettings {
    fn default() -> Self {
        Self {
            zeta: 0.05,
            rise_s: 3.0,
            strong_motion_s: 20.0,
            decay_s: 5.0,
            dt_s: 0.002,
            seed: 1,
            iterations: 30,
            target_ratio: 1.1,
        }
    }
}

/// A synthesised motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Matched {
    /// The acceleration, in the RRS's unit.
    pub samples: Vec<f64>,
    /// Sample interval, s.
    pub dt_s: f64,
    /// Its spectrum over the RRS at the ⅙-octave points of the RRS's span: (f, ratio).
    pub ratios: Vec<(f64, f64)>,
}

/// Why an RRS cannot be matched (the field named as in `[controller.reference]`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MatchError {
    /// Fewer than two points, or a point not positive and finite.
    #[error("points: {0}")]
    Points(String),
    /// A setting out of range.
    #[error("{field}: {why}")]
    Setting {
        /// The field.
        field: &'static str,
        /// What is wrong.
        why: String,
    },
}

/// The RRS at `f_hz`, interpolated linearly in log–log between its points (ascending in
/// frequency); None outside their span.
pub fn rrs_at(points: &[(f64, f64)], f_hz: f64) -> Option<f64> {
    let i = points
        .windows(2)
        .position(|w| w[0].0 <= f_hz && f_hz <= w[1].0)?;
    let ((f0, a0), (f1, a1)) = (points[i], points[i + 1]);
    if f1 == f0 {
        return Some(a0.max(a1));
    }
    let t = (f_hz / f0).ln() / (f1 / f0).ln();
    Some((a0.ln() + t * (a1 / a0).ln()).exp())
}

fn check(points: &[(f64, f64)], s: &MatchSettings) -> Result<(), MatchError> {
    if points.len() < 2 {
        return Err(MatchError::Points(format!(
            "{} point(s); an RRS needs at least two",
            points.len()
        )));
    }
    for (i, (f, a)) in points.iter().enumerate() {
        if !(f.is_finite() && *f > 0.0 && a.is_finite() && *a > 0.0) {
            return Err(MatchError::Points(format!(
                "point {i} ({f} Hz, {a}): frequency and acceleration must be > 0"
            )));
        }
    }
    if points.windows(2).any(|w| w[1].0 <= w[0].0) {
        return Err(MatchError::Points(
            "frequencies must ascend strictly".into(),
        ));
    }
    let setting = |field, ok: bool, why: &str| {
        if ok {
            Ok(())
        } else {
            Err(MatchError::Setting {
                field,
                why: why.into(),
            })
        }
    };
    setting(
        "damping",
        (0.0..0.5).contains(&s.zeta) && s.zeta > 0.0,
        "must be in (0, 0.5)",
    )?;
    setting(
        "rise_s",
        s.rise_s.is_finite() && s.rise_s > 0.0,
        "must be > 0 s",
    )?;
    setting(
        "strong_motion_s",
        s.strong_motion_s.is_finite() && s.strong_motion_s > 0.0,
        "must be > 0 s",
    )?;
    setting(
        "decay_s",
        s.decay_s.is_finite() && s.decay_s > 0.0,
        "must be > 0 s",
    )?;
    let f_hi = points[points.len() - 1].0;
    setting(
        "dt_s",
        s.dt_s.is_finite() && s.dt_s > 0.0 && s.dt_s * f_hi <= 0.1,
        &format!("must be > 0 s and at most a tenth of the highest point's period ({f_hi} Hz)"),
    )?;
    let total = s.rise_s + s.strong_motion_s + s.decay_s;
    setting(
        "strong_motion_s",
        total / s.dt_s <= 2e6,
        "with the rise and the decay, more than 2e6 samples",
    )?;
    setting(
        "target_ratio",
        s.target_ratio.is_finite() && s.target_ratio > 0.0,
        "must be > 0",
    )
}

/// splitmix64: the phases' generator (no dependency; the same in every process; also the
/// random test's, `controller::random`).
pub fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The envelope I(t): quadratic rise, 1, half-cosine decay.
fn envelope(t: f64, s: &MatchSettings) -> f64 {
    let decay_from = s.rise_s + s.strong_motion_s;
    if t < s.rise_s {
        (t / s.rise_s).powi(2)
    } else if t < decay_from {
        1.0
    } else {
        let u = ((t - decay_from) / s.decay_s).min(1.0);
        0.5 * (1.0 + (core::f64::consts::PI * u).cos())
    }
}

/// A motion whose response spectrum at `s.zeta` is `s.target_ratio` × the RRS `points`
/// ((frequency Hz, acceleration), ascending), in the RRS's unit.
pub fn synthesize(points: &[(f64, f64)], s: &MatchSettings) -> Result<Matched, MatchError> {
    check(points, s)?;
    let (f_lo, f_hi) = (points[0].0, points[points.len() - 1].0);
    let k0 = (COMPONENTS_PER_OCTAVE * f_lo.log2() - 1e-9).ceil() as i32;
    let k1 = (COMPONENTS_PER_OCTAVE * f_hi.log2() + 1e-9).floor() as i32;
    let f: Vec<f64> = (k0..=k1)
        .map(|k| 2f64.powf(k as f64 / COMPONENTS_PER_OCTAVE))
        .collect();
    if f.is_empty() {
        return Err(MatchError::Points(
            "the points span less than a 1/12 octave".into(),
        ));
    }
    let target: Vec<f64> = f
        .iter()
        .map(|&fk| s.target_ratio * rrs_at(points, fk).unwrap_or(points[0].1))
        .collect();
    let mut state = s.seed;
    let mut phase: Vec<f64> = f
        .iter()
        .map(|_| (splitmix(&mut state) >> 11) as f64 / (1u64 << 53) as f64 * core::f64::consts::TAU)
        .collect();
    let n = ((s.rise_s + s.strong_motion_s + s.decay_s) / s.dt_s).round() as usize + 1;
    let env: Vec<f64> = (0..n).map(|i| envelope(i as f64 * s.dt_s, s)).collect();
    // A start: each component's steady resonant response alone, Aₖ/2ζ, at the target.
    let mut amp: Vec<f64> = target.iter().map(|t| t * 2.0 * s.zeta).collect();
    let build = |amp: &[f64], phase: &[f64]| -> Vec<f64> {
        let mut a = vec![0.0; n];
        for ((fk, ak), pk) in f.iter().zip(amp).zip(phase) {
            let w = core::f64::consts::TAU * fk * s.dt_s;
            for (i, v) in a.iter_mut().enumerate() {
                *v += ak * (w * i as f64 + pk).sin();
            }
        }
        for (v, e) in a.iter_mut().zip(&env) {
            *v *= e;
        }
        a
    };
    let psa = |a: &[f64], fk: f64| pseudo_acceleration(a, s.dt_s, fk, s.zeta).unwrap_or(0.0);
    // The spectrum's rigid limit is the motion's peak: aim it at the RRS's last point.
    let zpa = target[target.len() - 1];
    let mut a = build(&amp, &phase);
    for it in 0..s.iterations {
        for (k, ak) in amp.iter_mut().enumerate() {
            let p = psa(&a, f[k]);
            if p > 0.0 {
                *ak *= (target[k] / p).clamp(0.2, 5.0);
            }
        }
        a = build(&amp, &phase);
        let peak = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if it < s.iterations * 2 / 3 && peak > CLIP * zpa {
            // Crest-factor reduction: clip at the ZPA, take each component's phase from
            // the clipped motion (its projection), keep the amplitudes.
            let clipped: Vec<f64> = a.iter().map(|v| v.clamp(-CLIP * zpa, CLIP * zpa)).collect();
            for (k, pk) in phase.iter_mut().enumerate() {
                let w = core::f64::consts::TAU * f[k] * s.dt_s;
                let (mut sn, mut cs) = (0.0, 0.0);
                for (i, (v, e)) in clipped.iter().zip(&env).enumerate() {
                    sn += v * e * (w * i as f64).sin();
                    cs += v * e * (w * i as f64).cos();
                }
                *pk = cs.atan2(sn);
            }
            a = build(&amp, &phase);
        }
    }
    let ratios = sixth_octave_hz(f_lo, f_hi)
        .into_iter()
        .filter_map(|fc| Some((fc, psa(&a, fc) / rrs_at(points, fc)?)))
        .collect();
    Ok(Matched {
        samples: a,
        dt_s: s.dt_s,
        ratios,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A broadband RRS in g: a 1.3–8.3 Hz plateau, down to its ZPA at 33 Hz.
    const RRS: [(f64, f64); 5] = [(1.0, 0.3), (1.3, 0.5), (8.3, 0.5), (33.0, 0.2), (50.0, 0.2)];

    #[test]
    fn log_log_interpolation() {
        assert_eq!(rrs_at(&RRS, 5.0), Some(0.5));
        let mid = rrs_at(&RRS, (8.3f64 * 33.0).sqrt()).unwrap();
        assert!((mid - (0.5f64 * 0.2).sqrt()).abs() < 1e-12, "{mid}");
        assert_eq!(rrs_at(&RRS, 0.5), None);
        assert_eq!(rrs_at(&RRS, 60.0), None);
    }

    #[test]
    fn the_matched_motion_meets_its_target_everywhere_it_is_judged() {
        let s = MatchSettings::default();
        let m = synthesize(&RRS, &s).unwrap();
        let worst = m
            .ratios
            .iter()
            .map(|(_, r)| (r / s.target_ratio - 1.0).abs())
            .fold(0.0, f64::max);
        println!(
            "RESULT matched to the RRS x {}: worst {worst:.3} off",
            s.target_ratio
        );
        assert!(worst < 0.1, "worst {worst}: {:?}", m.ratios);
        assert_eq!(m.ratios.len(), 34, "1 to 50 Hz in sixths of an octave");
        // The crest-factor reduction holds the peak near the ZPA aimed at.
        let peak = m.samples.iter().fold(0.0f64, |p, v| p.max(v.abs()));
        assert!(peak < 1.2 * s.target_ratio * 0.2, "PGA {peak} g");
        // No step at either end; a deterministic seed.
        assert_eq!(m.samples[0], 0.0);
        assert!(m.samples.last().unwrap().abs() < 1e-9);
        assert_eq!(synthesize(&RRS, &s).unwrap(), m);
        let other = synthesize(&RRS, &MatchSettings { seed: 2, ..s }).unwrap();
        assert_ne!(other.samples, m.samples);
    }

    #[test]
    fn bad_tables_and_settings_are_named() {
        let s = MatchSettings::default();
        assert!(matches!(
            synthesize(&RRS[..1], &s),
            Err(MatchError::Points(_))
        ));
        let down = [(2.0, 0.3), (1.0, 0.5)];
        assert!(matches!(synthesize(&down, &s), Err(MatchError::Points(_))));
        let zero = [(1.0, 0.0), (2.0, 0.5)];
        assert!(matches!(synthesize(&zero, &s), Err(MatchError::Points(_))));
        let coarse = MatchSettings {
            dt_s: 0.01,
            ..s.clone()
        };
        let e = synthesize(&RRS, &coarse).unwrap_err().to_string();
        assert!(e.starts_with("dt_s"), "{e}");
        let e = synthesize(&RRS, &MatchSettings { zeta: 0.0, ..s })
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("damping"), "{e}");
    }
}
