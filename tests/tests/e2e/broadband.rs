//! Issue #32, item 3: the band probes (`detector/src/band_probe.rs`,
//! `detector.broadband_probe`, off by default) read each mode from what a reference other
//! than a steady sine puts near it (a multi-sine's component by its one tone; a record's or
//! a sweep's content by the fitted pole pair, `detector/src/mode_arx.rs`), say how much of
//! the last second informed each mode (`Detector::confidence`), and hold where nothing
//! reads it. In the reference simulation, against the plant's truth.
//!
//! `cargo test --release -p shaketable-tests --test e2e broadband:: -- --nocapture 2>&1 | grep RESULT`

use controller::reference::{ReferenceKind, SineComponent};
use plant_sim::schedule::{DriftEvent, DriftParam};
use shaketable::config::RunConfig;
use shaketable::sim::Simulation;

/// What a run did, sampled every 10 ms.
struct Outcome {
    /// (t s, notch of the first section Hz, its truth peak Hz, confidence of each tracker,
    /// notch of the second section Hz).
    samples: Vec<(f64, f64, f64, [f64; 2], f64)>,
    /// Largest tracking error after `at_s`, m/s².
    error_max_m_s2: f64,
    tripped: bool,
}

/// The default bench with `reference`, 14 s, the first mode stepped to `to_hz` at 10 s
/// (None: no step), the band probes on or off.
fn run(reference: ReferenceKind, to_hz: Option<f64>, band_probe: bool) -> Outcome {
    let at_s = 10.0;
    let mut cfg = RunConfig {
        duration_s: 14.0,
        ..RunConfig::default()
    };
    cfg.controller.reference = reference;
    cfg.detector.broadband_probe = band_probe;
    // As in `during_sine`: what is measured is the detector; a mode stepping 3 Hz under a
    // running test moves the table past its command.
    cfg.safety.overshoot_margin = 0.0;
    cfg.plant.schedule = to_hz
        .map(|to| DriftEvent {
            param: DriftParam::PoleFrequency,
            index: 0,
            at_s,
            to,
            ramp_s: 0.0,
        })
        .into_iter()
        .collect();
    let mut sim = Simulation::new(&cfg).unwrap();
    let step = (0.01 * cfg.rate_hz) as u64;
    let mut o = Outcome {
        samples: Vec::new(),
        error_max_m_s2: 0.0,
        tripped: false,
    };
    for i in 1..=(cfg.cycles() / step) {
        let mut e: f64 = 0.0;
        sim.run(step, |r| e = e.max(r.output.tracking_error_m_s2.abs()));
        let t = i as f64 * 0.01;
        if t > at_s {
            o.error_max_m_s2 = o.error_max_m_s2.max(e);
        }
        let truth = sim.plant().resonance_peaks_hz(cfg.truth_derivative())[0];
        let notch = sim.controller().notches().active().centre_hz;
        let d = sim.detector();
        o.samples.push((
            t,
            notch[0],
            truth,
            [d.confidence(0), d.confidence(1)],
            notch[1],
        ));
    }
    o.tripped = sim.guard().tripped().is_some();
    o
}

/// From when the notch stays within 0.5 Hz of the truth, s after 10 s.
fn within_s(o: &Outcome) -> f64 {
    o.samples
        .iter()
        .filter(|(t, n, tr, ..)| *t > 10.0 && (n - tr).abs() > 0.5)
        .map(|(t, ..)| t + 0.01 - 10.0)
        .fold(0.0, f64::max)
}

/// Components at 12, 25, 37 and 70 Hz, 0.5 m/s² each: 37 Hz is 1.9 Hz below eq 35's first
/// mode, 70 Hz 3.7 Hz above its second.
fn multi_sine() -> ReferenceKind {
    let c = |f_hz: f64, phase_rad: f64| SineComponent {
        amplitude_m_s2: 0.5,
        f_hz,
        phase_rad,
    };
    ReferenceKind::multi_sine(vec![c(12.0, 0.0), c(25.0, 1.0), c(37.0, 2.0), c(70.0, 3.0)])
}

/// What a followed step did: s to within 0.5 Hz, the final notch less its truth, the
/// second notch's largest move from 2.5 s, the second mode's largest confidence from 2.5 s.
fn judged(o: &Outcome) -> (f64, f64, f64, f64) {
    let last = o.samples.last().unwrap();
    let from = o.samples.iter().filter(|s| s.0 >= 2.5);
    let second0 = from.clone().next().unwrap().4;
    let second_moved = from
        .clone()
        .map(|s| (s.4 - second0).abs())
        .fold(0.0, f64::max);
    let second_conf = from.map(|s| s.3[1]).fold(0.0, f64::max);
    (within_s(o), last.1 - last.2, second_moved, second_conf)
}

