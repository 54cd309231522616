//! The biquad and the designs against closed forms and against each other: the frequency
//! response formula against the filter run in the time domain, eq 22 against the bilinear
//! map of its analog notch, eq 34 against eq 22 through eq 33, the band-pass's bandwidth.

use std::f64::consts::{PI, TAU};

use protocol::BiquadCoeffs;
use shaketable_dsp::biquad::{Df1State, dc_group_delay_samples, response};
use shaketable_dsp::design::{bandpass, notch_eq22, notch_eq34, omega_c_from_lambda};

const T: f64 = 1e-4;

/// Runs `c` on a unit sine at `f_hz` until it is steady, then fits y = A sin + B cos over
/// whole cycles (least squares, closed form for an orthogonal basis): (|H|, ∠H).
fn measured(c: &BiquadCoeffs, f_hz: f64) -> (f64, f64) {
    let mut s = Df1State::default();
    let w = TAU * f_hz * T;
    let period = (1.0 / (f_hz * T)).round() as usize;
    let settle = 200_000;
    let cycles = 50;
    let (mut a, mut b, mut n) = (0.0, 0.0, 0.0);
    for k in 0..settle + cycles * period {
        let x = (w * k as f64).sin();
        let y = s.process(c, x);
        if k >= settle {
            a += y * (w * k as f64).sin();
            b += y * (w * k as f64).cos();
            n += 1.0;
        }
    }
    let (a, b) = (2.0 * a / n, 2.0 * b / n);
    ((a * a + b * b).sqrt(), b.atan2(a))
}

fn wrap(p: f64) -> f64 {
    (p + PI).rem_euclid(TAU) - PI
}

#[test]
fn the_response_formula_is_what_the_filter_does_in_time() {
    let notch = notch_eq22((PI * 40.0 * T).tan(), 0.08, 0.02);
    let bp = bandpass(62.5, 2.0, T);
    // Frequencies of a whole number of samples per cycle: the fit's basis is orthogonal.
    for (c, f) in [
        (notch, 20.0),
        (notch, 31.25),
        (notch, 40.0),
        (notch, 50.0),
        (notch, 100.0),
        (bp, 31.25),
        (bp, 62.5),
    ] {
        let (m, p) = response(&c, f, T);
        let (mm, mp) = measured(&c, f);
        assert!(
            (m - mm).abs() < 2e-3 * m.max(0.01),
            "{f} Hz: |H| {m} vs {mm}"
        );
        assert!(wrap(p - mp).abs() < 2e-3, "{f} Hz: phase {p} vs {mp}");
    }
}

#[test]
fn eq22_is_the_bilinear_map_of_its_analog_notch() {
    // H(s) = (s² + 2ξaΩs + Ω²)/(s² + 2ξΩs + Ω²) at s = j tan(ωT/2), the bilinear map of
    // z = e^{jωT}: the analog formula evaluated directly.
    let (f_c, xi, a) = (40.0, 0.08, 0.02);
    let om = (PI * f_c * T).tan();
    let c = notch_eq22(om, xi, a);
    for f in [1.0, 10.0, 30.0, 39.0, 40.0, 41.0, 60.0, 400.0, 4000.0] {
        let s = (PI * f * T).tan();
        let (nr, ni) = (om * om - s * s, 2.0 * xi * a * om * s);
        let (dr, di) = (om * om - s * s, 2.0 * xi * om * s);
        let analog = ((nr * nr + ni * ni) / (dr * dr + di * di)).sqrt();
        let (m, _) = response(&c, f, T);
        assert!((m - analog).abs() < 1e-9, "{f} Hz: {m} vs {analog}");
    }
    assert!(
        (response(&c, f_c, T).0 - a).abs() < 1e-9,
        "depth a at the centre"
    );
    assert!(
        (response(&c, 0.5 / T, T).0 - 1.0).abs() < 1e-9,
        "1 at Nyquist"
    );
}

