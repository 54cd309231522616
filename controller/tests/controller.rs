//! The controller's parts against closed forms.

use controller::apc::{Apc, ApcConfig, Tone};
use controller::biquad::Df1State;
use controller::input_filter::{InputFilter, InputFilterConfig};
use controller::notch_cascade::{NotchCascade, Rejection};
use controller::reference::{G_M_S2, Reference, ReferenceKind};
use controller::{Controller, ControllerConfig, Feedback};
use nalgebra::Complex;
use protocol::{BiquadCoeffs, NotchSet};
use shaketable_controller as controller;
use std::f64::consts::TAU;

const T: f64 = 1e-4;

/// Eq 22 written out here at 10 kHz (the controller only runs coefficients, it does not
/// design them).
fn notch(f_hz: f64, xi: f64, a: f64) -> BiquadCoeffs {
    notch_at(f_hz, xi, a, T)
}

fn set(centres: &[f64], effective_cycle: u64) -> NotchSet {
    let mut s = NotchSet {
        effective_cycle,
        count: centres.len() as u32,
        ..NotchSet::default()
    };
    for (i, f) in centres.iter().enumerate() {
        s.sections[i] = notch(*f, 0.08, 0.02);
    }
    s
}

#[test]
fn switching_sets_under_a_steady_sine_steps_less_than_1_percent() {
    // 10 Hz sine, amplitude 1, through the cascade; every 0.1 s a new set as the detector
    // sends them while a resonance drifts (0.5 Hz steps, 39 -> 48 Hz and 66 -> 70.5 Hz).
    // The output may not jump by more than 1 % of the amplitude beyond its normal change.
    // (Adding a whole section is another matter: a notch at 66 Hz has 0.024 rad of phase at
    // 10 Hz, so its steady state differs by 2.4 %; that is the new filter, not a transient.)
    let mut c = NotchCascade::new(1e-3);
    let sets: Vec<NotchSet> = (0..19)
        .map(|i| set(&[39.0 + 0.5 * i as f64, 66.0 + 0.25 * i as f64], 0))
        .collect();
    let w = TAU * 10.0 * T;
    let mut last = None::<f64>;
    let mut worst_excess: f64 = 0.0;
    for k in 0..20_000u64 {
        if k % 1000 == 500 {
            c.propose(&NotchSet {
                effective_cycle: k,
                ..sets[(k / 1000) as usize % sets.len()]
            })
            .unwrap();
        }
        c.begin_cycle(k);
        let y = c.process((w * k as f64).sin());
        if let Some(l) = last {
            // A 10 Hz unit sine changes by at most w per sample.
            worst_excess = worst_excess.max((y - l).abs() - w);
        }
        if k > 2000 {
            last = Some(y);
        } else {
            last = Some(y);
            worst_excess = 0.0;
        }
    }
    assert!(c.applied() >= 19, "{}", c.applied());
    assert!(
        worst_excess < 0.01,
        "largest step beyond the sine's own: {worst_excess:.5}"
    );
}

#[test]
fn unstable_or_nan_sets_are_rejected_counted_and_the_last_good_stays() {
    let mut c = NotchCascade::new(1e-3);
    c.propose(&set(&[40.0], 0)).unwrap();
    c.begin_cycle(0);
    let good = *c.active();
    let mut bad = set(&[40.0], 1);
    bad.sections[0].beta0 = 1.2; // poles outside the unit circle
    assert_eq!(c.propose(&bad), Err(Rejection::Unstable));
    let mut nan = set(&[40.0], 1);
    nan.sections[0].alpha1 = f64::NAN;
    assert_eq!(c.propose(&nan), Err(Rejection::NotFinite));
    let mut marginal = set(&[40.0], 1);
    marginal.sections[0].beta0 = 0.9995; // radius 0.99975 > 1 - 1e-3
    marginal.sections[0].beta1 = -1.999;
    assert_eq!(c.propose(&marginal), Err(Rejection::Unstable));
    c.begin_cycle(5);
    assert_eq!(c.rejected(), 3);
    assert_eq!(c.rejected_by(), [0, 1, 2, 0]);
    assert_eq!(*c.active(), good);
}

