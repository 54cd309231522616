//! The far end of the link (`plant-sim --link udp:ADDR --config FILE`): the emulator as a
//! stand-in for a real-time target or an I/O box. It owns the loop's clock, the valve and
//! its safe state: each run starts with the host's hello (a Drive with `status` RESET and a
//! drive of 0), samples at kT, sends Sensor(k), applies Drive(k) if it came by the deadline
//! and holds it if not, ramps to zero after `max_consecutive_misses`, and with no valid
//! drive for its watchdog ramps to zero and **latches** until the next hello. Lockstep has
//! no clock: it steps when Drive(k) arrives, which makes a run over the link equal
//! `shaketable sim` bit for bit. It serves one run after another until SIGINT or SIGTERM.

use std::net::SocketAddr;

use plant_sim::{Guard, Plant, PlantConfig, Trip};
use protocol::wire::packet::status;
use protocol::wire::{Arrival, LinkCounters, Payload};
use protocol::{Drive, flags};
use runtime::clock::{monotonic_ns, sleep_until_ns};
use runtime::stats::{DriveDigest, LatencyHistogram};
use runtime::{Mode, PipelineConfig};
use serde::Serialize;

use super::udp::{self, Received, UdpEnd};

/// How one run at the far end ended, written as one JSON line on standard output.
#[derive(Debug, Clone, Default, Serialize)]
pub struct FarEndRun {
    /// The host's address.
    pub host: String,
    /// The host's session, and this end's.
    pub host_session: u64,
    /// This end's session (one per start of the far end).
    pub session: u64,
    /// `realtime` or `lockstep`.
    pub mode: String,
    /// Cycles run.
    pub cycles: u64,
    /// `stop` (the host's last drive), `watchdog`, `host_trip`, `interlock`, `interrupted`.
    pub ended: String,
    /// The trip, if one happened here.
    pub trip: Option<Trip>,
    /// The valve is at zero and stays there until the next hello.
    pub latched: bool,
    /// What arrived from the host.
    pub counters: LinkCounters,
    /// Drives that came after their cycle's deadline (held instead).
    pub late_drives: u64,
    /// Cycles without Drive(k) by the deadline.
    pub deadline_misses: u64,
    /// From the last valid drive to the valve at zero, ms (after a watchdog or a trip).
    pub zero_after_last_drive_ms: Option<f64>,
    /// Sensor(k) sent → Drive(k) in hand, ns (this end's clock).
    pub round_trip_p50_ns: u64,
    /// Its 99th percentile, ns.
    pub round_trip_p99_ns: u64,
    /// FNV-1a of every applied drive (equal to `shaketable sim`'s in lockstep).
    pub applied_drive_digest: String,
}

/// One run's state at the far end.
struct Run {
    plant: Plant,
    guard: Guard,
    mode: Mode,
    rate_hz: f64,
    deadline_ns: u64,
    /// How it waits for each drive: the plant's `wait` (`spin`: poll with yields for
    /// `spin_ns`, see [`udp::Wait::Spin`]) in real time, `ppoll` otherwise.
    wait: udp::Wait,
    spin_ns: u64,
    max_misses: u32,
    watchdog_ns: u64,
    digest: DriveDigest,
    round_trip: LatencyHistogram,
    report: FarEndRun,
}

/// Serves runs on `listen` until a stop request; `config` gives each run's configuration
/// (the whole run's TOML, read again at each hello).
pub fn serve(
    listen: SocketAddr,
    mode: Option<Mode>,
    config: impl Fn() -> anyhow::Result<String>,
) -> anyhow::Result<()> {
    let mut end = UdpEnd::bind(listen, udp::Wait::Precise)
        .map_err(|e| anyhow::anyhow!("cannot bind the link's address {listen}: {e}"))?;
    let local = end.local_addr()?;
    // The one line a script waits for (the port, when 0 was asked for).
    println!("listening udp:{local}");
    tracing::info!(%local, session = end.session, "far end: waiting for a host");
    loop {
        let (host, hello) = match end.receive(None, true) {
            Received::Stop => return Ok(()),
            Received::Packet { packet, from, .. } if is_hello(&packet) => (from, packet.header),
            _ => continue,
        };
        let text = match config() {
            Ok(t) => t,
            Err(e) => {
                tracing::error!("far end: the configuration is refused, no run: {e:#}");
                continue;
            }
        };
        end.begin(host);
        // The hello itself is the host's first packet.
        end.tracker.arrive(hello.session, hello.sequence);
        let mut run = match Run::new(&text, mode, &end, host, hello.session) {
            Ok(r) => r,
            Err(e) => {
                tracing::error!("far end: cannot build the run: {e:#}");
                continue;
            }
        };
        tracing::info!(%host, mode = run.mode.as_str(), "far end: run starts");
        end.wait = run.wait;
        run.run(&mut end);
        end.wait = udp::Wait::Precise;
        let r = run.finish(&end);
        println!("{}", serde_json::to_string(&r).unwrap_or_default());
        tracing::info!(ended = %r.ended, cycles = r.cycles, latched = r.latched, "far end: run over");
        if runtime::stop::requested() {
            return Ok(());
        }
    }
}

