//! Closed-loop sine control along a sweep (issue #29 item 3): the table's motion follows a
//! 0.5 m/s² log sweep 10 → 120 Hz at 2 octaves a minute across the modes, judged from the
//! recording by a least-squares fit at the sweep's phase (not by the controller's own
//! tracking filter), and the whole sweep never past its command by more than the overshoot
//! interlock allows; where the loop changes faster than any measurement can follow (the
//! centre of a notch on a lightly damped mode), the run ends in a named trip.

use controller::reference::ReferenceKind;
use shaketable::config::RunConfig;
use shaketable::sim::Simulation;
use shaketable_tests::{after_identification, log_sweep_ratios};

/// The preset, identified 3 s, then the sweep at `octaves_per_min`, notches on.
fn sweep(preset: &str, octaves_per_min: f64, sine_control: bool) -> RunConfig {
    let duration_s = (120.0f64 / 10.0).log2() / octaves_per_min * 60.0;
    let reference = ReferenceKind::Sweep {
        amplitude_m_s2: 0.5,
        f0_hz: 10.0,
        f1_hz: 120.0,
        duration_s,
        log: true,
    };
    let mut cfg = after_identification(preset, reference, 3.0, 3.5 + duration_s, true);
    cfg.controller.sine_control.enabled = sine_control;
    shaketable_tests::overshoot_trip_where_laddered(&mut cfg);
    cfg
}

/// Runs `cfg` to its end or its trip: the measured accelerations and the summary.
fn run(cfg: &RunConfig) -> (Vec<f64>, shaketable::summary::Summary) {
    let mut sim = Simulation::new(cfg).unwrap();
    let mut a = Vec::with_capacity(cfg.cycles() as usize);
    for _ in 0..cfg.cycles() {
        a.push(sim.step().measurements.acceleration_m_s2);
        if sim.guard().finished() {
            break;
        }
    }
    (a, sim.summary())
}

/// Worst |ratio − 1| of the windows from 0.5 s after the start up to `to_hz`.
fn worst_up_to(ratios: &[(f64, f64, f64, f64)], to_hz: f64) -> (f64, f64) {
    ratios
        .iter()
        .filter(|w| w.1 <= to_hz)
        .fold((0.0, 0.0), |m, w| {
            if (w.2 - 1.0).abs() > m.0 {
                ((w.2 - 1.0).abs(), w.1)
            } else {
                m
            }
        })
}

/// `preset` swept under sine control: within ±10 % from 0.5 s up to `held_to_hz`; every
/// window's peak within the overshoot limit's 1.25 (plus the few cycles it counts); a trip,
/// if any, the overshoot interlock's or sine control's abort. Uncontrolled (the same
/// sweep, sine control and the overshoot trip off), the same band goes far past ±10 %.
fn holds(preset: &str, held_to_hz: f64, uncontrolled_at_least: f64) {
    let cfg = sweep(preset, 2.0, true);
    let (a, s) = run(&cfg);
    let ratios = log_sweep_ratios(&cfg, &a, 0.5);
    let (worst, at_hz) = worst_up_to(&ratios, held_to_hz);
    let reached_hz = ratios.last().map_or(0.0, |w| w.1);
    let peak = ratios.iter().fold(0.0f64, |m, w| m.max(w.3));
    eprintln!(
        "RESULT {preset} sweep 2 oct/min under sine control: worst {:.1} % (at {at_hz:.1} Hz) up to {held_to_hz} Hz; \
         reached {reached_hz:.1} Hz, peak {peak:.3}x; trip {:?}; {}",
        100.0 * worst,
        s.trip.as_ref().map(|t| &t.signal),
        s.sine_control
            .as_ref()
            .map(shaketable::summary::render_sine_control)
            .unwrap_or_default()
    );
    assert!(
        reached_hz > held_to_hz,
        "{preset}: stopped at {reached_hz} Hz"
    );
    assert!(worst <= 0.10, "{preset}: {worst} at {at_hz} Hz");
    assert!(peak <= 1.35, "{preset}: peak {peak}");
    if let Some(t) = &s.trip {
        assert!(
            ["overshoot_m_s2", "sine_abort"].contains(&t.signal.as_str()),
            "{t}"
        );
    }
    let sc = s.sine_control.expect("sine control ran");
    assert!(sc.active && sc.max_over <= 0.35, "{sc:?}");

    let mut off = sweep(preset, 2.0, false);
    off.safety.overshoot_margin = 0.0;
    let (a, s) = run(&off);
    assert_eq!(s.trip, None);
    let (uncontrolled, at) = worst_up_to(&log_sweep_ratios(&off, &a, 0.5), held_to_hz);
    eprintln!(
        "RESULT {preset} sweep 2 oct/min without sine control: worst {:.1} % (at {at:.1} Hz) up to {held_to_hz} Hz",
        100.0 * uncontrolled
    );
    assert!(uncontrolled >= uncontrolled_at_least, "{uncontrolled}");
}

