//! The floors: a ping-pong between two processes, pinned to CPUs 0 and 1 like the loop's
//! plant and controller, through a bare iceoryx2 publish–subscribe pair (busy poll) and
//! through a Unix datagram socket (blocking receive). The round trip is measured on the
//! pinging side. The iceoryx2 pair runs three times: back to back (the floor); paced at the
//! loop's rate with the plant's wake-up (sleep to `spin` before the start, then spin), as
//! the loop's round trip starts; and paced with two more (idle) subscribers on each of its
//! services, as the loop's Sensor and Drive each have three (controller or plant, detector,
//! recorder). The last is the loop's shape without its computation.

use std::os::unix::net::UnixDatagram;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;

use anyhow::Context;
use hdrhistogram::Histogram;
use iceoryx2::prelude::*;
use runtime::clock::monotonic_ns;

/// Which transport.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Kind {
    /// iceoryx2 publish–subscribe, both sides spinning.
    Iceoryx2,
    /// Unix datagram socket, blocking receive.
    UnixDatagram,
}

impl Kind {
    /// Report name.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Iceoryx2 => "iceoryx2_ping_pong",
            Kind::UnixDatagram => "unix_datagram_ping_pong",
        }
    }
}

/// One baseline: round trips, ns.
#[derive(Debug, Clone)]
pub struct Baseline {
    /// The transport.
    pub kind: Kind,
    /// Round trips started at this rate (None: back to back), with the plant's wake-up.
    pub pacing: Option<Pacing>,
    /// Idle subscribers added to each service (iceoryx2 only).
    pub extra_subscribers: usize,
    /// Round-trip times, ns.
    pub hist: Histogram<u64>,
}

impl Baseline {
    /// Report name.
    pub fn name(&self) -> &'static str {
        match (self.kind, self.pacing, self.extra_subscribers) {
            (Kind::Iceoryx2, None, 0) => "iceoryx2_ping_pong",
            (Kind::Iceoryx2, Some(_), 0) => "iceoryx2_ping_pong_paced",
            (Kind::Iceoryx2, _, _) => "iceoryx2_ping_pong_paced_3_subscribers",
            (k, _, _) => k.name(),
        }
    }
}

/// Round trips started at absolute times k·period, as the plant wakes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pacing {
    /// Start-to-start period, ns.
    pub period_ns: u64,
    /// Sleep until this long before the start, then spin, ns.
    pub spin_ns: u64,
}

const WARMUP: u64 = 1_000;

fn pin(cpu: usize) {
    if let Some(c) = runtime::rt::core_ids().into_iter().find(|c| c.id == cpu) {
        let _ = runtime::rt::pin_to(c);
    }
}

fn names(id: &str) -> (String, String) {
    (
        format!("shaketable/{id}/ping"),
        format!("shaketable/{id}/pong"),
    )
}

fn sockets(id: &str) -> (PathBuf, PathBuf) {
    let d = std::env::temp_dir();
    (
        d.join(format!("shaketable-{id}-ping.sock")),
        d.join(format!("shaketable-{id}-pong.sock")),
    )
}

/// Measures `n` round trips of `kind` against a peer process (`shaketable ping-peer`);
/// `pacing` and `extra_subscribers` apply to iceoryx2 only.
pub fn ping_pong(
    kind: Kind,
    n: u64,
    pacing: Option<Pacing>,
    extra_subscribers: usize,
) -> anyhow::Result<Baseline> {
    let id = format!("pp{}-{}", std::process::id(), monotonic_ns() % 1_000_000);
    let exe = std::env::current_exe()?;
    let total = n + WARMUP;
    let mut hist = Histogram::new_with_bounds(1, 100_000_000_000, 3)?;
    // This thread is pinned after the peer is started (a child inherits the mask).
    match kind {
        Kind::Iceoryx2 => {
            let (_node, ping, pong) = open_pair(&id)?;
            let (tx, rx) = (publisher(&ping)?, subscriber(&pong)?);
            // Idle: never read (their queues overflow, the publisher reclaims the oldest).
            let mut idle = Vec::with_capacity(2 * extra_subscribers);
            for _ in 0..extra_subscribers {
                idle.push(subscriber(&ping)?);
                idle.push(subscriber(&pong)?);
            }
            let mut peer = spawn_peer(&exe, kind, &id, total)?;
            pin(0);
            // The peer is connected when it has subscribed.
            let t0 = monotonic_ns();
            while ping.dynamic_config().number_of_subscribers() == 0
                || pong.dynamic_config().number_of_publishers() == 0
            {
                anyhow::ensure!(
                    monotonic_ns() - t0 < 30_000_000_000,
                    "ping-peer never connected"
                );
                std::thread::sleep(Duration::from_millis(1));
            }
            let start = monotonic_ns() + 1_000_000;
            for i in 0..total {
                if let Some(pace) = pacing {
                    let due = start + i * pace.period_ns;
                    runtime::clock::sleep_until_ns(due.saturating_sub(pace.spin_ns));
                    while monotonic_ns() < due {
                        core::hint::spin_loop();
                    }
                }
                let t = monotonic_ns();
                tx.send_copy(i).context("iceoryx2")?;
                loop {
                    if let Some(s) = rx.receive().context("iceoryx2")?
                        && *s == i
                    {
                        break;
                    }
                    core::hint::spin_loop();
                }
                if i >= WARMUP {
                    let _ = hist.record((monotonic_ns() - t).max(1));
                }
            }
            let _ = peer.wait();
        }
        Kind::UnixDatagram => {
            let (a, b) = sockets(&id);
            let _ = std::fs::remove_file(&a);
            let sock = UnixDatagram::bind(&a).context("bind ping socket")?;
            let mut peer = spawn_peer(&exe, kind, &id, total)?;
            pin(0);
            let t0 = monotonic_ns();
            while !b.exists() {
                anyhow::ensure!(
                    monotonic_ns() - t0 < 30_000_000_000,
                    "ping-peer never bound"
                );
                std::thread::sleep(Duration::from_millis(1));
            }
            sock.connect(&b)?;
            let mut buf = [0u8; 8];
            for i in 0..total {
                let t = monotonic_ns();
                sock.send(&i.to_le_bytes())?;
                sock.recv(&mut buf)?;
                if i >= WARMUP {
                    let _ = hist.record((monotonic_ns() - t).max(1));
                }
            }
            let _ = peer.wait();
            let _ = std::fs::remove_file(&a);
        }
    }
    let ipc = kind == Kind::Iceoryx2;
    Ok(Baseline {
        kind,
        pacing: pacing.filter(|_| ipc),
        extra_subscribers: if ipc { extra_subscribers } else { 0 },
        hist,
    })
}

