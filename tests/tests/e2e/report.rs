//! `shaketable report`: a real lockstep recording of the process set drawn by the real CLI;
//! every figure a valid PNG of the stated size and not blank; the page names them all; the
//! tracking error it reports equals the run's summary and the official Python reader's
//! recomputation; a truncated copy still draws what it holds.

use std::path::{Path, PathBuf};

use runtime::Mode;
use shaketable::config::RunConfig;
use shaketable::report::collect::MAX_BUCKETS;
use shaketable_tests::procs::*;
use shaketable_tests::{assert_figure, error_stats};

const FIGURES: [&str; 7] = [
    "estimates.png",
    "tracking.png",
    "tracking_zoom.png",
    "spectra.png",
    "notches.png",
    "drive.png",
    "faults.png",
];

/// The default bench (40 Hz sine after identification), 4 s in lockstep, recorded.
fn record(dir: &Path, name: &str) -> (PathBuf, PathBuf) {
    let mut cfg = RunConfig {
        duration_s: 4.0,
        report_after_s: 3.0,
        ..RunConfig::default()
    };
    cfg.pipeline.mode = Mode::Lockstep;
    polite(&mut cfg);
    let config = write_config(dir, &cfg);
    let mcap = dir.join("run.mcap");
    let (out, json) = run_to_end(dir, name, &config, &["--out", mcap.to_str().unwrap()]);
    assert_ok(&out);
    (mcap, json)
}

fn check_figures(out: &Path) {
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    for name in FIGURES {
        assert_figure(&out.join(name), (1400, 900));
        assert!(
            html.contains(&format!("src=\"{name}\"")),
            "{name} not on the page"
        );
    }
}

fn report(file: &Path, out: &Path) -> String {
    let o = shaketable(
        &[
            "report",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ],
        300,
    );
    assert_ok(&o);
    std::fs::read_to_string(out.join("index.html")).unwrap()
}

#[test]
fn report_draws_a_real_recording_and_its_numbers_are_the_runs() {
    let _machine = shared();
    let dir = scratch("report");
    let (mcap, json) = record(&dir, "report");
    let out = dir.join("report");
    let html = report(&mcap, &out);
    check_figures(&out);
    assert!(html.contains("<td>complete</td>"), "{html}");

    // The tracking error the report computes, three ways: the run's summary, the report's
    // own pass, and the official Python reader over the same file.
    let s = summary(&json);
    let c = shaketable::report::collect(&mcap, |_, _| {}).unwrap();
    let (rms, max) = c.error_stats().unwrap();
    let (py_rms, py_max) = error_stats(&mcap);
    eprintln!(
        "RESULT report tracking error: summary rms {:.6} max {:.6}; report rms {rms:.6} max {max:.6}; \
         python rms {py_rms:.6} max {py_max:.6} m/s2",
        s.tracking_error_rms_m_s2, s.tracking_error_max_m_s2
    );
    assert!((rms - py_rms).abs() <= 1e-12 * py_rms, "{rms} vs {py_rms}");
    assert_eq!(max, py_max);
    assert!(
        (rms - s.tracking_error_rms_m_s2).abs() <= 1e-9 * rms,
        "{rms} vs {s:?}"
    );
    assert_eq!(max, s.tracking_error_max_m_s2);
    // The page shows them.
    assert!(html.contains(&format!("rms {rms:.5} m/s²")), "{html}");
    // Bounded memory: the envelopes hold at most MAX_BUCKETS buckets whatever the length.
    assert!(c.error.buckets().count() <= MAX_BUCKETS);
    assert_eq!(c.counts["drive"], s.cycles);
}

#[test]
fn report_on_a_truncated_recording_draws_what_it_holds() {
    let _machine = shared();
    let dir = scratch("report-truncated");
    let (mcap, json) = record(&dir, "report-truncated");
    let s = summary(&json);
    let bytes = std::fs::read(&mcap).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
    let out = dir.join("report-cut");
    let html = report(&cut, &out);
    check_figures(&out);
    assert!(
        html.contains("truncated") || html.contains("damaged"),
        "{html}"
    );
    let c = shaketable::report::collect(&cut, |_, _| {}).unwrap();
    let (_, last) = c.cycles.unwrap();
    eprintln!(
        "RESULT report truncated at 60 %: cycles up to {last} of {}, state {}",
        s.cycles,
        if c.complete { "complete" } else { "truncated" }
    );
    assert!(!c.complete);
    assert!(last > s.cycles / 4 && last < s.cycles, "{last}");
    // Not an MCAP file: a clear error naming it, no figures.
    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"not a recording").unwrap();
    let o = shaketable(
        &[
            "report",
            junk.to_str().unwrap(),
            "--out",
            dir.join("j").to_str().unwrap(),
        ],
        60,
    );
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("junk.mcap") && err.contains("not an MCAP file"),
        "{err}"
    );
}
