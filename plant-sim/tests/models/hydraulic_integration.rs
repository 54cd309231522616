//! RK4 with sub-steps at loop rates 1 kHz and 20 kHz against a 1 MHz reference, the spool
//! against the closed-form step response of eq 4, and the fault latch.

use plant_sim::hydraulic::{HydraulicModel, HydraulicParams, HydraulicState};
use plant_sim::{Fault, ModelKind, Plant, PlantConfig};

/// Samples x_p and x_s every 1 ms for 0.4 s, stepping at `rate_hz` with sub-steps ≤ 100 µs.
fn trajectory(
    model: &HydraulicModel,
    x0: HydraulicState,
    current_a: f64,
    rate_hz: f64,
) -> Vec<[f64; 2]> {
    let per_ms = (rate_hz / 1000.0).round() as usize;
    let period = 1.0 / rate_hz;
    let substeps = (period / 1e-4).ceil().max(1.0) as u32;
    let mut x = x0;
    let mut out = vec![[x[3], x[5]]];
    for _ in 0..400 {
        for _ in 0..per_ms {
            model.advance(&mut x, current_a, period, substeps);
        }
        out.push([x[3], x[5]]);
    }
    out
}

fn worst_relative_error(a: &[[f64; 2]], reference: &[[f64; 2]]) -> f64 {
    (0..2)
        .map(|c| {
            let scale = reference.iter().map(|r| r[c].abs()).fold(0.0, f64::max);
            let err = a
                .iter()
                .zip(reference)
                .map(|(x, r)| (x[c] - r[c]).abs())
                .fold(0.0, f64::max);
            err / scale
        })
        .fold(0.0, f64::max)
}

#[test]
fn free_and_forced_responses_agree_with_a_1_mhz_reference_within_1_percent() {
    let model = HydraulicModel::new(HydraulicParams::default()).unwrap();
    // Free: specimen released 1 mm from equilibrium, valve closed.
    let mut free = HydraulicState::zeros();
    free[5] = 1e-3;
    // Forced: 20 % valve step from rest.
    let forced = HydraulicState::zeros();
    for (x0, current) in [(free, 0.0), (forced, 0.02)] {
        let reference = trajectory(&model, x0, current, 1e6);
        for rate in [1_000.0, 20_000.0] {
            let got = trajectory(&model, x0, current, rate);
            let e = worst_relative_error(&got, &reference);
            assert!(e < 0.01, "{rate} Hz: worst relative error {e:e}");
        }
        // The response is not trivially zero.
        assert!(reference.iter().any(|r| r[0].abs() > 1e-6));
    }
}

#[test]
fn spool_follows_the_closed_form_second_order_step_of_eq4() {
    let p = HydraulicParams::default();
    let model = HydraulicModel::new(p.clone()).unwrap();
    let (w, z, i) = (
        std::f64::consts::TAU * p.valve_natural_freq_hz,
        p.valve_damping,
        0.05,
    );
    let wd = w * (1.0 - z * z).sqrt();
    let mut x = HydraulicState::zeros();
    let dt = 1e-4;
    for k in 1..=200 {
        model.advance(&mut x, i, dt, 1);
        let t = k as f64 * dt;
        let exact = i
            * (1.0
                - (-z * w * t).exp()
                    * ((wd * t).cos() + z / (1.0 - z * z).sqrt() * (wd * t).sin()));
        assert!(
            (x[0] - exact).abs() < 1e-5 * i,
            "t = {t}: {} vs {exact}",
            x[0]
        );
    }
}

fn hydraulic_plant() -> Plant {
    let cfg = PlantConfig {
        model: ModelKind::Hydraulic,
        ..PlantConfig::default()
    };
    Plant::new(&cfg, 10_000.0).unwrap()
}

