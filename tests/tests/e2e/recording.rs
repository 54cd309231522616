//! Recordings: a real run's MCAP file read back by the official Python `mcap` library and
//! its ROS 2 decoder (provisioned on first use in `target/py-venv`), `info`, `replay --verify`, and
//! damaged files.

use std::path::{Path, PathBuf};

use runtime::Mode;
use shaketable::config::RunConfig;
use shaketable_tests::procs::*;
use shaketable_tests::python::python;

/// A lockstep run of `cycles` with a recording; (file, summary JSON).
fn record(test: &str, cycles: u64) -> (PathBuf, PathBuf) {
    let dir = scratch(test);
    let mut cfg = RunConfig::default();
    cfg.duration_s = cycles as f64 / cfg.rate_hz;
    cfg.pipeline.mode = Mode::Lockstep;
    polite(&mut cfg);
    let config = write_config(&dir, &cfg);
    let (mcap, json) = (dir.join("run.mcap"), dir.join("summary.json"));
    let id = run_id(test);
    let out = shaketable(
        &[
            "run",
            "--config",
            config.to_str().unwrap(),
            "--run-id",
            &id,
            "--out",
            mcap.to_str().unwrap(),
            "--summary-json",
            json.to_str().unwrap(),
        ],
        600,
    );
    assert_ok(&out);
    (mcap, json)
}

#[test]
fn the_official_reader_decodes_every_message_and_finds_the_runs_figures() {
    let _machine = shared();
    let (mcap, json) = record("python", 30_000);
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("python/read_recording.py");
    let out = std::process::Command::new(python())
        .arg(&script)
        .arg(&mcap)
        .arg(&json)
        .output()
        .expect("run python");
    let stdout = String::from_utf8_lossy(&out.stdout);
    eprintln!("RESULT python mcap reader: {stdout}");
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("\"/sensor\": 30001"), "{stdout}");
    let s = summary(&json);
    let bytes = std::fs::metadata(&mcap).unwrap().len();
    eprintln!(
        "RESULT recording: {bytes} bytes for {} cycles = {:.1} bytes/cycle (zstd, lockstep: status every cycle)",
        s.cycles,
        bytes as f64 / s.cycles as f64
    );
}

#[test]
fn the_contracts_ros2_package_decodes_a_real_recording_as_the_official_reader_does() {
    let _machine = shared();
    let (mcap, _) = record("ros2_package", 5_000);
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = std::process::Command::new(python())
        .arg(root.join("python/decode_with_package.py"))
        .arg(&mcap)
        .arg(root.join("../contract/shaketable_msgs/msg"))
        .output()
        .expect("run python");
    let stdout = String::from_utf8_lossy(&out.stdout);
    eprintln!("RESULT rosbags with contract/shaketable_msgs: {stdout}");
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let counts: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(counts["/sensor"], serde_json::json!(5_001), "{counts}");
    for topic in ["/drive", "/notch", "/truth", "/status"] {
        assert!(counts[topic].as_u64().unwrap_or(0) > 0, "{topic}: {counts}");
    }
}

#[test]
fn info_and_verify_on_a_lockstep_recording_and_a_tampered_copy() {
    let _machine = shared();
    let (mcap, _) = record("verify", 20_000);
    let out = shaketable(&["info", mcap.to_str().unwrap()], 120);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(
        text.contains("complete") && text.contains("/sensor") && text.contains("20001"),
        "{text}"
    );
    let out = shaketable(&["replay", mcap.to_str().unwrap(), "--verify"], 300);
    assert_ok(&out);
    assert!(String::from_utf8_lossy(&out.stdout).contains("20000 cycles"));

    // Lockstep's detector lead: a set from cycle k takes effect at k + the lead, and the
    // plans alike.
    let r = recorder::reader::read(&std::fs::read(&mcap).unwrap()).unwrap();
    let lead = u64::from(runtime::config::LOCKSTEP_DETECTOR_LEAD_CYCLES);
    let sets: Vec<_> = r
        .notches
        .iter()
        .filter(|c| c.publish_ns > 0 && c.cycle > 0)
        .collect();
    assert!(!sets.is_empty(), "no notch set in 2 s of the default bench");
    for c in sets {
        assert_eq!(c.set.effective_cycle, c.cycle + lead, "{c:?}");
    }
    for c in r.excitations.iter().filter(|c| c.cycle > 0) {
        assert_eq!(c.plan.effective_cycle, c.cycle + lead, "{c:?}");
    }

    // `/status` says how much of the last second measured each mode: both while the tones
    // run (to 1.5 s); after them the 66 Hz mode nothing (no band probe by default, and the
    // sine's probe follows the mode nearest its 40 Hz).
    let first = r.statuses.iter().find(|s| s.count == 2).unwrap();
    assert_eq!(first.confidence[..2], [1.0, 1.0], "{first:?}");
    let last = r.statuses.iter().rfind(|s| s.next_cycle >= 17_000).unwrap();
    assert_eq!(last.confidence[1], 0.0, "{last:?}");

    // The controller and detector re-run on the recorded inputs agree with the whole
    // re-simulation.
    let out = shaketable(
        &[
            "replay",
            "verify",
            mcap.to_str().unwrap(),
            "--recorded-inputs",
        ],
        300,
    );
    assert_ok(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("20000 cycles, every drive equal")
            && text.contains("0 cycles it stepped through"),
        "{text}"
    );

    // The same file with the drive of cycle 12 345 changed by one ulp.
    let tampered = rewrite(
        &mcap,
        "tampered.mcap",
        |d| {
            if d.cycle == 12_345 {
                d.drive = f64::from_bits(d.drive.to_bits() + 1);
            }
        },
        |_| {},
    );
    let out = shaketable(&["replay", tampered.to_str().unwrap(), "--verify"], 300);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("first difference at cycle 12345"), "{err}");
}

