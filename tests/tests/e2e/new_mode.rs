//! Issue #14: a resonance that is not in `[[detector.modes]]` appears inside a configured
//! search band (`[[detector.search]]`) during a run, is found by the scouts, given a tracker
//! and a notch; when it fades, the tracker is released and its section passes through.
//!
//! The plant is eq 35 with a third pole pair at 50 Hz (ζ 0.03) hidden by a zero pair at the
//! same frequency and damping. At 3 s the zero's damping rises to 0.15 in 0.1 s: the mode
//! appears, its peak 14 dB (ζ_z/ζ_p = 5) above the response around it. At 7 s it falls back
//! in 0.5 s: the mode fades.
//!
//! `cargo test --release -p shaketable-tests --test e2e new_mode:: -- --nocapture 2>&1 | grep RESULT`

use detector::scout::SearchBand;
use plant_sim::schedule::{DriftEvent, DriftParam};
use plant_sim::tf::{Mode, TfConfig};
use shaketable::config::RunConfig;
use shaketable::sim::Simulation;
use shaketable_tests::identification;

const APPEAR_S: f64 = 3.0;
const FADE_S: f64 = 7.0;
const BAND: (f64, f64) = (44.0, 58.0);

fn appearing_mode(duration_s: f64, search: bool) -> RunConfig {
    let mut cfg = identification("paper-eq35", duration_s);
    let m = |f_hz: f64, zeta: f64| Mode { f_hz, zeta };
    cfg.plant.model = plant_sim::ModelKind::Tf;
    cfg.plant.tf = TfConfig {
        num: vec![],
        den: vec![],
        dc_gain: Some(1.0),
        poles: vec![m(39.0, 0.035), m(50.0, 0.03), m(65.0, 0.05)],
        zeros: vec![m(50.0, 0.03), m(60.0, 0.01)],
    };
    let zeta = |at_s: f64, to: f64, ramp_s: f64| DriftEvent {
        param: DriftParam::ZeroDamping,
        index: 0,
        at_s,
        to,
        ramp_s,
    };
    cfg.plant.schedule = vec![zeta(APPEAR_S, 0.15, 0.1), zeta(FADE_S, 0.03, 0.5)];
    if search {
        cfg.detector.search = vec![SearchBand {
            lo_hz: BAND.0,
            hi_hz: BAND.1,
            spacing_hz: 4.0,
        }];
    }
    cfg
}

/// Every 10 ms: (t s, the new mode's estimate if tracked, the applied notch in the band,
/// the truth's peak in the band).
struct Trace {
    t: Vec<f64>,
    estimate: Vec<Option<f64>>,
    notch: Vec<Option<f64>>,
    truth: Vec<Option<f64>>,
    /// The set in use at the end.
    last: protocol::NotchSet,
}

fn in_band(f: &f64) -> bool {
    (BAND.0..=BAND.1).contains(f)
}

fn trace(cfg: &RunConfig) -> Trace {
    let mut sim = Simulation::new(cfg).unwrap();
    let step = (0.01 * cfg.rate_hz) as u64;
    let mut tr = Trace {
        t: vec![],
        estimate: vec![],
        notch: vec![],
        truth: vec![],
        last: protocol::NotchSet::default(),
    };
    for i in 1..=(cfg.cycles() / step) {
        sim.run(step, |_| {});
        tr.t.push(i as f64 * 0.01);
        tr.estimate
            .push(sim.detector().found().map(|(_, f)| f).find(in_band));
        let a = sim.controller().notches().active();
        tr.notch.push(
            (0..a.count as usize)
                .filter(|&k| protocol_is_notch(&a.sections[k]))
                .map(|k| a.centre_hz[k])
                .find(in_band),
        );
        let peaks = sim.plant().resonance_peaks_hz(cfg.truth_derivative());
        tr.truth.push(peaks.into_iter().find(in_band));
    }
    tr.last = *sim.controller().notches().active();
    tr
}

fn protocol_is_notch(c: &protocol::BiquadCoeffs) -> bool {
    controller::notch_cascade::notch_centre_cos(c).is_some()
}

impl Trace {
    fn first(&self, from_s: f64, ok: impl Fn(usize) -> bool) -> Option<f64> {
        (0..self.t.len())
            .find(|&i| self.t[i] >= from_s && ok(i))
            .map(|i| self.t[i])
    }
}

