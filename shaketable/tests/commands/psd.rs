//! `shaketable psd` from the outside: a recording of a random test written by the
//! recorder's own writer (a motion of known PSD: sines 0.5 Hz apart at random phases), its
//! control PSD judged against the target through the JSON and the PNG, whole and cut short;
//! bad input named.

use std::collections::BTreeMap;
use std::f64::consts::TAU;
use std::path::{Path, PathBuf};

use super::cli::shaketable;

const RATE_HZ: f64 = 2000.0;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("shaketable-psd-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// 50 s at 2 kHz of a random test's recording: 0.04 (m/s²)²/Hz flat over 10–200 Hz (380
/// sines 0.5 Hz apart, A = √(2 · 0.04 · 0.5), phases from a xorshift), the drive marked at
/// the test level from 2 s and judged from 5 s to 45 s.
fn random_recording(path: &Path) {
    let mut cfg = shaketable::config::RunConfig {
        rate_hz: RATE_HZ,
        ..Default::default()
    };
    let profile = [10.0, 200.0].map(|f| controller::random::PsdBreakpoint {
        frequency_hz: f,
        psd_m2_s4_hz: Some(0.04),
        db_per_octave: None,
    });
    cfg.controller.reference =
        controller::reference::ReferenceKind::Random(controller::random::RandomTest {
            lines: 200,
            ..controller::random::RandomTest::new(profile.to_vec())
        });
    let meta = BTreeMap::from([("config".to_owned(), cfg.to_toml())]);
    let mut out = recorder::writer::RecordingWriter::create(path, &meta).unwrap();
    let mut s = 0x9E37_79B9_7F4A_7C15u64;
    let lines: Vec<(f64, f64)> = (0..380)
        .map(|i| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (
                10.0 + 0.5 * i as f64,
                TAU * (s >> 11) as f64 / (1u64 << 53) as f64,
            )
        })
        .collect();
    let amplitude = (2.0f64 * 0.04 * 0.5).sqrt();
    let w: Vec<f64> = lines.iter().map(|(f, _)| TAU * f / RATE_HZ).collect();
    for k in 0..(50.0 * RATE_HZ) as u64 {
        let a: f64 = lines
            .iter()
            .zip(&w)
            .map(|((_, p), w)| amplitude * (w * k as f64 + p).sin())
            .sum();
        let t_ns = k * 500_000;
        let sensor = protocol::Sensor {
            cycle: k,
            acceleration_m_s2: a,
            ..Default::default()
        };
        out.write(t_ns, &sensor).unwrap();
        let t_s = k as f64 / RATE_HZ;
        let mut flags = 0;
        if t_s >= 2.0 {
            flags |= protocol::flags::TEST_LEVEL;
        }
        if (5.0..45.0).contains(&t_s) {
            flags |= protocol::flags::RANDOM_JUDGED;
        }
        let d = protocol::Drive {
            cycle: k,
            flags,
            ..Default::default()
        };
        out.write(t_ns + 1, &d).unwrap();
        out.flush_if_due(t_ns).unwrap();
    }
    out.finish("recorder", &BTreeMap::new()).unwrap();
}

fn judge(
    file: &Path,
    json: &Path,
    png: Option<&Path>,
) -> (std::process::Output, serde_json::Value) {
    let mut args = vec![
        "psd",
        file.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ];
    if let Some(p) = png {
        args.extend(["--png", p.to_str().unwrap()]);
    }
    let out = shaketable(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
    (out, v)
}

#[test]
fn a_recording_of_known_psd_passes_and_a_cut_one_is_judged_on_what_it_holds() {
    let (rec, j, png) = (
        scratch("random.mcap"),
        scratch("random.json"),
        scratch("random.png"),
    );
    random_recording(&rec);
    let (out, v) = judge(&rec, &j, Some(&png));
    let f = v["frequency_hz"].as_array().unwrap();
    let p = v["psd_m2_s4_hz"].as_array().unwrap();
    assert_eq!(f.len(), p.len());
    // 1024-sample segments at 2 kHz (the controller's frame is 2000): 1.953 Hz lines.
    assert!((v["resolution_hz"].as_f64().unwrap() - RATE_HZ / 1024.0).abs() < 1e-12);
    assert_eq!(f.len(), 97, "10-200 Hz at 1.953 Hz");
    // Inside the band every line within 0.5 dB of the 0.04 it was made with.
    for (fi, pi) in f.iter().zip(p) {
        let (fi, pi) = (fi.as_f64().unwrap(), pi.as_f64().unwrap());
        if (12.0..198.0).contains(&fi) {
            let db = 10.0 * (pi / 0.04).log10();
            assert!(db.abs() < 0.5, "{fi} Hz: {db} dB");
        }
    }
    // rms √(0.04 · 190) in the time domain; 40 s of 1024-sample segments half overlapping:
    // 155 of them, ν = 2K/(1 + 2ρ²(1 − 1/K)) with ρ = 1/6.
    assert!(
        v["rms_error"].as_f64().unwrap().abs() < 0.01,
        "{}",
        v["rms_error"]
    );
    let k = 155.0;
    let nu = 2.0 * k / (1.0 + 2.0 / 36.0 * (1.0 - 1.0 / k));
    assert!(
        (v["dof"].as_f64().unwrap() - nu).abs() < 1e-9,
        "{}",
        v["dof"]
    );
    assert_eq!(v["equalisation_s"], 3.0);
    assert_eq!(v["identification_s"], 2.0);
    assert_eq!(v["window"], "equalised");
    assert_eq!(v["pass"], true, "{}", String::from_utf8_lossy(&out.stdout));
    assert!(String::from_utf8_lossy(&out.stdout).contains("PASS"));
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));

    // Cut short: judged on what it holds, failed, the cut named.
    let bytes = std::fs::read(&rec).unwrap();
    let cut = scratch("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let (out, v) = judge(&cut, &scratch("cut.json"), None);
    assert!(v["damage"].is_string());
    assert_eq!(v["pass"], false);
    assert!(v["window_s"][1].as_f64().unwrap() < 30.0);
    assert!(String::from_utf8_lossy(&out.stdout).contains("cut"));
}

#[test]
fn bad_input_is_named() {
    // A recording of another reference.
    let rec = scratch("sine.mcap");
    let cfg = shaketable::config::RunConfig {
        rate_hz: RATE_HZ,
        ..Default::default()
    };
    let meta = BTreeMap::from([("config".to_owned(), cfg.to_toml())]);
    let w = recorder::writer::RecordingWriter::create(&rec, &meta).unwrap();
    w.finish("recorder", &BTreeMap::new()).unwrap();
    for (args, named) in [
        (vec![rec.to_str().unwrap()], "not a random test"),
        (vec!["/nonexistent/x.mcap"], "cannot read"),
        (
            vec![rec.to_str().unwrap(), "--json", "/nonexistent/dir/x.json"],
            "--json",
        ),
    ] {
        let out = shaketable(&[&["psd"], args.as_slice()].concat());
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(named), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}
