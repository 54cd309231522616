//! `shaketable latency --monitor-pairs N`: what the monitor costs the loop. N pairs of
//! real-time runs, alternating without and with the monitor process — the Foxglove server
//! and the Zenoh gateway, with a remote recorder connected and receiving every message —
//! and the loop's latency (Sensor(k) publish → Drive(k) at the plant) of each, as the ratio
//! of the medians measured in the same series.
//!
//! The remote recorder runs in this process, pinned to the monitor's CPU: a host is another
//! machine, and here it must not take the controller's core either.

use std::time::Duration;

use serde::Serialize;
use shaketable_monitor::host::{self, RecordOptions};

use shaketable_bench::config::RunConfig;
use shaketable_bench::launcher::{Launch, run};

/// One run of the series.
#[derive(Debug, Clone, Serialize)]
pub struct MonitoredRun {
    /// With the monitor, gateway and a remote recorder.
    pub monitored: bool,
    /// Loop latency p50, ns.
    pub loop_p50_ns: u64,
    /// Loop latency p99, ns.
    pub loop_p99_ns: u64,
    /// Deadline misses.
    pub deadline_misses: u64,
    /// `/sensor` messages in the remote recording (monitored runs).
    pub remote_sensors: Option<u64>,
    /// Target publish → host receive of `/sensor`, ns: p50, p99, max.
    pub remote_latency_ns: Option<[u64; 3]>,
    /// Payload bytes per second on the wire.
    pub remote_bytes_per_s: Option<f64>,
}

/// The series and its medians.
#[derive(Debug, Clone, Serialize)]
pub struct MonitorCost {
    /// Every run, in the order run.
    pub runs: Vec<MonitoredRun>,
    /// Median loop p50 without / with the monitor, ns.
    pub p50_ns: [u64; 2],
    /// Median loop p99 without / with the monitor, ns.
    pub p99_ns: [u64; 2],
    /// With / without, of the median p50s.
    pub p50_ratio: f64,
    /// The lowest loop p50 without / with the monitor, ns: the runs the machine disturbed
    /// least. Shown beside the medians, not instead of them: each is one run, and its
    /// ratio carries that run's luck (1.12-1.21 on a 2-core VM whose medians gave 1.05).
    pub p50_floor_ns: [u64; 2],
    /// With / without, of the lowest p50s.
    pub p50_floor_ratio: f64,
    /// The median over the pairs (each run without the monitor and the one with it right
    /// after) of the pair's p50 with / without. A slow change of the machine's state moves
    /// both runs of a pair and cancels here; a pair that straddles one is one outlier. On
    /// this VM the loop's p50 is bimodal (0.6 or 1.7 µs, switching every few runs, with
    /// the monitor and without): the ratio of the medians then depends on how many runs of
    /// each kind fell in each mode (2.64 once, with pair ratios 0.98–1.05 in six of eight).
    pub p50_pair_ratio: f64,
}

/// With / without.
fn ratio([without, with]: [u64; 2]) -> f64 {
    with as f64 / without.max(1) as f64
}

fn median(mut v: Vec<u64>) -> u64 {
    v.sort_unstable();
    v.get(v.len() / 2).copied().unwrap_or(0)
}

/// A TCP port free on loopback now.
pub fn free_port() -> anyhow::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

