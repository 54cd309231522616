//! What the receiving end of a link keeps: the other end's session and sequence, the
//! counters of everything that went wrong, and the leaky error bucket that turns too many
//! errors into a trip (LinuxCNC `hm2_eth`'s rule: +`per_error` for each error, −1 for each
//! good cycle, tripped at `limit`). Plain values, no allocation.

/// Counters of one direction of a link, as the receiver saw it.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct LinkCounters {
    /// Packets accepted.
    pub received: u64,
    /// Sequence numbers never seen (a jump forward of n + 1 counts n).
    pub lost: u64,
    /// Accepted but after the cycle they belong to was over.
    pub late: u64,
    /// A sequence number seen before.
    pub duplicated: u64,
    /// Older than the newest accepted: dropped.
    pub reordered: u64,
    /// Failed the magic or the CRC.
    pub corrupt: u64,
    /// Another version, layout or kind (named in the log once).
    pub refused: u64,
    /// The other end's session changed: it restarted.
    pub restarts: u64,
}

impl LinkCounters {
    /// Everything that was not a good packet.
    pub fn errors(&self) -> u64 {
        self.lost + self.late + self.duplicated + self.reordered + self.corrupt + self.refused
    }
}

/// How a packet's session and sequence number relate to what came before.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arrival {
    /// The first packet of the other end's first session.
    First,
    /// The next one, after `lost` missing ones (0: none).
    InOrder {
        /// Sequence numbers skipped.
        lost: u64,
    },
    /// A sequence number already accepted.
    Duplicate,
    /// Older than the newest accepted.
    Reordered,
    /// Another session: the other end restarted (the sequence starts over).
    Restart,
}

impl Arrival {
    /// The packet is to be used.
    pub fn accepted(self) -> bool {
        matches!(
            self,
            Arrival::First | Arrival::InOrder { .. } | Arrival::Restart
        )
    }
}

/// The other end's session and newest sequence number.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SequenceTracker {
    session: u64,
    newest: u64,
}

impl SequenceTracker {
    /// Classifies a packet and, if it is accepted, takes it as the newest.
    pub fn arrive(&mut self, session: u64, sequence: u64) -> Arrival {
        let arrival = if self.session == 0 {
            Arrival::First
        } else if session != self.session {
            Arrival::Restart
        } else if sequence > self.newest {
            Arrival::InOrder {
                lost: sequence - self.newest - 1,
            }
        } else if sequence == self.newest {
            Arrival::Duplicate
        } else {
            Arrival::Reordered
        };
        if arrival.accepted() {
            (self.session, self.newest) = (session, sequence);
        }
        arrival
    }

    /// The newest accepted sequence number (the echo to send back; 0: none).
    pub fn newest(&self) -> u64 {
        self.newest
    }

    /// Counts `arrival` (and `late`) into `c`.
    pub fn count(arrival: Arrival, late: bool, c: &mut LinkCounters) {
        match arrival {
            Arrival::First => c.received += 1,
            Arrival::InOrder { lost } => {
                c.received += 1;
                c.lost += lost;
            }
            Arrival::Restart => {
                c.received += 1;
                c.restarts += 1;
            }
            Arrival::Duplicate => c.duplicated += 1,
            Arrival::Reordered => c.reordered += 1,
        }
        if late && arrival.accepted() {
            c.late += 1;
        }
    }
}

/// The leaky error bucket: errors fill it by `per_error`, good cycles drain it by one, and
/// it latches at `limit`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ErrorBucket {
    level: u32,
    per_error: u32,
    limit: u32,
    tripped: bool,
}

impl ErrorBucket {
    /// A bucket with `hm2_eth`'s rule when `per_error` 2 and `limit` 10.
    pub fn new(per_error: u32, limit: u32) -> Self {
        Self {
            level: 0,
            per_error,
            limit: limit.max(1),
            tripped: false,
        }
    }

    /// One error; true once the bucket has reached its limit (latched).
    pub fn error(&mut self) -> bool {
        self.level = self.level.saturating_add(self.per_error);
        self.tripped |= self.level >= self.limit;
        self.tripped
    }

    /// One good cycle.
    pub fn good(&mut self) {
        self.level = self.level.saturating_sub(1);
    }

    /// Its level now.
    pub fn level(&self) -> u32 {
        self.level
    }

    /// It reached its limit (it stays so).
    pub fn tripped(&self) -> bool {
        self.tripped
    }
}
