//! The libraries closed in one loop (the reference simulation) on both plant presets: the
//! paper's section 5 claims, each measured against the plant's own ground truth.

use controller::reference::ReferenceKind;
use detector::DetectorConfig;
use shaketable::config::RunConfig;
use shaketable::sim::Simulation;
use shaketable_tests::{after_identification, identification, run_recording, transfer_magnitude};

/// Runs identification and returns (time s, estimates) at every 0.05 s, plus the truth.
fn estimate_history(name: &str, duration_s: f64) -> (Vec<(f64, Vec<f64>)>, Vec<f64>) {
    let cfg = identification(name, duration_s);
    let mut sim = Simulation::new(&cfg).unwrap();
    let truth = sim.plant().resonance_peaks_hz(cfg.truth_derivative());
    let step = (0.05 * cfg.rate_hz) as u64;
    let mut out = Vec::new();
    for i in 1..=(cfg.cycles() / step) {
        sim.run(step, |_| {});
        out.push((i as f64 * 0.05, sim.detector().estimates_hz().collect()));
    }
    (out, truth)
}

/// First time from which every estimate stays within `tol_hz` of the truth to the end.
fn settled_within(history: &[(f64, Vec<f64>)], truth: &[f64], tol_hz: f64) -> Option<f64> {
    let ok = |e: &Vec<f64>| e.iter().zip(truth).all(|(e, t)| (e - t).abs() <= tol_hz);
    let last_bad = history.iter().rposition(|(_, e)| !ok(e));
    match last_bad {
        None => history.first().map(|h| h.0),
        Some(i) if i + 1 < history.len() => Some(history[i + 1].0),
        Some(_) => None,
    }
}

#[test]
fn eq35_estimates_settle_within_half_a_hertz_in_one_second() {
    let _machine = shaketable_tests::procs::shared();
    // Paper Fig. 7. Truth: the displacement-response peaks of eq 35, 38.94 and 66.31 Hz.
    let (h, truth) = estimate_history("paper-eq35", 4.0);
    assert!(
        (truth[0] - 38.935).abs() < 0.01 && (truth[1] - 66.31).abs() < 0.01,
        "{truth:?}"
    );
    let t = settled_within(&h, &truth, 0.5).expect("never settled");
    eprintln!(
        "RESULT eq35 convergence: within 0.5 Hz from {t:.2} s; truth {truth:.3?} Hz, final {:.3?} Hz",
        h.last().unwrap().1
    );
    assert!(
        t <= 1.0,
        "settled within 0.5 Hz only from {t} s; end {:?}",
        h.last()
    );
    // The first mode has no neighbour close enough to bias the two-point fit: its estimate
    // ends within 0.06 Hz (38.895 Hz; 38.84 Hz when a cold calibration's own error of
    // +0.066 Hz was taken for a bias).
    let end = &h.last().unwrap().1;
    assert!((end[0] - truth[0]).abs() <= 0.06, "final {end:?}");
}

#[test]
fn hydraulic_estimate_settles_within_half_a_hertz() {
    let _machine = shaketable_tests::procs::shared();
    // The hydraulic model's one resonance (the 84.1 Hz velocity-response peak), started at
    // 80 Hz. Measured: within 0.5 Hz from 0.60 s with the gentle loop, from 0.30 s inside
    // the bandwidth tuning's loop, which its initial notch makes stable from cycle 0 (0.75 s
    // before `detector.initial_notches`; issue #14's bound; 0.90 / 1.05 s while eq 30's
    // powers led from cold, `detector.cold_start`).
    for (preset, bound_s) in [("hydraulic-gentle", 0.75), ("hydraulic", 0.75)] {
        let (h, truth) = estimate_history(preset, 4.0);
        assert_eq!(truth.len(), 1, "{truth:?}");
        let t = settled_within(&h, &truth, 0.5).expect("never settled");
        eprintln!(
            "RESULT {preset} convergence: within 0.5 Hz from {t:.2} s; truth {truth:.3?} Hz, final {:.3?} Hz",
            h.last().unwrap().1
        );
        assert!(
            t <= bound_s + 1e-9,
            "{preset}: settled only from {t} s; end {:?}",
            h.last()
        );
    }
}

