//! The hardware-in-the-loop boundary (#30): `shaketable run --plant bridge` against a far
//! end over real UDP — the emulator behind the wire contract (`plant-sim --link`), or a
//! test's own socket playing a broken or foreign one. Lockstep over the link equals `sim`
//! bit for bit; a dead far end trips `io_link` (exit 2, the recording complete); a dead
//! host leaves the far end ramped to zero and latched, and it serves the next run; foreign
//! and random datagrams are counted and named, never a panic.

use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use protocol::wire::{PacketHeader, Payload, encode, packet::MAX_PACKET_BYTES};
use runtime::Mode;
use runtime::config::LinkConfig;
use shaketable::config::RunConfig;
use shaketable_tests::link::{FarEnd, bridged, link_of, write};
use shaketable_tests::procs::*;

/// A real-time bench at 2 kHz that shares the machine: no pinning, no FIFO, a watchdog of
/// `watchdog_ms`. Its bucket is deep (1 000): at normal priority on a busy machine a burst of
/// five drives past the far end's deadline is enough to fill the default one, and these tests
/// are about the watchdogs and bad packets, not the scheduler (`hil_relay::` runs the
/// default bucket on the default real-time setup).
fn realtime(duration_s: f64, watchdog_ms: f64) -> (RunConfig, LinkConfig) {
    let mut cfg = RunConfig {
        duration_s,
        rate_hz: 2_000.0,
        ..RunConfig::default()
    };
    cfg.pipeline.mode = Mode::Realtime;
    polite(&mut cfg);
    let link = LinkConfig {
        watchdog_ms,
        bucket_limit: 1_000,
        ..LinkConfig::default()
    };
    cfg.pipeline.plant.link = Some(link.clone());
    (cfg, link)
}

#[test]
fn a_lockstep_run_over_the_link_equals_sim_bit_for_bit_and_the_far_end_serves_the_next() {
    let _machine = shared();
    let dir = scratch("hil-lockstep");
    let mut cfg = RunConfig {
        duration_s: 1.0,
        ..RunConfig::default()
    };
    cfg.pipeline.mode = Mode::Lockstep;
    cfg.pipeline.record = false;
    polite(&mut cfg);
    let base = write(&dir, "far", &cfg);
    let far = FarEnd::local(&base, Some(Mode::Lockstep));
    let run = write(&dir, "run", &bridged(&cfg, far.addr, LinkConfig::default()));
    let sim_json = dir.join("sim.json");
    let out = shaketable(
        &[
            "sim",
            "--config",
            base.to_str().unwrap(),
            "--summary-json",
            sim_json.to_str().unwrap(),
        ],
        600,
    );
    assert_ok(&out);
    let sim = summary(&sim_json);
    for i in 0..2 {
        let (out, json) = run_to_end(&dir, &format!("bridge{i}"), &run, &[]);
        assert_ok(&out);
        let s = summary(&json);
        let r = far.next_run(30);
        eprintln!(
            "RESULT lockstep over UDP loopback, run {i}: {} cycles, drive digest {} (sim {}), far end {r}",
            s.cycles, s.drive_digest, sim.drive_digest
        );
        assert_eq!(
            s.drive_digest, sim.drive_digest,
            "run {i}: the link differs from sim"
        );
        assert_eq!(r["applied_drive_digest"], sim.drive_digest.as_str(), "{r}");
        assert_eq!(r["ended"], "stop", "{r}");
        assert_eq!(r["latched"], false, "{r}");
        assert_eq!(s.trip, None);
        let l = link_of(&s);
        assert_eq!(l.sensor.received, s.cycles, "{l:?}");
        assert_eq!(l.sensor.errors(), 0, "{l:?}");
        assert_eq!(r["counters"]["lost"], 0, "{r}");
    }
}

