//! The detector's equations against independent computations.

use detector::anf::SinCosAnf;
use detector::design::{NotchDesign, notch_eq22, notch_eq34, omega_c_from_lambda};
use detector::fir_lms::{BlockLambda, FirLms, hz_to_lambda, lambda_to_hz, optimal_lambda};
use dsp::biquad::response;
use shaketable_detector as detector;
use std::f64::consts::TAU;

const T: f64 = 1e-4;

#[test]
fn notch_depth_at_centre_and_flat_at_half_and_double() {
    let d = NotchDesign::default();
    for fc in [20.0, 38.9, 66.3, 100.0, 400.0] {
        let c = notch_eq34(hz_to_lambda(fc, T), d.xi, d.notch_depth);
        let (centre, _) = response(&c, fc, T);
        assert!(
            (centre / d.notch_depth - 1.0).abs() < 0.01,
            "{fc}: |H(fc)| = {centre}"
        );
        for f in [0.5 * fc, 2.0 * fc] {
            let db = 20.0 * response(&c, f, T).0.log10();
            assert!(db.abs() < 0.1, "{fc}: {f} Hz is {db:.3} dB");
        }
    }
}

#[test]
fn eq34_equals_eq22_with_omega_from_eq33() {
    for i in 1..2000 {
        let lambda = -1.0 + 2.0 * i as f64 / 2000.0;
        for (xi, a) in [(0.08, 0.02), (0.3, 0.05), (1.0, 0.5)] {
            let p = notch_eq34(lambda, xi, a);
            let q = notch_eq22(omega_c_from_lambda(lambda), xi, a);
            for (x, y) in [
                (p.alpha2, q.alpha2),
                (p.alpha1, q.alpha1),
                (p.alpha0, q.alpha0),
                (p.beta1, q.beta1),
                (p.beta0, q.beta0),
            ] {
                assert!((x - y).abs() < 1e-12, "λ {lambda}: {x} vs {y}");
            }
        }
    }
}

#[test]
fn paper_table1_rows_violate_eq34_and_ours_do_not() {
    // For any notch of eq 34, α₂ + α₀ = 2/(1 + ξ√(1−λ²)) = 1 + β₀.
    let paper: [(&str, [f64; 5]); 3] = [
        ("39 Hz", [0.86, 1.92, 0.97, 1.92, 0.60]),
        ("60 Hz", [0.91, 1.42, 0.56, 1.42, 0.99]),
        ("65 Hz", [0.98, 1.84, 0.94, 1.84, 0.94]),
    ];
    for (name, [a2, a1, a0, _b1, b0]) in paper {
        // Two-decimal rounding moves the sum by at most ±0.015; every row is further off.
        let gap: f64 = (a2 + a0) - (1.0 + b0);
        assert!(
            gap.abs() > 0.015,
            "{name}: paper row satisfies the identity ({gap})"
        );
        // Eq 34 gives α₁ = −2λ/(1 + ξ√(1−λ²)) < 0 below fs/4; the table prints it positive.
        assert!(a1 > 0.0);
    }
    let d = NotchDesign::default();
    for f in [39.0, 60.0, 65.0] {
        let c = notch_eq34(hz_to_lambda(f, T), d.xi, d.notch_depth);
        assert!(((c.alpha2 + c.alpha0) - (1.0 + c.beta0)).abs() < 1e-12);
    }
}

/// A multi-sine x_k = Σ aᵢ cos(ωᵢkT + θᵢ) with frequencies on a 1 Hz grid (period 1 s).
fn multisine(a: &[f64], f: &[f64], k: usize) -> f64 {
    a.iter()
        .zip(f)
        .enumerate()
        .map(|(i, (a, f))| a * (TAU * f * k as f64 * T + 0.7 * i as f64).cos())
        .sum()
}

#[test]
fn eq30_closed_form_equals_block_minimiser_and_lms_converges_to_it() {
    let a = [1.0, 3.0, 0.5, 2.0];
    let f = [35.0, 39.0, 43.0, 47.0];
    let expected = optimal_lambda(&a, &f, T);
    // Block least squares over whole periods (10 s of a 1 s periodic signal).
    let mut block = BlockLambda::default();
    block.push(multisine(&a, &f, 0));
    block.push(multisine(&a, &f, 1));
    block.take(); // history primed: the sums now cover exactly 10 periods
    for k in 2..100_002 {
        block.push(multisine(&a, &f, k));
    }
    let got = block.take().unwrap();
    assert!((got - expected).abs() < 1e-6, "{got} vs {expected}");
    // LMS (eq 32), normalised, small step; its λ averaged over the last 10 s.
    // The power estimate must average over many beat periods, or the normalisation weights
    // the quiet instants of the beat more and shifts the fixed point.
    let mut lms = FirLms::new(hz_to_lambda(30.0, T), 2e-5, true, 100_000.0, (-1.0, 1.0));
    let (mut sum, mut n) = (0.0, 0);
    for k in 0..400_000 {
        lms.step(multisine(&a, &f, k));
        if k >= 300_000 {
            sum += lms.lambda();
            n += 1;
        }
    }
    let mean = sum / n as f64;
    let (fe, fg) = (lambda_to_hz(expected, T), lambda_to_hz(mean, T));
    assert!((fe - fg).abs() < 0.05, "LMS {fg} Hz vs eq 30 {fe} Hz");
}

