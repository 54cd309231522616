//! `shaketable throughput`: lockstep cycles/s of the process set without and with the
//! recorder, beside `sim` measured in the same run.

use super::RunArgs;
use crate::launcher::{self, Launch};
use crate::sim::Simulation;

/// `shaketable throughput`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: RunArgs,
}

/// Measures and prints one line per variant.
pub fn main(args: &Args) -> anyhow::Result<()> {
    let mut cfg = args.run.load()?;
    cfg.pipeline.mode = runtime::Mode::Lockstep;
    let mut sim = Simulation::new(&cfg)?;
    let t0 = std::time::Instant::now();
    sim.run(cfg.cycles(), |_| {});
    let sim_rate = cfg.cycles() as f64 / t0.elapsed().as_secs_f64();
    let sim_digest = sim.summary().drive_digest;
    println!("cycles {} at {} Hz, lockstep", cfg.cycles(), cfg.rate_hz);
    println!(
        "{:<34} {:>12.0} cycles/s  1.000",
        "sim (one process, libraries)", sim_rate
    );
    for record in [false, true] {
        cfg.pipeline.record = record;
        let mut launch = Launch::new(None)?;
        let file = std::env::temp_dir().join(format!("shaketable-{}.mcap", launch.run_id));
        launch.out = record.then(|| file.clone());
        let s = launcher::run(&cfg, &launch)?;
        let _ = std::fs::remove_file(&file);
        let rate = s.cycles as f64 / s.loop_s.max(1e-9);
        let name = if record {
            "processes + recorder"
        } else {
            "processes, --no-record"
        };
        let same = match (&s.trip, s.drive_digest == sim_digest) {
            (_, true) => "digest = sim".to_owned(),
            (Some(trip), false) => format!("DIGEST DIFFERS: {} cycles, trip {trip}", s.cycles),
            (None, false) => format!("DIGEST DIFFERS: {} cycles", s.cycles),
        };
        println!(
            "{name:<34} {rate:>12.0} cycles/s  {:.3}  {same}",
            rate / sim_rate
        );
    }
    Ok(())
}
