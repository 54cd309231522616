//! ns per plant step, beside a bare nalgebra matrix–vector multiply of the same state size.
//!
//! `cargo bench -p plant-sim --bench plant_step`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{SMatrix, SVector};
use plant_sim::hydraulic::{HydraulicModel, HydraulicParams, HydraulicState};
use plant_sim::tf::{TfConfig, TfModel, TfState};
use plant_sim::{ModelKind, Plant, PlantConfig};

fn baseline(c: &mut Criterion) {
    let m7 = SMatrix::<f64, 7, 7>::from_fn(|i, j| 1.0 / (1.0 + (i + 2 * j) as f64));
    let mut v7 = SVector::<f64, 7>::from_element(0.5);
    c.bench_function("baseline/nalgebra_matvec_7x7", |b| {
        b.iter(|| {
            v7 = black_box(&m7) * black_box(v7) * 0.5;
        })
    });
    let m4 = SMatrix::<f64, 4, 4>::from_fn(|i, j| 1.0 / (1.0 + (i + 2 * j) as f64));
    let mut v4 = SVector::<f64, 4>::from_element(0.5);
    c.bench_function("baseline/nalgebra_matvec_4x4", |b| {
        b.iter(|| {
            v4 = black_box(&m4) * black_box(v4) * 0.5;
        })
    });
}

fn models(c: &mut Criterion) {
    let hyd = HydraulicModel::new(HydraulicParams::default()).unwrap();
    let mut x = HydraulicState::zeros();
    let mut k = 0u32;
    for (rate, substeps) in [(10_000.0, 1u32), (1_000.0, 10)] {
        c.bench_function(
            &format!("hydraulic/step_{rate}hz_{substeps}_substeps"),
            |b| {
                b.iter(|| {
                    k = k.wrapping_add(1);
                    let i = if k & 512 == 0 { 0.02 } else { -0.02 };
                    hyd.advance(black_box(&mut x), i, 1.0 / rate, substeps);
                })
            },
        );
    }
    let tf = TfModel::new(&TfConfig::paper_eq35(), 1e-4, "plant.tf").unwrap();
    let mut xt = TfState::zeros();
    c.bench_function("tf/eq35_step_4th_order", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let u = if k & 512 == 0 { 0.2 } else { -0.2 };
            tf.step(black_box(&mut xt), u);
            black_box(tf.outputs(&xt, u));
        })
    });
}

fn plants(c: &mut Criterion) {
    for kind in [ModelKind::PaperEq35, ModelKind::Hydraulic] {
        let cfg = PlantConfig {
            model: kind,
            ..PlantConfig::default()
        };
        let mut plant = Plant::new(&cfg, 10_000.0).unwrap();
        let mut k = 0u32;
        c.bench_function(&format!("plant/{kind:?}_sample_and_step_10khz"), |b| {
            b.iter(|| {
                k = k.wrapping_add(1);
                let m = plant.sample();
                let u = if k & 512 == 0 { 0.2 } else { -0.2 };
                plant.step(black_box(u + 1e-3 * m.acceleration_m_s2.clamp(-1.0, 1.0)));
            })
        });
    }
}

criterion_group!(benches, baseline, models, plants);
criterion_main!(benches);
