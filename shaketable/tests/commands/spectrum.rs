//! `shaketable spectrum` from the outside: the shipped record's spectrum against Chopra's
//! published figures, through the JSON and the PNG; a recording written by the recorder
//! (a resonant sine, closed form A/2ζ), whole and cut short; bad input named.

use std::collections::BTreeMap;
use std::f64::consts::TAU;
use std::path::{Path, PathBuf};

use super::cli::shaketable;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("shaketable-spectrum-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn shipped(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../data")
        .join(name)
        .display()
        .to_string()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn list(v: &serde_json::Value, key: &str) -> Vec<f64> {
    v[key]
        .as_array()
        .unwrap_or_else(|| panic!("{key}: not a list"))
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// The PNG's width and height from its IHDR chunk.
fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    let be = |i: usize| u32::from_be_bytes(b[i..i + 4].try_into().unwrap());
    (be(16), be(20))
}

#[test]
fn the_shipped_record_at_two_percent_is_chopra_s() {
    let (j, png) = (scratch("elcentro.json"), scratch("elcentro.png"));
    let out = shaketable(&[
        "spectrum",
        &shipped("elcentro_1940_ns.AT2"),
        "--damping",
        "0.02",
        "--from-hz",
        "0.5",
        "--to-hz",
        "2",
        "--json",
        j.to_str().unwrap(),
        "--png",
        png.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&j);
    assert_eq!(v["damping"], 0.02);
    let (f, psa) = (list(&v, "frequency_hz"), list(&v, "pseudo_acceleration_g"));
    assert_eq!(f.len(), 13, "0.5 to 2 Hz in sixths of an octave");
    assert_eq!(f.len(), psa.len());
    // Chopra, Dynamics of Structures, Fig. 6.4.1: D at ζ = 2 %, in inches (g = 9.81 m/s²).
    for (tn_s, published_in) in [(0.5, 2.67), (1.0, 5.97), (2.0, 7.47)] {
        let i = f
            .iter()
            .position(|x| (x * tn_s - 1.0).abs() < 1e-9)
            .unwrap();
        let w = TAU / tn_s;
        let d_in = psa[i] * 9.81 / (w * w) / 0.0254;
        assert!(
            (d_in / published_in - 1.0).abs() < 0.005,
            "Tn {tn_s}: {d_in} in"
        );
    }
    assert!((v["pga_g"].as_f64().unwrap() - 0.31882).abs() < 1e-9);
    assert_eq!(png_size(&png), (1400, 900));
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        table.contains("PSA g") && table.contains("2.000"),
        "{table}"
    );
}

/// A recording of a 20 s sine at 4 Hz, 1 m/s² measured and 0.5 m/s² referenced, at
/// 1 kHz, with cycle 5000 absent: written by the recorder's own writer.
fn sine_recording(path: &Path) {
    let cfg = shaketable::config::RunConfig {
        rate_hz: 1000.0,
        ..Default::default()
    };
    let meta = BTreeMap::from([("config".to_owned(), cfg.to_toml())]);
    let mut w = recorder::writer::RecordingWriter::create(path, &meta).unwrap();
    for k in 0..20_000u64 {
        let a = (TAU * 4.0 * k as f64 / 1000.0).sin();
        let t_ns = k * 1_000_000;
        if k != 5000 {
            let s = protocol::Sensor {
                cycle: k,
                acceleration_m_s2: a,
                ..Default::default()
            };
            w.write(t_ns, &s).unwrap();
        }
        let d = protocol::Drive {
            cycle: k,
            reference_m_s2: 0.5 * a,
            ..Default::default()
        };
        w.write(t_ns + 1, &d).unwrap();
        w.flush_if_due(t_ns).unwrap();
    }
    w.finish("recorder", &BTreeMap::new()).unwrap();
}

#[test]
fn a_recording_gives_the_table_s_spectrum_and_the_reference_s() {
    let (rec, j) = (scratch("sine.mcap"), scratch("sine.json"));
    sine_recording(&rec);
    let args = |file: &Path, json: &Path| {
        shaketable(&[
            "spectrum",
            file.to_str().unwrap(),
            "--from-hz",
            "2",
            "--to-hz",
            "8",
            "--json",
            json.to_str().unwrap(),
        ])
    };
    let out = args(&rec, &j);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&j);
    let f = list(&v, "frequency_hz");
    let (psa, reference) = (
        list(&v, "pseudo_acceleration_g"),
        list(&v, "reference_pseudo_acceleration_g"),
    );
    let at4 = f.iter().position(|x| (x - 4.0).abs() < 1e-9).unwrap();
    // Resonance, long past the build-up (ζωt = 25): PSA = A/2ζ = 10 A.
    let g = 9.80665;
    assert!((psa[at4] * g / 10.0 - 1.0).abs() < 0.01, "{}", psa[at4] * g);
    assert!((reference[at4] * g / 5.0 - 1.0).abs() < 0.01);
    assert_eq!(v["missing_samples"], 1);
    assert_eq!(v["samples"], 20_000);
    assert_eq!(v["dt_s"], 0.001);
    assert!(
        psa.iter().all(|p| *p <= psa[at4]),
        "the peak is at the sine"
    );

    // Cut short mid-file: the spectrum of what it holds, and where it was cut.
    let bytes = std::fs::read(&rec).unwrap();
    let cut = scratch("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let j2 = scratch("cut.json");
    let out = args(&cut, &j2);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&j2);
    let n = v["samples"].as_u64().unwrap();
    assert!(n > 1000 && n < 20_000, "{n} samples");
    assert!(v["damage"].is_string());
    assert!(String::from_utf8_lossy(&out.stdout).contains("damaged"));
}

#[test]
fn bad_input_is_named() {
    let column = shipped("elcentro_1940_ns_g.txt");
    let at2 = shipped("elcentro_1940_ns.AT2");
    let readme = shipped("README.md");
    let cases: [(&[&str], &str); 7] = [
        (&[&column], "--dt"),
        (&[&at2, "--damping", "1.5"], "--damping"),
        (&[&at2, "--from-hz", "0"], "--from-hz"),
        (&[&at2, "--from-hz", "5", "--to-hz", "2"], "--to-hz"),
        (&[&at2, "--unit", "m/s2"], "--unit"),
        (&[&at2, "--dt", "0.01"], "--dt"),
        (&[&readme, "--dt", "0.01"], "line 1"),
    ];
    for (args, named) in cases {
        let out = shaketable(&[&["spectrum"], args].concat());
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(named), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let out = shaketable(&["spectrum", "/nonexistent/x.at2"]);
    assert_eq!(out.status.code(), Some(1));
}