#[test]
fn a_notch_centred_outside_the_band_is_rejected_and_its_centre_is_read_back() {
    // The centre read from the coefficients is cos(2 pi f T) for eq 22 written out above.
    for f in [3.0, 39.0, 66.0, 1500.0] {
        let lambda = controller::notch_cascade::notch_centre_cos(&notch(f, 0.08, 0.02)).unwrap();
        assert!((lambda - (TAU * f * T).cos()).abs() < 1e-12, "{f}");
    }
    assert_eq!(
        controller::notch_cascade::notch_centre_cos(&BiquadCoeffs::IDENTITY),
        None
    );
    let mut c = NotchCascade::new(1e-3).with_band_hz(5.0, 1000.0, T);
    c.propose(&set(&[39.0, 66.0], 0)).unwrap();
    for f in [3.0, 1500.0] {
        assert_eq!(c.propose(&set(&[39.0, f], 0)), Err(Rejection::OutOfBand));
    }
    assert_eq!(c.rejected_by(), [0, 0, 0, 2]);
    // A pass-through section inside a set is not a notch and is allowed.
    let mut s = set(&[39.0, 66.0], 0);
    s.sections[1] = BiquadCoeffs::IDENTITY;
    c.propose(&s).unwrap();
}

#[test]
fn input_filter_matches_eq1_at_steady_state() {
    // d_r/r = K_u/(s² + v₀s + d₀) and a_r/r = s²·that, evaluated here, with the ZOH's
    // half-sample delay and sinc of the held input.
    let cfg = InputFilterConfig::default();
    let w0 = TAU * cfg.omega0_hz;
    for f in [0.2, 0.4, 1.0, 3.0, 10.0, 40.0] {
        let mut filt = InputFilter::new(&cfg, T);
        let w = TAU * f;
        let n_settle = (20.0 / (cfg.zeta0 * w0) / T) as usize;
        let periods = (f * 5.0).ceil().max(1.0);
        let n = (periods / f / T).round() as usize;
        let (mut dc, mut ds, mut ac, mut as_, mut norm) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for k in 0..n_settle + n {
            let t = k as f64 * T;
            let out = filt.step((w * t).sin());
            if k >= n_settle {
                let (s, c) = (w * t).sin_cos();
                ds += out.d_m * s;
                dc += out.d_m * c;
                as_ += out.a_m_s2 * s;
                ac += out.a_m_s2 * c;
                norm += s * s;
            }
        }
        let got_d = nalgebra::Complex::new(ds / norm, dc / norm);
        let got_a = nalgebra::Complex::new(as_ / norm, ac / norm);
        let s = nalgebra::Complex::new(0.0, w);
        let g = cfg.ku / (s * s + s * (2.0 * cfg.zeta0 * w0) + w0 * w0);
        let x = std::f64::consts::PI * f * T;
        let zoh = nalgebra::Complex::from_polar(x.sin() / x, -x);
        let exp_d = g * zoh;
        // a_r is sampled at the start of the hold: no half-sample delay on the r term.
        let exp_a =
            nalgebra::Complex::new(cfg.ku, 0.0) - (s * (2.0 * cfg.zeta0 * w0) + w0 * w0) * g * zoh;
        assert!(
            (got_d - exp_d).norm() < 2e-3 * exp_d.norm(),
            "{f} Hz d: {got_d} vs {exp_d}"
        );
        assert!(
            (got_a - exp_a).norm() < 2e-3 * exp_a.norm().max(1e-3),
            "{f} Hz a: {got_a} vs {exp_a}"
        );
    }
}

#[test]
fn elcentro_is_scaled_to_the_requested_pga_and_keeps_its_shape() {
    let r = Reference::new(&ReferenceKind::Elcentro { pga_g: 0.5 }, 0.0, 0.0, None).unwrap();
    // Record peak: -0.31882 g at t = 2.02 s (data/README.md).
    let peak = r.value(2.02);
    assert!((peak + 0.5 * G_M_S2).abs() < 1e-9, "{peak}");
    assert!((r.duration_s().unwrap() - 31.18).abs() < 1e-9);
    let max = (0..(31.2 / T) as usize)
        .map(|k| r.value(k as f64 * T).abs())
        .fold(0.0, f64::max);
    assert!((max - 0.5 * G_M_S2).abs() < 1e-9, "{max}");
}

