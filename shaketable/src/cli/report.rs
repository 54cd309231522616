//! `shaketable report`: the figures of a recording and `DIR/index.html`.

use std::path::PathBuf;

use super::writable_dir;

/// `shaketable report`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The MCAP file.
    pub file: PathBuf,
    /// Directory for the figures and `index.html`.
    #[arg(long)]
    pub out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Draws the recording.
pub fn main(args: &Args) -> anyhow::Result<()> {
    writable_dir("--out", &args.out)?;
    let w = crate::report::run(&args.file, &args.out, args.quiet)?;
    println!(
        "wrote {} figures and {}",
        w.figures.len(),
        w.index.display()
    );
    Ok(())
}
