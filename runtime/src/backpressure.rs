//! Lockstep back-pressure: the plant (the clock) keeps the recorder within a lead of cycles,
//! so in lockstep the recorder never loses a sample however slow it is, and in real time
//! nothing waits on it at all.

/// The plant's view of the recorder's progress.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecorderLead {
    lead: u64,
    recorded: u64,
}

impl RecorderLead {
    /// The plant may run at most `lead` cycles ahead of the recorder. A quarter of the
    /// recorder's tap buffer (4096) leaves room for the messages of other topics.
    pub const DEFAULT_LEAD: u64 = 1024;

    /// Nothing recorded yet.
    pub fn new(lead: u64) -> Self {
        Self { lead, recorded: 0 }
    }

    /// Cycle `k` must wait for the recorder.
    #[inline]
    pub fn must_wait(&self, k: u64) -> bool {
        k >= self.recorded.saturating_add(self.lead)
    }

    /// The recorder has every cycle below `next_cycle` (its status); progress only grows.
    #[inline]
    pub fn progress(&mut self, next_cycle: u64) {
        self.recorded = self.recorded.max(next_cycle);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn waits_exactly_at_the_lead_and_resumes_on_progress() {
        let mut l = RecorderLead::new(4);
        assert!((0..4).all(|k| !l.must_wait(k)));
        assert!(l.must_wait(4));
        l.progress(1);
        assert!(!l.must_wait(4) && l.must_wait(5));
        // An older status (reordered) does not move it back.
        l.progress(0);
        assert!(!l.must_wait(4));
    }

    #[test]
    fn a_plant_never_outruns_a_stalled_recorder_by_more_than_the_lead() {
        // Simulate: the recorder records one cycle every third plant attempt.
        let mut l = RecorderLead::new(8);
        let (mut k, mut recorder_next, mut max_ahead) = (0u64, 0u64, 0u64);
        for step in 0..10_000u64 {
            if step % 3 == 0 && recorder_next < k {
                recorder_next += 1;
                l.progress(recorder_next);
            }
            if !l.must_wait(k) {
                k += 1;
            }
            max_ahead = max_ahead.max(k - recorder_next);
        }
        assert!(max_ahead <= 8, "{max_ahead}");
        assert!(k > 3000, "made progress: {k}");
    }
}
