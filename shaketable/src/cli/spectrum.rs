//! `shaketable spectrum`: the pseudo-acceleration response spectrum of a recording's table
//! motion or of a record (`shaketable_analysis::response_spectrum`).

use std::path::PathBuf;

use shaketable_analysis::response_spectrum::{
    RecordFormat, Unit, compute, draw, frequencies_hz, read_motion,
};

use super::{check_json_out, writable_file, write_json};

/// The highest frequency when --to-hz is not given (and the motion's Nyquist frequency is
/// higher), Hz.
pub const DEFAULT_TO_HZ: f64 = 50.0;

/// `shaketable spectrum`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// An MCAP recording (its table acceleration, with the reference's spectrum beside it),
    /// or a time-history record: a PEER `.AT2` file, or one value per line (with --dt).
    pub file: PathBuf,
    /// The oscillators' damping ratio (0.05: 5 %).
    #[arg(long, default_value_t = shaketable_analysis::response_spectrum::STANDARD_ZETA)]
    pub damping: f64,
    /// Lowest frequency, Hz (the first 1/6-octave point 2^(k/6) at or above it).
    #[arg(long, default_value_t = 0.5)]
    pub from_hz: f64,
    /// Highest frequency, Hz [default: 50, or the motion's Nyquist frequency if lower].
    #[arg(long)]
    pub to_hz: Option<f64>,
    /// Sample interval of a one-column record, s (checked against a file that has its own).
    #[arg(long)]
    pub dt: Option<f64>,
    /// Unit of a one-column record (default m/s2; an .AT2 is in g).
    #[arg(long, value_enum)]
    pub unit: Option<Unit>,
    /// Write the spectrum as JSON (keys damping, frequency_hz, pseudo_acceleration_g, …).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Draw the spectrum into this PNG.
    #[arg(long)]
    pub png: Option<PathBuf>,
}

/// Computes, prints and writes the spectrum.
pub fn main(args: &Args) -> anyhow::Result<()> {
    check_json_out("--json", args.json.as_deref())?;
    if let Some(p) = &args.png {
        writable_file("--png", p)?;
    }
    let motion = read_motion(
        &args.file,
        RecordFormat {
            dt_s: args.dt,
            unit: args.unit,
        },
    )?;
    let to_hz = args
        .to_hz
        .unwrap_or_else(|| DEFAULT_TO_HZ.min(0.5 / motion.dt_s).max(args.from_hz));
    let frequencies = frequencies_hz(args.from_hz, to_hz)?;
    let report = compute(&motion, frequencies, args.damping)?;
    out(&report.render());
    write_json(&report, args.json.as_deref())?;
    if let Some(p) = &args.png {
        draw(&report, p)?;
        out(&format!("drawn       {}\n", p.display()));
    }
    Ok(())
}

/// Writes to stdout; a closed pipe (`| head`) is not an error of the spectrum.
fn out(text: &str) {
    let _ = std::io::Write::write_all(&mut std::io::stdout(), text.as_bytes());
}
