//! `shaketable latency`: the process set in real time with every hop measured per cycle,
//! beside iceoryx2 and Unix-socket ping-pongs measured in the same run; or, with
//! `--monitor-pairs`, what the monitor costs the loop.

use std::path::PathBuf;

use super::{RunArgs, writable_dir};

/// `shaketable latency`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: RunArgs,
    /// The controller's and the plant's wait strategy.
    #[arg(long, value_enum)]
    pub wait: Option<runtime::WaitStrategy>,
    /// Directory for latency.json, *.hgrm, latency.png (and the run's recording).
    #[arg(long, default_value = "latency")]
    pub out: PathBuf,
    /// Round trips per baseline.
    #[arg(long, default_value_t = 20_000)]
    pub round_trips: u64,
    /// Instead: what the monitor costs the loop. N pairs of runs without and with the
    /// monitor (Foxglove server, Zenoh gateway, a remote recorder connected); the
    /// median loop p50s and their ratio, into DIR/monitor-cost.json.
    #[arg(long, value_name = "N")]
    pub monitor_pairs: Option<usize>,
}

/// `shaketable ping-peer` (internal): the far end of a latency baseline.
#[derive(Debug, clap::Args)]
pub struct PeerArgs {
    #[arg(long, value_enum)]
    pub kind: crate::latency::baseline::Kind,
    #[arg(long)]
    pub id: String,
    #[arg(long)]
    pub n: u64,
}

/// Measures and writes the report.
pub fn main(args: &Args) -> anyhow::Result<()> {
    let mut cfg = args.run.load()?;
    anyhow::ensure!(args.round_trips > 0, "--round-trips 0: needs at least one");
    if let Some(w) = args.wait {
        cfg.pipeline.controller.wait = w;
        cfg.pipeline.plant.wait = w;
    }
    writable_dir("--out", &args.out)?;
    if let Some(n) = args.monitor_pairs {
        anyhow::ensure!(n > 0, "--monitor-pairs 0: needs at least one pair");
        let cost = crate::latency::monitored::compare(&cfg, n)?;
        print!("{}", cost.table());
        let path = args.out.join("monitor-cost.json");
        super::write_json(&cost, Some(&path))?;
        println!("written: {}", path.display());
        return Ok(());
    }
    let report = crate::latency::measure(&cfg, &args.out, args.round_trips)?;
    print!("{}", report.table());
    println!(
        "written: {}/latency.json, *.hgrm, latency.png",
        args.out.display()
    );
    Ok(())
}

/// Serves one baseline's round trips.
pub fn peer(args: &PeerArgs) -> anyhow::Result<()> {
    crate::latency::baseline::peer(args.kind, &args.id, args.n)
}
