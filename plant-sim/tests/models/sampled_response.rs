//! `Plant::sampled_response` (what the controller reads per unit drive, from the linearised
//! model in closed form) against the plant itself driven by a small sine: the steady-state
//! displacement and acceleration samples fitted by least squares over whole periods.

use nalgebra::Complex;
use plant_sim::sensors::{ChannelConfig, SensorConfig};
use plant_sim::{ModelKind, Plant, PlantConfig};
use std::f64::consts::TAU;

type C64 = Complex<f64>;

/// Noise and ADC off: the samples are the model's.
fn exact_sensors() -> SensorConfig {
    let ch = |fs: f64| ChannelConfig {
        noise_std: 0.0,
        full_scale: fs,
        adc_bits: 0,
    };
    SensorConfig {
        displacement: ch(10.0),
        velocity: ch(100.0),
        acceleration: ch(1e6),
        specimen_acceleration: ch(1e6),
        load_pressure: ch(1e12),
        spool: ch(10.0),
        ..SensorConfig::default()
    }
}

/// (displacement, acceleration) response to u = amp · sin(ωkT), fitted after `settle_s`.
fn simulated(cfg: &PlantConfig, rate_hz: f64, f_hz: f64, amp: f64, settle_s: f64) -> (C64, C64) {
    let mut plant = Plant::new(cfg, rate_hz).unwrap();
    let t = 1.0 / rate_hz;
    let w = TAU * f_hz;
    let settle = (settle_s * rate_hz) as usize;
    let window = ((0.5 * f_hz).ceil().max(1.0) / f_hz * rate_hz).round() as usize;
    let mut sums = [0.0; 7];
    for k in 0..settle + window {
        let m = plant.sample();
        if k >= settle {
            let (s, c) = (w * k as f64 * t).sin_cos();
            let d = m.displacement_m / amp;
            let a = m.acceleration_m_s2 / amp;
            sums[0] += s * s;
            sums[1] += s * c;
            sums[2] += c * c;
            sums[3] += d * s;
            sums[4] += d * c;
            sums[5] += a * s;
            sums[6] += a * c;
        }
        plant.step(amp * (w * k as f64 * t).sin());
    }
    let det = sums[0] * sums[2] - sums[1] * sums[1];
    let fit = |ys: f64, yc: f64| {
        C64::new(
            (ys * sums[2] - yc * sums[1]) / det,
            (yc * sums[0] - ys * sums[1]) / det,
        )
    };
    (fit(sums[3], sums[4]), fit(sums[5], sums[6]))
}

fn close(a: C64, b: C64, rel: f64) -> bool {
    (a - b).norm() <= rel * b.norm()
}

#[test]
fn eq35_table_reads_what_the_closed_form_says() {
    let cfg = PlantConfig {
        sensors: exact_sensors(),
        ..PlantConfig::default()
    };
    let plant = Plant::new(&cfg, 10_000.0).unwrap();
    for f in [2.0, 20.0, 38.9, 60.0, 66.3, 150.0, 400.0] {
        let (d, a) = plant.sampled_response(f);
        let (sd, sa) = simulated(&cfg, 10_000.0, f, 1e-3, 3.0);
        assert!(close(sd, d, 1e-6), "{f} Hz displacement: {sd} vs {d}");
        assert!(close(sa, a, 1e-6), "{f} Hz acceleration: {sa} vs {a}");
    }
}

#[test]
fn hydraulic_table_reads_the_linearised_eq12_at_small_amplitude() {
    let cfg = PlantConfig {
        model: ModelKind::Hydraulic,
        sensors: exact_sensors(),
        ..PlantConfig::default()
    };
    let plant = Plant::new(&cfg, 10_000.0).unwrap();
    // At 1e-4 of rated current the orifice stays near its linearisation point (the table's
    // integrator only adds a constant offset, orthogonal to the fit over whole periods).
    for f in [5.0, 28.0, 60.0, 84.0, 150.0, 400.0] {
        let (d, a) = plant.sampled_response(f);
        let (sd, sa) = simulated(&cfg, 10_000.0, f, 1e-4, 2.0);
        assert!(close(sa, a, 2e-3), "{f} Hz acceleration: {sa} vs {a}");
        assert!(close(sd, d, 2e-3), "{f} Hz displacement: {sd} vs {d}");
    }
}
