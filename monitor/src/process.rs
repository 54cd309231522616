//! The monitor process: off the loop, it reads what the recorder reads (the plant's tap and
//! the detector's and plant's off-loop topics) and serves it live — to Foxglove clients
//! ([`crate::live`]) and to a host over Zenoh ([`crate::remote`]) — and it carries the host's
//! stop and watchdog back to the plant as an [`OperatorCommand`] (a named trip).
//!
//! It never touches the loop's timing: it waits on nothing the loop publishes (it polls
//! every [`POLL_NS`], so no publisher wakes it), its iceoryx2 buffers drop their oldest
//! sample when it falls behind (counted), and every server thread shares its CPU (pinned
//! before they start). When the run is over it puts what it sent, waits for the summary
//! the launcher writes (`--summary FILE`), serves it for `linger_s`, and exits.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use protocol::services::{Role, Topic};
use protocol::{
    CycleRecord, DetectorStatus, Event, ExcitationCommand, Message, NotchCommand, OperatorCommand,
    PlantTruth, contents, flags,
};
use recorder::StreamCount;
use recorder::schema::cdr;
use recorder::writer::topic_index;
use runtime::clock::monotonic_ns;
use runtime::ports::{Bus, In, Out};
use runtime::process::{Flow, Process, RunContext};
use runtime::rt::RtReport;
use runtime::wait::{Waited, Waiter};
use serde::Serialize;

use crate::config::MonitorConfig;
use crate::console::Console;
use crate::live::{Live, LiveCounts};
use crate::remote::Gateway;

/// The monitor's own arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct MonitorArgs {
    /// Where the launcher writes the run's summary (JSON) once the run is over.
    #[arg(long)]
    pub summary: Option<PathBuf>,
}

/// How often the monitor drains its subscribers, ns (its buffers hold 0.4 s at 10 kHz).
pub const POLL_NS: u64 = 2_000_000;
/// After the plant's stop, the detector's last status is awaited this long at most.
const DETECTOR_DRAIN: Duration = Duration::from_secs(1);
/// A stop request is answered within this even if no trip is seen.
const STOP_ANSWER: Duration = Duration::from_secs(2);
/// After the run, the launcher's summary is awaited this long at most.
const SUMMARY_WAIT: Duration = Duration::from_secs(30);

/// What the monitor did, for the launcher.
#[derive(Debug, Default, Serialize)]
pub struct MonitorReport {
    /// The live view's counts per recorded topic (when it ran).
    pub live: Option<LiveCounts>,
    /// Foxglove clients connected at most at once.
    pub live_clients_max: usize,
    /// Messages handed to Zenoh per recorded topic (when the gateway ran).
    pub remote_sent: Option<[u64; Topic::RECORDED.len()]>,
    /// Cycles the monitor missed from the tap (its buffer overflowed).
    pub tap_gaps: u64,
    /// Operator trips sent to the plant (`remote_stop`, `host_watchdog`).
    pub operator_trips: Vec<String>,
    /// Whether the summary was served.
    pub summary_served: bool,
    /// The real-time setup.
    pub rt: RtReport,
}

/// Where the run is, from the monitor's side.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Running,
    /// The plant's stop is in (at this instant).
    PlantStopped(Instant),
    /// Everything is in; `end` is out; the summary is awaited (since this instant).
    AwaitingSummary(Instant),
    /// The summary is out; served until this instant.
    Lingering(Instant),
}

/// The monitor process.
pub struct MonitorProcess {
    tap: In<CycleRecord>,
    status: In<DetectorStatus>,
    notch: In<NotchCommand>,
    excitation: In<ExcitationCommand>,
    truth: In<PlantTruth>,
    events: In<Event>,
    operator: Out<OperatorCommand>,
    live: Option<Live>,
    gateway: Option<Gateway>,
    console: Option<Console>,
    cfg: MonitorConfig,
    run_id: String,
    summary_path: Option<PathBuf>,
    buf: Vec<u8>,
    sensors: StreamCount,
    /// The first cycle the plant flagged tripped.
    tripped_cycle: Option<u64>,
    detector_stopped: bool,
    /// The most drive-holding tap records the plant reported sending.
    drives_tapped: u64,
    phase: Phase,
    /// Stop requests not yet answered, with when they came and the clock then.
    pending_stops: Vec<(zenoh::query::Query, Instant)>,
    report: MonitorReport,
}