#[test]
fn killing_the_far_end_trips_io_link_within_the_watchdog_and_the_recording_is_complete() {
    let _machine = exclusive();
    let dir = scratch("hil-kill-far");
    let (mut cfg, link) = realtime(20.0, 100.0);
    cfg.pipeline.record = true;
    let far = FarEnd::local(&write(&dir, "far", &cfg), None);
    let run = write(&dir, "run", &bridged(&cfg, far.addr, link));
    let (id, json, mcap) = (
        run_id("hil-kill-far"),
        dir.join("s.json"),
        dir.join("r.mcap"),
    );
    let child = spawn_run(
        &run,
        &id,
        &[
            "--summary-json",
            json.to_str().unwrap(),
            "--out",
            mcap.to_str().unwrap(),
        ],
    );
    wait_for_process("plant-sim", &id, 60);
    std::thread::sleep(Duration::from_millis(1500));
    let mut far = far;
    let killed = Instant::now();
    far.child.kill().unwrap();
    let out = wait_output(child, 60);
    let took = killed.elapsed();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    let s = summary(&json);
    let t = s.trip.clone().expect("a trip");
    let l = link_of(&s);
    eprintln!(
        "RESULT kill -9 of the far end at 2 kHz: trip {t:?} cause {:?}, launcher exit after {took:?}; {}",
        l.trip_cause,
        shaketable::summary::render_link(&l)
    );
    assert_eq!(t.signal, "io_link");
    assert_eq!(l.trip_cause.as_deref(), Some("watchdog"));
    assert!(t.value >= 100.0 && t.value < 1_000.0, "{t:?}");
    // The recording is complete: every cycle up to the trip, the trip event, the stop.
    let r = recorder::reader::read(&std::fs::read(&mcap).unwrap()).unwrap();
    let cycles: Vec<u64> = r
        .sensors
        .iter()
        .filter(|x| x.flags & protocol::flags::STOP == 0)
        .map(|x| x.cycle)
        .collect();
    assert!(cycles.len() > 2_000, "{} sensors", cycles.len());
    assert_eq!(
        cycles.len() as u64,
        l.sensor.received,
        "recorded against received"
    );
    assert!(
        r.sensors
            .iter()
            .any(|x| x.flags & protocol::flags::STOP != 0),
        "no stop"
    );
    assert!(
        r.events.iter().any(|e| e.kind == protocol::event::TRIP),
        "no trip event in the recording"
    );
    // The link's counters are in the recording, and `info` shows them.
    let lost = r
        .events
        .iter()
        .find(|e| e.kind == protocol::event::LINK && e.signal() == "link.received")
        .expect("the link's counters in the recording");
    assert_eq!(lost.value as u64, l.sensor.received);
    let info = shaketable(&["info", mcap.to_str().unwrap()], 120);
    assert_ok(&info);
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(
        text.contains(&format!("link        received {}", l.sensor.received)),
        "{text}"
    );
    // And `report`'s page has them in its table.
    let out_dir = dir.join("report");
    let rep = shaketable(
        &[
            "report",
            mcap.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
            "--quiet",
        ],
        300,
    );
    assert_ok(&rep);
    let html = std::fs::read_to_string(out_dir.join("index.html")).unwrap();
    assert!(
        html.contains(&format!("received {}", l.sensor.received)),
        "no link row in the report"
    );
}

#[test]
fn killing_the_host_ramps_the_far_end_to_zero_latched_and_a_new_run_resets_it() {
    let _machine = exclusive();
    let dir = scratch("hil-kill-host");
    let (cfg, link) = realtime(20.0, 50.0);
    let far = FarEnd::local(&write(&dir, "far", &cfg), None);
    let run = write(&dir, "run", &bridged(&cfg, far.addr, link));
    let id = run_id("hil-kill-host");
    let child = spawn_run(&run, &id, &["--no-record"]);
    let bridge = wait_for_process("plant-sim", &id, 60);
    std::thread::sleep(Duration::from_millis(1500));
    kill(bridge, libc::SIGKILL);
    let _ = wait_output(child, 60);
    let r = far.next_run(30);
    let zero_ms = r["zero_after_last_drive_ms"].as_f64().expect("a ramp time");
    let bound_ms = 50.0 + cfg.pipeline.ramp_down_s * 1e3;
    eprintln!(
        "RESULT kill -9 of the host's bridge: far end {r}; valve at zero {zero_ms:.1} ms after the last drive (watchdog + ramp = {bound_ms} ms)"
    );
    assert_eq!(r["ended"], "watchdog", "{r}");
    assert_eq!(r["latched"], true, "{r}");
    assert_eq!(r["trip"]["signal"], "io_watchdog", "{r}");
    // One period of slack for the tick that sees the watchdog, two for scheduling.
    assert!(zero_ms <= bound_ms + 30.0, "{zero_ms} ms > {bound_ms} ms");
    // The next host's hello clears the latch, and the run goes through.
    let (short, link) = realtime(1.0, 50.0);
    let again = write(&dir, "again", &bridged(&short, far.addr, link));
    let (out, json) = run_to_end(&dir, "again", &again, &["--no-record"]);
    assert_ok(&out);
    assert_eq!(summary(&json).trip, None);
    let r2 = far.next_run(30);
    assert_eq!(r2["ended"], "stop", "{r2}");
    assert_eq!(r2["latched"], false, "{r2}");
}

