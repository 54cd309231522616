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
    /// Lockstep's detector lead, cycles (`pipeline.lockstep_detector_lead_cycles`): a set
    /// from cycle k takes effect at k + this. The default, 1, is the method's own timing,
    /// at speed already (the controller runs through the detector's silent horizon); a
    /// larger lead delays every set and, since the horizon, is no faster (64: 180 000–193 000
    /// / 113 000 cycles/s against 180 000–181 000 / 103 000–142 000 at 1).
    #[arg(long, value_name = "CYCLES", value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub detector_lead: Option<u32>,
}

/// Measures and prints one line per variant.
pub fn main(args: &Args) -> anyhow::Result<()> {
    let mut cfg = args.run.load()?;
    cfg.pipeline.mode = runtime::Mode::Lockstep;
    if let Some(lead) = args.detector_lead {
        let p = &mut cfg.pipeline;
        p.lockstep_detector_lead_cycles = lead;
        if lead > 1 {
            p.detector.lockstep_wait = runtime::WaitStrategy::Park;
            p.detector.park_yield_us = 0.0;
        }
    }
    let mut sim = Simulation::new(&cfg)?;
    let t0 = std::time::Instant::now();
    sim.run(cfg.cycles(), |_| {});
    let sim_rate = cfg.cycles() as f64 / t0.elapsed().as_secs_f64();
    let sim_digest = sim.summary().drive_digest;
    println!(
        "cycles {} at {} Hz, lockstep, detector lead {} (the detector waits: {:?})",
        cfg.cycles(),
        cfg.rate_hz,
        cfg.pipeline.lockstep_detector_lead_cycles,
        cfg.pipeline.detector.lockstep_wait,
    );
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
