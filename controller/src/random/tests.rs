//! The random test against plants whose response is known in closed form, judged by an
//! estimate of its own (frames of another length, not aligned with the controller's).

use super::*;

const RATE_HZ: f64 = 2000.0;

fn flat(level: f64, lo: f64, hi: f64) -> Vec<PsdBreakpoint> {
    [lo, hi]
        .iter()
        .map(|&f| PsdBreakpoint {
            frequency_hz: f,
            psd_m2_s4_hz: Some(level),
            db_per_octave: None,
        })
        .collect()
}

fn test_of(profile: Vec<PsdBreakpoint>) -> RandomTest {
    RandomTest {
        lines: 200,
        ..RandomTest::new(profile)
    }
}

/// A peaking section H(s) = (s² + 2ζ_z ω s + ω²)/(s² + 2ζ_p ω s + ω²) by the bilinear
/// transform, prewarped at ω: |H| = ζ_z/ζ_p at f_hz, 1 far from it.
struct Peak {
    b: [f64; 3],
    a: [f64; 2],
    x: [f64; 2],
    y: [f64; 2],
}

impl Peak {
    fn new(f_hz: f64, zeta_z: f64, zeta_p: f64) -> Self {
        let w = core::f64::consts::TAU * f_hz;
        let k = w / (w / (2.0 * RATE_HZ)).tan();
        let (kk, w2) = (k * k, w * w);
        let a0 = kk + 2.0 * zeta_p * w * k + w2;
        Self {
            b: [
                (kk + 2.0 * zeta_z * w * k + w2) / a0,
                (2.0 * w2 - 2.0 * kk) / a0,
                (kk - 2.0 * zeta_z * w * k + w2) / a0,
            ],
            a: [
                (2.0 * w2 - 2.0 * kk) / a0,
                (kk - 2.0 * zeta_p * w * k + w2) / a0,
            ],
            x: [0.0; 2],
            y: [0.0; 2],
        }
    }

    fn step(&mut self, u: f64) -> f64 {
        let y = self.b[0] * u + self.b[1] * self.x[0] + self.b[2] * self.x[1]
            - self.a[0] * self.y[0]
            - self.a[1] * self.y[1];
        self.x = [u, self.x[0]];
        self.y = [y, self.y[0]];
        y
    }
}

/// Runs the test through `plant` (drive in, acceleration out, one cycle of delay) for at
/// most `seconds`; returns the measured acceleration by cycle and the control.
fn run(
    test: &RandomTest,
    seconds: f64,
    mut plant: impl FnMut(u64, f64) -> f64,
) -> (Vec<f64>, RandomControl) {
    let mut rc = RandomControl::new(test, 0.0, RATE_HZ).unwrap();
    let mut a = 0.0;
    let mut out = Vec::new();
    for k in 0..(seconds * RATE_HZ) as u64 {
        let r = rc.next(k, a);
        out.push(a);
        a = plant(k, r);
        if rc.ending_cycle().is_some_and(|e| k > e + rc.frame) || rc.aborted() {
            break;
        }
    }
    (out, rc)
}

/// An independent PSD: Hann segments of `len` samples half overlapping, each bin's DFT
/// summed directly at the frequencies asked (no FFT, no frame shared with the control).
fn psd_at(x: &[f64], len: usize, f_hz: &[f64]) -> Vec<f64> {
    let w: Vec<f64> = (0..len)
        .map(|n| {
            (core::f64::consts::PI * n as f64 / len as f64)
                .sin()
                .powi(2)
        })
        .collect();
    let u: f64 = w.iter().map(|v| v * v).sum();
    let mut out = vec![0.0; f_hz.len()];
    let mut segments = 0;
    let mut start = 0;
    while start + len <= x.len() {
        for (o, f) in out.iter_mut().zip(f_hz) {
            let step = C::from_polar(1.0, -core::f64::consts::TAU * f / RATE_HZ);
            let mut z = C::new(1.0, 0.0);
            let mut s = C::new(0.0, 0.0);
            for n in 0..len {
                s += z * (w[n] * x[start + n]);
                z *= step;
            }
            *o += 2.0 * s.norm_sqr() / (RATE_HZ * u);
        }
        segments += 1;
        start += len / 2;
    }
    out.iter().map(|v| v / segments as f64).collect()
}

fn judged(x: &[f64], rc: &RandomControl) -> Vec<f64> {
    let from = rc.equalised_cycle().unwrap() as usize;
    let to = rc.ending_cycle().unwrap() as usize;
    x[from..to].to_vec()
}