/// Closed-loop |a/a_r| at each truth peak from a 20 s log sweep, notches off and on.
fn sweep_peaks(name: &str) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let sweep = ReferenceKind::Sweep {
        amplitude_m_s2: 0.5,
        f0_hz: 10.0,
        f1_hz: 120.0,
        duration_s: 20.0,
        log: true,
    };
    let mut result = Vec::new();
    let mut truth = Vec::new();
    for notches in [false, true] {
        let mut cfg = after_identification(name, sweep.clone(), 3.0, 23.5, notches);
        // The loop's own |a/a_r| (paper Figs. 8-9): sine control would hold it at 1.
        cfg.controller.sine_control.enabled = false;
        shaketable_tests::overshoot_trip_where_laddered(&mut cfg);
        let (sim, r, a) = run_recording(&cfg);
        truth = sim.plant().resonance_peaks_hz(cfg.truth_derivative());
        let from = (3.0 * cfg.rate_hz) as usize;
        result.push(
            truth
                .iter()
                .map(|f| transfer_magnitude(&r, &a, from, *f, 1.0 / cfg.rate_hz))
                .collect::<Vec<f64>>(),
        );
    }
    (truth, result[0].clone(), result[1].clone())
}

#[test]
fn sweep_every_resonance_peak_drops_by_20_db_eq35() {
    let _machine = shaketable_tests::procs::shared();
    // Paper Figs. 8–9.
    let (truth, off, on) = sweep_peaks("paper-eq35");
    for ((f, a), b) in truth.iter().zip(&off).zip(&on) {
        let drop_db = 20.0 * (a / b).log10();
        eprintln!("RESULT eq35 sweep at {f:.2} Hz: |a/a_r| {a:.3} -> {b:.4} ({drop_db:.1} dB)");
        assert!(
            drop_db >= 20.0,
            "{f:.2} Hz: |T| {a:.3} -> {b:.4}, drop {drop_db:.1} dB"
        );
    }
}

#[test]
fn sweep_every_resonance_peak_drops_by_20_db_hydraulic() {
    let _machine = shaketable_tests::procs::shared();
    let (truth, off, on) = sweep_peaks("hydraulic-gentle");
    for ((f, a), b) in truth.iter().zip(&off).zip(&on) {
        let drop_db = 20.0 * (a / b).log10();
        eprintln!(
            "RESULT hydraulic sweep at {f:.2} Hz: |a/a_r| {a:.3} -> {b:.4} ({drop_db:.1} dB)"
        );
        assert!(
            drop_db >= 20.0,
            "{f:.2} Hz: |T| {a:.3} -> {b:.4}, drop {drop_db:.1} dB"
        );
    }
}

/// `name`, or the eq 35 plant with its first mode moved to 37 Hz (`model = "tf"`): a
/// plant no preset knows, so any compensation must come from measurement.
fn preset(name: &str) -> RunConfig {
    if name == "tf-37hz" {
        let mut c = RunConfig::default();
        c.plant.model = plant_sim::ModelKind::Tf;
        c.plant.tf.poles[0].f_hz = 37.0;
        c
    } else {
        RunConfig::preset(name).unwrap()
    }
}

/// Max |a_r − a| from 6 s (a 3 Hz sine: 7 s), in `sim`: with APC, 1 s after the sine's level ladder
/// reached the test level (APC's updates fit the ring of eq 35's 39 Hz mode, 0.12 s, after
/// every new command instead of waiting it out). With APC, the whole run's peak |a| is
/// within 1.10 of the commanded amplitude, from the first cycle.
fn max_error(name: &str, f_hz: f64, notches: bool, apc: bool) -> f64 {
    max_error_sounding(name, f_hz, notches, apc, false)
}

