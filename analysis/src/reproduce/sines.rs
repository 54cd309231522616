//! Figs. 10 and 14, row by method: the sine bare, with the paper's method alone (the
//! notches), and with our addition (notches + amplitude-phase control), each its own row
//! with its verdict; where the paper's number is out of its method's reach, the linear
//! model of the loop (`margins::linear`) says why in numbers.

use nalgebra::Complex;

use super::rows::{find, row};
use super::{Outcome, Row};
use crate::margins::linear::LinearLoop;

/// The sine's amplitude in every row, m/s².
const AMPLITUDE_M_S2: f64 = 3.0;

/// "max 0.060 (rms 0.011) in 6–8 s; whole run 0.71", or the trip. The value: the steady
/// window's max.
pub(super) fn tracking(o: &Outcome) -> (String, f64) {
    if let Some(t) = &o.summary.trip {
        return (
            format!(
                "unstable: trips on {} at {:.2} s",
                t.signal,
                t.cycle as f64 / o.summary.rate_hz
            ),
            f64::INFINITY,
        );
    }
    let cfg = &o.experiment.cfg;
    let whole = o.collected.whole_run.tracking_error_max_m_s2;
    match o.collected.error_stats() {
        Some((rms, max)) => (
            format!(
                "{max:.3} (rms {rms:.3}) in {:.0}–{:.0} s; whole run {whole:.2}",
                cfg.report_after_s, cfg.duration_s
            ),
            max,
        ),
        None => ("no error recorded".to_owned(), f64::NAN),
    }
}

/// T(f) = a/a_r of the loop of `o`'s configuration with the notch set its recording ended
/// with (none for a run without notches); `None` for a loop the model finds unstable (no
/// steady state) or a run without a set.
fn model_tracking(o: &Outcome, f_hz: f64) -> Option<Complex<f64>> {
    let sections: Vec<_> = match (
        o.experiment.cfg.controller.notches_enabled,
        o.collected.last_notch_set,
    ) {
        (true, Some(set)) => set.sections[..set.count as usize].to_vec(),
        (true, None) => return None,
        (false, _) => Vec::new(),
    };
    let model = LinearLoop::new(&o.experiment.cfg, &sections).ok()?;
    (model.unstable_poles() == 0).then(|| model.tracking(f_hz))
}

/// The model's steady error of the sine, m/s².
pub(super) fn model_error(o: &Outcome, f_hz: f64) -> Option<f64> {
    model_tracking(o, f_hz).map(|t| AMPLITUDE_M_S2 * (1.0 - t).norm())
}

/// Degrees, rounded, without a "−0".
fn deg(rad: f64) -> String {
    let d = rad.to_degrees().round();
    if d == 0.0 {
        "0°".into()
    } else {
        format!("{d:+.0}°")
    }
}

/// "the loop's model gives |T(40 Hz)| = 3.25 at −58°: a 3 m/s² sine leaves 8.54 m/s²".
fn model_says(o: &Outcome, f_hz: f64) -> String {
    match model_tracking(o, f_hz) {
        Some(t) => format!(
            "the loop's model gives |T({f_hz:.0} Hz)| = {:.2} at {}: a {AMPLITUDE_M_S2} m/s² sine leaves a steady error of {AMPLITUDE_M_S2}·|1 − T| = {:.2} m/s²",
            t.norm(),
            deg(t.arg()),
            AMPLITUDE_M_S2 * (1.0 - t).norm()
        ),
        None if o.experiment.cfg.controller.notches_enabled
            && o.collected.last_notch_set.is_none() =>
        {
            "no notch set in the recording".to_owned()
        }
        None => "the loop's model has closed-loop poles outside the unit circle: no steady state"
            .to_owned(),
    }
}

/// The three rows of one sine: bare, the paper's method, ours.
struct Sine<'a> {
    figure: &'static str,
    id: String,
    what: String,
    f_hz: f64,
    paper: (f64, f64),
    runs: [Option<&'a Outcome>; 3],
}

