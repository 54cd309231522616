//! Injected faults through the real process set: broken sensors (`[[plant.faults]]`), a
//! detector that publishes bad coefficient sets (`[[detector.faults]]`), a controller
//! stopped by SIGSTOP, malformed configurations. Each must end tripped and named, or
//! rejected and named, with the valve brought to zero and nothing left behind.

use plant_sim::faults::{FaultChannel, FaultKind, SensorFault};
use runtime::Mode;
use shaketable::config::RunConfig;
use shaketable_tests::procs::*;

/// `shaketable run` of `cfg` in `dir`: (exit code, stderr, summary if written).
fn launch(
    dir: &std::path::Path,
    name: &str,
    cfg: &RunConfig,
    extra: &[&str],
) -> (Option<i32>, String, Option<shaketable::summary::Summary>) {
    let config = dir.join(format!("{name}.toml"));
    std::fs::write(&config, cfg.to_toml()).unwrap();
    let (out, json) = run_to_end(dir, name, &config, extra);
    let s = json.exists().then(|| summary(&json));
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        s,
    )
}

/// `shaketable sim` of `cfg`: its summary.
fn sim(dir: &std::path::Path, name: &str, cfg: &RunConfig) -> shaketable::summary::Summary {
    let config = dir.join(format!("{name}-sim.toml"));
    std::fs::write(&config, cfg.to_toml()).unwrap();
    let json = dir.join(format!("{name}-sim.json"));
    let out = shaketable(
        &[
            "sim",
            "--config",
            config.to_str().unwrap(),
            "--summary-json",
            json.to_str().unwrap(),
        ],
        600,
    );
    assert_ok(&out);
    summary(&json)
}

fn lockstep(duration_s: f64) -> RunConfig {
    let mut cfg = RunConfig {
        duration_s,
        ..RunConfig::default()
    };
    cfg.pipeline.mode = Mode::Lockstep;
    cfg.pipeline.record = false;
    polite(&mut cfg);
    cfg
}

#[test]
fn each_sensor_fault_trips_named_and_lockstep_equals_sim() {
    let _machine = shared();
    let dir = scratch("sensor-faults");
    let at_s = 0.5;
    let k = (at_s * 10_000.0) as u64;
    // (channel, kind, spike value, the signal that must trip, its cycle)
    let cases = [
        (
            FaultChannel::Acceleration,
            FaultKind::Nan,
            0.0,
            "acceleration_m_s2",
            k,
        ),
        (
            FaultChannel::Acceleration,
            FaultKind::Inf,
            0.0,
            "acceleration_m_s2",
            k,
        ),
        (
            FaultChannel::Acceleration,
            FaultKind::NegInf,
            0.0,
            "acceleration_m_s2",
            k,
        ),
        (
            FaultChannel::Displacement,
            FaultKind::Nan,
            0.0,
            "displacement_m",
            k,
        ),
        (
            FaultChannel::Velocity,
            FaultKind::Inf,
            0.0,
            "velocity_m_s",
            k,
        ),
        (
            FaultChannel::Acceleration,
            FaultKind::Spike,
            100.0,
            "acceleration_m_s2",
            k,
        ),
        // Held from cycle k: unchanged for frozen_sensor_s (0.05 s = 500 cycles) after it.
        (
            FaultChannel::Acceleration,
            FaultKind::Stuck,
            0.0,
            "frozen_sensor",
            k + 500,
        ),
    ];
    for (i, (channel, kind, value, signal, cycle)) in cases.into_iter().enumerate() {
        let mut cfg = lockstep(1.0);
        cfg.plant.faults = vec![SensorFault {
            channel,
            kind,
            at_s,
            duration_s: if kind == FaultKind::Spike { 1e-4 } else { 0.0 },
            value,
        }];
        let name = format!("sensor-fault-{i}");
        let (code, err, s) = launch(&dir, &name, &cfg, &[]);
        assert_eq!(code, Some(2), "{channel:?} {kind:?}: exit code; {err}");
        let s = s.expect("summary");
        let trip = s.trip.clone().expect("a trip");
        eprintln!("RESULT sensor fault {channel:?} {kind:?} at {at_s} s: trip {trip}");
        assert_eq!(
            (trip.signal.as_str(), trip.cycle),
            (signal, cycle),
            "{channel:?} {kind:?}"
        );
        assert!(err.contains(signal), "the log names the trip: {err}");
        // The run ended on the ramp to zero, not at its configured length.
        assert!(s.cycles < cfg.cycles(), "{} cycles", s.cycles);
        let ramp = s.pipeline.as_ref().unwrap().ramp_down_cycles;
        assert!(
            ramp <= (cfg.pipeline.ramp_down_s * cfg.rate_hz) as u64 + 1,
            "{ramp}"
        );
        // The same guard in the reference simulation: the same trip, the same drives.
        let reference = sim(&dir, &name, &cfg);
        assert_eq!(reference.trip, s.trip);
        assert_eq!(reference.drive_digest, s.drive_digest);
    }
}