/// [`max_error`], with the detector's sounding of the other modes under the sine
/// (`detector.sine_tones_rms_m_s2` at the tests' 0.004, opt-in) or without it.
fn max_error_sounding(name: &str, f_hz: f64, notches: bool, apc: bool, sounding: bool) -> f64 {
    let sine = ReferenceKind::sine(3.0, f_hz);
    // A 3 Hz tone's APC blocks are whole half periods (0.17 s): its ladder takes longer.
    let report_s = if f_hz < 10.0 { 7.0 } else { 6.0 };
    let mut cfg = after_identification("paper-eq35", sine, 2.0, report_s + 2.0, notches);
    let base = preset(name);
    cfg.plant = base.plant;
    cfg.controller.tvc = base.controller.tvc;
    cfg.detector = DetectorConfig {
        excite_until_s: 2.0,
        ..base.detector
    };
    cfg.detector.sine_tones_rms_m_s2 = if sounding {
        crate::during_sine::SOUNDING_RMS_M_S2
    } else {
        0.0
    };
    cfg.safety = base.safety;
    cfg.controller.apc.enabled = apc;
    cfg.report_after_s = report_s;
    shaketable_tests::overshoot_trip_where_laddered(&mut cfg);
    let mut sim = Simulation::new(&cfg).unwrap();
    sim.run(cfg.cycles(), |_| {});
    assert_eq!(sim.guard().tripped(), None, "{name} {f_hz} Hz");
    let s = sim.summary();
    if apc && notches {
        let full_s = sim.controller().apc().and_then(|a| a.full_level_cycle());
        let full_s = full_s.map(|k| k as f64 / cfg.rate_hz);
        let ratio = s.whole_run.with_ratio().peak_ratio.unwrap();
        eprintln!(
            "RESULT {name} {f_hz} Hz: test level at {full_s:?} s, whole-run peak {ratio:.3}x"
        );
        assert!(
            full_s.is_some_and(|t| t <= report_s - 1.0),
            "{name} {f_hz} Hz: {full_s:?}"
        );
        // `hydraulic`, unstable without its notch, has it from cycle 0
        // (`detector.initial_notches`): its first 0.1 s no longer ring to 1.11x.
        assert!(ratio <= 1.10, "{name} {f_hz} Hz: {ratio:.3}x");
    }
    s.tracking_error_max_m_s2
}

#[test]
fn sine_40_hz_tracks_to_a_tenth_with_notches_and_apc() {
    let _machine = shaketable_tests::procs::shared();
    // Paper Fig. 10: 1.8 -> < 0.1 m/s². Without APC, eq 35's own gain of ~10 at 40 Hz (its
    // 38.9 Hz peak) stays: a notch on the peak removes the peak, not the gain a hertz away.
    // APC measures the response at 40 Hz and corrects the command.
    for name in ["paper-eq35", "hydraulic", "hydraulic-gentle", "tf-37hz"] {
        let with = max_error(name, 40.0, true, true);
        let no_apc = max_error(name, 40.0, true, false);
        let unstable = name == "hydraulic";
        let no_notch = (!unstable).then(|| max_error(name, 40.0, false, true));
        // Opt-in: the other modes' tones sound under the sine, and their own motion is in
        // the error (issue #32 item 2); they start with the ladder's last step (the
        // controller's `TEST_LEVEL` drive flag), so the ladder reaches its top as silent.
        let sounding = max_error_sounding(name, 40.0, true, true, true);
        eprintln!(
            "RESULT 40 Hz 3 m/s2 max error, {name}: notches + APC {with:.3}, notches only {no_apc:.3}, APC only {} m/s2; notches + APC with the sounding (opt-in) {sounding:.3}",
            no_notch.map_or("(unstable)".to_owned(), |e| format!("{e:.3}"))
        );
        assert!(with <= 0.1, "{name}: 40 Hz {with:.3} m/s2");
        assert!(sounding <= 0.1, "{name}: 40 Hz sounding {sounding:.3} m/s2");
    }
}

#[test]
fn sine_3_hz_tracks_to_a_tenth_with_notches_and_apc() {
    let _machine = shaketable_tests::procs::shared();
    // Paper Fig. 14 (experiment): 1.5 -> 0.3 m/s².
    for name in ["paper-eq35", "hydraulic", "hydraulic-gentle", "tf-37hz"] {
        let with = max_error(name, 3.0, true, true);
        let no_apc = max_error(name, 3.0, true, false);
        eprintln!(
            "RESULT 3 Hz 3 m/s2 max error, {name}: notches + APC {with:.4}, notches only {no_apc:.4} m/s2"
        );
        assert!(with <= 0.1, "{name}: 3 Hz {with:.4} m/s2");
    }
}

