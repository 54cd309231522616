//! A controller that stalls during a sine test (#29): the real process set in real time,
//! the controller stopped by SIGSTOP for 4 ms every 0.6 s — this VM's longest
//! stalls are 3.5–5 ms — with the valve's default miss policy (10 misses, then the ramp)
//! and the overshoot interlock on. Holding the last drive stops a 40 Hz command dead for a
//! sixth of a period, and the step rings eq 35's 39 Hz mode. The controller steps through
//! the samples it missed (before, it jumped to the newest, and its filters saw the
//! reference's phase jump by the stall: a trip in every run), and the valve's default fill
//! continues the drive of the period before through the stall. The held drive's run is
//! the baseline of the same minute.

use runtime::MissFill;
use shaketable::config::RunConfig;
use shaketable::summary::Summary;
use shaketable_tests::procs::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// The default bench in real time with `fill`, its controller stalled for `stall_ms` every
/// `period_ms` from 1 s after it starts: (exit code, summary, stalls made).
fn stalled(
    name: &str,
    fill: MissFill,
    stall_ms: u64,
    period_ms: u64,
) -> (Option<i32>, Summary, u32) {
    let dir = scratch(name);
    // The bench as `shaketable run` runs it (pinned, spinning; the machine is this
    // test's alone), with the miss policy's defaults and the overshoot interlock on.
    let mut cfg = RunConfig::default();
    cfg.pipeline.miss_fill = fill;
    let config = write_config(&dir, &cfg);
    let id = run_id(name);
    let json = dir.join("run.json");
    let mcap = dir.join("run.mcap");
    let child = spawn_run(
        &config,
        &id,
        &[
            "--summary-json",
            json.to_str().unwrap(),
            "--out",
            mcap.to_str().unwrap(),
            "--max-miss-ratio",
            "1",
        ],
    );
    let pid = wait_for_process("controller", &id, 60);
    let done = AtomicBool::new(false);
    let (out, stalls) = std::thread::scope(|s| {
        let stopper = s.spawn(|| {
            std::thread::sleep(Duration::from_secs(1));
            let mut n = 0;
            // kill(pid, 0) fails once the controller is gone.
            while !done.load(Ordering::Relaxed) && unsafe { libc::kill(pid, 0) } == 0 {
                kill(pid, libc::SIGSTOP);
                std::thread::sleep(Duration::from_millis(stall_ms));
                kill(pid, libc::SIGCONT);
                n += 1;
                std::thread::sleep(Duration::from_millis(period_ms));
            }
            n
        });
        let out = wait_output(child, 120);
        done.store(true, Ordering::Relaxed);
        (out, stopper.join().unwrap())
    });
    let code = out.status.code();
    assert!(
        json.exists(),
        "{name}: no summary\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The controller's catch-up is part of what a replay re-runs: every drive it published
    // equal bit for bit, the cycles it stepped through without one included.
    let verify = shaketable(&["replay", "verify", mcap.to_str().unwrap()], 300);
    assert_ok(&verify);
    let text = String::from_utf8_lossy(&verify.stdout);
    assert!(
        text.contains("every drive equal bit for bit"),
        "{name}: {text}"
    );
    (code, summary(&json), stalls)
}

fn line(name: &str, code: Option<i32>, s: &Summary, stalls: u32) -> String {
    let p = s.pipeline.as_ref().map_or(0, |p| p.longest_miss_run);
    format!(
        "RESULT stalls {name}: exit {code:?}, {stalls} stalls of the controller, longest miss \
         run {p}, {} misses; {}; trip {}",
        s.deadline_misses,
        s.whole_run.render(s.rate_hz),
        s.trip.as_ref().map_or("none".to_owned(), |t| format!(
            "{} {:.3} (limit {:.3})",
            t.signal, t.value, t.limit
        ))
    )
}

#[test]
fn a_controller_stalled_during_a_sine_test_is_filled_from_the_period_before() {
    let _machine = exclusive();
    let t0 = std::time::Instant::now();
    // The baseline of the same machine and minute: the last drive held.
    let (hold_code, hold, hold_stalls) = stalled("stall-hold", MissFill::Hold, 4, 600);
    eprintln!("{}", line("hold", hold_code, &hold, hold_stalls));
    let (code, s, stalls) = stalled("stall-period", MissFill::Period, 4, 600);
    eprintln!("{}", line("period", code, &s, stalls));
    eprintln!(
        "RESULT stalls: both runs in {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    let p = s.pipeline.as_ref().expect("a process-set summary");
    let longest = p.longest_miss_run;
    // The controller stepped through what it missed. (Its queue holds 12.8 ms: a stall of
    // the whole machine on top of the test's, 188 cycles in one suite run, loses some,
    // stepped with the feedback last seen.)
    assert!(
        p.sensors_skipped >= 100,
        "{} samples stepped through",
        p.sensors_skipped
    );
    eprintln!(
        "RESULT stalls: {} samples stepped through, {} cycles lost from the queue",
        p.sensors_skipped, p.sensors_lost
    );
    assert!(stalls >= 5, "{stalls} stalls made");
    // A 4 ms stop is 40 cycles at 10 kHz; the wake-up adds to it.
    assert!(
        longest >= 30,
        "the stalls missed no more than {longest} cycles in a row"
    );
    assert_eq!(s.trip, None, "{}", line("period", code, &s, stalls));
    assert_eq!(code, Some(0));
    let ratio = s.whole_run.peak_ratio.expect("a commanded peak");
    assert!(ratio <= 1.10, "{}", line("period", code, &s, stalls));
}