#[test]
fn lms_finds_a_single_sine_to_0_1_percent_at_any_amplitude() {
    for amplitude in [1e-3, 1.0, 1e3] {
        let f0 = 42.7;
        let mut lms = FirLms::new(hz_to_lambda(35.0, T), 5e-3, true, 200.0, (-1.0, 1.0));
        for k in 0..50_000 {
            lms.step(amplitude * (TAU * f0 * k as f64 * T).sin());
        }
        let f = lambda_to_hz(lms.lambda(), T);
        assert!((f / f0 - 1.0).abs() < 1e-3, "amplitude {amplitude}: {f} Hz");
    }
}

#[test]
fn sincos_anf_with_fixed_frequency_is_the_notch_of_eq20() {
    // Eq 20 from d to ε, evaluated here, against the ANF's measured steady-state gain.
    let (fr, alpha, c): (f64, f64, f64) = (50.0, 2e-3, 1.0);
    for f in [30.0, 45.0, 49.0, 51.0, 60.0, 90.0] {
        let mut anf = SinCosAnf::new(fr, T, alpha, c, 0.0, 1, (1.0, 1000.0));
        let (mut pin, mut pout) = (0.0, 0.0);
        for k in 0..200_000 {
            let d = (TAU * f * k as f64 * T).sin();
            let e = anf.step(d);
            if k >= 100_000 {
                pin += d * d;
                pout += e * e;
            }
        }
        let measured = (pout / pin).sqrt();
        let z = nalgebra::Complex::from_polar(1.0, TAU * f * T);
        let cw = (TAU * fr * T).cos();
        let num = z * z - z * (2.0 * cw) + 1.0;
        let den = z * z - z * (2.0 * (1.0 - alpha * c * c / 2.0) * cw) + (1.0 - alpha * c * c);
        let eq20 = (num / den).norm();
        assert!(
            (measured - eq20).abs() < 0.01 * eq20.max(0.01),
            "{f} Hz: {measured} vs eq 20 {eq20}"
        );
    }
}

#[test]
fn sincos_anf_estimates_a_single_sine_to_0_1_percent() {
    let f0 = 61.3;
    let mut anf = SinCosAnf::new(55.0, T, 5e-3, 1.0, 0.5, 200, (20.0, 200.0));
    for k in 0..100_000 {
        anf.step(2.0 * (TAU * f0 * k as f64 * T + 0.3).sin());
    }
    let f = anf.estimate_hz();
    assert!((f / f0 - 1.0).abs() < 1e-3, "{f} Hz");
}

/// `initial_notches`: a set for cycle 0 at each mode's expected frequency, the design of
/// eq 34 there (closed form: |N| = notch_depth at the centre), sequence 1; the first
/// estimate's set follows with sequence 2. Off (the default): nothing.
#[test]
fn the_initial_set_notches_the_expected_modes_from_cycle_0() {
    use detector::{Detector, DetectorConfig, DetectorInput};
    let cfg = DetectorConfig {
        initial_notches: true,
        ..DetectorConfig::default()
    };
    let rate_hz = 10_000.0;
    let mut det = Detector::new(&cfg, rate_hz).unwrap();
    let set = det.initial_notches().expect("a set");
    assert_eq!((set.effective_cycle, set.sequence, set.count), (0, 1, 2));
    for (i, mode) in cfg.modes.iter().enumerate() {
        assert_eq!(set.centre_hz[i], mode.expected_hz);
        let (mag, _) = response(&set.sections[i], mode.expected_hz, 1.0 / rate_hz);
        assert!((mag - cfg.notch.notch_depth).abs() < 1e-6, "{mag}");
    }
    let next = (0..20_000u64)
        .find_map(|k| {
            let t = k as f64 / rate_hz;
            let x = DetectorInput {
                acceleration_m_s2: 0.1 * (TAU * 39.0 * t).sin(),
                reference_m_s2: 0.0,
                drive: 0.01 * (TAU * 39.0 * t).sin(),
                test_level: true,
            };
            det.step(k, &x).notch_set
        })
        .expect("the first estimate's set");
    assert_eq!(next.sequence, 2);
    let mut off = Detector::new(&DetectorConfig::default(), rate_hz).unwrap();
    assert!(off.initial_notches().is_none());
}