/// Worst |estimate − truth| from 2 s on, with the eq 35 39 Hz mode ramping to 45 Hz over
/// 10 s from `ramp_at_s`.
fn drift_worst_error_hz(ramp_at_s: f64) -> f64 {
    let mut cfg = identification("paper-eq35", 14.0);
    cfg.plant.schedule = vec![plant_sim::schedule::DriftEvent {
        param: plant_sim::schedule::DriftParam::PoleFrequency,
        index: 0,
        at_s: ramp_at_s,
        to: 45.0,
        ramp_s: 10.0,
    }];
    cfg.detector.modes[0].search_hz = 12.0;
    let mut sim = Simulation::new(&cfg).unwrap();
    let step = (0.1 * cfg.rate_hz) as u64;
    let mut worst: f64 = 0.0;
    for i in 1..=(cfg.cycles() / step) {
        sim.run(step, |_| {});
        if i as f64 * 0.1 >= 2.0 {
            let truth = sim.plant().resonance_peaks_hz(cfg.truth_derivative())[0];
            let est = sim.detector().estimates_hz().next().unwrap();
            worst = worst.max((est - truth).abs());
        }
    }
    worst
}

#[test]
fn drifting_resonance_39_to_45_hz_is_tracked_within_1_hz() {
    let _machine = shaketable_tests::procs::shared();
    // The window slides every 31 ms, but each move of the tones holds the estimate for a
    // settle and a window (0.4 s), so the worst error depends on where the ramp starts: the
    // issue's case (ramp from 2 s) must hold 1 Hz, and 13 start phases 1.1 Hz (measured:
    // 0.30 Hz, up to 0.39 Hz; 0.42 / 0.52 Hz before the drift line's onset was freed of
    // the first mode's false bias, 0.82 / 1.006 Hz with the blocks of before).
    let issue_case = drift_worst_error_hz(2.0);
    let phases: Vec<f64> = (0..13)
        .map(|k| drift_worst_error_hz(1.8 + 0.1 * k as f64))
        .collect();
    let max = phases.iter().copied().fold(0.0, f64::max);
    let mut sorted = phases.clone();
    sorted.sort_by(f64::total_cmp);
    eprintln!(
        "RESULT drift 39 -> 45 Hz over 10 s: worst |estimate - truth| {issue_case:.3} Hz after 2 s (ramp from 2 s); over 13 ramp starts 1.8..3.0 s: median {:.3}, max {max:.3} Hz",
        sorted[6]
    );
    assert!(issue_case <= 1.0, "worst tracking error {issue_case:.3} Hz");
    assert!(
        max <= 1.1,
        "worst tracking error over start phases {phases:?}"
    );
}

#[test]
fn sim_is_deterministic_and_counts_notch_sets() {
    let _machine = shaketable_tests::procs::shared();
    let cfg = identification("paper-eq35", 2.0);
    let a = {
        let mut s = Simulation::new(&cfg).unwrap();
        s.run(cfg.cycles(), |_| {});
        s.summary()
    };
    let b = {
        let mut s = Simulation::new(&cfg).unwrap();
        s.run(cfg.cycles(), |_| {});
        s.summary()
    };
    assert_eq!(a.drive_digest, b.drive_digest);
    assert!(a.notch_sets_applied >= 2, "{a:?}");
    assert_eq!(a.notch_sets_rejected, 0);
}

#[test]
fn every_notch_set_is_applied_at_1_10_and_20_khz() {
    let _machine = shaketable_tests::procs::shared();
    // The stability margin is a decay rate, not a radius: a radius margin of 1e-3 rejected
    // the default 39 Hz notch at 20 kHz (applied 1, rejected 2 in the default run).
    for rate_hz in [1_000.0, 10_000.0, 20_000.0] {
        let mut cfg = identification("paper-eq35", 3.0);
        cfg.rate_hz = rate_hz;
        let mut s = Simulation::new(&cfg).unwrap();
        s.run(cfg.cycles(), |_| {});
        let sum = s.summary();
        assert!(sum.notch_sets_applied >= 2, "{rate_hz} Hz: {sum:?}");
        assert_eq!(sum.notch_sets_rejected, 0, "{rate_hz} Hz: {sum:?}");
    }
}
