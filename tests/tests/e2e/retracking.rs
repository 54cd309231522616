//! Issue #14: the detector re-tracks a resonance that steps or ramps, in the reference
//! simulation (the same libraries the processes run), measured against the plant's truth.
//!
//! `cargo test --release -p shaketable-tests --test e2e retracking:: -- --nocapture 2>&1 | grep RESULT`

use plant_sim::schedule::{DriftEvent, DriftParam};
use shaketable::config::RunConfig;
use shaketable::sim::Simulation;
use shaketable_tests::identification;

/// Every 10 ms: (t s, estimate Hz of mode `mode`, truth Hz, applied notch centre Hz).
struct Trace {
    t: Vec<f64>,
    estimate: Vec<f64>,
    truth: Vec<f64>,
    notch: Vec<f64>,
}

fn trace(cfg: &RunConfig, mode: usize) -> Trace {
    let mut sim = Simulation::new(cfg).unwrap();
    let step = (0.01 * cfg.rate_hz) as u64;
    let mut tr = Trace {
        t: vec![],
        estimate: vec![],
        truth: vec![],
        notch: vec![],
    };
    for i in 1..=(cfg.cycles() / step) {
        sim.run(step, |_| {});
        let truth = sim.plant().resonance_peaks_hz(cfg.truth_derivative());
        tr.t.push(i as f64 * 0.01);
        tr.estimate
            .push(sim.detector().estimates_hz().nth(mode).unwrap_or(f64::NAN));
        tr.truth.push(truth.get(mode).copied().unwrap_or(f64::NAN));
        let active = sim.controller().notches().active();
        tr.notch.push(if (active.count as usize) > mode {
            active.centre_hz[mode]
        } else {
            f64::NAN
        });
    }
    tr
}

impl Trace {
    /// First time ≥ `from_s` from which `series` stays within `tol_hz` of the truth.
    fn settled(&self, series: &[f64], from_s: f64, tol_hz: f64) -> Option<f64> {
        let start = self.t.iter().position(|t| *t >= from_s)?;
        let last_bad = (start..self.t.len()).rev().find(|&i| {
            let err = (series[i] - self.truth[i]).abs();
            err.is_nan() || err > tol_hz
        });
        match last_bad {
            None => Some(self.t[start]),
            Some(i) if i + 1 < self.t.len() => Some(self.t[i + 1]),
            Some(_) => None,
        }
    }

    /// Worst |series − truth| from `from_s` on.
    fn worst(&self, series: &[f64], from_s: f64) -> f64 {
        (0..self.t.len())
            .filter(|&i| self.t[i] >= from_s)
            .map(|i| (series[i] - self.truth[i]).abs())
            .fold(0.0, f64::max)
    }
}

fn step_event(param: DriftParam, index: usize, at_s: f64, to: f64) -> DriftEvent {
    DriftEvent {
        param,
        index,
        at_s,
        to,
        ramp_s: 0.0,
    }
}

/// Runs `cfg`, whose mode 0 steps at `at_s`, prints its RESULT line as `label` and checks
/// issue #14's goal: the estimate within 0.5 Hz of the new peak, and staying there, 0.4 s
/// after the step, the notch 0.5 s after. Returns the trace.
fn step_is_retracked(label: &str, cfg: &RunConfig, at_s: f64) -> Trace {
    let tr = trace(cfg, 0);
    let after = |series: &[f64]| {
        tr.settled(series, at_s, 0.5)
            .map_or(f64::INFINITY, |t| t - at_s)
    };
    let (e, n) = (after(&tr.estimate), after(&tr.notch));
    eprintln!(
        "RESULT {label}: estimate within 0.5 Hz {e:.2} s after, notch {n:.2} s; truth {:.2} Hz, final {:.2}",
        tr.truth.last().unwrap(),
        tr.estimate.last().unwrap()
    );
    // Measured 0.22 / 0.22 s down and up on eq 35 (1.75 s before the sliding lock-in);
    // 0.13 / 0.16 s for the stiffness step in `hydraulic`'s loop.
    assert!(e <= 0.4 && n <= 0.5, "{label}: estimate {e} s, notch {n} s");
    tr
}

