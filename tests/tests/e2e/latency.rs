//! `shaketable latency`: a short run writes a report whose counts equal the cycles, whose
//! percentiles are ordered, whose histogram files parse, and a valid PNG. No time asserted.

use runtime::Mode;
use shaketable_tests::procs::*;

#[test]
fn a_short_latency_run_writes_a_consistent_report() {
    let _machine = exclusive();
    let dir = scratch("latency");
    let mut cfg = shaketable_tests::identification("paper-eq35", 2.5);
    cfg.rate_hz = 2_000.0;
    cfg.pipeline.mode = Mode::Realtime;
    polite(&mut cfg);
    let config = write_config(&dir, &cfg);
    let out_dir = dir.join("report");
    let out = shaketable(
        &[
            "latency",
            "--config",
            config.to_str().unwrap(),
            "--wait",
            "event",
            "--round-trips",
            "2000",
            "--out",
            out_dir.to_str().unwrap(),
        ],
        600,
    );
    assert_ok(&out);
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        table.contains("wake_jitter") && table.contains("iceoryx2_ping_pong"),
        "{table}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("latency.json")).unwrap())
            .unwrap();
    assert_eq!(json["cycles"], 5_000);
    let figures = json["figures"].as_array().unwrap();
    let count = |key: &str| {
        figures.iter().find(|f| f["key"] == key).unwrap()["count"]
            .as_u64()
            .unwrap()
    };
    assert_eq!(count("wake_jitter"), 5_000, "one wake-up per cycle");
    let misses = json["deadline_misses"].as_u64().unwrap();
    // Every cycle whose drive came in time has a loop latency (the last one has none).
    assert!(
        count("loop") + misses + 1 >= 5_000,
        "{} + {misses}",
        count("loop")
    );
    // Every miss the recording shows is given exactly one cause, and a miss is a cycle
    // without a loop figure.
    let causes = &json["miss_causes"];
    let classified: u64 = [
        "plant_woke_late",
        "no_drive",
        "controller_late",
        "delivery_late",
    ]
    .iter()
    .map(|k| causes[*k].as_u64().unwrap())
    .sum();
    // The recorder lost no sensor message, so every miss shows in the recording.
    let sensor_gaps = json["recorder_gaps"]["sensor"].as_u64().unwrap_or(0);
    if sensor_gaps == 0 {
        assert_eq!(classified, misses, "{causes} vs {misses} misses");
    } else {
        assert!(classified <= misses, "{causes} vs {misses} misses");
    }
    assert!(
        count("loop") + classified <= 5_000,
        "{causes} vs {misses} misses, {} loops",
        count("loop")
    );
    let keys: Vec<&str> = json["baselines"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b["key"].as_str().unwrap())
        .collect();
    assert_eq!(
        keys,
        [
            "iceoryx2_ping_pong",
            "iceoryx2_ping_pong_paced",
            "iceoryx2_ping_pong_paced_3_subscribers",
            "unix_datagram_ping_pong"
        ]
    );
    for f in figures.iter().chain(json["baselines"].as_array().unwrap()) {
        let v: Vec<u64> = [
            "min_ns", "p50_ns", "p90_ns", "p99_ns", "p999_ns", "p9999_ns", "max_ns",
        ]
        .iter()
        .map(|k| f[*k].as_u64().unwrap())
        .collect();
        assert!(v.windows(2).all(|w| w[0] <= w[1]), "{f}");
        let key = f["key"].as_str().unwrap();
        let hgrm = std::fs::read_to_string(out_dir.join(format!("{key}.hgrm"))).unwrap();
        let rows: Vec<Vec<f64>> = hgrm
            .lines()
            .skip(2)
            .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
            .map(|l| {
                l.split_whitespace()
                    .take(3)
                    .map(|x| x.parse().unwrap())
                    .collect()
            })
            .collect();
        if f["count"].as_u64().unwrap() > 0 {
            assert!(!rows.is_empty(), "{key}.hgrm has no rows");
            assert_eq!(
                rows.last().unwrap()[2] as u64,
                f["count"].as_u64().unwrap(),
                "{key}"
            );
            assert!(
                rows.windows(2).all(|w| w[0][1] <= w[1][1]),
                "{key}: percentiles not ordered"
            );
        }
    }
    let png = std::fs::read(out_dir.join("latency.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(&png[12..16], b"IHDR");
    let (w, h) = (
        u32::from_be_bytes(png[16..20].try_into().unwrap()),
        u32::from_be_bytes(png[20..24].try_into().unwrap()),
    );
    assert_eq!((w, h), (1200, 1000));
}
