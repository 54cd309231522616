//! The hydraulic model linearised at rest against eq 12 and eq 6, each written out here
//! from the paper, not taken from the model.

use nalgebra::{Complex, DMatrix, DVector};
use plant_sim::hydraulic::{HydraulicModel, HydraulicParams, HydraulicState};

type C64 = Complex<f64>;

/// Eq 12 with its s¹ coefficient written K (the paper prints "+ s", which is dimensionally
/// wrong: every other denominator term is in kg·s^(n-2) units; the derivation below eq 11
/// gives K·s). `printed_s1 = true` evaluates the paper's printed form instead.
fn eq12(p: &HydraulicParams, s: C64, printed_s1: bool) -> C64 {
    let (m, ms, b, k, a) = (
        p.table_mass_kg,
        p.specimen_mass_kg,
        p.b_n_s_m,
        p.k_n_m,
        p.area_m2,
    );
    let kh = 4.0 * p.beta_e_pa * a * a / p.vt_m3;
    let kce = p.kc_m3_s_pa + p.ct_m3_s_pa;
    let num = (ms * s * s + b * s + k) * (p.kq_m3_s_a / a);
    let s1 = if printed_s1 { 1.0 } else { k };
    let den = s.powi(5) * (m * ms / kh)
        + s.powi(4) * (b * (m + ms) / kh + kce * m * ms / (a * a))
        + s.powi(3) * (k * (m + ms) / kh + kce * b * (m + ms) / (a * a) + ms)
        + s.powi(2) * (k * kce * (m + ms) / (a * a) + b)
        + s * s1;
    num / den
}

/// x_p / x_v of the linearised model: c (sI − A)⁻¹ b over the states after the valve.
fn linearised_response(model: &HydraulicModel, f_hz: f64) -> C64 {
    let (a, _) = model.linearise(&HydraulicState::zeros(), 0.0);
    // States 2..7 (p_L, x_p, v_p, x_s, v_s); input: the spool position x_v (column 0).
    let n = 5;
    let s = C64::new(0.0, std::f64::consts::TAU * f_hz);
    let m = DMatrix::from_fn(n, n, |i, j| {
        let d = if i == j { s } else { C64::new(0.0, 0.0) };
        d - C64::new(a[(i + 2, j + 2)], 0.0)
    });
    let b = DVector::from_fn(n, |i, _| C64::new(a[(i + 2, 0)], 0.0));
    let x = m.lu().solve(&b).expect("sI - A is regular on the jω axis");
    x[1]
}

fn log_frequencies(n: usize, lo: f64, hi: f64) -> impl Iterator<Item = f64> {
    (0..n).map(move |i| lo * (hi / lo).powf(i as f64 / (n - 1) as f64))
}

#[test]
fn linearised_model_equals_eq12_at_60_frequencies() {
    for params in [
        HydraulicParams::default(),
        HydraulicParams {
            table_mass_kg: 250.0,
            specimen_mass_kg: 120.0,
            k_n_m: 3.0e6,
            ..HydraulicParams::default()
        },
    ] {
        let model = HydraulicModel::new(params.clone()).unwrap();
        let mut worst: f64 = 0.0;
        for f in log_frequencies(60, 1.0, 500.0) {
            let expected = eq12(&params, C64::new(0.0, std::f64::consts::TAU * f), false);
            let got = linearised_response(&model, f);
            worst = worst.max((got - expected).norm() / expected.norm());
        }
        assert!(worst <= 1e-6, "worst relative error {worst:e}");
    }
}

#[test]
fn eq12_as_printed_is_not_the_model() {
    // Documents the misprint: with "+ s" in place of "+ K s" the response differs wildly.
    let p = HydraulicParams::default();
    let model = HydraulicModel::new(p.clone()).unwrap();
    let s = C64::new(0.0, std::f64::consts::TAU * 5.0);
    let printed = eq12(&p, s, true);
    let got = linearised_response(&model, 5.0);
    assert!((got - printed).norm() / printed.norm() > 0.5);
}

