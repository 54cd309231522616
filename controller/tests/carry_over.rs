//! APC's carry-over of a notch switch (`controller.apc.carry_over_notches`): the cascade's
//! response before over after at the tone, checked against the sets' responses measured
//! in the time domain, and what it spares a loop whose drive at the tone is the command
//! through the notches.

use controller::apc::{Apc, ApcConfig, Tone};
use controller::biquad::Df1State;
use controller::notch_cascade::NotchCascade;
use nalgebra::Complex;
use protocol::{BiquadCoeffs, NotchSet};
use shaketable_controller as controller;
use std::f64::consts::TAU;

const T: f64 = 1e-4;

/// Eq 22 written out here (ξ 0.08, depth 0.02, the default bench's notch).
fn notch(f_hz: f64) -> BiquadCoeffs {
    let (xi, a) = (0.08, 0.02);
    let o = (std::f64::consts::PI * f_hz * T).tan();
    let d = 1.0 + 2.0 * xi * o + o * o;
    BiquadCoeffs {
        alpha2: (1.0 + 2.0 * xi * a * o + o * o) / d,
        alpha1: 2.0 * (o * o - 1.0) / d,
        alpha0: (1.0 - 2.0 * xi * a * o + o * o) / d,
        beta1: 2.0 * (o * o - 1.0) / d,
        beta0: (1.0 - 2.0 * xi * o + o * o) / d,
    }
}

fn set(centres: &[f64], effective_cycle: u64) -> NotchSet {
    let mut s = NotchSet {
        effective_cycle,
        count: centres.len() as u32,
        ..NotchSet::default()
    };
    for (i, f) in centres.iter().enumerate() {
        s.sections[i] = notch(*f);
    }
    s
}

/// The steady response of `set` at `f_hz`, measured: a sine through its sections, 2 s to
/// settle, then a lock-in over whole cycles of the output against the input.
fn measured_response(set: &NotchSet, f_hz: f64) -> Complex<f64> {
    let mut st = [Df1State::default(); 4];
    let (mut y_sum, mut x_sum) = (Complex::new(0.0, 0.0), Complex::new(0.0, 0.0));
    let settle = (2.0 / T) as u64;
    let n = (settle as f64 + (f_hz * 1.0).round() / f_hz / T).round() as u64;
    for k in 0..n {
        let x = (TAU * f_hz * k as f64 * T).sin();
        let mut y = x;
        for (s, c) in st.iter_mut().zip(&set.sections[..set.count as usize]) {
            y = s.process(c, y);
        }
        if k >= settle {
            let e = Complex::from_polar(1.0, -TAU * f_hz * k as f64 * T);
            y_sum += e * y;
            x_sum += e * x;
        }
    }
    y_sum / x_sum
}

#[test]
fn the_switch_ratio_is_the_sets_measured_response_before_over_after() {
    let mut c = NotchCascade::new(1e-4);
    let (a, b) = (set(&[38.9, 66.4], 1), set(&[35.9, 66.4], 2));
    c.propose(&a).unwrap();
    assert!(c.begin_cycle(1));
    c.propose(&b).unwrap();
    assert!(c.begin_cycle(2));
    for f in [3.0, 40.0, 45.0] {
        let want = measured_response(&a, f) / measured_response(&b, f);
        let got = c.switch_ratio(f, T);
        assert!((got / want - 1.0).norm() < 1e-3, "{f} Hz: {got} vs {want}");
    }
    // At 40 Hz the 38.9 Hz notch passes a third of what the 35.9 Hz one does.
    assert!((0.2..0.6).contains(&c.switch_ratio(40.0, T).norm()));
}

/// A loop whose response at the tone is the command through the cascade (no feedback):
/// APC converges with one set, the set switches at 3 s and APC stops observing (no update
/// corrects the switch); returns the largest error from 0.45 to 0.55 s after the switch,
/// once the switch's own transient in the sections' state (τ = 1/(ξω) = 55 ms) is gone.
fn error_after_switch(carry_over: bool) -> f64 {
    let tone = Tone {
        f_hz: 40.0,
        amplitude_m_s2: 3.0,
        phase_rad: 0.0,
    };
    let cfg = ApcConfig {
        carry_over_notches: carry_over,
        ..ApcConfig::default()
    };
    let mut apc = Apc::new(&cfg, &[tone], 0.0, 0.0, T);
    let mut cascade = NotchCascade::new(1e-4);
    cascade.propose(&set(&[38.9], 0)).unwrap();
    let mut st = [Df1State::default(); 4];
    let switch = (3.0 / T) as u64;
    let mut worst: f64 = 0.0;
    for k in 0..switch + (0.55 / T) as u64 {
        if k == switch {
            cascade.propose(&set(&[35.9], k)).unwrap();
        }
        if cascade.begin_cycle(k) {
            apc.notches_switched(k, |f| cascade.switch_ratio(f, T));
        }
        let mut y = apc.command(k, 1.0);
        for (s, c) in st.iter_mut().zip(cascade.sections()) {
            y = s.process(c, y);
        }
        let e = 3.0 * (TAU * 40.0 * k as f64 * T).sin() - y;
        if k < switch {
            apc.observe(k, e);
        } else if k > switch + (0.45 / T) as u64 {
            worst = worst.max(e.abs());
        }
    }
    worst
}

#[test]
fn a_switch_carried_over_leaves_the_tone_where_it_was() {
    let (with, without) = (error_after_switch(true), error_after_switch(false));
    eprintln!("RESULT carry-over: error after a switch {with:.3} m/s², without {without:.3}");
    // Without: the response at the tone is N_B/N_A of the reference, the error
    // 3 m/s² · |1 − N_B/N_A| with the sets' responses measured on their own.
    let ratio =
        measured_response(&set(&[35.9], 0), 40.0) / measured_response(&set(&[38.9], 0), 40.0);
    let closed = 3.0 * (1.0 - ratio).norm();
    assert!(
        (without / closed - 1.0).abs() < 0.02,
        "{without} vs {closed}"
    );
    // With: the tone as it was.
    assert!(with < 0.01 * without, "{with} vs {without}");
}
