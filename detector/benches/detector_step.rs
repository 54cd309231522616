//! ns per detector cycle per tracker, beside one bare biquad section in the same run.
//!
//! `cargo bench -p shaketable-detector --bench detector_step`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use dsp::biquad::Df1State;
use shaketable_detector::design::bandpass;
use shaketable_detector::scout::SearchBand;
use shaketable_detector::tracker::ModeConfig;
use shaketable_detector::{Detector, DetectorConfig, DetectorInput};

fn benches(c: &mut Criterion) {
    let coeffs = bandpass(40.0, 8.0, 1e-4);
    let mut st = Df1State::default();
    let mut j = 0u32;
    c.bench_function("baseline/one_biquad_df1", |b| {
        b.iter(|| {
            // A sawtooth inside the pass band (an alternating input would decay to denormals).
            j = (j + 1) % 250;
            black_box(st.process(black_box(&coeffs), f64::from(j) * 1e-3))
        })
    });
    let input = |k: u64| {
        let t = k as f64 * 1e-4;
        DetectorInput {
            acceleration_m_s2: (251.0 * t).sin() + 0.3 * (400.0 * t).sin(),
            reference_m_s2: 0.0,
            drive: 1e-3 * (251.0 * t).cos(),
            test_level: true,
        }
    };
    // n trackers, and with `scouts`, a search band 80–96 Hz of two scouts beside them.
    for (n, scouts) in [(1usize, false), (2, false), (4, false), (2, true)] {
        let cfg = DetectorConfig {
            modes: (0..n)
                .map(|i| ModeConfig {
                    expected_hz: 30.0 + 20.0 * i as f64,
                    search_hz: 8.0,
                    spacing_hz: None,
                })
                .collect(),
            search: if scouts {
                vec![SearchBand {
                    lo_hz: 80.0,
                    hi_hz: 96.0,
                    spacing_hz: 4.0,
                }]
            } else {
                Vec::new()
            },
            ..DetectorConfig::default()
        };
        let mut det = Detector::new(&cfg, 10_000.0).unwrap();
        let mut k = 0u64;
        if scouts {
            // The scouts wake once the trackers are calibrated.
            while det.scouts().iter().any(|s| s.resting) && k < 600_000 {
                k += 1;
                det.step(k, &input(k));
            }
            assert!(
                det.scouts().iter().all(|s| !s.resting),
                "the scouts never woke"
            );
        }
        let name = if scouts {
            format!("detector/step_{n}_trackers_2_scouts")
        } else {
            format!("detector/step_{n}_trackers")
        };
        c.bench_function(&name, |b| {
            b.iter(|| {
                k += 1;
                black_box(det.step(k, black_box(&input(k))))
            })
        });
    }
}

/// The default detector once its tones stopped, locked onto a 40 Hz sine reference: the
/// reference probe's cycle (two band-passes for each of two signals, a phasor, three sums).
fn probe(c: &mut Criterion) {
    // The sine's probe alone (the band probes are `band_probes`'s row).
    let cfg = DetectorConfig {
        excite_until_s: 0.1,
        broadband_probe: false,
        ..DetectorConfig::default()
    };
    let mut det = Detector::new(&cfg, 10_000.0).unwrap();
    let input = |k: u64| {
        let w = core::f64::consts::TAU * 40.0 * k as f64 * 1e-4;
        DetectorInput {
            acceleration_m_s2: 3.1 * (w + 0.2).sin(),
            reference_m_s2: 3.0 * w.sin(),
            drive: 6e-5 * (w - 0.6).sin(),
            test_level: true,
        }
    };
    let mut k = 0u64;
    while det.probe_locked_hz().is_none() && k < 100_000 {
        k += 1;
        det.step(k, &input(k));
    }
    assert!(det.probe_locked_hz().is_some(), "the probe never locked");
    c.bench_function("detector/step_reference_probe", |b| {
        b.iter(|| {
            k += 1;
            black_box(det.step(k, black_box(&input(k))))
        })
    });
}

/// The default detector once its tones stopped, under a record-like reference (a sum of
/// incommensurate tones across both bands): each of the two trackers' band probes (four
/// band-pass stages on each of r, a and u, the one-tone sums, and the pole pair's fit one
/// sample in ten).
fn band_probes(c: &mut Criterion) {
    let cfg = DetectorConfig {
        excite_until_s: 0.1,
        ..DetectorConfig::default()
    };
    let mut det = Detector::new(&cfg, 10_000.0).unwrap();
    let input = |k: u64| {
        let t = k as f64 * 1e-4;
        let r: f64 = [
            (3.1, 1.0),
            (17.3, 0.3),
            (37.7, 0.05),
            (41.9, 0.05),
            (63.1, 0.02),
        ]
        .iter()
        .map(|(f, a)| a * (core::f64::consts::TAU * f * t).sin())
        .sum();
        DetectorInput {
            acceleration_m_s2: 0.98 * r,
            reference_m_s2: r,
            drive: 1e-3 * r,
            test_level: true,
        }
    };
    let mut k = 0u64;
    for _ in 0..20_000 {
        k += 1;
        det.step(k, &input(k));
    }
    assert!(det.probe_locked_hz().is_none(), "no steady sine here");
    c.bench_function("detector/step_band_probes", |b| {
        b.iter(|| {
            k += 1;
            black_box(det.step(k, black_box(&input(k))))
        })
    });
}

criterion_group!(group, benches, probe, band_probes);
criterion_main!(group);
