//! The live view (`run --foxglove`) through a real Foxglove client: the official
//! `@foxglove/ws-protocol` client subscribes to /sensor, /notch and /summary of a real-time
//! run and decodes them with the official ROS 2 CDR reader from the schemas the server
//! advertised; what it decoded is held against the run's own recording.

use std::collections::BTreeMap;
use std::net::TcpStream;
use std::time::{Duration, Instant};

use shaketable::config::RunConfig;
use shaketable_tests::node::{client_dir, foxglove_client};
use shaketable_tests::procs::{
    assert_ok, exclusive, polite, run_id, scratch, spawn_run, summary, wait_output, write_config,
};

fn free_port() -> u16 {
    shaketable::latency::monitored::free_port().expect("a free port")
}

fn wait_listening(port: u16, timeout: Duration) {
    let t0 = Instant::now();
    while TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(t0.elapsed() < timeout, "nothing listens on {port}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// 4 s at 2 kHz with yielding waits and a held drive, as the pipeline's real-time test: the
/// node client shares the two cores.
fn shared_cores_config() -> RunConfig {
    let mut cfg = RunConfig {
        duration_s: 4.0,
        rate_hz: 2_000.0,
        ..RunConfig::default()
    };
    // Real time under the suite's load: held drives ring the mode past the overshoot
    // interlock's 1.25 x; these tests are about the live view.
    cfg.safety.overshoot_margin = 0.0;
    cfg.pipeline.deadline_fraction = 1.0;
    polite(&mut cfg);
    cfg.pipeline.max_consecutive_misses = 1_000_000;
    cfg.pipeline.plant.wait = runtime::WaitStrategy::Yield;
    cfg.pipeline.controller.wait = runtime::WaitStrategy::Yield;
    cfg
}

#[test]
fn a_foxglove_client_decodes_the_live_streams_as_they_are_recorded() {
    client_dir(); // npm ci, before the run starts
    let _machine = exclusive();
    let dir = scratch("live_view");
    // /sensor to 200 Hz: every 10th cycle.
    let mut cfg = shared_cores_config();
    cfg.monitor.foxglove_rate_hz.sensor = 200.0;
    let config = write_config(&dir, &cfg);
    let (mcap, json) = (dir.join("run.mcap"), dir.join("summary.json"));
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    let child = spawn_run(
        &config,
        &run_id("live_view"),
        &[
            "--foxglove",
            &addr,
            "--out",
            mcap.to_str().unwrap(),
            "--summary-json",
            json.to_str().unwrap(),
            "--max-miss-ratio",
            "1",
        ],
    );
    wait_listening(port, Duration::from_secs(30));
    let (got, _) = foxglove_client(
        &format!("ws://{addr}"),
        40.0,
        &["/sensor", "/notch", "/summary"],
    );
    let out = wait_output(child, 120);
    assert_ok(&out);
    let s = summary(&json);
    let rec = recorder::reader::read(&std::fs::read(&mcap).unwrap()).unwrap();
    eprintln!(
        "RESULT client: {}",
        serde_json::to_string(&got["topics"]["/sensor"]["count"]).unwrap()
    );

    assert_eq!(got["errors"].as_array().map(Vec::len), Some(0), "{got}");
    // Every recorded channel is advertised with the recording's schema and encoding.
    let advertised: BTreeMap<String, (String, String)> = got["advertised"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| {
            let s = |k: &str| a[k].as_str().unwrap_or("").to_owned();
            (s("topic"), (s("encoding"), s("schemaName")))
        })
        .collect();
    for t in protocol::services::Topic::RECORDED {
        let (name, _) = recorder::schema::schema(t);
        let topic = format!("/{}", t.as_str());
        assert_eq!(
            advertised.get(&topic),
            Some(&("cdr".to_owned(), name.to_owned())),
            "{topic}"
        );
    }

    // /sensor: decimated to 200 Hz (every 10th cycle of 2 kHz), each message equal to the
    // recorded one of its cycle, field for field.
    let sensor = &got["topics"]["/sensor"];
    let cycles: Vec<u64> = sensor["cycles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_u64().unwrap())
        .collect();
    assert!(cycles.len() > 200, "{} sensor messages", cycles.len());
    let mut steps: Vec<u64> = cycles.windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_unstable();
    assert_eq!(
        steps[steps.len() / 2],
        10,
        "median step between live sensor cycles"
    );
    let by_cycle: BTreeMap<u64, &protocol::Sensor> =
        rec.sensors.iter().map(|s| (s.cycle, s)).collect();
    for key in ["first", "last"] {
        let m = &sensor[key];
        let k = m["cycle"].as_u64().unwrap();
        let r = by_cycle[&k];
        assert_eq!(
            m["publish_ns"].as_u64(),
            Some(r.publish_ns),
            "{key} sensor {k}"
        );
        assert_eq!(m["acceleration_m_s2"].as_f64(), Some(r.acceleration_m_s2));
        assert_eq!(m["displacement_m"].as_f64(), Some(r.displacement_m));
        assert_eq!(m["applied_drive"].as_f64(), Some(r.applied_drive));
    }

    // /notch: every set, with its centres as recorded.
    let notch = &got["topics"]["/notch"];
    assert!(notch["count"].as_u64().unwrap() >= 1, "{notch}");
    let last = &notch["last"]["set"];
    let seq = last["sequence"].as_u64().unwrap();
    let r = rec
        .notches
        .iter()
        .find(|n| n.set.sequence == seq)
        .expect("the client's last notch set is recorded");
    let centres: Vec<f64> = last["centre_hz"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_f64().unwrap())
        .collect();
    assert_eq!(centres, r.set.centre_hz.to_vec());

    // /summary: the run's own summary, once it ended.
    let sm = &got["topics"]["/summary"]["last"];
    assert_eq!(sm["cycles"].as_u64(), Some(s.cycles), "{sm}");
    assert_eq!(sm["drive_digest"].as_str(), Some(s.drive_digest.as_str()));
    // The monitor's own counts are in the summary file.
    let m = s
        .pipeline
        .as_ref()
        .and_then(|p| p.monitor.clone())
        .expect("monitor report");
    assert_eq!(m["summary_served"], serde_json::json!(true), "{m}");
    assert!(m["live_clients_max"].as_u64() >= Some(1), "{m}");
}

#[test]
fn the_live_view_served_on_the_host_over_zenoh_decodes_the_same() {
    client_dir();
    let _machine = exclusive();
    let dir = scratch("live_view_host");
    let config = write_config(&dir, &shared_cores_config());
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let fox = format!("127.0.0.1:{}", free_port());
    // The host's monitor first: it waits for the target.
    let host = std::process::Command::new(shaketable_tests::procs::bin("shaketable"))
        .args(["monitor", "--connect", &endpoint, "--foxglove", &fox])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("shaketable monitor");
    let json = dir.join("summary.json");
    let mcap = dir.join("run.mcap");
    let target = spawn_run(
        &config,
        &run_id("live_view_host"),
        &[
            "--zenoh-listen",
            &endpoint,
            "--out",
            mcap.to_str().unwrap(),
            "--summary-json",
            json.to_str().unwrap(),
            "--max-miss-ratio",
            "1",
        ],
    );
    wait_listening(
        fox.rsplit(':').next().unwrap().parse().unwrap(),
        Duration::from_secs(60),
    );
    let (got, _) = foxglove_client(&format!("ws://{fox}"), 40.0, &["/sensor", "/summary"]);
    assert_ok(&wait_output(target, 120));
    shaketable_tests::procs::kill(host.id() as i32, libc::SIGTERM);
    let host_out = wait_output(host, 30);
    assert!(
        host_out.status.success(),
        "{}",
        String::from_utf8_lossy(&host_out.stderr)
    );
    let s = summary(&json);
    let rec = recorder::reader::read(&std::fs::read(&mcap).unwrap()).unwrap();
    assert_eq!(got["errors"].as_array().map(Vec::len), Some(0), "{got}");
    let sensor = &got["topics"]["/sensor"];
    let n = sensor["count"].as_u64().unwrap();
    eprintln!("RESULT host live view: {n} sensor messages decoded");
    assert!(n > 500, "{n}");
    let m = &sensor["last"];
    let k = m["cycle"].as_u64().unwrap();
    let r = rec.sensors.iter().find(|s| s.cycle == k).expect("recorded");
    assert_eq!(m["acceleration_m_s2"].as_f64(), Some(r.acceleration_m_s2));
    assert_eq!(m["publish_ns"].as_u64(), Some(r.publish_ns));
    let sm = &got["topics"]["/summary"]["last"];
    assert_eq!(sm["cycles"].as_u64(), Some(s.cycles), "{got}");
}

/// `run --live` (the default on a terminal): the monitor draws the live line from the tap;
/// its last state is the run's end, its notch centres the detector's, and `--no-live` draws
/// nothing.
#[test]
fn run_live_draws_a_line_from_the_tap_and_no_live_none() {
    let _machine = shaketable_tests::procs::shared();
    let dir = scratch("live_line");
    let mut cfg = RunConfig {
        duration_s: 1.0,
        ..RunConfig::default()
    };
    // Real time under the suite's load: held drives ring the mode past the overshoot
    // interlock's 1.25 x; these tests are about the live view.
    cfg.safety.overshoot_margin = 0.0;
    let config = write_config(&dir, &cfg);
    let json = dir.join("summary.json");
    let (c, j) = (config.to_str().unwrap(), json.to_str().unwrap());
    let common = ["run", "--config", c, "--mode", "lockstep", "--no-record"];
    let id = run_id("live_line");
    let mut args = common.to_vec();
    args.extend(["--run-id", &id, "--summary-json", j, "--live"]);
    let out = shaketable_tests::procs::shaketable(&args, 300);
    assert_ok(&out);
    let err = String::from_utf8_lossy(&out.stderr);
    let lines: Vec<&str> = err
        .split(['\r', '\n'])
        .map(|l| l.trim_start_matches("\x1b[K"))
        .filter(|l| l.starts_with("t ") && l.contains("error rms"))
        .collect();
    eprintln!(
        "RESULT live line: {} draws, last {:?}",
        lines.len(),
        lines.last()
    );
    let last = lines.last().expect("a live line");
    assert!(last.starts_with("t 1.00 / 1.00 s"), "{last}");
    assert!(last.contains("misses 0"), "{last}");
    // The notch centres on the line sit on the plant's resonances (the detector's sets).
    let s = summary(&json);
    let notch: Vec<f64> = last
        .rsplit_once("notch ")
        .expect("a notch set on the line")
        .1
        .trim_end_matches(" Hz")
        .split(' ')
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(notch.len(), s.resonances_true_hz.len(), "{last}");
    for (n, t) in notch.iter().zip(&s.resonances_true_hz) {
        assert!(
            (n - t).abs() < 2.0,
            "{last} vs truth {:?}",
            s.resonances_true_hz
        );
    }

    let id = run_id("live_line_off");
    let mut args = common.to_vec();
    args.extend(["--run-id", &id, "--no-live"]);
    let out = shaketable_tests::procs::shaketable(&args, 300);
    assert_ok(&out);
    assert!(!String::from_utf8_lossy(&out.stderr).contains("error rms"));
}
