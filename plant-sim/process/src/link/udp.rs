//! One end of the link: a UDP socket, this end's session and sequence, the other end's
//! [`SequenceTracker`] and the [`LinkCounters`] of what arrived. Sending encodes into a
//! buffer owned here and receiving reads into one: nothing allocates per packet.

use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::os::fd::AsRawFd;
use std::time::Duration;

use protocol::wire::packet::MAX_PACKET_BYTES;
use protocol::wire::{
    Arrival, LinkCounters, Packet, PacketError, PacketHeader, Payload, SequenceTracker, decode,
    encode,
};
use runtime::clock::monotonic_ns;

/// Longest a wait without a deadline sleeps before it looks at a stop request, ns.
const STOP_POLL_NS: u64 = 50_000_000;

/// What one wait for a packet gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Received {
    /// A packet of the contract from `from`, and how its sequence relates to the last.
    Packet {
        /// The packet.
        packet: Packet,
        /// Its sender.
        from: SocketAddr,
        /// Accepted, duplicate, reordered, a restart of the other end.
        arrival: Arrival,
    },
    /// A datagram that is not a good packet (counted as corrupt or refused).
    Bad(PacketError),
    /// A good packet from an address that is not this link's other end (counted, refused).
    Stranger(SocketAddr),
    /// The deadline passed.
    Timeout,
    /// A stop was requested (SIGINT, SIGTERM) while waiting.
    Stop,
}

/// One end of the link.
#[derive(Debug)]
pub struct UdpEnd {
    socket: UdpSocket,
    /// This end's session (random per start, never 0).
    pub session: u64,
    sequence: u64,
    /// The other end, once known (the bridge: its `peer`; the far end: the host of the run).
    pub peer: Option<SocketAddr>,
    /// The other end's session and newest sequence.
    pub tracker: SequenceTracker,
    /// What arrived from the other end.
    pub counters: LinkCounters,
    /// The first refusal (another version, layout or kind), named in the report.
    pub first_refusal: Option<PacketError>,
    tx: [u8; MAX_PACKET_BYTES],
    /// Larger than any packet: a longer datagram is read whole and refused by its size.
    rx: [u8; 2048],
    /// How it waits: `ppoll` to the nanosecond, polling with yields, or a blocking
    /// receive whose timeout the kernel rounds up to its tick.
    pub wait: Wait,
    /// The blocking receive's timeout now (a system call to change).
    timeout: Option<Duration>,
    /// [`Wait::Spin`] polls until this instant (CLOCK_MONOTONIC, ns), then sleeps.
    spin_until_ns: u64,
}

/// How an end waits for a datagram.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wait {
    /// `ppoll` on a non-blocking socket: wakes at the deadline to within the timer's
    /// resolution, at the price of a high-resolution timer armed and a second system call
    /// per wait (measured here with a C echo: 6.5 µs more per round trip than blocking).
    Precise,
    /// A blocking receive with the socket's timeout: the cheapest wake-up on a packet, but
    /// a timeout ends up to two kernel ticks late (8 ms at HZ = 250).
    Blocking,
    /// Poll the non-blocking socket and `sched_yield` between polls, until
    /// [`UdpEnd::spin_until`]'s instant (or the deadline, if sooner), with no timer armed;
    /// then as [`Wait::Precise`]. What a real-time target does while it waits for its
    /// drive: a SCHED_FIFO end gives its core to the programs of its own priority (the
    /// bridge, when both share a core) and spins only where the core has nothing else of
    /// that priority to run; programs of a lower priority wait out the budget.
    Spin,
}

impl Wait {
    /// Non-blocking socket?
    fn polls(self) -> bool {
        self != Wait::Blocking
    }
}

impl UdpEnd {
    /// Binds `listen`.
    pub fn bind(listen: SocketAddr, wait: Wait) -> std::io::Result<Self> {
        let socket = UdpSocket::bind(listen)?;
        socket.set_nonblocking(wait.polls())?;
        Ok(Self {
            socket,
            session: fresh_session(),
            sequence: 0,
            peer: None,
            tracker: SequenceTracker::default(),
            counters: LinkCounters::default(),
            first_refusal: None,
            tx: [0; MAX_PACKET_BYTES],
            rx: [0; 2048],
            wait,
            timeout: None,
            spin_until_ns: 0,
        })
    }

    /// The address it is bound to.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// A new session towards a new other end: the tracker and counters start over.
    pub fn begin(&mut self, peer: SocketAddr) {
        self.peer = Some(peer);
        self.sequence = 0;
        self.tracker = SequenceTracker::default();
        self.counters = LinkCounters::default();
        self.first_refusal = None;
    }