#[test]
fn into_a_unit_plant_the_drive_has_the_target_psd_and_rms() {
    // A shaped profile: +6 dB/oct 10–40 Hz, flat 0.04, −6 dB/oct 150–300 Hz.
    let profile = vec![
        PsdBreakpoint {
            frequency_hz: 10.0,
            psd_m2_s4_hz: Some(0.0025),
            db_per_octave: None,
        },
        PsdBreakpoint {
            frequency_hz: 40.0,
            psd_m2_s4_hz: None,
            db_per_octave: Some(6.0),
        },
        PsdBreakpoint {
            frequency_hz: 150.0,
            psd_m2_s4_hz: Some(0.04),
            db_per_octave: None,
        },
        PsdBreakpoint {
            frequency_hz: 300.0,
            psd_m2_s4_hz: None,
            db_per_octave: Some(-6.0),
        },
    ];
    let test = test_of(profile.clone());
    let (a, rc) = run(&test, 120.0, |_, r| r);
    assert_eq!(rc.abort(), None);
    let x = judged(&a, &rc);
    let target = Profile::new(&profile).unwrap();
    let ms: f64 = x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64;
    let rms = ms.sqrt();
    eprintln!(
        "RESULT unit plant: rms {rms:.4} against {:.4} m/s²",
        target.rms_m_s2()
    );
    assert!(
        (rms / target.rms_m_s2() - 1.0).abs() < 0.03,
        "rms {rms} against the profile's {}",
        target.rms_m_s2()
    );
    // Every 7th Hz from 13 to 293 Hz, on segments 1.37 of the control's frame.
    let f: Vec<f64> = (0..41).map(|i| 13.0 + 7.0 * i as f64).collect();
    let p = psd_at(&x, (1.37 * rc.frame as f64) as usize, &f);
    // About 120 dof per point (σ ≈ 0.56 dB): each within 2.5 dB (4.5σ); their mean, the
    // level's bias, within 0.5 dB (it is −0.36: the rms settles 2.4 % low, module docs).
    let db: Vec<f64> = f
        .iter()
        .zip(&p)
        .map(|(fi, pi)| 10.0 * (pi / target.level(*fi)).log10())
        .collect();
    for (fi, d) in f.iter().zip(&db) {
        assert!(d.abs() < 2.5, "{fi} Hz: {d:.2} dB");
    }
    let mean = db.iter().sum::<f64>() / db.len() as f64;
    eprintln!(
        "RESULT unit plant: independent estimate mean {mean:+.2} dB over {} points",
        db.len()
    );
    assert!(mean.abs() < 0.5, "{mean} dB");
    // 200 lines to 300 Hz: Δf 1.5 Hz, N = 1333.3 made even, lines 7·Δf to 200·Δf.
    let (df, n) = rc.resolution();
    assert_eq!((n, rc.lines()), (1334, 194));
    assert!((df - RATE_HZ / 1334.0).abs() < 1e-12);
}

