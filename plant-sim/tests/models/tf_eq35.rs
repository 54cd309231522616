//! Eq 35 discretised by the model against G(jω) of eq 35 evaluated here independently.

use nalgebra::Complex;
use plant_sim::tf::{Mode, TfConfig, TfModel, TfState};
use plant_sim::{ConfigError, ModelKind, Plant, PlantConfig};
use std::f64::consts::{PI, TAU};

type C64 = Complex<f64>;

/// Eq 35 as printed, times the unit-DC-gain factor (2π39)²(2π65)²/(2π60)².
fn eq35(f_hz: f64) -> C64 {
    let s = C64::new(0.0, TAU * f_hz);
    let w = |f: f64| TAU * f;
    let num = s * s + s * (2.0 * 0.01 * w(60.0)) + w(60.0).powi(2);
    let d1 = s * s + s * (2.0 * 0.035 * w(39.0)) + w(39.0).powi(2);
    let d2 = s * s + s * (2.0 * 0.05 * w(65.0)) + w(65.0).powi(2);
    let dc = w(39.0).powi(2) * w(65.0).powi(2) / w(60.0).powi(2);
    num / (d1 * d2) * dc
}

/// The staircase of a sampled sine has its fundamental scaled by sinc(ωT/2) and delayed by
/// T/2 (the zero-order hold); the sampled output then follows G(jω) times that.
fn zoh_fundamental(f_hz: f64, period_s: f64) -> C64 {
    let x = PI * f_hz * period_s;
    C64::from_polar(x.sin() / x, -x)
}

/// Amplitude and phase of the steady-state response to a unit sine, by least squares
/// over whole periods after the transient (the slowest pole decays with τ = 0.12 s).
fn simulated_response(model: &TfModel, f_hz: f64, period_s: f64) -> C64 {
    let mut x = TfState::zeros();
    let w = TAU * f_hz;
    let settle = (2.5 / period_s) as usize;
    let cycles_per_period = 1.0 / (f_hz * period_s);
    let periods = (0.5 * f_hz).ceil().max(1.0);
    let window = (periods * cycles_per_period).round() as usize;
    let (mut ss, mut sc, mut cc, mut ys, mut yc) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for k in 0..settle + window {
        let t = k as f64 * period_s;
        let (y, _, _) = model.outputs(&x, 0.0);
        if k >= settle {
            let (s, c) = (w * t).sin_cos();
            ss += s * s;
            sc += s * c;
            cc += c * c;
            ys += y * s;
            yc += y * c;
        }
        model.step(&mut x, (w * t).sin());
    }
    // y ≈ p sin + q cos, i.e. y = |H| sin(ωt + φ) with H = p + j q.
    let det = ss * cc - sc * sc;
    let p = (ys * cc - yc * sc) / det;
    let q = (yc * ss - ys * sc) / det;
    C64::new(p, q)
}

#[test]
fn steady_state_sine_matches_eq35_within_half_percent_and_half_degree() {
    let period_s = 1e-4;
    let model = TfModel::new(&TfConfig::paper_eq35(), period_s, "plant.tf").unwrap();
    let freqs: Vec<f64> = (0..24)
        .map(|i| 2.0 * (400.0f64 / 2.0).powf(i as f64 / 23.0))
        .collect();
    let mut extra = vec![38.9, 60.0, 66.3];
    extra.extend(freqs);
    for f in extra {
        let expected = eq35(f) * zoh_fundamental(f, period_s);
        let got = simulated_response(&model, f, period_s);
        let mag_err = (got.norm() / expected.norm() - 1.0).abs();
        let phase_err = ((got / expected).arg()).to_degrees().abs();
        assert!(
            mag_err < 0.005,
            "{f} Hz: |G| off by {:.3} %",
            100.0 * mag_err
        );
        assert!(phase_err < 0.5, "{f} Hz: phase off by {phase_err:.3} deg");
    }
}