/// Runs `pairs` pairs of `cfg` in real time without and with the monitor.
pub fn compare(cfg: &RunConfig, pairs: usize) -> anyhow::Result<MonitorCost> {
    anyhow::ensure!(pairs >= 1, "--monitor-pairs {pairs}: at least 1");
    let mut runs = Vec::new();
    let scratch =
        std::env::temp_dir().join(format!("shaketable-monitor-cost-{}", std::process::id()));
    std::fs::create_dir_all(&scratch)?;
    for i in 0..2 * pairs {
        let monitored = i % 2 == 1;
        let mut c = cfg.clone();
        c.pipeline.mode = runtime::Mode::Realtime;
        c.pipeline.record = false;
        let mut remote = None;
        if monitored {
            let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
            c.pipeline.monitored = true;
            c.monitor.foxglove = Some("127.0.0.1:0".into());
            c.monitor.zenoh_listen = Some(endpoint.clone());
            c.monitor.wait_remote_recorder = true;
            let opts = RecordOptions {
                endpoint,
                out: scratch.join(format!("remote-{i}.mcap")),
                duration_s: None,
                watchdog_ms: None,
            };
            let cpu = c.pipeline.monitor.cpu;
            remote = Some(std::thread::spawn(move || {
                if let Some(core) = cpu.and_then(|n| runtime::rt::core_ids().get(n).copied()) {
                    runtime::rt::pin_to(core);
                }
                host::record(&opts)
            }));
        }
        let summary = run(&c, &Launch::new(None)?);
        let remote = match remote {
            Some(h) => Some(
                h.join()
                    .map_err(|_| anyhow::anyhow!("the remote recorder panicked"))??,
            ),
            None => None,
        };
        let s = summary?;
        let p = s.pipeline.as_ref();
        let [p50, p99, _] = p.map_or([0; 3], |p| p.loop_latency_ns);
        tracing::info!(
            monitored,
            p50,
            p99,
            misses = s.deadline_misses,
            "monitor cost: run"
        );
        runs.push(MonitoredRun {
            monitored,
            loop_p50_ns: p50,
            loop_p99_ns: p99,
            deadline_misses: s.deadline_misses,
            remote_sensors: remote
                .as_ref()
                .and_then(|r| r.messages.get("sensor").copied()),
            remote_latency_ns: remote.as_ref().and_then(|r| r.sensor_latency_ns),
            remote_bytes_per_s: remote.as_ref().map(|r| r.bytes_per_s),
        });
        std::thread::sleep(Duration::from_millis(200));
    }
    let _ = std::fs::remove_dir_all(&scratch);
    let of = |m: bool, f: fn(&MonitoredRun) -> u64| {
        median(runs.iter().filter(|r| r.monitored == m).map(f).collect())
    };
    let p50_ns = [of(false, |r| r.loop_p50_ns), of(true, |r| r.loop_p50_ns)];
    let p99_ns = [of(false, |r| r.loop_p99_ns), of(true, |r| r.loop_p99_ns)];
    let floor = |m: bool| {
        runs.iter()
            .filter(|r| r.monitored == m)
            .map(|r| r.loop_p50_ns)
            .min()
            .unwrap_or(0)
    };
    let p50_floor_ns = [floor(false), floor(true)];
    let mut pair_ratios: Vec<f64> = runs
        .chunks(2)
        .filter(|p| p.len() == 2)
        .map(|p| ratio([p[0].loop_p50_ns, p[1].loop_p50_ns]))
        .collect();
    pair_ratios.sort_by(f64::total_cmp);
    let n = pair_ratios.len();
    let p50_pair_ratio = match n {
        0 => f64::NAN,
        _ if n.is_multiple_of(2) => 0.5 * (pair_ratios[n / 2 - 1] + pair_ratios[n / 2]),
        _ => pair_ratios[n / 2],
    };
    Ok(MonitorCost {
        p50_pair_ratio,
        p50_ratio: ratio(p50_ns),
        p50_floor_ratio: ratio(p50_floor_ns),
        runs,
        p50_ns,
        p99_ns,
        p50_floor_ns,
    })
}

impl MonitorCost {
    /// The table `latency --monitor-pairs` prints.
    pub fn table(&self) -> String {
        let mut s = String::from(
            "run  monitor   loop p50 us  loop p99 us  misses  remote /sensor  remote p50/p99 us  wire kB/s\n",
        );
        for (i, r) in self.runs.iter().enumerate() {
            let remote = match (r.remote_sensors, r.remote_latency_ns, r.remote_bytes_per_s) {
                (Some(n), Some([p50, p99, _]), Some(b)) => format!(
                    "{n:>14}  {:>8.1} / {:<8.1} {:>9.0}",
                    p50 as f64 / 1e3,
                    p99 as f64 / 1e3,
                    b / 1e3
                ),
                _ => format!("{:>14}  {:>19} {:>9}", "-", "-", "-"),
            };
            s += &format!(
                "{i:>3}  {:<8} {:>11.2} {:>12.2} {:>7}  {remote}\n",
                if r.monitored { "yes" } else { "no" },
                r.loop_p50_ns as f64 / 1e3,
                r.loop_p99_ns as f64 / 1e3,
                r.deadline_misses,
            );
        }
        s += &format!(
            "median loop p50 {:.2} us without, {:.2} us with the monitor: ratio {:.3}; p99 {:.2} / {:.2} us\n",
            self.p50_ns[0] as f64 / 1e3,
            self.p50_ns[1] as f64 / 1e3,
            self.p50_ratio,
            self.p99_ns[0] as f64 / 1e3,
            self.p99_ns[1] as f64 / 1e3,
        );
        s += &format!(
            "lowest loop p50 {:.2} us without, {:.2} us with: ratio {:.3} (the runs the machine disturbed least)\n",
            self.p50_floor_ns[0] as f64 / 1e3,
            self.p50_floor_ns[1] as f64 / 1e3,
            self.p50_floor_ratio,
        );
        s += &format!(
            "median of the pairs' p50 ratios (each run with the monitor / the run before it): {:.3}\n",
            self.p50_pair_ratio
        );
        s
    }
}
