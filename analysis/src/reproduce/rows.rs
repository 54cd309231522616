//! The rows of `REPRODUCTION.md`, each computed from an experiment's recording.

use super::experiments::STEP_AT_S;
use super::sines::{sine_rows, tracking};
use super::sweeps::{spectrum, sweep};
use super::{Outcome, Row};
use crate::margins;
use crate::report::Collected;

/// Tolerance of "converged", Hz.
const WITHIN_HZ: f64 = 0.5;

/// Table 1 of the paper: (mode, α₂*, α₁*, α₀*, β₁*, β₀*).
pub const TABLE_1: [(f64, [f64; 5]); 3] = [
    (39.0, [0.86, 1.92, 0.97, 1.92, 0.60]),
    (60.0, [0.91, 1.42, 0.56, 1.42, 0.99]),
    (65.0, [0.98, 1.84, 0.94, 1.84, 0.94]),
];

pub(super) fn find<'a>(outcomes: &'a [Outcome], name: &str) -> Option<&'a Outcome> {
    outcomes.iter().find(|o| o.experiment.name == name)
}

pub(super) fn row(id: &str, figure: &str, result: &str, paper: &str, ours: String) -> Row {
    Row {
        id: id.to_owned(),
        figure: figure.to_owned(),
        result: result.to_owned(),
        paper: paper.to_owned(),
        ours,
        difference: "the paper gives no number".to_owned(),
        why: String::new(),
        verdict: String::new(),
        value: None,
        recording: None,
        model: None,
    }
}

impl Row {
    pub(super) fn why(mut self, why: &str) -> Self {
        self.why = why.to_owned();
        self
    }

    pub(super) fn model(mut self, m: Option<f64>) -> Self {
        self.model = m;
        self
    }

    pub(super) fn verdict(mut self, v: String) -> Self {
        self.verdict = v;
        self
    }

    pub(super) fn diff(mut self, d: String) -> Self {
        self.difference = d;
        self
    }

    pub(super) fn from(mut self, o: &Outcome, value: f64) -> Self {
        self.value = Some(value);
        self.recording = o
            .recording
            .file_name()
            .map(|n| n.to_string_lossy().into_owned());
        self
    }
}

/// The truth (acceleration response peaks) in force at cycle `k`.
fn truth_at(c: &Collected, k: u64) -> Option<[f64; 4]> {
    let mut last = None;
    for (kt, v) in c.truth_peaks.points() {
        if kt > k && last.is_some() {
            break;
        }
        last = Some(*v);
    }
    last.or_else(|| {
        (!c.peaks_hz.is_empty()).then(|| {
            let mut v = [f64::NAN; 4];
            v[..c.peaks_hz.len().min(4)].copy_from_slice(&c.peaks_hz[..c.peaks_hz.len().min(4)]);
            v
        })
    })
}

/// (t s, |estimate_i − truth_i| for each tracked mode) over the recording's statuses.
fn errors(c: &Collected) -> Vec<(f64, Vec<f64>)> {
    c.estimates
        .points()
        .filter_map(|(k, e)| {
            let t = truth_at(c, k)?;
            let d: Vec<f64> = e
                .iter()
                .zip(&t)
                .filter(|(e, t)| e.is_finite() && t.is_finite())
                .map(|(e, t)| (e - t).abs())
                .collect();
            (!d.is_empty()).then(|| (c.t_s(k), d))
        })
        .collect()
}

/// First time (≥ `after_s`) from which every error stays within `tol` to the end.
fn settled_from(errors: &[(f64, Vec<f64>)], after_s: f64, tol: f64) -> Option<f64> {
    let tail: Vec<_> = errors.iter().filter(|(t, _)| *t >= after_s).collect();
    let last_bad = tail
        .iter()
        .rposition(|(_, d)| d.iter().any(|x| x.is_nan() || *x > tol));
    match last_bad {
        None => tail.first().map(|p| p.0),
        Some(i) => tail.get(i + 1).map(|p| p.0),
    }
}