#[test]
fn flow_gains_equal_eq6_away_from_null() {
    // Eq 6 with C_d W / √ρ = K_q0 / √p_s (so that K_q(p_L = 0) is Table 2's value).
    let p = HydraulicParams::default();
    let model = HydraulicModel::new(p.clone()).unwrap();
    let g = 4.0 * p.beta_e_pa / p.vt_m3;
    for (x_v, p_l) in [(0.05, 4e6), (-0.05, 4e6), (0.08, -9e6), (-0.02, -1e6)] {
        let mut x = HydraulicState::zeros();
        x[0] = x_v;
        x[2] = p_l;
        let (a, _) = model.linearise(&x, x_v);
        let sgn: f64 = if x_v >= 0.0 { 1.0 } else { -1.0 };
        let drop = p.supply_pressure_pa - sgn * p_l;
        let cdw_over_sqrt_rho = p.kq_m3_s_a / p.supply_pressure_pa.sqrt();
        let kq = cdw_over_sqrt_rho * drop.sqrt();
        let kc = cdw_over_sqrt_rho * x_v.abs() / (2.0 * drop) * drop.sqrt();
        let dpl_dxv = a[(2, 0)];
        let dpl_dpl = a[(2, 2)];
        assert!(
            (dpl_dxv - g * kq).abs() / (g * kq) < 1e-6,
            "Kq at {x_v},{p_l}"
        );
        let expected = -g * (kc + p.kc_m3_s_pa + p.ct_m3_s_pa);
        assert!(
            (dpl_dpl - expected).abs() / expected.abs() < 1e-5,
            "Kc at {x_v},{p_l}"
        );
    }
}

#[test]
fn resonances_are_the_roots_of_eq12_denominator() {
    // Ground truth from the model's eigenvalues against the roots of eq 12's denominator
    // (companion matrix of the polynomial: a different matrix, the same modes).
    let p = HydraulicParams::default();
    let plant = plant_sim::Plant::new(
        &plant_sim::PlantConfig {
            model: plant_sim::ModelKind::Hydraulic,
            ..Default::default()
        },
        10_000.0,
    )
    .unwrap();
    let (m, ms, b, k, a) = (
        p.table_mass_kg,
        p.specimen_mass_kg,
        p.b_n_s_m,
        p.k_n_m,
        p.area_m2,
    );
    let kh = 4.0 * p.beta_e_pa * a * a / p.vt_m3;
    let kce = p.kc_m3_s_pa + p.ct_m3_s_pa;
    // s · (c5 s⁴ + c4 s³ + c3 s² + c2 s + K): roots of the quartic.
    let c = [
        m * ms / kh,
        b * (m + ms) / kh + kce * m * ms / (a * a),
        k * (m + ms) / kh + kce * b * (m + ms) / (a * a) + ms,
        k * kce * (m + ms) / (a * a) + b,
        k,
    ];
    let comp = DMatrix::from_fn(4, 4, |i, j| {
        if i == 0 {
            -c[j + 1] / c[0]
        } else if i == j + 1 {
            1.0
        } else {
            0.0
        }
    });
    let mut roots: Vec<(f64, f64)> = comp
        .complex_eigenvalues()
        .iter()
        .filter(|r| r.im > 0.0)
        .map(|r| (r.norm() / std::f64::consts::TAU, -r.re / r.norm()))
        .collect();
    roots.sort_by(|x, y| x.0.total_cmp(&y.0));
    // Both coupled modes lie in the paper's 20–100 Hz band; only the lightly damped one
    // (ζ < 0.15) counts as a resonance — the specimen mode has ζ 0.16.
    assert_eq!(roots.len(), 2, "{roots:?}");
    assert!(
        roots.iter().all(|r| (20.0..100.0).contains(&r.0)),
        "{roots:?}"
    );
    let light: Vec<_> = roots
        .iter()
        .filter(|r| r.1 < plant_sim::truth::RESONANCE_MAX_ZETA)
        .collect();
    let truth = plant.resonances().as_slice();
    assert_eq!(truth.len(), light.len(), "{truth:?} vs {roots:?}");
    for (t, r) in truth.iter().zip(light) {
        assert!((t.f_hz - r.0).abs() < 1e-6 * r.0, "{t:?} vs {r:?}");
        assert!((t.zeta - r.1).abs() < 1e-6, "{t:?} vs {r:?}");
    }
}
