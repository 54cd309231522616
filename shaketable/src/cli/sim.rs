//! `shaketable sim`: the run in one process through the libraries, the reference simulation
//! that lockstep equals bit for bit.

use std::path::PathBuf;

use super::{RunArgs, check_json_out, write_json};
use crate::sim::Simulation;
use crate::summary::Summary;

/// `shaketable sim`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: RunArgs,
    /// Write the summary as JSON to this file.
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
}

/// Simulates, prints the summary.
pub fn main(args: &Args) -> anyhow::Result<()> {
    let cfg = args.run.load()?;
    check_json_out("--summary-json", args.summary_json.as_deref())?;
    let mut sim = Simulation::new(&cfg)?;
    let cycles = cfg.cycles();
    tracing::info!(cycles, rate_hz = cfg.rate_hz, "reference simulation");
    let t0 = std::time::Instant::now();
    sim.run(cycles, |_| {});
    let summary = Summary {
        loop_s: t0.elapsed().as_secs_f64(),
        ..sim.summary()
    };
    println!("{}", summary.render());
    write_json(&summary, args.summary_json.as_deref())
}
