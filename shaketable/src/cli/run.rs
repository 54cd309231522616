//! `shaketable run`: the process set over iceoryx2, supervised; the summary and exit code.

use std::io::IsTerminal;
use std::path::PathBuf;

use super::{RunArgs, check_json_out, exit, finite_in, writable_file, write_json};
use crate::launcher::{self, Launch};

/// `shaketable run`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: RunArgs,
    /// realtime (periodic at the rate) or lockstep (as fast as the processes go,
    /// bit-for-bit equal to `shaketable sim`).
    #[arg(long, value_enum)]
    pub mode: Option<runtime::Mode>,
    /// Do not start the recorder.
    #[arg(long, conflicts_with = "out")]
    pub no_record: bool,
    /// Write the recording here (default: shaketable-<run id>.mcap in the current directory).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run id (part of every service name); a fresh one by default.
    #[arg(long)]
    pub run_id: Option<String>,
    /// Exit with code 4 when more than this fraction of the cycles missed their deadline.
    #[arg(long, default_value_t = 0.05)]
    pub max_miss_ratio: f64,
    /// Write the summary as JSON to this file.
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
    /// Serve the run live over the Foxglove WebSocket protocol (an off-loop monitor
    /// process) on ADDR, 127.0.0.1:8765 when the flag has no value.
    #[arg(long, value_name = "ADDR", num_args = 0..=1,
          default_missing_value = shaketable_monitor::config::FOXGLOVE_DEFAULT)]
    pub foxglove: Option<String>,
    /// Forward every off-loop topic to Zenoh for a host (`record/monitor/stop --connect`),
    /// listening on ENDPOINT, e.g. tcp/0.0.0.0:7447.
    #[arg(long, value_name = "ENDPOINT")]
    pub zenoh_listen: Option<String>,
    /// With --zenoh-listen: cycle 0 waits until a remote recorder is connected.
    #[arg(long, requires = "zenoh_listen")]
    pub wait_remote_recorder: bool,
    /// Show a live line while the run goes (elapsed of total, error rms, misses, the notch
    /// set or the trip), drawn by the off-loop monitor from the tap. Default: when standard
    /// error is a terminal.
    #[arg(long, conflicts_with = "no_live")]
    pub live: bool,
    /// No live line, even on a terminal.
    #[arg(long)]
    pub no_live: bool,
    /// What takes the plant's role (`[pipeline.plant] program`): plant-sim, the built-in
    /// emulator, or bridge, the UDP link to a far end at `[pipeline.plant.link] peer` (one
    /// started by `plant-sim --link udp:ADDR --config FILE`, or any program speaking the
    /// contract of contract/CONTRACT.md).
    #[arg(long, value_enum, value_name = "PROGRAM")]
    pub plant: Option<runtime::config::PlantProgram>,
}

/// Runs the bench; the exit code says how it ended.
pub fn main(args: &Args) -> anyhow::Result<u8> {
    finite_in("--max-miss-ratio", args.max_miss_ratio, 0.0, 1.0)?;
    let mut cfg = args.run.load()?;
    if let Some(m) = args.mode {
        cfg.pipeline.mode = m;
    }
    if args.no_record {
        cfg.pipeline.record = false;
    }
    if let Some(p) = args.plant {
        cfg.pipeline.plant.program = Some(p);
        cfg.pipeline.validate()?;
    }
    if args.out.is_some() {
        cfg.pipeline.record = true;
    }
    if let Some(a) = &args.foxglove {
        cfg.monitor.foxglove = Some(a.clone());
    }
    if let Some(e) = &args.zenoh_listen {
        cfg.monitor.zenoh_listen = Some(e.clone());
    }
    cfg.monitor.wait_remote_recorder |= args.wait_remote_recorder;
    cfg.monitor.console = !args.no_live && (args.live || std::io::stderr().is_terminal());
    cfg.pipeline.monitored |=
        cfg.monitor.foxglove.is_some() || cfg.monitor.zenoh_listen.is_some() || cfg.monitor.console;
    cfg.monitor.validate()?;
    check_json_out("--summary-json", args.summary_json.as_deref())?;
    let mut launch = Launch::new(args.run_id.clone())?;
    if cfg.pipeline.record {
        let out = args
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from(format!("shaketable-{}.mcap", launch.run_id)));
        writable_file("--out", &out)?;
        launch.out = Some(out);
    }
    let summary = launcher::run(&cfg, &launch)?;
    println!("{}", summary.render());
    if let Some(out) = &launch.out {
        println!("recording   {}", out.display());
    }
    write_json(&summary, args.summary_json.as_deref())?;
    let misses = summary.deadline_misses as f64 / summary.cycles.max(1) as f64;
    Ok(if summary.trip.is_some() {
        exit::TRIP
    } else if misses > args.max_miss_ratio {
        eprintln!(
            "deadline misses {} of {} cycles ({:.2} %) > --max-miss-ratio {}",
            summary.deadline_misses,
            summary.cycles,
            misses * 100.0,
            args.max_miss_ratio
        );
        exit::MISSES
    } else {
        exit::CLEAN
    })
}