impl std::fmt::Debug for MonitorProcess {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MonitorProcess")
            .field("run_id", &self.run_id)
            .field("phase", &self.phase)
            .finish()
    }
}

impl Process for MonitorProcess {
    const ROLE: Role = Role::Monitor;
    type Args = MonitorArgs;
    type Report = MonitorReport;

    fn open(run: &RunContext, args: MonitorArgs, bus: &Bus) -> anyhow::Result<Self> {
        let cfg: MonitorConfig = run.section("monitor")?;
        cfg.validate()?;
        // The servers' threads inherit this thread's CPU: pin it before they start.
        if let Some(cpu) = run.pipeline.monitor.cpu
            && let Some(&c) = runtime::rt::core_ids().get(cpu)
        {
            runtime::rt::pin_to(c);
        }
        let live = match &cfg.foxglove {
            Some(addr) => {
                let name = format!("shaketable {}", run.run_id);
                let l = Live::start(addr, &name, &cfg.foxglove_rate_hz)?;
                tracing::info!(
                    port = l.port(),
                    "monitor: Foxglove WebSocket server listening"
                );
                Some(l)
            }
            None => None,
        };
        let gateway = match &cfg.zenoh_listen {
            Some(endpoint) => {
                let metadata = recorder::metadata::metadata(recorder::metadata::RunIdentity {
                    config: &run.text,
                    run_id: &run.run_id,
                    mode: run.mode().as_str(),
                    crates: runtime::CRATES,
                });
                let paced = run.mode() == runtime::Mode::Lockstep && cfg.wait_remote_recorder;
                let g = Gateway::open(endpoint, &run.run_id, &metadata, paced)?;
                tracing::info!(%endpoint, "monitor: Zenoh gateway listening");
                if cfg.wait_remote_recorder {
                    wait_for_recorder(&g, run.pipeline.connect_timeout_s)?;
                }
                Some(g)
            }
            None => None,
        };
        let console = cfg
            .console
            .then(|| Console::new(run.common.rate_hz, run.common.cycles()));
        // The ports last: the plant's start-up barrier counts them, so cycle 0 waits for
        // the servers (and, with wait_remote_recorder, for the remote recorder).
        Ok(Self {
            tap: bus.subscriber()?,
            status: bus.subscriber()?,
            notch: bus.subscriber()?,
            excitation: bus.subscriber()?,
            truth: bus.subscriber()?,
            events: bus.subscriber()?,
            operator: bus.publisher()?,
            live,
            gateway,
            console,
            cfg,
            run_id: run.run_id.clone(),
            summary_path: args.summary,
            buf: Vec::with_capacity(2048),
            sensors: StreamCount::default(),
            tripped_cycle: None,
            detector_stopped: false,
            drives_tapped: 0,
            phase: Phase::Running,
            pending_stops: Vec::new(),
            report: MonitorReport::default(),
        })
    }

    fn cycle(&mut self, waiter: &Waiter) -> anyhow::Result<Flow> {
        let deadline = monotonic_ns() + POLL_NS;
        let got = waiter.until(Some(deadline), || self.drain().map(|_| None::<()>))?;
        self.control()?;
        if let Some(l) = &self.live {
            self.report.live_clients_max = self.report.live_clients_max.max(l.clients());
        }
        if let Some(line) = self.console.as_mut().and_then(|c| c.due(Instant::now())) {
            draw(&line, false);
        }
        if got == Waited::Stop {
            return Ok(Flow::Done);
        }
        Ok(self.advance())
    }

