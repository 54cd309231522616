//! Issues #14 (item 2) and #32 (item 1): the default bench (no detector key changed) follows
//! a resonance that moves during its 40 Hz sine test, with no tones, at any time of it: the
//! sine is the probe (`detector/src/reference_probe.rs`). In the reference simulation,
//! against the plant's truth, and against the same run without the probe.
//!
//! `cargo test --release -p shaketable-tests --test e2e during_sine:: -- --nocapture 2>&1 | grep RESULT`

use controller::reference::ReferenceKind;
use plant_sim::schedule::{DriftEvent, DriftParam};
use shaketable::config::RunConfig;
use shaketable::sim::Simulation;

/// What one run did after the resonance started to move.
struct Outcome {
    /// From when the notch stays within 0.5 Hz of the truth, s after the move began.
    notch_within_s: f64,
    /// Worst |notch − truth| from `worst_from_s` on, Hz.
    worst_notch_hz: f64,
    /// Final notch and truth, Hz.
    final_hz: (f64, f64),
    /// Largest tracking error after the move began, m/s².
    error_max_m_s2: f64,
    tripped: bool,
    /// The probe locked onto the sine at some point.
    followed: bool,
}

/// The default bench, `duration_s` long, the mode `schedule` names (the first without one)
/// moved by it, with or without the probe, the other trackers sounding under the sine at
/// `sine_tones_rms_m_s2` (None: the default, silent).
fn run(
    schedule: Vec<DriftEvent>,
    duration_s: f64,
    probe: bool,
    worst_from_s: f64,
    sine_tones_rms_m_s2: Option<f64>,
) -> Outcome {
    let mut cfg = RunConfig {
        duration_s,
        ..RunConfig::default()
    };
    cfg.detector.reference_probe = probe;
    if let Some(rms) = sine_tones_rms_m_s2 {
        cfg.detector.sine_tones_rms_m_s2 = rms;
    }
    let mode = schedule.first().map_or(0, |e| e.index);
    // Without the probe, without the band probes too: they follow a step under the sine
    // as well (the sine is their steady tone), and "without" is the notch left alone.
    cfg.detector.broadband_probe = probe;
    // What is measured is the detector following; a mode stepping 3 Hz under a running
    // sine moves the table past its command (the error's peak is in the RESULT line), which
    // the valve's overshoot interlock would trip on.
    cfg.safety.overshoot_margin = 0.0;
    let at_s = schedule.first().map_or(duration_s, |e| e.at_s);
    cfg.plant.schedule = schedule;
    let mut sim = Simulation::new(&cfg).unwrap();
    let step = (0.01 * cfg.rate_hz) as u64;
    let mut o = Outcome {
        notch_within_s: 0.0,
        worst_notch_hz: 0.0,
        final_hz: (f64::NAN, f64::NAN),
        error_max_m_s2: 0.0,
        tripped: false,
        followed: false,
    };
    for i in 1..=(cfg.cycles() / step) {
        let mut e: f64 = 0.0;
        sim.run(step, |r| e = e.max(r.output.tracking_error_m_s2.abs()));
        let t = i as f64 * 0.01;
        let truth = sim.plant().resonance_peaks_hz(cfg.truth_derivative())[mode];
        let notch = sim.controller().notches().active().centre_hz[mode];
        o.followed |= sim.detector().following().is_some();
        o.final_hz = (notch, truth);
        if t > at_s {
            o.error_max_m_s2 = o.error_max_m_s2.max(e);
            if (notch - truth).abs() > 0.5 {
                o.notch_within_s = t + 0.01 - at_s;
            }
        }
        if t >= worst_from_s {
            o.worst_notch_hz = o.worst_notch_hz.max((notch - truth).abs());
        }
    }
    o.tripped = sim.guard().tripped().is_some();
    o
}

fn step_at(at_s: f64, to_hz: f64) -> Vec<DriftEvent> {
    step_of(0, at_s, to_hz)
}

fn step_of(index: usize, at_s: f64, to_hz: f64) -> Vec<DriftEvent> {
    vec![DriftEvent {
        param: DriftParam::PoleFrequency,
        index,
        at_s,
        to: to_hz,
        ramp_s: 0.0,
    }]
}

/// Issue #32's window: from the test level (4.1 s, the end of the level ladder) to 1.5 s
/// before the end of the default bench's 7 s run, at eight times spread over it.
const STEP_TIMES_S: [f64; 8] = [4.1, 4.3, 4.5, 4.7, 4.9, 5.1, 5.3, 5.5];