#[test]
fn a_records_step_is_followed_through_the_fitted_pole_pair() {
    let _machine = shaketable_tests::procs::shared();
    // El Centro is sampled at 0.02 s, but what the resampling leaves above 25 Hz and the
    // loop's response to it drive the band enough for the pole pair's fit
    // (detector/src/mode_arx.rs); the band probes' one-tone reads never qualify.
    let rec = || ReferenceKind::Elcentro { pga_g: 0.3 };
    let (down, up, steady, left, up_left) = std::thread::scope(|scope| {
        let down = scope.spawn(|| run(rec(), Some(36.0), true));
        let up = scope.spawn(|| run(rec(), Some(42.0), true));
        let steady = scope.spawn(|| run(rec(), None, true));
        let up_left = scope.spawn(|| run(rec(), Some(42.0), false));
        let left = run(rec(), Some(36.0), false);
        let j = |h: std::thread::ScopedJoinHandle<'_, Outcome>| h.join().unwrap();
        (j(down), j(up), j(steady), left, j(up_left))
    });
    for (o, l, name) in [
        (&down, &left, "38.94 -> 35.94"),
        (&up, &up_left, "38.94 -> 41.92"),
    ] {
        let (within, off, second_moved, second_conf) = judged(o);
        eprintln!(
            "RESULT El Centro 0.3 g, first mode {name} Hz at 10 s: notch within 0.5 Hz {within:.2} s after, final {off:+.2} Hz from the peak; error max after the step {:.2} m/s2 (notch left where it was: {:.2}); second notch moved {second_moved:.3} Hz, its confidence at most {second_conf:.2}",
            o.error_max_m_s2, l.error_max_m_s2,
        );
        assert!(!o.tripped, "{name}");
        // #32: ≤ 2.0 s; measured 1.4 s (two agreeing half-second fits, then the slew).
        assert!(within <= 2.0, "{name}: {within} s");
        assert!(off.abs() <= 0.3, "{name}: {off}");
        assert!(o.error_max_m_s2 <= 1.5 * l.error_max_m_s2, "{name}");
        // The second mode's fit reads 2 Hz low (one pole pair beside the 60 Hz zero): it
        // never validates, and that notch holds, saying so (it moves only onto its own
        // estimate, 0.05 Hz, when the first section's set goes out).
        assert!(second_moved < 0.1, "{name}: {second_moved}");
        assert_eq!(second_conf, 0.0, "{name}");
    }
    let (_, _, second_moved, _) = judged(&steady);
    let first0 = steady.samples.iter().find(|s| s.0 >= 2.5).unwrap().1;
    let first_moved = steady
        .samples
        .iter()
        .filter(|s| s.0 >= 2.5)
        .map(|s| (s.1 - first0).abs())
        .fold(0.0, f64::max);
    let confident = steady
        .samples
        .iter()
        .filter(|s| s.0 >= 5.0)
        .map(|s| s.3[0])
        .fold(1.0, f64::min);
    eprintln!(
        "RESULT El Centro 0.3 g, no step: notches moved {first_moved:.3} / {second_moved:.3} Hz from 2.5 s; first mode's confidence at least {confident:.2} from 5 s"
    );
    assert!(first_moved < 0.3 && second_moved < 0.1);
    assert!(confident >= 0.5, "{confident}");
}

#[test]
fn a_sweeps_step_is_followed_where_the_table_holds_it() {
    let _machine = shaketable_tests::procs::shared();
    let sweep = || ReferenceKind::Sweep {
        amplitude_m_s2: 3.0,
        f0_hz: 10.0,
        f1_hz: 120.0,
        duration_s: 30.0,
        log: false,
    };
    let (down, up, left, up_left) = std::thread::scope(|scope| {
        let down = scope.spawn(|| run(sweep(), Some(36.0), true));
        let up = scope.spawn(|| run(sweep(), Some(42.0), true));
        let up_left = scope.spawn(|| run(sweep(), Some(42.0), false));
        let left = run(sweep(), Some(36.0), false);
        let j = |h: std::thread::ScopedJoinHandle<'_, Outcome>| h.join().unwrap();
        (j(down), j(up), left, j(up_left))
    });
    let (within, off, second_moved, _) = judged(&down);
    eprintln!(
        "RESULT sweep 10-120 Hz over 30 s, 3 m/s2, first mode 38.94 -> 35.94 Hz at 10 s (the sweep at 41.3 Hz): notch within 0.5 Hz {within:.2} s after, final {off:+.2} Hz from the peak; error max after {:.2} m/s2 (notch left: {:.2}); second notch moved {second_moved:.3} Hz; step up to 41.92 Hz, onto the sweep: tripped {} (notch left: {})",
        down.error_max_m_s2, left.error_max_m_s2, up.tripped, up_left.tripped,
    );
    assert!(!down.tripped);
    assert!(within <= 2.0, "{within} s");
    assert!(off.abs() <= 0.3, "{off}");
    assert!(down.error_max_m_s2 <= 1.5 * left.error_max_m_s2);
    assert!(second_moved < 0.1);
    // The bench's sweep control, not the detector: the sweep sits on the moved mode.
    assert_eq!(up.tripped, up_left.tripped);
}

