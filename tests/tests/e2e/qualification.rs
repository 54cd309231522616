//! Seismic qualification programs (issue #33): a required response spectrum (RRS) met by
//! the table's measured motion. `kind = "rrs"` synthesises a spectrum-compatible motion,
//! `shaketable iterate` replicates it on `hydraulic` (in the reference simulation, which
//! lockstep equals bit for bit: `iterate::`), and the TRS of the measured motion is judged against the RRS on every ⅙-octave point;
//! the last command is then played by `shaketable run` through the process set in lockstep
//! into a real recording, and
//! `shaketable spectrum` judges that file the same way.

use shaketable::iterate::IterateReport;
use shaketable_tests::procs::*;

/// A broadband RRS at 5 %: a 1.3–8.3 Hz plateau of 0.5 g, down to a ZPA of 0.2 g at 33 Hz
/// (IEEE 693's plateau/ZPA of 2.5), over 1–50 Hz; 20 s of strong motion (the defaults).
/// Scaled to `hydraulic`'s limits: its synthesis peaks at 2.3 m/s² and, through eq 1's
/// input filter, moves the table a few millimetres (stroke limit 90 mm).
const RRS: &str = r#"preset = "hydraulic"
[controller.reference]
kind = "rrs"
points = [[1.0, 0.3], [1.3, 0.5], [8.3, 0.5], [33.0, 0.2], [50.0, 0.2]]
"#;

#[test]
fn an_rrs_is_met_on_hydraulic_after_iteration() {
    let _machine = shared();
    let dir = scratch("qualification-rrs");
    let cfg = dir.join("rrs.toml");
    std::fs::write(&cfg, RRS).unwrap();
    let out = dir.join("iterate");
    let o = shaketable(
        &[
            "iterate",
            "--config",
            cfg.to_str().unwrap(),
            "--iterations",
            "2",
            "--mode",
            "sim",
            "--out",
            out.to_str().unwrap(),
        ],
        1800,
    );
    assert_ok(&o);
    eprintln!(
        "RESULT rrs iterate:\n{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let r: IterateReport =
        serde_json::from_str(&std::fs::read_to_string(out.join("iterate.json")).unwrap()).unwrap();
    assert_eq!(r.iterations.len(), 3);
    for it in &r.iterations {
        assert!(it.trip.is_none(), "iteration {} tripped", it.iteration);
        let trs = it.trs.as_ref().expect("an rrs reference is judged");
        assert_eq!((trs.tolerance_low, trs.tolerance_high), (0.9, 1.3));
        assert_eq!(trs.points.len(), 34, "1 to 45 Hz in sixths of an octave");
    }
    let last = r.iterations.last().unwrap().trs.as_ref().unwrap();
    // The goal: 90 % ≤ TRS/RRS ≤ 130 % on every ⅙-octave point from 1.3 to 33 Hz.
    let judged: Vec<_> = last
        .points
        .iter()
        .filter(|p| (1.3..=33.0).contains(&p.frequency_hz))
        .collect();
    assert_eq!(judged.len(), 28, "2^(3/6) to 2^(30/6) Hz");
    for p in &judged {
        eprintln!(
            "RESULT rrs {:.3} Hz: RRS {:.4} g, TRS {:.4} g, {:.1} %",
            p.frequency_hz,
            p.rrs_g,
            p.trs_g,
            100.0 * p.ratio
        );
        assert!((0.9..=1.3).contains(&p.ratio), "{p:?}");
    }
    assert!(last.pass, "{last:?}");
    // Iteration brings the waveform closer: the error falls.
    let e = |i: usize| r.iterations[i].error.rms_error_in_band_m_s2;
    assert!(e(2) < e(0), "{} -> {}", e(0), e(2));
    let png = r.trs_figure.as_ref().expect("trs.png");
    assert!(std::fs::read(png).unwrap().starts_with(b"\x89PNG"));

    // The last command played by `run` into a recording, judged by `spectrum`.
    let rec = dir.join("last.mcap");
    let played = &r.iterations.last().unwrap().config_file;
    let o = shaketable(
        &[
            "run",
            "--config",
            played,
            "--mode",
            "lockstep",
            "--out",
            rec.to_str().unwrap(),
        ],
        600,
    );
    assert_ok(&o);
    let json = dir.join("spectrum.json");
    let o = shaketable(
        &[
            "spectrum",
            rec.to_str().unwrap(),
            "--json",
            json.to_str().unwrap(),
        ],
        120,
    );
    assert_ok(&o);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    // The played configuration is the RRS with the iterated command: judged again.
    let again: shaketable::response_spectrum::rrs::RrsJudgement =
        serde_json::from_value(v["rrs"].clone()).expect("the recording's RRS judgement");
    assert!(again.pass, "{again:?}");
    let f: Vec<f64> = serde_json::from_value(v["frequency_hz"].clone()).unwrap();
    let psa: Vec<f64> = serde_json::from_value(v["pseudo_acceleration_g"].clone()).unwrap();
    // `report` draws it and carries the pass/fail table.
    let page_dir = dir.join("report");
    let o = shaketable(
        &[
            "report",
            rec.to_str().unwrap(),
            "--out",
            page_dir.to_str().unwrap(),
            "--quiet",
        ],
        300,
    );
    assert_ok(&o);
    let page = std::fs::read_to_string(page_dir.join("index.html")).unwrap();
    assert!(page.contains("trs.png") && page.contains("Required response spectrum: PASS"));
    assert_eq!(page.matches("<td>pass</td>").count(), again.points.len());
    assert!(
        std::fs::read(page_dir.join("trs.png"))
            .unwrap()
            .starts_with(b"\x89PNG")
    );
    // The recording's TRS (the whole run, identification included) is the iteration's.
    for (a, b) in again.points.iter().zip(&last.points) {
        assert!(
            (a.trs_g / b.trs_g - 1.0).abs() < 0.03,
            "{a:?} against {b:?}"
        );
    }
    for p in &judged {
        let Some(i) = f
            .iter()
            .position(|x| (x / p.frequency_hz - 1.0).abs() < 1e-9)
        else {
            continue;
        };
        assert!(
            (psa[i] / p.trs_g - 1.0).abs() < 0.03,
            "{} Hz: recording {} g, iterate {} g",
            p.frequency_hz,
            psa[i],
            p.trs_g
        );
    }
}
