//! `shaketable wake-jitter`: the machine's floor for the real-time mode (cyclictest's
//! figure) at the plant's real-time setup.

use std::path::PathBuf;

use super::{check_json_out, finite_in};

/// `shaketable wake-jitter`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Period rate, Hz.
    #[arg(long, default_value_t = 10_000.0)]
    pub rate: f64,
    /// Number of wake-ups.
    #[arg(long, default_value_t = 50_000)]
    pub cycles: u64,
    /// SCHED_FIFO priority (0: the normal scheduler).
    #[arg(long, default_value_t = 80, value_parser = clap::value_parser!(u8).range(0..=99))]
    pub fifo: u8,
    /// Pin to this CPU.
    #[arg(long, default_value_t = 0)]
    pub cpu: usize,
    /// Also write the result as JSON (cyclictest's `--json` layout) to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Measures and prints the quantiles.
pub fn main(args: &Args) -> anyhow::Result<()> {
    finite_in("--rate", args.rate, 1.0, 1e6)?;
    anyhow::ensure!(args.cycles > 0, "--cycles 0: needs at least one wake-up");
    check_json_out("--json", args.json.as_deref())?;
    let setup = crate::jitter::Setup {
        rate_hz: args.rate,
        cycles: args.cycles,
        fifo: args.fifo,
        cpu: args.cpu,
    };
    crate::jitter::run(setup, args.json.as_deref())
}