/// The two u64 services of a ping-pong, and the node that holds them.
type PingPong = (Node<ipc::Service>, U64Service, U64Service);

fn open_pair(id: &str) -> anyhow::Result<PingPong> {
    set_log_level_from_env_or(LogLevel::Error);
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .context("iceoryx2")?;
    let (ping, pong) = names(id);
    let open = |name: String| {
        let service_name: ServiceName = name.as_str().try_into().context("iceoryx2")?;
        node.service_builder(&service_name)
            .publish_subscribe::<u64>()
            .open_or_create()
            .context("iceoryx2")
    };
    let (ping, pong) = (open(ping)?, open(pong)?);
    Ok((node, ping, pong))
}

/// One side's u64 service of a ping-pong.
type U64Service =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, u64, ()>;

fn publisher(
    s: &U64Service,
) -> anyhow::Result<iceoryx2::port::publisher::Publisher<ipc::Service, u64, ()>> {
    s.publisher_builder().create().context("iceoryx2")
}

fn subscriber(
    s: &U64Service,
) -> anyhow::Result<iceoryx2::port::subscriber::Subscriber<ipc::Service, u64, ()>> {
    s.subscriber_builder().create().context("iceoryx2")
}

fn spawn_peer(
    exe: &std::path::Path,
    kind: Kind,
    id: &str,
    n: u64,
) -> anyhow::Result<std::process::Child> {
    let kind = match kind {
        Kind::Iceoryx2 => "iceoryx2",
        Kind::UnixDatagram => "unix-datagram",
    };
    Command::new(exe)
        .args([
            "ping-peer",
            "--kind",
            kind,
            "--id",
            id,
            "--n",
            &n.to_string(),
        ])
        .stdin(Stdio::null())
        .spawn()
        .context("cannot start the ping-pong peer")
}

/// The peer side: answers `n` pings, pinned to CPU 1.
pub fn peer(kind: Kind, id: &str, n: u64) -> anyhow::Result<()> {
    pin(1);
    match kind {
        Kind::Iceoryx2 => {
            let (_node, ping, pong) = open_pair(id)?;
            let (rx, tx) = (subscriber(&ping)?, publisher(&pong)?);
            let mut answered = 0;
            let t0 = monotonic_ns();
            while answered < n {
                if let Some(s) = rx.receive().context("iceoryx2")? {
                    tx.send_copy(*s).context("iceoryx2")?;
                    answered += 1;
                } else {
                    core::hint::spin_loop();
                    anyhow::ensure!(monotonic_ns() - t0 < 600_000_000_000, "ping-pong timed out");
                }
            }
        }
        Kind::UnixDatagram => {
            let (a, b) = sockets(id);
            let _ = std::fs::remove_file(&b);
            let sock = UnixDatagram::bind(&b)?;
            sock.connect(&a)?;
            sock.set_read_timeout(Some(Duration::from_secs(60)))?;
            let mut buf = [0u8; 8];
            for _ in 0..n {
                sock.recv(&mut buf)?;
                sock.send(&buf)?;
            }
            let _ = std::fs::remove_file(&b);
        }
    }
    Ok(())
}
