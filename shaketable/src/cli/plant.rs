//! `shaketable plant`: what plant a configuration describes.

use anyhow::Context;

use super::ConfigArgs;

/// `shaketable plant`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub config: ConfigArgs,
}

/// Prints the model, the rate, the resonances and the response peaks.
pub fn main(args: &Args) -> anyhow::Result<()> {
    let cfg = args.config.load()?;
    let plant =
        plant_sim::Plant::new(&cfg.plant, cfg.rate_hz).context("invalid plant configuration")?;
    println!("plant model   : {:?}", cfg.plant.model);
    println!(
        "loop rate     : {} Hz (period {:.1} us)",
        cfg.rate_hz,
        plant.period_s() * 1e6
    );
    println!(
        "resonances    : natural frequency, damping, response peaks of displacement / velocity / acceleration per drive"
    );
    let peaks: Vec<Vec<f64>> = (0..3).map(|n| plant.resonance_peaks_hz(n)).collect();
    for (i, r) in plant.resonances().as_slice().iter().enumerate() {
        println!(
            "  {:8.3} Hz   zeta {:.4}   peaks {:8.3} / {:8.3} / {:8.3} Hz",
            r.f_hz, r.zeta, peaks[0][i], peaks[1][i], peaks[2][i]
        );
    }
    println!("drift events  : {}", cfg.plant.schedule.len());
    Ok(())
}
