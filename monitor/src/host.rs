//! The host's side of the split: `record --connect` (the same MCAP file a local recorder
//! writes, from the target's gateway), `monitor --connect` (the live view, served on the
//! host) and `stop --connect` (trip the target's run).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use crossbeam::channel::bounded;
use protocol::services::Topic;
use protocol::{Drive, Sensor, flags};
use recorder::StreamCount;
use recorder::sink::{Item, write_loop};
use recorder::writer::{RecordingWriter, topic_index};
use runtime::clock::monotonic_ns;
use zenoh::Wait;
use zenoh::handlers::FifoChannel;
use zenoh::sample::Sample;

use crate::live::Live;
use crate::remote::{self, RECORDER_TOKENS, key, parse_key};

/// Samples the host's subscriber holds before Zenoh waits (0.8 s of a 10 kHz run).
const HOST_QUEUE: usize = 1 << 14;
/// The remote recorder tells its progress every this many cycles (a quarter of the lead a
/// lockstep plant keeps).
const PROGRESS_EVERY: u64 = 256;
/// After the gateway's `end`, the summary is awaited this long.
const SUMMARY_WAIT: Duration = Duration::from_secs(5);

/// What `record --connect` does.
#[derive(Debug, Clone)]
pub struct RecordOptions {
    /// The target's endpoint (`tcp/HOST:7447`).
    pub endpoint: String,
    /// The MCAP file to write.
    pub out: PathBuf,
    /// Stop after this long of recording, s (none: when the run ends).
    pub duration_s: Option<f64>,
    /// Ask the target for a watchdog: it trips the run when the host is silent this long.
    pub watchdog_ms: Option<f64>,
}

/// What `record --connect` wrote.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RecordReport {
    /// The run recorded.
    pub run_id: String,
    /// Messages written per topic.
    pub messages: BTreeMap<String, u64>,
    /// Messages missing per topic (sensor: cycles; drive: drives the plant tapped).
    pub gaps: BTreeMap<String, u64>,
    /// The run's cycles, as the plant's stop gave them (none: the run did not end).
    pub cycles: Option<u64>,
    /// The gateway's `end`, if it came.
    pub end: Option<serde_json::Value>,
    /// The run's summary, if it came.
    pub summary: Option<serde_json::Value>,
    /// Target publish → host receive of `/sensor`, ns: p50, p99, max (one clock: loopback
    /// or a synchronised pair).
    pub sensor_latency_ns: Option<[u64; 3]>,
    /// Payload bytes received per second of the run.
    pub bytes_per_s: f64,
}

fn sample_text(s: &Sample) -> Option<String> {
    s.payload().try_to_string().ok().map(|t| t.into_owned())
}

/// Records the first run the target announces, until it ends (or `duration_s`).
pub fn record(opts: &RecordOptions) -> anyhow::Result<RecordReport> {
    tracing::info!(endpoint = %opts.endpoint, "record: waiting for the target");
    let session = remote::connect(&opts.endpoint, None)?;
    let sub = session
        .declare_subscriber("shaketable/*/*")
        .with(FifoChannel::new(HOST_QUEUE))
        .wait()
        .map_err(|e| anyhow::anyhow!("Zenoh subscriber: {e}"))?;
    let token_key = format!("shaketable-host/recorder/{}", session.zid());
    let _token = session
        .liveliness()
        .declare_token(token_key)
        .wait()
        .map_err(|e| anyhow::anyhow!("Zenoh liveliness token: {e}"))?;
    debug_assert!(RECORDER_TOKENS.starts_with("shaketable-host/recorder/"));
    tracing::info!(endpoint = %opts.endpoint, "record: waiting for a run");

    // The first sample names the run; what comes before the metadata is kept.
    let mut early: Vec<Sample> = Vec::new();
    let run_id = loop {
        anyhow::ensure!(!runtime::stop::requested(), "stopped before a run began");
        if let Ok(Some(s)) = sub.recv_timeout(Duration::from_millis(100))
            && let Some((run, _, _)) = parse_key(s.key_expr().as_str())
        {
            let run = run.to_owned();
            early.push(s);
            break run;
        }
    };
    let metadata = fetch_metadata(&session, &run_id)?;
    tracing::info!(%run_id, "record: recording");
    let writer = RecordingWriter::create(&opts.out, &metadata)?;
    let (tx, rx) = bounded::<Item>(1 << 16);
    let write = std::thread::spawn(move || write_loop(writer, rx, monotonic_ns));
    let heartbeat = opts
        .watchdog_ms
        .map(|ms| Heartbeat::start(session.clone(), &run_id, ms));

    let mut rec = Remote::new(&run_id);
    let t0 = Instant::now();
    for s in early {
        rec.take(&s, &tx);
    }
    let mut ended: Option<Instant> = None;
    let mut progress_at = 0;
    let progress_key = key(&run_id, "progress");
    loop {
        if runtime::stop::requested()
            || opts
                .duration_s
                .is_some_and(|d| t0.elapsed().as_secs_f64() >= d)
        {
            break;
        }
        if let Some(at) = ended
            && (rec.summary.is_some() || at.elapsed() > SUMMARY_WAIT)
        {
            break;
        }
        match sub.recv_timeout(Duration::from_millis(50)) {
            Ok(Some(s)) => {
                if rec.take(&s, &tx) && ended.is_none() {
                    ended = Some(Instant::now());
                }
                // The progress paces a lockstep run (the target ignores it in real time).
                let next = rec.next_cycle();
                if next >= progress_at + PROGRESS_EVERY {
                    progress_at = next;
                    let body = serde_json::json!({ "next_cycle": next }).to_string();
                    let _ = session.put(&progress_key, body).wait();
                }
            }
            Ok(None) => {}
            Err(e) => anyhow::bail!("Zenoh subscriber: {e}"),
        }
    }
    drop(heartbeat);
    let report = rec.report(t0.elapsed().as_secs_f64());
    let _ = tx.send(Item::End(rec.closing(&report)));
    drop(tx);
    match write.join() {
        Ok(r) => {
            r?;
        }
        Err(_) => anyhow::bail!("the writer thread panicked"),
    }
    let _ = session.close().wait();
    Ok(report)
}

