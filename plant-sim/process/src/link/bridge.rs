//! The host's end of the link (`[pipeline.plant] program = "bridge"`): the plant's role on
//! the iceoryx2 side, the plant itself at the far end. The lifecycle is ros2_control's:
//! configure (bind, resolve the peer), activate (the hello, until Sensor(0) comes back),
//! read (Sensor(k) from the far end, within the watchdog) and write (Drive(k) to it) each
//! cycle, deactivate (the last drive carries STOP). Everything that is not a good packet
//! feeds the leaky bucket; its limit, the watchdog or a restart of the far end is the named
//! trip `io_link`.

use std::net::SocketAddr;

use plant_sim::{Measurements, Trip};
use protocol::wire::packet::status;
use protocol::wire::{Arrival, ErrorBucket, LinkCounters, Payload};
use protocol::{Drive, Sensor, flags};
use runtime::Mode;
use runtime::clock::monotonic_ns;
use runtime::config::LinkConfig;
use runtime::stats::LatencyHistogram;
use serde::{Deserialize, Serialize};

use super::udp::{Received, UdpEnd, Wait};

/// The trip every link fault is.
pub const IO_LINK: &str = "io_link";

/// The link's figures in the plant's report (and so the summary and the recording).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkReport {
    /// The far end's address.
    pub peer: String,
    /// This host's address on the link.
    pub local: String,
    /// The far end's session.
    pub far_session: u64,
    /// Sensor packets as this host received them.
    pub sensor: LinkCounters,
    /// Drive packets sent.
    pub drives_sent: u64,
    /// Drives the far end did not have by its deadline (it held the last one), as its
    /// Sensor packets report them.
    pub far_end_misses: u64,
    /// The bucket's highest level, and its limit.
    pub bucket_peak: u32,
    /// Its limit.
    pub bucket_limit: u32,
    /// What tripped `io_link` (`watchdog`, `bucket`, `far_end_restart`), or
    /// `far_end_fault` (the far end's own trip).
    pub trip_cause: Option<String>,
    /// The first packet refused (another version, layout or kind), in words.
    pub first_refusal: Option<String>,
    /// Sensor(k) leaving the far end → Drive(k) in its hand, ns, on the far end's clock
    /// (its Sensor(k + 1) says when Drive(k) came).
    pub round_trip_p50_ns: u64,
    /// Its 99th percentile, ns.
    pub round_trip_p99_ns: u64,
    /// Its largest, ns.
    pub round_trip_max_ns: u64,
    /// This host's part of it: Sensor(k) read from the socket → Drive(k) handed to it
    /// (the guard, the controller, two shared-memory hops), median, ns.
    #[serde(default)]
    pub host_turnaround_p50_ns: u64,
    /// Its 99th percentile, ns.
    #[serde(default)]
    pub host_turnaround_p99_ns: u64,
}

impl LinkReport {
    /// The counters as the recording's `event::LINK` events: (name, value, limit).
    pub fn events(&self) -> [(&'static str, f64, f64); 12] {
        let c = &self.sensor;
        let n = |v: u64| v as f64;
        [
            ("link.received", n(c.received), 0.0),
            ("link.lost", n(c.lost), 0.0),
            ("link.late", n(c.late), 0.0),
            ("link.duplicated", n(c.duplicated), 0.0),
            ("link.reordered", n(c.reordered), 0.0),
            ("link.corrupt", n(c.corrupt), 0.0),
            ("link.refused", n(c.refused), 0.0),
            ("link.restarts", n(c.restarts), 0.0),
            ("link.far_end_misses", n(self.far_end_misses), 0.0),
            (
                "link.bucket_peak",
                f64::from(self.bucket_peak),
                f64::from(self.bucket_limit),
            ),
            ("link.round_trip_p50_ns", n(self.round_trip_p50_ns), 0.0),
            ("link.round_trip_p99_ns", n(self.round_trip_p99_ns), 0.0),
        ]
    }
}

/// What reading the link gave.
#[derive(Debug)]
pub enum LinkRead {
    /// Sensor(k) from the far end.
    Sensor(Sensor),
    /// The link failed: the run trips.
    Trip(Trip),
    /// A stop was requested while waiting.
    Stop,
}

/// The host's end of the link.
#[derive(Debug)]
pub struct HostLink {
    end: UdpEnd,
    peer: SocketAddr,
    mode: Mode,
    rate_hz: f64,
    watchdog_ns: u64,
    bucket: ErrorBucket,
    report: LinkReport,
    last_good_ns: u64,
    /// The first Sensor, taken while activating.
    pending: Option<Sensor>,
    /// The last Sensor's cycle and the far end's time it left.
    previous: Option<(u64, u64)>,
    round_trip: LatencyHistogram,
    /// When the last Sensor was read, ns (this host's clock).
    read_ns: u64,
    turnaround: LatencyHistogram,
}

impl HostLink {
    /// Configure: binds `listen`, takes the peer of `[pipeline.plant.link]`.
    pub fn configure(cfg: &LinkConfig, mode: Mode, rate_hz: f64) -> anyhow::Result<Self> {
        let peer = cfg.peer.ok_or_else(|| {
            anyhow::anyhow!("pipeline.plant.link.peer: the bridge needs the far end's address")
        })?;
        let mut end = UdpEnd::bind(cfg.listen, Wait::Blocking).map_err(|e| {
            anyhow::anyhow!(
                "pipeline.plant.link.listen = {}: cannot bind: {e}",
                cfg.listen
            )
        })?;
        end.begin(peer);
        let report = LinkReport {
            peer: peer.to_string(),
            local: end.local_addr()?.to_string(),
            bucket_limit: cfg.bucket_limit,
            ..LinkReport::default()
        };
        Ok(Self {
            end,
            peer,
            mode,
            rate_hz,
            watchdog_ns: cfg.watchdog_ns(mode),
            bucket: ErrorBucket::new(cfg.bucket_per_error, cfg.bucket_limit),
            report,
            last_good_ns: 0,
            pending: None,
            previous: None,
            round_trip: LatencyHistogram::default(),
            read_ns: 0,
            turnaround: LatencyHistogram::default(),
        })
    }