#[test]
fn bad_sets_from_the_detector_are_rejected_named_and_change_nothing() {
    use detector::faults::{SetFault, SetFaultKind};
    let _machine = shared();
    let dir = scratch("set-faults");
    let clean = lockstep(2.0);
    let mut faulty = clean.clone();
    faulty.detector.faults = [
        SetFaultKind::Nan,
        SetFaultKind::Unstable,
        SetFaultKind::OutOfBand,
        SetFaultKind::TooManySections,
    ]
    .iter()
    .enumerate()
    .map(|(i, kind)| SetFault {
        at_s: 0.3 + 0.1 * i as f64,
        kind: *kind,
    })
    .collect();
    let (code, err, s) = launch(&dir, "set-faults", &faulty, &[]);
    assert_eq!(code, Some(0), "{err}");
    let s = s.unwrap();
    let (_, _, c) = launch(&dir, "set-clean", &clean, &[]);
    let c = c.unwrap();
    eprintln!(
        "RESULT bad detector sets: rejected {} {:?}; applied {} (clean run {})",
        s.notch_sets_rejected, s.notch_rejections, s.notch_sets_applied, c.notch_sets_applied
    );
    let r = &s.notch_rejections;
    assert_eq!(
        (r.not_finite, r.unstable, r.out_of_band, r.too_many_sections),
        (1, 1, 1, 1)
    );
    assert_eq!(s.notch_sets_rejected, 4);
    assert!(err.contains("refused notch sets"), "{err}");
    // The last good set stayed each time: the run is the clean run, drive for drive.
    assert_eq!(s.trip, None);
    assert_eq!(s.notch_sets_applied, c.notch_sets_applied);
    assert_eq!(s.drive_digest, c.drive_digest);
    assert_eq!(c.notch_sets_rejected, 0);
}

#[test]
fn a_controller_stopped_for_50_ms_is_held_then_ramped_and_the_run_goes_on() {
    let _machine = exclusive();
    let dir = scratch("sigstop");
    let mut cfg = shaketable_tests::identification("paper-eq35", 4.0);
    cfg.rate_hz = 2_000.0;
    cfg.pipeline.record = true;
    polite(&mut cfg);
    // Hold 10 ms (20 cycles), then ramp; drive_stale only after 0.5 s.
    cfg.pipeline.max_consecutive_misses = 20;
    cfg.safety.drive_stale_s = 0.5;
    let config = write_config(&dir, &cfg);
    let id = run_id("sigstop");
    let mcap = dir.join("run.mcap");
    let json = dir.join("run.json");
    let child = spawn_run(
        &config,
        &id,
        &[
            "--out",
            mcap.to_str().unwrap(),
            "--summary-json",
            json.to_str().unwrap(),
            // The stop itself is 100 misses of 8 000 (1.25 %); a shared CI machine adds
            // its own (429 in one CI run; 3 399 in a fresh-clone run on this VM at a
            // wake-up p99 of 1 ms): the test judges the hold and the ramp from the
            // recording, not the machine.
            "--max-miss-ratio",
            "1",
        ],
    );
    let pid = wait_for_process("controller", &id, 60);
    std::thread::sleep(std::time::Duration::from_millis(1500));
    kill(pid, libc::SIGSTOP);
    std::thread::sleep(std::time::Duration::from_millis(50));
    kill(pid, libc::SIGCONT);
    let out = wait_output(child, 120);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let s = summary(&json);
    assert_eq!(s.trip, None);
    let r = recorder::reader::read(&std::fs::read(&mcap).unwrap()).unwrap();
    let sensors: Vec<_> = r
        .sensors
        .iter()
        .filter(|s| s.flags & protocol::flags::STOP == 0)
        .collect();
    // No NaN anywhere in what was recorded.
    for s in &sensors {
        let v = [
            s.displacement_m,
            s.velocity_m_s,
            s.acceleration_m_s2,
            s.applied_drive,
        ];
        assert!(v.iter().all(|x| x.is_finite()), "{s:?}");
    }
    for d in &r.drives {
        assert!(
            d.drive.is_finite() && d.tracking_error_m_s2.is_finite(),
            "{d:?}"
        );
    }
    // Sensor(k + 1) carries the misses up to k and the drive applied over k: find the
    // longest run of misses (the stop).
    let missed = |i: usize| sensors[i + 1].deadline_misses == sensors[i].deadline_misses + 1;
    let (mut best, mut start, mut i) = ((0, 0), 0, 0);
    while i + 1 < sensors.len() {
        if missed(i) {
            if i == 0 || !missed(i - 1) {
                start = i;
            }
            if i + 1 - start > best.1 - best.0 {
                best = (start, i + 1);
            }
        }
        i += 1;
    }
    let (j0, j1) = best;
    let len = j1 - j0;
    eprintln!(
        "RESULT SIGSTOP 50 ms of the controller at 2 kHz: {len} consecutive misses, {} in the run",
        s.deadline_misses
    );
    // 50 ms is 100 cycles; the stop and the wake-up take at least that.
    assert!((90..1000).contains(&len), "{len}");
    assert!(s.deadline_misses >= len as u64);
    let held = sensors[j0].applied_drive;
    // The ramp: a raised cosine from the held value to zero over ramp_down_s (100 cycles).
    let ramp_cycles = (cfg.pipeline.ramp_down_s * cfg.rate_hz).round();
    for (n, j) in (j0..j1).enumerate() {
        let applied = sensors[j + 1].applied_drive;
        let want = if n < 20 {
            held
        } else {
            let m = (n - 19) as f64;
            if m >= ramp_cycles {
                0.0
            } else {
                held * 0.5 * (1.0 + (std::f64::consts::PI * m / ramp_cycles).cos())
            }
        };
        assert!(
            (applied - want).abs() < 1e-12,
            "miss {n}: applied {applied}, expected {want} (held {held})"
        );
    }
    // And after SIGCONT the controller's drives are applied again.
    let after = &sensors[j1 + 1..];
    assert!(
        after
            .windows(2)
            .any(|w| w[1].deadline_misses == w[0].deadline_misses),
        "no drive arrived after SIGCONT"
    );
}

