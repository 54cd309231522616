//! The recorder's library: MCAP schemas ([`schema`]), the writer ([`writer`]), the
//! tolerant reader ([`reader`]) and per-topic bookkeeping of what arrived (counts and
//! sequence gaps).

pub mod metadata;
pub mod reader;
pub mod schema;
pub mod sink;
pub mod writer;

/// Counts messages of one stream and the cycles missing from it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StreamCount {
    /// Messages received.
    pub messages: u64,
    /// Cycles skipped between consecutive messages (sequence gaps).
    pub gaps: u64,
    next: Option<u64>,
}

impl StreamCount {
    /// Adds a message of cycle `k` (streams are in cycle order; a repeat is not a gap).
    pub fn push(&mut self, k: u64) {
        if let Some(n) = self.next {
            self.gaps += k.saturating_sub(n);
        }
        self.messages += 1;
        self.next = Some(k + 1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_schema_describes_exactly_its_message_layout() {
        use protocol::services::Topic;
        use std::mem::size_of;
        let sizes = [
            (Topic::Sensor, size_of::<protocol::Sensor>()),
            (Topic::Drive, size_of::<protocol::Drive>()),
            (Topic::Notch, size_of::<protocol::NotchCommand>()),
            (Topic::Excitation, size_of::<protocol::ExcitationCommand>()),
            (Topic::Status, size_of::<protocol::DetectorStatus>()),
            (Topic::Recorder, size_of::<protocol::RecorderStatus>()),
            (Topic::Truth, size_of::<protocol::PlantTruth>()),
            (Topic::Events, size_of::<protocol::Event>()),
        ];
        let tap = (Topic::Tap, size_of::<protocol::CycleRecord>());
        let operator = (Topic::Operator, size_of::<protocol::OperatorCommand>());
        for (t, n) in sizes.into_iter().chain([tap, operator]) {
            let (_, text) = schema::schema(t);
            assert_eq!(schema::schema_size(&text), Some(n), "{t:?}");
        }
        // And the CDR body round-trips the bytes.
        let d = protocol::Drive {
            cycle: 7,
            drive: -0.25,
            ..Default::default()
        };
        let mut body = Vec::new();
        schema::cdr(&d, &mut body);
        assert_eq!(&body[..4], &schema::CDR_HEADER);
        assert_eq!(schema::from_cdr::<protocol::Drive>(&body), Some(d));
        assert_eq!(schema::from_cdr::<protocol::Drive>(&body[..20]), None);
    }

    #[test]
    fn gaps_are_missing_cycles() {
        let mut c = StreamCount::default();
        for k in [0, 1, 2, 5, 6, 9] {
            c.push(k);
        }
        assert_eq!((c.messages, c.gaps), (6, 2 + 2));
    }
}
