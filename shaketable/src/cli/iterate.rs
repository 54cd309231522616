//! `shaketable iterate`: iterative replication of a time-history reference.

use std::path::PathBuf;

use super::{RunArgs, check_json_out, exit};

/// `shaketable iterate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: RunArgs,
    #[command(flatten)]
    pub iterate: crate::iterate::cli::IterateArgs,
    /// Also write iterate.json's report to this file.
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
}

/// Iterates; a run that tripped ends the iteration and exits as `run` does on a trip.
pub fn main(args: &Args) -> anyhow::Result<u8> {
    let cfg = args.run.load()?;
    check_json_out("--summary-json", args.summary_json.as_deref())?;
    super::writable_dir("--out", &args.iterate.out)?;
    let r = crate::iterate::cli::main(cfg, &args.iterate, args.summary_json.as_deref())?;
    Ok(if r.tripped() { exit::TRIP } else { exit::CLEAN })
}