    fn stop(&mut self) -> anyhow::Result<()> {
        if let Some(c) = &mut self.console {
            draw(&c.line(), true);
        }
        for (q, _) in self.pending_stops.drain(..) {
            Gateway::answer(&q, r#"{"error":"the run ended before a trip was seen"}"#);
        }
        Ok(())
    }

    fn report(mut self, rt: RtReport) -> MonitorReport {
        self.report.rt = rt;
        self.report.tap_gaps = self.sensors.gaps;
        if let Some(l) = self.live.take() {
            self.report.live = Some(l.counts);
            l.stop();
        }
        if let Some(g) = self.gateway.take() {
            self.report.remote_sent = Some(g.sent);
            g.close();
        }
        tracing::info!(report = ?self.report, "monitor: done");
        self.report
    }
}

fn wait_for_recorder(g: &Gateway, timeout_s: f64) -> anyhow::Result<()> {
    let t0 = Instant::now();
    tracing::info!("monitor: waiting for a remote recorder (shaketable record --connect)");
    while !g.recorder_connected() {
        anyhow::ensure!(
            !runtime::stop::requested(),
            "stopped while waiting for a remote recorder"
        );
        anyhow::ensure!(
            t0.elapsed().as_secs_f64() < timeout_s,
            "no remote recorder connected within pipeline.connect_timeout_s = {timeout_s} s \
             (start `shaketable record --connect ENDPOINT --out FILE` on the host)"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    tracing::info!("monitor: remote recorder connected");
    Ok(())
}

impl MonitorProcess {
    /// Everything waiting in the subscribers, out to the servers.
    fn drain(&mut self) -> anyhow::Result<bool> {
        let mut any = false;
        while let Some(r) = self.tap.next()? {
            any = true;
            self.drives_tapped = self.drives_tapped.max(r.drives_tapped);
            if let Some(c) = &mut self.console {
                c.tap(&r);
            }
            if r.contents & contents::SENSOR != 0 {
                let s = r.sensor;
                if s.flags & flags::STOP != 0 {
                    if self.phase == Phase::Running {
                        self.phase = Phase::PlantStopped(Instant::now());
                    }
                } else {
                    self.sensors.push(s.cycle);
                }
                if s.flags & flags::FAULT != 0 && self.tripped_cycle.is_none() {
                    self.tripped_cycle = Some(s.cycle);
                }
                self.forward(s.publish_ns, &s);
            }
            if r.contents & contents::DRIVE != 0 {
                self.forward(r.drive.publish_ns, &r.drive);
            }
        }
        while let Some(s) = self.status.next()? {
            any = true;
            self.detector_stopped |= s.flags & flags::STOP != 0;
            self.forward(s.publish_ns, &s);
        }
        while let Some(c) = self.notch.next()? {
            any = true;
            if let Some(con) = &mut self.console {
                con.notch(&c);
            }
            self.forward(c.publish_ns, &c);
        }
        while let Some(t) = self.truth.next()? {
            any = true;
            self.forward(t.publish_ns, &t);
        }
        while let Some(e) = self.events.next()? {
            any = true;
            if let Some(c) = &mut self.console {
                c.event(&e);
            }
            self.forward(e.publish_ns, &e);
        }
        while let Some(c) = self.excitation.next()? {
            any = true;
            self.forward(c.publish_ns, &c);
        }
        Ok(any)
    }

    fn forward<T: Message>(&mut self, t_ns: u64, msg: &T) {
        cdr(msg, &mut self.buf);
        if let Some(l) = &mut self.live {
            l.log(T::TOPIC, t_ns, &self.buf);
        }
        if let Some(g) = &mut self.gateway {
            g.put(T::TOPIC, &self.buf);
        }
    }

    /// The host's requests: a stop trips the run (answered once the plant shows the trip);
    /// a watchdog that expired trips it too.
    fn control(&mut self) -> anyhow::Result<()> {
        let Some(g) = &mut self.gateway else {
            return Ok(());
        };
        if let Some(next) = g.progress() {
            self.operator
                .send(OperatorCommand::progress(next, monotonic_ns()))?;
        }
        for q in g.poll() {
            tracing::warn!("monitor: remote stop requested");
            self.pending_stops.push((q, Instant::now()));
            self.trip("remote_stop", 0.0, 0.0)?;
        }
        if let Some((silence_ms, limit_ms)) =
            self.gateway.as_ref().and_then(|g| g.watchdog_expired())
            && !self
                .report
                .operator_trips
                .iter()
                .any(|t| t == "host_watchdog")
        {
            tracing::error!(
                silence_ms,
                limit_ms,
                "monitor: the host's heartbeat stopped"
            );
            self.trip("host_watchdog", silence_ms, limit_ms)?;
        }
        let (tripped, run_id) = (self.tripped_cycle, self.run_id.clone());
        self.pending_stops.retain(|(q, at)| {
            let answer = match tripped {
                Some(cycle) => serde_json::json!({
                    "run_id": run_id,
                    "tripped_cycle": cycle,
                    "confirmed_after_ms": at.elapsed().as_secs_f64() * 1e3,
                }),
                None if at.elapsed() > STOP_ANSWER => {
                    serde_json::json!({"run_id": run_id, "error": "no trip seen yet"})
                }
                None => return true,
            };
            Gateway::answer(q, &answer.to_string());
            false
        });
        Ok(())
    }

    fn trip(&mut self, signal: &str, value: f64, limit: f64) -> anyhow::Result<()> {
        self.operator
            .send(OperatorCommand::trip(signal, value, limit, monotonic_ns()))?;
        self.report.operator_trips.push(signal.to_owned());
        Ok(())
    }

    /// The end of the run: `end` out, the summary served, then done.
    fn advance(&mut self) -> Flow {
        let now = Instant::now();
        match self.phase {
            Phase::Running => {}
            Phase::PlantStopped(at) => {
                if self.live.is_none() && self.gateway.is_none() {
                    // The live line alone: nothing to serve after the run.
                    return Flow::Done;
                }
                if self.detector_stopped || at.elapsed() > DETECTOR_DRAIN {
                    if let Some(g) = &self.gateway {
                        let end = serde_json::json!({
                            "run_id": self.run_id,
                            "cycles": self.sensors.messages + self.sensors.gaps,
                            "sent": topic_counts(&g.sent),
                            "failed": g.failed,
                            "monitor_tap_gaps": self.sensors.gaps,
                            "drives_tapped": self.drives_tapped,
                        });
                        g.put_json("end", &end.to_string());
                    }
                    self.phase = Phase::AwaitingSummary(now);
                }
            }
            Phase::AwaitingSummary(at) => {
                if let Some(json) = self.read_summary() {
                    let t = monotonic_ns();
                    if let Some(l) = &self.live {
                        l.summary(&json, t);
                    }
                    if let Some(g) = &self.gateway {
                        g.put_json("summary", &json);
                    }
                    self.report.summary_served = true;
                    let linger = Duration::from_secs_f64(self.cfg.linger_s);
                    self.phase = Phase::Lingering(now + linger);
                } else if at.elapsed() > SUMMARY_WAIT || self.summary_path.is_none() {
                    return Flow::Done;
                }
            }
            Phase::Lingering(until) => {
                if now >= until {
                    return Flow::Done;
                }
            }
        }
        Flow::Continue
    }

    /// The launcher's summary, once it is written whole (it is renamed into place).
    fn read_summary(&self) -> Option<String> {
        let text = std::fs::read_to_string(self.summary_path.as_ref()?).ok()?;
        serde_json::from_str::<serde_json::Value>(&text).ok()?;
        Some(text)
    }
}

/// Redraws the live line in place on standard error; `last` ends it with a newline.
fn draw(line: &str, last: bool) {
    use std::io::Write;
    let mut err = std::io::stderr().lock();
    let _ = write!(err, "\r\x1b[K{line}{}", if last { "\n" } else { "" });
    let _ = err.flush();
}

/// `{topic: count}` of the forwarded topics.
pub fn topic_counts(counts: &[u64; Topic::RECORDED.len()]) -> serde_json::Value {
    let mut m = serde_json::Map::new();
    for t in crate::remote::FORWARDED {
        m.insert(t.as_str().into(), counts[topic_index(t)].into());
    }
    serde_json::Value::Object(m)
}
