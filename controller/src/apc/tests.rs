use super::ladder::{DEFAULT_LEVELS_DB, LevelLadder};
use super::*;

/// A loop whose gain and phase at the tone are known in closed form: a first-order lag
/// y_k = p y_{k−1} + (1 − p) u_{k−D} (a pole and a D-sample delay), with
/// G(e^{jωT}) = (1 − p) e^{−jωDT} / (1 − p e^{−jωT}). APC must find 1/G and make the
/// response the reference.
#[test]
fn converges_on_a_loop_with_a_known_gain_and_phase() {
    let t = 1e-4;
    let (p, delay) = (0.98, 30usize);
    let tone = Tone {
        f_hz: 40.0,
        amplitude_m_s2: 3.0,
        phase_rad: 0.3,
    };
    let mut apc = Apc::new(&ApcConfig::default(), &[tone], 0.0, 0.0, t);
    let w = std::f64::consts::TAU * 40.0;
    let g = C::from_polar(1.0 - p, -w * delay as f64 * t) / (1.0 - p * C::from_polar(1.0, -w * t));
    let mut u = vec![0.0; delay + 1];
    let mut y = 0.0;
    let mut err_last_s: f64 = 0.0;
    for k in 0..(5.0 / t) as u64 {
        u.rotate_right(1);
        u[0] = apc.command(k, 1.0);
        y = p * y + (1.0 - p) * u[delay];
        let tk = k as f64 * t;
        apc.observe(k, 3.0 * (w * tk + 0.3).sin() - y);
        if tk > 4.0 {
            err_last_s = err_last_s.max((y - 3.0 * (w * tk + 0.3).sin()).abs());
        }
    }
    let corr = apc.corrections().next().unwrap();
    assert!(
        (corr - g.inv()).norm() < 1e-3 * g.inv().norm(),
        "{corr} vs {}",
        g.inv()
    );
    assert!(err_last_s < 3e-3, "{err_last_s}");
}

#[test]
fn the_command_is_the_reference_before_the_first_update_and_never_steps() {
    let t = 1e-4;
    let tone = Tone {
        f_hz: 10.0,
        amplitude_m_s2: 1.0,
        phase_rad: 0.0,
    };
    let mut apc = Apc::new(&ApcConfig::default(), &[tone], 0.5, 0.0, t);
    assert_eq!(apc.command(100, 1.0), 0.0);
    let k = 5000 + 500;
    let want = (std::f64::consts::TAU * 10.0 * 0.05).sin();
    assert!((apc.command(k, 1.0) - want).abs() < 1e-12);
    // A response at half the amplitude: the command grows, continuously.
    let mut last = apc.command(0, 1.0);
    let mut worst: f64 = 0.0;
    for k in 0..40_000u64 {
        let c = apc.command(k, 1.0);
        let r = (std::f64::consts::TAU * 10.0 * (k as f64 * t - 0.5)).sin();
        apc.observe(k, r - 0.5 * c);
        worst = worst.max((c - last).abs());
        last = c;
    }
    // A 10 Hz sine of amplitude up to 2 moves at most 2·ω·T per sample.
    assert!(
        worst < 2.0 * std::f64::consts::TAU * 10.0 * t * 1.05,
        "{worst}"
    );
    let corr = apc.corrections().next().unwrap();
    assert!((corr.norm() - 2.0).abs() < 0.01, "{corr}");
}

/// A mode 1 Hz below the tone (39 Hz, ζ = 0.035, 1/(ζω) = 0.12 s: eq 35's first mode),
/// as a digital resonator of unit DC gain, y_k = 2r cos θ y_{k−1} − r² y_{k−2} + b₀ u_k,
/// whose response at the tone is the closed form
/// G = b₀ / (1 − 2r cos θ e^{−jωT} + r² e^{−2jωT}). Returns the largest error over the
/// second after `after_updates_s` of updates and the final correction against 1/G.
fn beside_a_mode(cfg: &ApcConfig, after_updates_s: f64) -> (f64, f64) {
    beside_a_mode_skipping(cfg, after_updates_s, |_| false).0
}