    /// Sends `payload` to the other end with `status`, the echo of the newest sequence
    /// received, and this end's clock.
    pub fn send(&mut self, payload: &Payload, status: u32) -> std::io::Result<()> {
        let Some(peer) = self.peer else {
            return Ok(());
        };
        self.sequence += 1;
        let header = PacketHeader {
            session: self.session,
            sequence: self.sequence,
            echo: self.tracker.newest(),
            cycle: payload.cycle(),
            sent_ns: monotonic_ns(),
            status,
            ..PacketHeader::default()
        };
        let n = encode(&header, payload, &mut self.tx);
        match self.socket.send_to(&self.tx[..n], peer) {
            Ok(_) => Ok(()),
            // The other end is not (yet, or no longer) there, or the send queue is full:
            // the packet is lost, and the other end's watchdog and counters say so.
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::ConnectionRefused | ErrorKind::WouldBlock
                ) =>
            {
                Ok(())
            }
            Err(e) => Err(e),
        }
    }

    /// Waits for the next datagram until `deadline_ns` (CLOCK_MONOTONIC; `None`: until a
    /// stop request), classifies it and counts it. `accept_from_any`: the far end between
    /// runs, which takes a new host from whoever says hello. The wait is `ppoll` on the
    /// non-blocking socket: a socket's own receive timeout is rounded up to the kernel's
    /// tick (4 ms at HZ = 250), far longer than a period.
    pub fn receive(&mut self, deadline_ns: Option<u64>, accept_from_any: bool) -> Received {
        let (n, from) = loop {
            let spin = self.wait == Wait::Spin && monotonic_ns() < self.spin_until_ns;
            if self.wait.polls() && !spin {
                // Wait first (ppoll returns at once if a datagram is queued): one system
                // call fewer than trying the receive first.
                let now = monotonic_ns();
                let wait_ns = match deadline_ns {
                    Some(d) => d.saturating_sub(now).min(STOP_POLL_NS),
                    None => STOP_POLL_NS,
                };
                wait_readable(&self.socket, wait_ns);
            }
            if self.wait == Wait::Blocking {
                let now = monotonic_ns();
                let wait_ns = match deadline_ns {
                    Some(d) if now >= d => return Received::Timeout,
                    Some(d) => (d - now).min(STOP_POLL_NS),
                    None => STOP_POLL_NS,
                };
                if let Err(e) = self.set_timeout(wait_ns) {
                    tracing::error!(error = %e, "link: cannot set the socket's timeout");
                    return Received::Timeout;
                }
            }
            match self.socket.recv_from(&mut self.rx) {
                Ok(got) => break got,
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                    if spin {
                        std::thread::yield_now();
                    }
                    if self.wait == Wait::Blocking {
                        if runtime::stop::requested() {
                            return Received::Stop;
                        }
                        continue;
                    }
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                // An ICMP error of an earlier send (the other end's port closed).
                Err(e) if e.kind() == ErrorKind::ConnectionRefused => continue,
                Err(e) => {
                    tracing::error!(error = %e, "link: receive failed");
                    return Received::Timeout;
                }
            }
            if runtime::stop::requested() {
                return Received::Stop;
            }
            if deadline_ns.is_some_and(|d| monotonic_ns() >= d) {
                return Received::Timeout;
            }
        };
        let packet = match decode(&self.rx[..n]) {
            Ok(p) => p,
            Err(e) => {
                match e {
                    PacketError::TooShort { .. } | PacketError::Magic { .. } => {
                        self.counters.corrupt += 1;
                    }
                    PacketError::Crc { .. } => self.counters.corrupt += 1,
                    PacketError::Version { .. }
                    | PacketError::Layout { .. }
                    | PacketError::Payload { .. } => {
                        self.counters.refused += 1;
                        if self.first_refusal.is_none() {
                            tracing::warn!(from = %from, "link: refused: {e}");
                            self.first_refusal = Some(e);
                        }
                    }
                }
                return Received::Bad(e);
            }
        };
        if !accept_from_any && self.peer != Some(from) {
            self.counters.refused += 1;
            return Received::Stranger(from);
        }
        let arrival = self
            .tracker
            .arrive(packet.header.session, packet.header.sequence);
        SequenceTracker::count(arrival, false, &mut self.counters);
        Received::Packet {
            packet,
            from,
            arrival,
        }
    }
}

impl UdpEnd {
    /// With [`Wait::Spin`], the receives until `ns` (CLOCK_MONOTONIC) poll instead of
    /// sleeping.
    pub fn spin_until(&mut self, ns: u64) {
        self.spin_until_ns = ns;
    }

    /// The blocking receive's timeout, changed only when it moves by more than a
    /// millisecond (the kernel rounds it to its tick anyway).
    fn set_timeout(&mut self, wait_ns: u64) -> std::io::Result<()> {
        let d = Duration::from_nanos(wait_ns.max(1_000));
        if self
            .timeout
            .is_none_or(|t| t.abs_diff(d) > Duration::from_millis(1))
        {
            self.socket.set_read_timeout(Some(d))?;
            self.timeout = Some(d);
        }
        Ok(())
    }
}

/// A session id for this start: the clock and the process id mixed (splitmix64), never 0.
pub fn fresh_session() -> u64 {
    let mut z = monotonic_ns() ^ (u64::from(std::process::id()) << 32) ^ 0x9E37_79B9_7F4A_7C15;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    (z ^ (z >> 31)).max(1)
}

/// Sleeps until `socket` is readable or `wait_ns` has passed (`ppoll`, the kernel's
/// high-resolution timers; a signal ends it early, which the caller's loop absorbs).
fn wait_readable(socket: &UdpSocket, wait_ns: u64) {
    let mut fds = libc::pollfd {
        fd: socket.as_raw_fd(),
        events: libc::POLLIN,
        revents: 0,
    };
    let ts = libc::timespec {
        tv_sec: (wait_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (wait_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: one valid pollfd, a valid timespec, no signal mask.
    unsafe {
        libc::ppoll(&mut fds, 1, &ts, std::ptr::null());
    }
}
