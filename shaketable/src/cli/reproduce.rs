//! `shaketable reproduce`: every experiment of the paper's section 5, recorded, drawn and
//! tabulated beside the paper in `DIR/REPRODUCTION.md`.

use std::path::PathBuf;

use super::writable_dir;

/// `shaketable reproduce`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output directory.
    #[arg(long, default_value = "reproduction")]
    pub out: PathBuf,
    /// Shortened runs (for CI; the figures are a check, not the results).
    #[arg(long)]
    pub quick: bool,
}

/// Runs the experiments and writes the table.
pub fn main(args: &Args) -> anyhow::Result<()> {
    writable_dir("--out", &args.out)?;
    let r = crate::reproduce::run(&args.out, args.quick)?;
    println!(
        "{} rows from {} runs: {}",
        r.rows.len(),
        r.experiments.len(),
        args.out.join("REPRODUCTION.md").display()
    );
    Ok(())
}
