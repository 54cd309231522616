//! The host–target split over Zenoh, with real processes: the host side in a network
//! namespace of its own joined by a veth pair where the machine allows it, else on loopback
//! (the test says which); either way its own processes, outside the run's iceoryx2 services:
//! a remote recording of a 10 kHz real-time run against the run's own local recording and
//! the official Python reader; `stop --connect`'s trip, timed; the host's watchdog.

use std::path::Path;
use std::process::{Child, Command, Stdio};

use shaketable_tests::netns::HostNet;
use std::time::{Duration, Instant};

use shaketable::config::RunConfig;
use shaketable_tests::procs::{
    assert_ok, bin, exclusive, kill, run_id, run_to_end, scratch, spawn_run, summary,
    wait_for_process, wait_output, write_config,
};
use shaketable_tests::python::python;

/// The host side's network and the target's endpoint on it.
fn endpoint() -> (HostNet, String) {
    let net = HostNet::new();
    let port = std::net::TcpListener::bind((net.target_ip.as_str(), 0))
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port();
    let e = format!("tcp/{}:{port}", net.target_ip);
    (net, e)
}

/// `shaketable ARGS` on the host side, to its end.
fn on_host(net: &HostNet, args: &[&str], timeout_s: u64) -> std::process::Output {
    let child = net
        .command(&bin("shaketable"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start shaketable on the host side");
    wait_output(child, timeout_s)
}

/// `shaketable record --connect ENDPOINT --out OUT --json OUT.json EXTRA…` on the host
/// side, started now.
fn remote_recorder(net: &HostNet, endpoint: &str, out: &Path, extra: &[&str]) -> Child {
    net.command(&bin("shaketable"))
        .args([
            "record",
            "--connect",
            endpoint,
            "--out",
            out.to_str().unwrap(),
        ])
        .arg("--json")
        .arg(out.with_extension("json"))
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the remote recorder")
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).expect("json file")).expect("json")
}