/// A datagram of the contract with its version or layout changed (the CRC made good).
fn foreign(major: Option<u16>, layout: Option<u32>) -> Vec<u8> {
    let mut buf = [0u8; MAX_PACKET_BYTES];
    let header = PacketHeader {
        session: 7,
        sequence: 1,
        ..PacketHeader::default()
    };
    let n = encode(
        &header,
        &Payload::Sensor(protocol::Sensor::default()),
        &mut buf,
    );
    if let Some(m) = major {
        buf[4..6].copy_from_slice(&m.to_le_bytes());
    }
    if let Some(l) = layout {
        buf[8..12].copy_from_slice(&l.to_le_bytes());
    }
    let crc = crc32fast::hash(&buf[..n - 4]);
    buf[n - 4..n].copy_from_slice(&crc.to_le_bytes());
    buf[..n].to_vec()
}

#[test]
fn a_far_end_of_another_version_is_refused_at_start_naming_both() {
    let _machine = shared();
    let dir = scratch("hil-version");
    let fake = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = fake.local_addr().unwrap();
    let (cfg, link) = realtime(1.0, 100.0);
    let run = write(&dir, "run", &bridged(&cfg, addr, link));
    // The fake far end answers every hello with a protocol-9 Sensor.
    let answer = foreign(Some(9), None);
    std::thread::spawn(move || {
        let mut b = [0u8; 2048];
        while let Ok((_, from)) = fake.recv_from(&mut b) {
            let _ = fake.send_to(&answer, from);
        }
    });
    let (out, _) = run_to_end(&dir, "version", &run, &["--no-record"]);
    let err = String::from_utf8_lossy(&out.stderr);
    eprintln!(
        "RESULT a protocol-9 far end: exit {:?}; {err}",
        out.status.code()
    );
    // The bridge refuses at activation, before cycle 0: the launcher's "a process died".
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(
        err.contains("protocol 9.0 from the other end; this end speaks 3.0"),
        "{err}"
    );
}

#[test]
fn random_bytes_and_foreign_packets_at_both_ends_are_counted_and_named_without_a_trip() {
    let _machine = exclusive();
    let dir = scratch("hil-garbage");
    let host_port = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap();
    let (cfg, link) = realtime(3.0, 100.0);
    let far = FarEnd::local(&write(&dir, "far", &cfg), None);
    // The default bucket's rule (+2, -1) with room for the busy machine's late drives
    // beside the test's own bad packets (one per 40 cycles, which drain in two).
    let link = LinkConfig {
        listen: host_port,
        bucket_limit: 40,
        ..link
    };
    let run = write(&dir, "run", &bridged(&cfg, far.addr, link));
    let far_addr = far.addr;
    let sender = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(800));
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut sent = 0u32;
        for i in 0..60 {
            // xorshift bytes, 1 to 400 of them
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let bytes: Vec<u8> = (0..(1 + x % 400)).map(|j| (x >> (j % 56)) as u8).collect();
            for to in [host_port, far_addr] {
                let _ = s.send_to(&bytes, to);
            }
            if i % 20 == 0 {
                // Another version, another layout, and a good packet of another session
                // (from an address that is not the run's other end: a stranger).
                for d in [
                    foreign(Some(9), None),
                    foreign(None, Some(0xDEAD_BEEF)),
                    foreign(None, None),
                ] {
                    let _ = s.send_to(&d, host_port);
                    let _ = s.send_to(&d, far_addr);
                }
            }
            sent += 1;
            // Ten good cycles between two errors: the bucket drains.
            std::thread::sleep(Duration::from_millis(20));
        }
        sent
    });
    let (out, json) = run_to_end(&dir, "garbage", &run, &["--no-record"]);
    let sent = sender.join().unwrap();
    assert_ok(&out);
    let s = summary(&json);
    let l = link_of(&s);
    let r = far.next_run(30);
    eprintln!(
        "RESULT {sent} random datagrams and 9 foreign packets (another version, layout, session) at each end during a 3 s run: host {}; far end counters {}",
        shaketable::summary::render_link(&l),
        r["counters"]
    );
    assert_eq!(s.trip, None);
    assert!(
        l.sensor.corrupt + l.sensor.refused >= u64::from(sent),
        "{l:?}"
    );
    assert!(l.sensor.refused >= 9, "{l:?}");
    let named = l.first_refusal.clone().unwrap_or_default();
    assert!(
        named.contains("protocol 9.0") || named.contains("0xdeadbeef"),
        "{named}"
    );
    let fc = &r["counters"];
    let far_bad = fc["corrupt"].as_u64().unwrap() + fc["refused"].as_u64().unwrap();
    assert!(far_bad >= u64::from(sent), "{r}");
    assert!(fc["refused"].as_u64().unwrap() >= 9, "{r}");
    assert_eq!(r["ended"], "stop", "{r}");
}

