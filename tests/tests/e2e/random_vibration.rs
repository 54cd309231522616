//! Closed-loop random vibration (issue #33 item 3): `kind = "random"` run through the
//! process set in lockstep into a real recording, judged by `shaketable psd` (Welch on its
//! own FFT and lines, not the controller's), drawn by `report`; and a test whose control
//! leaves its abort band stopped by the named trip `random_abort`, its recording complete.

use shaketable::random_psd::PsdReport;
use shaketable_tests::procs::*;

/// 10–200 Hz: +3 dB/oct from 10 to 20 Hz, 0.04 (m/s²)²/Hz to 150 Hz, −6 dB/oct to 200 Hz
/// (2.65 m/s² rms); 200 lines (1 Hz), 120 dof. The table moves 0.1 mm rms.
const PROFILE: &str = r#"
duration_s = 60.0
[controller.reference]
kind = "random"
lines = 200
profile = [
  { frequency_hz = 10.0, psd_m2_s4_hz = 0.02 },
  { frequency_hz = 20.0, psd_m2_s4_hz = 0.04 },
  { frequency_hz = 150.0, psd_m2_s4_hz = 0.04 },
  { frequency_hz = 200.0, db_per_octave = -6.0 },
]
"#;

fn run_random(
    dir: &std::path::Path,
    name: &str,
    toml: &str,
) -> (std::process::Output, std::path::PathBuf) {
    let cfg = dir.join(format!("{name}.toml"));
    std::fs::write(&cfg, toml).unwrap();
    let rec = dir.join(format!("{name}.mcap"));
    let (o, _) = run_to_end(
        dir,
        name,
        &cfg,
        &["--mode", "lockstep", "--out", rec.to_str().unwrap()],
    );
    (o, rec)
}

fn psd(dir: &std::path::Path, rec: &std::path::Path) -> PsdReport {
    let json = rec.with_extension("json");
    let png = rec.with_extension("png");
    let o = shaketable(
        &[
            "psd",
            rec.to_str().unwrap(),
            "--json",
            json.to_str().unwrap(),
            "--png",
            png.to_str().unwrap(),
        ],
        120,
    );
    assert_ok(&o);
    eprintln!(
        "RESULT {}:\n{}",
        dir.display(),
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let n = v["frequency_hz"].as_array().unwrap().len();
    assert_eq!(v["psd_m2_s4_hz"].as_array().unwrap().len(), n);
    assert_eq!(v["target_m2_s4_hz"].as_array().unwrap().len(), n);
    serde_json::from_value(v).unwrap()
}

#[test]
fn random_10_to_200_hz_is_equalised_on_hydraulic_and_on_eq35_with_its_notches() {
    let _machine = shared();
    let dir = scratch("random-equalised");
    // eq 35's loop falls more than 20 dB short at 200 Hz under its notches: the drive may
    // lift a line by 30 dB there.
    for (name, preset, extra) in [
        ("hydraulic", "hydraulic", ""),
        ("eq35", "paper-eq35", "max_boost_db = 30.0\n"),
    ] {
        let toml = format!("preset = \"{preset}\"\n{PROFILE}{extra}");
        let (o, rec) = run_random(&dir, name, &toml);
        assert_ok(&o);
        let r = psd(&dir, &rec);
        eprintln!(
            "RESULT random {name}: {:.1} % of {} lines within ±3 dB, rms {:+.2} %, {:.0} dof, equalised {:.1} s after the test level (identification {:.1} s)",
            100.0 * r.share_within,
            r.lines.len(),
            100.0 * r.rms_error,
            r.dof,
            r.equalisation_s.unwrap_or(f64::NAN),
            r.identification_s.unwrap_or(f64::NAN)
        );
        // The goals: ±3 dB on ≥ 95 % of the lines, rms ±10 %, ≥ 120 dof; no trip.
        assert!(r.share_within >= 0.95, "{name}: {}", r.share_within);
        assert!(r.rms_error.abs() <= 0.10, "{name}: {}", r.rms_error);
        assert!(r.dof >= 120.0, "{name}: {}", r.dof);
        assert_eq!(r.lines_outside_abort, 0, "{name}");
        assert_eq!(r.trip, None, "{name}");
        assert!(r.pass, "{name}");
        let e = r.equalisation_s.expect("equalised");
        assert!(e > 0.0 && e <= 30.0, "{name}: {e} s");
        // The lines span the band at the estimate's own resolution (1.22 Hz at 10 kHz).
        assert!((r.resolution_hz - 10_000.0 / 8192.0).abs() < 1e-9);
        assert!(r.lines.len() >= 150, "{}", r.lines.len());
    }
    // `report` carries the figure and the pass/fail table.
    let page = dir.join("report");
    let rec = dir.join("hydraulic.mcap");
    let o = shaketable(
        &[
            "report",
            rec.to_str().unwrap(),
            "--out",
            page.to_str().unwrap(),
            "--quiet",
        ],
        300,
    );
    assert_ok(&o);
    let html = std::fs::read_to_string(page.join("index.html")).unwrap();
    assert!(html.contains("psd.png") && html.contains("Random vibration: PASS"));
    assert!(html.matches("<td>within</td>").count() >= 150);
}

#[test]
fn a_random_test_outside_its_abort_band_trips_random_abort_and_records_it_whole() {
    let _machine = shared();
    let dir = scratch("random-abort");
    // An rms abort band of ±0.1 dB: the first estimate once equalised is outside it.
    let toml = format!("preset = \"hydraulic\"\n{PROFILE}rms_abort_db = 0.1\n");
    let (o, rec) = run_random(&dir, "abort", &toml);
    assert_eq!(
        o.status.code(),
        Some(2),
        "a trip: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let s = summary(&dir.join("abort.json"));
    let trip = s.trip.expect("a named trip");
    assert_eq!(trip.signal, "random_abort");
    let r = psd(&dir, &rec);
    assert_eq!(r.trip.as_deref(), Some("random_abort"));
    assert!(!r.pass);
    // The run ended on the ramp to zero after the trip, not at its configured 60 s, and
    // the recording is complete, the ramp in it.
    assert!(s.cycles < 600_000, "{} cycles", s.cycles);
    let ramp = s.pipeline.as_ref().unwrap().ramp_down_cycles;
    assert!(ramp > 0, "a ramp");
    let bytes = std::fs::read(&rec).unwrap();
    let recording = recorder::reader::read(&bytes).unwrap();
    assert!(recording.complete && recording.damage.is_none());
    let last = recording.sensors.iter().map(|x| x.cycle).max().unwrap();
    assert!(
        last >= trip.cycle + ramp,
        "{last} against {} + {ramp}",
        trip.cycle
    );
    eprintln!(
        "RESULT random abort: {} at {:.2} s, ramp {ramp} cycles, the recording complete to cycle {last}",
        trip.signal,
        trip.cycle as f64 / 10_000.0
    );
}
