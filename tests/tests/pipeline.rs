//! End-to-end tests of the process set: the real binaries over real iceoryx2 shared memory.
//! No assertion on wall-clock time; generous timeouts; every test in its own run id.

use runtime::Mode;
use shaketable::config::RunConfig;
use shaketable_tests::identification;
use shaketable_tests::procs::*;

fn lockstep_cfg(cycles: u64) -> RunConfig {
    let mut cfg = RunConfig::default();
    cfg.duration_s = cycles as f64 / cfg.rate_hz;
    cfg.pipeline.mode = Mode::Lockstep;
    cfg.pipeline.record = false;
    polite(&mut cfg);
    cfg
}

fn run(
    dir: &std::path::Path,
    test: &str,
    config: &std::path::Path,
    extra: &[&str],
) -> std::process::Output {
    let out_json = dir.join(format!("{test}.json"));
    let id = run_id(test);
    let mut args = vec![
        "run",
        "--config",
        config.to_str().unwrap(),
        "--run-id",
        &id,
        "--summary-json",
        out_json.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    shaketable(&args, 600)
}

#[test]
fn lockstep_100k_cycles_equal_the_reference_simulation_bit_for_bit() {
    let _machine = shared();
    let dir = scratch("lockstep");
    let cfg = lockstep_cfg(100_000);
    let config = write_config(&dir, &cfg);
    let sim_json = dir.join("sim.json");
    let out = shaketable(
        &[
            "sim",
            "--config",
            config.to_str().unwrap(),
            "--summary-json",
            sim_json.to_str().unwrap(),
        ],
        600,
    );
    assert_ok(&out);
    let sim = summary(&sim_json);
    let mut digests = Vec::new();
    for i in 0..2 {
        let test = format!("lockstep{i}");
        let out = run(&dir, &test, &config, &[]);
        assert_ok(&out);
        let s = summary(&dir.join(format!("{test}.json")));
        assert_eq!(s.mode, "lockstep");
        assert_eq!(s.cycles, 100_000);
        assert_eq!(s.resonances_estimated_hz, sim.resonances_estimated_hz);
        assert_eq!(s.notch_sets_applied, sim.notch_sets_applied);
        assert_eq!(
            s.tracking_error_max_m_s2.to_bits(),
            sim.tracking_error_max_m_s2.to_bits()
        );
        digests.push(s.drive_digest);
    }
    assert!(
        sim.notch_sets_applied > 0,
        "the run must exercise the notch path"
    );
    assert_eq!(digests[0], sim.drive_digest, "lockstep differs from sim");
    assert_eq!(digests[1], sim.drive_digest, "second lockstep run differs");
}

#[test]
fn realtime_run_identifies_the_resonances_through_the_processes() {
    let _machine = exclusive();
    let dir = scratch("realtime");
    let mut cfg = identification("paper-eq35", 6.0);
    // 2 kHz: with `event` waits (no busy core, so parallel tests do not starve each
    // other) each hop costs tens of µs; a 500 µs period leaves room on a loaded machine.
    cfg.rate_hz = 2_000.0;
    cfg.pipeline.mode = Mode::Realtime;
    cfg.pipeline.record = true;
    // A whole period for the drive, and a held drive rather than a ramp on a loaded
    // machine (the ramp is tested by the kill tests' plant, not here).
    cfg.pipeline.deadline_fraction = 1.0;
    cfg.pipeline.max_consecutive_misses = 1_000_000;
    polite(&mut cfg);
    // The loop's two processes poll and yield; the detector and recorder sleep on events.
    cfg.pipeline.plant.wait = runtime::WaitStrategy::Yield;
    cfg.pipeline.controller.wait = runtime::WaitStrategy::Yield;
    let config = write_config(&dir, &cfg);
    let out = run(&dir, "realtime", &config, &[]);
    assert_ok(&out);
    let s = summary(&dir.join("realtime.json"));
    assert_eq!(s.mode, "realtime");
    assert_eq!(s.cycles, 12_000);
    assert!(
        s.notch_sets_applied >= 1,
        "no coefficient set reached the controller: {s:?}"
    );
    let p = s.pipeline.as_ref().unwrap();
    // Latest value wins: a set superseded before its cycle, or named for a cycle after the
    // run's end, is never applied.
    assert!(
        s.notch_sets_applied + s.notch_sets_rejected <= p.notch_sets_published,
        "{p:?}"
    );
    // The libraries' loop at 2 kHz ends 0.0 / 0.4 Hz off (shaketable sim, same config);
    // deadline misses perturb the blocks (measured with the other tests running at the
    // same time: 137-265 misses in 8 000 cycles, up to 2.7 Hz off; hence this test takes
    // the machine for itself, see `exclusive`); bound 1 Hz.
    eprintln!(
        "RESULT realtime 2 kHz: true {:.3?} estimated {:.3?} Hz, {} sets, {} misses",
        s.resonances_true_hz, s.resonances_estimated_hz, s.notch_sets_applied, s.deadline_misses
    );
    // A pipeline that cannot keep a 500 µs period fails outright. The detector's input is
    // the plant's tap (the drive really applied, held on a miss), so misses do not falsify
    // what it identifies: the estimates are judged whatever the misses.
    assert!(
        s.deadline_misses < s.cycles / 4,
        "{} misses",
        s.deadline_misses
    );
    for (t, e) in s.resonances_true_hz.iter().zip(&s.resonances_estimated_hz) {
        assert!((t - e).abs() < 1.0, "estimate {e} vs truth {t}; {s:?}");
    }
    // The recorder saw the whole sensor stream.
    let sensors = p.recorded.iter().find(|(n, _)| n == "sensor").unwrap().1;
    assert_eq!(sensors, s.cycles, "{p:?}");
}

#[test]
fn a_child_that_dies_stops_the_run_and_is_named() {
    let _machine = shared();
    for role in ["plant-sim", "controller", "detector", "recorder"] {
        let dir = scratch(&format!("kill-{role}"));
        let mut cfg = identification("paper-eq35", 60.0);
        cfg.rate_hz = 2_000.0;
        cfg.pipeline.record = true;
        polite(&mut cfg);
        let config = write_config(&dir, &cfg);
        let id = run_id(&format!("kill-{role}"));
        let mcap = dir.join("run.mcap");
        let child = std::process::Command::new(bin("shaketable"))
            .args(["run", "--config", config.to_str().unwrap(), "--run-id", &id])
            .args(["--out", mcap.to_str().unwrap()])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let pid = wait_for_process(role, &id, 60);
        // Past the recorder's first flush (1 s) for the recorder's case.
        let ms = if role == "recorder" { 2500 } else { 500 };
        std::thread::sleep(std::time::Duration::from_millis(ms));
        kill(pid, libc::SIGKILL);
        let out = wait_output(child, 60);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{role}: launcher exited 0");
        assert!(err.contains(&format!("{role} died")), "{role}: {err}");
        for other in ["plant-sim", "controller", "detector", "recorder"] {
            assert!(
                pids_of(other, &id).is_empty(),
                "{other} outlived the run after {role} died"
            );
        }
    }
}

#[test]
fn sigterm_stops_cleanly_and_the_summary_is_still_written() {
    let _machine = shared();
    let dir = scratch("sigterm");
    let mut cfg = identification("paper-eq35", 60.0);
    cfg.rate_hz = 2_000.0;
    polite(&mut cfg);
    let config = write_config(&dir, &cfg);
    let id = run_id("sigterm");
    let json = dir.join("sigterm.json");
    let child = std::process::Command::new(bin("shaketable"))
        .args(["run", "--config", config.to_str().unwrap(), "--run-id", &id])
        .args(["--summary-json", json.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_process("plant-sim", &id, 60);
    std::thread::sleep(std::time::Duration::from_millis(1500));
    kill(child.id() as i32, libc::SIGTERM);
    let out = wait_output(child, 60);
    assert_ok(&out);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("drive digest"), "{stdout}");
    let s = summary(&json);
    assert!(s.pipeline.as_ref().unwrap().interrupted);
    assert!(s.cycles > 0 && s.cycles < 120_000, "{}", s.cycles);
}

#[test]
fn a_sigkilled_run_leaves_nothing_that_blocks_the_next_one() {
    let _machine = shared();
    let dir = scratch("stale");
    let mut cfg = identification("paper-eq35", 60.0);
    cfg.rate_hz = 2_000.0;
    polite(&mut cfg);
    let config = write_config(&dir, &cfg);
    let id = run_id("stale");
    let child = std::process::Command::new(bin("shaketable"))
        .args(["run", "--config", config.to_str().unwrap(), "--run-id", &id])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    wait_for_process("plant-sim", &id, 60);
    std::thread::sleep(std::time::Duration::from_millis(500));
    // kill -9 the launcher and every process of the run: nothing gets to clean up.
    kill(child.id() as i32, libc::SIGKILL);
    for b in ["plant-sim", "controller", "detector", "recorder"] {
        for p in pids_of(b, &id) {
            kill(p, libc::SIGKILL);
        }
    }
    let out = wait_output(child, 30);
    assert!(!out.status.success());
    // The same run id again, and a short lockstep run.
    let cfg2 = lockstep_cfg(5_000);
    let config2 = dir.join("second.toml");
    std::fs::write(&config2, cfg2.to_toml()).unwrap();
    let out = shaketable(
        &[
            "run",
            "--config",
            config2.to_str().unwrap(),
            "--run-id",
            &id,
        ],
        300,
    );
    assert_ok(&out);
}

#[test]
fn two_runs_at_once_do_not_see_each_other() {
    let _machine = shared();
    let dir = scratch("two");
    let mut a = lockstep_cfg(20_000);
    let mut b = lockstep_cfg(20_000);
    a.controller.notches_enabled = true;
    b.controller.notches_enabled = false;
    let (ca, cb) = (dir.join("a.toml"), dir.join("b.toml"));
    std::fs::write(&ca, a.to_toml()).unwrap();
    std::fs::write(&cb, b.to_toml()).unwrap();
    let expected: Vec<String> = [&ca, &cb]
        .iter()
        .map(|c| {
            let j = dir.join("sim.json");
            let out = shaketable(
                &[
                    "sim",
                    "--config",
                    c.to_str().unwrap(),
                    "--summary-json",
                    j.to_str().unwrap(),
                ],
                300,
            );
            assert!(out.status.success());
            summary(&j).drive_digest
        })
        .collect();
    assert_ne!(expected[0], expected[1], "the two configs must differ");
    let handles: Vec<_> = [("twoa", ca.clone()), ("twob", cb.clone())]
        .into_iter()
        .map(|(t, c)| {
            let dir = dir.clone();
            std::thread::spawn(move || {
                let out = run(&dir, t, &c, &[]);
                assert_ok(&out);
                summary(&dir.join(format!("{t}.json"))).drive_digest
            })
        })
        .collect();
    let got: Vec<String> = handles.into_iter().map(|h| h.join().unwrap()).collect();
    assert_eq!(got, expected);
}
