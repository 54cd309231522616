//! The latency report: a table, `latency.json`, one `.hgrm` per figure (HdrHistogram's
//! percentile distribution format, values in µs).

use std::fmt::Write as _;
use std::path::Path;

use hdrhistogram::Histogram;
use serde::Serialize;

use super::analyse::Figure;
use super::baseline::Baseline;
use shaketable_bench::config::RunConfig;
use shaketable_bench::summary::Summary;

/// Percentiles of one figure, ns.
#[derive(Debug, Clone, Serialize)]
pub struct Stats {
    /// Key.
    pub key: String,
    /// What it measures.
    pub what: String,
    /// Samples.
    pub count: u64,
    /// Minimum, ns.
    pub min_ns: u64,
    /// Median, ns.
    pub p50_ns: u64,
    /// 90th percentile, ns.
    pub p90_ns: u64,
    /// 99th percentile, ns.
    pub p99_ns: u64,
    /// 99.9th percentile, ns.
    pub p999_ns: u64,
    /// 99.99th percentile, ns.
    pub p9999_ns: u64,
    /// Maximum, ns.
    pub max_ns: u64,
    #[serde(skip)]
    hist: Histogram<u64>,
}

impl Stats {
    fn of(key: &str, what: &str, h: &Histogram<u64>) -> Self {
        let q = |p: f64| {
            if h.is_empty() {
                0
            } else {
                h.value_at_quantile(p)
            }
        };
        Self {
            key: key.into(),
            what: what.into(),
            count: h.len(),
            min_ns: if h.is_empty() { 0 } else { h.min() },
            p50_ns: q(0.5),
            p90_ns: q(0.9),
            p99_ns: q(0.99),
            p999_ns: q(0.999),
            p9999_ns: q(0.9999),
            max_ns: if h.is_empty() { 0 } else { h.max() },
            hist: h.clone(),
        }
    }

    /// The histogram.
    pub fn hist(&self) -> &Histogram<u64> {
        &self.hist
    }
}

/// The whole report.
#[derive(Debug, Clone, Serialize)]
pub struct LatencyReport {
    /// Loop rate, Hz.
    pub rate_hz: f64,
    /// Cycles run.
    pub cycles: u64,
    /// The controller's wait strategy.
    pub controller_wait: String,
    /// The plant's wait strategy (for the drive).
    pub plant_wait: String,
    /// Deadline misses.
    pub deadline_misses: u64,
    /// Longest run of consecutive misses.
    pub longest_miss_run: u64,
    /// Why the misses seen in the recording happened.
    pub miss_causes: super::analyse::MissCauses,
    /// Messages the recorder lost, per topic (a lost sensor message hides its cycle's miss).
    pub recorder_gaps: std::collections::BTreeMap<String, u64>,
    /// The pipeline's figures.
    pub figures: Vec<Stats>,
    /// The baselines (round trips).
    pub baselines: Vec<Stats>,
    /// Loop latency p50 / iceoryx2 ping-pong round trip p50.
    pub loop_p50_over_floor_p50: f64,
    /// Loop latency p99 / iceoryx2 ping-pong round trip p99.
    pub loop_p99_over_floor_p99: f64,
    /// Loop latency p50 / paced iceoryx2 ping-pong round trip p50.
    pub loop_p50_over_paced_p50: f64,
    /// Loop latency p50 / paced three-subscriber iceoryx2 ping-pong round trip p50.
    pub loop_p50_over_loop_shaped_p50: f64,
    /// The real-time setup each process got.
    pub rt: Vec<(String, runtime::rt::RtReport)>,
    /// Kernel release.
    pub kernel: String,
    /// CPU model.
    pub cpu: String,
    /// Isolated CPUs (`/sys/devices/system/cpu/isolated`).
    pub isolated_cpus: String,
    /// Warnings about the setup.
    pub warnings: Vec<String>,
}

fn read(path: &str) -> String {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .trim()
        .to_owned()
}

