//! The margins of a loop with a closed form: a second-order plant ω²/(s² + 2ζωs + ω²)
//! under proportional displacement feedback, sampled through the zero-order hold. Its
//! discrete transfer function is written out here from the textbook ZOH formulas (not from
//! the plant code), P(z) = (b₁ z + b₀)/(z² + a₁ z + a₀), and the loop 1 + K P(z) = 0 goes
//! unstable at the smallest K > 0 that puts a pole on the unit circle:
//! a₀ + K b₀ = 1 (a complex pair) or 1 − a₁ + a₀ − K (b₁ − b₀) = 0 (a pole at z = −1).

use nalgebra::Complex;
use plant_sim::ModelKind;
use plant_sim::tf::{Mode, TfConfig};
use shaketable::config::RunConfig;
use shaketable::margins::linear::{LinearLoop, log_grid, margins};

type C = Complex<f64>;

const F_HZ: f64 = 40.0;
const ZETA: f64 = 0.05;
const RATE_HZ: f64 = 1000.0;

/// (b1, b0, a1, a0) of the ZOH discretisation at period T.
fn zoh(t: f64) -> (f64, f64, f64, f64) {
    let w = std::f64::consts::TAU * F_HZ;
    let wd = w * (1.0 - ZETA * ZETA).sqrt();
    let e = (-ZETA * w * t).exp();
    let (s, c) = (wd * t).sin_cos();
    let r = ZETA * w / wd;
    let b1 = 1.0 - e * (c + r * s);
    let b0 = e * e + e * (r * s - c);
    (b1, b0, -2.0 * e * c, e * e)
}

fn config(kdf: f64) -> RunConfig {
    let mut cfg = RunConfig {
        rate_hz: RATE_HZ,
        ..RunConfig::default()
    };
    cfg.plant.model = ModelKind::Tf;
    cfg.plant.tf = TfConfig {
        num: Vec::new(),
        den: Vec::new(),
        dc_gain: Some(1.0),
        poles: vec![Mode {
            f_hz: F_HZ,
            zeta: ZETA,
        }],
        zeros: Vec::new(),
    };
    cfg.plant.tf_drive_gain_m = 0.1;
    cfg.controller.tvc = controller::tvc::TvcConfig {
        kdr: 0.0,
        kvr: 0.0,
        kar: 0.0,
        kdf,
        kvf: 0.0,
        kaf: 0.0,
        velocity_crossover_hz: 5.0,
        displacement_crossover_hz: 0.0,
    };
    cfg
}

#[test]
fn gain_margin_phase_margin_and_stability_match_the_closed_form() {
    let t = 1.0 / RATE_HZ;
    let (b1, b0, a1, a0) = zoh(t);
    // K is the loop gain on P(z): kdf times the 0.1 m per unit drive.
    let k_complex = (1.0 - a0) / b0;
    let k_real = (1.0 - a1 + a0) / (b1 - b0);
    let k_crit = [k_complex, k_real]
        .into_iter()
        .filter(|k| *k > 0.0)
        .fold(f64::INFINITY, f64::min);
    let p = |z: C| (b1 * z + b0) / (z * z + a1 * z + a0);
    for k in [0.2, 0.5] {
        let model = LinearLoop::new(&config(k / 0.1), &[]).unwrap();
        let f = log_grid(0.1, 0.499 * RATE_HZ, 40_000);
        let l: Vec<C> = f.iter().map(|f| model.loop_gain(model.z_of(*f))).collect();
        // The plant code's response equals the textbook one.
        for (fi, li) in f.iter().zip(&l).step_by(997) {
            let want = k * p(model.z_of(*fi));
            assert!((li - want).norm() < 1e-9 * want.norm().max(1e-9), "{fi} Hz");
        }
        let m = margins(&f, &l);
        let gm = 20.0 * (k_crit / k).log10();
        assert!(
            (m.gain_margin_db.unwrap() - gm).abs() < 0.01,
            "K {k}: {m:?}, closed form {gm:.3} dB"
        );
        // Phase margin: where |K P| = 1 on the unit circle, by bisection on the closed form.
        let mag = |f: f64| (k * p(model.z_of(f))).norm();
        let (mut lo, mut hi) = (F_HZ, 0.499 * RATE_HZ);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mag(mid) > 1.0 { lo = mid } else { hi = mid }
        }
        let pm = 180.0 + (k * p(model.z_of(lo))).arg().to_degrees();
        assert!(
            (m.phase_margin_deg.unwrap() - pm).abs() < 0.05,
            "K {k}: {m:?}, closed form {pm:.3} deg at {lo:.3} Hz"
        );
        let stable = k < k_crit;
        assert_eq!(
            model.unstable_poles() == 0,
            stable,
            "K {k}, K_crit {k_crit}"
        );
        eprintln!(
            "RESULT second-order loop K {k}: gain margin {:.3} dB (closed form {gm:.3}), phase margin {:.3} deg (closed form {pm:.3}), unstable poles {}",
            m.gain_margin_db.unwrap(),
            m.phase_margin_deg.unwrap(),
            model.unstable_poles()
        );
    }
    // Past K_crit: the margin is negative and the poles are counted.
    let over = LinearLoop::new(&config(1.5 * k_crit / 0.1), &[]).unwrap();
    let f = log_grid(0.1, 0.499 * RATE_HZ, 40_000);
    let l: Vec<C> = f.iter().map(|f| over.loop_gain(over.z_of(*f))).collect();
    assert!(margins(&f, &l).gain_margin_db.unwrap() < 0.0);
    assert!(over.unstable_poles() > 0);
}
