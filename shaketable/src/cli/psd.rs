//! `shaketable psd`: a closed-loop random test judged from its recording
//! (`shaketable_analysis::random_psd`).

use std::path::PathBuf;

use shaketable_analysis::random_psd::{draw, judge, read};

use super::{check_json_out, writable_file, write_json};

/// `shaketable psd`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The MCAP recording of a `kind = "random"` run.
    pub file: PathBuf,
    /// Write the judgement as JSON (keys frequency_hz, psd_m2_s4_hz, target_m2_s4_hz,
    /// share_within, rms_m_s2, dof, equalisation_s, trip, pass, …).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Draw the control PSD against the target and its bands into this PNG.
    #[arg(long)]
    pub png: Option<PathBuf>,
}

/// Judges, prints and writes.
pub fn main(args: &Args) -> anyhow::Result<()> {
    check_json_out("--json", args.json.as_deref())?;
    if let Some(p) = &args.png {
        writable_file("--png", p)?;
    }
    let report = judge(&read(&args.file)?)?;
    out(&report.render());
    write_json(&report, args.json.as_deref())?;
    if let Some(p) = &args.png {
        draw(&report, p)?;
        out(&format!("drawn       {}\n", p.display()));
    }
    Ok(())
}

/// Writes to stdout; a closed pipe (`| head`) is not an error of the judgement.
fn out(text: &str) {
    let _ = std::io::Write::write_all(&mut std::io::stdout(), text.as_bytes());
}
