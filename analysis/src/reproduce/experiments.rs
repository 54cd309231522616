//! The experiments of the paper's section 5 as run configurations: what each runs, on which
//! plant, for how long (`quick` shortens them for CI), and what is measured from it.

use controller::reference::ReferenceKind;
use plant_sim::schedule::{DriftEvent, DriftParam};

use shaketable_bench::config::RunConfig;

/// How far outside the response peaks the LMS sensitivity run starts its trackers.
pub const LMS_START_OFF: f64 = 0.2;

/// The preset `name` as the paper's method starts: the detector's first notch comes from
/// its first estimate (`detector.initial_notches`, a set at the expected modes before
/// cycle 0, is ours and off here, and so are the band probes, `detector.broadband_probe`,
/// which follow a mode through a record or a sweep, and the sounding,
/// `detector.sine_tones_rms_m_s2`, which follows the other modes under a sine).
fn paper_start(name: &str) -> RunConfig {
    let mut c = RunConfig::preset(name).expect("a built-in preset");
    c.detector.initial_notches = false;
    c.detector.broadband_probe = false;
    c.detector.sine_tones_rms_m_s2 = 0.0;
    c
}

/// The preset `name` with the reference switched off (identification only), `duration_s` long.
pub fn identification(name: &str, duration_s: f64) -> RunConfig {
    let mut c = paper_start(name);
    c.controller.reference = ReferenceKind::None;
    c.controller.reference_start_s = 0.0;
    c.detector.excite_until_s = 0.0;
    c.report_after_s = 2.0_f64.min(duration_s);
    c.duration_s = duration_s;
    c
}

/// The preset `name`: identify for `identify_s`, then stop exciting and run `reference`
/// (faded in over 0.5 s) until `duration_s`; statistics from `identify_s + 2` s.
pub fn after_identification(
    name: &str,
    reference: ReferenceKind,
    identify_s: f64,
    duration_s: f64,
    notches: bool,
) -> RunConfig {
    let mut c = paper_start(name);
    c.controller.reference = reference;
    c.controller.reference_start_s = identify_s;
    c.controller.reference_fade_s = 0.5;
    c.controller.notches_enabled = notches;
    c.detector.excite_until_s = identify_s;
    c.duration_s = duration_s;
    c.report_after_s = identify_s + 2.0;
    overshoot_trip_where_laddered(&mut c);
    c
}

/// The paper's runs have no overshoot interlock, and its baselines (no notches, no APC, a
/// sweep across the modes, a record played once) go past their command by what they show:
/// the valve's `overshoot_m_s2` trip stays on only where the start is this controller's level
/// ladder (a sine or multi-sine under APC) or a sweep is under its sine control, and is off
/// (`safety.overshoot_margin = 0`) in the others. Each row's whole-run peak says how far past its command it went.
pub fn overshoot_trip_where_laddered(c: &mut RunConfig) {
    let laddered =
        c.controller.apc.enabled && matches!(c.controller.reference.ladder(), Ok(Some(_)));
    let controlled_sweep = c.controller.sine_control.enabled
        && matches!(c.controller.reference, ReferenceKind::Sweep { .. });
    if !laddered && !controlled_sweep {
        c.safety.overshoot_margin = 0.0;
    }
}

/// What a row is computed from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Measure {
    /// Estimates against the truth: final values, convergence time within 0.5 Hz.
    Convergence,
    /// |a/a_r| at the truth peaks from a sweep (from the reference's start).
    SweepPeaks,
    /// Max and rms tracking error from `report_after_s`.
    TrackingError,
    /// Worst |estimate − truth| from 2 s (a drifting resonance).
    DriftError,
    /// Time from a step to within 0.5 Hz for good (a stepping resonance).
    StepRetrack,
}

/// One run of the process set.
#[derive(Debug, Clone)]
pub struct Experiment {
    /// File stem of its recording and figure directory.
    pub name: String,
    /// The paper's figure(s) it reproduces.
    pub figure: &'static str,
    /// One line saying what it runs.
    pub what: String,
    /// Its configuration.
    pub cfg: RunConfig,
    /// What is measured.
    pub measure: Measure,
}

/// A sine test of the paper (3 m/s²): identify 2 s, sine faded in over 0.5 s (with APC, to
/// the first level of its ladder, which reaches the test level by about 4.9 s; a 3 Hz
/// sine, whose APC blocks are half periods of 0.17 s, by about 5.9 s), errors from 1 s
/// after that in every row of the frequency.
fn sine_test(name: &str, f_hz: f64, notches: bool, apc: bool) -> RunConfig {
    sine_test_at(name, 3.0, f_hz, notches, apc)
}