/// The host's hello: a Drive with `status` RESET and a drive of 0.
fn is_hello(p: &protocol::wire::Packet) -> bool {
    matches!(p.payload, Payload::Drive(d) if d.drive == 0.0) && p.header.status & status::RESET != 0
}

impl Run {
    fn new(
        text: &str,
        mode: Option<Mode>,
        end: &UdpEnd,
        host: SocketAddr,
        host_session: u64,
    ) -> anyhow::Result<Self> {
        let common = runtime::config::common(text)?;
        let pl: PipelineConfig = runtime::config::section(text, "pipeline")?;
        let mode = mode.unwrap_or(pl.mode);
        let cfg: PlantConfig = runtime::config::section(text, "plant")?;
        let rate_hz = common.rate_hz;
        let period_ns = 1e9 / rate_hz;
        Ok(Self {
            plant: Plant::new(&cfg, rate_hz)?,
            guard: crate::guard(text, &pl, rate_hz)?,
            mode,
            rate_hz,
            deadline_ns: (pl.deadline_fraction * period_ns) as u64,
            wait: match (mode, pl.plant.wait) {
                (Mode::Realtime, runtime::config::WaitStrategy::Spin) => udp::Wait::Spin,
                _ => udp::Wait::Precise,
            },
            spin_ns: (pl.link().far_end_spin_us * 1e3) as u64,
            max_misses: pl.max_consecutive_misses,
            watchdog_ns: pl.link().watchdog_ns(mode),
            digest: DriveDigest::default(),
            round_trip: LatencyHistogram::default(),
            report: FarEndRun {
                host: host.to_string(),
                host_session,
                session: end.session,
                mode: mode.as_str().into(),
                ..FarEndRun::default()
            },
        })
    }

    /// The cycles, until the host's stop, a trip or the watchdog has brought the valve to
    /// zero, or a stop request.
    fn run(&mut self, end: &mut UdpEnd) {
        let period_ns = 1e9 / self.rate_hz;
        let start_ns = monotonic_ns() + 1_000_000;
        let mut last_valid_ns = monotonic_ns();
        let mut drive_receive_ns = 0;
        let mut k = 0u64;
        loop {
            let scheduled = start_ns + (k as f64 * period_ns).round() as u64;
            if self.mode == Mode::Realtime {
                sleep_until_ns(scheduled);
            }
            let m = self.plant.sample();
            self.guard.measured(k, &m);
            let p = self.guard.policy();
            let mut s = crate::sensor(k, &m, p.applied(), p.misses());
            s.flags |= crate::guard_flags(&self.guard);
            if self.mode == Mode::Realtime {
                (s.scheduled_ns, s.wake_ns) = (scheduled, monotonic_ns());
            }
            s.drive_receive_ns = std::mem::take(&mut drive_receive_ns);
            s.publish_ns = monotonic_ns();
            end.spin_until(s.publish_ns + self.spin_ns);
            if let Err(e) = end.send(&Payload::Sensor(s), self.status()) {
                tracing::error!(error = %e, "far end: send failed");
            }
            let deadline = match (self.mode, self.guard.ramping_to_stop()) {
                // Ramping to zero: no waiting for a drive, only for the host's stop.
                (Mode::Lockstep, true) => s.publish_ns,
                (Mode::Lockstep, false) => last_valid_ns + self.watchdog_ns,
                (Mode::Realtime, _) => s.publish_ns + self.deadline_ns,
            };
            let drive = match self.drive_for(end, k, deadline) {
                DriveWait::Drive(d) => Some(d),
                DriveWait::Missed => None,
                DriveWait::Over(why) => {
                    self.report.ended = why.into();
                    self.ramp_to_zero(k, last_valid_ns);
                    return;
                }
            };
            let applied = match drive {
                Some(d) if !self.guard.ramping_to_stop() => {
                    let now = monotonic_ns();
                    (last_valid_ns, drive_receive_ns) = (now, now);
                    self.round_trip.push(now.saturating_sub(s.publish_ns));
                    self.guard
                        .on_drive(k, d.drive, d.reference_m_s2, s.acceleration_m_s2, d.flags)
                }
                _ if self.guard.ramping_to_stop() => self.guard.ramp(),
                _ => {
                    let silent_ns = monotonic_ns().saturating_sub(last_valid_ns);
                    if silent_ns >= self.watchdog_ns {
                        let ms = |ns: u64| ns as f64 / 1e6;
                        self.guard.operator_trip(Trip::new(
                            "io_watchdog",
                            ms(silent_ns),
                            ms(self.watchdog_ns),
                            k,
                        ));
                        self.report.ended = "watchdog".into();
                        self.guard.ramp()
                    } else {
                        self.guard.on_miss(k, self.max_misses)
                    }
                }
            };
            self.plant.step(applied);
            self.digest.push(applied);
            k += 1;
            self.report.cycles = k;
            if self.guard.finished() {
                self.note_zero(last_valid_ns);
                return;
            }
            if runtime::stop::requested() {
                self.report.ended = "interrupted".into();
                self.ramp_to_zero(k, last_valid_ns);
                return;
            }
        }
    }