#[test]
fn a_mode_that_appears_in_the_search_band_is_found_notched_and_released_when_it_fades() {
    let _machine = shaketable_tests::procs::shared();
    let tr = trace(&appearing_mode(10.0, true));
    // Nothing is found while the mode is hidden.
    let early = (0..tr.t.len()).find(|&i| tr.t[i] < APPEAR_S && tr.estimate[i].is_some());
    assert_eq!(
        early.map(|i| tr.t[i]),
        None,
        "a tracker before the mode appeared"
    );
    let found = tr
        .first(APPEAR_S, |i| tr.estimate[i].is_some())
        .expect("the mode is never found");
    let notched = tr
        .first(APPEAR_S, |i| tr.notch[i].is_some())
        .expect("the mode is never notched");
    let within = |tol: f64| {
        tr.first(APPEAR_S, |i| {
            (i..tr.t.len()).take_while(|&j| tr.t[j] < FADE_S).all(|j| {
                match (tr.notch[j], tr.truth[j]) {
                    (Some(n), Some(t)) => (n - t).abs() <= tol,
                    _ => false,
                }
            })
        })
    };
    let (within_2, within_1) = (within(2.0), within(1.0));
    let at = |t_s: f64| tr.t.iter().position(|t| *t >= t_s).unwrap();
    let before_fade = at(FADE_S) - 1;
    let released = tr
        .first(FADE_S, |i| {
            tr.estimate[i].is_none() && tr.notch[i].is_none()
        })
        .expect("the tracker is never released");
    eprintln!(
        "RESULT new mode at 50 Hz (peak {:.2} Hz) appearing at {APPEAR_S} s: found {:.2} s after, \
         notched {:.2} s after at {:.2} Hz; notch within 2 Hz from {:.2} s after, within 1 Hz \
         from {:.2} s after; {:.2} Hz before the fade; released {:.2} s after the fade began",
        tr.truth[before_fade].unwrap(),
        found - APPEAR_S,
        notched - APPEAR_S,
        tr.notch[at(notched)].unwrap(),
        within_2.map_or(f64::INFINITY, |t| t - APPEAR_S),
        within_1.map_or(f64::INFINITY, |t| t - APPEAR_S),
        tr.notch[before_fade].unwrap(),
        released - FADE_S,
    );
    // Issue #14's goal: found within 1 s, notched. Measured: 0.22 s and 0.23 s, first at
    // 49.05 Hz (the mode still rising), within 1 Hz from 0.64 s after, 49.96 Hz at the end.
    assert!(found - APPEAR_S <= 1.0 && notched - APPEAR_S <= 1.0);
    assert!(
        within_2.is_some_and(|t| t - APPEAR_S <= 1.0),
        "{within_2:?}"
    );
    assert!(
        within_1.is_some_and(|t| t - APPEAR_S <= 1.0),
        "{within_1:?}"
    );
    // Released within ~2 s of the fade (1 s without the mode after it has gone, the fade
    // taking 0.5 s); measured 1.85 s.
    assert!(released - FADE_S <= 2.5, "released {released}");
    // And the section stays a pass-through: no tracker comes back. It is the released
    // notch at depth 1, not the identity section (a_section_switches_in_and_out_of_use_*).
    assert!(tr.estimate[at(released)..].iter().all(Option::is_none));
    assert_eq!(tr.last.count, 3);
    assert!(!protocol_is_notch(&tr.last.sections[2]));
    assert_ne!(tr.last.sections[2], protocol::BiquadCoeffs::IDENTITY);
}

#[test]
fn without_a_search_band_the_mode_is_not_tracked_and_no_tones_are_added() {
    let _machine = shaketable_tests::procs::shared();
    let cfg = appearing_mode(5.0, false);
    let tr = trace(&cfg);
    assert!(tr.estimate.iter().all(Option::is_none));
    assert!(tr.notch.iter().all(Option::is_none));
    let sim = Simulation::new(&cfg).unwrap();
    assert_eq!(
        sim.detector().initial_plan().count,
        4,
        "two trackers, two tones each"
    );
}

/// The configured trackers' worst notch error, Hz, over `from_s..to_s` (against the peaks of
/// the plant's response near 39 and 66 Hz, found here by a grid search).
fn configured_worst_hz(cfg: &RunConfig, from_s: f64, to_s: f64) -> [f64; 2] {
    let mut sim = Simulation::new(cfg).unwrap();
    let step = (0.01 * cfg.rate_hz) as u64;
    let d = cfg.truth_derivative();
    let mut worst = [0.0f64; 2];
    for i in 1..=(cfg.cycles() / step) {
        sim.run(step, |_| {});
        let t = i as f64 * 0.01;
        if !(from_s..to_s).contains(&t) {
            continue;
        }
        let peak = |lo: f64, hi: f64| {
            let mag = |f: f64| sim.plant().motion_response(f, d).norm();
            (0..=((hi - lo) / 0.01) as usize)
                .map(|k| lo + k as f64 * 0.01)
                .max_by(|a, b| mag(*a).total_cmp(&mag(*b)))
                .unwrap()
        };
        let a = sim.controller().notches().active();
        for (k, (lo, hi)) in [(34.0, 44.0), (62.0, 70.0)].into_iter().enumerate() {
            worst[k] = worst[k].max((a.centre_hz[k] - peak(lo, hi)).abs());
        }
    }
    worst
}

