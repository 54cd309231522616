//! Issue #32, item 5: a tracker whose search band holds no resonance says so and publishes
//! no notch for it. Eq 35's trackers (started at 40 and 65 Hz, ±10 Hz) on the `hydraulic`
//! plant, whose only peak is near 84 Hz: both find nothing by their second window, the
//! summary says which, and from then on no section the controller applies notches anything;
//! on eq 35 both find theirs.
//!
//! `cargo test --release -p shaketable-tests --test e2e no_mode:: -- --nocapture 2>&1 | grep RESULT`

use shaketable::config::RunConfig;
use shaketable::sim::Simulation;

/// |H| of a section at `f_hz` (eq 21's biquad, written out: an independent closed form).
fn gain(c: &protocol::BiquadCoeffs, f_hz: f64, period_s: f64) -> f64 {
    let w = core::f64::consts::TAU * f_hz * period_s;
    // Σ b_k z⁻ᵏ at z = e^{jω}, as (re, im).
    let at = |b: [f64; 3]| {
        (0..3).fold((0.0, 0.0), |(re, im), k| {
            let phi = -(k as f64) * w;
            (re + b[k] * phi.cos(), im + b[k] * phi.sin())
        })
    };
    let (nr, ni) = at([c.alpha2, c.alpha1, c.alpha0]);
    let (dr, di) = at([1.0, c.beta1, c.beta0]);
    ((nr * nr + ni * ni) / (dr * dr + di * di)).sqrt()
}

/// Runs `cfg`; returns the summary, the deepest cut any applied section made on 1–200 Hz
/// from 1 s on (the least |H|; 1: no section notched anything) and the last time a section
/// cut anything, s.
fn run(cfg: &RunConfig) -> (shaketable::summary::Summary, f64, f64) {
    let mut sim = Simulation::new(cfg).unwrap();
    let period_s = 1.0 / cfg.rate_hz;
    let (mut least, mut last_cut_s): (f64, f64) = (1.0, 0.0);
    for i in 1..=(cfg.cycles() / 100) {
        sim.run(100, |_| {});
        let t = i as f64 * 100.0 * period_s;
        let set = sim.controller().notches().active();
        let mut cut: f64 = 1.0;
        for c in &set.sections[..set.count as usize] {
            for f in (1..=200).map(|f| f as f64) {
                cut = cut.min(gain(c, f, period_s));
            }
        }
        if cut < 0.999 {
            last_cut_s = t;
        }
        if t >= 1.0 {
            least = least.min(cut);
        }
    }
    (sim.summary(), least, last_cut_s)
}

#[test]
fn trackers_in_bands_without_a_resonance_find_nothing_and_notch_nothing() {
    let _machine = shaketable_tests::procs::shared();
    let mut cfg = RunConfig::default();
    cfg.plant.model = plant_sim::ModelKind::Hydraulic;
    let (s, least, last_cut_s) = run(&cfg);
    eprintln!(
        "RESULT eq 35's trackers on hydraulic (peak {:.2} Hz): estimates {:?} Hz, found {:?}; a section notched until {last_cut_s:.2} s (the trackers' second window), least |H| of any applied section from 1 s {least:.4}",
        s.resonances_true_hz[0], s.resonances_estimated_hz, s.resonances_found
    );
    assert_eq!(s.resonances_found, ["nothing", "nothing"]);
    // Until its band is judged (from cold, the second window, 0.9 s) a tracker's notch
    // stands at its estimate, as in the paper's method; from then on no applied section
    // cuts anything (a depth-1 notch is H = 1 to rounding).
    assert!(last_cut_s <= 1.0, "{last_cut_s}");
    assert!(least > 0.999, "{least}");
    assert!(s.render().contains("found nothing: tracker 1, 2"));
    // Eq 35: both trackers find their modes, and their notches stay applied.
    let (s, least, last_cut_s) = run(&RunConfig::default());
    assert_eq!(s.resonances_found, ["found", "found"]);
    assert!(
        least < 0.1 && last_cut_s >= cfg.duration_s - 0.01,
        "{least} {last_cut_s}"
    );
}
