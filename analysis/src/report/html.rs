//! `index.html`: the run's metadata, its state (complete, truncated, damaged), the
//! figures, and the recorded config. Self-contained (no scripts, no external files).

use std::fmt::Write;
use std::path::{Path, PathBuf};

use super::Collected;

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The state line: complete, truncated, or damaged with the reason.
pub fn state(c: &Collected) -> String {
    match (&c.damage, c.complete) {
        (None, true) => "complete".to_owned(),
        (Some(d), _) => format!("damaged: the figures show the readable prefix ({d})"),
        (None, false) => "truncated (no footer): the figures show what it holds".to_owned(),
    }
}

/// A qualification's judgements the page carries as pass/fail tables.
#[derive(Debug, Clone, Copy, Default)]
pub struct Judged<'a> {
    /// An `rrs` reference's TRS against its RRS.
    pub rrs: Option<&'a crate::response_spectrum::rrs::RrsJudgement>,
    /// A `random` reference's control PSD against its target.
    pub random: Option<&'a crate::random_psd::PsdReport>,
}

/// The page.
pub fn page(c: &Collected, source: &Path, figures: &[PathBuf], judged: Judged<'_>) -> String {
    let meta = c.metadata.get("shaketable");
    let get = |k: &str| meta.and_then(|m| m.get(k)).map_or("—", |s| s.as_str());
    let mut rows: Vec<(String, String)> = vec![
        ("recording".into(), source.display().to_string()),
        ("state".into(), state(c)),
        ("run id".into(), get("run_id").into()),
        ("mode".into(), get("mode").into()),
        (
            "loop rate".into(),
            if c.rate_known {
                format!("{} Hz", c.rate_hz)
            } else {
                format!("{} Hz (assumed: no config in the recording)", c.rate_hz)
            },
        ),
        ("shaketable".into(), get("shaketable_version").into()),
        ("protocol".into(), get("protocol_version").into()),
    ];
    if let Some((a, b)) = c.cycles {
        rows.push((
            "cycles".into(),
            format!("{a} … {b} ({:.3} s … {:.3} s)", c.t_s(a), c.t_s(b)),
        ));
    }
    if let Some((rms, max)) = c.error_stats() {
        rows.push((
            "tracking error".into(),
            format!(
                "rms {rms:.5} m/s², max {max:.5} m/s² (from t = {:.3} s, the config's report_after_s)",
                c.t_s(c.report_from)
            ),
        ));
    }
    if c.cycles.is_some() {
        rows.push((
            "whole run".into(),
            format!("{} (from cycle 0)", c.whole_run.render(c.rate_hz)),
        ));
    }
    let counts = c
        .counts
        .iter()
        .map(|(k, v)| format!("{k} {v}"))
        .collect::<Vec<_>>()
        .join(", ");
    rows.push(("messages".into(), counts));
    if c.undecodable + c.foreign > 0 {
        rows.push((
            "not read".into(),
            format!(
                "{} of a wrong schema, {} on unknown channels",
                c.undecodable, c.foreign
            ),
        ));
    }
    let link = c
        .events
        .iter()
        .filter(|e| e.kind == protocol::event::LINK)
        .map(|e| format!("{} {}", e.signal().trim_start_matches("link."), e.value))
        .collect::<Vec<_>>();
    if !link.is_empty() {
        rows.push(("link".into(), link.join(", ")));
    }
    for e in c.events.iter().filter(|e| e.kind != protocol::event::LINK) {
        rows.push((
            if e.kind == protocol::event::TRIP {
                "trip".into()
            } else {
                "degraded".into()
            },
            format!(
                "{} = {} (limit {}) at cycle {} ({:.4} s)",
                e.signal(),
                e.value,
                e.limit,
                e.cycle,
                c.t_s(e.cycle)
            ),
        ));
    }
    if let Some(closing) = c.metadata.get("recorder") {
        let text = closing
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect::<Vec<_>>()
            .join(", ");
        rows.push(("recorder".into(), text));
    }

    let mut html = String::new();
    let title = format!("shaketable run {}", get("run_id"));
    let _ = write!(
        html,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>{}</title>\n<style>\nbody {{ font-family: sans-serif; margin: 2em; max-width: 1450px; }}\n\
         table {{ border-collapse: collapse; }}\ntd, th {{ border: 1px solid #ccc; padding: 4px 8px; text-align: left; vertical-align: top; }}\n\
         img {{ max-width: 100%; border: 1px solid #ddd; margin: 0.5em 0 1.5em; }}\n\
         pre {{ background: #f6f6f6; padding: 1em; overflow-x: auto; }}\n</style>\n</head>\n<body>\n<h1>{}</h1>\n<table>\n",
        escape(&title),
        escape(&title)
    );
    for (k, v) in rows {
        let _ = writeln!(
            html,
            "<tr><th>{}</th><td>{}</td></tr>",
            escape(&k),
            escape(&v)
        );
    }
    html += "</table>\n";
    for f in figures {
        let name = f
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let _ = writeln!(
            html,
            "<h2>{}</h2>\n<img src=\"{}\" alt=\"{}\">",
            escape(heading(&name)),
            escape(&name),
            escape(&name)
        );
    }
    if let Some(j) = judged.rrs {
        html += &rrs_table(j);
    }
    if let Some(r) = judged.random {
        html += &random_table(r);
    }
    if let Some(cfg) = meta.and_then(|m| m.get("config")) {
        let _ = writeln!(html, "<h2>Configuration</h2>\n<pre>{}</pre>", escape(cfg));
    }
    html += "</body>\n</html>\n";
    html
}

/// The TRS against the RRS, point by point: the qualification's pass/fail table.
fn rrs_table(j: &crate::response_spectrum::rrs::RrsJudgement) -> String {
    use std::fmt::Write;
    let mut t = format!(
        "<h2>Required response spectrum: {}</h2>\n<p>TRS of the measured motion over the RRS \
         at {} % damping, band {:.0}–{:.0} %: {:.1}–{:.1} %.</p>\n<table>\n\
         <tr><th>frequency, Hz</th><th>RRS, g</th><th>TRS, g</th><th>TRS/RRS</th><th></th></tr>\n",
        if j.pass { "PASS" } else { "FAIL" },
        j.damping * 100.0,
        j.tolerance_low * 100.0,
        j.tolerance_high * 100.0,
        j.ratio_min * 100.0,
        j.ratio_max * 100.0
    );
    for p in &j.points {
        let _ = writeln!(
            t,
            "<tr><td>{:.3}</td><td>{:.4}</td><td>{:.4}</td><td>{:.1} %</td><td>{}</td></tr>",
            p.frequency_hz,
            p.rrs_g,
            p.trs_g,
            p.ratio * 100.0,
            if p.pass { "pass" } else { "out of band" }
        );
    }
    t + "</table>\n"
}

/// The control PSD against the target, line by line: the random test's pass/fail table.
fn random_table(r: &crate::random_psd::PsdReport) -> String {
    use std::fmt::Write;
    let mut t = format!(
        "<h2>Random vibration: {}</h2>\n<table>\n\
         <tr><td>lines within ±{} dB</td><td>{} of {} ({:.1} %; {:.0} % to pass)</td></tr>\n\
         <tr><td>lines outside the abort band ±{} dB</td><td>{}</td></tr>\n\
         <tr><td>rms</td><td>{:.4} m/s² against {:.4} m/s² ({:+.1} %; ±{:.0} % to pass)</td></tr>\n\
         <tr><td>degrees of freedom</td><td>{:.0} ({:.0} asked), lines {:.3} Hz</td></tr>\n\
         <tr><td>equalised</td><td>{}</td></tr>\n\
         <tr><td>trip</td><td>{}</td></tr>\n</table>\n<table>\n\
         <tr><th>frequency, Hz</th><th>target, (m/s²)²/Hz</th><th>control, (m/s²)²/Hz</th>\
         <th>dB</th><th></th></tr>\n",
        if r.pass { "PASS" } else { "FAIL" },
        r.tolerance_db,
        r.lines_within,
        r.lines.len(),
        100.0 * r.share_within,
        100.0 * r.pass_share,
        r.abort_db,
        r.lines_outside_abort,
        r.rms_m_s2,
        r.target_rms_m_s2,
        100.0 * r.rms_error,
        100.0 * r.rms_tolerance,
        r.dof,
        r.dof_required,
        r.resolution_hz,
        r.equalisation_s.map_or_else(
            || "never".to_owned(),
            |e| format!("{e:.2} s after the test level began")
        ),
        escape(r.trip.as_deref().unwrap_or("none"))
    );
    for l in &r.lines {
        let _ = writeln!(
            t,
            "<tr><td>{:.2}</td><td>{:.4e}</td><td>{:.4e}</td><td>{:+.2}</td><td>{}</td></tr>",
            l.frequency_hz,
            l.target_m2_s4_hz,
            l.psd_m2_s4_hz,
            l.db,
            if l.pass { "within" } else { "out of tolerance" }
        );
    }
    t + "</table>\n"
}

fn heading(file: &str) -> &'static str {
    match file {
        "estimates.png" => "Resonance estimates and truth (paper Figs. 7, 11)",
        "psd.png" => "Random vibration: the control PSD against the target and its bands",
        "tracking.png" => "Reference, measured acceleration and tracking error (Figs. 10, 14, 15)",
        "tracking_zoom.png" => "The window around the largest tracking error",
        "spectra.png" => "Power spectra of the response and of the error (Fig. 13)",
        "notches.png" => "Notch sets: centres, depths, and when each took effect",
        "drive.png" => "Valve drive and the excitation's share",
        "faults.png" => "Deadline misses and trips",
        "trs.png" => "Test response spectrum of the measured motion against the RRS",
        _ => "Figure",
    }
}
