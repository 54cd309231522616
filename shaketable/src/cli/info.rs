//! `shaketable info`: what a recording holds (works on a truncated file).

use std::path::PathBuf;

/// `shaketable info`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The MCAP file.
    pub file: PathBuf,
}

/// Prints duration, channels, counts, rates, gaps and the config.
pub fn main(args: &Args) -> anyhow::Result<()> {
    print!("{}", crate::replay::info(&args.file)?);
    Ok(())
}