#[test]
fn eq34_from_lambda_is_eq22_from_the_centre_through_eq33() {
    for f_c in [5.0, 39.0, 66.0, 500.0, 2000.0] {
        let lambda = (TAU * f_c * T).cos();
        let om = omega_c_from_lambda(lambda);
        assert!(
            (om - (PI * f_c * T).tan()).abs() < 1e-12,
            "eq 33 at {f_c} Hz"
        );
        let (a, b) = (notch_eq34(lambda, 0.08, 0.02), notch_eq22(om, 0.08, 0.02));
        for (x, y) in [
            (a.alpha2, b.alpha2),
            (a.alpha1, b.alpha1),
            (a.alpha0, b.alpha0),
            (a.beta1, b.beta1),
            (a.beta0, b.beta0),
        ] {
            assert!((x - y).abs() < 1e-12, "{f_c} Hz: {x} vs {y}");
        }
    }
}

#[test]
fn the_bandpass_is_one_q_wide_at_minus_3_db() {
    // RBJ's constant-peak band-pass is the bilinear map of (s/Q)/(s² + s/Q + 1): its −3 dB
    // points satisfy |Ω² − Ω₀²| = ΩΩ₀/Q in the prewarped frequency, so Ω₊ − Ω₋ = Ω₀/Q.
    let (f0, q) = (66.0, 2.0);
    let c = bandpass(f0, q, T);
    let w0 = (PI * f0 * T).tan();
    let half = |sign: f64| {
        let r = 1.0 / (2.0 * q);
        let w = w0 * ((r * r + 1.0).sqrt() + sign * r);
        w.atan() / (PI * T)
    };
    for f in [half(-1.0), half(1.0)] {
        let (m, _) = response(&c, f, T);
        assert!((m - 0.5f64.sqrt()).abs() < 1e-9, "{f} Hz: {m}");
    }
    assert!(response(&c, 0.0, T).0 < 1e-12, "no DC");
}

#[test]
fn dc_group_delay_of_pure_delays_and_a_symmetric_fir() {
    let d = |alpha2, alpha1, alpha0| BiquadCoeffs {
        alpha2,
        alpha1,
        alpha0,
        beta1: 0.0,
        beta0: 0.0,
    };
    assert_eq!(dc_group_delay_samples(&d(1.0, 0.0, 0.0)), 0.0);
    assert_eq!(dc_group_delay_samples(&d(0.0, 1.0, 0.0)), 1.0);
    assert_eq!(dc_group_delay_samples(&d(0.0, 0.0, 1.0)), 2.0);
    // One-pole low-pass y = (1−p)x + p·y[k−1]: delay p/(1−p) samples at DC.
    let p = 0.9;
    let lp = BiquadCoeffs {
        alpha2: 1.0 - p,
        alpha1: 0.0,
        alpha0: 0.0,
        beta1: -p,
        beta0: 0.0,
    };
    assert!((dc_group_delay_samples(&lp) - p / (1.0 - p)).abs() < 1e-12);
}

#[test]
fn a_new_set_takes_over_a_running_state_without_a_jump() {
    // Two notches 1 Hz apart under a running 10 Hz sine, far from both: the output before and
    // after the switch moves no more than the sine itself does in a sample.
    let (a, b) = (
        notch_eq34((TAU * 39.0 * T).cos(), 0.08, 0.02),
        notch_eq34((TAU * 40.0 * T).cos(), 0.08, 0.02),
    );
    let mut s = Df1State::default();
    let w = TAU * 10.0 * T;
    let mut last = 0.0;
    let mut worst_step: f64 = 0.0;
    let mut switch_step = 0.0;
    for k in 0..100_000 {
        let c = if k < 60_000 { &a } else { &b };
        let y = s.process(c, (w * k as f64).sin());
        if k > 50_000 {
            let step = (y - last).abs();
            if k == 60_000 {
                switch_step = step;
            } else {
                worst_step = worst_step.max(step);
            }
        }
        last = y;
    }
    assert!(
        switch_step <= 1.01 * worst_step,
        "{switch_step} vs {worst_step}"
    );
}
