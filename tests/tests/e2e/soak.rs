//! Soak: the default bench at 10 kHz with the recorder for 30 minutes (ignored; run once by
//! hand, it takes the machine for that long):
//!
//! ```text
//! cargo test --release -p shaketable-tests --test e2e soak:: -- --ignored --nocapture
//! SHAKETABLE_SOAK_S=120 cargo test ...   # a shorter one
//! ```
//!
//! Pass: no trip, no recorder gap on any topic, and each process's resident memory flat
//! after the warm-up (the first 10 % of the run, at least 30 s): growth under 1 MiB.

use shaketable::config::RunConfig;
use shaketable_tests::procs::*;
use std::time::{Duration, Instant};

/// VmRSS of `pid`, KiB.
fn rss_kib(pid: i32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

#[test]
#[ignore = "30 minutes; run by hand (see the file's doc)"]
fn thirty_minutes_at_10_khz_with_the_recorder() {
    let _machine = exclusive();
    let duration_s: f64 = std::env::var("SHAKETABLE_SOAK_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1800.0);
    let dir = scratch("soak");
    let cfg = RunConfig {
        duration_s,
        ..RunConfig::default()
    };
    let config = write_config(&dir, &cfg);
    let id = run_id("soak");
    let mcap = dir.join("soak.mcap");
    let json = dir.join("soak.json");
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
    let roles = ["plant-sim", "controller", "detector", "recorder"];
    let pids: Vec<i32> = roles.iter().map(|r| wait_for_process(r, &id, 60)).collect();
    let warm_up = Duration::from_secs_f64((0.1 * duration_s).max(30.0));
    let t0 = Instant::now();
    // (after warm-up: first, max) per process, KiB.
    let mut rss: Vec<Option<(u64, u64)>> = vec![None; pids.len()];
    let mut samples = 0;
    while t0.elapsed().as_secs_f64() < duration_s - 5.0 {
        std::thread::sleep(Duration::from_secs(5));
        if t0.elapsed() < warm_up {
            continue;
        }
        for (slot, pid) in rss.iter_mut().zip(&pids) {
            if let Some(now) = rss_kib(*pid) {
                let (first, max) = slot.get_or_insert((now, now));
                *max = (*max).max(now);
                let _ = first;
            }
        }
        samples += 1;
    }
    let out = wait_output(child, duration_s as u64 + 120);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let s = summary(&json);
    let p = s.pipeline.as_ref().unwrap();
    eprintln!(
        "RESULT soak {duration_s} s at 10 kHz: cycles {}, misses {} ({:.3} %), longest run {}, trip {:?}",
        s.cycles,
        s.deadline_misses,
        100.0 * s.deadline_misses as f64 / s.cycles.max(1) as f64,
        p.longest_miss_run,
        s.trip
    );
    eprintln!(
        "RESULT soak recorded {:?} gaps {:?}; cycles without a drive (loop misses, not losses) {}, of which the controller skipped catching up {}",
        p.recorded, p.recorder_gaps, p.absent_drive_cycles, p.sensors_skipped
    );
    for (role, r) in roles.iter().zip(&rss) {
        let (first, max) = r.expect("RSS sampled");
        eprintln!(
            "RESULT soak RSS {role}: {first} KiB after warm-up, max {max} KiB (+{} KiB, {samples} samples)",
            max - first
        );
        assert!(max - first < 1024, "{role} grew {} KiB", max - first);
    }
    assert_eq!(s.trip, None);
    assert!(
        p.recorder_gaps.iter().all(|(_, g)| *g == 0),
        "{:?}",
        p.recorder_gaps
    );
    let _ = std::fs::remove_file(&mcap);
}
