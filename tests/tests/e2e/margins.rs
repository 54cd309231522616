//! `shaketable margins` end to end: the linearised loop against the loop measured through
//! the real process set (lockstep), for the gentle and the bandwidth tuning of the
//! hydraulic table. The goals: `hydraulic` unstable without notches, gain margin
//! ≥ 6 dB and phase margin ≥ 40° with them, feedback bandwidth ≥ 3× the gentle tuning's;
//! model and measurement within 1 dB / 5°.

use serde_json::Value;
use shaketable_tests::procs::*;

fn margins(preset: &str) -> Value {
    let dir = scratch(&format!("margins-{preset}"));
    let png = dir.join("margins.png");
    let out = shaketable(
        &[
            "margins",
            "--preset",
            preset,
            "--json",
            "--png",
            png.to_str().unwrap(),
        ],
        600,
    );
    assert_ok(&out);
    let bytes = std::fs::read(&png).expect("the Bode plot");
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n") && bytes.len() > 20_000);
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is not a number: {v}"))
}

/// The measured figures agree with the model's.
fn agree(case: &Value, name: &str) {
    let m = &case["measured"]["figures"];
    let (gm, gm_m) = (num(case, "gain_margin_db"), num(m, "gain_margin_db"));
    let (pm, pm_m) = (num(case, "phase_margin_deg"), num(m, "phase_margin_deg"));
    let (bw, bw_m) = (num(case, "bandwidth_hz"), num(m, "bandwidth_hz"));
    eprintln!(
        "RESULT margins {name}: gain margin {gm:.2} dB (measured {gm_m:.2}), phase margin {pm:.2} deg (measured {pm_m:.2}), bandwidth {bw:.2} Hz (measured {bw_m:.2})"
    );
    assert!((gm - gm_m).abs() <= 1.0, "{name}: {gm} vs {gm_m} dB");
    assert!((pm - pm_m).abs() <= 5.0, "{name}: {pm} vs {pm_m} deg");
    assert!((bw - bw_m).abs() <= 0.05 * bw, "{name}: {bw} vs {bw_m} Hz");
}

#[test]
fn the_gentle_tuning_is_stable_either_way_and_measures_as_modelled() {
    let _machine = shared();
    let r = margins("hydraulic-gentle");
    for case in ["without_notches", "with_notches"] {
        assert_eq!(r[case]["stable"], Value::Bool(true), "{case}");
        agree(&r[case], &format!("hydraulic-gentle {case}"));
    }
}

#[test]
fn the_bandwidth_tuning_needs_the_notch_and_has_its_margins_with_it() {
    let _machine = shared();
    let r = margins("hydraulic");
    let gentle = margins("hydraulic-gentle");
    let without = &r["without_notches"];
    assert_eq!(without["stable"], Value::Bool(false));
    assert!(num(without, "gain_margin_db") <= 0.0, "{without}");
    // The process set shows it: the measurement run trips.
    assert!(without["measured"]["trip"].is_object(), "{without}");
    let with = &r["with_notches"];
    assert_eq!(with["stable"], Value::Bool(true));
    assert!(num(with, "gain_margin_db") >= 6.0, "{with}");
    assert!(num(with, "phase_margin_deg") >= 40.0, "{with}");
    agree(with, "hydraulic with_notches");
    let ratio = num(with, "bandwidth_hz") / num(&gentle["with_notches"], "bandwidth_hz");
    eprintln!("RESULT margins hydraulic: feedback bandwidth {ratio:.1}x the gentle tuning's");
    assert!(ratio >= 3.0, "{ratio}");
}

#[test]
fn a_pure_feedforward_loop_measures_its_tracking_bandwidth_as_modelled() {
    // eq 35 has no feedback (no margins), but its table's |a/a_r| is measured at a
    // multi-sine reference. With the default amplitude-phase control left on, APC corrected
    // those very tones and the measured |a/a_r| fell 10–30 dB below the model (1.89 Hz of
    // bandwidth measured against 53.40 modelled); the measurement now runs without it.
    let _machine = shared();
    let r = margins("paper-eq35");
    for case in ["without_notches", "with_notches"] {
        let c = &r[case];
        let (bw, bw_m) = (
            num(c, "tracking_bandwidth_hz"),
            num(&c["measured"]["figures"], "tracking_bandwidth_hz"),
        );
        eprintln!(
            "RESULT margins paper-eq35 {case}: tracking bandwidth {bw:.2} Hz (measured {bw_m:.2})"
        );
        assert!((bw - bw_m).abs() <= 0.02 * bw, "{case}: {bw} vs {bw_m} Hz");
    }
}
