//! `shaketable wake-jitter`: the machine's floor for the real-time mode. Sleeps to absolute
//! times kT with `clock_nanosleep(TIMER_ABSTIME)` at the plant's real-time setup and measures
//! the wake-up lateness (cyclictest's figure), with `--json` in cyclictest's layout.

use std::path::Path;

use runtime::stats::LatencyHistogram;
use serde_json::json;

/// The measurement's setup.
#[derive(Debug, Clone, Copy)]
pub struct Setup {
    /// Wake-ups per second, Hz.
    pub rate_hz: f64,
    /// Number of wake-ups.
    pub cycles: u64,
    /// SCHED_FIFO priority (0: the normal scheduler).
    pub fifo: u8,
    /// CPU to pin to.
    pub cpu: usize,
}

/// Measures, prints the quantiles, and writes `json` if asked.
pub fn run(s: Setup, json: Option<&Path>) -> anyhow::Result<()> {
    anyhow::ensure!(
        s.rate_hz > 0.0 && s.rate_hz <= 1e6,
        "--rate {}: 0 < rate <= 1e6",
        s.rate_hz
    );
    let setup = runtime::ProcessConfig {
        cpu: Some(s.cpu),
        fifo_priority: s.fifo,
        mlockall: true,
        ..runtime::ProcessConfig::default()
    };
    let got = runtime::rt::apply("wake-jitter", &setup, runtime::Mode::Realtime);
    let mut h = LatencyHistogram::default();
    let t0 = runtime::clock::monotonic_ns() + 1_000_000;
    for k in 0..s.cycles {
        let t = t0 + (k as f64 * 1e9 / s.rate_hz).round() as u64;
        runtime::clock::sleep_until_ns(t);
        h.push(runtime::clock::monotonic_ns().saturating_sub(t));
    }
    let us = |q: f64| h.quantile_ns(q) as f64 * 1e-3;
    println!(
        "wake-up lateness, {} wake-ups at {} Hz, CPU {:?}, SCHED_FIFO {:?}, mlockall {}:",
        s.cycles, s.rate_hz, got.cpu, got.fifo_priority, got.mlockall
    );
    println!(
        "  p50 {:.1} us  p90 {:.1} us  p99 {:.1} us  p99.9 {:.1} us  max {:.1} us  (period {:.1} us)",
        us(0.5),
        us(0.9),
        us(0.99),
        us(0.999),
        h.max_ns() as f64 * 1e-3,
        1e6 / s.rate_hz
    );
    if let Some(path) = json {
        let doc = document(&s, &got, &h);
        std::fs::write(path, serde_json::to_string_pretty(&doc)?)
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
    }
    Ok(())
}

/// cyclictest's `--json` layout (`file_version`, `cmdline`, `thread."0"` with `cycles`,
/// `min`, `avg`, `max` and a `histogram` of 1 µs bins, all in µs), plus quantiles.
fn document(s: &Setup, got: &runtime::rt::RtReport, h: &LatencyHistogram) -> serde_json::Value {
    let hdr = h.hdr();
    let mut histogram = serde_json::Map::new();
    for v in hdr.iter_recorded() {
        let bin = v.value_iterated_to() / 1000;
        let e = histogram.entry(bin.to_string()).or_insert(json!(0u64));
        *e = json!(e.as_u64().unwrap_or(0) + v.count_since_last_iteration());
    }
    let us = |ns: u64| ns as f64 * 1e-3;
    json!({
        "file_version": 1,
        "cmdline": std::env::args().collect::<Vec<_>>().join(" "),
        "rt_test": "shaketable wake-jitter",
        "interval_us": 1e6 / s.rate_hz,
        "cpu": got.cpu,
        "fifo_priority": got.fifo_priority,
        "mlockall": got.mlockall,
        "refused": got.refused,
        "thread": {
            "0": {
                "cycles": h.count(),
                "min": if h.count() == 0 { 0.0 } else { us(hdr.min()) },
                "avg": hdr.mean() * 1e-3,
                "max": us(h.max_ns()),
                "p50": us(h.quantile_ns(0.5)),
                "p90": us(h.quantile_ns(0.9)),
                "p99": us(h.quantile_ns(0.99)),
                "p999": us(h.quantile_ns(0.999)),
                "histogram": histogram,
                "cpu": s.cpu,
            }
        }
    })
}