#[test]
fn peaks_at_38_9_and_66_3_hz_dip_at_60_hz() {
    let period_s = 1e-4;
    let model = TfModel::new(&TfConfig::paper_eq35(), period_s, "plant.tf").unwrap();
    let mags: Vec<(f64, f64)> = (0..=16_000)
        .map(|i| {
            let f = 20.0 + i as f64 * 0.005;
            (
                f,
                (model.discrete_response(f) / zoh_fundamental(f, period_s)).norm(),
            )
        })
        .collect();
    let mut peaks = Vec::new();
    let mut dips = Vec::new();
    for w in mags.windows(3) {
        if w[1].1 > w[0].1 && w[1].1 > w[2].1 {
            peaks.push(w[1].0);
        }
        if w[1].1 < w[0].1 && w[1].1 < w[2].1 {
            dips.push(w[1].0);
        }
    }
    assert_eq!(peaks.len(), 2, "{peaks:?}");
    assert_eq!(dips.len(), 1, "{dips:?}");
    assert!((peaks[0] - 38.9).abs() <= 0.1, "{peaks:?}");
    assert!((peaks[1] - 66.3).abs() <= 0.1, "{peaks:?}");
    assert!((dips[0] - 60.0).abs() <= 0.1, "{dips:?}");
    // And unit DC gain.
    assert!((model.discrete_response(0.01).norm() - 1.0).abs() < 1e-6);
}

#[test]
fn coefficient_form_equals_factored_form() {
    // Eq 35 multiplied out by hand (numpy.polymul of the printed factors), unit DC gain.
    let w = |f: f64| TAU * f;
    let d1 = [1.0, 2.0 * 0.035 * w(39.0), w(39.0).powi(2)];
    let d2 = [1.0, 2.0 * 0.05 * w(65.0), w(65.0).powi(2)];
    let den = vec![
        d1[0] * d2[0],
        d1[0] * d2[1] + d1[1] * d2[0],
        d1[0] * d2[2] + d1[1] * d2[1] + d1[2] * d2[0],
        d1[1] * d2[2] + d1[2] * d2[1],
        d1[2] * d2[2],
    ];
    let cfg = TfConfig {
        num: vec![1.0, 2.0 * 0.01 * w(60.0), w(60.0).powi(2)],
        den,
        dc_gain: Some(1.0),
        poles: vec![],
        zeros: vec![],
    };
    let a = TfModel::new(&cfg, 1e-4, "plant.tf").unwrap();
    let b = TfModel::new(&TfConfig::paper_eq35(), 1e-4, "plant.tf").unwrap();
    for f in [1.0, 10.0, 39.0, 60.0, 65.0, 200.0] {
        let (ra, rb) = (a.discrete_response(f), b.discrete_response(f));
        assert!((ra - rb).norm() / rb.norm() < 1e-7, "{f} Hz");
    }
    let fa: Vec<f64> = a.resonances().as_slice().iter().map(|r| r.f_hz).collect();
    assert!(
        (fa[0] - 39.0).abs() < 1e-6 && (fa[1] - 65.0).abs() < 1e-6,
        "{fa:?}"
    );
}

#[test]
fn unstable_or_improper_transfer_functions_are_rejected_by_field() {
    let tf = |num: Vec<f64>, den: Vec<f64>| TfConfig {
        num,
        den,
        dc_gain: None,
        poles: vec![],
        zeros: vec![],
    };
    let err = |cfg: TfConfig| {
        TfModel::new(&cfg, 1e-4, "plant.tf")
            .unwrap_err()
            .to_string()
    };
    let e = err(tf(vec![1.0], vec![1.0, -2.0, 100.0]));
    assert!(e.contains("plant.tf.den") && e.contains("unstable"), "{e}");
    let e = err(tf(vec![1.0, 1.0], vec![1.0, 2.0, 100.0]));
    assert!(e.contains("plant.tf.num"), "{e}");
    let e = err(tf(vec![1.0], vec![1.0, f64::NAN, 100.0]));
    assert!(e.contains("plant.tf.den[1]"), "{e}");
    let mut c = TfConfig::paper_eq35();
    c.poles[1].zeta = -0.05;
    let e = err(c);
    assert!(e.contains("plant.tf.poles[1].zeta"), "{e}");
}