/// `contract/tests/far_end_loop.c`, compiled against the generated header.
fn c_far_end(dir: &Path) -> PathBuf {
    let source = shaketable_tests::cc::contract_dir().join("tests/far_end_loop.c");
    shaketable_tests::cc::compile(&source, &dir.join("far_end_loop"))
}

#[test]
fn a_far_end_written_in_c_against_the_header_closes_the_loop_for_2_s_with_clean_counters() {
    let _machine = shared();
    let dir = scratch("hil-c");
    let exe = c_far_end(&dir);
    // The C plant: displacement two first-order lags of the drive in cascade (cut-off
    // 100 Hz, the emulator's default drive gain); the run's own [plant] is the same
    // 1 / (tau s + 1)^2, which `sim` runs without a trip.
    let mut cfg = RunConfig {
        duration_s: 2.0,
        ..RunConfig::default()
    };
    cfg.pipeline.mode = Mode::Lockstep;
    cfg.pipeline.record = false;
    polite(&mut cfg);
    let cutoff_hz = 100.0;
    cfg.plant.model = plant_sim::ModelKind::Tf;
    let tau = 1.0 / (2.0 * std::f64::consts::PI * cutoff_hz);
    cfg.plant.tf.num = vec![1.0];
    cfg.plant.tf.den = vec![tau * tau, 2.0 * tau, 1.0];
    cfg.plant.tf.poles.clear();
    cfg.plant.tf.zeros.clear();
    let mut child = Command::new(&exe)
        .args([
            "0",
            &cfg.plant.tf_drive_gain_m.to_string(),
            &cutoff_hz.to_string(),
            &cfg.rate_hz.to_string(),
        ])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let first = lines.next().unwrap().unwrap();
    let addr: SocketAddr = first
        .strip_prefix("listening udp:")
        .unwrap()
        .parse()
        .unwrap();
    let run = write(&dir, "run", &bridged(&cfg, addr, LinkConfig::default()));
    let (out, json) = run_to_end(&dir, "c", &run, &[]);
    let counters = lines.next().map(|l| l.unwrap()).unwrap_or_default();
    let _ = child.kill();
    let _ = child.wait();
    assert_ok(&out);
    let s = summary(&json);
    let l = link_of(&s);
    eprintln!(
        "RESULT the C far end, lockstep 2 s at {} Hz: {} cycles, error rms {:.4} m/s2, trip {:?}; host {}; C side {counters}",
        cfg.rate_hz,
        s.cycles,
        s.tracking_error_rms_m_s2,
        s.trip,
        shaketable::summary::render_link(&l)
    );
    assert_eq!(s.trip, None);
    assert_eq!(s.cycles, cfg.cycles());
    assert_eq!(l.sensor.received, s.cycles);
    assert_eq!(l.sensor.errors(), 0, "{l:?}");
    assert_eq!(
        counters,
        format!("cycles={} bad=0 lost=0 duplicated=0", s.cycles),
        "the C side's counters"
    );
}