#[test]
fn the_default_bench_follows_a_3_hz_step_at_any_time_of_its_sine() {
    let _machine = shaketable_tests::procs::shared();
    // Down (35.94 Hz) and up across the sine (41.92 Hz); every run with the probe and
    // without (the notch left where identification put it), two at a time.
    let cases: Vec<(f64, f64)> = [36.0, 42.0]
        .iter()
        .flat_map(|to| STEP_TIMES_S.iter().map(move |at| (*to, *at)))
        .collect();
    let (head, tail) = cases.split_at(cases.len() / 2);
    let outcomes: Vec<(Outcome, Outcome)> = std::thread::scope(|scope| {
        let run_all = |cs: &[(f64, f64)]| -> Vec<(Outcome, Outcome)> {
            cs.iter()
                .map(|&(to, at)| {
                    (
                        run(step_at(at, to), 7.0, true, 7.0, None),
                        run(step_at(at, to), 7.0, false, 7.0, None),
                    )
                })
                .collect()
        };
        let first = scope.spawn(move || run_all(head));
        let mut second = run_all(tail);
        let mut all = first.join().unwrap();
        all.append(&mut second);
        all
    });
    for ((to, at), (with, without)) in cases.iter().zip(&outcomes) {
        eprintln!(
            "RESULT step 38.9 -> {to} Hz at {at} s under the 40 Hz sine: notch within 0.5 Hz {:.2} s after, final {:.2} (truth {:.2}); error max {:.2} m/s2 (without the probe {:.2}, notch stays {:.2})",
            with.notch_within_s,
            with.final_hz.0,
            with.final_hz.1,
            with.error_max_m_s2,
            without.error_max_m_s2,
            without.final_hz.0,
        );
        assert!(with.followed && !with.tripped && !without.tripped);
        // Issue #32: within 0.5 Hz of the new peak, and staying there, ≤ 1.0 s after the
        // step, at any time of the test. Measured 0.71–0.76 s down, 0.66–0.86 s up.
        assert!(
            with.notch_within_s <= 1.0,
            "{to} at {at}: {} s",
            with.notch_within_s
        );
        // Without the probe the notch stays where identification left it.
        assert!(
            (without.final_hz.0 - 38.9).abs() < 0.1,
            "{}",
            without.final_hz.0
        );
        // What following costs the test: measured 0.86–1.41× the error without.
        assert!(
            with.error_max_m_s2 <= 1.5 * without.error_max_m_s2,
            "{to} at {at}: {} vs {}",
            with.error_max_m_s2,
            without.error_max_m_s2
        );
    }
}

/// Issue #32 item 2, opt-in: the second mode followed during the sine by its tracker's
/// tones sounding under it (`detector.sine_tones_rms_m_s2`, the detector's `sounding`), a
/// step of its pole 65 -> 69 Hz (its peak 66.31 -> 69.68 Hz: eq 35's 60 Hz zero makes a
/// step down of the pole move the peak by 15 Hz) at the eight times, against the same run
/// with the tones off (the notch left).
#[test]
fn sounding_tones_follow_a_step_of_the_second_mode_under_the_sine() {
    let _machine = shaketable_tests::procs::shared();
    let tones_rms = SOUNDING_RMS_M_S2;
    let (head, tail) = STEP_TIMES_S.split_at(STEP_TIMES_S.len() / 2);
    let run_all = |times: &[f64]| -> Vec<(Outcome, Outcome)> {
        times
            .iter()
            .map(|&at| {
                (
                    run(
                        step_of(1, at, 69.0),
                        7.0,
                        true,
                        7.0,
                        Some(SOUNDING_RMS_M_S2),
                    ),
                    run(step_of(1, at, 69.0), 7.0, true, 7.0, SILENT),
                )
            })
            .collect()
    };
    let outcomes: Vec<(Outcome, Outcome)> = std::thread::scope(|scope| {
        let first = scope.spawn(|| run_all(head));
        let mut second = run_all(tail);
        let mut all = first.join().unwrap();
        all.append(&mut second);
        all
    });
    // No step: the pole "moved" to where it is at the test level, so that the error max
    // is measured from there on.
    let steady = run(
        step_of(1, 4.5, 65.0),
        7.0,
        true,
        5.0,
        Some(SOUNDING_RMS_M_S2),
    );
    let quiet = run(step_of(1, 4.5, 65.0), 7.0, true, 5.0, SILENT);
    eprintln!(
        "RESULT sounding at {tones_rms} m/s2, no step: second notch worst {:.2} Hz from 5 s (silent {:.2}); error max from 4.5 s {:.3} m/s2 (silent {:.3}, {:.2}x)",
        steady.worst_notch_hz,
        quiet.worst_notch_hz,
        steady.error_max_m_s2,
        quiet.error_max_m_s2,
        steady.error_max_m_s2 / quiet.error_max_m_s2
    );
    assert!(!steady.tripped && steady.worst_notch_hz <= 0.5);
    // The tones' own share of the error (their rms in the acceleration 0.009 m/s²):
    // measured 1.28x.
    assert!(
        steady.error_max_m_s2 <= 1.3 * quiet.error_max_m_s2,
        "{} vs {}",
        steady.error_max_m_s2,
        quiet.error_max_m_s2
    );
    for (at, (with, without)) in STEP_TIMES_S.iter().zip(&outcomes) {
        eprintln!(
            "RESULT second mode 66.31 -> 69.68 Hz at {at} s under the 40 Hz sine, sounding at {tones_rms} m/s2: notch within 0.5 Hz {:.2} s after, final {:.2} (truth {:.2}); error max {:.3} m/s2 (silent, notch left: {:.3}, {:.2}x)",
            with.notch_within_s,
            with.final_hz.0,
            with.final_hz.1,
            with.error_max_m_s2,
            without.error_max_m_s2,
            with.error_max_m_s2 / without.error_max_m_s2,
        );
        assert!(!with.tripped && !without.tripped);
        // Without the tones the notch stays where identification left it.
        assert!(
            (without.final_hz.0 - 66.46).abs() < 0.1,
            "{}",
            without.final_hz.0
        );
        // Issue #32: within 0.5 Hz, and staying, 1.0 s after the step (measured 0.40-0.89 s
        // over the eight times); the error after it at most 1.5x the notch left's (item 6;
        // measured 0.81-1.46x).
        assert!(
            with.notch_within_s <= 1.0,
            "at {at}: {} s",
            with.notch_within_s
        );
        assert!(
            with.error_max_m_s2 <= 1.5 * without.error_max_m_s2,
            "at {at}: {} vs {}",
            with.error_max_m_s2,
            without.error_max_m_s2
        );
    }
}

