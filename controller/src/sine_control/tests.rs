use super::*;

const RATE_HZ: f64 = 10_000.0;

/// A loop with a mode at `f_hz` of damping `zeta` (unit gain at DC), its response
/// ω² / (s² + 2ζωs + ω²) stepped at the rate (semi-implicit Euler), times `gain`.
struct Mode {
    w: f64,
    zeta: f64,
    x: f64,
    v: f64,
}

impl Mode {
    fn new(f_hz: f64, zeta: f64) -> Self {
        Self {
            w: core::f64::consts::TAU * f_hz,
            zeta,
            x: 0.0,
            v: 0.0,
        }
    }

    fn step(&mut self, u: f64) -> f64 {
        let dt = 1.0 / RATE_HZ;
        let acc = self.w * self.w * (u - self.x) - 2.0 * self.zeta * self.w * self.v;
        self.v += acc * dt;
        self.x += self.v * dt;
        self.x
    }
}

/// A log sweep of 0.5 m/s², `f0` → `f1` over `dur` s, faded in over 0.1 s, run through
/// `mode` scaled by `gain(t)`; returns the controller, and per cycle the measured a, the
/// phase and the frequency.
fn sweep_through(
    cfg: &SineControlConfig,
    (f0, f1, dur): (f64, f64, f64),
    mut mode: Mode,
    gain: impl Fn(f64) -> f64,
) -> (SineControl, Vec<f64>, Vec<f64>, Vec<f64>) {
    let kind = crate::reference::ReferenceKind::Sweep {
        amplitude_m_s2: 0.5,
        f0_hz: f0,
        f1_hz: f1,
        duration_s: dur,
        log: true,
    };
    let reference = crate::reference::Reference::new(&kind, 0.0, 0.1, None).unwrap();
    let mut sc = SineControl::new(cfg, f0, RATE_HZ);
    let (mut a_out, mut phase, mut freq) = (Vec::new(), Vec::new(), Vec::new());
    let mut a = 0.0;
    for k in 0..(dur * RATE_HZ) as u64 {
        let t = k as f64 / RATE_HZ;
        let point = reference.sweep_point(t);
        let c = sc.command(point);
        let r = reference.value(t);
        sc.observe(k, r, r - a);
        let p = point.unwrap();
        a_out.push(a);
        phase.push(p.phase_rad);
        freq.push(p.f_hz);
        a = gain(t) * mode.step(c);
    }
    (sc, a_out, phase, freq)
}

/// |a| / 0.5 over consecutive windows of two periods, fitted by least squares at the
/// sweep's phases (independent of the tracking filter): (frequency, ratio) per window.
fn fitted_ratios(a: &[f64], phase: &[f64], freq: &[f64], from_s: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut k = (from_s * RATE_HZ) as usize;
    while k < a.len() {
        let n = (2.0 * RATE_HZ / freq[k]) as usize;
        if k + n > a.len() {
            break;
        }
        let (re, im) = dsp::fit::sine_phasor(&a[k..k + n], &phase[k..k + n]).unwrap();
        out.push((freq[k + n / 2], re.hypot(im) / 0.5));
        k += n;
    }
    out
}

#[test]
fn a_sweep_across_a_mode_is_held_within_tolerance() {
    // A 5x mode at 39 Hz (zeta 0.1), swept 10 -> 120 Hz in 30 s (7.2 octaves a minute).
    let cfg = SineControlConfig::default();
    let (sc, a, phase, freq) =
        sweep_through(&cfg, (10.0, 120.0, 30.0), Mode::new(39.0, 0.1), |_| 1.0);
    let ratios = fitted_ratios(&a, &phase, &freq, 0.5);
    let worst = ratios
        .iter()
        .fold(0.0f64, |m, (_, r)| m.max((r - 1.0).abs()));
    eprintln!("RESULT worst |a| / command - 1 along the sweep: {worst:.4}");
    assert!(worst < 0.10, "{worst}: {ratios:?}");
    // Without control the mode shows 1/(2 zeta) = 5x: the check can fail.
    let (_, a0, p0, f0) = sweep_through(
        &SineControlConfig {
            correction_per_cycle: 1e-4,
            ..cfg
        },
        (10.0, 120.0, 30.0),
        Mode::new(39.0, 0.1),
        |_| 1.0,
    );
    let peak = fitted_ratios(&a0, &p0, &f0, 0.5)
        .iter()
        .fold(0.0f64, |m, (_, r)| m.max(*r));
    assert!(peak > 4.0, "{peak}");
    let rep = sc.report();
    assert!(rep.active && rep.abort_cycle.is_none(), "{rep:?}");
    assert!(rep.max_over < 0.10 && rep.max_under > -0.10, "{rep:?}");
    assert_eq!(rep.drive_limited.s, 0.0, "{rep:?}");
    // At 120 Hz the correction is the mode's inverse: |T| = 1 / |1 − (f/f_n)²| ≈ 0.118.
    let t_120 = 1.0 / ((120.0f64 / 39.0).powi(2) - 1.0);
    let k = sc.correction().norm();
    assert!(
        (k * t_120 - 1.0).abs() < 0.05,
        "|K| {k} vs 1/|T| {}",
        1.0 / t_120
    );
}

