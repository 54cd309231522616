//! Helpers for the end-to-end tests: run configurations and frequency-response estimates.

pub mod figures;
pub mod netns;
pub mod node;
pub mod procs;
pub mod provision;
pub mod python;

use shaketable::config::RunConfig;
use shaketable::sim::Simulation;

pub use figures::{assert_figure, assert_figure_with, error_stats};
pub use shaketable::reproduce::experiments::{
    after_identification, identification, overshoot_trip_where_laddered,
};

/// Runs `cfg` and returns the simulation and the (reference, measured) accelerations.
pub fn run_recording(cfg: &RunConfig) -> (Simulation, Vec<f64>, Vec<f64>) {
    let mut sim = Simulation::new(cfg).expect("config");
    let n = cfg.cycles() as usize;
    let (mut r, mut a) = (Vec::with_capacity(n), Vec::with_capacity(n));
    sim.run(n as u64, |rec| {
        r.push(rec.output.reference.a_m_s2);
        a.push(rec.measurements.acceleration_m_s2);
    });
    (sim, r, a)
}

/// |A(f)/R(f)| by single-bin DFTs over `from..` of the records (an H1 estimate for a swept
/// input: the sweep passes every frequency once, the DFT collects it there).
pub fn transfer_magnitude(r: &[f64], a: &[f64], from: usize, f_hz: f64, period_s: f64) -> f64 {
    let w = std::f64::consts::TAU * f_hz * period_s;
    let (mut rr, mut ri, mut ar, mut ai) = (0.0, 0.0, 0.0, 0.0);
    for k in from..r.len().min(a.len()) {
        let (s, c) = (w * k as f64).sin_cos();
        rr += r[k] * c;
        ri -= r[k] * s;
        ar += a[k] * c;
        ai -= a[k] * s;
    }
    ((ar * ar + ai * ai) / (rr * rr + ri * ri)).sqrt()
}
