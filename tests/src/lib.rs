//! Helpers for the end-to-end tests: run configurations and frequency-response estimates.

pub mod procs;
pub mod python;

use shaketable::config::RunConfig;
use shaketable::sim::Simulation;

/// The preset `name` with the reference switched off (identification only), `duration_s` long.
pub fn identification(name: &str, duration_s: f64) -> RunConfig {
    let mut c = RunConfig::preset(name).expect("preset");
    c.controller.reference = controller::reference::ReferenceKind::None;
    c.controller.reference_start_s = 0.0;
    c.detector.excite_until_s = 0.0;
    c.report_after_s = 2.0;
    c.duration_s = duration_s;
    c
}

/// The preset `name`: identify for `identify_s`, then stop exciting and run `reference`
/// (faded in over 0.5 s) until `duration_s`; statistics from `identify_s + 2` s.
pub fn after_identification(
    name: &str,
    reference: controller::reference::ReferenceKind,
    identify_s: f64,
    duration_s: f64,
    notches: bool,
) -> RunConfig {
    let mut c = RunConfig::preset(name).expect("preset");
    c.controller.reference = reference;
    c.controller.reference_start_s = identify_s;
    c.controller.reference_fade_s = 0.5;
    c.controller.notches_enabled = notches;
    c.detector.excite_until_s = identify_s;
    c.duration_s = duration_s;
    c.report_after_s = identify_s + 2.0;
    c
}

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