    /// Drive(k), until `deadline_ns`; an older drive is late (counted), a drive with STOP
    /// or a host's latched fault ends the run.
    fn drive_for(&mut self, end: &mut UdpEnd, k: u64, deadline_ns: u64) -> DriveWait {
        loop {
            match end.receive(Some(deadline_ns), false) {
                Received::Timeout => return DriveWait::Missed,
                Received::Stop => return DriveWait::Over("interrupted"),
                Received::Bad(_) | Received::Stranger(_) => {}
                Received::Packet {
                    packet, arrival, ..
                } => {
                    let Payload::Drive(d) = packet.payload else {
                        end.counters.refused += 1;
                        continue;
                    };
                    if arrival == Arrival::Restart {
                        // Another start of the host: this run's host is gone.
                        return DriveWait::Over("host_restart");
                    }
                    if !arrival.accepted() {
                        continue;
                    }
                    if d.flags & flags::STOP != 0 {
                        return DriveWait::Over(
                            if packet.header.status & status::LATCHED_FAULT != 0 {
                                "host_trip"
                            } else {
                                "stop"
                            },
                        );
                    }
                    if d.cycle == k {
                        return DriveWait::Drive(d);
                    }
                    self.report.late_drives += 1;
                    end.counters.late += 1;
                }
            }
        }
    }

    /// Ramps the valve to zero without waiting for drives (the run is over).
    fn ramp_to_zero(&mut self, mut k: u64, last_valid_ns: u64) {
        self.guard.stop();
        while !self.guard.finished() {
            self.guard.measured(k, &self.plant.sample());
            // After the run's last cycle: not in the digest of the run's drives.
            let applied = self.guard.ramp();
            self.plant.step(applied);
            k += 1;
        }
        self.note_zero(last_valid_ns);
    }

    fn note_zero(&mut self, last_valid_ns: u64) {
        if self.guard.tripped().is_some() || self.report.ended != "stop" {
            let ms = monotonic_ns().saturating_sub(last_valid_ns) as f64 / 1e6;
            self.report.zero_after_last_drive_ms = Some(ms);
        }
    }

    /// The header's status bits now.
    fn status(&self) -> u32 {
        let mut st = 0;
        match self.guard.tripped() {
            Some(t) if t.signal == "io_watchdog" => st |= status::WATCHDOG | status::LATCHED_FAULT,
            Some(_) => st |= status::INTERLOCK | status::LATCHED_FAULT,
            None if !self.guard.ramping_to_stop() => st |= status::VALVE_ENABLED,
            None => {}
        }
        st
    }

    fn finish(mut self, end: &UdpEnd) -> FarEndRun {
        let r = &mut self.report;
        r.trip = self.guard.tripped().cloned();
        if r.ended.is_empty() {
            r.ended = if r.trip.is_some() {
                "interlock"
            } else {
                "stop"
            }
            .into();
        }
        r.latched = r.trip.is_some() || r.ended != "stop";
        r.counters = end.counters;
        r.deadline_misses = self.guard.policy().misses();
        r.round_trip_p50_ns = self.round_trip.quantile_ns(0.5);
        r.round_trip_p99_ns = self.round_trip.quantile_ns(0.99);
        r.applied_drive_digest = self.digest.hex();
        self.report
    }
}

/// What waiting for Drive(k) gave.
enum DriveWait {
    Drive(Drive),
    Missed,
    /// The run is over (why).
    Over(&'static str),
}