#[test]
fn a_multi_sine_component_near_a_mode_follows_its_step() {
    let _machine = shaketable_tests::procs::shared();
    // Five runs, all in the reference simulation.
    let (step, steady, left, up, up_left) = std::thread::scope(|scope| {
        let step = scope.spawn(|| run(multi_sine(), Some(36.0), true));
        let steady = scope.spawn(|| run(multi_sine(), None, true));
        let up = scope.spawn(|| run(multi_sine(), Some(42.0), true));
        let up_left = scope.spawn(|| run(multi_sine(), Some(42.0), false));
        let left = run(multi_sine(), Some(36.0), false);
        let j = |h: std::thread::ScopedJoinHandle<'_, Outcome>| h.join().unwrap();
        (j(step), j(steady), left, j(up), j(up_left))
    });
    let within = within_s(&step);
    let last = step.samples.last().unwrap();
    let (up_within, up_last) = (within_s(&up), up.samples.last().unwrap());
    eprintln!(
        "RESULT multi-sine, first mode 38.94 -> 41.92 Hz at 10 s: notch within 0.5 Hz {up_within:.2} s after, final {:.2} (truth {:.2}); error max {:.2} m/s2 (notch left where it was: {:.2})",
        up_last.1, up_last.2, up.error_max_m_s2, up_left.error_max_m_s2,
    );
    // No step: the notch stays on the mode, once the level ladder is done (about 7.5 s);
    // on the ladder's low levels it wanders.
    let worst = |from_s: f64| {
        steady
            .samples
            .iter()
            .filter(|s| s.0 >= from_s)
            .map(|s| (s.1 - s.2).abs())
            .fold(0.0, f64::max)
    };
    let (worst_ladder, worst_steady) = (worst(2.0), worst(8.0));
    let conf_second = steady
        .samples
        .iter()
        .filter(|s| s.0 >= 9.0)
        .map(|s| s.3[1])
        .fold(0.0, f64::max);
    eprintln!(
        "RESULT multi-sine 12/25/37/70 Hz, first mode 38.94 -> 35.94 Hz at 10 s: notch within 0.5 Hz {within:.2} s after, final {:.2} (truth {:.2}); error max {:.2} m/s2 (notch left where it was: {:.2}); no step: notch within {worst_ladder:.2} Hz of the mode from 2 s, {worst_steady:.2} Hz from 8 s; the second mode's confidence {conf_second:.2} (70 Hz is too far from it to read)",
        last.1, last.2, step.error_max_m_s2, left.error_max_m_s2,
    );
    assert!(!step.tripped && !steady.tripped && !up.tripped);
    // #32: within 0.5 Hz ≤ 1.5 s after the step; what following costs ≤ 1.5× the error of
    // the notch left where it was. Measured 0.57 s and 1.10× down (across the 37 Hz
    // component in one move, to 1 Hz below it).
    for (o, w, l, name) in [
        (&step, within, &left, "down"),
        (&up, up_within, &up_left, "up"),
    ] {
        assert!(w <= 1.5, "{name}: {w} s");
        let end = o.samples.last().unwrap();
        assert!(
            (end.1 - end.2).abs() <= 0.3,
            "{name}: {} vs {}",
            end.1,
            end.2
        );
        assert!(
            o.error_max_m_s2 <= 1.5 * l.error_max_m_s2,
            "{name}: {} vs {}",
            o.error_max_m_s2,
            l.error_max_m_s2
        );
    }
    assert!(worst_steady <= 0.2, "{worst_steady}");
    assert!(worst_ladder <= 1.0, "{worst_ladder}");
    assert_eq!(conf_second, 0.0);
    // Without the band probes the notch stays where identification left it.
    let left_last = left.samples.last().unwrap();
    assert!((left_last.1 - 38.9).abs() < 0.1, "{}", left_last.1);
}
