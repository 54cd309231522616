//! `shaketable report`: the figures of a recording and `DIR/index.html`.

use std::path::PathBuf;

use super::writable_dir;

/// `shaketable report`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The MCAP file; two to four files: the runs compared, overlaid in one set of
    /// figures (`compare_*.png`).
    #[arg(required = true, num_args = 1..)]
    pub files: Vec<PathBuf>,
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
    if args.files.len() > 1 {
        let figures = crate::report::compare::run(&args.files, &args.out)?;
        println!(
            "wrote {} figures comparing {} runs into {}",
            figures.len(),
            args.files.len(),
            args.out.display()
        );
        return Ok(());
    }
    let w = crate::report::run(&args.files[0], &args.out, args.quiet)?;
    println!(
        "wrote {} figures and {}",
        w.figures.len(),
        w.index.display()
    );
    Ok(())
}