/// A 39 Hz mode (ζ = 0.035) at 2 kHz as a digital resonator of unit DC gain,
/// y_k = 2r cos θ y_{k−1} − r² y_{k−2} + b₀ u_k, beside a 40 Hz 3 m/s² tone; `g` is its
/// closed-form response at the tone, G = b₀ z⁻¹ / (1 − 2r cos θ z⁻¹ + r² z⁻²) (the error
/// at k sees the response to the drives before k: one cycle of delay).
struct Resonator {
    t: f64,
    r: f64,
    th: f64,
    b0: f64,
    w: f64,
    g: C,
    tone: Tone,
}

impl Resonator {
    fn new() -> Self {
        let t = 1.0 / 2000.0;
        let (f_mode, zeta) = (39.0, 0.035);
        let wn = std::f64::consts::TAU * f_mode;
        let r = (-zeta * wn * t).exp();
        let th = wn * (1.0 - zeta * zeta).sqrt() * t;
        let b0 = 1.0 - 2.0 * r * th.cos() + r * r;
        let w = std::f64::consts::TAU * 40.0;
        let zi = C::from_polar(1.0, -w * t);
        let g = b0 * zi / (1.0 - 2.0 * r * th.cos() * zi + r * r * zi * zi);
        let tone = Tone {
            f_hz: 40.0,
            amplitude_m_s2: 3.0,
            phase_rad: 0.0,
        };
        Self {
            t,
            r,
            th,
            b0,
            w,
            g,
            tone,
        }
    }
}

/// As `beside_a_mode`, but the controller skips the cycles `skip` names: the plant
/// holds the last drive, and APC sees neither the command nor the error of those
/// cycles. Also returns the updates skipped and the largest step of the command.
fn beside_a_mode_skipping(
    cfg: &ApcConfig,
    after_updates_s: f64,
    mut skip: impl FnMut(u64) -> bool,
) -> ((f64, f64), u64, f64) {
    let Resonator {
        t,
        r,
        th,
        b0,
        w,
        g,
        tone,
    } = Resonator::new();
    let mut apc = Apc::new(cfg, &[tone], 0.0, 0.0, t);
    let (mut y1, mut y2, mut u) = (0.0, 0.0, 0.0);
    let (mut worst, mut step): (f64, f64) = (0.0, 0.0);
    let end = after_updates_s + 1.0;
    for k in 0..(end / t) as u64 {
        let tk = k as f64 * t;
        // The error seen at k is that of the response to the drives before k.
        let e = 3.0 * (w * tk).sin() - y1;
        if !skip(k) {
            let next = apc.command(k, 1.0);
            step = step.max((next - u).abs());
            u = next;
            apc.observe(k, e);
        }
        if tk >= after_updates_s {
            worst = worst.max(e.abs());
        }
        let y = 2.0 * r * th.cos() * y1 - r * r * y2 + b0 * u;
        (y2, y1) = (y1, y);
    }
    let corr = apc.corrections().next().unwrap();
    let rel = (corr - g.inv()).norm() / g.inv().norm();
    ((worst, rel), apc.skipped_updates(), step)
}

#[test]
fn the_ring_of_a_mode_beside_the_tone_is_fitted_not_waited_out() {
    let fitted = ApcConfig::default();
    let waited = ApcConfig {
        predict: false,
        settle_s: 0.2,
        block_s: 0.05,
        ..fitted
    };
    let (fit_1s, fit_corr) = beside_a_mode(&fitted, 1.0);
    let (wait_1s, _) = beside_a_mode(&waited, 1.0);
    let (_, wait_corr) = beside_a_mode(&waited, 4.0);
    eprintln!(
        "1 s of updates beside a 39 Hz mode: max error {fit_1s:.4} (fitted) vs {wait_1s:.4} m/s2 (waited)"
    );
    // The paper's 0.1 m/s² on a 3 m/s² tone where |G| = 11.3 and ∠G = −119° at 40 Hz.
    assert!(fit_1s < 0.1, "{fit_1s}");
    assert!(fit_1s < 0.5 * wait_1s, "{fit_1s} vs {wait_1s}");
    // Both end at the closed form's 1/G.
    assert!(
        fit_corr < 1e-3 && wait_corr < 1e-2,
        "{fit_corr} {wait_corr}"
    );
}

