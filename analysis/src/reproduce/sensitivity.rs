//! Sensitivity rows beside the paper's method as it ran (#31 item 4):
//! - the readings of eq 35 that could give the paper's bare 1.8 m/s² at 40 Hz (Fig. 10):
//!   its 60 Hz factor as a third pole, as the paper's text calls it; eq 35 as the plant
//!   inside the TVC's displacement loop; a lower excitation. Each is run, and each has the
//!   loop model's figure beside the measurement.
//! - the notch shaped from the identified damping against the fixed width ξ and depth a of
//!   eq 22: the mode fitted through the bare sweep's response beside the first peak
//!   (`detector::lock_in::fit_mode`, the detector's own two-point mode fit) gives ζ̂; a notch
//!   whose zeros sit on the mode's poles has ξ·a = ζ̂. Two shapes: the depth from ζ̂ at the
//!   fixed width, and the width 0.7 with the depth from ζ̂ (the notch's poles then replace
//!   the mode by a well-damped pair). Each shape runs the sweep and the 40 Hz sine with the
//!   notches alone.

use plant_sim::plant::ModelKind;
use plant_sim::tf::{Mode, TfConfig};
use shaketable_bench::config::RunConfig;

use super::experiments::{Experiment, Measure, sine_test_at};
use super::rows::{find, row};
use super::sines::{model_error, tracking};
use super::sweeps::worst_in_band;
use super::{Outcome, Row};
use crate::margins::linear::LinearLoop;

/// The paper's bare 40 Hz error (Fig. 10), m/s².
pub const PAPER_BARE_M_S2: f64 = 1.8;
/// The sine's frequency, Hz, and the paper's amplitude, m/s².
const F_HZ: f64 = 40.0;
const AMPLITUDE_M_S2: f64 = 3.0;
/// The probes the mode is fitted through: this far either side of the peak, Hz (inside the
/// half-power band of a 39 Hz mode at ζ 0.035, ±1.4 Hz).
const FIT_OFFSET_HZ: f64 = 1.0;
/// The third-pole reading's amplitude, m/s²: at 3 m/s² its table passes the accelerometer's
/// range (the model's steady error is near 100 m/s²) and the interlock trips; a linear
/// loop's error scales with the amplitude, so the row scales it back.
const THIRD_POLE_AMPLITUDE_M_S2: f64 = 0.3;
/// The shapes from the identified damping: (name, ξ).
pub const SHAPES: [(&str, f64); 2] = [("depth", 0.08), ("width", 0.7)];

/// The loop model's steady error of the bare sine of `cfg`, m/s², and whether it is stable.
fn bare_model(cfg: &RunConfig, amplitude_m_s2: f64) -> Option<(f64, bool)> {
    let m = LinearLoop::new(cfg, &[]).ok()?;
    let e = amplitude_m_s2 * (1.0 - m.tracking(F_HZ)).norm();
    Some((e, m.unstable_poles() == 0))
}

fn bare_sine(amplitude_m_s2: f64) -> RunConfig {
    sine_test_at("paper-eq35", amplitude_m_s2, F_HZ, false, false)
}

/// Eq 35 with its 60 Hz factor read as a third pole (ζ 0.01) instead of a zero.
fn third_pole() -> RunConfig {
    let mut c = bare_sine(THIRD_POLE_AMPLITUDE_M_S2);
    c.plant.model = ModelKind::Tf;
    let mode = |f_hz, zeta| Mode { f_hz, zeta };
    c.plant.tf = TfConfig {
        num: Vec::new(),
        den: Vec::new(),
        dc_gain: Some(1.0),
        poles: vec![mode(39.0, 0.035), mode(60.0, 0.01), mode(65.0, 0.05)],
        zeros: Vec::new(),
    };
    c
}

