//! Response spectra of a motion (issue #33 item 1): the peak response of single-degree-of-
//! freedom oscillators to a base acceleration, the measure seismic qualification specifies
//! motion by (a required response spectrum, met by the test response spectrum of the
//! table's measured motion).
//!
//! Each oscillator obeys ẍ + 2ζω ẋ + ω² x = −a(t), x the displacement relative to the base,
//! ω = 2π f; its pseudo-acceleration is PSA = ω² max|x| (in the units of a). Between samples
//! the record is taken as a straight line, and the oscillator is advanced exactly over each
//! step (Nigam & Jennings, 1969, "Calculation of response spectra from strong-motion
//! earthquake records", BSSA 59(2); the ramp-invariant discretisation): the transition of
//! the state (x, ẋ, a, ȧ) over Δt is the matrix exponential of the system with ȧ constant,
//! computed here by scaling and squaring, so no closed-form coefficient can be mistyped. A
//! step longer than a twentieth of the oscillator's period is split (the record's straight
//! line sampled within it), so that the peak between two samples of a stiff oscillator is
//! not missed by more than about 1 % (cos(π/20) = 0.988).
//!
//! Checked against closed forms in the tests below: a sine at the oscillator's frequency
//! (PSA = A/2ζ), far below it (PSA = A), and a velocity impulse (PSA = ω ΔV e^{−ζω t*}).

/// Steps per oscillator period at least (a record step longer than T/20 is split).
pub const STEPS_PER_PERIOD: f64 = 20.0;

/// The damping of a standard response spectrum (5 %).
pub const STANDARD_ZETA: f64 = 0.05;

/// One oscillator's exact step over `dt_s`: the state (x, v) at the step's end from (x, v)
/// at its start and the base acceleration at both ends.
#[derive(Debug, Clone, Copy)]
pub struct OscillatorStep {
    /// Rows x and v of the transition, columns x, v, a, ȧ.
    m: [[f64; 4]; 2],
    dt_s: f64,
}

type M4 = [[f64; 4]; 4];