#[test]
fn skipped_cycles_skip_the_update_they_fall_in_and_never_step_the_command() {
    // 0.2 % of cycles start a run of 0–6 more skipped cycles (a late controller; the plant holds
    // the drive), as `tests/late_controller.rs` does to the whole process set.
    let mut x: u64 = 0x2545_f491_4f6c_dd1d;
    let mut left = 0u64;
    let skip = move |_k: u64| {
        if left > 0 {
            left -= 1;
            return true;
        }
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        if x.is_multiple_of(500) {
            left = x % 7;
            return true;
        }
        false
    };
    let cfg = ApcConfig::default();
    let ((worst, rel), skipped, step) = beside_a_mode_skipping(&cfg, 3.0, skip);
    eprintln!(
        "skipping: max error {worst:.4} m/s2 after 3 s, correction off 1/G by {rel:.2e}, {skipped} updates skipped, largest command step {step:.3}"
    );
    assert!(skipped > 0);
    // The held drives ring the mode (a held 40 Hz drive is a step of up to ωT·|C|):
    // the error left is theirs, not a wrong correction's.
    assert!(rel < 0.01, "{rel}");
    // A 40 Hz command of amplitude |C| ≤ 3 (the reference, before APC has corrected it
    // to 3/|G|) moves at most ωT·|C| per cycle; across a skip of up to 7 cycles, 8
    // times that: the command follows its sine through a skip and never jumps.
    let wt = std::f64::consts::TAU * 40.0 / 2000.0;
    assert!(step < 8.0 * wt * 3.0 * 1.05, "{step}");
    assert!(worst < 0.1, "{worst}");
}

/// The resonator of `beside_a_mode` (|G| = 11.3 at 40 Hz: a tone the loop amplifies
/// elevenfold) started on a ladder: returns the largest |y| over the whole run, the cycle the
/// test level was reached, the final correction against the closed form's 1/G, and the
/// largest error over the last second.
fn ladder_start(levels_db: &[f64]) -> (f64, Option<u64>, f64, f64) {
    let Resonator {
        t,
        r,
        th,
        b0,
        w,
        g,
        tone,
    } = Resonator::new();
    let ladder = LevelLadder::new(levels_db, 0.05).unwrap();
    let mut apc = Apc::new(&ApcConfig::default(), &[tone], 0.0, 0.0, t).with_ladder(&ladder);
    let (mut y1, mut y2) = (0.0, 0.0);
    let (mut peak, mut last_s): (f64, f64) = (0.0, 0.0);
    let end_s = 4.0;
    for k in 0..(end_s / t) as u64 {
        let tk = k as f64 * t;
        let a_r = apc.level(k) * 3.0 * (w * tk).sin();
        let u = apc.command(k, 1.0);
        apc.observe(k, a_r - y1);
        if tk >= end_s - 1.0 {
            last_s = last_s.max((a_r - y1).abs());
        }
        let y = 2.0 * r * th.cos() * y1 - r * r * y2 + b0 * u;
        (y2, y1) = (y1, y);
        peak = peak.max(y.abs());
    }
    let corr = apc.corrections().next().unwrap();
    let rel = (corr - g.inv()).norm() / g.inv().norm();
    (peak, apc.full_level_cycle(), rel, last_s)
}

