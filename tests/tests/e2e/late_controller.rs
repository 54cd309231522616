//! A controller that falls behind takes the newest sensor sample and skips the cycles in
//! between; the plant holds the drive over them. Neither may move the detector's estimates:
//! the excitation's tones keep eq 23's phase across the skipped cycles. (A loaded CI machine
//! skipped 29 cycles in a 2 kHz realtime run; each slipped the tones' phase by ωT, and the
//! second eq 35 estimate ended 2 Hz off.)

use controller::{Controller, Feedback};
use detector::{Detector, DetectorInput};
use plant_sim::Plant;
use shaketable_tests::identification;

/// Runs eq 35 at 2 kHz, skipping `1..=run` controller cycles (drive held) where a
/// deterministic generator fires once in `every`; the (truth, estimate) pairs at the end.
fn identify_with_skips(every: u64, run: u64) -> (Vec<f64>, Vec<f64>, u64) {
    let mut cfg = identification("paper-eq35", 6.0);
    cfg.rate_hz = 2_000.0;
    let mut plant = Plant::new(&cfg.plant, cfg.rate_hz).unwrap();
    let mut ctl = Controller::new(&cfg.controller, plant.period_s(), None).unwrap();
    let mut det = Detector::new(&cfg.detector, cfg.rate_hz).unwrap();
    ctl.propose_excitation(&det.initial_plan());
    let (mut held, mut left, mut skipped) = (0.0, 0, 0);
    let mut seed: u64 = 12_345;
    for k in 0..cfg.cycles() {
        let m = plant.sample();
        seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        if every > 0 && left == 0 && (seed >> 33).is_multiple_of(every) {
            left = 1 + (seed >> 20) % run;
        }
        let (drive, reference) = if left > 0 {
            left -= 1;
            skipped += 1;
            (held, 0.0)
        } else {
            let fb = Feedback {
                displacement_m: m.displacement_m,
                acceleration_m_s2: m.acceleration_m_s2,
            };
            let out = ctl.step(k, &fb);
            (out.drive, out.reference.a_m_s2)
        };
        held = drive;
        let input = DetectorInput {
            acceleration_m_s2: m.acceleration_m_s2,
            reference_m_s2: reference,
            drive,
            test_level: true,
        };
        let out = det.step(k, &input);
        if let Some(set) = out.notch_set {
            let _ = ctl.propose_notches(&set);
        }
        if let Some(plan) = out.plan {
            ctl.propose_excitation(&plan);
        }
        plant.step(drive);
    }
    let truth = plant.resonance_peaks_hz(cfg.truth_derivative());
    (truth, det.estimates_hz().collect(), skipped)
}

#[test]
fn skipped_controller_cycles_do_not_move_the_estimates() {
    let _machine = shaketable_tests::procs::shared();
    let (truth, clean, _) = identify_with_skips(0, 1);
    // About 4 % of the cycles skipped, in runs of up to 7 (the CI run's longest).
    let (_, skipping, skipped) = identify_with_skips(100, 7);
    eprintln!(
        "RESULT skipped cycles: {skipped} of 12000; true {truth:.3?}, clean {clean:.3?}, \
         skipping {skipping:.3?} Hz"
    );
    assert!(skipped > 300, "{skipped}");
    for ((t, c), s) in truth.iter().zip(&clean).zip(&skipping) {
        assert!((t - c).abs() < 0.3, "clean {c} vs truth {t}");
        // Measured 0.24 Hz off at worst (before the fix: 41.17 / 64.22 Hz, 2.2 Hz off).
        assert!((t - s).abs() < 0.5, "skipping {s} vs truth {t}");
    }
}