/// A copy of a recording (its sensors, drives, notch sets, plans and statuses) with `edit`
/// applied to every drive and `edit_sensor` to every sensor sample.
fn rewrite(
    mcap: &Path,
    name: &str,
    mut edit: impl FnMut(&mut protocol::Drive),
    mut edit_sensor: impl FnMut(&mut protocol::Sensor),
) -> PathBuf {
    let r = recorder::reader::read(&std::fs::read(mcap).unwrap()).unwrap();
    let path = mcap.with_file_name(name);
    let mut w =
        recorder::writer::RecordingWriter::create(&path, &r.metadata["shaketable"]).unwrap();
    for s in &r.sensors {
        let mut s = *s;
        edit_sensor(&mut s);
        w.write(s.publish_ns, &s).unwrap();
    }
    for d in &r.drives {
        let mut d = *d;
        edit(&mut d);
        w.write(d.publish_ns, &d).unwrap();
    }
    for c in &r.notches {
        w.write(c.publish_ns, c).unwrap();
    }
    for c in &r.excitations {
        w.write(c.publish_ns, &**c).unwrap();
    }
    for c in &r.statuses {
        w.write(c.publish_ns, c).unwrap();
    }
    w.finish("recorder", &Default::default()).unwrap();
    path
}

#[test]
fn a_realtime_recording_verifies_by_rerunning_its_controller_and_detector() {
    let _machine = shared();
    let dir = scratch("verify-rt");
    let mut cfg = RunConfig {
        duration_s: 2.0,
        ..RunConfig::default()
    };
    cfg.pipeline.mode = Mode::Realtime;
    polite(&mut cfg);
    let config = write_config(&dir, &cfg);
    let mcap = dir.join("rt.mcap");
    let id = run_id("verify-rt");
    let out = shaketable(
        &[
            "run",
            "--config",
            config.to_str().unwrap(),
            "--run-id",
            &id,
            "--out",
            mcap.to_str().unwrap(),
            "--max-miss-ratio",
            "1",
        ],
        300,
    );
    assert_ok(&out);
    let out = shaketable(&["replay", "verify", mcap.to_str().unwrap()], 300);
    assert_ok(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    eprintln!("RESULT real-time verify: {text}");
    // Every drive the controller computed, and the detector on all 20 000 taps.
    let r = recorder::reader::read(&std::fs::read(&mcap).unwrap()).unwrap();
    let drives = r.drives.iter().filter(|d| d.flags & 1 == 0).count();
    assert!(
        text.contains(&format!("{drives} cycles, every drive equal bit for bit")),
        "{drives} drives: {text}"
    );
    assert!(
        text.contains("the detector re-run on 20000 cycles"),
        "{text}"
    );
    assert!(r.notches.len() >= 2, "{} notch sets", r.notches.len());

    // One drive changed by one ulp, in the middle of the run.
    let k = r.drives[drives / 2].cycle;
    let tampered = rewrite(
        &mcap,
        "tampered.mcap",
        |d| {
            if d.cycle == k {
                d.drive = f64::from_bits(d.drive.to_bits() + 1);
            }
        },
        |_| {},
    );
    let out = shaketable(&["replay", "verify", tampered.to_str().unwrap()], 300);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains(&format!("first difference at cycle {k}: recorded drive")),
        "{err}"
    );
    // The applied drive the samples carry scaled by 1 + 1e-6: the detector's input alone
    // (the controller never reads it), so every drive still verifies and its sets do not.
    let tampered = rewrite(
        &mcap,
        "tampered-applied.mcap",
        |_| {},
        |s| s.applied_drive *= 1.0 + 1e-6,
    );
    let out = shaketable(&["replay", "verify", tampered.to_str().unwrap()], 300);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("detector: notch set") && err.contains("differs"),
        "{err}"
    );
}