#[test]
fn what_the_scouts_cost_the_configured_trackers_and_what_the_appearing_mode_costs_them() {
    let _machine = shaketable_tests::procs::shared();
    // Before the mode appears (2–3 s): the scouts' tones beside the configured trackers.
    // After (3–6 s): the plant's response changes under the trackers; with or without
    // scouts, they leave their peaks for up to ~1.5 s (a limit of the trackers' re-tracking,
    // which knows steps and ramps of a pole, not a change of the response's shape).
    let mut rows = Vec::new();
    for search in [false, true] {
        let cfg = appearing_mode(6.0, search);
        let before = configured_worst_hz(&cfg, 2.0, APPEAR_S);
        let after = configured_worst_hz(&cfg, APPEAR_S, 6.0);
        eprintln!(
            "RESULT configured notches' worst error, search {search}: before the mode appears \
             {:.2} / {:.2} Hz, after {:.2} / {:.2} Hz",
            before[0], before[1], after[0], after[1]
        );
        rows.push((before, after));
    }
    // Measured before: 0.03 / 0.09 Hz without the scouts, 0.19 / 0.23 Hz with (0.55 Hz
    // before the scouts waited for the trackers' calibration and were notched narrowly in
    // them); after: 0.81 / 2.00 Hz without, 0.54 / 2.00 Hz with.
    let with = rows[1].0;
    assert!(with[0] <= 0.2 && with[1] <= 0.35, "{with:?}");
}

/// The largest second difference of the cascade's output within 3 cycles of `switch_at`
/// and elsewhere from 0.5 s on, for sets [39, 66] Hz, then from `switch_in` a notch at
/// 49.7 Hz in section 2, then from `switch_at` section 2 as `out`. The input is what a
/// drive holds: a 3 Hz sine and components at 39 and 49.7 Hz.
fn switch_steps(out: protocol::BiquadCoeffs) -> (f64, f64, f64) {
    use controller::notch_cascade::NotchCascade;
    use detector::design::notch_eq34;
    use detector::fir_lms::hz_to_lambda;
    let (rate_hz, period_s) = (10_000.0, 1e-4);
    let notch = |f: f64| notch_eq34(hz_to_lambda(f, period_s), 0.08, 0.02);
    let set = |cycle: u64, third: Option<protocol::BiquadCoeffs>| {
        let mut s = protocol::NotchSet {
            effective_cycle: cycle,
            count: 2 + u32::from(third.is_some()),
            ..protocol::NotchSet::default()
        };
        s.sections[0] = notch(39.0);
        s.sections[1] = notch(66.0);
        if let Some(c) = third {
            s.sections[2] = c;
        }
        s
    };
    let (switch_in, switch_out) = (10_000u64, 20_000u64);
    let mut cascade = NotchCascade::new(1e-4);
    cascade.propose(&set(0, None)).unwrap();
    let mut y = Vec::new();
    for k in 0..30_000u64 {
        if k == switch_in - 1 {
            cascade.propose(&set(switch_in, Some(notch(49.7)))).unwrap();
        }
        if k == switch_out - 1 {
            cascade.propose(&set(switch_out, Some(out))).unwrap();
        }
        cascade.begin_cycle(k);
        let t = k as f64 / rate_hz;
        let w = |f: f64| std::f64::consts::TAU * f * t;
        let x = 0.1 * w(3.0).sin() + 0.01 * (w(39.0) + 0.3).sin() + 0.01 * (w(49.7) + 1.1).sin();
        y.push(cascade.process(x));
    }
    let d2 = |k: usize| (y[k] - 2.0 * y[k - 1] + y[k - 2]).abs();
    let near = |k: usize, at: u64| (at as usize..at as usize + 3).contains(&k);
    let (mut at_in, mut at_out, mut elsewhere) = (0.0f64, 0.0f64, 0.0f64);
    for k in 5_000..y.len() {
        if near(k, switch_in) {
            at_in = at_in.max(d2(k));
        } else if near(k, switch_out) {
            at_out = at_out.max(d2(k));
        } else {
            elsewhere = elsewhere.max(d2(k));
        }
    }
    (at_in, at_out, elsewhere)
}

#[test]
fn a_section_switches_in_and_out_of_use_without_a_step() {
    let _machine = shaketable_tests::procs::shared();
    // In: pass-through (the identity section, whose state follows the input) → notch. Out,
    // as the detector releases a tracker: the same notch at depth 1 (H = 1 exactly); and,
    // for comparison, the identity section.
    let depth_1 =
        detector::design::notch_eq34(detector::fir_lms::hz_to_lambda(49.7, 1e-4), 0.08, 1.0);
    let (at_in, at_out, elsewhere) = switch_steps(depth_1);
    let (_, at_identity, _) = switch_steps(protocol::BiquadCoeffs::IDENTITY);
    eprintln!(
        "RESULT section switching, largest second difference against elsewhere ({elsewhere:.3e}): \
         in {:.2}x, out to depth 1 {:.2}x, out to the identity section {:.2}x",
        at_in / elsewhere,
        at_out / elsewhere,
        at_identity / elsewhere
    );
    assert!(at_in <= 2.0 * elsewhere && at_out <= 2.0 * elsewhere);
    // The identity section steps the output by the component the notch removed: the test
    // can tell a step.
    assert!(at_identity > 5.0 * elsewhere, "{at_identity:e}");
}
