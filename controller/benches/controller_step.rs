//! ns per controller cycle (reference + input filter + TVC + 4 notches + excitation),
//! beside one bare biquad section measured in the same run.
//!
//! `cargo bench -p shaketable-controller --bench controller_step`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use protocol::{BiquadCoeffs, ExcitationComponent, ExcitationPlan, NotchSet};
use shaketable_controller::biquad::Df1State;
use shaketable_controller::{Controller, ControllerConfig, Feedback};

fn notch(f_hz: f64) -> BiquadCoeffs {
    let o = (std::f64::consts::PI * f_hz * 1e-4).tan();
    let (xi, a) = (0.08, 0.02);
    let d = 1.0 + 2.0 * xi * o + o * o;
    BiquadCoeffs {
        alpha2: (1.0 + 2.0 * xi * a * o + o * o) / d,
        alpha1: 2.0 * (o * o - 1.0) / d,
        alpha0: (1.0 - 2.0 * xi * a * o + o * o) / d,
        beta1: 2.0 * (o * o - 1.0) / d,
        beta0: (1.0 - 2.0 * xi * o + o * o) / d,
    }
}

fn benches(c: &mut Criterion) {
    let coeffs = notch(39.0);
    let mut st = Df1State::default();
    let mut x = 0.1f64;
    c.bench_function("baseline/one_biquad_df1", |b| {
        b.iter(|| {
            x = -x;
            black_box(st.process(black_box(&coeffs), x))
        })
    });

    let mut ctl = Controller::new(&ControllerConfig::default(), 1e-4, None).unwrap();
    let mut set = NotchSet {
        count: 4,
        ..NotchSet::default()
    };
    for (i, f) in [39.0, 66.0, 80.0, 95.0].iter().enumerate() {
        set.sections[i] = notch(*f);
    }
    ctl.propose_notches(&set).unwrap();
    let mut plan = ExcitationPlan {
        count: 4,
        ..ExcitationPlan::default()
    };
    for (i, f) in [37.0, 41.0, 64.0, 68.0].iter().enumerate() {
        plan.components[i] = ExcitationComponent {
            f_hz: *f,
            amplitude: 1e-6,
            phase_rad: 0.0,
        };
    }
    ctl.propose_excitation(&plan);
    let mut k = 0u64;
    c.bench_function("controller/step_sine_tvc_4_notches_4_tones", |b| {
        b.iter(|| {
            k += 1;
            let fb = Feedback {
                displacement_m: 1e-4 * (k & 7) as f64,
                acceleration_m_s2: 0.01,
            };
            black_box(ctl.step(k, black_box(&fb)))
        })
    });
}

criterion_group!(group, benches);
criterion_main!(group);