/// [`sine_test`] at `amplitude_m_s2`.
pub(super) fn sine_test_at(
    name: &str,
    amplitude_m_s2: f64,
    f_hz: f64,
    notches: bool,
    apc: bool,
) -> RunConfig {
    let report_s = if f_hz < 10.0 { 7.0 } else { 6.0 };
    let reference = ReferenceKind::sine(amplitude_m_s2, f_hz);
    let mut c = after_identification(name, reference, 2.0, report_s + 2.0, notches);
    c.controller.apc.enabled = apc;
    c.report_after_s = report_s;
    overshoot_trip_where_laddered(&mut c);
    c
}

/// Every experiment, in the order of the paper's section 5 (plus the two it claims but does
/// not show).
pub fn all(quick: bool) -> Vec<Experiment> {
    let q = |full: f64, short: f64| if quick { short } else { full };
    let mut out = Vec::new();
    for (name, preset, figure) in [
        ("identify-eq35", "paper-eq35", "Fig. 7"),
        ("identify-hydraulic", "hydraulic", "Fig. 11"),
    ] {
        let d = q(4.0, 2.5);
        out.push(Experiment {
            name: name.to_owned(),
            figure,
            what: format!("`{preset}`, reference off, excitation on, {d} s"),
            cfg: identification(preset, d),
            measure: Measure::Convergence,
        });
    }
    // Sensitivity (#31 item 4): the paper's own estimator, eq 32's LMS over the candidates
    // of eq 23, as the paper ran it: trackers started 20 % outside eq 35's response peaks
    // (below the first, above the second, each band wide enough to hold its peak), against
    // the defaults' block fit started 1 Hz off.
    let mut lms = identification("paper-eq35", q(8.0, 4.0));
    lms.detector.estimator = detector::tracker::Estimator::Lms;
    let peaks = plant_sim::Plant::new(&lms.plant, lms.rate_hz)
        .map(|p| p.resonance_peaks_hz(lms.truth_derivative()))
        .unwrap_or_default();
    for (m, (peak, factor)) in lms
        .detector
        .modes
        .iter_mut()
        .zip(peaks.iter().zip([1.0 - LMS_START_OFF, 1.0 + LMS_START_OFF]))
    {
        m.expected_hz = peak * factor;
        m.search_hz = 1.2 * (peak - m.expected_hz).abs();
    }
    out.push(Experiment {
        name: "identify-eq35-lms-far".to_owned(),
        figure: "Fig. 7",
        what: format!(
            "`paper-eq35`, reference off, excitation on, {} s; eq 32's LMS, trackers started at {}",
            lms.duration_s,
            lms.detector
                .modes
                .iter()
                .map(|m| format!("{:.1} Hz", m.expected_hz))
                .collect::<Vec<_>>()
                .join(" and ")
        ),
        cfg: lms,
        measure: Measure::Convergence,
    });
    let sweep_s = q(20.0, 8.0);
    let sweep = ReferenceKind::Sweep {
        amplitude_m_s2: 0.5,
        f0_hz: 10.0,
        f1_hz: 120.0,
        duration_s: sweep_s,
        log: true,
    };
    for (preset, figure) in [
        ("paper-eq35", "Figs. 8, 9"),
        ("hydraulic-gentle", "Figs. 12, 13"),
    ] {
        for notches in [false, true] {
            let tag = if notches { "notches" } else { "no-notches" };
            let name = format!("sweep-{preset}-{tag}");
            let mut cfg = after_identification(preset, sweep.clone(), 3.0, 3.5 + sweep_s, notches);
            // The paper's figures are the loop's own response along the sweep: no sine
            // control (it would hold |a/a_r| at 1), so no overshoot trip either.
            cfg.controller.sine_control.enabled = false;
            overshoot_trip_where_laddered(&mut cfg);
            cfg.report_after_s = 3.0;
            out.push(Experiment {
                name,
                figure,
                what: format!(
                    "`{preset}`, identify 3 s, log sweep 10 → 120 Hz at 0.5 m/s² over {sweep_s} s, notches {}, sine control and overshoot trip off",
                    if notches { "on" } else { "off" }
                ),
                cfg,
                measure: Measure::SweepPeaks,
            });
        }
    }
    // Each sine bare, with the paper's method alone (notches), and with our addition
    // (notches + APC): one row each.
    let sines: [(&str, &str, f64, bool, bool); 9] = [
        ("paper-eq35", "sine40-eq35-bare", 40.0, false, false),
        ("paper-eq35", "sine40-eq35-notches", 40.0, true, false),
        ("paper-eq35", "sine40-eq35-notches-apc", 40.0, true, true),
        ("hydraulic", "sine3-hydraulic-bare", 3.0, false, false),
        ("hydraulic", "sine3-hydraulic-notches", 3.0, true, false),
        ("hydraulic", "sine3-hydraulic-notches-apc", 3.0, true, true),
        ("hydraulic-gentle", "sine3-gentle-bare", 3.0, false, false),
        ("hydraulic-gentle", "sine3-gentle-notches", 3.0, true, false),
        (
            "hydraulic-gentle",
            "sine3-gentle-notches-apc",
            3.0,
            true,
            true,
        ),
    ];
    for (preset, name, f, notches, apc) in sines {
        out.push(Experiment {
            name: name.to_owned(),
            figure: if f > 10.0 { "Fig. 10" } else { "Fig. 14" },
            what: format!(
                "`{preset}`, {f} Hz 3 m/s² sine after 2 s of identification, notches {}, APC {}",
                if notches { "on" } else { "off" },
                if apc {
                    "on (the level ladder)"
                } else {
                    "off (straight to the test level; overshoot trip off)"
                }
            ),
            cfg: sine_test(preset, f, notches, apc),
            measure: Measure::TrackingError,
        });
    }
    // The readings of eq 35 that could give the paper's 1.8 m/s² (#31 item 4).
    out.extend(super::sensitivity::readings());
    // The whole record (31.18 s; quick: its first 12 s): the window ends with it, so
    // no silence after the record thins the error's statistics.
    let whole_record_s =
        controller::reference::parse_time_history(controller::reference::ELCENTRO_G)
            .map_or(40.0, |r| {
                r.len() as f64 * controller::reference::ELCENTRO_DT_S
            });
    let record_s = q(whole_record_s, 12.0);
    let elcentro: [(&str, &str, bool); 3] = [
        ("paper-eq35", "elcentro-eq35-no-notches", false),
        ("paper-eq35", "elcentro-eq35-notches", true),
        ("hydraulic", "elcentro-hydraulic-notches", true),
    ];
    for (preset, name, notches) in elcentro {
        let mut cfg = after_identification(
            preset,
            ReferenceKind::Elcentro { pga_g: 0.3 },
            2.0,
            2.0 + record_s,
            notches,
        );
        cfg.controller.reference_fade_s = 0.0;
        cfg.report_after_s = 2.0;
        out.push(Experiment {
            name: name.to_owned(),
            figure: "Fig. 15",
            what: format!(
                "`{preset}`, El Centro 1940 N–S at 0.3 g, {}, played once, notches {}, overshoot trip off",
                if quick { format!("its first {record_s} s") } else { format!("the whole record ({record_s:.2} s)") },
                if notches { "on" } else { "off" }
            ),
            cfg,
            measure: Measure::TrackingError,
        });
    }
    // A drift at 0.6 Hz/s (the 39 → 45 Hz over 10 s; quick: 39 → 42 Hz over 5 s).
    let (rise_hz, ramp_s) = if quick { (3.0, 5.0) } else { (6.0, 10.0) };
    let mut drift = identification("paper-eq35", 2.0 + ramp_s + 2.0);
    drift.plant.schedule = vec![DriftEvent {
        param: DriftParam::PoleFrequency,
        index: 0,
        at_s: 2.0,
        to: 39.0 + rise_hz,
        ramp_s,
    }];
    drift.detector.modes[0].search_hz = 12.0;
    out.push(Experiment {
        name: "drift-eq35".to_owned(),
        figure: "— (claimed, not shown)",
        what: format!(
            "`paper-eq35`, first mode 39 → {} Hz over {ramp_s} s from 2 s, reference off",
            39.0 + rise_hz
        ),
        cfg: drift,
        measure: Measure::DriftError,
    });
    let mut step = identification("paper-eq35", 6.0);
    step.plant.schedule = vec![DriftEvent {
        param: DriftParam::PoleFrequency,
        index: 0,
        at_s: STEP_AT_S,
        to: 36.0,
        ramp_s: 0.0,
    }];
    out.push(Experiment {
        name: "step-eq35".to_owned(),
        figure: "— (claimed, not shown)",
        what: format!("`paper-eq35`, first mode steps 39 → 36 Hz at {STEP_AT_S} s, reference off"),
        cfg: step,
        measure: Measure::StepRetrack,
    });
    out
}

/// When the step experiment's mode steps, s.
pub const STEP_AT_S: f64 = 3.0;