#[test]
fn a_3_hz_step_of_the_first_eq35_mode_is_retracked() {
    let _machine = shaketable_tests::procs::shared();
    for to in [36.0, 42.0] {
        let mut cfg = identification("paper-eq35", 6.0);
        cfg.detector.modes[0].search_hz = 12.0;
        cfg.plant.schedule = vec![step_event(DriftParam::PoleFrequency, 0, 3.0, to)];
        step_is_retracked(&format!("eq35 step 39 -> {to} Hz at 3 s"), &cfg, 3.0);
        the_other_mode_stays(&cfg, 3.0, to);
    }
}

/// Issue #32 item 4: a step of eq 35's first mode (reference off) does not move the second
/// mode's estimate more than 0.2 Hz from its truth. Before `tracker::neighbour`, a drift line
/// fitted through the step's transient took it 1.22 Hz (down) and 1.07 Hz (up) off its truth
/// for 1.5 s; with the windows that hold the step undone once the first tracker sees it jump,
/// 0.48 / 0.61 Hz for 0.15 s (the windows before the jump is seen); with each hop undone
/// while the first tracker's window changes more than the second's (`detector::neighbours`),
/// what stays is the second tracker's steady bias.
fn the_other_mode_stays(cfg: &RunConfig, at_s: f64, to: f64) {
    let tr = trace(cfg, 1);
    let (through, after) = (
        tr.worst(&tr.estimate, 2.0),
        tr.worst(&tr.estimate, at_s + 0.5),
    );
    eprintln!(
        "RESULT eq35 step 39 -> {to} Hz at {at_s} s: the second estimate's worst error {through:.3} Hz through the step, {after:.3} Hz from 0.5 s after (truth {:.2} Hz)",
        tr.truth.last().unwrap()
    );
    // Measured 0.182 / 0.186 Hz through and from 0.5 s after (its bias before the step
    // 0.12 Hz; the truth moves 0.04 / -0.05 Hz with the step, the estimate does not).
    assert!(
        through <= 0.2 && after <= 0.2,
        "second mode: {through} Hz through the step, {after} Hz after"
    );
}

#[test]
fn a_20_percent_stiffness_step_on_hydraulic_is_retracked() {
    let _machine = shaketable_tests::procs::shared();
    for preset in ["hydraulic", "hydraulic-gentle"] {
        let mut cfg = identification(preset, 6.0);
        let k = cfg.plant.hydraulic.k_n_m;
        cfg.plant.schedule = vec![step_event(DriftParam::SpecimenStiffness, 0, 3.0, 0.8 * k)];
        let before = trace(&identification(preset, 3.0), 0)
            .truth
            .last()
            .copied()
            .unwrap();
        let label = format!("{preset} stiffness -20 % at 3 s (peak before {before:.2} Hz)");
        let tr = step_is_retracked(&label, &cfg, 3.0);
        assert!(
            (before - tr.truth.last().unwrap()).abs() > 0.5,
            "the step moves the peak"
        );
    }
}

/// Eq 35, reference off, its first mode ramping 39 -> 45 Hz over 6 s from 2 s (1 Hz/s),
/// `duration_s` long, the first tracker's search band widened to follow it.
fn ramp_1_hz_per_s(duration_s: f64) -> shaketable::config::RunConfig {
    let mut cfg = identification("paper-eq35", duration_s);
    cfg.detector.modes[0].search_hz = 12.0;
    cfg.plant.schedule = vec![DriftEvent {
        param: DriftParam::PoleFrequency,
        index: 0,
        at_s: 2.0,
        to: 45.0,
        ramp_s: 6.0,
    }];
    cfg
}