/// The run's recording metadata from its gateway (asked until it answers).
fn fetch_metadata(
    session: &zenoh::Session,
    run_id: &str,
) -> anyhow::Result<BTreeMap<String, String>> {
    let k = key(run_id, "metadata");
    for _ in 0..50 {
        let replies = session
            .get(&k)
            .timeout(Duration::from_millis(500))
            .wait()
            .map_err(|e| anyhow::anyhow!("Zenoh get {k}: {e}"))?;
        while let Ok(r) = replies.recv() {
            if let Ok(s) = r.result()
                && let Some(text) = sample_text(s)
            {
                return Ok(serde_json::from_str(&text)?);
            }
        }
    }
    anyhow::bail!("the gateway of run {run_id} did not answer {k}")
}

/// The host's heartbeat for the target's watchdog: a put every quarter of it.
struct Heartbeat {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Heartbeat {
    fn start(session: zenoh::Session, run_id: &str, watchdog_ms: f64) -> Self {
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let k = key(run_id, "heartbeat");
        let body = serde_json::json!({ "watchdog_ms": watchdog_ms }).to_string();
        let period = Duration::from_secs_f64((watchdog_ms / 4.0).max(5.0) * 1e-3);
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            while !flag.load(std::sync::atomic::Ordering::Relaxed) {
                let _ = session.put(&k, body.clone()).wait();
                std::thread::sleep(period);
            }
        });
        Self {
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for Heartbeat {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// One run as the host receives it.
struct Remote {
    run_id: String,
    counts: [StreamCount; Topic::RECORDED.len()],
    drive_cycles: StreamCount,
    stop_cycle: Option<u64>,
    end: Option<serde_json::Value>,
    summary: Option<serde_json::Value>,
    latency: Vec<u64>,
    bytes: u64,
    undecodable: u64,
    last_sensor: Option<u64>,
}

impl Remote {
    fn new(run_id: &str) -> Self {
        Self {
            run_id: run_id.to_owned(),
            counts: [StreamCount::default(); Topic::RECORDED.len()],
            drive_cycles: StreamCount::default(),
            stop_cycle: None,
            end: None,
            summary: None,
            latency: Vec::with_capacity(1 << 20),
            bytes: 0,
            undecodable: 0,
            last_sensor: None,
        }
    }

    /// The cycle after the last sensor received (0 before any).
    fn next_cycle(&self) -> u64 {
        self.last_sensor.map_or(0, |k| k + 1)
    }

    /// Takes one sample of the run (others are ignored); true when it is the run's `end`.
    fn take(&mut self, s: &Sample, tx: &crossbeam::channel::Sender<Item>) -> bool {
        let now = monotonic_ns();
        let Some((run, topic, leaf)) = parse_key(s.key_expr().as_str()) else {
            return false;
        };
        if run != self.run_id {
            return false;
        }
        let body = s.payload().to_bytes();
        self.bytes += body.len() as u64;
        let Some(topic) = topic else {
            let json = sample_text(s).and_then(|t| serde_json::from_str(&t).ok());
            return match leaf {
                "end" => {
                    self.end = json;
                    true
                }
                "summary" => {
                    self.summary = json;
                    false
                }
                _ => false,
            };
        };
        let Some(item) = Item::from_cdr(topic, &body) else {
            self.undecodable += 1;
            return false;
        };
        let i = topic_index(topic);
        match &item {
            Item::Sensor(Sensor {
                cycle,
                flags: f,
                publish_ns,
                ..
            }) => {
                if f & flags::STOP != 0 {
                    self.stop_cycle = Some(*cycle);
                } else {
                    self.counts[i].push(*cycle);
                    self.last_sensor = Some(*cycle);
                    self.latency.push(now.saturating_sub(*publish_ns));
                }
            }
            Item::Drive(Drive { cycle, .. }) => {
                self.counts[i].messages += 1;
                self.drive_cycles.push(*cycle);
            }
            _ => self.counts[i].messages += 1,
        }
        let _ = tx.send(item);
        false
    }

    fn report(&mut self, elapsed_s: f64) -> RecordReport {
        let sensor = self.counts[topic_index(Topic::Sensor)];
        let drive = self.counts[topic_index(Topic::Drive)];
        let cycles = self.stop_cycle.or_else(|| {
            self.end
                .as_ref()
                .and_then(|e| e.get("cycles"))
                .and_then(|c| c.as_u64())
        });
        let mut messages = BTreeMap::new();
        let mut gaps = BTreeMap::new();
        for t in remote::FORWARDED {
            messages.insert(t.as_str().to_owned(), self.counts[topic_index(t)].messages);
            gaps.insert(t.as_str().to_owned(), 0);
        }
        // Sensor: every cycle of the run is one message; drive: every drive the plant
        // tapped (the monitor's count) is one.
        let sensor_gaps = match cycles {
            Some(n) => n.saturating_sub(sensor.messages),
            None => sensor.gaps,
        };
        gaps.insert("sensor".into(), sensor_gaps);
        let tapped = self
            .end
            .as_ref()
            .and_then(|e| e.get("drives_tapped"))
            .and_then(|c| c.as_u64());
        if let Some(t) = tapped {
            gaps.insert("drive".into(), t.saturating_sub(drive.messages));
        }
        self.latency.sort_unstable();
        let q = |p: f64| self.latency[((self.latency.len() - 1) as f64 * p).round() as usize];
        RecordReport {
            run_id: self.run_id.clone(),
            messages,
            gaps,
            cycles,
            end: self.end.clone(),
            summary: self.summary.clone(),
            sensor_latency_ns: (!self.latency.is_empty()).then(|| [q(0.5), q(0.99), q(1.0)]),
            bytes_per_s: self.bytes as f64 / elapsed_s.max(1e-9),
        }
    }

    /// The closing metadata, keyed as the local recorder keys it (plus `remote.*`).
    fn closing(&self, r: &RecordReport) -> BTreeMap<String, String> {
        let mut c = BTreeMap::new();
        for (t, n) in &r.messages {
            c.insert(format!("{t}.messages"), n.to_string());
        }
        for (t, n) in &r.gaps {
            c.insert(format!("{t}.gaps"), n.to_string());
        }
        c.insert(
            "drive.absent_cycles".into(),
            self.drive_cycles.gaps.to_string(),
        );
        c.insert("dropped_full_queue".into(), "0".into());
        c.insert("remote.undecodable".into(), self.undecodable.to_string());
        if let Some(e) = &r.end {
            c.insert("remote.end".into(), e.to_string());
        }
        c
    }
}

/// Serves the target's run live on the host: `monitor --connect ENDPOINT --foxglove ADDR`.
/// Runs until Ctrl-C; every run the target starts is served in turn.
pub fn monitor(
    endpoint: &str,
    foxglove: &str,
    rates: &crate::config::TopicRates,
) -> anyhow::Result<()> {
    let session = remote::connect(endpoint, None)?;
    let sub = session
        .declare_subscriber("shaketable/*/*")
        .with(FifoChannel::new(HOST_QUEUE))
        .wait()
        .map_err(|e| anyhow::anyhow!("Zenoh subscriber: {e}"))?;
    let mut live = Live::start(foxglove, "shaketable (remote)", rates)?;
    tracing::info!(port = live.port(), %endpoint, "monitor: serving the target's runs");
    while !runtime::stop::requested() {
        let Ok(Some(s)) = sub.recv_timeout(Duration::from_millis(100)) else {
            continue;
        };
        let Some((_, topic, leaf)) = parse_key(s.key_expr().as_str()) else {
            continue;
        };
        let body = s.payload().to_bytes();
        match topic {
            Some(t) => {
                if let Some(item) = Item::from_cdr(t, &body) {
                    live.log(t, item.publish_ns(), &body);
                }
            }
            None if leaf == "summary" => {
                if let Some(text) = sample_text(&s) {
                    live.summary(&text, monotonic_ns());
                }
            }
            None => {}
        }
    }
    live.stop();
    let _ = session.close().wait();
    Ok(())
}

/// Trips every run on the target (`stop --connect ENDPOINT`); the answers, each with the
/// round trip, ms.
pub fn stop(endpoint: &str, timeout: Duration) -> anyhow::Result<Vec<(serde_json::Value, f64)>> {
    let session = remote::connect(endpoint, Some(timeout))?;
    let t0 = Instant::now();
    let replies = session
        .get("shaketable/*/stop")
        .timeout(timeout)
        .wait()
        .map_err(|e| anyhow::anyhow!("Zenoh get: {e}"))?;
    let mut out = Vec::new();
    while let Ok(r) = replies.recv() {
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        if let Ok(s) = r.result()
            && let Some(v) = sample_text(s).and_then(|t| serde_json::from_str(&t).ok())
        {
            out.push((v, ms));
        }
    }
    let _ = session.close().wait();
    Ok(out)
}