    /// Activate: the hello (a Drive with RESET and a drive of 0), sent every 50 ms until
    /// Sensor(0) comes back, for at most `timeout_s`. A far end of another version or
    /// layout, or in another mode, is refused here, both sides named.
    pub fn activate(&mut self, timeout_s: f64) -> anyhow::Result<()> {
        let until = monotonic_ns() + (timeout_s * 1e9) as u64;
        let hello = Payload::Drive(Drive::default());
        while monotonic_ns() < until {
            self.end.send(&hello, status::RESET)?;
            self.report.drives_sent += 1;
            let slice = (monotonic_ns() + 50_000_000).min(until);
            loop {
                match self.end.receive(Some(slice), false) {
                    Received::Timeout => break,
                    Received::Stop => anyhow::bail!("stopped while waiting for the far end"),
                    Received::Bad(e) => match e {
                        protocol::wire::PacketError::Version { .. }
                        | protocol::wire::PacketError::Layout { .. } => {
                            anyhow::bail!("the far end at {} is refused: {e}", self.peer)
                        }
                        _ => {}
                    },
                    Received::Stranger(_) => {}
                    Received::Packet { packet, .. } => {
                        let Payload::Sensor(s) = packet.payload else {
                            continue;
                        };
                        let far_clock = s.scheduled_ns != 0;
                        match (self.mode, far_clock) {
                            (Mode::Lockstep, true) => anyhow::bail!(
                                "the far end at {} runs in real time; this run is lockstep \
                                 (start it with --mode lockstep, or run this one in real time)",
                                self.peer
                            ),
                            (Mode::Realtime, false) => anyhow::bail!(
                                "the far end at {} runs in lockstep; this run is real time",
                                self.peer
                            ),
                            _ => {}
                        }
                        self.report.far_session = packet.header.session;
                        self.last_good_ns = monotonic_ns();
                        self.pending = Some(s);
                        return Ok(());
                    }
                }
            }
        }
        anyhow::bail!(
            "no answer from a far end at {} within {timeout_s} s (is `plant-sim --link \
             udp:{}` running there, and idle?)",
            self.peer,
            self.peer
        )
    }

    /// Read: the next Sensor from the far end, within the watchdog. `k` names the trip.
    pub fn read(&mut self, k: u64) -> LinkRead {
        if let Some(s) = self.pending.take() {
            return self.accept(s, k, false);
        }
        loop {
            let deadline = self.last_good_ns + self.watchdog_ns;
            match self.end.receive(Some(deadline), false) {
                Received::Timeout => {
                    let silent = monotonic_ns().saturating_sub(self.last_good_ns);
                    return self.trip(
                        "watchdog",
                        silent as f64 / 1e6,
                        self.watchdog_ns as f64 / 1e6,
                        k,
                    );
                }
                Received::Stop => return LinkRead::Stop,
                Received::Bad(_) | Received::Stranger(_) => {
                    if let Some(t) = self.error(k) {
                        return t;
                    }
                }
                Received::Packet {
                    packet, arrival, ..
                } => {
                    let Payload::Sensor(s) = packet.payload else {
                        self.end.counters.refused += 1;
                        if let Some(t) = self.error(k) {
                            return t;
                        }
                        continue;
                    };
                    match arrival {
                        Arrival::Restart => {
                            let n = self.end.counters.restarts as f64;
                            return self.trip("far_end_restart", n, 0.0, k);
                        }
                        Arrival::Duplicate | Arrival::Reordered => {
                            if let Some(t) = self.error(k) {
                                return t;
                            }
                        }
                        Arrival::InOrder { lost } => {
                            for _ in 0..lost.min(u64::from(self.report.bucket_limit)) {
                                if let Some(t) = self.error(k) {
                                    return t;
                                }
                            }
                            return self.accept(s, k, lost > 0);
                        }
                        Arrival::First => return self.accept(s, k, false),
                    }
                }
            }
        }
    }

