//! Issue #32, item 5: a tracker whose search band holds no resonance says so and publishes
//! no notch for it. Eq 35's trackers (started at 40 and 65 Hz, ±10 Hz) on the `hydraulic`
//! plant, whose only peak is near 84 Hz: both find nothing by their second window, the
//! summary says which, and from then on no section the controller applies notches anything;
//! on eq 35 both find theirs. With a `[[detector.search]]` band, the trackers that found
//! nothing hand their search to its scouts: they go silent, and the scouts find the 84 Hz
//! mode and notch it before the tones end.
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

/// The deepest cut a section makes on 1–200 Hz (0.1 Hz grid): (least |H|, where, Hz).
fn deepest(c: &protocol::BiquadCoeffs, period_s: f64) -> (f64, f64) {
    (10..=2000)
        .map(|i| i as f64 * 0.1)
        .map(|f| (gain(c, f, period_s), f))
        .fold((1.0, 0.0), |a, b| if b.0 < a.0 { b } else { a })
}

/// What a run's applied sections did, sampled every 10 ms.
struct Cuts {
    /// The deepest cut any applied section made from 1 s on (1: none notched anything).
    least: f64,
    /// The last time a section cut anything, s.
    last_cut_s: f64,
    /// The first time a section cut deeper than −20 dB within 1 Hz of `near_hz`, s.
    first_near_s: Option<f64>,
    /// From 1 s on, the deepest cut (below −6 dB) farther than 1 Hz from `near_hz`:
    /// (|H|, Hz).
    elsewhere: Option<(f64, f64)>,
}

/// Runs `cfg`; returns the summary and what its applied sections cut.
fn run(cfg: &RunConfig, near_hz: f64) -> (shaketable::summary::Summary, Cuts) {
    let mut sim = Simulation::new(cfg).unwrap();
    let period_s = 1.0 / cfg.rate_hz;
    let mut cuts = Cuts {
        least: 1.0,
        last_cut_s: 0.0,
        first_near_s: None,
        elsewhere: None,
    };
    for i in 1..=(cfg.cycles() / 100) {
        sim.run(100, |_| {});
        let t = i as f64 * 100.0 * period_s;
        let set = sim.controller().notches().active();
        let mut cut: f64 = 1.0;
        for c in &set.sections[..set.count as usize] {
            let (h, at_hz) = deepest(c, period_s);
            cut = cut.min(h);
            if (at_hz - near_hz).abs() <= 1.0 {
                if h < 0.1 && cuts.first_near_s.is_none() {
                    cuts.first_near_s = Some(t);
                }
            } else if t >= 1.0 && h < 0.5 && cuts.elsewhere.is_none_or(|(e, _)| h < e) {
                cuts.elsewhere = Some((h, at_hz));
            }
        }
        if cut < 0.999 {
            cuts.last_cut_s = t;
        }
        if t >= 1.0 {
            cuts.least = cuts.least.min(cut);
        }
    }
    (sim.summary(), cuts)
}

#[test]
fn trackers_in_bands_without_a_resonance_find_nothing_and_notch_nothing() {
    let _machine = shaketable_tests::procs::shared();
    let mut cfg = RunConfig::default();
    cfg.plant.model = plant_sim::ModelKind::Hydraulic;
    let (
        s,
        Cuts {
            least, last_cut_s, ..
        },
    ) = run(&cfg, 0.0);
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
    let (
        s,
        Cuts {
            least, last_cut_s, ..
        },
    ) = run(&RunConfig::default(), 0.0);
    assert_eq!(s.resonances_found, ["found", "found"]);
    assert!(
        least < 0.1 && last_cut_s >= cfg.duration_s - 0.01,
        "{least} {last_cut_s}"
    );
}

#[test]
fn trackers_that_found_nothing_hand_their_search_to_the_scouts_which_notch_the_mode() {
    let _machine = shaketable_tests::procs::shared();
    let mut cfg = RunConfig::default();
    cfg.plant.model = plant_sim::ModelKind::Hydraulic;
    cfg.detector.search = vec![detector::scout::SearchBand {
        lo_hz: 55.0,
        hi_hz: 95.0,
        spacing_hz: 5.0,
    }];
    let peak_hz = 83.82;
    let (s, cuts) = run(&cfg, peak_hz);
    let held = s.resonances_searched_hz.clone();
    eprintln!(
        "RESULT eq 35's trackers on hydraulic with a 55-95 Hz search band: found {:?}; the scouts hold {held:?} Hz (peak {:.2}); notched within 1 Hz of the peak from {:?} s, deepest cut elsewhere {:?}; whole-run max |a| {:.3} m/s2",
        s.resonances_found,
        s.resonances_true_hz[0],
        cuts.first_near_s,
        cuts.elsewhere,
        s.whole_run.acceleration_peak_m_s2
    );
    assert!((s.resonances_true_hz[0] - peak_hz).abs() < 0.01);
    assert_eq!(s.resonances_found, ["nothing", "nothing"]);
    assert_eq!(held.len(), 1, "{held:?}");
    assert!((held[0] - peak_hz).abs() <= 0.5, "{held:?}");
    // Found while the tones still play (they end at 1.5 s), and kept.
    assert!(
        cuts.first_near_s.is_some_and(|t| t < 1.5),
        "{:?}",
        cuts.first_near_s
    );
    assert!(cuts.last_cut_s >= cfg.duration_s - 0.01);
    // No notch where there is no peak, once the trackers' guesses are judged (0.9 s).
    assert!(cuts.elsewhere.is_none(), "{:?}", cuts.elsewhere);
    assert!(cuts.least < 0.1);
    // The scouts play no louder than the trackers did while a band is handed over: the
    // table's mode, unnotched until they find it, rang 1.05 m/s² without that.
    assert!(
        s.whole_run.acceleration_peak_m_s2 < 0.5,
        "{}",
        s.whole_run.acceleration_peak_m_s2
    );
    assert!(
        s.render()
            .contains(&format!("search bands hold [{:.2}] Hz", held[0]))
    );
}