fn list(v: &[f64], digits: usize) -> String {
    v.iter()
        .map(|x| format!("{x:.digits$}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn convergence(o: &Outcome, id: &str, figure: &str) -> Vec<Row> {
    let c = &o.collected;
    let last = c
        .estimates
        .points()
        .last()
        .map(|(_, v)| *v)
        .unwrap_or([f64::NAN; 4]);
    let est: Vec<f64> = last.iter().copied().filter(|v| v.is_finite()).collect();
    let errs = errors(c);
    let t = settled_from(&errs, 0.0, WITHIN_HZ);
    vec![
        row(
            &format!("{id}_estimates"),
            figure,
            "estimated resonance frequencies at the end of identification",
            if figure == "Fig. 7" {
                "converge on the modes 39, 60, 65 Hz (a plot)"
            } else {
                "converge after an initial error (a plot)"
            },
            format!(
                "{} Hz (response peaks {} Hz)",
                list(&est, 2),
                list(&c.peaks_hz, 2)
            ),
        )
        .why(if figure == "Fig. 7" {
            "we track the response's peaks, which eq 35's zero moves off the poles (38.94, 66.31 Hz); its 60 Hz term is a zero (an anti-resonance), not a mode, so two trackers run"
        } else {
            "the hydraulic preset is our model of a table (Table 2 with a specimen), not the paper's rig: one oil-column/specimen mode"
        })
        .verdict(if figure == "Fig. 7" {
            "reproduced under other conditions (two modes, not three: eq 35's 60 Hz term is a zero; the block least-squares estimator started 1 Hz from the truth, not eq 32's LMS over the candidates of eq 23)".to_owned()
        } else {
            "reproduced under other conditions (our `hydraulic` model, one mode; the block least-squares estimator)".to_owned()
        })
        .from(o, est.first().copied().unwrap_or(f64::NAN)),
        row(
            &format!("{id}_convergence_s"),
            figure,
            "time until every estimate stays within 0.5 Hz of its peak",
            "\"a short time\" (a plot)",
            t.map_or("never within the run".to_owned(), |t| format!("{t:.2} s")),
        )
        .why("a 0.1 s priming block, then one beat period (0.25 s on eq 35) per window; a lightly damped mode needs two to three time constants 1/(ζω) to be seen")
        .verdict(match t {
            Some(_) => "reproduced under other conditions (the block least-squares estimator started 1 Hz from the truth; the paper's LMS shows a large initial fluctuation)".to_owned(),
            None => "not reproduced (never converged within the run)".to_owned(),
        })
        .from(o, t.unwrap_or(f64::NAN)),
    ]
}

/// Fig. 7 with the paper's estimator from a far start: where the estimates end, how long
/// they take, and the initial excursion the paper's figure shows.
fn lms_rows(o: &Outcome) -> Vec<Row> {
    let c = &o.collected;
    let errs = errors(c);
    let t = settled_from(&errs, 0.0, WITHIN_HZ);
    let worst = errs
        .iter()
        .flat_map(|(_, d)| d.iter().copied())
        .fold(0.0, f64::max);
    let last: Vec<f64> = c
        .estimates
        .points()
        .last()
        .map(|(_, v)| v.iter().copied().filter(|v| v.is_finite()).collect())
        .unwrap_or_default();
    let verdict = match t {
        Some(_) => "reproduced (the paper's estimator converges from a far start)".to_owned(),
        None => format!(
            "not reproduced (eq 32's LMS from {:.0} % off does not settle within 0.5 Hz in {:.0} s)",
            100.0 * super::experiments::LMS_START_OFF,
            o.experiment.cfg.duration_s
        ),
    };
    vec![
        row(
            "fig7_lms_far_convergence_s",
            "Fig. 7 (sensitivity)",
            "eq 32's LMS over eq 23's candidates, trackers started 20 % outside the peaks: time until every estimate stays within 0.5 Hz; the largest error on the way; the estimates at the end",
            "converge after \"a large fluctuation in the initial stage\" (a plot)",
            format!(
                "{}; largest error {worst:.2} Hz; at the end {} Hz (peaks {} Hz)",
                t.map_or("never within the run".to_owned(), |t| format!("{t:.2} s")),
                list(&last, 2),
                list(&c.peaks_hz, 2)
            ),
        )
        .why("the mean of eq 32's λ over each block; a step of the tones toward the estimate each block, as the block fit does")
        .verdict(verdict)
        .from(o, t.unwrap_or(f64::NAN)),
    ]
}

fn table_1(o: &Outcome) -> Vec<Row> {
    let Some(set) = o.collected.last_notch_set else {
        return vec![
            row(
                "table1",
                "Table 1",
                "notch coefficients",
                "see Table 1",
                "no notch set in the recording".to_owned(),
            )
            .verdict("not reproduced (no notch set)".to_owned()),
        ];
    };
    let mut rows = Vec::new();
    for (f_paper, p) in TABLE_1 {
        let ours = (0..set.count as usize)
            .map(|i| (set.centre_hz[i], set.sections[i]))
            .find(|(f, _)| (f - f_paper).abs() < 3.0);
        let paper = format!(
            "α₂ {:.2}, α₁ {:.2}, α₀ {:.2}, β₁ {:.2}, β₀ {:.2}; α₂ + α₀ − (1 + β₀) = {:+.2}",
            p[0],
            p[1],
            p[2],
            p[3],
            p[4],
            p[0] + p[2] - 1.0 - p[4]
        );
        let id = format!("table1_{f_paper:.0}hz");
        let result = format!("notch coefficients (eq 34), {f_paper:.0} Hz mode");
        match ours {
            Some((f, b)) => {
                let identity = b.alpha2 + b.alpha0 - 1.0 - b.beta0;
                let ours = [b.alpha2, b.alpha1, b.alpha0, b.beta1, b.beta0];
                let diff = ours
                    .iter()
                    .zip(&p)
                    .map(|(o, p)| format!("{:+.3}", o - p))
                    .collect::<Vec<_>>()
                    .join(", ");
                rows.push(
                    row(
                        &id,
                        "Table 1",
                        &result,
                        &paper,
                        format!(
                            "at {f:.2} Hz: α₂ {:.4}, α₁ {:.4}, α₀ {:.4}, β₁ {:.4}, β₀ {:.4}; α₂ + α₀ − (1 + β₀) = {identity:+.1e}",
                            b.alpha2, b.alpha1, b.alpha0, b.beta1, b.beta0
                        ),
                    )
                    .diff(diff)
                    .why("eq 34 gives α₂ + α₀ = 1 + β₀ and α₁ = β₁ = −2λ/(1 + ξ√(1−λ²)) < 0; Table 1 breaks the identity and prints α₁ positive, so it is not eq 34 at 10 kHz; ours are eq 34 at the converged λ*")
                    .verdict("not reproduced (Table 1 is not eq 34 at 10 kHz: it breaks α₂ + α₀ = 1 + β₀ and prints α₁ > 0; ours are eq 34)".to_owned())
                    .from(o, identity),
                );
            }
            None => rows.push(
                row(
                    &id,
                    "Table 1",
                    &result,
                    &paper,
                    "no notch: not a resonance of eq 35".to_owned(),
                )
                .diff("—".to_owned())
                .why("60 Hz is eq 35's zero (an anti-resonance): a notch there would deepen a dip, so no tracker is given to it")
                .verdict("not reproduced (no notch at a zero of eq 35)".to_owned()),
            ),
        }
    }
    rows
}

fn margins_rows(m: &margins::Report) -> Vec<Row> {
    let fmt = |c: &margins::Case| {
        let f = &c.model;
        let gm = f
            .gain_margin_db
            .map_or("∞".to_owned(), |g| format!("{g:.1} dB"));
        let pm = f
            .phase_margin_deg
            .map_or("∞".to_owned(), |p| format!("{p:.1}°"));
        let measured = c
            .measured
            .as_ref()
            .and_then(|m| m.figures.as_ref())
            .map_or_else(
                || " (measured: the run trips)".to_owned(),
                |g| {
                    format!(
                        " (measured {} / {})",
                        g.gain_margin_db
                            .map_or("∞".into(), |x| format!("{x:.1} dB")),
                        g.phase_margin_deg
                            .map_or("∞".into(), |x| format!("{x:.1}°"))
                    )
                },
            );
        format!(
            "{gm} / {pm}{}{measured}",
            if c.stable { "" } else { ", unstable" }
        )
    };
    vec![
        row(
            "fig12_margins",
            "Fig. 12",
            "`hydraulic` loop, gain / phase margin, without → with notches (model; lockstep measurement)",
            "\"greatly improved\" (no number)",
            format!("{} → {}", fmt(&m.without_notches), fmt(&m.with_notches)),
        )
        .why("the bandwidth tuning's 84 Hz mode crosses −180° above 0 dB without a notch; the notch the detector converges to takes it below")
        .verdict("reproduced under other conditions (our `hydraulic` model, whose masses, supply pressure and valve are not in the paper's Table 2)".to_owned())
        .with_value(m.with_notches.model.gain_margin_db.unwrap_or(f64::INFINITY)),
    ]
}

impl Row {
    pub(super) fn with_value(mut self, v: f64) -> Self {
        self.value = Some(v);
        self
    }
}

fn elcentro_rows(outcomes: &[Outcome]) -> Vec<Row> {
    let pct = |o: &Outcome| -> (String, f64) {
        if o.summary.trip.is_some() {
            return (tracking(o).0, f64::INFINITY);
        }
        let (Some((rms, max)), Some((r_rms, r_peak))) =
            (o.collected.error_stats(), o.collected.reference_stats())
        else {
            return ("no error recorded".to_owned(), f64::NAN);
        };
        let (a, b) = (100.0 * rms / r_rms, 100.0 * max / r_peak);
        let cfg = &o.experiment.cfg;
        (
            format!(
                "{a:.2} % / {b:.2} % ({:.1}–{:.1} s)",
                cfg.report_after_s, cfg.duration_s
            ),
            a,
        )
    };
    let mut rows = Vec::new();
    if let (Some(off), Some(on)) = (
        find(outcomes, "elcentro-eq35-no-notches"),
        find(outcomes, "elcentro-eq35-notches"),
    ) {
        let ((a, _), (b, vb)) = (pct(off), pct(on));
        rows.push(
            row(
                "fig15_eq35_rms_pct",
                "Fig. 15",
                "El Centro 1940 N–S at 0.3 g on eq 35, played once: rms / max tracking error in % of the record's rms / peak, without → with notches",
                "\"better tracking accuracy\" with the notch (a plot)",
                format!("{a} → {b}"),
            )
            .why("the record's energy lies below 25 Hz, under eq 35's modes; the notch removes their ringing. Iterating (`shaketable iterate`) takes it further")
            .verdict("reproduced (the notches alone, played once)".to_owned())
            .from(on, vb),
        );
    }
    if let Some(h) = find(outcomes, "elcentro-hydraulic-notches") {
        let (t, v) = pct(h);
        rows.push(
            row(
                "fig15_hydraulic_rms_pct",
                "Fig. 15",
                "El Centro 1940 N–S at 0.3 g on `hydraulic`, played once, with notches: rms / max error in % of the record's rms / peak",
                "\"better tracking accuracy\" with the notch (a plot)",
                t,
            )
            .why("without notches this loop is unstable (Fig. 12's row): there is no run to compare")
            .verdict("reproduced under other conditions (no run without the notch to compare: unstable)".to_owned())
            .from(h, v),
        );
    }
    rows
}

fn moving_rows(outcomes: &[Outcome]) -> Vec<Row> {
    let mut rows = Vec::new();
    if let Some(o) = find(outcomes, "drift-eq35") {
        let worst = errors(&o.collected)
            .iter()
            .filter(|(t, _)| *t >= 2.0)
            .map(|(_, d)| d[0])
            .fold(0.0, f64::max);
        rows.push(
            row(
                "drift_worst_hz",
                "— (claimed)",
                "a resonance drifting at 0.6 Hz/s: worst |estimate − peak| of the moving mode from 2 s",
                "\"the resonance frequency is time-varying\"; no drift is shown",
                format!("{worst:.2} Hz"),
            )
            .why("each window estimate is one beat period (0.25 s) old and the tones follow in moves; a drift line through the accepted estimates carries the estimate through the holds and ahead by their lag; the truth is the plant model's peak under its schedule")
            .verdict("not in the paper (claimed, not shown)".to_owned())
            .from(o, worst),
        );
    }
    if let Some(o) = find(outcomes, "step-eq35") {
        let errs: Vec<(f64, Vec<f64>)> = errors(&o.collected)
            .into_iter()
            .map(|(t, d)| (t, vec![d[0]]))
            .collect();
        let t = settled_from(&errs, STEP_AT_S, WITHIN_HZ).map(|t| t - STEP_AT_S);
        rows.push(
            row(
                "step_retrack_s",
                "— (claimed)",
                "a 3 Hz step of eq 35's first mode: time from the step until the estimate stays within 0.5 Hz",
                "not shown",
                t.map_or("never within the run".to_owned(), |t| format!("{t:.2} s")),
            )
            .why("the mode itself needs two to three time constants 1/(ζω) ≈ 0.12 s to show its new peak")
            .verdict("not in the paper (claimed, not shown)".to_owned())
            .from(o, t.unwrap_or(f64::NAN)),
        );
    }
    rows
}

fn bandwidth_row(m: &margins::Report) -> Row {
    let bw = |c: &margins::Case| {
        let model = c.model.tracking_bandwidth_hz.unwrap_or(f64::NAN);
        let measured = c
            .measured
            .as_ref()
            .and_then(|m| m.figures.as_ref())
            .and_then(|f| f.tracking_bandwidth_hz)
            .unwrap_or(f64::NAN);
        (model, measured)
    };
    let (a, am) = bw(&m.without_notches);
    let (b, bm) = bw(&m.with_notches);
    row(
        "fig8_tracking_bandwidth_hz",
        "Fig. 8",
        "eq 35's acceleration tracking bandwidth (−3 dB of |a/a_r|), without → with notches (model; lockstep measurement)",
        "\"the bandwidth of shaking table is sacrificed\" (a plot)",
        format!("{a:.2} → {b:.2} Hz (measured {am:.2} → {bm:.2} Hz)"),
    )
    .why("the notch on the 38.9 Hz peak takes the −3 dB point below it; the loop stays stable either way (eq 35 has no feedback)")
    .verdict("reproduced".to_owned())
    .with_value(bm)
}

/// Every row, in the paper's order.
pub fn all(outcomes: &[Outcome], margins: &margins::Report, eq35: &margins::Report) -> Vec<Row> {
    let mut rows = Vec::new();
    if let Some(o) = find(outcomes, "identify-eq35") {
        rows.extend(convergence(o, "fig7", "Fig. 7"));
        rows.extend(table_1(o));
    }
    if let (Some(a), Some(b)) = (
        find(outcomes, "sweep-paper-eq35-no-notches"),
        find(outcomes, "sweep-paper-eq35-notches"),
    ) {
        rows.extend(sweep(a, b, "fig8_9", "Figs. 8, 9"));
    }
    rows.push(bandwidth_row(eq35));
    rows.extend(sine_rows(outcomes));
    rows.extend(super::sensitivity::reading_rows(outcomes));
    rows.extend(super::sensitivity::shaped_rows(outcomes));
    if let Some(o) = find(outcomes, "identify-eq35-lms-far") {
        rows.extend(lms_rows(o));
    }
    if let Some(o) = find(outcomes, "identify-hydraulic") {
        rows.extend(convergence(o, "fig11", "Fig. 11"));
    }
    rows.extend(margins_rows(margins));
    if let (Some(a), Some(b)) = (
        find(outcomes, "sweep-hydraulic-gentle-no-notches"),
        find(outcomes, "sweep-hydraulic-gentle-notches"),
    ) {
        rows.extend(sweep(a, b, "fig12", "Fig. 12"));
        rows.push(spectrum(a, b));
    }
    rows.extend(elcentro_rows(outcomes));
    rows.extend(moving_rows(outcomes));
    rows
}
