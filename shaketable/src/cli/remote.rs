//! The host's commands of the host–target split: `record --connect`, `monitor --connect`,
//! `stop --connect` (the Zenoh side is [`shaketable_monitor::host`]).

use std::path::PathBuf;
use std::time::Duration;

use shaketable_monitor::config::{FOXGLOVE_DEFAULT, TopicRates};
use shaketable_monitor::host::{self, RecordOptions, RecordReport};

/// `shaketable record`.
#[derive(Debug, clap::Args)]
pub struct RecordArgs {
    /// The target's gateway (`run --zenoh-listen`), e.g. tcp/192.168.1.20:7447.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: String,
    /// The MCAP file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Stop recording after this long, s (default: when the run ends).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Ask the target to trip its run (`host_watchdog`) when this host is silent this long.
    #[arg(long, value_name = "MS")]
    pub watchdog_ms: Option<f64>,
    /// Also write what was recorded (counts, gaps, latency, bytes/s) as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// `shaketable monitor`.
#[derive(Debug, clap::Args)]
pub struct MonitorArgs {
    /// The target's gateway (`run --zenoh-listen`).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: String,
    /// Serve the Foxglove WebSocket protocol here.
    #[arg(long, value_name = "ADDR", default_value = FOXGLOVE_DEFAULT)]
    pub foxglove: String,
}

/// `shaketable stop`.
#[derive(Debug, clap::Args)]
pub struct StopArgs {
    /// The target's gateway (`run --zenoh-listen`).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: String,
    /// Give up after this long, s.
    #[arg(long, default_value_t = 5.0)]
    pub timeout: f64,
}

fn check_duration(what: &str, v: Option<f64>) -> anyhow::Result<()> {
    if let Some(v) = v {
        anyhow::ensure!(v.is_finite() && v > 0.0, "{what} {v}: must be > 0");
    }
    Ok(())
}

/// Records the target's run; prints what arrived.
pub fn record(args: &RecordArgs) -> anyhow::Result<RecordReport> {
    check_duration("--duration", args.duration)?;
    check_duration("--watchdog-ms", args.watchdog_ms)?;
    runtime::stop::install();
    let r = host::record(&RecordOptions {
        endpoint: args.connect.clone(),
        out: args.out.clone(),
        duration_s: args.duration,
        watchdog_ms: args.watchdog_ms,
    })?;
    println!("run         {}", r.run_id);
    println!("recording   {}", args.out.display());
    for (t, n) in &r.messages {
        let g = r.gaps.get(t).copied().unwrap_or(0);
        println!("  /{t:<11} {n:>9} messages, {g} missing");
    }
    if let Some([p50, p99, max]) = r.sensor_latency_ns {
        println!(
            "latency     target publish -> host receive (/sensor): p50 {:.1} us, p99 {:.1} us, max {:.1} us",
            p50 as f64 / 1e3,
            p99 as f64 / 1e3,
            max as f64 / 1e3
        );
    }
    println!("wire        {:.0} kB/s of payload", r.bytes_per_s / 1e3);
    if r.end.is_none() {
        println!("end         the run had not ended (stopped by --duration or Ctrl-C)");
    }
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string_pretty(&r)?)?;
    }
    Ok(r)
}

/// Serves the target's runs live until Ctrl-C.
pub fn monitor(args: &MonitorArgs) -> anyhow::Result<()> {
    runtime::stop::install();
    println!(
        "serving the runs of {} on ws://{} (Foxglove: Open connection, Foxglove WebSocket)",
        args.connect, args.foxglove
    );
    host::monitor(&args.connect, &args.foxglove, &TopicRates::default())
}

/// Trips the target's runs; errors when none confirmed a trip.
pub fn stop(args: &StopArgs) -> anyhow::Result<()> {
    check_duration("--timeout", Some(args.timeout))?;
    let answers = host::stop(&args.connect, Duration::from_secs_f64(args.timeout))?;
    anyhow::ensure!(!answers.is_empty(), "no run on {} answered", args.connect);
    let mut confirmed = 0;
    for (a, ms) in &answers {
        let run = a.get("run_id").and_then(|v| v.as_str()).unwrap_or("?");
        match a.get("tripped_cycle").and_then(|v| v.as_u64()) {
            Some(k) => {
                confirmed += 1;
                println!(
                    "run {run}: tripped (remote_stop) at cycle {k}, confirmed {ms:.1} ms after the request"
                );
            }
            None => println!("run {run}: {}", a.get("error").unwrap_or(a)),
        }
    }
    anyhow::ensure!(confirmed > 0, "no run confirmed the trip");
    Ok(())
}