#[test]
fn a_ladder_start_never_shows_the_test_level_through_the_uncorrected_loop() {
    // Without a ladder the first 0.1 s of the tone go through |G| = 11.3: 34 m/s² for 3.
    let (straight, full_straight, _, _) = ladder_start(&[]);
    assert_eq!(full_straight, Some(0));
    assert!(straight > 10.0 * 3.0, "{straight}");
    let (peak, full, rel, last_s) = ladder_start(&DEFAULT_LEVELS_DB);
    eprintln!(
        "ladder start beside a 39 Hz mode: peak {peak:.3} m/s2 (straight: {straight:.2}), \
         test level at {:?} s, correction off 1/G by {rel:.1e}, last-second error {last_s:.4}",
        full.map(|k| k as f64 / 2000.0)
    );
    // −24 dB through |G| = 11.3 is 0.71 of the test level; every later level goes through
    // the measured inverse.
    assert!(peak < 1.10 * 3.0, "{peak}");
    let full = full.expect("the test level is reached");
    // Two updates at −24 dB (the unity drive's, then the inverse's check) with the ring's
    // wait between, then a 0.3 s ramp and one update per later level: about 1.8 s.
    assert!((full as f64 / 2000.0) < 2.0, "{full}");
    assert!(rel < 1e-3, "{rel}");
    assert!(last_s < 0.05, "{last_s}");
}

#[test]
fn a_level_ramps_within_one_block_and_the_command_never_steps() {
    let t = 1.0 / 2000.0;
    let tone = Tone {
        f_hz: 40.0,
        amplitude_m_s2: 1.0,
        phase_rad: 0.0,
    };
    let ladder = LevelLadder::new(&[-12.0, -6.0, 0.0], 0.05).unwrap();
    let mut apc = Apc::new(&ApcConfig::default(), &[tone], 0.0, 0.0, t).with_ladder(&ladder);
    let w = std::f64::consts::TAU * 40.0;
    let (mut last_c, mut last_l) = (0.0, apc.level(0));
    let (mut step_c, mut step_l): (f64, f64) = (0.0, 0.0);
    for k in 0..(3.0 / t) as u64 {
        let l = apc.level(k);
        let c = apc.command(k, 1.0);
        // A loop of gain 0.5: the error is half the reference.
        apc.observe(k, l * (w * k as f64 * t).sin() - 0.5 * c);
        step_c = step_c.max((c - last_c).abs());
        step_l = step_l.max((l - last_l).abs());
        (last_c, last_l) = (c, l);
    }
    assert_eq!(apc.level_db(), 0.0);
    // Each step is a raised cosine over 0.3 s (600 cycles) of at most 0.5: at most
    // (π/2)·0.5/600 per cycle.
    let ramp = std::f64::consts::FRAC_PI_2 * 0.5 / 600.0;
    assert!(step_l <= ramp * 1.001, "{step_l} vs {ramp}");
    // A 40 Hz command of amplitude ≤ 2 moves at most 2ωT per cycle, plus the ramp's share.
    assert!(step_c < 2.0 * w * t + 2.0 * ramp, "{step_c}");
    let corr = apc.corrections().next().unwrap();
    assert!((corr.norm() - 2.0).abs() < 0.01, "{corr}");
}

#[test]
fn a_ladder_is_checked_and_names_its_key() {
    let bad = |l: &[f64], tol: f64| LevelLadder::new(l, tol).unwrap_err().field;
    assert_eq!(
        bad(&[-6.0, -12.0, 0.0], 0.05),
        "controller.reference.levels_db[1]"
    );
    assert_eq!(
        bad(&[-6.0, f64::NAN], 0.05),
        "controller.reference.levels_db[1]"
    );
    assert_eq!(bad(&[-12.0, -6.0], 0.05), "controller.reference.levels_db");
    assert_eq!(bad(&[3.0], 0.05), "controller.reference.levels_db[0]");
    assert_eq!(bad(&[0.0], 0.0), "controller.reference.level_tolerance");
    assert_eq!(LevelLadder::new(&[], 0.05).unwrap().levels, vec![1.0]);
    let l = LevelLadder::new(&[-20.0, 0.0], 0.05).unwrap();
    assert!((l.levels[0] - 0.1).abs() < 1e-15 && l.levels[1] == 1.0);
}