#[test]
fn a_malformed_config_names_the_key_and_leaves_nothing_behind() {
    let _machine = exclusive();
    let dir = scratch("bad-config");
    let shm = || {
        let mut v = Vec::new();
        for root in ["/dev/shm", "/tmp/iceoryx2"] {
            let mut stack = vec![std::path::PathBuf::from(root)];
            while let Some(p) = stack.pop() {
                if let Ok(rd) = std::fs::read_dir(&p) {
                    for e in rd.flatten() {
                        stack.push(e.path());
                        v.push(e.path());
                    }
                }
            }
        }
        v.sort();
        v
    };
    let before = shm();
    let cases: [(&str, &str); 6] = [
        ("[safety]\nerror_window_s = -1.0\n", "safety.error_window_s"),
        ("[plant]\nmodle = \"hydraulic\"\n", "modle"),
        ("[controller.tvc]\nkdr = nan\n", "controller.tvc.kdr"),
        (
            "[controller.reference]\nkind = \"file\"\npath = \"/nonexistent/record.txt\"\ndt_s = 0.01\n",
            "/nonexistent/record.txt",
        ),
        (
            "[[plant.faults]]\nchannel = \"acceleration\"\nkind = \"nan\"\nat_s = -2.0\n",
            "plant.faults[0].at_s",
        ),
        ("[detector]\nmodes = []\n", "detector.modes"),
    ];
    for (i, (text, key)) in cases.iter().enumerate() {
        let config = dir.join(format!("bad{i}.toml"));
        std::fs::write(&config, text).unwrap();
        let id = run_id(&format!("bad-config-{i}"));
        let out = shaketable(
            &["run", "--config", config.to_str().unwrap(), "--run-id", &id],
            60,
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{text}: {err}");
        assert!(
            err.contains(key),
            "{text}: the error does not name {key}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
        for p in ["plant-sim", "controller", "detector", "recorder"] {
            assert!(pids_of(p, &id).is_empty(), "{p} started for a bad config");
        }
    }
    let missing = shaketable(&["run", "--config", "/nonexistent/run.toml"], 60);
    let err = String::from_utf8_lossy(&missing.stderr);
    assert_eq!(missing.status.code(), Some(1), "{err}");
    assert!(err.contains("/nonexistent/run.toml"), "{err}");
    assert_eq!(shm(), before, "shared memory left behind");
}
