//! Helpers for the end-to-end tests: run configurations and frequency-response estimates.

pub mod cc;
pub mod figures;
pub mod link;
pub mod netns;
pub mod node;
pub mod procs;
pub mod provision;
pub mod python;

use shaketable::config::RunConfig;
use shaketable::sim::Simulation;

pub use figures::{assert_figure, assert_figure_with, error_stats, pixels_of};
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

/// A log sweep's measured amplitude over its command along the run, judged from the
/// recording independently of the controller's tracking filter: consecutive windows of two
/// periods, each fitted by least squares at the sweep's phase (computed here from its
/// definition, φ = 2π f0 (e^{κt} − 1) / κ); `(t_s, f_hz, |a| / amplitude, max |a| / amplitude)`
/// per window, from `from_s` after the sweep's start to its end or the recording's.
pub fn log_sweep_ratios(cfg: &RunConfig, a: &[f64], from_s: f64) -> Vec<(f64, f64, f64, f64)> {
    let controller::reference::ReferenceKind::Sweep {
        amplitude_m_s2,
        f0_hz,
        f1_hz,
        duration_s,
        log: true,
    } = cfg.controller.reference
    else {
        panic!("not a log sweep: {:?}", cfg.controller.reference);
    };
    let fs = cfg.rate_hz;
    let start = cfg.controller.reference_start_s;
    let kappa = (f1_hz / f0_hz).ln() / duration_s;
    let phase = |k: usize| {
        let t = k as f64 / fs - start;
        std::f64::consts::TAU * f0_hz * ((kappa * t).exp() - 1.0) / kappa
    };
    let end = (((start + duration_s) * fs) as usize).min(a.len());
    let mut out = Vec::new();
    let mut k = ((start + from_s) * fs) as usize;
    while k < end {
        let t = k as f64 / fs - start;
        let f = f0_hz * (kappa * t).exp();
        let n = (2.0 * fs / f).ceil() as usize;
        if k + n > end {
            break;
        }
        let phases: Vec<f64> = (k..k + n).map(phase).collect();
        let (re, im) = dsp::fit::sine_phasor(&a[k..k + n], &phases).expect("a fit");
        let peak = a[k..k + n].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        out.push((t, f, re.hypot(im) / amplitude_m_s2, peak / amplitude_m_s2));
        k += n;
    }
    out
}
