//! `shaketable iterate`: time-waveform replication of El Centro through the real binary, in
//! the reference simulation and through the process set in lockstep (equal bit for bit),
//! and what it writes (command files that `run` accepts, iterate.json).

use shaketable::iterate::IterateReport;
use shaketable_tests::procs::*;

fn iterate(dir: &std::path::Path, preset: &str, mode: &str, iterations: &str) -> IterateReport {
    let out = dir.join(format!("{preset}-{mode}"));
    let json = dir.join(format!("{preset}-{mode}.json"));
    let o = shaketable(
        &[
            "iterate",
            "--preset",
            preset,
            "--elcentro",
            "0.3",
            "--iterations",
            iterations,
            "--mode",
            mode,
            "--out",
            out.to_str().unwrap(),
            "--summary-json",
            json.to_str().unwrap(),
        ],
        1800,
    );
    assert_ok(&o);
    let text = String::from_utf8_lossy(&o.stdout);
    eprintln!("RESULT iterate {preset} {mode}:\n{text}");
    let report: IterateReport =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    // The same report in the output directory.
    let again: IterateReport =
        serde_json::from_str(&std::fs::read_to_string(out.join("iterate.json")).unwrap()).unwrap();
    assert_eq!(report, again);
    report
}

#[test]
fn iterations_reduce_the_el_centro_error_and_lockstep_equals_sim() {
    let _machine = shared();
    let dir = scratch("iterate");
    for preset in ["hydraulic", "paper-eq35"] {
        let r = iterate(&dir, preset, "sim", "5");
        assert_eq!(r.iterations.len(), 6);
        assert!(r.iterations.iter().all(|i| i.trip.is_none()));
        // El Centro at 0.3 g: a peak of 0.3 g exactly before the input filter; after it a
        // little less (its 0.4 Hz high-pass: 2.93 m/s²), the rms 0.545 m/s².
        assert!(r.reference_peak_m_s2 > 2.5 && r.reference_peak_m_s2 < 3.0);
        let pct = |v: f64, of: f64| 100.0 * v / of;
        let first = &r.iterations[0].error;
        let last = &r.iterations.last().unwrap().error;
        // In the record's own band (below 25 Hz), every correction reduces the error, and
        // five take it to a tenth.
        for w in r.iterations.windows(2) {
            assert!(
                w[1].error.rms_error_in_band_m_s2 < w[0].error.rms_error_in_band_m_s2,
                "{preset}: in-band rms grew at iteration {}",
                w[1].iteration
            );
        }
        assert!(last.rms_error_in_band_m_s2 < 0.1 * first.rms_error_in_band_m_s2);
        // The goals (rms ≤ 1.5 % of the desired rms, max ≤ 5 % of its peak), broadband on
        // both presets, and in the record's band too.
        let e = (last.rms_error_m_s2, last.max_error_m_s2);
        assert!(
            pct(last.rms_error_in_band_m_s2, r.reference_rms_m_s2) <= 1.5
                && pct(last.max_error_in_band_m_s2, r.reference_peak_m_s2) <= 5.0
        );
        // The floor is the accelerometer's own noise (0.005 m/s² rms, 0.9 % of the record's
        // rms), not motion: `hydraulic`'s displacement blend keeps the LVDT's noise out of
        // the feedback (with the LVDT alone the floor was 2.3 %).
        assert!(
            pct(r.floor.rms_error_m_s2, r.reference_rms_m_s2) < 1.0,
            "{preset}: floor {:.2} %",
            pct(r.floor.rms_error_m_s2, r.reference_rms_m_s2)
        );
        assert!(
            pct(e.0, r.reference_rms_m_s2) <= 1.5 && pct(e.1, r.reference_peak_m_s2) <= 5.0,
            "{preset}: {:.2} % rms, {:.2} % max",
            pct(e.0, r.reference_rms_m_s2),
            pct(e.1, r.reference_peak_m_s2)
        );
        assert!(last.rms_error_m_s2 < 0.6 * first.rms_error_m_s2);
        // No run goes below the loop's own motion.
        assert!(last.rms_error_m_s2 > r.floor.rms_error_m_s2);
        // Every command is a file reference `run` accepts.
        for it in &r.iterations {
            assert!(std::path::Path::new(&it.command_file).exists());
            let check = shaketable(&["config", "--check", &it.config_file], 60);
            assert_ok(&check);
        }
    }
    // Through the process set in lockstep: the same numbers, bit for bit.
    let sim = iterate(&dir, "hydraulic", "sim", "1");
    let lockstep = iterate(&dir, "hydraulic", "lockstep", "1");
    assert_eq!(sim.floor, lockstep.floor);
    assert_eq!(sim.iterations.len(), lockstep.iterations.len());
    for (a, b) in sim.iterations.iter().zip(&lockstep.iterations) {
        assert_eq!(a.error, b.error, "iteration {}", a.iteration);
        assert_eq!(b.missing_cycles, 0);
    }
}

#[test]
fn a_reference_that_is_not_a_time_history_is_refused_by_name() {
    let _machine = shaketable_tests::procs::shared();
    let dir = scratch("iterate-bad");
    let o = shaketable(
        &[
            "iterate",
            "--preset",
            "hydraulic",
            "--out",
            dir.join("out").to_str().unwrap(),
        ],
        120,
    );
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("controller.reference") && err.contains("time history"),
        "{err}"
    );
    let o = shaketable(
        &[
            "iterate",
            "--preset",
            "hydraulic",
            "--elcentro",
            "0.3",
            "--gain",
            "2",
            "--out",
            dir.join("out").to_str().unwrap(),
        ],
        120,
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("iterate.gain"));
}
