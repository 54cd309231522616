//! `shaketable margins`: gain and phase margins and bandwidths, without and with notches,
//! from the linearised loop and measured through the process set; a Bode plot.

use std::path::PathBuf;

use super::{ConfigArgs, check_json_out, writable_dir, write_json};

/// `shaketable margins`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Print the report as JSON (keys `without_notches`, `with_notches`, each with
    /// `gain_margin_db`, `phase_margin_deg`, `bandwidth_hz`, …) instead of text.
    #[arg(long)]
    pub json: bool,
    /// The linearised loop only (no measurement run).
    #[arg(long)]
    pub no_measure: bool,
    /// Directory for the Bode plot (`margins.png`).
    #[arg(long, default_value = "margins")]
    pub out: PathBuf,
    /// The Bode plot's file (default: DIR/margins.png).
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Also write the report as JSON to this file.
    #[arg(long)]
    pub summary_json: Option<PathBuf>,
}

/// Computes (and measures), plots, prints.
pub fn main(args: &Args) -> anyhow::Result<()> {
    let cfg = args.config.load()?;
    let png = match &args.png {
        Some(p) => {
            super::writable_file("--png", p)?;
            p.clone()
        }
        None => {
            writable_dir("--out", &args.out)?;
            args.out.join("margins.png")
        }
    };
    check_json_out("--summary-json", args.summary_json.as_deref())?;
    let (report, curves) = crate::margins::report(&cfg, !args.no_measure)?;
    crate::margins::plot::png(&report, &curves, &png)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.render());
        println!("bode plot   {}", png.display());
    }
    write_json(&report, args.summary_json.as_deref())
}