#[test]
fn nan_or_out_of_range_drive_closes_the_valve_and_latches_a_fault() {
    for (bad, fault) in [
        (f64::NAN, Fault::DriveNotFinite),
        (f64::INFINITY, Fault::DriveNotFinite),
        (1.5, Fault::DriveOutOfRange),
        (-1e300, Fault::DriveOutOfRange),
    ] {
        for mut plant in [
            hydraulic_plant(),
            Plant::new(&PlantConfig::default(), 1e4).unwrap(),
        ] {
            for _ in 0..500 {
                plant.step(0.3);
            }
            plant.step(bad);
            assert_eq!(plant.fault(), Some(fault));
            for _ in 0..20_000 {
                plant.step(0.3); // ignored while latched
            }
            let m = plant.sample();
            for v in [
                m.displacement_m,
                m.velocity_m_s,
                m.acceleration_m_s2,
                m.load_pressure_pa,
                m.spool_a,
            ] {
                assert!(v.is_finite());
            }
            // Valve closed: the table has stopped (velocity within noise).
            assert!(
                plant.exact().velocity_m_s.abs() < 1e-4,
                "{:?}",
                plant.exact()
            );
            plant.clear_fault();
            plant.step(0.3);
            assert_eq!(plant.fault(), None);
        }
    }
}

#[test]
fn bad_parameters_and_rates_name_the_field_and_the_range() {
    type Edit = Box<dyn Fn(&mut PlantConfig)>;
    let cases: Vec<(Edit, f64, &str)> = vec![
        (
            Box::new(|c| c.hydraulic.beta_e_pa = -1.0),
            1e4,
            "plant.hydraulic.beta_e_pa",
        ),
        (
            Box::new(|c| c.hydraulic.table_mass_kg = f64::NAN),
            1e4,
            "plant.hydraulic.table_mass_kg",
        ),
        (
            Box::new(|c| c.hydraulic.valve_damping = 0.0),
            1e4,
            "plant.hydraulic.valve_damping",
        ),
        (Box::new(|_| {}), 0.0, "rate_hz"),
        (Box::new(|_| {}), 1e9, "rate_hz"),
        (Box::new(|_| {}), f64::NAN, "rate_hz"),
        (
            Box::new(|c| c.max_substep_s = 0.0),
            1e4,
            "plant.max_substep_s",
        ),
    ];
    for (edit, rate, field) in cases {
        let mut cfg = PlantConfig {
            model: ModelKind::Hydraulic,
            ..PlantConfig::default()
        };
        edit(&mut cfg);
        let e = Plant::new(&cfg, rate).unwrap_err().to_string();
        assert!(
            e.starts_with(field) && e.contains("must be"),
            "{field}: {e}"
        );
    }
}

#[test]
fn same_seed_same_samples_bit_for_bit() {
    let run = |seed: u64| {
        let mut cfg = PlantConfig {
            model: ModelKind::Hydraulic,
            ..PlantConfig::default()
        };
        cfg.sensors.seed = seed;
        let mut plant = Plant::new(&cfg, 10_000.0).unwrap();
        (0..2000)
            .map(|k| {
                let m = plant.sample();
                plant.step(0.2 * (k as f64 * 0.01).sin());
                m.acceleration_m_s2.to_bits() ^ m.displacement_m.to_bits().rotate_left(7)
            })
            .collect::<Vec<u64>>()
    };
    assert_eq!(run(3), run(3));
    assert_ne!(run(3), run(4));
}

#[test]
fn stiffness_ramp_moves_the_specimen_mode() {
    let cfg: PlantConfig = toml::from_str(
        r#"
        model = "hydraulic"
        [hydraulic]
        b_n_s_m = 1000.0   # a lightly damped specimen (ζ 0.05), so its mode is a resonance
        [[schedule]]
        param = "specimen_stiffness_n_m"
        at_s = 0.1
        to = 3.4e6
        ramp_s = 0.5
        "#,
    )
    .unwrap();
    let mut plant = Plant::new(&cfg, 10_000.0).unwrap();
    let before = plant.resonances().as_slice()[0].f_hz;
    for _ in 0..7000 {
        plant.step(0.0);
    }
    let after = plant.resonances().as_slice()[0].f_hz;
    // Doubling K raises the specimen-dominated mode by roughly √2 (coupling shifts it a bit).
    assert!(
        after / before > 1.3 && after / before < 1.45,
        "{before} -> {after}"
    );
}