#[test]
fn a_sweep_on_eq35_follows_its_command_up_to_the_notch_on_its_39_hz_mode() {
    let _machine = shaketable_tests::procs::shared();
    // Measured: within 1 % to 37 Hz (the loop alone: +300 % on the notch's side lobe at
    // 36 Hz); through the notch's centre (38.5-39.9 Hz) the loop's response changes 13x
    // within 1 Hz and the overshoot interlock trips.
    holds("paper-eq35", 37.0, 1.0);
}

#[test]
fn a_sweep_on_the_hydraulic_table_follows_its_command_up_to_its_notch() {
    let _machine = shaketable_tests::procs::shared();
    // Measured: within 2.4 % (gentle tuning) and 1.5 % (bandwidth tuning) to 75 / 70 Hz;
    // the notch on the 84 Hz oil-column mode trips the overshoot interlock near 80 Hz.
    holds("hydraulic-gentle", 75.0, 1.0);
    holds("hydraulic", 70.0, 1.0);
}

#[test]
fn the_summary_names_the_ladder_and_sine_control_where_they_ran() {
    let _machine = shaketable_tests::procs::shared();
    // The default bench (a sine under APC) has no sine control, and its summary says none.
    let cfg = RunConfig {
        duration_s: 0.5,
        ..RunConfig::default()
    };
    let (_, s) = run(&cfg);
    assert_eq!(s.sine_control, None);
    assert!(!s.render().contains("sine control"));
    // Half a second is the ladder's first level: the summary says the test level was
    // never reached; the whole bench reaches it and says when.
    let ladder = s.level_ladder.expect("a ladder");
    assert!((ladder.final_level_db + 24.0).abs() < 1e-9, "{ladder:?}");
    assert_eq!(ladder.test_level_at_s, None);
    assert!(
        s.render().contains("ladder      HELD at -24.0 dB"),
        "{}",
        s.render()
    );
    let (_, s) = run(&RunConfig::default());
    let at = s
        .level_ladder
        .and_then(|l| l.test_level_at_s)
        .expect("reached");
    assert!((3.0..5.0).contains(&at), "{at}");
    assert!(s.render().contains("ladder      test level reached at"));
    // A sweep's summary has its line.
    let mut cfg = sweep("paper-eq35", 10.0, true);
    cfg.duration_s = 5.0;
    let (_, s) = run(&cfg);
    let text = s.render();
    assert!(text.contains("sine control measured / commanded"), "{text}");
}

/// The sweep of [`sweep`] with the notches shaped from the identified damping
/// (`[detector.notch] xi = 0.7, depth_from_damping = true`: each notch's zeros on its
/// mode's poles, its poles at ξ 0.7, so no side lobe) and sine control first order with a
/// 14 dB correction limit (`trend = false, max_gain_db = 14`).
fn shaped_sweep(preset: &str, sine_control: bool) -> RunConfig {
    let mut cfg = sweep(preset, 2.0, sine_control);
    cfg.detector.notch.xi = 0.7;
    cfg.detector.notch.depth_from_damping = true;
    cfg.controller.sine_control.trend = false;
    cfg.controller.sine_control.max_gain_db = 14.0;
    if !sine_control {
        cfg.safety.overshoot_margin = 0.0;
    }
    cfg
}

