//! Issue #32, item 3, in part: the band probes (`detector/src/band_probe.rs`,
//! `detector.broadband_probe`, off by default) read each mode from what a reference other
//! than a steady sine puts near it, say how much of the last second informed each mode
//! (`Detector::confidence`), and hold where the reference carries nothing there. In the
//! reference simulation, against the plant's truth.
//!
//! `cargo test --release -p shaketable-tests --test e2e broadband:: -- --nocapture 2>&1 | grep RESULT`

use controller::reference::{ReferenceKind, SineComponent};
use plant_sim::schedule::{DriftEvent, DriftParam};
use shaketable::config::RunConfig;
use shaketable::sim::Simulation;

/// What a run did, sampled every 10 ms.
struct Outcome {
    /// (t s, notch of the first section Hz, its truth peak Hz, confidence of each tracker).
    samples: Vec<(f64, f64, f64, [f64; 2])>,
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
        let notch = sim.controller().notches().active().centre_hz[0];
        let d = sim.detector();
        o.samples
            .push((t, notch, truth, [d.confidence(0), d.confidence(1)]));
    }
    o.tripped = sim.guard().tripped().is_some();
    o
}

/// From when the notch stays within 0.5 Hz of the truth, s after 10 s.
fn within_s(o: &Outcome) -> f64 {
    o.samples
        .iter()
        .filter(|(t, n, tr, _)| *t > 10.0 && (n - tr).abs() > 0.5)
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

#[test]
fn a_record_carries_nothing_near_the_modes_and_the_estimates_hold_saying_so() {
    let _machine = shaketable_tests::procs::shared();
    // El Centro's record is sampled at 0.02 s: nothing above its 25 Hz Nyquist frequency
    // but the resampling's images, far below the probes' 0.01 m/s² in eq 35's bands.
    let o = run(ReferenceKind::Elcentro { pga_g: 0.3 }, Some(36.0), true);
    let from_tones = o.samples.iter().filter(|s| s.0 >= 2.5);
    let most = from_tones
        .clone()
        .map(|s| s.3[0].max(s.3[1]))
        .fold(0.0, f64::max);
    let first = o.samples.iter().find(|s| s.0 >= 2.5).unwrap().1;
    let moved = from_tones.map(|s| (s.1 - first).abs()).fold(0.0, f64::max);
    eprintln!(
        "RESULT El Centro 0.3 g, 3 Hz step of the first mode at 10 s: confidence at most {most:.2} from 2.5 s (1 s after the tones), notch moved {moved:.3} Hz (it holds)"
    );
    assert!(!o.tripped);
    // Measured 0.05: one hop of the twenty in some second read.
    assert!(most <= 0.1, "{most}: hops read a mode from the record");
    assert!(moved < 1e-9);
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
