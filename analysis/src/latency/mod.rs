//! `shaketable latency`: the real process set in real time, measured per cycle from the
//! timestamps its messages carry (read back from the run's recording), beside two
//! baselines measured in the same run on the same cores: a bare iceoryx2 ping-pong between
//! two processes (the floor), the same paced at the loop's rate, paced with the loop's three
//! subscribers per service, and a Unix datagram socket ping-pong.

pub mod analyse;
pub mod baseline;
pub mod monitored;
pub mod plot;
pub mod report;

use std::path::Path;

use anyhow::Context;

use shaketable_bench::config::RunConfig;
use shaketable_bench::launcher::{Launch, run};

pub use report::LatencyReport;

/// Runs the measurement and writes `latency.json`, one `.hgrm` per figure and
/// `latency.png` into `out_dir`.
pub fn measure(cfg: &RunConfig, out_dir: &Path, round_trips: u64) -> anyhow::Result<LatencyReport> {
    std::fs::create_dir_all(out_dir)
        .with_context(|| format!("cannot create {}", out_dir.display()))?;
    let mut baselines = Vec::new();
    let paced = baseline::Pacing {
        period_ns: (1e9 / cfg.rate_hz).round() as u64,
        spin_ns: (cfg.pipeline.wake_spin_us * 1e3) as u64,
    };
    for (kind, pacing, extra) in [
        (baseline::Kind::Iceoryx2, None, 0),
        (baseline::Kind::Iceoryx2, Some(paced), 0),
        (baseline::Kind::Iceoryx2, Some(paced), 2),
        (baseline::Kind::UnixDatagram, None, 0),
    ] {
        // On a thread of its own: its pinning must not pass to the processes started later.
        let b = std::thread::spawn(move || baseline::ping_pong(kind, round_trips, pacing, extra))
            .join()
            .map_err(|_| anyhow::anyhow!("the baseline thread panicked"))??;
        baselines.push(b);
    }
    let mut cfg = cfg.clone();
    cfg.pipeline.mode = runtime::Mode::Realtime;
    cfg.pipeline.record = true;
    let mut launch = Launch::new(None)?;
    let mcap = out_dir.join("latency.mcap");
    launch.out = Some(mcap.clone());
    let bar = indicatif::ProgressBar::new((cfg.duration_s * 10.0).ceil() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} {msg} [{bar:40}] {elapsed}/{duration}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_message(format!("{} cycles at {} Hz", cfg.cycles(), cfg.rate_hz));
    let ticking = bar.clone();
    let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = done.clone();
    let ticker = std::thread::spawn(move || {
        while !flag.load(std::sync::atomic::Ordering::Relaxed) {
            std::thread::sleep(std::time::Duration::from_millis(100));
            ticking.inc(1);
        }
    });
    let summary = run(&cfg, &launch);
    done.store(true, std::sync::atomic::Ordering::Relaxed);
    let _ = ticker.join();
    bar.finish_and_clear();
    let summary = summary?;
    let recording = shaketable_bench::replay::load(&mcap)?;
    let figures = analyse::figures(&recording);
    let deadline_ns = (cfg.pipeline.deadline_fraction / cfg.rate_hz * 1e9).round() as u64;
    let causes = analyse::miss_causes(&recording, deadline_ns);
    let mut report = LatencyReport::new(&cfg, &summary, figures, baselines);
    report.miss_causes = causes;
    report.write(out_dir)?;
    plot::png(
        &report,
        &analyse::loop_series(&recording),
        &out_dir.join("latency.png"),
    )?;
    Ok(report)
}