impl Sine<'_> {
    fn rows(&self) -> Vec<Row> {
        let [bare, notch, apc] = self.runs;
        let mut rows = Vec::new();
        let (paper_bare, paper_notch) = self.paper;
        let bound = paper_notch / AMPLITUDE_M_S2;
        if let Some(b) = bare {
            let (t, v) = tracking(b);
            let verdict = if v.is_infinite() {
                "not reproduced (our model of the loop is unstable at this tuning without a notch: the paper's rig was not)".to_owned()
            } else if v > 2.0 * paper_bare || v < 0.5 * paper_bare {
                let got = model_tracking(b, self.f_hz).map_or(String::new(), |t| {
                    format!(
                        "the loop gives |1 − T({:.0} Hz)| = {:.2}; ",
                        self.f_hz,
                        (1.0 - t).norm()
                    )
                });
                format!(
                    "not reproduced ({got}the paper's {paper_bare} needs {:.2})",
                    paper_bare / AMPLITUDE_M_S2
                )
            } else {
                "reproduced".to_owned()
            };
            rows.push(
                row(
                    &format!("{}_bare_max", self.id),
                    self.figure,
                    &format!("{}, no notch, no APC: max tracking error, m/s²", self.what),
                    &format!("{paper_bare}"),
                    t,
                )
                .diff(format!("{:+.3}", v - paper_bare))
                .why(&model_says(b, self.f_hz))
                .verdict(verdict)
                .model(model_error(b, self.f_hz).filter(|_| v.is_finite()))
                .from(b, v),
            );
        }
        if let Some(n) = notch {
            let (t, v) = tracking(n);
            let bare_v = bare.map_or(f64::NAN, |b| tracking(b).1);
            let correction = model_tracking(n, self.f_hz).map_or(String::new(), |t| {
                format!(
                    "; with the notches |1 − T| = {:.2} there, and T needs a correction of ×{:.2} at {}",
                    (1.0 - t).norm(),
                    1.0 / t.norm(),
                    deg(-t.arg())
                )
            });
            let verdict = if v > paper_notch {
                format!(
                    "not reproduced (below the paper's {paper_notch} needs T within {:.1} % of 1 at {:.0} Hz{correction}, which a notch centred on the peak does not give: it is unity a hertz away)",
                    100.0 * bound,
                    self.f_hz
                )
            } else if bare_v.is_infinite() {
                format!(
                    "reproduced under other conditions (our model's bare loop is unstable, not {paper_bare}: the notch makes it stable)"
                )
            } else if v >= 0.8 * bare_v {
                format!(
                    "reproduced under other conditions (the bare loop already tracks within {bare_v:.3}: the notch changes nothing at {:.0} Hz, far below the mode)",
                    self.f_hz
                )
            } else {
                "reproduced".to_owned()
            };
            rows.push(
                row(
                    &format!("{}_notch_max", self.id),
                    self.figure,
                    &format!(
                        "{}, the paper's method (the notches alone): max tracking error, m/s²",
                        self.what
                    ),
                    &format!("{paper_notch}"),
                    t,
                )
                .diff(format!("{:+.3}", v - paper_notch))
                .why(&model_says(n, self.f_hz))
                .verdict(verdict)
                .model(model_error(n, self.f_hz))
                .from(n, v),
            );
        }
        if let Some(a) = apc {
            let (t, v) = tracking(a);
            let verdict = if v <= paper_notch {
                "reproduced under other conditions (with amplitude-phase control, our addition, not the paper's method)".to_owned()
            } else {
                "not reproduced, even with amplitude-phase control".to_owned()
            };
            rows.push(
                row(
                    // The id the earlier table used for this row.
                    &format!("{}_max", self.id.replace("fig10", "fig10_notches_apc")),
                    self.figure,
                    &format!("{}, notches + APC (ours): max tracking error, m/s²", self.what),
                    &format!("{paper_notch} (the paper's method)"),
                    t,
                )
                .diff(format!("{:+.3} against the paper's {paper_notch}", v - paper_notch))
                .why("amplitude-phase control measures the response at the sine's frequency and corrects the command's gain and phase (the level ladder brings the test level in)")
                .verdict(verdict)
                .from(a, v),
            );
        }
        rows
    }
}

/// Fig. 10 (eq 35, 40 Hz) and Fig. 14 (`hydraulic`, `hydraulic-gentle`, 3 Hz), by method.
pub(super) fn sine_rows(outcomes: &[Outcome]) -> Vec<Row> {
    let runs = |prefix: &str| {
        [
            find(outcomes, &format!("{prefix}-bare")),
            find(outcomes, &format!("{prefix}-notches")),
            find(outcomes, &format!("{prefix}-notches-apc")),
        ]
    };
    let sines = [
        Sine {
            figure: "Fig. 10",
            id: "fig10".into(),
            what: "40 Hz 3 m/s² sine on eq 35".into(),
            f_hz: 40.0,
            paper: (1.8, 0.1),
            runs: runs("sine40-eq35"),
        },
        Sine {
            figure: "Fig. 14",
            id: "fig14_hydraulic".into(),
            what: "3 Hz 3 m/s² sine on `hydraulic`".into(),
            f_hz: 3.0,
            paper: (1.5, 0.3),
            runs: runs("sine3-hydraulic"),
        },
        Sine {
            figure: "Fig. 14",
            id: "fig14_hydraulic_gentle".into(),
            what: "3 Hz 3 m/s² sine on `hydraulic-gentle`".into(),
            f_hz: 3.0,
            paper: (1.5, 0.3),
            runs: runs("sine3-gentle"),
        },
    ];
    sines.iter().flat_map(Sine::rows).collect()
}
