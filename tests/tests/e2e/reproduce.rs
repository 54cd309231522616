//! `shaketable reproduce --quick`: every experiment of the paper's section 5 through the
//! real process set, recorded and drawn; every figure a valid, non-blank PNG of its size;
//! every row of REPRODUCTION.md filled; one row recomputed from its recording by the
//! official Python reader.

use std::path::Path;

use shaketable::reproduce::Reproduction;
use shaketable_tests::procs::*;
use shaketable_tests::{assert_figure_with, error_stats, pixels_of};

fn pngs(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            pngs(&p, out);
        } else if p.extension().is_some_and(|e| e == "png") {
            out.push(p);
        }
    }
}

#[test]
fn reproduce_quick_runs_every_experiment_and_fills_every_row() {
    let _machine = shared();
    let dir = scratch("reproduce");
    let out = dir.join("reproduction");
    let o = shaketable(
        &["reproduce", "--quick", "--out", out.to_str().unwrap()],
        1_800,
    );
    assert_ok(&o);

    let r: Reproduction =
        serde_json::from_str(&std::fs::read_to_string(out.join("reproduction.json")).unwrap())
            .unwrap();
    assert!(r.quick);
    // 21 of the paper's runs, the readings of eq 35 (three where the feedback reading's loop
    // is stable), the shaped notches (2 shapes × the sweep and the sine), the iterated record.
    let feedback_run = r
        .experiments
        .iter()
        .any(|(n, _)| n == "sine40-eq35-feedback-bare");
    assert_eq!(
        r.experiments.len(),
        21 + 2 + usize::from(feedback_run) + 4 + 1,
        "{:?}",
        r.experiments
    );
    // Every figure: the two Bode plots and each run's seven.
    let mut figures = Vec::new();
    pngs(&out, &mut figures);
    let (paired, figures): (Vec<_>, Vec<_>) = figures
        .into_iter()
        .partition(|f| f.starts_with(out.join("compare")));
    assert_eq!(figures.len(), 2 + 7 * r.experiments.len(), "{figures:?}");
    // The paired figures (`report A B …`): nine comparisons, three figures each and the
    // three sweeps' gain and phase, every one showing every run's colour.
    assert_eq!(paired.len(), 9 * 3 + 3, "{paired:?}");
    let md_text = std::fs::read_to_string(out.join("REPRODUCTION.md")).unwrap();
    for f in &paired {
        assert_figure_with(f, (1400, 900), true);
        let name = f.to_string_lossy();
        let runs = if ["sine", "shaped", "iterated"]
            .iter()
            .any(|s| name.contains(s))
        {
            3
        } else {
            2
        };
        // A bare loop that trips at once draws no acceleration worth a colour.
        let tripped_first = f.to_string_lossy().contains("hydraulic-sine3");
        for i in usize::from(tripped_first)..runs {
            let n = pixels_of(f, shaketable::report::compare::run_colour(i));
            assert!(n > 200, "{}: run {i}'s colour on {n} pixels", f.display());
        }
    }
    // Every paired figure REPRODUCTION.md shows is there, eleven of them.
    let shown: Vec<&str> = md_text
        .split("](compare/")
        .skip(1)
        .filter_map(|s| s.split(')').next())
        .collect();
    assert_eq!(shown.len(), 11, "{shown:?}");
    for rel in shown {
        assert!(out.join("compare").join(rel).is_file(), "{rel}");
    }
    for f in &figures {
        let size = if f.ends_with("margins.png") {
            (1200, 1300)
        } else {
            // Fig. 8's two panels for eq 35 (no feedback, so no loop gain to draw).
            (1400 - 200 * u32::from(f.ends_with("margins-eq35.png")), 900)
        };
        // A run that tripped (an unstable loop without notches) may end before a series
        // begins; its page names the trip.
        let page = f.with_file_name("index.html");
        let tripped = std::fs::read_to_string(&page).is_ok_and(|h| h.contains("<th>trip</th>"));
        assert_figure_with(f, size, !tripped);
    }
    for (name, _) in &r.experiments {
        assert!(out.join(name).join("index.html").is_file(), "{name}");
        assert!(out.join(format!("{name}.mcap")).is_file(), "{name}");
    }

    // Every row filled, in the JSON and in the table.
    let ids: Vec<&str> = r.rows.iter().map(|x| x.id.as_str()).collect();
    for want in [
        "fig7_estimates",
        "fig7_convergence_s",
        "fig7_lms_far_convergence_s",
        "table1_39hz",
        "table1_60hz",
        "table1_65hz",
        "fig8_9_peak1_drop_db",
        "fig8_9_band1_worst_db",
        "fig8_9_band2_worst_db",
        "fig12_band1_worst_db",
        "fig8_tracking_bandwidth_hz",
        "fig10_bare_max",
        "fig10_notch_max",
        "fig10_notches_apc_max",
        "fig11_convergence_s",
        "fig12_margins",
        "fig13_psd_drop_db",
        "fig14_hydraulic_bare_max",
        "fig14_hydraulic_notch_max",
        "fig14_hydraulic_max",
        "fig14_hydraulic_gentle_notch_max",
        "fig15_eq35_rms_pct",
        "fig15_eq35_iterated_rms_pct",
        "fig10_reading_third_pole_max",
        "fig10_reading_feedback_max",
        "fig10_reading_low_max",
        "fig8_9_shaped_band1_worst_db",
        "fig10_shaped_notch_max",
        "drift_worst_hz",
        "step_retrack_s",
    ] {
        assert!(ids.contains(&want), "no row {want}: {ids:?}");
    }
    for row in &r.rows {
        for (field, v) in [
            ("figure", &row.figure),
            ("result", &row.result),
            ("paper", &row.paper),
            ("ours", &row.ours),
            ("difference", &row.difference),
            ("why", &row.why),
            ("verdict", &row.verdict),
        ] {
            assert!(!v.trim().is_empty(), "row {} has no {field}", row.id);
        }
        assert!(!row.ours.contains("NaN"), "row {}: {}", row.id, row.ours);
        assert!(
            ["reproduced", "not reproduced", "not in the paper"]
                .iter()
                .any(|v| row.verdict.starts_with(v)),
            "row {}: verdict {:?}",
            row.id,
            row.verdict
        );
    }
    let md = std::fs::read_to_string(out.join("REPRODUCTION.md")).unwrap();
    // The results table: from its header to the first line that is not a row.
    let table: Vec<&str> = md
        .lines()
        .skip_while(|l| !l.starts_with("| figure"))
        .skip(2)
        .take_while(|l| l.starts_with("| "))
        .collect();
    assert!(md.contains("## Assumptions"), "{md}");
    assert_eq!(table.len(), r.rows.len(), "{md}");
    for line in table {
        let cells: Vec<&str> = line.trim_matches('|').split(" | ").collect();
        assert_eq!(cells.len(), 7, "{line}");
        assert!(cells.iter().all(|c| !c.trim().is_empty()), "{line}");
    }

    // One row recomputed independently: Fig. 10's max error, from its recording, by the
    // official Python reader.
    let row = r
        .rows
        .iter()
        .find(|x| x.id == "fig10_notches_apc_max")
        .unwrap();
    let file = out.join(row.recording.as_deref().unwrap());
    let (_, py_max) = error_stats(&file);
    eprintln!(
        "RESULT reproduce Fig. 10 row: ours {:?} m/s2, python reader {py_max} m/s2 ({})",
        row.value,
        file.display()
    );
    assert_eq!(row.value, Some(py_max));
    // The paper's method by itself (the notches alone) and the bare loop, measured through
    // the process set, against the loop's linear model, 3·|1 − T(40 Hz)|: an independent
    // account of why the paper's figures are out of the method's reach.
    for id in ["fig10_bare_max", "fig10_notch_max"] {
        let row = r.rows.iter().find(|x| x.id == id).unwrap();
        let (v, m) = (row.value.unwrap(), row.model.unwrap());
        eprintln!("RESULT reproduce {id}: measured {v:.3} m/s2, the linear model {m:.3} m/s2");
        assert!((v - m).abs() <= 0.05 * m, "{id}: measured {v}, model {m}");
    }
    assert!(py_max < 0.1, "the paper's bound: {py_max}");

    // Fig. 8 for eq 35: both curves drawn (the open loop has no loop gain: the panels are
    // the magnitude and phase of a/a_r, not empty loop-gain panels).
    let bode = out.join("margins-eq35.png");
    for colour in [(200, 40, 40), (30, 90, 200)] {
        let n = pixels_of(&bode, colour);
        assert!(n > 500, "{}: {colour:?} on {n} pixels", bode.display());
    }
    // The readings of eq 35 and the shaped notch, measured, against the linear model.
    let value = |id: &str| r.rows.iter().find(|x| x.id == id).and_then(|x| x.value);
    let model = |id: &str| r.rows.iter().find(|x| x.id == id).and_then(|x| x.model);
    for id in [
        "fig10_reading_third_pole_max",
        "fig10_reading_low_max",
        "fig10_reading_feedback_max",
        "fig10_shaped_notch_max",
    ] {
        let (Some(v), Some(m)) = (value(id), model(id)) else {
            // The feedback reading has no run where its loop is unstable; its row says so.
            assert!(id == "fig10_reading_feedback_max" && !feedback_run, "{id}");
            continue;
        };
        eprintln!("RESULT reproduce {id}: measured {v:.3} m/s2, the linear model {m:.3} m/s2");
        assert!((v - m).abs() <= 0.05 * m, "{id}: measured {v}, model {m}");
    }
    // A linear loop's error scales with the amplitude: the lower excitation gives the
    // paper's 1.8.
    let low = value("fig10_reading_low_max").unwrap();
    assert!((low - 1.8).abs() < 0.1, "lower excitation: {low}");
    // The shaped notch leaves less in the band than the fixed one; iteration leaves less
    // of El Centro than one play.
    let fixed_db = r
        .rows
        .iter()
        .find(|x| x.id == "fig8_9_band1_worst_db")
        .map(|x| x.ours.clone())
        .unwrap();
    let shaped_db = value("fig8_9_shaped_band1_worst_db").unwrap();
    eprintln!("RESULT reproduce band worst: fixed {fixed_db}; shaped {shaped_db:.1} dB");
    assert!(
        shaped_db < 6.0,
        "shaped notch: worst in band {shaped_db} dB"
    );
    let once = value("fig15_eq35_rms_pct").unwrap();
    let iterated = value("fig15_eq35_iterated_rms_pct").unwrap();
    eprintln!("RESULT reproduce El Centro rms error: once {once:.2} %, iterated {iterated:.2} %");
    assert!(
        iterated < 0.7 * once,
        "iterated {iterated} %, once {once} %"
    );
}