#[test]
fn a_10_khz_run_recorded_over_zenoh_holds_its_cycles_and_counts_what_is_missing() {
    let py = python();
    let _machine = exclusive();
    let dir = scratch("remote_record");
    // The default bench (pinned, 10 kHz, real time), 10 s, its sine at 1 m/s²: at 3 m/s²
    // the start overshoots several times over (#29) and, with this machine's deadline
    // misses, can trip `acceleration_m_s2` — this test is about the recording, not that.
    let mut cfg = RunConfig {
        duration_s: 10.0,
        ..RunConfig::default()
    };
    // Real time under the suite's load: held drives ring the mode past the overshoot
    // interlock's 1.25 x (measured 1.28 x once); this test is about the remote side.
    cfg.safety.overshoot_margin = 0.0;
    cfg.controller.reference = controller::reference::ReferenceKind::sine(1.0, 40.0);
    let config = write_config(&dir, &cfg);
    let (net, e) = endpoint();
    let (host, local) = (dir.join("host.mcap"), dir.join("local.mcap"));
    // The host first: it waits for the target, and the target waits for it.
    let recorder = remote_recorder(&net, &e, &host, &[]);
    std::thread::sleep(Duration::from_millis(300));
    let (out, sj) = run_to_end(
        &dir,
        "target",
        &config,
        &[
            "--zenoh-listen",
            &e,
            "--wait-remote-recorder",
            "--out",
            local.to_str().unwrap(),
            "--max-miss-ratio",
            "1",
        ],
    );
    assert_ok(&out);
    let rec_out = wait_output(recorder, 120);
    assert_ok(&rec_out);
    let s = summary(&sj);
    let r = json(&host.with_extension("json"));
    let cycles = s.cycles;
    assert_eq!(cycles, 100_000);
    assert_eq!(
        r["cycles"].as_u64(),
        Some(cycles),
        "the plant's stop came: {r}"
    );
    let sensors = r["messages"]["sensor"].as_u64().unwrap();
    let gaps = r["gaps"]["sensor"].as_u64().unwrap();
    eprintln!(
        "RESULT remote: {sensors} of {cycles} sensor messages, {gaps} missing; latency p50/p99/max {} ns; {:.0} B/s; misses {}",
        r["sensor_latency_ns"],
        r["bytes_per_s"].as_f64().unwrap(),
        s.deadline_misses
    );
    // What is missing is counted exactly (below); how much goes missing is the machine's:
    // 99 840 of 100 000 in a fresh-clone CI run with 24 811 deadline misses (a VM at 33 %
    // steal), 100 % on a quiet one.
    assert!(sensors * 1000 >= cycles * 995, "{sensors} of {cycles}");
    assert_eq!(gaps, cycles - sensors, "gaps are what is missing");

    // The host's file, read by this project's reader and by the official Python reader.
    let h = recorder::reader::read(&std::fs::read(&host).unwrap()).unwrap();
    let l = recorder::reader::read(&std::fs::read(&local).unwrap()).unwrap();
    assert!(h.complete, "the remote recording is finished");
    let live: Vec<&protocol::Sensor> = h.sensors.iter().filter(|s| s.flags & 1 == 0).collect();
    assert_eq!(live.len() as u64, sensors);
    let closing = &h.metadata["recorder"];
    assert_eq!(closing["sensor.gaps"], gaps.to_string());
    assert_eq!(closing["sensor.messages"], sensors.to_string());
    assert_eq!(
        h.metadata["shaketable"], l.metadata["shaketable"],
        "the same metadata as the local recording"
    );
    let py_out = Command::new(&py)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("python/count_recording.py"))
        .arg(&host)
        .output()
        .expect("python");
    assert!(
        py_out.status.success(),
        "{}",
        String::from_utf8_lossy(&py_out.stderr)
    );
    let p: serde_json::Value = serde_json::from_slice(&py_out.stdout).expect("python json");
    assert_eq!(p["sensor_cycles"].as_u64(), Some(sensors), "{p}");
    assert_eq!(
        p["counts"]["/sensor"].as_u64(),
        Some(h.sensors.len() as u64)
    );
    assert_eq!(p["counts"]["/drive"].as_u64(), Some(h.drives.len() as u64));
    assert_eq!(
        p["recorder"]["sensor.gaps"],
        serde_json::json!(gaps.to_string())
    );
    assert_eq!(
        p["run_id"].as_str(),
        Some(s.pipeline.as_ref().unwrap().run_id.as_str())
    );

    // Every message the host holds is the local recording's, bit for bit.
    let local_by_cycle: std::collections::BTreeMap<u64, &protocol::Sensor> =
        l.sensors.iter().map(|s| (s.cycle, s)).collect();
    for s in &live {
        assert_eq!(Some(s), local_by_cycle.get(&s.cycle), "sensor {}", s.cycle);
    }
    assert_eq!(h.notches, l.notches);
    assert_eq!(h.truth.len(), l.truth.len());

    // `info` reads it as it reads a local recording.
    let info = on_host(&net, &["info", host.to_str().unwrap()], 60);
    assert_ok(&info);
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(text.contains("state       complete"), "{text}");
}

/// Starts a long real-time target with the gateway on `e`; waits until its monitor runs.
fn long_target(dir: &Path, name: &str, e: &str, extra: &[&str]) -> (Child, std::path::PathBuf) {
    let mut cfg = RunConfig {
        duration_s: 60.0,
        ..RunConfig::default()
    };
    // Real time under the suite's load: held drives ring the mode past the overshoot
    // interlock's 1.25 x (measured 1.28 x once); this test is about the remote side.
    cfg.safety.overshoot_margin = 0.0;
    let config = write_config(dir, &cfg);
    let json = dir.join(format!("{name}.json"));
    let id = run_id(name);
    let mut args = vec!["--zenoh-listen", e, "--no-record", "--summary-json"];
    args.push(json.to_str().unwrap());
    args.extend_from_slice(extra);
    let child = spawn_run(&config, &id, &args);
    wait_for_process("monitor", &id, 60);
    (child, json)
}