#[test]
fn where_the_correction_reaches_its_limit_the_band_is_reported_drive_limited() {
    // A 20 Hz mode: at 120 Hz the loop is -31 dB, past the 20 dB the correction may take.
    let cfg = SineControlConfig::default();
    let (sc, ..) = sweep_through(&cfg, (10.0, 120.0, 20.0), Mode::new(20.0, 0.3), |_| 1.0);
    let rep = sc.report();
    eprintln!("RESULT drive-limited {:?}", rep.drive_limited);
    // 1/|T| = (f/20)² - 1 reaches 10 (20 dB) at 66 Hz.
    assert!(rep.drive_limited.s > 1.0, "{rep:?}");
    assert!(
        rep.drive_limited.from_hz > 60.0 && rep.drive_limited.to_hz > 115.0,
        "{rep:?}"
    );
    assert!(rep.max_under_limited < -0.3, "{rep:?}");
    assert!(rep.abort_cycle.is_none(), "{rep:?}");
    assert!(
        (20.0 * sc.correction().norm().log10() - cfg.max_gain_db).abs() < 1e-6,
        "{}",
        sc.correction()
    );
}

#[test]
fn a_loop_whose_gain_jumps_aborts_within_the_abort_time() {
    // The loop's gain jumps 5x at 5 s (14 dB, 8 dB past the 6 dB band): the rate limit of
    // 40 dB/s needs 0.2 s to bring it back within the band, longer than abort_s 0.1.
    let cfg = SineControlConfig::default();
    let (sc, ..) = sweep_through(&cfg, (10.0, 40.0, 10.0), Mode::new(80.0, 0.3), |t| {
        if t < 5.0 { 1.0 } else { 5.0 }
    });
    let rep = sc.report();
    let k = rep.abort_cycle.expect("no abort");
    let after_s = k as f64 / RATE_HZ - 5.0;
    eprintln!(
        "RESULT abort {after_s:.3} s after the jump at {:?}",
        rep.abort_at
    );
    assert!(sc.aborted());
    assert!(
        after_s > cfg.abort_s && after_s < cfg.abort_s + 0.1,
        "{after_s}"
    );
    assert!(rep.abort_at.unwrap().1 > 2.0, "{rep:?}");
    // No abort when the band is off.
    let (off, ..) = sweep_through(
        &SineControlConfig {
            abort_db: 0.0,
            ..cfg
        },
        (10.0, 40.0, 10.0),
        Mode::new(80.0, 0.3),
        |t| if t < 5.0 { 1.0 } else { 5.0 },
    );
    assert!(!off.aborted());
}

#[test]
fn the_command_never_steps_and_a_notch_switch_carries_the_correction_over() {
    let cfg = SineControlConfig::default();
    let mut sc = SineControl::new(&cfg, 10.0, RATE_HZ);
    let kind = crate::reference::ReferenceKind::Sweep {
        amplitude_m_s2: 1.0,
        f0_hz: 10.0,
        f1_hz: 20.0,
        duration_s: 2.0,
        log: false,
    };
    let reference = crate::reference::Reference::new(&kind, 0.0, 0.0, None).unwrap();
    let mut last = 0.0;
    for k in 0..20_000u64 {
        let t = k as f64 / RATE_HZ;
        let c = sc.command(reference.sweep_point(t));
        // A loop at half the gain: the correction rises toward 2, continuously.
        sc.observe(k, reference.value(t), reference.value(t) - 0.5 * c);
        let bound = 1.0 * sc.correction().norm() * core::f64::consts::TAU * 20.0 / RATE_HZ;
        assert!(
            (c - last).abs() <= 1.5 * bound + 1e-6,
            "cycle {k}: {last} -> {c}"
        );
        last = c;
    }
    assert!(
        (sc.correction().norm() - 2.0).abs() < 0.01,
        "{}",
        sc.correction()
    );
    let before = sc.correction();
    sc.notches_switched(|_| C::new(0.0, 2.0));
    assert!((sc.correction() - before * C::new(0.0, 2.0)).norm() < 1e-9);
    // Outside the sweep the command is the reference's zero.
    assert_eq!(sc.command(None), 0.0);
}

#[test]
fn a_bad_key_is_named() {
    let bad = SineControlConfig {
        correction_per_cycle: 0.0,
        ..SineControlConfig::default()
    };
    let e = bad.validate().unwrap_err();
    assert_eq!(e.field, "controller.sine_control.correction_per_cycle");
    let bad = SineControlConfig {
        tracking_cycles: f64::NAN,
        ..SineControlConfig::default()
    };
    assert_eq!(
        bad.validate().unwrap_err().field,
        "controller.sine_control.tracking_cycles"
    );
}