/// Eq 35 as the valve-to-table plant inside the TVC's displacement loop: feedback
/// K_df = k·K_dr and feedforward (1 + k)·K_dr (unit tracking at DC), with the loop gain k
/// whose model error at 40 Hz is the paper's 1.8 m/s² (bisection: past its least near
/// k = 0.07 the error falls as k grows). Returns the configuration, k and whether the
/// model finds that loop stable.
pub fn feedback() -> (RunConfig, f64, bool) {
    let base = bare_sine(AMPLITUDE_M_S2);
    let kdr = base.controller.tvc.kdr;
    let with = |k: f64| {
        let mut c = base.clone();
        c.controller.tvc.kdr = kdr * (1.0 + k);
        c.controller.tvc.kdf = kdr * k;
        c
    };
    let error = |k: f64| {
        LinearLoop::new(&with(k), &[])
            .map(|m| AMPLITUDE_M_S2 * (1.0 - m.tracking(F_HZ)).norm())
            .unwrap_or(f64::NAN)
    };
    let (mut lo, mut hi) = (0.1, 100.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if error(mid) > PAPER_BARE_M_S2 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let c = with(hi);
    let stable = bare_model(&c, AMPLITUDE_M_S2).is_some_and(|(_, s)| s);
    (c, hi, stable)
}

/// The amplitude at which eq 35's bare loop leaves the paper's 1.8 m/s² at 40 Hz, m/s²
/// (a linear loop's error scales with the amplitude).
pub fn low_amplitude_m_s2() -> f64 {
    bare_model(&bare_sine(AMPLITUDE_M_S2), 1.0).map_or(f64::NAN, |(e, _)| PAPER_BARE_M_S2 / e)
}

/// The three readings as experiments (the feedback loop only where the model finds it
/// stable: an unstable one would only trip).
pub fn readings() -> Vec<Experiment> {
    let exp = |name: &str, what: String, cfg: RunConfig| Experiment {
        name: name.to_owned(),
        figure: "Fig. 10 (sensitivity)",
        what,
        cfg,
        measure: Measure::TrackingError,
    };
    let mut out = vec![exp(
        "sine40-eq35-third-pole-bare",
        format!(
            "eq 35 with its 60 Hz factor read as a third pole (ζ 0.01), 40 Hz sine of \
             {THIRD_POLE_AMPLITUDE_M_S2} m/s² (3 m/s² passes the accelerometer's range) after \
             2 s of identification, no notch, no APC, overshoot trip off"
        ),
        third_pole(),
    )];
    let (cfg, k, stable) = feedback();
    if stable {
        let what = format!(
            "eq 35 inside the TVC's displacement loop (K_df = {:.2} /m, K_dr = {:.2} /m: loop gain {k:.2}), 40 Hz 3 m/s² sine after 2 s of identification, no notch, no APC, overshoot trip off",
            cfg.controller.tvc.kdf, cfg.controller.tvc.kdr
        );
        out.push(exp("sine40-eq35-feedback-bare", what, cfg));
    }
    let a = low_amplitude_m_s2();
    if a.is_finite() {
        out.push(exp(
            "sine40-eq35-low-bare",
            format!(
                "`paper-eq35`, 40 Hz sine of {a:.3} m/s² after 2 s of identification, no notch, no APC, overshoot trip off"
            ),
            bare_sine(a),
        ));
    }
    out
}

/// "reproduced under other conditions (…)" within a factor of two of the paper's 1.8,
/// "not reproduced (…)" outside.
fn verdict(v: f64, reading: &str) -> String {
    if v.is_finite() && (0.5 * PAPER_BARE_M_S2..=2.0 * PAPER_BARE_M_S2).contains(&v) {
        format!("reproduced under other conditions ({reading})")
    } else if v.is_infinite() {
        format!("not reproduced ({reading}: the run trips)")
    } else {
        format!("not reproduced ({reading} gives {v:.2} m/s², not 1.8)")
    }
}

/// The readings' rows.
pub(super) fn reading_rows(outcomes: &[Outcome]) -> Vec<Row> {
    let mut rows = Vec::new();
    let paper = format!("{PAPER_BARE_M_S2}");
    let model_of = |o: &Outcome| {
        let amplitude = match o.experiment.cfg.controller.reference {
            controller::reference::ReferenceKind::Sine { amplitude_m_s2, .. } => amplitude_m_s2,
            _ => AMPLITUDE_M_S2,
        };
        bare_model(&o.experiment.cfg, amplitude).filter(|(_, stable)| *stable)
    };
    if let Some(o) = find(outcomes, "sine40-eq35-third-pole-bare") {
        let (t, v) = tracking(o);
        let scale = AMPLITUDE_M_S2 / THIRD_POLE_AMPLITUDE_M_S2;
        let model = model_of(o).map(|m| m.0);
        rows.push(
            row("fig10_reading_third_pole_max", "Fig. 10 (sensitivity)",
                &format!("40 Hz sine of {THIRD_POLE_AMPLITUDE_M_S2} m/s², no notch, no APC, on eq 35 read with its 60 Hz factor as a third pole (as the paper's text calls it a mode): max tracking error, m/s², and scaled to 3 m/s²"),
                &paper, format!("{t}; scaled to 3 m/s²: {:.2}", v * scale))
            .diff(format!("{:+.3}", v * scale - PAPER_BARE_M_S2))
            .why(&format!("a third pole at 60 Hz instead of a zero raises the gain at 40 Hz: the loop's model leaves {} m/s² at {THIRD_POLE_AMPLITUDE_M_S2} m/s², {} at 3 (past the accelerometer's range: that run trips)", model.map_or("no steady state".into(), |m| format!("{m:.3}")), model.map_or("—".into(), |m| format!("{:.1}", m * scale))))
            .verdict(verdict(v * scale, "60 Hz as a third pole"))
            .model(model)
            .from(o, v),
        );
    }
    let (cfg, k, stable) = feedback();
    let fb = find(outcomes, "sine40-eq35-feedback-bare");
    let (t, v) = fb.map_or_else(
        || {
            (
                "not run: the loop's model is unstable at this gain".to_owned(),
                f64::INFINITY,
            )
        },
        tracking,
    );
    let model = stable
        .then(|| bare_model(&cfg, AMPLITUDE_M_S2).map(|m| m.0))
        .flatten();
    let r = row("fig10_reading_feedback_max", "Fig. 10 (sensitivity)",
            &format!("40 Hz 3 m/s² sine, no notch, no APC, on eq 35 as the plant inside the TVC's displacement loop (K_df = {:.2} /m, K_dr = {:.2} /m): max tracking error, m/s²", cfg.controller.tvc.kdf, cfg.controller.tvc.kdr),
            &paper, t)
        .diff(format!("{:+.3}", v - PAPER_BARE_M_S2))
        .why(&format!("eq 35 read as the valve-to-table plant with feedback of loop gain k, feedforward (1 + k) for unit tracking at DC: the error at 40 Hz is 3·|1 − G|/|1 + kG|, 1.8 m/s² at k = {k:.2}; the model finds that loop {}", if stable { "stable" } else { "unstable" }))
        .verdict(if stable { verdict(v, &format!("eq 35 inside a displacement loop of gain {k:.2}, which the paper does not give")) } else { format!("not reproduced (the loop of gain {k:.2} that would give 1.8 is unstable)") })
        .model(model);
    rows.push(match fb {
        Some(o) => r.from(o, v),
        None => r.with_value(v),
    });
    if let Some(o) = find(outcomes, "sine40-eq35-low-bare") {
        let (t, v) = tracking(o);
        let a = low_amplitude_m_s2();
        let model = model_of(o).map(|m| m.0);
        rows.push(
            row("fig10_reading_low_max", "Fig. 10 (sensitivity)",
                &format!("40 Hz sine of {a:.3} m/s² (not 3), no notch, no APC, on eq 35: max tracking error, m/s²"),
                &paper, t)
            .diff(format!("{:+.3}", v - PAPER_BARE_M_S2))
            .why(&format!("a linear loop's error scales with the amplitude: eq 35's |1 − T(40 Hz)| = {:.2} leaves 1.8 m/s² for a sine of {a:.3} m/s², {:.0}× below the paper's stated 3", PAPER_BARE_M_S2 / a, AMPLITUDE_M_S2 / a))
            .verdict(verdict(v, &format!("a sine of {a:.3} m/s², not the stated 3")))
            .model(model)
            .from(o, v),
        );
    }
    rows
}

/// The first mode fitted through the bare sweep's response at its peak ± 1 Hz: (peak Hz,
/// ζ̂), by the detector's own two-point fit.
pub fn identified_damping(bare_sweep: &Outcome) -> Option<(f64, f64)> {
    let c = &bare_sweep.collected;
    let peak = *c.peaks_hz.first()?;
    let grid = &c.probes[c.peaks_hz.len().min(c.probes.len())..];
    let near = |f: f64| {
        grid.iter()
            .min_by(|a, b| (a.f_hz - f).abs().total_cmp(&(b.f_hz - f).abs()))
            .map(|p| (p.f_hz, p.response()))
    };
    let h = [near(peak - FIT_OFFSET_HZ)?, near(peak + FIT_OFFSET_HZ)?];
    let fit = detector::lock_in::fit_mode(h)?;
    Some((fit.peak_hz, fit.zeta))
}

/// The sweep and the sine with the notches alone, each with the notch of each of
/// [`SHAPES`] (ξ, a = ζ̂/ξ): after the first runs, from the bare sweep's ζ̂.
pub fn shaped(outcomes: &[Outcome]) -> Vec<Experiment> {
    let (Some(bare), Some(sweep), Some(sine)) = (
        find(outcomes, "sweep-paper-eq35-no-notches"),
        find(outcomes, "sweep-paper-eq35-notches"),
        find(outcomes, "sine40-eq35-notches"),
    ) else {
        return Vec::new();
    };
    let Some((_, zeta)) = identified_damping(bare) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (shape, xi) in SHAPES {
        let depth = (zeta / xi).min(0.99);
        for base in [sweep, sine] {
            let mut e = base.experiment.clone();
            e.cfg.detector.notch.xi = xi;
            e.cfg.detector.notch.notch_depth = depth;
            e.name = format!("{}-{shape}", base.experiment.name);
            e.figure = "Figs. 8–10 (sensitivity)";
            e.what = format!(
                "{}; notch ξ {xi}, a {depth:.3} (ξ·a = ζ̂ = {zeta:.4}, fitted through the bare sweep)",
                base.experiment.what
            );
            out.push(e);
        }
    }
    out
}

/// The shaped notches' rows: the worst gain in the first peak's band, and the 40 Hz error,
/// the fixed notch → each shape.
pub(super) fn shaped_rows(outcomes: &[Outcome]) -> Vec<Row> {
    let Some((peak, zeta)) =
        find(outcomes, "sweep-paper-eq35-no-notches").and_then(identified_damping)
    else {
        return Vec::new();
    };
    let db = |x: f64| 20.0 * x.log10();
    let mut rows = Vec::new();
    let mut ours = Vec::new();
    let mut last = None;
    for name in ["sweep-paper-eq35-notches"]
        .into_iter()
        .map(str::to_owned)
        .chain(
            SHAPES
                .iter()
                .map(|(s, _)| format!("sweep-paper-eq35-notches-{s}")),
        )
    {
        let Some(o) = find(outcomes, &name) else {
            continue;
        };
        let (w, f) = worst_in_band(&o.collected, 0);
        let cfg = &o.experiment.cfg.detector.notch;
        ours.push(format!(
            "ξ {} a {:.3}: {w:.3} ({:+.1} dB) at {f:.1} Hz",
            cfg.xi,
            cfg.notch_depth,
            db(w)
        ));
        last = Some((o, db(w)));
    }
    if let Some((o, v)) = last {
        rows.push(
            row("fig8_9_shaped_band1_worst_db", "Figs. 8, 9 (sensitivity)",
                &format!("worst closed-loop |a/a_r| in the band around the {peak:.2} Hz peak, sweep with the notches alone: the fixed notch → the depth from the identified damping → the width 0.7 and the depth from it"),
                "\"significantly attenuated\" (a plot)",
                ours.join(" → "))
            .why(&format!("ζ̂ = {zeta:.4} from the detector's two-point mode fit through the bare sweep at the peak ± {FIT_OFFSET_HZ} Hz (the plant's ζ is 0.035); with ξ·a = ζ̂ the notch's zeros sit on the mode's poles and its poles, of damping ξ, take the mode's place: no side lobe, but a peak of about 1/(2ξ) (ξ 0.08: +16 dB, worse than the fixed notch's lobe; ξ 0.7: none)"))
            .verdict(if v <= 3.0 { "reproduced under other conditions (the notch's width and depth from the identified damping, which the paper does not give)".to_owned() } else { format!("not reproduced in the band even so ({v:+.1} dB remains)") })
            .from(o, v),
        );
    }
    let mut ours = Vec::new();
    let mut last = None;
    for name in ["sine40-eq35-notches"]
        .into_iter()
        .map(str::to_owned)
        .chain(
            SHAPES
                .iter()
                .map(|(s, _)| format!("sine40-eq35-notches-{s}")),
        )
    {
        let Some(o) = find(outcomes, &name) else {
            continue;
        };
        let (_, v) = tracking(o);
        let cfg = &o.experiment.cfg.detector.notch;
        let model = model_error(o, F_HZ).map_or(String::new(), |m| format!(", model {m:.2}"));
        ours.push(format!(
            "ξ {} a {:.3}: {v:.3}{model}",
            cfg.xi, cfg.notch_depth
        ));
        last = Some((o, v));
    }
    if let Some((o, v)) = last {
        rows.push(
            row("fig10_shaped_notch_max", "Fig. 10 (sensitivity)",
                "40 Hz 3 m/s² sine on eq 35 with the notches alone, max tracking error in the steady window, m/s²: the fixed notch → the depth from the identified damping → the width 0.7 and the depth from it",
                "0.1",
                ours.join(" → "))
            .diff(format!("{:+.3}", v - 0.1))
            .why("a notch whose zeros cancel the mode takes |T(40 Hz)| from 10 toward 1, but a notch is real-coefficient and causal: it cannot add the phase that T lacks there, so the error stays far above 0.1")
            .verdict(if v <= 0.1 { "reproduced under other conditions (the notch shaped from the identified damping)".to_owned() } else { "not reproduced (no shape of eq 22's notch brings the 40 Hz error to 0.1: the phase is missing)".to_owned() })
            .model(model_error(o, F_HZ))
            .from(o, v),
        );
    }
    rows
}
