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
    // The other modes sounding under the sine (opt-in): a sounding tracker's blocks can
    // publish, and the detector's silent horizon must count them for lockstep to equal
    // `sim`.
    cfg.detector.sine_tones_rms_m_s2 = crate::during_sine::SOUNDING_RMS_M_S2;
    polite(&mut cfg);
    cfg
}

fn run(
    dir: &std::path::Path,
    test: &str,
    config: &std::path::Path,
    extra: &[&str],
) -> std::process::Output {
    run_to_end(dir, test, config, extra).0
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
    // APC's updates skipped in the reference simulation: those whose blocks a starting
    // tone of the sounding left out (`ToneCanceller::settling`); lockstep misses no cycle,
    // so it skips just these.
    let sim_skipped = {
        let mut s = shaketable::sim::Simulation::new(&cfg).unwrap();
        s.run(cfg.cycles(), |_| {});
        s.controller().apc().map_or(0, |a| a.skipped_updates())
    };
    // The second run parks at SCHED_FIFO 1 (lockstep's opt-in for a busy machine): the
    // same drives, bit for bit.
    let mut at_fifo = cfg.clone();
    for p in [
        &mut at_fifo.pipeline.plant,
        &mut at_fifo.pipeline.controller,
        &mut at_fifo.pipeline.detector,
    ] {
        p.lockstep_fifo_priority = runtime::config::LOCKSTEP_FIFO_PRIORITY;
        p.lockstep_wait = runtime::WaitStrategy::Park;
    }
    let fifo_dir = dir.join("fifo");
    std::fs::create_dir_all(&fifo_dir).unwrap();
    let configs = [config.clone(), write_config(&fifo_dir, &at_fifo)];
    let mut digests = Vec::new();
    for (i, config) in configs.iter().enumerate() {
        let test = format!("lockstep{i}");
        let out = run(&dir, &test, config, &[]);
        assert_ok(&out);
        let s = summary(&dir.join(format!("{test}.json")));
        for (role, rt) in &s.pipeline.as_ref().expect("a process-set summary").rt {
            let want = (i == 1 && role != "monitor").then_some(1);
            // Root (CI, this VM) gets it; elsewhere the refusal is named.
            let refused = rt
                .refused
                .iter()
                .any(|r| r.contains("SCHED_FIFO priority 1"));
            assert!(
                rt.fifo_priority == want || (want.is_some() && refused),
                "run {i}, {role}: {rt:?}"
            );
        }
        assert_eq!(s.mode, "lockstep");
        assert_eq!(s.cycles, 100_000);
        assert_eq!(s.resonances_estimated_hz, sim.resonances_estimated_hz);
        assert_eq!(s.notch_sets_applied, sim.notch_sets_applied);
        assert_eq!(
            s.tracking_error_max_m_s2.to_bits(),
            sim.tracking_error_max_m_s2.to_bits()
        );
        // APC corrected the 40 Hz sine from fitted rings; lockstep skips no cycle.
        let apc = s.pipeline.as_ref().expect("a process-set summary").apc;
        assert!(
            apc.updates > 0 && apc.predicted > 0 && apc.skipped == sim_skipped,
            "{apc:?}, the simulation skipped {sim_skipped}"
        );
        digests.push(s.drive_digest);
    }
    assert!(
        sim.notch_sets_applied > 0,
        "the run must exercise the notch path"
    );
    assert_eq!(digests[0], sim.drive_digest, "lockstep differs from sim");
    assert_eq!(digests[1], sim.drive_digest, "second lockstep run differs");

    // Lockstep at speed: a lead of 64 cycles (the detector's outputs from cycle k at
    // k + 64, the detector parked, woken every 32 samples): equal to `sim` at that lead,
    // and not to the default.
    let mut fast = cfg.clone();
    fast.pipeline.lockstep_detector_lead_cycles = runtime::config::FAST_DETECTOR_LEAD_CYCLES;
    fast.pipeline.detector.lockstep_wait = runtime::WaitStrategy::Park;
    fast.pipeline.detector.park_yield_us = 0.0;
    let lead_dir = dir.join("lead64");
    std::fs::create_dir_all(&lead_dir).unwrap();
    let config = write_config(&lead_dir, &fast);
    let sim_json = lead_dir.join("sim.json");
    let args = [
        "sim",
        "--config",
        config.to_str().unwrap(),
        "--summary-json",
    ];
    assert_ok(&shaketable(
        &[&args[..], &[sim_json.to_str().unwrap()]].concat(),
        600,
    ));
    let sim_64 = summary(&sim_json);
    let out = run(&lead_dir, "lead64", &config, &[]);
    assert_ok(&out);
    let s = summary(&lead_dir.join("lead64.json"));
    assert_eq!(
        s.drive_digest, sim_64.drive_digest,
        "lead 64: lockstep differs from sim"
    );
    assert_eq!(s.notch_sets_applied, sim_64.notch_sets_applied);
    assert_ne!(
        sim_64.drive_digest, sim.drive_digest,
        "the lead changes nothing?"
    );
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
    let out = run(&dir, "realtime", &config, &["--max-miss-ratio", "0.25"]);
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
        let child = spawn_run(&config, &id, &["--out", mcap.to_str().unwrap()]);
        let pid = wait_for_process(role, &id, 60);
        // Past the recorder's first flush (1 s) for the recorder's case.
        let ms = if role == "recorder" { 2500 } else { 500 };
        std::thread::sleep(std::time::Duration::from_millis(ms));
        kill(pid, libc::SIGKILL);
        let out = wait_output(child, 60);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(3), "{role}: exit code; {err}");
        assert!(err.contains(&format!("{role} died")), "{role}: {err}");
        for other in ["plant-sim", "controller", "detector", "recorder"] {
            assert!(
                pids_of(other, &id).is_empty(),
                "{other} outlived the run after {role} died"
            );
        }
        // The recording: complete (footer and summary) unless the recorder itself died, and
        // the loop ended in the safe state (the valve at zero) unless the plant did.
        let info = shaketable(&["info", mcap.to_str().unwrap()], 60);
        let text = String::from_utf8_lossy(&info.stdout);
        if role == "recorder" {
            assert!(text.contains("readable prefix"), "{text}");
        } else {
            assert!(text.contains("state       complete"), "{role}: {text}");
        }
        let bytes = std::fs::read(&mcap).unwrap();
        let r = recorder::reader::read(&bytes).unwrap();
        assert!(r.sensors.len() > 500, "{role}: {} sensors", r.sensors.len());
        if role != "plant-sim" && role != "recorder" {
            let last = r.sensors.last().unwrap();
            assert_eq!(
                last.applied_drive, 0.0,
                "{role}: the valve is not at zero: {last:?}"
            );
        }
        // Every cycle up to the failure is there (no gap in the sensor stream).
        let cycles: Vec<u64> = r
            .sensors
            .iter()
            .filter(|s| s.flags & protocol::flags::STOP == 0)
            .map(|s| s.cycle)
            .collect();
        assert!(
            cycles.windows(2).all(|w| w[1] == w[0] + 1),
            "{role}: gap in /sensor"
        );
        // The same run id again at once.
        run_again(&dir, &id, 2_000);
    }
}