/// The sounding off (`detector.sine_tones_rms_m_s2 = 0`, the default).
const SILENT: Option<f64> = Some(0.0);

/// The sounding's target in the tests (band-passed, weighted): the tones' rms in the
/// acceleration about 0.4 % of the 3 m/s² sine's.
pub const SOUNDING_RMS_M_S2: f64 = 0.004;

#[test]
fn the_default_bench_follows_a_drift_across_its_sine() {
    let _machine = shaketable_tests::procs::shared();
    let drift = || {
        vec![DriftEvent {
            param: DriftParam::PoleFrequency,
            index: 0,
            at_s: 6.0,
            to: 45.0,
            ramp_s: 10.0,
        }]
    };
    let with = run(drift(), 18.0, true, 6.5, None);
    let without = run(drift(), 18.0, false, 6.5, None);
    eprintln!(
        "RESULT drift 39 -> 45 Hz over 10 s under the 40 Hz sine: notch worst {:.2} Hz, final {:.2} (truth {:.2}); error max {:.2} m/s2 (without the probe: notch worst {:.2} Hz, error max {:.2})",
        with.worst_notch_hz,
        with.final_hz.0,
        with.final_hz.1,
        with.error_max_m_s2,
        without.worst_notch_hz,
        without.error_max_m_s2,
    );
    assert!(with.followed && !with.tripped);
    // The notch keeps 1 Hz from the sine while the mode crosses it: 2.2 Hz worst, there.
    assert!(with.worst_notch_hz <= 2.5, "{}", with.worst_notch_hz);
    assert!((with.final_hz.0 - with.final_hz.1).abs() <= 0.3);
    assert!(without.worst_notch_hz > 5.0);
}

#[test]
fn the_probe_leaves_a_steady_plant_and_a_record_alone() {
    let _machine = shaketable_tests::procs::shared();
    // The default bench as it is: the notch stays where identification left it.
    let steady = run(Vec::new(), 8.0, true, 2.0, None);
    assert!(
        steady.followed,
        "the probe never locked onto the default sine"
    );
    assert!(
        steady.worst_notch_hz < 0.1,
        "moved by {}",
        steady.worst_notch_hz
    );
    // A record is no steady sine: the probe never locks.
    let mut cfg = RunConfig {
        duration_s: 6.0,
        ..RunConfig::default()
    };
    cfg.controller.reference = ReferenceKind::Elcentro { pga_g: 0.3 };
    let mut sim = Simulation::new(&cfg).unwrap();
    let mut locked = false;
    for _ in 0..600 {
        sim.run(100, |_| {});
        locked |= sim.detector().following().is_some();
    }
    assert!(!locked);
}
