//! The recorder's library: per-topic bookkeeping of what arrived (counts and sequence gaps).
//! MCAP writing and replay land with issue #5.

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
    fn gaps_are_missing_cycles() {
        let mut c = StreamCount::default();
        for k in [0, 1, 2, 5, 6, 9] {
            c.push(k);
        }
        assert_eq!((c.messages, c.gaps), (6, 2 + 2));
    }
}
