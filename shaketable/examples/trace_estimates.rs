//! Prints the detector's estimates at every block end: `cargo run --release -p shaketable
//! --example trace_estimates -- CONFIG.toml`.

use shaketable::config::RunConfig;
use shaketable::sim::Simulation;

fn main() -> anyhow::Result<()> {
    let path = std::env::args().nth(1);
    let cfg = match path {
        Some(p) => RunConfig::load(std::path::Path::new(&p))?,
        None => RunConfig::default(),
    };
    let mut sim = Simulation::new(&cfg)?;
    let block = (cfg.rate_hz * 0.1) as u64;
    println!(
        "truth (peaks) {:?}",
        sim.plant().resonance_peaks_hz(cfg.truth_derivative())
    );
    for b in 0..(cfg.cycles() / block) {
        sim.run(block, |_| {});
        let est: Vec<String> = sim
            .detector()
            .estimates_hz()
            .map(|f| format!("{f:.3}"))
            .collect();
        let amp: Vec<String> = sim
            .detector()
            .trackers()
            .iter()
            .map(|t| format!("{:.2e}", t.amplitude()))
            .collect();
        let truth: Vec<String> = sim
            .plant()
            .resonance_peaks_hz(cfg.truth_derivative())
            .iter()
            .map(|f| format!("{f:.3}"))
            .collect();
        println!(
            "t={:5.2}s est {:?} truth {:?} amp {:?}",
            (b + 1) as f64 * block as f64 / cfg.rate_hz,
            est,
            truth,
            amp
        );
    }
    Ok(())
}