/// Largest second difference of the exact table displacement (a jump shows as a spike),
/// for a 30 Hz drive.
fn largest_kink_m(cfg: &PlantConfig, cycles: usize, mut at: impl FnMut(usize, &Plant)) -> f64 {
    let mut plant = Plant::new(cfg, 10_000.0).unwrap();
    let (mut y1, mut y2) = (0.0, 0.0);
    let mut max_kink: f64 = 0.0;
    for k in 0..cycles {
        let t = k as f64 * 1e-4;
        plant.step(0.5 * (TAU * 30.0 * t).sin());
        let y = plant.exact().displacement_m;
        if k > 2 {
            max_kink = max_kink.max((y - 2.0 * y1 + y2).abs());
        }
        (y2, y1) = (y1, y);
        at(k, &plant);
    }
    max_kink
}

#[test]
fn pole_drift_moves_the_truth_without_a_jump_in_the_table() {
    let drifting: PlantConfig = toml::from_str(
        r#"
        model = "paper-eq35"
        [[schedule]]
        param = "pole_f_hz"
        index = 0
        at_s = 0.5
        to = 45.0
        ramp_s = 2.0
        [[schedule]]
        param = "pole_f_hz"
        index = 1
        at_s = 2.7583
        to = 61.0
        "#,
    )
    .unwrap();
    let steady = PlantConfig::default();
    let baseline = largest_kink_m(&steady, 30_000, |_, _| {});
    let mut truth = Vec::new();
    let drift = largest_kink_m(&drifting, 30_000, |k, p| {
        if k == 14_999 || k == 29_999 {
            truth.push(
                p.resonances()
                    .as_slice()
                    .iter()
                    .map(|r| r.f_hz)
                    .collect::<Vec<_>>(),
            );
        }
    });
    assert!(
        (truth[0][0] - 42.0).abs() < 0.01,
        "mid-ramp truth {truth:?}"
    );
    assert_eq!(truth[1], vec![45.0, 61.0]);
    // 2000 re-discretisations and one 5 Hz step of a mode: the largest kink stays that of
    // the steady plant (a jump at a re-discretisation would show as a spike).
    assert!(
        drift < 1.1 * baseline,
        "drift {drift:e} m vs steady {baseline:e} m"
    );
}

#[test]
fn plant_config_rejects_unknown_keys_and_names_the_field() {
    let e = toml::from_str::<PlantConfig>("model = \"paper-eq35\"\nbogus = 1\n").unwrap_err();
    assert!(e.to_string().contains("bogus"), "{e}");
    let e = toml::from_str::<PlantConfig>("model = \"nope\"\n").unwrap_err();
    assert!(e.to_string().contains("nope"), "{e}");
    let cfg = PlantConfig {
        model: ModelKind::Tf,
        tf: TfConfig {
            poles: vec![Mode {
                f_hz: 40.0,
                zeta: 0.05,
            }],
            num: vec![1.0],
            ..TfConfig::paper_eq35()
        },
        ..PlantConfig::default()
    };
    match Plant::new(&cfg, 1e4).unwrap_err() {
        ConfigError::Invalid { field, .. } => assert_eq!(field, "plant.tf"),
        e => panic!("{e}"),
    }
}