impl LatencyReport {
    /// Builds the report of one measurement.
    pub fn new(
        cfg: &RunConfig,
        s: &Summary,
        figures: Vec<Figure>,
        baselines: Vec<Baseline>,
    ) -> Self {
        let figures: Vec<Stats> = figures
            .iter()
            .map(|f| Stats::of(f.key, f.what, &f.hist))
            .collect();
        let baselines: Vec<Stats> = baselines
            .iter()
            .map(|b| {
                let what = match (b.pacing.is_some(), b.extra_subscribers) {
                    (false, _) => "round trip between two processes",
                    (true, 0) => {
                        "round trip between two processes, started at the loop rate from sleep"
                    }
                    (true, _) => "the same, with the loop's three subscribers on each service",
                };
                Stats::of(b.name(), what, &b.hist)
            })
            .collect();
        let loop_fig = figures.iter().find(|f| f.key == "loop");
        let floor = baselines.iter().find(|b| b.key == "iceoryx2_ping_pong");
        let paced = baselines
            .iter()
            .find(|b| b.key == "iceoryx2_ping_pong_paced");
        let shaped = baselines
            .iter()
            .find(|b| b.key == "iceoryx2_ping_pong_paced_3_subscribers");
        let ratio = |a: Option<u64>, b: Option<u64>| match (a, b) {
            (Some(a), Some(b)) if b > 0 => a as f64 / b as f64,
            _ => f64::NAN,
        };
        let cpu = read("/proc/cpuinfo")
            .lines()
            .find(|l| l.starts_with("model name"))
            .and_then(|l| l.split(':').nth(1))
            .unwrap_or("unknown")
            .trim()
            .to_owned();
        let isolated = read("/sys/devices/system/cpu/isolated");
        let p = s.pipeline.clone().unwrap_or_default();
        let mut warnings = Vec::new();
        if isolated.is_empty() {
            warnings.push(
                "no isolated CPUs (isolcpus): the loop shares its cores with everything else"
                    .into(),
            );
        }
        for (who, rt) in &p.rt {
            for r in &rt.refused {
                warnings.push(format!("{who}: {r}"));
            }
        }
        Self {
            rate_hz: cfg.rate_hz,
            cycles: s.cycles,
            controller_wait: format!("{:?}", cfg.pipeline.controller.wait).to_lowercase(),
            plant_wait: format!("{:?}", cfg.pipeline.plant.wait).to_lowercase(),
            deadline_misses: s.deadline_misses,
            longest_miss_run: p.longest_miss_run,
            miss_causes: Default::default(),
            recorder_gaps: p.recorder_gaps.iter().cloned().collect(),
            loop_p50_over_floor_p50: ratio(loop_fig.map(|f| f.p50_ns), floor.map(|f| f.p50_ns)),
            loop_p99_over_floor_p99: ratio(loop_fig.map(|f| f.p99_ns), floor.map(|f| f.p99_ns)),
            loop_p50_over_paced_p50: ratio(loop_fig.map(|f| f.p50_ns), paced.map(|f| f.p50_ns)),
            loop_p50_over_loop_shaped_p50: ratio(
                loop_fig.map(|f| f.p50_ns),
                shaped.map(|f| f.p50_ns),
            ),
            figures,
            baselines,
            rt: p.rt,
            kernel: read("/proc/sys/kernel/osrelease"),
            cpu,
            isolated_cpus: isolated,
            warnings,
        }
    }

    /// The table.
    pub fn table(&self) -> String {
        let mut t = format!(
            "latency at {} Hz, {} cycles, wait: controller {}, plant {} | deadline misses {} (longest run {})\n",
            self.rate_hz,
            self.cycles,
            self.controller_wait,
            self.plant_wait,
            self.deadline_misses,
            self.longest_miss_run
        );
        let c = &self.miss_causes;
        if c.total() > 0 {
            let _ = writeln!(
                t,
                "misses by cause: plant woke after the deadline {}, controller skipped the cycle {}, drive published late {}, drive on time but seen late {}",
                c.plant_woke_late, c.no_drive, c.controller_late, c.delivery_late
            );
        }
        let _ = writeln!(
            t,
            "{:<38} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}   (µs)",
            "figure", "count", "min", "p50", "p90", "p99", "p99.9", "p99.99", "max"
        );
        let us = |v: u64| format!("{:.2}", v as f64 * 1e-3);
        for f in self.figures.iter().chain(&self.baselines) {
            let _ = writeln!(
                t,
                "{:<38} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}",
                f.key,
                f.count,
                us(f.min_ns),
                us(f.p50_ns),
                us(f.p90_ns),
                us(f.p99_ns),
                us(f.p999_ns),
                us(f.p9999_ns),
                us(f.max_ns)
            );
        }
        let _ = writeln!(
            t,
            "loop / iceoryx2 floor: p50 {:.2}x, p99 {:.2}x | p50 / paced: {:.2}x | p50 / paced with 3 subscribers: {:.2}x | kernel {} | CPU {}",
            self.loop_p50_over_floor_p50,
            self.loop_p99_over_floor_p99,
            self.loop_p50_over_paced_p50,
            self.loop_p50_over_loop_shaped_p50,
            self.kernel,
            self.cpu
        );
        for (who, rt) in &self.rt {
            let _ = writeln!(
                t,
                "  {who:<11} cpu {:?} SCHED_FIFO {:?} mlockall {}",
                rt.cpu, rt.fifo_priority, rt.mlockall
            );
        }
        for w in &self.warnings {
            let _ = writeln!(t, "warning: {w}");
        }
        t
    }

    /// Writes `latency.json` and one `.hgrm` per figure and baseline into `dir`.
    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        std::fs::write(
            dir.join("latency.json"),
            serde_json::to_string_pretty(self)?,
        )?;
        for f in self.figures.iter().chain(&self.baselines) {
            std::fs::write(dir.join(format!("{}.hgrm", f.key)), hgrm(f.hist()))?;
        }
        Ok(())
    }
}

/// HdrHistogram's percentile distribution text (values in µs).
pub fn hgrm(h: &Histogram<u64>) -> String {
    let mut out = String::from("       Value     Percentile TotalCount 1/(1-Percentile)\n\n");
    if h.is_empty() {
        return out;
    }
    let mut total = 0u64;
    for v in h.iter_quantiles(1) {
        total += v.count_since_last_iteration();
        let q = v.quantile_iterated_to();
        let inv = if q < 1.0 {
            format!("{:14.2}", 1.0 / (1.0 - q))
        } else {
            String::new()
        };
        let _ = writeln!(
            out,
            "{:12.3} {:14.12} {:10} {inv}",
            v.value_iterated_to() as f64 * 1e-3,
            q,
            total
        );
    }
    let _ = writeln!(
        out,
        "#[Mean    = {:12.3}, StdDeviation   = {:12.3}]\n#[Max     = {:12.3}, Total count    = {:12}]",
        h.mean() * 1e-3,
        h.stdev() * 1e-3,
        h.max() as f64 * 1e-3,
        h.len()
    );
    out
}