#[test]
fn a_1_hz_per_s_ramp_is_followed_within_half_a_hertz() {
    let _machine = shaketable_tests::procs::shared();
    let cfg = ramp_1_hz_per_s(10.0);
    let tr = trace(&cfg, 0);
    let worst = tr.worst(&tr.estimate, 2.0);
    let worst_notch = tr.worst(&tr.notch, 2.0);
    let worst_locked = tr.worst(&tr.estimate, 3.0);
    eprintln!(
        "RESULT eq35 ramp 39 -> 45 Hz over 6 s (1 Hz/s): worst |estimate - truth| {worst:.3} Hz, notch {worst_notch:.3} Hz; from 1 s into the ramp {worst_locked:.3} Hz"
    );
    // Issue #14 asks 0.5 Hz; measured 0.48 Hz, at the ramp's onset (2.42 s), before the
    // estimates show a line (0.54 Hz while a cold calibration's error of +0.066 Hz was
    // taken for a bias of the first mode, 0.95 Hz before the drift line, 1.51 Hz before
    // the sliding windows); from 1 s into the ramp, 0.45 Hz.
    assert!(worst <= 0.5, "worst {worst}");
    assert!(worst_locked <= 0.5, "from 3 s {worst_locked}");
}

#[test]
fn a_notch_set_switching_under_a_running_sine_makes_no_step_in_the_drive() {
    let _machine = shaketable_tests::procs::shared();
    // Issue #14, switching: the notch must not move faster than the cascade can follow
    // without a transient. Eq 35 with its first mode ramping 39 -> 45 Hz over 6 s from 2 s,
    // the detector exciting throughout, and a 3 Hz, 3 m/s² sine through the notches: sets
    // switch under a running signal. The measure is the second difference of the cascade's
    // output (drive less the tones, which enter after it), a jump detector: at the cycles
    // where a set takes effect against everywhere else from 2 s on. Measured 112x before the
    // feedforward's advance followed a new set's delay smoothly (the sections themselves:
    // 0.89x with the advance off); now 1.01x.
    let mut cfg = ramp_1_hz_per_s(8.0);
    cfg.controller.reference = controller::reference::ReferenceKind::sine(3.0, 3.0);
    cfg.controller.reference_start_s = 0.5;
    cfg.controller.reference_fade_s = 0.5;
    // What is measured is the switching: the 1 Hz/s ramp under this sine moves the table
    // past its command at times (by 1.26x at 5.1 s or 7.4 s, depending on where the notch
    // is), which the overshoot interlock trips on, and the cascade then ramps to zero.
    cfg.safety.overshoot_margin = 0.0;
    let mut sim = Simulation::new(&cfg).unwrap();
    let from = (2.0 * cfg.rate_hz) as u64;
    let (mut shaped, mut switched) = (Vec::new(), Vec::new());
    let mut applied = 0;
    let mut error_max: f64 = 0.0;
    for _ in 0..cfg.cycles() {
        let rec = sim.step();
        error_max = error_max.max(rec.output.tracking_error_m_s2.abs());
        shaped.push(rec.output.drive - rec.output.excitation);
        let now = sim.controller().notches().applied();
        switched.push(now != applied);
        applied = now;
    }
    let d2 = |k: usize| (shaped[k] - 2.0 * shaped[k - 1] + shaped[k - 2]).abs();
    let near_switch = |k: usize| (k.saturating_sub(3)..=k).any(|j| switched[j]);
    let (mut at_switch, mut elsewhere, mut switches) = (0.0f64, 0.0f64, 0);
    for (k, &switch) in switched.iter().enumerate().skip(from as usize) {
        if near_switch(k) {
            at_switch = at_switch.max(d2(k));
        } else {
            elsewhere = elsewhere.max(d2(k));
        }
        switches += usize::from(switch);
    }
    let amplitude = shaped[from as usize..]
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    eprintln!(
        "RESULT notch switching: {switches} sets switched under a 3 Hz sine (drive amplitude {amplitude:.4}); largest second difference of the cascade output at a switch {at_switch:.3e}, elsewhere {elsewhere:.3e} ({:.2}x); error max {error_max:.2} m/s2, trip {:?}",
        at_switch / elsewhere,
        sim.guard().tripped().map(|t| t.signal.clone())
    );
    assert!(sim.guard().tripped().is_none(), "the run tripped");
    assert!(switches >= 10, "only {switches} switches");
    assert!(
        at_switch <= 2.0 * elsewhere,
        "switch {at_switch:e} vs {elsewhere:e}"
    );
}