fn mul(a: &M4, b: &M4) -> M4 {
    let mut c = [[0.0; 4]; 4];
    for (i, row) in c.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

/// exp(A) by scaling and squaring with a 20-term Taylor series (‖A/2^s‖ ≤ 0.5).
fn expm(a: &M4) -> M4 {
    let norm = a
        .iter()
        .map(|r| r.iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let s = if norm > 0.5 {
        (norm / 0.5).log2().ceil() as i32
    } else {
        0
    };
    let scale = 0.5f64.powi(s);
    let a: M4 = a.map(|r| r.map(|x| x * scale));
    let mut sum: M4 = [[0.0; 4]; 4];
    let mut term: M4 = [[0.0; 4]; 4];
    for i in 0..4 {
        sum[i][i] = 1.0;
        term[i][i] = 1.0;
    }
    for k in 1..=20 {
        term = mul(&term, &a).map(|r| r.map(|x| x / k as f64));
        for i in 0..4 {
            for j in 0..4 {
                sum[i][j] += term[i][j];
            }
        }
    }
    for _ in 0..s {
        sum = mul(&sum, &sum);
    }
    sum
}

impl OscillatorStep {
    /// The step of an oscillator at `f_hz` with damping ratio `zeta` over `dt_s`.
    pub fn new(f_hz: f64, zeta: f64, dt_s: f64) -> Self {
        let w = core::f64::consts::TAU * f_hz;
        // d/dt (x, v, a, ȧ) with ȧ constant over the step.
        let a: M4 = [
            [0.0, dt_s, 0.0, 0.0],
            [-w * w * dt_s, -2.0 * zeta * w * dt_s, -dt_s, 0.0],
            [0.0, 0.0, 0.0, dt_s],
            [0.0; 4],
        ];
        let e = expm(&a);
        Self {
            m: [e[0], e[1]],
            dt_s,
        }
    }

    /// (x, v) after the step from (x, v), the base acceleration going from `a0` to `a1`.
    #[inline]
    pub fn advance(&self, (x, v): (f64, f64), a0: f64, a1: f64) -> (f64, f64) {
        let slope = (a1 - a0) / self.dt_s;
        let row = |r: &[f64; 4]| r[0] * x + r[1] * v + r[2] * a0 + r[3] * slope;
        (row(&self.m[0]), row(&self.m[1]))
    }
}

/// The pseudo-acceleration ω² max|x| of the oscillator at `f_hz`, damping `zeta`, to the
/// base acceleration `record` sampled every `dt_s` (from rest; in the record's units).
/// None for a record shorter than two samples or a non-positive frequency, step or damping
/// outside [0, 1).
pub fn pseudo_acceleration(record: &[f64], dt_s: f64, f_hz: f64, zeta: f64) -> Option<f64> {
    let valid = record.len() >= 2
        && dt_s > 0.0
        && dt_s.is_finite()
        && f_hz > 0.0
        && f_hz.is_finite()
        && (0.0..1.0).contains(&zeta);
    if !valid {
        return None;
    }
    let split = (dt_s * f_hz * STEPS_PER_PERIOD).ceil().max(1.0);
    let sub = split as usize;
    let step = OscillatorStep::new(f_hz, zeta, dt_s / split);
    let (mut state, mut peak) = ((0.0, 0.0), 0.0f64);
    for w in record.windows(2) {
        let (a0, a1) = (w[0], w[1]);
        for j in 0..sub {
            let at = |k: usize| a0 + (a1 - a0) * k as f64 / split;
            state = step.advance(state, at(j), at(j + 1));
            peak = peak.max(state.0.abs());
        }
    }
    let w = core::f64::consts::TAU * f_hz;
    Some(w * w * peak)
}

/// The ⅙-octave frequencies 2^(k/6) Hz within [`lo_hz`, `hi_hz`], ascending.
pub fn sixth_octave_hz(lo_hz: f64, hi_hz: f64) -> Vec<f64> {
    if !(lo_hz > 0.0 && hi_hz >= lo_hz && hi_hz.is_finite()) {
        return Vec::new();
    }
    let first = (6.0 * lo_hz.log2() - 1e-9).ceil() as i32;
    let last = (6.0 * hi_hz.log2() + 1e-9).floor() as i32;
    (first..=last).map(|k| 2f64.powf(k as f64 / 6.0)).collect()
}

/// The pseudo-acceleration spectrum of `record` at `frequencies_hz` (see
/// [`pseudo_acceleration`]); None where that is.
pub fn spectrum(record: &[f64], dt_s: f64, frequencies_hz: &[f64], zeta: f64) -> Option<Vec<f64>> {
    frequencies_hz
        .iter()
        .map(|&f| pseudo_acceleration(record, dt_s, f, zeta))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::TAU;

    fn sine(a: f64, f_hz: f64, dt_s: f64, seconds: f64) -> Vec<f64> {
        (0..=(seconds / dt_s) as usize)
            .map(|i| a * (TAU * f_hz * i as f64 * dt_s).sin())
            .collect()
    }

    #[test]
    fn a_sine_at_the_oscillator_gives_a_over_two_zeta() {
        // Steady state at resonance: |x| = A / (2ζω²), PSA = A / 2ζ = 10 A at 5 %. From
        // rest the envelope grows as 1 − e^{−ζωt}: 40 s at 2 Hz leaves e^{−25}.
        for (f_hz, dt_s) in [(2.0, 0.005), (10.0, 0.001), (25.0, 0.0005)] {
            let rec = sine(0.3, f_hz, dt_s, 40.0);
            let psa = pseudo_acceleration(&rec, dt_s, f_hz, 0.05).unwrap();
            let want = 0.3 / (2.0 * 0.05);
            assert!(
                (psa / want - 1.0).abs() < 0.01,
                "{f_hz} Hz at {dt_s} s: {psa} against {want}"
            );
        }
    }

    #[test]
    fn far_above_the_motion_the_oscillator_follows_it_rigidly() {
        // ω ≫ Ω: x ≈ −a/ω², PSA → the peak acceleration (the zero-period limit). At 100 Hz
        // against 1 Hz the steady state is 1/(1 − 10⁻⁴) of it, and the transient from rest
        // decays within 0.1 s.
        let rec = sine(0.5, 1.0, 0.001, 5.0);
        let psa = pseudo_acceleration(&rec, 0.001, 100.0, 0.05).unwrap();
        assert!((psa / 0.5 - 1.0).abs() < 0.01, "{psa}");
    }

    #[test]
    fn a_velocity_impulse_gives_its_closed_form() {
        // x(t) = −(ΔV/ω_d) e^{−ζωt} sin ω_d t, whose largest |x| is at tan ω_d t* =
        // √(1−ζ²)/ζ: PSA = ω ΔV e^{−ζω t*}. One sample of ΔV/Δt (a triangle of area ΔV).
        for (f_hz, zeta) in [(2.0, 0.05), (5.0, 0.02), (1.0, 0.2)] {
            let (dt_s, dv) = (1e-4, 0.1);
            let mut rec = vec![0.0; (3.0 / dt_s) as usize];
            rec[10] = dv / dt_s;
            let psa = pseudo_acceleration(&rec, dt_s, f_hz, zeta).unwrap();
            let w = TAU * f_hz;
            let wd = w * (1.0 - zeta * zeta).sqrt();
            let t_peak = ((1.0 - zeta * zeta).sqrt() / zeta).atan() / wd;
            let want = w * dv * (-zeta * w * t_peak).exp();
            assert!(
                (psa / want - 1.0).abs() < 0.01,
                "{f_hz} Hz, ζ {zeta}: {psa} against {want}"
            );
        }
    }

    #[test]
    fn a_split_step_equals_the_record_resampled_on_its_straight_lines() {
        // A 30 Hz oscillator on a 0.01 s record: each step split in 6. The same as the
        // record linearly resampled at 1/6 of its step, run unsplit.
        let rec: Vec<f64> = (0..400).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
        let fine: Vec<f64> = rec
            .windows(2)
            .flat_map(|w| (0..6).map(move |j| w[0] + (w[1] - w[0]) * j as f64 / 6.0))
            .chain(rec.last().copied())
            .collect();
        let split = pseudo_acceleration(&rec, 0.01, 30.0, 0.05).unwrap();
        let resampled = pseudo_acceleration(&fine, 0.01 / 6.0, 30.0, 0.05).unwrap();
        assert!(
            (split / resampled - 1.0).abs() < 1e-9,
            "{split} vs {resampled}"
        );
    }

    #[test]
    fn the_sixth_octave_points_are_powers_of_two_to_the_sixth() {
        let f = sixth_octave_hz(1.0, 2.0);
        assert_eq!(f.len(), 7);
        assert!((f[0] - 1.0).abs() < 1e-12 && (f[6] - 2.0).abs() < 1e-12);
        assert!((f[1] / f[0] - 2f64.powf(1.0 / 6.0)).abs() < 1e-12);
        assert!(sixth_octave_hz(2.0, 1.0).is_empty());
    }

    #[test]
    fn bad_input_gives_none() {
        assert_eq!(pseudo_acceleration(&[0.0], 0.01, 1.0, 0.05), None);
        assert_eq!(pseudo_acceleration(&[0.0, 1.0], 0.0, 1.0, 0.05), None);
        assert_eq!(pseudo_acceleration(&[0.0, 1.0], 0.01, -1.0, 0.05), None);
        assert_eq!(pseudo_acceleration(&[0.0, 1.0], 0.01, 1.0, 1.0), None);
    }
}
