//! The live line `shaketable run` shows on a terminal, fed from the tap, the notch sets and
//! the events the monitor already reads off the loop (never from the loop itself):
//!
//! ```text
//! t 2.30 / 5.00 s  error rms 0.052 m/s² (last 0.25 s)  misses 3  notch 38.9 66.1 Hz
//! ```
//!
//! The line is redrawn in place (`\r`, erase to the end) every [`Console::EVERY`]; a trip
//! replaces the notch part and stays. [`Console`] only formats: the process writes.

use std::time::{Duration, Instant};

use protocol::messages::{CycleRecord, Event, NotchCommand, contents, event, flags};

/// The live line's state.
#[derive(Debug)]
pub struct Console {
    rate_hz: f64,
    total_cycles: u64,
    /// The last cycle seen.
    cycle: u64,
    /// Σ (a_r − a)² and the count since the last line.
    sum_sq: f64,
    n: u64,
    /// The rms of the last interval that had samples, m/s².
    rms_m_s2: Option<f64>,
    /// The plant's count of deadline misses.
    misses: u64,
    /// Centres of the notch set in force, Hz (sections in use only).
    notch_hz: Vec<f64>,
    trip: Option<String>,
    next: Option<Instant>,
}

impl Console {
    /// How often the line is redrawn.
    pub const EVERY: Duration = Duration::from_millis(250);

    /// A line for a run of `total_cycles` at `rate_hz`.
    pub fn new(rate_hz: f64, total_cycles: u64) -> Self {
        Self {
            rate_hz,
            total_cycles,
            cycle: 0,
            sum_sq: 0.0,
            n: 0,
            rms_m_s2: None,
            misses: 0,
            notch_hz: Vec::new(),
            trip: None,
            next: None,
        }
    }

    /// One tap record.
    pub fn tap(&mut self, r: &CycleRecord) {
        if r.contents & contents::SENSOR != 0 && r.sensor.flags & flags::STOP == 0 {
            self.cycle = self.cycle.max(r.sensor.cycle);
            self.misses = self.misses.max(r.sensor.deadline_misses);
        }
        if r.contents & contents::DRIVE != 0 {
            let e = r.drive.tracking_error_m_s2;
            if e.is_finite() {
                self.sum_sq += e * e;
                self.n += 1;
            }
        }
    }

    /// A notch set published by the detector.
    pub fn notch(&mut self, c: &NotchCommand) {
        let n = (c.set.count as usize).min(c.set.centre_hz.len());
        self.notch_hz = c.set.centre_hz[..n].to_vec();
    }

    /// An event from the plant: a trip is shown from now on.
    pub fn event(&mut self, e: &Event) {
        if e.kind == event::TRIP && self.trip.is_none() {
            self.trip = Some(format!(
                "TRIP {} = {:.4} (limit {:.4}) at {:.3} s",
                e.signal(),
                e.value,
                e.limit,
                e.cycle as f64 / self.rate_hz
            ));
        }
    }

    /// The line, when one is due at `now` (the first at once).
    pub fn due(&mut self, now: Instant) -> Option<String> {
        if self.next.is_some_and(|t| now < t) {
            return None;
        }
        self.next = Some(now + Self::EVERY);
        Some(self.line())
    }

    /// The line as it stands (the rms of what came since the last line).
    pub fn line(&mut self) -> String {
        if self.n > 0 {
            self.rms_m_s2 = Some((self.sum_sq / self.n as f64).sqrt());
        }
        self.sum_sq = 0.0;
        self.n = 0;
        let t = self.cycle as f64 / self.rate_hz;
        let total = self.total_cycles as f64 / self.rate_hz;
        let rms = self
            .rms_m_s2
            .map_or("—".to_owned(), |v| format!("{v:.3} m/s²"));
        let tail = match (&self.trip, self.notch_hz.is_empty()) {
            (Some(trip), _) => trip.clone(),
            (None, true) => "no notch".to_owned(),
            (None, false) => {
                let hz: Vec<String> = self.notch_hz.iter().map(|f| format!("{f:.1}")).collect();
                format!("notch {} Hz", hz.join(" "))
            }
        };
        format!(
            "t {t:.2} / {total:.2} s  error rms {rms}  misses {}  {tail}",
            self.misses
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bytemuck::Zeroable;

    fn record(cycle: u64, error: f64, misses: u64) -> CycleRecord {
        let mut r = CycleRecord::zeroed();
        r.contents = contents::SENSOR | contents::DRIVE;
        r.sensor.cycle = cycle;
        r.sensor.deadline_misses = misses;
        r.drive.cycle = cycle;
        r.drive.tracking_error_m_s2 = error;
        r
    }

    #[test]
    fn the_line_gives_elapsed_of_total_the_rms_of_the_interval_and_misses() {
        let mut c = Console::new(10_000.0, 50_000);
        // ±0.3 alternating: rms 0.3.
        for k in 0..23_000 {
            c.tap(&record(k, if k % 2 == 0 { 0.3 } else { -0.3 }, k / 10_000));
        }
        let line = c.due(Instant::now()).unwrap();
        assert_eq!(
            line,
            "t 2.30 / 5.00 s  error rms 0.300 m/s²  misses 2  no notch"
        );
        // Not due again at once; the next interval's rms is its own.
        assert!(c.due(Instant::now()).is_none());
        c.tap(&record(23_000, 0.1, 2));
        assert!(c.line().contains("error rms 0.100 m/s²"));
    }

    #[test]
    fn notch_centres_then_a_trip_are_shown() {
        let mut c = Console::new(10_000.0, 50_000);
        let mut n = NotchCommand::zeroed();
        n.set.count = 2;
        n.set.centre_hz[0] = 38.93;
        n.set.centre_hz[1] = 66.09;
        c.notch(&n);
        assert!(c.line().ends_with("notch 38.9 66.1 Hz"), "{}", c.line());
        c.event(&Event::new(
            event::TRIP,
            21_800,
            "acceleration_m_s2",
            20.8,
            20.0,
        ));
        let line = c.line();
        assert!(
            line.ends_with("TRIP acceleration_m_s2 = 20.8000 (limit 20.0000) at 2.180 s"),
            "{line}"
        );
    }

    #[test]
    fn a_non_finite_error_does_not_poison_the_rms() {
        let mut c = Console::new(1_000.0, 1_000);
        c.tap(&record(1, f64::NAN, 0));
        c.tap(&record(2, 0.5, 0));
        assert!(c.line().contains("error rms 0.500 m/s²"));
    }
}