/// Eq 35 with a third pole pair at 50 Hz (ζ 0.03) and a zero pair at the same frequency,
/// whose damping the schedule raises from the pole's (the mode hidden) to 0.5 and back.
const APPEARING: &str = r#"
    model = "tf"
    [tf]
    dc_gain = 1.0
    poles = [{ f_hz = 39.0, zeta = 0.035 }, { f_hz = 50.0, zeta = 0.03 }, { f_hz = 65.0, zeta = 0.05 }]
    zeros = [{ f_hz = 50.0, zeta = 0.03 }, { f_hz = 60.0, zeta = 0.01 }]
    [[schedule]]
    param = "zero_zeta"
    index = 0
    at_s = 0.5
    to = 0.5
    ramp_s = 0.2
    [[schedule]]
    param = "zero_zeta"
    index = 0
    at_s = 1.5
    to = 0.03
    "#;

#[test]
fn a_zero_whose_damping_grows_makes_a_hidden_mode_appear_and_fade() {
    let cfg: PlantConfig = toml::from_str(APPEARING).unwrap();
    let truths =
        |p: &Plant| -> Vec<f64> { p.resonances().as_slice().iter().map(|r| r.f_hz).collect() };
    let mut plant = Plant::new(&cfg, 10_000.0).unwrap();
    // The model's eq 35 (with its drive gain) is checked against eq 35 above.
    let eq35_plant = Plant::new(&PlantConfig::default(), 10_000.0).unwrap();
    let eq35 = |f: f64| eq35_plant.motion_response(f, 0);
    assert_eq!(truths(&plant), vec![39.0, 65.0], "hidden at the start");
    // Hidden, the plant is eq 35: the factor cancels at every frequency.
    for f in [20.0, 45.0, 50.0, 55.0, 80.0] {
        let g = plant.motion_response(f, 0);
        assert!(
            (g - eq35(f)).norm() <= 1e-9 * eq35(f).norm(),
            "{f} Hz: {g} vs {}",
            eq35(f)
        );
    }
    let mut at = Vec::new();
    for k in 0..20_000 {
        plant.step(0.0);
        if k == 9_999 || k == 19_999 {
            at.push((truths(&plant), plant.motion_response(50.0, 0)));
        }
    }
    // Appeared: |G| at 50 Hz rises by ζ_z/ζ_p = 0.5/0.03 over eq 35's (closed form of the
    // factor (s² + 2ζ_z ω s + ω²)/(s² + 2ζ_p ω s + ω²) at s = jω).
    assert_eq!(at[0].0, vec![39.0, 50.0, 65.0]);
    let rise = at[0].1.norm() / eq35(50.0).norm();
    assert!((rise - 0.5 / 0.03).abs() < 1e-6 * rise, "rise {rise}");
    // Faded: hidden again, eq 35 again.
    assert_eq!(at[1].0, vec![39.0, 65.0]);
    assert!((at[1].1 - eq35(50.0)).norm() <= 1e-9 * eq35(50.0).norm());
    // The table moves on without a jump, through the ramp and the step: the largest kink
    // is within 1.5× the steady plant's (measured 1.47×, from the step, where the
    // acceleration stays continuous and its rate steps: a zero's damping sets the third
    // Markov parameter; through a 0.2 s ramp instead, under 1.1×). (Before the zero kept the state of the observable form, the
    // observability matrix of the cancelled pair made a jump of 50 m/s² at the first
    // change; keeping the state of the controllable form, where a zero moves C, 0.55 mm
    // steps through the ramp and 0.1 m at the step.)
    let mut steady = cfg.clone();
    steady.schedule.clear();
    let baseline = largest_kink_m(&steady, 20_000, |_, _| {});
    let kink = largest_kink_m(&cfg, 20_000, |_, _| {});
    assert!(kink < 1.5 * baseline, "{kink:e} m vs steady {baseline:e} m");
    let mut bad = cfg.clone();
    bad.schedule[0].to = -0.1;
    let e = Plant::new(&bad, 10_000.0).unwrap_err().to_string();
    assert!(e.contains("plant.schedule[0].to"), "{e}");
}