#[test]
fn an_at2_file_reference_is_the_built_in_record() {
    // The shipped PEER .AT2 file as a `file` reference (its header gives DT and the unit g),
    // scaled like the built-in record to 0.5 g: the same motion at every sample.
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../data/elcentro_1940_ns.AT2");
    let kind = ReferenceKind::File {
        path: path.into(),
        dt_s: None,
        scale: 0.5 / 0.31882,
    };
    let history = controller::reference::load_history(&kind).unwrap();
    let file = Reference::new(&kind, 0.0, 0.0, history.clone()).unwrap();
    let built_in = Reference::new(&ReferenceKind::Elcentro { pga_g: 0.5 }, 0.0, 0.0, None).unwrap();
    assert_eq!(file.duration_s(), built_in.duration_s());
    for k in 0..(31.2 / 1e-3) as usize {
        let t = k as f64 * 1e-3;
        assert!((file.value(t) - built_in.value(t)).abs() < 1e-9, "{t}");
    }
    // A dt_s that contradicts the header is named.
    let wrong = ReferenceKind::File {
        path: path.into(),
        dt_s: Some(0.01),
        scale: 1.0,
    };
    let e = Reference::new(&wrong, 0.0, 0.0, history).unwrap_err();
    assert!(e.contains("controller.reference.dt_s"), "{e}");
}

#[test]
fn nan_or_out_of_range_feedback_latches_the_safe_stop() {
    for bad in [f64::NAN, f64::INFINITY, 1e4] {
        let mut c = Controller::new(&ControllerConfig::default(), T, None).unwrap();
        for k in 0..100 {
            let out = c.step(k, &Feedback::default());
            assert!(out.drive.is_finite());
        }
        let out = c.step(
            100,
            &Feedback {
                displacement_m: 0.0,
                acceleration_m_s2: bad,
            },
        );
        assert!(out.safe_stop && out.drive == 0.0);
        let out = c.step(101, &Feedback::default());
        assert!(out.safe_stop && out.drive == 0.0, "latched");
    }
}

#[test]
fn df1_state_is_the_signal_history() {
    // Identity coefficients pass the signal and keep it as state.
    let mut st = Df1State::default();
    for x in [1.0, 2.0, 3.0] {
        assert_eq!(st.process(&BiquadCoeffs::IDENTITY, x), x);
    }
    assert_eq!(st.last_output(), 3.0);
}

/// Eq 22 at sample period `t_s`.
fn notch_at(f_hz: f64, xi: f64, a: f64, t_s: f64) -> BiquadCoeffs {
    let o = (std::f64::consts::PI * f_hz * t_s).tan();
    let d = 1.0 + 2.0 * xi * o + o * o;
    BiquadCoeffs {
        alpha2: (1.0 + 2.0 * xi * a * o + o * o) / d,
        alpha1: 2.0 * (o * o - 1.0) / d,
        alpha0: (1.0 - 2.0 * xi * a * o + o * o) / d,
        beta1: 2.0 * (o * o - 1.0) / d,
        beta0: (1.0 - 2.0 * xi * o + o * o) / d,
    }
}

#[test]
fn the_stability_margin_is_a_decay_rate_so_the_default_notch_passes_at_any_loop_rate() {
    // The paper's 39 Hz mode, default width ξ 0.08 and depth 0.02: its poles decay at
    // -ln(r)/T ≈ 19.6 /s whatever the rate, above the default 10 /s. (A radius margin of
    // 1e-3 rejected it at 20 kHz, where r = 0.99902.)
    let cfg = ControllerConfig {
        reference: ReferenceKind::None,
        ..ControllerConfig::default()
    };
    for rate_hz in [1_000.0, 10_000.0, 20_000.0, 50_000.0] {
        let t = 1.0 / rate_hz;
        let section = notch_at(39.0, 0.08, 0.02, t);
        let decay_per_s = -section.pole_radius().ln() / t;
        assert!(
            (decay_per_s - 19.6).abs() < 0.3,
            "{rate_hz} Hz: {decay_per_s}"
        );
        let mut c = Controller::new(&cfg, t, None).unwrap();
        let mut s = NotchSet {
            count: 1,
            ..NotchSet::default()
        };
        s.sections[0] = section;
        assert_eq!(c.propose_notches(&s), Ok(()), "{rate_hz} Hz");
        // A section decaying at 5 /s is refused at every rate.
        let r: f64 = (-5.0 * t).exp();
        s.sections[0] = BiquadCoeffs {
            beta1: -2.0 * r * (TAU * 39.0 * t).cos(),
            beta0: r * r,
            ..section
        };
        assert_eq!(
            c.propose_notches(&s),
            Err(Rejection::Unstable),
            "{rate_hz} Hz"
        );
    }
}

// APC's carry-over of a notch switch (`controller.apc.carry_over_notches`): the cascade's
// response before over after at the tone, checked against the sets' responses measured in
// the time domain, and what it spares a loop whose drive at the tone is the command
// through the notches.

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
