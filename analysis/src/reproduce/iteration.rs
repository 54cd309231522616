//! Fig. 15 after iteration, our addition in a row of its own: `shaketable iterate` (time-
//! waveform replication, [`crate::iterate`]) on the El Centro run with notches, in lockstep;
//! the last corrected command is then run once more, recorded, for the overlay.
//!
//! The row's error is iterate's: the desired motion (the record through the input filter,
//! what every other run's a_r is) against the measured acceleration over the record and
//! [`crate::iterate::TAIL_S`] after it. The iterated run's own recording compares a with the
//! corrected command it played, which is not the record: its page's error is not the row's.

use std::path::Path;

use super::experiments::{Experiment, Measure};
use super::rows::{find, row};
use super::{Outcome, Row};
use crate::iterate::{IterateReport, Request, RunMode, iterate, twr::UpdateSettings};
use shaketable_bench::config::RunConfig;

/// The run iterated, and the name of the iterated run's recording.
pub const BASE: &str = "elcentro-eq35-notches";
/// The iterated run.
pub const NAME: &str = "elcentro-eq35-notches-iterated";

/// Corrections (quick: fewer).
pub fn corrections(quick: bool) -> usize {
    if quick { 2 } else { 4 }
}

/// Iterates [`BASE`] into `out/iterate-<BASE>/`; returns iterate's report and the last
/// iteration as an experiment (None without the base run).
pub fn run(
    outcomes: &[Outcome],
    out: &Path,
    quick: bool,
) -> anyhow::Result<Option<(IterateReport, Experiment)>> {
    let Some(base) = find(outcomes, BASE) else {
        return Ok(None);
    };
    let req = Request {
        cfg: base.experiment.cfg.clone(),
        iterations: corrections(quick),
        mode: RunMode::Lockstep,
        out: out.join(format!("iterate-{BASE}")),
        settings: UpdateSettings::default(),
    };
    let report = iterate(&req, |_, _| {})?;
    let Some(last) = report.iterations.last() else {
        return Ok(None);
    };
    let text = std::fs::read_to_string(&last.config_file)
        .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", last.config_file))?;
    let cfg = RunConfig::parse(&text)?;
    let e = Experiment {
        name: NAME.to_owned(),
        figure: "Fig. 15",
        what: format!(
            "`paper-eq35`, El Centro at 0.3 g with notches, the command after {} corrections of `shaketable iterate` (lockstep, its defaults); this recording's a_r is the corrected command, so its page's error is against that, not the record",
            last.iteration
        ),
        cfg,
        measure: Measure::TrackingError,
    };
    Ok(Some((report, e)))
}

/// The row: rms / max error in % of the record's rms / peak, played once → after the last
/// correction, over iterate's window.
pub fn row_of(report: &IterateReport, iterated: Option<&Outcome>) -> Option<Row> {
    let first = report.iterations.first()?;
    let last = report.iterations.last()?;
    let pct = |rms: f64, max: f64| {
        (
            100.0 * rms / report.reference_rms_m_s2,
            100.0 * max / report.reference_peak_m_s2,
        )
    };
    let (r0, m0) = pct(first.error.rms_error_m_s2, first.error.max_error_m_s2);
    let (r1, m1) = pct(last.error.rms_error_m_s2, last.error.max_error_m_s2);
    let (rf, _) = pct(report.floor.rms_error_m_s2, report.floor.max_error_m_s2);
    let verdict = if last.trip.is_some() {
        "not reproduced (an iteration tripped)".to_owned()
    } else {
        "reproduced under other conditions (with iteration, our addition, not the paper's method)"
            .to_owned()
    };
    let mut r = row(
        "fig15_eq35_iterated_rms_pct",
        "Fig. 15",
        &format!(
            "El Centro 1940 N–S at 0.3 g on eq 35 with notches, played once → after {} corrections of `shaketable iterate` (ours): rms / max error in % of the record's rms / peak",
            last.iteration
        ),
        "\"better tracking accuracy\" with the notch (a plot)",
        format!(
            "{r0:.2} % / {m0:.2} % → {r1:.2} % / {m1:.2} % (iterate's window: the record and {} s after it, {:.2} s)",
            crate::iterate::TAIL_S,
            report.window_s
        ),
    )
    .why(&format!(
        "each correction adds the error through the regularised inverse of the command → acceleration response estimated from every run so far (gain {}, coherence ≥ {}); the loop's own floor with the reference off is {rf:.2} % rms",
        report.settings.gain, report.settings.min_coherence
    ))
    .verdict(verdict);
    r = match iterated {
        Some(o) => r.from(o, r1),
        None => r.with_value(r1),
    };
    Some(r)
}