#[test]
fn damaged_files_give_their_readable_prefix_or_a_clear_error_never_a_panic() {
    let _machine = shared();
    let (mcap, _) = record("damage", 10_000);
    let bytes = std::fs::read(&mcap).unwrap();
    assert!(matches!(
        recorder::reader::read(&[]),
        Err(recorder::reader::ReadError::Empty)
    ));
    assert!(matches!(
        recorder::reader::read(b"not an mcap file at all"),
        Err(recorder::reader::ReadError::NotMcap)
    ));
    let whole = recorder::reader::read(&bytes).unwrap();
    assert!(whole.complete && whole.damage.is_none());
    assert_eq!(whole.sensors.len(), 10_001);
    // Every truncation point on a 997-byte grid: a prefix, never more than the whole.
    let mut last = 0;
    let mut cuts = 0;
    for cut in (8..bytes.len()).step_by(997) {
        let r = recorder::reader::read(&bytes[..cut]).unwrap();
        assert!(!r.complete);
        assert!(r.sensors.len() <= whole.sensors.len());
        assert!(
            r.sensors.len() >= last,
            "a longer prefix gave fewer messages"
        );
        last = r.sensors.len();
        for (a, b) in r.sensors.iter().zip(&whole.sensors) {
            assert_eq!(a, b);
        }
        cuts += 1;
    }
    // Deterministic byte corruption (xorshift positions and values): CRC or parse errors,
    // never a panic; what is returned is a prefix of the real stream.
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    for _ in 0..400 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let mut b = bytes.clone();
        let pos = 8 + (x as usize % (b.len() - 8));
        b[pos] ^= (x >> 32) as u8 | 1;
        let r = recorder::reader::read(&b).unwrap();
        assert!(r.sensors.len() <= whole.sensors.len() + 1);
    }
    eprintln!("RESULT damaged files: {cuts} truncations and 400 byte flips read without a panic");
}

#[test]
fn a_realtime_recording_republished_drives_a_live_controller_and_detector() {
    // Real time twice (the recording, then the live controller answering the republished
    // samples, whose misses are judged): the machine to itself. Shared, it failed beside
    // the sweep tests' long simulations (>= 400 of 4 000 unanswered).
    let _machine = exclusive();
    let dir = scratch("republish");
    let mut cfg = shaketable_tests::identification("paper-eq35", 2.0);
    cfg.rate_hz = 2_000.0;
    cfg.pipeline.mode = Mode::Realtime;
    polite(&mut cfg);
    let config = write_config(&dir, &cfg);
    let mcap = dir.join("rt.mcap");
    let id = run_id("republish");
    let out = shaketable(
        &[
            "run",
            "--config",
            config.to_str().unwrap(),
            "--run-id",
            &id,
            "--out",
            mcap.to_str().unwrap(),
            "--max-miss-ratio",
            "1",
        ],
        300,
    );
    assert_ok(&out);
    let recorded = recorder::reader::read(&std::fs::read(&mcap).unwrap()).unwrap();
    let n = recorded.sensors.iter().filter(|s| s.flags & 1 == 0).count() as u64;
    assert_eq!(n, 4_000, "a real-time recording at 2 kHz for 2 s");
    let json = dir.join("replay.json");
    let out = shaketable(
        &[
            "replay",
            mcap.to_str().unwrap(),
            "--republish",
            "--speed",
            "1",
            "--summary-json",
            json.to_str().unwrap(),
        ],
        300,
    );
    assert_ok(&out);
    let s = summary(&json);
    // Every recorded sample went out and the live controller answered most of them in
    // time. At twice the speed (4 kHz) a CI run missed 601 of 4 000 at a wake-up p99 of
    // ~1 ms; at the recorded 2 kHz the deadline is 400 µs. A controller that did not
    // answer would miss them all.
    assert_eq!(s.cycles, n);
    assert!(
        s.deadline_misses < n / 4,
        "{} of {n} unanswered",
        s.deadline_misses
    );
    assert!(s.pipeline.unwrap().notch_sets_published >= 1);
}