/// `preset` swept 10 → 120 Hz at 2 octaves a minute, judged from the recorded acceleration
/// by a least-squares fit at the sweep's phase: within ±10 % from 0.5 s after the start to
/// 55 Hz; from 55 to 120 Hz within ±3 dB wherever the controller does not report the
/// correction or the drive at its limit, and that band, if any, inside `limited_within_hz`;
/// no trip; no window past 1.15× its command. Without sine control the same sweep leaves
/// ±10 %.
fn shaped_holds(preset: &str, limited_within_hz: (f64, f64)) {
    let cfg = shaped_sweep(preset, true);
    let (a, s) = run(&cfg);
    assert_eq!(s.trip, None, "{preset}");
    let ratios = log_sweep_ratios(&cfg, &a, 0.5);
    let sc = s.sine_control.expect("sine control ran");
    let limited = sc.drive_limited;
    let in_limited = |f: f64| limited.s > 0.0 && (limited.from_hz..=limited.to_hz).contains(&f);
    let (low, at_low) = worst_up_to(&ratios, 55.0);
    let high = ratios
        .iter()
        .filter(|w| w.1 > 55.0 && !in_limited(w.1))
        .fold((1.0f64, 1.0f64), |m, w| (m.0.min(w.2), m.1.max(w.2)));
    let peak = ratios.iter().fold(0.0f64, |m, w| m.max(w.3));
    let reached_hz = ratios.last().map_or(0.0, |w| w.1);
    eprintln!(
        "RESULT {preset} sweep 2 oct/min, notches from the identified damping, sine control: \
         worst {:.1} % (at {at_low:.1} Hz) up to 55 Hz; 55-120 Hz outside the limited band \
         {:+.2} .. {:+.2} dB; limited {:.2} s ({:.1}-{:.1} Hz); peak {peak:.3}x; reached {reached_hz:.1} Hz; {}",
        100.0 * low,
        20.0 * high.0.log10(),
        20.0 * high.1.log10(),
        limited.s,
        limited.from_hz,
        limited.to_hz,
        shaketable::summary::render_sine_control(&sc)
    );
    assert!(reached_hz > 119.0, "{preset}: {reached_hz}");
    assert!(low <= 0.10, "{preset}: {low} at {at_low} Hz");
    assert!(
        high.0 >= 10f64.powf(-3.0 / 20.0) && high.1 <= 10f64.powf(3.0 / 20.0),
        "{preset}: {high:?}"
    );
    if limited.s > 0.0 {
        assert!(
            limited.from_hz >= limited_within_hz.0 && limited.to_hz <= limited_within_hz.1,
            "{preset}: limited {limited:?}"
        );
    }
    assert!(peak <= 1.15, "{preset}: peak {peak}");

    let off = shaped_sweep(preset, false);
    let (a, s) = run(&off);
    assert_eq!(s.trip, None);
    let (uncontrolled, at) = worst_up_to(&log_sweep_ratios(&off, &a, 0.5), 55.0);
    eprintln!(
        "RESULT {preset} the same sweep without sine control: worst {:.1} % (at {at:.1} Hz) up to 55 Hz",
        100.0 * uncontrolled
    );
    assert!(uncontrolled > 0.10, "{preset}: {uncontrolled}");
}

#[test]
fn with_notches_shaped_from_the_identified_damping_a_sweep_holds_its_command_across_every_mode() {
    let _machine = shaketable_tests::procs::shared();
    // eq 35: the correction reaches its 14 dB at the 60 Hz zero (an anti-resonance |T|
    // -30 dB deep), and the summary names that band.
    shaped_holds("paper-eq35", (55.0, 70.0));
    shaped_holds("hydraulic-gentle", (55.0, 120.0));
    shaped_holds("hydraulic", (55.0, 120.0));
}