/// A short lockstep run with run id `id` succeeds (nothing of an earlier run blocks it).
fn run_again(dir: &std::path::Path, id: &str, cycles: u64) {
    let config = dir.join("again.toml");
    std::fs::write(&config, lockstep_cfg(cycles).to_toml()).unwrap();
    let out = shaketable(
        &["run", "--config", config.to_str().unwrap(), "--run-id", id],
        300,
    );
    assert_ok(&out);
}

#[test]
fn a_killed_launcher_takes_every_child_with_it() {
    let _machine = shared();
    let dir = scratch("kill-launcher");
    let mut cfg = identification("paper-eq35", 60.0);
    cfg.rate_hz = 2_000.0;
    polite(&mut cfg);
    let config = write_config(&dir, &cfg);
    let id = run_id("kill-launcher");
    let mcap = dir.join("run.mcap");
    let child = std::process::Command::new(bin("shaketable"))
        .args(["run", "--config", config.to_str().unwrap(), "--run-id", &id])
        .args(["--out", mcap.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    for b in ["plant-sim", "controller", "detector", "recorder"] {
        wait_for_process(b, &id, 60);
    }
    std::thread::sleep(std::time::Duration::from_millis(1000));
    kill(child.id() as i32, libc::SIGKILL);
    let _ = wait_output(child, 30);
    // PR_SET_PDEATHSIG: every child gets SIGTERM, the plant ramps the valve to zero
    // (0.05 s) and everyone stops; 0.5 s is the bound.
    let t0 = std::time::Instant::now();
    let mut left = Vec::new();
    while t0.elapsed() < std::time::Duration::from_millis(500) {
        left = ["plant-sim", "controller", "detector", "recorder"]
            .into_iter()
            .filter(|b| !pids_of(b, &id).is_empty())
            .collect();
        if left.is_empty() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    assert!(
        left.is_empty(),
        "still alive 0.5 s after the launcher: {left:?}"
    );
    // They stopped in order, so the recording is complete and ends at zero drive.
    let r = recorder::reader::read(&std::fs::read(&mcap).unwrap()).unwrap();
    assert!(r.complete, "{:?}", r.damage);
    assert_eq!(r.sensors.last().unwrap().applied_drive, 0.0);
}

#[test]
fn a_lost_detector_in_continue_mode_keeps_the_last_notch_set_and_the_run_goes_on() {
    let _machine = shared();
    let dir = scratch("detector-loss");
    let (rate_hz, duration_s) = (2_000.0, 6.0);
    let mut cfg = identification("paper-eq35", duration_s);
    cfg.rate_hz = rate_hz;
    cfg.pipeline.record = true;
    cfg.safety.on_detector_loss = plant_sim::DetectorLoss::Continue;
    polite(&mut cfg);
    let config = write_config(&dir, &cfg);
    let id = run_id("detector-loss");
    let (mcap, json) = (dir.join("run.mcap"), dir.join("run.json"));
    // Misses on a loaded machine are reported, not judged here.
    let child = spawn_run(
        &config,
        &id,
        &[
            "--out",
            mcap.to_str().unwrap(),
            "--summary-json",
            json.to_str().unwrap(),
            "--max-miss-ratio",
            "1",
        ],
    );
    let pid = wait_for_process("detector", &id, 60);
    // Past the first notch sets (eq 35 converges within 0.65 s of simulated time).
    std::thread::sleep(std::time::Duration::from_millis(2500));
    kill(pid, libc::SIGKILL);
    let out = wait_output(child, 120);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(err.contains("detector died"), "{err}");
    let s = summary(&json);
    let p = s.pipeline.as_ref().unwrap();
    assert!(
        p.degraded.iter().any(|d| d.contains("detector")),
        "{:?}",
        p.degraded
    );
    assert_eq!(s.trip, None);
    assert_eq!(
        s.cycles,
        (rate_hz * duration_s) as u64,
        "the run went to its end"
    );
    // The recording: complete, every cycle, and the set in use before the loss stays in use
    // to the end (the drive names the set it was computed with).
    let r = recorder::reader::read(&std::fs::read(&mcap).unwrap()).unwrap();
    assert!(r.complete, "{:?}", r.damage);
    let cycles: Vec<u64> = r
        .sensors
        .iter()
        .filter(|s| s.flags & protocol::flags::STOP == 0)
        .map(|s| s.cycle)
        .collect();
    assert_eq!(cycles.len() as u64, s.cycles);
    assert!(
        cycles.windows(2).all(|w| w[1] == w[0] + 1),
        "gap in /sensor"
    );
    let last_set = r.notches.last().expect("notch sets before the loss");
    let last_set_cycle = r
        .drives
        .iter()
        .find(|d| d.publish_ns > last_set.publish_ns)
        .map_or(0, |d| d.cycle);
    let from = last_set.set.effective_cycle.max(last_set_cycle) + 10;
    let after: Vec<_> = r.drives.iter().filter(|d| d.cycle > from).collect();
    assert!(
        after.len() as u64 > s.cycles / 4,
        "{} drives after the loss",
        after.len()
    );
    assert!(
        after
            .iter()
            .all(|d| d.notch_sequence == after[0].notch_sequence
                && d.notch_sequence > 0
                && d.drive.is_finite()),
        "the notch set changed or vanished after the loss"
    );
    assert_eq!(
        u64::from(after[0].notch_sequence),
        last_set.set.sequence,
        "the drives after the loss use the last set the detector published"
    );
    eprintln!(
        "RESULT detector loss (continue): last set published near cycle {last_set_cycle} of {}, last set #{}, {} drives after it on that set, misses {}, longest run {}",
        s.cycles,
        after[0].notch_sequence,
        after.len(),
        s.deadline_misses,
        p.longest_miss_run
    );
}

#[test]
fn a_second_controller_is_refused_and_the_run_is_unaffected() {
    let _machine = shared();
    let dir = scratch("rogue");
    let cfg = lockstep_cfg(200_000);
    let config = write_config(&dir, &cfg);
    let id = run_id("rogue");
    let json = dir.join("rogue.json");
    let child = spawn_run(&config, &id, &["--summary-json", json.to_str().unwrap()]);
    wait_for_process("plant-sim", &id, 60);
    std::thread::sleep(std::time::Duration::from_millis(300));
    // The project's own controller binary, by hand, into the live run.
    let rogue = std::process::Command::new(bin("controller"))
        .args(["--run-id", &id, "--config", config.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&rogue.stderr);
    assert!(!rogue.status.success(), "the second controller ran: {err}");
    assert!(err.contains("cannot publish on shaketable/"), "{err}");
    let out = wait_output(child, 600);
    assert_ok(&out);
    // The live run is the clean run: lockstep equals sim bit for bit.
    let sim_json = dir.join("sim.json");
    let sim = shaketable(
        &[
            "sim",
            "--config",
            config.to_str().unwrap(),
            "--summary-json",
            sim_json.to_str().unwrap(),
        ],
        600,
    );
    assert_ok(&sim);
    assert_eq!(summary(&json).drive_digest, summary(&sim_json).drive_digest);
}

#[test]
fn an_unstable_loop_trips_named_and_lockstep_equals_sim() {
    let _machine = shared();
    let dir = scratch("unstable");
    // The hydraulic preset with displacement gains of 400 and no notches: a limit cycle.
    let mut cfg = RunConfig::preset("hydraulic").unwrap();
    cfg.controller.tvc.kdr = 400.0;
    cfg.controller.tvc.kdf = 400.0;
    cfg.controller.notches_enabled = false;
    cfg.duration_s = 5.0;
    cfg.pipeline.mode = Mode::Lockstep;
    cfg.pipeline.record = true;
    polite(&mut cfg);
    let config = write_config(&dir, &cfg);
    let json = dir.join("u.json");
    let mcap = dir.join("u.mcap");
    let out = shaketable(
        &[
            "run",
            "--config",
            config.to_str().unwrap(),
            "--summary-json",
            json.to_str().unwrap(),
            "--out",
            mcap.to_str().unwrap(),
        ],
        600,
    );
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = summary(&json);
    let trip = s.trip.clone().expect("a trip");
    let t_s = trip.cycle as f64 / cfg.rate_hz;
    eprintln!(
        "RESULT unstable hydraulic loop: trip {trip} ({t_s:.3} s), run ended at cycle {}",
        s.cycles
    );
    assert!(t_s < 1.0, "tripped only after {t_s} s");
    assert!(s.cycles < cfg.cycles());
    // The recording names it on /events.
    let r = recorder::reader::read(&std::fs::read(&mcap).unwrap()).unwrap();
    assert_eq!(r.events.len(), 1);
    assert_eq!(r.events[0].signal(), trip.signal);
    assert_eq!(r.events[0].cycle, trip.cycle);
    // The reference simulation trips at the same cycle with the same drives.
    let sim_json = dir.join("sim.json");
    let sim = shaketable(
        &[
            "sim",
            "--config",
            config.to_str().unwrap(),
            "--summary-json",
            sim_json.to_str().unwrap(),
        ],
        600,
    );
    assert_ok(&sim);
    let sim = summary(&sim_json);
    assert_eq!(sim.trip, s.trip);
    assert_eq!(sim.drive_digest, s.drive_digest);
    // With the acceleration limit and the overshoot trip (the first here: the loop grows
    // past 1.25 x the sine's 3 m/s² before the sine starts) off, the error detector is
    // what trips.
    let mut cfg2 = cfg.clone();
    cfg2.safety.acceleration_limit_m_s2 = 0.0;
    cfg2.safety.overshoot_margin = 0.0;
    let c2 = dir.join("c2.toml");
    std::fs::write(&c2, cfg2.to_toml()).unwrap();
    let j2 = dir.join("s2.json");
    let out = shaketable(
        &[
            "sim",
            "--config",
            c2.to_str().unwrap(),
            "--summary-json",
            j2.to_str().unwrap(),
        ],
        600,
    );
    assert_ok(&out);
    let t2 = summary(&j2).trip.expect("the error detector trips");
    eprintln!(
        "RESULT unstable hydraulic loop, acceleration limit off: trip {t2} ({:.3} s)",
        t2.cycle as f64 / cfg.rate_hz
    );
    assert!(
        [
            "tracking_error_rms_m_s2",
            "velocity_m_s",
            "displacement_m",
            "frozen_sensor"
        ]
        .contains(&t2.signal.as_str()),
        "{t2}"
    );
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
    let child = spawn_run(
        &config,
        &id,
        &[
            "--summary-json",
            json.to_str().unwrap(),
            "--max-miss-ratio",
            "1",
        ],
    );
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
    run_again(&dir, &id, 5_000);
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