#[test]
fn a_resonant_plant_is_equalised_within_3_db_on_95_percent_of_lines() {
    // +12 dB at 60 Hz (ζ 0.05), −9 dB at 140 Hz: what the drive must take out and add.
    let test = test_of(flat(0.04, 10.0, 200.0));
    let mut up = Peak::new(60.0, 0.2, 0.05);
    let mut down = Peak::new(140.0, 0.03, 0.085);
    let (a, rc) = run(&test, 200.0, |_, r| down.step(up.step(r)));
    assert_eq!(rc.abort(), None, "{:?}", rc.phase());
    let (psd, dof) = rc.control_psd();
    assert!(dof >= 120.0, "{dof}");
    let within = psd
        .iter()
        .zip(rc.target())
        .filter(|(p, t)| (10.0 * (*p / *t).log10()).abs() <= 3.0)
        .count();
    let share = within as f64 / psd.len() as f64;
    assert!(share >= 0.95, "{share}");
    let equalised_s =
        (rc.equalised_cycle().unwrap() - rc.test_level_cycle().unwrap()) as f64 / RATE_HZ;
    assert!(equalised_s < 20.0, "{equalised_s} s");
    // The independent estimate of the same window.
    let x = judged(&a, &rc);
    let f: Vec<f64> = (0..38).map(|i| 12.0 + 5.0 * i as f64).collect();
    let p = psd_at(&x, 1777, &f);
    let out: Vec<_> = f
        .iter()
        .zip(&p)
        .map(|(fi, pi)| (fi, 10.0 * (pi / 0.04).log10()))
        .filter(|(_, db)| db.abs() > 3.0)
        .collect();
    assert!(out.len() <= 1, "{out:?}");
    let rms = (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt();
    eprintln!(
        "RESULT resonant plant: {:.1} % of lines within 3 dB, {dof:.0} dof, equalised {equalised_s:.1} s after the test level, rms {rms:.4} against {:.4} m/s², independent estimate {} of {} points out",
        100.0 * share,
        (0.04f64 * 190.0).sqrt(),
        out.len(),
        f.len()
    );
    assert!((rms / (0.04f64 * 190.0).sqrt() - 1.0).abs() < 0.1, "{rms}");
    // And the drive did the work: near 60 Hz it is about 12 dB below the target.
    let i60 = (0..rc.lines())
        .find(|&i| (rc.line_hz(i) - 60.0).abs() < 0.5)
        .unwrap();
    let cut = 10.0 * (rc.drive_psd()[i60] / 0.04).log10();
    assert!((cut + 12.0).abs() < 2.5, "{cut} dB");
}

#[test]
fn a_plant_that_changes_after_equalisation_aborts_the_test_named() {
    // After equalisation the plant's gain rises 10 dB: the rms leaves ±3 dB.
    let test = test_of(flat(0.04, 10.0, 200.0));
    let mut jump_at = None;
    let (_, rc) = {
        let mut rc_equalised = None::<u64>;
        let _ = &mut rc_equalised;
        let mut rc = RandomControl::new(&test, 0.0, RATE_HZ).unwrap();
        let mut a = 0.0;
        let mut out = Vec::new();
        for k in 0..(200.0 * RATE_HZ) as u64 {
            let r = rc.next(k, a);
            out.push(a);
            if jump_at.is_none() && rc.equalised_cycle().is_some() {
                jump_at = Some(k + 2 * rc.frame);
            }
            let g = if jump_at.is_some_and(|j| k >= j) {
                3.162
            } else {
                1.0
            };
            a = g * r;
            if rc.aborted() {
                break;
            }
        }
        (out, rc)
    };
    match rc.abort() {
        Some(RandomAbort::Rms { db }) => assert!(db > 3.0, "{db}"),
        other => panic!("{other:?}"),
    }
    assert_eq!(rc.phase(), RandomPhase::Test);
}

#[test]
fn a_band_the_drive_cannot_reach_stops_the_test_as_not_equalised() {
    // Two wide dips at 170 Hz: 28 dB down or more from about 153 to 187 Hz, beyond the
    // drive's 20 dB of boost.
    let test = test_of(flat(0.04, 10.0, 200.0));
    let (mut d1, mut d2) = (Peak::new(170.0, 0.01, 0.5), Peak::new(170.0, 0.01, 0.5));
    let (_, rc) = run(&test, 200.0, |_, r| d2.step(d1.step(r)));
    assert_eq!(
        rc.abort(),
        Some(RandomAbort::NotEqualised { updates: 12 }),
        "{:?}",
        rc.phase()
    );
    assert_eq!(rc.equalised_cycle(), None);
}

#[test]
fn the_drive_starts_and_ends_at_zero_without_a_step() {
    let test = test_of(flat(0.04, 10.0, 200.0));
    let mut rc = RandomControl::new(&test, 0.5, RATE_HZ).unwrap();
    let drive: Vec<f64> = (0..(2.0 * RATE_HZ) as u64)
        .map(|k| rc.next(k, 0.0))
        .collect();
    assert!(drive[..1000].iter().all(|v| *v == 0.0), "before the start");
    // The first frame's window rises from 0: the first samples are tiny.
    let rms_target = (0.04f64 * 190.0).sqrt() * 10f64.powf(-12.0 / 20.0);
    assert!(drive[1000].abs() < 1e-12 && drive[1001].abs() < 0.01 * rms_target);
    let (_, rc) = run(&test, 200.0, |_, r| r);
    let end = rc.ending_cycle().unwrap();
    let mut again = RandomControl::new(&test, 0.0, RATE_HZ).unwrap();
    let mut a = 0.0;
    let mut tail = Vec::new();
    for k in 0..end + 2 * rc.frame {
        let r = again.next(k, a);
        a = r;
        if k >= end {
            tail.push(r);
        }
    }
    // Same seed, same test: it ends where the first did, faded to 0 within a frame.
    assert_eq!(again.ending_cycle(), Some(end));
    let hop = rc.hop as usize;
    let late = &tail[hop + 10..];
    assert!(late.iter().all(|v| v.abs() < 1e-9), "{:?}", &late[..4]);
}

#[test]
fn a_bad_setting_is_named() {
    let mut t = test_of(flat(0.04, 10.0, 200.0));
    t.abort_db = 1.0;
    let e = RandomControl::new(&t, 0.0, RATE_HZ).unwrap_err();
    assert_eq!(e.field, "controller.reference.abort_db");
    let t = test_of(flat(0.04, 10.0, 900.0));
    let e = RandomControl::new(&t, 0.0, RATE_HZ).unwrap_err();
    assert_eq!(e.field, "controller.reference.profile");
    assert!(e.reason.contains("0.4 of the loop's rate"), "{e}");
}