    /// A good Sensor: the bucket drains, the far end's own misses are read. `after_gap`:
    /// Sensors were lost just before this one, and its HELD flag is the drive this host
    /// could not send for them: counted as a far-end miss, not a second time in the bucket.
    fn accept(&mut self, s: Sensor, k: u64, after_gap: bool) -> LinkRead {
        self.last_good_ns = monotonic_ns();
        self.read_ns = self.last_good_ns;
        if let Some((cycle, sent_ns)) = self.previous
            && cycle + 1 == s.cycle
            && s.drive_receive_ns != 0
        {
            self.round_trip
                .push(s.drive_receive_ns.saturating_sub(sent_ns));
        }
        self.previous = Some((s.cycle, s.publish_ns));
        if s.flags & flags::HELD != 0 {
            self.report.far_end_misses += 1;
            if !after_gap && let Some(t) = self.error(k) {
                return t;
            }
        } else {
            self.bucket.good();
        }
        LinkRead::Sensor(s)
    }

    /// The far end latched a fault of its own that this host's guard did not see: the
    /// trip `far_end_fault` (the far end ramps; this host ramps its drive with it).
    pub fn far_end_fault(&mut self, k: u64) -> Trip {
        tracing::error!(cycle = k, peer = %self.peer, "bridge: the far end latched a fault");
        self.report.trip_cause = Some("far_end_fault".into());
        Trip::new("far_end_fault", 1.0, 0.0, k)
    }

    /// One error into the bucket: the trip at its limit.
    fn error(&mut self, k: u64) -> Option<LinkRead> {
        let full = self.bucket.error();
        self.report.bucket_peak = self.report.bucket_peak.max(self.bucket.level());
        full.then(|| {
            let (level, limit) = (self.bucket.level(), self.report.bucket_limit);
            self.trip("bucket", f64::from(level), f64::from(limit), k)
        })
    }

    fn trip(&mut self, cause: &str, value: f64, limit: f64, k: u64) -> LinkRead {
        tracing::error!(cause, value, limit, cycle = k, peer = %self.peer, "bridge: io_link");
        self.report.trip_cause = Some(cause.into());
        LinkRead::Trip(Trip::new(IO_LINK, value, limit, k))
    }

    /// Write: Drive(k) to the far end, with the drive the valve is to get (the guard's).
    pub fn write(&mut self, d: Option<&Drive>, k: u64, applied: f64) -> std::io::Result<()> {
        let mut out = d.copied().unwrap_or_default();
        out.cycle = k;
        out.drive = applied;
        self.report.drives_sent += 1;
        let sent = self.end.send(&Payload::Drive(out), status::VALVE_ENABLED);
        self.turnaround
            .push(monotonic_ns().saturating_sub(self.read_ns));
        sent
    }

    /// Deactivate: the last drive (0, STOP; LATCHED_FAULT after a trip), sent three times
    /// against a loss; the far end ramps to zero from whatever it holds.
    pub fn deactivate(&mut self, k: u64, tripped: bool) {
        let d = Drive {
            cycle: k,
            flags: flags::STOP,
            ..Drive::default()
        };
        let st = if tripped { status::LATCHED_FAULT } else { 0 };
        for _ in 0..3 {
            if self.end.send(&Payload::Drive(d), st).is_ok() {
                self.report.drives_sent += 1;
            }
        }
    }

    /// The real time deadline for Drive(k) after Sensor(k) came, ns: three quarters of the
    /// far end's own window, the rest kept for the way back.
    pub fn deadline_ns(&self, deadline_fraction: f64) -> u64 {
        (0.75 * deadline_fraction * 1e9 / self.rate_hz) as u64
    }

    /// The link's figures into the plant's report: its own, and the loop latency (the
    /// round trip on the far end's clock).
    pub fn fill(&self, r: &mut crate::PlantReport) {
        let l = self.report();
        (r.loop_latency_p50_ns, r.loop_latency_p99_ns) = (l.round_trip_p50_ns, l.round_trip_p99_ns);
        r.loop_latency_max_ns = l.round_trip_max_ns;
        r.link = Some(l);
    }

    /// The figures.
    pub fn report(&self) -> LinkReport {
        let mut r = self.report.clone();
        r.sensor = self.end.counters;
        r.first_refusal = self.end.first_refusal.map(|e| e.to_string());
        r.round_trip_p50_ns = self.round_trip.quantile_ns(0.5);
        r.round_trip_p99_ns = self.round_trip.quantile_ns(0.99);
        r.round_trip_max_ns = self.round_trip.max_ns();
        r.host_turnaround_p50_ns = self.turnaround.quantile_ns(0.5);
        r.host_turnaround_p99_ns = self.turnaround.quantile_ns(0.99);
        r
    }
}

/// The far end's Sensor as the guard reads it.
pub fn measurements(s: &Sensor) -> Measurements {
    Measurements {
        displacement_m: s.displacement_m,
        velocity_m_s: s.velocity_m_s,
        acceleration_m_s2: s.acceleration_m_s2,
        specimen_acceleration_m_s2: s.specimen_acceleration_m_s2,
        load_pressure_pa: s.load_pressure_pa,
        spool_a: s.spool_a,
    }
}
