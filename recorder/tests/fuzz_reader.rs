//! Property test of the reading path: any truncation, any byte mutations, any garbage, of
//! a real recording written by `RecordingWriter`: `read` returns a clear error or a
//! recording (never a panic, never an abort), and what it returns is a prefix of the
//! messages written. `PROPTEST_CASES` sets the number of cases (default here 2 000).

use std::collections::BTreeMap;

use proptest::prelude::*;
use protocol::{Drive, Sensor};
use shaketable_recorder::reader::read;
use shaketable_recorder::writer::RecordingWriter;

fn recording() -> (Vec<u8>, Vec<Sensor>) {
    let path = std::env::temp_dir().join(format!("shaketable-fuzz-{}.mcap", std::process::id()));
    let mut meta = BTreeMap::new();
    meta.insert("config".to_owned(), "rate_hz = 1000.0".to_owned());
    let mut w = RecordingWriter::create(&path, &meta).unwrap();
    let mut sensors = Vec::new();
    for k in 0..3000u64 {
        let s = Sensor {
            cycle: k,
            publish_ns: 1_000 + k * 1_000_000,
            acceleration_m_s2: (k as f64).sin(),
            ..Sensor::default()
        };
        w.write(s.publish_ns, &s).unwrap();
        let d = Drive {
            cycle: k,
            publish_ns: s.publish_ns + 10,
            drive: (k as f64).cos(),
            ..Drive::default()
        };
        w.write(d.publish_ns, &d).unwrap();
        sensors.push(s);
        if k % 700 == 0 {
            // Several chunks.
            w.flush_if_due(u64::MAX / 2 + k).unwrap();
        }
    }
    w.finish("recorder", &BTreeMap::new()).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let _ = std::fs::remove_file(&path);
    (bytes, sensors)
}

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2_000)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    #[test]
    fn truncated_and_mutated_files_never_panic(
        cut in 0.0f64..=1.0,
        flips in proptest::collection::vec((0.0f64..1.0, 1u8..=255), 0..6),
    ) {
        let (whole, sensors) = RECORDING.with(|r| r.clone());
        let mut b = whole.clone();
        b.truncate(((whole.len() as f64) * cut) as usize);
        for (at, x) in &flips {
            if !b.is_empty() {
                let i = ((b.len() as f64) * at) as usize % b.len();
                b[i] ^= x;
            }
        }
        if let Ok(r) = read(&b) {
            // A mutation the CRCs do not catch (a record outside a chunk, a CRC field itself)
            // may change what a message decodes as (Sensor and Drive are both 104 bytes),
            // but never adds messages.
            prop_assert!(r.sensors.len() + r.drives.len() <= 2 * sensors.len());
            if flips.is_empty() {
                prop_assert_eq!(&r.sensors[..], &sensors[..r.sensors.len()]);
            }
        }
    }

    #[test]
    fn garbage_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..4096), magic in any::<bool>()) {
        let mut b = bytes;
        if magic {
            let mut m = b"\x89MCAP0\r\n".to_vec();
            m.extend_from_slice(&b);
            b = m;
        }
        let _ = read(&b);
    }
}

thread_local! {
    static RECORDING: (Vec<u8>, Vec<Sensor>) = recording();
}