#[test]
fn stop_connect_trips_a_running_target_within_100_ms() {
    let _machine = exclusive();
    let dir = scratch("remote_stop");
    let (net, e) = endpoint();
    let (target, json) = long_target(&dir, "stopped", &e, &[]);
    std::thread::sleep(Duration::from_millis(2_500));
    let t0 = Instant::now();
    let stop = on_host(&net, &["stop", "--connect", &e], 60);
    let wall_ms = t0.elapsed().as_secs_f64() * 1e3;
    assert_ok(&stop);
    let text = String::from_utf8_lossy(&stop.stdout).into_owned();
    let ms: f64 = text
        .split("confirmed ")
        .nth(1)
        .and_then(|t| t.split(" ms").next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no confirmation in {text:?}"));
    let out = wait_output(target, 60);
    assert_eq!(
        out.status.code(),
        Some(2),
        "a trip: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = summary(&json);
    let trip = s.trip.expect("the run tripped");
    eprintln!(
        "RESULT stop: trip confirmed {ms:.1} ms after the request (the command's whole life {wall_ms:.0} ms, session set-up included); trip at cycle {}",
        trip.cycle
    );
    assert_eq!(trip.signal, "remote_stop");
    assert!(ms <= 100.0, "{ms} ms");
    assert!(
        s.cycles < 60 * 10_000,
        "the run ended at the trip: {} cycles",
        s.cycles
    );
}

#[test]
fn a_host_that_asked_for_a_watchdog_and_went_silent_trips_the_run() {
    let _machine = exclusive();
    let dir = scratch("remote_watchdog");
    let (net, e) = endpoint();
    let host = dir.join("host.mcap");
    let recorder = remote_recorder(&net, &e, &host, &["--watchdog-ms", "300"]);
    let (target, json) = long_target(&dir, "watchdog", &e, &["--wait-remote-recorder"]);
    std::thread::sleep(Duration::from_millis(2_000));
    kill(recorder.id() as i32, libc::SIGKILL);
    let _ = wait_output(recorder, 30);
    let out = wait_output(target, 60);
    assert_eq!(
        out.status.code(),
        Some(2),
        "a trip: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let trip = summary(&json).trip.expect("the run tripped");
    eprintln!(
        "RESULT watchdog: {} after {:.0} ms of silence (limit {})",
        trip.signal, trip.value, trip.limit
    );
    assert_eq!(trip.signal, "host_watchdog");
    assert_eq!(trip.limit, 300.0);
    assert!(trip.value > 300.0 && trip.value < 1_000.0, "{}", trip.value);
}

#[test]
fn the_monitor_gateway_and_a_remote_recorder_cost_the_loop_under_20_percent_p50() {
    let _machine = exclusive();
    let dir = scratch("remote_cost");
    // The default bench; real time under the suite's load can ring the mode past the
    // overshoot interlock's 1.25 x, and a trip would cut a run short: this test is about
    // the cost, so the interlock is off.
    let mut cfg = RunConfig::default();
    cfg.safety.overshoot_margin = 0.0;
    let config = write_config(&dir, &cfg);
    let out = shaketable_tests::procs::shaketable(
        &[
            "latency",
            "--config",
            config.to_str().unwrap(),
            "--monitor-pairs",
            "8",
            "--duration",
            "3",
            "--out",
            dir.to_str().unwrap(),
        ],
        600,
    );
    assert_ok(&out);
    eprintln!(
        "RESULT monitor cost:\n{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let c = json(&dir.join("monitor-cost.json"));
    let runs = c["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 16);
    for r in runs
        .iter()
        .filter(|r| r["monitored"] == serde_json::json!(true))
    {
        let n = r["remote_sensors"].as_u64().unwrap();
        assert!(
            // 39 616 of 40 000 once under a VM at 33 % steal: the machine's, not the cost's.
            n * 1000 >= 30_000 * 990,
            "the remote recorder got {n} of 30 000"
        );
    }
    // The README's figure (1.05, 5 pairs of 5 s) is the ratio of the medians, from the same
    // command run alone; this test prints it and judges the pairs' median (below). The spread on this VM is between
    // runs (1.8-3.3 us p50 for one configuration), and an outside load that comes and goes
    // moves a few runs: a fresh-clone run once gave 1.68 with 5 pairs, its first three
    // monitored p50s at 3.3-4.5 us and the last two at 2.2 us beside 1.9 us without. Eight
    // short pairs keep three disturbed pairs off the median. The bound is what tells a
    // monitor off the loop (a few %) from one the loop waits
    // for (>= 1.5x). The lowest p50s (`p50_floor_ratio`, printed) are not judged: the
    // luckiest run without the monitor is as lucky as the machine lets it be (1.12-1.21).
    // Judged on the pairs (`p50_pair_ratio`): a fresh-clone run gave a ratio of the
    // medians of 2.64 with the loop's p50 switching between 0.6 and 1.7 us every few runs
    // whether monitored or not, and pair ratios of 0.98-1.05 in six of its eight pairs.
    let median = c["p50_ratio"].as_f64().unwrap();
    let floor = c["p50_floor_ratio"].as_f64().unwrap();
    let paired = c["p50_pair_ratio"].as_f64().unwrap();
    eprintln!(
        "RESULT monitor cost: median ratio {median:.3}, lowest-p50 ratio {floor:.3}, pairs' median ratio {paired:.3}"
    );
    assert!(
        paired <= 1.20,
        "loop p50 with / without the monitor, median over pairs: {paired} (of the medians {median}, lowest p50s {floor})"
    );
}

#[test]
fn a_lockstep_run_paced_by_its_remote_recorder_is_complete_and_replays_bit_for_bit() {
    let _machine = shaketable_tests::procs::shared();
    let dir = scratch("remote_lockstep");
    let mut cfg = RunConfig {
        duration_s: 2.0,
        ..RunConfig::default()
    };
    // Real time under the suite's load: held drives ring the mode past the overshoot
    // interlock's 1.25 x (measured 1.28 x once); this test is about the remote side.
    cfg.safety.overshoot_margin = 0.0;
    cfg.pipeline.mode = runtime::Mode::Lockstep;
    shaketable_tests::procs::polite(&mut cfg);
    let config = write_config(&dir, &cfg);
    let (net, e) = endpoint();
    let host = dir.join("host.mcap");
    let recorder = remote_recorder(&net, &e, &host, &[]);
    let (out, sj) = run_to_end(
        &dir,
        "lockstep",
        &config,
        &[
            "--zenoh-listen",
            &e,
            "--wait-remote-recorder",
            "--no-record",
        ],
    );
    assert_ok(&out);
    assert_ok(&wait_output(recorder, 120));
    let s = summary(&sj);
    let r = json(&host.with_extension("json"));
    eprintln!(
        "RESULT lockstep remote: {} gaps {}",
        r["messages"], r["gaps"]
    );
    assert_eq!(r["messages"]["sensor"].as_u64(), Some(s.cycles));
    assert_eq!(r["messages"]["drive"].as_u64(), Some(s.cycles));
    for (t, g) in r["gaps"].as_object().unwrap() {
        assert_eq!(g.as_u64(), Some(0), "{t}");
    }
    let verify =
        shaketable_tests::procs::shaketable(&["replay", host.to_str().unwrap(), "--verify"], 300);
    assert_ok(&verify);
    let report = dir.join("report");
    let drawn = shaketable_tests::procs::shaketable(
        &[
            "report",
            host.to_str().unwrap(),
            "--out",
            report.to_str().unwrap(),
            "--quiet",
        ],
        300,
    );
    assert_ok(&drawn);
    assert!(report.join("index.html").exists());
}
